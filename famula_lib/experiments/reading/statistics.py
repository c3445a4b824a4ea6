"""The readings and statistics that Table I and the claims share (Section V): a run's score, the readings *train*
and *greedy*, the world of a set of records, and the comparisons (a bootstrap interval of a mean, a difference of
means, a relative effect, P(A > B)). Knows neither the tables (:mod:`famula_lib.experiments.reading.tables`) nor the claims
(:mod:`famula_lib.experiments.reading.claims`), which both read through it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = [
    "MEASURES", "Comparison", "compare", "mean_ci", "measure_scores", "records_world", "relative_compare", "run_means",
    "run_scores",
]

MEASURES = ("train", "greedy")
"""Table I's two readings: the training episodes' scores (with exploration) and the greedy evaluation episodes'."""


# --------------------------------------------------------------------------------------------------- readings
def run_scores(episode_scores: np.ndarray, last: int = 10) -> np.ndarray:
    """A run's score: the mean of its last ``last`` episode scores. ``episode_scores`` has shape (runs, episodes)."""
    s = np.asarray(episode_scores, dtype=float)
    if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 1:
        raise ValueError(f"episode scores must have shape (runs, episodes), got {s.shape}")
    if last < 1:
        raise ValueError(f"last must be >= 1, got {last}")
    return s[:, -min(last, s.shape[1]):].mean(axis=1)


def run_means(values: np.ndarray, last: int = 10) -> np.ndarray:
    """Per-run mean over the last ``last`` episodes of a per-episode quantity (runs, episodes) with gaps (nan), such
    as the Q-value entropy near a hand; runs without any value are dropped."""
    v = np.asarray(values, dtype=float)[:, -last:]
    keep = ~np.all(np.isnan(v), axis=1)
    with np.errstate(invalid="ignore"):
        return np.nanmean(v[keep], axis=1) if keep.any() else np.zeros(0)


def measure_scores(records, measure: str) -> np.ndarray:
    """Per-episode scores (runs, episodes) of a SettingRecords under a reading of :data:`MEASURES`."""
    if measure not in MEASURES:
        raise ValueError(f"unknown measure {measure!r}; valid: {MEASURES}")
    return records.scores if measure == "train" else records.greedy_scores


def records_world(records: Sequence[object]) -> str:
    """The one world that all ``records`` come from (``meta["world"]``; ``plausible`` where a record names none)."""
    worlds = {(getattr(r, "meta", None) or {}).get("world", "plausible") for r in records}
    if len(worlds) > 1:
        raise ValueError(f"records of different worlds cannot be judged together: {sorted(worlds)}")
    return worlds.pop() if worlds else "plausible"


# --------------------------------------------------------------------------------------------------- statistics
@dataclass(frozen=True)
class Comparison:
    """Setting A against setting B."""

    difference: float  # mean(A) - mean(B)
    ci_low: float  # 95 % bootstrap interval of the difference
    ci_high: float
    p_improvement: float  # P(a random run of A scores above a random run of B), ties counted half

    def text(self, digits: int = 1) -> str:
        """``+d [+low, +high]``."""
        return f"{self.difference:+.{digits}f} [{self.ci_low:+.{digits}f}, {self.ci_high:+.{digits}f}]"

    def percent(self) -> str:
        """``+d% [+low%, +high%]`` of a relative effect (``-`` where there is none)."""
        if np.isnan(self.difference):
            return "-"
        return f"{self.difference:+.0%} [{self.ci_low:+.0%}, {self.ci_high:+.0%}]"


def mean_ci(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    """95 % percentile bootstrap interval of a mean (the mean itself, twice, for fewer than 2 or equal values)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2 or np.ptp(values) == 0:
        m = float(np.mean(values)) if len(values) else float("nan")
        return m, m
    res = stats.bootstrap((values,), np.mean, confidence_level=0.95, n_resamples=9999, method="percentile",
                          random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def compare(a: np.ndarray, b: np.ndarray | None = None, seed: int = 0) -> Comparison:
    """Difference of means with a 95 % bootstrap interval (independent resampling of both), and P(A > B). Without
    ``b``: the mean of ``a`` against 0 (P: the fraction of values above 0)."""
    a = np.asarray(a, dtype=float)
    nan = Comparison(float("nan"), float("nan"), float("nan"), float("nan"))
    if b is None:
        if a.size < 1:
            return nan
        low, high = mean_ci(a, seed)
        return Comparison(float(a.mean()), low, high, float((a > 0).mean() + 0.5 * (a == 0).mean()))
    b = np.asarray(b, dtype=float)
    if a.size < 1 or b.size < 1:
        return nan
    diff = float(a.mean() - b.mean())
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        low = high = diff
    else:
        res = stats.bootstrap((a, b), lambda x, y, axis=-1: np.mean(x, axis=axis) - np.mean(y, axis=axis),
                              confidence_level=0.95, n_resamples=9999, method="percentile", vectorized=True,
                              random_state=np.random.default_rng(seed))
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    greater = (a[:, None] > b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean()
    return Comparison(diff, low, high, float(greater))


def relative_compare(a: np.ndarray, b: np.ndarray, seed: int = 0, confidence: float = 0.95) -> Comparison:
    """``mean(a) / mean(b) - 1`` (one value per run on each side) with a percentile bootstrap interval (each side
    resampled independently) and P(A > B); nan where either side is empty or B's mean is 0."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    nan = Comparison(float("nan"), float("nan"), float("nan"), float("nan"))
    if a.size < 1 or b.size < 1 or b.mean() == 0:
        return nan
    effect = float(a.mean() / b.mean() - 1)
    if a.size < 2 or b.size < 2 or (np.ptp(a) == 0 and np.ptp(b) == 0):
        low = high = effect
    else:
        def ratio(x, y, axis=-1):
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.mean(x, axis=axis) / np.mean(y, axis=axis) - 1

        res = stats.bootstrap((a, b), ratio, confidence_level=confidence, n_resamples=9999, method="percentile",
                              vectorized=True, random_state=np.random.default_rng(seed))
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    greater = (a[:, None] > b[None, :]).mean() + 0.5 * (a[:, None] == b[None, :]).mean()
    return Comparison(effect, low, high, float(greater))
