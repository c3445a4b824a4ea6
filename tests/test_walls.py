"""The walls hold the fingertip, driven into walls and corners through the public Gymnasium API.

The area's boundary is four thin segments (half-thickness r_w) backed by deep blocks (``clock.py``). pymunk finds a
contact at the end of each physics step; a fingertip whose centre crosses a wall's centre line within one step (it
moved more than r_f + r_w, i.e. faster than (r_f + r_w) / dt = 0.68 m/s for dt = 25 ms) is then pushed outwards by the
thin wall and inwards by the block, and held outside the area for good. The fastest the fingertip can arrive at a wall
is about a straight push from rest across the area, so a world either never reaches that speed (its walls hold) or
does. Pressed into a wall or a corner every registered world holds the fingertip; at its fastest impacts the worlds
up to 75 mN do, while ``drive_100mN`` and ``drive_150mN`` do not (measured: from 2-3 and 7-10 of the 41 starts of
each drive below), nor any 0.3 N or 0.5 N world. Those are marked ``xfail(strict=True)``: issue "house, second pass"
item 1 is open there -- refusing them would drop two registered worlds, containing them changes their committed
records' behaviour (the random policy's fingertip escapes in about one episode in four at 150 mN) -- and a fix makes
these tests pass, so strict xfail then fails until the marks go."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import famula_lib  # noqa: F401  (registers famula/ClockTable-v0)
from famula_lib.experiments.registry.worlds import WORLDS, get_world
from famula_lib.world.clock import ClockParams

WALLS_AND_CORNERS = [(0,), (2,), (3,), (0, 1), (3, 4)]  # +x, 144 and 216 degrees, two corners (from a seeded start)


def crossing_speed(p: ClockParams) -> float:
    """The speed (m/s) at which the fingertip's centre can cross a wall's centre line in one physics step."""
    return (p.fingertip_radius + p.wall_radius) / p.dt


def arrival_speed(p: ClockParams) -> float:
    """The speed (m/s) of a straight push from rest across the area: x(t) = v_top (t - tau (1 - e^(-t/tau))) over the
    centre's free range W - 2 (r_f + r_w), solved for t by bisection; v = v_top (1 - e^(-t/tau))."""
    tau, v_top = p.fingertip_drag_time, p.top_speed
    free = min(p.area_width, p.area_height) - 2 * (p.fingertip_radius + p.wall_radius)
    lo, hi = 0.0, 100.0
    for _ in range(100):
        t = (lo + hi) / 2
        lo, hi = (t, hi) if v_top * (t - tau * (1 - math.exp(-t / tau))) < free else (lo, t)
    return v_top * (1 - math.exp(-lo / tau))


def _env(params: ClockParams):
    return gym.make("famula/ClockTable-v0", params=params, max_steps=1500)


def _outside(info: dict, p: ClockParams) -> bool:
    x, y = info["fingertip_position"]
    return not (0.0 < x < p.area_width and 0.0 < y < p.area_height)


def pressed_outside(params: ClockParams) -> str | None:
    """Pressed into walls and corners: the five patterns of ``WALLS_AND_CORNERS``, each for a whole episode of 1500
    steps from a seeded start. The first case and step at which the fingertip's centre is outside the area, or None."""
    p, env = params, _env(params)
    for actions in WALLS_AND_CORNERS:
        _, info = env.reset(seed=3)
        for t in range(1500):
            _, _, _, _, info = env.step(actions[t % len(actions)])
            if _outside(info, p):
                return f"actions {actions} from seed 3, step {t + 1}: fingertip at {info['fingertip_position']}"
    return None


def impact_outside(params: ClockParams) -> str | None:
    """The impact at full speed: straight from the far wall into the right wall (+x) and the top wall (72 degrees),
    from 41 starts 0-2 cm off the far wall (the arrival's phase within a physics step decides a crossing), 30 steps
    each (the impact comes after ~8, the rest is pressed against the wall). The first case and step outside, or None."""
    p, env = params, _env(params)
    near = p.fingertip_radius + p.wall_radius
    for action, start in ((0, lambda s: (s, 0.03)), (1, lambda s: (0.03, s))):
        for s in np.linspace(near, near + 0.02, 41):
            env.reset(options={"fingertip_position": start(s), "hand_angles": (math.pi / 4, math.pi / 4 + 0.2)})
            for t in range(30):
                _, _, _, _, info = env.step(action)
                if _outside(info, p):
                    return f"action {action} from {start(s)}, step {t + 1}: fingertip at {info['fingertip_position']}"
    return None


def _escapes(params: ClockParams) -> bool:
    return arrival_speed(params) > crossing_speed(params)


def _case(name: str, params: ClockParams):
    if not _escapes(params):
        return pytest.param(params, id=name)
    reason = (f"{name}: arrives at a wall at ~{arrival_speed(params):.2f} m/s, above the {crossing_speed(params):.2f} "
              f"m/s at which its centre crosses the wall in one physics step; issue 'house, second pass' item 1 open")
    return pytest.param(params, id=name, marks=pytest.mark.xfail(strict=True, reason=reason))


@pytest.mark.parametrize("world", list(WORLDS))
def test_every_registered_world_is_accepted_and_holds_the_fingertip_pressed_into_walls_and_corners(world):
    assert pressed_outside(get_world(world).params) is None


@pytest.mark.parametrize("params", [_case(name, w.params) for name, w in WORLDS.items()])
def test_every_registered_world_holds_the_fingertip_at_its_fastest_impacts(params):
    assert impact_outside(params) is None


@pytest.mark.parametrize("force", [
    pytest.param(f, id=f"{f:g}N", marks=pytest.mark.xfail(strict=True, reason="walls cannot hold it (item 1 open)"))
    for f in (0.3, 0.5)
])
def test_a_world_the_walls_cannot_hold_is_refused_or_contained(force):
    """Either the world is refused with a message naming the limit, or the fingertip stays inside at every step."""
    try:
        params = replace(ClockParams(), fingertip_force=force)
        _env(params)
    except ValueError as error:
        assert "fingertip_force" in str(error) and "walls" in str(error)
        return
    assert pressed_outside(params) is None
    assert impact_outside(params) is None


def test_the_predicted_limit_lies_between_the_registered_worlds_that_hold_and_those_that_do_not():
    """The straight push's arrival speed against the crossing speed: the worlds up to 75 mN stay below it (0.59 against
    0.68 m/s at 75 mN), 100 and 150 mN above (0.73 and 0.96 m/s); the tests above check the prediction both ways."""
    assert not _escapes(get_world("drive_75mN").params)
    assert _escapes(get_world("drive_100mN").params) and _escapes(get_world("drive_150mN").params)
    assert crossing_speed(ClockParams()) == pytest.approx(0.68)
