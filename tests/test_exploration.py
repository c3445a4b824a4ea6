"""Epsilon-greedy (eq. 9) and Boltzmann (eq. 10) selection, their schedules, and eq. 11's entropy."""

import math

import numpy as np
import pytest
import torch

from famula_lib.learner.exploration import (
    Exploration,
    boltzmann_probs,
    epsilon_greedy_probs,
    greedy_probs,
    linear_anneal,
    q_entropy,
    sample_actions,
)

torch.set_num_threads(1)  # the project's default (one thread per process); 2-core CI

Q = torch.tensor([[1.0, 2.0, 0.5, 2.0, -1.0, 0.0], [0.3, 0.1, 0.2, 0.0, 0.0, 0.9]])


def test_epsilon_schedule_endpoints():
    # "initially set to 1 and linearly decays to 0.01 within the first 10 episodes"
    eps = Exploration("epsilon_greedy", 1.0, 0.01, 10)
    assert eps.parameter(0) == 1.0
    assert eps.parameter(10) == pytest.approx(0.01)
    assert eps.parameter(55) == pytest.approx(0.01)
    assert eps.parameter(5) == pytest.approx(0.505)
    assert linear_anneal(2.5, 4.0, 2.0, 0) == 2.0
    with pytest.raises(ValueError, match="progress"):
        eps.parameter(-1)


def test_epsilon_greedy_probabilities():
    p = epsilon_greedy_probs(Q, 0.3)
    torch.testing.assert_close(p.sum(-1), torch.ones(2))
    # argmax ties go to the lowest index (action 1 in row 0)
    expected0 = torch.full((6,), 0.05)
    expected0[1] += 0.7
    torch.testing.assert_close(p[0], expected0)
    torch.testing.assert_close(epsilon_greedy_probs(Q, 1.0), torch.full((2, 6), 1 / 6))
    torch.testing.assert_close(epsilon_greedy_probs(Q, 0.0), greedy_probs(Q))
    with pytest.raises(ValueError, match="epsilon"):
        epsilon_greedy_probs(Q, 1.5)


def test_boltzmann_against_the_formula():
    for t in (0.05, 0.5, 1.0, 3.0):
        q = Q.numpy().astype(np.float64)
        z = np.exp((q - q.max(axis=1, keepdims=True)) / t)
        expected = z / z.sum(axis=1, keepdims=True)
        np.testing.assert_allclose(boltzmann_probs(Q, t).numpy(), expected, rtol=1e-5, atol=1e-7)
    # large T: near uniform
    assert torch.allclose(boltzmann_probs(Q, 1e6), torch.full((2, 6), 1 / 6), atol=1e-5)


def test_boltzmann_zero_temperature_is_greedy():
    torch.testing.assert_close(boltzmann_probs(Q, 0.0), greedy_probs(Q))
    near = boltzmann_probs(Q[1:], 1e-4)  # unique maximum: action 5
    assert near.argmax().item() == 5 and near[0, 5] > 1 - 1e-6
    u = torch.rand(1000, dtype=torch.float64)
    q = Q[1:].expand(1000, 6)
    assert torch.all(sample_actions(boltzmann_probs(q, 1e-4), u) == 5)
    with pytest.raises(ValueError, match="temperature"):
        boltzmann_probs(Q, -0.1)


def test_sampling_by_inverse_cdf():
    p = torch.tensor([[0.1, 0.2, 0.3, 0.4, 0.0, 0.0]])
    for u, a in ((0.0, 0), (0.09, 0), (0.1, 1), (0.29, 1), (0.31, 2), (0.61, 3), (0.999999, 3)):
        assert sample_actions(p, torch.tensor([u], dtype=torch.float64)).item() == a
    g = torch.Generator().manual_seed(0)
    u = torch.rand(100_000, generator=g, dtype=torch.float64)
    probs = boltzmann_probs(Q[:1], 1.0).expand(100_000, 6)
    freq = np.bincount(sample_actions(probs, u).numpy(), minlength=6) / 100_000
    np.testing.assert_allclose(freq, probs[0].numpy(), atol=0.006)


def test_entropy_of_eq11():
    assert q_entropy(torch.zeros(6)).item() == pytest.approx(math.log(6))
    assert q_entropy(torch.tensor([100.0, 0, 0, 0, 0, 0])).item() == pytest.approx(0.0, abs=1e-30 + 1e-6)
    p = torch.softmax(Q, -1)
    torch.testing.assert_close(q_entropy(Q), -(p * p.log()).sum(-1))


def test_strategy_returns_probabilities_for_its_schedule():
    b = Exploration("boltzmann", 2.0, 0.1, 10)
    torch.testing.assert_close(b.probs(Q, 0), boltzmann_probs(Q, 2.0))
    torch.testing.assert_close(b.probs(Q, 20), boltzmann_probs(Q, 0.1))
    e = Exploration("epsilon_greedy", 1.0, 0.01, 10)
    torch.testing.assert_close(e.probs(Q, 5), epsilon_greedy_probs(Q, 0.505))


def test_bad_input():
    with pytest.raises(ValueError, match="unknown exploration 'softmax'"):
        Exploration("softmax", 1, 0.1, 10)
    with pytest.raises(ValueError, match="temperatures must be >= 0"):
        Exploration("boltzmann", -1, 0.1, 10)
    with pytest.raises(ValueError, match="epsilon must lie in"):
        Exploration("epsilon_greedy", 1.2, 0.1, 10)
    with pytest.raises(ValueError, match="anneal_episodes"):
        Exploration("boltzmann", 1, 0.1, -2)
