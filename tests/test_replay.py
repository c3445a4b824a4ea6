"""Replay of the last N transitions, R runs at once, uniform sampling."""

import numpy as np
import pytest
import torch

from famula_lib.learner.replay import BatchedReplay

torch.set_num_threads(1)  # the project's default (one thread per process); 2-core CI


def _fill(buf, n, start=0):
    R, D = buf.n_runs, buf.obs_dim
    for t in range(start, start + n):
        s = np.full((R, D), t, dtype=np.float32) + np.arange(R, dtype=np.float32)[:, None] * 1000
        buf.add(s, np.full(R, t % 6), np.full(R, float(t)), s + 0.5, np.zeros(R))


def test_ring_buffer_keeps_the_last_capacity_transitions():
    buf = BatchedReplay(n_runs=3, capacity=5, obs_dim=2)
    assert len(buf) == 0
    _fill(buf, 3)
    assert len(buf) == 3 and buf.position == 3
    _fill(buf, 4, start=3)  # 7 transitions into 5 slots: 0 and 1 overwritten
    assert len(buf) == 5
    assert sorted(buf.rewards[0].tolist()) == [2.0, 3.0, 4.0, 5.0, 6.0]
    # run r's slots hold run r's transitions
    assert torch.all(buf.states[2, :, 0] >= 2000) and torch.all(buf.states[0, :, 0] < 1000)
    torch.testing.assert_close(buf.next_states, buf.states + 0.5)


def test_sampling_covers_exactly_the_stored_transitions():
    buf = BatchedReplay(n_runs=2, capacity=1500, obs_dim=3)
    _fill(buf, 10)
    u = torch.rand(2, 4000, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    idx = buf.indices(u)
    assert idx.min() == 0 and idx.max() == 9
    counts = np.bincount(idx.reshape(-1).numpy(), minlength=10)
    # uniform: each of 10 slots ~800 of 8000 draws (chi-square, 9 dof, far below the 0.1 % critical value 27.9)
    chi2 = ((counts - 800) ** 2 / 800).sum()
    assert chi2 < 27.9
    assert np.array_equal(buf.indices_np(u.numpy()), idx.numpy())
    batch = buf.sample(u[:, :32])
    assert batch.states.shape == (2, 32, 3) and batch.actions.shape == (2, 32) and batch.actions.dtype == torch.int64
    # each run's batch comes from its own slots, and matches advanced indexing
    runs = torch.arange(2)[:, None]
    i = buf.indices(u[:, :32])
    assert torch.equal(batch.states, buf.states[runs, i])
    assert torch.equal(batch.next_states, buf.next_states[runs, i])
    assert torch.equal(batch.rewards, buf.rewards[runs, i]) and torch.equal(batch.actions, buf.actions[runs, i])
    assert torch.all(batch.states[1, :, 0] >= 1000) and torch.all(batch.states[0, :, 0] < 1000)


def test_a_runs_batch_depends_only_on_its_own_uniforms():
    buf = BatchedReplay(n_runs=3, capacity=50, obs_dim=2)
    _fill(buf, 60)
    u = torch.rand(3, 32, dtype=torch.float64)
    u2 = u.clone()
    u2[0] = torch.rand(32, dtype=torch.float64)  # change run 0's draws only
    a, b = buf.sample(u), buf.sample(u2)
    assert torch.equal(a.states[1:], b.states[1:]) and not torch.equal(a.states[0], b.states[0])


def test_terminated_flags_and_state_roundtrip():
    buf = BatchedReplay(n_runs=2, capacity=4, obs_dim=1)
    buf.add(np.zeros((2, 1)), [0, 1], [1.0, 2.0], np.ones((2, 1)), [True, False])
    assert buf.terminated[:, 0].tolist() == [1.0, 0.0]
    state = buf.state_dict()
    other = BatchedReplay(n_runs=2, capacity=4, obs_dim=1)
    other.load_state_dict(state)
    assert len(other) == 1 and other.position == 1 and torch.equal(other.rewards, buf.rewards)
    buf.add(np.zeros((2, 1)), [0, 1], [5.0, 5.0], np.ones((2, 1)))
    assert state["rewards"][0, 1] == 0.0  # the state dict is a copy
    with pytest.raises(ValueError, match="does not fit"):
        BatchedReplay(n_runs=2, capacity=5, obs_dim=1).load_state_dict(state)


def test_bad_input():
    for kwargs in ({"n_runs": 0, "capacity": 5, "obs_dim": 2}, {"n_runs": 1, "capacity": -1, "obs_dim": 2},
                   {"n_runs": 1, "capacity": 5, "obs_dim": 0}, {"n_runs": 1, "capacity": 2.5, "obs_dim": 2}):
        with pytest.raises(ValueError, match="must be an integer >= 1"):
            BatchedReplay(**kwargs)
    buf = BatchedReplay(n_runs=2, capacity=5, obs_dim=3)
    with pytest.raises(ValueError, match="empty"):
        buf.sample(torch.rand(2, 4))
    with pytest.raises(ValueError, match=r"states must have shape \(R=2, obs_dim=3\)"):
        buf.add(np.zeros((2, 4)), [0, 0], [0, 0], np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"actions must have shape \(R=2,\)"):
        buf.add(np.zeros((2, 3)), [0, 0, 0], [0, 0], np.zeros((2, 3)))
    _fill(buf, 1)
    with pytest.raises(ValueError, match=r"uniforms must have shape \(R=2, B\)"):
        buf.sample(torch.rand(3, 4))
