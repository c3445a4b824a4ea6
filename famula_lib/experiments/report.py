"""Table I, claim verdicts and ``paper_results.md`` from the per-run records of the experiments (Section V).

Table I gives, per setting, ``score_max`` ("the best model among the 25 runs"), ``score_avg`` ("averaged over all of
the 25 experiment runs") and ``sigma_avg`` ("the standard deviation over all 25 runs"). The paper does not say which
episodes a run's score covers, nor whether it is measured on the training episodes (with exploration) or by a
separate greedy evaluation. Our choice, a parameter of :func:`run_scores`: a run's score is the mean over its **last
10 episodes**, computed twice, on the training episodes and on the greedy evaluation episode that follows each
training episode; Table I shows both column groups.

A claim "A beats B" is judged by the difference of the two settings' score_avg with a 95 % bootstrap confidence
interval (``scipy.stats.bootstrap``, runs resampled within each setting) and the probability of improvement
P(score_A > score_B) of a random run of A over one of B:

* **reproduced**: the difference has the paper's sign, its interval excludes 0 and reaches the paper's difference;
* **direction only**: the interval excludes 0 on the paper's side but falls wholly short of the paper's difference
  (an effect in the claimed direction, much smaller than the paper's);
* **not reproduced**: the interval excludes 0 with the opposite sign, or it excludes the paper's own difference
  (our runs rule out an effect as large as the paper's);
* **inconclusive**: otherwise (the interval holds both 0 and the paper's difference).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = [
    "PAPER_TABLE_I",
    "Comparison",
    "TableRow",
    "compare",
    "markdown_table",
    "run_means",
    "run_scores",
    "table_row",
    "verdict",
]

# Table I of the paper: method -> (score_max, score_avg, sigma_avg). The three bold rows are one configuration.
PAPER_TABLE_I: dict[str, tuple[float, float, float]] = {
    "Goal derived reward": (47, 38, 4.0),
    "Goal derived + tutoring": (69, 53, 6.8),
    "Goal derived + tutoring + penalty": (65, 59, 3.16),
    "epsilon-greedy exploration": (46, 39, 3.5),
    "Boltzmann exploration": (65, 59, 3.16),
    "No regularization": (60, 53, 7.4),
    "L1 regularization": (65, 59, 3.16),
    "Dropout (rho = .5)": (10, 5, 1.8),
}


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


@dataclass(frozen=True)
class TableRow:
    """One row of Table I for one measurement (training or greedy evaluation)."""

    score_max: float
    score_avg: float
    sigma_avg: float
    ci_low: float  # 95 % bootstrap confidence interval of score_avg
    ci_high: float
    runs: int


def _bootstrap_ci(values: np.ndarray, seed: int = 0) -> tuple[float, float]:
    if len(values) < 2 or np.ptp(values) == 0:
        m = float(np.mean(values))
        return m, m
    res = stats.bootstrap((values,), np.mean, confidence_level=0.95, n_resamples=9999, method="percentile",
                          random_state=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def table_row(scores: np.ndarray, seed: int = 0) -> TableRow:
    """score_max, score_avg, sigma_avg (population std over runs, as "the standard deviation over all 25 runs") and
    the 95 % bootstrap interval of score_avg, from one score per run."""
    s = np.asarray(scores, dtype=float)
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"need one score per run, got shape {s.shape}")
    low, high = _bootstrap_ci(s, seed)
    return TableRow(float(s.max()), float(s.mean()), float(s.std()), low, high, int(s.size))


@dataclass(frozen=True)
class Comparison:
    """Setting A against setting B."""

    difference: float  # score_avg(A) - score_avg(B)
    ci_low: float
    ci_high: float
    p_improvement: float  # P(a random run of A scores above a random run of B), ties counted half


def compare(a: np.ndarray, b: np.ndarray, seed: int = 0) -> Comparison:
    """Difference of means with a 95 % bootstrap interval (independent resampling of both), and P(A > B)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.size < 1 or b.size < 1:
        return Comparison(float("nan"), float("nan"), float("nan"), float("nan"))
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


