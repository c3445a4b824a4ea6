"""Records of Section V's runs: resumable training of one setting, and its per-run, per-episode records on disk.

A record lives in ``results/<profile>/<setting>/`` (world ``plausible``) or ``results/<world>/<profile>/<setting>/``
(every other world): ``records.npz`` (arrays of shape (runs, episodes, ...)) and ``meta.json`` (its identity --
setting fingerprint, protocol, seed, world and the world's constants' fingerprint -- the git commit that made it, the
update path, and the behaviour fingerprint of the code that made it, :mod:`famula_lib.experiments.runs.provenance`).
Every record and summary the experiments write is stamped with :func:`code_version`.
"""

from __future__ import annotations

import json
import os
import subprocess
import time
import uuid
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.registry.settings import Protocol, Setting, get_protocol, get_setting

__all__ = [
    "CHECKPOINT_DIR", "RECORD_ARRAYS", "REPO_ROOT", "RESULTS_DIR", "RecordError", "SettingRecords", "code_version",
    "load_records",
    "random_checkpoint_episodes", "random_policy_records", "resume_from_checkpoint", "run_setting", "save_checkpoint",
    "setting_dir", "stack_records", "temporary_path", "update_mode", "write_record", "write_text_atomically",
]

REPO_ROOT = Path(__file__).resolve().parents[3]
RESULTS_DIR = REPO_ROOT / "results"
CHECKPOINT_DIR = REPO_ROOT / "build" / "checkpoints"
RECORD_ARRAYS = ("scores", "greedy_scores", "returns", "mean_loss", "mean_entropy", "entropy_near", "entropy_far",
                 "positions")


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


class RecordError(RuntimeError):
    """A record or checkpoint on disk that is corrupt or was made by something else than what is asked for."""


def _identity(setting: Setting, protocol: Protocol, seed: int, world: str = "plausible") -> dict:
    from famula_lib.experiments.registry.worlds import get_world

    return {"setting": setting.name, "fingerprint": setting.fingerprint(), "protocol": asdict(protocol),
            "seed": seed, "world": world, "world_fingerprint": get_world(world).fingerprint()}


def _check_behaviour(path: Path, meta: dict) -> None:
    """A record is current while the code's behaviour fingerprint (its world's part, the learner's, the trainer's)
    equals the one stored with it (:mod:`famula_lib.experiments.runs.provenance`)."""
    from famula_lib.experiments.runs.provenance import parts_for_world, parts_match

    bad = parts_match(meta.get("behaviour", {}), parts_for_world(meta.get("world", "plausible")))
    if bad:
        raise RecordError(
            f"{path} was made by code that computes something else than the code that runs now (behaviour "
            f"fingerprint parts {bad} differ; made at commit {meta.get('git_commit', '?')}). It is left untouched: "
            f"regenerate it, or read it with check_code=False to look at it as a record of that older code."
        )


def _check_identity(path: Path, found: dict, wanted: dict) -> None:
    diffs = [f"{k}: {found.get(k)!r} on disk, {v!r} asked for" for k, v in wanted.items() if found.get(k) != v]
    if diffs:
        raise RecordError(
            f"{path} was made by something else than what is asked for ({'; '.join(diffs)}). It is left untouched: "
            f"move it away to recompute, or choose another --out directory."
        )


@dataclass
class SettingRecords:
    """The per-run, per-episode records of one setting under one profile; arrays have shape (runs, episodes, ...)."""

    setting: Setting
    protocol: Protocol
    seed: int
    arrays: dict
    meta: dict

    def __getattr__(self, name: str):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)


def setting_dir(setting: Setting, profile: str, out: Path | None = None, world: str = "plausible") -> Path:
    """``results/<profile>/<setting>`` in ``plausible`` (the committed layout), ``results/<world>/<profile>/<setting>``
    in every other world."""
    root = out if out is not None else RESULTS_DIR
    return root / profile / setting.name if world == "plausible" else root / world / profile / setting.name


