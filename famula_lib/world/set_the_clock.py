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

**Where it is** (:mod:`famula_lib.world.setting_the_clock`, one job per module): ``face`` -- the task's magnitudes
(:class:`SetTheClockParams`), levels, observations, the clock's angles and target times; ``env`` --
:class:`SetTheClockEnv`; ``controller`` -- :class:`SetTheClockController`; ``evaluation`` -- :func:`evaluate_setting`
and this command line. This module names them all (the environment's registered entry point is
``famula_lib.world.set_the_clock:SetTheClockEnv``).
"""

from __future__ import annotations

from famula_lib.world.setting_the_clock.controller import ControllerParams, SetTheClockController
from famula_lib.world.setting_the_clock.env import SetTheClockEnv
from famula_lib.world.setting_the_clock.evaluation import SettingResult, evaluate_setting, main
from famula_lib.world.setting_the_clock.face import (
    LEVELS,
    OBSERVATIONS,
    SetTheClockParams,
    clock_to_world,
    parse_target_time,
    target_clock_angles,
    world_to_clock,
)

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
    "main",
    "parse_target_time",
    "target_clock_angles",
    "world_to_clock",
]

if __name__ == "__main__":
    raise SystemExit(main())
