"""Table I in the chosen world (famula_lib/experiments/chosen_world.py): finished settings are shown, pending ones
are named and their claims read "not run", the first world's column group sits beside it, and nothing is shown
before the rule's choice is final. Profile smoke in a temporary results folder."""

from __future__ import annotations

import json

import pytest

from famula_lib.experiments.chosen_world import (
    chosen_world,
    chosen_world_markdown,
    chosen_world_records,
    side_by_side_rows,
)
from famula_lib.experiments.records import run_setting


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


def test_nothing_before_the_choice_is_final(tmp_path, results):
    _, first = results
    (tmp_path / "learnability").mkdir()
    (tmp_path / "learnability" / "choice.json").write_text(json.dumps({"chosen_world": "drive_50mN", "final": False}))
    assert chosen_world(tmp_path) is None
    assert "has not made a final choice" in "\n".join(chosen_world_markdown(first, "smoke", out=tmp_path))


def test_the_sensitivity_study_is_named_pending_until_it_runs(results):
    from famula_lib.experiments.chosen_world import sensitivity_markdown, sensitivity_records

    out, _ = results
    records, pending = sensitivity_records("drive_50mN", out=out)
    assert records == {} and "random" not in pending and len(pending) == 7
    text = "\n".join(sensitivity_markdown("drive_50mN", out=out))
    assert "0 of 7 settings finished" in text and "--profile sensitivity_long --variant replay100k" in text
