"""One run specification (issue "house, third pass", item 1): :class:`RunSpec` round-trips through JSON and gives
back the registry's setting (its fingerprint: the records' identity); variants are named transforms of it; every new
record stores it and readers read it back from ``meta.json``; the migration gives the committed records theirs,
refusing a record that disagrees with the registry; the command line's learner flags are generated from DQNConfig."""

import json
import os
import pickle
import subprocess
import sys
from dataclasses import fields, replace
from pathlib import Path

import numpy as np
import pytest

from famula_lib.experiments.command.migrate_specs import MigrationRefused, migrate_specs, other_spec, registry_spec
from famula_lib.experiments.registry.settings import (
    PROFILES,
    VARIANTS,
    get_protocol,
    get_setting,
    settings_for,
    variant_setting,
)
from famula_lib.experiments.registry.spec import (
    VARIANT_TRANSFORMS,
    RunSpec,
    registered_spec,
    spec_of_setting,
    variant_spec,
)
from famula_lib.experiments.registry.tasks import SET_THE_CLOCK_REWARDS
from famula_lib.experiments.registry.worlds import WORLDS
from famula_lib.experiments.runs.records import RESULTS_DIR, RecordError, SettingRecords, load_records, run_setting
from famula_lib.learner.config import DQNConfig

REPO = Path(__file__).resolve().parents[1]


def _json_trip(spec: RunSpec) -> RunSpec:
    return RunSpec.from_json(json.loads(json.dumps(spec.to_json())))


# --------------------------------------------------------------------------------------------------- the spec
def test_every_registered_spec_round_trips_and_is_the_registrys_setting():
    """Every setting of every world under every variant: the spec survives JSON, and its setting is the registry's
    (name, fingerprint, rewards, rays), so records keep their identity."""
    n = 0
    for world in WORLDS:
        for name in settings_for(world):
            for variant in VARIANTS:
                spec = registered_spec(name, "full", world, 3, variant)
                setting = variant_setting(name, variant, world)
                assert _json_trip(spec) == spec
                assert spec.to_setting().fingerprint() == setting.fingerprint() and spec.name == setting.name
                assert (spec.rewards, spec.n_rays, spec.learns) == (setting.rewards, setting.n_rays, setting.learner)
                assert spec_of_setting(setting, world, "full", 3) == spec
                if setting.learner:
                    assert spec.dqn == setting.config()
                n += 1
    assert n == len(WORLDS) * 8 * len(VARIANTS)


def test_a_spec_holds_the_whole_learner_config_and_refuses_one_its_changes_do_not_make():
    spec = registered_spec("epsilon_greedy", "full", "drive_50mN", 0, "replay100k")
    assert spec.dqn == DQNConfig(exploration="epsilon_greedy", replay_capacity=100_000)
    assert spec.to_json()["dqn"]["adam_betas"] == [0.9, 0.999] and _json_trip(spec).dqn.adam_betas == (0.9, 0.999)
    assert (spec.protocol, spec.seed, spec.world, spec.profile) == (PROFILES["full"], 0, "drive_50mN", "full")
    with pytest.raises(ValueError, match=r"changes \{'tau': 50\} are not in its dqn"):
        RunSpec("goal", "plausible", PROFILES["smoke"], 0, changes=(("tau", 50),), dqn=DQNConfig())
    data = spec.to_json()
    with pytest.raises(ValueError, match="names itself"):
        RunSpec.from_json({**data, "name": "goal"})
    with pytest.raises(ValueError, match="malformed run spec"):
        RunSpec.from_json({k: v for k, v in data.items() if k != "protocol"})
    random = registered_spec("random", "smoke", "plausible")
    assert random.dqn is None and not random.learns and _json_trip(random) == random


