"""Table I at the paper's scale (issue "answer"): the pre-registered protocol, and the commands that run it.

**The protocol, fixed before any of its records existed** (``docs/preregistration.md`` says it in prose; the verdict
rules that judge it are :mod:`famula_lib.experiments.reading.relative`):

* world ``drive_50mN`` (the map's choice, ``results/learnability/choice.json``), seed 0 (Table I's seed; the map and
  every rule were set on seed 100);
* the paper's literal learner with one open choice changed: the replay holds the last 100,000 transitions
  (variant ``replay100k``), everything else as in :data:`~famula_lib.experiments.registry.settings.PAPER_SETTINGS`;
* the full protocol: 25 runs x 100 episodes x 1500 steps (profile ``full``), every learning setting of Table I, each
  training episode followed by one greedy evaluation episode (both readings, the mean of a run's last 10 episodes);
* the random policy's row is the committed ``results/drive_50mN/full/random`` (25 runs, seed 0): it has no replay;
* runs 0-7 of each setting are the committed runs of the sensitivity study (``sensitivity_long``: the same world,
  seed, learner, episodes and steps; a run's records do not depend on the batch it is trained in, which
  :func:`check_batch_independence` verifies on the real setting before adopting them); runs 8-24 are trained as sweep
  chunks of :data:`CHUNK_RUNS` runs, the best setting first, each chunk committed as it finishes, resumable from its
  checkpoint after every episode.

Commands (from the repository root, ``.venv/bin/python``)::

    python -m famula_lib.experiments.studies.paper_scale status          # what is recorded, what is left
    python -m famula_lib.experiments.studies.paper_scale check           # is a run's record independent of its batch?
    python -m famula_lib.experiments.studies.paper_scale adopt           # check, then runs 0-7 from the sensitivity study
    python -m famula_lib.experiments.studies.paper_scale run --workers 2 # check, adopt, train what is left, merge
    python -m famula_lib.experiments.studies.paper_scale memory --workers 2   # the memory axis (4 runs x 40, seed 100)

The memory axis's rows, the random policy's band beside them and its figure are
:mod:`famula_lib.experiments.studies.memory_axis`'s. Its score reading at :data:`MEMORY_READ_AT` (the four modes of
:mod:`famula_lib.experiments.studies.score_reading` from the sweep's kept final networks)::

    python -m famula_lib.experiments.studies.score_reading --profile map --seed 100 --variant replay5k --compile
    python -m famula_lib.experiments.studies.score_reading --profile map --seed 100 --variant replay50k --compile
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY, get_protocol, variant_setting
from famula_lib.experiments.registry.spec import registered_spec
from famula_lib.experiments.runs.records import RecordError, load_records, record_identity, setting_dir, write_record
from famula_lib.experiments.runs.sweep import run_sweep
from famula_lib.experiments.runs.sweep_tasks import chunk_dir, plan_sweep
from famula_lib.experiments.runs.training_path import stack_records
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.recording import ClockRecorder

__all__ = [
    "ADOPT_FROM",
    "CHUNK_RUNS",
    "LEARNING_SETTINGS",
    "MEMORY_PROFILE",
    "MEMORY_READ_AT",
    "MEMORY_SEED",
    "MEMORY_VARIANTS",
    "PROFILE",
    "SEED",
    "VARIANT",
    "WORLD",
    "LongMemory",
    "adopt_runs",
    "check_batch_independence",
    "long_memory_records",
    "main",
    "memory_tasks",
    "paper_scale_records",
    "paper_scale_setting",
    "plan",
    "random_records",
    "runs_recorded",
    "scale_status",
    "status_lines",
]

WORLD = "drive_50mN"
PROFILE = "full"  # 25 runs x 100 episodes x 1500 steps: "we ran each experiment 25 times", "100 episodes", "1500 time-steps"
VARIANT = "replay100k"  # the one open choice changed from the paper's literal learner
SEED = 0  # Table I's seed
PAPER_REPLAY = DQNConfig().replay_capacity  # the paper's "last 1500 time-steps"
ADOPT_FROM = "sensitivity_long"  # its 8 runs x 100 episodes (seed 0, replay100k, drive_50mN) are runs 0-7
CHUNK_RUNS = 9  # runs 8-16 and 17-24: two tasks per setting, one per core
LEARNING_SETTINGS: tuple[str, ...] = (BEST, "goal", "goal_tutoring", "epsilon_greedy", "no_regularization", "l2",
                                      "dropout")
"""The learning settings of Table I, in the order they are trained (the best setting first: six claims use it)."""

MEMORY_VARIANTS: tuple[str, ...] = ("faithful", "replay5k", "replay15k", "replay50k", "replay100k")
"""The memory axis: the best setting's replay of 1500 (the paper's), 5,000, 15,000, 50,000 and 100,000 transitions."""
MEMORY_READ_AT: tuple[str, ...] = ("replay5k", "replay50k")
"""The memory axis' two score readings (issue "answer", item 8): the two capacities at the ends of what the axis
itself trains, the sweep keeping their final networks (the map's groups, which trained 1500 and 100,000, kept none)."""
MEMORY_PROFILE = "map"  # 4 runs x 40 episodes
MEMORY_SEED = 100  # the map's seed, disjoint from Table I's


def paper_scale_setting(name: str, variant: str = VARIANT):
    """The setting ``name`` with the memory ``variant`` (default: the paper's scale's) in :data:`WORLD`."""
    return variant_setting(name, variant, WORLD)


def plan(out: Path | None = None, settings: Sequence[str] = LEARNING_SETTINGS, compile: bool = True) -> list:
    """The sweep's tasks for runs 8-24 (runs already in finished chunks are not planned again), best setting first."""
    return plan_sweep(PROFILE, list(settings), WORLD, SEED, CHUNK_RUNS, out=out, variant=VARIANT, compile=compile)


def memory_tasks(out: Path | None = None, compile: bool = True) -> list:
    """The memory axis's tasks: the best setting at each of :data:`MEMORY_VARIANTS`, profile ``map`` (4 x 40), seed
    100. The replays of 1500 and 100,000 are the map's committed records (trained in groups: found done, skipped)."""
    tasks = []
    for variant in MEMORY_VARIANTS:
        tasks += plan_sweep(MEMORY_PROFILE, [BEST], WORLD, MEMORY_SEED, None, out=out, variant=variant,
                            compile=compile)
    return tasks


# --------------------------------------------------------------------------------------------------- adoption
def adopt_runs(name: str, out: Path | None = None, source_profile: str = ADOPT_FROM, target_profile: str = PROFILE,
               variant: str = VARIANT, world: str = WORLD, seed: int = SEED) -> Path | None:
    """Copy the finished record of ``name`` under ``source_profile`` into the chunk ``runs_000-<R-1>`` of
    ``target_profile`` (its first R runs), with the target's identity and ``adopted_from`` naming the source.
    Refused (a :class:`RecordError`) unless both protocols have the same episodes and steps per episode and the
    source holds fewer runs than the target; the source must carry the current behaviour fingerprint. Returns the
    chunk's folder, or ``None`` where the target's record or that chunk already exists (nothing is overwritten)."""
    setting = variant_setting(name, variant, world)
    source_p, target_p = get_protocol(source_profile), get_protocol(target_profile)
    if (source_p.episodes, source_p.steps_per_episode) != (target_p.episodes, target_p.steps_per_episode):
        raise RecordError(f"cannot adopt {source_profile!r} runs into {target_profile!r}: their episodes x steps differ "
                          f"({source_p.episodes} x {source_p.steps_per_episode} against {target_p.episodes} x "
                          f"{target_p.steps_per_episode})")
    if source_p.runs >= target_p.runs:
        raise RecordError(f"{source_profile!r} has {source_p.runs} runs, not fewer than {target_profile!r}'s "
                          f"{target_p.runs}: nothing to adopt into")
    if (setting_dir(setting, target_profile, out, world) / "meta.json").exists():
        return None
    run_ids = list(range(source_p.runs))
    folder = chunk_dir(setting, target_profile, out, world, run_ids)
    if (folder / "meta.json").exists():
        return None
    source = load_records(setting, source_profile, out, seed, world=world)  # checks identity and fingerprint
    meta = source.meta
    write_record(folder, dict(source.arrays), {
        **record_identity(setting, target_p, seed, world), "run_ids": run_ids, "chunk": folder.name, "complete": True,
        "git_commit": meta.get("git_commit"), "behaviour": meta["behaviour"], "update": meta.get("update"),
        "train_seconds": meta.get("train_seconds", 0.0), "host": meta.get("chunks", [{}])[0].get("host"),
        "wall_seconds_this_session": meta.get("wall_seconds_this_session", 0.0),
        "adopted_from": {"profile": source_profile, "git_commit": meta.get("git_commit"),
                         "chunks": [c.get("chunk") for c in meta.get("chunks", [])]},
        "spec": registered_spec(name, target_profile, world, seed, variant).to_json(),
    })
    return folder


def check_batch_independence(name: str = BEST, episodes: int = 1, source_profile: str = ADOPT_FROM,
                             out: Path | None = None, compile: bool = True) -> dict:
    """Retrain the first ``episodes`` of runs 0..R of ``name`` (the source's R runs and one more) in ONE batch, on the
    update path the source used, and compare every record array of runs 0..R-1 with the committed source record
    (trained in chunks of 4): the learner and task are the source record's own spec (``meta.json``). Returns ``{"equal": bool, "max_abs_difference": float, "arrays": [...]}``."""
    setting = paper_scale_setting(name)
    source = load_records(setting, source_profile, out, SEED, world=WORLD)
    spec = source.spec
    protocol = spec.protocol
    trainer = LockstepTrainer(spec.dqn, seed=spec.seed, run_ids=list(range(protocol.runs + 1)),
                              steps_per_episode=protocol.steps_per_episode, eval_greedy=True, compile=compile,
                              env_factory=spec.env_factory(), recorder=ClockRecorder())
    for _ in trainer.episodes(episodes):
        pass
    fresh = stack_records(trainer.records)
    worst, names = 0.0, []
    for key, committed in source.arrays.items():
        if key not in fresh:
            continue
        a = np.asarray(fresh[key][: protocol.runs, :episodes], dtype=float)
        b = np.asarray(committed[:, :episodes], dtype=float)
        same = np.array_equal(a, b, equal_nan=True)
        if not same:
            worst = max(worst, float(np.nanmax(np.abs(a - b))))
        names.append((key, same))
    return {"equal": all(s for _, s in names), "max_abs_difference": worst, "arrays": names,
            "setting": setting.name, "episodes": episodes, "batch": protocol.runs + 1}


# --------------------------------------------------------------------------------------------------- reading
def paper_scale_records(out: Path | None = None, check_code: bool = False) -> dict:
    """The merged records of every learning setting that has them (keyed by the setting's plain name)."""
    found = {}
    for name in LEARNING_SETTINGS:
        try:
            found[name] = load_records(paper_scale_setting(name), PROFILE, out, SEED, check_code=check_code, world=WORLD)
        except RecordError:
            continue
    return found


def random_records(out: Path | None = None):
    """The random policy's row: ``results/drive_50mN/full/random`` (25 runs, seed 0)."""
    return load_records(variant_setting("random", "faithful", WORLD), PROFILE, out, SEED, world=WORLD)


@dataclass(frozen=True)
class LongMemory:
    """The long-memory records of some learning settings (:func:`long_memory_records`) and which records they are."""

    records: dict  # plain setting name -> SettingRecords; "random" too where it was asked for and is recorded
    source: str  # "paper scale" (profile full, 25 runs) or "sensitivity study" (profile sensitivity_long, 8 runs)
    profile: str  # the learning settings' profile
    pending: tuple[str, ...]  # named settings with no finished record in the source read
    description: str  # one sentence: which records, and why these

    @property
    def runs(self) -> int:
        """Runs per learning setting (0 where none is recorded)."""
        learners = [r for n, r in self.records.items() if n != "random"]
        return int(learners[0].scores.shape[0]) if learners else 0


def long_memory_records(names: Sequence[str] = LEARNING_SETTINGS, out: Path | None = None, random: bool = True,
                        profile: str = PROFILE, fallback: str = ADOPT_FROM, check_code: bool = False) -> LongMemory:
    """The records of ``names`` with the paper's learner and a replay of 100,000 in ``drive_50mN``: Table I at the
    paper's scale (``profile``, 25 runs x 100 episodes) where *every* named setting has all its runs there, otherwise
    the sensitivity study's (``fallback``, 8 runs x 100 episodes of the same learner, seed and world; they are the
    paper-scale table's runs 0-7). All or nothing: the claims of a section compare its settings on one protocol,
    never 25 runs of one setting against 8 of another. ``random``: add the random policy's row
    (:func:`random_records`, 25 runs; it has no replay, so both sources share it; at ``profile``)."""
    unknown = [n for n in names if n not in LEARNING_SETTINGS]
    if unknown:
        raise ValueError(f"not a learning setting of Table I: {', '.join(map(repr, unknown))}; valid: "
                         f"{', '.join(LEARNING_SETTINGS)}")

    def read(source_profile: str) -> tuple[dict, list[str]]:
        found, missing = {}, []
        for name in names:
            try:
                found[name] = load_records(paper_scale_setting(name), source_profile, out, SEED, check_code=check_code,
                                           world=WORLD)
            except RecordError:
                missing.append(name)
        return found, missing

    records, missing = read(profile)
    source, used = "paper scale", profile
    if missing:
        source, used = "sensitivity study", fallback
        records, missing = read(fallback)
    runs = get_protocol(used).runs
    episodes = get_protocol(used).episodes
    if source == "paper scale":
        description = (f"Table I at replay {LONG_REPLAY:,} (a deviation from the paper's {PAPER_REPLAY}): `{WORLD}`, "
                       f"{runs} runs x {episodes} episodes (profile `{used}`), every setting complete.")
    else:
        description = (f"The sensitivity study's records, {runs} runs x {episodes} episodes (profile `{used}`) of "
                       f"the same learner in `{WORLD}` (replay {LONG_REPLAY:,}): Table I at replay {LONG_REPLAY:,} is not "
                       f"complete yet for these settings ({scale_status(out)}), and these are its runs 0-{runs - 1}.")
    if missing:
        description += f" Pending: {', '.join(missing)}."
    if random:
        try:
            records["random"] = load_records(variant_setting("random", "faithful", WORLD), profile, out, SEED,
                                             check_code=check_code, world=WORLD)
        except RecordError:
            pass
    return LongMemory(records, source, used, tuple(missing), description)


def status_lines(out: Path | None = None) -> list[str]:
    """One line per learning setting: merged, or how many runs its finished chunks hold."""
    runs = get_protocol(PROFILE).runs
    return [f"{name}: {runs} runs, merged" if k == runs and (setting_dir(paper_scale_setting(name), PROFILE, out, WORLD)
                                                          / "meta.json").exists()
            else f"{name}: {k} of {runs} runs in finished chunks" for name, k in runs_recorded(out).items()]


# --------------------------------------------------------------------------------------------------- command line
def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.paper_scale", description=__doc__.split(
        "\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=("status", "adopt", "check", "run", "memory"))
    parser.add_argument("--workers", type=int, default=2, help="processes (one torch thread each)")
    parser.add_argument("--settings", nargs="+", default=list(LEARNING_SETTINGS), choices=LEARNING_SETTINGS)
    parser.add_argument("--out", type=Path, default=None, help="results folder (default: results/)")
    parser.add_argument("--no-verify", action="store_true", help="adopt without retraining the check episode")
    args = parser.parse_args(argv)
    if args.command == "status":
        print("\n".join(status_lines(args.out)))
        return 0
    if args.command in ("check", "adopt", "run") and not args.no_verify:
        check = check_batch_independence(out=args.out)
        print(f"batch independence ({check['setting']}, first {check['episodes']} episode, runs 0-7 in one batch of "
              f"{check['batch']} against the committed chunks of 4): {'equal' if check['equal'] else 'DIFFERENT'}"
              + ("" if check["equal"] else f", max |difference| {check['max_abs_difference']:.3g}"))
        if not check["equal"]:
            print("refusing to adopt: train runs 0-24 instead", file=sys.stderr)
            return 1
    if args.command in ("adopt", "run"):  # runs 0-7 first: a sweep planned without them would train them again
        for name in args.settings:
            folder = adopt_runs(name, args.out)
            print(f"{name}: " + (f"adopted runs 0-7 into {folder}" if folder else "already there"))
    if args.command in ("adopt", "check"):
        return 0

    tasks = plan(args.out, args.settings) if args.command == "run" else memory_tasks(args.out)
    result = run_sweep(tasks, backend="local", workers=args.workers)
    print(f"{len(result.done)} tasks done, {len(result.failed)} failed")
    return 1 if result.failed else 0



def runs_recorded(out: Path | None = None) -> dict[str, int]:
    """Per learning setting, how many of the 25 runs are recorded (merged, or in finished chunks)."""
    found = {}
    runs = get_protocol(PROFILE).runs
    for name in LEARNING_SETTINGS:
        folder = setting_dir(paper_scale_setting(name), PROFILE, out, WORLD)
        if (folder / "meta.json").exists():
            found[name] = runs
            continue
        found[name] = sum(len(json.loads(p.read_text())["run_ids"])
                          for p in (folder / "chunks").glob("*/meta.json"))
    return found


def scale_status(out: Path | None = None) -> str:
    """``"complete"``, or how far the table is, in words."""
    counts = runs_recorded(out)
    done = [n for n, k in counts.items() if k == get_protocol(PROFILE).runs]
    if len(done) == len(counts):
        return "complete"
    return (f"{len(done)} of {len(counts)} settings complete, {min(counts.values())}-{max(counts.values())} of "
            f"{get_protocol(PROFILE).runs} runs recorded per setting")


if __name__ == "__main__":
    sys.exit(main())
