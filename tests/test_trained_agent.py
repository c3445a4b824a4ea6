"""The trained agent shown (famula_lib/experiments/runs/agents.py, studies/trained_agent.py): a sweep keeps each
learning chunk's final networks; the best and the median run by the records are exported, reload to the same greedy
actions, and play an episode into a GIF with the expected frames. Profile smoke (2 runs x 2 episodes x 100 steps)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image

from famula_lib.experiments.runs import sweep, sweep_tasks
from famula_lib.experiments.runs.agents import TrainedAgent, agents_path, export_agents, load_committed_agent, pick_runs
from famula_lib.experiments.runs.records import RecordError, load_records
from famula_lib.experiments.studies.trained_agent import (
    greedy_episode,
    learner_from,
    play_episode,
    play_figure,
    running_score_figure,
    save_agent_gif,
)


def test_pick_runs_by_the_last_episodes():
    scores = np.array([[50.0, 1.0, 1.0], [0.0, 9.0, 9.0], [0.0, 5.0, 4.0], [0.0, 2.0, 3.0]])
    assert pick_runs(scores, last=2) == {"best": 1, "median": 3}  # means 1, 9, 4.5, 2.5: lower median is 2.5
    assert pick_runs(scores, last=3)["best"] == 0
    with pytest.raises(ValueError, match="last must lie"):
        pick_runs(scores, last=4)
    with pytest.raises(ValueError, match="shape"):
        pick_runs(np.zeros(3))


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("agents")
    tasks = sweep_tasks.plan_sweep("smoke", ["goal"], chunk_runs=1, out=tmp / "res", checkpoint_dir=tmp / "ck")
    assert sweep.run_sweep(tasks, log=tmp / "sweep.log", progress=False).ok
    return tmp


def test_export_reload_and_play(swept, tmp_path):
    path = export_agents("goal", "smoke", "plausible", checkpoint_dir=swept / "ck", out=swept / "res", last=1)
    assert path == agents_path("goal", "smoke", "plausible", swept / "res") and path.exists()
    records = load_records("goal", "smoke", out=swept / "res")
    picks = pick_runs(records.scores, last=1)
    best = TrainedAgent.load(path, "best")
    assert best.run == picks["best"] and best.train_score_last == pytest.approx(records.scores[picks["best"], -1])
    # the exported network is run r's online network of the kept checkpoint: the same Q-values on any state
    state = torch.load(swept / "ck" / "smoke" / "chunks" / f"goal__runs_{best.run:03d}-{best.run:03d}.final.pt",
                       weights_only=False)
    from famula_lib.learner.network import StackedQNetwork

    c = state["trainer"]["agent"]["config"]
    d = best.network.obs_dim
    ref = StackedQNetwork(1, d, hidden=c["hidden"], layers=c["layers"], activation=c["activation"])
    ref.load_state_dict(state["trainer"]["agent"]["online"])
    x = torch.randn(1, 7, d)
    with torch.no_grad():
        np.testing.assert_array_equal(best.network(x, mode="running").numpy(), ref(x, mode="running").numpy())
    frames, score = greedy_episode(best, steps=20, every=5, seed=3)
    assert len(frames) == 5 and frames[0].size == (240, 240) and 0.0 <= score <= 100.0
    assert greedy_episode(best, steps=20, every=5, seed=3)[1] == score  # deterministic
    gif, _ = save_agent_gif(best, tmp_path / "agent.gif", steps=20, every=5)
    with Image.open(gif) as im:
        assert im.n_frames == 5
    with pytest.raises(ValueError, match="role"):
        TrainedAgent.load(path, "worst")


def test_export_needs_the_kept_networks(swept, tmp_path):
    with pytest.raises(RecordError, match="no kept final checkpoint"):
        export_agents("goal", "smoke", "plausible", checkpoint_dir=tmp_path / "empty", out=swept / "res", last=1)


def test_score_reading_modes_from_the_same_starts(swept):
    """Item 7's four modes, from the kept final networks: (a) "as in training" is exactly the next training episode
    (a resumed trainer run on gives the same scores), and the frozen modes do not depend on the learning ones."""
    from famula_lib.experiments.registry.settings import get_protocol, get_setting
    from famula_lib.experiments.studies.score_reading import (
        FOUR,
        _trainer_from,
        play_modes,
        reading_path,
        run_score_reading,
    )

    ckpts = sorted((swept / "ck" / "smoke" / "chunks").glob("goal__runs_*.final.pt"))
    scores = play_modes(ckpts, "goal", "plausible", "smoke")
    assert set(scores) == set(FOUR) and all(v.shape == (2,) for v in scores.values())
    resumed = _trainer_from(ckpts[0], get_setting("goal"), "plausible", get_protocol("smoke"), compile=False)
    assert resumed.run_episode().scores[0] == scores["a"][0]
    again = play_modes(ckpts[:1], "goal", "plausible", "smoke", modes=("c", "d"))
    assert again["c"][0] == scores["c"][0] and again["d"][0] == scores["d"][0]
    path = run_score_reading("goal", "smoke", "plausible", checkpoint_dir=swept / "ck", out=swept / "res")
    assert path == reading_path("goal", "smoke", "plausible", swept / "res")
    import json

    data = json.loads(path.read_text())
    assert data["scores"] == {m: v.tolist() for m, v in scores.items()} and len(data["train_last10"]) == 2

    # issue "trust"'s two more modes: (e) withholds the episode from the replay, (f) jolts the frozen weights by
    # noise of (a)'s update size, measured per run and tensor
    from famula_lib.experiments.studies import score_reading as sr

    rival = play_modes(ckpts, "goal", "plausible", "smoke", modes=sr.RIVAL)
    assert rival["a"].tolist() == scores["a"].tolist() and rival["d"].tolist() == scores["d"].tolist()
    assert rival["update_rms"].shape == (2, 12) and (rival["update_rms"] > 0).all()
    trainer = _trainer_from(ckpts[0], get_setting("goal"), "plausible", get_protocol("smoke"), compile=False)
    sr._set_mode(trainer, "explore", "withheld")
    stored, steps = len(trainer.agent.replay), trainer.agent.steps
    trainer.run_episode()
    assert len(trainer.agent.replay) == stored and trainer.agent.steps == steps + 100 and trainer.agent.updates > 0
    still = _trainer_from(ckpts[0], get_setting("goal"), "plausible", get_protocol("smoke"), compile=False)
    sr._set_mode(still, "explore", "jolted")
    sr._jolt(still, [torch.zeros(1) for _ in still.agent.online.parameters()], seed=0)
    assert still.run_episode().scores[0] == scores["d"][0]  # noise of size 0: exactly the frozen mode
    with pytest.raises(ValueError, match="mode f needs mode a"):
        play_modes(ckpts, "goal", "plausible", "smoke", modes=("f", "a"))


def test_show_agents_gifs_and_occupancy(swept, tmp_path, monkeypatch):
    from famula_lib.experiments.reading import plots
    from famula_lib.experiments.studies.trained_agent import show_agents

    monkeypatch.setattr(plots, "REPO_ROOT", tmp_path)  # figures go to tmp_path/figures/smoke
    text, gifs, fig = show_agents("plausible", "smoke", ("goal_tutoring", "goal"), steps=40, every=10,
                                  out=tmp_path / "empty")
    assert "No trained agents" in text and gifs == [] and fig is None  # nothing exported in this results folder
    export_agents("goal", "smoke", "plausible", checkpoint_dir=swept / "ck", out=swept / "res", last=1)
    text, gifs, fig = show_agents("plausible", "smoke", ("goal_tutoring", "goal"), steps=40, every=10,
                                  out=swept / "res")
    assert [g.name for g in gifs] == ["trained_best_plausible.gif", "trained_median_plausible.gif"]
    assert all(g.parent == tmp_path / "figures" / "smoke" and g.exists() for g in gifs)
    assert text.count("run** (run") == 2
    assert [ax.get_title().split(":")[0] for ax in fig.axes if ax.images][-1] == "random policy"
    assert len([ax for ax in fig.axes if ax.images]) == 3


def test_reading_summary_names_the_cause():
    from famula_lib.experiments.studies.score_reading import MODES, reading_figure, reading_summary

    base = {"setting": "goal", "world": "drive_50mN", "modes": {m: MODES[m][2] for m in "abcd"}}
    adapt = {**base, "scores": {"a": [20, 22, 18, 21], "b": [15, 14, 16, 15], "c": [3, 4, 2, 3], "d": [4, 5, 3, 4]}}
    text = reading_summary(adapt)
    assert "(a) as in training 20.2 %" in text and "mostly within-episode adaptation" in text
    explore = {**base, "scores": {"a": [10, 11, 9, 10], "b": [3, 3, 2, 3], "c": [3, 2, 3, 2], "d": [9, 10, 9, 11]}}
    assert "mostly exploration" in reading_summary(explore)
    noise = {**base, "scores": {"a": [5, 1, 9, 3], "b": [4, 6, 2, 8], "c": [3, 7, 5, 1], "d": [6, 2, 8, 4]}}
    assert "Neither" in reading_summary(noise)
    fig = reading_figure(adapt)
    assert len(fig.axes[0].patches) == 4


def test_play_episode_greedily_and_with_learning_on(swept):
    """Item 6: a trained agent plays one episode greedily (learning off: the greedy reading's episode, the same score
    as greedy_episode's) and one with learning on (updates as in training once the replay holds learning_starts
    steps), with the score so far after every step and frames at evenly spaced steps; the agent itself is not
    changed by playing."""
    path = export_agents("goal", "smoke", "plausible", checkpoint_dir=swept / "ck", out=swept / "res", last=1)
    agent = TrainedAgent.load(path, "best")
    before = {k: v.clone() for k, v in agent.network.state_dict().items()}
    frozen = play_episode(agent, steps=30, seed=2, frames=4)
    assert frozen.frame_steps == [1, 11, 20, 30] and len(frozen.frames) == 4
    assert frozen.frames[0].shape == (384, 384, 3) and frozen.frames[0].dtype == np.uint8
    assert frozen.running.shape == (30,) and frozen.updates == 0 and not frozen.learning
    assert np.all((frozen.running >= 0) & (frozen.running <= 100))
    assert frozen.score == pytest.approx(greedy_episode(agent, steps=30, seed=2, every=10)[1])
    c = agent.config
    learning = play_episode(agent, learning=True, steps=120, seed=2, frames=3)
    due = sum(1 for s in range(1, 121) if s >= c["learning_starts"] and s % c["train_frequency"] == 0)
    assert learning.updates == due > 0 and learning.frame_steps == [1, 60, 120] and learning.label.endswith("on")
    again = play_episode(agent, learning=True, steps=120, seed=2, frames=3)
    np.testing.assert_array_equal(again.running, learning.running)  # deterministic from (agent, seed)
    for k, v in agent.network.state_dict().items():
        assert torch.equal(v, before[k]), k
    explore = play_episode(agent, policy="explore", steps=20, seed=2, frames=2)
    assert explore.policy == "explore" and explore.updates == 0
    dqn = learner_from(agent, seed=2)
    x = np.random.default_rng(0).normal(size=(1, agent.network.obs_dim)).astype(np.float32)
    assert dqn.greedy(x)[0] == agent.act(x[0])  # the learner starts from the trained network
    fig = play_figure(frozen, columns=2)
    titled = [ax.get_title() for ax in fig.axes if ax.images]
    assert len(titled) == 4 and all("score so far" in t for t in titled)
    assert fig.get_size_inches()[0] * fig.dpi / 2 >= 320  # each panel at least 320 pixels wide
    assert len(running_score_figure([frozen, learning]).axes[0].lines) == 4
    with pytest.raises(ValueError, match="policy"):
        play_episode(agent, policy="random")


def test_the_committed_agent_of_the_chosen_world_plays(tmp_path):
    agent = load_committed_agent()  # results/drive_50mN/full/goal_tutoring_penalty/agents.pt
    assert (agent.world, agent.setting, agent.role) == ("drive_50mN", "goal_tutoring_penalty", "best")
    play = play_episode(agent, steps=25, seed=0, frames=2)
    assert play.running.shape == (25,) and len(play.frames) == 2
    with pytest.raises(FileNotFoundError, match="export"):
        load_committed_agent(out=tmp_path)


def test_mode_f_noise_of_a_run_does_not_depend_on_its_batch():
    from types import SimpleNamespace

    from famula_lib.experiments.studies.score_reading import _jolt
    from famula_lib.learner.network import StackedQNetwork

    def delta(run_ids):
        net = StackedQNetwork(len(run_ids), 10)
        with torch.no_grad():  # the same start in every run (rounding of p + noise depends on p)
            for p in net.parameters():
                p.zero_()
        before = [p.detach().clone() for p in net.parameters()]
        trainer = SimpleNamespace(agent=SimpleNamespace(online=net), run_ids=run_ids)
        _jolt(trainer, [torch.full((len(run_ids),), 0.1) for _ in before], seed=5)
        trainer.agent.learn()
        trainer.agent.learn()
        return [(p.detach() - b)[-1] for p, b in zip(net.parameters(), before)]

    alone, batched = delta([17]), delta([8, 17])
    assert all(torch.equal(a, b) for a, b in zip(alone, batched)) and alone[0].abs().max() > 0


def test_still_tail_reads_how_the_score_ends():
    from types import SimpleNamespace

    from famula_lib.experiments.studies.trained_agent import still_tail

    moved = np.array([1, 1, 0, 1, 0, 0, 0, 0, 0, 0], dtype=float)  # a hand moves in steps 1, 2 and 4, then never
    play = SimpleNamespace(running=100.0 * np.cumsum(moved) / np.arange(1, 11), step_duration=0.1)
    tail = still_tail(play)
    assert tail["peak"] == 100.0 and tail["peak_s"] == pytest.approx(0.1)
    assert tail["end"] == pytest.approx(30.0) and tail["still_s"] == pytest.approx(0.6)
    assert tail["episode_s"] == pytest.approx(1.0)


def test_the_committed_agent_parks_at_the_pivot_greedily():
    """Issue "course", item 2: the best run of the chosen world, played greedily with learning off from reset(seed=0)
    (notebook 06's first episode), stops every hand for the last stretch of the episode with the fingertip at the
    clock's pivot, and the reading says so from the numbers."""
    from famula_lib.experiments.studies.trained_agent import parked_reading, still_tail

    agent = load_committed_agent()
    play = play_episode(agent, seed=0, frames=1)
    tail = still_tail(play)
    assert tail["still_s"] > 0.5 * tail["episode_s"] and tail["peak"] > 2 * tail["end"]
    text = parked_reading(agent, play)
    assert "parked at the clock's pivot" in text and f"falls to {tail['end']:.1f} %" in text