def test_variants_are_named_transforms_of_a_spec():
    base = registered_spec("goal", "sensitivity", "plausible", 0)
    long = variant_spec(base, "replay100k")
    assert long.name == "goal__replay100k" and long.variant == "replay100k" and long.setting == "goal"
    changed = {f.name for f in fields(DQNConfig) if getattr(long.dqn, f.name) != getattr(base.dqn, f.name)}
    assert changed == {"replay_capacity"} and long.dqn.replay_capacity == 100_000
    assert VARIANT_TRANSFORMS["faithful"](base) is base
    assert VARIANT_TRANSFORMS["teach"](base).dqn.anneal_episodes == 5.0
    with pytest.raises(ValueError, match="already variant"):
        VARIANT_TRANSFORMS["tf4"](long)
    with pytest.raises(ValueError, match="valid variants"):
        variant_spec(base, "replay1M")
    assert variant_spec(registered_spec("random", "smoke"), "replay100k").dqn is None  # the random policy learns nothing
    flagged = registered_spec("goal", "smoke", "plausible", 0, "replay100k", tau=50)
    assert flagged.name == "goal__replay100k+tau=50" and flagged.dqn == long.dqn.replace(tau=50)
    with pytest.raises(ValueError, match="unknown DQNConfig field"):
        registered_spec("goal", "smoke", tau_=50)
    with pytest.raises(ValueError, match="batch_size"):
        registered_spec("goal", "smoke", batch_size=0)


def test_a_sweep_task_carries_its_spec_built_once():
    from famula_lib.experiments.runs.sweep_tasks import Task, plan_sweep

    tasks = plan_sweep("smoke", ["goal"], "drive_50mN", 0, 1, variant="replay100k", dqn_changes={"tau": 50})
    assert [t.run_ids for t in tasks] == [(0,), (1,)]
    assert all(t.spec == registered_spec("goal", "smoke", "drive_50mN", 0, "replay100k", tau=50) for t in tasks)
    assert pickle.loads(pickle.dumps(tasks[0])) == tasks[0]  # what a Dask worker receives
    assert tasks[0].resolve().name == "goal__replay100k+tau=50" and tasks[0].folder().parent.parent.name == tasks[0].spec.name
    assert Task("goal", "drive_50mN", "smoke", 0, (0,)).spec == registered_spec("goal", "smoke", "drive_50mN")
    with pytest.raises(ValueError, match="is not the run its names give"):
        Task("goal", "drive_50mN", "smoke", 1, (0,), spec=registered_spec("goal", "smoke", "drive_50mN"))


# --------------------------------------------------------------------------------------------------- records
def test_a_new_record_stores_its_spec_and_is_read_back_from_it(tmp_path):
    rec = run_setting("random", "smoke", out=tmp_path, seed=2, world="plausible", progress=False)
    meta = json.loads((tmp_path / "smoke" / "random" / "meta.json").read_text())
    assert RunSpec.from_json(meta["spec"]) == registered_spec("random", "smoke", "plausible", 2) == rec.spec
    assert load_records(rec.spec, out=tmp_path).spec == rec.spec  # a spec names its own profile, seed and world
    other = registered_spec("goal", "smoke", "plausible", 2).to_json()
    (tmp_path / "smoke" / "random" / "meta.json").write_text(json.dumps({**meta, "spec": {**other, "name": "random",
                                                                                          "setting": "random"}}))
    with pytest.raises(RecordError, match="another run spec"):
        load_records("random", "smoke", tmp_path, seed=2)
    (tmp_path / "smoke" / "random" / "meta.json").write_text(json.dumps({k: v for k, v in meta.items()
                                                                         if k != "spec"}))
    with pytest.raises(RecordError, match="migrate-specs"):
        _ = load_records("random", "smoke", tmp_path, seed=2).spec


def test_readers_read_the_learner_config_from_the_record(monkeypatch):
    """The memory axis' replay and Table I's train frequency come from the spec stored with the record, not from
    the registry (a record whose stored spec says otherwise is read as it says)."""
    from famula_lib.experiments.paper.paper_results import _train_frequency
    from famula_lib.experiments.studies import memory_axis

    stored = registered_spec("goal", "smoke", "plausible", 0, train_frequency=7)
    rec = SettingRecords(get_setting("goal"), get_protocol("smoke"), 0, {}, {"spec": stored.to_json()})
    assert _train_frequency({"goal": rec}) == "7"

    scores = np.full((4, 40), 20.0)

    def fake_load(spec, out=None, **_):  # a record whose stored spec has one transition more than the registry's
        odd = spec.with_changes(spec.variant, replay_capacity=spec.dqn.replay_capacity + 1)
        return SettingRecords(spec.to_setting(), spec.protocol, spec.seed, {"scores": scores, "greedy_scores": scores},
                              {"spec": odd.to_json()})

    monkeypatch.setattr(memory_axis, "load_records", fake_load)
    assert [r["replay"] for r in memory_axis.memory_rows()] == [1501, 5001, 15001, 50001, 100001]


