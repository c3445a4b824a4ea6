"""The clock face of ``famula/SetTheClock-v0``: the task's magnitudes, its levels and observations, the clock's angle
convention (12 o'clock at +y, clockwise) and the arithmetic of hands and target times that the environment and the
scripted controller share. :mod:`famula_lib.world.set_the_clock` describes the task and names all of it."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.checks import check_int

__all__ = ["LEVELS", "OBSERVATIONS", "SetTheClockParams", "arc_ahead", "clock_to_world", "hand_distances",
           "parse_target_time", "target_clock_angles", "world_to_clock", "wrap_angle"]

LEVELS: tuple[str, ...] = ("minute", "both")
"""The task's levels: which hands count, the minute hand alone or the minute and the hour hand."""
OBSERVATIONS: tuple[str, ...] = ("differences", "absolute")
"""What follows the scans in the observation (see :mod:`famula_lib.world.set_the_clock`)."""
_TIME_STRING = re.compile(r"^\s*(\d{1,2}):(\d{2})\s*$")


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


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped to [-pi, pi)."""
    return (angle + math.pi) % math.tau - math.pi


def hand_distances(angles: Sequence[float], goals: Sequence[float]) -> tuple[float, float]:
    """Each hand's angular distance (rad, in [0, pi]) from its goal, (minute, hour); world angles in rad."""
    return (abs(wrap_angle(goals[0] - angles[0])), abs(wrap_angle(goals[1] - angles[1])))


def arc_ahead(error: float, direction: int) -> float:
    """The arc (rad) a hand with signed ``error`` (rad, counter-clockwise positive) still has to turn in
    ``direction`` (+1 counter-clockwise, -1 clockwise), in [-pi / 4, 7 pi / 4): slightly negative after an overshoot."""
    return (direction * error + math.pi / 4) % math.tau - math.pi / 4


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

