"""The claims of Section V and how our records judge them: the claims, their evidence rows and their verdicts.

A claim compares two settings (or two agents) through one number per run:
:func:`famula_lib.experiments.reading.statistics.compare` gives the difference of the means with a 95 % bootstrap interval
(runs resampled within each side) and P(A > B), the chance that a random run of A scores above one of B. Each kind
of claim has its rule, stated in :mod:`famula_lib.experiments.reading.verdicts`. Every verdict is one of
``reproduced``, ``direction only``, ``not reproduced``, ``inconclusive`` (or ``no data`` / ``not run`` where the
records are missing), and every claim row names the world of its records and its reading: *train* (the training
episodes) or *greedy* (the greedy evaluation episodes, or greedy rollouts).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from scipy import stats

from famula_lib.experiments.reading.statistics import (
    Comparison,
    compare,
    measure_scores,
    records_world,
    relative_compare,
    run_means,
    run_scores,
)
from famula_lib.experiments.reading.verdicts import (
    dead_unit_verdict,
    direction_verdict,
    equivalence_margin,
    minimally_worse_verdict,
    verdict,
)

__all__ = [
    "C8_SMALLEST_EFFECT", "CLAIMS_HEADER", "EXTRA_CLAIMS_HEADER", "TABLE_CLAIMS", "VERDICT_RULES", "VISIT_SHARE",
    "Claim", "ClaimResult", "Judged", "area_holding", "c2_dead_units", "c3_overestimation", "c8_limited_area",
    "c9_as_stated", "claim_verdict", "claims_rows", "judge_claims", "outside_table_claims", "q_network_verdicts",
    "visit_entropy",
]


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


VISIT_SHARE = 0.90
"""C8's area: the smallest share of the histogram's cells that holds this share of a run's visits."""
C8_SMALLEST_EFFECT = -0.10
"""C8's smallest effect that counts: epsilon-greedy's area at least a tenth smaller than Boltzmann's, relative."""