def test_the_committed_records_store_the_registrys_spec():
    """Every committed record stores its spec (the migration has nothing to add, refuse or skip): a record of a
    setting the registry's, SB3's and the transfer study's arms the one their identity gives."""
    result = migrate_specs(RESULTS_DIR, write=False)
    assert result.added == [] and not result.refused and not result.skipped and len(result.current) >= 101
    others = 0
    for folder in result.current:
        meta = json.loads((folder / "meta.json").read_text())
        other = other_spec(meta)
        if other is not None:
            others += 1
            assert RunSpec.from_json(meta["spec"]) == other
    assert others == 6  # SB3 at 1500 and at 100,000; the transfer study's three arms and its pilot
    for folder in result.current[:5]:
        meta = json.loads((folder / "meta.json").read_text())
        assert RunSpec.from_json(meta["spec"]) == registry_spec(meta)


def test_a_spec_names_its_task_and_its_learner_and_writes_them_only_where_not_the_paper_s():
    spec = registered_spec("goal", "full", "drive_50mN")
    assert (spec.task, spec.learner) == ("keep_moving", "famula")
    assert "task" not in spec.to_json() and "learner" not in spec.to_json()  # a record of before reads the same
    clock = replace(spec, task="set_clock_min", rewards=SET_THE_CLOCK_REWARDS)
    peer = replace(spec, learner="sb3_dqn")
    for other in (clock, peer):
        assert RunSpec.from_json(other.to_json()) == other and other.run_key() != spec.run_key()
    assert clock.to_json()["task"] == "set_clock_min" and peer.to_json()["learner"] == "sb3_dqn"
    assert type(clock.env_factory()()).__name__ == "SetTheClockEnv"
    assert type(spec.env_factory()()).__name__ == "ClockTableEnv"
    with pytest.raises(ValueError, match="unknown task 'tidy'; valid tasks are"):
        replace(spec, task="tidy")
    with pytest.raises(ValueError, match="has the rewards .* fixed by the task"):
        replace(spec, task="set_clock_both")  # the paper's rewards are not the task's
    with pytest.raises(ValueError, match="unknown learner 'ppo'"):
        replace(spec, learner="ppo")
    with pytest.raises(ValueError, match="needs a dqn config"):
        replace(registered_spec("random", "full", "drive_50mN"), learner="sb3_dqn")


