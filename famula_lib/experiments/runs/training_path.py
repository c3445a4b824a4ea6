"""One way to train and record: :func:`train_resumably` trains any batch of runs that share the learner's config --
one setting's runs (:func:`~famula_lib.experiments.runs.records.run_setting`), a sweep's chunk of them
(:mod:`famula_lib.experiments.runs.sweep_tasks`), the tasks of a group (:mod:`famula_lib.experiments.runs.groups`) --
from its checkpoint, checkpointing after every episode; :func:`record_meta` stamps the meta of the record each of
them writes.

Below them, what they share: checkpoints written atomically and resumed only for their identity, a trainer's records
stacked into arrays, the update path, the git stamp (:func:`code_version`) and :class:`RecordError`.
:mod:`famula_lib.experiments.runs.records` (the records on disk) imports all of it from here and names it too.

The trainer knows no clock: it is handed the clock table's factories and its recorder
(:class:`famula_lib.world.recording.ClockRecorder`), whose readings (the score, the visits, the entropy near and far
from the hands) are what a record holds besides the learner's own arrays.
"""

from __future__ import annotations

import os
import subprocess
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.runs import provenance
from famula_lib.learner.training import LockstepTrainer
from famula_lib.paths import REPO_ROOT
from famula_lib.world.recording import ClockRecorder

__all__ = ["RECORD_ARRAYS", "REPO_ROOT", "RecordError", "Trained", "check_identity", "code_version", "record_meta",
           "resume_from_checkpoint", "save_checkpoint", "stack_records", "temporary_path", "train_resumably",
           "update_mode"]

RECORD_ARRAYS = ("scores", "greedy_scores", "returns", "mean_loss", "mean_entropy", "entropy_near", "entropy_far",
                 "positions")


class RecordError(RuntimeError):
    """A record or checkpoint on disk that is corrupt or was made by something else than what is asked for."""


def code_version(repo: Path | None = None) -> str:
    """The git commit of the code that runs (short hash), with ``+dirty`` when famula_lib or the notebooks differ
    from it; ``unknown`` outside a git checkout. The stamp (``git_commit``) of every record."""
    root = repo if repo is not None else REPO_ROOT
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                                check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "famula_lib", "notebooks/*.py"], cwd=root,
                               capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def record_meta(identity: dict, wall_seconds: float, world: str, **extra) -> dict:
    """A finished record's meta: its ``identity``, the wall-clock seconds of this session, ``complete``, the
    ``git_commit`` (:func:`code_version`) and ``behaviour`` (the fingerprint parts of ``world``'s records,
    :mod:`famula_lib.experiments.runs.provenance`) of the code that made it, then ``extra``."""
    return {**identity, "wall_seconds_this_session": wall_seconds, "complete": True, "git_commit": code_version(),
            "behaviour": provenance.parts_for_world(world), **extra}


@dataclass
class Trained:
    """What :func:`train_resumably` trained: ``arrays`` (runs, episodes, ...) of the whole batch, in its order; ``meta``
    for the record (``train_seconds``, ``update``); the episode it resumed from (0: none); the checkpoint it kept."""

    arrays: dict
    meta: dict
    resumed_from: int
    checkpoint: Path


