"""Table I and ``paper_results.md`` from the per-run records of the experiments (Section V).

Table I gives, per setting, ``score_max`` ("the best model among the 25 runs"), ``score_avg`` ("averaged over all of
the 25 experiment runs") and ``sigma_avg`` ("the standard deviation over all 25 runs"). The paper does not say which
episodes a run's score covers, nor whether it is measured on the training episodes (with exploration) or by a
separate greedy evaluation. Our choice, a parameter of :func:`run_scores`: a run's score is the mean over its **last
10 episodes**, computed twice, on the training episodes and on the greedy evaluation episode that follows each
training episode; Table I shows both column groups.

The claims, their verdict rules (stated in prose, one function each) and the evidence rows live in
:mod:`famula_lib.experiments.claims`; this module holds the readings and statistics they share and writes the
markdown.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

__all__ = [
    "MEASURES",
    "PAPER_TABLE_I",
    "SENSITIVITY_VARIANTS",
    "TABLE_I_HEADER",
    "Comparison",
    "TableRow",
    "compare",
    "markdown_table",
    "mean_ci",
    "measure_scores",
    "paper_results_markdown",
    "paper_results_path",
    "records_world",
    "relative_compare",
    "run_means",
    "run_scores",
    "search_table_rows",
    "section_tables",
    "table_i",
    "table_i_rows",
    "table_row",
    "wall_seconds",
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

MEASURES = ("train", "greedy")
"""Table I's two readings: the training episodes' scores (with exploration) and the greedy evaluation episodes'."""

SENSITIVITY_VARIANTS = ("faithful", "replay100k")
"""The variants of :data:`famula_lib.experiments.settings.VARIANTS` that the sensitivity study reports."""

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


@dataclass(frozen=True)
class TableRow:
    """One row of Table I for one measurement (training or greedy evaluation)."""

    score_max: float
    score_avg: float
    sigma_avg: float
    ci_low: float  # 95 % bootstrap confidence interval of score_avg
    ci_high: float
    runs: int


def table_row(scores: np.ndarray, seed: int = 0) -> TableRow:
    """score_max, score_avg, sigma_avg (population std over runs, as "the standard deviation over all 25 runs") and
    the 95 % bootstrap interval of score_avg, from one score per run."""
    s = np.asarray(scores, dtype=float)
    if s.ndim != 1 or s.size == 0:
        raise ValueError(f"need one score per run, got shape {s.shape}")
    low, high = mean_ci(s, seed)
    return TableRow(float(s.max()), float(s.mean()), float(s.std()), low, high, int(s.size))


def table_i(scores_by_setting: Mapping[str, np.ndarray], last: int = 10) -> dict[str, TableRow]:
    """Table I rows from per-episode scores ``(runs, episodes)`` per setting: each run scored over its last episodes."""
    return {name: table_row(run_scores(s, last)) for name, s in scores_by_setting.items()}


# --------------------------------------------------------------------------------------------------- tables
def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    """A GitHub markdown table; floats with one decimal (format other cells before, e.g. :func:`search_table_rows`)."""
    def cell(v: object) -> str:
        return f"{v:.1f}" if isinstance(v, float) else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines)


TABLE_I_HEADER = (
    "method", "paper max", "paper avg", "paper sigma",
    "train max", "train avg", "train sigma", "train avg 95% CI",
    "greedy max", "greedy avg", "greedy sigma", "greedy avg 95% CI",
)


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


def search_table_rows(search_rows: Sequence[Mapping[str, object]]) -> tuple[list[str], list[list[str]]]:
    """Header and rows of the hyperparameter search table, each value formatted for itself: scores (keys ending in
    ``score``) with two decimals, other numbers in their shortest exact form (gamma 0.99, learning rate 0.001, tau
    500), strings as they are; the training time is left out."""
    if not search_rows:
        return [], []
    keys = [k for k in search_rows[0] if k != "train_seconds"]

    def cell(key: str, v: object) -> str:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return str(v)
        return f"{v:.2f}" if key.endswith("score") else f"{v:g}"

    return keys, [[cell(k, r[k]) for k in keys] for r in search_rows]


def wall_seconds(records_by_setting: Mapping[str, object]) -> dict[str, float]:
    """Training wall time per setting from the records' meta (0 where unknown)."""
    return {n: float(r.meta.get("train_seconds", r.meta.get("wall_seconds_this_session", 0.0)))
            for n, r in records_by_setting.items()}


def section_tables(records_by_setting: Mapping[str, object], section: str, last: int = 10) -> dict[str, str]:
    """The markdown a section notebook shows: its Table I rows and, per reading, its claims' verdicts."""
    from famula_lib.experiments.claims import CLAIMS_HEADER, TABLE_CLAIMS, claims_rows

    claims = [c for c in TABLE_CLAIMS if c.section == section]
    out = {"table": markdown_table(TABLE_I_HEADER, table_i_rows(records_by_setting, last))}
    for measure in MEASURES:
        out[measure] = markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure, claims))
    return out


