"""The physical world of Section II: a table, a toy clock with two hands, and a fingertip (pymunk, SI units).

This module knows physics only: forces, bodies, friction, distances. It has no notion of actions, rewards or
episodes; :mod:`famula_lib.world.env` builds the reinforcement-learning task on top of it.

Geometry (all lengths in metres, angles in radians, counter-clockwise from the +x axis)::

    (0, H) +-----------------------------+ (W, H)
           |          operating area      |
           |              long hand       |
           |         o===========>        |   o : the clock centre (W/2, H/2), where both hands are pinned
           |          \\  short hand      |
           |    (.)    v                  |   (.) : the fingertip, a disc of radius r_f sliding on the table
    (0, 0) +-----------------------------+ (W, 0)

The paper leaves every physical constant open. The values of :class:`ClockParams` were chosen once for a plausible
toy clock on a table, before any learning, and are fixed; the reasoning behind each is in its comment and in
notebook 01. They are *not* tuned to make Table I come out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pymunk

from famula_lib.world.params import HAND_NAMES, ClockParams
from famula_lib.world.scan import analytic_scan, pymunk_scan

__all__ = ["HAND_NAMES", "ClockParams", "ClockWorld", "PhysicsStep"]

_HAND_GROUP = 1  # both hands share a collision group: they pass over each other and never collide
_CAT_FINGERTIP = 0b001
_CAT_HAND = 0b010
_CAT_WALL = 0b100
_CAT_BACKSTOP = 0b1000  # thick blocks behind the walls (containment); rays never see them
_SCAN_FILTER = pymunk.ShapeFilter(mask=_CAT_HAND | _CAT_WALL)  # rays see hands and walls, never the fingertip


class PhysicsStep(NamedTuple):
    """What happened during one time-step of :meth:`ClockWorld.advance`.

    hand_rotation: signed angle (rad) each hand turned during the time-step, (long, short).
    hand_moving: whether each hand's mean angular speed over the step exceeded ``moving_threshold``.
    pushed_boundary: the fingertip touched the boundary while the applied force pointed out of the area.
    """

    hand_rotation: tuple[float, float]
    hand_moving: tuple[bool, bool]
    pushed_boundary: bool


@dataclass
class _Hand:
    body: pymunk.Body
    shape: pymunk.Segment
    clutch: pymunk.SimpleMotor
    static_friction: float
    kinetic_friction: float
    length: float
    stuck: bool = True  # whether the clutch currently holds with static friction


class ClockWorld:
    """The table, the clock and the fingertip as one pymunk simulation.

    ``reset`` rebuilds the whole pymunk Space: pymunk carries constraint impulses over from step to step (warm
    starting), so a reused Space would not replay an episode bit-identically; a fresh Space costs ~0.2 ms.

    Args:
        params: the physical constants; defaults to :class:`ClockParams()`.
    """

    def __init__(self, params: ClockParams | None = None) -> None:
        self.params = params if params is not None else ClockParams()
        self.space: pymunk.Space
        self.fingertip: pymunk.Body
        self.hands: list[_Hand] = []
        self.time = 0.0
        self._drag = math.exp(-self.params.step_duration / self.params.fingertip_drag_time)
        self.reset((self.params.area_width * 0.25, self.params.area_height * 0.25), (0.0, math.pi / 2))

    # ------------------------------------------------------------------------------------------------ building
    def reset(self, fingertip_position: tuple[float, float], hand_angles: tuple[float, float]) -> None:
        """Rebuild the world at rest: fingertip centre at ``fingertip_position`` (m), hands at ``hand_angles`` (rad).

        Raises ValueError if the fingertip would lie outside the operating area or overlap a hand.
        """
        p = self.params
        x, y = (float(v) for v in fingertip_position)
        a_long, a_short = (float(v) for v in hand_angles)
        if not all(math.isfinite(v) for v in (x, y, a_long, a_short)):
            raise ValueError(f"positions and angles must be finite, got {fingertip_position}, {hand_angles}")
        margin = p.fingertip_radius + p.wall_radius
        if not (margin <= x <= p.area_width - margin and margin <= y <= p.area_height - margin):
            raise ValueError(
                f"fingertip position {(x, y)} is outside the operating area: x must lie in "
                f"[{margin:.3f}, {p.area_width - margin:.3f}] m and y in [{margin:.3f}, {p.area_height - margin:.3f}] m"
            )
        space = pymunk.Space()
        space.iterations = p.solver_iterations
        static = space.static_body
        w, h, r = p.area_width, p.area_height, p.wall_radius
        for a, b in (((0, 0), (w, 0)), ((w, 0), (w, h)), ((w, h), (0, h)), ((0, h), (0, 0))):
            wall = pymunk.Segment(static, a, b, r)
            wall.elasticity = p.contact_elasticity
            wall.friction = 0.0
            wall.filter = pymunk.ShapeFilter(categories=_CAT_WALL)
            space.add(wall)
        # Containment by construction: behind each thin wall, a thick block (outside the area, never seen by the
        # scans). A fingertip that moves d = v_top x dt in one physics step can overshoot a wall by at most d; the
        # block is more than 2 d + r_f deep, so pymunk pushes it back inside instead of letting it tunnel through.
        # In a world whose fingertip never overshoots the thin wall by its full thickness, the block is never
        # touched and the dynamics are those of the thin walls alone.
        depth = p.backstop_depth
        for verts in (
            ((-depth, -depth), (w + depth, -depth), (w + depth, -r), (-depth, -r)),
            ((-depth, h + r), (w + depth, h + r), (w + depth, h + depth), (-depth, h + depth)),
            ((-depth, -depth), (-r, -depth), (-r, h + depth), (-depth, h + depth)),
            ((w + r, -depth), (w + depth, -depth), (w + depth, h + depth), (w + r, h + depth)),
        ):
            block = pymunk.Poly(static, verts)
            block.elasticity = p.contact_elasticity
            block.friction = 0.0
            block.filter = pymunk.ShapeFilter(categories=_CAT_BACKSTOP)
            space.add(block)

        self.hands = []
        for i, angle in enumerate((a_long, a_short)):
            # A pinned rigid body's motion depends on its moment about the pin only, so the body's origin and
            # centre of gravity are put at the pin with I_pin = m L^2 / 3: it turns about its own centre and the
            # pin needs no centripetal correction (no drift of the pinned end at any speed).
            body = pymunk.Body(p.hand_mass(i), p.hand_moment(i))
            body.position = p.centre
            body.angle = angle
            length = p.hand_length(i)
            shape = pymunk.Segment(body, (0, 0), (length, 0), p.hand_radius)
            shape.friction = p.contact_friction
            shape.elasticity = p.contact_elasticity
            shape.filter = pymunk.ShapeFilter(group=_HAND_GROUP, categories=_CAT_HAND)
            pin = pymunk.PivotJoint(static, body, p.centre)  # the inner end is pinned to the clock centre
            clutch = pymunk.SimpleMotor(static, body, 0.0)  # friction against the face: drives rate to 0, limited
            clutch.max_force = p.static_friction(i)  # (for a motor, max_force is the largest torque, N m)
            space.add(body, shape, pin, clutch)
            self.hands.append(_Hand(body, shape, clutch, p.static_friction(i), p.kinetic_friction(i), length))

        finger = pymunk.Body(p.fingertip_mass, float("inf"))  # a fingertip slides, it does not roll
        finger.position = (x, y)
        disc = pymunk.Circle(finger, p.fingertip_radius)
        disc.friction = p.contact_friction
        disc.elasticity = p.contact_elasticity
        disc.filter = pymunk.ShapeFilter(categories=_CAT_FINGERTIP)
        space.add(finger, disc)
        self.space, self.fingertip, self.time = space, finger, 0.0
        for i in range(2):
            if self.surface_distance_to_hand(i) < 0:
                raise ValueError(
                    f"fingertip at {(x, y)} overlaps the {HAND_NAMES[i]} hand at angle {hand_angles[i]:.3f} rad"
                )

    # ------------------------------------------------------------------------------------------------ dynamics
    def advance(self, force: tuple[float, float]) -> PhysicsStep:
        """Apply ``force`` (N, world frame) to the fingertip for one time-step of ``params.step_duration`` seconds."""
        p = self.params
        fx, fy = force = (float(force[0]), float(force[1]))
        finger, space, drag, dt = self.fingertip, self.space, self._drag, p.dt
        hands = self.hands
        start = [hd.body.angle for hd in hands]
        vx, vy = finger.velocity
        finger.velocity = (vx * drag, vy * drag)  # sliding friction as linear drag over the step: v *= exp(-T/tau)
        for _ in range(p.substeps):
            split = self._crossing_split(dt)  # 1 unless the fingertip's centre would cross a wall in this step
            for _ in range(split):
                for hd in hands:  # static friction while (nearly) at rest, kinetic friction while turning
                    stuck = abs(hd.body.angular_velocity) < p.stick_speed
                    if stuck != hd.stuck:
                        hd.clutch.max_force = hd.static_friction if stuck else hd.kinetic_friction
                        hd.stuck = stuck
                finger.force = force
                space.step(dt / split)
        self.time += p.step_duration
        rotation = (hands[0].body.angle - start[0], hands[1].body.angle - start[1])
        limit = p.moving_threshold * p.step_duration
        moving = (abs(rotation[0]) > limit, abs(rotation[1]) > limit)
        return PhysicsStep(rotation, moving, self._pushes_boundary(fx, fy))

    def _crossing_split(self, dt: float) -> int:
        """Containment by construction: into how many equal parts the next physics step of ``dt`` seconds is split.

        pymunk moves a body first (p += v dt, with no position correction: every overlap here is far below its
        ``collision_slop`` of 0.1) and finds contacts after, so where the fingertip's centre ends this physics step is
        known before it: ``p + v dt``. A centre that ended on or beyond a wall's centre line would be pushed outwards
        by the thin wall and inwards by the block behind it, and held outside for good (above (r_f + r_w) / dt, 0.68
        m/s for dt = 25 ms). Only such a step is split, into parts that each move the centre by at most half of
        r_f + r_w, so that pymunk finds the contact with the wall's inner side first and the fingertip bounces as off
        any wall. Every other step is one ``space.step(dt)`` as before: a world whose fingertip never crosses a wall
        keeps its trajectories bit for bit."""
        p = self.params
        x, y = self.fingertip.position
        vx, vy = self.fingertip.velocity
        nx, ny = x + vx * dt, y + vy * dt
        if 0.0 < nx < p.area_width and 0.0 < ny < p.area_height:
            return 1
        travel = max(abs(vx) if not 0.0 < nx < p.area_width else 0.0,
                     abs(vy) if not 0.0 < ny < p.area_height else 0.0) * dt
        return max(2, math.ceil(travel / (0.5 * (p.fingertip_radius + p.wall_radius))))

    def _pushes_boundary(self, fx: float, fy: float) -> bool:
        p = self.params
        x, y = self.fingertip.position
        reach = p.fingertip_radius + p.wall_radius + p.contact_tolerance
        return (
            (x <= reach and fx < 0)
            or (x >= p.area_width - reach and fx > 0)
            or (y <= reach and fy < 0)
            or (y >= p.area_height - reach and fy > 0)
        )

    def spin_hand(self, hand: int, angular_velocity: float) -> None:
        """Set a hand turning about its pin at ``angular_velocity`` (rad/s), as right after a push."""
        self.hands[hand].body.angular_velocity = angular_velocity

    def strike_hand(self, hand: int, impulse: float, distance: float) -> None:
        """An instantaneous push of ``impulse`` (N s), perpendicular to a hand (counter-clockwise) at ``distance`` (m)
        from its pin. A pinned rigid body answers with d(omega) = impulse x distance / I_pin; the clutch then resists
        from the next physics step on."""
        if not 0.0 <= distance <= self.hands[hand].length:
            raise ValueError(f"distance must lie on the hand, in [0, {self.hands[hand].length}] m, got {distance}")
        omega = self.hands[hand].body.angular_velocity + impulse * distance / self.params.hand_moment(hand)
        self.spin_hand(hand, omega)

    # ------------------------------------------------------------------------------------------------ queries
    @property
    def fingertip_position(self) -> tuple[float, float]:
        """Centre of the fingertip (m)."""
        x, y = self.fingertip.position
        return (x, y)

    @property
    def fingertip_velocity(self) -> tuple[float, float]:
        """Velocity of the fingertip (m/s)."""
        vx, vy = self.fingertip.velocity
        return (vx, vy)

    @property
    def fingertip_speed(self) -> float:
        """Speed of the fingertip (m/s)."""
        return abs(self.fingertip.velocity)

    @property
    def hand_angles(self) -> tuple[float, float]:
        """Angles of the (long, short) hand, radians, unwrapped (they accumulate whole turns)."""
        return (self.hands[0].body.angle, self.hands[1].body.angle)

    @property
    def hand_angular_velocities(self) -> tuple[float, float]:
        """Angular velocities of the (long, short) hand, rad/s."""
        return (self.hands[0].body.angular_velocity, self.hands[1].body.angular_velocity)

    def hand_tip(self, hand: int) -> tuple[float, float]:
        """World position (m) of a hand's outer end."""
        hd = self.hands[hand]
        cx, cy = self.params.centre
        return (cx + hd.length * math.cos(hd.body.angle), cy + hd.length * math.sin(hd.body.angle))

    def hand_pin_offset(self, hand: int) -> float:
        """Distance (m) between a hand's pinned end and the clock centre (0 for a perfect pin)."""
        px, py = self.hands[hand].body.local_to_world((0, 0))
        cx, cy = self.params.centre
        return math.hypot(px - cx, py - cy)

    def surface_distance_to_hand(self, hand: int) -> float:
        """Gap (m) between the fingertip's rim and a hand's surface; <= 0 on contact or overlap."""
        p = self.params
        hd = self.hands[hand]
        cx, cy = p.centre
        ux, uy = math.cos(hd.body.angle), math.sin(hd.body.angle)
        x, y = self.fingertip.position
        s = min(max((x - cx) * ux + (y - cy) * uy, 0.0), hd.length)  # closest point on the hand's axis
        d = math.hypot(x - cx - s * ux, y - cy - s * uy)
        return d - p.fingertip_radius - p.hand_radius

    def touching_hand(self, hand: int) -> bool:
        """Whether the fingertip touches a hand (surface gap within ``contact_tolerance``)."""
        return self.surface_distance_to_hand(hand) <= self.params.contact_tolerance

    def scan(self, n_rays: int) -> np.ndarray:
        """Star-shaped distance scan, ``(n_rays,)`` float32 in m from the fingertip's rim: :func:`~famula_lib.world.scan.analytic_scan`."""
        return analytic_scan(self, n_rays)

    def scan_pymunk(self, n_rays: int) -> np.ndarray:
        """The same scan through pymunk's ray queries: :func:`~famula_lib.world.scan.pymunk_scan`."""
        return pymunk_scan(self, n_rays, _SCAN_FILTER)

    def state(self) -> dict[str, object]:
        """The full physical state as plain numbers (for scripted policies, plots and tests)."""
        return {
            "time": self.time,
            "fingertip_position": self.fingertip_position,
            "fingertip_velocity": self.fingertip_velocity,
            "hand_angles": self.hand_angles,
            "hand_angular_velocities": self.hand_angular_velocities,
        }
