"""The learnability map's records, read (notebook 04): each point's stage-1 summary, the rule's input
(:func:`map_points`: stage 2 where it ran, else stage 1), whether stage 2 is complete, and how sure the records make
each of the rule's two conditions (:func:`condition_probabilities`, bootstrap over runs). Reads only; the map's plan is
:mod:`famula_lib.experiments.registry.learnability_plan`'s, its running and the decision
:mod:`famula_lib.experiments.studies.learnability`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from famula_lib.experiments.reading.learnability_rule import (
    MapPoint,
    first_statement_choice,
    is_eligible,
    is_learnable,
    is_rising,
    train_reading,
)
from famula_lib.experiments.registry.learnability_plan import BEST, RANDOM_CEILING, MapTask, stage2_tasks
from famula_lib.experiments.registry.settings import variant_setting
from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name
from famula_lib.experiments.runs.records import RecordError, load_records

__all__ = ["NEXT_AXIS", "choice_conditions", "condition_probabilities", "has_record", "map_points", "map_record",
           "stage1_summary", "stage2_complete"]


# --------------------------------------------------------------------------------------------------- the records
def map_record(task: MapTask, out: Path | None = None):
    """The records of one task of the map (:class:`~famula_lib.experiments.registry.learnability_plan.MapTask`);
    raises :class:`~famula_lib.experiments.runs.training_path.RecordError` where there are none."""
    return load_records(variant_setting(task.setting, task.variant, task.world), task.profile, out, task.seed,
                        world=task.world)


def stage1_summary(out: Path | None = None) -> dict[str, dict]:
    """Per world of the family: the stage-1 random score, best-setting number and whether it rises."""
    summary = {}
    for f in DRIVE_FORCES_MN:
        w = drive_world_name(f)
        best = map_record(MapTask(w, BEST, "map"), out).scores
        rnd = map_record(MapTask(w, "random", "map"), out).scores
        summary[w] = {"random": float(rnd.mean()), "best": float(train_reading(best).mean()),
                      "rising": is_rising(best)}
    return summary


def stage2_complete(summary: Mapping[str, dict], out: Path | None = None) -> bool:
    """Whether stage 2 has run at every eligible rising point (the choice is final only then)."""
    try:
        for t in stage2_tasks(summary, keep=None):
            map_record(t, out)
    except RecordError:
        return False
    return True


def map_points(out: Path | None = None, variant: str = "faithful") -> list[MapPoint]:
    """The rule's input from the records: stage 2 where it ran (and finished), else stage 1. ``variant="replay100k"``
    is the next axis (a replay of 100,000 instead of the paper's 1500): its points are the worlds that have a
    stage-1 record of that variant."""
    points = []
    for w, s in stage1_summary(out).items():
        if variant == "faithful":
            best, stage = s["best"], 1
        else:
            try:
                best, stage = float(train_reading(map_record(MapTask(w, BEST, "map", variant), out).scores).mean()), 1
            except RecordError:
                continue
        try:
            best, stage = float(train_reading(map_record(MapTask(w, BEST, "map_long", variant), out).scores).mean()), 2
        except RecordError:
            pass
        points.append(MapPoint(w, s["random"], best, stage))
    return points


NEXT_AXIS = "replay100k"
"""Where the rule goes when it refuses with the paper's replay of 1500: the replay size (issue 8), a named deviation."""


def has_record(task: MapTask, out: Path | None = None) -> bool:
    """Whether the map has the records of ``task``."""
    try:
        map_record(task, out)
        return True
    except RecordError:
        return False


# --------------------------------------------------------------------------------------------------- how sure
def condition_probabilities(out: Path | None = None, n_boot: int = 10_000, seed: int = 0) -> list[dict]:
    """Per point of the map, the rule's two conditions and how sure the records make them: the bootstrap
    probability (runs resampled within each record) that the random policy's mean lies below 20 % and that the
    best setting's number lies above twice it, on the numbers the rule read (stage 2 where it ran)."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in map_points(out):
        rnd_runs = map_record(MapTask(p.world, "random", "map"), out).scores.mean(axis=1)
        profile = "map_long" if p.stage == 2 else "map"
        best_runs = train_reading(map_record(MapTask(p.world, BEST, profile), out).scores)
        rnd_boot = rng.choice(rnd_runs, (n_boot, rnd_runs.size)).mean(axis=1)
        best_boot = rng.choice(best_runs, (n_boot, best_runs.size)).mean(axis=1)
        rows.append({"world": p.world, "random": p.random, "best": p.best, "stage": p.stage,
                     "p_random_below": float((rnd_boot < RANDOM_CEILING).mean()),
                     "p_best_above_2x": float((best_boot > 2 * rnd_boot).mean()),
                     "eligible": is_eligible(p.random), "learnable": is_learnable(p.random, p.best)})
    return rows


def choice_conditions(out: Path | None = None) -> dict:
    """Both conditions of the rule, in words, each with its bootstrap probability at each point, and the world the
    rule as first stated picks (written into ``choice.json``)."""
    rows = condition_probabilities(out)
    return {"text": ("eligible: the random policy's mean below 20 %; learnable: the best setting's number (stage 2 "
                     "where it ran) above twice the random policy's; the choice: the learnable eligible point closest "
                     "to 59 %"),
            "points": rows, "first_statement_picks": first_statement_choice(rows)}