def load_records(setting: Setting | str, profile: str, out: Path | None = None, seed: int = 0,
                 check_code: bool = True, world: str = "plausible") -> SettingRecords:
    """Read the finished records of a setting; a missing, incomplete, corrupt or mismatched record is an error that
    names its path. ``check_code=False`` skips the behaviour-fingerprint check (reads records of older code)."""
    setting = get_setting(setting, world) if isinstance(setting, str) else setting
    protocol = get_protocol(profile)
    folder = setting_dir(setting, profile, out, world)
    meta_path, arrays_path = folder / "meta.json", folder / "records.npz"
    if not meta_path.exists() or not arrays_path.exists():
        raise RecordError(f"no finished records of setting {setting.name!r} (profile {profile!r}) in {folder}")
    try:
        meta = json.loads(meta_path.read_text())
        with np.load(arrays_path) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, KeyError) as error:
        raise RecordError(f"corrupt record {folder}: {error}") from error
    _check_identity(meta_path, meta, _identity(setting, protocol, seed, world))
    if check_code:
        _check_behaviour(meta_path, meta)
    runs, episodes = protocol.runs, protocol.episodes
    if "scores" not in arrays or arrays["scores"].shape != (runs, episodes):
        raise RecordError(f"corrupt record {arrays_path}: scores should have shape {(runs, episodes)}")
    return SettingRecords(setting, protocol, seed, arrays, meta)


def write_record(folder: Path, arrays: dict, meta: dict) -> None:
    """``records.npz`` then ``meta.json``, each written to a temporary file of this process's own and renamed: a kill
    leaves the old state or the new, ``meta.json`` (the mark of a finished record) comes last, and two processes that
    finish the same record at once (two notebooks, two users' sweeps) never share a temporary file.
    Each file is atomic, the pair is not: two writers can leave one's ``records.npz`` beside the other's
    ``meta.json``, which is harmless only because both computed the same record (training is deterministic)."""
    folder.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(folder / "records.npz")
    np.savez_compressed(tmp, **arrays)
    tmp.replace(folder / "records.npz")
    write_text_atomically(folder / "meta.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")


def temporary_path(path: Path) -> Path:
    """A sibling of ``path`` that no other process (and no other call in this one) writes: write there, then
    ``tmp.replace(path)``. The suffix stays last, so ``np.savez`` adds nothing to the name."""
    return path.with_name(f"{path.stem}.{os.getpid()}-{uuid.uuid4().hex[:6]}.tmp{path.suffix}")


def write_text_atomically(path: Path, text: str) -> None:
    """``path.write_text(text)`` through a temporary file and a rename: a reader sees the old text or the new."""
    tmp = temporary_path(path)
    tmp.write_text(text)
    tmp.replace(path)


def random_policy_records(setting: Setting, protocol: Protocol, seed: int, run_ids, world: str = "plausible",
                          progress=None, checkpoint: Path | None = None, identity: dict | None = None) -> dict:
    """The random-policy baseline for the runs ``run_ids``: each episode's start (its reset seed) and actions depend
    only on (seed, run, episode), as a learner's starts do. Arrays as the learners' records, (runs, episodes, ...).

    With ``checkpoint``, the arrays so far are saved there (atomically) after every episode and a run restarted with
    the same ``identity`` goes on from the last saved episode: the records are the same as an uninterrupted run's."""
    from famula_lib.learner.training import POSITION_BINS, env_seed, run_seed

    env = setting.make_env(world, protocol.steps_per_episode)
    run_ids = list(run_ids)
    R, E, T, B = len(run_ids), protocol.episodes, protocol.steps_per_episode, POSITION_BINS
    scores, returns = np.zeros((R, E)), np.zeros((R, E))
    positions = np.zeros((R, E, B, B), dtype=np.int64)
    identity = {**(identity or {}), "random_policy_runs": run_ids}
    start = 0
    if checkpoint is not None:
        start, saved = _load_random_checkpoint(checkpoint, identity)
        if saved is not None:
            scores[:, :start], returns[:, :start], positions[:, :start] = saved
    sx, sy = B / env.params.area_width, B / env.params.area_height
    for e in range(start, E):
        for i, r in enumerate(run_ids):
            rng = np.random.default_rng([run_seed(seed, r), e])
            env.reset(seed=env_seed(seed, r, e))
            moving = np.zeros(T, dtype=bool)
            for t, a in enumerate(rng.integers(6, size=T)):
                x, y = env.world.fingertip.position  # the state acted in, as the learners record it
                positions[i, e, min(max(int(x * sx), 0), B - 1), min(max(int(y * sy), 0), B - 1)] += 1
                _, reward, _, _, info = env.step(int(a))
                moving[t] = info["moving"]
                returns[i, e] += reward
            scores[i, e] = 100.0 * moving.mean()
        if checkpoint is not None:
            tmp = temporary_path(checkpoint.with_suffix(".npz"))
            checkpoint.parent.mkdir(parents=True, exist_ok=True)
            np.savez(tmp, episodes=e + 1, identity=json.dumps(identity, sort_keys=True), scores=scores[:, : e + 1],
                     returns=returns[:, : e + 1], positions=positions[:, : e + 1])
            tmp.replace(checkpoint)
        if progress is not None:
            progress(e, scores[:, : e + 1])
    nan = np.full((R, E), np.nan)
    return {"scores": scores, "greedy_scores": scores.copy(), "returns": returns, "mean_loss": nan,
            "mean_entropy": nan, "entropy_near": nan, "entropy_far": nan, "positions": positions}


