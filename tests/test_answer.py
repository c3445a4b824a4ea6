"""The answer first (issue "answer", item 6) and the sections it adds to paper_results.md, read from the committed
records (the paper-scale table's records stand in from the sensitivity study where they are not complete)."""

import numpy as np
import pytest

from famula_lib.experiments.paper import paper_scale_report as psr
from famula_lib.experiments.paper.answer import (
    ANSWER_END,
    ANSWER_START,
    CLAIM_NAMES,
    answer_screen,
    main,
    with_answer,
)
from famula_lib.experiments.registry.settings import BEST, variant_setting
from famula_lib.experiments.runs.records import REPO_ROOT, load_records
from famula_lib.experiments.studies import memory_axis
from famula_lib.experiments.studies import paper_scale as ps

VERDICTS = ("reproduced", "direction only", "not reproduced", "inconclusive")


@pytest.fixture(scope="module")
def screen():
    return answer_screen()


def test_the_answer_screen_has_at_most_three_sentences_and_a_row_per_claim(screen):
    body = screen.split(ANSWER_START)[1].split(ANSWER_END)[0].strip()
    sentences, table = body.split("\n\n")[0], [line for line in body.splitlines() if line.startswith("| C")]
    assert sentences.count(". ") + 1 <= 3 and "59 %" in sentences
    assert [row.split()[1] for row in table] == list(CLAIM_NAMES)
    for row in table:
        literal = row.split("|")[3].strip()
        assert literal.endswith(VERDICTS), row  # every claim of the literal learner has a verdict


def test_the_paper_scale_column_reads_pending_until_a_setting_has_its_25_runs(screen):
    counts = ps.runs_recorded()
    incomplete = [n for n, k in counts.items() if k < 25]
    cells = [row.split("|")[4].strip() for row in screen.splitlines() if row.startswith("| C4 ")]
    if "goal" in incomplete or "goal_tutoring_penalty" in incomplete:
        assert cells[0].startswith("pending")
    else:
        assert cells[0].endswith(VERDICTS)


def test_with_answer_inserts_once_then_replaces_in_place():
    text = "# Title\n\nIntro.\n\n## First section\n\nbody\n"
    once = with_answer(text, f"{ANSWER_START}\nA\n{ANSWER_END}")
    assert once.index("A\n") < once.index("## First section") and once.startswith("# Title")
    twice = with_answer(once, f"{ANSWER_START}\nB\n{ANSWER_END}")
    assert "A\n" not in twice and twice.count(ANSWER_START) == 1 and "B\n" in twice


def test_readme_and_paper_results_open_with_the_generated_answer(screen):
    for name, within in (("README.md", 80), ("paper_results.md", 12)):
        text = (REPO_ROOT / name).read_text()
        assert screen in text, f"{name}: run `make reproduce ONLY=08` / `python -m famula_lib.experiments.paper.answer --write`"
        assert text[: text.index(ANSWER_START)].count("\n") < within


def test_the_answer_command_prints_the_screen_and_refuses_a_missing_file(capsys, tmp_path):
    assert main([]) == 0 and ANSWER_START in capsys.readouterr().out
    with pytest.raises(SystemExit) as e:
        main(["--write", str(tmp_path / "missing.md")])
    assert e.value.code == 2


def test_the_paper_scale_section_shows_table_i_both_readings_and_c8_c9(monkeypatch):
    """With the sensitivity study's 8 runs standing in for the 25 (the section's layout, not its numbers)."""
    stand_in = {n: load_records(variant_setting(n, "replay100k", ps.WORLD), "sensitivity_long", None, 0,
                                world=ps.WORLD) for n in ps.LEARNING_SETTINGS}
    monkeypatch.setattr(ps, "paper_scale_records", lambda out=None, check_code=False: stand_in)
    text = "\n".join(psr.paper_scale_markdown(figure_links=False))
    assert "Random policy" in text and "| Goal derived reward |" in text
    assert "*train* reading" in text and "*greedy* reading" in text
    assert "| C9b |" in text and "| C8 |" in text and "relative reading is primary" in text


