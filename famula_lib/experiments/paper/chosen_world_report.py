"""What ``paper_results.md`` and notebook 08 show of Table I in the chosen world: its section, with the first world's
Table I beside it as a second column group, the claims in both readings, the SB3 row and its speed, Figure 4's links,
the sensitivity study under a replay of 100,000, the Optuna search, and notebook 08's findings in plain sentences.
The records it reads are :mod:`famula_lib.experiments.studies.learnability` (its choice)'s.

Settings whose records are not finished yet are listed as pending, and a claim that needs one of them reads
``not run``: a partial table is labelled as such, never filled in from another world or profile.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from famula_lib.experiments.reading.claims import CLAIMS_HEADER, claims_rows, judge_claims
from famula_lib.experiments.reading.plots import figure_4_names
from famula_lib.experiments.reading.tables import (
    MEASURES,
    TABLE_I_HEADER,
    markdown_table,
    measure_scores,
    run_scores,
    table_i_rows,
    table_row,
)
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY
from famula_lib.experiments.studies.learnability import (
    SENSITIVITY_LONG,
    chosen_world,
    chosen_world_records,
    sensitivity_records,
)
from famula_lib.experiments.studies.optuna_search import by_category, load_summary
from famula_lib.experiments.studies.sb3_baseline import load_sb3_records

__all__ = [
    "chosen_world_markdown",
    "figure_4_markdown",
    "sb3_row",
    "search_markdown",
    "side_by_side_rows",
    "speed_sentence",
    "table_i_findings",
]


def sensitivity_markdown(world: str, seed: int = 0, last: int = 10, out: Path | None = None) -> list[str]:
    """The chosen world's sensitivity section: Table I's settings with a replay of 100,000, their own verdicts."""
    records, pending = sensitivity_records(world, seed, out)
    lines = [f"### Sensitivity in `{world}`: a replay of {LONG_REPLAY:,} instead of 1500 (8 runs x 100 episodes)", "",
             (f"{len(records)} of {len(records) + len(pending)} settings finished"
              + (f"; pending: {', '.join(pending)} (`python -m famula_lib sweep --world {world} --profile "
                 f"{SENSITIVITY_LONG[0]} --variant {SENSITIVITY_LONG[1]}`)." if pending else ".")), ""]
    if records:
        lines += [markdown_table(TABLE_I_HEADER, table_i_rows(records, last)), ""]
        for measure in MEASURES:
            lines += [f"Claims, *{measure}* reading, replay {LONG_REPLAY:,}:", "",
                      markdown_table(CLAIMS_HEADER, claims_rows(records, last, measure)), ""]
    return lines


def sb3_row(world: str, last: int = 10, out: Path | None = None) -> list[object] | None:
    """Table I's row for SB3's DQN in ``world`` (train reading from its training episodes, greedy from its evaluation
    episodes after each of the last ``last``), or ``None`` where it has not run."""
    found = load_sb3_records(world, out)
    if found is None:
        return None
    arrays, meta = found
    row: list[object] = [f"SB3 {meta['sb3']} DQN ({meta['runs']} runs; epsilon-greedy, eq. 4 target, no L1/BN)",
                         "-", "-", "-"]
    for values in (run_scores(arrays["scores"], last), arrays["greedy"][:, -last:].mean(axis=1)):
        r = table_row(values)
        row += [r.score_max, r.score_avg, r.sigma_avg, f"[{r.ci_low:.1f}, {r.ci_high:.1f}]"]
    return row


def speed_sentence(world: str, ours, out: Path | None = None) -> str:
    """SB3's env steps per second against ours, from the training times in the two records (``ours``: our
    epsilon-greedy setting's SettingRecords in ``world``, or None)."""
    _, meta = load_sb3_records(world, out)
    sb3 = meta["runs"] * meta["episodes"] * meta["steps_per_episode"] / meta["train_seconds"]
    text = (f"Speed, from the records' training times: SB3 {sb3:.0f} env steps/s (its {meta['runs']} runs one at a "
            "time, one core)")
    if ours is not None and ours.meta.get("train_seconds"):
        pr = ours.meta["protocol"]
        mine = pr["runs"] * pr["episodes"] * pr["steps_per_episode"] / float(ours.meta["train_seconds"])
        text += (f"; ours, epsilon-greedy, {mine:.0f} env steps/s ({pr['runs']} runs in lock-step, "
                 f"{ours.meta.get('update', 'eager')} update, one core), {mine / sb3:.1f}x SB3")
    return text + (". Each ran beside another training process on this 2-core machine; `bench/bench_sb3.py` "
                   "measures both in one process.")


