"""The SB3 row's adapter (famula_lib/experiments/studies/sb3_baseline.py): the paper's values reach SB3's DQN options, a
few hundred steps train through the public Gymnasium env and record both readings, the same seed gives the same
scores, and a finished run is kept, not rerun."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
from torch import nn

from famula_lib.experiments.registry.settings import PAPER_SETTINGS
from famula_lib.experiments.registry.spec import RunSpec
from famula_lib.experiments.studies.sb3_baseline import (
    load_sb3_records,
    run_sb3,
    sb3_options,
    sb3_spec,
    train_sb3_run,
)


def test_the_paper_values_reach_sb3():
    c = PAPER_SETTINGS["epsilon_greedy"].config()
    o = sb3_options(episodes=100)
    assert (o["buffer_size"], o["batch_size"], o["train_freq"], o["gradient_steps"]) == (1500, 32, 1, 1)
    assert o["target_update_interval"] == c.tau and o["gamma"] == c.gamma and o["learning_rate"] == c.learning_rate
    assert (o["exploration_initial_eps"], o["exploration_final_eps"]) == (1.0, 0.01)
    assert o["exploration_fraction"] == pytest.approx(0.1)  # 10 of 100 episodes
    assert o["policy_kwargs"] == {"net_arch": [96] * 5, "activation_fn": nn.ELU}
    assert sb3_options(episodes=40)["exploration_fraction"] == pytest.approx(0.25)


def test_a_short_run_records_both_readings_deterministically():
    a = train_sb3_run("drive_50mN", 0, episodes=2, steps_per_episode=150, greedy_last=1)
    assert a["scores"].shape == (2,) and a["greedy"].shape == (1,) and a["steps"] == 300
    assert ((0 <= a["scores"]) & (a["scores"] <= 100)).all() and 0 <= a["greedy"][0] <= 100
    b = train_sb3_run("drive_50mN", 0, episodes=2, steps_per_episode=150, greedy_last=1)
    np.testing.assert_array_equal(a["scores"], b["scores"])
    np.testing.assert_array_equal(a["greedy"], b["greedy"])


def test_runs_are_saved_and_not_rerun(tmp_path, capsys):
    folder = run_sb3("drive_50mN", runs=2, episodes=1, steps_per_episode=120, greedy_last=1, out=tmp_path,
                     progress=False)
    arrays, meta = load_sb3_records("drive_50mN", tmp_path)
    assert arrays["scores"].shape == (2, 1) and arrays["greedy"].shape == (2, 1) and meta["complete"]
    assert capsys.readouterr().out.count("sb3 run") == 2
    stamp = (folder / "run_00.npz").stat().st_mtime_ns
    written = (folder / "meta.json").read_text()
    (folder / "meta.json").write_text(written.replace(f'"git_commit": "{meta["git_commit"]}"', '"git_commit": "abc1234"'))
    run_sb3("drive_50mN", runs=2, episodes=1, steps_per_episode=120, greedy_last=1, out=tmp_path, progress=False)
    assert (folder / "run_00.npz").stat().st_mtime_ns == stamp and "sb3 run" not in capsys.readouterr().out
    assert load_sb3_records("drive_50mN", tmp_path)[1]["git_commit"] == "abc1234"  # a finished record is kept as is
    # one run's file alone (processes beside each other), then the record brought to more runs (issue "trust":
    # SB3 at 10 runs): the finished runs are kept and only the new one trains
    assert run_sb3("drive_50mN", runs=4, episodes=1, steps_per_episode=120, greedy_last=1, out=tmp_path,
                   progress=False, only=3) is None
    assert (folder / "run_03.npz").exists() and capsys.readouterr().out.count("sb3 run") == 1
    run_sb3("drive_50mN", runs=4, episodes=1, steps_per_episode=120, greedy_last=1, out=tmp_path, progress=False)
    assert (folder / "run_00.npz").stat().st_mtime_ns == stamp and capsys.readouterr().out.count("sb3 run") == 1
    assert load_sb3_records("drive_50mN", tmp_path)[0]["scores"].shape == (4, 1)
    with pytest.raises(RuntimeError, match="another protocol"):
        run_sb3("drive_50mN", runs=2, episodes=2, steps_per_episode=120, greedy_last=1, out=tmp_path, progress=False)
    assert load_sb3_records("drive_50mN", tmp_path / "none") is None
    from famula_lib.experiments.runs.provenance import check_results

    assert set(meta["behaviour"]) == {"world:drive_50mN"} and meta["depends_on"] == []
    assert check_results(tmp_path) == {}  # current: it depends on the world alone, and the world is unchanged


def test_the_record_stores_its_spec_and_is_found_by_it_not_by_its_folder_s_name(tmp_path):
    folder = run_sb3("drive_50mN", runs=1, episodes=1, steps_per_episode=120, greedy_last=1, out=tmp_path,
                     progress=False, replay=5000)
    meta = json.loads((folder / "meta.json").read_text())
    spec = RunSpec.from_json(meta["spec"])
    assert spec == sb3_spec("drive_50mN", 1, 1, 120, 5000)
    assert (spec.learner, spec.setting, spec.variant, spec.seed) == ("sb3_dqn", "epsilon_greedy", "replay5k", 500)
    assert (spec.protocol.runs, spec.protocol.episodes, spec.protocol.steps_per_episode) == (1, 1, 120)
    assert sb3_options(spec.dqn)["buffer_size"] == 5000 == spec.dqn.replay_capacity
    assert sb3_spec("drive_50mN", 1, replay=1234).variant == "replay_capacity=1234"  # no registered variant of it
    assert load_sb3_records("drive_50mN", tmp_path) is None  # none at the paper's 1500
    folder.rename(folder.parent / "renamed")  # the reader finds it by its spec
    arrays, found = load_sb3_records("drive_50mN", tmp_path, replay=5000)
    assert found["spec"] == meta["spec"] and arrays["scores"].shape == (1, 1)
    shutil.copytree(folder.parent / "renamed", folder.parent / "copy")
    with pytest.raises(ValueError, match="2 SB3 records of replay 5000"):
        load_sb3_records("drive_50mN", tmp_path, replay=5000)


def test_the_committed_records_are_found_by_their_specs_memory():
    for replay, runs in ((None, 5), (100_000, 10)):
        arrays, meta = load_sb3_records("drive_50mN", replay=replay)
        spec = RunSpec.from_json(meta["spec"])
        assert spec.dqn.replay_capacity == (replay or 1500) and spec.protocol.runs == runs == arrays["scores"].shape[0]


def test_the_command_line_runs_as_documented_with_its_progress_bar(tmp_path):
    """`python -m famula_lib.experiments.studies.sb3_baseline` as a user runs it (progress bar on, the default): SB3's own
    bar would need `rich`, which the lock does not hold; ours is tqdm's."""
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "famula_lib.experiments.studies.sb3_baseline", "--runs", "1", "--episodes", "1", "--steps",
           "120", "--out", str(tmp_path)]
    done = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "sb3 run 0" in done.stderr and "episode" in done.stderr  # the bar, on stderr
    arrays, meta = load_sb3_records("drive_50mN", tmp_path)
    assert arrays["scores"].shape == (1, 1) and meta["complete"]
