"""The migration that gives every record written before run specs were stored its whole spec
(:class:`~famula_lib.experiments.registry.spec.RunSpec`) in ``meta.json``.

A record's ``meta.json`` names its identity: the setting's name and fingerprint, the protocol, the seed, the world and
its constants' fingerprint. The migration finds the spec that the registry gives for that identity (:func:`
registry_spec`: a registered setting of the record's world, under a registered variant where its name ends in
``__<variant>``, or a candidate of the hyperparameter search), checks it against the identity (the setting
fingerprint, the protocol's sizes, the world's fingerprint) and adds it as ``spec``. It writes nothing while any
record disagrees with the registry (the record is named, with what differs), and it touches nothing but ``spec``:
the behaviour fingerprint and every other key stay as they are, so ``provenance --check`` judges the records as
before. It is idempotent: a record that stores the registry's spec already is left alone, one that stores another is
refused. Records of another learner or study have no setting identity; their spec is built from the identity they
do store (:func:`other_spec`): Stable-Baselines3's runs (``sb3_spec_of_record``: learner ``sb3_dqn``, the
epsilon-greedy setting's config at the record's ``buffer_size``) and the transfer study's arms
(``transfer_spec_of_record``: the task of setting the clock at the arm's level). A folder of neither kind is skipped.

    python -m famula_lib migrate-specs             # results/: add the spec where it is missing
    python -m famula_lib migrate-specs --check     # write nothing; exit 1 while a record lacks its spec
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path

from famula_lib.experiments.beyond.transfer import transfer_spec_of_record
from famula_lib.experiments.registry.settings import (
    VARIANTS,
    Protocol,
    Setting,
    get_protocol,
    get_setting,
    variant_setting,
)
from famula_lib.experiments.registry.spec import RunSpec, spec_of_setting
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.provenance import record_folders
from famula_lib.experiments.runs.records import RESULTS_DIR, write_text_atomically
from famula_lib.experiments.studies.sb3_baseline import sb3_spec_of_record
from famula_lib.experiments.studies.search import GRID, candidate_setting

__all__ = ["Migration", "MigrationRefused", "NotRegistered", "main", "migrate_specs", "other_spec", "registry_spec"]


class MigrationRefused(RuntimeError):
    """Some record's identity disagrees with the registry, or it stores another spec than the registry's."""


class NotRegistered(ValueError):
    """A record's setting name that the registry does not know (a run of learner flags of its own, or a typo)."""


@dataclass
class Migration:
    """What a migration did (or, with ``write=False``, would do), by record folder."""

    added: list[Path] = field(default_factory=list)  # the spec was missing and is (would be) written
    current: list[Path] = field(default_factory=list)  # the record stores the registry's spec already
    skipped: dict[Path, str] = field(default_factory=dict)  # not a record of a setting: why
    refused: dict[Path, str] = field(default_factory=dict)  # what differs from the registry


def _search_setting(name: str) -> Setting | None:
    """The hyperparameter search's candidate of this name (every point of its grid is a candidate)."""
    for values in itertools.product(*GRID.values()):
        setting = candidate_setting(dict(zip(GRID, values)))
        if setting.name == name:
            return setting
    return None


def _registered_setting(name: str, world: str) -> Setting:
    """The registry's setting of a record's name in ``world``: ``<setting>__<variant>`` with a registered variant,
    a registered setting, or a search candidate (``search_...``, in ``plausible``); else :class:`NotRegistered`."""
    base, _, suffix = name.rpartition("__")
    try:
        if base and suffix in VARIANTS:
            return variant_setting(base, suffix, world)
        if name.startswith("search_") and world == "plausible":
            found = _search_setting(name)
            if found is None:
                raise ValueError(f"no candidate of the search is named {name!r}")
            return found
        return get_setting(name, world)
    except ValueError as error:
        raise NotRegistered(str(error)) from None


def _identity(meta: dict) -> tuple[str, str, int, Protocol]:
    """A record's (setting name, world, seed, protocol), refusing an incomplete identity or a protocol and world
    that are not the registry's (the same name with other sizes or constants)."""
    missing = [k for k in ("setting", "seed", "protocol", "fingerprint", "world_fingerprint") if k not in meta]
    if missing:
        raise ValueError(f"its identity is incomplete (no {', '.join(missing)})")
    name, world, seed = meta["setting"], meta.get("world", "plausible"), meta["seed"]
    try:
        protocol = Protocol(**meta["protocol"])
    except TypeError as error:
        raise ValueError(f"its protocol is malformed ({error})") from None
    registered = get_protocol(protocol.name)
    if registered != protocol:
        raise ValueError(f"protocol {asdict(protocol)} on disk, the registry's {protocol.name!r} is "
                         f"{asdict(registered)}")
    if get_world(world).fingerprint() != meta["world_fingerprint"]:
        raise ValueError(f"world fingerprint {meta['world_fingerprint']} on disk, the registry's {world!r} has "
                         f"{get_world(world).fingerprint()}")
    return name, world, seed, protocol


def _stored_spec_problems(stored: RunSpec, meta: dict) -> list[str]:
    """Where a record's stored spec disagrees with the record's own identity (empty: it is the record's run)."""
    name, world, seed, protocol = _identity(meta)
    found = {"setting": stored.name, "world": stored.world, "seed": stored.seed, "protocol": stored.protocol,
             "fingerprint": stored.fingerprint()}
    wanted = {"setting": name, "world": world, "seed": seed, "protocol": protocol, "fingerprint": meta["fingerprint"]}
    return [f"{k}: {found[k]!r} in its spec, {wanted[k]!r} in its identity" for k in wanted if found[k] != wanted[k]]