def run_setting(setting: Setting | str, profile: str, out: Path | None = None, seed: int = 0,
                progress: bool = True, checkpoint_dir: Path | None = None, compile: bool = False,
                position: int = 0, world: str = "plausible") -> SettingRecords:
    """Train (or load) every run of a setting under a profile, resumably.

    A finished setting is loaded, not run again. An interrupted one resumes from its last episode boundary (its
    checkpoint under ``build/checkpoints``) and produces exactly the records of an uninterrupted run. Records and
    checkpoints made by another setting, protocol, seed or code version are reported with their path, never reused
    or overwritten.
    """
    setting = get_setting(setting, world) if isinstance(setting, str) else setting
    protocol = get_protocol(profile)
    folder = setting_dir(setting, profile, out, world)
    identity = _identity(setting, protocol, seed, world)
    if (folder / "meta.json").exists():
        return load_records(setting, profile, out, seed, world=world)
    chunks = sorted(p.parent.name for p in (folder / "chunks").glob("*/meta.json"))
    if chunks:  # a sweep's finished chunks: training every run here would leave them orphaned and waste their runs
        raise RecordError(f"{folder / 'chunks'} holds finished chunks of a sweep ({', '.join(chunks)}): finish the "
                          f"setting with `python -m famula_lib sweep --world {world} --profile {profile} --setting "
                          f"{setting.name.split('__')[0]}` (it trains only the missing runs, then merges)")
    ckpt_folder = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / profile
    if world != "plausible":
        ckpt_folder = ckpt_folder / world
    ckpt = ckpt_folder / f"{setting.name}__seed{seed}.pt" if seed else ckpt_folder / f"{setting.name}.pt"
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=protocol.episodes, desc=f"{setting.name} [{world}, {profile}]", unit="episode",
                   position=position,
                   leave=True)

    def report(e: int, scores: np.ndarray) -> None:
        if bar is not None:
            bar.n = e + 1
            bar.set_postfix(score=f"{scores.mean():.1f}%", last=f"{scores[:, -1].mean():.1f}%")
            bar.refresh()

    if not setting.learner:
        arrays = random_policy_records(setting, protocol, seed, range(protocol.runs), world, report)
        extra = {}
    else:
        arrays, extra = _train_resumably(setting, protocol, seed, ckpt, identity, report, compile, world)
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    from famula_lib.experiments.runs.provenance import parts_for_world

    write_record(folder, arrays, {**identity, "wall_seconds_this_session": wall, "complete": True,
                                  "git_commit": code_version(), "behaviour": parts_for_world(world), **extra})
    ckpt.unlink(missing_ok=True)  # the finished records supersede the checkpoint (another process may have gone first)
    return load_records(setting, profile, out, seed, world=world)