def test_the_choice_is_told_with_each_conditions_probability():
    from famula_lib.experiments.reading.learnability_rule import choose_world, first_statement_choice
    from famula_lib.experiments.reading.map_records import condition_probabilities, map_points
    from famula_lib.experiments.studies.learnability import chosen_world

    rows = condition_probabilities(n_boot=2000)
    by = {r["world"]: r for r in rows}
    assert all(0 <= r["p_random_below"] <= 1 and 0 <= r["p_best_above_2x"] <= 1 for r in rows)
    # the records as they are now: since the walls' containment, 100 mN passes both conditions too (39.0 % against
    # twice 19.4 %), and the rule, as it is and as first stated, would pick it; the decision stays drive_50mN
    assert by["drive_50mN"]["learnable"] and by["drive_100mN"]["learnable"]
    assert first_statement_choice(rows) == "drive_100mN"  # the rule as first stated
    assert choose_world(map_points()) == "drive_100mN" and chosen_world() == "drive_50mN"
    text = "\n".join(psr.choice_markdown())
    assert text.count("`drive_50mN`") >= 3 and "P(best > 2x random)" in text
    assert "The rule chose `drive_50mN` (commit 1398121, 2026-12-12 13:28:43), and Table I ran there" in text
    assert "`drive_50mN` was the only one whose best setting scored above twice its random policy." in text
    assert ("`drive_50mN`, `drive_100mN` pass both conditions, and the same rule picks `drive_100mN`; Table I "
            "stays in `drive_50mN`, where it ran, and has not been run in `drive_100mN` at 25 runs (its settings ran "
            "there at 10 runs in the multiverse: \"Is it our world?\")." in text)
    assert "0.56 at drive_100mN (in the records of the decision: " in text and "0.04 at drive_100mN)" in text
    assert "nothing found since is a reason to choose again" not in text  # something was: the walls
    assert "C4's relative effect" in text and "not a pre-registered verdict" in text


def test_the_memory_axis_and_the_peer_say_what_is_missing(tmp_path):
    text = "\n".join(psr.memory_markdown(figure_links=False))
    assert "| 1,500 |" in text and "| 100,000 |" in text
    rows = memory_axis.memory_rows()
    assert [r["replay"] for r in rows] == [1500, 5000, 15000, 50000, 100000]
    assert rows[0]["train"] is not None and rows[-1]["train"] is not None  # the map's committed points
    assert "Not run yet" in "\n".join(psr.peer_markdown(out=tmp_path))


def test_the_memory_axis_reads_the_score_at_two_capacities(tmp_path):
    """Where a capacity's score reading is missing the report names the command; where it exists, its sentences."""
    import json

    from famula_lib.experiments.studies.score_reading import reading_path

    assert ps.MEMORY_READ_AT == ("replay5k", "replay50k")
    empty = "\n".join(psr.memory_markdown(out=tmp_path, figure_links=False))
    assert empty.count("Not played yet") == 2 and "--variant replay50k --compile" in empty
    path = reading_path(BEST, ps.MEMORY_PROFILE, ps.WORLD, tmp_path, "replay5k")
    path.parent.mkdir(parents=True)
    scores = {"a": [40.0, 42.0, 44.0, 46.0], "b": [39.0, 41.0, 45.0, 47.0], "c": [10.0, 11.0, 12.0, 13.0],
              "d": [12.0, 12.0, 13.0, 15.0]}
    path.write_text(json.dumps({"setting": f"{BEST}__replay5k", "world": ps.WORLD, "scores": scores}))
    text = "\n".join(psr.memory_markdown(out=tmp_path, figure_links=False))
    assert text.count("Not played yet") == 1
    assert "with a replay of 5,000.** From the same starts" in text and "(a) as in training 43.0 %" in text


def test_the_memory_finding_reads_the_rows():
    def row(variant, replay, train):
        return {"variant": variant, "replay": replay, "train": train, "greedy": None}

    paper = row("faithful", 1500, (12.0, 10.0, 14.0))
    assert memory_axis.memory_finding([paper, row("replay5k", 5000, None)]) is None  # nothing to compare yet
    low = memory_axis.memory_finding([paper, row("replay5k", 5000, (20.0, 13.0, 30.0)),
                                      row("replay15k", 15000, (33.0, 28.0, 38.0))])
    assert "ends at 12.0 %" in low and "highest is 33.0 % at 15,000" in low
    assert "intervals apart): 15,000." in low and "No memory reaches the paper's 59 %" in low
    assert "not both true" in low and "longer memory is what moves it most" in low
    flat = memory_axis.memory_finding([paper, row("replay5k", 5000, (13.0, 9.0, 16.0))])
    assert "No larger memory lies clearly above it" in flat and flat.endswith("are not both true of its learner.")
    high = memory_axis.memory_finding([paper, row("replay100k", 100000, (55.0, 50.0, 60.0))])
    assert "within reach (an interval reaching it) at 100,000." in high and "not both true" not in high


