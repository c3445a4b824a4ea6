"""The learnability map's rule (issue 8): the readings of a point's records it takes, and the rule that chooses the
world in which Table I is measured -- written down before Table I runs there. The map itself (its plan, its records,
the rule applied to them, ``choice.json``) is :mod:`famula_lib.experiments.studies.learnability`'s.

**The readings.** A run's number is its mean training score over its last :data:`LAST` episodes
(:func:`train_reading`); a stage-1 curve still rises (:func:`is_rising`) when the mean of episodes 31-40 exceeds that
of episodes 11-20 by more than :data:`RISING_MARGIN` points.

**The rule** (:func:`choose_world`). A point takes part if its random policy scores below
:data:`~famula_lib.experiments.registry.learnability_plan.RANDOM_CEILING` %
(so that the paper's goal-only 38 % is not trivial there) **and** its best setting scores above twice its random
policy (so that the learner learns there); among those, the chosen world is the one whose number comes closest to the
paper's 59 % (:data:`PAPER_BEST_AVG`). If no point passes both conditions, the rule refuses
(:class:`NoLearnableWorld`). :func:`first_statement_choice` is the rule as it was first stated.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.experiments.registry.learnability_plan import RANDOM_CEILING

__all__ = [
    "LAST",
    "PAPER_BEST_AVG",
    "RISING_MARGIN",
    "MapPoint",
    "NoLearnableWorld",
    "choose_world",
    "first_statement_choice",
    "is_rising",
    "train_reading",
]

PAPER_BEST_AVG = 59.0  # Table I, goal derived + tutoring + penalty (Boltzmann, L1): score_avg
RISING_MARGIN = 1.0  # percentage points, episodes 31-40 over episodes 11-20
LAST = 10  # the train reading: each run's mean over its last 10 episodes


class NoLearnableWorld(RuntimeError):
    """No point of the family qualifies under the rule."""


def train_reading(scores: np.ndarray, last: int = LAST) -> np.ndarray:
    """Each run's mean training score over its last ``last`` episodes; ``scores`` is (runs, episodes)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or scores.shape[1] < last:
        raise ValueError(f"scores must be (runs, episodes >= {last}), got shape {scores.shape}")
    return scores[:, -last:].mean(axis=1)


def is_rising(scores: np.ndarray, margin: float = RISING_MARGIN) -> bool:
    """Whether a stage-1 curve (runs, 40 episodes) still rises: mean of episodes 31-40 > mean of 11-20 + margin."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or scores.shape[1] < 40:
        raise ValueError(f"scores must be (runs, >= 40 episodes), got shape {scores.shape}")
    return float(scores[:, 30:40].mean() - scores[:, 10:20].mean()) > margin


@dataclass(frozen=True)
class MapPoint:
    """What the rule needs of one point: its random policy's score and its best setting's number (both %)."""

    world: str
    random: float
    best: float
    stage: int = 1


def is_eligible(random: float, ceiling: float = RANDOM_CEILING) -> bool:
    """The rule's first condition: the point's random policy scores below ``ceiling`` (%)."""
    return random < ceiling


def is_learnable(random: float, best: float) -> bool:
    """The rule's second condition: the best setting's number is above twice the random policy's (%)."""
    return best > 2 * random


def choose_world(points: Sequence[MapPoint], target: float = PAPER_BEST_AVG, ceiling: float = RANDOM_CEILING) -> str:
    """The rule: among the points whose random policy scores below ``ceiling`` and whose best-setting number is above
    twice their random policy's, the one whose best-setting number is closest to ``target``; ties go to the weaker
    drive (the earlier point). Raises :class:`NoLearnableWorld` if no point passes both conditions."""
    eligible = [p for p in points if is_eligible(p.random, ceiling)]
    if not eligible:
        raise NoLearnableWorld(f"no point has a random policy below {ceiling} %: {[p.world for p in points]}")
    learnable = [p for p in eligible if is_learnable(p.random, p.best)]
    if not learnable:
        raise NoLearnableWorld(
            "no eligible point gets the best setting above 2x its random policy with the paper's replay of 1500 "
            f"({', '.join(f'{p.world}: {p.best:.1f} vs {p.random:.1f}' for p in eligible)}): the replay size is "
            "the next axis under the same rule")
    return min(learnable, key=lambda p: abs(p.best - target)).world


def first_statement_choice(rows: list[dict], target: float = 59.0) -> str | None:
    """The world the rule picks as it was first stated (until 5ffaad0 in ``paper_results.md``, and in
    ``choose_world``'s docstring at 0571067): 2x random only a condition for refusing, not for each point --
    the eligible point closest to the paper's 59 %."""
    eligible = [r for r in rows if r["eligible"]]
    return min(eligible, key=lambda r: abs(r["best"] - target))["world"] if eligible else None
