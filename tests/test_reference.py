"""The same maths, made fast: the reference learner (famula_lib/learner/reference.py: one run, nn.Module, autograd,
torch.optim.Adam) against the batched DoubleDQN with R = 1 (stacked weights, hand-written backward, fused Adam,
counter-based streams, target cache).

Both start from the same weights and see the same transitions; the reference learner is given the random numbers the
fast one draws from its seed (one exploration uniform per step, the replay indices and the dropout masks of every
update). After a few hundred updates they must choose the same actions and hold the same weights, normalisation
statistics, target network and Q-values.

Tolerance (float32): rtol 1e-4 with atol 1e-5 for Q-values, TD losses, normalisation statistics and weights; for the
weights of the L1 case atol 5e-5 (5 % of one Adam step, lr = 1e-3); for pi(. | s_t), atol 1e-5 / T_end = 1e-3, since
eq. 10 divides Q's differences by T. The two paths round differently (batched against plain matmuls, hand-written
against autograd's backward, torch's fused Adam against torch.optim.Adam), so they agree to round-off, not to the
bit: after 221 updates the largest weight difference is ~1e-6 (weights are of order 0.1), Q-values and TD losses
differ by ~1e-6, pi by up to 5e-5. L1's gradient lambda / n sign(theta) jumps where a weight crosses 0: when one
passes within round-off of 0, the two paths can take opposite signs for one update, and Adam's momentum carries that
difference (2 lambda / n = 5e-6 in the gradient) into an offset that stays: one of the 38,886 weights here, from
update 213 on, 8.8e-6 at the end and 1.5e-5 twenty updates later -- hence the L1 weights' wider atol. A 1 % change of
the learning rate, or gamma 0.98 for 0.99, moves the weights by 5e-3 to 1e-2 within 61 updates: about 100 times the
widest tolerance (the negative checks below).
"""

import numpy as np
import pytest
import torch

from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.recording import Recorder
from famula_lib.learner.reference import ReferenceDQN
from famula_lib.learner.streams import CounterStreams, run_stream_seeds

torch.set_num_threads(1)

RTOL, ATOL = 1e-4, 1e-5
CELLS = 5
OBS_DIM = 2 * CELLS
STEPS = 240  # updates from step 20 on: 221
BASE = DQNConfig(learning_starts=20, tau=50, anneal_episodes=1.0, replay_capacity=200)


class Walk:
    """Cells 0..4 in a row. Action 0 moves right, 1 left, 2-5 stay; reaching cell 4 pays 1 and puts the walker back
    on a random cell. The observation is the previous and the current cell, one-hot, plus a little noise (the two
    frames of eq. 8)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)
        self.prev = self.cell = 0

    def obs(self) -> np.ndarray:
        o = 0.05 * self.rng.standard_normal(OBS_DIM).astype(np.float32)
        o[self.prev] += 1.0
        o[CELLS + self.cell] += 1.0
        return o

    def step(self, action: int) -> tuple[np.ndarray, float]:
        self.prev = self.cell
        self.cell = min(self.cell + 1, CELLS - 1) if action == 0 else max(self.cell - 1, 0) if action == 1 else self.cell
        reward = 0.0
        if self.cell == CELLS - 1:
            reward, self.prev, self.cell = 1.0, self.cell, int(self.rng.integers(0, CELLS - 1))
        return self.obs(), reward


class FastDraws:
    """The random numbers DoubleDQN draws for a run, reproduced from the run's seed as agent.py draws them: one
    exploration uniform per act(); per update, batch_size replay uniforms (slot floor(u * size)) and, with dropout,
    one torch.rand(layers, batch, hidden) from the dropout generator (kept where u >= rho, scaled by 1 / (1 - rho))."""

    def __init__(self, seed: int, config: DQNConfig):
        st = run_stream_seeds(seed)
        self.config = config
        self.explore, self.replay = CounterStreams([st["explore"]]), CounterStreams([st["replay"]])
        self.dropout = torch.Generator().manual_seed(st["dropout"])

    def uniform(self) -> float:
        return float(self.explore.uniforms(1)[0, 0])

    def indices(self, size: int) -> np.ndarray:
        u = self.replay.uniforms(self.config.batch_size)[0]
        return np.minimum((u * size).astype(np.int64), size - 1)

    def masks(self) -> list[torch.Tensor] | None:
        c = self.config
        if c.regularisation != "dropout" or c.dropout_rate == 0:
            return None
        u = torch.rand(c.layers, c.batch_size, c.hidden, generator=self.dropout)
        return list((u >= c.dropout_rate).float() / (1 - c.dropout_rate))


def run_both(config: DQNConfig, ref_config: DQNConfig | None = None, target_cache: bool | None = None,
             seed: int = 7, steps: int = STEPS):
    """Drive both learners on one Walk with the fast learner's actions; returns (fast, ref, mismatched actions, the
    largest difference of their action distributions pi(. | s_t), the TD losses of both per update)."""
    fast = DoubleDQN(config, 1, OBS_DIM, seeds=[seed], target_cache=target_cache)
    ref = ReferenceDQN(ref_config or config, OBS_DIM)
    ref.load_network(fast.online.network(0))
    draws, env = FastDraws(seed, config), Walk(seed)
    obs, mismatches, pi_difference, losses = env.obs(), 0, 0.0, []
    for t in range(steps):
        progress = t / 100  # episodes of 100 steps: eps or T anneals over the first 100 steps
        a_fast, p_fast = fast.act(obs[None], progress)
        a_ref, p_ref = ref.act(obs, progress, u=draws.uniform())
        mismatches += int(a_ref != a_fast[0])
        pi_difference = max(pi_difference, float(np.abs(p_ref.numpy() - p_fast[0]).max()))
        nxt, reward = env.step(int(a_fast[0]))
        fast.observe(obs[None], a_fast, np.array([reward], np.float32), nxt[None])
        ref.observe(obs, a_fast[0], reward, nxt)
        assert fast.ready() == ref.ready()
        if ref.ready():
            td_ref = ref.learn(indices=draws.indices(len(ref.replay)), dropout_masks=draws.masks())
            losses.append((fast.learn()[0], td_ref))
        obs = nxt
    assert fast.updates == len(losses) == steps - config.learning_starts + 1
    return fast, ref, mismatches, pi_difference, np.array(losses)


def weight_difference(fast: DoubleDQN, ref: ReferenceDQN) -> float:
    """The largest difference between the two learners' online weights and biases."""
    return max(max((lin.weight - w[0].T).abs().max().item(), (lin.bias - b[0, 0]).abs().max().item())
               for lin, w, b in zip(ref.q.linears, fast.online.weights, fast.online.biases, strict=True))