def test_the_memory_figure_draws_what_is_there():
    rows = memory_axis.memory_rows()
    fig = memory_axis.memory_figure(rows, memory_axis.memory_random())
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and len(ax.containers) >= 1
    assert np.isclose(ax.get_ylim()[1], 100)


def test_choice_json_gives_both_conditions_with_their_probabilities():
    import json

    from famula_lib.experiments.reading.map_records import choice_conditions, map_points

    stored = json.loads((REPO_ROOT / "results" / "learnability" / "choice.json").read_text())
    assert stored["chosen_world"] == "drive_50mN" and stored["conditions"]["first_statement_picks"] == "drive_100mN"
    assert stored["git_commit"] == "1398121" and stored["decided"].startswith("2026-12-12")  # the decision, as made
    assert stored["reread"]["chosen_world"] == "drive_100mN" and "walls' containment" in stored["reread"]["why"]
    assert {p["world"]: p["best"] for p in stored["reread"]["points"]} == {
        p.world: p.best for p in map_points()}  # the re-read is of the records as they are
    assert "twice the random policy" in stored["conditions"]["text"]
    assert stored["reread"]["conditions"] == json.loads(json.dumps(choice_conditions()))  # the records now
    decision = {p["world"]: p["p_best_above_2x"] for p in stored["conditions"]["points"]}
    assert decision["drive_100mN"] < 0.05 < stored["reread"]["conditions"]["points"][4]["p_best_above_2x"]


def test_the_answer_names_a_re_read_that_picks_another_world(tmp_path):
    import json

    from famula_lib.experiments.paper.answer import world_note

    assert world_note(tmp_path) == ""  # no map in this checkout: nothing to say
    (tmp_path / "learnability").mkdir()
    path = tmp_path / "learnability" / "choice.json"
    decision = {"chosen_world": "a", "final": True, "points": []}
    path.write_text(json.dumps(decision))
    assert world_note(tmp_path) == ""  # a decision, never read again
    again = {"why": "the walls held", "chosen_world": "a", "points": [{"world": "a", "random": 5.0, "best": 12.0}]}
    path.write_text(json.dumps({**decision, "reread": again}))
    assert world_note(tmp_path) == ""  # read again, the same world
    moved = {**again, "chosen_world": "b", "points": [{"world": "b", "random": 19.4, "best": 39.0}]}
    path.write_text(json.dumps({**decision, "reread": moved}))
    text = world_note(tmp_path)
    assert text.startswith("The world: the rule committed before Table I chose `a`")
    assert "(the walls held), the same rule would pick `b` (39.0 % against twice its random policy's 19.4 %)" in text
    assert text.endswith("where Table I has not been run.")
    path.write_text(json.dumps({**decision, "reread": {**moved, "chosen_world": None}}))
    assert world_note(tmp_path).endswith("(the walls held), the same rule would refuse.")
    path.write_text(json.dumps({**decision, "final": False, "reread": moved}))
    assert world_note(tmp_path) == ""  # a provisional choice is not told as a decision
    path.write_text(json.dumps({**decision, "chosen_world": None, "reread": moved}))
    assert world_note(tmp_path) == ""  # no world chosen: nothing to contrast
    assert "The world: the rule" in answer_screen()  # the committed choice: re-read at 100 mN