def verdict(comparison: Comparison, paper_difference: float) -> str:
    """``reproduced`` / ``not reproduced`` / ``inconclusive`` for a claimed difference (see the module docstring)."""
    c = comparison
    if np.isnan(c.difference):
        return "no data"
    sign = np.sign(paper_difference)
    if sign == 0:
        raise ValueError("a claim needs a non-zero claimed difference")
    excludes_zero = c.ci_low > 0 or c.ci_high < 0
    if excludes_zero and np.sign(c.difference) == sign:
        short = c.ci_high < paper_difference if sign > 0 else c.ci_low > paper_difference
        return "direction only" if short else "reproduced"
    if excludes_zero or not (c.ci_low <= paper_difference <= c.ci_high):
        return "not reproduced"
    return "inconclusive"


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub markdown table; floats with one decimal."""
    def cell(v: object) -> str:
        return f"{v:.1f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


def rows_by_method(table: Mapping[str, TableRow]) -> list[list[object]]:
    """Rows [method, max, avg, sigma, CI] for :func:`markdown_table`."""
    return [[m, r.score_max, r.score_avg, r.sigma_avg, f"[{r.ci_low:.1f}, {r.ci_high:.1f}]"] for m, r in table.items()]


# --------------------------------------------------------------------------------------------------- claims
@dataclass(frozen=True)
class Claim:
    """A claim of the paper that compares two settings' score_avg (A minus B), with the paper's own numbers."""

    id: str
    section: str
    text: str
    a: str
    b: str
    paper_difference: float  # the paper's score_avg(A) - score_avg(B), percentage points
    equivalence_margin: float | None = None  # for "about equal" claims: |difference| within this counts as equal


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
    Claim("C10b", "V-C", "L2 performs minimally worse than L1 (no number given; about equal)",
          "l2", "goal_tutoring_penalty", -1.0, equivalence_margin=5.0),
    Claim("C11", "V-C", "Dropout (rho = 0.5) lowers performance drastically (5 vs 59)",
          "dropout", "goal_tutoring_penalty", 5 - 59),
)


def claim_verdict(claim: Claim, comparison: Comparison) -> str:
    """The verdict of a claim; an "about equal" claim is reproduced when the whole interval lies within its margin,
    not reproduced when the interval lies wholly outside it, inconclusive otherwise."""
    if claim.equivalence_margin is None or np.isnan(comparison.difference):
        return verdict(comparison, claim.paper_difference)
    m = claim.equivalence_margin
    if -m <= comparison.ci_low and comparison.ci_high <= m:
        return "reproduced"
    if comparison.ci_low > m or comparison.ci_high < -m:
        return "not reproduced"
    return "inconclusive"


def table_i(scores_by_setting: Mapping[str, np.ndarray], last: int = 10) -> dict[str, TableRow]:
    """Table I rows from per-episode scores ``(runs, episodes)`` per setting: each run scored over its last episodes."""
    return {name: table_row(run_scores(s, last)) for name, s in scores_by_setting.items()}


def judge_claims(scores_by_setting: Mapping[str, np.ndarray], last: int = 10,
                 claims: Sequence[Claim] = TABLE_CLAIMS) -> list[tuple[Claim, Comparison | None, str]]:
    """Every claim whose two settings have records: (claim, comparison, verdict); missing settings: no verdict."""
    out = []
    for c in claims:
        if c.a in scores_by_setting and c.b in scores_by_setting:
            cmp = compare(run_scores(scores_by_setting[c.a], last), run_scores(scores_by_setting[c.b], last))
            out.append((c, cmp, claim_verdict(c, cmp)))
        else:
            out.append((c, None, "not run"))
    return out


def coverage(positions: np.ndarray, episodes: int = 10) -> np.ndarray:
    """Fraction of the operating area's histogram cells a run's fingertip visited during its first ``episodes``
    episodes. ``positions``: visit counts of shape (runs, episodes, B, B). Returns shape (runs,)."""
    p = np.asarray(positions)
    if p.ndim != 4:
        raise ValueError(f"positions must have shape (runs, episodes, B, B), got {p.shape}")
    visited = p[:, :episodes].sum(axis=1) > 0
    return visited.reshape(len(p), -1).mean(axis=1)


def direction_verdict(comparison: Comparison, sign: int) -> str:
    """For a claim of direction only (no number): ``reproduced`` when the interval excludes 0 on the claimed side,
    ``not reproduced`` when it excludes 0 on the other side, ``inconclusive`` otherwise."""
    if np.isnan(comparison.difference):
        return "no data"
    if comparison.ci_low > 0 or comparison.ci_high < 0:
        return "reproduced" if np.sign(comparison.difference) == np.sign(sign) else "not reproduced"
    return "inconclusive"


MEASURES = ("train", "greedy")
"""Table I's two readings: the training episodes' scores (with exploration) and the greedy evaluation episodes'."""


