"""The learnability rule (issue 8) on synthetic maps, the map's plan, and worlds as data."""

from __future__ import annotations

import numpy as np
import pytest

from famula_lib.experiments.reading.learnability_rule import (
    MapPoint,
    NoLearnableWorld,
    choose_world,
    is_rising,
    train_reading,
)
from famula_lib.experiments.registry.learnability_plan import stage1_tasks, stage2_goal_tasks, stage2_tasks
from famula_lib.experiments.registry.worlds import WORLDS, get_world


def test_the_rule_picks_the_eligible_point_closest_to_59():
    points = [MapPoint("a", random=3, best=10), MapPoint("b", random=9, best=45), MapPoint("c", random=14, best=70),
              MapPoint("d", random=25, best=59)]  # d is closest but its random policy is above 20 %
    assert choose_world(points) == "c"  # |70 - 59| = 11 < |45 - 59| = 14; d is closer still but not eligible

def test_the_rule_uses_distance_not_order():
    points = [MapPoint("a", random=3, best=40), MapPoint("b", random=9, best=62), MapPoint("c", random=14, best=70)]
    assert choose_world(points) == "b"
    assert choose_world(points, target=38.0) == "a"


def test_the_rule_passes_over_a_closer_point_that_does_not_learn():
    # as on the committed map: the faster drive is nearer 59 % but below twice its random policy
    points = [MapPoint("slow", random=7.8, best=17.9), MapPoint("fast", random=19.4, best=35.3)]
    assert choose_world(points) == "slow"
    assert choose_world([MapPoint("slow", random=7.8, best=15.0), MapPoint("fast", random=19.4, best=40.0)]) == "fast"


def test_the_rule_excludes_worlds_where_chance_is_high():
    points = [MapPoint("a", random=3, best=5), MapPoint("d", random=25, best=59)]
    with pytest.raises(NoLearnableWorld, match="2x its random"):
        choose_world(points)  # a does not learn (5 < 2 x 3); d is not eligible
    with pytest.raises(NoLearnableWorld, match="below 20"):
        choose_world([MapPoint("d", random=25, best=59)])


def test_the_rule_refuses_when_nothing_learns_beyond_twice_random():
    with pytest.raises(NoLearnableWorld, match="replay size is the next axis"):
        choose_world([MapPoint("a", random=3, best=5.9), MapPoint("b", random=9, best=17)])


def test_train_reading_and_rising():
    scores = np.tile(np.arange(40, dtype=float), (4, 1))
    np.testing.assert_allclose(train_reading(scores), np.full(4, 34.5))
    assert is_rising(scores)
    assert not is_rising(np.full((4, 40), 20.0))
    with pytest.raises(ValueError):
        is_rising(np.zeros((4, 30)))
    with pytest.raises(ValueError):
        train_reading(np.zeros((4, 5)))


def test_stage2_only_where_eligible_and_rising():
    summary = {"w1": {"random": 3, "best": 10, "rising": True}, "w2": {"random": 30, "best": 40, "rising": True},
               "w3": {"random": 5, "best": 20, "rising": False}}
    assert [t.world for t in stage2_tasks(summary)] == ["w1"]
    assert all(t.profile == "map_long" and t.setting == "goal_tutoring_penalty" for t in stage2_tasks(summary))
    many = {f"w{i}": {"random": 5, "best": b, "rising": True} for i, b in enumerate((3.0, 40.0, 12.0, 30.0, 7.0))}
    assert [t.world for t in stage2_tasks(many)] == ["w1", "w3"]  # successive halving: the top 2, highest first
    assert [t.world for t in stage2_tasks(many, keep=None)] == ["w1", "w3", "w2", "w4", "w0"]


def test_goal_long_covers_every_stage2_point_not_only_the_first_cut():
    many = {f"w{i}": {"random": 5, "best": b, "rising": True} for i, b in enumerate((3.0, 40.0, 12.0, 30.0, 7.0))}
    many["hi"] = {"random": 25, "best": 50, "rising": True}  # not eligible: its random policy is above 20 %
    tasks = stage2_goal_tasks(many)
    assert [t.world for t in tasks] == ["w1", "w3", "w2", "w4", "w0"]
    assert all(t.profile == "map_long" and t.setting == "goal" for t in tasks)


def test_the_plan_covers_every_point_on_the_maps_own_seed():
    tasks = stage1_tasks()
    worlds = {t.world for t in tasks}
    assert worlds == {w for w in WORLDS if w.startswith("drive_")}
    assert {t.seed for t in tasks} == {100}  # disjoint from Table I's seed 0
    assert {(t.world, t.variant) for t in tasks if t.variant != "faithful"} == {
        ("drive_25mN", "replay100k"), ("drive_50mN", "replay100k"), ("drive_75mN", "replay100k"),
        ("drive_50mN", "tf4"), ("drive_75mN", "tf4")}


def test_worlds_registry():
    assert get_world("plausible").params == get_world("drive_25mN").params
    assert get_world("plausible").fingerprint() == get_world("drive_25mN").fingerprint()
    assert get_world("drive_50mN").fingerprint() != get_world("plausible").fingerprint()
    forces = [w.params.fingertip_force for n, w in WORLDS.items() if n.startswith("drive_")]
    assert forces == sorted(forces) and forces[0] == 0.025 and forces[-1] == 0.15
    with pytest.raises(ValueError, match="valid worlds are"):
        get_world("mars")
