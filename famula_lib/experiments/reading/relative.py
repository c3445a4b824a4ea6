"""Verdicts that read an effect relative to the world's level (issue "answer", item 2), committed with their tests
on synthetic data before the records of Table I at the paper's scale existed (:mod:`famula_lib.experiments.studies.
paper_scale`). C8 and C9 as the paper states them (item 5) are in :mod:`famula_lib.experiments.reading.claims`; this
module's rule text lists them too.

**Why a relative reading.** The world's level is a constant we had to choose (the fingertip's drive, by the map's
rule), so a difference in score points scales with it: in a world whose levels are a quarter of the paper's, a claimed
+20 points cannot be reached whatever the effect. A claim "A beats B" is therefore read as

    relative effect = mean_runs(A) / mean_runs(B) - 1        (the difference as a fraction of B's level)

against the paper's own ``score_avg(A) / score_avg(B) - 1`` (C4: 38 / 59 - 1 = -36 %), with a 95 % percentile
bootstrap interval (runs resampled within each side, 9,999 resamples, seed 0). :data:`PRIMARY_READING` says which
reading decides; the absolute reading (:func:`famula_lib.experiments.reading.verdicts.verdict`) is shown beside it.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence

import numpy as np
from scipy import stats

from famula_lib.experiments.reading.claims import TABLE_CLAIMS, Claim, c8_limited_area, c9_as_stated, judge_claims
from famula_lib.experiments.reading.tables import Comparison, compare, measure_scores, relative_compare, run_scores
from famula_lib.experiments.reading.verdicts import minimally_worse_verdict, verdict

__all__ = [
    "C10B_CONFIDENCE", "C10B_MARGIN", "PAPER_SCORE_AVG", "PRIMARY_READING", "RELATIVE_HEADER", "RELATIVE_RULES_TEXT",
    "c10b_relative_verdict", "equivalence_power", "paper_relative_effect", "peer_reading", "relative_claim_verdict",
    "relative_rows",
]

PAPER_SCORE_AVG: dict[str, float] = {"goal": 38, "goal_tutoring": 53, "goal_tutoring_penalty": 59,
                                     "epsilon_greedy": 39, "no_regularization": 53, "dropout": 5}
"""Table I's score_avg per setting (L2 has no number: "minimally worse than L1")."""

C10B_MARGIN = 0.10
"""C10b's equivalence margin in the relative reading: a tenth of L1's level. The paper calls 59 against 53 (L1 over
no regularisation, +11 % of 53) a win, so a loss it calls "minimal" is smaller than a tenth."""
C10B_CONFIDENCE = 0.90
"""C10b is an equivalence claim, judged as two one-sided tests at 5 % each: its *90 %* interval must lie within the
margin (the standard TOST reading). With a 95 % interval "reproduced" would be out of reach at 25 runs for the
paper's own spread (see :func:`equivalence_power`)."""

PRIMARY_READING = (
    "The relative reading is primary: the world's level is a constant we chose (the fingertip's drive, by the map's "
    "rule), an absolute difference in score points scales with that level and a ratio does not, so a claim is judged "
    "by its effect as a fraction of the baseline setting's level against the paper's own fraction. The absolute "
    "reading (the paper's difference in points) is shown beside it and decides nothing. The train reading (the "
    "paper's: the training episodes' score) is primary over the greedy one.")


# --------------------------------------------------------------------------------------------------- readings
def paper_relative_effect(claim: Claim) -> float | None:
    """The paper's ``score_avg(A) / score_avg(B) - 1`` of a Table I claim; ``None`` where A has no number (C10b)."""
    if claim.a not in PAPER_SCORE_AVG or claim.b not in PAPER_SCORE_AVG:
        return None
    return PAPER_SCORE_AVG[claim.a] / PAPER_SCORE_AVG[claim.b] - 1


# --------------------------------------------------------------------------------------------------- rules
def relative_claim_verdict(comparison: Comparison, paper_effect: float) -> str:
    """A claimed difference in the relative reading (C4-C7, C10a, C11): the rule of the absolute reading, applied to
    the relative effect and the paper's relative effect. Reproduced when the 95 % interval excludes 0 on the paper's
    side and reaches the paper's relative effect; direction only when it excludes 0 on the paper's side but falls
    wholly short of it; not reproduced when it excludes 0 on the other side, or holds 0 but excludes the paper's
    effect; inconclusive when it holds both."""
    return verdict(comparison, paper_effect)


def c10b_relative_verdict(comparison90: Comparison, margin: float = C10B_MARGIN) -> str:
    """C10b, "L2 performs minimally worse than L1", in the relative reading: (L2 / L1 - 1) with its 90 % interval
    (two one-sided tests at 5 %) and the margin m = 0.10 of L1's level. Not reproduced when the interval lies wholly
    above 0 (L2 better) or wholly below -m (worse by more than minimally); reproduced when it lies within [-m, +m];
    direction only when it lies below 0 but reaches past -m; inconclusive otherwise."""
    return minimally_worse_verdict(comparison90, margin)


