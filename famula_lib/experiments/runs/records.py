"""Records of Section V's runs: resumable training of one setting, and its per-run, per-episode records on disk.

A record lives in ``results/<profile>/<setting>/`` (world ``plausible``) or ``results/<world>/<profile>/<setting>/``
(every other world): ``records.npz`` (arrays of shape (runs, episodes, ...)) and ``meta.json`` (its identity --
setting fingerprint, protocol, seed, world and the world's constants' fingerprint --, its whole run specification
``spec`` (:class:`~famula_lib.experiments.registry.spec.RunSpec`, read back by :attr:`SettingRecords.spec`), the git
commit that made it, the update path, and the behaviour fingerprint of the code that made it,
:mod:`famula_lib.experiments.runs.provenance`).
Every record and summary the experiments write is stamped with
:func:`~famula_lib.experiments.runs.training_path.code_version`. The training itself, the
checkpoints and the stamp of a record's meta are :mod:`famula_lib.experiments.runs.training_path`'s, shared with the
sweeps' chunks and the groups.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.registry.settings import Protocol, Setting, get_protocol, get_setting
from famula_lib.experiments.registry.spec import RunSpec, spec_of_setting
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs import provenance
from famula_lib.experiments.runs.provenance import parts_match
from famula_lib.experiments.runs.training_path import (
    REPO_ROOT,
    RecordError,
    check_identity,
    record_meta,
    temporary_path,
    train_resumably,
)
from famula_lib.learner.streams import env_seed, run_seed
from famula_lib.world.env import episode_score
from famula_lib.world.recording import POSITION_BINS, position_cell

__all__ = [
    "CHECKPOINT_DIR", "REPO_ROOT", "RESULTS_DIR", "RecordError", "SettingRecords", "check_behaviour", "check_record_spec",
    "load_records", "random_checkpoint_episodes", "random_policy_records", "record_identity", "record_spec",
    "run_setting", "run_spec", "setting_dir", "write_record", "write_text_atomically",
]

RESULTS_DIR = REPO_ROOT / "results"
CHECKPOINT_DIR = REPO_ROOT / "build" / "checkpoints"


def record_identity(setting: Setting, protocol: Protocol, seed: int, world: str = "plausible") -> dict:
    """What a record of ``setting`` x ``protocol`` x ``seed`` in ``world`` is made by, as its ``meta.json`` and its
    checkpoints store it: a record or checkpoint is read or resumed only for the same identity."""
    return {"setting": setting.name, "fingerprint": setting.fingerprint(), "protocol": asdict(protocol),
            "seed": seed, "world": world, "world_fingerprint": get_world(world).fingerprint()}


def check_behaviour(path: Path, meta: dict) -> None:
    """A record is current while the code's behaviour fingerprint (its world's part, the learner's, the trainer's)
    equals the one stored with it (:mod:`famula_lib.experiments.runs.provenance`)."""
    bad = parts_match(meta.get("behaviour", {}), provenance.parts_for_world(meta.get("world", "plausible")))
    if bad:
        raise RecordError(
            f"{path} was made by code that computes something else than the code that runs now (behaviour "
            f"fingerprint parts {bad} differ; made at commit {meta.get('git_commit', '?')}). It is left untouched: "
            f"regenerate it, or read it with check_code=False to look at it as a record of that older code."
        )


@dataclass
class SettingRecords:
    """The per-run, per-episode records of one setting under one profile; arrays have shape (runs, episodes, ...)."""

    setting: Setting
    protocol: Protocol
    seed: int
    arrays: dict
    meta: dict
    path: Path | None = None  # the record's folder

    @property
    def spec(self) -> RunSpec:
        """The run specification stored with the record (``meta.json``'s ``spec``): its world, task, whole learner
        config, protocol and seed, as it was trained (:func:`record_spec`)."""
        return record_spec(self.meta, self.path)

    def __getattr__(self, name: str):
        arrays = self.__dict__.get("arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)


def record_spec(meta: dict, where: object = None) -> RunSpec:
    """The :class:`RunSpec` a record's ``meta`` stores; a record without one (written before specs were stored) is a
    :class:`RecordError` that names the migration that adds it (``python -m famula_lib migrate-specs``)."""
    if "spec" not in meta:
        raise RecordError(f"the record {where or meta.get('setting', '?')} stores no run spec: it was written before "
                          f"specs were stored; add it with `python -m famula_lib migrate-specs`")
    try:
        return RunSpec.from_json(meta["spec"])
    except ValueError as error:
        raise RecordError(f"corrupt run spec in the record {where or meta.get('setting', '?')}: {error}") from error


def check_record_spec(path: Path, meta: dict, wanted: RunSpec) -> None:
    """A record that stores a spec must store the run asked for (:meth:`RunSpec.run_key`); one that stores none
    (not yet migrated) is judged by its identity alone."""
    if "spec" not in meta:
        return
    found = record_spec(meta, path).run_key()
    diffs = [f"{k}: {found.get(k)!r} on disk, {v!r} asked for" for k, v in wanted.run_key().items()
             if found.get(k) != v]
    if diffs:
        raise RecordError(f"{path} stores another run spec than the one asked for ({'; '.join(diffs)}). It is left "
                          f"untouched: move it away to recompute, or choose another --out directory.")


def setting_dir(setting: Setting, profile: str, out: Path | None = None, world: str = "plausible") -> Path:
    """``results/<profile>/<setting>`` in ``plausible`` (the committed layout), ``results/<world>/<profile>/<setting>``
    in every other world."""
    root = out if out is not None else RESULTS_DIR
    return root / profile / setting.name if world == "plausible" else root / world / profile / setting.name


def load_records(setting: Setting | str | RunSpec, profile: str | None = None, out: Path | None = None, seed: int = 0,
                 check_code: bool = False, world: str = "plausible") -> SettingRecords:
    """Read the finished records of a setting (a name in ``world``'s registry, a :class:`Setting`, or a
    :class:`RunSpec`, which names its own profile, seed and world); a missing, incomplete, corrupt or mismatched
    record (its identity, or the spec it stores) is an error that names its path.

    Reading is reading: it runs no learner. Whether a record is *current* (the behaviour fingerprint of the code that
    runs now equals the one stored with it, which takes DQN updates to compute) is an explicit step:
    ``check_code=True`` here, ``python -m famula_lib provenance --check`` over a results folder, ``make reproduce``
    before it executes the notebooks, and the test suite (``tests/test_provenance.py``). What trains or resumes
    (:func:`run_setting`, the sweep) checks the records it would build on."""
    if isinstance(setting, RunSpec):
        spec = setting
        setting, protocol, seed, world = spec.to_setting(), spec.protocol, spec.seed, spec.world
        profile = protocol.name
    else:
        setting = get_setting(setting, world) if isinstance(setting, str) else setting
        if profile is None:
            raise ValueError("load_records needs a profile unless it is given a RunSpec")
        protocol = get_protocol(profile)
        spec = spec_of_setting(setting, world, protocol, seed)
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
    check_identity(meta_path, meta, record_identity(setting, protocol, seed, world))
    check_record_spec(meta_path, meta, spec)
    if check_code:
        check_behaviour(meta_path, meta)
    runs, episodes = protocol.runs, protocol.episodes
    if "scores" not in arrays or arrays["scores"].shape != (runs, episodes):
        raise RecordError(f"corrupt record {arrays_path}: scores should have shape {(runs, episodes)}")
    return SettingRecords(setting, protocol, seed, arrays, meta, folder)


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
    scale = (B / env.params.area_width, B / env.params.area_height)
    for e in range(start, E):
        for i, r in enumerate(run_ids):
            rng = np.random.default_rng([run_seed(seed, r), e])
            env.reset(seed=env_seed(seed, r, e))
            moving = np.zeros(T, dtype=bool)
            for t, a in enumerate(rng.integers(6, size=T)):
                # the state acted in, as the learners' recorder records it
                positions[i, e][position_cell(env.world.fingertip.position, scale)] += 1
                _, reward, _, _, info = env.step(int(a))
                moving[t] = info["moving"]
                returns[i, e] += reward
            scores[i, e] = episode_score(moving)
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
    """Train (or load) every run of a setting under a profile, resumably: :func:`run_spec` of the setting's spec
    (:func:`~famula_lib.experiments.registry.spec.spec_of_setting`) in ``world`` under ``profile`` and ``seed``."""
    setting = get_setting(setting, world) if isinstance(setting, str) else setting
    spec = spec_of_setting(setting, world, get_protocol(profile), seed)
    return run_spec(spec, out, progress, checkpoint_dir, compile, position, setting=setting)


def run_spec(spec: RunSpec, out: Path | None = None, progress: bool = True, checkpoint_dir: Path | None = None,
             compile: bool = False, position: int = 0, setting: Setting | None = None) -> SettingRecords:
    """Train (or load) every run of a spec, resumably; the trainer is given ``spec.dqn`` and ``spec.env_factory()``,
    and the record's ``meta.json`` stores the spec whole.

    A finished record is loaded, not run again. An interrupted one resumes from its last episode boundary (its
    checkpoint under ``build/checkpoints``) and produces exactly the records of an uninterrupted run. Records and
    checkpoints made by another setting, protocol, seed or code version are reported with their path, never reused
    or overwritten. ``setting``: the :class:`Setting` the returned records name (its Table I label and numbers;
    default :meth:`RunSpec.to_setting`), which must be the spec's.
    """
    setting = spec.to_setting() if setting is None else setting
    if setting.fingerprint() != spec.fingerprint() or setting.name != spec.name:
        raise ValueError(f"setting {setting.name!r} is not the setting of the spec {spec.name!r}")
    protocol, seed, world, profile = spec.protocol, spec.seed, spec.world, spec.profile
    folder = setting_dir(setting, profile, out, world)
    identity = record_identity(setting, protocol, seed, world)
    if (folder / "meta.json").exists():  # reused only where the code that runs now made it
        return _loaded(spec, setting, out, check_code=True)
    chunks = sorted(p.parent.name for p in (folder / "chunks").glob("*/meta.json"))
    if chunks:  # a sweep's finished chunks: training every run here would leave them orphaned and waste their runs
        raise RecordError(f"{folder / 'chunks'} holds finished chunks of a sweep ({', '.join(chunks)}): finish the "
                          f"setting with `python -m famula_lib sweep --world {world} --profile {profile} --setting "
                          f"{spec.setting} --variant {spec.variant}` (it trains only the missing runs, then merges)")
    ckpt_folder = (checkpoint_dir if checkpoint_dir is not None else CHECKPOINT_DIR) / profile
    if world != "plausible":
        ckpt_folder = ckpt_folder / world
    ckpt = ckpt_folder / f"{setting.name}__seed{seed}.pt" if seed else ckpt_folder / f"{setting.name}.pt"
    start = time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

        bar = tqdm(total=protocol.episodes, desc=f"{setting.name} [{world}, {profile}]", unit="episode",
                   position=position,
                   leave=True)

    def report(e: int, scores: np.ndarray) -> None:
        if bar is not None:
            bar.n = e + 1
            bar.set_postfix(score=f"{scores.mean():.1f}%", last=f"{scores[:, -1].mean():.1f}%")
            bar.refresh()

    if not spec.learns:
        arrays = random_policy_records(setting, protocol, seed, range(protocol.runs), world, report)
        extra = {}
    else:
        def each_episode(trainer, record) -> None:
            if record is not None:
                report(record.episode, np.stack([r.scores for r in trainer.records], axis=1))

        factory, R = spec.env_factory(), protocol.runs
        trained = train_resumably(spec.dqn, [factory] * R, range(R), seed, protocol.steps_per_episode,
                                  protocol.episodes, ckpt, identity, compile, each_episode)
        arrays, extra = trained.arrays, trained.meta
    wall = time.perf_counter() - start
    if bar is not None:
        bar.close()
    write_record(folder, arrays, record_meta(identity, wall, world, spec=spec.to_json(), **extra))
    ckpt.unlink(missing_ok=True)  # the finished records supersede the checkpoint (another process may have gone first)
    return _loaded(spec, setting, out)


def _loaded(spec: RunSpec, setting: Setting, out: Path | None, check_code: bool = False) -> SettingRecords:
    """The finished record of ``spec``, naming ``setting`` (its label and Table I numbers); ``check_code``: refuse it
    unless the code that runs now made it (a record found rather than just written)."""
    records = load_records(spec, out=out, check_code=check_code)
    records.setting = setting
    return records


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
    check_identity(checkpoint, found, json.loads(json.dumps(identity, sort_keys=True)))
    return episodes, saved
