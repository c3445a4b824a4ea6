"""The sections of ``paper_results.md`` that issue "answer" adds: Table I at the paper's scale (pre-registered;
:mod:`famula_lib.experiments.studies.paper_scale`), the memory axis, the peer given the same memory, and the world's choice
told with the bootstrap probability of each of its conditions. Every number is computed from committed records."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from famula_lib.experiments.paper.multiverse_report import multiverse_note
from famula_lib.experiments.reading import map_records
from famula_lib.experiments.reading.claims import EXTRA_CLAIMS_HEADER
from famula_lib.experiments.reading.learnability_rule import (
    MapPoint,
    NoLearnableWorld,
    choose_world,
    first_statement_choice,
    is_eligible,
    is_learnable,
)
from famula_lib.experiments.reading.map_records import map_record
from famula_lib.experiments.reading.relative import (
    PAPER_SCORE_AVG,
    PRIMARY_READING,
    RELATIVE_HEADER,
    RELATIVE_RULES_TEXT,
    c8_limited_area,
    c9_as_stated,
    peer_reading,
    relative_claim_verdict,
    relative_rows,
)
from famula_lib.experiments.reading.statistics import relative_compare
from famula_lib.experiments.reading.tables import MEASURES, TABLE_I_HEADER, markdown_table, run_scores, table_i_rows
from famula_lib.experiments.registry.learnability_plan import GOAL, MapTask
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY
from famula_lib.experiments.registry.spec import RunSpec, registered_spec
from famula_lib.experiments.runs.records import RecordError, load_records
from famula_lib.experiments.studies import memory_axis
from famula_lib.experiments.studies import paper_scale as ps
from famula_lib.experiments.studies.learnability import load_choice
from famula_lib.experiments.studies.sb3_baseline import load_sb3_records
from famula_lib.experiments.studies.score_reading import load_reading, reading_summary

__all__ = ["PAPER_SCALE_HEADING", "choice_markdown", "long_memory_peer", "memory_markdown", "paper_scale_markdown",
           "peer_markdown", "reward_pair_reading"]

PAPER_SCALE_HEADING = f"## Table I at replay {LONG_REPLAY:,} (a deviation from the paper's 1500)"
MEMORY_FIGURE = "memory_axis_drive_50mN.png"
FIGURE_4_SCALE = "figure_4_drive_50mN_replay100k.png"
SB3_REPLAY = LONG_REPLAY  # the peer with the same memory as Table I at the long replay


def paper_scale_markdown(out: Path | None = None, last: int = 10, figure_links: bool = True) -> list[str]:
    """Table I at the paper's scale: its status, Table I (both readings), the claims in the relative reading beside
    the absolute one (both readings), C8 and C9 as the paper states them, Figure 4 and the score reading."""
    records = ps.paper_scale_records(out)
    status = ps.scale_status(out)
    lines = [f"{PAPER_SCALE_HEADING} (`{ps.WORLD}`, 25 runs x 100 episodes, pre-registered)", "",
             (f"The paper's literal learner with one open choice changed, a replay of the last {LONG_REPLAY:,} transitions "
              "instead of 1500, at the full protocol (seed 0, both readings). Protocol and rules were committed "
              "before its records (`docs/preregistration.md`); runs 0-7 of each setting are the sensitivity "
              f"study's, adopted after a check that a run's records do not depend on its batch. Status: {status}."),
             ""]
    try:
        random = ps.random_records(out)
    except RecordError:
        random = None
    if not records:
        return lines + ["No setting has all 25 runs yet: the table appears here as each setting completes.", ""]
    table = dict(records)
    if random is not None:
        table["random"] = random
    lines += [markdown_table(TABLE_I_HEADER, table_i_rows(table, last)), ""]
    lines += ["**Which reading decides.** " + PRIMARY_READING, "", "The rules:", "", RELATIVE_RULES_TEXT, ""]
    for measure in MEASURES:
        lines += [f"### Claims at replay {LONG_REPLAY:,}, *{measure}* reading", "",
                  markdown_table(RELATIVE_HEADER, relative_rows(records, measure, last)), ""]
    extra = []
    if "epsilon_greedy" in records and BEST in records:
        extra.append(c8_limited_area(records["epsilon_greedy"], records[BEST]))
    if "no_regularization" in records and BEST in records:
        extra += c9_as_stated(records[BEST], records["no_regularization"], last)
    if extra:
        lines += ["### C8 and C9 as the paper states them", "",
                  markdown_table(EXTRA_CLAIMS_HEADER, [r.row() for r in extra]), ""]
    if BEST in records and figure_links:
        lines += [f"![Figure 4 at replay {LONG_REPLAY:,}](figures/{FIGURE_4_SCALE})", ""]
    lines += _score_reading_lines(out)
    return lines


def _score_reading_lines(out: Path | None) -> list[str]:
    data = load_reading(BEST, ps.PROFILE, ps.WORLD, out, ps.VARIANT)
    if data is None:
        return []
    return [f"### What the score measures at replay {LONG_REPLAY:,}", "", reading_summary(data), ""]


def memory_markdown(out: Path | None = None, last: int = 10, figure_links: bool = True) -> list[str]:
    """The memory axis: the best setting at five replay capacities, both readings, beside the random band."""
    rows = memory_axis.memory_rows(out, last)
    band = memory_axis.memory_random(out, last)

    def cell(v):
        return "-" if v is None else f"{v[0]:.1f} [{v[1]:.1f}, {v[2]:.1f}]"

    finding = memory_axis.memory_finding(rows)
    lines = ["## The memory axis: which replay do the paper's levels need?", "",
             *([f"**The answer.** {finding}", ""] if finding else []),
             (f"The best setting in `{ps.WORLD}` at replays of 1500 (the paper's \"last 1500 time-steps\") to "
              f"{LONG_REPLAY:,} transitions, {ps.get_protocol(ps.MEMORY_PROFILE).runs} runs x "
              f"{ps.get_protocol(ps.MEMORY_PROFILE).episodes} episodes on the map's seed {ps.MEMORY_SEED}; a "
              f"run's score is the mean of its last {last} episodes. "
              + ("" if band is None else f"The random policy there: {cell(band)} %.")), "",
             markdown_table(("replay", "train [95% CI]", "greedy [95% CI]"),
                            [[f"{r['replay']:,}", cell(r["train"]), cell(r["greedy"])] for r in rows]), ""]
    missing = [f"{r['replay']:,}" for r in rows if r["train"] is None]
    if missing:
        lines += [(f"Not yet run: replays of {', '.join(missing)} (`python -m famula_lib.experiments.studies.paper_scale "
                  "memory`)."), ""]
    if figure_links:
        lines += [f"![the memory axis](figures/{MEMORY_FIGURE})", ""]
    return lines + _memory_reading_lines(out)


def _memory_reading_lines(out: Path | None) -> list[str]:
    """The score reading (a)-(d) at the memory axis' two read capacities (:data:`~famula_lib.experiments.studies.
    paper_scale.MEMORY_READ_AT`), where it has been played; the command where it has not. The capacity is read from
    the played record's own spec (``meta.json``), and from the spec planned for it where it has not run."""
    lines = []
    for variant in ps.MEMORY_READ_AT:
        planned = registered_spec(BEST, ps.MEMORY_PROFILE, ps.WORLD, ps.MEMORY_SEED, variant)
        try:
            replay = load_records(planned, out=out).spec.dqn.replay_capacity
        except RecordError:
            replay = planned.dqn.replay_capacity
        data = load_reading(BEST, ps.MEMORY_PROFILE, ps.WORLD, out, variant)
        lines += [f"**Frozen or learning, with a replay of {replay:,}.** " + (
            reading_summary(data) if data is not None else
            (f"Not played yet (`python -m famula_lib.experiments.studies.score_reading --profile "
             f"{ps.MEMORY_PROFILE} --seed {ps.MEMORY_SEED} --variant {variant} --compile`).")), ""]
    return lines


