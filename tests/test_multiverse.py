"""Issue "robust" ("Is it our world?"): the rule that picks the multiverse's points, the verdict across its points,
the secondary readings and the claims not judged before: every outcome on synthetic records
(registry/multiverse_plan.py, reading/multiverse_rules.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _fakes import C, FakeRecords, runs

from famula_lib.experiments.reading.multiverse_rules import (
    PointReading,
    across_verdict,
    c6_best_verdict,
    c9_differentiation_verdict,
    c10b_signed_verdict,
    floor_adjusted_compare,
    highest_max_verdict,
    map_point_rows,
    multiverse_points,
    point_is_learnable,
    quarter_verdict,
    spread_verdict,
)
from famula_lib.experiments.registry.multiverse_plan import (
    LEVEL_FLOOR,
    SEED,
    MultiversePoint,
    training_order,
)
from famula_lib.experiments.registry.settings import get_protocol


# --------------------------------------------------------------------------------------------------- points
def test_the_point_rule_keeps_learnable_points_and_leaves_out_the_table_points():
    rows = [
        {"world": "w_low", "variant": "faithful", "best": 29.4, "random": 5.0},  # below half the paper's level
        {"world": "w_edge", "variant": "faithful", "best": 29.5, "random": 19.9},  # both conditions just met
        {"world": "w_chance", "variant": "replay100k", "best": 80.0, "random": 20.0},  # random not below 20 %
        {"world": "drive_50mN", "variant": "replay100k", "best": 32.0, "random": 7.8},  # a table point
        {"world": "w_edge", "variant": "replay100k", "best": 60.0, "random": 19.9},
    ]
    assert multiverse_points(rows) == [MultiversePoint("w_edge", "faithful"), MultiversePoint("w_edge", "replay100k")]
    assert LEVEL_FLOOR == 29.5 and point_is_learnable(29.5, 19.99) and not point_is_learnable(29.49, 1.0)
    with pytest.raises(ValueError, match="unknown memory"):
        multiverse_points([{"world": "w", "variant": "replay5k", "best": 50.0, "random": 1.0}])


def test_on_the_committed_map_the_rule_picks_its_points_from_the_records():
    rows = map_point_rows()
    assert {(p.world, p.variant) for p in multiverse_points(rows)} == {  # as docs/preregistration.md says
        ("drive_75mN", "faithful"), ("drive_100mN", "faithful"), ("drive_75mN", "replay100k"),
        ("drive_100mN", "replay100k")}
    stage1 = {(r["world"], r["variant"]): r for r in rows}
    assert point_is_learnable(**{k: stage1[("drive_50mN", "replay100k")][k] for k in ("best", "random")})
    assert not point_is_learnable(**{k: stage1[("drive_50mN", "faithful")][k] for k in ("best", "random")})


def test_the_training_order_puts_the_long_memory_first_and_the_random_policy_once_per_world():
    order = training_order([MultiversePoint("w1", "faithful"), MultiversePoint("w1", "replay100k"),
                            MultiversePoint("w2", "replay100k")])
    assert order[0] == (MultiversePoint("w1", "faithful"), "random")
    assert order[1] == (MultiversePoint("w1", "replay100k"), "goal_tutoring_penalty")
    assert [s for _, s in order].count("random") == 2 and len(order) == 2 + 3 * 7
    assert [p.variant for p, s in order if s != "random"][:14] == ["replay100k"] * 14
    p = get_protocol("multiverse")
    assert (p.runs, p.episodes, p.steps_per_episode, SEED) == (10, 100, 1500, 200)


# --------------------------------------------------------------------------------------------------- across
@pytest.mark.parametrize(("points", "verdict"), [
    ([("reproduced", C(-.4, -.5, -.3)), ("reproduced", C(-.35, -.5, -.2))], "reproduced everywhere"),
    ([("reproduced", C(-.4, -.5, -.3)), ("not reproduced", C(.1, .05, .2))], "depends on the world"),
    ([("direction only", C(-.1, -.15, -.05)), ("not reproduced", C(.1, .05, .2))], "depends on the world"),
    ([("reproduced", C(-.4, -.5, -.3)), ("inconclusive", C(-.2, -.45, .05))], "reproduced where: A"),
    ([("direction only", C(-.1, -.15, -.05)), ("direction only", C(-.1, -.2, -.02))], "direction only everywhere"),
    ([("not reproduced", C(-.02, -.1, .05)), ("direction only", C(-.1, -.2, -.05))], "not reproduced anywhere"),
    ([("inconclusive", C(-.2, -.45, .05)), ("not reproduced", C(0, -.1, .1))], "inconclusive"),
])
def test_every_outcome_of_the_verdict_across_the_multiverse(points, verdict):
    readings = [PointReading(label, v, c) for label, (v, c) in zip("AB", points)]
    assert across_verdict(readings, paper_effect=-0.36) == verdict


def test_across_without_records_and_for_a_claim_without_a_number():
    assert across_verdict([PointReading("A", "not run", None)], -0.36) == "not run"
    nr = [PointReading(x, "not reproduced", C(.05, .02, .09)) for x in "AB"]
    assert across_verdict(nr, None) == "not reproduced anywhere"
    assert across_verdict([nr[0], PointReading("B", "inconclusive", C(0, -.2, .05))], None) == "inconclusive"


# --------------------------------------------------------------------------------------------------- secondary
def test_the_effect_above_the_floor_removes_the_random_policys_share_from_both_levels():
    a, b, r = runs(40.0, 1.0, seed=1), runs(50.0, 1.0, seed=2), runs(10.0, 0.5, seed=3)
    c = floor_adjusted_compare(a, b, r)
    assert c.difference == pytest.approx(30 / 40 - 1) and c.ci_low < c.difference < c.ci_high
    assert math.isnan(floor_adjusted_compare(a, runs(9.0, seed=4), r).difference)  # B not above the floor


@pytest.mark.parametrize(("l1", "verdict"), [(1.60, "reproduced"), (1.690, "smaller than counts"),
                                             (1.76, "not reproduced"), (1.7034, "inconclusive")])
def test_every_outcome_of_c9_with_a_smallest_effect_that_counts(l1, verdict):
    none = runs(1.705, 0.002, seed=5)
    got, c = c9_differentiation_verdict(runs(l1, 0.05 if verdict == "inconclusive" else 0.002, seed=6), none)
    assert got == verdict, c


@pytest.mark.parametrize(("c", "verdict"), [(C(-.03, -.06, -.01), "reproduced"),
                                            (C(.02, -.04, .07), "equivalent, not worse"),
                                            (C(.035, .01, .06), "not reproduced"),
                                            (C(-.2, -.3, -.12), "not reproduced"),
                                            (C(-.05, -.15, .02), "inconclusive")])
def test_every_outcome_of_c10b_with_its_sign(c, verdict):
    assert c10b_signed_verdict(c, 0.10) == verdict


@pytest.mark.parametrize(("best", "goal", "verdict"), [(C(.1, .05, .15), C(.2, .1, .3), "reproduced"),
                                                       (C(.1, .05, .15), C(.02, -.03, .07), "inconclusive"),
                                                       (C(.1, .05, .15), C(-.1, -.15, -.05), "not reproduced")])
def test_every_outcome_of_c6_as_best_among_the_reward_settings(best, goal, verdict):
    assert c6_best_verdict(best, goal) == verdict


# --------------------------------------------------------------------------------------------------- new claims
def test_every_outcome_of_the_highest_maximum_score():
    others = {n: runs(50.0, 2.0, 25, seed=i) for i, n in enumerate(["goal", "goal_tutoring_penalty", "l2"])}
    high = {**others, "goal_tutoring": runs(60.0, 2.0, 25, seed=9)}
    low = {**others, "goal_tutoring": runs(30.0, 2.0, 25, seed=9)}
    assert highest_max_verdict(high)[0] == "reproduced"
    assert highest_max_verdict(low) == ("not reproduced", 0.0)
    # P about a third, far from a half and from chance (a quarter): goal + tutoring's runs close under two rivals'
    near = {"goal": runs(50.0, 2.0, 25, seed=1), "l2": runs(50.0, 2.0, 25, seed=2),
            "goal_tutoring_penalty": runs(40.0, 2.0, 25, seed=3), "goal_tutoring": runs(50.0, 2.0, 25, seed=4)}
    verdict, p = highest_max_verdict(near)
    assert 0.28 < p < 0.42 and verdict == "inconclusive"
    with pytest.raises(ValueError):
        highest_max_verdict(others)


@pytest.mark.parametrize(("sd", "verdict"), [(3.2, "reproduced"), (8.0, "larger spread"), (0.8, "smaller spread")])
def test_every_outcome_of_the_spread(sd, verdict):
    got, (cv, low, high) = spread_verdict(runs(59.0, sd, 25, seed=11), 3.16, 59.0)
    assert got == verdict and low <= cv <= high


@pytest.mark.parametrize(("top", "verdict"), [(0.25, "reproduced"), (0.05, "fewer than stated"),
                                              (0.7, "more than stated")])
def test_every_outcome_of_c2s_quarter(top, verdict):
    assert quarter_verdict(np.array([0.01, top, 0.02])) == verdict
    assert quarter_verdict(np.array([])) == "no data"


def test_the_command_line_prints_the_multiverse_in_its_order(capsys):
    from famula_lib.experiments.command.cli import main
    from famula_lib.experiments.registry.multiverse_plan import multiverse_commands

    assert main(["plan", "multiverse"]) == 0
    lines = capsys.readouterr().out.splitlines()
    points = multiverse_points(map_point_rows())
    *sweeps, reading = lines
    assert sweeps == [" ".join(c) for c in multiverse_commands(points)]
    assert len(sweeps) == len(training_order(points)) + 3  # and the C2 / C3 twins beside their reference
    assert all("--profile multiverse" in line and "--seed 200" in line for line in sweeps)
    assert reading == "python -m famula_lib.experiments.studies.learning_networks --if-missing"  # the twins' reading


def test_plan_run_runs_the_commands_in_order_and_stops_at_the_first_that_fails(monkeypatch, capsys, tmp_path):
    from famula_lib.experiments.command import cli

    log = tmp_path / "log"
    step = "import sys; open(sys.argv[1], 'a').write(sys.argv[2]); sys.exit(int(sys.argv[3]))"
    plan = [["python", "-c", step, str(log), name, status] for name, status in (("a", "0"), ("b", "3"), ("c", "0"))]
    monkeypatch.setattr(cli, "_plan", lambda study: plan)
    assert cli.main(["plan", "multiverse", "--run"]) == 3
    assert log.read_text() == "ab"  # c never ran
    out, err = capsys.readouterr()
    assert "[1/3] python -c" in out and "[2/3] failed with exit status 3" in err
    assert cli.main(["plan", "trust", "--run"]) == 3 and log.read_text() == "abab"  # run again: from the start


# --------------------------------------------------------------------------------------------------- the section
def _point(world, variant, levels, table=False, episodes=12):
    """A point of the multiverse: per setting 10 runs (``runs``: mean exactly its level, sd 1), each run the same
    score in every one of ``episodes`` episodes, greedy a third of it, entropy near a hand 1.7 nats (the best
    configuration's 1.5: C9 holds), 1.75 elsewhere, and visits spread over a 4 x 4 grid (the same for every
    setting: C8 does not hold)."""
    from famula_lib.experiments.paper.multiverse_report import Point

    rng = np.random.default_rng(7)
    records = {}
    for k, (name, level) in enumerate(levels.items()):
        s = np.repeat(runs(level, 1.0, 10, seed=k)[:, None], episodes, axis=1)
        near = (1.5 if name == "goal_tutoring_penalty" else 1.7) + rng.normal(0, 0.01, s.shape)
        records[name] = FakeRecords(scores=s, greedy_scores=s / 3, entropy_near=near, entropy_far=np.full(s.shape, 1.75),
                                    positions=rng.poisson(20.0, (10, episodes, 4, 4)))
        records[name].meta.update(protocol={"steps_per_episode": 1500}, train_seconds=1800.0 + 360.0 * k,
                                  chunks=[{"host": "vm"}])  # what the cost table reads
    return Point(MultiversePoint(world, variant), table, records)


LEVELS = {"random": 8.0, "goal_tutoring_penalty": 50.0, "goal": 30.0, "goal_tutoring": 45.0,
          "epsilon_greedy": 35.0, "no_regularization": 45.0, "l2": 48.0, "dropout": 5.0}


def test_the_section_reads_each_claim_at_every_point_and_across_them():
    from famula_lib.experiments.paper.multiverse_report import (
        MULTIVERSE_HEADING,
        across_rows,
        by_memory,
        multiverse_answer,
        multiverse_figure,
        multiverse_markdown,
    )

    a = _point("drive_50mN", "replay100k", LEVELS, table=True)
    b = _point("drive_75mN", "replay100k", {**LEVELS, "goal": 52.0})  # C4 the other way round here
    c = _point("drive_100mN", "faithful", {"random": 15.0})  # pending: only the random policy
    d = _point("drive_50mN", "faithful", {**LEVELS, "goal": 80.0}, table=True)  # fails the point rule: beside
    d.learnable = False
    rows = {r[0]: r for r in across_rows([a, b, c])}
    assert rows["C4"][-1] == "depends on the world" and rows["C4"][3] == "-"
    assert rows["C11"][-1].startswith(("direction only everywhere", "reproduced"))
    assert rows["C9"][-1] == "reproduced everywhere" and rows["C9"][1].endswith("nats: reproduced")
    assert rows["C8"][-1] == "not reproduced anywhere" and rows["C8"][3] == "-"
    assert [r[0] for r in across_rows([a, b, c], "greedy")] == ["C4", "C5", "C6", "C7", "C10a", "C10b", "C11"]
    assert across_rows([a, c, d])[0][-1] == across_rows([a, c])[0][-1]  # a point beside changes no verdict
    answer = multiverse_answer([a, b, c, d])
    assert answer.startswith("Across the 3 points of the multiverse where the paper's learner learns (2 with the "
                             "best configuration recorded)")
    assert "depends on the world: C4" in answer and answer.endswith("Still pending (world/replay): 100mN/1500.")
    lines = multiverse_markdown(points=[a, b, c, d], figure_links=False)
    assert lines[0].startswith(MULTIVERSE_HEADING) and lines[2] == answer and lines[4] == by_memory([a, b, c, d])
    assert "at replay 100,000 (50mN/100k, 75mN/100k): depends on the world: C4" in lines[4]
    assert "at replay 1500 (100mN/1500): not run: C4" in lines[4]  # the pending point, alone at its memory
    text = "\n".join(lines)
    assert "| claim | 50mN/100k | 75mN/100k | 100mN/1500 | 50mN/1500 (beside) | across the multiverse |" in text
    assert "(highest: goal_tutoring_penalty," in text
    assert "| 100mN/1500 | 1 of 8 | 0.5 | 0.2 | vm |" in text  # the cost table: the random policy alone
    fig = multiverse_figure([a, b, c])
    assert len(fig.axes) == 10 and [ax.get_title() for ax in fig.axes[-3:-1]] == ["C8", "C9"]


def test_the_cost_of_each_point_is_read_from_its_records_meta():
    from famula_lib.experiments.paper.multiverse_report import cost_rows

    full = _point("drive_75mN", "replay100k", LEVELS)  # 8 settings, 1800 + 360 k s each, 10 x 12 x 1500 steps
    part = _point("drive_100mN", "faithful", {"random": 15.0, "goal": 20.0})
    part.records["goal"].meta["chunks"] = [{"host": "vm"}, {"host": "gpu-box"}]
    rows = cost_rows([full, part])
    hours = sum(1800.0 + 360.0 * k for k in range(8)) / 3600
    assert rows[0] == ["75mN/100k", "8 of 8", f"{hours:.1f}", f"{8 * 10 * 12 * 1500 / 1e6:.1f}", "vm"]
    assert rows[1] == ["100mN/1500", "2 of 8", f"{(1800 + 2160) / 3600:.1f}", "0.4", "gpu-box, vm"]


def test_a_world_the_multiverse_ran_says_so_where_table_i_has_not_run(tmp_path):
    """Where the re-read's world has complete multiverse records, the prose that says Table I has not been run there
    adds that its settings ran there at 10 runs; a world without them (or an incomplete record) adds nothing."""
    import json

    from famula_lib.experiments.paper.multiverse_report import multiverse_note

    assert multiverse_note("drive_100mN", tmp_path) == ""
    record = tmp_path / "drive_100mN" / "multiverse" / "goal"
    record.mkdir(parents=True)
    (record / "meta.json").write_text(json.dumps({"complete": False}))
    assert multiverse_note("drive_100mN", tmp_path) == ""
    (record / "meta.json").write_text(json.dumps({"complete": True}))
    assert multiverse_note("drive_100mN", tmp_path) == (
        " at 25 runs (its settings ran there at 10 runs in the multiverse: \"Is it our world?\")")