def train_resumably(config, env_factories: Sequence[Callable[[], object]], run_ids: Sequence[int], seed: int,
                    steps_per_episode: int, episodes: int, checkpoint: Path | Callable[[dict | list], Path],
                    identity: dict | list, compile: bool = False,
                    progress: Callable[[object, object], None] | None = None, what: str = "setting") -> Trained:
    """Train the runs ``run_ids`` (one env factory each; a group's ids may repeat) of the learner ``config`` with
    greedy evaluation for ``episodes`` episodes in all, resumably: a checkpoint written for the same ``identity`` is
    resumed, and one is saved after every episode, so a killed run goes on to the records of an uninterrupted one.

    The checkpoint's identity is ``identity`` with the update path (``update``, :func:`update_mode`) added: to it, or
    to each of its dicts where it is a list (a group's). ``checkpoint`` is its path, or a function of that identity
    giving the path (a group's name hashes it). ``progress(trainer, record)`` is called once after resuming (``record``
    ``None``) and after each episode's checkpoint. A checkpoint of anything else is a :class:`RecordError` (``what``
    names what trains in its message)."""
    trainer = LockstepTrainer(config, seed=seed, run_ids=list(run_ids), steps_per_episode=steps_per_episode,
                              eval_greedy=True, compile=compile, env_factories=list(env_factories),
                              recorder=ClockRecorder())
    mode = update_mode(trainer.agent)  # a checkpoint resumes only the same update path
    identity = [{**i, "update": mode} for i in identity] if isinstance(identity, list) else {**identity, "update": mode}
    ckpt = checkpoint if isinstance(checkpoint, Path) else checkpoint(identity)
    resume_from_checkpoint(ckpt, identity, trainer, what)
    resumed = trainer.episode
    if progress is not None:
        progress(trainer, None)
    for record in trainer.episodes(episodes - trainer.episode):
        save_checkpoint(ckpt, identity, trainer)
        if progress is not None:
            progress(trainer, record)
    seconds = float(sum(r.seconds for r in trainer.records))
    return Trained(stack_records(trainer.records), {"train_seconds": seconds, "update": update_mode(trainer.agent)},
                   resumed, ckpt)


def check_identity(path: Path, found: dict, wanted: dict) -> None:
    """A :class:`RecordError` naming ``path`` and every key in which ``found`` (on disk) differs from ``wanted``."""
    diffs = [f"{k}: {found.get(k)!r} on disk, {v!r} asked for" for k, v in wanted.items() if found.get(k) != v]
    if diffs:
        raise RecordError(
            f"{path} was made by something else than what is asked for ({'; '.join(diffs)}). It is left untouched: "
            f"move it away to recompute, or choose another --out directory."
        )


def resume_from_checkpoint(ckpt: Path, identity: dict | list, trainer, what: str = "setting") -> None:
    """Load ``ckpt`` into ``trainer`` if it exists and was written for ``identity``: a checkpoint of anything else is a
    :class:`RecordError` naming it, and a corrupt one too (never silently restarted or overwritten)."""
    try:
        state = torch.load(ckpt, weights_only=False)
    except FileNotFoundError:  # none yet, or another process finished the setting and removed it a moment ago
        return
    except Exception as error:
        raise RecordError(f"corrupt checkpoint {ckpt}: {error}; move it away to start the {what} afresh") from error
    if isinstance(identity, dict):
        check_identity(ckpt, state.get("identity") or {}, identity)
    else:
        check_identity(ckpt, {"tasks": state.get("identity")}, {"tasks": identity})
    trainer.load_state_dict(state["trainer"])


def save_checkpoint(ckpt: Path, identity: dict | list, trainer) -> None:
    """Write the trainer's state atomically (a temporary file of this process's own, then a rename: a kill during the
    save leaves the previous checkpoint)."""
    ckpt.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(ckpt)
    torch.save({"identity": identity, "trainer": trainer.state_dict()}, tmp)
    tmp.replace(ckpt)


def temporary_path(path: Path) -> Path:
    """A sibling of ``path`` that no other process (and no other call in this one) writes: write there, then
    ``tmp.replace(path)``. The suffix stays last, so ``np.savez`` adds nothing to the name."""
    return path.with_name(f"{path.stem}.{os.getpid()}-{uuid.uuid4().hex[:6]}.tmp{path.suffix}")


def stack_records(records, rows: slice = slice(None)) -> dict:
    """The trainer's per-episode records as arrays ``(runs, episodes, ...)``, for the runs ``rows`` of the batch."""
    arrays = {}
    per_record = [r.arrays() for r in records]
    for name in RECORD_ARRAYS:
        values = [a.get(name) for a in per_record]
        if all(v is not None for v in values):
            arrays[name] = np.stack([np.asarray(v)[rows] for v in values], axis=1)
    return arrays


def update_mode(agent) -> str:
    """``compiled`` (torch.compile'd update kernel) or ``eager``: the same maths, rounded differently in the last
    bits (Q-values agree to ~1e-6 after hundreds of updates), so a run is bit-reproducible only on the same path. A
    record names its path; a checkpoint resumes only on the path that wrote it."""
    return "compiled" if getattr(agent, "compiled", False) else "eager"
