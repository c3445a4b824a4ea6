"""Issue "robust" ("Is it our world?"): the rules that pick the multiverse's points and read its records, committed
with tests of every outcome on synthetic records before any of those records existed (the protocol:
:mod:`famula_lib.experiments.registry.multiverse_plan`).

* :func:`multiverse_points`: which points of the learnability map the multiverse trains;
* :func:`across_verdict`: one verdict per claim across every point (a specification curve's reading);
* the secondary readings, named as such beside the pre-registered verdicts of the 25-run table (which stay as they
  are): :func:`floor_adjusted_compare` (the effect above the random floor), :func:`c9_differentiation_verdict` (C9
  with a smallest effect that counts), :func:`c10b_signed_verdict` (C10b with its sign), :func:`c6_best_verdict` (C6
  as "best among all reward settings");
* the claims not judged before: :func:`highest_max_verdict` (goal + tutoring "achieves the highest maximum score of
  all models"), :func:`spread_verdict` (sigma_avg against the paper's), :func:`quarter_verdict` (C2's "up to 1/4").

For the new points the primary reading stays the relative one of :mod:`famula_lib.experiments.reading.relative`
(train reading, 95 % intervals); the secondary readings decide nothing there either.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.experiments.reading.learnability_rule import train_reading
from famula_lib.experiments.reading.map_records import map_record
from famula_lib.experiments.reading.statistics import Comparison, relative_compare
from famula_lib.experiments.reading.verdicts import minimally_worse_verdict
from famula_lib.experiments.registry.learnability_plan import BEST, MapTask
from famula_lib.experiments.registry.multiverse_plan import (
    LEVEL_FLOOR,
    MEMORIES,
    RANDOM_CEILING,
    TABLE_POINTS,
    MultiversePoint,
)
from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name
from famula_lib.experiments.runs.records import RecordError

__all__ = [
    "C9_SMALLEST_EFFECT", "QUARTER_BAND", "PointReading", "across_verdict", "c6_best_verdict",
    "c9_differentiation_verdict", "c10b_signed_verdict", "floor_adjusted_compare", "highest_max_verdict",
    "map_point_rows", "multiverse_points", "point_is_learnable", "quarter_verdict", "spread_verdict",
]

C9_SMALLEST_EFFECT = 0.25
"""C9's smallest effect that counts: L1's Q-values differentiate at least a quarter more than no regularisation's,
differentiation being the distance of the entropy of softmax(Q) from its maximum, ln 6 - H (0 for uniform
Q-values). The 25-run table read 1.694 against 1.705 nats: differentiation 0.098 against 0.087, +13 %."""
QUARTER_BAND = (0.125, 0.5)
"""C2's "up to 1/4 of the network": the largest run's fraction of constantly negative ReLU units agrees with the
paper when it lies within a factor 2 of a quarter."""


# --------------------------------------------------------------------------------------------------- the points
def point_is_learnable(best: float, random: float, floor: float = LEVEL_FLOOR,
                       ceiling: float = RANDOM_CEILING) -> bool:
    """The point rule's two conditions on the map's stage-1 numbers (point estimates): the best configuration
    reaches at least ``floor`` (29.5 %, half the paper's level) and the random policy stays below ``ceiling``."""
    return best >= floor and random < ceiling


def map_point_rows(out=None) -> list[dict]:
    """The point rule's input, read from the learnability map's stage-1 records (profile ``map``, 4 runs x 40
    episodes, seed 100): per world of the map and memory with a record of the best configuration, the best
    configuration's train reading (the mean over runs of each run's last 10 episodes) and the random policy's mean
    score; in the map's order of worlds, the paper's memory first."""
    rows = []
    for variant in MEMORIES:
        for force in DRIVE_FORCES_MN:
            world = drive_world_name(force)
            try:
                best = map_record(MapTask(world, BEST, "map", variant), out).scores
                random = map_record(MapTask(world, "random", "map"), out).scores
            except RecordError:
                continue
            rows.append({"world": world, "variant": variant, "best": float(train_reading(best).mean()),
                         "random": float(random.mean())})
    return rows


def multiverse_points(rows: Sequence[Mapping], table_points: Sequence[MultiversePoint] = TABLE_POINTS
                      ) -> list[MultiversePoint]:
    """The multiverse's new points from the map's stage-1 rows, each ``{"world", "variant", "best", "random"}``
    (``variant`` a key of :data:`~famula_lib.experiments.registry.multiverse_plan.MEMORIES`): every row that
    :func:`point_is_learnable`, less the table points (recorded already), in the rows' order."""
    table = {(p.world, p.variant) for p in table_points}
    points = []
    for row in rows:
        if row["variant"] not in MEMORIES:
            raise ValueError(f"unknown memory {row['variant']!r}; valid: {sorted(MEMORIES)}")
        if point_is_learnable(row["best"], row["random"]) and (row["world"], row["variant"]) not in table:
            points.append(MultiversePoint(row["world"], row["variant"]))
    return points


# --------------------------------------------------------------------------------------------------- across
@dataclass(frozen=True)
class PointReading:
    """One claim at one point: the point's label, its verdict by the claim's own rule, and its interval."""

    label: str
    verdict: str
    comparison: Comparison | None  # None where the point has no record of a side of the claim

    def holds(self, value: float) -> bool:
        c = self.comparison
        return c is not None and c.ci_low <= value <= c.ci_high

    @property
    def side(self) -> int:
        """+1 / -1 where the interval excludes 0 above / below, 0 where it holds 0 (or there is none)."""
        c = self.comparison
        if c is None or np.isnan(c.difference):
            return 0
        return 1 if c.ci_low > 0 else -1 if c.ci_high < 0 else 0


def across_verdict(readings: Sequence[PointReading], paper_effect: float | None) -> str:
    """A claim across the multiverse, from its reading at every point (``paper_effect``: the paper's relative
    effect; ``None`` for C10b, which has no number). In this order:

    * **not run** where no point has both sides recorded;
    * **reproduced everywhere** where every recorded point's verdict is *reproduced*;
    * **depends on the world** where the points disagree beyond noise: some intervals exclude 0 above and others
      below, or some points reproduce the claim while others rule it out (*not reproduced*);
    * **reproduced where: <points>** where some points reproduce it and none rules it out;
    * **direction only everywhere** where every point shows the paper's direction and none its size;
    * **not reproduced anywhere** where the paper's effect lies outside every point's interval (for C10b: every
      point *not reproduced*);
    * **inconclusive** otherwise.
    """
    done = [r for r in readings if r.comparison is not None and not np.isnan(r.comparison.difference)]
    if not done:
        return "not run"
    verdicts = [r.verdict for r in done]
    if all(v == "reproduced" for v in verdicts):
        return "reproduced everywhere"
    sides = {r.side for r in done}
    if {1, -1} <= sides or ("reproduced" in verdicts and "not reproduced" in verdicts):
        return "depends on the world"
    if "reproduced" in verdicts:
        return "reproduced where: " + ", ".join(r.label for r in done if r.verdict == "reproduced")
    if all(v == "direction only" for v in verdicts):
        return "direction only everywhere"
    if paper_effect is None:
        if all(v == "not reproduced" for v in verdicts):
            return "not reproduced anywhere"
    elif not any(r.holds(paper_effect) for r in done):
        return "not reproduced anywhere"
    return "inconclusive"


# --------------------------------------------------------------------------------------------------- secondary
def floor_adjusted_compare(a: np.ndarray, b: np.ndarray, random: np.ndarray, seed: int = 0,
                           n_boot: int = 9999, confidence: float = 0.95) -> Comparison:
    """The effect above the random floor r, ``(mean(A) - r) / (mean(B) - r) - 1``, one score per run of A, B and the
    random policy (each resampled on its own), with a percentile bootstrap interval; P(A > B) as in
    :func:`~famula_lib.experiments.reading.statistics.relative_compare`. The paper gives no random policy: its
    effect is read as stated (a floor of 0). Resamples where B does not lie above the floor are dropped; nan where
    B's mean does not."""
    a, b, r = (np.asarray(x, float) for x in (a, b, random))
    base = relative_compare(a, b, seed)
    nan = Comparison(float("nan"), float("nan"), float("nan"), base.p_improvement)
    if min(a.size, b.size, r.size) < 1 or b.mean() <= r.mean():
        return nan
    point = float((a.mean() - r.mean()) / (b.mean() - r.mean()) - 1)
    rng = np.random.default_rng(seed)
    ma = a[rng.integers(0, a.size, (n_boot, a.size))].mean(1)
    mb = b[rng.integers(0, b.size, (n_boot, b.size))].mean(1)
    mr = r[rng.integers(0, r.size, (n_boot, r.size))].mean(1)
    keep = mb > mr
    values = (ma[keep] - mr[keep]) / (mb[keep] - mr[keep]) - 1
    tail = 50 * (1 - confidence)
    low, high = np.percentile(values, [tail, 100 - tail])
    return Comparison(point, float(low), float(high), base.p_improvement)


def c9_differentiation_verdict(l1_entropy: np.ndarray, none_entropy: np.ndarray, n_actions: int = 6,
                               smallest: float = C9_SMALLEST_EFFECT) -> tuple[str, Comparison]:
    """C9 with a smallest effect that counts: per run the mean entropy of softmax(Q) near a hand (eq. 11), as
    differentiation ln(A) - H; L1's relative to no regularisation's, 95 % interval. **reproduced** when the interval
    lies above ``smallest`` (+25 %); **smaller than counts** when it lies above 0 but reaches below ``smallest``;
    **not reproduced** when it lies below 0, or holds 0 and lies wholly below ``smallest``; **inconclusive**
    otherwise."""
    top = math.log(n_actions)
    c = relative_compare(top - np.asarray(l1_entropy, float), top - np.asarray(none_entropy, float))
    if np.isnan(c.difference):
        return "no data", c
    if c.ci_low > smallest:
        return "reproduced", c
    if c.ci_low > 0:
        return "smaller than counts", c
    if c.ci_high < 0 or c.ci_high < smallest:
        return "not reproduced", c
    return "inconclusive", c


def c10b_signed_verdict(comparison90: Comparison, margin: float) -> str:
    """C10b with its sign, "L2 minimally *worse* than L1", relative (L2 / L1 - 1, 90 % interval): **reproduced**
    when the interval lies within [-margin, +margin] *and* L2's mean lies below L1's; **equivalent, not worse**
    when it lies within the margin but L2's mean is not below; **not reproduced** when it lies wholly above 0 or
    wholly below -margin (checked first: an interval wholly above 0 and within the margin is not reproduced);
    **inconclusive** otherwise."""
    base = minimally_worse_verdict(comparison90, margin)  # the unsigned rule, then its sign
    if base == "reproduced" and comparison90.difference >= 0:
        return "equivalent, not worse"
    return "inconclusive" if base == "direction only" else base


def c6_best_verdict(best: Comparison, over_goal: Comparison) -> str:
    """C6 as "all three rewards give the best average among the reward settings": the best configuration against
    goal + tutoring (``best``) and against goal alone (``over_goal``), relative, 95 % intervals. **reproduced**
    when both lie above 0; **not reproduced** when either lies below 0; **inconclusive** otherwise."""
    if np.isnan(best.difference) or np.isnan(over_goal.difference):
        return "no data"
    if best.ci_low > 0 and over_goal.ci_low > 0:
        return "reproduced"
    if best.ci_high < 0 or over_goal.ci_high < 0:
        return "not reproduced"
    return "inconclusive"


# --------------------------------------------------------------------------------------------------- new claims
def highest_max_verdict(scores: Mapping[str, np.ndarray], claimed: str = "goal_tutoring", seed: int = 0,
                        n_boot: int = 9999) -> tuple[str, float]:
    """"Goal + tutoring achieves the highest maximum score of all models": score_max is the best run's score (one
    score per run of each learning setting), prone to chance as the paper says. The bootstrap probability P that
    ``claimed`` holds the highest score_max (runs resampled within each setting; ties shared). **reproduced** when
    P >= 0.5 (more likely than all others together); **not reproduced** when P is below chance, 1 / (number of
    settings); **inconclusive** otherwise. Returns the verdict and P."""
    if claimed not in scores:
        raise ValueError(f"{claimed!r} has no scores; settings: {sorted(scores)}")
    names = list(scores)
    rng = np.random.default_rng(seed)
    maxima = np.stack([np.asarray(scores[n], float)[rng.integers(0, len(scores[n]), (n_boot, len(scores[n])))]
                       .max(axis=1) for n in names])
    top = maxima.max(axis=0)
    winners = maxima == top
    p = float((winners[names.index(claimed)] / winners.sum(axis=0)).mean())
    if p >= 0.5:
        return "reproduced", p
    if p < 1 / len(names):
        return "not reproduced", p
    return "inconclusive", p


def spread_verdict(run_scores: np.ndarray, paper_sigma: float, paper_avg: float, seed: int = 0,
                   n_boot: int = 9999) -> tuple[str, tuple[float, float, float]]:
    """sigma_avg against the paper's, at the world's scale: the coefficient of variation (the standard deviation over
    runs, population form as Table I's sigma_avg, over the mean) with a 95 % bootstrap interval, against the paper's sigma_avg / score_avg. **reproduced** when
    the interval holds the paper's; **larger spread** / **smaller spread** when it lies wholly above / below.
    Returns the verdict and (cv, low, high)."""
    x = np.asarray(run_scores, float)
    if x.size < 2 or x.mean() <= 0:
        return "no data", (float("nan"),) * 3
    rng = np.random.default_rng(seed)
    s = x[rng.integers(0, x.size, (n_boot, x.size))]
    cvs = s.std(axis=1) / s.mean(axis=1)
    low, high = (float(v) for v in np.percentile(cvs, [2.5, 97.5]))
    cv, paper = float(x.std() / x.mean()), paper_sigma / paper_avg
    verdict = "larger spread" if low > paper else "smaller spread" if high < paper else "reproduced"
    return verdict, (cv, low, high)


def quarter_verdict(relu_dead_fractions: np.ndarray, band: tuple[float, float] = QUARTER_BAND) -> str:
    """C2's "the activations of up to 1/4 of the network became constantly negative": per run of a ReLU network
    that learns, the fraction of hidden units never active on its replay states after training. **reproduced** when
    the largest run's fraction lies within ``band`` (a factor 2 of a quarter); **fewer than stated** when below it;
    **more than stated** when above."""
    x = np.asarray(relu_dead_fractions, float)
    if x.size == 0:
        return "no data"
    top = float(np.nanmax(x))
    low, high = band
    return "reproduced" if low <= top <= high else "fewer than stated" if top < low else "more than stated"
