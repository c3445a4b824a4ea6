"""Sweeps, part 1: a sweep's tasks -- a task is (world, setting, profile, seed, a chunk of run ids); :func:`plan_sweep`
plans them, :func:`run_task` trains a task's chunk with its own checkpoints and writes the chunk's records. A
setting's finished chunks are merged into its ordinary record by :mod:`famula_lib.experiments.runs.sweep_merge`; the
backends that run tasks are in :mod:`famula_lib.experiments.runs.sweep_backends`, driven by
:mod:`famula_lib.experiments.runs.sweep`."""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch

from famula_lib.checks import check_int
from famula_lib.experiments.registry.settings import Setting, get_protocol, settings_for
from famula_lib.experiments.registry.spec import RunSpec, registered_spec
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.records import (
    CHECKPOINT_DIR,
    RecordError,
    check_behaviour,
    random_checkpoint_episodes,
    random_policy_records,
    record_identity,
    setting_dir,
    write_record,
)
from famula_lib.experiments.runs.training_path import REPO_ROOT, check_identity, record_meta, train_resumably

__all__ = ["EnvironmentMismatch", "Task", "check_chunk", "check_environment", "chunk_checkpoint_dir", "chunk_dir",
           "chunk_name", "optional_path", "plan_sweep", "run_task", "utc_stamp"]


# --------------------------------------------------------------------------------------------------- tasks
@dataclass(frozen=True)
class Task:
    """One unit of a sweep: the runs ``run_ids`` (consecutive) of one setting, in one world, profile and seed.

    ``spec`` is the run specification its worker trains (:class:`RunSpec`: the world, task, whole learner config,
    protocol and seed), built once from the names (``setting``, ``variant``, ``world``, ``profile``, ``seed``) where
    it is not given; a given one must agree with them.

    ``out`` and ``checkpoint_dir`` are absolute paths (``None``: ``results/`` and ``build/checkpoints``) that every
    worker must see. ``pause_file`` is a test hook: after each episode's checkpoint the task waits (up to a minute)
    while that file exists, having written its process id to ``<pause_file>.pid``.
    """

    setting: str
    world: str
    profile: str
    seed: int
    run_ids: tuple[int, ...]
    variant: str = "faithful"
    out: str | None = None
    checkpoint_dir: str | None = None
    compile: bool = False
    pause_file: str | None = None
    spec: RunSpec | None = None

    def __post_init__(self) -> None:
        ids = tuple(int(r) for r in self.run_ids)
        if not ids or min(ids) < 0 or list(ids) != list(range(ids[0], ids[0] + len(ids))):
            raise ValueError(f"a task's run ids must be consecutive integers >= 0, got {self.run_ids}")
        object.__setattr__(self, "run_ids", ids)
        if self.spec is None:
            object.__setattr__(self, "spec", registered_spec(self.setting, self.profile, self.world, self.seed,
                                                             self.variant))
        named = (self.setting, self.variant, self.world, self.profile, self.seed)
        if (self.spec.setting, self.spec.variant, self.spec.world, self.spec.profile, self.spec.seed) != named:
            raise ValueError(f"a task's spec ({self.spec.name} in {self.spec.world}, {self.spec.profile}, seed "
                             f"{self.spec.seed}) is not the run its names give {named}")

    @property
    def chunk(self) -> str:
        return chunk_name(self.run_ids)

    def resolve(self) -> Setting:
        """The :class:`Setting` of the task's spec: its record's identity and folder."""
        return self.spec.to_setting()

    @property
    def label(self) -> str:
        seed = f"/seed{self.seed}" if self.seed else ""
        return f"{self.world}/{self.profile}/{self.resolve().name}{seed}/{self.chunk}"

    def folder(self) -> Path:
        return chunk_dir(self.resolve(), self.profile, optional_path(self.out), self.world, self.run_ids)

    def checkpoint(self) -> Path:
        seed = f"__seed{self.seed}" if self.seed else ""
        folder = chunk_checkpoint_dir(self.profile, self.world, optional_path(self.checkpoint_dir))
        return folder / f"{self.resolve().name}{seed}__{self.chunk}.pt"

    def final_checkpoint(self) -> Path:
        """Where a finished chunk's last checkpoint is kept (the trained networks, for
        :mod:`famula_lib.experiments.runs.agents`); not a record, never read by a resumed sweep."""
        ckpt = self.checkpoint()
        return ckpt.with_name(ckpt.stem + ".final.pt")


def chunk_checkpoint_dir(profile: str, world: str = "plausible", checkpoint_dir: Path | None = None) -> Path:
    """The folder of a sweep's chunk checkpoints (and of the finished chunks' ``.final.pt``) of a profile and world."""
    root = checkpoint_dir or CHECKPOINT_DIR
    folder = root / profile if world == "plausible" else root / profile / world
    return folder / "chunks"


