"""The upper reference of ``famula/SetTheClock-v0``: a scripted controller that reads the true state and pushes the
hands with the fingertip (the task: :mod:`famula_lib.world.set_the_clock`)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.world.env import ACTION_ANGLES_DEG, NOTHING
from famula_lib.world.setting_the_clock.env import SetTheClockEnv
from famula_lib.world.setting_the_clock.face import arc_ahead, wrap_angle

__all__ = ["ControllerParams", "SetTheClockController"]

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
            out.append(wrap_angle(goals[h] - env.world.hand_angles[h] - coast))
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
            if self._short_direction == -shorter and (-shorter * errors[1]) % math.tau < math.pi + c.keep_direction:
                options.reverse()  # keep going the way it went, unless that became much the longer way
            for direction in options:
                arc = (direction * errors[1]) % math.tau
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
        w = direction * wrap_angle(env.world.hand_angles[0] - env.world.hand_angles[1])
        w = start + (w - start) % math.tau
        return w <= end

    def _park(self, env: SetTheClockEnv, direction: int, arc: float) -> tuple[int, int, float]:
        """Push the long hand out of the short hand's sweep, past its nearer end by ``park_margin``."""
        start, end = self._sweep(env, direction, arc)
        a_short = env.world.hand_angles[1]
        w = direction * wrap_angle(env.world.hand_angles[0] - a_short)
        w = start + (w - start) % math.tau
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
        rel = wrap_angle(phi_f - phi_h) * direction  # the fingertip's angle ahead of the hand in the push's direction
        radial_h = np.array([math.cos(phi_h), math.sin(phi_h)])
        tangent_h = direction * np.array([-radial_h[1], radial_h[0]])  # along the push
        in_place = -c.place_behind * behind <= rel <= 0.0 and abs(r - rho) < c.place_radius * touch
        if self._backoff > 0:  # run-up: back off along the circle, then hit
            self._backoff -= 1
            return -c.backoff_speed * tangent_h + c.position_gain * (rho - r) * radial_f
        if in_place:
            self._diving = False
            remaining = arc_ahead(self._predicted_errors(env, (goal, goal))[hand], direction)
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
        v_f = (phi_f - world.hand_angles[0]) % math.tau  # angles from the long hand, in [0, 2 pi): moving within
        v_goal = (phi_goal - world.hand_angles[0]) % math.tau  # them never crosses it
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


