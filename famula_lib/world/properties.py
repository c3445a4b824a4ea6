"""Measurements of the clock's physical properties (Section II), for notebook 01 and the tests.

Each function builds a fresh :class:`~famula_lib.world.clock.ClockWorld`, does one experiment and returns a number:
the law of the lever (the smallest impulse, or the smallest steady fingertip force, that starts a hand, against where
along the hand it acts), inertia against friction (how long a hand coasts after a push), and how far a short push
turns a hand (the smallest controllable move, against which ``famula/SetTheClock-v0``'s tolerances are set).
"""

from __future__ import annotations

import math

import numpy as np

from famula_lib.world.clock import ClockParams, ClockWorld

__all__ = [
    "coast_down_steps",
    "coast_trace",
    "impulse_threshold",
    "push_force_threshold",
    "push_turn_deg",
    "starts_after_impulse",
    "starts_under_push",
]

_FAR = (0.03, 0.03)  # a fingertip parking position well away from the clock


def _world(params: ClockParams | None, hand: int) -> ClockWorld:
    w = ClockWorld(params)
    w.reset(_FAR, (0.0, math.pi) if hand == 0 else (math.pi, 0.0))  # the measured hand points along +x
    return w


def starts_after_impulse(fraction: float, impulse: float, hand: int = 0, params: ClockParams | None = None) -> bool:
    """Whether an impulse (N s) at ``fraction`` of a hand's length makes it *move* (``hand_moving``) in that step."""
    w = _world(params, hand)
    w.strike_hand(hand, impulse, fraction * w.params.hand_length(hand))
    return w.advance((0.0, 0.0)).hand_moving[hand]


def starts_under_push(fraction: float, force: float, hand: int = 0, params: ClockParams | None = None,
                      steps: int = 20) -> bool:
    """Whether the fingertip, resting against a hand at ``fraction`` of its length and pushing perpendicular to it
    with ``force`` (N) for ``steps`` time-steps, turns the hand by more than 0.01 rad."""
    w = ClockWorld(params)
    p = w.params
    cx, cy = p.centre
    x = cx + fraction * p.hand_length(hand)
    w.reset((x, cy - p.hand_radius - p.fingertip_radius), (0.0, math.pi) if hand == 0 else (math.pi, 0.0))
    for _ in range(steps):
        w.advance((0.0, force))
    return abs(w.hand_angles[hand]) > 0.01  # the measured hand starts at angle 0


def _bisect(starts, hi: float, iterations: int = 30) -> float:
    lo = 0.0
    if not starts(hi):
        raise ValueError(f"even {hi} does not start the hand; raise the search bound")
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if starts(mid) else (mid, hi)
    return hi


def impulse_threshold(fraction: float, hand: int = 0, params: ClockParams | None = None) -> float:
    """The smallest impulse (N s) at ``fraction`` of a hand's length that makes it move."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    return _bisect(lambda j: starts_after_impulse(fraction, j, hand, params), hi=1.0)


def push_force_threshold(fraction: float, hand: int = 0, params: ClockParams | None = None) -> float:
    """The smallest steady fingertip force (N) at ``fraction`` of a hand's length that turns it."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    return _bisect(lambda f: starts_under_push(fraction, f, hand, params), hi=1.0, iterations=20)


def coast_down_steps(angular_velocity: float, hand: int = 0, params: ClockParams | None = None,
                     max_steps: int = 1000) -> int:
    """Time-steps a hand keeps *moving* after being set turning at ``angular_velocity`` (rad/s) with no contact."""
    w = _world(params, hand)
    w.spin_hand(hand, angular_velocity)
    for step in range(max_steps):
        if not w.advance((0.0, 0.0)).hand_moving[hand]:
            return step
    return max_steps


def coast_trace(angular_velocity: float, steps: int, hand: int = 0, params: ClockParams | None = None):
    """Angular speed (rad/s) of a hand at the end of each of ``steps`` time-steps after being set turning."""
    w = _world(params, hand)
    w.spin_hand(hand, angular_velocity)
    out = np.empty(steps + 1)
    out[0] = angular_velocity
    for t in range(steps):
        w.advance((0.0, 0.0))
        out[t + 1] = abs(w.hand_angular_velocities[hand])
    return out


def push_turn_deg(steps: int, brake: bool, hand: int = 0, fraction: float = 0.93, params: ClockParams | None = None,
                  settle_steps: int = 40) -> float:
    """Degrees a hand at rest turns when the fingertip, resting against it at ``fraction`` of its length, pushes it
    perpendicularly with the full action force for ``steps`` time-steps and then either lets go (``brake=False``: no
    force; the fingertip's drag alone slows it, and it may push the hand on) or brakes (the full force backwards while
    the fingertip still moves forwards, faster than 5 mm/s), until ``settle_steps`` time-steps later."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction must lie in (0, 1], got {fraction}")
    w = ClockWorld(params)
    p = w.params
    cx, cy = p.centre
    w.reset((cx + fraction * p.hand_length(hand), cy - p.hand_radius - p.fingertip_radius - 1e-4),
            (0.0, math.pi) if hand == 0 else (math.pi, 0.0))  # the measured hand along +x, the fingertip below it
    force = p.fingertip_force
    for _ in range(steps):
        w.advance((0.0, force))
    for _ in range(settle_steps):
        w.advance((0.0, -force if brake and w.fingertip_velocity[1] > 0.005 else 0.0))
    return math.degrees(w.hand_angles[hand])
