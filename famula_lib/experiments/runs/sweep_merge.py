"""Sweeps, part 2: merging -- when every chunk of a setting is done (:mod:`famula_lib.experiments.runs.sweep_tasks`),
:func:`merge_setting` joins them into the setting's ordinary record, refusing gaps, overlaps, and any chunk made by
another setting, protocol, seed, world or code."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from famula_lib.experiments.registry.settings import Setting, get_protocol
from famula_lib.experiments.registry.spec import RunSpec, registered_spec, spec_of_setting
from famula_lib.experiments.runs.provenance import parts_for_world
from famula_lib.experiments.runs.records import (
    RecordError,
    SettingRecords,
    check_record_spec,
    load_records,
    record_identity,
    setting_dir,
    write_record,
)
from famula_lib.experiments.runs.sweep_tasks import check_chunk, chunk_name
from famula_lib.experiments.runs.training_path import RECORD_ARRAYS, code_version

__all__ = ["merge_setting"]


def _attempts(folder: Path) -> int:
    try:
        return len((folder / "attempts.log").read_text().splitlines())
    except OSError:
        return 0


def merge_setting(setting: Setting | str | RunSpec, profile: str | None = None, out: Path | None = None, seed: int = 0,
                  world: str = "plausible", variant: str = "faithful", keep_chunks: bool = False) -> SettingRecords:
    """Merge the chunks of a setting (a :class:`RunSpec`, which names its own profile, seed and world; a registered
    name under ``variant``; or a :class:`Setting`) in ``<setting folder>/chunks/*`` into its ordinary record, as
    :func:`~famula_lib.experiments.runs.records.run_spec` writes it (its spec included, plus the list of chunks). Every
    chunk must carry the setting's identity (and its spec, where it stores one) and the current code's behaviour
    fingerprint, and together they must hold every run once: otherwise a :class:`RecordError` names the chunk (or
    the runs missing). The chunk folders are removed afterwards unless ``keep_chunks``."""
    if isinstance(setting, RunSpec):
        spec = setting
    elif isinstance(setting, str):
        spec = registered_spec(setting, profile, world, seed, variant)
    else:
        spec = spec_of_setting(setting, world, get_protocol(profile), seed)
    setting = spec.to_setting() if not isinstance(setting, Setting) else setting
    protocol, profile, seed, world = spec.protocol, spec.profile, spec.seed, spec.world
    folder = setting_dir(setting, profile, out, world)
    identity = record_identity(setting, protocol, seed, world)
    R, E = protocol.runs, protocol.episodes
    chunk_folders = sorted(p.parent for p in (folder / "chunks").glob("*/meta.json"))
    if not chunk_folders:
        raise RecordError(f"no finished chunks of setting {setting.name!r} (profile {profile!r}) in {folder / 'chunks'}")
    owner: dict[int, Path] = {}
    metas, datas = [], []
    for cf in chunk_folders:
        meta = check_chunk(cf, identity, None)
        check_record_spec(cf / "meta.json", meta, spec)
        ids = meta.get("run_ids")
        if not isinstance(ids, list) or not ids or cf.name != chunk_name(ids):
            raise RecordError(f"chunk {cf} names no run ids matching its folder name (run_ids: {ids!r})")
        for r in ids:
            if r in owner:
                raise RecordError(f"chunks overlap: run {r} is in both {owner[r]} and {cf}; move one away")
            if not 0 <= r < R:
                raise RecordError(f"chunk {cf} holds run {r}, outside the protocol's runs 0..{R - 1}")
            owner[r] = cf
        try:
            with np.load(cf / "records.npz") as data:
                arrays = {k: data[k] for k in data.files}
        except (OSError, ValueError) as error:
            raise RecordError(f"corrupt chunk {cf}: {error}") from error
        if "scores" not in arrays or arrays["scores"].shape != (len(ids), E):
            raise RecordError(f"corrupt chunk {cf}: scores should have shape {(len(ids), E)}")
        metas.append(meta)
        datas.append(arrays)
    missing = sorted(set(range(R)) - set(owner))
    if missing:
        raise RecordError(f"the chunks in {folder / 'chunks'} leave runs {missing} out: run them before merging")
    updates = {m.get("update") for m in metas}
    if len(updates) > 1:
        raise RecordError(f"the chunks in {folder / 'chunks'} were trained on different update paths {sorted(map(str, updates))}")
    names = [n for n in RECORD_ARRAYS if all(n in d for d in datas)]
    merged = {}
    for n in names:
        first = datas[0][n]
        merged[n] = np.empty((R, *first.shape[1:]), dtype=first.dtype)
        for meta, d in zip(metas, datas):
            merged[n][meta["run_ids"]] = d[n]

    commits = sorted({m.get("git_commit", "unknown") for m in metas})
    extra = {"wall_seconds_this_session": float(sum(m.get("wall_seconds_this_session", 0.0) for m in metas)),
             "complete": True, "git_commit": commits[0] if len(commits) == 1 else code_version(), "spec": spec.to_json(),
             "behaviour": parts_for_world(world),
             "chunks": [{"chunk": cf.name, "run_ids": m["run_ids"], "git_commit": m.get("git_commit"),
                         "host": m.get("host"), "wall_seconds": m.get("wall_seconds_this_session"),
                         "attempts": _attempts(cf), **({"adopted_from": m["adopted_from"]} if "adopted_from" in m else {})}
                        for cf, m in zip(chunk_folders, metas)]}
    if setting.learner:
        extra["train_seconds"] = float(sum(m.get("train_seconds", 0.0) for m in metas))
        extra["update"] = metas[0].get("update")
    write_record(folder, merged, {**identity, **extra})
    if not keep_chunks:
        shutil.rmtree(folder / "chunks", ignore_errors=True)
    records = load_records(spec, out=out)
    records.setting = setting
    return records
