"""Physics of the world (Section II): friction threshold, the lever, coast-down, the pin, the hands, the boundary."""

import math

import numpy as np
import pytest

from famula_lib.world.clock import ClockParams, ClockWorld
from famula_lib.world.properties import (
    coast_down_steps,
    impulse_threshold,
    push_force_threshold,
    starts_after_impulse,
    starts_under_push,
)
from famula_lib.world.scan import _ray_capsule

P = ClockParams()
CX, CY = P.centre


def test_steady_weak_push_does_not_move_a_hand():
    assert not starts_under_push(0.3, P.fingertip_force)


def test_law_of_the_lever_the_fingertip_push():
    """The fingertip's own push moves the long hand at its outer end but not at its middle; the smallest force that
    starts it falls with the lever arm (force x arm ~ constant)."""
    assert starts_under_push(0.95, P.fingertip_force) and not starts_under_push(0.5, P.fingertip_force)
    f = {x: push_force_threshold(x) for x in (0.3, 0.6, 0.9)}
    assert f[0.3] > f[0.6] > f[0.9]
    assert 1.5 < f[0.3] / f[0.6] < 2.5  # double the arm, about half the force


def test_law_of_the_lever_impulse_threshold_scales_inversely_with_lever_arm():
    j_mid, j_end = impulse_threshold(0.5), impulse_threshold(1.0)
    assert j_mid / j_end == pytest.approx(2.0, rel=0.02)  # angular impulse = impulse x lever arm
    assert starts_after_impulse(1.0, 1.2 * j_end) and not starts_after_impulse(0.5, 1.2 * j_end)
    assert impulse_threshold(0.5, hand=1) < j_mid  # the short hand is lighter


def test_a_hard_pushed_hand_coasts_then_stops():
    coast = coast_down_steps(2.0)
    assert coast >= 5  # keeps turning by inertia for at least 0.5 s after contact ended ...
    # ... and kinetic friction decelerates it at tau_k / I, as for a rigid rod on a Coulomb bearing
    to_threshold = (2.0 - P.moving_threshold) / (P.long_hand_kinetic_friction / P.hand_moment(0)) / P.step_duration
    assert coast == pytest.approx(to_threshold, rel=0.2)
    w = ClockWorld()
    w.reset((0.03, 0.03), (0.0, math.pi))
    w.spin_hand(0, 2.0)
    moving = [w.advance((0.0, 0.0)).hand_moving[0] for _ in range(coast + 30)]
    assert not any(moving[coast:])  # then it stops for good
    assert abs(w.hand_angular_velocities[0]) < P.stick_speed


def test_pinned_end_stays_at_the_centre_and_hands_pass_over_each_other():
    w = ClockWorld()
    w.reset((0.03, 0.03), (0.0, 0.5))
    w.spin_hand(0, 6.0)  # the long hand sweeps over the short one
    crossings = 0
    previous = w.hand_angles[0] - w.hand_angles[1]
    for _ in range(40):
        w.advance((0.0, 0.0))
        assert w.hand_pin_offset(0) < 1e-6 and w.hand_pin_offset(1) < 1e-6  # within 1 micrometre
        diff = w.hand_angles[0] - w.hand_angles[1]
        crossings += math.floor(diff / (2 * math.pi)) != math.floor(previous / (2 * math.pi))
        previous = diff
    assert crossings >= 1  # the long hand passed the short one ...
    assert abs(w.hand_angles[1] - 0.5) < 1e-6  # ... without pushing it


def test_fingertip_never_leaves_the_area_in_long_random_rollouts():
    rng = np.random.default_rng(3)
    w = ClockWorld()
    w.reset((0.05, 0.05), (1.0, 2.0))
    f = P.fingertip_force
    margin = P.fingertip_radius  # the whole disc stays inside (the boundary's 5 mm half-thickness takes the solver's slop)
    for i in range(6000):
        if i % 500 == 0:  # long pushes in one direction, the hardest test for the walls
            direction = rng.uniform(0, 2 * math.pi)
        angle = direction if rng.random() < 0.8 else rng.uniform(0, 2 * math.pi)
        w.advance((f * math.cos(angle), f * math.sin(angle)))
        x, y = w.fingertip_position
        assert margin <= x <= P.area_width - margin and margin <= y <= P.area_height - margin


