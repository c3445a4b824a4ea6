"""Table I from the per-run records of the experiments (Section V), and the markdown tables of the report.

Table I gives, per setting, ``score_max`` ("the best model among the 25 runs"), ``score_avg`` ("averaged over all of
the 25 experiment runs") and ``sigma_avg`` ("the standard deviation over all 25 runs"). The paper does not say which
episodes a run's score covers, nor whether it is measured on the training episodes (with exploration) or by a
separate greedy evaluation. Our choice, a parameter of :func:`run_scores`: a run's score is the mean over its **last
10 episodes**, computed twice, on the training episodes and on the greedy evaluation episode that follows each
training episode; Table I shows both column groups.

The readings and statistics that Table I and the claims share live in :mod:`famula_lib.experiments.reading.statistics`
(re-exported here); the claims, their verdict rules (stated in prose, one function each) and the evidence rows in
:mod:`famula_lib.experiments.reading.claims`; this module holds Table I, its markdown tables and a section notebook's tables.
``paper_results.md`` is composed by :mod:`famula_lib.experiments.paper.paper_results`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.experiments.reading.claims import CLAIMS_HEADER, TABLE_CLAIMS, claims_rows
from famula_lib.experiments.reading.statistics import (
    MEASURES,
    Comparison,
    compare,
    mean_ci,
    measure_scores,
    records_world,
    relative_compare,
    run_means,
    run_scores,
)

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

SENSITIVITY_VARIANTS = ("faithful", "replay100k")
"""The variants of :data:`famula_lib.experiments.registry.settings.VARIANTS` that the sensitivity study reports."""


# --------------------------------------------------------------------------------------------------- Table I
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
    claims = [c for c in TABLE_CLAIMS if c.section == section]
    out = {"table": markdown_table(TABLE_I_HEADER, table_i_rows(records_by_setting, last))}
    for measure in MEASURES:
        out[measure] = markdown_table(CLAIMS_HEADER, claims_rows(records_by_setting, last, measure, claims))
    return out
