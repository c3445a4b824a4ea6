"""The physical world of Section II: a table, a toy clock with two hands, and a fingertip (pymunk, SI units).

This module knows physics only: forces, bodies, friction, distances. It has no notion of actions, rewards or
episodes; :mod:`famula_lib.env` builds the reinforcement-learning task on top of it.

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

__all__ = ["ClockParams", "ClockWorld", "PhysicsStep", "HAND_NAMES"]

HAND_NAMES: tuple[str, str] = ("long", "short")

_HAND_GROUP = 1  # both hands share a collision group: they pass over each other and never collide
_CAT_FINGERTIP = 0b001
_CAT_HAND = 0b010
_CAT_WALL = 0b100
_SCAN_FILTER = pymunk.ShapeFilter(mask=_CAT_HAND | _CAT_WALL)  # rays see hands and walls, never the fingertip


@dataclass(frozen=True)
class ClockParams:
    """Every physical constant of the world, in SI units. Frozen: one world, fixed before any learning.

    The design rule behind the friction values is the paper's "law of the lever" (Section II): the fingertip's steady
    pushing force F (the action force) times the long hand's length exceeds the hand's static friction torque, while F
    times half the length does not. So a steady push at the outer end starts a hand, the same push at the middle does
    not (an impact with momentum still can). Kinetic friction is lower than static friction, so a hand that was set
    turning coasts on for a while by its own inertia and then stops.
    """

    # --- the table: the operating area the fingertip may move in --------------------------------------------------
    area_width: float = 0.32  # m; a 32 cm x 32 cm patch of table in front of the robot, the clock filling most of it
    area_height: float = 0.32  # m
    wall_radius: float = 0.005  # m; half-thickness of the area's boundary segments (keeps the fingertip in)

    # --- the toy clock, centred on the table ------------------------------------------------------------------------
    long_hand_length: float = 0.12  # m, pivot to outer end (a 24 cm toy clock face)
    short_hand_length: float = 0.08  # m
    hand_radius: float = 0.006  # m; hands are capsules 1.2 cm wide
    long_hand_mass: float = 0.020  # kg (a plastic hand)
    short_hand_mass: float = 0.015  # kg
    # friction clutch of each hand against the face, as a torque about the pivot (N m). Static > kinetic.
    long_hand_static_friction: float = 1.8e-3  # N m = 0.6 x (fingertip force x long-hand length)
    long_hand_kinetic_friction: float = 0.25e-3  # N m; a brisk push at the outer end coasts ~1 s
    short_hand_static_friction: float = 1.2e-3  # N m = 0.6 x (fingertip force x short-hand length)
    short_hand_kinetic_friction: float = 0.15e-3  # N m
    stick_speed: float = 0.05  # rad/s; below this angular speed a hand is held by static, above by kinetic friction

    # --- the fingertip -----------------------------------------------------------------------------------------------
    fingertip_radius: float = 0.012  # m; a 2.4 cm robot fingertip
    fingertip_mass: float = 0.05  # kg; effective mass of the finger as it slides
    fingertip_force: float = 0.025  # N; force of one acceleration action (0.5 m/s^2 on the fingertip)
    fingertip_drag_time: float = 0.5  # s; sliding friction as linear drag, v' = F/m - v/tau: top speed 0.25 m/s
    contact_friction: float = 0.4  # Coulomb coefficient between fingertip and hand surfaces
    contact_elasticity: float = 0.1  # restitution of fingertip-hand and fingertip-wall impacts

    # --- time --------------------------------------------------------------------------------------------------------
    step_duration: float = 0.1  # s; one of the paper's time-steps (one decision of the robot); see notebook 01
    substeps: int = 4  # physics steps of pymunk per time-step (dt = 25 ms)
    solver_iterations: int = 10  # pymunk's constraint solver iterations per physics step

    # --- what "moving" and "touching" mean ---------------------------------------------------------------------------
    moving_threshold: float = 0.1  # rad/s; a hand *moves* in a time-step if its mean angular speed over it exceeds this
    contact_tolerance: float = 1e-3  # m; surfaces closer than this count as touching

    def __post_init__(self) -> None:
        positive = {
            name: getattr(self, name)
            for name in (
                "area_width", "area_height", "wall_radius", "long_hand_length", "short_hand_length", "hand_radius",
                "long_hand_mass", "short_hand_mass", "long_hand_static_friction", "long_hand_kinetic_friction",
                "short_hand_static_friction", "short_hand_kinetic_friction", "fingertip_radius", "fingertip_mass",
                "fingertip_force", "fingertip_drag_time", "step_duration", "moving_threshold", "contact_tolerance",
            )
        }
        for name, value in positive.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"ClockParams.{name} must be a positive finite number, got {value!r}")
        for name in ("substeps", "solver_iterations"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"ClockParams.{name} must be an integer >= 1, got {value!r}")
        if self.stick_speed < 0 or self.contact_friction < 0 or not 0 <= self.contact_elasticity <= 1:
            raise ValueError("ClockParams: stick_speed and contact_friction must be >= 0, contact_elasticity in [0, 1]")
        longest = max(self.long_hand_length, self.short_hand_length) + self.hand_radius
        if 2 * (longest + 2 * self.fingertip_radius) > min(self.area_width, self.area_height):
            raise ValueError(
                f"ClockParams: the clock (reach {longest:.3f} m) and a fingertip around it do not fit in the "
                f"{self.area_width} x {self.area_height} m operating area"
            )
        for hand in HAND_NAMES:
            if getattr(self, f"{hand}_hand_kinetic_friction") > getattr(self, f"{hand}_hand_static_friction"):
                raise ValueError(f"ClockParams: the {hand} hand's kinetic friction exceeds its static friction")

    @property
    def dt(self) -> float:
        """Physics time-step in seconds."""
        return self.step_duration / self.substeps

    @property
    def centre(self) -> tuple[float, float]:
        """The clock's centre (m): the middle of the operating area, where both hands are pinned."""
        return (self.area_width / 2, self.area_height / 2)

    def hand_length(self, hand: int) -> float:
        return (self.long_hand_length, self.short_hand_length)[hand]

    def hand_mass(self, hand: int) -> float:
        return (self.long_hand_mass, self.short_hand_mass)[hand]

    def static_friction(self, hand: int) -> float:
        return (self.long_hand_static_friction, self.short_hand_static_friction)[hand]

    def kinetic_friction(self, hand: int) -> float:
        return (self.long_hand_kinetic_friction, self.short_hand_kinetic_friction)[hand]

    def hand_moment(self, hand: int) -> float:
        """Moment of inertia of a hand about its pivot (kg m^2), a thin rod: m L^2 / 3."""
        return self.hand_mass(hand) * self.hand_length(hand) ** 2 / 3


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
        self._drag = self.params.fingertip_mass / self.params.fingertip_drag_time  # kg/s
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

        self.hands = []
        for i, angle in enumerate((a_long, a_short)):
            body = pymunk.Body()
            body.position = p.centre
            body.angle = angle
            length = p.hand_length(i)
            shape = pymunk.Segment(body, (0, 0), (length, 0), p.hand_radius)
            shape.mass = p.hand_mass(i)  # pymunk derives centre of gravity (mid-hand) and moment from the shape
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
        fx, fy = force
        finger, space, drag, dt = self.fingertip, self.space, self._drag, p.dt
        hands = self.hands
        start = [hd.body.angle for hd in hands]
        for _ in range(p.substeps):
            for hd in hands:  # static friction while (nearly) at rest, kinetic friction while turning
                stuck = abs(hd.body.angular_velocity) < p.stick_speed
                hd.clutch.max_force = hd.static_friction if stuck else hd.kinetic_friction
            vx, vy = finger.velocity  # sliding friction of the table as linear drag, F_drag = -m v / tau
            finger.force = (fx - drag * vx, fy - drag * vy)
            space.step(dt)
        self.time += p.step_duration
        rotation = (hands[0].body.angle - start[0], hands[1].body.angle - start[1])
        limit = p.moving_threshold * p.step_duration
        moving = (abs(rotation[0]) > limit, abs(rotation[1]) > limit)
        return PhysicsStep(rotation, moving, self._pushes_boundary(fx, fy))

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

    def scan(self, n_rays: int, max_range: float | None = None) -> np.ndarray:
        """Star-shaped distance scan: ``n_rays`` rays from the fingertip's centre at angles 2 pi k / n_rays.

        Each entry is the distance (m) from the fingertip's rim to the first hand or boundary along the ray, so contact
        reads 0. Shape ``(n_rays,)``, float32. Rays never see the fingertip itself and always hit the boundary.
        """
        if not isinstance(n_rays, (int, np.integer)) or isinstance(n_rays, bool) or n_rays < 1:
            raise ValueError(f"n_rays must be an integer >= 1, got {n_rays!r}")
        p = self.params
        reach = max_range if max_range is not None else math.hypot(p.area_width, p.area_height)
        x, y = self.fingertip.position
        out = np.empty(n_rays, dtype=np.float32)
        query = self.space.segment_query_first
        for k in range(n_rays):
            a = 2 * math.pi * k / n_rays
            hit = query((x, y), (x + reach * math.cos(a), y + reach * math.sin(a)), 0.0, _SCAN_FILTER)
            d = reach if hit is None else hit.alpha * reach
            out[k] = max(d - p.fingertip_radius, 0.0)
        return out

    def state(self) -> dict[str, object]:
        """The full physical state as plain numbers (for scripted policies, plots and tests)."""
        return {
            "time": self.time,
            "fingertip_position": self.fingertip_position,
            "fingertip_velocity": self.fingertip_velocity,
            "hand_angles": self.hand_angles,
            "hand_angular_velocities": self.hand_angular_velocities,
        }

