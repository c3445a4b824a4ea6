"""``famula/SetTheClock-v0`` through its public API: the clock face's mappings, targets, bad input, the reward, success,
determinism, and the two reference policies (scripted controller, random) on a few short seeded episodes."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import famula_lib
from famula_lib.world.env import NOTHING
from famula_lib.world.policies import RandomPolicy
from famula_lib.world.properties import push_turn_deg
from famula_lib.world.set_the_clock import (
    SetTheClockController,
    SetTheClockEnv,
    SetTheClockParams,
    clock_to_world,
    evaluate_setting,
    parse_target_time,
    target_clock_angles,
    world_to_clock,
)

FAR = (0.03, 0.03)  # m: a fingertip parked in a corner, well away from both hands
TASK = SetTheClockParams()


def test_registered_by_a_string_entry_point_and_check_env_passes_at_both_levels_and_observations():
    assert famula_lib.SET_THE_CLOCK_ID == "famula/SetTheClock-v0"
    assert gym.spec(famula_lib.SET_THE_CLOCK_ID).entry_point == "famula_lib.world.set_the_clock:SetTheClockEnv"
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for level in ("minute", "both"):
            for observe in ("differences", "absolute"):
                env = gym.make(famula_lib.SET_THE_CLOCK_ID, level=level, observe=observe, render_mode="rgb_array")
                check_env(env.unwrapped)
                assert env.unwrapped.level == level
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize(("observe", "extra"), [("differences", 4), ("absolute", 8)])
def test_observation_space_is_the_scans_then_the_clock_in_float32(observe, extra):
    env = SetTheClockEnv(observe=observe)
    space = env.observation_space
    assert space.shape == (10 + extra,) and space.dtype == np.float32
    np.testing.assert_array_equal(space.low, [0.0] * 10 + [-1.0] * extra)
    np.testing.assert_allclose(space.high, [env.max_distance] * 10 + [1.0] * extra, rtol=1e-6)
    obs, _ = env.reset(seed=3)
    np.testing.assert_array_equal(obs[:5], obs[5:10])  # o_{-1} = o_0 at reset, as the base task
    for _ in range(50):
        obs, *_ = env.step(env.action_space.sample())
        assert space.contains(obs)


def test_the_clock_face_mappings():
    assert target_clock_angles(3, 0) == (0.0, 90.0)
    assert target_clock_angles(6, 30) == (180.0, 195.0)
    assert target_clock_angles(0, 0) == (0.0, 0.0)  # 12 o'clock
    assert target_clock_angles(11, 55) == (330.0, 357.5)
    assert clock_to_world(0.0) == pytest.approx(math.pi / 2)  # 12 o'clock: up, +y
    assert clock_to_world(90.0) == pytest.approx(0.0)  # 3 o'clock: +x (clockwise)
    assert math.cos(clock_to_world(180.0)) == pytest.approx(0.0, abs=1e-12)
    assert math.sin(clock_to_world(180.0)) == pytest.approx(-1.0)  # 6 o'clock: down
    for theta in (0.0, 37.5, 90.0, 195.0, 359.0):
        assert world_to_clock(clock_to_world(theta)) == pytest.approx(theta)
        assert world_to_clock(clock_to_world(theta) + 4 * math.pi) == pytest.approx(theta)  # unwrapped angles
    for bad in ((12, 0), (-1, 0), (3, 60), (3.0, 0), (True, 0)):
        with pytest.raises(ValueError, match=r"0\.\.11|0\.\.59"):
            target_clock_angles(*bad)


def test_a_given_target_is_used_and_the_hands_are_the_minute_long_and_hour_short_hand():
    env = SetTheClockEnv(level="both")
    _, info = env.reset(seed=0, options={"target_time": (3, 0), "hand_angles": (0.0, 0.0), "fingertip_position": FAR})
    assert info["target_time"] == (3, 0)
    assert env.target_angles == pytest.approx((math.pi / 2, 0.0))  # minute hand at 12 (up), hour hand at 3 (+x)
    assert info["hand_errors_deg"] == pytest.approx((90.0, 0.0))  # the long hand points at 3, the short hand is set
    assert info["within_tolerance"] == (False, True) and not info["success"]
    _, info = env.reset(seed=0, options={"target_time": "6:30"})
    assert info["target_time"] == (6, 30)
    assert [world_to_clock(a) for a in env.target_angles] == pytest.approx([180.0, 195.0])
    assert parse_target_time([11, 55], TASK) == (11, 55) and parse_target_time(" 0:05 ", TASK) == (0, 5)


def test_observations_say_how_far_each_hand_is_from_its_target():
    options = {"target_time": (3, 0), "hand_angles": (0.0, 0.0), "fingertip_position": FAR}
    obs, _ = SetTheClockEnv(observe="differences").reset(seed=0, options=options)
    # minute hand at 3 (clock 90), target 12 (clock 0): theta* - theta = -90 deg; hour hand on its target
    np.testing.assert_allclose(obs[10:], [-1.0, 0.0, 0.0, 1.0], atol=1e-6)
    obs, _ = SetTheClockEnv(observe="absolute").reset(seed=0, options=options)
    # (sin, cos) of minute hand (90), hour hand (90), minute target (0), hour target (90)
    np.testing.assert_allclose(obs[10:], [1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0], atol=1e-6)


def test_drawn_targets_lie_on_the_grid_and_the_clock_never_starts_set():
    env = SetTheClockEnv(level="minute")
    times = set()
    for seed in range(60):
        _, info = env.reset(seed=seed)
        hour, minute = info["target_time"]
        assert 0 <= hour <= 11 and minute in range(0, 60, 5)
        assert info["hand_errors_deg"][0] > TASK.minute_tolerance_deg
        times.add((hour, minute))
    assert len(times) > 40  # 144 times, uniformly
    coarse = SetTheClockEnv(task=SetTheClockParams(minute_step=30))
    assert {coarse.reset(seed=s)[1]["target_time"][1] for s in range(30)} == {0, 30}


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"target_time": (3, 7)}, r"multiple of 5 in 0\.\.55"),
        ({"target_time": "3:07"}, r"multiple of 5 in 0\.\.55"),
        ({"target_time": (12, 0)}, r"hour must lie in 0\.\.11"),
        ({"target_time": "13:00"}, r"hour must lie in 0\.\.11"),
        ({"target_time": (3, 60)}, r"minute must lie in 0\.\.59"),
        ({"target_time": (-1, 0)}, r"hour must lie in 0\.\.11"),
        ({"target_time": "noon"}, r"\(hour, minute\) or an 'H:MM' string with hour in 0\.\.11"),
        ({"target_time": "3:5"}, r"'H:MM' string"),
        ({"target_time": (3, 0, 0)}, r"'H:MM' string"),
        ({"target_time": (3.0, 0)}, r"'H:MM' string"),
        ({"target_time": 3}, r"'H:MM' string"),
        ({"time": (3, 0)}, r"unknown reset option.*valid options are \['fingertip_position', 'hand_angles', 'target"),
        ({"hand_angles": (0.5,)}, r"hand_angles"),
    ],
)
def test_bad_reset_options_are_refused_naming_the_valid_range(options, message):
    env = SetTheClockEnv()
    env.reset(seed=0, options={"target_time": (1, 10)})
    with pytest.raises(ValueError, match=message):
        env.reset(seed=1, options=options)
    assert env.target_time == (1, 10)  # a refused reset leaves the task as it was


def test_bad_constructor_arguments_are_refused_naming_the_valid_values():
    with pytest.raises(ValueError, match=r"level must be one of \('minute', 'both'\)"):
        SetTheClockEnv(level="hour")
    with pytest.raises(ValueError, match=r"observe must be one of \('differences', 'absolute'\)"):
        gym.make("famula/SetTheClock-v0", observe="pixels")
    with pytest.raises(ValueError, match="must divide 60"):
        SetTheClockParams(minute_step=7)
    with pytest.raises(ValueError, match=r"minute_tolerance_deg must lie in \(0, 180\)"):
        SetTheClockParams(minute_tolerance_deg=0.0)
    with pytest.raises(ValueError, match="hold_steps must be an integer >= 1"):
        SetTheClockParams(hold_steps=0)
    with pytest.raises(ValueError, match="success_bonus must be a finite number >= 0"):
        SetTheClockParams(success_bonus=-1.0)
    with pytest.raises(TypeError, match="SetTheClockParams"):
        SetTheClockEnv(task={"hold_steps": 5})
    with pytest.raises(ValueError, match="max_steps"):
        SetTheClockEnv(max_steps=0)


def test_the_tolerances_lie_between_one_and_two_steps_of_push():
    """One time-step of push turns a hand by less than its tolerance (a careful pusher can land within it); two
    time-steps, if the fingertip lets go, by more (a blind shove overshoots): SetTheClockParams' docstring."""
    for hand, tolerance in ((0, TASK.minute_tolerance_deg), (1, TASK.hour_tolerance_deg)):
        braked, let_go = push_turn_deg(1, brake=True, hand=hand), push_turn_deg(1, brake=False, hand=hand)
        assert 0 < braked < let_go < tolerance < push_turn_deg(2, brake=False, hand=hand)
    assert push_turn_deg(1, brake=True) == pytest.approx(1.6, abs=0.1)
    assert push_turn_deg(2, brake=False) == pytest.approx(11.9, abs=0.1)


