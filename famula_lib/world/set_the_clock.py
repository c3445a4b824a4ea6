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
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from famula_lib.checks import check_int
from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ACTION_ANGLES_DEG, NOTHING, ClockTableEnv
from famula_lib.world.policies import RandomPolicy
from famula_lib.world.rewards import RewardParams

__all__ = [
    "LEVELS",
    "OBSERVATIONS",
    "ControllerParams",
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
_DEGREES = 180.0 / math.pi


@dataclass(frozen=True)
class SetTheClockParams:
    """Every magnitude of the task; the world's physical constants stay in :class:`~famula_lib.world.params.ClockParams`.

    **Tolerances**, judged against the clock's dynamics (``ClockParams()``; measured by
    :func:`famula_lib.world.properties.push_turn_deg`, tested). A hand at rest does not creep: its clutch lets go only
    at 0.8 x the fingertip's full lever and then holds a tenth of that, so every move is a jump. One time-step of full
    push on the minute (long) hand's outer end (93 % of its length), from rest, turns it 1.6 degrees if the fingertip
    brakes at once and 3.7 degrees if it lets go; two time-steps turn it 7.0 and 11.9 degrees. 7.5 degrees either side
    of the target (a quarter of the 30 degrees between two five-minute marks, +-1.25 minutes) is a 15-degree window,
    several of the smallest moves wide, so a careful pusher lands in it (the scripted controller rests at a median 1.0
    degree from the target, 95 % within 1.6), while two steps of pushing already carry the hand across half of it or
    more. The hour (short) hand is 8 cm long: the same pushes turn it 2.3 / 6.0 and 10.2 / 18.9 degrees, about 1.5x as
    far, so its tolerance is twice as wide, 15 degrees (half an hour's sector, +-30 minutes of the hour hand's travel),
    which still reads the hour beside a set minute hand.

    **Rest**: a counted hand rests in a time-step when it is within tolerance *and* does not move: its mean angular
    speed over the step is at most ``ClockParams.moving_threshold`` (0.1 rad/s; the base env's ``hand_moving`` flag is
    False). A hand sweeping through its target therefore never counts; ``hold_steps`` = 5 steps = 0.5 s of rest.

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


def _distances(angles: Sequence[float], goals: Sequence[float]) -> tuple[float, float]:
    """Each hand's angular distance (rad, in [0, pi]) from its goal, (minute, hour); world angles in rad."""
    return (abs(_wrap(goals[0] - angles[0])), abs(_wrap(goals[1] - angles[1])))


def _arc(error: float, direction: int) -> float:
    """The arc (rad) a hand with signed ``error`` (rad, counter-clockwise positive) still has to turn in
    ``direction`` (+1 counter-clockwise, -1 clockwise), in [-pi / 4, 7 pi / 4): slightly negative after an overshoot."""
    return (direction * error + math.pi / 4) % _TWO_PI - math.pi / 4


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
                angles = tuple(float(a) for a in rng.uniform(0.0, _TWO_PI, size=2))
                errors = _distances(angles, goals)
                if not all(errors[h] <= self._tolerances[h] for h in self.counted):
                    break
            options["hand_angles"] = angles
        obs, info = super().reset(options=options)  # seed=None: the stream goes on; checks the other options
        self.target_time, self.target_angles = target, goals
        self._distances = _distances(self.world.hand_angles, goals)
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
        d_min = abs((t_min - angles[0] + pi) % _TWO_PI - pi)  # as _distances, written out
        d_hour = abs((t_hour - angles[1] + pi) % _TWO_PI - pi)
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


# ---------------------------------------------------------------------------------------------------- the upper reference
_DIRECTIONS = np.array([[math.cos(math.radians(a)), math.sin(math.radians(a))] for a in ACTION_ANGLES_DEG])


@dataclass(frozen=True)
class ControllerParams:
    """The scripted controller's constants (m, m/s, rad, time-steps); chosen by hand on seeds outside the tests."""

    grip: float = 0.93  # push point along a hand, fraction of its length (the outer end: the lever)
    contact_gap: float = 0.003  # m; the push point lies this far behind the hand's surface
    travel_speed: float = 0.15  # m/s; cruising speed between push points
    position_gain: float = 4.0  # 1/s; desired speed per metre of position error
    push_speed: tuple[float, float] = (0.04, 0.09)  # m/s; slowest and fastest push along the hand's circle
    push_gain: float = 1.5  # 1/s; push speed per metre of the hand's remaining arc at the grip
    hit_speed: float = 0.07  # m/s; a run-up push after a stuck one (an impact breaks the clutch away)
    release_lead: float = 0.25  # fraction of the tolerance: let go when the hand would coast to this short of target
    accept: float = 0.6  # fraction of the tolerance within which a resting hand counts as set
    deadband: float = 0.02  # m/s; velocity changes smaller than this do nothing
    clearance: float = 0.006  # m; extra room kept between the fingertip and a hand it travels past
    park_margin: float = 0.25  # rad; the long hand is parked this far beyond the short hand's sweep
    dive_behind: float = 1.6  # the radial move in to a push point ends this many push-point angles behind the hand
    dive_window: float = 0.012  # m; the fingertip moves radially in once this close (along the circle) to the dive
    # point, and keeps diving while within twice that
    longest_way: float = 1.5 * math.pi  # rad; the short hand is pushed the long way round only up to this arc
    keep_direction: float = 0.5  # rad; the short hand keeps its way round until that is this much beyond a half turn
    place_behind: float = 2.5  # the push starts within this many push-point angles behind the hand ...
    place_radius: float = 0.4  # ... and this fraction of (fingertip + hand radius) of the grip radius
    climb_margin: float = 0.01  # m; further inside the travel radius than this, the fingertip moves radially only
    release_speed: float = 0.03  # m/s; backing away along the circle after letting go, and off a hand when idle
    stuck_gap: float = 0.0015  # m; a push counts as stuck pressed this close to a hand that does not turn ...
    stuck_speed: float = 0.01  # m/s; ... with the fingertip slower than this ...
    stuck_steps: int = 3  # ... for this many steps; then a run-up
    backoff_speed: float = 0.06  # m/s; backing off along the circle before the run-up ...
    backoff_steps: int = 4  # ... for this many steps


class SetTheClockController:
    """Sets the clock by pushing the hands with the fingertip, reading the true state of ``env``: the upper reference.

    Callable ``(env, obs) -> action`` for a :class:`SetTheClockEnv` (``obs`` is not read). Each step it picks a *job*
    -- a hand and a direction -- from the hands' predicted resting errors (the error after coasting to a stop under
    the clutch's kinetic friction), and drives the fingertip with a velocity controller that takes the action best
    matching the velocity change it wants:

    * **travel** in polar coordinates about the clock centre, at the long hand's grip radius (where the short hand
      cannot be touched), the way round that does not cross the long hand; the short hand's push point is reached by
      a radial move in (hands are radial segments, so a radial move never crosses one);
    * **push** from just behind the hand, along its circle, slower as the remaining arc shrinks; let go (brake and
      back off) when the hand's coast would bring it within ``release_lead`` of the target; after a push that does not
      break the clutch away, back off and run up (the impact does it);
    * at level "both" the hour (short) hand is set first; if the long hand lies in the short hand's sweep, the short
      hand goes the other way round, or, if that is blocked too, the long hand is first pushed out of the sweep
      (parked). The long hand, pushed at its outer end, never touches the short hand, so it is set last.
    """

    def __init__(self, params: ControllerParams | None = None) -> None:
        self.params = params if params is not None else ControllerParams()
        self._time = math.inf
        self._stuck = 0
        self._backoff = 0
        self._hit = False
        self._diving = False
        self._short_direction = 0  # the way the short hand is being pushed (0: none yet)

    def __call__(self, env: SetTheClockEnv, obs: np.ndarray | None = None) -> int:
        world, c = env.world, self.params
        if world.time < self._time:  # a new episode
            self._stuck, self._backoff, self._hit, self._diving, self._short_direction = 0, 0, False, False, 0
        self._time = world.time
        job = self._job(env)
        vel = np.array(world.fingertip_velocity)
        if job is None:
            desired = self._idle(env)
        else:
            hand, direction, goal = job
            desired = self._drive(env, hand, direction, goal)
        change = desired - vel
        if math.hypot(*change) < c.deadband:
            return NOTHING
        return int(np.argmax(_DIRECTIONS @ change))

    # ------------------------------------------------------------------------------------------------ deciding
    def _predicted_errors(self, env: SetTheClockEnv, goals: Sequence[float]) -> list[float]:
        """Signed error (rad, world, counter-clockwise positive, in [-pi, pi)) each hand would rest at from ``goals``
        if left to coast now: the coast is omega |omega| / (2 alpha), alpha = kinetic torque / moment."""
        p = env.params
        out = []
        for h in (0, 1):
            omega = env.world.hand_angular_velocities[h]
            coast = omega * abs(omega) / (2 * p.kinetic_friction(h) / p.hand_moment(h))
            out.append(_wrap(goals[h] - env.world.hand_angles[h] - coast))
        return out

    def _job(self, env: SetTheClockEnv) -> tuple[int, int, float] | None:
        """(hand, direction +1 counter-clockwise / -1 clockwise, goal angle in world rad), or None when all is set."""
        c = self.params
        goals = env.target_angles
        tol = env.task.tolerances
        errors = self._predicted_errors(env, goals)
        turning = [abs(w) > env.params.moving_threshold for w in env.world.hand_angular_velocities]

        def unset(h: int) -> bool:  # set: within release_lead of the target, or resting within accept of it
            return abs(errors[h]) > (c.accept if not turning[h] else c.release_lead) * tol[h]

        if 1 in env.counted and unset(1):
            shorter = 1 if errors[1] > 0 else -1
            options = [shorter, -shorter]
            if self._short_direction == -shorter and (-shorter * errors[1]) % _TWO_PI < math.pi + c.keep_direction:
                options.reverse()  # keep going the way it went, unless that became much the longer way
            for direction in options:
                arc = (direction * errors[1]) % _TWO_PI
                if arc < c.longest_way and not self._blocks_sweep(env, direction, arc):
                    self._short_direction = direction
                    return (1, direction, goals[1])
            self._short_direction = shorter
            return self._park(env, shorter, abs(errors[1]))
        self._short_direction = 0
        if unset(0):
            return (0, 1 if errors[0] > 0 else -1, goals[0])
        return None

    def _sweep(self, env: SetTheClockEnv, direction: int, arc: float) -> tuple[float, float]:
        """The interval of the long hand's angle relative to the short hand, (start, end) rad with end > start, in
        the push's direction, that the fingertip pushing the short hand ``arc`` rad in ``direction`` would touch."""
        p, c = env.params, self.params
        rho = c.grip * p.short_hand_length
        behind = (p.fingertip_radius + p.hand_radius + c.contact_gap) / rho
        reach = math.asin(min(1.0, (p.fingertip_radius + p.hand_radius + c.clearance) / rho))
        return (-behind - reach, arc - behind + reach)

    def _blocks_sweep(self, env: SetTheClockEnv, direction: int, arc: float) -> bool:
        start, end = self._sweep(env, direction, arc)
        w = direction * _wrap(env.world.hand_angles[0] - env.world.hand_angles[1])
        w = start + (w - start) % _TWO_PI
        return w <= end

    def _park(self, env: SetTheClockEnv, direction: int, arc: float) -> tuple[int, int, float]:
        """Push the long hand out of the short hand's sweep, past its nearer end by ``park_margin``."""
        start, end = self._sweep(env, direction, arc)
        a_short = env.world.hand_angles[1]
        w = direction * _wrap(env.world.hand_angles[0] - a_short)
        w = start + (w - start) % _TWO_PI
        margin = self.params.park_margin
        if w - start < end - w:
            return (0, -direction, a_short + direction * (start - margin))
        return (0, direction, a_short + direction * (end + margin))

    # ------------------------------------------------------------------------------------------------ moving
    def _idle(self, env: SetTheClockEnv) -> np.ndarray:
        """Stand still, a little away from any hand the fingertip touches."""
        world = env.world
        for h in (0, 1):
            if world.surface_distance_to_hand(h) < self.params.contact_gap:
                return self.params.release_speed * self._away_from_hand(env, h)
        return np.zeros(2)

    def _away_from_hand(self, env: SetTheClockEnv, hand: int) -> np.ndarray:
        """Unit vector from a hand's axis to the fingertip's centre."""
        p, world = env.params, env.world
        cx, cy = p.centre
        phi = world.hand_angles[hand]
        ux, uy = math.cos(phi), math.sin(phi)
        x, y = world.fingertip_position
        along = min(max((x - cx) * ux + (y - cy) * uy, 0.0), p.hand_length(hand))
        d = np.array([x - cx - along * ux, y - cy - along * uy])
        n = float(np.hypot(*d))
        return d / n if n > 1e-9 else np.array([-uy, ux])

    def _drive(self, env: SetTheClockEnv, hand: int, direction: int, goal: float) -> np.ndarray:
        """The fingertip velocity (m/s, world) that pushes ``hand`` towards ``goal`` (world rad) in ``direction``."""
        p, c, world = env.params, self.params, env.world
        cx, cy = p.centre
        x, y = world.fingertip_position
        r = math.hypot(x - cx, y - cy)
        phi_f = math.atan2(y - cy, x - cx)
        radial_f = np.array([math.cos(phi_f), math.sin(phi_f)])
        tangent_f = np.array([-radial_f[1], radial_f[0]])
        phi_h = world.hand_angles[hand]
        rho = c.grip * p.hand_length(hand)
        touch = p.fingertip_radius + p.hand_radius
        behind = (touch + c.contact_gap) / rho  # rad: the push point's angle behind the hand
        rel = _wrap(phi_f - phi_h) * direction  # the fingertip's angle ahead of the hand in the push's direction
        radial_h = np.array([math.cos(phi_h), math.sin(phi_h)])
        tangent_h = direction * np.array([-radial_h[1], radial_h[0]])  # along the push
        in_place = -c.place_behind * behind <= rel <= 0.0 and abs(r - rho) < c.place_radius * touch
        if self._backoff > 0:  # run-up: back off along the circle, then hit
            self._backoff -= 1
            return -c.backoff_speed * tangent_h + c.position_gain * (rho - r) * radial_f
        if in_place:
            self._diving = False
            remaining = _arc(self._predicted_errors(env, (goal, goal))[hand], direction)
            if remaining <= c.release_lead * env.task.tolerances[hand]:  # let go: brake and back off
                self._hit = False
                return -c.release_speed * tangent_h
            speed = min(max(c.push_gain * remaining * rho, c.push_speed[0]), c.push_speed[1])
            moving = abs(world.hand_angular_velocities[hand]) > p.moving_threshold
            gap = world.surface_distance_to_hand(hand)
            if moving:
                self._hit, self._stuck = False, 0
            elif gap < c.stuck_gap and world.fingertip_speed < c.stuck_speed:
                self._stuck += 1
                if self._stuck >= c.stuck_steps:
                    self._stuck, self._backoff, self._hit = 0, c.backoff_steps, True
            if self._hit:
                speed = max(speed, c.hit_speed)
            return speed * tangent_h + c.position_gain * (rho - r) * radial_h
        # travel: round the clock at the long hand's grip radius, never crossing the long hand; then radially in
        self._stuck = 0
        r_travel = c.grip * p.long_hand_length
        phi_goal = phi_h - direction * c.dive_behind * behind
        v_f = (phi_f - world.hand_angles[0]) % _TWO_PI  # angles from the long hand, in [0, 2 pi): moving within
        v_goal = (phi_goal - world.hand_angles[0]) % _TWO_PI  # them never crosses it
        arc = v_goal - v_f
        window = c.dive_window * (2.0 if self._diving else 1.0)
        self._diving = abs(arc) * r < window
        r_goal = rho if self._diving else r_travel
        radial_speed = c.position_gain * (r_goal - r)
        if self._diving:
            tangential = c.position_gain * arc * r
        elif r < r_travel - c.climb_margin:  # climb out radially first: no sideways motion inside the clock
            tangential = 0.0
        else:
            tangential = math.copysign(min(c.travel_speed, c.position_gain * abs(arc) * r), arc)
        desired = radial_speed * radial_f + tangential * tangent_f
        speed = float(np.hypot(*desired))
        if speed > c.travel_speed:
            desired *= c.travel_speed / speed
        return desired


# ---------------------------------------------------------------------------------------------------- measuring
@dataclass(frozen=True)
class SettingResult:
    """How a policy set the clock over a set of episodes.

    seeds: the episodes' reset seeds, shape (N,). success: whether each set the clock, (N,) bool. steps: the time-steps
    each took (the step it succeeded at, or max_steps), (N,) int.
    """

    level: str
    seeds: tuple[int, ...]
    success: np.ndarray
    steps: np.ndarray

    @property
    def success_rate(self) -> float:
        """The fraction of episodes (0..1) that set the clock."""
        return float(self.success.mean())

    @property
    def mean_steps(self) -> float:
        """Mean time-steps to set the clock over the successful episodes (nan if none succeeded)."""
        return float(self.steps[self.success].mean()) if self.success.any() else math.nan

    def summary(self) -> str:
        """One line: how many episodes set the clock, and in how many steps on average."""
        n = len(self.seeds)
        steps = f"mean {self.mean_steps:.1f} steps to set" if self.success.any() else "none set"
        return f"level {self.level!r}: {int(self.success.sum())}/{n} set ({100 * self.success_rate:.1f} %), {steps}"


def evaluate_setting(
    make_policy: Callable[[int], Callable[[SetTheClockEnv, np.ndarray], int]],
    seeds: Sequence[int],
    level: str = "minute",
    observe: str = "differences",
    task: SetTheClockParams | None = None,
    params: ClockParams | None = None,
) -> SettingResult:
    """Play one episode per seed: the env resets with the seed and the policy is ``make_policy(seed)``, a callable
    ``(env, obs) -> action`` (e.g. ``lambda s: SetTheClockController()`` or ``RandomPolicy``)."""
    seeds = tuple(check_int(s, "seed", 0) for s in seeds)
    if not seeds:
        raise ValueError("evaluate_setting needs at least one seed")
    env = SetTheClockEnv(level=level, observe=observe, task=task, params=params)
    success = np.zeros(len(seeds), dtype=bool)
    steps = np.zeros(len(seeds), dtype=np.int64)
    for i, seed in enumerate(seeds):
        policy = make_policy(seed)
        obs, _ = env.reset(seed=seed)
        for t in range(env.max_steps):
            obs, _, terminated, truncated, info = env.step(policy(env, obs))
            if terminated or truncated:
                break
        success[i], steps[i] = info["success"], t + 1
    return SettingResult(level, seeds, success, steps)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure the scripted controller and the random policy: ``python -m famula_lib.world.set_the_clock``."""
    ap = argparse.ArgumentParser(description="Success rate and steps to set the clock: scripted controller vs random.")
    ap.add_argument("--level", choices=(*LEVELS, "all"), default="all")
    ap.add_argument("--episodes", type=int, default=40, help="episodes per policy and level (seeds seed..seed+N-1)")
    ap.add_argument("--seed", type=int, default=0, help="first reset seed (default 0)")
    args = ap.parse_args(argv)
    seeds = range(args.seed, args.seed + check_int(args.episodes, "--episodes", 1))
    levels = LEVELS if args.level == "all" else (args.level,)
    for level in levels:
        for name, make in (("scripted", lambda s: SetTheClockController()), ("random", RandomPolicy)):
            t0 = time.perf_counter()
            result = evaluate_setting(make, seeds, level=level)
            print(f"{name:8s} {result.summary()}  [seeds {seeds.start}..{seeds.stop - 1}, "
                  f"{time.perf_counter() - t0:.1f} s]")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
