"""The command line: ``python -m famula_lib <command>``.

    python -m famula_lib list                                      # settings and profiles
    python -m famula_lib train --setting goal --profile quick      # one setting (resumes, skips what is done)
    python -m famula_lib train --profile full --workers 2          # every setting, spread over 2 processes
    python -m famula_lib train --profile teach --variant teach --batch --workers 2   # what PROFILE=teach trains
    python -m famula_lib sweep --profile full --chunk-runs 5 --backend dask --workers 4   # tasks of 5 runs each
    python -m famula_lib plan trust                                # the pre-registered runs of a study, in order
    python -m famula_lib plan multiverse --run                     # ... and run them (each skips what is done)
    python -m famula_lib train --setting goal --profile smoke --tau 50   # a learner flag: its own record, goal__tau=50
    python -m famula_lib provenance --check                        # a module's own command (command/modules.py)
    python -m famula_lib migrate-specs                             # every record's meta.json given its RunSpec

Every run is one :class:`~famula_lib.experiments.registry.spec.RunSpec`, built once per setting from the registry
(``--setting``, ``--world``, ``--profile``, ``--seed``), a registered variant (``--variant``, a named transform of the
spec) and the learner flags, which are generated from DQNConfig's fields; it is what reaches the trainer and what
the record's ``meta.json`` stores.

Without ``--world``, a command runs in the world the learnability rule chose (:data:`~famula_lib.experiments.registry.worlds.
DEFAULT_WORLD`, ``drive_50mN``); the first Table I's world is ``--world plausible``.

Settings run as separate processes, one torch thread each (two processes scale 2x on two cores; two threads in one
process do not); with ``--batch``, settings that share the learner's config (goal, goal + tutoring, all three
rewards) train as one lock-step batch. A bad setting or profile name lists the valid ones.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

import torch

from famula_lib.experiments.command.modules import MODULE_COMMANDS, run_module_command
from famula_lib.experiments.registry.multiverse_plan import multiverse_commands
from famula_lib.experiments.registry.settings import PROFILES, SETTINGS, get_protocol, settings_for
from famula_lib.experiments.registry.spec import RunSpec, add_dqn_flags, dqn_changes_from_args, registered_spec
from famula_lib.experiments.registry.trust_plan import trust_commands
from famula_lib.experiments.registry.worlds import DEFAULT_WORLD, WORLDS, get_world
from famula_lib.experiments.runs import sweep, sweep_backends, sweep_tasks
from famula_lib.experiments.runs.groups import run_group
from famula_lib.experiments.runs.records import RecordError, run_spec

__all__ = ["batches", "build_parser", "main", "run_plan", "spec_batches", "train_settings", "train_specs"]


def _one(specs: tuple[RunSpec, ...], out: str | None, position: int, progress: bool,
         compile: bool = False) -> tuple[tuple[str, ...], float]:
    """Train (or load) one spec, or several that share the learner's config as one lock-step batch
    (:func:`~famula_lib.experiments.runs.groups.run_group`: each record exactly as it alone would make it); returns
    their settings' names and the seconds it took."""
    torch.set_num_threads(1)
    start = time.perf_counter()
    out_p = Path(out) if out else None
    if len(specs) == 1:
        run_spec(specs[0], out_p, progress, position=position, compile=compile)
    else:
        run_group(list(specs), out=out_p, progress=progress, position=position, compile=compile)
    return tuple(s.setting for s in specs), time.perf_counter() - start


def spec_batches(specs: Sequence[RunSpec]) -> list[tuple[RunSpec, ...]]:
    """The specs as the batches that train together: learners that share the whole learner config and ray count
    form one batch (in the order of their first spec), the random policy and every other learner one each."""
    groups: dict[object, list[RunSpec]] = {}
    for spec in specs:
        key = (spec.dqn, spec.n_rays) if spec.learns else ("random", spec.name)
        groups.setdefault(key, []).append(spec)
    return [tuple(g) for g in groups.values()]


def batches(names: Sequence[str], variant: str = "faithful", world: str = "plausible",
            dqn_changes: dict | None = None) -> list[tuple[str, ...]]:
    """The registered settings ``names`` (under ``variant`` and ``dqn_changes``) as the batches that train together
    (:func:`spec_batches`), by setting name. The protocol does not enter a batch's key; ``full``'s is used."""
    specs = [registered_spec(n, "full", world, 0, variant, **(dqn_changes or {})) for n in names]
    return [tuple(s.setting for s in b) for b in spec_batches(specs)]