# --------------------------------------------------------------------------------------------------- paper_results.md
def _sensitivity_block(sensitivity: Mapping[str, Mapping[str, object]], last: int) -> list[str]:
    from famula_lib.experiments.claims import TABLE_CLAIMS, judge_claims

    world = records_world([r for recs in sensitivity.values() for r in recs.values()])
    out = ["## Sensitivity: the verdicts under the paper's open choices", "",
           (f"Profile `sensitivity` (fewer runs and episodes than the paper's), world `{world}`, *train* reading. "
            "Each column is one reading of an open choice; each cell is our difference [95 % CI] and the verdict."), ""]
    cells: dict[str, list[str]] = {c.id: [] for c in TABLE_CLAIMS}
    for variant_records in sensitivity.values():
        scores = {n: measure_scores(r, "train") for n, r in variant_records.items()}
        for j in judge_claims(scores, last):
            cells[j.claim.id].append("-" if j.comparison is None else f"{j.comparison.text(1)}: **{j.verdict}**")
    out += [markdown_table(("id", "claim", *sensitivity.keys()),
                           [[c.id, c.text, *cells[c.id]] for c in TABLE_CLAIMS]), ""]
    avg_rows = []
    for variant, variant_records in sensitivity.items():
        for rec in variant_records.values():
            r = table_row(run_scores(rec.scores, last))
            avg_rows.append([variant, rec.setting.label, r.score_avg, r.sigma_avg, r.runs])
    return out + [markdown_table(("variant", "setting", "train avg", "sigma", "runs"), avg_rows), ""]


def paper_results_path(profile: str, root: Path | None = None) -> Path:
    """Where notebook 07 writes the report of a profile: ``paper_results.md`` (the committed one) only for the paper's
    ``full`` profile, ``build/paper_results_<profile>.md`` for any other, so a smaller run never overwrites it."""
    base = root if root is not None else Path(__file__).resolve().parents[2]
    return base / "paper_results.md" if profile == "full" else base / "build" / f"paper_results_{profile}.md"


def _train_frequency(records_by_setting: Mapping[str, object]) -> str:
    found = sorted({r.setting.config().train_frequency for r in records_by_setting.values() if r.setting.learner})
    return "/".join(str(f) for f in found) or "-"


def paper_results_markdown(
    records_by_setting: Mapping[str, object],
    profile: str,
    provenance_line: str,
    calibration: Mapping[str, np.ndarray],
    extra_claims: Sequence[object] = (),
    sensitivity: Mapping[str, Mapping[str, object]] | None = None,
    search_rows: Sequence[Mapping[str, object]] = (),
    wall_seconds: Mapping[str, float] | None = None,
    last: int = 10,
) -> str:
    """The whole of ``paper_results.md``: Table I beside the paper's, the verdict rules, the claims' verdicts, the
    sensitivity study and the hyperparameter search. Everything in it is computed from the arguments (the records of
    committed runs); ``extra_claims`` are :class:`~famula_lib.experiments.claims.ClaimResult` (or rows)."""
    from famula_lib.experiments.claims import CLAIMS_HEADER, EXTRA_CLAIMS_HEADER, VERDICT_RULES_TEXT, claims_rows

    world = records_world(list(records_by_setting.values()))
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
        ("These are whole episodes from the calibration's own seeds (one per episode). Table I's *random* row is the "
         "same policy on other episodes and random streams (each run's last episodes, averaged), so the two means "
         "differ by sampling: compare each with its own interval, not with each other's digits."),
        "",
        (f"## Table I in the first world (`{world}`, profile `{profile}`, its learner: one update every "
         f"{_train_frequency(records_by_setting)} steps)"),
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
    out += ["## Verdict rules", "",
            ("Each claim compares one number per run of two settings (or agents): the difference of the means with a "
             "95 % bootstrap interval (runs resampled within each side) and P(A > B), the chance that a random run of "
             "A beats one of B. Each row names the world of its records and its reading (*train* or *greedy*). The "
             "rules:"), "", VERDICT_RULES_TEXT, ""]
    for measure in MEASURES:
        out += [f"## Claims of Section V, *{measure}* reading", "",
                markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure)), ""]
    if extra_claims:
        rows = [r.row() if hasattr(r, "row") else list(r) for r in extra_claims]
        out += ["## Claims measured outside Table I", "", markdown_table(EXTRA_CLAIMS_HEADER, rows), ""]
    if sensitivity:
        out += _sensitivity_block(sensitivity, last)
    if search_rows:
        keys, rows = search_table_rows(search_rows)
        out += ["## Hyperparameter search", "",
                ("Randomized grid search (`python -m famula_lib.experiments.search`) on the best setting, profile "
                 "`search`, seeds disjoint from the evaluation runs; ranked by the training score of the last 5 "
                 "episodes."), "",
                markdown_table(keys, rows), ""]
    return "\n".join(out) + "\n"