def _spun(level, hand, omega):
    """Rewards of the first two do-nothing steps after setting ``hand`` turning at ``omega`` (rad/s, world) with the
    clock at 3:00's target 90 degrees away for the minute hand and 90 degrees for the hour hand."""
    env = SetTheClockEnv(level=level)
    # 3:00: minute target up (pi/2), hour target +x (0); minute hand at +x (0), hour hand up (pi/2)
    env.reset(seed=0, options={"target_time": (3, 0), "hand_angles": (0.0, math.pi / 2), "fingertip_position": FAR})
    env.world.spin_hand(hand, omega)
    before = env.world.hand_angles[hand]
    _, reward, _, _, info = env.step(NOTHING)
    turned = env.world.hand_angles[hand] - before
    assert info["hand_moving"][hand] and not info["boundary_penalty"] and not info["stall_penalty"]
    return reward, turned


def test_progress_reward_is_positive_towards_the_target_and_negative_away():
    towards, turned = _spun("minute", 0, 2.0)  # the minute hand counter-clockwise: from 3 towards 12
    assert towards > 0 and towards == pytest.approx(TASK.progress_scale * turned)
    away, turned = _spun("minute", 0, -2.0)
    assert away < 0 and away == pytest.approx(TASK.progress_scale * turned)
    # the hour hand counts at level "both" only (from 12 clockwise towards 3: world angle decreasing)
    assert _spun("minute", 1, -2.0)[0] == 0.0
    hour, turned = _spun("both", 1, -2.0)
    assert hour > 0 and hour == pytest.approx(-TASK.progress_scale * turned)
    assert _spun("both", 1, 2.0)[0] < 0


