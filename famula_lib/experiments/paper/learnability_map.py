"""What notebook 04 and ``paper_results.md`` show of the learnability map: per world, its reference policies and
every learner record of the map, as rows, as one figure and as a markdown table; the rule's decision in words; the
map's findings in plain sentences. Computing lives here (tested); the notebook calls and shows. The worlds' physics
checks are :mod:`famula_lib.experiments.runs.world_checks`.
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.paper.multiverse_report import multiverse_note
from famula_lib.experiments.reading.learnability_rule import (
    PAPER_BEST_AVG,
    MapPoint,
    NoLearnableWorld,
    choose_world,
    train_reading,
)
from famula_lib.experiments.reading.map_records import condition_probabilities, map_record
from famula_lib.experiments.reading.tables import compare, markdown_table, table_row
from famula_lib.experiments.registry.learnability_plan import BEST, GOAL, RANDOM_CEILING, MapTask
from famula_lib.experiments.registry.settings import LONG_REPLAY
from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name, get_world
from famula_lib.experiments.runs.records import RESULTS_DIR, RecordError
from famula_lib.experiments.runs.world_checks import WorldChecks, load_checks
from famula_lib.experiments.studies import memory_axis
from famula_lib.experiments.studies.learnability import load_choice
from famula_lib.experiments.studies.paper_scale import WORLD as MEMORY_WORLD
from famula_lib.learner.config import DQNConfig

__all__ = [
    "MAP_COLUMNS",
    "PAPER_GOAL_AVG",
    "choice_lines",
    "learnability_markdown",
    "map_bullets",
    "map_figure",
    "map_findings",
    "map_rows",
    "map_table",
    "rewards_sentence",
]

PAPER_GOAL_AVG = 38.0  # Table I, goal derived reward alone: score_avg


def _reading(task: MapTask, out: Path | None) -> dict | None:
    """Train and greedy readings (mean over runs of the last-10 means) with 95 % bootstrap CIs, or None if absent."""
    try:
        rec = map_record(task, out)
    except RecordError:
        return None
    train, greedy = table_row(train_reading(rec.scores)), table_row(train_reading(rec.greedy_scores))
    return {"train": train.score_avg, "train_ci": (train.ci_low, train.ci_high), "greedy": greedy.score_avg,
            "greedy_ci": (greedy.ci_low, greedy.ci_high), "runs": rec.scores.shape[0],
            "episodes": rec.scores.shape[1], "curve": rec.scores.mean(axis=0),
            "per_run": train_reading(rec.scores)}


MAP_COLUMNS = ("best", "goal", "best_tf4", "best_replay100k", "best_long", "goal_long")  # a row's learner readings


def map_rows(out: Path | None = None) -> list[dict]:
    """One row per point of the family: the random policy (map records) and every learner record the map holds."""
    rows = []
    for f in DRIVE_FORCES_MN:
        w = drive_world_name(f)
        row = {"world": w, "force_mn": f, "top_speed": get_world(w).params.top_speed}
        try:  # as the rule reads it: the mean over all the map's random episodes; beside it, the last 10
            random_scores = map_record(MapTask(w, "random", "map"), out).scores
            row["random"] = float(random_scores.mean())
            row["random_last10"] = float(train_reading(random_scores).mean())
        except RecordError:
            row["random"] = row["random_last10"] = None
        tasks = (MapTask(w, BEST, "map"), MapTask(w, GOAL, "map"), MapTask(w, BEST, "map", "tf4"),
                 MapTask(w, BEST, "map", "replay100k"), MapTask(w, BEST, "map_long"), MapTask(w, GOAL, "map_long"))
        for key, task in zip(MAP_COLUMNS, tasks, strict=True):
            row[key] = _reading(task, out)
        rows.append(row)
    return rows


def map_figure(rows: list[dict]):
    """Score at the end of training against the fingertip's drive: the best setting and goal-derived reward alone
    (train and greedy readings, 95 % CIs), one update every 4 steps and replay 100,000 beside them, the random policy,
    and the paper's 38 % and 59 % as labelled lines."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6), sharey=True)
    x = np.array([r["force_mn"] for r in rows])
    top = 70.0  # the y axis reaches the paper's 59 % and every interval drawn
    for r in rows:
        for key in MAP_COLUMNS:
            if r.get(key):
                top = max(top, r[key]["train_ci"][1] + 5, r[key]["greedy_ci"][1] + 5)
    for ax, stage, title in ((axes[0], "", "stage 1: 4 runs x 40 episodes"),
                             (axes[1], "_long", "stage 2: 8 runs x 100 episodes (eligible points that rose)")):
        rnd = np.array([np.nan if r["random"] is None else r["random"] for r in rows])
        ax.plot(x, rnd, "k--", marker=".", label="random policy")
        series = [("best", "C0", "best setting (all rewards, Boltzmann, L1)"), ("goal", "C1", "goal-derived only")]
        if not stage:
            series += [("best_tf4", "C2", "best, one update every 4 steps"),
                       ("best_replay100k", "C3", f"best, replay {LONG_REPLAY:,}")]
        for key, color, label in series:
            for reading, style in (("train", "-o"), ("greedy", ":s")):
                pts = [(r["force_mn"], r[key + stage]) for r in rows if r.get(key + stage)]
                if not pts:
                    continue
                xs = np.array([p[0] for p in pts])
                ys = np.array([p[1][reading] for p in pts])
                lo = ys - np.array([p[1][reading + "_ci"][0] for p in pts])
                hi = np.array([p[1][reading + "_ci"][1] for p in pts]) - ys
                ax.errorbar(xs, ys, yerr=[lo, hi], fmt=style, color=color, capsize=3, ms=4,
                            label=f"{label} ({reading})", alpha=1.0 if reading == "train" else 0.6)
        for level, text in ((PAPER_BEST_AVG, "paper: best setting 59 %"), (PAPER_GOAL_AVG, "paper: goal-only 38 %")):
            ax.axhline(level, color="grey", lw=0.8)
            ax.text(x.min(), level + 1, text, fontsize=8, color="grey")
        ax.axhline(RANDOM_CEILING, color="red", lw=0.6, ls=":")
        ax.text(x.min(), RANDOM_CEILING + 1, "eligibility: random < 20 %", fontsize=7, color="red")
        ax.set(xscale="log", xlabel="fingertip drive (mN per action)", title=title, ylim=(0, top))
        ax.set_xticks(x, [f"{v:g}" for v in x])
        ax.xaxis.set_minor_locator(plt.NullLocator())
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("score, mean of each run's last 10 episodes (%)")
    handles, labels = axes[0].get_legend_handles_labels()  # below both panels, where it hides no point
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.13, 1, 1))
    return fig


