"""The environment ``famula/SetTheClock-v0``: the clock table of Section II with a target time (the task:
:mod:`famula_lib.world.set_the_clock`)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces

from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ClockTableEnv
from famula_lib.world.rewards import RewardParams
from famula_lib.world.setting_the_clock.face import (
    LEVELS,
    OBSERVATIONS,
    SetTheClockParams,
    clock_to_world,
    hand_distances,
    parse_target_time,
    target_clock_angles,
)

__all__ = ["SetTheClockEnv"]

_COUNTED: dict[str, tuple[int, ...]] = {"minute": (0,), "both": (0, 1)}  # world hand indices counted per level
_RESET_OPTIONS = frozenset({"fingertip_position", "hand_angles", "target_time"})
_DEGREES = 180.0 / math.pi


class SetTheClockEnv(ClockTableEnv):
    """The clock table with a target time: turn the counted hands to it and leave them there.

    Args:
        level: ``"minute"`` (the minute hand counts) or ``"both"`` (the minute and the hour hand).
        observe: ``"differences"`` (4 values after the scans) or ``"absolute"`` (8 values); see the module docstring.
        task: the task's magnitudes (:class:`SetTheClockParams`).
        n_rays: rays per scan (>= 1); the observation has ``2 * n_rays + 4`` (or ``+ 8``) entries.
        max_steps: time-steps per episode; ``None`` (default) takes ``task.max_steps``. (The learner's trainers pass
            ``max_steps`` to every environment they make.)
        params, reward_params, render_mode: as :class:`~famula_lib.world.env.ClockTableEnv` (the world's constants;
            the magnitudes of the base task's penalties; ``None`` or ``"rgb_array"``).
    """

    def __init__(
        self,
        level: str = "minute",
        observe: str = "differences",
        task: SetTheClockParams | None = None,
        n_rays: int = 5,
        max_steps: int | None = None,
        params: ClockParams | None = None,
        reward_params: RewardParams | None = None,
        render_mode: str | None = None,
    ) -> None:
        if level not in LEVELS:
            raise ValueError(f"level must be one of {LEVELS}, got {level!r}")
        if observe not in OBSERVATIONS:
            raise ValueError(f"observe must be one of {OBSERVATIONS}, got {observe!r}")
        self.task = task if task is not None else SetTheClockParams()
        if not isinstance(self.task, SetTheClockParams):
            raise TypeError(f"task must be a SetTheClockParams, got {type(self.task).__name__}")
        steps = self.task.max_steps if max_steps is None else max_steps
        super().__init__(n_rays=n_rays, rewards=("penalty",), max_steps=steps, params=params,
                         reward_params=reward_params, render_mode=render_mode)
        self.level, self.observe = level, observe
        self.counted = _COUNTED[level]
        self._tolerances = self.task.tolerances
        extra = 4 if observe == "differences" else 8
        scans = 2 * self.n_rays
        low = np.concatenate((np.zeros(scans), -np.ones(extra))).astype(np.float32)
        high = np.concatenate((np.full(scans, self.max_distance), np.ones(extra))).astype(np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._scan_size, self._obs_size = scans, scans + extra
        # the task's constants as plain attributes, read every step
        self._differences = observe == "differences"
        self._hour_counts = 1 in self.counted
        self._hold_steps, self._progress_scale = self.task.hold_steps, float(self.task.progress_scale)
        self._success_bonus = float(self.task.success_bonus)
        self.target_time: tuple[int, int] = (0, 0)
        self.target_angles: tuple[float, float] = (clock_to_world(0.0), clock_to_world(0.0))  # world, rad
        self._distances = (0.0, 0.0)
        self._held = 0

    # ------------------------------------------------------------------------------------------------ Gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode. ``options`` may hold ``target_time`` (``(hour, minute)`` or ``"H:MM"``),
        ``fingertip_position`` (x, y in m) and ``hand_angles`` (long, short, world radians). What it leaves out is
        drawn from ``self.np_random``, in this order: the target uniformly from the grid's 12 x 60 / minute_step times;
        the hand angles uniformly on [0, 2 pi), drawn again while the clock would already count as set; the fingertip
        as in the base task."""
        options = dict(options or {})
        unknown = set(options) - _RESET_OPTIONS
        if unknown:
            raise ValueError(f"unknown reset option(s) {sorted(unknown)}; valid options are {sorted(_RESET_OPTIONS)}")
        target = options.pop("target_time", None)
        target = None if target is None else parse_target_time(target, self.task)  # checked before any state changes
        super(ClockTableEnv, self).reset(seed=seed)  # gym.Env.reset: seeds self.np_random
        rng = self.np_random
        if target is None:
            minutes = self.task.minutes
            target = (int(rng.integers(12)), minutes[int(rng.integers(len(minutes)))])
        minute_deg, hour_deg = target_clock_angles(*target)
        goals = (clock_to_world(minute_deg), clock_to_world(hour_deg))
        if options.get("hand_angles") is None:
            for _ in range(1000):
                angles = tuple(float(a) for a in rng.uniform(0.0, math.tau, size=2))
                errors = hand_distances(angles, goals)
                if not all(errors[h] <= self._tolerances[h] for h in self.counted):
                    break
            options["hand_angles"] = angles
        obs, info = super().reset(options=options)  # seed=None: the stream goes on; checks the other options
        self.target_time, self.target_angles = target, goals
        self._distances = hand_distances(self.world.hand_angles, goals)
        self._held = 0
        info.update(self._task_info(self._distances, success=False))
        return self._observe(obs, self.world.hand_angles), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one time-step; ``action`` is an integer 0..5 (as the base task).

        Written out for speed (the task's work is ~10 % of a step; ``bench/bench_set_the_clock.py``): the per-hand
        quantities are (minute, hour) pairs, and the hour hand's count only at level "both"."""
        obs, reward, _, truncated, info = super().step(action)
        angles = self.world.hand_angles
        t_min, t_hour = self.target_angles
        pi = math.pi
        d_min = abs((t_min - angles[0] + pi) % math.tau - pi)  # as hand_distances, written out
        d_hour = abs((t_hour - angles[1] + pi) % math.tau - pi)
        p_min, p_hour = self._distances
        self._distances = (d_min, d_hour)
        moving_min, moving_hour = info["hand_moving"]
        tol_min, tol_hour = self._tolerances
        within = (d_min <= tol_min, d_hour <= tol_hour)
        progress = p_min - d_min
        resting = within[0] and not moving_min
        if self._hour_counts:
            progress += p_hour - d_hour
            resting = resting and within[1] and not moving_hour
        self._held = self._held + 1 if resting else 0
        success = self._held >= self._hold_steps
        reward += self._progress_scale * progress + (self._success_bonus if success else 0.0)
        info["target_time"] = self.target_time
        info["hand_errors_deg"] = (d_min * _DEGREES, d_hour * _DEGREES)
        info["within_tolerance"] = within
        info["held_steps"] = self._held
        info["success"] = success
        return self._observe(obs, angles), float(reward), success, truncated, info

    # ------------------------------------------------------------------------------------------------ helpers
    def _task_info(self, distances: tuple[float, float], success: bool) -> dict[str, Any]:
        """The task's entries of ``info`` (as :meth:`step` writes them)."""
        tol = self._tolerances
        return {
            "target_time": self.target_time,
            "hand_errors_deg": (distances[0] * _DEGREES, distances[1] * _DEGREES),
            "within_tolerance": (distances[0] <= tol[0], distances[1] <= tol[1]),
            "held_steps": self._held,
            "success": bool(success),
        }

    def _observe(self, scans: np.ndarray, angles: tuple[float, float]) -> np.ndarray:
        """The base task's scans (2 n_rays values, m) followed by the task's 4 or 8 values (see the module docstring),
        for the hands at world ``angles`` (rad)."""
        a_min, a_hour = angles
        t_min, t_hour = self.target_angles
        out = np.empty(self._obs_size, dtype=np.float32)  # filled in place, value by value: the cheapest way
        n = self._scan_size
        out[:n] = scans
        sin, cos = math.sin, math.cos
        if self._differences:  # clock angle difference theta* - theta = phi - phi* (world)
            d_min, d_hour = a_min - t_min, a_hour - t_hour
            out[n], out[n + 1], out[n + 2], out[n + 3] = sin(d_min), cos(d_min), sin(d_hour), cos(d_hour)
        else:  # (sin theta, cos theta) = (cos phi, sin phi)
            out[n], out[n + 1], out[n + 2], out[n + 3] = cos(a_min), sin(a_min), cos(a_hour), sin(a_hour)
            out[n + 4], out[n + 5], out[n + 6], out[n + 7] = cos(t_min), sin(t_min), cos(t_hour), sin(t_hour)
        return out

