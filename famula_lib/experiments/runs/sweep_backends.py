"""Sweeps, part 3: the backends that run a sweep's tasks -- a local process pool (or this process, with one worker),
a Dask cluster (a :class:`distributed.LocalCluster`, or an existing scheduler) or SLURM through dask-jobqueue. Each
reports every task done or failed to the sweep's driver (:func:`famula_lib.experiments.runs.sweep.run_sweep`).

A task that raises is retried ``retries`` times and then reported with its error while the other tasks go on; a
worker process that dies is replaced (a new process pool, or Dask's nanny), and its task reruns from its last
checkpoint. The clusters made here listen on 127.0.0.1 only (their dashboard too, on a free port); see
``docs/more_than_one_machine.md`` before opening one to a network.
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import sys
import uuid
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Protocol

import torch

from famula_lib.experiments.runs.sweep_tasks import Task
from famula_lib.experiments.runs.training_path import REPO_ROOT

__all__ = ["BACKENDS", "SCHEDULER_TIMEOUT_S", "check_backend", "dask_client", "local_cluster", "run_dask", "run_local",
           "slurm_cluster"]

BACKENDS = ("local", "dask", "slurm")
SCHEDULER_TIMEOUT_S = 5.0


def check_backend(backend: str, workers: int) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid backends are {', '.join(BACKENDS)}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")


def dask_client(scheduler: str, timeout: float | None = None):
    """A client of an existing Dask scheduler; an unreachable one is a ValueError after ``timeout`` seconds (default
    ``SCHEDULER_TIMEOUT_S``, read at the call)."""
    from distributed import Client  # lazy: dask (1.4 s), for the dask backend only

    timeout = SCHEDULER_TIMEOUT_S if timeout is None else timeout
    try:
        return Client(scheduler, timeout=timeout)
    except (OSError, TimeoutError) as error:
        raise ValueError(f"cannot reach the Dask scheduler at {scheduler!r} within {timeout:g} s: {error}") from None


def local_cluster(workers: int):
    """``workers`` single-threaded worker processes on this machine; scheduler, workers and the scheduler's HTTP
    server (its dashboard, on a free port) listen on 127.0.0.1 only."""
    from distributed import LocalCluster  # lazy: dask (1.4 s), for the dask backend only

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                        dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)


def slurm_cluster(listen: str = "127.0.0.1", walltime: str = "04:00:00", memory: str = "2GB",
                  queue: str | None = None, account: str | None = None, log_directory: Path | None = None):
    """A dask-jobqueue ``SLURMCluster`` whose jobs each run one single-threaded worker in this checkout (same Python,
    same code, ``OMP_NUM_THREADS=1``). The scheduler listens on ``listen``: 127.0.0.1 by default, which compute
    nodes cannot reach -- give an interface address to use it for real (see docs/more_than_one_machine.md); its HTTP
    server (dashboard) stays on 127.0.0.1 whatever ``listen`` is."""
    from dask_jobqueue import SLURMCluster  # lazy: dask (1.4 s), for the dask backend only

    return SLURMCluster(cores=1, processes=1, memory=memory, walltime=walltime, queue=queue, account=account,
                        python=sys.executable, job_name="famula-sweep",
                        scheduler_options={"host": listen, "dashboard_address": "127.0.0.1:0"},
                        job_script_prologue=[f"cd {REPO_ROOT}", "export OMP_NUM_THREADS=1"],
                        log_directory=str(log_directory) if log_directory else None, silence_logs=logging.ERROR)


class Driver(Protocol):
    """What a backend reports to: the sweep's driver (``run_sweep``'s bookkeeping), told of every task's outcome."""

    def write(self, line: str) -> None: ...

    def done(self, task: Task, info: dict) -> None: ...

    def failed(self, task: Task, error: BaseException | str) -> None: ...


def _init_worker() -> None:
    os.environ["OMP_NUM_THREADS"] = "1"

    torch.set_num_threads(1)


def run_local(pending: list[Task], workers: int, retries: int, driver: Driver, fn: Callable) -> None:
    """Run ``fn`` on each pending task in ``workers`` local processes (in this one where 1), each retried up to
    ``retries`` times, ``driver`` told of every start, end and failure."""
    if workers == 1:  # in this process, one task after another
        for task in pending:
            for attempt in range(retries + 1):
                try:
                    info = fn(task)
                except Exception as error:  # noqa: BLE001 -- reported with the task, the others go on
                    if attempt == retries:
                        driver.failed(task, error)
                else:
                    driver.done(task, info)
                    break
        return

    tries = {t.label: 0 for t in pending}
    todo, breaks = list(pending), 0
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    while todo:
        with ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_worker) as pool:
            futures = {pool.submit(fn, t): t for t in todo}
            todo, broken = [], False
            while futures:
                finished, _ = wait(futures, return_when=FIRST_COMPLETED)
                for future in finished:
                    task = futures.pop(future)
                    try:
                        info = future.result()
                    except BrokenProcessPool:  # a worker process died: the task reruns in a new pool
                        broken = True
                        todo.append(task)
                    except Exception as error:  # noqa: BLE001 -- reported with the task, the others go on
                        tries[task.label] += 1
                        if tries[task.label] > retries:
                            driver.failed(task, error)
                        elif broken:
                            todo.append(task)
                        else:
                            try:
                                futures[pool.submit(fn, task)] = task
                            except (BrokenProcessPool, RuntimeError):
                                broken = True
                                todo.append(task)
                    else:
                        driver.done(task, info)
        if broken:
            breaks += 1
            driver.write(f"a worker process died ({breaks} time(s)); rerunning {len(todo)} task(s) in a new pool")
            if breaks > retries:
                for task in todo:
                    driver.failed(task, f"worker processes died {breaks} times")
                return


def run_dask(pending: list[Task], client, retries: int, driver: Driver, fn: Callable) -> None:
    """Run ``fn`` on each pending task on the dask ``client``'s workers, each retried up to ``retries`` times,
    ``driver`` told of every start, end and failure."""
    from distributed import as_completed  # lazy: dask (1.4 s), for the dask backend only

    token = uuid.uuid4().hex[:8]
    futures = {client.submit(fn, t, key=f"famula-{t.label}-{token}", retries=retries, pure=False): t
               for t in pending}
    for future in as_completed(list(futures)):
        task = futures[future]
        if future.status == "finished":
            driver.done(task, future.result())
        else:
            try:
                error = future.exception()
            except BaseException as lost:  # noqa: BLE001 -- cancelled: the scheduler lost it
                error = lost
            driver.failed(task, error)
        future.release()