def _fmt(reading: dict | None, key: str = "train") -> str:
    if not reading:
        return "-"
    lo, hi = reading[key + "_ci"]
    return f"{reading[key]:.1f} [{lo:.1f}, {hi:.1f}]"


def map_table(rows: list[dict], checks: dict[str, WorldChecks] | None = None) -> str:
    """The map as a markdown table: per world, the random policy and each learner record in the train reading (mean
    over runs of each run's last-10-episode mean, 95 % bootstrap CI) and, after a slash, the greedy reading."""
    header = ["drive (mN)", "top speed (m/s)", "random (all 40)", "random (last 10)", "scripted", "best (4 x 40)",
              "goal only (4 x 40)",
              "best, 1 update / 4 steps", "best, replay 100k", "best (8 x 100)", "goal only (8 x 100)"]
    body = []
    for r in rows:
        c = (checks or {}).get(r["world"])
        cells = [f"{r['force_mn']:g}", f"{r['top_speed']:.2f}",
                 "-" if r["random"] is None else f"{r['random']:.1f}",
                 "-" if r.get("random_last10") is None else f"{r['random_last10']:.1f}",
                 "-" if c is None else f"{c.scripted:.1f}"]
        for key in MAP_COLUMNS:
            rd = r.get(key)
            cells.append("-" if not rd else f"{_fmt(rd)} / {_fmt(rd, 'greedy')}")
        body.append(cells)
    return markdown_table(header, body)


