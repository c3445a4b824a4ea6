"""The world's physical constants, in SI units: one frozen dataclass, :class:`ClockParams` (Section II).

The paper gives none of them. ``ClockParams()`` is the world fixed before any learning (``plausible``); the worlds of
:mod:`famula_lib.experiments.registry.worlds` are variants of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from famula_lib.checks import check_int

__all__ = ["HAND_NAMES", "ClockParams"]

HAND_NAMES: tuple[str, str] = ("long", "short")


@dataclass(frozen=True)
class ClockParams:
    """Every physical constant of the world, in SI units. Frozen: one world, fixed before any learning.

    The design rule behind the friction values is the paper's "law of the lever" (Section II): each hand sits in a
    friction clutch with a break-away (static) torque of 0.8 x F x L, F the fingertip's action force and L the hand's
    length. A push by the fingertip (its force plus the small impact of arriving) starts a hand when applied on the
    outer ~40 % of its length, and not at its middle (measured in notebook 01 and tested). Once turning, the hand runs
    on a smooth bearing (kinetic torque ~10x lower), so a hand that was set turning coasts on for about a second by
    its own inertia and then stops.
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
    long_hand_static_friction: float = 2.4e-3  # N m = 0.8 x (fingertip force x long-hand length): break-away
    long_hand_kinetic_friction: float = 0.25e-3  # N m; a brisk push at the outer end coasts ~1 s
    short_hand_static_friction: float = 1.6e-3  # N m = 0.8 x (fingertip force x short-hand length)
    short_hand_kinetic_friction: float = 0.15e-3  # N m
    stick_speed: float = 0.05  # rad/s; below this angular speed a hand is held by static, above by kinetic friction

    # --- the fingertip -----------------------------------------------------------------------------------------------
    fingertip_radius: float = 0.012  # m; a 2.4 cm robot fingertip
    fingertip_mass: float = 0.05  # kg; effective mass of the finger as it slides
    fingertip_force: float = 0.025  # N; force of one acceleration action (0.5 m/s^2 on the fingertip)
    fingertip_drag_time: float = 0.5  # s; sliding friction as linear drag, v' = F/m - v/tau: top speed ~0.25 m/s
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
            check_int(value, f"ClockParams.{name}", 1)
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
    def top_speed(self) -> float:
        """The fingertip's top speed under one action (m/s): F tau / m, where drag balances the drive."""
        return self.fingertip_force * self.fingertip_drag_time / self.fingertip_mass

    @property
    def crossing_speed(self) -> float:
        """The speed (m/s) above which the fingertip's centre can cross a wall's centre line within one physics step,
        (r_f + r_w) / dt: the walls then hold it only by containment (:meth:`ClockWorld._crossing_split`)."""
        return (self.fingertip_radius + self.wall_radius) / self.dt

    @property
    def arrival_speed(self) -> float:
        """An estimate (m/s) of the fingertip's fastest arrival at a wall: a push at full force from rest along the
        area's diagonal (the longest straight run its centre has) in the continuous model of the drag,
        v = v_top (1 - e^(-t/tau)) at the time t at which x(t) = v_top (t - tau (1 - e^(-t/tau))) covers it
        (bisection). The simulation applies the drag once per time-step and the force in every physics step, which
        runs up to ~10 % faster, but only the speed normal to a wall carries the centre across it, and no action
        pushes along the diagonal. It decides only which worlds' behaviour fingerprint probes the walls
        (:attr:`can_cross_walls`): the containment itself acts in every world, wherever a step would cross
        (``tests/test_walls.py`` checks that the fastest impacts at 75 mN, the fastest world below the line, never
        split a step, and that those at 100 mN do)."""
        tau, v_top = self.fingertip_drag_time, self.top_speed
        margin = 2 * (self.fingertip_radius + self.wall_radius)
        free = math.hypot(self.area_width - margin, self.area_height - margin)
        lo, hi = 0.0, 100.0 * tau
        for _ in range(100):
            t = (lo + hi) / 2
            lo, hi = (t, hi) if v_top * (t - tau * (1 - math.exp(-t / tau))) < free else (lo, t)
        return v_top * (1 - math.exp(-lo / tau))

    @property
    def can_cross_walls(self) -> bool:
        """Whether the fingertip can arrive at a wall faster than :attr:`crossing_speed` (:attr:`arrival_speed`): a
        world where the walls' containment can act (and the behaviour fingerprint has a part that probes it)."""
        return self.arrival_speed > self.crossing_speed

    @property
    def backstop_depth(self) -> float:
        """Depth (m) of the blocks behind the walls: more than twice one physics step's travel at top speed plus
        the fingertip's diameter, and at least 5 cm."""
        return max(0.05, 3.0 * self.top_speed * self.dt + 2 * self.fingertip_radius)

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