def optional_path(p: str | Path | None) -> Path | None:
    """``p`` as a Path (a task carries its folders as strings, to travel to a dask worker), or None."""
    return None if p is None else Path(p)


def chunk_name(run_ids: Sequence[int]) -> str:
    return f"runs_{run_ids[0]:03d}-{run_ids[-1]:03d}"


def chunk_dir(setting: Setting, profile: str, out: Path | None, world: str, run_ids: Sequence[int]) -> Path:
    """``<setting folder>/chunks/runs_AAA-BBB`` (first and last run id, inclusive)."""
    return setting_dir(setting, profile, out, world) / "chunks" / chunk_name(run_ids)


def plan_sweep(profile: str, settings: Sequence[str] | None = None, world: str = "plausible", seed: int = 0,
               chunk_runs: int | None = None, out: Path | None = None, checkpoint_dir: Path | None = None,
               variant: str = "faithful", compile: bool = False, dqn_changes: dict | None = None) -> list[Task]:
    """Every task of a sweep (finished ones included: :func:`run_sweep` skips them), checking every name first.
    Each setting's spec is built once (:func:`~famula_lib.experiments.registry.spec.registered_spec`: the setting,
    ``variant``'s transform, then ``dqn_changes``, the command line's learner flags) and travels in its tasks.
    ``chunk_runs``: runs per task (default: all runs of a setting in one task). A setting that already holds finished
    chunks (e.g. committed by an earlier sweep with another ``--chunk-runs``) keeps them: only its missing runs are
    planned, cut at the finished chunks' edges, so the merge finds every run once; finished chunks trained on
    another update path than ``compile`` asks are refused here, before anything trains (the merge would refuse
    them after)."""
    get_world(world)
    protocol = get_protocol(profile)
    names = list(settings) if settings else list(settings_for(world))
    check_int(seed, "seed", 0)
    specs = [registered_spec(name, profile, world, seed, variant, **(dqn_changes or {})) for name in names]
    k = protocol.runs if chunk_runs is None else chunk_runs
    check_int(k, "--chunk-runs", 1)
    out_s = None if out is None else str(Path(out).resolve())
    ckpt_s = None if checkpoint_dir is None else str(Path(checkpoint_dir).resolve())
    tasks = []
    for name, spec in zip(names, specs):
        done = _finished_chunks(spec.to_setting(), profile, out, world, compile)
        for run_ids in _chunk_plan(protocol.runs, k, done):
            tasks.append(Task(name, world, profile, seed, run_ids, spec.variant, out_s, ckpt_s, compile, spec=spec))
    return tasks


def _finished_chunks(setting: Setting, profile: str, out: Path | None, world: str, compile: bool
                     ) -> list[tuple[int, ...]]:
    """The run ids of every finished chunk of a setting (its ``chunks/*/meta.json``); a ValueError where one was
    trained on another update path than ``compile`` gives."""
    found = []
    for meta_path in sorted((setting_dir(setting, profile, out, world) / "chunks").glob("*/meta.json")):
        try:
            meta = json.loads(meta_path.read_text())
        except (OSError, ValueError) as error:
            raise RecordError(f"corrupt chunk {meta_path.parent}: {error}") from error
        update = meta.get("update")
        if update is not None and (update == "compiled") != compile:
            raise ValueError(f"the finished chunk {meta_path.parent} was trained with the {update} update: sweep "
                             f"{'with' if update == 'compiled' else 'without'} --compile, or move it away")
        found.append(tuple(meta["run_ids"]))
    return found


def _chunk_plan(runs: int, k: int, done: Sequence[Sequence[int]]) -> list[tuple[int, ...]]:
    """Chunks of at most ``k`` consecutive run ids covering ``range(runs)``: the finished ones (``done``) as they
    are, the rest cut into pieces of ``k`` within each gap between them."""
    covered = {r for chunk in done for r in chunk}
    plan = [tuple(c) for c in done]
    gap: list[int] = []
    for r in [*range(runs), None]:
        if r is not None and r not in covered:
            gap.append(r)
            continue
        plan += [tuple(gap[i:i + k]) for i in range(0, len(gap), k)]
        gap = []
    return sorted(plan)


# --------------------------------------------------------------------------------------------------- one task
def _pause(task: Task) -> None:
    if task.pause_file is None:
        return
    flag = Path(task.pause_file)
    if flag.exists():
        Path(f"{flag}.pid").write_text(str(os.getpid()))
        deadline = time.monotonic() + 60.0
        while flag.exists() and time.monotonic() < deadline:
            time.sleep(0.05)


def _random_chunk(task: Task, setting: Setting, protocol, identity: dict) -> tuple[dict, dict, int]:
    """The random baseline for the task's runs, resumable from its checkpoint after every episode (removed once the
    chunk's records are written: there are no networks to keep)."""
    ckpt = task.checkpoint()
    resumed = random_checkpoint_episodes(ckpt)
    arrays = random_policy_records(setting, protocol, task.seed, task.run_ids, task.world,
                                   progress=lambda e, scores: _pause(task), checkpoint=ckpt, identity=identity)
    ckpt.unlink(missing_ok=True)
    return arrays, {}, resumed