def learnability_markdown(out: Path | None = None, checks: dict[str, WorldChecks] | None = None) -> str:
    """The map, the rule and the world it chose, for ``paper_results.md`` (from the committed records and
    ``results/learnability/choice.json``); says plainly what is missing where the map is incomplete. ``checks``
    (default: notebook 04's saved measurements, where there are any) fill the scripted policy's column."""
    root = out if out is not None else RESULTS_DIR
    if checks is None and (saved := load_checks(out)) is not None:
        checks = saved[0]
    lines = ["## The learnability map (notebook 04)", "",
             ("The paper's literal learner (replay 1500, one update per environment step, Boltzmann, L1, all rewards "
              "for the paper's best configuration) along the fingertip's drive, everything else as in `plausible`, on the map's "
              "own seed 100. Learner cells: train reading / greedy reading, each the mean over runs of each run's "
              "mean score over its last 10 episodes, with 95 % bootstrap intervals. The random policy: the mean over "
              "all 40 episodes of its 4 runs, as the rule reads it, and beside it the mean of its last 10. Stage 1: 4 runs x 40 episodes at "
              "every point; stage 2: 8 runs x 100 episodes for the paper's best configuration at the eligible points (random "
              "below 20 %) whose stage-1 curve still rose -- first at the top 2 of them by their stage-1 number "
              "(successive halving, eta = 3: the compute of one session), the others after, and the choice is "
              "*provisional* until they have run."), "",
             map_table(rows := map_rows(out), checks), "",
             *([("Scripted: the scripted controller, which reads the true state (tuned at 25 mN), as notebook 04 "
                 "measures every point (`results/learnability/world_checks.json`)."), ""] if checks else []),
             map_findings(rows), "",
             "![the learnability map](figures/learnability_map.png)", "",
             "### The rule, stated before Table I runs in the chosen world", "",
             ("`famula_lib.experiments.studies.learnability.choose_world` (committed with the map's plan before the map ran, "
              "unit-tested on synthetic maps): a point's number is the paper's best configuration's train-reading average, from "
              "stage 2 where it ran, else stage 1; among the points whose random policy scores below 20 % **and** whose "
              "best setting scores above twice their random policy, the chosen world is the one closest to the "
              "paper's 59 % (a point nearer 59 % that fails either condition is passed over). It calibrates one "
              "number of the paper; every other row of Table I in that world is a prediction. If no point passes "
              "both conditions, the rule refuses and the replay size becomes the next axis."), ""]
    try:
        stored = json.loads((root / "learnability" / "choice.json").read_text())
    except FileNotFoundError:
        lines += ["The map is not complete in the committed records; no world is chosen yet.", ""]
        return "\n".join(lines)
    lines += choice_lines(stored)
    return "\n".join(lines)


def _points_text(points: list[dict]) -> str:
    def passes(p: dict) -> str:
        if p["random"] >= RANDOM_CEILING:
            return f"random not below {RANDOM_CEILING:g} %"
        ratio = p["best"] / max(p["random"], 1e-9)
        return f"{ratio:.1f}x random" + ("" if ratio > 2 else ", not above 2x")

    return "; ".join(f"`{p['world']}` random {p['random']:.1f} %, best {p['best']:.1f} % (stage {p['stage']}; "
                     f"{passes(p)})" for p in points)


def choice_lines(stored: dict) -> list[str]:
    """The rule's decision as recorded in ``choice.json``, in words."""
    pending = stored.get("stage2_pending", [])
    state = "final" if stored.get("final") else (
        "provisional: stage 2 is still to run at " + ", ".join(f"`{w}`" for w in pending))
    when = f"commit {stored['git_commit']}, {stored['decided']}"
    lines = [f"Applied with the paper's replay of 1500: {_points_text(stored['points'])}.", ""]
    if stored["chosen_world"]:
        lines += [f"**Chosen world: `{stored['chosen_world']}`** ({when}; {state}).", ""]
        return lines + _reread_lines(stored)
    lines += [f"**The rule chose no world** ({when}; {state}): {stored['reason']}.", ""]
    axis = stored.get("next_axis") or {}
    if axis:
        missing = axis.get("worlds_without_records", [])
        lines += [(f"**The next axis, a named deviation from the paper: a replay of {LONG_REPLAY:,} transitions** (the "
                   f"paper's 1500 is one episode's worth). Stage 1 so far: {_points_text(axis['points']) or 'none'}"
                   + (f"; no records yet at {', '.join(f'`{w}`' for w in missing)}" if missing else "") + ". "
                   + (f"Under the same rule it would choose `{axis['chosen_world']}`, provisionally (stage 1 only)."
                      if axis.get("chosen_world") else f"Under the same rule: {axis['reason']}.")), ""]
    return lines


def _reread_lines(stored: dict) -> list[str]:
    """The rule applied again after its final decision (``choice.json``'s ``reread``), in words: what changed, the
    points as the records give them now, and whether the same rule would choose the same world."""
    again = stored.get("reread")
    if not again:
        return []
    decided, now = stored["chosen_world"], again["chosen_world"]
    verdict = (f"The same rule picks `{now}` again: the choice stands." if now == decided else
               (f"The same rule would now pick `{now}`" if now else f"The same rule would now refuse ({again['reason']})")
               + f". Table I stays in `{decided}`, where it ran on the decision above; Table I has not been run "
               + (f"in `{now}`{multiverse_note(now)}." if now else "elsewhere."))
    return [(f"**Read again** (commit {again['git_commit']}, {again['date']}): {again['why']}. On the records as "
             f"they are now: {_points_text(again['points'])}. {verdict}"), ""]


def map_findings(rows: list[dict]) -> str:
    """What the map shows, in plain sentences with its numbers: where the best setting beats the random policy in
    the train reading, and what the greedy reading says of the same networks."""
    learned, below = [], []
    for r in rows:
        rd = r.get("best_long") or r.get("best")
        if not rd or r["random"] is None:
            continue
        lo = rd["train_ci"][0]
        if lo > r["random"]:
            learned.append(f"{r['force_mn']:g} mN ({rd['train']:.1f} % against {r['random']:.1f} %)")
        if rd["greedy_ci"][1] < r["random"]:
            below.append(f"{r['force_mn']:g} mN (greedy {rd['greedy']:.1f} %)")
    out = []
    if learned:
        out.append("In the train reading the paper's best configuration beats the random policy (its 95 % interval above the random "
                   "policy's mean) at " + ", ".join(learned) + ".")
    else:
        out.append("In the train reading the paper's best configuration beats the random policy nowhere on the map.")
    if below:
        out.append("The same networks played greedily (no exploration, no learning, after each training episode) "
                   "score *below* the random policy at " + ", ".join(below) + ": with a replay of only the last "
                   "1500 steps, what the training score measures is largely the network adapting within the "
                   "episode, not a policy it holds. The paper's Table I reads like the training score; both are "
                   "shown everywhere here.")
    rewards = rewards_sentence(rows)
    return " ".join(out + ([rewards] if rewards else []))


