"""Issue "robust" ("Is it our world?"): the multiverse's protocol, fixed before any of its records existed.

Table I's answer stands on one point of two unknowns: the world ``drive_50mN`` (the fingertip's drive, chosen by the
learnability map's rule) and the replay of 100,000 (a named deviation from the paper's 1500). The multiverse reads
every claim at every point of the map where the paper's learner learns:

* **points** (the rule: :func:`famula_lib.experiments.reading.multiverse_rules.multiverse_points`): every world of
  the map at each of the two memories (:data:`MEMORIES`) at which the paper's best configuration reaches at least
  half the paper's level (:data:`LEVEL_FLOOR`, 29.5 %) in the map's stage 1 (4 runs x 40 episodes, seed 100, the one
  protocol recorded at both memories; the train reading, the mean of each run's last 10 episodes) and the random
  policy stays below :data:`RANDOM_CEILING` (20 %, the map's own ceiling), both as point estimates of those records;
* **table points** (:data:`TABLE_POINTS`): ``drive_50mN`` at both memories, recorded already at 25 runs (Table I at
  1500 and at 100,000); never retrained; a table point enters the verdict across the multiverse only where it
  passes the same point rule (at 100,000 it does, at 1500 it does not: there it is drawn beside, outside the
  verdict; made explicit before any multiverse record existed);
* **at each new point**: the 7 learning settings of Table I and the random policy, 10 runs x 100 episodes x 1500
  steps (profile ``multiverse``), seed :data:`SEED` (disjoint from Table I's 0, the map's 100, SB3's 500), one
  greedy evaluation episode after each training episode, the compiled update path; train and greedy readings, the
  train reading primary;
* **order** (:func:`training_order`): the points at replay 100,000 first (the learners learn most there), within a
  point the random policy first (cheap), then the best setting, then the others in Table I's order; each setting's
  record is committed as it finishes;
* **networks that learn, for C2 and C3** (:data:`C2_C3_RUNS`): notebook 03's model study measured C2 (dead ReLU
  units) and C3 (overestimation) in the first world, where nothing learned; they are measured again on networks that
  learn: the best setting at ``drive_50mN`` with replay 100,000, ReLU and ELU twins (C2) and eq. 4 and eq. 5 twins
  (C3), 10 runs x 100 episodes, seed :data:`SEED`, read by the same measurements of
  :mod:`famula_lib.experiments.studies.q_network_study` on their kept final networks.
"""

from __future__ import annotations

from dataclasses import dataclass

from famula_lib.experiments.registry.learnability_plan import RANDOM_CEILING

__all__ = [
    "C2_C3_RUNS", "LEVEL_FLOOR", "MEMORIES", "PAPER_BEST_AVG", "PROFILE", "RANDOM_CEILING", "SEED", "SETTINGS", "TABLE_POINTS",
    "MultiversePoint", "multiverse_commands", "training_order",
]

PAPER_BEST_AVG = 59.0  # Table I, the best configuration's score_avg
LEVEL_FLOOR = PAPER_BEST_AVG / 2  # 29.5 %: "at least half the paper's level"
MEMORIES: dict[str, int] = {"faithful": 1500, "replay100k": 100_000}
"""The two memories, by the variant that sets them: the paper's replay of the last 1500 steps, and 100,000."""
PROFILE = "multiverse"  # 10 runs x 100 episodes x 1500 steps
SEED = 200  # disjoint from Table I's 0, the map's 100 and SB3's 500
SETTINGS: tuple[str, ...] = ("random", "goal_tutoring_penalty", "goal", "goal_tutoring", "epsilon_greedy",
                             "no_regularization", "l2", "dropout")
"""The random policy and the 7 learning settings of Table I, in the order each point trains them."""


@dataclass(frozen=True)
class MultiversePoint:
    """One point of the multiverse: a world of the map at one memory (the variant that sets it)."""

    world: str
    variant: str  # a key of MEMORIES

    @property
    def replay(self) -> int:
        return MEMORIES[self.variant]

    @property
    def label(self) -> str:
        return f"{self.world}, replay {self.replay:,}"


TABLE_POINTS: tuple[MultiversePoint, ...] = (MultiversePoint("drive_50mN", "faithful"),
                                             MultiversePoint("drive_50mN", "replay100k"))
"""Recorded already (Table I at 25 runs, profile ``full``, seed 0): drawn beside the new points."""

C2_C3_RUNS: dict[str, dict] = {
    "c2_relu": {"replay_capacity": 100_000, "activation": "relu"},  # beside the best setting (ELU) at 100,000
    "c3_dqn": {"replay_capacity": 100_000, "target": "dqn"},  # beside the best setting (eq. 5) at 100,000
}
"""The twins trained for C2 and C3 on networks that learn: changes to the best setting at replay 100,000 in
``drive_50mN`` (profile ``multiverse``, seed :data:`SEED`); the best setting's own twin is trained beside them."""


def training_order(points: list[MultiversePoint]) -> list[tuple[MultiversePoint, str]]:
    """The (point, setting) pairs in the order they train: replay 100,000 points first (then 1500), each point's
    settings in :data:`SETTINGS`' order. The random policy has no replay: it trains once per world, at the world's
    first point, as variant ``faithful``, and both memories' points of that world read it."""
    ranked = sorted(points, key=lambda p: (p.variant != "replay100k", p.world))
    order, random_done = [], set()
    for p in ranked:
        for s in SETTINGS:
            if s == "random":
                if p.world in random_done:
                    continue
                random_done.add(p.world)
                order.append((MultiversePoint(p.world, "faithful"), s))
            else:
                order.append((p, s))
    return order


def multiverse_commands(points: list[MultiversePoint]) -> list[list[str]]:
    """The sweeps of the multiverse, one per (point, setting) in :func:`training_order` (``python -m famula_lib plan
    multiverse`` prints them for the points the rule picks), then the C2 / C3 twins."""
    def sweep(world: str, setting: str, variant: str) -> list[str]:
        return ["python", "-m", "famula_lib", "sweep", "--profile", PROFILE, "--world", world, "--setting", setting,
                "--variant", variant, "--seed", str(SEED), "--compile", "--no-progress"]

    commands = [sweep(p.world, s, p.variant) for p, s in training_order(points)]
    commands.append(sweep(TABLE_POINTS[1].world, SETTINGS[1], TABLE_POINTS[1].variant))  # the twins' reference
    commands += [sweep(TABLE_POINTS[1].world, SETTINGS[1], variant) for variant in C2_C3_RUNS]
    return commands
