"""Fakes that several test files share (imported by ``tests/conftest.py`` and the tests): the one toy environment, and
a comparison with a given interval (the verdict rules' input)."""

import numpy as np

from famula_lib.experiments.reading.tables import Comparison


class Chain:
    """A chain of ``n`` cells; action 0 steps right, 1 steps left, 2-5 stay. Stepping onto the last cell pays 1
    (``info["paid"]``, which only a test's own recorder reads: the trainer knows no task) and restarts the walk on a
    random cell (a continuing task). Observation: one-hot of the previous and the current cell (two frames, as eq. 8).
    With any gamma < 1 the optimal policy steps right in every cell (1 step in 4 pays)."""

    action_space = type("Discrete", (), {"n": 6})()

    def __init__(self, n: int = 5):
        self.n = n
        self.rng = np.random.default_rng(0)
        self.prev = self.pos = 0

    def _obs(self):
        o = np.zeros(2 * self.n, dtype=np.float32)
        o[self.prev] = 1.0
        o[self.n + self.pos] = 1.0
        return o

    def reset(self, seed=None):
        self.rng = np.random.default_rng(seed)
        self.prev = self.pos = int(self.rng.integers(0, self.n - 1))
        return self._obs(), {}

    def step(self, action):
        self.prev = self.pos
        if action == 0:
            self.pos = min(self.pos + 1, self.n - 1)
        elif action == 1:
            self.pos = max(self.pos - 1, 0)
        paid = self.pos == self.n - 1
        if paid:
            self.prev = self.pos = int(self.rng.integers(0, self.n - 1))
        return self._obs(), float(paid), False, False, {"paid": paid}


def C(low, high):
    """A comparison with the interval [low, high] (difference its midpoint)."""
    return Comparison((low + high) / 2, low, high, 0.5)


NAN = Comparison(float("nan"), float("nan"), float("nan"), float("nan"))
"""A comparison that could not be made (too few runs)."""