def rewards_sentence(rows: list[dict]) -> str:
    """What all three rewards add to the goal-derived reward alone at each point where both ran at 8 runs x 100
    episodes (train reading, the best setting minus goal-only with its 95 % bootstrap interval; the paper's Table I:
    59 - 38 = +21 points), and where goal-only is still pending there; ``""`` where stage 2 ran nowhere."""
    both, pending, above, below = [], [], [], []
    for r in rows:
        best, goal = r.get("best_long"), r.get("goal_long")
        if not best:
            continue
        if goal and r["random"] is not None:  # goal-only's interval against the random policy's mean
            if goal["train_ci"][0] > r["random"]:
                above.append(f"{r['force_mn']:g} mN")
            elif goal["train_ci"][1] < r["random"]:
                below.append(f"{r['force_mn']:g} mN")
        if not goal:
            pending.append(f"{r['force_mn']:g} mN")
            continue
        c = compare(best["per_run"], goal["per_run"])
        both.append(f"{r['force_mn']:g} mN {c.text(1)} ({best['train']:.1f} % against {goal['train']:.1f} %)")
    text = ""
    if both:
        text = ("At 8 runs x 100 episodes, all three rewards minus the goal-derived reward alone (same learner "
                "otherwise; train reading; the paper's Table I: 59 - 38 = +21 points): " + "; ".join(both) + ".")
        text += (" Goal-derived reward alone beats the random policy (its interval above the random policy's mean) "
                 + (f"at {', '.join(above)}" if above else "nowhere")
                 + (f", and ends below it (its interval below) at {', '.join(below)}" if below else "") + ".")
    if pending:
        text += (" " if text else "") + ("Goal-derived reward alone at 8 runs x 100 episodes is pending at "
                                         + ", ".join(pending) + " (`python -m famula_lib.experiments.studies.learnability "
                                         "goal-long`).")
    return text


def map_bullets(rows: list[dict], out: Path | None = None) -> str:
    """Notebook 04's "what we found": three short bullets computed from the records (where the paper's learner
    learns and what its training score measures; the world the rule chose and how sure the records make it; what a
    longer memory changes). The full readings are :func:`map_findings` and ``paper_results.md``'s sections."""
    read = [(r, r.get("best_long") or r.get("best")) for r in rows if r["random"] is not None]
    read = [(r, rd) for r, rd in read if rd]
    learned = [r for r, rd in read if rd["train_ci"][0] > r["random"]]
    below = [r for r, rd in read if rd["greedy_ci"][1] < r["random"]]
    replay = DQNConfig().replay_capacity  # the paper's "last 1500 time-steps", the map's learner
    bullets = [(f"- **Where it learns.** The best setting beats the random policy in the train reading at "
                f"{len(learned)} of {len(read)} points; played greedily, learning off, it scores below the random "
                f"policy at {len(below)} of them: with the paper's replay of {replay:,}, the training score is mostly "
                f"the network adapting within the episode.")]
    chosen = load_choice(out).get("chosen_world")
    probs = condition_probabilities(out)
    if chosen and probs:
        p = {r["world"]: r["p_best_above_2x"] for r in probs}
        try:
            now = choose_world([MapPoint(r["world"], r["random"], r["best"], r["stage"]) for r in probs])
        except NoLearnableWorld:
            now = None
        again = "" if now == chosen else f"; on the records regenerated since, it would pick `{now}` (P = {p[now]:.2f})"
        bullets.append(f"- **The world.** The rule chose `{chosen}` (P = {p[chosen]:.2f} that its best setting beats "
                       f"twice the random policy), and Table I ran there{again}: the records do not settle it.")
    memory = [r for r in memory_axis.memory_rows(out) if r["train"] is not None]
    paper = next((r for r in memory if r["variant"] == "faithful"), None)
    if paper and len(memory) > 1:
        top = max(memory, key=lambda r: r["train"][0])
        reach = any(r["train"][2] >= PAPER_BEST_AVG for r in memory)
        bullets.append(f"- **The memory.** In `{MEMORY_WORLD}` the paper's best configuration ends at {paper['train'][0]:.1f} % with "
                       f"the paper's replay of {paper['replay']:,} and at {top['train'][0]:.1f} % with "
                       f"{top['replay']:,}; " + (f"the paper's {PAPER_BEST_AVG:.0f} % is within reach of a longer memory."
                                                  if reach else f"no memory reaches the paper's {PAPER_BEST_AVG:.0f} %."))
    return "\n".join(bullets)
