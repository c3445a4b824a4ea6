"""Fakes that several test files share (the tests import them; ``tests/conftest.py``'s fixtures hand out the records
builder bound to a test's ``rng``): the one toy environment, comparisons with a given interval (the verdict rules'
input), synthetic run scores with an exact mean, and fake records of runs as the readers take them."""

from __future__ import annotations

from collections.abc import Callable, Mapping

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


# --------------------------------------------------------------------------------------------------- comparisons
def C(*interval: float) -> Comparison:
    """A comparison (setting A against B, p = 0.5) with the interval [low, high]: ``C(low, high)`` has its midpoint
    as the difference, ``C(difference, low, high)`` (Comparison's own order) the difference given."""
    if len(interval) == 2:
        low, high = interval
        return Comparison((low + high) / 2, low, high, 0.5)
    difference, low, high = interval
    return Comparison(difference, low, high, 0.5)


NAN = Comparison(float("nan"), float("nan"), float("nan"), float("nan"))
"""A comparison that could not be made (too few runs)."""


# --------------------------------------------------------------------------------------------------- runs
def runs(mean: float, sd: float = 1.0, n: int = 10, seed: int = 0) -> np.ndarray:
    """``n`` synthetic run scores (shape ``(n,)``, one number per run, in the unit of ``mean``: a score is the
    percentage of an episode's steps in which a hand moved) with exactly this mean and this sample standard deviation
    (ddof = 1); the same ``seed`` gives the same runs."""
    z = np.random.default_rng(seed).standard_normal(n)
    z = (z - z.mean()) / z.std(ddof=1)
    return mean + sd * z


# --------------------------------------------------------------------------------------------------- records
class FakeRecords:
    """One setting's records as the readers read them (the fields of ``runs/records.SettingRecords`` they use):

    * ``setting``: the registered :class:`Setting` (or any object with its ``name``, ``label`` and ``paper``);
    * ``scores`` and ``greedy_scores``: ``(runs, episodes)``, the paper's score (percentage of an episode's steps in
      which a hand moved) of each training and each greedy evaluation episode; ``greedy_scores`` is ``scores`` where
      none is given;
    * ``positions``: fingertip visit counts ``(runs, episodes, B, B)`` (``B = 4`` here);
    * ``entropy_near`` and ``entropy_far``: ``(runs, episodes)``, the mean eq. 11 entropy of the Q-values (nats) with
      the fingertip near a hand and elsewhere (nan where there was none);
    * ``meta``: ``{"world": world}`` where a world is given, else ``{}`` (the readers then take ``plausible``);
    * ``spec``: the run spec a record stores (``meta.json``), as the readers read it back: the setting's, in its
      world, at profile ``smoke``, seed 0 (no setting: no spec, an AttributeError as for a record without one).
    """

    def __init__(self, setting=None, scores=None, greedy_scores=None, positions=None, entropy_near=None,
                 entropy_far=None, world: str | None = None):
        self.setting, self.scores = setting, scores
        self.greedy_scores = scores if greedy_scores is None else greedy_scores
        self.positions, self.entropy_near, self.entropy_far = positions, entropy_near, entropy_far
        self.meta = {} if world is None else {"world": world}

    @property
    def spec(self):
        if self.setting is None:
            raise AttributeError("spec")
        from famula_lib.experiments.registry.spec import spec_of_setting

        return spec_of_setting(self.setting, self.meta.get("world", "plausible"), "smoke", 0)


def fake_records(levels: Mapping[str, float], rng: np.random.Generator, *, runs: int = 8, episodes: int = 12,
                 sd: float = 1.0, clip: bool = False, greedy_level: Callable[[float], float] | None = None,
                 greedy_share: float | None = None, visits: bool = False,
                 world: str | None = None) -> dict[str, FakeRecords]:
    """A records dict as the readers take it: setting name -> :class:`FakeRecords`, one per name of ``levels`` (a
    setting of the ``plausible`` registry, in that order) with its mean score level (percent of steps).

    Drawn from ``rng``, setting after setting: ``scores`` ``(runs, episodes)`` ~ N(level, sd); then ``greedy_scores``
    ``(runs, episodes)`` ~ N(greedy_level(level), sd) (default: the level itself), or, with ``greedy_share``, no draw:
    that share of the training scores; ``clip`` clips both at 0 (a score is never negative). With ``visits``, then
    ``positions`` ``(runs, episodes, 4, 4)`` ~ integers in [0, 20), ``entropy_near`` ~ N(1.0, 0.05) and
    ``entropy_far`` ~ N(1.6, 0.05) (nats, ``(runs, episodes)``). ``world``: each record's ``meta["world"]``."""
    from famula_lib.experiments.registry.settings import get_setting

    if greedy_level is not None and greedy_share is not None:
        raise ValueError("greedy scores are drawn at greedy_level or are greedy_share of the scores, not both")
    shape = (runs, episodes)

    def draw(level: float) -> np.ndarray:
        x = rng.normal(level, sd, shape)
        return np.clip(x, 0, None) if clip else x

    out = {}
    for name, level in levels.items():
        scores = draw(level)
        if greedy_share is not None:
            greedy = scores * greedy_share
        else:
            greedy = draw(level if greedy_level is None else greedy_level(level))
        rec = FakeRecords(get_setting(name), scores, greedy, world=world)
        if visits:
            rec.positions = rng.integers(0, 20, (*shape, 4, 4))
            rec.entropy_near, rec.entropy_far = rng.normal(1.0, 0.05, shape), rng.normal(1.6, 0.05, shape)
        out[name] = rec
    return out
