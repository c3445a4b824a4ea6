"""The claims of Section V and how our records judge them: the verdict rules, the claims, their evidence rows.

A claim compares two settings (or two agents) through one number per run: :func:`famula_lib.experiments.report.compare`
gives the difference of the means with a 95 % bootstrap interval (runs resampled within each side) and P(A > B), the
chance that a random run of A scores above one of B. Each kind of claim has its rule, a function below whose
docstring states it; :data:`VERDICT_RULES_TEXT` collects those docstrings for ``paper_results.md``, so the prose there
is the prose here. Every verdict is one of ``reproduced``, ``direction only``, ``not reproduced``, ``inconclusive``
(or ``no data`` / ``not run`` where the records are missing), and every claim row names the world of its records and
its reading: *train* (the training episodes) or *greedy* (the greedy evaluation episodes, or greedy rollouts).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy import stats

from famula_lib.experiments.report import (
    Comparison,
    compare,
    measure_scores,
    records_world,
    run_means,
    run_scores,
)

__all__ = [
    "CLAIMS_HEADER", "EXTRA_CLAIMS_HEADER", "MARGIN_FLOOR", "MARGIN_FRACTION", "TABLE_CLAIMS", "VERDICT_RULES_TEXT",
    "Claim", "ClaimResult", "Judged", "c2_dead_units", "c3_overestimation", "c8_exploration", "c9_entropy",
    "claim_verdict", "claims_rows", "coverage", "coverage_claim", "dead_unit_verdict", "direction_verdict",
    "entropy_claim", "equivalence_margin", "judge_claims", "minimally_worse_verdict", "opportunistic_verdict",
    "outside_table_claims", "verdict", "visit_entropy",
]

MARGIN_FRACTION = 0.10
"""C10b's equivalence margin as a fraction of the two settings' pooled score_avg. The paper calls 59 vs 53 (10 %)
a win of L1, so "minimally worse" must be less than a tenth of the score."""
MARGIN_FLOOR = 0.1
"""The margin's floor in score points (1.5 of 1500 steps with a moving hand), for scores near 0."""