def test_pushing_against_the_boundary_is_detected():
    w = ClockWorld()
    x0 = P.wall_radius + P.fingertip_radius
    w.reset((x0, 0.05), (0.0, math.pi))
    assert w.advance((-P.fingertip_force, 0.0)).pushed_boundary
    assert not w.advance((P.fingertip_force, 0.0)).pushed_boundary
    w.reset((0.1, 0.1), (0.0, math.pi))
    assert not w.advance((-P.fingertip_force, 0.0)).pushed_boundary


def test_scan_against_hand_computed_geometry():
    w = ClockWorld()
    # long hand pointing right (+x) from the centre, short hand pointing left; fingertip below the long hand's middle
    x, y = CX + 0.06, CY - 0.05
    w.reset((x, y), (0.0, math.pi))
    d = w.scan(4)  # rays at 0, 90, 180, 270 degrees
    r_f, r_w = P.fingertip_radius, P.wall_radius
    assert d[0] == pytest.approx(P.area_width - r_w - x - r_f, abs=1e-6)  # right wall
    assert d[1] == pytest.approx(0.05 - P.hand_radius - r_f, abs=1e-6)  # up: the long hand's lower face
    assert d[2] == pytest.approx(x - r_w - r_f, abs=1e-6)  # left wall (the short hand is above y)
    assert d[3] == pytest.approx(y - r_w - r_f, abs=1e-6)  # bottom wall
    # contact reads zero
    w.reset((x, CY - P.hand_radius - r_f), (0.0, math.pi))
    assert w.scan(4)[1] == pytest.approx(0.0, abs=1e-9)


def test_ray_capsule_against_brute_force_march():
    rng = np.random.default_rng(0)
    length, r = 0.12, 0.006
    for _ in range(300):
        ox, oy = rng.uniform(-0.1, 0.22), rng.uniform(-0.1, 0.1)
        a = rng.uniform(0, 2 * math.pi)
        dx, dy = math.cos(a), math.sin(a)
        t = _ray_capsule(ox, oy, dx, dy, length, r)
        ts = np.linspace(0, 0.4, 400001)
        px, py = ox + ts * dx, oy + ts * dy
        s = np.clip(px, 0, length)
        inside = np.hypot(px - s, py) <= r
        expected = ts[np.argmax(inside)] if inside.any() else math.inf
        assert t == pytest.approx(expected, abs=2e-6)


@pytest.mark.parametrize("n_rays", [1, 5, 10])
def test_analytic_scan_agrees_with_pymunk_queries(n_rays):
    """pymunk misses a capsule's round end for rays nearly parallel to the hand (a grazing case of its query); the
    analytic scan is exact there (brute-force test above). Everywhere else they agree."""
    rng = np.random.default_rng(n_rays)
    w = ClockWorld()
    agree = total = 0
    for _ in range(300):
        while True:
            try:
                w.reset(tuple(rng.uniform(0.02, 0.30, 2)), tuple(rng.uniform(0, 2 * math.pi, 2)))
                break
            except ValueError:
                continue
        diff = np.abs(w.scan(n_rays) - w.scan_pymunk(n_rays))
        agree += int((diff < 1e-6).sum())
        total += n_rays
    assert agree / total > 0.99


def test_bad_parameters_are_clear_errors():
    with pytest.raises(ValueError, match="area_width"):
        ClockParams(area_width=0.0)
    with pytest.raises(ValueError, match="fingertip_radius"):
        ClockParams(fingertip_radius=-0.01)
    with pytest.raises(ValueError, match="substeps"):
        ClockParams(substeps=0)
    with pytest.raises(ValueError, match="do not fit"):
        ClockParams(area_width=0.2)
    with pytest.raises(ValueError, match="n_rays"):
        ClockWorld().scan(0)
    with pytest.raises(ValueError, match="outside the operating area"):
        ClockWorld().reset((1.0, 0.1), (0.0, 0.0))
    with pytest.raises(ValueError, match="overlaps"):
        ClockWorld().reset((CX + 0.05, CY), (0.0, math.pi))
