"""Issue "trust" ("Is it our code?"): the rules that read its records, committed with tests of every outcome on
synthetic runs before any of those records existed (the protocol: :mod:`famula_lib.experiments.registry.trust_plan`).

* :func:`equivalence_verdict`: does our learner, configured as SB3's DQN, score as SB3 does?
* :func:`ladder_reading`: which of the open choices between that configuration and the paper's best move the level?
* :func:`rival_reading`: what explains the gap between learning on and learning off in the score reading?

Each reads one score per run (the mean of its last 10 episodes, the train reading primary).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.experiments.reading.statistics import Comparison, compare, relative_compare

__all__ = [
    "EQUIVALENCE_CONFIDENCE", "EQUIVALENCE_MARGIN", "GAP_SHARE", "RETAINED", "LadderReading", "LadderStep",
    "equivalence_verdict", "ladder_reading", "retained_share", "rival_reading",
]

EQUIVALENCE_MARGIN = 0.10
"""Our SB3-configured learner scores as SB3 does when their relative difference lies within +-10 % of SB3's level
(at SB3's 60 % in ``drive_50mN``, +-6 points: less than the 6-8 points the question is about)."""
EQUIVALENCE_CONFIDENCE = 0.90
"""Two one-sided tests at 5 % each: the 90 % interval must lie within the margin (TOST)."""
GAP_SHARE = 0.5
"""A rung "costs most of the gap" when its own drop is at least half of the gap between SB3 and the paper's best
configuration as we run it."""
RETAINED = 0.5
"""A mode of the rival reading "keeps the score" when it keeps at least half of the gain of learning on over
learning off, (mode - d) / (a - d); it "loses" it when it keeps less than half."""


# --------------------------------------------------------------------------------------------------- 1. equivalence
def equivalence_verdict(ours: np.ndarray, sb3: np.ndarray, margin: float = EQUIVALENCE_MARGIN,
                        confidence: float = EQUIVALENCE_CONFIDENCE) -> tuple[str, Comparison]:
    """Our learner configured as SB3's against SB3's DQN, one score per run each: the relative difference
    ours / SB3 - 1 with its 90 % percentile bootstrap interval. **equivalent** when the interval lies within
    [-margin, +margin] ("our code, configured as SB3, scores as SB3 does"); **below SB3** when it lies wholly below
    -margin, **above SB3** when wholly above +margin (then the difference is our code's, by that much);
    **inconclusive** otherwise (the interval crosses a margin: neither equivalence nor a difference beyond the
    margin is shown)."""
    rel = relative_compare(np.asarray(ours, float), np.asarray(sb3, float), confidence=confidence)
    if np.isnan(rel.difference):
        return "not run", rel
    if -margin <= rel.ci_low and rel.ci_high <= margin:
        return "equivalent", rel
    if rel.ci_high < -margin:
        return "below SB3", rel
    if rel.ci_low > margin:
        return "above SB3", rel
    return "inconclusive", rel


# --------------------------------------------------------------------------------------------------- 2. the ladder
@dataclass(frozen=True)
class LadderStep:
    """One rung against the rung before it."""

    name: str
    change: str
    source: str  # "paper" or "open"
    level: float  # the rung's mean score, %
    points: Comparison  # this rung minus the one before, points (95 %)
    relative: Comparison  # this rung / the one before - 1 (95 %)

    @property
    def moves(self) -> str:
        """``up`` or ``down`` where the 95 % interval of the points excludes 0, else ``no move shown``."""
        if self.points.ci_low > 0:
            return "up"
        if self.points.ci_high < 0:
            return "down"
        return "no move shown"


@dataclass(frozen=True)
class LadderReading:
    """The ladder read: each rung's step, the gap between SB3 and the last rung, and which rung (if any) costs
    most of it."""

    steps: tuple[LadderStep, ...]
    gap: Comparison  # SB3 minus the last rung (the paper's best configuration as we run it), points
    costly: LadderStep | None  # the rung that costs most of the gap, or None

    def sentence(self) -> str:
        """One generated sentence: which choices move the level, by how much, which do not, and the gap's owner."""
        moved = [s for s in self.steps if s.moves != "no move shown"]
        still = [s for s in self.steps if s.moves == "no move shown"]
        parts = []
        if moved:
            parts.append("; ".join(f"{s.change} ({_whose(s.source)}) moves the level {s.moves} by "
                                   f"{s.points.text(1)} points" for s in moved))
        if still:
            parts.append(f"{', '.join(s.change for s in still)} move{'s' if len(still) == 1 else ''} it by no "
                         f"amount the runs can show")
        text = ". ".join(p[0].upper() + p[1:] for p in parts) + "."
        if self.gap.ci_low <= 0:
            text += f" SB3 does not score above the paper's best configuration as we run it ({self.gap.text(1)})."
            down = [s for s in moved if s.moves == "down" and s.source == "paper"]
            if down:
                text += (f" So no choice owns a gap, but {' and '.join(s.change for s in down)}, the paper's own, "
                         f"lower{'s' if len(down) == 1 else ''} the level the paper's method reaches here.")
        elif self.costly is None:
            text += (f" No single choice costs most of the gap of {self.gap.text(1)} points between SB3 and the "
                     f"paper's best configuration as we run it.")
        elif self.costly.source == "paper":
            text += (f" One choice of the paper's, {self.costly.change}, costs most of the gap of "
                     f"{self.gap.text(1)} points: the paper's setting and the paper's level disagree here.")
        else:
            text += (f" One open choice of ours, {self.costly.change}, costs most of the gap of "
                     f"{self.gap.text(1)} points: a named sensitivity of Table I, which stays as it ran.")
        return text


def ladder_reading(rungs: Sequence[tuple[str, str, str, np.ndarray]], sb3: np.ndarray,
                   share: float = GAP_SHARE) -> LadderReading:
    """The ladder, from ``rungs`` in their fixed order, each ``(name, change, source, scores per run)`` (rung 0
    first: the SB3-configured learner), and SB3's scores per run. Each rung from the second is compared with the
    one before (95 % bootstrap intervals, points and relative). The gap is SB3 minus the last rung. A rung **costs
    most of the gap** when the gap's interval lies above 0, the rung moves the level *down* (its interval below 0)
    and its own drop is at least ``share`` of the gap's mean; where several do, the largest drop."""
    if len(rungs) < 2:
        raise ValueError(f"a ladder needs at least two rungs, got {len(rungs)}")
    steps = []
    for (_, _, _, before), (name, change, source, after) in itertools.pairwise(rungs):
        before, after = np.asarray(before, float), np.asarray(after, float)
        steps.append(LadderStep(name, change, source, float(after.mean()), compare(after, before),
                                relative_compare(after, before)))
    last = np.asarray(rungs[-1][3], float)
    gap = compare(np.asarray(sb3, float), last)
    costly = None
    if gap.ci_low > 0:
        drops = [s for s in steps if s.moves == "down" and -s.points.difference >= share * gap.difference]
        costly = min(drops, key=lambda s: s.points.difference) if drops else None
    return LadderReading(tuple(steps), gap, costly)


def _whose(source: str) -> str:
    return {"paper": "the paper's choice", "open": "an open choice of ours"}.get(source, source)


# --------------------------------------------------------------------------------------------------- 3. rival
def retained_share(mode: np.ndarray, a: np.ndarray, d: np.ndarray, seed: int = 0,
                   n_boot: int = 9999) -> tuple[float, float, float]:
    """The share of the learning gain a mode keeps, (mean(mode) - mean(d)) / (mean(a) - mean(d)), one score per
    network in each mode (the same networks: resampled together), with its 95 % percentile bootstrap interval.
    Resamples whose gain is 0 are dropped."""
    mode, a, d = (np.asarray(x, float) for x in (mode, a, d))
    if not (mode.shape == a.shape == d.shape) or mode.ndim != 1:
        raise ValueError(f"one score per network in each mode, the same networks: got {mode.shape}, {a.shape}, "
                         f"{d.shape}")
    gain = a.mean() - d.mean()
    point = float((mode.mean() - d.mean()) / gain) if gain != 0 else float("nan")
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, len(a), size=(n_boot, len(a)))
    g = a[idx].mean(1) - d[idx].mean(1)
    keep = g != 0
    shares = (mode[idx].mean(1)[keep] - d[idx].mean(1)[keep]) / g[keep]
    low, high = np.percentile(shares, [2.5, 97.5]) if shares.size else (float("nan"), float("nan"))
    return point, float(low), float(high)


