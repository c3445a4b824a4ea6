"""The reproducibility summary that opens ``paper_results.md``: the headline, what reproduced and where, what did not
(Table I's claims in the chosen world and under the replay of 100,000, split by verdict), and what runs beside
Table I (SB3's DQN, the search: :mod:`~famula_lib.experiments.paper.peer_summary`), each sentence computed from the
records.
"""

from __future__ import annotations

from pathlib import Path

from famula_lib.experiments.paper.answer import (
    BEST,
    answer_cells,
    beyond_sentences,
    moved_reread,
    pick_phrase,
    setting_level,
)
from famula_lib.experiments.paper.multiverse_report import multiverse_note, multiverse_paragraph, points_with_records
from famula_lib.experiments.paper.peer_summary import beside_table_i_summary
from famula_lib.experiments.reading.claims import judge_claims
from famula_lib.experiments.reading.learnability_rule import train_reading
from famula_lib.experiments.reading.tables import measure_scores, run_scores
from famula_lib.experiments.registry.settings import LONG_REPLAY, SETTINGS, get_protocol, get_setting
from famula_lib.experiments.runs.records import RecordError, load_records, setting_dir
from famula_lib.experiments.studies import learnability, paper_scale
from famula_lib.experiments.studies.learnability import chosen_world, load_choice
from famula_lib.experiments.studies.score_reading import first_reading, reading_summary

__all__ = [
    "HELD",
    "NOT_HELD",
    "chosen_table_i_sentences",
    "claim_verdicts",
    "findings",
    "headline",
    "reproducibility_summary",
    "reread_sentence",
    "sensitivity_sentences",
    "table_i_verdicts",
    "verdict_sentence",
]


def headline(out: Path | None = None) -> str:
    """The artifact's headline in two sentences, computed from the committed records: the first Table I's world
    (``plausible``, profile ``full``) and, where the map is complete, the world its rule chose."""
    try:
        avg = {n: float(train_reading(load_records(n, "full", out).scores).mean()) for n in SETTINGS}
    except RecordError as error:
        return f"The first Table I is not in this checkout ({error})."
    learners = {n: v for n, v in avg.items() if SETTINGS[n].learner}
    best = max(learners, key=learners.get)
    text = (f"In the world fixed before any learning (`plausible`), no setting of Table I learns beyond chance: the best learner "
            f"({SETTINGS[best].label}) ends at {learners[best]:.1f} % against the random policy's "
            f"{avg['random']:.1f} % (train reading, 25 runs x 100 episodes; the paper: 38-59 %).")
    choice = load_choice(out)
    if not choice:
        return text + " The learnability map is not complete in this checkout."
    points = {p["world"]: p for p in choice["points"]}
    w = choice["chosen_world"]
    if w:
        text += (f" Along the fingertip's drive, the paper's learner learns; the rule stated before Table I chose "
                 f"`{w}`, where the paper's best configuration reaches {points[w]['best']:.1f} % against the random policy's "
                 f"{points[w]['random']:.1f} % (map seed 100).")
        return text + reread_sentence(choice)
    eligible = [p for p in points.values() if p["random"] < 20]
    top = max(eligible, key=lambda p: p["best"] / max(p["random"], 1e-9))
    text += (f" Along the fingertip's drive, the paper's literal learner (replay 1500, one update per step) beats the "
             f"random policy, but nowhere by the factor of two the rule asks (at best `{top['world']}`: "
             f"{top['best']:.1f} % against {top['random']:.1f} %, stage {top['stage']}), so the rule stated before "
             f"Table I chose no world with the paper's replay.")
    axis = choice.get("next_axis") or {}
    if axis.get("chosen_world"):
        ap = {p["world"]: p for p in axis["points"]}[axis["chosen_world"]]
        text += (f" On the next axis, a replay of {LONG_REPLAY:,} (a deviation from the paper), it would choose "
                 f"`{axis['chosen_world']}` ({ap['best']:.1f} % against {ap['random']:.1f} %; provisional).")
    return text


