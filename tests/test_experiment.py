"""Settings, resumable runs and their records, through the Python API and the command line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from famula_lib.experiments import experiment
from famula_lib.experiments.experiment import SETTINGS, RecordError, get_setting, load_records, run_setting
from famula_lib.learner.training import LockstepTrainer

BEST = experiment.BEST


def test_registry_holds_the_papers_settings_each_one_change_from_the_best():
    assert {"goal", "goal_tutoring", BEST, "epsilon_greedy", "no_regularization", "dropout", "l2", "random"} <= set(
        SETTINGS)
    best = get_setting(BEST).config()
    assert (best.exploration, best.regularisation) == ("boltzmann", "l1")
    assert get_setting("epsilon_greedy").config().exploration == "epsilon_greedy"
    assert get_setting("dropout").config().regularisation == "dropout"
    assert get_setting("goal").rewards == ("goal",)
    with pytest.raises(ValueError, match="valid settings"):
        get_setting("curiosity")


def test_a_run_killed_between_episodes_resumes_to_the_same_records(tmp_path, monkeypatch):
    reference = run_setting(BEST, "smoke", out=tmp_path / "a", checkpoint_dir=tmp_path / "ca", progress=False)

    original = LockstepTrainer.run_episode

    def killed_in_episode_1(self):
        if self.episode == 1:
            raise KeyboardInterrupt("killed")  # the process dies in episode 1: its in-memory state is lost
        return original(self)

    monkeypatch.setattr(LockstepTrainer, "run_episode", killed_in_episode_1)
    with pytest.raises(KeyboardInterrupt):
        run_setting(BEST, "smoke", out=tmp_path / "b", checkpoint_dir=tmp_path / "cb", progress=False)
    assert not (tmp_path / "b" / "smoke" / BEST / "records.npz").exists()
    assert (tmp_path / "cb" / "smoke" / f"{BEST}.pt").exists()
    monkeypatch.setattr(LockstepTrainer, "run_episode", original)
    resumed = run_setting(BEST, "smoke", out=tmp_path / "b", checkpoint_dir=tmp_path / "cb", progress=False)
    assert set(resumed.arrays) == set(reference.arrays)
    for name, values in reference.arrays.items():
        np.testing.assert_array_equal(resumed.arrays[name], values, err_msg=name)
    assert not (tmp_path / "cb" / "smoke" / f"{BEST}.pt").exists()  # superseded by the finished records


def test_a_finished_setting_is_loaded_not_run_again(tmp_path, monkeypatch):
    first = run_setting("goal", "smoke", out=tmp_path, checkpoint_dir=tmp_path / "c", progress=False)

    def refuse(*args, **kwargs):
        raise AssertionError("a finished setting must not be trained again")

    monkeypatch.setattr(LockstepTrainer, "__init__", refuse)
    again = run_setting("goal", "smoke", out=tmp_path, checkpoint_dir=tmp_path / "c", progress=False)
    np.testing.assert_array_equal(first.scores, again.scores)
    assert first.scores.shape == (2, 2) and first.greedy_scores.shape == (2, 2)


def test_mismatched_and_corrupt_records_are_reported_with_their_path(tmp_path):
    run_setting("random", "smoke", out=tmp_path, progress=False)
    meta_path = tmp_path / "smoke" / "random" / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta_path.write_text(json.dumps({**meta, "fingerprint": "something-else"}))
    with pytest.raises(RecordError, match=str(meta_path)):
        run_setting("random", "smoke", out=tmp_path, progress=False)
    assert json.loads(meta_path.read_text())["fingerprint"] == "something-else"  # left untouched
    meta_path.write_text(json.dumps(meta))
    (tmp_path / "smoke" / "random" / "records.npz").write_bytes(b"not a zip file")
    with pytest.raises(RecordError, match="corrupt record"):
        load_records("random", "smoke", out=tmp_path)
    with pytest.raises(RecordError, match="no finished records"):
        load_records("goal", "smoke", out=tmp_path)


def test_random_baseline_uses_the_learners_episodes_and_learns_nothing(tmp_path):
    rec = run_setting("random", "smoke", out=tmp_path, progress=False)
    np.testing.assert_array_equal(rec.scores, rec.greedy_scores)
    assert rec.scores.shape == (2, 2) and np.all(np.isnan(rec.mean_loss))


def test_command_line_trains_and_names_bad_input(tmp_path):
    ok = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--setting", "random", "--profile", "smoke",
                         "--out", str(tmp_path), "--no-progress"], capture_output=True, text=True, check=False)
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "smoke" / "random" / "records.npz").exists()
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--setting", "nope", "--profile", "smoke"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "valid settings" in bad.stderr
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--profile", "huge"], capture_output=True,
                         text=True, check=False)
    assert bad.returncode == 2 and "valid profiles" in bad.stderr
    helptext = subprocess.run([sys.executable, "-m", "famula_lib", "--help"], capture_output=True, text=True, check=False)
    assert helptext.returncode == 0 and "train" in helptext.stdout