def measure_scores(records, measure: str) -> np.ndarray:
    """Per-episode scores (runs, episodes) of a SettingRecords under a reading of :data:`MEASURES`."""
    if measure not in MEASURES:
        raise ValueError(f"unknown measure {measure!r}; valid: {MEASURES}")
    return records.scores if measure == "train" else records.greedy_scores


def table_i_rows(records_by_setting: Mapping[str, object], last: int = 10) -> list[list[object]]:
    """Rows of our Table I beside the paper's: method, paper (max/avg/sigma), ours training (max/avg/sigma/CI),
    ours greedy (max/avg/sigma/CI)."""
    rows = []
    for rec in records_by_setting.values():
        paper = rec.setting.paper
        row: list[object] = [rec.setting.label, *(("-", "-", "-") if paper is None else (float(p) for p in paper))]
        for measure in MEASURES:
            r = table_row(run_scores(measure_scores(rec, measure), last))
            row += [r.score_max, r.score_avg, r.sigma_avg, f"[{r.ci_low:.1f}, {r.ci_high:.1f}]"]
        rows.append(row)
    return rows


TABLE_I_HEADER = (
    "method", "paper max", "paper avg", "paper sigma",
    "train max", "train avg", "train sigma", "train avg 95% CI",
    "greedy max", "greedy avg", "greedy sigma", "greedy avg 95% CI",
)


def claims_rows(records_by_setting: Mapping[str, object], last: int = 10, measure: str = "train",
                claims: Sequence[Claim] = TABLE_CLAIMS) -> list[list[object]]:
    """One row per claim: id, claim, paper difference, ours (difference [CI]), P(A > B), verdict."""
    scores = {n: measure_scores(r, measure) for n, r in records_by_setting.items()}
    rows = []
    for claim, cmp, v in judge_claims(scores, last, claims):
        if cmp is None:
            rows.append([claim.id, claim.text, f"{claim.paper_difference:+.0f}", "-", "-", v])
        else:
            rows.append([claim.id, claim.text, f"{claim.paper_difference:+.0f}",
                         f"{cmp.difference:+.1f} [{cmp.ci_low:+.1f}, {cmp.ci_high:+.1f}]", f"{cmp.p_improvement:.2f}",
                         v])
    return rows


CLAIMS_HEADER = ("id", "claim (paper)", "paper diff", "ours: diff [95% CI]", "P(A>B)", "verdict")