def long_memory_peer(out: Path | None = None, last: int = 10) -> dict | None:
    """SB3's DQN with the same memory as Table I at the paper's scale beside our epsilon-greedy setting there and the
    random policy, one score per run each (``peer``, ``ours``, ``random``, each ``None`` where its record is missing;
    ``runs`` and ``replay``: SB3's, from its record's spec); ``None`` where SB3's record is missing. Read by
    :func:`~famula_lib.experiments.reading.relative.peer_reading` where it is shown."""
    found = load_sb3_records(ps.WORLD, out, replay=SB3_REPLAY)
    if found is None:
        return None
    arrays, meta = found
    spec = RunSpec.from_json(meta["spec"])  # the record's own runs and memory, not the registry's
    peer = {"peer": run_scores(arrays["scores"], last), "runs": spec.protocol.runs,
            "replay": spec.dqn.replay_capacity, "ours": None, "random": None}
    records = ps.paper_scale_records(out)
    try:
        peer["random"] = run_scores(ps.random_records(out).scores, last)
    except RecordError:
        return peer
    if "epsilon_greedy" not in records:
        return peer
    peer["ours"] = run_scores(records["epsilon_greedy"].scores, last)
    return peer


def peer_markdown(out: Path | None = None, last: int = 10) -> list[str]:
    """SB3's DQN with the same memory as Table I at the paper's scale, read by the pre-registered sentence rule
    beside our epsilon-greedy setting there and the random policy; nothing where it has not run."""
    found = long_memory_peer(out, last)
    lines = [f"### The peer with the same memory (SB3's DQN, `buffer_size={SB3_REPLAY}`)", ""]
    if found is None:
        return lines + [("Not run yet (`python -m famula_lib.experiments.studies.sb3_baseline --world drive_50mN --replay "
                        f"{LONG_REPLAY}`)."), ""]
    if found["random"] is None:
        return lines + ["The random policy's record is missing.", ""]
    if found["ours"] is None:
        return lines + [(f"SB3 ({found['runs']} runs): {np.mean(found['peer']):.1f} % (train reading); our "
                         "epsilon-greedy setting at the same replay is not complete yet."), ""]
    _, sentence = peer_reading(found["peer"], found["ours"], found["random"],
                               f"SB3's DQN ({found['runs']} runs, replay {found['replay']:,})",
                               f"our epsilon-greedy setting (25 runs, replay {LONG_REPLAY:,})")
    return lines + [(f"Train reading: SB3 {np.mean(found['peer']):.1f} %, ours {np.mean(found['ours']):.1f} %, random "
                    f"{np.mean(found['random']):.1f} %. {sentence}"), ""]


