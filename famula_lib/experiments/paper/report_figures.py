"""The figures that ``paper_results.md`` shows and notebook 08 does not (issue "course", item 4: 08 is Table I and
Figure 4; the rest of the report lives in ``paper_results.md``, once): "Is it our code?", "Is it our world?",
"Beyond the paper", the memory axis, the search in the chosen world, and the first world's Figure 4. Each is saved
where :func:`~famula_lib.experiments.reading.plots.figure_path` puts a figure of the profile, then closed.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib.pyplot as plt

from famula_lib.experiments.paper.paper_results import robustness_figures
from famula_lib.experiments.paper.paper_scale_report import MEMORY_FIGURE
from famula_lib.experiments.reading.plots import figure_4, figure_4_names, figure_path
from famula_lib.experiments.registry.settings import BEST
from famula_lib.experiments.studies import memory_axis
from famula_lib.experiments.studies.optuna_search import load_summary, summary_figure

__all__ = ["save_report_figures"]


def save_report_figures(first_records: Mapping[str, object], profile: str, world: str | None, last: int = 10,
                        out: Path | None = None) -> list[Path]:
    """Save (and close) the report's figures that notebook 08 does not draw; returns their paths.

    ``first_records``: the first world's Table I (setting name -> records); ``world``: the chosen world (None before
    the rule's choice: its search figure is left out)."""
    figures = dict(robustness_figures(out, last))
    dpi = dict.fromkeys(figures, 110)  # as notebook 08 saved them before
    figures[MEMORY_FIGURE] = memory_axis.memory_figure(memory_axis.memory_rows(out, last),
                                                       memory_axis.memory_random(out, last))
    summary = load_summary(world, out) if world is not None else None
    if summary is not None:
        figures[f"optuna_{world}.png"] = summary_figure(summary)
    names = figure_4_names("plausible")
    for panel, fig in figure_4(first_records, BEST, f"plausible, {profile}").items():
        figures[names[panel]] = fig
    saved = []
    for name, fig in figures.items():
        path = figure_path(name, profile)
        fig.savefig(path, dpi=dpi.get(name, 120))
        plt.close(fig)
        saved.append(path)
    return saved
