"""The verdict rules of Section V's claims: how one comparison (a difference of the means with its 95 % bootstrap
interval, :func:`famula_lib.experiments.reading.statistics.compare`) becomes a verdict.

Each kind of claim has its rule, a function below whose docstring states it; :data:`VERDICT_RULES_TEXT` collects
those docstrings for ``paper_results.md``, so the prose there is the prose here. Every verdict is one of
``reproduced``, ``direction only``, ``not reproduced``, ``inconclusive`` (or ``no data`` where a side is missing). The
claims that these rules judge are :mod:`famula_lib.experiments.reading.claims`'.
"""

from __future__ import annotations

import inspect

import numpy as np

from famula_lib.experiments.reading.statistics import Comparison

__all__ = [
    "MARGIN_FLOOR", "MARGIN_FRACTION", "VERDICT_RULES_TEXT", "dead_unit_verdict", "direction_verdict",
    "equivalence_margin", "minimally_worse_verdict", "verdict",
]

MARGIN_FRACTION = 0.10
"""C10b's equivalence margin as a fraction of the two settings' pooled score_avg. The paper calls 59 vs 53 (10 %)
a win of L1, so "minimally worse" must be less than a tenth of the score."""
MARGIN_FLOOR = 0.1
"""The margin's floor in score points (1.5 of 1500 steps with a moving hand), for scores near 0."""


def _side(c: Comparison) -> int:
    """+1 when the interval lies above 0, -1 below, 0 when it holds 0."""
    return 1 if c.ci_low > 0 else -1 if c.ci_high < 0 else 0


# --------------------------------------------------------------------------------------------------- verdict rules
def verdict(comparison: Comparison, paper_difference: float) -> str:
    """A claimed difference A - B with the paper's number (C4-C7, C10a, C11; C8 with its smallest effect that counts
    in place of a number), score_avg of a run's last episodes:
    reproduced when the interval excludes 0 on the paper's side and reaches the paper's difference; direction only
    when it excludes 0 on the paper's side but falls wholly short of the paper's difference; not reproduced when it
    excludes 0 on the other side, or holds 0 but excludes the paper's difference (our runs rule out an effect as
    large as the paper's); inconclusive when it holds both 0 and the paper's difference."""
    c = comparison
    if np.isnan(c.difference):
        return "no data"
    sign = int(np.sign(paper_difference))
    if sign == 0:
        raise ValueError("a claim needs a non-zero claimed difference")
    if _side(c) == sign:
        short = c.ci_high < paper_difference if sign > 0 else c.ci_low > paper_difference
        return "direction only" if short else "reproduced"
    if _side(c) == -sign or not (c.ci_low <= paper_difference <= c.ci_high):
        return "not reproduced"
    return "inconclusive"


def equivalence_margin(a: np.ndarray, b: np.ndarray) -> float:
    """C10b's margin: MARGIN_FRACTION (0.1) of the two settings' pooled score_avg, at least MARGIN_FLOOR points."""
    pooled = 0.5 * (float(np.mean(a)) + float(np.mean(b)))
    return max(MARGIN_FLOOR, MARGIN_FRACTION * pooled)


def minimally_worse_verdict(comparison: Comparison, margin: float) -> str:
    """"A performs minimally worse than B" (C10b, L2 against L1), A - B with an equivalence margin m of a tenth of
    the two settings' pooled score_avg (at least 0.1 points): not reproduced when the interval lies wholly above 0
    (A better: the opposite direction) or wholly below -m (A worse by more than minimally); reproduced when it lies
    within [-m, +m]; direction only when it lies below 0 but reaches past -m (worse, as claimed, but perhaps more
    than minimally); inconclusive otherwise (it holds 0 and reaches past the margin)."""
    c = comparison
    if np.isnan(c.difference):
        return "no data"
    if c.ci_low > 0 or c.ci_high < -margin:
        return "not reproduced"
    if -margin <= c.ci_low and c.ci_high <= margin:
        return "reproduced"
    return "direction only" if c.ci_high < 0 else "inconclusive"


def direction_verdict(comparison: Comparison, sign: int) -> str:
    """A claimed direction without a number (C3, C9, C9b), one value per run of each side: reproduced when the interval
    of the difference excludes 0 on the claimed side, not reproduced when it excludes 0 on the other side,
    inconclusive when it holds 0."""
    if np.isnan(comparison.difference):
        return "no data"
    side = _side(comparison)
    return "inconclusive" if side == 0 else "reproduced" if side == int(np.sign(sign)) else "not reproduced"


def dead_unit_verdict(relu_change: Comparison, contrast: Comparison) -> str:
    """C2, ReLU units becoming constantly negative in training: per run, the fraction of never-active hidden units
    after training minus that of the same run's initial network (the change from initialisation), ReLU and ELU.
    Reproduced when the ReLU change lies above 0 and so does the ReLU-minus-ELU difference of changes; not
    reproduced when the ReLU change lies below 0 (training revives units) or the difference lies below 0 (ELU loses
    more); inconclusive otherwise. ("Up to 1/4" bounds the effect; it is shown, not tested.)"""
    if np.isnan(relu_change.difference) or np.isnan(contrast.difference):
        return "no data"
    if _side(relu_change) < 0 or _side(contrast) < 0:
        return "not reproduced"
    return "reproduced" if _side(relu_change) > 0 and _side(contrast) > 0 else "inconclusive"


def _rule(f) -> str:
    return " ".join(inspect.cleandoc(f.__doc__).split())


VERDICT_RULES_TEXT = "\n".join(f"* {_rule(f)}" for f in (verdict, minimally_worse_verdict, direction_verdict,
                                                        dead_unit_verdict))
"""The verdict rules as a markdown list: the rule functions' docstrings (``paper_results.md``, "Verdict rules")."""