def assert_same(fast: DoubleDQN, ref: ReferenceDQN, weight_atol: float = ATOL) -> None:
    rtol, atol = RTOL, ATOL
    for net, stacked in ((ref.q, fast.online), (ref.q_target, fast.target)):
        for lin, w, b in zip(net.linears, stacked.weights, stacked.biases, strict=True):
            torch.testing.assert_close(lin.weight, w[0].T, rtol=rtol, atol=weight_atol)
            torch.testing.assert_close(lin.bias, b[0, 0], rtol=rtol, atol=weight_atol)
        torch.testing.assert_close(net.running_mean, stacked.running_mean[0, 0], rtol=rtol, atol=atol)
        torch.testing.assert_close(net.running_var, stacked.running_var[0, 0], rtol=rtol, atol=atol)
    probe = np.stack([Walk(s).obs() for s in range(64)])
    torch.testing.assert_close(ref.q_values(probe), torch.from_numpy(fast.q_values(probe[None])[0]),
                               rtol=rtol, atol=atol)


L1_WEIGHT_ATOL = 5e-5  # see the module docstring
PI_ATOL = ATOL / BASE.temperature_end  # eq. 10 divides Q's differences by T, down to 0.01 (measured: up to 5e-5)
CASES = {  # changes to BASE, and whether the fast learner keeps its target cache
    "boltzmann-l1-huber": ({}, None),
    "epsilon-l2-mse-no-cache": ({"exploration": "epsilon_greedy", "regularisation": "l2", "loss": "mse"}, False),
    "boltzmann-dropout-huber": ({"regularisation": "dropout"}, None),
    "epsilon-dropout-mse": ({"exploration": "epsilon_greedy", "regularisation": "dropout", "loss": "mse"}, None),
    "dqn-target-no-regulariser": ({"target": "dqn", "regularisation": "none"}, None),
    "dqn-target-relu-no-regulariser": ({"target": "dqn", "activation": "relu", "regularisation": "none"}, None),
    # our learner configured as SB3's DQN (issue "trust"): raw inputs, the whole gradient clipped (at a norm this toy
    # reaches), eq. 4, no regulariser; and clipping beside L1 and the input normalisation
    "sb3-like-raw-inputs-clipped": ({"target": "dqn", "regularisation": "none", "exploration": "epsilon_greedy",
                                     "input_normalisation": "none", "max_grad_norm": 0.5}, False),
    "double-l1-clipped": ({"max_grad_norm": 0.5}, None),
}


