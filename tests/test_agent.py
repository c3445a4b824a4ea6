"""Double DQN (eq. 5) and its pieces: targets, loss, regularisers, Adam, target copies, per-run independence,
determinism, checkpoints, and learning a small MDP whose optimum is known."""

import copy

import numpy as np
import pytest
import torch
from _fakes import Chain

from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.kernel import StackedAdam, _adam_, _fused_adam_step
from famula_lib.learner.losses import double_dqn_target, dqn_target, regularisation_penalty, td_loss
from famula_lib.learner.network import StackedQNetwork

torch.set_num_threads(1)  # the project's default (one thread per process); 2-core CI


def _run(agent, envs, steps, steps_per_episode=200, learn="learn"):
    """Drive ``agent`` on ``envs`` for ``steps`` steps; returns the actions taken ``(steps, R)``."""
    obs = np.stack([e._obs() for e in envs])
    taken = []
    for t in range(steps):
        actions, probs = agent.act(obs, (agent.steps + 0.0) / steps_per_episode)
        assert probs.shape == (len(envs), 6) and np.allclose(probs.sum(1), 1, atol=1e-5)
        out = [e.step(int(a)) for e, a in zip(envs, actions)]
        nxt = np.stack([o[0] for o in out])
        agent.observe(obs, actions, np.array([o[1] for o in out], dtype=np.float32), nxt)
        getattr(agent, learn)()
        obs = nxt
        taken.append(actions)
    return np.array(taken)


def _envs(seeds, n=5):
    envs = [Chain(n) for _ in seeds]
    for e, s in zip(envs, seeds):
        e.reset(seed=1000 + s)
    return envs


FAST = {"learning_starts": 20, "tau": 50, "anneal_episodes": 1.0}


# ------------------------------------------------------------------------------------------------- configuration
def test_config_defaults_are_the_papers():
    c = DQNConfig()
    assert (c.batch_size, c.replay_capacity, c.hidden, c.layers, c.activation) == (32, 1500, 96, 5, "elu")
    assert (c.epsilon_start, c.epsilon_end, c.anneal_episodes) == (1.0, 0.01, 10.0)
    assert (c.l1_lambda, c.dropout_rate, c.exploration, c.regularisation, c.target) == (
        0.1, 0.5, "boltzmann", "l1", "double")
    assert c.learning_rate == 1e-3 and c.train_frequency == 1
    assert c.replace(gamma=0.9).gamma == 0.9
    with pytest.raises(AttributeError):
        c.gamma = 0.5  # frozen


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"exploration": "ucb"}, "exploration: unknown value 'ucb'"),
        ({"regularisation": "l3"}, "regularisation: unknown value 'l3'"),
        ({"loss": "l1"}, "loss: unknown value"),
        ({"activation": "tanh"}, "activation: unknown value"),
        ({"target": "triple"}, "target: unknown value"),
        ({"learning_rate": -1e-3}, "learning_rate must be a positive"),
        ({"batch_size": 0}, "batch_size must be an integer >= 1"),
        ({"replay_capacity": -5}, "replay_capacity must be an integer >= 1"),
        ({"tau": 0}, "tau must be"),
        ({"l1_lambda": -0.1}, "l1_lambda must be a finite number >= 0"),
        ({"dropout_rate": 1.0}, "dropout_rate must lie in"),
        ({"gamma": 1.5}, "gamma must lie in"),
        ({"temperature_start": -1.0}, "temperature_start"),
        ({"learning_starts": -1}, "learning_starts"),
    ],
)
def test_config_rejects_bad_values(changes, message):
    with pytest.raises(ValueError, match=message):
        DQNConfig(**changes)


def test_config_replace_rejects_unknown_fields():
    with pytest.raises(ValueError, match="unknown DQNConfig field"):
        DQNConfig().replace(gama=0.9)