# --------------------------------------------------------------------------------------------------- the choice
def reward_pair_reading(world: str, beside: str, out: Path | None = None) -> str:
    """What the map's own records say of Table I in ``world`` (a world Table I has not run in), beside ``beside``:
    the two settings the map trained long there (goal-derived reward alone and the best setting; map_long, replay
    1500, the map's seed), read as claim C4's relative effect with its 95 % interval and the rule of the relative
    reading. Marked as a reading, not a pre-registered verdict; empty where the records are missing."""
    def pair(w):
        goal, best = (run_scores(map_record(MapTask(w, s, "map_long"), out).scores) for s in (GOAL, BEST))
        return relative_compare(goal, best), goal, best

    try:
        (rel, goal, best), (rel_b, _, _) = pair(world), pair(beside)
    except RecordError:
        return ""
    paper = PAPER_SCORE_AVG[GOAL] / PAPER_SCORE_AVG[BEST] - 1
    return (f"Of Table I's settings the map trained two long in `{world}` (replay 1500, {goal.size} runs x 100 "
            f"episodes, the map's seed): goal-derived reward alone {goal.mean():.1f} % against all three rewards "
            f"{best.mean():.1f} %, C4's relative effect {rel.percent()} against the paper's {paper:+.0%} "
            f"({relative_claim_verdict(rel, paper)} by the relative rule; in `{beside}`'s map records the same pair "
            f"reads {rel_b.percent()}). A reading of the map's records, not a pre-registered verdict: Table I's "
            "verdicts are those of the world where it ran.")