def test_progress_wraps_through_the_far_side():
    env = SetTheClockEnv(level="minute")
    far = clock_to_world(180.0)  # target 12:00 (up); the minute hand just past 6 o'clock, turning on towards 12
    env.reset(seed=0, options={"target_time": "0:00", "hand_angles": (far + 0.02, 0.0), "fingertip_position": FAR})
    env.world.spin_hand(0, 2.0)  # counter-clockwise: the distance to 12 shrinks
    assert env.step(NOTHING)[1] > 0


def test_success_after_hold_steps_of_rest_within_tolerance_ends_the_episode_with_the_bonus():
    env = SetTheClockEnv(level="both")
    target = (clock_to_world(6 * 20) + math.radians(5.0), clock_to_world(30 * 4 + 10) - math.radians(12.0))
    env.reset(seed=0, options={"target_time": "4:20", "hand_angles": target, "fingertip_position": FAR})
    for t in range(1, TASK.hold_steps + 1):
        _, reward, terminated, truncated, info = env.step(NOTHING)
        assert info["within_tolerance"] == (True, True) and info["held_steps"] == t and not truncated
        assert terminated == info["success"] == (t == TASK.hold_steps)
        assert reward == (TASK.success_bonus if t == TASK.hold_steps else 0.0)


def test_no_success_while_a_counted_hand_is_out_of_tolerance_or_moving():
    on_target = (clock_to_world(0.0), clock_to_world(90.0 + 20.0))  # 3:00 with the hour hand 20 degrees off
    for level, expected in (("minute", True), ("both", False)):
        env = SetTheClockEnv(level=level)
        env.reset(seed=0, options={"target_time": (3, 0), "hand_angles": on_target, "fingertip_position": FAR})
        ends = [env.step(NOTHING)[2] for _ in range(TASK.hold_steps)]
        assert ends[-1] == expected and not any(ends[:-1])
    env = SetTheClockEnv(level="minute")
    env.reset(seed=0, options={"target_time": (3, 0), "hand_angles": (clock_to_world(-10.0), 0.0),
                               "fingertip_position": FAR})
    env.world.spin_hand(0, -2.0)  # clockwise, through the target and on beyond the tolerance
    infos = [env.step(NOTHING)[4] for _ in range(10)]
    passing = [i for i in infos if i["within_tolerance"][0] and i["hand_moving"][0]]
    assert passing and all(i["held_steps"] == 0 for i in passing)
    assert not any(i["success"] for i in infos) and infos[-1]["hand_errors_deg"][0] > TASK.minute_tolerance_deg


