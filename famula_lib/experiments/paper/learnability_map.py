"""What notebook 08 shows of the learnability map: per world, its physics checks, its reference policies, and every
learner record of the map, as rows and as one figure. Computing lives here (tested); the notebook calls and shows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.reading.learnability_rule import PAPER_BEST_AVG, train_reading
from famula_lib.experiments.registry.learnability_plan import BEST, GOAL, RANDOM_CEILING, MapTask
from famula_lib.experiments.registry.worlds import DRIVE_FORCES_MN, drive_world_name, get_world
from famula_lib.experiments.studies.learnability import _records

__all__ = ["HELD", "MAP_COLUMNS", "NOT_HELD", "PAPER_GOAL_AVG", "WorldChecks", "chosen_table_i_sentences", "claim_verdicts", "headline", "learnability_markdown", "load_checks", "map_figure", "map_findings", "map_rows", "map_table", "records_provenance", "reproducibility_summary", "rewards_sentence", "save_checks", "sensitivity_sentences", "world_checks"]

PAPER_GOAL_AVG = 38.0  # Table I, goal derived reward alone: score_avg


@dataclass(frozen=True)
class WorldChecks:
    """Section II's properties measured in one world, as notebook 01 measures them, and its reference policies."""

    world: str
    force_mn: float
    top_speed: float  # m/s
    lever_ratio: float  # smallest starting impulse at the middle / at the outer end of the long hand (> 1: the lever)
    coast_steps: int  # time-steps the long hand keeps moving after being set turning at 3 rad/s
    random: float  # mean score of the uniformly random policy, %
    scripted: float  # mean score of the scripted policy (reads the true state), %

    @property
    def lever_holds(self) -> bool:
        return self.lever_ratio > 1.5

    @property
    def coasts(self) -> bool:
        return self.coast_steps >= 3


def world_checks(world: str, episodes: int = 4, seed: int = 100, steps: int = 1500) -> WorldChecks:
    """Measure one world: the law of the lever and coasting (notebook 01's measurements), and the random and scripted
    policies' scores over ``episodes`` episodes from seeds ``seed, seed + 1, ...``."""
    from famula_lib.world.policies import RandomPolicy, ScriptedPolicy, evaluate_policy
    from famula_lib.world.properties import coast_down_steps, impulse_threshold

    params = get_world(world).params
    ratio = impulse_threshold(0.5, 0, params) / impulse_threshold(1.0, 0, params)
    coast = coast_down_steps(3.0, 0, params)
    rnd = evaluate_policy(RandomPolicy, episodes, seed, steps, params=params)
    scr = evaluate_policy(lambda s: ScriptedPolicy(), episodes, seed, steps, params=params)
    return WorldChecks(world, params.fingertip_force * 1000, params.top_speed, float(ratio), int(coast),
                       float(rnd.mean()), float(scr.mean()))


CHECKS_FILE = "world_checks.json"  # under results/learnability/: notebook 08's measurements at the full profile


def _checks_path(out: Path | None) -> Path:
    from famula_lib.experiments.runs.records import RESULTS_DIR

    return (out if out is not None else RESULTS_DIR) / "learnability" / CHECKS_FILE


def save_checks(checks: dict[str, WorldChecks], episodes: int, seed: int, steps: int, out: Path | None = None) -> Path:
    """Write notebook 08's measurements of every point (``results/learnability/world_checks.json``), so that
    ``paper_results.md``'s map (notebook 07, which runs before 08) shows the scripted policy's score too."""
    import json
    from dataclasses import asdict

    from famula_lib.experiments.runs.records import code_version, write_text_atomically

    path = _checks_path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"episodes": episodes, "seed": seed, "steps": steps, "git_commit": code_version(),
            "checks": {w: asdict(c) for w, c in checks.items()}}
    write_text_atomically(path, json.dumps(data, indent=1) + "\n")
    return path


def load_checks(out: Path | None = None) -> tuple[dict[str, WorldChecks], dict] | None:
    """``(checks, how)`` as :func:`save_checks` wrote them (``how``: episodes, seed, steps, git_commit), or None."""
    import json

    path = _checks_path(out)
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    checks = {w: WorldChecks(**c) for w, c in data.pop("checks").items()}
    return checks, data