# ------------------------------------------------------------------------------------------------- eq. 4 and 5
def test_targets_on_a_hand_computed_example():
    r = torch.tensor([1.0, 0.0])
    q_online = torch.tensor([[1.0, 3.0, 2.0], [0.5, 0.1, 0.2]])
    q_target = torch.tensor([[10.0, 4.0, 20.0], [1.0, 7.0, 2.0]])
    # eq. 5: the online net picks actions 1 and 0; the target net values them 4 and 1
    torch.testing.assert_close(double_dqn_target(r, q_online, q_target, 0.5), torch.tensor([3.0, 0.5]))
    # eq. 4: the target net's own maxima, 20 and 7 -- the overestimation Double DQN avoids
    torch.testing.assert_close(dqn_target(r, q_target, 0.5), torch.tensor([11.0, 3.5]))
    term = torch.tensor([1.0, 0.0])
    torch.testing.assert_close(double_dqn_target(r, q_online, q_target, 0.5, term), torch.tensor([1.0, 0.5]))
    torch.testing.assert_close(dqn_target(r, q_target, 0.5, term), torch.tensor([1.0, 3.5]))


def test_td_losses():
    q, y = torch.tensor([[0.5, -2.0]]), torch.zeros(1, 2)
    torch.testing.assert_close(td_loss(q, y, "huber", 1.0), torch.tensor([(0.125 + 1.5) / 2]))
    torch.testing.assert_close(td_loss(q, y, "mse"), torch.tensor([(0.25 + 4.0) / 2]))


@pytest.mark.parametrize("kind", ["l1", "l2"])
def test_regulariser_gradients(kind):
    net = StackedQNetwork(2, 10)
    n = net.parameter_count()
    pen = regularisation_penalty(net, kind, 0.1, 0.3)
    assert pen.shape == (2,)
    params = list(net.parameters())
    grads = torch.autograd.grad(pen.sum(), params)
    for p, g in zip(params, grads):
        expected = 0.1 / n * p.detach().sign() if kind == "l1" else 2 * 0.3 / n * p.detach()
        torch.testing.assert_close(g, expected)
    flat = torch.cat([p.detach()[0].reshape(-1) for p in params])
    value = 0.1 * flat.abs().mean() if kind == "l1" else 0.3 * (flat**2).mean()
    torch.testing.assert_close(pen[0], value)
    assert torch.equal(regularisation_penalty(net, "none", 0.1, 0.1), torch.zeros(2))
    single = net.network(0)  # one QNetwork, as the reference learner has: the same penalty, 0-d
    torch.testing.assert_close(regularisation_penalty(single, kind, 0.1, 0.3), pen[0].detach())
    assert torch.equal(regularisation_penalty(single, "dropout", 0.1, 0.1), torch.zeros(()))


def test_adam_equals_torch_adam():
    torch.manual_seed(0)
    p0 = [torch.randn(3, 7, 5), torch.randn(3, 1, 5)]
    ref = [torch.nn.Parameter(t.clone()) for t in p0]
    opt = torch.optim.Adam(ref, lr=1e-3, foreach=False)
    mine, fused = [t.clone() for t in p0], [t.clone() for t in p0]
    st, st2 = StackedAdam(mine, 1e-3), StackedAdam(fused, 1e-3)
    for _ in range(25):
        grads = [torch.randn_like(t) for t in p0]
        for p, g in zip(ref, grads):
            p.grad = g.clone()
        opt.step()
        _t, step_size, bc2 = st.next_step_scalars()
        _adam_(mine, grads, st.exp_avg, st.exp_avg_sq, step_size, bc2, 0.9, 0.999, 1e-8)
        t2, _, _ = st2.next_step_scalars()
        _fused_adam_step(fused, [g.clone() for g in grads], st2.exp_avg, st2.exp_avg_sq, t2, 1e-3, 0.9, 0.999, 1e-8)
    for a, b, c in zip(ref, mine, fused):
        torch.testing.assert_close(b, a.detach(), atol=1e-6, rtol=1e-5)
        torch.testing.assert_close(c, a.detach(), atol=1e-6, rtol=1e-5)


