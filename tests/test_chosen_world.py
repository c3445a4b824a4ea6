"""Table I in the chosen world (famula_lib/experiments/studies/learnability.py, the choice and its records, and
famula_lib/experiments/paper/chosen_world_report.py, its section): finished settings are shown, pending ones
are named and their claims read "not run", the first world's column group sits beside it, and nothing is shown
before the rule's choice is final. Profile smoke in a temporary results folder."""

from __future__ import annotations

import json

import pytest

from famula_lib.experiments.paper.chosen_world_report import chosen_world_markdown, side_by_side_rows
from famula_lib.experiments.runs.records import run_setting
from famula_lib.experiments.studies.learnability import chosen_world, chosen_world_records


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    (out / "learnability").mkdir()
    (out / "learnability" / "choice.json").write_text(json.dumps({"chosen_world": "drive_50mN", "final": True}))
    for name in ("goal", "goal_tutoring_penalty", "random"):
        run_setting(name, "smoke", out=out, checkpoint_dir=out / "ck", progress=False, world="drive_50mN")
    first = {n: run_setting(n, "smoke", out=out, checkpoint_dir=out / "ck", progress=False)
             for n in ("goal", "goal_tutoring_penalty", "epsilon_greedy")}
    return out, first


def test_finished_and_pending_settings(results):
    out, first = results
    assert chosen_world(out) == "drive_50mN"
    records, pending = chosen_world_records("drive_50mN", "smoke", out=out)
    assert sorted(records) == ["goal", "goal_tutoring_penalty", "random"]
    assert "epsilon_greedy" in pending and "dropout" in pending
    rows = side_by_side_rows(records, first)
    by_label = {r[0]: r for r in rows}
    eps = next(r for r in rows if r[0] == first["epsilon_greedy"].setting.label)
    assert eps[2] == "pending" and eps[4] != "-"  # measured in the first world only
    random_row = by_label[records["random"].setting.label]
    assert random_row[4] == "-"  # random was not among the first world's records given


def test_markdown_names_what_is_pending_and_never_guesses(results):
    out, first = results
    text = "\n".join(chosen_world_markdown(first, "smoke", out=out))
    assert "## Table I in the chosen world (`drive_50mN`" in text
    assert "3 of 8 settings finished" in text and "pending: goal_tutoring, epsilon_greedy" in text
    c4 = next(line for line in text.splitlines() if line.startswith("| C4 |"))
    c7 = next(line for line in text.splitlines() if line.startswith("| C7 |"))
    assert "not run" not in c4 and c7.rstrip(" |").endswith("not run")  # C7 needs epsilon_greedy, pending
    assert "The SB3 row is pending" in text
    assert "### Figure 4" not in text  # the figures' links are the full profile's only (figures/ holds its figures)
    full = "\n".join(chosen_world_markdown(first, "full", out=out))  # no full records there: all pending, no figure
    assert "0 of 8 settings finished" in full and "### Figure 4" not in full
    assert "### The search in `drive_50mN`" in full and "Pending (`python -m famula_lib.experiments.studies.optuna_search" in full


def test_figure_4_links_name_the_chosen_world(results):
    from famula_lib.experiments.paper.chosen_world_report import figure_4_markdown

    out, _ = results
    records, _ = chosen_world_records("drive_50mN", "smoke", out=out)
    text = "\n".join(figure_4_markdown(records, "drive_50mN"))
    assert "(figures/fig4_best_setting_drive_50mN.png)" in text and "(figures/fig4_all_settings_drive_50mN.png)" in text
    without_best = "\n".join(figure_4_markdown({"goal": records["goal"]}, "drive_50mN"))
    assert "fig4_best_setting" not in without_best and "fig4_all_settings_drive_50mN.png" in without_best


def test_nothing_before_the_choice_is_final(tmp_path, results):
    _, first = results
    (tmp_path / "learnability").mkdir()
    (tmp_path / "learnability" / "choice.json").write_text(json.dumps({"chosen_world": "drive_50mN", "final": False}))
    assert chosen_world(tmp_path) is None
    assert "has not made a final choice" in "\n".join(chosen_world_markdown(first, "smoke", out=tmp_path))


def test_the_sensitivity_study_is_named_pending_until_it_runs(results):
    from famula_lib.experiments.paper.chosen_world_report import sensitivity_markdown
    from famula_lib.experiments.studies.learnability import sensitivity_records

    out, _ = results
    records, pending = sensitivity_records("drive_50mN", out=out)
    assert records == {} and "random" not in pending and len(pending) == 7
    text = "\n".join(sensitivity_markdown("drive_50mN", out=out))
    assert "0 of 7 settings finished" in text and "--profile sensitivity_long --variant replay100k" in text