def _kept(share: tuple[float, float, float], threshold: float) -> str:
    _, low, high = share
    if low > threshold:
        return "keeps"
    if high < threshold:
        return "loses"
    return "cannot tell"


def rival_reading(scores: Mapping[str, np.ndarray], threshold: float = RETAINED) -> dict:
    """What explains the gain of learning on, from one score per network in modes a (as in training), d (the same
    policy, learning off), e (learning on, the episode's own transitions withheld) and f (learning off, weights
    jolted by update-sized noise). First: is there a gain? (the 95 % interval of a - d, paired by network, above 0).
    Then each of e and f **keeps** the score (the interval of its retained share lies above ``threshold``),
    **loses** it (below), or **cannot tell**. The explanation the records support:

    * no gain: "no gain of learning on to explain";
    * f keeps: "movement of the weights alone explains it" (noise of an update's size does what learning does);
    * e keeps, f loses: "the updates explain it, not learning from the episode itself" (older memory suffices; the
      updates jolt the policy in a useful direction that noise does not);
    * e loses, f loses: "learning within the episode" (the episode's own transitions are needed);
    * otherwise: which of these the records cannot tell apart.
    """
    a, d = np.asarray(scores["a"], float), np.asarray(scores["d"], float)
    gain = compare(a - d)
    out: dict = {"gain": gain, "shares": {}, "verdicts": {}}
    if gain.ci_low <= 0:
        out["explanation"] = "no gain of learning on to explain"
        return out
    for m in ("e", "f"):
        share = retained_share(scores[m], a, d)
        out["shares"][m], out["verdicts"][m] = share, _kept(share, threshold)
    e, f = out["verdicts"]["e"], out["verdicts"]["f"]
    if f == "keeps":
        out["explanation"] = "movement of the weights alone explains it"
    elif e == "keeps" and f == "loses":
        out["explanation"] = "the updates explain it, not learning from the episode itself"
    elif e == "loses" and f == "loses":
        out["explanation"] = "learning within the episode"
    elif f == "cannot tell":
        out["explanation"] = ("the records cannot tell whether movement of the weights alone explains it" +
                              ("" if e == "cannot tell" else
                               f" (withholding the episode {e} the score)"))
    else:  # f loses, e cannot tell
        out["explanation"] = ("not movement of the weights alone; the records cannot tell learning within the "
                              "episode from the updates on older memory")
    return out