# ------------------------------------------------------------------------------------------------- the update
def test_target_network_copies():
    config = DQNConfig(**{**FAST, "tau": 25})
    agent = DoubleDQN(config, 2, 10, seeds=[0, 1])
    envs = _envs([0, 1])
    obs = np.stack([e._obs() for e in envs])

    def snapshot(net):
        return [p.detach().clone() for p in net.parameters()] + [net.running_mean.clone(), net.running_var.clone()]

    before = snapshot(agent.target)
    for t in range(1, 101):
        actions, _ = agent.act(obs, 0.5)
        nxt = np.stack([e.step(int(a))[0] for e, a in zip(envs, actions)])
        agent.observe(obs, actions, np.zeros(2, np.float32), nxt)  # copies at steps 25, 50, 75, 100
        now = snapshot(agent.target)
        if t % 25 == 0:
            assert any(not torch.equal(x, y) for x, y in zip(before, now))  # it changed ...
            assert all(torch.equal(x, y) for x, y in zip(now, snapshot(agent.online)))  # ... to the online net
        else:
            assert all(torch.equal(x, y) for x, y in zip(before, now))  # unchanged between copies
        before = now
        agent.learn()
        obs = nxt
    assert agent.target_copies == 4


@pytest.mark.parametrize("changes", [{}, {"regularisation": "dropout", "exploration": "epsilon_greedy"}])
def test_run_in_a_batch_equals_run_alone(changes):
    """Run r trained among R = 3 equals run r trained alone from the same seed: weights, replay draws, exploration
    draws and dropout masks are its own. A few hundred updates."""
    config = DQNConfig(**FAST, **changes)
    seeds = [11, 12, 13]
    batch = DoubleDQN(config, 3, 10, seeds=seeds)
    alone = DoubleDQN(config, 1, 10, seeds=[12])
    acts_batch = _run(batch, _envs(seeds), 320)
    acts_alone = _run(alone, _envs([12]), 320)
    assert batch.updates == 301
    assert np.array_equal(acts_batch[:, 1], acts_alone[:, 0])
    assert not np.array_equal(acts_batch[:, 0], acts_batch[:, 1])
    for pb, pa in zip(batch.online.parameters(), alone.online.parameters()):
        torch.testing.assert_close(pb[1], pa[0], atol=1e-5, rtol=1e-4)
    torch.testing.assert_close(batch.online.running_var[1], alone.online.running_var[0])


def test_same_seeds_same_results():
    config = DQNConfig(**FAST, regularisation="dropout")
    a, b = DoubleDQN(config, 2, 10, seeds=[5, 6]), DoubleDQN(config, 2, 10, seeds=[5, 6])
    assert np.array_equal(_run(a, _envs([5, 6]), 150), _run(b, _envs([5, 6]), 150))
    for pa, pb in zip(a.online.parameters(), b.online.parameters()):
        assert torch.equal(pa, pb)
    c = DoubleDQN(config, 2, 10, seeds=[5, 7])
    assert not torch.equal(c.online.weights[2][1], a.online.weights[2][1])


def test_state_dict_roundtrip_continues_identically():
    config = DQNConfig(**FAST, regularisation="dropout")
    agent = DoubleDQN(config, 2, 10, seeds=[1, 2])
    envs = _envs([1, 2])
    _run(agent, envs, 120)
    state = agent.state_dict()
    envs_copy = copy.deepcopy(envs)
    acts_a = _run(agent, envs, 120)
    other = DoubleDQN(config, 2, 10, seeds=[1, 2])
    other.load_state_dict(state)
    acts_b = _run(other, envs_copy, 120)
    assert np.array_equal(acts_a, acts_b)
    for pa, pb in zip(agent.online.parameters(), other.online.parameters()):
        assert torch.equal(pa, pb)
    for pa, pb in zip(agent.target.parameters(), other.target.parameters()):
        assert torch.equal(pa, pb)
    assert agent.optimizer.step_count == other.optimizer.step_count
    with pytest.raises(ValueError, match="seeds"):
        DoubleDQN(config, 2, 10, seeds=[1, 3]).load_state_dict(state)