def _train_chunk(task: Task, setting: Setting, protocol, identity: dict) -> tuple[dict, dict, int]:
    """The learners of the task's runs, resumable from its checkpoint after every episode (kept, once the chunk's
    records are written, as its ``.final.pt``: the trained networks)."""
    def pause(trainer, record) -> None:
        if record is not None:  # after each episode's checkpoint
            _pause(task)

    T = protocol.steps_per_episode
    trained = train_resumably(task.spec.dqn, [task.spec.env_factory()] * len(task.run_ids),
                              task.run_ids, task.seed, T, protocol.episodes, task.checkpoint(),
                              {**identity, "run_ids": list(task.run_ids)}, task.compile, pause, "chunk")
    return trained.arrays, trained.meta, trained.resumed_from


class EnvironmentMismatch(RuntimeError):
    """A worker's installed environment is not the one its checkout's ``environment.lock`` describes."""


def check_environment(root: Path | None = None, prefix: Path | None = None) -> str:
    """Refuse to work in an environment other than the lock's: ``make setup`` writes the lock's sha256 into the
    venv's stamp (``<venv>/.stamp``); a worker compares it with the lock of its checkout. Returns the hash."""
    root = root if root is not None else REPO_ROOT
    stamp = (prefix if prefix is not None else Path(sys.prefix)) / ".stamp"
    lock = hashlib.sha256((root / "environment.lock").read_bytes()).hexdigest()
    installed = stamp.read_text().split()[0] if stamp.exists() and stamp.read_text().strip() else None
    if installed != lock:
        raise EnvironmentMismatch(
            f"this worker's environment ({stamp}: {installed or 'no hash'}) is not the one environment.lock of "
            f"{root} describes ({lock[:12]}...): run `make setup` on this machine, then start the worker again")
    return lock


def run_task(task: Task) -> dict:
    """Train one chunk (or find it done) and write its records; returns what happened (``skipped``, ``seconds``,
    ``resumed_from_episode``, ``host``, ``pid``). Runs in a worker: one torch thread, in the lock's environment."""
    check_environment()
    torch.set_num_threads(1)
    setting, protocol = task.resolve(), get_protocol(task.profile)
    identity = record_identity(setting, protocol, task.seed, task.world)
    folder = task.folder()
    info = {"task": task.label, "host": socket.gethostname(), "pid": os.getpid()}
    if (folder / "meta.json").exists():
        check_chunk(folder, identity, task.run_ids, check_code=False)
        return {**info, "skipped": True, "seconds": 0.0, "resumed_from_episode": None}
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / "attempts.log", "a") as log:
        log.write(f"{utc_stamp()} start host={info['host']} pid={info['pid']}\n")
    start = time.perf_counter()
    if setting.learner:
        arrays, extra, resumed = _train_chunk(task, setting, protocol, identity)
    else:
        arrays, extra, resumed = _random_chunk(task, setting, protocol, identity)
    wall = time.perf_counter() - start
    write_record(folder, arrays, record_meta({**identity, "run_ids": list(task.run_ids), "chunk": task.chunk}, wall,
                                             task.world, host=info["host"], spec=task.spec.to_json(), **extra))
    ckpt = task.checkpoint()
    try:  # the chunk's records supersede its checkpoint; the trained networks are kept beside it
        ckpt.replace(task.final_checkpoint())
    except FileNotFoundError:  # none (a random-policy chunk), or another process of the same task moved it first
        pass
    return {**info, "skipped": False, "seconds": wall, "resumed_from_episode": resumed}


def utc_stamp() -> str:
    """Now, in UTC, as the sweep's logs write it (``2026-12-22T12:00:00Z``)."""
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


# --------------------------------------------------------------------------------------------------- a finished chunk
def check_chunk(folder: Path, identity: dict, run_ids: Sequence[int] | None, check_code: bool = True) -> dict:
    """The meta of the finished chunk in ``folder``, checked: its identity is ``identity``, it holds the runs
    ``run_ids`` (any where None) and, with ``check_code``, its behaviour fingerprint matches the code that runs now;
    a chunk that is not so raises (what differs, named)."""
    meta_path = folder / "meta.json"
    try:
        meta = json.loads(meta_path.read_text())
    except (OSError, ValueError) as error:
        raise RecordError(f"corrupt chunk {folder}: {error}") from error
    check_identity(meta_path, meta, identity)
    if run_ids is not None and meta.get("run_ids") != list(run_ids):
        raise RecordError(f"chunk {folder} holds runs {meta.get('run_ids')}, its name says {list(run_ids)}")
    if check_code:
        check_behaviour(meta_path, meta)
    return meta