def area_holding(positions: np.ndarray, share: float = VISIT_SHARE, episodes: int = 10) -> np.ndarray:
    """Per run, the smallest fraction of the histogram's cells that holds ``share`` of its visits during the first
    ``episodes`` episodes: 1 when visits are spread evenly, 1/cells when one cell holds them. ``positions``: visit
    counts (runs, episodes, B, B). Returns (runs,); a run without visits gives nan."""
    p = np.asarray(positions, dtype=float)
    if p.ndim != 4:
        raise ValueError(f"positions must have shape (runs, episodes, B, B), got {p.shape}")
    if not 0 < share <= 1:
        raise ValueError(f"share must lie in (0, 1], got {share}")
    h = np.sort(p[:, :episodes].sum(axis=1).reshape(len(p), -1), axis=1)[:, ::-1]
    total = h.sum(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        cum = np.cumsum(h, axis=1) / total
    cells = (cum < share - 1e-12).sum(axis=1) + 1
    out = cells / h.shape[1]
    return np.where(total[:, 0] > 0, out, np.nan)


def c8_limited_area(epsilon_records, boltzmann_records, first: int = 10) -> ClaimResult:
    """C8, "epsilon-greedy explores only a limited area": per run, the share of the 8 x 8 cells that holds 90 % of
    the fingertip's visits in the first ``first`` training episodes (:func:`area_holding`), epsilon-greedy relative to
    Boltzmann, judged by :func:`verdict` (the rule of the relative reading, :mod:`famula_lib.experiments.reading.relative`) with the smallest effect that counts (-0.10, a tenth less
    area) in place of a paper's number."""
    e, b = (area_holding(r.positions, VISIT_SHARE, first) for r in (epsilon_records, boltzmann_records))
    c = relative_compare(e[~np.isnan(e)], b[~np.isnan(b)])
    evidence = (f"share of the 8x8 cells holding 90 % of the visits, first {first} episodes: epsilon "
                f"{np.nanmean(e):.3f}, Boltzmann {np.nanmean(b):.3f}; epsilon / Boltzmann - 1 = {c.percent()} "
                f"(smallest effect that counts: {C8_SMALLEST_EFFECT:+.0%})")
    return ClaimResult("C8", "epsilon-greedy explores only a limited area of the operating space",
                       records_world([epsilon_records, boltzmann_records]), "train", evidence,
                       verdict(c, C8_SMALLEST_EFFECT), {"relative": c})


def c9_as_stated(l1_records, none_records, last: int = 10) -> list[ClaimResult]:
    """C9 as the paper states it ("L1 improved differentiation of Q values in opportunistic states"): the entropy of
    softmax(Q) (eq. 11) over the last ``last`` training episodes' steps within 3 cm of a hand, L1 minus no
    regularisation, by :func:`~famula_lib.experiments.reading.claims.direction_verdict` (claimed sign -1). A second row, C9b,
    judges the project's own specificity contrast (near minus far) by the same rule; it is not the paper's claim."""
    near = compare(run_means(l1_records.entropy_near, last), run_means(none_records.entropy_near, last))

    def near_minus_far(r):
        n, f = (np.asarray(x, dtype=float)[:, -last:] for x in (r.entropy_near, r.entropy_far))
        with np.errstate(invalid="ignore"):
            return np.nanmean(n, axis=1) - np.nanmean(f, axis=1)

    a, b = near_minus_far(l1_records), near_minus_far(none_records)
    contrast = compare(a[~np.isnan(a)], b[~np.isnan(b)])
    world = records_world([l1_records, none_records])
    return [
        ClaimResult("C9", "L1 improves the differentiation of Q-values in opportunistic states (lower entropy near a "
                    "hand)", world, "train", f"entropy of softmax(Q) within 3 cm of a hand, last {last} episodes, L1 "
                    f"minus none: {near.text(3)}", direction_verdict(near, -1), {"near": near}),
        ClaimResult("C9b", "(ours, not the paper's) the sharpening is larger near a hand than away from it", world,
                    "train", f"(near - far) entropy, L1 minus none: {contrast.text(3)}",
                    direction_verdict(contrast, -1), {"contrast": contrast}),
    ]


def outside_table_claims(records: Mapping[str, object], q_network: Mapping | None = None, first: int = 10,
                         last: int = 10, epsilon: str = "epsilon_greedy", best: str = "goal_tutoring_penalty",
                         no_regularization: str = "no_regularization") -> list[ClaimResult]:
    """C2 and C3 (both readings) from notebook 03's summary where given, C8, C9 and C9b from the records."""
    out = []
    if q_network is not None:
        out += [c2_dead_units(q_network), c3_overestimation(q_network, "train"), c3_overestimation(q_network, "greedy")]
    if epsilon in records and best in records:
        out.append(c8_limited_area(records[epsilon], records[best], first))
    if no_regularization in records and best in records:
        out += c9_as_stated(records[best], records[no_regularization], last)
    return out


# --------------------------------------------------------------------------------------------------- notebook 03's file
def _rule_text(rule) -> str:
    """A verdict rule of :mod:`famula_lib.experiments.reading.verdicts` in one line (its docstring)."""
    return " ".join(inspect.cleandoc(rule.__doc__).split())


VERDICT_RULES = {
    "c2": "C2 (famula_lib.experiments.reading.claims.dead_unit_verdict): " + _rule_text(dead_unit_verdict),
    "c3": "C3, mean max_a Q over the replay states after training, eq. 4 (DQN) minus eq. 5 (Double DQN) agent "
          "(famula_lib.experiments.reading.claims.direction_verdict, claimed sign +1): "
          + _rule_text(direction_verdict),
    "c3_greedy": "C3, the greedy rollouts' overestimation Q(s_t, a_t) - G_t, eq. 4 minus eq. 5 agent "
                 "(famula_lib.experiments.reading.claims.direction_verdict, claimed sign +1): "
                 + _rule_text(direction_verdict),
}
"""How :func:`q_network_verdicts` judges claims C2 and C3: the rules of :mod:`famula_lib.experiments.reading.verdicts`."""


def q_network_verdicts(summary: Mapping[str, Any], seed: int = 0) -> dict[str, Any]:
    """Verdicts on C2 and C3 from the per-run numbers of notebook 03's summary
    (:func:`famula_lib.experiments.studies.q_network_study.q_network_summary`; see :data:`VERDICT_RULES`):
    ``verdict_c2`` (the change of never-active units from initialisation, ReLU minus ELU), ``verdict_c3`` and
    ``verdict_c3_greedy``, each with its difference and interval (``_difference``) and its rule (``_rule``)."""
    results = {"c2": (c2_dead_units(summary), "contrast"), "c3": (c3_overestimation(summary, "train"), "difference"),
               "c3_greedy": (c3_overestimation(summary, "greedy"), "difference")}
    out: dict[str, Any] = {}
    for key, (result, which) in results.items():
        c = result.comparisons[which]
        out[f"verdict_{key}"] = result.verdict
        out[f"verdict_{key}_difference"] = [c.difference, c.ci_low, c.ci_high]
        out[f"verdict_{key}_rule"] = VERDICT_RULES[key]
        out[f"verdict_{key}_evidence"] = result.evidence
    return out