def test_the_choice_is_told_for_each_case_of_decision_and_re_read(tmp_path, monkeypatch):
    """choice_markdown on synthetic maps: no final choice; the re-read agrees; it picks another world; it refuses."""
    import json

    from famula_lib.experiments.reading import map_records

    def row(world, random, best, p):
        return {"world": world, "random": random, "best": best, "stage": 2, "p_random_below": 1.0,
                "p_best_above_2x": p, "eligible": random < 20, "learnable": best > 2 * random}

    monkeypatch.setattr(psr, "reward_pair_reading", lambda world, beside, out=None: "")  # no map records here
    assert "has not made a final choice yet" in "\n".join(psr.choice_markdown(tmp_path))
    rows = [row("a", 5.0, 12.0, 0.9), row("b", 10.0, 18.0, 0.1)]
    decision = {"chosen_world": "a", "final": True, "git_commit": "abc", "decided": "then",
                "points": [{k: r[k] for k in ("world", "random", "best", "stage")} for r in rows],
                "conditions": {"points": [dict(r) for r in rows]}}
    (tmp_path / "learnability").mkdir()
    path = tmp_path / "learnability" / "choice.json"
    path.write_text(json.dumps(decision))
    monkeypatch.setattr(map_records, "condition_probabilities", lambda out=None: rows)
    same = "\n".join(psr.choice_markdown(tmp_path))
    assert "The rule chose `a` (commit abc, then), and Table I ran there" in same
    assert "`a` was the only one whose best setting scored above twice its random policy." in same
    assert "In the records as they are now" not in same and "in the records of the decision" not in same
    assert "it picks `b`, the eligible point closest to 59 %" in same  # the rule as first stated
    assert "applied both conditions from the first, and nothing found since is a reason to choose again." in same

    rows[1] = row("b", 10.0, 40.0, 0.7)  # regenerated records: b passes now, and is closer to 59 %
    path.write_text(json.dumps({**decision, "reread": {"why": "the walls held"}}))
    moved = "\n".join(psr.choice_markdown(tmp_path))
    assert ("In the records as they are now (the walls held), `a`, `b` pass both conditions, and the same rule picks "
            "`b`; Table I stays in `a`, where it ran, and has not been run in `b`.") in moved
    assert "0.90 at a, 0.70 at b (in the records of the decision: 0.90 at a, 0.10 at b)" in moved
    assert "nothing found since" not in moved and "applied both conditions from the first." in moved

    rows[:] = [row("a", 5.0, 9.0, 0.2), row("b", 10.0, 18.0, 0.1)]  # now nothing passes
    refused = "\n".join(psr.choice_markdown(tmp_path))
    assert "none passes both conditions, and the same rule would refuse; Table I stays in `a`." in refused


def _told(text: str, lead: str) -> dict[str, str]:
    """claim id -> verdict, from the sentence of ``text`` that begins with ``lead`` and lists "the claims read: ..."."""
    import re

    found = re.search(re.escape(lead) + r"[^:]*?, the claims read: ([^.]*)\.", text)
    assert found, lead
    return {cid.strip(): verdict.strip() for part in found.group(1).split("; ")
            for verdict, ids in [part.split(": ", 1)] for cid in ids.split(",")}


def _notebook_08_findings() -> str:
    import json

    nb = json.loads((REPO_ROOT / "notebooks" / "executed" / "08_table_i_figure_4.ipynb").read_text())
    cells = nb["cells"]
    at = next(i for i, c in enumerate(cells) if c["cell_type"] == "markdown"
              and "".join(c["source"]).startswith("## What we found"))
    code = next(c for c in cells[at:] if c["cell_type"] == "code")
    return "".join("".join(o["data"]["text/markdown"]) for o in code["outputs"] if "text/markdown" in o.get("data", {}))


def test_the_readme_the_summary_and_notebook_08_read_one_source_of_verdicts(screen):
    """Issues "robust", item 6, and "course", item 4: the reproducibility summary of paper_results.md and notebook
    08's "what we found" list each claim of both 25-run tables under the verdict that the README's answer screen
    gives it (and the README's screen is the one the records give)."""
    readme = (REPO_ROOT / "README.md").read_text()
    assert screen in readme
    readme_screen = readme.split(ANSWER_START, 1)[1].split(ANSWER_END, 1)[0]
    table = {row.split()[1]: [c.strip() for c in row.split("|")[3:5]] for row in readme_screen.splitlines()
             if row.startswith("| C")}
    summary = (REPO_ROOT / "paper_results.md").read_text().split("## Reproducibility summary", 1)[1].split("\n## ")[0]
    found = _notebook_08_findings()
    assert found.count("\n- ") + found.startswith("- ") <= 3 and len(found.split()) <= 160  # three short bullets
    for text in (summary, found):
        for column, lead in ((0, "With the paper's literal learner in"), (1, "With a replay of 100,000 (a deviation")):
            told = _told(text, lead)
            for cid, cells in table.items():
                if cid in ("C2", "C3"):
                    continue
                assert cells[column].rsplit(": ", 1)[-1] == told[cid], (cid, cells[column], told[cid])


def typed_numbers(folder, number: str = "100,000") -> dict[str, list[int]]:
    """Module -> the lines where a string literal of its code (not a docstring) types ``number`` (or its digits)."""
    import ast
    import io
    import tokenize
    from pathlib import Path

    found = {}
    for path in sorted(Path(folder).glob("*.py")):
        src = path.read_text()
        docs = {n for node in ast.walk(ast.parse(src)) if isinstance(node, ast.Expr)
                and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)
                for n in range(node.lineno, node.end_lineno + 1)}
        lines = [t.start[0] for t in tokenize.generate_tokens(io.StringIO(src).readline)
                 if t.type == tokenize.STRING and t.start[0] not in docs
                 and (number in t.string or number.replace(",", "") in t.string)]
        if lines:
            found[path.stem] = lines
    return found


