"""The learnability map's plan (issue 8): what the map trains, where, and how much -- its tasks, stage 1's and stage
2's (successive halving), fixed before the map ran. Its records, the rule applied to them and the command line are
:mod:`famula_lib.experiments.studies.learnability`'s; the rule is :mod:`famula_lib.experiments.reading.learnability_rule`.

Every point of the family :data:`famula_lib.experiments.registry.worlds.DRIVE_FORCES_MN` is trained on the map's own
seed (:data:`MAP_SEED`, disjoint from Table I's seed 0) with the paper's literal learner (replay of the last 1500
steps, one update per environment step, :data:`famula_lib.experiments.registry.settings.PAPER_SETTINGS`):

* stage 1, profile ``map`` (4 runs x 40 episodes): the paper's best setting and goal-derived reward alone at every
  point; the random policy at every point; beside them, one update every 4 steps (variant ``tf4``) at 50 and 75 mN
  and a replay of 100,000 (variant ``replay100k``) at 25, 50 and 75 mN (:func:`stage1_tasks`, on two processes:
  :func:`stage1_chains`);
* stage 2, profile ``map_long`` (8 runs x 100 episodes, the issue's size), successive halving: the best setting at
  every *eligible* point (random policy below :data:`RANDOM_CEILING` %) whose stage-1 score is *rising*
  (:func:`famula_lib.experiments.reading.learnability_rule.is_rising`), the first :data:`STAGE2_KEEP` first
  (:func:`stage2_tasks`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name

__all__ = [
    "BEST",
    "GOAL",
    "MAP_SEED",
    "RANDOM_CEILING",
    "REPLAY100K_AT",
    "STAGE2_KEEP",
    "TF4_AT",
    "MapTask",
    "stage1_chains",
    "stage1_tasks",
    "stage2_goal_tasks",
    "stage2_tasks",
]

MAP_SEED = 100  # the map's seed; Table I uses seed 0, the old search 1000+
RANDOM_CEILING = 20.0  # %; a world where chance scores this much makes the paper's goal-only 38 % near trivial
BEST, GOAL = "goal_tutoring_penalty", "goal"
TF4_AT = (50.0, 75.0)
REPLAY100K_AT = (25.0, 50.0, 75.0)


@dataclass(frozen=True)
class MapTask:
    """One training job of the map: a setting (under a variant) in a world, on a profile, with the map's seed."""

    world: str
    setting: str
    profile: str
    variant: str = "faithful"
    seed: int = MAP_SEED

    @property
    def label(self) -> str:
        v = "" if self.variant == "faithful" else f" [{self.variant}]"
        return f"{self.world} {self.setting}{v} ({self.profile})"


def stage1_tasks() -> list[MapTask]:
    worlds = [drive_world_name(f) for f in DRIVE_FORCES_MN]
    tasks = [MapTask(w, BEST, "map") for w in worlds]
    tasks += [MapTask(w, "random", "map") for w in worlds]
    tasks += [MapTask(w, GOAL, "map") for w in worlds]
    tasks += [MapTask(drive_world_name(f), BEST, "map", "replay100k") for f in REPLAY100K_AT]
    tasks += [MapTask(drive_world_name(f), BEST, "map", "tf4") for f in TF4_AT]
    return tasks


def stage1_chains() -> list[list[list[MapTask]]]:
    """Stage 1 on two processes: each group shares the learner's config (one batch of up to 24 runs)."""
    tasks = stage1_tasks()

    def pick(setting, variant):
        return [t for t in tasks if t.setting == setting and t.variant == variant]

    return [[pick(BEST, "faithful"), pick(BEST, "replay100k")],
            [pick(GOAL, "faithful"), pick(BEST, "tf4"), pick("random", "faithful")]]


STAGE2_KEEP = 2
"""Successive halving's cut (eta = 3): stage 2 runs first at the top ``ceil(n / 3)`` = 2 of the n = 5 eligible rising
points by their stage-1 number. Decided after stage 1 and before any stage-2 or Table-I record, for the compute
budget of one session (all five at 8 x 100 would take ~75 min of both cores here); the other eligible rising points
follow in stage 2b (:func:`stage2_tasks` with ``keep=None``), and the choice stays *provisional* until they have run:
one of them could change it only by climbing from its stage-1 number past the chosen point's distance to 59 %."""


def stage2_tasks(summary: Mapping[str, dict], keep: int | None = STAGE2_KEEP) -> list[MapTask]:
    """The best setting on ``map_long`` at the eligible points whose stage-1 curve rises: the ``keep`` with the
    highest stage-1 numbers (all of them with ``keep=None``), highest first."""
    pts = sorted(((s["best"], w) for w, s in summary.items() if s["random"] < RANDOM_CEILING and s["rising"]),
                 reverse=True)
    chosen = pts if keep is None else pts[:keep]
    return [MapTask(w, BEST, "map_long") for _, w in chosen]


def stage2_goal_tasks(summary: Mapping[str, dict]) -> list[MapTask]:
    """Goal-derived reward alone on ``map_long`` at every point where stage 2 runs (all eligible rising points, not
    only its first cut), after the rule has chosen (the map's figure shows both settings there; the rule does not use
    these)."""
    return [MapTask(t.world, GOAL, "map_long") for t in stage2_tasks(summary, keep=None)]