def registry_spec(meta: dict) -> RunSpec:
    """The spec the registry gives for a record's identity (``meta``: its ``meta.json``), checked against it: the
    setting fingerprint, the protocol (a registered profile of the same sizes) and the world's fingerprint must be
    the record's, else a ValueError says what differs (:class:`NotRegistered` where the registry knows no such
    setting)."""
    name, world, seed, protocol = _identity(meta)
    spec = spec_of_setting(_registered_setting(name, world), world, protocol, seed)
    if spec.fingerprint() != meta["fingerprint"]:
        raise ValueError(f"setting fingerprint {meta['fingerprint']} on disk, the registry's {name!r} has "
                         f"{spec.fingerprint()}")
    return spec


def _judge_stored(meta: dict) -> str | None:
    """Why a record's stored spec is refused (``None``: it stands): malformed, at odds with the record's identity,
    or another than the registry's for a registered setting. A spec of a setting the registry does not know (a run
    of learner flags, ``goal__tau=50``) stands on its agreement with the identity (whose fingerprint it makes)."""
    try:
        stored = RunSpec.from_json(meta["spec"])
        problems = _stored_spec_problems(stored, meta)
    except ValueError as error:
        return f"its stored spec is malformed: {error}"
    if problems:
        return f"its stored spec is not its identity's run ({'; '.join(problems)})"
    try:
        spec = registry_spec(meta)
    except NotRegistered:
        return None
    except ValueError as error:
        return str(error)
    if stored.run_key() != spec.run_key():
        differ = sorted(k for k, v in spec.run_key().items() if stored.run_key().get(k) != v)
        return f"it stores another spec than the registry's (differing in {differ})"
    return None


def _is_setting_record(meta: dict) -> bool:
    return "setting" in meta and "fingerprint" in meta


def other_spec(meta: dict) -> RunSpec | None:
    """The spec of a record of another learner or study, from the identity its ``meta.json`` stores: an SB3 record
    (it names ``sb3``'s version), a transfer arm (it names its ``arm``); ``None`` for a folder of neither kind. An
    identity that is incomplete or not the study's is a ValueError."""
    try:
        if "sb3" in meta:
            return sb3_spec_of_record(meta)
        if "arm" in meta:
            return transfer_spec_of_record(meta)
    except KeyError as error:
        raise ValueError(f"its identity is incomplete (no {error})") from None
    return None


def _judge_other(meta: dict, spec: RunSpec) -> str | None:
    """Why the stored spec of another learner's or study's record is refused (``None``: it is its identity's)."""
    try:
        stored = RunSpec.from_json(meta["spec"])
    except ValueError as error:
        return f"its stored spec is malformed: {error}"
    if stored.run_key() != spec.run_key():
        differ = sorted(k for k, v in spec.run_key().items() if stored.run_key().get(k) != v)
        return f"it stores another spec than its identity's (differing in {differ})"
    return None


def migrate_specs(root: Path = RESULTS_DIR, write: bool = True) -> Migration:
    """Add the registry's spec to every record under ``root`` that lacks one (:func:`registry_spec`). With any
    record refused (its identity disagrees with the registry, or it stores another spec), nothing is written and
    :class:`MigrationRefused` lists them all; ``write=False`` only reports what would be done."""
    result = Migration()
    planned: list[tuple[Path, dict]] = []
    for folder in record_folders(Path(root)):
        path = folder / "meta.json"
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            result.refused[folder] = f"unreadable meta.json: {error}"
            continue
        if not _is_setting_record(meta):
            try:
                spec = other_spec(meta)
            except ValueError as error:
                result.refused[folder] = str(error)
                continue
            if spec is None:
                result.skipped[folder] = "not a record of a setting, of SB3 or of the transfer study"
            elif "spec" in meta:
                why = _judge_other(meta, spec)
                if why:
                    result.refused[folder] = why
                else:
                    result.current.append(folder)
            else:
                planned.append((folder, {**meta, "spec": spec.to_json()}))
            continue
        if "spec" in meta:
            why = _judge_stored(meta)
            if why:
                result.refused[folder] = why
            else:
                result.current.append(folder)
            continue
        try:
            spec = registry_spec(meta)
        except ValueError as error:
            result.refused[folder] = str(error)
            continue
        planned.append((folder, {**meta, "spec": spec.to_json()}))
    if result.refused:
        lines = "\n".join(f"  {folder}: {why}" for folder, why in result.refused.items())
        raise MigrationRefused(f"{len(result.refused)} record(s) disagree with the registry; nothing was written:\n"
                               f"{lines}")
    for folder, meta in planned:
        if write:
            write_text_atomically(folder / "meta.json", json.dumps(meta, indent=1, sort_keys=True) + "\n")
        result.added.append(folder)
    return result


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m famula_lib migrate-specs [ROOT] [--check]``: exit 0 when done (or, with ``--check``, when every
    record stores its spec), 1 when ``--check`` finds a record without one, 2 when the migration is refused."""
    parser = argparse.ArgumentParser(prog="python -m famula_lib migrate-specs", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("root", nargs="?", type=Path, default=RESULTS_DIR, help="the results folder (default results/)")
    parser.add_argument("--check", action="store_true", help="write nothing; exit 1 while a record lacks its spec")
    args = parser.parse_args(argv)
    try:
        result = migrate_specs(args.root, write=not args.check)
    except MigrationRefused as error:
        print(f"refused: {error}", file=sys.stderr)
        return 2
    for folder, why in result.skipped.items():
        print(f"skipped: {folder} ({why})")
    verb = "lack their spec" if args.check else "given their spec"
    print(f"{len(result.added)} records {verb}, {len(result.current)} already store it, {len(result.skipped)} "
          f"skipped")
    return 1 if args.check and result.added else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
