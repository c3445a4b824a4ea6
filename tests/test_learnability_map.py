"""Notebook 04's computations: world checks, the map's table and figure, the paper_results section."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import numpy as np

from famula_lib.experiments.paper.learnability_map import (
    choice_lines,
    learnability_markdown,
    map_bullets,
    map_figure,
    map_rows,
    map_table,
)
from famula_lib.experiments.runs.world_checks import world_checks
from famula_lib.experiments.studies import memory_axis
from famula_lib.experiments.studies.learnability import load_choice


def _reading(v):
    return {"train": v, "train_ci": (v - 1, v + 1), "greedy": v / 2, "greedy_ci": (v / 2 - 1, v / 2 + 1), "runs": 4,
            "episodes": 40, "curve": np.full(40, v)}


def _rows():
    rows = []
    for f, rnd, best in ((25, 3.0, 10.0), (50, 9.0, 30.0), (150, 30.0, 40.0)):
        rows.append({"world": f"drive_{f}mN", "force_mn": float(f), "top_speed": f / 100, "random": rnd,
                     "random_last10": rnd + 0.5,
                     "best": _reading(best), "goal": _reading(best / 2), "best_tf4": None, "best_replay100k": None,
                     "best_long": _reading(best + 5) if f == 50 else None, "goal_long": None})
    return rows


def test_world_checks_measure_the_lever_and_coasting_in_any_world():
    c = world_checks("drive_150mN", episodes=1, steps=100)
    assert c.force_mn == 150 and abs(c.top_speed - 1.5) < 1e-9
    assert c.lever_holds and c.coasts and 1.9 < c.lever_ratio < 2.1  # the clock is the same: 1/d
    assert 0 <= c.random <= 100 and 0 <= c.scripted <= 100


def test_map_table_has_one_row_per_point_and_shows_both_readings():
    text = map_table(_rows())
    lines = text.strip().splitlines()
    assert len(lines) == 2 + 3
    assert "| 50 | 0.50 | 9.0 | 9.5 | - | 30.0 [29.0, 31.0] / 15.0 [14.0, 16.0] |" in text  # all 40, last 10
    assert "35.0 [34.0, 36.0]" in lines[3] and lines[2].count(" - ") >= 4


def test_map_figure_has_both_stages_the_paper_lines_and_the_random_policy(tmp_path):
    fig = map_figure(_rows())
    assert len(fig.axes) == 2
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert any("59" in t for t in texts) and any("38" in t for t in texts)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "random policy" in labels and any("best setting" in label and "greedy" in label for label in labels)
    fig.savefig(tmp_path / "map.png")
    assert (tmp_path / "map.png").stat().st_size > 10_000


def test_without_map_records_the_section_says_so(tmp_path):
    rows = map_rows(tmp_path)
    assert all(r["best"] is None and r["random"] is None for r in rows)
    text = learnability_markdown(tmp_path)
    assert "not complete" in text and "Chosen world" not in text


def test_without_a_choice_the_summary_says_so(tmp_path):
    from famula_lib.experiments.paper.summary import reproducibility_summary

    text = reproducibility_summary(tmp_path)
    order = [text.index(h) for h in ("## Reproducibility summary", "**The headline.**", "**What was hard.**")]
    assert order == sorted(order) and text.endswith("\n") and "No world has been chosen yet" in text


def test_the_reward_finding_compares_both_settings_at_8x100_and_names_what_is_pending():
    from famula_lib.experiments.paper.learnability_map import rewards_sentence

    rows = _rows()
    assert "pending at 50 mN" in rewards_sentence(rows) and "minus" not in rewards_sentence(rows)
    best, goal = _reading(35.0), _reading(20.0)
    best["per_run"], goal["per_run"] = np.array([34.0, 35.0, 36.0, 35.0]), np.array([19.0, 21.0, 20.0, 20.0])
    rows[1]["best_long"], rows[1]["goal_long"] = best, goal
    text = rewards_sentence(rows)
    assert "50 mN +15.0 [" in text and "(35.0 % against 20.0 %)" in text and "pending" not in text
    assert "Goal-derived reward alone beats the random policy (its interval above the random policy's mean) at 50 mN." in text
    goal["train_ci"] = (5.0, 8.0)  # below the random policy's 9.0 %
    assert "nowhere, and ends below it (its interval below) at 50 mN." in rewards_sentence(rows)
    assert rewards_sentence([{**r, "best_long": None} for r in rows]) == ""


def test_map_findings_name_where_it_learns_and_where_greedy_falls_below_random():
    from famula_lib.experiments.paper.learnability_map import map_findings

    text = map_findings(_rows())
    assert "beats the random policy" in text and "50 mN (35.0 % against 9.0 %)" in text  # stage 2 where it ran
    assert "25 mN (10.0 % against 3.0 %)" in text and "150 mN" in text
    rows = _rows()
    rows[2]["best"] = _reading(20.0)  # greedy 10 [9, 11] < random 30
    assert "150 mN (greedy 10.0 %)" in map_findings(rows)
    rows = [dict(r, best=_reading(1.0), best_long=None) for r in _rows()]
    assert "nowhere" in map_findings(rows)


def test_the_provenance_section_names_each_block_of_committed_records():
    from famula_lib.experiments.paper.paper_results import records_provenance

    text = records_provenance()
    assert "| `results/full/` | plausible | source hash b72ffe870e09" in text
    assert "| `results/sensitivity/` | plausible |" in text and "learner b5c0e2af9fa3" in text


def test_a_refusal_and_the_next_axis_are_said_plainly():

    pts = [{"world": "a", "random": 5.0, "best": 8.0, "stage": 2}]
    stored = {"chosen_world": None, "reason": "no eligible point gets the best setting above 2x", "final": False,
              "stage2_pending": ["b"], "git_commit": "abc", "decided": "now", "points": pts,
              "next_axis": {"variant": "replay100k", "chosen_world": "a", "reason": "closest",
                            "points": [{"world": "a", "random": 5.0, "best": 30.0, "stage": 1}],
                            "worlds_without_records": ["b"]}}
    text = "\n".join(choice_lines(stored))
    assert "**The rule chose no world**" in text and "provisional: stage 2 is still to run at `b`" in text
    assert "named deviation from the paper" in text and "would choose `a`, provisionally" in text
    assert "no records yet at `b`" in text
    assert "best 8.0 % (stage 2; 1.6x random, not above 2x)" in text  # each point says how it fares under the rule
    assert "best 30.0 % (stage 1; 6.0x random)" in text
    stored = {**stored, "chosen_world": "a", "final": True, "next_axis": None}
    assert "**Chosen world: `a`** (commit abc, now; final)" in "\n".join(choice_lines(stored))


def test_records_provenance_leaves_out_the_git_ignored_scratch_profiles(tmp_path):
    import json

    import numpy as np

    from famula_lib.experiments.paper.paper_results import records_provenance

    for rel in ("full/goal", "smoke/goal", "drive_50mN/quick/goal", "drive_50mN/full/goal",
                "drive_50mN/full/l2/chunks/runs_000-004"):
        folder = tmp_path / rel
        folder.mkdir(parents=True)
        (folder / "meta.json").write_text(json.dumps({"git_commit": "abc1234", "world": "plausible"}))
        np.savez(folder / "records.npz", scores=np.zeros((1, 1)))
    text = records_provenance(tmp_path)
    assert "`results/full/`" in text and "`results/drive_50mN/full/`" in text
    assert "smoke" not in text and "quick" not in text
    rows = [line for line in text.splitlines() if line.startswith("| `results/")]
    assert len(rows) == 2 and "chunks" not in text  # a committed chunk waits for its setting's merge


def test_world_checks_are_saved_for_paper_results_and_read_back(tmp_path):
    """Notebook 04 saves its measurements of every point; paper_results' map (notebook 08) reads them back, so its
    scripted column is filled."""
    from famula_lib.experiments.runs.world_checks import WorldChecks, load_checks, save_checks

    assert load_checks(tmp_path) is None
    c = WorldChecks("drive_50mN", 50.0, 0.5, 2.0, 9, 7.8, 97.5)
    save_checks({"drive_50mN": c}, episodes=3, seed=100, steps=1500, out=tmp_path)
    checks, how = load_checks(tmp_path)
    assert checks == {"drive_50mN": c} and how["episodes"] == 3 and how["seed"] == 100 and "git_commit" in how
    text = learnability_markdown(tmp_path)  # the saved checks, unless others are given
    row = next(line for line in text.splitlines() if line.startswith("| 50 |"))
    assert row.split("|")[5].strip() == "97.5" and "Scripted: the scripted controller" in text


def test_a_reread_after_the_decision_is_said_beside_it():

    pts = [{"world": "a", "random": 5.0, "best": 12.0, "stage": 2}, {"world": "b", "random": 10.0, "best": 18.0,
                                                                       "stage": 2}]
    stored = {"chosen_world": "a", "reason": "closest", "final": True, "stage2_pending": [], "git_commit": "abc",
              "decided": "then", "points": pts, "next_axis": None}
    assert "Read again" not in "\n".join(choice_lines(stored))  # no re-read: the decision alone
    again = {"why": "the walls held b", "chosen_world": "a", "reason": "closest", "git_commit": "def", "date": "now",
             "points": pts}
    text = "\n".join(choice_lines({**stored, "reread": again}))
    assert "**Chosen world: `a`** (commit abc, then; final)" in text  # the decision as it was made
    assert "**Read again** (commit def, now): the walls held b." in text and "picks `a` again: the choice stands" in text
    moved = {**again, "chosen_world": "b", "points": [pts[0], {**pts[1], "best": 40.0}]}
    text = "\n".join(choice_lines({**stored, "reread": moved}))
    assert "best 40.0 % (stage 2; 4.0x random)" in text and "would now pick `b`" in text
    assert "Table I stays in `a`, where it ran on the decision above; Table I has not been run in `b`." in text
    text = "\n".join(choice_lines({**stored, "reread": {**again, "chosen_world": None, "reason": "none learns"}}))
    assert "would now refuse (none learns)" in text and "Table I stays in `a`" in text


def test_a_final_choice_is_read_again_not_rewritten(tmp_path, monkeypatch, capsys):
    import json

    from famula_lib.experiments.reading.learnability_rule import MapPoint
    from famula_lib.experiments.studies import learnability

    path = tmp_path / "learnability" / "choice.json"
    path.parent.mkdir()
    decision = {"chosen_world": "a", "reason": "closest", "final": True, "git_commit": "abc", "decided": "then",
                "points": [{"world": "a", "random": 5.0, "best": 12.0, "stage": 2}]}
    path.write_text(json.dumps(decision))
    points = [MapPoint("a", 5.0, 12.0, 2), MapPoint("b", 10.0, 40.0, 2)]  # b learns in the regenerated records
    monkeypatch.setattr(learnability, "map_points", lambda out=None, variant="faithful": points)
    monkeypatch.setattr(learnability, "stage1_summary", lambda out=None: {"a": {}, "b": {}})
    monkeypatch.setattr(learnability, "stage2_complete", lambda summary, out=None: True)
    monkeypatch.setattr(learnability, "choice_conditions", lambda out=None: {"points": "now"})

    assert learnability.main(["reread", "--out", str(tmp_path)]) == 2  # what changed must be said
    assert "reread needs --why" in capsys.readouterr().err
    assert learnability.main(["reread", "--why", "walls", "--out", str(tmp_path)]) == 0
    stored = json.loads(path.read_text())
    assert {k: stored[k] for k in decision} == decision  # the decision stays as the rule made it
    assert stored["reread"]["chosen_world"] == "b" and stored["reread"]["why"] == "walls"
    assert [p["world"] for p in stored["reread"]["points"]] == ["a", "b"]
    assert stored["reread"]["conditions"] == {"points": "now"} and "conditions" not in stored  # the decision's own
    assert "decided: a (abc, then); re-read: b" in capsys.readouterr().out
    before = path.read_text()
    assert learnability.decide(tmp_path) == "a"  # decide() on a final choice keeps it ...
    assert path.read_text() == before and "a final decision, kept" in capsys.readouterr().err  # ... writes nothing
    path.write_text(json.dumps({**decision, "final": False}))
    assert learnability.main(["reread", "--why", "walls", "--out", str(tmp_path)]) == 2  # only a final choice
    assert "not final yet" in capsys.readouterr().err


def test_what_notebook_04_found_is_three_short_bullets_from_the_records():
    """Issue "course": the map notebook's "what we found" is at most three bullets and ~150 words, each number read
    from the committed records (the map's points, the rule's choice, the memory axis)."""
    rows = map_rows()
    text = map_bullets(rows)
    lines = text.splitlines()
    assert len(lines) == 3 and all(line.startswith("- **") for line in lines)
    assert len(text.split()) <= 150
    assert f"at {len(rows)} of {len(rows)} points" in lines[0] or f"of {len(rows)} points" in lines[0]
    assert f"`{load_choice().get('chosen_world')}`" in lines[1] and "do not settle it" in lines[1]
    paper = next(r for r in memory_axis.memory_rows() if r["variant"] == "faithful")
    assert f"ends at {paper['train'][0]:.1f} %" in lines[2]

