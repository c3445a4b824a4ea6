"""The command line: ``python -m famula_lib <command>``.

    python -m famula_lib list                                      # settings and profiles
    python -m famula_lib train --setting goal --profile quick      # one setting (resumes, skips what is done)
    python -m famula_lib train --profile full --workers 2          # every setting, spread over 2 processes

Settings run as separate processes, one torch thread each (two processes scale 2x on two cores; two threads in one
process do not). A bad setting or profile name lists the valid ones.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from famula_lib.experiments.experiment import (
    PROFILES,
    SENSITIVITY_PROFILE,
    SETTINGS,
    VARIANTS,
    RecordError,
    get_protocol,
    run_setting,
    settings_for,
    variant_setting,
)
from famula_lib.experiments.worlds import DEFAULT_WORLD, WORLDS, get_world

__all__ = ["main", "train_settings"]


def _one(name: str, profile: str, out: str | None, seed: int, position: int, progress: bool,
         variant: str = "faithful", world: str = "plausible", compile: bool = False) -> tuple[str, float]:
    import torch

    torch.set_num_threads(1)
    start = time.perf_counter()
    setting = variant_setting(name, variant, world)
    run_setting(setting, profile, out=Path(out) if out else None, seed=seed, progress=progress, position=position,
                world=world, compile=compile)
    return name, time.perf_counter() - start


def train_settings(names: Sequence[str], profile: str, out: Path | None = None, seed: int = 0, workers: int = 1,
                   progress: bool = True, variant: str = "faithful", world: str = "plausible",
                   compile: bool = False) -> dict[str, float]:
    """Run (or load) several settings of one world, ``workers`` processes at a time; returns seconds per setting."""
    get_world(world)
    for name in names:
        variant_setting(name, variant, world)
    get_protocol(profile)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    out_s = str(out) if out is not None else None
    if workers == 1:
        return dict(_one(n, profile, out_s, seed, 0, progress, variant, world, compile) for n in names)
    seconds = {}
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_one, n, profile, out_s, seed, i % workers, progress, variant, world, compile)
                   for i, n in enumerate(names)]
        for future in as_completed(futures):
            name, s = future.result()
            seconds[name] = s
    return seconds


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the registered settings and profiles")
    p = sub.add_parser("train", help="train settings (resumable; finished settings are loaded, not rerun)")
    p.add_argument("--setting", action="append", help=f"a setting (repeatable; default: all): {', '.join(SETTINGS)}")
    p.add_argument("--profile", required=True, help=f"one of {', '.join(PROFILES)}")
    p.add_argument("--world", default=DEFAULT_WORLD, help=f"a registered world (default {DEFAULT_WORLD}): "
                                                          f"{', '.join(WORLDS)}")
    p.add_argument("--out", type=Path, default=None, help="results directory (default: results/)")
    p.add_argument("--seed", type=int, default=0, help="the settings' seed (default 0)")
    p.add_argument("--workers", type=int, default=1, help="processes (default 1)")
    p.add_argument("--variant", default="faithful", help="an open-choice variant of the settings (sensitivity study)")
    p.add_argument("--sensitivity", action="store_true",
                   help="then run every learning setting under each variant of the sensitivity study, on the profile "
                        "that goes with --profile (full -> sensitivity)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    p.add_argument("--compile", action="store_true",
                   help="train with the torch.compile'd update kernel (~3x faster; the same maths, rounded differently "
                        "in the last bits, so its records say update: compiled)")
    args = parser.parse_args(argv)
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
        seconds = train_settings(names, args.profile, args.out, args.seed, args.workers, not args.no_progress,
                                 args.variant, args.world, args.compile)
        for name, s in seconds.items():
            print(f"{name}: {s:.1f} s")
        if args.sensitivity:
            learners = [n for n in names if settings_for(args.world)[n].learner]
            for variant in VARIANTS:
                profile = SENSITIVITY_PROFILE[args.profile]
                seconds = train_settings(learners, profile, args.out, args.seed, args.workers, not args.no_progress,
                                         variant, args.world, args.compile)
                for name, s in seconds.items():
                    print(f"{name} [{variant}, {profile}]: {s:.1f} s")
        return 0
    except (ValueError, RecordError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
