"""Settings, resumable runs and their records, through the Python API and the command line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from famula_lib.experiments.registry.settings import BEST, SETTINGS, get_setting
from famula_lib.experiments.runs.records import RecordError, load_records, run_setting
from famula_lib.learner.training import LockstepTrainer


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
    """Resuming from the checkpoint written after every episode gives the uninterrupted run's records, bit for bit:
    training_path.train_resumably, which run_setting, run_group and the sweep's chunks all call (a chunk's own
    checkpoint: test_sweep.py::test_a_task_killed_between_episodes_resumes_from_its_checkpoint)."""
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
    """Each random episode starts where the learners' episode (seed, run, episode) starts, with uniform actions from
    the run's own stream: replayed here by hand through the public env."""
    from famula_lib.learner.streams import env_seed, run_seed
    from famula_lib.world.env import ClockTableEnv

    rec = run_setting("random", "smoke", out=tmp_path, progress=False)
    assert rec.scores.shape == (2, 2) and np.all(np.isnan(rec.mean_loss))
    env = ClockTableEnv(max_steps=100)
    for r in range(2):
        for e in range(2):
            env.reset(seed=env_seed(0, r, e))
            actions = np.random.default_rng([run_seed(0, r), e]).integers(6, size=100)
            moving = [env.step(int(a))[4]["moving"] for a in actions]
            assert rec.scores[r, e] == pytest.approx(100.0 * np.mean(moving))


def test_the_command_line_as_a_user_runs_it():
    """The one real ``python -m famula_lib`` process: the entry point runs the CLI and exits with its status (the
    CLI's work itself is tested in process below)."""
    bad = subprocess.run([sys.executable, "-m", "famula_lib", "train", "--setting", "nope", "--profile", "smoke"],
                         capture_output=True, text=True, check=False)
    assert bad.returncode == 2 and "valid settings" in bad.stderr


def test_command_line_trains_and_names_bad_input(tmp_path, capsys):
    from famula_lib.experiments.command.cli import main

    assert main(["train", "--setting", "random", "--profile", "smoke", "--out", str(tmp_path), "--no-progress"]) == 0
    assert (tmp_path / "drive_50mN" / "smoke" / "random" / "records.npz").exists()  # the default: the chosen world
    assert not (tmp_path / "smoke").exists()  # (the first world's records go to results/<profile>/: --world plausible)
    capsys.readouterr()
    assert main(["train", "--setting", "nope", "--profile", "smoke"]) == 2
    assert "valid settings" in capsys.readouterr().err
    assert main(["train", "--profile", "huge"]) == 2
    assert "valid profiles" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0 and "train" in capsys.readouterr().out


def test_a_group_writes_the_records_each_task_would_write_alone(tmp_path):
    """Tasks of two worlds and two reward schemes trained as one lock-step batch give each task's own records: the
    scores, returns and visits exactly, the loss and entropy means to float rounding (the batch sums differently)."""
    from famula_lib.experiments.registry.settings import variant_setting
    from famula_lib.experiments.runs.groups import run_group
    from famula_lib.experiments.runs.records import run_setting

    a = variant_setting("goal_tutoring_penalty", "faithful", "drive_50mN")
    b = variant_setting("goal", "faithful", "drive_75mN")
    grouped = run_group([(a, "drive_50mN"), (b, "drive_75mN")], "smoke", out=tmp_path / "g", seed=100,
                        progress=False)
    alone = [run_setting(a, "smoke", out=tmp_path / "a", seed=100, world="drive_50mN", progress=False),
             run_setting(b, "smoke", out=tmp_path / "a", seed=100, world="drive_75mN", progress=False)]
    for g, s in zip(grouped, alone):
        for name in ("scores", "greedy_scores", "returns", "positions"):
            np.testing.assert_array_equal(g.arrays[name], s.arrays[name])
        for name in ("mean_loss", "mean_entropy", "entropy_near", "entropy_far"):
            np.testing.assert_allclose(g.arrays[name], s.arrays[name], rtol=1e-6, atol=1e-9)
        assert g.meta["world"] == s.meta["world"] and g.meta["fingerprint"] == s.meta["fingerprint"]
    assert grouped[0].meta["world"] == "drive_50mN" and grouped[1].setting.rewards == ("goal",)
    with pytest.raises(ValueError, match="share the learner's config"):
        run_group([(a, "drive_50mN"), (variant_setting("goal", "replay100k", "drive_50mN"), "drive_50mN")], "smoke",
                  out=tmp_path / "x", seed=100, progress=False)


def test_records_of_one_world_are_never_read_as_another_worlds(tmp_path):
    from famula_lib.experiments.registry.settings import variant_setting
    from famula_lib.experiments.runs.records import RecordError, load_records, run_setting, setting_dir

    s = variant_setting("random", "faithful", "drive_50mN")
    run_setting(s, "smoke", out=tmp_path, seed=0, world="drive_50mN", progress=False)
    folder = setting_dir(s, "smoke", tmp_path, "drive_75mN")
    folder.parent.mkdir(parents=True)
    import shutil

    shutil.copytree(setting_dir(s, "smoke", tmp_path, "drive_50mN"), folder)
    with pytest.raises(RecordError, match="world"):
        load_records(s, "smoke", tmp_path, 0, world="drive_75mN")


def test_settings_that_share_the_learners_config_train_as_one_batch():
    from famula_lib.experiments.command.cli import batches

    names = ["goal", "epsilon_greedy", "goal_tutoring", "random", "goal_tutoring_penalty", "l2"]
    assert batches(names, "teach", "drive_50mN") == [("goal", "goal_tutoring", "goal_tutoring_penalty"),
                                                     ("epsilon_greedy",), ("random",), ("l2",)]
    assert batches(["random", "goal"]) == [("random",), ("goal",)]


def test_the_command_lines_batch_trains_the_settings_as_one_group(tmp_path):
    """``python -m famula_lib train --batch`` (in process) hands the settings that share the learner's config to
    run_group as one group, with the world, variant, seed and folder asked (that a group's records are each task's
    alone: test_a_group_writes_the_records_each_task_would_write_alone)."""
    from famula_lib.experiments.command.cli import main
    from famula_lib.experiments.registry.settings import variant_setting

    assert main(["train", "--world", "drive_50mN", "--profile", "smoke", "--variant", "teach", "--seed", "5",
                 "--no-progress", "--setting", "goal", "--setting", "goal_tutoring", "--out", str(tmp_path),
                 "--batch"]) == 0
    settings = [variant_setting(name, "teach", "drive_50mN") for name in ("goal", "goal_tutoring")]
    for s in settings:
        got = load_records(s, "smoke", tmp_path, seed=5, world="drive_50mN")
        assert got.meta["trained_in_group"] == [f"{t.name} in drive_50mN" for t in settings]
        assert got.scores.shape == (2, 2)