def train_specs(specs: Sequence[RunSpec], out: Path | None = None, workers: int = 1, progress: bool = True,
                compile: bool = False, batch: bool = False) -> dict[str, float]:
    """Run (or load) the records of ``specs``, ``workers`` processes at a time; returns seconds per spec's
    setting name. ``batch``: the specs that share the learner's config train as one lock-step batch each
    (:func:`spec_batches`; the batch costs little more than one setting; scores, returns and visits exactly as alone,
    the mean loss and entropy to float rounding), and each setting's seconds are its batch's."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    out_s = str(out) if out is not None else None
    todo = sorted(spec_batches(specs), key=len, reverse=True) if batch else [(s,) for s in specs]
    seconds: dict[str, float] = {}
    if workers == 1:
        done = [_one(b, out_s, 0, progress, compile) for b in todo]
    else:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [pool.submit(_one, b, out_s, i % workers, progress, compile) for i, b in enumerate(todo)]
            done = [future.result() for future in as_completed(futures)]
    for trained, s in done:
        seconds.update(dict.fromkeys(trained, s))
    return {s.setting: seconds[s.setting] for s in specs}


def train_settings(names: Sequence[str], profile: str, out: Path | None = None, seed: int = 0, workers: int = 1,
                   progress: bool = True, variant: str = "faithful", world: str = "plausible",
                   compile: bool = False, batch: bool = False, dqn_changes: dict | None = None) -> dict[str, float]:
    """Run (or load) several registered settings of one world under ``variant`` (and the learner flags'
    ``dqn_changes``): their specs are built once, every name checked before anything trains
    (:func:`~famula_lib.experiments.registry.spec.registered_spec`), then :func:`train_specs`."""
    get_world(world)
    get_protocol(profile)
    specs = [registered_spec(n, profile, world, seed, variant, **(dqn_changes or {})) for n in names]
    return train_specs(specs, out, workers, progress, compile, batch)


def _run_parent() -> argparse.ArgumentParser:
    """The flags ``train`` and ``sweep`` share, written once: what to run (settings, profile, world, seed, variant,
    the learner's flags generated from DQNConfig's fields), where to, and how."""
    parent = argparse.ArgumentParser(add_help=False)
    run = parent.add_argument_group("the run (one RunSpec per setting, famula_lib/experiments/registry/spec.py)")
    run.add_argument("--setting", action="append",
                     help=f"a setting (repeatable; default: all): {', '.join(SETTINGS)}")
    run.add_argument("--profile", required=True, help=f"one of {', '.join(PROFILES)}")
    run.add_argument("--world", default=DEFAULT_WORLD,
                     help=f"a registered world (default {DEFAULT_WORLD}): {', '.join(WORLDS)}")
    run.add_argument("--seed", type=int, default=0, help="the settings' seed (default 0)")
    run.add_argument("--variant", default="faithful",
                     help="a registered variant of the settings (a named transform of their specs; sensitivity study)")
    run.add_argument("--sensitivity", action="store_true",
                     help="then the sensitivity study that goes with --world and --profile: in the chosen world at "
                          "full, every learning setting with a replay of 100,000 (profile sensitivity_long); "
                          "elsewhere each reported variant on the profile that goes with --profile (full -> "
                          "sensitivity)")
    run.add_argument("--out", type=Path, default=None, help="results directory (default: results/)")
    run.add_argument("--no-progress", action="store_true", help="no progress bars")
    run.add_argument("--compile", action="store_true",
                     help="train with the torch.compile'd update kernel (~3x faster; the same maths, rounded "
                          "differently in the last bits, so its records say update: compiled)")
    add_dqn_flags(parent, {"replay_capacity": ["--replay"]},
                  "learner (DQNConfig's fields; a flag given names a variant of its own, e.g. "
                  "goal__replay_capacity=5000)")
    return parent


def build_parser() -> argparse.ArgumentParser:
    """The command line's parser: ``list``, ``train``, ``sweep``, ``plan``."""
    parser = argparse.ArgumentParser(prog="python -m famula_lib", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the registered settings and profiles")
    parent = _run_parent()
    p = sub.add_parser("train", parents=[parent],
                       help="train settings (resumable; finished settings are loaded, not rerun)")
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.add_argument("--batch", action="store_true",
                   help="train the settings that share the learner's config (goal, goal + tutoring, all three "
                        "rewards) as one lock-step batch: little more than one setting's cost; scores, returns and "
                        "visits exactly as alone, the mean loss and entropy to float rounding")
    _add_sweep_parser(sub, parent)
    p = sub.add_parser("plan", help="print the pre-registered runs of a study, one command a line, in their order")
    p.add_argument("study", choices=("trust", "multiverse"),
                   help="trust: issue 'Is it our code?' (registry/trust_plan.py); multiverse: issue 'Is it our "
                        "world?' (registry/multiverse_plan.py; its points picked by the rule from the map's records)")
    p.add_argument("--run", action="store_true",
                   help="run the commands in order, each in a process of its own (each resumes or skips what is "
                        "already recorded); stop at the first that fails, with its exit status")
    for name, (_, text) in MODULE_COMMANDS.items():  # run by run_module_command before this parser reads them
        sub.add_parser(name, help=text, add_help=False)
    return parser


def _dqn_changes(args) -> dict:
    """The learner flags given; refused beside ``--sensitivity`` (whose variants are registered, not stacked)."""
    changes = dqn_changes_from_args(args)
    if changes and args.sensitivity:
        raise ValueError(f"--sensitivity trains the registered variants of its study; it takes no learner flags "
                         f"({', '.join(sorted(changes))})")
    return changes


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m famula_lib COMMAND ...``: its exit status (2 for bad input, with a message naming it)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in MODULE_COMMANDS:
        return run_module_command(argv[0], argv[1:])
    args = build_parser().parse_args(argv)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "plan":
        if args.run:
            return run_plan(_plan(args.study))
        for command in _plan(args.study):
            print(" ".join(command))
        return 0
    try:
        if args.command == "list":
            for s in SETTINGS.values():
                print(f"{s.name:22s} {s.label}")
            for w in WORLDS.values():
                print(f"world {w.name:16s} {w.reason}")
            for name, pr in PROFILES.items():
                print(f"profile {name:6s} {pr.runs} runs x {pr.episodes} episodes x {pr.steps_per_episode} steps")
            return 0
        names = args.setting or list(SETTINGS)
        changes = _dqn_changes(args)
        plan = _sensitivity_plan(args.world, args.profile) if args.sensitivity else []  # bad input: before training
        if args.sensitivity and not plan:
            print(f"--sensitivity: no sensitivity study goes with {args.world} at profile {args.profile} "
                  "(the chosen world's is at full only)", file=sys.stderr)
        seconds = train_settings(names, args.profile, args.out, args.seed, args.workers, not args.no_progress,
                                 args.variant, args.world, args.compile, args.batch, changes)
        for name, s in seconds.items():
            print(f"{name}: {s:.1f} s")
        if plan:
            learners = [n for n in names if settings_for(args.world)[n].learner]
            for profile, variant in plan:
                seconds = train_settings(learners, profile, args.out, args.seed, args.workers, not args.no_progress,
                                         variant, args.world, args.compile)
                for name, s in seconds.items():
                    print(f"{name} [{variant}, {profile}]: {s:.1f} s")
        return 0
    except (ValueError, RecordError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


def _sensitivity_plan(world: str, profile: str) -> list[tuple[str, str]]:
    """:func:`~famula_lib.experiments.studies.learnability.sensitivity_plan`, imported when a command asks for it."""
    from famula_lib.experiments.studies.learnability import sensitivity_plan  # lazy: scipy.stats, 1.5 s of --help

    return sensitivity_plan(world, profile)


def _plan(study: str) -> list[list[str]]:
    if study == "trust":
        return trust_commands()

    from famula_lib.experiments.reading.multiverse_rules import (  # lazy: scipy.stats, 1.5 s
        map_point_rows,
        multiverse_points,
    )

    return [*multiverse_commands(multiverse_points(map_point_rows())),
            # then the C2/C3 reading of the twins' kept networks (a clone has the reading, not the networks)
            ["python", "-m", "famula_lib.experiments.studies.learning_networks", "--if-missing"]]


def run_plan(commands: Sequence[Sequence[str]]) -> int:
    """Run a study's planned commands in order (``python`` read as this interpreter), each in its own process and
    announced as ``[k/n] command``; the first that fails stops the plan, and its exit status is returned."""
    for k, command in enumerate(commands, 1):
        print(f"[{k}/{len(commands)}] {' '.join(command)}", flush=True)
        argv = [sys.executable, *command[1:]] if command[0] == "python" else list(command)
        status = subprocess.run(argv, check=False).returncode
        if status:
            print(f"plan: [{k}/{len(commands)}] failed with exit status {status}; the rest did not run (run the "
                  f"plan again: what finished is kept)", file=sys.stderr)
            return status
    return 0


def _add_sweep_parser(sub, parent: argparse.ArgumentParser) -> None:
    p = sub.add_parser("sweep", parents=[parent],
                       help="train settings as tasks of chunks of runs, on a process pool or a Dask cluster "
                            "(famula_lib/experiments/runs/sweep.py)")
    p.add_argument("--chunk-runs", type=int, default=None,
                   help="runs per task (default: all runs of a setting in one task)")
    p.add_argument("--backend", default="local",
                   help="local (a process pool, default), dask (a LocalCluster on 127.0.0.1, or --scheduler), slurm")
    p.add_argument("--workers", type=int, default=1, help="worker processes, or SLURM jobs (default 1)")
    p.add_argument("--scheduler", default=None, help="the address of an existing Dask scheduler (with --backend dask)")
    p.add_argument("--print-job-script", action="store_true",
                   help="with --backend slurm: print the job script that would be submitted, and stop")
    p.add_argument("--listen", default="127.0.0.1",
                   help="with --backend slurm: the address the scheduler listens on (default 127.0.0.1, loopback "
                        "only; see docs/more_than_one_machine.md before opening it)")
    p.add_argument("--slurm-walltime", default="04:00:00", help="with --backend slurm: each job's walltime")
    p.add_argument("--slurm-memory", default="2GB", help="with --backend slurm: each job's memory")
    p.add_argument("--slurm-queue", default=None, help="with --backend slurm: the partition")
    p.add_argument("--slurm-account", default=None, help="with --backend slurm: the account")
    p.add_argument("--checkpoint-dir", type=Path, default=None,
                   help="checkpoint directory (default: build/checkpoints), shared by workers")
    p.add_argument("--log", type=Path, default=None, help="the per-task log (default: build/sweeps/sweep.log)")
    p.add_argument("--retries", type=int, default=2, help="retries of a task that raises (default 2)")


def _sweep(args) -> int:
    try:
        sweep_backends.check_backend(args.backend, args.workers)
        slurm = {"listen": args.listen, "walltime": args.slurm_walltime, "memory": args.slurm_memory,
                 "queue": args.slurm_queue, "account": args.slurm_account}
        if args.print_job_script:
            if args.backend != "slurm":
                raise ValueError("--print-job-script needs --backend slurm")
            with sweep_backends.slurm_cluster(**slurm) as cluster:
                print(cluster.job_script())
            return 0
        tasks = sweep_tasks.plan_sweep(args.profile, args.setting, args.world, args.seed, args.chunk_runs, args.out,
                                       args.checkpoint_dir, args.variant, args.compile, _dqn_changes(args))
        if args.sensitivity:
            names = args.setting or list(settings_for(args.world))
            learners = [n for n in names if settings_for(args.world)[n].learner]
            for profile, variant in _sensitivity_plan(args.world, args.profile):
                tasks += sweep_tasks.plan_sweep(profile, learners, args.world, args.seed, args.chunk_runs, args.out,
                                                args.checkpoint_dir, variant, args.compile)
        result = sweep.run_sweep(tasks, args.backend, args.workers, args.scheduler, args.retries,
                                 not args.no_progress, args.log, slurm=slurm)
    except (ValueError, RecordError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for label in result.merged:
        print(f"merged {label}")
    for label, error in result.failed.items():
        print(f"FAILED {label}: {error}", file=sys.stderr)
    print(f"{len(result.done)} tasks done, {len(result.failed)} failed, {len(result.merged)} settings merged "
          f"in {result.seconds:.1f} s")
    return 0 if result.ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
