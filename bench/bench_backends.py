"""A sweep's wall time on the two backends, back to back on the same machine, and whether their records agree.

Usage (from the repository root)::

    .venv/bin/python bench/bench_backends.py [--profile quick] [--world drive_50mN] [--workers 2] [--chunk-runs N]

Runs ``python -m famula_lib sweep`` twice with the same arguments, once with ``--backend local`` (a process pool) and
once with ``--backend dask`` (a LocalCluster), each into its own fresh results and checkpoint folders under
``--scratch`` (nothing in ``results/`` is touched), then prints each one's wall time, the per-task times from its
log, and whether every setting's ``records.npz`` is bit-identical between the two. The default, the quick profile
(8 settings x 5 runs x 10 episodes x 1500 steps), takes about 10 minutes per backend on 2 idle cores; what a backend
adds is the same per task whatever the task's length, so the full protocol's wall time follows from these figures
and its per-task times (README, "Measured, and projected"). On a shared machine, run it when nothing else trains.
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
TASK_LINE = re.compile(r" done (\S+) ([0-9.]+) s on ")


def run_sweep(backend: str, args: argparse.Namespace, scratch: Path) -> tuple[float, dict[str, float], Path]:
    """One sweep into ``scratch/<backend>``: (wall seconds, {task: seconds}, results folder)."""
    out, ckpt, log = scratch / backend / "results", scratch / backend / "checkpoints", scratch / backend / "sweep.log"
    shutil.rmtree(scratch / backend, ignore_errors=True)
    cmd = [sys.executable, "-m", "famula_lib", "sweep", "--profile", args.profile, "--world", args.world,
           "--backend", backend, "--workers", str(args.workers), "--out", str(out), "--checkpoint-dir", str(ckpt),
           "--log", str(log), "--no-progress"]
    if args.chunk_runs:
        cmd += ["--chunk-runs", str(args.chunk_runs)]
    if args.compile:
        cmd.append("--compile")
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    print("$", " ".join(cmd[1:]), flush=True)
    t0 = time.perf_counter()
    subprocess.run(cmd, cwd=ROOT, env=env, check=True)
    wall = time.perf_counter() - t0
    tasks = {m.group(1): float(m.group(2)) for m in TASK_LINE.finditer(log.read_text())}
    return wall, tasks, out


def records_agree(a: Path, b: Path) -> tuple[int, list[str]]:
    """(settings compared, the settings whose records.npz differ in any array) between two results folders."""
    found_a = {p.relative_to(a) for p in a.rglob("records.npz") if "chunks" not in p.parts}
    found_b = {p.relative_to(b) for p in b.rglob("records.npz") if "chunks" not in p.parts}
    differ = sorted(str(p.parent) for p in found_a ^ found_b)
    for rel in sorted(found_a & found_b):
        with np.load(a / rel) as x, np.load(b / rel) as y:
            if set(x.files) != set(y.files) or any(not np.array_equal(x[k], y[k], equal_nan=True) for k in x.files):
                differ.append(str(rel.parent))
    return len(found_a | found_b), differ


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--profile", default="quick")
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--chunk-runs", type=int, default=None)
    parser.add_argument("--compile", action="store_true", help="the torch.compile'd update, as Table I's sweep")
    parser.add_argument("--scratch", type=Path, default=ROOT / "build" / "bench_backends")
    args = parser.parse_args()
    print(f"{platform.node()}: {os.cpu_count()} cores, Python {platform.python_version()}; profile {args.profile}, "
          f"world {args.world}, {args.workers} workers, chunk runs {args.chunk_runs or 'all'}", flush=True)
    results = {backend: run_sweep(backend, args, args.scratch) for backend in ("local", "dask")}
    print("\n| backend | wall time | tasks | sum of task times | longest task |\n|---|---|---|---|---|")
    for backend, (wall, tasks, _) in results.items():
        times = list(tasks.values()) or [float("nan")]
        print(f"| {backend} | {wall:.0f} s | {len(tasks)} | {sum(times):.0f} s | {max(times):.0f} s |")
    n, differ = records_agree(results["local"][2], results["dask"][2])
    print(f"\nrecords: {n} settings compared; " + ("all bit-identical" if not differ else f"DIFFER: {differ}"))
    if differ:
        sys.exit(1)


if __name__ == "__main__":
    main()
