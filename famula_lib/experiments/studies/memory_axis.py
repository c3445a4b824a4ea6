"""The memory axis of Table I at the paper's scale, read: the best setting in ``drive_50mN`` at each replay capacity of
:data:`~famula_lib.experiments.studies.paper_scale.MEMORY_VARIANTS` (1500, the paper's, to 100,000; profile ``map``,
4 runs x 40 episodes, the map's seed 100), one row per capacity with both readings, the random policy's band at the
same seed, and the figure. Its tasks and its command (``python -m famula_lib.experiments.studies.paper_scale
memory``) are :mod:`famula_lib.experiments.studies.paper_scale`'s.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.reading.tables import run_scores, table_row
from famula_lib.experiments.registry.settings import BEST
from famula_lib.experiments.registry.spec import registered_spec
from famula_lib.experiments.runs.records import RecordError, load_records
from famula_lib.experiments.studies.paper_scale import MEMORY_PROFILE, MEMORY_SEED, MEMORY_VARIANTS, WORLD

__all__ = ["PAPER_BEST", "memory_figure", "memory_finding", "memory_random", "memory_rows"]

PAPER_BEST = 59.0
"""The paper's best setting's score_avg (Table I), with "the last 1500 time-steps" of replay."""


def memory_rows(out: Path | None = None, last: int = 10) -> list[dict]:
    """One row per replay capacity of the memory axis: train and greedy readings (mean over runs of each run's last
    ``last`` episodes, 95 % interval) of the best setting, or ``None`` where it has not run. A row's ``replay``
    (transitions) is read from the record's own spec (``meta.json``); where it has not run, from the spec planned
    for it."""
    rows = []
    for variant in MEMORY_VARIANTS:
        planned = registered_spec(BEST, MEMORY_PROFILE, WORLD, MEMORY_SEED, variant)
        row: dict = {"variant": variant, "replay": planned.dqn.replay_capacity, "train": None, "greedy": None}
        try:
            rec = load_records(planned, out=out)
        except RecordError:
            rows.append(row)
            continue
        row["replay"] = rec.spec.dqn.replay_capacity
        for reading, key in (("train", "scores"), ("greedy", "greedy_scores")):
            r = table_row(run_scores(rec.arrays[key], last))
            row[reading] = (r.score_avg, r.ci_low, r.ci_high)
        row["runs"] = int(rec.scores.shape[0])
        rows.append(row)
    return rows


def memory_random(out: Path | None = None, last: int = 10) -> tuple[float, float, float] | None:
    """The random policy's band at the map's seed in ``drive_50mN``: (mean, 95 % interval) of its runs' last
    ``last`` episodes."""
    try:
        rec = load_records(registered_spec("random", MEMORY_PROFILE, WORLD, MEMORY_SEED), out=out)
    except RecordError:
        return None
    r = table_row(run_scores(rec.scores, last))
    return r.score_avg, r.ci_low, r.ci_high


def memory_finding(rows: list[dict]) -> str | None:
    """What the axis answers, from its rows (train reading): the paper's capacity's number, the capacities whose
    95 % interval lies wholly above its interval, the highest, and whether any interval reaches the paper's 59 %.
    ``None`` until the paper's capacity and at least one other have run."""
    done = [r for r in rows if r["train"] is not None]
    paper = next((r for r in done if r["variant"] == "faithful"), None)
    if paper is None or len(done) < 2:
        return None
    others = [r for r in done if r is not paper]
    above = [r for r in others if r["train"][1] > paper["train"][2]]
    top = max(done, key=lambda r: r["train"][0])
    reach = [r for r in done if r["train"][2] >= PAPER_BEST]
    text = (f"With the paper's replay of {paper['replay']:,} the paper's best configuration ends at {paper['train'][0]:.1f} % "
            f"(train reading); the highest is {top['train'][0]:.1f} % at {top['replay']:,}. ")
    text += (("Clearly above the paper's memory (95 % intervals apart): "
              + ", ".join(f"{r['replay']:,}" for r in above) + ". ") if above else
             "No larger memory lies clearly above it (the 95 % intervals overlap). ")
    if reach:
        text += ("The paper's 59 % lies within reach (an interval reaching it) at "
                 + ", ".join(f"{r['replay']:,}" for r in reach) + ".")
    else:
        text += (f"No memory reaches the paper's {PAPER_BEST:.0f} % here (the highest upper bound is "
                 f"{max(r['train'][2] for r in done):.1f} %): in this world, within these episodes, the paper's "
                 f"'last 1500 time-steps' and its {PAPER_BEST:.0f} % are not both true of its learner"
                 + (", and a longer memory is what moves it most." if above else "."))
    return text


def memory_figure(rows: list[dict], random_band: tuple[float, float, float] | None):
    """The best setting's score against the replay's capacity (log axis), both readings with their intervals, the
    random policy's band and the paper's 59 %."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for reading, style, color in (("train", "-o", "C0"), ("greedy", ":s", "C1")):
        pts = [(r["replay"], *r[reading]) for r in rows if r[reading] is not None]
        if pts:
            x, y, lo, hi = (np.array(v, dtype=float) for v in zip(*pts))
            ax.errorbar(x, y, yerr=[y - lo, hi - y], fmt=style, color=color, capsize=3,
                        label=f"best setting, {reading} reading")
    if random_band is not None:
        ax.axhspan(random_band[1], random_band[2], color="grey", alpha=0.25, label="random policy (95 % interval)")
    ax.axhline(PAPER_BEST, color="grey", lw=0.8)
    ax.text(rows[0]["replay"], 60, "paper: 59 % with 'the last 1500 time-steps'", fontsize=8, color="grey")
    ax.set_xscale("log")
    ax.set_xlabel("replay capacity (transitions)")
    ax.set_ylabel("% of steps with a moving hand (last 10 episodes)")
    ax.set_title(f"The memory axis in {WORLD} (4 runs x 40 episodes, seed {MEMORY_SEED})")
    ax.set_ylim(0, 100)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig
