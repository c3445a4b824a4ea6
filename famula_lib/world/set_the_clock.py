"""Setting the clock to a given time, ``famula/SetTheClock-v0`` (:data:`famula_lib.SET_THE_CLOCK_ID`): the follow-up
the paper proposes in Section VII, "setting the clock to a specific time", on the clock table of Section II.

* **World, actions, walls**: those of :class:`~famula_lib.world.env.ClockTableEnv`, unchanged: the same fingertip,
  the same six actions, the same two hands in their friction clutches.
* **Clock convention**: a real clock. 12 o'clock is at the top of the table (+y), the hands turn clockwise. A *clock
  angle* theta (degrees, clockwise from 12) is the world angle phi = pi/2 - radians(theta) (radians,
  counter-clockwise from +x, pymunk's convention: :func:`clock_to_world`, :func:`world_to_clock`). The minute hand is
  the **long** hand (world hand 0), the hour hand the **short** hand (world hand 1). At the time h:m the minute hand
  points at 6 m degrees and the hour hand at 30 h + m / 2 degrees (:func:`target_clock_angles`). Every per-hand tuple
  of this module is in the world's order, (minute = long, hour = short).
* **Targets**: a time h:m with h in 0..11 (12 o'clock is 0) and m on the grid of every
  ``SetTheClockParams.minute_step`` minutes (default 5: 144 times), drawn uniformly at reset from ``self.np_random``
  or given as ``options["target_time"]``, ``(hour, minute)`` or ``"H:MM"``.
* **Levels**: ``level="minute"``: only the minute hand counts (progress and success); ``level="both"``: both hands.
* **Observation**: the paper's two 5-ray scans (as the base task, 10 values in m) followed by what a robot that looks
  at the clock and was told the target would know. ``observe="differences"`` (default) appends sin and cos of
  (target - current) clock angle for the minute and then the hour hand, 4 values; the difference is what a policy
  needs (which way and how far to turn each hand), it is invariant to rotating the whole problem, and it is the same 4
  values at both levels, so a network trained at level "minute" can be trained on at level "both". ``observe=
  "absolute"`` appends sin and cos of each hand's clock angle and then of each target, 8 values: what a camera and the
  instruction give before any subtraction, for learners that should work the difference out themselves. sin and cos
  (not the angle) keep the input continuous across 12 o'clock. With theta clockwise from 12, (sin theta, cos theta)
  is the hand's direction as a world (x, y) unit vector.
* **Reward** (magnitudes in :class:`SetTheClockParams`): *progress* = ``progress_scale`` x the decrease, over the
  step, of each counted hand's angular distance to its target (wrapped to [0, pi], radians), summed over the counted
  hands; plus ``success_bonus`` once the counted hands have *rested* within tolerance for ``hold_steps`` consecutive
  steps, which ends the episode (``terminated=True``); plus the base task's penalties (pushing against the boundary,
  stalling; :mod:`famula_lib.world.rewards`). No goal-derived or tutoring reward: moving a hand is no longer the goal.
  The progress term telescopes: over an episode it sums to ``progress_scale`` x (start distance - end distance), so it
  rewards setting the clock and nothing else (a potential-based shaping with potential minus the distance).
* **Episodes**: ``SetTheClockParams.max_steps`` (1500) time-steps, ended by truncation, unless set earlier.

References: :class:`SetTheClockController` (reads the true state, pushes the hands: the upper reference) and
:class:`~famula_lib.world.policies.RandomPolicy` (the lower one), measured by :func:`evaluate_setting`; from the
repository root: ``python -m famula_lib.world.set_the_clock --level both --episodes 40``.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from famula_lib.checks import check_int
from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ACTION_ANGLES_DEG, NOTHING, ClockTableEnv
from famula_lib.world.rewards import RewardParams

__all__ = [
    "LEVELS",
    "OBSERVATIONS",
    "SetTheClockController",
    "SetTheClockEnv",
    "SetTheClockParams",
    "SettingResult",
    "clock_to_world",
    "evaluate_setting",
    "parse_target_time",
    "target_clock_angles",
    "world_to_clock",
]

LEVELS: tuple[str, ...] = ("minute", "both")
"""The task's levels: which hands count, the minute hand alone or the minute and the hour hand."""
OBSERVATIONS: tuple[str, ...] = ("differences", "absolute")
"""What follows the scans in the observation (see the module docstring)."""
_COUNTED: dict[str, tuple[int, ...]] = {"minute": (0,), "both": (0, 1)}  # world hand indices counted per level
_RESET_OPTIONS = frozenset({"fingertip_position", "hand_angles", "target_time"})
_TIME_STRING = re.compile(r"^\s*(\d{1,2}):(\d{2})\s*$")
_TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class SetTheClockParams:
    """Every magnitude of the task; the world's physical constants stay in :class:`~famula_lib.world.params.ClockParams`.

    **Tolerances**, judged against the clock's dynamics (``ClockParams()``; measured with this module's
    :class:`SetTheClockController`, see ``docs/world.md``): a hand that breaks away from its clutch turns at
    least a few degrees, since the clutch lets go at 0.8 x the fingertip's full lever and then holds only a tenth of
    that; a gentle push on the minute hand's outer end (3-4 cm/s at 11 cm) still coasts ~1-2 degrees after the
    fingertip lets go, and one time-step of pushing turns it ~2 degrees. 7.5 degrees for the minute hand (a quarter of
    the 30 degrees between two five-minute marks, +-1.25 minutes) is then a few of the smallest controllable moves:
    reachable with care, not by one blind shove. The hour hand is 8 cm long and is pushed at 7.4 cm, so the same
    fingertip motion turns it 1.5x faster and its clutch lets it jump further; 15 degrees (half an hour's sector,
    +-30 minutes of the hour hand's travel) reads the hour unambiguously beside a set minute hand.

    **Rest**: a counted hand rests in a time-step when it is within tolerance *and* does not move (its mean angular
    speed over the step is at most ``ClockParams.moving_threshold``, the env's ``hand_moving`` flag is False). A hand
    sweeping through its target therefore never counts; ``hold_steps`` = 5 steps = 0.5 s of rest.

    **Reward scale**: ``progress_scale`` = 10 per radian, so a hand turned towards its target at ~0.1 rad per step (a
    brisk push) earns ~1 per step, the base task's goal reward; turning a hand half round earns 10 pi ~ 31.
    ``success_bonus`` = 10 is about a third of that, given once.
    """

    minute_step: int = 5  # minutes between two target times on the grid; must divide 60
    minute_tolerance_deg: float = 7.5  # degrees, either side of the minute hand's target
    hour_tolerance_deg: float = 15.0  # degrees, either side of the hour hand's target
    hold_steps: int = 5  # consecutive time-steps the counted hands must rest within tolerance
    progress_scale: float = 10.0  # reward per radian of decrease of a counted hand's distance to its target
    success_bonus: float = 10.0  # reward on the step the clock is set (the episode then terminates)
    max_steps: int = 1500  # time-steps per episode, ended by truncation

    def __post_init__(self) -> None:
        check_int(self.minute_step, "SetTheClockParams.minute_step", 1)
        if 60 % self.minute_step:
            divisors = [d for d in range(1, 61) if 60 % d == 0]
            raise ValueError(f"SetTheClockParams.minute_step must divide 60, one of {divisors}, got {self.minute_step}")
        for name in ("minute_tolerance_deg", "hour_tolerance_deg"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0 < value < 180):
                raise ValueError(f"SetTheClockParams.{name} must lie in (0, 180) degrees, got {value!r}")
        check_int(self.hold_steps, "SetTheClockParams.hold_steps", 1)
        check_int(self.max_steps, "SetTheClockParams.max_steps", 1)
        for name in ("progress_scale", "success_bonus"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"SetTheClockParams.{name} must be a finite number >= 0, got {value!r}")

    @property
    def minutes(self) -> tuple[int, ...]:
        """The grid's minutes, 0, minute_step, ..., 60 - minute_step."""
        return tuple(range(0, 60, self.minute_step))

    @property
    def tolerances(self) -> tuple[float, float]:
        """(minute, hour) hand tolerance in radians."""
        return (math.radians(self.minute_tolerance_deg), math.radians(self.hour_tolerance_deg))