# --------------------------------------------------------------------------------------------------- paper_results.md
def paper_results_markdown(
    records_by_setting: Mapping[str, object],
    profile: str,
    provenance_line: str,
    calibration: Mapping[str, np.ndarray],
    extra_claims: Sequence[Sequence[object]] = (),
    sensitivity: Mapping[str, Mapping[str, object]] | None = None,
    search_rows: Sequence[Mapping[str, object]] = (),
    wall_seconds: Mapping[str, float] | None = None,
    last: int = 10,
) -> str:
    """The whole of ``paper_results.md``: Table I beside the paper's, the claims' verdicts, the sensitivity study and
    the hyperparameter search. Everything in it is computed from the arguments (the records of committed runs)."""
    out = [
        "# paper_results: the paper's numbers beside ours",
        "",
        (f"Generated by `notebooks/07_table_i_figure_4.py` ({provenance_line}). Do not edit by hand: "
        "`make reproduce` rewrites it from the records in `results/`."),
        "",
        "## Scale: reference policies (not learned)",
        "",
        markdown_table(("policy", "episodes", "score mean", "score std"),
                       [[k, len(v), float(np.mean(v)), float(np.std(v))] for k, v in calibration.items()]),
        "",
        f"## Table I (profile `{profile}`)",
        "",
        (f"A run's score is the mean of its last {last} episodes. *train*: the training episodes themselves (with "
        "exploration, learning on); *greedy*: the greedy evaluation episode (no exploration, no learning) played after "
        "each training episode. Figure 4's caption (\"evaluation of the system's score after every training episode\", "
        "\"25 evaluation runs\") reads most naturally as the training score logged after each episode; the paper never "
        "describes a separate evaluation policy, so we take the *train* reading as the paper's and show both. "
        "sigma is the population standard deviation over runs; the CI is a 95 % bootstrap interval of the average."),
        "",
        markdown_table(TABLE_I_HEADER, table_i_rows(records_by_setting, last)),
        "",
    ]
    if wall_seconds:
        out += ["Training wall time per setting (seconds, one process each, two at a time on 2 cores): "
                + ", ".join(f"{k} {v:.0f}" for k, v in wall_seconds.items()) + ".", ""]
    out += [("Verdicts compare score_avg of two settings, with a 95 % bootstrap interval of the difference and "
            "P(A > B), the chance that a random run of A beats one of B. *reproduced*: the interval excludes 0 on "
            "the paper's side and reaches the paper's difference; *direction only*: it excludes 0 on the paper's side "
            "but falls short of the paper's difference; *not reproduced*: it excludes 0 on the other side, or excludes "
            "the paper's difference while holding 0; *inconclusive*: it holds both."), ""]
    for measure in MEASURES:
        out += [f"## Claims of Section V, *{measure}* reading", "",
                markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure)), ""]
    if extra_claims:
        out += ["## Claims measured outside Table I", "",
                markdown_table(("id", "claim (paper)", "evidence", "verdict"), extra_claims), ""]
    if sensitivity:
        out += ["## Sensitivity: the verdicts under the paper's open choices", "",
                ("Profile `sensitivity` (fewer runs and episodes than the paper's), *train* reading. Each column is one "
                "reading of an open choice; each cell is our difference [95 % CI] and the verdict."), ""]
        claim_ids = [c.id for c in TABLE_CLAIMS]
        cells: dict[str, list[str]] = {cid: [] for cid in claim_ids}
        for variant_records in sensitivity.values():
            rows = {r[0]: r for r in claims_rows(variant_records, last, "train")}
            for cid in claim_ids:
                r = rows[cid]
                cells[cid].append(f"{r[3]}: **{r[5]}**")
        header = ("id", "claim", *sensitivity.keys())
        texts = {c.id: c.text for c in TABLE_CLAIMS}
        out += [markdown_table(header, [[cid, texts[cid], *cells[cid]] for cid in claim_ids]), ""]
        avg_rows = []
        for variant, variant_records in sensitivity.items():
            for rec in variant_records.values():
                r = table_row(run_scores(rec.scores, last))
                avg_rows.append([variant, rec.setting.label, r.score_avg, r.sigma_avg, r.runs])
        out += [markdown_table(("variant", "setting", "train avg", "sigma", "runs"), avg_rows), ""]
    if search_rows:
        keys = [k for k in search_rows[0] if k not in ("train_seconds",)]
        out += ["## Hyperparameter search", "",
                ("Randomized grid search (`python -m famula_lib.experiments.search`) on the best setting, profile `search`, seeds "
                "disjoint from the evaluation runs; ranked by the training score of the last 5 episodes."), "",
                markdown_table(keys, [[r[k] for k in keys] for r in search_rows]), ""]
    return "\n".join(out) + "\n"


def section_tables(records_by_setting: Mapping[str, object], section: str, last: int = 10) -> dict[str, str]:
    """The markdown a section notebook shows: its Table I rows and, per reading, its claims' verdicts."""
    claims = [c for c in TABLE_CLAIMS if c.section == section]
    out = {"table": markdown_table(TABLE_I_HEADER, table_i_rows(records_by_setting, last))}
    for measure in MEASURES:
        out[measure] = markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure, claims))
    return out


def coverage_claim(epsilon_records, boltzmann_records, first: int = 10) -> tuple[Comparison, str]:
    """C8: epsilon-greedy explores a more limited area. Coverage of the first episodes, epsilon minus Boltzmann."""
    cmp = compare(coverage(epsilon_records.positions, first), coverage(boltzmann_records.positions, first))
    return cmp, direction_verdict(cmp, -1)


def entropy_claim(l1_records, none_records, last: int = 10) -> tuple[Comparison, str]:
    """C9: L1 sharpens Q-values in opportunistic states. Entropy of softmax(Q) near a hand, L1 minus none."""
    cmp = compare(run_means(l1_records.entropy_near, last), run_means(none_records.entropy_near, last))
    return cmp, direction_verdict(cmp, -1)
