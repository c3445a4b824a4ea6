"""Experience replay of Section IV, for R runs at once.

"We trained in batches of 32 examples sampled uniformly from buffered experiences which consists of transitions from
the last 1500 time-steps." Each run has its own ring buffer of the last ``capacity`` transitions
``(s_t, a_t, r_{t+1}, s_{t+1}, terminated)``; the R buffers are one set of tensors with a leading run axis, written
together (the runs advance in lock-step) and sampled together with one gather, without a Python loop over runs.

Sampling is uniform *with* replacement over the transitions stored so far (an open choice; with 32 of 1500 a repeated
index is rare). The random numbers are not drawn here: :meth:`BatchedReplay.sample` takes per-run uniforms in [0, 1),
which the agent draws from each run's own stream, so what run r replays does not depend on the other runs.

``terminated`` marks transitions into a terminal state (no bootstrapping). The clock table never terminates; its
episodes end by truncation, and the last transition of an episode is stored as an ordinary one (its next state is a
real state whose value is bootstrapped), as it should be for a time limit that is not part of the task.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from famula_lib.checks import check_int

__all__ = ["BatchedReplay", "ReplayBatch"]


class ReplayBatch(NamedTuple):
    """A batch of B transitions for each of R runs; leading axes ``(R, B)``."""

    states: Tensor  # (R, B, obs_dim) float32
    actions: Tensor  # (R, B) int64
    rewards: Tensor  # (R, B) float32
    next_states: Tensor  # (R, B, obs_dim) float32
    terminated: Tensor  # (R, B) float32, 1.0 for a transition into a terminal state


def _as_2d(name: str, value, n_runs: int, dtype) -> Tensor:
    t = torch.as_tensor(np.asarray(value), dtype=dtype)
    if t.shape != (n_runs,):
        raise ValueError(f"{name} must have shape (R={n_runs},), got {tuple(t.shape)}")
    return t


class BatchedReplay:
    """R ring buffers of the last ``capacity`` transitions.

    Args:
        n_runs: R (>= 1).
        capacity: transitions kept per run (the paper: 1500).
        obs_dim: length of a state vector.
    """

    def __init__(self, n_runs: int, capacity: int, obs_dim: int) -> None:
        for name, value in (("n_runs", n_runs), ("capacity", capacity), ("obs_dim", obs_dim)):
            check_int(value, f"replay {name}", 1)
        self.n_runs, self.capacity, self.obs_dim = int(n_runs), int(capacity), int(obs_dim)
        self.states = torch.zeros(n_runs, capacity, obs_dim)
        self.next_states = torch.zeros(n_runs, capacity, obs_dim)
        self.actions = torch.zeros(n_runs, capacity, dtype=torch.int64)
        self.rewards = torch.zeros(n_runs, capacity)
        self.terminated = torch.zeros(n_runs, capacity)
        self.size = 0  # transitions stored per run (the same for all runs: they are written together)
        self.position = 0  # next slot to write
        self._runs = torch.arange(n_runs)[:, None]

    def __len__(self) -> int:
        return self.size

    def add(self, states, actions, rewards, next_states, terminated=None) -> int:
        """Store one transition per run. ``states``, ``next_states``: ``(R, obs_dim)``; the others ``(R,)``.
        Returns the slot written (the same in every run)."""
        s = torch.as_tensor(np.asarray(states), dtype=torch.float32)
        s2 = torch.as_tensor(np.asarray(next_states), dtype=torch.float32)
        for name, t in (("states", s), ("next_states", s2)):
            if t.shape != (self.n_runs, self.obs_dim):
                raise ValueError(f"{name} must have shape (R={self.n_runs}, obs_dim={self.obs_dim}), got {tuple(t.shape)}")
        a = _as_2d("actions", actions, self.n_runs, torch.int64)
        r = _as_2d("rewards", rewards, self.n_runs, torch.float32)
        d = torch.zeros(self.n_runs) if terminated is None else _as_2d("terminated", terminated, self.n_runs,
                                                                        torch.float32)
        i = self.position
        self.states[:, i] = s
        self.next_states[:, i] = s2
        self.actions[:, i] = a
        self.rewards[:, i] = r
        self.terminated[:, i] = d
        self.position = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return i

    def indices(self, uniforms: Tensor) -> Tensor:
        """Slot indices ``(R, B)`` from uniforms in [0, 1): ``floor(u * size)``, uniform over the stored transitions.

        The slot order does not matter (sampling is uniform over what is stored), so ``floor(u * size)`` indexes the
        slots 0..size-1 directly; before the buffer is full those are exactly the transitions written so far.
        """
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return (uniforms * self.size).long().clamp_(max=self.size - 1)

    def indices_np(self, uniforms: np.ndarray) -> np.ndarray:
        """:meth:`indices` in numpy (int64), from uniforms ``(R, B)`` in [0, 1)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return np.minimum((uniforms * self.size).astype(np.int64), self.size - 1)

    def sample(self, uniforms: Tensor) -> ReplayBatch:
        """One batch per run; ``uniforms`` ``(R, B)`` in [0, 1) from each run's own random stream."""
        u = torch.as_tensor(uniforms)
        if u.dim() != 2 or u.shape[0] != self.n_runs:
            raise ValueError(f"uniforms must have shape (R={self.n_runs}, B), got {tuple(u.shape)}")
        return self.gather(self.indices(u))

    def flat_indices(self, idx: Tensor) -> Tensor:
        """Slots ``idx`` ``(R, B)`` as indices into the buffers flattened over (run, slot), ``(R * B,)``."""
        return (idx + self._runs * self.capacity).reshape(-1)

    def gather(self, idx: Tensor) -> ReplayBatch:
        """The transitions in slots ``idx`` ``(R, B)`` of each run (``index_select`` on flattened buffers: a few
        times faster than advanced indexing at these sizes)."""
        flat = self.flat_indices(idx)
        shape = tuple(idx.shape)
        rows = self.n_runs * self.capacity
        return ReplayBatch(
            self.states.view(rows, self.obs_dim).index_select(0, flat).view(*shape, self.obs_dim),
            self.actions.view(-1).take(flat).view(shape),
            self.rewards.view(-1).take(flat).view(shape),
            self.next_states.view(rows, self.obs_dim).index_select(0, flat).view(*shape, self.obs_dim),
            self.terminated.view(-1).take(flat).view(shape),
        )

    # ------------------------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """The buffers' contents (copies) and write position, for checkpoints."""
        return {
            "capacity": self.capacity, "size": self.size, "position": self.position,
            "states": self.states.clone(), "next_states": self.next_states.clone(), "actions": self.actions.clone(),
            "rewards": self.rewards.clone(), "terminated": self.terminated.clone(),
        }

    def load_state_dict(self, state: dict) -> None:
        if state["capacity"] != self.capacity or tuple(state["states"].shape) != tuple(self.states.shape):
            raise ValueError(
                f"replay state of shape {tuple(state['states'].shape)} does not fit a buffer of shape "
                f"{tuple(self.states.shape)}"
            )
        for name in ("states", "next_states", "actions", "rewards", "terminated"):
            getattr(self, name).copy_(state[name])
        self.size, self.position = int(state["size"]), int(state["position"])