def test_target_cache_changes_only_round_off():
    config = DQNConfig(**{**FAST, "tau": 40})
    agents = [DoubleDQN(config, 2, 10, seeds=[0, 1], target_cache=flag) for flag in (True, False)]
    assert agents[0].target_cache and not agents[1].target_cache
    rng = np.random.default_rng(1)
    for _ in range(150):
        obs, nxt = rng.random((2, 10), dtype=np.float32), rng.random((2, 10), dtype=np.float32)
        act, rew = rng.integers(0, 6, 2), rng.random(2, dtype=np.float32)
        for agent in agents:
            agent.observe(obs, act, rew, nxt)
            agent.learn()
    for pa, pb in zip(agents[0].online.parameters(), agents[1].online.parameters()):
        torch.testing.assert_close(pa, pb, atol=2e-5, rtol=1e-4)


def test_default_l1_does_not_collapse_the_network():
    """0.1 x mean|theta| (our reading) keeps the weights and differentiates the Q-values; 0.1 x sum|theta| (the
    literal one, here l1_lambda = 0.1 x the parameter count) drives every weight to ~0 within a few hundred
    updates, as in the pilot."""
    n = StackedQNetwork(1, 10).parameter_count()
    results = {}
    for name, lam in (("mean", 0.1), ("sum", 0.1 * n)):
        agent = DoubleDQN(DQNConfig(**FAST, l1_lambda=lam), 2, 10, seeds=[0, 1])
        w0 = agent.online.weights[2].detach().abs().mean().item()
        _run(agent, _envs([0, 1], n=5), 420)
        w = agent.online.weights[2].detach().abs().mean().item()
        probe = np.stack([np.eye(10, dtype=np.float32)[[0, 5]].sum(0), np.eye(10, dtype=np.float32)[[2, 7]].sum(0)])
        q = agent.q_values(probe)
        results[name] = (w / w0, float(np.std(q, axis=-1).mean()))
    assert results["mean"][0] > 0.5, results
    assert results["sum"][0] < 0.1, results
    assert results["mean"][1] > 10 * results["sum"][1], results


def test_learns_the_optimal_policy_of_a_chain():
    """5 cells, reward 1 for reaching the right end: after 1,200 steps (6 'episodes' of 200) with the default
    configuration (Boltzmann, L1, Huber, replay 1500) every run steps right in every cell."""
    config = DQNConfig(gamma=0.9, tau=100, learning_starts=100, anneal_episodes=3.0)
    seeds = [0, 1]
    agent = DoubleDQN(config, 2, 10, seeds=seeds)
    _run(agent, _envs(seeds), 1200)
    env = Chain(5)
    for cell in range(4):
        for prev in {cell, max(cell - 1, 0)}:
            env.prev, env.pos = prev, cell
            obs = np.stack([env._obs()] * 2)
            assert np.all(agent.greedy(obs) == 0), (cell, prev, agent.q_values(obs))


# ------------------------------------------------------------------------------------------------- bad input
def test_bad_input():
    config = DQNConfig()
    with pytest.raises(ValueError, match="R must be an integer >= 1"):
        DoubleDQN(config, 0, 10)
    with pytest.raises(ValueError, match="one seed per run"):
        DoubleDQN(config, 2, 10, seeds=[1])
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        DoubleDQN(config, 1, 10, seeds=[-1])
    with pytest.raises(TypeError, match="DQNConfig"):
        DoubleDQN({"gamma": 0.9}, 1, 10)
    agent = DoubleDQN(config, 2, 10)
    with pytest.raises(ValueError, match=r"obs must have shape \(R=2, obs_dim=10\), got \(2, 9\)"):
        agent.act(np.zeros((2, 9)), 0.0)
    with pytest.raises(ValueError, match=r"obs must have shape \(R=2, obs_dim=10\), got \(10,\)"):
        agent.greedy(np.zeros(10))
    with pytest.raises(ValueError, match="non-finite"):
        agent.act(np.full((2, 10), np.nan), 0.0)
    with pytest.raises(ValueError, match="actions must lie in"):
        agent.observe(np.zeros((2, 10)), np.array([0, 6]), np.zeros(2), np.zeros((2, 10)))
    with pytest.raises(ValueError, match="next_obs must have shape"):
        agent.observe(np.zeros((2, 10)), np.array([0, 1]), np.zeros(2), np.zeros((3, 10)))
    with pytest.raises(ValueError, match="progress"):
        agent.act(np.zeros((2, 10)), -1.0)