def equivalence_power(cv_a: float, cv_b: float, runs: int = 25, true_effect: float = -0.03,
                      margin: float = C10B_MARGIN, confidence: float = C10B_CONFIDENCE) -> float:
    """The chance that C10b's interval lies within [-margin, +margin] when the true relative effect is
    ``true_effect``, with ``runs`` runs per side whose scores have coefficients of variation ``cv_a`` (A) and
    ``cv_b`` (B): a normal approximation with the delta method's standard error
    ``sqrt(cv_a^2 (1 + e)^2 + cv_b^2 (1 + e)^2) / sqrt(runs)`` (what the percentile bootstrap approaches)."""
    se = np.sqrt((cv_a ** 2 + cv_b ** 2) * (1 + true_effect) ** 2 / runs)
    z = stats.norm.ppf(0.5 + confidence / 2)
    upper = stats.norm.cdf((margin - z * se - true_effect) / se)
    lower = stats.norm.cdf((-margin + z * se - true_effect) / se)
    return float(max(0.0, upper - lower))


def _rule(f) -> str:
    return " ".join(inspect.cleandoc(f.__doc__).split())


RELATIVE_RULES_TEXT = "\n".join(f"* {_rule(f)}" for f in (relative_claim_verdict, c10b_relative_verdict,
                                                         c8_limited_area, c9_as_stated))
"""The relative reading's rules as a markdown list, from their docstrings (``paper_results.md``)."""


# --------------------------------------------------------------------------------------------------- rows
RELATIVE_HEADER = ("id", "claim (paper)", "reading", "paper: rel. (abs.)", "ours: rel. [95% CI]", "verdict (rel.)",
                   "ours: abs. [95% CI]", "verdict (abs.)")


def relative_rows(records_by_setting: Mapping[str, object], measure: str = "train", last: int = 10,
                  claims: Sequence[Claim] = TABLE_CLAIMS) -> list[list[object]]:
    """One row per Table I claim (:data:`RELATIVE_HEADER`): both readings and both verdicts. C10b's relative
    interval is its 90 % one; its absolute verdict is the committed margin rule. Missing settings: ``not run``."""
    scores = {n: measure_scores(r, measure) for n, r in records_by_setting.items()}
    absolute = {j.claim.id: j for j in judge_claims(scores, last, claims)}
    rows = []
    for c in claims:
        j = absolute[c.id]
        paper = paper_relative_effect(c)
        paper_text = ("< 0, minimal" if paper is None else
                      f"{paper:+.0%} ({c.paper_difference:+.0f})")
        if j.comparison is None:
            rows.append([c.id, c.text, measure, paper_text, "-", "not run", "-", "not run"])
            continue
        a, b = run_scores(scores[c.a], last), run_scores(scores[c.b], last)
        if c.kind == "minimally_worse":
            rel = relative_compare(a, b, confidence=C10B_CONFIDENCE)
            rel_verdict = c10b_relative_verdict(rel)
            rel_text = rel.percent().replace("]", "] (90%)")
        else:
            rel = relative_compare(a, b)
            rel_verdict, rel_text = relative_claim_verdict(rel, paper), rel.percent()
        rows.append([c.id, c.text, measure, paper_text, rel_text, rel_verdict, j.comparison.text(1), j.verdict])
    return rows


# --------------------------------------------------------------------------------------------------- the peer
def peer_reading(peer: np.ndarray, ours: np.ndarray, random: np.ndarray, peer_name: str = "SB3's DQN",
                 ours_name: str = "ours") -> tuple[dict[str, Comparison], str]:
    """What a peer learner shows, from one score per run of the peer, of our learner (the same setting and memory)
    and of the random policy, and nothing more: the peer *learns* when the interval of peer minus random lies above
    0, *does not learn* when it holds 0 or lies below; it *differs from ours* when the interval of peer minus ours
    excludes 0 (below: it scores lower; above: higher), else *no difference from ours is shown*."""
    vs_random, vs_ours = compare(peer, random), compare(peer, ours)
    learns = vs_random.ci_low > 0
    first = (f"{peer_name} {'learns' if learns else 'does not learn'}: {vs_random.text(1)} points against the "
             f"random policy")
    if vs_ours.ci_high < 0:
        second = f"it scores below {ours_name}: {vs_ours.text(1)}"
    elif vs_ours.ci_low > 0:
        second = f"it scores above {ours_name}: {vs_ours.text(1)}"
    else:
        second = f"no difference from {ours_name} is shown: {vs_ours.text(1)}"
    return {"vs_random": vs_random, "vs_ours": vs_ours}, f"{first}; {second}."
