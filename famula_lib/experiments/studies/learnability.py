"""The learnability map (issue 8, notebook 04): the paper's learner along the fingertip-drive family of worlds, and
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

**A final choice is not rewritten.** Table I runs on the decision in ``choice.json``; where a map's records are
regenerated afterwards (the walls' containment, a29b749, changed the 100 and 150 mN worlds), :func:`reread_choice`
applies the same rule to the records as they are then and stores its reading beside the decision (``reread``), and
the report tells both.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch

from famula_lib.experiments.reading.learnability_rule import (
    MapPoint,
    NoLearnableWorld,
    choose_world,
)
from famula_lib.experiments.reading.map_records import (
    NEXT_AXIS,
    choice_conditions,
    has_record,
    map_points,
    stage1_summary,
    stage2_complete,
)
from famula_lib.experiments.reading.tables import SENSITIVITY_VARIANTS
from famula_lib.experiments.registry.learnability_plan import (
    STAGE2_KEEP,
    MapTask,
    stage1_chains,
    stage1_tasks,
    stage2_goal_tasks,
    stage2_tasks,
)
from famula_lib.experiments.registry.settings import SENSITIVITY_PROFILE, settings_for, variant_setting
from famula_lib.experiments.runs.groups import run_group
from famula_lib.experiments.runs.records import RecordError, load_records, run_setting
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.paths import REPO_ROOT

__all__ = ["CHOICE_FILE", "COMPILE", "SENSITIVITY_LONG", "chosen_world", "chosen_world_records", "decide",
           "load_choice", "main", "reread_choice", "run_chains", "run_map", "run_stage2", "sensitivity_plan",
           "sensitivity_records", "write_choice_conditions"]

CHOICE_FILE = "results/learnability/choice.json"
RESULTS_DIR = REPO_ROOT / "results"
COMPILE = True  # the map's groups train with the compiled update kernel (~3x faster; records say "update": ...)


# --------------------------------------------------------------------------------------------------- the choice
# Table I in the chosen world, its records: the world the rule chose (``results/learnability/choice.json``), the
# finished records of every setting there and of its sensitivity study (a replay of 100,000), each with the names of
# those still pending; and which sensitivity records go with a world's Table I. What the reader is shown of them is
# :mod:`famula_lib.experiments.paper.chosen_world_report`.
def load_choice(out: Path | None = None) -> dict:
    """``results/learnability/choice.json`` (under ``out`` where given) as written; ``{}`` where there is none."""
    path = (out if out is not None else RESULTS_DIR) / "learnability" / "choice.json"
    return json.loads(path.read_text()) if path.exists() else {}


def chosen_world(out: Path | None = None) -> str | None:
    """The world the rule chose, where its choice is final; else ``None``."""
    choice = load_choice(out)
    return choice.get("chosen_world") if choice.get("final") else None


def chosen_world_records(world: str, profile: str = "full", seed: int = 0, out: Path | None = None
                         ) -> tuple[dict, list[str]]:
    """``(records, pending)``: the finished records of every setting of ``world``'s registry, and the names of
    those not finished."""
    records, pending = {}, []
    for name in settings_for(world):
        try:
            records[name] = load_records(name, profile, out, seed=seed, world=world)
        except RecordError:
            pending.append(name)
    return records, pending


SENSITIVITY_LONG = ("sensitivity_long", "replay100k")  # profile, variant: the chosen world's sensitivity study


def sensitivity_plan(world: str, profile: str) -> list[tuple[str, str]]:
    """``[(profile, variant), ...]``: the sensitivity records that go with ``world``'s Table I at ``profile`` (what
    ``train --sensitivity`` and ``sweep --sensitivity`` add). In the chosen world (the project's
    ``results/learnability/choice.json``): at the full profile, the replay-100,000 study of 8 runs x 100 episodes
    (:data:`SENSITIVITY_LONG`), at any other none (``paper_results`` shows the chosen world's study at full only).
    In any other world: each variant that the first world's sensitivity study reports, at the profile that goes
    with ``profile`` (full -> sensitivity, quick -> smoke)."""
    if profile not in SENSITIVITY_PROFILE:
        raise ValueError(f"--sensitivity goes with the profiles {', '.join(SENSITIVITY_PROFILE)}, not {profile!r}")
    if world == chosen_world():
        return [SENSITIVITY_LONG] if profile == "full" else []
    return [(SENSITIVITY_PROFILE[profile], variant) for variant in SENSITIVITY_VARIANTS]


def sensitivity_records(world: str, seed: int = 0, out: Path | None = None) -> tuple[dict, list[str]]:
    """``(records, pending)`` of the chosen world's sensitivity study: every learning setting under the replay of
    100,000, profile ``sensitivity_long`` (8 runs x 100 episodes), keyed by the setting's own name."""
    profile, variant = SENSITIVITY_LONG
    records, pending = {}, []
    for name, setting in settings_for(world).items():
        if not setting.learner:
            continue
        try:
            records[name] = load_records(variant_setting(name, variant, world), profile, out, seed=seed, world=world)
        except RecordError:
            pending.append(name)
    return records, pending


# --------------------------------------------------------------------------------------------------- running
def _setting(task: MapTask):
    return variant_setting(task.setting, task.variant, task.world)


def _run_chain(groups: Sequence[Sequence[MapTask]], out: str | None, position: int, log: str | None) -> float:
    """One process: each group in turn, as one lock-step batch (:func:`famula_lib.experiments.runs.groups.run_group`); a group of
    random-policy tasks runs them one by one."""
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
    it, named as a deviation. Returns the chosen world (None: none yet). Where ``choice.json`` already holds a final
    decision it is kept and nothing is written (:func:`reread_choice` stores the rule's reading of newer records
    beside it)."""
    root = out if out is not None else Path("results")
    stored = root / "learnability" / "choice.json"
    if stored.exists():
        decision = json.loads(stored.read_text())
        if decision.get("final"):  # kept as the rule made it; a re-read is reread_choice's, with what changed
            print(f"{stored}: a final decision, kept (to apply the rule again to newer records: the command "
                  "'reread --why ...')", file=sys.stderr)
            return decision["chosen_world"] or (decision.get("next_axis") or {}).get("chosen_world")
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

    final = stage2_complete(summary, out)
    (root / "learnability" / "choice.json").write_text(json.dumps({
        "chosen_world": chosen, "reason": reason, "final": final,
        "stage2_at": [t.world for t in stage2_tasks(summary, keep=None) if has_record(t, out)],
        "stage2_pending": [t.world for t in stage2_tasks(summary, keep=None) if not has_record(t, out)],
        "next_axis": next_axis, "stage1": summary,
        "points": [p.__dict__ for p in points], "git_commit": code_version(),
        "rule": "famula_lib.experiments.studies.learnability.choose_world", "decided": time.strftime("%Y-%m-%d %H:%M:%S"),
        "conditions": choice_conditions(out),
    }, indent=1) + "\n")
    return chosen if chosen is not None else (next_axis or {}).get("chosen_world")


def reread_choice(why: str, out: Path | None = None) -> dict:
    """The rule applied again to the map's records as they are now, stored in ``choice.json`` under ``reread``
    beside the final decision, which stays as the rule made it (its world, points, commit and date: Table I ran on
    it, as do its bootstrap ``conditions``). ``why`` says what changed since the decision; the re-read's own
    ``conditions`` are computed from the records it reads. Returns the whole file's content."""
    path = (out if out is not None else Path("results")) / "learnability" / "choice.json"
    choice = json.loads(path.read_text())  # a missing file is an error here, not an empty choice
    if not choice.get("final"):
        raise ValueError(f"{path}: the choice is not final yet; decide() writes it (a re-read is of a final choice)")
    summary = stage1_summary(out)
    if not stage2_complete(summary, out):
        raise ValueError("the map's stage 2 is not complete in the records: a re-read needs every point's number")
    points = map_points(out)
    chosen, reason = _apply(points)
    return _update_choice(path, reread={"why": why, "chosen_world": chosen, "reason": reason, "stage1": summary,
                                        "points": [p.__dict__ for p in points], "git_commit": code_version(),
                                        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
                                        "conditions": choice_conditions(out)})


def run_stage2(workers: int = 2, out: Path | None = None, keep: int | None = STAGE2_KEEP) -> str | None:
    """Stage 2 (its first cut, or all of it with ``keep=None``), one point per process, then the rule."""
    root = out if out is not None else Path("results")
    tasks = stage2_tasks(stage1_summary(out), keep)
    chains = [[[t] for t in tasks[i::workers]] for i in range(workers)]
    run_chains(chains, out, root / "learnability" / "tasks.log")
    return decide(out)


def write_choice_conditions(path: Path | None = None, out: Path | None = None) -> dict:
    """Add both conditions, each with its probability, to ``results/learnability/choice.json`` (the choice itself is
    left as the rule wrote it; ``conditions`` is computed from the same records)."""
    path = path if path is not None else (out or Path("results")) / "learnability" / "choice.json"
    return _update_choice(path, conditions=choice_conditions(out))


def _update_choice(path: Path, **fields) -> dict:
    """``choice.json`` at ``path`` with ``fields`` set (every other entry as it was), written back; its content."""
    choice = {**json.loads(path.read_text()), **fields}
    path.write_text(json.dumps(choice, indent=1) + "\n")
    return choice


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.learnability", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=["run", "plan", "goal-long", "stage2", "stage2-all", "reread"],
                        help="run: stages 1 and 2 and the rule; plan: list stage 1; goal-long: goal-derived reward on "
                             "map_long at the stage-2 points (for the map's figure); reread: the rule applied again "
                             "to the records beside the final decision (--why says what changed)")
    parser.add_argument("--why", default=None, help="reread: what changed in the records since the decision")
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
    if args.command == "reread":
        if not args.why:
            print("error: reread needs --why (what changed in the records since the decision)", file=sys.stderr)
            return 2
        try:
            choice = reread_choice(args.why, args.out)
        except (ValueError, FileNotFoundError) as error:
            print(f"error: {error}", file=sys.stderr)
            return 2
        print(f"decided: {choice['chosen_world']} ({choice['git_commit']}, {choice['decided']}); "
              f"re-read: {choice['reread']['chosen_world']} ({choice['reread']['reason']})")
        return 0
    if args.command == "goal-long":
        # one task per group, so that each point's record lands as it finishes; a point already recorded is skipped
        tasks = [t for t in stage2_goal_tasks(stage1_summary(args.out)) if not has_record(t, args.out)]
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