def choice_markdown(out: Path | None = None) -> list[str]:
    """The choice, honestly told: each condition's bootstrap probability at each point (on the records as they are
    now), the world the rule chose (its final decision in ``choice.json``, on which Table I ran, with the points it
    read then), what the same rule reads in the records now where they were regenerated after the decision, and what
    the rule as first stated would have picked."""
    heading = ["### The choice, and how sure the records make it", ""]
    stored = load_choice(out)
    chosen = stored.get("chosen_world") if stored.get("final") else None
    if chosen is None:
        return heading + [("The learnability rule has not made a final choice yet "
                          "(`results/learnability/choice.json`)."), ""]
    rows = map_records.condition_probabilities(out)
    try:
        now = choose_world([MapPoint(r["world"], r["random"], r["best"], r["stage"]) for r in rows])
    except NoLearnableWorld:
        now = None
    first = first_statement_choice(rows)
    table = markdown_table(
        ("point", "random", "best (stage)", "random < 20 %", "P(random < 20 %)", "best > 2x random",
         "P(best > 2x random)"),
        [[r["world"], f"{r['random']:.1f}", f"{r['best']:.1f} ({r['stage']})", "yes" if r["eligible"] else "no",
          f"{r['p_random_below']:.2f}", "yes" if r["learnable"] else "no", f"{r['p_best_above_2x']:.2f}"]
         for r in rows])

    def passing(worlds: list[str], only: str, some: str, none: str) -> str:
        names = ", ".join(f"`{w}`" for w in worlds)
        return (names + only) if len(worlds) == 1 else (names + some) if worlds else none

    then = [p["world"] for p in stored["points"] if is_eligible(p["random"]) and is_learnable(p["random"], p["best"])]
    now_passing = [r["world"] for r in rows if r["eligible"] and r["learnable"]]
    decided = (f"The rule chose `{chosen}` (commit {stored['git_commit']}, {stored['decided']}), and Table I ran "
               "there: among the points whose random policy scored below 20 % in the records it read, "
               + passing(then, " was the only one whose best setting scored above twice its random policy",
                         " passed both conditions", "none passed both conditions") + ".")
    probabilities = ", ".join(f"{r['p_best_above_2x']:.2f} at {r['world']}" for r in rows if r["eligible"])
    if now == chosen:
        reread = ""
    else:
        again = stored.get("reread") or {}
        since = f" ({again['why']})" if again.get("why") else ""
        reread = (f" In the records as they are now{since}, "
                  + passing(now_passing, " alone passes both conditions", " pass both conditions",
                            "none passes both conditions") + ", "
                  + (f"and the same rule picks `{now}`; Table I stays in `{chosen}`, where it ran, and has not been "
                     f"run in `{now}`{multiverse_note(now, out)}." if now else
                     f"and the same rule would refuse; Table I stays in `{chosen}`."))
        extra = reward_pair_reading(now, chosen, out) if now else ""
        reread += f" {extra}" if extra else ""
        before = {p["world"]: p["p_best_above_2x"] for p in (stored.get("conditions") or {}).get("points", [])}
        if before:
            probabilities += (" (in the records of the decision: " + ", ".join(
                f"{before[r['world']]:.2f} at {r['world']}" for r in rows if r["eligible"] and r["world"] in before)
                + ")")
    decisive = [r for r in rows if r["eligible"] and r["world"] != chosen]
    why_kept = (f" Table I stays in `{chosen}`, where it ran: the code that chose applied both conditions from the "
                "first" + (", and nothing found since is a reason to choose again." if now == chosen else ".")
                if first != chosen else "")
    return heading + [
        (f"{decided}{reread} The second condition decides the choice, and the records do not settle it. The "
         f"bootstrap probability (resampling runs) that it holds is {probabilities}. The rule was first stated "
         "without that condition for each point: until 5ffaad0 `paper_results.md`, and `choose_world`'s docstring "
         "at 0571067, made 2x random only a reason to refuse every world. As stated then, on the records as they are "
         f"now, it picks `{first}`, the eligible point closest to 59 %.{why_kept}"), "",
        table, "",
        (f"The other eligible points: {', '.join(r['world'] for r in decisive)}." if decisive else ""), ""]