def reread_sentence(choice: dict) -> str:
    """Where the re-read picks another world (:func:`moved_reread`): that, as a sentence beginning with a space;
    else ""."""
    moved = moved_reread(choice)
    if moved is None:
        return ""
    decided, again, now = moved
    return (f" Read again on records regenerated since ({again['git_commit']}: {again['why']}), the same "
            + (f"rule {pick_phrase(again, now)}; Table I has not been run there"
               f"{multiverse_note(again['chosen_world'])}." if now else
               f"rule would refuse; Table I stays in `{decided}`, where it ran."))


HELD = ("reproduced", "direction only")  # the verdicts the summary lists as reproducing
NOT_HELD = ("not reproduced", "inconclusive")  # and those it lists as not reproducing


def claim_verdicts(records: dict, last: int = 10) -> tuple[str, str]:
    """Table I's claims (train reading) judged once on ``records`` (name -> SettingRecords of one world), split by
    verdict: ``(held, not held)``, each as ``"C6 reproduced (All three ...: +6.7 [+3.1, +10.4], paper +6); ..."``
    (``""`` where none is); ``held`` has the verdicts in :data:`HELD`, ``not held`` those in :data:`NOT_HELD`."""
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
    records, pending = learnability.sensitivity_records(world, out=out)
    study = f"the sensitivity study in `{world}` (a replay of {LONG_REPLAY:,} instead of the paper's 1500, a named deviation"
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
    not_held = (f" Under the replay of {LONG_REPLAY:,}, these claims{judged} do not reproduce, or are inconclusive (train "
                f"reading): {failed}." if failed else "")
    return state, not_held


def verdict_sentence(prefix: str, cells: dict[str, str]) -> str:
    """``prefix`` and the claims of the answer's cells (``"<effect>: <verdict>"``) grouped by verdict: one source
    for the answer screen, this summary and notebook 08's findings."""
    groups: dict[str, list[str]] = {}
    for cid, cell in cells.items():
        groups.setdefault(cell.rsplit(": ", 1)[-1], []).append(cid)
    return prefix + ", the claims read: " + "; ".join(f"{v}: {', '.join(ids)}" for v, ids in groups.items()) + "."


def _table_i_records(chosen: str, out: Path | None) -> tuple[dict, dict]:
    """The two 25-run tables of the answer: the paper's literal learner in ``chosen`` and the paper-scale one
    (replay 100,000), each as setting name -> records of what is recorded."""
    done = [n for n in ("goal_tutoring_penalty", "goal", "goal_tutoring", "epsilon_greedy", "no_regularization",
                        "dropout", "l2", "random")
            if (setting_dir(get_setting(n, chosen), "full", out, chosen) / "meta.json").exists()]
    literal = {n: load_records(get_setting(n, chosen), "full", out, world=chosen) for n in done}
    return literal, paper_scale.paper_scale_records(out)


def table_i_verdicts(chosen: str, out: Path | None = None, last: int = 10) -> tuple[str, str, dict, dict]:
    """``(literal sentence, paper-scale sentence, literal records, paper-scale records)``: each table's claims
    grouped by the verdict of the answer screen's cells (:func:`verdict_sentence` of
    :func:`~famula_lib.experiments.paper.answer.answer_cells`), the one source that the answer screen, this summary
    and notebook 08's findings read."""
    literal, scale = _table_i_records(chosen, out)
    runs = get_protocol("full")
    return (verdict_sentence(f"With the paper's literal learner in `{chosen}` ({runs.runs} runs x {runs.episodes} "
                             "episodes, seed 0)", answer_cells(literal, "pending", last)),
            verdict_sentence(f"With a replay of {LONG_REPLAY:,} (a deviation from the paper's 1500; the same protocol, "
                             "pre-registered)", answer_cells(scale, "pending", last)),
            literal, scale)


