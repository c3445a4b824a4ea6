"""The walls hold the fingertip, driven into walls and corners through the public Gymnasium API.

The area's boundary is four thin segments (half-thickness r_w) backed by deep blocks (``clock.py``). pymunk finds a
contact at the end of each physics step; a fingertip whose centre would cross a wall's centre line within one step
(faster than (r_f + r_w) / dt = 0.68 m/s for dt = 25 ms) would be pushed outwards by the thin wall and inwards by the
block, and held outside the area for good. Containment by construction (``ClockWorld._crossing_split``) splits such a
step, and only such a step, so that pymunk meets the wall's inner side first: the fingertip bounces as off any wall.
A world whose fingertip never arrives that fast (``ClockParams.can_cross_walls`` is False: every registered world up
to 75 mN) keeps its trajectories bit for bit; the others (100 and 150 mN, and the 0.3 and 0.5 N worlds below) are held
by the containment, and the behaviour fingerprint has a part (``walls:<world>``) that probes it there."""

import math
from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

import famula_lib  # noqa: F401  (registers famula/ClockTable-v0)
from famula_lib.experiments.registry.worlds import WORLDS, get_world
from famula_lib.world.clock import ClockParams

WALLS_AND_CORNERS = [(0,), (2,), (3,), (0, 1), (3, 4)]  # +x, 144 and 216 degrees, two corners (from a seeded start)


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


def impact_outside(params: ClockParams, env=None) -> str | None:
    """The impact at full speed: straight from the far wall into the right wall (+x) and the top wall (72 degrees),
    from 41 starts 0-2 cm off the far wall (the arrival's phase within a physics step decides a crossing), 30 steps
    each (the impact comes after ~8, the rest is pressed against the wall). The first case and step outside, or None.
    ``env``: one of ``params`` to drive (else a new one)."""
    p, env = params, env if env is not None else _env(params)
    near = p.fingertip_radius + p.wall_radius
    for action, start in ((0, lambda s: (s, 0.03)), (1, lambda s: (0.03, s))):
        for s in np.linspace(near, near + 0.02, 41):
            env.reset(options={"fingertip_position": start(s), "hand_angles": (math.pi / 4, math.pi / 4 + 0.2)})
            for t in range(30):
                _, _, _, _, info = env.step(action)
                if _outside(info, p):
                    return f"action {action} from {start(s)}, step {t + 1}: fingertip at {info['fingertip_position']}"
    return None


@pytest.mark.parametrize("world", list(WORLDS))
def test_every_registered_world_is_accepted_and_holds_the_fingertip_pressed_into_walls_and_corners(world):
    assert pressed_outside(get_world(world).params) is None


@pytest.mark.parametrize("world", list(WORLDS))
def test_every_registered_world_holds_the_fingertip_at_its_fastest_impacts(world):
    assert impact_outside(get_world(world).params) is None


@pytest.mark.parametrize("force", [0.3, 0.5], ids=["0.3N", "0.5N"])
def test_a_world_whose_fingertip_crosses_a_wall_in_one_physics_step_is_contained(force):
    """At 0.3 and 0.5 N the fingertip arrives at a wall at several times the crossing speed; it stays inside at every
    step, pressed into walls and corners and at its fastest impacts."""
    params = replace(ClockParams(), fingertip_force=force)
    assert params.can_cross_walls and params.arrival_speed > 2 * params.crossing_speed
    assert pressed_outside(params) is None
    assert impact_outside(params) is None


def test_the_worlds_where_the_containment_can_act():
    """The diagonal push's arrival speed against the crossing speed: the worlds up to 75 mN stay below it (0.64
    against 0.68 m/s at 75 mN), 100 and 150 mN above (0.80 and 1.07 m/s)."""
    assert [n for n, w in WORLDS.items() if w.params.can_cross_walls] == ["drive_100mN", "drive_150mN"]
    assert ClockParams().crossing_speed == pytest.approx(0.68)
    assert get_world("drive_75mN").params.arrival_speed == pytest.approx(0.642, abs=1e-3)


def _impact_splits(params: ClockParams) -> set[int]:
    """Into how many parts the containment split each physics step of the full-speed impacts (``impact_outside``'s
    drives: straight from the far wall into the right and the top wall, 41 starting phases each) and of 600 random
    steps."""
    env = _env(params)
    world = env.unwrapped.world
    splits: list[int] = []
    original = world._crossing_split
    world._crossing_split = lambda dt: splits.append(original(dt)) or splits[-1]
    assert impact_outside(params, env) is None  # the same env: reset() keeps the world and its patched method
    env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(600):
        env.step(int(rng.integers(6)))
    return set(splits)


def test_the_containment_leaves_a_step_that_crosses_no_wall_alone():
    """In a world whose fingertip never crosses a wall (75 mN, the fastest such), no physics step is split, not even
    at its fastest impacts: the trajectories are those of the thin walls alone (the records made before the
    containment stay valid by the behaviour fingerprint). At 100 mN the same impacts are split (the control: the
    drives reach the speed at which the containment acts)."""
    assert _impact_splits(get_world("drive_75mN").params) == {1}
    assert max(_impact_splits(get_world("drive_100mN").params)) > 1
