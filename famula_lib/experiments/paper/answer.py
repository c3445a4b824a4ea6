"""The answer first (issue "answer", item 6): one screen that opens ``paper_results.md``, the README, notebook 00 and
the site's index -- three plain sentences and one table, a row per claim (C2-C11): the paper's number, ours with
the paper's literal learner in the chosen world, ours at the paper's scale, each with its verdict. Everything is
computed from the committed records; a setting not yet recorded reads *pending*.

The verdicts are the pre-registered relative reading (:mod:`famula_lib.experiments.reading.relative`), train reading (the
paper's). The literal learner's records existed before those rules were written (they were stated for the table at
the paper's scale); the absolute reading of the same records, under the rules that preceded them, is in the sections
below the answer.
"""

from __future__ import annotations

import argparse
import json
import re
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from famula_lib.experiments.paper.multiverse_report import (
    multiverse_answer,
    multiverse_note,
    multiverse_paragraph,
    points_with_records,
)
from famula_lib.experiments.paper.transfer_report import transfer_answer, transfer_cell
from famula_lib.experiments.paper.trust_report import trust_answer, trust_records
from famula_lib.experiments.reading.claims import TABLE_CLAIMS, c2_dead_units, c3_overestimation
from famula_lib.experiments.reading.relative import (
    C10B_CONFIDENCE,
    c8_limited_area,
    c9_as_stated,
    c10b_relative_verdict,
    paper_relative_effect,
    relative_claim_verdict,
    relative_compare,
)
from famula_lib.experiments.reading.tables import markdown_table, measure_scores, run_scores
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY
from famula_lib.experiments.studies import learning_networks, paper_scale
from famula_lib.experiments.studies.learnability import chosen_world_records, load_choice
from famula_lib.paths import REPO_ROOT

__all__ = [
    "ANSWER_END",
    "ANSWER_HEADER",
    "ANSWER_START",
    "CLAIM_NAMES",
    "answer_cells",
    "answer_markdown",
    "answer_rows",
    "answer_screen",
    "answer_sentences",
    "main",
    "moved_reread",
    "pick_phrase",
    "reread_clause",
    "setting_level",
    "with_answer",
    "world_note",
    "world_paragraph",
    "write_answer",
]

RESULTS_DIR = REPO_ROOT / "results"

CLAIM_NAMES: dict[str, tuple[str, str]] = {  # id -> (the claim in a few words, the paper's number)
    "C2": ("ELU, not ReLU: ReLU units die in training", "up to 1/4 of the units"),
    "C3": ("Double DQN limits DQN's overestimation", "direction"),
    "C4": ("goal-derived reward alone is insufficient", "38 vs 59: -36 %"),
    "C5": ("tutoring improves on goal-derived alone", "53 vs 38: +39 %"),
    "C6": ("all three rewards give the best average", "59 vs 53: +11 %"),
    "C7": ("Boltzmann clearly beats epsilon-greedy", "59 vs 39: +51 %"),
    "C8": ("epsilon-greedy explores a limited area", "seen, no number (ours: >= 10 % less area)"),
    "C9": ("L1 sharpens Q-values near the hands", "seen, no number"),
    "C10a": ("L1 beats no regularisation", "59 vs 53: +11 %"),
    "C10b": ("L2 is minimally worse than L1", "no number (ours: within +-10 %)"),
    "C11": ("dropout lowers performance drastically", "5 vs 59: -92 %"),
}
ANSWER_HEADER = ("claim", "the paper", "ours: the paper's learner, `drive_50mN`",
                 f"ours: replay {LONG_REPLAY:,} (a deviation from the paper's 1500)")
ANSWER_START = "<!-- answer: generated from the records; do not edit -->"
ANSWER_END = "<!-- /answer -->"


def answer_cells(records: Mapping[str, object], pending: str | None = None, last: int = 10) -> dict[str, str]:
    """Per claim C4-C11, ``"<effect [95 % CI]>: <verdict>"`` in the relative reading (train) from ``records``
    (setting name -> records); a claim whose settings are missing reads ``pending`` (or ``not run``)."""
    missing = pending or "not run"
    scores = {n: run_scores(measure_scores(r, "train"), last) for n, r in records.items()}
    cells = {}
    for c in TABLE_CLAIMS:
        if c.a not in scores or c.b not in scores:
            cells[c.id] = missing
        elif c.kind == "minimally_worse":
            rel = relative_compare(scores[c.a], scores[c.b], confidence=C10B_CONFIDENCE)
            cells[c.id] = f"{rel.percent()} (90 %): {c10b_relative_verdict(rel)}"
        else:
            rel = relative_compare(scores[c.a], scores[c.b])
            cells[c.id] = f"{rel.percent()}: {relative_claim_verdict(rel, paper_relative_effect(c))}"
    if "epsilon_greedy" in records and BEST in records:
        r = c8_limited_area(records["epsilon_greedy"], records[BEST])
        cells["C8"] = f"area {r.comparisons['relative'].percent()}: {r.verdict}"
    else:
        cells["C8"] = missing
    if "no_regularization" in records and BEST in records:
        r = c9_as_stated(records[BEST], records["no_regularization"], last)[0]
        cells["C9"] = f"entropy {r.comparisons['near'].text(2)}: {r.verdict}"
    else:
        cells["C9"] = missing
    return cells