SIDE_BY_SIDE_HEADER = ("method", "paper score_avg", "chosen world: train avg [95% CI]", "chosen world: greedy avg",
                       "plausible (tf 4): train avg [95% CI]", "plausible (tf 4): greedy avg")


def side_by_side_rows(chosen: Mapping[str, object], first: Mapping[str, object], last: int = 10) -> list[list[object]]:
    """One row per setting: the paper's score_avg, then the train and greedy averages in the chosen world and in the
    first world (``-`` where a setting has no finished record there)."""
    names = list(dict.fromkeys([*first, *chosen]))
    rows = []
    for name in names:
        rec = chosen.get(name) or first.get(name)
        paper = rec.setting.paper
        row: list[object] = [rec.setting.label, "-" if paper is None else f"{paper[1]:g}"]
        for group in (chosen, first):
            if name not in group:
                row += ["pending" if group is chosen else "-", "-"]
                continue
            for measure in MEASURES:
                r = table_row(run_scores(measure_scores(group[name], measure), last))
                row.append(f"{r.score_avg:.1f} [{r.ci_low:.1f}, {r.ci_high:.1f}]" if measure == "train"
                           else f"{r.score_avg:.1f}")
        rows.append(row)
    return rows


def _commits(records: Mapping[str, object]) -> str:
    commits = sorted({str(r.meta.get("git_commit")) for r in records.values()})
    updates = sorted({str(r.meta.get("update", "eager")) for r in records.values()})
    seconds = sum(float(r.meta.get("train_seconds_of_group", r.meta.get("train_seconds", 0.0)) or 0.0)
                  for r in records.values())
    return (f"commits {', '.join(commits)}; update {', '.join(updates)}; training time {seconds / 60:.0f} min of one "
            f"core in total")


def chosen_world_markdown(first: Mapping[str, object], profile: str = "full", seed: int = 0, last: int = 10,
                          out: Path | None = None, figure_links: bool = True) -> list[str]:
    """The chosen world's Table I section of ``paper_results.md`` (lines), with the first world's Table I beside it
    as a second column group, the claims in both readings and the SB3 row. ``figure_links``: the full profile's
    figures as links relative to the repository's root (as ``paper_results.md`` needs them; a notebook, which draws
    them itself, passes False)."""
    world = chosen_world(out)
    if world is None:
        return ["## Table I in the chosen world", "",
                ("The learnability rule has not made a final choice yet (`results/learnability/choice.json`)."), ""]
    records, pending = chosen_world_records(world, profile, seed, out)
    lines = [f"## Table I in the chosen world (`{world}`, the paper's learner: one update per environment step)", ""]
    status = (f"{len(records)} of {len(records) + len(pending)} settings finished (profile `{profile}`, seed {seed})"
              + (f"; pending: {', '.join(pending)}. A claim that needs a pending setting reads *not run*."
                 if pending else "."))
    lines += [status, ""]
    if records:
        lines += [f"Records: {_commits(records)}.", ""]
    lines += ["### Both worlds, side by side", "",
              ("A run's score is the mean of its last 10 episodes; the averages are over runs. The chosen world's "
               "learner is the paper's literal one (one update per step); the first world's Table I was measured "
               "with one update every 4 steps, the committed compute-saving choice of that run."), "",
              markdown_table(SIDE_BY_SIDE_HEADER, side_by_side_rows(records, first, last)), ""]
    if records:
        rows = table_i_rows(records, last)
        extra = sb3_row(world, last, out)
        if extra is not None:
            rows.append(extra)
        lines += [f"### Table I in `{world}`, in full", "", markdown_table(TABLE_I_HEADER, rows), ""]
        if extra is None:
            lines += ["The SB3 row is pending (`python -m famula_lib.experiments.studies.sb3_baseline`).", ""]
        else:
            lines += [speed_sentence(world, records.get("epsilon_greedy"), out), ""]
        if profile == "full" and figure_links:  # notebook 08 draws them (figures/ holds the full profile's only)
            lines += figure_4_markdown(records, world)
        for measure in MEASURES:
            lines += [f"### Claims of Section V in `{world}`, *{measure}* reading", "",
                      markdown_table(CLAIMS_HEADER, claims_rows(records, last, measure)), ""]
    if profile == "full":
        lines += sensitivity_markdown(world, seed, last, out)
        lines += search_markdown(world, out, figure_links)
    return lines


def figure_4_markdown(records: Mapping[str, object], world: str) -> list[str]:
    """Links to the chosen world's Figure 4 (notebook 08 saves it under :func:`plots.figure_4_names`)."""
    names = figure_4_names(world)
    lines = [f"### Figure 4 in `{world}`", ""]
    if BEST in records:
        lines += [f"![Figure 4 in {world}: {records[BEST].setting.label}](figures/{names['best']})", ""]
    return lines + [f"![every setting in {world}](figures/{names['all']})", ""]


