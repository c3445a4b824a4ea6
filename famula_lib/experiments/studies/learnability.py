"""The learnability map (issue 8, notebook 08): the paper's learner along the fingertip-drive family of worlds, and
the rule that chooses the world in which Table I is measured -- written down here before Table I runs there.

**The map** (its plan: :mod:`famula_lib.experiments.registry.learnability_plan`). Every point of the family
:data:`famula_lib.experiments.registry.worlds.DRIVE_FORCES_MN` is trained on the map's own seed (``MAP_SEED``,
disjoint from Table I's seed 0) with the paper's literal learner (replay of the last 1500 steps, one update per
environment step, :data:`famula_lib.experiments.registry.settings.PAPER_SETTINGS`):

* stage 1, profile ``map`` (4 runs x 40 episodes): the paper's best setting and goal-derived reward alone at every
  point; the random policy at every point; beside them, one update every 4 steps (variant ``tf4``) at 50 and 75 mN
  and a replay of 100,000 (variant ``replay100k``) at 25, 50 and 75 mN;
* stage 2, profile ``map_long`` (8 runs x 100 episodes, the issue's size), successive halving: the best setting at
  every *eligible* point (random policy below 20 %) whose stage-1 score is *rising* -- the mean of episodes 31-40
  exceeds that of episodes 11-20 (after the annealing) by more than ``RISING_MARGIN`` points. A point that is
  not rising keeps its stage-1 number: more episodes would not raise it.

**The rule** (:func:`famula_lib.experiments.reading.learnability_rule.choose_world`). A point's number is its
best-setting average in the train reading (the mean over runs of each run's mean training score over its last 10
episodes), from stage 2 where it ran, else from stage 1. A point takes part if its random policy scores below
:data:`RANDOM_CEILING` % (so that the paper's goal-only 38 % is not trivial there) **and** its best setting scores
above twice its random policy (so that the learner learns there); among those, the chosen world is the one whose
number comes closest to the paper's 59 %. A point nearer 59 % that fails the second condition is passed over. It
calibrates one number of the paper; every other number of Table I in that world is a prediction. If no point passes
both conditions with the paper's replay of 1500, the rule refuses (:class:`NoLearnableWorld`), and the replay size
becomes the next axis under the same rule, as a named deviation from the paper.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from famula_lib.experiments.reading.learnability_rule import (
    MapPoint,
    NoLearnableWorld,
    choose_world,
    first_statement_choice,
    is_rising,
    train_reading,
)
from famula_lib.experiments.registry.learnability_plan import (
    BEST,
    RANDOM_CEILING,
    STAGE2_KEEP,
    MapTask,
    stage1_chains,
    stage1_tasks,
    stage2_goal_tasks,
    stage2_tasks,
)

__all__ = [
    "CHOICE_FILE",
    "COMPILE",
    "NEXT_AXIS",
    "choice_conditions",
    "condition_probabilities",
    "decide",
    "main",
    "map_points",
    "run_chains",
    "run_map",
    "run_stage2",
    "stage1_summary",
    "stage2_complete",
    "write_choice_conditions",
]

CHOICE_FILE = "results/learnability/choice.json"
COMPILE = True  # the map's groups train with the compiled update kernel (~3x faster; records say "update": ...)


# --------------------------------------------------------------------------------------------------- the records
def _records(task: MapTask, out: Path | None = None):
    from famula_lib.experiments.registry.settings import variant_setting
    from famula_lib.experiments.runs.records import load_records

    return load_records(variant_setting(task.setting, task.variant, task.world), task.profile, out, task.seed,
                        world=task.world)


def stage1_summary(out: Path | None = None) -> dict[str, dict]:
    """Per world of the family: the stage-1 random score, best-setting number and whether it rises."""
    from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name

    summary = {}
    for f in DRIVE_FORCES_MN:
        w = drive_world_name(f)
        best = _records(MapTask(w, BEST, "map"), out).scores
        rnd = _records(MapTask(w, "random", "map"), out).scores
        summary[w] = {"random": float(rnd.mean()), "best": float(train_reading(best).mean()),
                      "rising": is_rising(best)}
    return summary


def stage2_complete(summary: Mapping[str, dict], out: Path | None = None) -> bool:
    """Whether stage 2 has run at every eligible rising point (the choice is final only then)."""
    from famula_lib.experiments.runs.records import RecordError

    try:
        for t in stage2_tasks(summary, keep=None):
            _records(t, out)
    except RecordError:
        return False
    return True


def map_points(out: Path | None = None, variant: str = "faithful") -> list[MapPoint]:
    """The rule's input from the records: stage 2 where it ran (and finished), else stage 1. ``variant="replay100k"``
    is the next axis (a replay of 100,000 instead of the paper's 1500): its points are the worlds that have a
    stage-1 record of that variant."""
    from famula_lib.experiments.runs.records import RecordError

    points = []
    for w, s in stage1_summary(out).items():
        if variant == "faithful":
            best, stage = s["best"], 1
        else:
            try:
                best, stage = float(train_reading(_records(MapTask(w, BEST, "map", variant), out).scores).mean()), 1
            except RecordError:
                continue
        try:
            best, stage = float(train_reading(_records(MapTask(w, BEST, "map_long", variant), out).scores).mean()), 2
        except RecordError:
            pass
        points.append(MapPoint(w, s["random"], best, stage))
    return points


NEXT_AXIS = "replay100k"
"""Where the rule goes when it refuses with the paper's replay of 1500: the replay size (issue 8), a named deviation."""


# --------------------------------------------------------------------------------------------------- running
def _setting(task: MapTask):
    from famula_lib.experiments.registry.settings import variant_setting

    return variant_setting(task.setting, task.variant, task.world)


def _run_chain(groups: Sequence[Sequence[MapTask]], out: str | None, position: int, log: str | None) -> float:
    """One process: each group in turn, as one lock-step batch (:func:`famula_lib.experiments.runs.groups.run_group`); a group of
    random-policy tasks runs them one by one."""
    import torch

    from famula_lib.experiments.runs.groups import run_group
    from famula_lib.experiments.runs.records import run_setting

    torch.set_num_threads(1)
    total = 0.0
    for group in groups:
        start = time.perf_counter()
        outp = Path(out) if out else None
        if all(t.setting == "random" for t in group):
            for t in group:
                run_setting(_setting(t), t.profile, out=outp, seed=t.seed, progress=False, world=t.world)
        else:
            run_group([(_setting(t), t.world) for t in group], group[0].profile, out=outp, seed=group[0].seed,
                      position=position, compile=COMPILE)
        s = time.perf_counter() - start
        total += s
        if log is not None:
            with open(log, "a") as fh:
                fh.write(json.dumps({"tasks": [t.label for t in group], "seconds": round(s, 1),
                                     "finished": time.strftime("%Y-%m-%d %H:%M:%S")}) + "\n")
    return total


def run_chains(chains: Sequence[Sequence[Sequence[MapTask]]], out: Path | None = None,
               log: Path | None = None) -> list[float]:
    """Run several chains of groups, one process each (one core each); returns each chain's seconds."""
    import os
    from concurrent.futures import ProcessPoolExecutor

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    chains = [c for c in chains if c]
    if not chains:
        return []
    with ProcessPoolExecutor(max_workers=len(chains)) as pool:
        futures = [pool.submit(_run_chain, c, str(out) if out else None, i, str(log) if log else None)
                   for i, c in enumerate(chains)]
        return [f.result() for f in futures]


def run_map(workers: int = 2, out: Path | None = None) -> str | None:
    """Stage 1, stage 2 where the rule asks for it, then the rule; writes the choice and returns the chosen world."""
    root = out if out is not None else Path("results")
    (root / "learnability").mkdir(parents=True, exist_ok=True)
    log = root / "learnability" / "tasks.log"
    chains = stage1_chains()
    if workers == 1:
        chains = [[g for c in chains for g in c]]
    run_chains(chains, out, log)
    summary = stage1_summary(out)
    stage2 = stage2_tasks(summary)
    run_chains([[[t] for t in stage2[i::workers]] for i in range(workers)], out, log)
    return decide(out)


def _apply(points: list[MapPoint]) -> tuple[str | None, str]:
    try:
        return choose_world(points), "closest to the paper's 59 % among worlds with random < 20 % and best > 2x random"
    except NoLearnableWorld as error:
        return None, str(error)


def decide(out: Path | None = None) -> str | None:
    """Apply the rule to the records there are and write ``results/learnability/choice.json``: first with the
    paper's replay of 1500; where it refuses, on the next axis (replay 100,000) over the points that have records of
    it, named as a deviation. Returns the chosen world (None: none yet)."""
    root = out if out is not None else Path("results")
    summary = stage1_summary(out)
    points = map_points(out)
    chosen, reason = _apply(points)
    next_axis = None
    if chosen is None:
        axis_points = map_points(out, NEXT_AXIS)
        axis_chosen, axis_reason = _apply(axis_points) if axis_points else (None, "no records of the next axis yet")
        missing = [w for w in summary if w not in {p.world for p in axis_points}]
        next_axis = {"variant": NEXT_AXIS, "chosen_world": axis_chosen, "reason": axis_reason,
                     "points": [p.__dict__ for p in axis_points], "worlds_without_records": missing}
    from famula_lib.experiments.runs.training_path import code_version

    final = stage2_complete(summary, out)
    (root / "learnability" / "choice.json").write_text(json.dumps({
        "chosen_world": chosen, "reason": reason, "final": final,
        "stage2_at": [t.world for t in stage2_tasks(summary, keep=None) if _has(t, out)],
        "stage2_pending": [t.world for t in stage2_tasks(summary, keep=None) if not _has(t, out)],
        "next_axis": next_axis, "stage1": summary,
        "points": [p.__dict__ for p in points], "git_commit": code_version(),
        "rule": "famula_lib.experiments.studies.learnability.choose_world", "decided": time.strftime("%Y-%m-%d %H:%M:%S"),
        "conditions": choice_conditions(out),
    }, indent=1) + "\n")
    return chosen if chosen is not None else (next_axis or {}).get("chosen_world")


def _has(task: MapTask, out: Path | None) -> bool:
    from famula_lib.experiments.runs.records import RecordError

    try:
        _records(task, out)
        return True
    except RecordError:
        return False


def run_stage2(workers: int = 2, out: Path | None = None, keep: int | None = STAGE2_KEEP) -> str | None:
    """Stage 2 (its first cut, or all of it with ``keep=None``), one point per process, then the rule."""
    root = out if out is not None else Path("results")
    tasks = stage2_tasks(stage1_summary(out), keep)
    chains = [[[t] for t in tasks[i::workers]] for i in range(workers)]
    run_chains(chains, out, root / "learnability" / "tasks.log")
    return decide(out)


# --------------------------------------------------------------------------------------------------- how sure
def condition_probabilities(out: Path | None = None, n_boot: int = 10_000, seed: int = 0) -> list[dict]:
    """Per point of the map, the rule's two conditions and how sure the records make them: the bootstrap
    probability (runs resampled within each record) that the random policy's mean lies below 20 % and that the
    best setting's number lies above twice it, on the numbers the rule read (stage 2 where it ran)."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in map_points(out):
        rnd_runs = _records(MapTask(p.world, "random", "map"), out).scores.mean(axis=1)
        profile = "map_long" if p.stage == 2 else "map"
        best_runs = train_reading(_records(MapTask(p.world, BEST, profile), out).scores)
        rnd_boot = rng.choice(rnd_runs, (n_boot, rnd_runs.size)).mean(axis=1)
        best_boot = rng.choice(best_runs, (n_boot, best_runs.size)).mean(axis=1)
        rows.append({"world": p.world, "random": p.random, "best": p.best, "stage": p.stage,
                     "p_random_below": float((rnd_boot < RANDOM_CEILING).mean()),
                     "p_best_above_2x": float((best_boot > 2 * rnd_boot).mean()),
                     "eligible": p.random < RANDOM_CEILING, "learnable": p.best > 2 * p.random})
    return rows


def choice_conditions(out: Path | None = None) -> dict:
    """Both conditions of the rule, in words, each with its bootstrap probability at each point, and the world the
    rule as first stated picks (written into ``choice.json``)."""
    rows = condition_probabilities(out)
    return {"text": ("eligible: the random policy's mean below 20 %; learnable: the best setting's number (stage 2 "
                     "where it ran) above twice the random policy's; the choice: the learnable eligible point closest "
                     "to 59 %"),
            "points": rows, "first_statement_picks": first_statement_choice(rows)}


def write_choice_conditions(path: Path | None = None, out: Path | None = None) -> dict:
    """Add both conditions, each with its probability, to ``results/learnability/choice.json`` (the choice itself is
    left as the rule wrote it; ``conditions`` is computed from the same records)."""
    path = path if path is not None else (out or Path("results")) / "learnability" / "choice.json"
    choice = json.loads(path.read_text())
    choice["conditions"] = choice_conditions(out)
    path.write_text(json.dumps(choice, indent=1) + "\n")
    return choice


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.learnability", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["run", "plan", "goal-long", "stage2", "stage2-all"],
                        help="run: stages 1 and 2 and the rule; plan: list stage 1; goal-long: goal-derived reward on "
                             "map_long at the stage-2 points (for the map's figure)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.workers < 1:
        print(f"error: --workers must be >= 1, got {args.workers}", file=sys.stderr)
        return 2
    if args.command == "plan":
        for t in stage1_tasks():
            print(t.label)
        return 0
    if args.command == "goal-long":
        # one task per group, so that each point's record lands as it finishes; a point already recorded is skipped
        tasks = [t for t in stage2_goal_tasks(stage1_summary(args.out)) if not _has(t, args.out)]
        run_chains([[[t] for t in tasks[i::args.workers]] for i in range(args.workers)], args.out,
                   (args.out or Path("results")) / "learnability" / "tasks.log")
        return 0
    if args.command in ("stage2", "stage2-all"):
        chosen = run_stage2(args.workers, args.out, STAGE2_KEEP if args.command == "stage2" else None)
        print(f"chosen world: {chosen}")
        return 0
    chosen = run_map(args.workers, args.out)
    print(f"chosen world: {chosen}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())