@pytest.mark.parametrize("name", list(CASES))
def test_reference_and_batched_learner_agree(name):
    changes, cache = CASES[name]
    config = BASE.replace(**changes)
    fast, ref, mismatches, pi_difference, losses = run_both(config, target_cache=cache)
    assert fast.target_cache == (cache is None)  # None: on, for this replay of 200 against tau x batch = 1600
    assert mismatches == 0 and pi_difference < PI_ATOL  # the same 240 actions, drawn from the same pi(. | s_t)
    assert fast.target_copies == ref.steps // BASE.tau == 4
    np.testing.assert_allclose(losses[:, 0], losses[:, 1], rtol=RTOL, atol=ATOL)
    assert_same(fast, ref, weight_atol=L1_WEIGHT_ATOL if config.regularisation == "l1" else ATOL)


@pytest.mark.parametrize("change", [{"learning_rate": 1.01e-3}, {"gamma": 0.98}])
def test_a_different_hyperparameter_is_detected(change):
    fast, ref, _, _, _ = run_both(BASE, ref_config=BASE.replace(**change), steps=80)
    assert weight_difference(fast, ref) > 20 * L1_WEIGHT_ATOL  # measured: 5.5e-3 (gamma), 1.1e-2 (learning rate)
    with pytest.raises(AssertionError):
        assert_same(fast, ref, weight_atol=L1_WEIGHT_ATOL)


def test_reference_learner_on_its_own_draws():
    """Without given draws the reference learner draws from its own seed: same seed, same run; another, another."""
    config = BASE.replace(regularisation="dropout", learning_starts=10)

    def run(seed):
        ref, env = ReferenceDQN(config, OBS_DIM, seed=seed), Walk(0)
        obs = env.obs()
        for t in range(40):
            action, probs = ref.act(obs, t / 100)
            nxt, reward = env.step(action)
            ref.observe(obs, action, reward, nxt)
            ref.learn()
            obs = nxt
        assert torch.allclose(probs.sum(), torch.tensor(1.0)) and ref.entropy(obs[None]).shape == (1,)
        return torch.cat([p.detach().flatten() for p in ref.q.parameters()])

    first = run(1)
    assert torch.equal(first, run(1)) and not torch.allclose(first, run(2))


# ------------------------------------------------------------------------------------------------ the training loop
class Paid(Recorder):
    """The walk's score, read by a recorder of the test's own (the loop knows no clock): % of the steps that paid."""

    def begin(self, infos, greedy=False):
        self.paid = []

    def step(self, index, info, terminated, truncated):
        self.paid.append(info["paid"])

    def end(self):
        return {"scores": np.array([100.0 * np.mean(self.paid)])}


def _walk_factory(steps: int):
    """The Walk above as a Gymnasium-style environment, whose ``info["paid"]`` only :class:`Paid` reads."""
    from gymnasium import spaces

    class WalkEnv:
        action_space = spaces.Discrete(6)

        def reset(self, seed=None):
            self.walk, self.t = Walk(seed), 0
            return self.walk.obs(), {}

        def step(self, action):
            obs, reward = self.walk.step(int(action))
            self.t += 1
            return obs, reward, False, self.t >= steps, {"paid": reward > 0}

    return WalkEnv


def test_train_reference_records_every_episode_and_knows_no_clock():
    from famula_lib.learner.reference import RECORD_FIELDS, train_reference

    config = BASE.replace(learning_starts=10, anneal_episodes=3.0)
    records = train_reference(config, _walk_factory(40), episodes=3, steps_per_episode=40, seed=3, recorder=Paid())
    assert set(records) == set(RECORD_FIELDS) and all(v.shape == (3,) for v in records.values())
    np.testing.assert_array_equal(records["episode"], [1, 2, 3])
    np.testing.assert_array_equal(records["updates"], [31, 71, 111])  # one per step from step 10 on
    assert np.isfinite(records["td_loss"]).all() and ((records["score"] >= 0) & (records["score"] <= 100)).all()
    np.testing.assert_allclose(records["exploration"], [0.67, 0.34, 0.01], atol=1e-9)  # T: 1 -> 0.01 over 3 episodes


def test_train_reference_is_deterministic():
    from famula_lib.experiments.studies.reference_run import world_env_factory
    from famula_lib.learner.reference import train_reference
    from famula_lib.world.recording import ClockRecorder

    config = DQNConfig(learning_starts=10, anneal_episodes=1.0)

    def run(seed):
        records = train_reference(config, world_env_factory("drive_100mN", 60), 2, 60, seed=seed,
                                  recorder=ClockRecorder())
        return {k: v for k, v in records.items() if k != "seconds"}

    first, again, other = run(0), run(0), run(1)
    for key in first:
        np.testing.assert_array_equal(first[key], again[key], err_msg=key)
    assert not np.array_equal(first["td_loss"], other["td_loss"])