# ---------------------------------------------------------------------------------------------------- the clock face
def target_clock_angles(hour: int, minute: int) -> tuple[float, float]:
    """The (minute hand, hour hand) clock angles in degrees, clockwise from 12, at the time ``hour:minute`` (hour in
    0..11, minute in 0..59): (6 m, 30 h + m / 2). E.g. 3:00 -> (0, 90), 6:30 -> (180, 195)."""
    if isinstance(hour, bool) or not isinstance(hour, (int, np.integer)) or not 0 <= hour <= 11:
        raise ValueError(f"hour must be an integer in 0..11 (12 o'clock is 0), got {hour!r}")
    if isinstance(minute, bool) or not isinstance(minute, (int, np.integer)) or not 0 <= minute <= 59:
        raise ValueError(f"minute must be an integer in 0..59, got {minute!r}")
    return (6.0 * minute, 30.0 * hour + minute / 2.0)


def clock_to_world(theta_deg: float) -> float:
    """World angle (rad, counter-clockwise from +x, in (-3 pi / 2, pi / 2]) of the clock angle ``theta_deg``
    (degrees clockwise from 12 o'clock, any real): phi = pi / 2 - radians(theta)."""
    return math.pi / 2 - math.radians(theta_deg)


def world_to_clock(phi: float) -> float:
    """Clock angle (degrees clockwise from 12 o'clock, in [0, 360)) of the world angle ``phi`` (rad, counter-clockwise
    from +x, unwrapped, any real): the inverse of :func:`clock_to_world` modulo a turn."""
    return math.degrees(math.pi / 2 - phi) % 360.0


def _wrap(angle: float) -> float:
    """``angle`` (rad) wrapped to [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


def parse_target_time(value: object, params: SetTheClockParams) -> tuple[int, int]:
    """``value`` -- ``(hour, minute)`` or ``"H:MM"`` -- as a checked (hour, minute) on ``params``' grid.

    Raises ValueError naming the valid range: hour in 0..11, minute in 0..59 and on the grid of every
    ``params.minute_step`` minutes."""
    grid = f"a multiple of {params.minute_step} in 0..{60 - params.minute_step} (the grid of every {params.minute_step} minutes)"
    shape = (f"target_time must be (hour, minute) or an 'H:MM' string with hour in 0..11 (12 o'clock is 0) and "
             f"minute {grid}, got {value!r}")
    if isinstance(value, str):
        match = _TIME_STRING.match(value)
        if match is None:
            raise ValueError(shape)
        hour, minute = int(match.group(1)), int(match.group(2))
    elif isinstance(value, (tuple, list)) and len(value) == 2:
        hour, minute = value
        if any(isinstance(v, bool) or not isinstance(v, (int, np.integer)) for v in (hour, minute)):
            raise ValueError(shape)
        hour, minute = int(hour), int(minute)
    else:
        raise ValueError(shape)
    if not 0 <= hour <= 11:
        raise ValueError(f"target_time's hour must lie in 0..11 (12 o'clock is 0), got {hour} in {value!r}")
    if not 0 <= minute <= 59:
        raise ValueError(f"target_time's minute must lie in 0..59, got {minute} in {value!r}")
    if minute % params.minute_step:
        raise ValueError(f"target_time's minute must be {grid}, got {minute} in {value!r}")
    return hour, minute


# ---------------------------------------------------------------------------------------------------- the environment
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
            raise ValueError(f"task must be a SetTheClockParams, got {type(self.task).__name__}")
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
        self.target_time = target
        minute_deg, hour_deg = target_clock_angles(*target)
        self.target_angles = (clock_to_world(minute_deg), clock_to_world(hour_deg))
        if options.get("hand_angles") is None:
            for _ in range(1000):
                angles = tuple(float(a) for a in rng.uniform(0.0, _TWO_PI, size=2))
                errors = self._errors(angles)
                if not all(errors[h] <= self._tolerances[h] for h in self.counted):
                    break
            options["hand_angles"] = angles
        obs, info = super().reset(options=options)  # seed=None: the stream goes on
        self._distances = self._errors(self.world.hand_angles)
        self._held = 0
        info.update(self._task_info(self._distances, success=False))
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Advance one time-step; ``action`` is an integer 0..5 (as the base task)."""
        obs, reward, _, truncated, info = super().step(action)
        distances = self._errors(self.world.hand_angles)
        previous, self._distances = self._distances, distances
        moving = info["hand_moving"]
        progress = 0.0
        resting = True
        for h in self.counted:
            progress += previous[h] - distances[h]
            resting = resting and distances[h] <= self._tolerances[h] and not moving[h]
        self._held = self._held + 1 if resting else 0
        success = self._held >= self.task.hold_steps
        reward += self.task.progress_scale * progress + (self.task.success_bonus if success else 0.0)
        info.update(self._task_info(distances, success))
        return self._observe(obs), float(reward), success, truncated, info

    # ------------------------------------------------------------------------------------------------ helpers
    def _errors(self, angles: Sequence[float]) -> tuple[float, float]:
        """Each hand's angular distance (rad, in [0, pi]) from its target, (minute, hour), for world ``angles``."""
        t = self.target_angles
        return (abs(_wrap(t[0] - angles[0])), abs(_wrap(t[1] - angles[1])))

    def _task_info(self, distances: tuple[float, float], success: bool) -> dict[str, Any]:
        tol = self._tolerances
        return {
            "target_time": self.target_time,
            "hand_errors_deg": (math.degrees(distances[0]), math.degrees(distances[1])),
            "within_tolerance": (distances[0] <= tol[0], distances[1] <= tol[1]),
            "held_steps": self._held,
            "success": bool(success),
        }

    def _observe(self, scans: np.ndarray) -> np.ndarray:
        """The base task's scans (2 n_rays values, m) followed by the task's 4 or 8 values (see the module docstring)."""
        a_min, a_hour = self.world.hand_angles
        t_min, t_hour = self.target_angles
        if self.observe == "differences":  # clock angle difference theta* - theta = phi - phi* (world)
            d_min, d_hour = a_min - t_min, a_hour - t_hour
            extra = (math.sin(d_min), math.cos(d_min), math.sin(d_hour), math.cos(d_hour))
        else:  # (sin theta, cos theta) = (cos phi, sin phi)
            extra = (math.cos(a_min), math.sin(a_min), math.cos(a_hour), math.sin(a_hour),
                     math.cos(t_min), math.sin(t_min), math.cos(t_hour), math.sin(t_hour))
        return np.concatenate((scans, np.array(extra, dtype=np.float32)))