def _q_network_cells(path: Path, out: Path | None = None) -> dict[str, tuple[str, str]]:
    """C2 and C3 (train reading), per column: notebook 03's summary (the first world, where nothing learned) for the
    paper's learner; the networks that learn (``learning_networks.json``: the best setting in ``drive_50mN`` at replay
    100,000 and its twins, issue "robust", item 4) for the long memory, pending while that is not there."""
    first = {"C2": "not run", "C3": "not run"}
    if path.exists():
        summary = json.loads(path.read_text())
        first = {"C2": f"first world: {c2_dead_units(summary).verdict}",
                 "C3": f"first world: {c3_overestimation(summary, 'train').verdict}"}
    learning = learning_networks.load_reading(out)
    if learning is None:
        long = {c: "pending (networks that learn: `python -m famula_lib plan multiverse`)" for c in ("C2", "C3")}
    else:
        where = f"`{learning['world']}`, {learning['runs']} runs"
        long = {"C2": f"{where}: {learning['verdict_c2']} (up to 1/4: {learning['verdict_c2_quarter']})",
                "C3": f"{where}: {learning['verdict_c3']}"}
    return {c: (first[c], long[c]) for c in ("C2", "C3")}


def answer_rows(literal: Mapping[str, object], scale: Mapping[str, object], scale_pending: str,
                q_network: Path | None = None, last: int = 10, out: Path | None = None) -> list[list[str]]:
    """The answer table's rows (:data:`ANSWER_HEADER`), C2-C11 in order; ``out``: the results folder of the
    networks that learn (C2 and C3 at the long memory)."""
    q = _q_network_cells(q_network if q_network is not None else RESULTS_DIR / "full" / "q_network.json", out)
    lit, big = answer_cells(literal, None, last), answer_cells(scale, scale_pending, last)
    rows = []
    for cid, (text, paper) in CLAIM_NAMES.items():
        if cid in q:
            rows.append([f"{cid} {text}", paper, *q[cid]])
        else:
            rows.append([f"{cid} {text}", paper, lit[cid], big[cid]])
    return rows


def setting_level(records: Mapping[str, object], name: str, measure: str, last: int) -> float | None:
    if name not in records:
        return None
    return float(np.mean(run_scores(measure_scores(records[name], measure), last)))


def _count(cells: Mapping[str, str]) -> tuple[int, int]:
    judged = [v for k, v in cells.items() if k not in ("C2", "C3") and ":" in v]
    return sum(v.endswith(": reproduced") for v in judged), len(judged)


def answer_sentences(literal: Mapping[str, object], scale: Mapping[str, object], random_level: float | None,
                     scale_status: str, last: int = 10, world_clause: str = "") -> str:
    """The screen's three plain sentences (issue "course", item 5), every number from the records: what the paper's
    learner scores against the paper and the random policy; what a longer memory changes (and what is left of it
    with learning off); how many of the claims judged hold. ``world_clause``: what the world's choice says, in
    brackets after "the simulated world we chose" (:func:`reread_clause`; issue "robust", item 5)."""
    lit_cells, big_cells = answer_cells(literal, None, last), answer_cells(scale, "pending", last)
    rnd = "" if random_level is None else f" and {random_level:.1f} % for a fingertip that moves at random"
    parts = []
    best = setting_level(literal, BEST, "train", last)
    if best is not None:
        parts.append(f"Trained as the paper describes it, in the simulated world we chose{world_clause}, the learner "
                     f"keeps a clock hand moving {best:.1f} % of the time by the end of its training, against 59 % in "
                     f"the paper{rnd}.")
    best_big = setting_level(scale, BEST, "train", last)
    greedy = setting_level(scale, BEST, "greedy", last)
    if best_big is None:
        parts.append(f"With a longer memory of what it has seen (the last {LONG_REPLAY:,} steps instead of the paper's "
                     f"1,500) the runs are still being recorded ({scale_status}).")
    else:
        held = ("" if greedy is None else
                f", but mostly while it keeps learning: with learning switched off the same networks score "
                f"{greedy:.1f} %")
        parts.append(f"With a longer memory of what it has seen (the last {LONG_REPLAY:,} steps instead of the paper's "
                     f"1,500) it reaches {best_big:.1f} %{held}.")
    n, m = _count(lit_cells)
    n_big, m_big = _count(big_cells)
    longer = (f"{n_big} of {m_big} with the longer one" if m_big else
              "the longer one's are judged once its runs are in")
    parts.append(f"Of the paper's claims that these runs can test, {n} of {m} hold with the paper's memory and "
                 f"{longer}; the table gives each.")
    return " ".join(parts[:3])