# --------------------------------------------------------------------------------------------------- migration
def _copy_records(root: Path, names: list[str]) -> list[Path]:
    """Copies of committed records' meta.json (their spec removed: as written before specs) beside an empty
    records.npz (the migration reads only meta.json)."""
    copies = []
    for name in names:
        meta = json.loads((RESULTS_DIR / name / "meta.json").read_text())
        meta.pop("spec", None)
        folder = root / name
        folder.mkdir(parents=True)
        (folder / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        (folder / "records.npz").write_bytes(b"")
        copies.append(folder)
    return copies


RECORDS = ["full/goal", "drive_50mN/full/goal_tutoring_penalty__replay100k", "drive_50mN/map/random",
           "drive_50mN/trust/epsilon_greedy__trust_sb3",
           "search/search_gamma=0.95_learning_rate=0.001_loss=huber_tau=500_temperature_start=0.3_train_frequency=4"]
OTHER_RECORDS = ["drive_50mN/sb3_dqn_replay100000", "drive_50mN/transfer/minute/frozen", "drive_50mN/sb3_dqn"]


def test_the_migration_adds_the_registrys_spec_once_and_touches_nothing_else(tmp_path):
    copies = _copy_records(tmp_path, [*RECORDS, *OTHER_RECORDS])
    before = {f: json.loads((f / "meta.json").read_text()) for f in copies}
    (tmp_path / "drive_50mN" / "notes").mkdir()
    (tmp_path / "drive_50mN" / "notes" / "meta.json").write_text(json.dumps({"what": "no record"}))
    (tmp_path / "drive_50mN" / "notes" / "records.npz").write_bytes(b"")
    result = migrate_specs(tmp_path)
    assert sorted(result.added) == sorted(copies) and [p.name for p in result.skipped] == ["notes"]
    for folder in copies:
        meta = json.loads((folder / "meta.json").read_text())
        assert {k: v for k, v in meta.items() if k != "spec"} == before[folder]  # the behaviour fingerprint too
        spec = RunSpec.from_json(meta["spec"])
        if "setting" in meta:
            assert spec.fingerprint() == meta["fingerprint"] and spec.name == meta["setting"]
        assert meta["spec"] == json.loads((RESULTS_DIR / folder.relative_to(tmp_path) / "meta.json").read_text())["spec"]
    texts = {f: (f / "meta.json").read_text() for f in copies}
    again = migrate_specs(tmp_path)
    assert again.added == [] and sorted(again.current) == sorted(copies)
    assert texts == {f: (f / "meta.json").read_text() for f in copies}


def test_the_migration_refuses_an_sb3_or_transfer_record_whose_identity_or_spec_is_not_its_study_s(tmp_path):
    sb3, arm = _copy_records(tmp_path, OTHER_RECORDS[:2])
    meta = json.loads((sb3 / "meta.json").read_text())
    (sb3 / "meta.json").write_text(json.dumps({**meta, "seed": 7}))
    with pytest.raises(MigrationRefused, match="SB3's runs have seed 500"):
        migrate_specs(tmp_path, write=False)
    (sb3 / "meta.json").write_text(json.dumps({k: v for k, v in meta.items() if k != "runs"}))
    with pytest.raises(MigrationRefused, match="identity is incomplete"):
        migrate_specs(tmp_path, write=False)
    (sb3 / "meta.json").write_text(json.dumps(meta))
    migrate_specs(tmp_path)
    stored = json.loads((arm / "meta.json").read_text())
    assert RunSpec.from_json(stored["spec"]).task == "set_clock_min"
    stored["spec"]["protocol"]["episodes"] += 1  # another number of blocks than the arm ran
    (arm / "meta.json").write_text(json.dumps(stored))
    with pytest.raises(MigrationRefused, match=r"another spec than its identity's \(differing in \['protocol'\]\)"):
        migrate_specs(tmp_path, write=False)


def test_the_migration_refuses_a_record_that_disagrees_with_the_registry_and_writes_nothing(tmp_path):
    copies = _copy_records(tmp_path, RECORDS[:3])
    bad = json.loads((copies[1] / "meta.json").read_text())
    (copies[1] / "meta.json").write_text(json.dumps({**bad, "fingerprint": "000000000000"}))
    texts = {f: (f / "meta.json").read_text() for f in copies}
    with pytest.raises(MigrationRefused, match="setting fingerprint 000000000000 on disk") as refused:
        migrate_specs(tmp_path)
    assert str(copies[1]) in str(refused.value)
    assert texts == {f: (f / "meta.json").read_text() for f in copies}  # nothing written, the good ones neither
    (copies[1] / "meta.json").write_text(json.dumps(bad))
    migrate_specs(tmp_path)
    stored = json.loads((copies[0] / "meta.json").read_text())
    stored["spec"]["dqn"]["replay_capacity"] = 5000  # its identity's run (the fingerprint hashes the changes) ...
    (copies[0] / "meta.json").write_text(json.dumps(stored))
    with pytest.raises(MigrationRefused, match=r"another spec than the registry's \(differing in \['dqn'\]\)"):
        migrate_specs(tmp_path)  # ... with another learner than the registry's
    stored["spec"]["dqn"]["train_frequency"] = 1  # a spec at odds with itself: its changes say 4
    (copies[0] / "meta.json").write_text(json.dumps(stored))
    with pytest.raises(MigrationRefused, match="stored spec is malformed"):
        migrate_specs(tmp_path)
    stored["spec"]["dqn"].update(replay_capacity=1500, train_frequency=4)
    stored["spec"]["seed"] = 7  # another run's spec
    (copies[0] / "meta.json").write_text(json.dumps(stored))
    with pytest.raises(MigrationRefused, match=r"not its identity's run \(seed: 7 in its spec, 0 in its identity\)"):
        migrate_specs(tmp_path)
    (copies[0] / "meta.json").write_text(json.dumps({**stored, "protocol": {**stored["protocol"], "runs": 3}}))
    with pytest.raises(MigrationRefused, match="protocol"):
        migrate_specs(tmp_path, write=False)


def test_the_migration_command_line(tmp_path):
    _copy_records(tmp_path, RECORDS[:2])
    run = [sys.executable, "-m", "famula_lib", "migrate-specs", str(tmp_path)]
    check = subprocess.run([*run, "--check"], capture_output=True, text=True, cwd=REPO, check=False)
    assert check.returncode == 1 and "2 records lack their spec" in check.stdout
    done = subprocess.run(run, capture_output=True, text=True, cwd=REPO, check=False)
    assert done.returncode == 0 and "2 records given their spec" in done.stdout
    check = subprocess.run([*run, "--check"], capture_output=True, text=True, cwd=REPO, check=False)
    assert check.returncode == 0 and "0 records lack their spec, 2 already store it" in check.stdout
    meta = json.loads((tmp_path / RECORDS[0] / "meta.json").read_text())
    (tmp_path / RECORDS[0] / "meta.json").write_text(json.dumps({**meta, "world_fingerprint": "x"}))
    refused = subprocess.run(run, capture_output=True, text=True, cwd=REPO, check=False)
    assert refused.returncode == 2 and "world fingerprint x on disk" in refused.stderr


# --------------------------------------------------------------------------------------------------- the flags
def test_train_and_sweep_have_one_flag_per_dqn_config_field():
    from famula_lib.experiments.command.cli import build_parser
    from famula_lib.experiments.registry.spec import dqn_changes_from_args

    flags = {"--" + f.name.replace("_", "-") for f in fields(DQNConfig)}
    for command in ("train", "sweep"):
        shown = subprocess.run([sys.executable, "-m", "famula_lib", command, "--help"], capture_output=True,
                               text=True, cwd=REPO, check=True).stdout
        assert all(flag in shown for flag in flags), sorted(f for f in flags if f not in shown)
    args = build_parser().parse_args(["train", "--profile", "smoke", "--replay", "5000", "--loss", "mse",
                                      "--adam-betas", "0.8", "0.99", "--anneal-episodes", "5"])
    assert dqn_changes_from_args(args) == {"replay_capacity": 5000, "loss": "mse", "adam_betas": (0.8, 0.99),
                                           "anneal_episodes": 5.0}
    assert dqn_changes_from_args(build_parser().parse_args(["sweep", "--profile", "smoke"])) == {}


def test_a_learner_flag_on_the_command_line_reaches_the_record(tmp_path):
    """``train --tau 50`` (a subprocess, the public command line) trains the setting with that change under a name
    of its own, and the record's meta.json stores the whole config it trained with."""
    done = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--world", "plausible", "--setting", "goal",
                           "--profile", "smoke", "--tau", "50", "--no-progress", "--out", str(tmp_path)],
                          capture_output=True, text=True, cwd=REPO, check=False, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert done.returncode == 0, done.stderr
    meta = json.loads((tmp_path / "smoke" / "goal__tau=50" / "meta.json").read_text())
    spec = RunSpec.from_json(meta["spec"])
    assert spec == registered_spec("goal", "smoke", "plausible", 0, tau=50)
    assert spec.dqn == get_setting("goal").config().replace(tau=50) and meta["fingerprint"] == spec.fingerprint()
    migrated = migrate_specs(tmp_path)  # a spec of its own (no registered name) stands on its identity
    assert migrated.current == [tmp_path / "smoke" / "goal__tau=50"] and not migrated.added
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--setting", "goal", "--profile", "smoke",
                          "--batch-size", "0"], capture_output=True, text=True, cwd=REPO, check=False)
    assert bad.returncode == 2 and "DQNConfig.batch_size" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--profile", "full", "--sensitivity",
                          "--tau", "50"], capture_output=True, text=True, cwd=REPO, check=False)
    assert bad.returncode == 2 and "takes no learner flags" in bad.stderr