# --------------------------------------------------------------------------------------------------- readings
def visit_entropy(positions: np.ndarray, episodes: int = 10) -> np.ndarray:
    """Per run, the entropy of the fingertip's visit histogram summed over its first ``episodes`` episodes,
    divided by log(cells): 1 when every cell is visited equally often, 0 when one cell holds every step.
    ``positions``: visit counts (runs, episodes, B, B). Returns (runs,); a run without visits gives nan."""
    p = np.asarray(positions, dtype=float)
    if p.ndim != 4:
        raise ValueError(f"positions must have shape (runs, episodes, B, B), got {p.shape}")
    h = p[:, :episodes].sum(axis=1).reshape(len(p), -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return stats.entropy(h, axis=1) / np.log(h.shape[1])


def coverage(positions: np.ndarray, episodes: int = 10) -> np.ndarray:
    """Fraction of the histogram's cells a run visited at all during its first ``episodes`` episodes (runs,). In the
    committed records it is 1.00 for every run of every setting, so it cannot judge C8 (see :func:`visit_entropy`)."""
    p = np.asarray(positions)
    if p.ndim != 4:
        raise ValueError(f"positions must have shape (runs, episodes, B, B), got {p.shape}")
    return (p[:, :episodes].sum(axis=1) > 0).reshape(len(p), -1).mean(axis=1)


def _side(c: Comparison) -> int:
    """+1 when the interval lies above 0, -1 below, 0 when it holds 0."""
    return 1 if c.ci_low > 0 else -1 if c.ci_high < 0 else 0


# --------------------------------------------------------------------------------------------------- verdict rules
def verdict(comparison: Comparison, paper_difference: float) -> str:
    """A claimed difference A - B with the paper's number (C4-C7, C10a, C11), score_avg of a run's last episodes:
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
    """A claimed direction without a number (C3, C8), one value per run of each side: reproduced when the interval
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


def opportunistic_verdict(near: Comparison, contrast: Comparison) -> str:
    """C9, L1 sharpens Q-values in opportunistic states: per run, the entropy of softmax(Q) (eq. 11) over the last
    training episodes' steps within 3 cm of a hand (near) and elsewhere (far), L1 minus no regularisation. Reproduced
    when the near difference and the (near - far) contrast both lie below 0 (sharper near the hands, and more so than
    away from them); direction only when the near difference lies below 0 but the contrast holds 0 (sharper
    everywhere, not specifically in opportunistic states); not reproduced when the near difference lies above 0 or
    the contrast does (the sharpening is smaller near the hands than away from them); inconclusive otherwise."""
    if np.isnan(near.difference) or np.isnan(contrast.difference):
        return "no data"
    if _side(near) > 0 or _side(contrast) > 0:
        return "not reproduced"
    if _side(near) < 0:
        return "reproduced" if _side(contrast) < 0 else "direction only"
    return "inconclusive"


def _rule(f) -> str:
    return " ".join(inspect.cleandoc(f.__doc__).split())


VERDICT_RULES_TEXT = "\n".join(f"* {_rule(f)}" for f in (verdict, minimally_worse_verdict, direction_verdict,
                                                        dead_unit_verdict, opportunistic_verdict))
"""The verdict rules as a markdown list: the rule functions' docstrings (``paper_results.md``, "Verdict rules")."""


# --------------------------------------------------------------------------------------------------- Table I claims
@dataclass(frozen=True)
class Claim:
    """A claim of the paper that compares two settings' score_avg (A minus B), with the paper's own numbers."""

    id: str
    section: str
    text: str
    a: str
    b: str
    paper_difference: float | None  # the paper's score_avg(A) - score_avg(B), points; None: no number given
    kind: str = "difference"  # "difference" (:func:`verdict`) or "minimally_worse" (:func:`minimally_worse_verdict`)


TABLE_CLAIMS: tuple[Claim, ...] = (
    Claim("C4", "V-A", "Goal-derived reward alone is insufficient: below all three rewards combined (38 vs 59)",
          "goal", "goal_tutoring_penalty", 38 - 59),
    Claim("C5", "V-A", "Tutoring rewards improve on goal-derived reward alone significantly (53 vs 38)",
          "goal_tutoring", "goal", 53 - 38),
    Claim("C6", "V-A", "All three reward signals give the best average, above goal + tutoring (59 vs 53)",
          "goal_tutoring_penalty", "goal_tutoring", 59 - 53),
    Claim("C7", "V-B", "Boltzmann exploration clearly outperforms epsilon-greedy (59 vs 39)",
          "goal_tutoring_penalty", "epsilon_greedy", 59 - 39),
    Claim("C10a", "V-C", "L1 regularisation beats no regularisation (59 vs 53)",
          "goal_tutoring_penalty", "no_regularization", 59 - 53),
    Claim("C10b", "V-C", "L2 performs minimally worse than L1 (no number given)",
          "l2", "goal_tutoring_penalty", None, kind="minimally_worse"),
    Claim("C11", "V-C", "Dropout (rho = 0.5) lowers performance drastically (5 vs 59)",
          "dropout", "goal_tutoring_penalty", 5 - 59),
)


class Judged(NamedTuple):
    claim: Claim
    comparison: Comparison | None
    verdict: str
    margin: float | None = None  # the equivalence margin of a "minimally worse" claim


def claim_verdict(claim: Claim, comparison: Comparison, margin: float | None = None) -> str:
    """The verdict of a Table I claim by its kind's rule (a "minimally worse" claim needs its margin)."""
    if claim.kind == "minimally_worse":
        if margin is None:
            raise ValueError(f"claim {claim.id} needs an equivalence margin")
        return minimally_worse_verdict(comparison, margin)
    return verdict(comparison, claim.paper_difference)


def judge_claims(scores_by_setting: Mapping[str, np.ndarray], last: int = 10,
                 claims: Sequence[Claim] = TABLE_CLAIMS) -> list[Judged]:
    """Every claim whose two settings have per-episode scores (runs, episodes); missing settings: ``not run``."""
    out = []
    for c in claims:
        if c.a in scores_by_setting and c.b in scores_by_setting:
            a, b = run_scores(scores_by_setting[c.a], last), run_scores(scores_by_setting[c.b], last)
            cmp = compare(a, b)
            margin = equivalence_margin(a, b) if c.kind == "minimally_worse" else None
            out.append(Judged(c, cmp, claim_verdict(c, cmp, margin), margin))
        else:
            out.append(Judged(c, None, "not run"))
    return out


CLAIMS_HEADER = ("id", "claim (paper)", "world", "reading", "paper diff", "ours: diff [95% CI]", "P(A>B)", "verdict")


def claims_rows(records_by_setting: Mapping[str, object], last: int = 10, measure: str = "train",
                claims: Sequence[Claim] = TABLE_CLAIMS) -> list[list[object]]:
    """One row per claim (:data:`CLAIMS_HEADER`): id, claim, world, reading, paper difference, ours (difference
    [CI]), P(A > B), verdict. A "minimally worse" claim's paper column gives its margin."""
    scores = {n: measure_scores(r, measure) for n, r in records_by_setting.items()}
    rows = []
    for j in judge_claims(scores, last, claims):
        c = j.claim
        present = [records_by_setting[n] for n in (c.a, c.b) if n in records_by_setting]
        world = records_world(present or list(records_by_setting.values()))  # a claim not run: the table's world
        paper = (f"{c.paper_difference:+.0f}" if c.paper_difference is not None
                 else "< 0, minimal" + ("" if j.margin is None else f" (margin +-{j.margin:.2f})"))
        ours = ["-", "-"] if j.comparison is None else [j.comparison.text(1), f"{j.comparison.p_improvement:.2f}"]
        rows.append([c.id, c.text, world, measure, paper, *ours, j.verdict])
    return rows


# --------------------------------------------------------------------------------------------------- outside Table I
@dataclass(frozen=True)
class ClaimResult:
    """A claim judged outside Table I: its evidence in words and numbers, the verdict, the comparisons behind it."""

    id: str
    text: str
    world: str
    reading: str
    evidence: str
    verdict: str
    comparisons: Mapping[str, Comparison] = field(default_factory=dict)

    def row(self) -> list[object]:
        return [self.id, self.text, self.world, self.reading, self.evidence, self.verdict]


EXTRA_CLAIMS_HEADER = ("id", "claim (paper)", "world", "reading", "evidence", "verdict")


def c2_dead_units(summary: Mapping) -> ClaimResult:
    """C2 from notebook 03's numbers (``q_network.json``) by :func:`dead_unit_verdict`. A run's initial fraction is
    its own where the file has ``dead_fraction_<act>_init_runs``, else the mean over runs (older files)."""
    changes, init_note = {}, "per run"
    for act in ("relu", "elu"):
        init = summary.get(f"dead_fraction_{act}_init_runs")
        if init is None:
            init, init_note = summary[f"dead_fraction_{act}_init"], "mean over runs (no per-run values in the file)"
        changes[act] = np.asarray(summary[f"dead_fraction_{act}_runs"], dtype=float) - np.asarray(init, dtype=float)
    relu, contrast, elu = compare(changes["relu"]), compare(changes["relu"], changes["elu"]), compare(changes["elu"])
    evidence = (f"never-active hidden units, change from initialisation to after training: ReLU {relu.text(3)} "
                f"({summary['dead_fraction_relu_init']:.3f} -> {summary['dead_fraction_relu']:.3f}, largest run "
                f"{summary['dead_fraction_relu_max']:.3f}), ELU {elu.text(3)} ({summary['dead_fraction_elu_init']:.3f}"
                f" -> {summary['dead_fraction_elu']:.3f}); ReLU minus ELU {contrast.text(3)}; initial value: "
                f"{init_note}")
    return ClaimResult("C2", "ELU instead of ReLU: up to 1/4 of a ReLU network's units become constantly negative",
                       summary.get("world", "plausible"), "train (replay states)", evidence,
                       dead_unit_verdict(relu, contrast),
                       {"relu_change": relu, "elu_change": elu, "contrast": contrast})


def c3_overestimation(summary: Mapping, reading: str = "train") -> ClaimResult:
    """C3 from ``q_network.json`` by :func:`direction_verdict` (claimed sign +1): *train*, the mean max_a Q over the
    replay states after training of the agent trained with eq. 4 (DQN) minus that with eq. 5 (Double DQN); *greedy*,
    the greedy rollouts' overestimation Q(s_t, a_t) - G_t, eq. 4 minus eq. 5."""
    key, what = {"train": ("mean_max_q", "mean max_a Q over the replay states after training"),
                 "greedy": ("q_minus_return", "greedy rollouts' Q(s_t, a_t) - G_t")}[reading]
    c = compare(*(np.asarray(summary[f"{key}_{agent}_runs"], dtype=float) for agent in ("dqn", "double")))
    evidence = f"{what}: DQN (eq. 4) {summary[f'{key}_dqn']:.2f}, Double DQN (eq. 5) {summary[f'{key}_double']:.2f}"
    if reading == "greedy":
        evidence += (f" (medians {summary['q_minus_return_dqn_median']:.2f} and "
                     f"{summary['q_minus_return_double_median']:.2f})")
    return ClaimResult("C3", "Double DQN limits the overestimation of action values", summary.get("world", "plausible"),
                       reading + (" (replay states)" if reading == "train" else " (rollouts)"),
                       f"{evidence}; difference {c.text(2)}", direction_verdict(c, +1), {"difference": c})


def c8_exploration(epsilon_records, boltzmann_records, first: int = 10) -> ClaimResult:
    """C8 by :func:`direction_verdict` (claimed sign -1) on :func:`visit_entropy` of the first ``first`` training
    episodes, epsilon-greedy minus Boltzmann: a more limited area is a more concentrated visit histogram."""
    e, b = (visit_entropy(r.positions, first) for r in (epsilon_records, boltzmann_records))
    c, e, b = compare(e[~np.isnan(e)], b[~np.isnan(b)]), np.nanmean(e), np.nanmean(b)
    cells = np.shape(epsilon_records.positions)[-1]
    evidence = (f"visit entropy of the fingertip's {cells}x{cells} histogram, first {first} episodes (1 = uniform): "
                f"epsilon {e:.3f}, Boltzmann {b:.3f}; difference {c.text(3)}, P(A>B) "
                f"{c.p_improvement:.2f}")
    return ClaimResult("C8", "epsilon-greedy explores only a limited area of the operating space",
                       records_world([epsilon_records, boltzmann_records]), "train", evidence,
                       direction_verdict(c, -1), {"difference": c})


def _near_minus_far(records, last: int) -> np.ndarray:
    near = np.asarray(records.entropy_near, dtype=float)[:, -last:]
    far = np.asarray(records.entropy_far, dtype=float)[:, -last:]
    keep = ~np.all(np.isnan(near), axis=1) & ~np.all(np.isnan(far), axis=1)
    with np.errstate(invalid="ignore"):
        return np.nanmean(near[keep], axis=1) - np.nanmean(far[keep], axis=1)


def c9_entropy(l1_records, none_records, last: int = 10) -> ClaimResult:
    """C9 by :func:`opportunistic_verdict` over the last ``last`` training episodes, L1 minus no regularisation."""
    near = compare(run_means(l1_records.entropy_near, last), run_means(none_records.entropy_near, last))
    far = compare(run_means(l1_records.entropy_far, last), run_means(none_records.entropy_far, last))
    contrast = compare(_near_minus_far(l1_records, last), _near_minus_far(none_records, last))
    evidence = (f"entropy of softmax(Q), last {last} episodes, L1 minus none: near a hand {near.text(3)}, away "
                f"{far.text(3)}; near-minus-far contrast {contrast.text(3)}")
    return ClaimResult("C9", "L1 improves the differentiation of Q-values in opportunistic states (lower entropy)",
                       records_world([l1_records, none_records]), "train", evidence,
                       opportunistic_verdict(near, contrast), {"near": near, "far": far, "contrast": contrast})


def coverage_claim(epsilon_records, boltzmann_records, first: int = 10) -> tuple[Comparison, str]:
    """C8 as (comparison, verdict), for notebook 05: the visit-entropy difference of :func:`c8_exploration` (the name
    is historical: cell coverage is 1.00 everywhere and decides nothing)."""
    r = c8_exploration(epsilon_records, boltzmann_records, first)
    return r.comparisons["difference"], r.verdict


def entropy_claim(l1_records, none_records, last: int = 10) -> tuple[Comparison, str]:
    """C9 as (the near-a-hand comparison, the verdict of :func:`c9_entropy`, which also weighs the contrast)."""
    r = c9_entropy(l1_records, none_records, last)
    return r.comparisons["near"], r.verdict


def outside_table_claims(records: Mapping[str, object], q_network: Mapping | None = None, first: int = 10,
                         last: int = 10, epsilon: str = "epsilon_greedy", best: str = "goal_tutoring_penalty",
                         no_regularization: str = "no_regularization") -> list[ClaimResult]:
    """C2 and C3 (both readings) from notebook 03's summary where given, C8 and C9 from the records."""
    out = []
    if q_network is not None:
        out += [c2_dead_units(q_network), c3_overestimation(q_network, "train"), c3_overestimation(q_network, "greedy")]
    if epsilon in records and best in records:
        out.append(c8_exploration(records[epsilon], records[best], first))
    if no_regularization in records and best in records:
        out.append(c9_entropy(records[best], records[no_regularization], last))
    return out