def search_markdown(world: str, out: Path | None = None, figure_links: bool = True) -> list[str]:
    """The Optuna search's summary in ``world`` (``results/<world>/optuna/summary.json``, written by
    :func:`famula_lib.experiments.studies.optuna_search.run_study`): trials, the best trial, the parameter importances, and
    (``figure_links``) a link to its figure relative to the repository's root."""
    summary = load_summary(world, out)
    lines = [f"### The search in `{world}` (Optuna: TPE sampler, median pruner)", ""]
    command = f"`python -m famula_lib.experiments.studies.optuna_search --world {world}`"
    if summary is None:
        return lines + [f"Pending ({command}).", ""]
    states = ", ".join(f"{n} {k}" for k, n in summary["states"].items() if n)
    seconds = [t["seconds"] for t in summary["trials"] if t.get("seconds") is not None]
    cost = f", {sum(seconds) / 60:.0f} min of wall time in trials" if seconds else ""
    lines += [(f"{command}, summarised at {summary['git_commit']}: the paper's best configuration, {summary['runs']} runs x "
               f"{summary['episodes']} episodes x {summary['steps']} steps per trial on seed {summary['seed']} "
               f"(disjoint from Table I's and the map's), objective the mean training score of the last 5 episodes; "
               f"trials: {states}{cost}. Its choice is not used by Table I here, whose runs began before the "
               "search."), ""]
    best = summary.get("best")
    if best is not None:
        lines += [f"Best: trial {best['number']}, {best['value']:.1f} %, with "
                  + ", ".join(f"{k} = {v:.3g}" if isinstance(v, float) else f"{k} = {v}"
                              for k, v in sorted(best["params"].items())) + ".", ""]
    if summary.get("importances"):
        lines += [markdown_table(("open choice", "importance (PED-ANOVA)"),
                                 [[k, f"{v:.2f}"] for k, v in summary["importances"].items()]), ""]
    groups = {k: v for k, v in by_category(summary).items() if v}
    if groups:
        lines += [("PED-ANOVA compares the best trials with all trials, so a value the sampler settled on early reads "
                   "as unimportant even where the few trials away from it scored far lower. The complete trials, by "
                   "each categorical choice (value: trials, mean objective):"), ""]
        lines += [f"- {name}: " + "; ".join(f"{v}: {n}, {m:.1f} %" for v, n, m in rows) for name, rows in groups.items()]
        lines += [""]
    return lines + ([f"![the search in {world}](figures/optuna_{world}.png)", ""] if figure_links else [])


def _avg(records: Mapping[str, object], measure: str, last: int) -> dict[str, float]:
    return {n: float(np.mean(run_scores(measure_scores(r, measure), last))) for n, r in records.items()}


def table_i_findings(first: Mapping[str, object], profile: str = "full", seed: int = 0, last: int = 10,
                     out: Path | None = None) -> str:
    """Notebook 08's "what we found": in plain sentences, computed from the records, what Table I says in each
    world, and which claims held in the chosen world's train reading."""
    def world_sentence(records, world, learner):
        train, greedy = _avg(records, "train", last), _avg(records, "greedy", last)
        learners = {n: v for n, v in train.items() if records[n].setting.learner}
        if not learners:
            return f"In `{world}` no learning setting has finished records yet."
        best = max(learners, key=learners.get)
        text = (f"In `{world}` ({learner}) the best learner, {records[best].setting.label}, ends at "
                f"{learners[best]:.1f} % in training and {greedy[best]:.1f} % when played greedily")
        if "random" in train:
            text += f", against the random policy's {train['random']:.1f} %"
        return text + " (the paper: 59 % for its best setting)."

    parts = [world_sentence(first, "plausible", "one update every 4 steps")]
    world = chosen_world(out)
    if world is None:
        return " ".join(parts + ["The learnability rule has not made a final choice yet."])
    chosen, pending = chosen_world_records(world, profile, seed, out)
    if pending:
        parts.append(f"In the chosen world, `{world}`, {len(chosen)} of {len(chosen) + len(pending)} settings have "
                     f"finished ({', '.join(pending)} pending).")
    if chosen:
        parts.append(world_sentence(chosen, world, "the paper's learner, one update per step"))
        judged = [j for j in judge_claims({n: measure_scores(r, "train") for n, r in chosen.items()}, last)
                  if j.comparison is not None]
        if judged:
            parts.append("Its claims, train reading: " + "; ".join(f"{j.claim.id} {j.verdict}" for j in judged) + ".")
    return " ".join(parts)