def _reread(choice: dict) -> tuple[str, str, str] | None:
    """``(decided world, re-read's pick, "P(best > 2 x random) = p" or "")`` where the rule, read again, picks
    another world (:func:`moved_reread` of ``choice.json``'s contents); else None."""
    moved = moved_reread(choice)
    if moved is None or not moved[1].get("chosen_world"):
        return None
    decided, again, _ = moved
    p = {q["world"]: q for q in again.get("conditions", {}).get("points", [])}.get(again["chosen_world"], {})
    prob = p.get("p_best_above_2x")
    return decided, again["chosen_world"], "" if prob is None else f"P(best > 2 x random) = {prob:.2f}"


def reread_clause(out: Path | None = None) -> str:
    """The same, as the answer's first sentence carries it: " (`decided`; read again on records regenerated since,
    the rule that chose it picks `pick`: P(...) = p)", or " (`decided`)" where the re-read agrees or there is none."""
    choice = load_choice(out)
    moved = _reread(choice)
    if moved is None:
        return f" (`{choice['chosen_world']}`)" if choice.get("final") and choice.get("chosen_world") else ""
    decided, pick, prob = moved
    return (f" (`{decided}`; read again on records regenerated since, the rule that chose it picks `{pick}`"
            + (f": {prob}" if prob else "") + ")")


def world_paragraph(out: Path | None = None) -> str:
    """The answer screen's second paragraph (issue "robust", items 5-6): the verdicts across the multiverse (which
    name what is still pending), then the same read at each memory apart (not pre-registered; decides nothing)."""
    return f"**Is it our world?** {multiverse_paragraph(points_with_records(out))}"


def beyond_sentences(out: Path | None = None, last: int = 10, multiverse: bool = True) -> str:
    """Whose answer it is (the reproducibility summary's paragraph, below the answer screen): our code's (issue "trust": the equivalence
    verdict and the ladder, where recorded), our world's (the multiverse's reading, which names what is pending; the
    re-read of the world's choice is the answer screen's first sentence, :func:`reread_clause`) and the paper's own
    next step (setting the clock, where recorded). ``multiverse=False`` leaves the multiverse's reading out (the
    summary gives it a paragraph of its own)."""
    parts = []
    trust = trust_answer(trust_records(out, last))
    parts.append(trust if trust else "Whether the gap to the paper is our code's is being recorded (issue \"trust\").")
    if multiverse:
        parts.append(multiverse_answer(points_with_records(out)))
    beyond = transfer_answer("minute", out)
    if beyond:
        parts.append(beyond)
    return " ".join(parts)


def answer_markdown(literal: Mapping[str, object], scale: Mapping[str, object], random_level: float | None,
                    scale_status: str, scale_pending: str = "pending", q_network: Path | None = None,
                    last: int = 10, world: str = "", beyond: str = "",
                    extra_rows: Sequence[Sequence[str]] = (), world_answer: str = "", out: Path | None = None,
                    world_clause: str = "") -> str:
    """The whole screen, between :data:`ANSWER_START` and :data:`ANSWER_END` (so it can be replaced in place);
    ``world``: what the choice of the world says beside it (:func:`world_note`), after the table's note;
    ``world_answer``: the paragraph between the sentences and the table (:func:`world_paragraph`); ``out``: the
    results folder of the networks that learn; ``world_clause``: the first sentence's (:func:`reread_clause`)."""
    table = markdown_table(ANSWER_HEADER, [*answer_rows(literal, scale, scale_pending, q_network, last, out),
                                           *map(list, extra_rows)])
    note = ("Cells: the effect as a fraction of the baseline setting's level (A / B - 1) with its 95 % bootstrap "
            f"interval, train reading, then the verdict by the rules committed before the replay-{LONG_REPLAY:,} "
            "records (`docs/preregistration.md`). C2 and C3: with the paper's learner, notebook 03's first world, where "
            f"nothing learned; at replay {LONG_REPLAY:,}, the networks that learn (the paper's best configuration and "
            "its ReLU and eq. 4 twins). "
            "The paper's learner: 25 runs x 100 episodes, seed 0; its records existed before these rules."
            + (" " + world if world else ""))
    sentences = answer_sentences(literal, scale, random_level, scale_status, last, world_clause)
    return "\n".join([ANSWER_START, "", sentences, "",
                      *([world_answer, ""] if world_answer else []), table, "", note, "",
                      *([beyond, ""] if beyond else []), ANSWER_END])


