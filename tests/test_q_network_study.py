"""The measurements of notebook 03 (Section IV, famula_lib.experiments.studies.q_network_study, on agents trained
briefly by famula_lib.experiments.studies.model_study), on tiny inputs."""

import json
import math

import numpy as np
import pytest
import torch

from famula_lib.experiments.reading import claims
from famula_lib.experiments.registry.worlds import clock_env_factory
from famula_lib.experiments.runs import results_file
from famula_lib.experiments.studies import model_study as ms
from famula_lib.experiments.studies import q_network_study as qs
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.network import StackedQNetwork, dead_unit_fraction, parameter_count
from famula_lib.learner.training import LockstepTrainer

torch.set_num_threads(1)

TINY = DQNConfig(hidden=8, layers=2, learning_starts=5, replay_capacity=40, batch_size=4, tau=10)
TINY_SIZE = ms.QNetworkStudySize(runs=2, episodes=2, steps_per_episode=20, eval_steps=5)


def test_layer_table_adds_up_to_fig3():
    rows = qs.layer_table()
    assert [r["outputs"] for r in rows] == [10, 96, 96, 96, 96, 96, 6]
    assert sum(r["parameters"] for r in rows) == parameter_count(10) == 38886


# ------------------------------------------------------------------------------------------- agents
@pytest.fixture(scope="module")
def trained():
    return ms.train_briefly(TINY, runs=2, episodes=1, steps=30, seed=0)


def test_untrained_agent_has_the_trainers_initial_weights():
    a = ms.untrained_agent(TINY, 2, 10, seed=3)
    tr = LockstepTrainer(TINY, clock_env_factory(None, 5), n_runs=2, seed=3, steps_per_episode=5)
    for w1, w2 in zip(a.online.weights, tr.agent.online.weights):
        torch.testing.assert_close(w1, w2)


def test_q_values_along_shapes(trained):
    states = np.random.default_rng(0).random((7, 10)).astype(np.float32)
    q = ms.q_values_along(trained.agent, states)
    assert q.shape == (2, 7, 6)
    np.testing.assert_allclose(q[1], ms.q_values_along(trained.agent, np.stack([states, states]))[1])


