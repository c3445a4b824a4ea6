"""Reference policies that calibrate the world's difficulty before any learning (notebook 01).

* :class:`RandomPolicy` picks one of the 6 actions uniformly: the floor a learner must rise above.
* :class:`ScriptedPolicy` reads the true physical state (which the robot never sees) and does what a person would:
  go to the long hand's outer end, behind it, and push it along its circle. It is the ceiling a learner could reach.

:func:`evaluate_policy` scores either over whole episodes with fixed seeds.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ACTION_ANGLES_DEG, NOTHING, ClockTableEnv, episode_score

__all__ = ["RandomPolicy", "ScriptedPolicy", "evaluate_policy"]

_DIRECTIONS = np.array([[math.cos(math.radians(a)), math.sin(math.radians(a))] for a in ACTION_ANGLES_DEG])


class RandomPolicy:
    """Uniformly random actions from its own generator (seeded)."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)

    def __call__(self, env: ClockTableEnv, obs: np.ndarray) -> int:
        return int(self.rng.integers(6))


class ScriptedPolicy:
    """Pushes the long hand counter-clockwise from behind its outer end, reading the true state of ``env.world``.

    A velocity controller: it wants the fingertip at the *push point* (just behind the hand, at ``grip`` of its length)
    moving along the hand's circle at ``push_speed``; each step it takes the action whose direction best matches the
    velocity change it wants, or does nothing when it is close enough.
    """

    def __init__(self, grip: float = 0.92, push_speed: float = 0.12, gain: float = 4.0) -> None:
        self.grip, self.push_speed, self.gain = grip, push_speed, gain
        self._still = 0  # consecutive steps without fingertip or hand motion
        self._escape = 0  # steps left of backing away from the clock after getting stuck

    def __call__(self, env: ClockTableEnv, obs: np.ndarray) -> int:
        world, p = env.world, env.params
        cx, cy = p.centre
        theta = world.hand_angles[0]
        radial = np.array([math.cos(theta), math.sin(theta)])
        tangent = np.array([-radial[1], radial[0]])  # counter-clockwise along the hand's circle
        rho = self.grip * p.long_hand_length
        behind = p.fingertip_radius + p.hand_radius
        target = np.array([cx, cy]) + rho * radial - behind * tangent
        pos = np.array(world.fingertip_position)
        vel = np.array(world.fingertip_velocity)
        offset = target - pos
        rel = pos - np.array([cx, cy])
        turning = abs(world.hand_angular_velocities[0]) > p.moving_threshold
        self._still = self._still + 1 if (np.hypot(*vel) < 0.01 and not turning) else 0
        if self._still >= 3:  # blocked (e.g. pushing at the pin): back away from the centre for a while
            self._escape, self._still = 8, 0
        if self._escape > 0:
            self._escape -= 1
            desired = 0.15 * rel / max(float(np.hypot(*rel)), 1e-9)
        elif np.hypot(*offset) < 0.5 * behind:  # in position: push along the circle, holding the radius
            radius_error = rho - float(rel @ radial)
            desired = self.push_speed * tangent + self.gain * radius_error * radial
        else:  # approach the push point; from the hand's far side, go round its outer end first
            ahead = float(rel @ tangent) > 0
            inside = float(np.hypot(*rel)) < p.long_hand_length + 2 * p.fingertip_radius
            if ahead and inside:
                waypoint = np.array([cx, cy]) + (p.long_hand_length + 2.5 * p.fingertip_radius) * radial
            else:
                waypoint = target
            desired = self.gain * (waypoint - pos)
            speed = np.hypot(*desired)
            if speed > 0.2:
                desired *= 0.2 / speed
        change = desired - vel
        if np.hypot(*change) < 0.02:
            return NOTHING
        return int(np.argmax(_DIRECTIONS @ change))


def evaluate_policy(
    make_policy: Callable[[int], Callable[[ClockTableEnv, np.ndarray], int]],
    n_episodes: int = 25,
    seed: int = 0,
    steps: int = 1500,
    n_rays: int = 5,
    params: ClockParams | None = None,
) -> np.ndarray:
    """Scores (percent) of ``n_episodes`` episodes in the world of ``params`` (default ``ClockParams()``); episode i
    resets with seed ``seed + i`` and uses ``make_policy(seed + i)``. Returns an array of shape (n_episodes,)."""
    if n_episodes < 1 or steps < 1:
        raise ValueError("n_episodes and steps must be >= 1")
    env = ClockTableEnv(n_rays=n_rays, max_steps=steps, params=params)
    scores = np.empty(n_episodes)
    for i in range(n_episodes):
        policy = make_policy(seed + i)
        obs, _ = env.reset(seed=seed + i)
        moving = np.zeros(steps, dtype=bool)
        for t in range(steps):
            obs, _, _, _, info = env.step(policy(env, obs))
            moving[t] = info["moving"]
        scores[i] = episode_score(moving)
    return scores