def moved_reread(choice: dict) -> tuple[str, dict, dict | None] | None:
    """Where ``choice.json``'s re-read (the rule applied again to records regenerated after its final decision)
    picks another world than the decision: ``(decided world, the re-read, its pick's point or None where it
    refuses)``; else None (no final decision, no re-read, or one that agrees)."""
    again, decided = choice.get("reread"), choice.get("chosen_world")
    if not choice.get("final") or decided is None or not again or again["chosen_world"] == decided:
        return None
    return decided, again, {p["world"]: p for p in again["points"]}.get(again["chosen_world"])


def pick_phrase(again: dict, now: dict) -> str:
    """The re-read's pick, with its numbers: "would pick `W` (best % against twice its random policy's random %)"."""
    return (f"would pick `{again['chosen_world']}` ({now['best']:.1f} % against twice its random policy's "
            f"{now['random']:.1f} %)")


def world_note(out: Path | None = None) -> str:
    """Where the learnability rule, read again on records regenerated after its decision, picks another world than
    the one Table I ran in: that, in a sentence with its numbers (``results/learnability/choice.json``); else ""."""
    moved = moved_reread(load_choice(out))
    if moved is None:
        return ""  # no decision (or none to read again), or the re-read agrees
    decided, again, now = moved
    picks = (f"{pick_phrase(again, now)}, where Table I has not been run{multiverse_note(again['chosen_world'], out)}"
             if now else "would refuse")
    why = re.sub(r"\s*\([0-9a-f]{7,40}\)", "", again["why"])  # the first screen names no commit (paper_results does)
    return (f"The world: the rule committed before Table I chose `{decided}` (notebook 04). Read again on records "
            f"regenerated since ({why}), the same rule {picks}.")


def with_answer(text: str, screen: str) -> str:
    """``text`` with its answer screen replaced by ``screen``, or (where it has none) inserted after its title and
    first paragraph."""
    if ANSWER_START in text and ANSWER_END in text:
        head, _, rest = text.partition(ANSWER_START)
        _, _, tail = rest.partition(ANSWER_END)
        return head + screen + tail
    lines = text.split("\n")
    cut = next((i for i, line in enumerate(lines) if line.startswith("## ")), len(lines))
    return "\n".join(lines[:cut]) + "\n" + screen + "\n\n" + "\n".join(lines[cut:])


def answer_screen(out: Path | None = None, last: int = 10) -> str:
    """The answer screen from the committed records: the chosen world's Table I with the paper's learner, Table I at
    the paper's scale (what of it is recorded), the random policy, notebook 03's C2/C3."""
    literal, _ = chosen_world_records(paper_scale.WORLD, "full", 0, out)
    scale = paper_scale.paper_scale_records(out)
    complete = len(scale)
    status = f"{complete} of {len(paper_scale.LEARNING_SETTINGS)} settings complete"
    pending = "pending"  # a setting's cells change only when all its 25 runs are in (not with every chunk)
    rnd = literal.get("random")
    random_level = None if rnd is None else float(np.mean(run_scores(rnd.scores, last)))
    q = (out if out is not None else RESULTS_DIR) / "full" / "q_network.json"

    beyond_row = ["Beyond: familiarisation speeds learning to set the clock (notebook 09)",
                  "proposed (Section VII), not done", "-", transfer_cell("minute", out)]
    return answer_markdown(literal, scale, random_level, status, pending, q, last, world_note(out),
                           extra_rows=[beyond_row], world_answer=world_paragraph(out), out=out,
                           world_clause=reread_clause(out))


def write_answer(path: Path, screen: str) -> bool:
    """Put ``screen`` into the file at ``path`` (replacing its answer block, or after its first paragraph block);
    returns whether the file changed."""
    text = path.read_text()
    new = with_answer(text, screen)
    if new != text:
        path.write_text(new)
    return new != text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.paper.answer",
                                     description="Print the answer screen, or write it into files (README.md).")
    parser.add_argument("--write", nargs="*", type=Path, default=None, metavar="FILE",
                        help="files whose answer block to replace (default with no FILE: README.md)")
    args = parser.parse_args(argv)
    screen = answer_screen()
    if args.write is None:
        print(screen)
        return 0
    for path in args.write or [REPO_ROOT / "README.md"]:
        if not path.exists():
            parser.error(f"no such file: {path}")
        print(f"{path}: {'rewritten' if write_answer(path, screen) else 'unchanged'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