def findings(out: Path | None = None, last: int = 10) -> str:
    """Notebook 08's "what we found": three short bullets, the levels and the claims' verdicts of the answer screen
    (the same cells, grouped by :func:`table_i_verdicts`), so the notebook, the README and this summary cannot
    disagree."""
    chosen = chosen_world(out)
    if chosen is None:
        return "- The learnability rule has not chosen a world yet, so Table I has been run only in the first world."
    lit_text, big_text, literal, scale = table_i_verdicts(chosen, out, last)

    def level(records, measure):
        value = setting_level(records, BEST, measure, last)
        return "pending" if value is None else f"{value:.1f} %"

    rnd = setting_level(literal, "random", "train", last)
    against = "the paper's 59 %" + ("" if rnd is None else f", the random policy's {rnd:.1f} %")
    train, greedy = setting_level(scale, BEST, "train", last), setting_level(scale, BEST, "greedy", last)
    reading = ("" if train is None or greedy is None else
               "; the training score measures learning within the episode more than a policy the network holds"
               if greedy < 0.5 * train else "; most of the training score is a policy the network holds")
    return "\n".join([
        (f"- **The paper's learner** (memory of the last 1500 steps): the best configuration ends at "
         f"{level(literal, 'train')} ({against}). {lit_text}"),
        f"- **A memory of {LONG_REPLAY:,} steps**: {level(scale, 'train')}. {big_text}",
        (f"- **Learning off** (greedy play of the same best networks): {level(scale, 'greedy')} with the long "
         f"memory, {level(literal, 'greedy')} with the paper's{reading}."),
    ])


def _multiverse(out: Path | None) -> str:
    return multiverse_paragraph(points_with_records(out))


def reproducibility_summary(out: Path | None = None) -> str:
    """The opening of ``paper_results.md``, in the form of ReScience / ML Reproducibility Challenge reports: scope,
    what reproduced and where, what did not, what was easy, what was hard. Its numbers are computed from the records."""
    choice = load_choice(out)
    chosen = choice.get("chosen_world")
    refusal, open_text = "", (" Which claims of Table I hold in a world where the learner does learn is open until a "
                              "world is chosen and its Table I complete.")
    if chosen:
        table_i_state = " ".join(table_i_verdicts(chosen, out)[:2])
        open_text = (" The claims' verdicts are those of the answer screen above (the relative reading, primary, "
                     "by the rules committed before the records), read again across the worlds in \"Is it our "
                     "world?\".")
    elif choice:
        axis = choice.get("next_axis") or {}
        table_i_state = ("With the paper's replay of 1500 the rule chose no world, so Table I has been rerun nowhere "
                         "but `plausible`.")
        if axis.get("chosen_world"):
            table_i_state += (f" On the rule's next axis, a replay of {LONG_REPLAY:,} (a named deviation), it would choose "
                              f"`{axis['chosen_world']}` from stage-1 records; once stage 2 confirms it, Table I "
                              "runs there with that replay.")
    else:
        table_i_state = "No world has been chosen yet, so Table I has not been rerun anywhere but `plausible`."
    if choice and not chosen:
        refusal = (" Along the fingertip's drive, the paper's literal learner beats the random policy but nowhere by a "
                   "factor of two: " + choice.get("reason", "") + ".")
    lines = [
        "## Reproducibility summary", "",
        "**The answer across the multiverse.** " + _multiverse(out), "",
        ("**Scope.** The claims of Section V (Table I and Figure 4: reward structure, exploration, regularisation) "
         "and the two of Section IV (ELU against ReLU, Double DQN against DQN), on a simulator rebuilt from Section "
         "II, with every constant the paper leaves open chosen and named."), "",
        "**Whose answer it is.** " + beyond_sentences(out, multiverse=False), "",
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
        lines += ["**Beside Table I.** " + beside_table_i_summary(chosen, out=out), ""]
        reading = first_reading(chosen, out=out)
        if reading is not None:
            lines += [("**What the score measures.** " + reading_summary(reading) + " This changes what Table I "
                       "reports: the paper's training score is a property of learning inside the episode, and a "
                       "reader should not take it for the score of a policy (notebook 04)."), ""]
    return "\n".join(lines)