def test_truncation_at_max_steps_and_gymnasium_make_passes_it_on():
    env = gym.make("famula/SetTheClock-v0", level="both", max_steps=20)
    env.reset(seed=0)
    ends = [env.step(NOTHING)[3] for _ in range(20)]
    assert ends == [False] * 19 + [True]
    assert SetTheClockEnv(task=SetTheClockParams(max_steps=7)).max_steps == 7


def test_info_keeps_what_the_learner_reads():
    env = SetTheClockEnv(level="both")
    _, info = env.reset(seed=5)
    step_info = env.step(0)[4]
    for keys in (info, step_info):
        assert {"fingertip_position", "area_size", "near_hand", "moving", "target_time", "hand_errors_deg",
                "within_tolerance", "success"} <= set(keys)
    assert {"hand_moving", "boundary_penalty", "stall_penalty"} <= set(step_info)
    assert not step_info["goal"] and not step_info["tutoring"]  # the base task's own rewards are off


def _rollout(seed, actions, level="both"):
    env = SetTheClockEnv(level=level)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        out.append((obs, reward, terminated, truncated, info))
    return out


def test_the_same_seed_gives_the_same_episode():
    actions = np.random.default_rng(0).integers(6, size=300)
    first, again, other = _rollout(11, actions), _rollout(11, actions), _rollout(12, actions)
    assert first[0][1]["target_time"] == again[0][1]["target_time"]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:] == b[1:]
    assert not np.array_equal(first[0][0], other[0][0])


def test_the_scripted_controller_sets_the_clock_and_the_random_policy_mostly_does_not():
    seeds = range(4)
    scripted = evaluate_setting(lambda s: SetTheClockController(), seeds, level="minute")
    assert scripted.success.all() and scripted.mean_steps < 300
    both = evaluate_setting(lambda s: SetTheClockController(), seeds[:2], level="both")
    assert both.success.all()
    short = SetTheClockParams(max_steps=600)
    random = evaluate_setting(RandomPolicy, seeds, level="minute", task=short)
    assert random.success_rate <= 0.25 and (random.steps[~random.success] == 600).all()
    assert "4/4 set" in scripted.summary()
    assert "0/1 set (0.0 %), none set" in evaluate_setting(lambda s: lambda env, obs: NOTHING, [0]).summary()