def test_report_prose_names_the_long_memory_by_its_constant(tmp_path):
    from famula_lib.experiments.registry.settings import LONG_REPLAY, VARIANTS
    from famula_lib.paths import REPO_ROOT

    assert VARIANTS["replay100k"]["replay_capacity"] == LONG_REPLAY
    assert typed_numbers(REPO_ROOT / "famula_lib" / "experiments" / "paper") == {}
    (tmp_path / "prose.py").write_text('"""A replay of 100,000 (a docstring may say it)."""\nX = "replay 100,000"\n'
                                       'Y = f"--replay 100000"\n')
    assert typed_numbers(tmp_path) == {"prose": [2, 3]}  # the check can fail


def test_the_answer_screen_and_the_summary_give_the_same_verdicts_across_the_multiverse(screen):
    """Issue "robust", items 5 and 6: the answer's first paragraph names the re-read of the world's choice and its
    probability; its second opens "Is it our world?" with the verdicts across the multiverse, the same as the
    summary's, and the same read at each memory apart."""
    from famula_lib.experiments.paper.answer import reread_clause

    body = screen.split(ANSWER_START)[1].split(ANSWER_END)[0].strip()
    first, second = body.split("\n\n")[:2]
    assert reread_clause() in first and "picks `drive_100mN`: P(best > 2 x random) = 0.56" in first
    assert second.startswith("**Is it our world?**") and "Read at each memory apart" in second
    summary = (REPO_ROOT / "paper_results.md").read_text().split("## Reproducibility summary", 1)[1].split("\n## ")[0]
    import re

    def across(text: str) -> str:
        found = re.search(r"Across the \d+ points of the multiverse [^:]*?, the claims of Table I read: ([^.]*)\.", text)
        assert found, text[:200]
        return found.group(1)

    assert "C4" in across(second) and across(second) == across(summary)


def test_the_re_read_clause_is_told_only_for_a_final_choice_that_moved(tmp_path):
    import json

    from famula_lib.experiments.paper.answer import reread_clause

    assert reread_clause(tmp_path) == ""  # no choice at all
    (tmp_path / "learnability").mkdir()
    path = tmp_path / "learnability" / "choice.json"
    decision = {"chosen_world": "a", "final": True, "points": []}
    path.write_text(json.dumps(decision))
    assert reread_clause(tmp_path) == " (`a`)"
    moved = {"why": "walls", "chosen_world": "b", "points": [],
             "conditions": {"points": [{"world": "b", "p_best_above_2x": 0.5612}]}}
    path.write_text(json.dumps({**decision, "reread": moved}))
    assert reread_clause(tmp_path) == (" (`a`; read again on records regenerated since, the rule that chose it picks "
                                       "`b`: P(best > 2 x random) = 0.56)")
    path.write_text(json.dumps({**decision, "final": False, "reread": moved}))
    assert reread_clause(tmp_path) == ""  # a provisional choice is not told as the world we chose


def test_c2_and_c3_at_the_long_memory_read_the_networks_that_learn(tmp_path):
    """The answer table's C2/C3 cells at replay 100,000 read ``learning_networks.json`` (pending while it is not
    there); the paper's learner's cells stay notebook 03's first world."""
    import json

    from famula_lib.experiments.paper.answer import answer_rows
    from famula_lib.experiments.studies.learning_networks import reading_path

    rows = answer_rows({}, {}, "pending", tmp_path / "no_q_network.json", out=tmp_path)
    assert [r[2] for r in rows[:2]] == ["not run", "not run"] and all(r[3].startswith("pending") for r in rows[:2])
    path = reading_path(tmp_path)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"world": "drive_50mN", "runs": 10, "verdict_c2": "reproduced",
                                "verdict_c2_quarter": "fewer than stated", "verdict_c3": "not reproduced"}))
    rows = answer_rows({}, {}, "pending", tmp_path / "no_q_network.json", out=tmp_path)
    assert rows[0][3] == "`drive_50mN`, 10 runs: reproduced (up to 1/4: fewer than stated)"
    assert rows[1][3] == "`drive_50mN`, 10 runs: not reproduced"
