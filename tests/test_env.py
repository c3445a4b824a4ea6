"""The Gymnasium environment, driven through its public API: spaces, episodes, rewards, determinism, bad input."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import famula_lib  # noqa: F401  (registers famula/ClockTable-v0)
from famula_lib.world.clock import ClockParams
from famula_lib.world.env import NOTHING, ClockTableEnv, episode_score
from famula_lib.world.rewards import RewardParams

P = ClockParams()
CX, CY = P.centre
UP = 1  # 72 degrees: the action closest to "up"
RIGHT, LEFT_DOWN, RIGHT_DOWN = 0, 3, 4


def test_check_env_passes_without_warnings():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(gym.make("famula/ClockTable-v0", render_mode="rgb_array").unwrapped)
        check_env(gym.make("famula/ClockTable-v0", n_rays=10).unwrapped)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("n_rays", [5, 10])
def test_spaces_and_episode_length_through_gymnasium_make(n_rays):
    env = gym.make("famula/ClockTable-v0", n_rays=n_rays)
    assert env.action_space == gym.spaces.Discrete(6)
    assert env.observation_space.shape == (2 * n_rays,) and env.observation_space.dtype == np.float32
    obs, info = env.reset(seed=1)
    assert obs.shape == (2 * n_rays,) and obs.dtype == np.float32
    np.testing.assert_array_equal(obs[:n_rays], obs[n_rays:])  # o_{-1} = o_0 at reset
    assert {k: info[k] for k in ("moving", "active", "near_hand", "area_size")} == {
        "moving": False, "active": False, "near_hand": False, "area_size": (0.32, 0.32)}
    x, y = info["fingertip_position"]
    assert 0 < x < 0.32 and 0 < y < 0.32
    previous = obs
    for t in range(1500):
        obs, _reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        np.testing.assert_array_equal(obs[:n_rays], previous[n_rays:])  # s_t = o_{t-1} (+) o_t
        previous = obs
        assert not terminated and truncated == (t == 1499)
        assert {"moving", "active", "hand_moving", "goal", "tutoring", "boundary_penalty", "stall_penalty"} <= set(info)
        assert isinstance(info["moving"], bool) and isinstance(info["active"], bool)
        assert not info["active"] or info["moving"]


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, r, _term, _trunc, info = env.step(int(a))
        out.append((obs.copy(), r, info))
    return out


def assert_same(a, b):
    np.testing.assert_array_equal(a[0], b[0])
    for (o1, r1, i1), (o2, r2, i2) in zip(a[1:], b[1:]):
        np.testing.assert_array_equal(o1, o2)
        assert r1 == r2 and i1 == i2


def test_determinism_same_seed_same_episode_also_on_a_reused_instance():
    actions = np.random.default_rng(0).integers(6, size=1500)
    first = rollout(ClockTableEnv(), 7, actions)
    assert_same(first, rollout(ClockTableEnv(), 7, actions))
    reused = ClockTableEnv()
    rollout(reused, 3, actions[:700])  # other episodes on the same instance first
    rollout(reused, 4, actions[::-1])
    assert_same(first, rollout(reused, 7, actions))
    other = rollout(ClockTableEnv(), 8, actions)
    assert not np.array_equal(first[0], other[0])


def test_reset_options_place_the_scene_exactly_and_unknown_keys_are_refused():
    env = ClockTableEnv()
    env.reset(seed=0, options={"fingertip_position": (0.05, 0.06), "hand_angles": (0.5, 2.0)})
    assert env.world.fingertip_position == pytest.approx((0.05, 0.06))
    assert env.world.hand_angles == pytest.approx((0.5, 2.0))
    with pytest.raises(ValueError, match="unknown reset option.*valid options"):
        env.reset(options={"finger_position": (0.05, 0.05)})
    with pytest.raises(ValueError, match="hand_angles"):
        env.reset(options={"hand_angles": (0.5,)})


def test_random_starts_lie_off_the_clock_and_inside_the_area():
    env = ClockTableEnv()
    for seed in range(50):
        env.reset(seed=seed)
        assert min(env.world.surface_distance_to_hand(0), env.world.surface_distance_to_hand(1)) > 0.01
        x, y = env.world.fingertip_position
        assert 0 < x < P.area_width and 0 < y < P.area_height


def test_bad_actions_and_arguments_are_clear_errors():
    env = ClockTableEnv()
    env.reset(seed=0)
    for bad in (6, -1):
        with pytest.raises(ValueError, match="0..5"):
            env.step(bad)
    for bad in (1.0, "1", None, True, np.array([1, 2])):
        with pytest.raises(TypeError, match="integer"):
            env.step(bad)
    env.step(np.int64(2))
    env.step(np.array(3))
    with pytest.raises(ValueError, match="n_rays"):
        ClockTableEnv(n_rays=0)
    with pytest.raises(ValueError, match="max_steps"):
        ClockTableEnv(max_steps=0)
    with pytest.raises(ValueError, match="unknown reward term.*valid terms"):
        ClockTableEnv(rewards=("goal", "curiosity"))
    with pytest.raises(ValueError, match="render_mode"):
        ClockTableEnv(render_mode="human")
    with pytest.raises(ValueError, match="area_height"):
        ClockTableEnv(params=ClockParams(area_height=-1.0))


def test_goal_derived_reward_each_step_a_hand_moves():
    env = ClockTableEnv(rewards=("goal",))
    env.reset(options={"fingertip_position": (0.03, 0.03), "hand_angles": (0.0, math.pi)})
    env.world.spin_hand(0, 2.0)  # passive movement: the hand coasts, nobody touches it
    _, reward, _, _, info = env.step(NOTHING)
    assert info["moving"] and info["goal"] and not info["active"] and reward == 1.0
    for _ in range(100):
        _, reward, _, _, info = env.step(NOTHING)
    assert not info["moving"] and reward == 0.0


def test_active_movement_is_reported_while_the_fingertip_pushes_a_turning_hand():
    env = ClockTableEnv(rewards=())
    env.reset(options={"fingertip_position": (CX + 0.11, CY - 0.05), "hand_angles": (0.0, math.pi)})
    infos = [env.step(UP)[4] for _ in range(30)]
    assert any(i["active"] for i in infos)


def test_tutoring_reward_when_moving_towards_a_hand():
    always = RewardParams(tutoring_probability=1.0)
    env = ClockTableEnv(rewards=("tutoring",), reward_params=always)
    env.reset(options={"fingertip_position": (CX + 0.06, CY - 0.08), "hand_angles": (0.0, math.pi)})
    rewards = [env.step(UP)[1] for _ in range(4)]
    assert rewards[-1] == pytest.approx(0.15)  # moving up, towards the long hand
    env.reset(options={"fingertip_position": (CX + 0.06, CY - 0.05), "hand_angles": (0.0, math.pi)})
    away = [env.step(RIGHT_DOWN)[4]["tutoring"] for _ in range(5)]  # away from both hands
    assert not any(away[1:])
    never = ClockTableEnv(rewards=("tutoring",), reward_params=RewardParams(tutoring_probability=0.0))
    never.reset(options={"fingertip_position": (CX + 0.06, CY - 0.08), "hand_angles": (0.0, math.pi)})
    assert all(never.step(UP)[1] == 0.0 for _ in range(4))
    # with the paper's 10 %: about one approach step in ten is rewarded
    env = ClockTableEnv(rewards=("tutoring",))
    hits = 0
    for seed in range(40):
        env.reset(seed=seed, options={"fingertip_position": (CX + 0.06, CY - 0.14), "hand_angles": (0.0, math.pi)})
        hits += sum(env.step(UP)[4]["tutoring"] for _ in range(5)) > 0
    assert 5 <= hits <= 30


def test_penalty_for_pushing_out_of_the_area():
    env = ClockTableEnv(rewards=("penalty",))
    x0 = P.wall_radius + P.fingertip_radius
    env.reset(options={"fingertip_position": (0.1, x0), "hand_angles": (0.0, math.pi)})
    _, reward, _, _, info = env.step(LEFT_DOWN)  # 216 degrees: into the bottom wall
    assert info["boundary_penalty"] and reward == -1.0
    _, reward, _, _, info = env.step(UP)
    assert not info["boundary_penalty"] and reward == 0.0


def test_stall_penalty_after_more_than_ten_still_steps():
    env = ClockTableEnv(rewards=("penalty",))
    env.reset(options={"fingertip_position": (0.05, 0.05), "hand_angles": (0.0, math.pi)})
    rewards = [env.step(NOTHING)[1] for _ in range(14)]
    assert rewards[:10] == [0.0] * 10 and rewards[10:] == [-0.15] * 4
    env.step(RIGHT)
    assert env.step(RIGHT)[1] == 0.0  # moving again: no penalty


def test_reward_terms_can_be_switched_off():
    env = ClockTableEnv(rewards=())
    env.reset(seed=0)
    assert all(env.step(a)[1] == 0.0 for a in np.random.default_rng(0).integers(6, size=300))


def test_render_rgb_array_draws_the_scene_with_rays():
    env = gym.make("famula/ClockTable-v0", render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (320, 320, 3) and img.dtype == np.uint8
    assert len(np.unique(img.reshape(-1, 3), axis=0)) >= 5  # table, boundary, hands, fingertip, rays


def test_episode_score_is_the_percentage_of_moving_steps():
    assert episode_score([True, False, False, True]) == 50.0
    assert episode_score(np.zeros(1500, dtype=bool)) == 0.0
    with pytest.raises(ValueError):
        episode_score([])