def test_the_summary_names_each_judged_claim_once_with_its_verdict(results):
    from famula_lib.experiments.paper.summary import (
        HELD,
        NOT_HELD,
        chosen_table_i_sentences,
        claim_verdicts,
        reproducibility_summary,
    )
    from famula_lib.experiments.reading.claims import judge_claims
    from famula_lib.experiments.reading.tables import measure_scores
    from famula_lib.experiments.registry.settings import get_protocol

    out, _ = results
    records, _ = chosen_world_records("drive_50mN", "smoke", out=out)
    judged = [j for j in judge_claims({n: measure_scores(r, "train") for n, r in records.items()})
              if j.comparison is not None]
    assert [j.claim.id for j in judged] == ["C4"]  # goal against all three rewards: the only pair recorded here
    held, failed = claim_verdicts(records)
    assert (held + failed).startswith(f"C4 {judged[0].verdict} (") and not (held and failed)
    assert bool(held) == (judged[0].verdict in HELD) and bool(failed) == (judged[0].verdict in NOT_HELD)
    assert claim_verdicts({}) == ("", "")
    smoke = get_protocol("smoke")
    state, not_text = chosen_table_i_sentences("drive_50mN", records, smoke)  # 3 of 8: partial
    assert "3 of 8 settings recorded so far (goal, goal_tutoring_penalty, random)" in state
    assert f"goal {records['goal'].scores[:, -10:].mean(axis=1).mean():.1f} %" in state
    assert ("C4" in state) == bool(held) and ("C4" in not_text) == bool(failed)  # under its verdict's heading only
    assert not_text.endswith("Which of Table I's other claims hold in `drive_50mN` is open until its Table I is "
                             "complete.")
    state, not_text = chosen_table_i_sentences("drive_50mN", records, smoke, total=3)  # complete
    assert "all 3 settings recorded." in state and "so far" not in state + not_text and "is open" not in not_text
    state, not_text = chosen_table_i_sentences("drive_50mN", {}, smoke)
    assert "0 of 8 settings recorded so far (none)" in state
    assert not_text == " Which of Table I's claims hold in `drive_50mN` is open until its Table I is complete."
    # the summary reads the answer's verdicts (one source): none of the full profile's records are in this folder, so
    # every claim is pending there, with both learners
    text = reproducibility_summary(out)
    assert "With the paper's literal learner in `drive_50mN` (25 runs x 100 episodes, seed 0), the claims read: " \
           "pending: C4, C5, C6, C7, C10a, C10b, C11, C8, C9." in text
    assert "With a replay of 100,000 (a deviation from the paper's 1500; the same protocol, pre-registered), the " \
           "claims read: pending:" in text and "**The answer across the multiverse.** Across the" in text


def test_commands_default_to_the_world_the_rule_chose():
    from famula_lib.experiments.registry.worlds import DEFAULT_WORLD

    assert chosen_world() == DEFAULT_WORLD == "drive_50mN"  # results/learnability/choice.json, final


def test_the_sensitivity_study_that_goes_with_each_world_and_profile():
    from famula_lib.experiments.studies.learnability import SENSITIVITY_LONG, sensitivity_plan

    assert sensitivity_plan("drive_50mN", "full") == [SENSITIVITY_LONG] == [("sensitivity_long", "replay100k")]
    assert sensitivity_plan("drive_50mN", "quick") == []  # the chosen world's study is shown at full only
    assert sensitivity_plan("plausible", "full") == [("sensitivity", "faithful"), ("sensitivity", "replay100k")]
    assert sensitivity_plan("drive_75mN", "quick") == [("smoke", "faithful"), ("smoke", "replay100k")]
    for world in ("plausible", "drive_50mN"):
        with pytest.raises(ValueError, match="goes with the profiles"):
            sensitivity_plan(world, "map")