def test_target_comparison(trained):
    agent = trained.agent
    tc = qs.target_comparison(agent, batch_size=16, seed=0)
    assert tc.dqn.shape == tc.double.shape == tc.same_action.shape == (2, 16)
    # eq. 4 and eq. 5 by hand on the same batch (the comparison draws it from a generator of its own, seed 0)
    batch = agent.replay.sample(qs._uniforms(agent, 16, 0))
    with torch.no_grad():
        q_t = agent.target(batch.next_states, mode="running").numpy().astype(np.float64)
        q_o = agent.online(batch.next_states, mode="running").numpy().astype(np.float64)
    r, done, g = batch.rewards.numpy(), batch.terminated.numpy(), agent.config.gamma
    a_star = q_o.argmax(axis=-1)
    np.testing.assert_allclose(tc.dqn, r + g * (1 - done) * q_t.max(axis=-1), rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(tc.double, r + g * (1 - done) * np.take_along_axis(q_t, a_star[..., None], -1)[..., 0],
                               rtol=1e-5, atol=1e-5)
    np.testing.assert_array_equal(tc.same_action, a_star == q_t.argmax(axis=-1))
    np.testing.assert_allclose(tc.mean_gap(), (tc.dqn - tc.double).mean(axis=1))
    again = qs.target_comparison(agent, batch_size=16, seed=0)
    np.testing.assert_array_equal(tc.dqn, again.dqn)  # our own generator: the same batch, the agent untouched


def test_replay_sample_stats(trained):
    st = qs.replay_sample_stats(trained.agent, batch_size=8, n_batches=5, seed=0)
    assert st["ages"].shape == (2, 5, 8)
    assert st["ages"].min() >= 0 and st["ages"].max() < st["size"] <= st["capacity"] == 40
    assert 0.0 <= st["successive_fraction"] <= 1.0


def test_dead_fractions_by_layer_by_hand():
    net = StackedQNetwork(2, 3, n_actions=2, hidden=4, layers=2, activation="relu")
    with torch.no_grad():
        for w, b in zip(net.weights, net.biases):
            w.zero_()
            b.zero_()
        net.biases[0][0, 0, :2] = 1.0  # network 0: 2 of layer 1's 4 units always on, 2 dead
        net.biases[1][1, 0, :] = 1.0  # network 1: layer 1 dead, layer 2 all on
    states = torch.randn(2, 5, 3)
    d = qs.dead_fractions_by_layer(net, states)
    np.testing.assert_allclose(d, [[0.5, 1.0], [1.0, 0.0]])
    np.testing.assert_allclose(d.mean(axis=1), dead_unit_fraction(net, states).numpy(), atol=1e-7)
    assert qs.dead_fractions_by_layer(net, states[0], mode="batch").shape == (2, 2)  # (B, D) shared by all


def test_train_probed_and_value_drift():
    study = qs.train_probed(TINY, TINY_SIZE, seed=0)
    assert study.dead.shape == (2, 2, 2) and study.dead_init.shape == (2, 2) and study.scores.shape == (2, 2)
    assert ((study.dead >= 0) & (study.dead <= 1)).all() and study.final_dead().shape == (2,)
    assert study.mean_max_q.shape == (2, 2) and np.isfinite(study.mean_max_q).all()
    # 20 steps per episode, tau 10: both probes fall right after a target copy
    np.testing.assert_array_equal(study.target_age, [0, 0])
    assert study.stale().size == 0
    np.testing.assert_allclose(study.target_gaps(), 0.0, atol=1e-6)  # equal networks: equal targets
    odd = qs.train_probed(TINY, ms.QNetworkStudySize(2, 2, 15, 1), seed=0)
    np.testing.assert_array_equal(odd.target_age, [5, 0])
    np.testing.assert_array_equal(odd.stale(), [0])
    np.testing.assert_allclose(odd.target_gaps()[:, 1], 0.0, atol=1e-6)  # fresh copy: equal networks, no gap
    drift = qs.greedy_value_drift(study.agent, eval_steps=5, seed=0, tolerance=0.5)
    assert drift.q_taken.shape == drift.returns.shape == (2, 5) and drift.scores.shape == (2,)
    np.testing.assert_allclose(drift.drift(), (drift.q_taken - drift.returns).mean(axis=1))


def test_same_seeds_give_relu_and_elu_the_same_initial_weights():
    elu = LockstepTrainer(TINY, clock_env_factory(None, 5), n_runs=2, seed=0, steps_per_episode=5)
    relu = ms.untrained_agent(TINY.replace(activation="relu"), 2, 10, seed=0)
    for w1, w2 in zip(elu.agent.online.weights, relu.online.weights):
        torch.testing.assert_close(w1, w2)


# ------------------------------------------------------------------------------------------- results file
def test_results_path_and_round_trip(tmp_path):
    from famula_lib.experiments.runs.records import RESULTS_DIR

    assert results_file.q_network_results_path("full") == RESULTS_DIR / "full" / "q_network.json"
    path = results_file.q_network_results_path("smoke", root=tmp_path)
    assert path == tmp_path / "smoke" / "q_network.json"
    data = {"profile": "smoke", "runs": np.int64(2), "dead_fraction_relu": np.float32(0.25),
            "per_layer": np.array([0.1, 0.2]), "flag": np.bool_(True), "t": torch.tensor([1.0, 2.0]), "none": None}
    results_file.write_results(path, data)
    back = results_file.read_results(path)
    assert back == {"profile": "smoke", "runs": 2, "dead_fraction_relu": pytest.approx(0.25), "per_layer": [0.1, 0.2],
                    "flag": True, "t": [1.0, 2.0], "none": None}
    assert not list(path.parent.glob("*.tmp*"))
    with pytest.raises(ValueError, match="non-finite"):
        results_file.write_results(path, {"x": math.nan})
    assert results_file.read_results(path)["runs"] == 2  # a failed write leaves the previous file
    path.write_text("{not json")
    with pytest.raises(ValueError, match="corrupt results file"):
        results_file.read_results(path)
    with pytest.raises(FileNotFoundError, match="03_q_network"):
        results_file.read_results(tmp_path / "nope.json")
    with pytest.raises(ValueError):
        results_file.q_network_results_path("../x")


def test_q_network_summary_keys(tmp_path):
    size = ms.QNetworkStudySize(runs=2, episodes=2, steps_per_episode=15, eval_steps=3)
    relu = qs.train_probed(TINY.replace(activation="relu"), size, seed=0)
    elu = qs.train_probed(TINY, size, seed=0)
    dqn = qs.train_probed(TINY.replace(target="dqn"), size, seed=0)
    d = qs.greedy_value_drift(elu.agent, eval_steps=3, tolerance=0.5)
    s = qs.q_network_summary("smoke", 0, size, relu, elu, dqn, d, d, code="abc")
    for key in ("dead_fraction_relu", "dead_fraction_elu", "overestimation_dqn_minus_double", "q_minus_return_double",
                "q_minus_return_dqn", "mean_max_q_double", "mean_max_q_dqn", "profile", "runs", "episodes", "code"):
        assert key in s
    assert s["hidden_units"] == 16 and s["runs"] == 2 and s["target_batch_size"] == 4
    # only the stale probe (episode 0, target 5 steps old) counts
    assert s["overestimation_dqn_minus_double"] == pytest.approx(elu.target_gaps()[:, 0].mean())
    assert s["world"] == "plausible"
    np.testing.assert_allclose(s["dead_fraction_relu_init_runs"], relu.dead_init.mean(axis=1))
    # C2 is judged on the change from initialisation, ReLU minus ELU
    relu_change, elu_change = (x.final_dead() - x.dead_init.mean(axis=1) for x in (relu, elu))
    change = relu_change.mean() - elu_change.mean()
    assert s["verdict_c2_difference"][0] == pytest.approx(change)
    assert s["verdict_c3_difference"][0] == pytest.approx(dqn.mean_max_q[:, -1].mean() - elu.mean_max_q[:, -1].mean())
    back = results_file.read_results(results_file.write_results(tmp_path / "q.json", s))
    assert back["dead_fraction_relu"] == pytest.approx(s["dead_fraction_relu"])
    assert back["target_ages"] == [5, 0]
    assert back["verdict_c2"] == s["verdict_c2"] and back["verdict_c2_evidence"].startswith("never-active hidden units")
    json.dumps(back)


def _summary(relu, relu_init, elu, elu_init, dqn, double, q_dqn, q_double):
    s = {}
    for name, runs, init in (("relu", relu, relu_init), ("elu", elu, elu_init)):
        s |= {f"dead_fraction_{name}_runs": runs, f"dead_fraction_{name}": float(np.mean(runs)),
              f"dead_fraction_{name}_max": float(np.max(runs)), f"dead_fraction_{name}_init_runs": init,
              f"dead_fraction_{name}_init": float(np.mean(init))}
    for name, q, g in (("dqn", dqn, q_dqn), ("double", double, q_double)):
        s |= {f"mean_max_q_{name}_runs": q, f"mean_max_q_{name}": float(np.mean(q)), f"q_minus_return_{name}_runs": g,
              f"q_minus_return_{name}": float(np.mean(g)), f"q_minus_return_{name}_median": float(np.median(g))}
    return s


def test_q_network_verdicts_by_hand():
    clear = _summary([0.2, 0.25, 0.3], [0.05, 0.06, 0.04], [0.0, 0.01, 0.02], [0.01, 0.01, 0.01],
                     [0.1, 0.2, 0.15], [1.0, 1.2, 1.1], [1.0, -5.0, 9.0], [2.0, -4.0, 7.0])
    v = claims.q_network_verdicts(clear)
    assert v["verdict_c2"] == "reproduced"
    assert v["verdict_c2_difference"][0] == pytest.approx((0.25 - 0.05) - (0.01 - 0.01))
    assert v["verdict_c3"] == "not reproduced"  # DQN's values lower: the other way round
    assert v["verdict_c3_greedy"] == "inconclusive"
    assert set(claims.VERDICT_RULES) == {"c2", "c3", "c3_greedy"}
    assert v["verdict_c2_rule"] == claims.VERDICT_RULES["c2"] and "change from initialisation" in v["verdict_c2_rule"]
    # ReLU ends with more never-active units than ELU, but had as many at initialisation: not a training effect
    born_dead = _summary([0.2, 0.25, 0.3], [0.2, 0.25, 0.3], [0.0, 0.01, 0.02], [0.0, 0.01, 0.02],
                         [1.0, 1.2, 1.1], [0.1, 0.2, 0.15], [1.0, 2.0, 3.0], [0.0, 0.1, 0.2])
    v = claims.q_network_verdicts(born_dead)
    assert v["verdict_c2"] == "inconclusive" and v["verdict_c2_difference"][:1] == [pytest.approx(0.0)]
    assert v["verdict_c3"] == "reproduced" and v["verdict_c3_greedy"] == "reproduced"


def test_brief_training_reading_says_what_the_numbers_say():
    """Issue "course", item 2: notebook 02's sentence on its briefly trained network follows its numbers."""
    from famula_lib.experiments.studies.model_study import brief_training_reading

    rng = np.random.default_rng(0)
    untrained = rng.normal(0.0, 0.05, (50, 6))
    flat = untrained + 0.4  # the values grew, the preferences did not
    text = brief_training_reading([5.9, 2.3, 1.4], untrained, flat)
    assert "fell from 5.9 % in its first episode to 1.4 % in its last" in text
    assert "did not teach it" in text and "not its choice" in text and "nearly uniform" in text
    sharp = untrained.copy()
    sharp[:, 2] += 5.0  # one action clearly preferred
    text = brief_training_reading([1.0, 3.0], untrained, sharp)
    assert "went from 1.0 %" in text and "kept a hand moving more often" in text
    assert "moved away from uniform" in text and "not its choice" not in text