def test_command_line_tiny_run(tmp_path, capsys):
    import json

    from famula_lib.experiments.studies.reference_run import main

    out = tmp_path / "run.json"
    argv = ["--world", "drive_100mN", "--episodes", "2", "--steps", "50", "--seed", "0", "--replay", "1000",
            "--learning-starts", "10", "--anneal-episodes", "1", "--random-episodes", "2", "--no-progress",
            "--out", str(out)]
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "changes to DQNConfig's defaults: {'replay_capacity': 1000, 'learning_starts': 10, 'anneal_episodes': 1.0}" \
        in printed
    assert "random policy in drive_100mN:" in printed
    lines = [line for line in printed.splitlines() if line.startswith("episode ")]
    assert len(lines) == 2 and all("score" in line and "TD loss" in line for line in lines)
    doc = json.loads(out.read_text())
    assert doc["world"] == "drive_100mN" and doc["config"]["replay_capacity"] == 1000
    records = doc["records"]
    assert records["episode"] == [1, 2] and records["updates"] == [41, 91]
    assert all(0 <= s <= 100 for s in records["score"]) and all(loss > 0 for loss in records["td_loss"])
    assert f"{records['score'][0]:5.1f} %" in lines[0]
    assert len(doc["random"]["scores"]) == 2


@pytest.mark.parametrize(("argv", "message"), [
    (["--episodes", "0"], "--episodes: must be an integer >= 1, got 0"),
    (["--episodes", "many"], "--episodes: must be an integer >= 1, got 'many'"),
    (["--world", "moon"], "argument --world: invalid choice: 'moon'"),
    (["--gamma", "2"], "DQNConfig.gamma must lie in [0, 1], got 2.0"),
    (["--loss", "l3"], "argument --loss: invalid choice: 'l3'"),
    (["--out", "run.txt"], "--out must name a .json file"),
    (["--learning-rate", "fast"], "argument --learning-rate: invalid float value: 'fast'"),
])
def test_command_line_bad_arguments_exit_2_with_a_message(argv, message, capsys):
    from famula_lib.experiments.studies.reference_run import main

    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    assert message in capsys.readouterr().err


def test_teaching_run_sizes_random_band_and_figure():
    from famula_lib.experiments.studies.reference_run import (
        TEACHING_RUNS,
        random_band,
        teaching_config,
        teaching_run,
        training_figure,
    )

    assert teaching_run("smoke").steps_per_episode * teaching_run("smoke").episodes <= 500  # seconds, for nbval
    assert set(TEACHING_RUNS) >= {"smoke", "quick", "full"}
    with pytest.raises(ValueError, match="unknown profile 'huge'.*valid"):
        teaching_run("huge")
    assert teaching_config().replay_capacity == 100_000 and teaching_config(gamma=0.9).gamma == 0.9
    band = random_band("drive_100mN", episodes=2, steps_per_episode=100, seed=0)
    assert band.scores.shape == (2,) and band.mean == pytest.approx(band.scores.mean()) and band.std >= 0
    assert "random policy in drive_100mN" in str(band)
    records = {"episode": np.array([1.0, 2.0]), "score": np.array([10.0, 30.0]), "td_loss": np.array([0.1, np.nan])}
    fig = training_figure(records, band, title="t", anneal_episodes=1.0)
    assert len(fig.axes) == 2 and fig.axes[0].get_title() == "t"
    import matplotlib.pyplot as plt

    plt.close(fig)


def test_the_run_reading_says_when_the_curve_leaves_the_random_band():
    from famula_lib.experiments.studies.reference_run import RandomBand, run_reading

    band = RandomBand("w", np.array([18.0, 22.0]))  # 20.0 +- 2.0 %: the band's top is 22.0 %
    records = {"episode": np.arange(1.0, 7.0), "score": np.array([23.0, 15.0, 21.0, 30.0, 25.0, 45.0]),
               "td_loss": np.array([0.1, 0.12, 0.15, 0.2, 0.22, 0.25])}
    text = run_reading(records, band)  # episode 1 above the top is noise: the curve leaves the band at episode 4
    assert text.startswith("Against the random band (20.0 +- 2.0 % over 2 episodes, its top 22.0 %), the training")
    assert "within reach of the random policy in episodes 1-3 (15-23 %)" in text
    assert "from episode 4 on above the band's top (25-45 %), ending at 45 % in episode 6" in text
    assert text.endswith("0.10 to 0.25.")
    flat = run_reading({**records, "score": np.array([19.0, 30.0, 19.0, 19.0, 19.0, 21.0])}, band)
    assert "did not stay above the band: it scored 19-30 % and ended at 21 % in episode 6" in flat
    early = run_reading({**records, "score": np.full(6, 40.0)}, band)
    assert "above the band's top in every episode, ending at 40 %" in early
