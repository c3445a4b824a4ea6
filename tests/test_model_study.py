"""The measurements of notebook 02 (Section III, famula_lib.experiments.studies.model_study), on tiny inputs:
the study sizes, discounted returns (eq. 1), rollouts and the Boltzmann policy."""

import numpy as np
import pytest
import torch

from famula_lib.experiments.studies import model_study as ms
from famula_lib.world.env import NOTHING, ClockTableEnv
from famula_lib.world.policies import ScriptedPolicy

torch.set_num_threads(1)


# ------------------------------------------------------------------------------------------- sizes
def test_sizes_exist_for_every_notebook_profile_and_unknown_is_named():
    for profile in ("smoke", "quick", "full"):
        assert ms.model_study_size(profile).episode_steps >= 1
        assert ms.q_network_study_size(profile).runs >= 1
    with pytest.raises(ValueError, match=r"'huge'.*full.*quick.*smoke"):
        ms.q_network_study_size("huge")
    with pytest.raises(ValueError, match="valid profiles"):
        ms.model_study_size("huge")


# ------------------------------------------------------------------------------------------- eq. 1
def test_discounted_return_by_hand():
    # 1 + 0.5 * 0 + 0.25 * 2 = 1.5
    assert ms.discounted_return([1.0, 0.0, 2.0], 0.5) == pytest.approx(1.5)
    assert ms.discounted_return([1.0, 1.0, 1.0], 1.0) == pytest.approx(3.0)
    assert ms.discounted_return([3.0, 5.0], 0.0) == pytest.approx(3.0)
    assert ms.discounted_return([], 0.9) == 0.0


def test_discounted_returns_by_hand_and_consistent_with_eq1():
    g = ms.discounted_returns([1.0, 0.0, 2.0], 0.5)
    np.testing.assert_allclose(g, [1.5, 1.0, 2.0])
    rng = np.random.default_rng(0)
    r = rng.normal(size=50)
    g = ms.discounted_returns(r, 0.9)
    assert g[0] == pytest.approx(ms.discounted_return(r, 0.9))
    np.testing.assert_allclose(g[:-1], r[:-1] + 0.9 * g[1:])  # G_t = r_t + gamma G_{t+1}
    assert g[-1] == pytest.approx(r[-1])


def test_discount_checks():
    with pytest.raises(ValueError, match="gamma"):
        ms.discounted_return([1.0], 1.5)
    with pytest.raises(ValueError, match="1-d"):
        ms.discounted_returns([[1.0]], 0.5)
    assert ms.value_horizon(0.5, 0.01) == 7  # 0.5^7 = 0.0078 < 0.01 <= 0.5^6
    assert 0.99 ** ms.value_horizon(0.99) < 1e-3 <= 0.99 ** (ms.value_horizon(0.99) - 1)
    with pytest.raises(ValueError):
        ms.value_horizon(1.0)


# ------------------------------------------------------------------------------------------- rollouts
def test_record_rollout_phases_and_reward_events():
    env = ClockTableEnv(max_steps=60)
    phases = [("wall", ms.constant_policy(0), 30), ("idle", ms.idle_policy, 30)]
    ro = ms.record_rollout(env, phases, seed=1, options={"fingertip_position": (0.28, 0.04)})
    assert len(ro) == 60 and ro.states.shape == (60, 10) and ro.next_states.shape == (60, 10)
    np.testing.assert_array_equal(ro.states[1:], ro.next_states[:-1])
    assert (ro.actions[:30] == 0).all() and (ro.actions[30:] == NOTHING).all()
    counts = ms.reward_event_counts(ro)
    assert counts["wall"]["boundary_penalty"] > 0  # pushed into the right-hand boundary
    assert counts["idle"]["stall_penalty"] > 0  # at rest for more than 10 steps
    assert counts["idle"]["boundary_penalty"] == 0
    assert list(ro.phase_of()[[0, 29, 30, 59]]) == ["wall", "wall", "idle", "idle"]
    # the rewards are the sum of the fired terms (the paper's magnitudes)
    rp = env.reward_params
    expected = (rp.goal_reward * ro.events["goal"] + rp.tutoring_reward * ro.events["tutoring"]
                + rp.boundary_penalty * ro.events["boundary_penalty"] + rp.stall_penalty * ro.events["stall_penalty"])
    np.testing.assert_allclose(ro.rewards, expected, atol=1e-6)
    assert 0.0 <= ro.score <= 100.0


def test_record_rollout_refuses_too_many_steps():
    with pytest.raises(ValueError, match="more than the episode"):
        ms.record_rollout(ClockTableEnv(max_steps=5), [("idle", ms.idle_policy, 6)])
    with pytest.raises(ValueError):
        ms.constant_policy(6)


def test_scripted_rollout_moves_a_hand():
    ro = ms.record_rollout(ClockTableEnv(max_steps=200), [("scripted", ScriptedPolicy(), 200)], seed=0)
    assert ro.events["goal"].sum() > 0 and ro.rewards.max() >= 1.0


# ------------------------------------------------------------------------------------------- policies
def test_policy_probabilities_and_the_printed_formula():
    q = np.array([[1.0, 2.0, 0.0]])
    p = ms.policy_probabilities(q, epsilons=(1.0, 0.0, 0.3), temperatures=(1.0, 0.01, 100.0))
    np.testing.assert_allclose(p["epsilon = 1"], [[1 / 3] * 3])
    np.testing.assert_allclose(p["epsilon = 0"], [[0, 1, 0]])
    np.testing.assert_allclose(p["epsilon = 0.3"], [[0.1, 0.8, 0.1]])
    soft = np.exp(q) / np.exp(q).sum()
    np.testing.assert_allclose(p["T = 1"], soft, rtol=1e-6)
    assert p["T = 0.01"][0, 1] > 0.999  # near greedy
    np.testing.assert_allclose(p["T = 100"], [[1 / 3] * 3], atol=0.01)  # near uniform
    for t in (0.01, 1.0, 100.0):  # as printed, T cancels: always softmax(Q)
        np.testing.assert_allclose(ms.printed_boltzmann_probs(q, t), soft, rtol=1e-9)
    with pytest.raises(ValueError):
        ms.printed_boltzmann_probs(q, 0.0)