def test_the_summary_says_what_runs_beside_table_i(results, tmp_path):
    """The reproducibility summary's sentences on SB3 and the search: pending without their records; with them,
    SB3 beside our epsilon-greedy setting and the random policy, and the search's best trial and top choice."""
    import shutil

    import numpy as np

    from famula_lib.experiments.paper.peer_summary import beside_table_i_summary
    from famula_lib.experiments.runs.records import write_record
    from famula_lib.experiments.studies.sb3_baseline import sb3_spec

    out, _ = results
    text = beside_table_i_summary("drive_50mN", "smoke", out=out)
    assert "Stable-Baselines3) on the same environment is pending" in text and "(Optuna) is pending" in text
    shutil.copytree(out, tmp_path / "r")
    out = tmp_path / "r"
    run_setting("epsilon_greedy", "smoke", out=out, checkpoint_dir=out / "ck", progress=False, world="drive_50mN")
    scores = np.tile(np.r_[0.0, 0.0, np.full(10, 36.4)], (5, 1))  # every run: 36.4 % over its last 10 episodes
    write_record(out / "drive_50mN" / "sb3_dqn", {"scores": scores, "greedy": np.full((5, 10), 4.0)},
                 {"sb3": "9.9", "runs": 5, "episodes": 12,
                  "spec": sb3_spec("drive_50mN", 5, 12).to_json()})  # a reader finds SB3's record by its spec
    (out / "drive_50mN" / "optuna").mkdir(parents=True)
    (out / "drive_50mN" / "optuna" / "summary.json").write_text(json.dumps(
        {"states": {"complete": 3, "pruned": 2, "fail": 1}, "runs": 2, "episodes": 30,
         "best": {"number": 4, "value": 31.25, "params": {"train_frequency": 1, "gamma": 0.95}},
         "importances": {"gamma": 0.2, "train_frequency": 0.7}}))
    text = beside_table_i_summary("drive_50mN", "smoke", out=out)
    assert "Stable-Baselines3 9.9's" in text and "ends at 36.4 % in training and 4.0 % greedily" in text
    assert "our epsilon-greedy setting" in text and "(SB3 minus ours, greedy: " in text
    assert "SB3 minus ours, train" not in text and "SB3 minus random" not in text  # said once, by the peer's sentence
    # 36.4 % against a smoke run's few %: the peer's sentence from its intervals, and no inference beyond them
    assert "With the paper's replay of 1500, SB3's DQN learns: " in text and "it scores above ours: " in text
    assert "they do not say whether what SB3 cannot express" in text and "defect" not in text
    assert "With the same memory as Table I" not in text  # no long-memory peer record here
    from famula_lib.experiments.paper.chosen_world_report import speed_sentence
    from famula_lib.experiments.registry.settings import get_setting
    from famula_lib.experiments.runs.records import load_records

    meta = json.loads((out / "drive_50mN" / "sb3_dqn" / "meta.json").read_text())
    meta.update(steps_per_episode=1500, train_seconds=300.0)  # 5 x 12 x 1500 steps in 300 s: 300 steps/s
    (out / "drive_50mN" / "sb3_dqn" / "meta.json").write_text(json.dumps(meta))
    eps = load_records(get_setting("epsilon_greedy", "drive_50mN"), "smoke", out, world="drive_50mN")
    pr = eps.meta["protocol"]
    mine = pr["runs"] * pr["episodes"] * pr["steps_per_episode"] / eps.meta["train_seconds"]
    speed = speed_sentence("drive_50mN", eps, out)
    assert "SB3 300 env steps/s" in speed and f"epsilon-greedy, {mine:.0f} env steps/s" in speed
    assert f"{mine / 300:.1f}x SB3" in speed
    assert "SB3 300 env steps/s" in speed_sentence("drive_50mN", None, out) and "x SB3" not in speed_sentence(
        "drive_50mN", None, out)
    assert "Optuna, 5 trials" in text and "found at best 31.2 %" in text and "train frequency 1" in text
    assert "mattered most: train_frequency (PED-ANOVA 0.70)" in text


def test_a_claim_not_run_names_the_world_of_its_table(results):
    """A claim whose settings are both pending is labelled with the world of the records it is judged among, not
    with the first world's name."""
    from famula_lib.experiments.reading.claims import claims_rows

    out, _ = results
    records, _ = chosen_world_records("drive_50mN", "smoke", out=out)
    rows = claims_rows({"goal": records["goal"]})
    assert {r[2] for r in rows} == {"drive_50mN"} and any(r[-1] == "not run" for r in rows)


def test_the_summary_names_the_sensitivity_claims_under_their_verdicts(results, monkeypatch):
    """The reproducibility summary's sentences on the replay-100,000 study: pending without records; with some,
    how many are in, both readings' averages, and the judged claims split by verdict (the study's records are
    8 runs x 100 episodes, so the fixture's smoke records stand in for them here)."""
    from famula_lib.experiments.paper.summary import sensitivity_sentences
    from famula_lib.experiments.studies import learnability as cw

    out, _ = results
    monkeypatch.setattr(cw, "sensitivity_records", lambda world, seed=0, out=None: ({}, ["goal"]))
    pending = (" The claims under the sensitivity study in `drive_50mN` (a replay of 100,000 instead of the paper's "
               "1500, a named deviation) are pending.")
    assert sensitivity_sentences("drive_50mN", out) == (pending, "")
    records, _ = chosen_world_records("drive_50mN", "smoke", out=out)
    learners = {n: r for n, r in records.items() if n != "random"}
    monkeypatch.setattr(cw, "sensitivity_records", lambda world, seed=0, out=None: (learners, ["dropout"]))
    held, failed = sensitivity_sentences("drive_50mN", out)
    assert "2 of 3 learning settings so far, dropout pending" in held and "greedy: goal " in held
    c4 = "C4 " in held or "C4 " in failed  # C4 (goal against all three rewards) is judged: both are in
    assert c4 and "C7 " not in held + failed  # C7 needs epsilon_greedy: not judged, so in neither list