def _reading(task: MapTask, out: Path | None) -> dict | None:
    """Train and greedy readings (mean over runs of the last-10 means) with 95 % bootstrap CIs, or None if absent."""
    from famula_lib.experiments.reading.tables import table_row
    from famula_lib.experiments.runs.records import RecordError

    try:
        rec = _records(task, out)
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
        from famula_lib.experiments.runs.records import RecordError

        try:  # as the rule reads it: the mean over all the map's random episodes; beside it, the last 10
            random_scores = _records(MapTask(w, "random", "map"), out).scores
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
    import matplotlib.pyplot as plt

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
                       ("best_replay100k", "C3", "best, replay 100,000")]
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
    from famula_lib.experiments.reading.tables import markdown_table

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
    (default: notebook 08's saved measurements, where there are any) fill the scripted policy's column."""
    import json

    from famula_lib.experiments.runs.records import RESULTS_DIR

    root = out if out is not None else RESULTS_DIR
    if checks is None and (saved := load_checks(out)) is not None:
        checks = saved[0]
    lines = ["## The learnability map (notebook 08)", "",
             ("The paper's literal learner (replay 1500, one update per environment step, Boltzmann, L1, all rewards "
              "for the best setting) along the fingertip's drive, everything else as in `plausible`, on the map's "
              "own seed 100. Learner cells: train reading / greedy reading, each the mean over runs of each run's "
              "mean score over its last 10 episodes, with 95 % bootstrap intervals. The random policy: the mean over "
              "all 40 episodes of its 4 runs, as the rule reads it, and beside it the mean of its last 10. Stage 1: 4 runs x 40 episodes at "
              "every point; stage 2: 8 runs x 100 episodes for the best setting at the eligible points (random "
              "below 20 %) whose stage-1 curve still rose -- first at the top 2 of them by their stage-1 number "
              "(successive halving, eta = 3: the compute of one session), the others after, and the choice is "
              "*provisional* until they have run."), "",
             map_table(rows := map_rows(out), checks), "",
             *([("Scripted: the scripted controller, which reads the true state (tuned at 25 mN), as notebook 08 "
                 "measures every point (`results/learnability/world_checks.json`)."), ""] if checks else []),
             map_findings(rows), "",
             "![the learnability map](figures/learnability_map.png)", "",
             "### The rule, stated before Table I runs in the chosen world", "",
             ("`famula_lib.experiments.studies.learnability.choose_world` (committed with the map's plan before the map ran, "
              "unit-tested on synthetic maps): a point's number is the best setting's train-reading average, from "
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
    lines += _choice_lines(stored)
    return "\n".join(lines)


def _points_text(points: list[dict]) -> str:
    def passes(p: dict) -> str:
        from famula_lib.experiments.registry.learnability_plan import RANDOM_CEILING

        if p["random"] >= RANDOM_CEILING:
            return f"random not below {RANDOM_CEILING:g} %"
        ratio = p["best"] / max(p["random"], 1e-9)
        return f"{ratio:.1f}x random" + ("" if ratio > 2 else ", not above 2x")

    return "; ".join(f"`{p['world']}` random {p['random']:.1f} %, best {p['best']:.1f} % (stage {p['stage']}; "
                     f"{passes(p)})" for p in points)


def _choice_lines(stored: dict) -> list[str]:
    """The rule's decision as recorded in ``choice.json``, in words."""
    pending = stored.get("stage2_pending", [])
    state = "final" if stored.get("final") else (
        "provisional: stage 2 is still to run at " + ", ".join(f"`{w}`" for w in pending))
    when = f"commit {stored['git_commit']}, {stored['decided']}"
    lines = [f"Applied with the paper's replay of 1500: {_points_text(stored['points'])}.", ""]
    if stored["chosen_world"]:
        lines += [f"**Chosen world: `{stored['chosen_world']}`** ({when}; {state}).", ""]
        return lines
    lines += [f"**The rule chose no world** ({when}; {state}): {stored['reason']}.", ""]
    axis = stored.get("next_axis") or {}
    if axis:
        missing = axis.get("worlds_without_records", [])
        lines += [(f"**The next axis, a named deviation from the paper: a replay of 100,000 transitions** (the "
                   f"paper's 1500 is one episode's worth). Stage 1 so far: {_points_text(axis['points']) or 'none'}"
                   + (f"; no records yet at {', '.join(f'`{w}`' for w in missing)}" if missing else "") + ". "
                   + (f"Under the same rule it would choose `{axis['chosen_world']}`, provisionally (stage 1 only)."
                      if axis.get("chosen_world") else f"Under the same rule: {axis['reason']}.")), ""]
    return lines


def headline(out: Path | None = None) -> str:
    """The artifact's headline in two sentences, computed from the committed records: the first Table I's world
    (``plausible``, profile ``full``) and, where the map is complete, the world its rule chose."""
    import json

    from famula_lib.experiments.reading.learnability_rule import train_reading
    from famula_lib.experiments.registry.settings import SETTINGS
    from famula_lib.experiments.runs.records import RESULTS_DIR, RecordError, load_records

    root = out if out is not None else RESULTS_DIR
    try:
        avg = {n: float(train_reading(load_records(n, "full", out).scores).mean()) for n in SETTINGS}
    except RecordError as error:
        return f"The first Table I is not in this checkout ({error})."
    learners = {n: v for n, v in avg.items() if SETTINGS[n].learner}
    best = max(learners, key=learners.get)
    text = (f"In the world fixed before any learning (`plausible`), no setting of Table I learns beyond chance: the best learner "
            f"({SETTINGS[best].label}) ends at {learners[best]:.1f} % against the random policy's "
            f"{avg['random']:.1f} % (train reading, 25 runs x 100 episodes; the paper: 38-59 %).")
    try:
        choice = json.loads((root / "learnability" / "choice.json").read_text())
    except FileNotFoundError:
        return text + " The learnability map is not complete in this checkout."
    points = {p["world"]: p for p in choice["points"]}
    w = choice["chosen_world"]
    if w:
        text += (f" Along the fingertip's drive, the paper's learner learns; the rule stated before Table I chose "
                 f"`{w}`, where the best setting reaches {points[w]['best']:.1f} % against the random policy's "
                 f"{points[w]['random']:.1f} % (map seed 100).")
        return text
    eligible = [p for p in points.values() if p["random"] < 20]
    top = max(eligible, key=lambda p: p["best"] / max(p["random"], 1e-9))
    text += (f" Along the fingertip's drive, the paper's literal learner (replay 1500, one update per step) beats the "
             f"random policy, but nowhere by the factor of two the rule asks (at best `{top['world']}`: "
             f"{top['best']:.1f} % against {top['random']:.1f} %, stage {top['stage']}), so the rule stated before "
             f"Table I chose no world with the paper's replay.")
    axis = choice.get("next_axis") or {}
    if axis.get("chosen_world"):
        ap = {p["world"]: p for p in axis["points"]}[axis["chosen_world"]]
        text += (f" On the next axis, a replay of 100,000 (a deviation from the paper), it would choose "
                 f"`{axis['chosen_world']}` ({ap['best']:.1f} % against {ap['random']:.1f} %; provisional).")
    return text


HELD = ("reproduced", "direction only")  # the verdicts the summary lists as reproducing
NOT_HELD = ("not reproduced", "inconclusive")  # and those it lists as not reproducing


def claim_verdicts(records: dict, last: int = 10) -> tuple[str, str]:
    """Table I's claims (train reading) judged once on ``records`` (name -> SettingRecords of one world), split by
    verdict: ``(held, not held)``, each as ``"C6 reproduced (All three ...: +6.7 [+3.1, +10.4], paper +6); ..."``
    (``""`` where none is); ``held`` has the verdicts in :data:`HELD`, ``not held`` those in :data:`NOT_HELD`."""
    from famula_lib.experiments.reading.claims import judge_claims
    from famula_lib.experiments.reading.tables import measure_scores

    judged = [j for j in judge_claims({n: measure_scores(r, "train") for n, r in records.items()}, last)
              if j.comparison is not None]

    def listed(verdicts: tuple[str, ...]) -> str:
        return "; ".join(f"{j.claim.id} {j.verdict} ({j.claim.text}: {j.comparison.text(1)}"
                         + (f", paper {j.claim.paper_difference:+.0f})" if j.claim.paper_difference is not None
                            else ")")
                         for j in judged if j.verdict in verdicts)

    return listed(HELD), listed(NOT_HELD)


def chosen_table_i_sentences(world: str, records: dict, protocol, total: int = 8) -> tuple[str, str]:
    """``(what reproduced, what did not)``: the reproducibility summary's sentences on Table I in the chosen world,
    from its finished records (name -> SettingRecords) of ``total`` settings: how many are in, their train-reading
    averages, and each judged claim under the heading its verdict belongs to."""
    complete = len(records) == total
    state = (f"Table I in `{world}` (profile full, {protocol.runs} runs x {protocol.episodes} episodes, seed 0): "
             + (f"all {total} settings recorded." if complete else
                f"{len(records)} of {total} settings recorded so far ({', '.join(records) or 'none'}); the claims "
                "that need a pending setting are judged once it is in."))
    held = failed = open_text = ""
    if records:
        from famula_lib.experiments.reading.tables import run_scores  # a run's score, as Table I and its claims take it

        state += (" Train reading: " + ", ".join(f"{n} {run_scores(r.scores).mean():.1f} %"
                                                 for n, r in records.items()) + ".")
        held, failed = claim_verdicts(records)
        judged = "" if complete else " judged so far"
        if held:
            state += f" Of its claims{judged}, these reproduce, fully or in direction (train reading): {held}."
        if failed:
            open_text = (f" In `{world}`, these of its claims{judged} do not reproduce, or are inconclusive (train "
                         f"reading): {failed}.")
    if not complete:
        open_text += (f" Which of Table I's {'other ' if held or failed else ''}claims hold in `{world}` is open "
                      "until its Table I is complete.")
    return state, open_text


def sensitivity_sentences(world: str, out: Path | None = None) -> tuple[str, str]:
    """``(what reproduced, what did not)`` under the replay of 100,000 in ``world`` (the sensitivity study's finished
    records, train reading): each judged claim under its verdict; the first says how many settings are in."""
    from famula_lib.experiments.reading.tables import run_scores
    from famula_lib.experiments.studies.chosen_world import sensitivity_records

    records, pending = sensitivity_records(world, out=out)
    study = f"the sensitivity study in `{world}` (a replay of 100,000 instead of the paper's 1500, a named deviation"
    if not records:
        return f" The claims under {study}) are pending.", ""
    total = len(records) + len(pending)
    state = (f" Under {study}; 8 runs x 100 episodes, seed 0; "
             + (f"all {total} learning settings" if not pending else f"{len(records)} of {total} learning settings so "
                f"far, {', '.join(pending)} pending") + "), train reading: "
             + ", ".join(f"{n} {run_scores(r.scores).mean():.1f} %" for n, r in records.items()) + "; greedy: "
             + ", ".join(f"{n} {run_scores(r.greedy_scores).mean():.1f} %" for n, r in records.items()) + ".")
    held, failed = claim_verdicts(records)
    judged = " judged so far" if pending else ""
    if held:
        state += f" There, these claims{judged} reproduce, fully or in direction (train reading): {held}."
    not_held = (f" Under the replay of 100,000, these claims{judged} do not reproduce, or are inconclusive (train "
                f"reading): {failed}." if failed else "")
    return state, not_held


def reproducibility_summary(out: Path | None = None) -> str:
    """The opening of ``paper_results.md``, in the form of ReScience / ML Reproducibility Challenge reports: scope,
    what reproduced and where, what did not, what was easy, what was hard. Its numbers are computed from the records."""
    import json

    from famula_lib.experiments.registry.settings import get_protocol, get_setting
    from famula_lib.experiments.runs.records import RESULTS_DIR, load_records, setting_dir

    root = out if out is not None else RESULTS_DIR
    try:
        choice = json.loads((root / "learnability" / "choice.json").read_text())
    except FileNotFoundError:
        choice = {}
    chosen = choice.get("chosen_world")
    refusal, open_text = "", (" Which claims of Table I hold in a world where the learner does learn is open until a "
                              "world is chosen and its Table I complete.")
    if chosen:
        protocol = get_protocol("full")
        done = [n for n in ("goal_tutoring_penalty", "goal", "goal_tutoring", "epsilon_greedy", "no_regularization",
                            "dropout", "l2", "random")
                if (setting_dir(get_setting(n, chosen), "full", out, chosen) / "meta.json").exists()]
        chosen_records = {n: load_records(get_setting(n, chosen), "full", out, world=chosen) for n in done}
        table_i_state, open_text = chosen_table_i_sentences(chosen, chosen_records, protocol)
        held, not_held = sensitivity_sentences(chosen, out)
        table_i_state, open_text = table_i_state + held, open_text + not_held
    elif choice:
        axis = choice.get("next_axis") or {}
        table_i_state = ("With the paper's replay of 1500 the rule chose no world, so Table I has been rerun nowhere "
                         "but `plausible`.")
        if axis.get("chosen_world"):
            table_i_state += (f" On the rule's next axis, a replay of 100,000 (a named deviation), it would choose "
                              f"`{axis['chosen_world']}` from stage-1 records; once stage 2 confirms it, Table I "
                              "runs there with that replay.")
    else:
        table_i_state = "No world has been chosen yet, so Table I has not been rerun anywhere but `plausible`."
    if choice and not chosen:
        refusal = (" Along the fingertip's drive, the paper's literal learner beats the random policy but nowhere by a "
                   "factor of two: " + choice.get("reason", "") + ".")
    lines = [
        "## Reproducibility summary", "",
        ("**Scope.** The claims of Section V (Table I and Figure 4: reward structure, exploration, regularisation) "
         "and the two of Section IV (ELU against ReLU, Double DQN against DQN), on a simulator rebuilt from Section "
         "II, with every constant the paper leaves open chosen and named."), "",
        "**The headline.** " + headline(out), "",
        ("**What reproduced, and where.** In `plausible`, the claims measured outside Table I (C2: ReLU units die "
         "more than ELU units; C3: plain DQN overestimates more than Double DQN), on networks that did not learn the "
         "task; Table I's claims there compare noise at the floor (their verdicts are below). " + table_i_state), "",
        ("**What did not.** In `plausible`, nothing of Table I: no setting learns beyond chance." + refusal
         + open_text), "",
        ("**What was easy.** The paper's model is fully specified where it matters to the learner: the network "
         "(Fig. 3), Double DQN (eq. 5), the replay size and batch, the exploration schedules; a batched "
         "implementation of 25 runs in lock-step agrees with a plain autograd one to float precision (tested)."), "",
        ("**What was hard.** The world: the paper gives no physical constant, and one of them -- how fast the "
         "fingertip explores relative to the clock -- decides whether the paper's learner learns at all. A first "
         "world, fixed by a guess before any learning, was one where nothing learns; the learnability map (below) "
         "shows the learner's score along that constant and a rule, written down before Table I is rerun, picks "
         "one world. With a replay of only the last 1500 steps the network keeps adapting within every episode, so "
         "the training score (the paper's reading) and a greedy evaluation of the network differ widely (both are "
         "shown everywhere). Compute: one update per environment step costs ~3x the first Table I's protocol."), "",
    ]
    if chosen:
        from famula_lib.experiments.studies.chosen_world import beside_table_i_summary
        from famula_lib.experiments.studies.score_reading import first_reading, reading_summary

        lines += ["**Beside Table I.** " + beside_table_i_summary(chosen, out=out), ""]
        reading = first_reading(chosen, out=out)
        if reading is not None:
            lines += [("**What the score measures.** " + reading_summary(reading) + " This changes what Table I "
                       "reports: the paper's training score is a property of learning inside the episode, and a "
                       "reader should not take it for the score of a policy (notebook 08)."), ""]
    return "\n".join(lines)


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
        out.append("In the train reading the best setting beats the random policy (its 95 % interval above the random "
                   "policy's mean) at " + ", ".join(learned) + ".")
    else:
        out.append("In the train reading the best setting beats the random policy nowhere on the map.")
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
    from famula_lib.experiments.reading.tables import compare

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


def records_provenance(out: Path | None = None) -> str:
    """Which code made each block of records: per results folder group, the git commits, the update path and the
    behaviour-fingerprint digests stored with its records (all of them current: ``provenance --check``)."""
    import json
    from collections import defaultdict

    from famula_lib.experiments.reading.tables import markdown_table
    from famula_lib.experiments.registry.settings import SCRATCH_PROFILES
    from famula_lib.experiments.runs.provenance import record_folders
    from famula_lib.experiments.runs.records import RESULTS_DIR

    root = out if out is not None else RESULTS_DIR
    groups: dict[tuple, list] = defaultdict(list)
    for folder in record_folders(root):
        if SCRATCH_PROFILES & set(folder.relative_to(root).parts[:2]):
            continue  # a reader's or the tests' smaller runs (git-ignored): not part of the committed reproduction
        rel = folder.relative_to(root)
        if "chunks" in rel.parts:
            continue  # a setting's finished chunks, committed before the rest of it has run: listed once merged
        meta = json.loads((folder / "meta.json").read_text())
        block = str(rel.parent)
        fp = meta.get("behaviour", {})
        world = meta.get("world", "plausible")
        digests = " ".join(f"{k.split(':')[0]} {fp[k]['digest']}" for k in (f"world:{world}", "learner", "trainer")
                           if k in fp)
        commit = meta.get("git_commit") or (f"source hash {meta['code_version']} (results/behaviour_migration.json)"
                                            if "code_version" in meta else "?")
        update = meta.get("update") or ("- (random policy)" if "random" in rel.name else "-")
        groups[(block, world, commit, update, digests)].append(rel.name)
    rows = [[f"`results/{b}/`", w, c, u, d, len(v)] for (b, w, c, u, d), v in sorted(groups.items())]
    return "\n".join(["## Provenance of the records", "",
                      ("Every block of records, the commit that made it, its update path and the behaviour "
                       "fingerprint stored with it (`python -m famula_lib.experiments.runs.provenance --check` checks them "
                       "all against the code; `tests/test_provenance.py` runs it)."), "",
                      markdown_table(["records", "world", "git commit", "update", "behaviour fingerprint",
                                      "settings"], rows), ""])