def _train_resumably(setting, protocol, seed, ckpt: Path, identity: dict, report, compile: bool,
                     world: str = "plausible"):

    from famula_lib.learner.training import LockstepTrainer

    trainer = LockstepTrainer(setting.config(), n_runs=protocol.runs, seed=seed,
                              steps_per_episode=protocol.steps_per_episode, eval_greedy=True, compile=compile,
                              env_factory=setting.env_factory(world, protocol.steps_per_episode))
    identity = {**identity, "update": update_mode(trainer.agent)}  # a checkpoint resumes only the same update path
    resume_from_checkpoint(ckpt, identity, trainer)
    for record in trainer.episodes(protocol.episodes - trainer.episode):
        save_checkpoint(ckpt, identity, trainer)
        report(record.episode, np.stack([r.scores for r in trainer.records], axis=1))
    arrays = stack_records(trainer.records)
    seconds = float(sum(r.seconds for r in trainer.records))
    return arrays, {"train_seconds": seconds, "update": update_mode(trainer.agent)}


def random_checkpoint_episodes(checkpoint: Path) -> int:
    """How many episodes a random-policy checkpoint holds (0 if there is none)."""
    try:
        with np.load(checkpoint) as data:
            return int(data["episodes"])
    except FileNotFoundError:
        return 0


def _load_random_checkpoint(checkpoint: Path, identity: dict) -> tuple[int, tuple | None]:
    """(episodes done, their (scores, returns, positions)) from a random-policy checkpoint; (0, None) if none."""
    try:
        with np.load(checkpoint) as data:
            found, episodes = json.loads(str(data["identity"])), int(data["episodes"])
            saved = (data["scores"], data["returns"], data["positions"])
    except FileNotFoundError:
        return 0, None
    except (OSError, ValueError, KeyError) as error:
        raise RecordError(f"corrupt checkpoint {checkpoint}: {error}; move it away to start afresh") from error
    _check_identity(checkpoint, found, json.loads(json.dumps(identity, sort_keys=True)))
    return episodes, saved


def resume_from_checkpoint(ckpt: Path, identity: dict | list, trainer, what: str = "setting") -> None:
    """Load ``ckpt`` into ``trainer`` if it exists and was written for ``identity``: a checkpoint of anything else is a
    :class:`RecordError` naming it, and a corrupt one too (never silently restarted or overwritten)."""
    import torch

    try:
        state = torch.load(ckpt, weights_only=False)
    except FileNotFoundError:  # none yet, or another process finished the setting and removed it a moment ago
        return
    except Exception as error:
        raise RecordError(f"corrupt checkpoint {ckpt}: {error}; move it away to start the {what} afresh") from error
    if isinstance(identity, dict):
        _check_identity(ckpt, state.get("identity") or {}, identity)
    else:
        _check_identity(ckpt, {"tasks": state.get("identity")}, {"tasks": identity})
    trainer.load_state_dict(state["trainer"])


def save_checkpoint(ckpt: Path, identity: dict | list, trainer) -> None:
    """Write the trainer's state atomically (a temporary file of this process's own, then a rename: a kill during the
    save leaves the previous checkpoint)."""
    import torch

    ckpt.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(ckpt)
    torch.save({"identity": identity, "trainer": trainer.state_dict()}, tmp)
    tmp.replace(ckpt)


def stack_records(records, rows: slice = slice(None)) -> dict:
    """The trainer's per-episode records as arrays ``(runs, episodes, ...)``, for the runs ``rows`` of the batch."""
    arrays = {}
    for name in RECORD_ARRAYS:
        values = [getattr(r, name, None) for r in records]
        if all(v is not None for v in values):
            arrays[name] = np.stack([np.asarray(v)[rows] for v in values], axis=1)
    return arrays


def update_mode(agent) -> str:
    """``compiled`` (torch.compile'd update kernel) or ``eager``: the same maths, rounded differently in the last
    bits (Q-values agree to ~1e-6 after hundreds of updates), so a run is bit-reproducible only on the same path. A
    record names its path; a checkpoint resumes only on the path that wrote it."""
    return "compiled" if getattr(agent, "compiled", False) else "eager"
