"""Sweeps as tasks: every (world, setting, profile, seed, chunk of run ids) trained as one task, on a local process
pool or a Dask cluster (a :class:`distributed.LocalCluster`, an existing scheduler, or SLURM through dask-jobqueue).

    python -m famula_lib sweep --profile quick --chunk-runs 2 --backend local --workers 2
    python -m famula_lib sweep --profile full --backend dask --workers 8
    python -m famula_lib sweep --profile full --backend dask --scheduler tcp://127.0.0.1:8786
    python -m famula_lib sweep --profile full --backend slurm --workers 16 --print-job-script

**A task** trains its chunk of runs in lock-step (``LockstepTrainer(run_ids=...)``: run r of a batch equals run r
alone, so the chunking changes no score), checkpoints atomically after every episode under ``build/checkpoints`` (a
task that is killed, or whose worker dies, resumes from its last episode) and writes its records atomically to
``<setting folder>/chunks/runs_AAA-BBB/`` (``records.npz`` and ``meta.json``: the setting's identity, as
:mod:`famula_lib.experiments.runs.records` writes it, plus the chunk's run ids, the behaviour fingerprint and the git commit
of the code that ran it). A chunk whose ``meta.json`` exists is done and is skipped.

**Merging.** When every chunk of a setting is done, the driver merges them into the setting's ordinary record
(``records.npz`` + ``meta.json``, read by :func:`~famula_lib.experiments.runs.records.load_records`), refusing gaps,
overlaps, and any chunk made by another setting, protocol, seed, world or code (a :class:`RecordError` naming it). The
merged record lists its chunks; the chunk folders are then removed.

**Faults.** A task that raises is retried ``retries`` times (default 2) and then reported with its error while the
other tasks go on; a worker that dies is replaced (Dask's nanny), and its task reruns from its last checkpoint.

**Progress.** One tqdm bar over the sweep's tasks (done / total, ETA) and one line per task in a log file
(``build/sweeps/sweep.log`` by default); each chunk folder also keeps ``attempts.log``, one line per try.

Workers must see the same results and checkpoint directories as the driver (a shared file system) and the same
code. A Dask scheduler runs whatever pickled code it is sent: the clusters made here listen on 127.0.0.1 only (their
dashboard too, on a free port); see ``docs/more_than_one_machine.md`` before opening one to a network.
"""

from __future__ import annotations

import os
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from famula_lib.experiments.registry.settings import get_protocol
from famula_lib.experiments.runs.records import (
    CHECKPOINT_DIR,
    REPO_ROOT,
    RESULTS_DIR,
    RecordError,
    load_records,
    record_identity,
    setting_dir,
)
from famula_lib.experiments.runs.sweep_backends import (
    check_backend,
    dask_client,
    local_cluster,
    run_dask,
    run_local,
    slurm_cluster,
)
from famula_lib.experiments.runs.sweep_merge import merge_setting
from famula_lib.experiments.runs.sweep_tasks import Task, check_chunk, optional_path, run_task, utc_stamp

__all__ = ["DEFAULT_RETRIES", "SWEEP_LOG", "SweepResult", "check_writable", "run_sweep"]

DEFAULT_RETRIES = 2
SWEEP_LOG = REPO_ROOT / "build" / "sweeps" / "sweep.log"


def check_writable(*folders: Path) -> None:
    """Each folder exists or can be made, and a file can be written in it (else a ValueError naming it)."""
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            probe = folder / f".sweep-probe-{os.getpid()}-{uuid.uuid4().hex[:6]}"
            probe.write_text("")
            probe.unlink()
        except OSError as error:
            raise ValueError(f"cannot write in {folder}: {error}") from None


@dataclass
class SweepResult:
    """What a sweep did: per task label its outcome (``run_task``'s dict) or error, and the settings merged."""

    done: dict[str, dict] = field(default_factory=dict)
    failed: dict[str, str] = field(default_factory=dict)
    merged: list[str] = field(default_factory=list)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed


class _Driver:
    """The driver's bookkeeping: progress bar, log file, merging a setting once all its chunks are done."""

    def __init__(self, tasks: list[Task], pending: list[Task], log: Path, progress: bool, result: SweepResult):
        self.tasks, self.result, self.log = tasks, result, log
        self.left: dict[tuple, set[str]] = {}
        for t in pending:
            self.left.setdefault(_setting_key(t), set()).add(t.chunk)
        self.bar = None
        if progress:
            from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

            self.bar = tqdm(total=len(tasks), initial=len(tasks) - len(pending), unit="task",
                            desc=f"sweep [{tasks[0].profile}]" if tasks else "sweep")

    def write(self, line: str) -> None:
        with open(self.log, "a") as f:
            f.write(f"{utc_stamp()} {line}\n")

    def done(self, task: Task, info: dict) -> None:
        self.result.done[task.label] = info
        resumed = info.get("resumed_from_episode")
        self.write(f"done {task.label} {info.get('seconds', 0.0):.1f} s on {info.get('host')} pid {info.get('pid')}"
                   + (f", resumed at episode {resumed}" if resumed else ""))
        if self.bar is not None:
            self.bar.update(1)
        key = _setting_key(task)
        self.left[key].discard(task.chunk)
        if not self.left[key]:
            self.merge(task)

    def failed(self, task: Task, error: BaseException | str) -> None:
        text = error if isinstance(error, str) else f"{type(error).__name__}: {error}"
        self.result.failed[task.label] = text
        self.write(f"FAILED {task.label}: {text}")
        if self.bar is not None:
            self.bar.update(1)

    def merge(self, task: Task) -> None:
        label = f"{task.world}/{task.profile}/{task.resolve().name}"
        try:
            merge_setting(task.spec, out=optional_path(task.out))
        except RecordError as error:
            self.result.failed[label] = f"merge: {error}"
            self.write(f"FAILED merge {label}: {error}")
            return
        self.result.merged.append(label)
        self.write(f"merged {label}")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _setting_key(t: Task) -> tuple:
    return (t.setting, t.variant, t.world, t.profile, t.seed, t.out)


def run_sweep(tasks: Sequence[Task], backend: str = "local", workers: int = 1, scheduler: str | None = None,
              retries: int = DEFAULT_RETRIES, progress: bool = True, log: Path | None = None, client=None,
              slurm: dict | None = None, task_fn: Callable = run_task) -> SweepResult:
    """Run every task not yet done (on ``client``'s cluster if given, whatever ``backend`` says; else ``backend``
    local: a process pool of ``workers``, in this process if 1; dask: a LocalCluster of ``workers``, or the scheduler
    at ``scheduler``; slurm: ``workers`` SLURM jobs),
    merging each setting once its chunks are done. Checks its input first; returns a :class:`SweepResult` (a task
    that failed ``retries`` + 1 times is in ``failed`` with its error; the others are done)."""
    start = time.perf_counter()
    check_backend(backend, workers)
    if scheduler is not None and backend != "dask":
        raise ValueError("--scheduler needs --backend dask")
    if isinstance(retries, bool) or not isinstance(retries, int) or retries < 0:
        raise ValueError(f"retries must be an integer >= 0, got {retries!r}")
    tasks = list(dict.fromkeys(tasks))  # a task named twice (e.g. the faithful variant of --sensitivity) runs once
    log = Path(log) if log is not None else SWEEP_LOG
    roots = {optional_path(t.out) or RESULTS_DIR for t in tasks} | {optional_path(t.checkpoint_dir) or CHECKPOINT_DIR for t in tasks}
    check_writable(*sorted(roots), log.parent)
    result = SweepResult()
    pending, to_merge = [], {}
    for t in tasks:  # what is done already: finished settings, finished chunks (checked against what is asked)
        setting = t.resolve()
        if (setting_dir(setting, t.profile, optional_path(t.out), t.world) / "meta.json").exists():
            load_records(t.spec, out=optional_path(t.out), check_code=True)  # a stale record is reported, never built on
            continue
        if (t.folder() / "meta.json").exists():
            check_chunk(t.folder(), record_identity(setting, get_protocol(t.profile), t.seed, t.world), t.run_ids)
            to_merge.setdefault(_setting_key(t), t)
        else:
            pending.append(t)
    if scheduler is not None and client is None:
        client = dask_client(scheduler)
    driver = _Driver(tasks, pending, log, progress, result)
    driver.write(f"sweep of {len(tasks)} tasks ({len(pending)} to run) on backend {backend}"
                 + (f" at {scheduler}" if scheduler else f", {workers} workers"))
    try:
        for key, t in to_merge.items():  # settings whose chunks were all done before this sweep
            if key not in driver.left:
                driver.merge(t)
        if pending:
            if client is not None:  # an existing cluster (--scheduler, or a client handed in)
                run_dask(pending, client, retries, driver, task_fn)
            elif backend == "local":
                run_local(pending, workers, retries, driver, task_fn)
            elif backend == "dask":
                from distributed import Client  # lazy: dask (1.4 s), for the dask backend only

                with local_cluster(workers) as cluster, Client(cluster) as own:
                    run_dask(pending, own, retries, driver, task_fn)
            else:
                from distributed import Client  # lazy: dask (1.4 s), for the dask backend only

                with slurm_cluster(**(slurm or {})) as cluster, Client(cluster) as own:
                    cluster.scale(jobs=workers)
                    run_dask(pending, own, retries, driver, task_fn)
    finally:
        driver.close()
        if scheduler is not None and client is not None:
            client.close()
    result.seconds = time.perf_counter() - start
    driver.write(f"sweep ended after {result.seconds:.1f} s: {len(result.done)} tasks done, "
                 f"{len(result.failed)} failed, {len(result.merged)} settings merged")
    return result
