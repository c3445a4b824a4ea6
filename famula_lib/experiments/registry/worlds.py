"""Worlds as data: named variants of :class:`~famula_lib.world.clock.ClockParams`, each with a one-line reason.

The paper gives none of the world's physical constants. ``plausible`` is the world fixed before any learning (issue 2)
and the world of the first Table I. The ``drive_*`` family varies one open constant, the fingertip's drive (force per
action; its top speed F tau / m follows from the drag), with everything else as in ``plausible`` -- including the
clock's clutch torques: the clock is the same toy clock whatever pushes it, so the law of the lever (the impulse
that starts a hand is ~1/d of where it acts) and the coasting of a pushed hand hold at every point (measured in
notebook 04). The learnability map (notebook 04) runs the paper's learner along this family and picks one world by
the rule of :func:`famula_lib.experiments.reading.learnability_rule.choose_world`, stated before Table I runs there.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace
from functools import partial

from famula_lib.world.clock import ClockParams
from famula_lib.world.env import ClockTableEnv

__all__ = [
    "DEFAULT_WORLD", "DRIVE_FORCES_MN", "WORLDS", "World", "clock_env_factory", "clock_env_kwargs", "drive_world_name",
    "get_world",
]


@dataclass(frozen=True)
class World:
    """A named world: its physical constants and why it exists."""

    name: str
    reason: str
    params: ClockParams

    def fingerprint(self) -> str:
        """A short hash of the constants (records of one world are never mixed with another's)."""
        blob = json.dumps(asdict(self.params), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:12]


DRIVE_FORCES_MN: tuple[float, ...] = (25.0, 37.5, 50.0, 75.0, 100.0, 150.0)
"""The learnability map's family: fingertip force per action in mN (25 mN is ``plausible``'s)."""


def drive_world_name(force_mn: float) -> str:
    """The registry name of the family's point at ``force_mn`` mN, e.g. ``drive_37.5mN``."""
    return f"drive_{force_mn:g}mN"


def _family() -> list[World]:
    base = ClockParams()
    out = []
    for f in DRIVE_FORCES_MN:
        params = replace(base, fingertip_force=f / 1000.0)
        out.append(World(drive_world_name(f), f"learnability map: fingertip drive {f:g} mN per action (top speed "
                                              f"{params.top_speed:.2f} m/s), all else as plausible", params))
    return out


WORLDS: dict[str, World] = {
    w.name: w
    for w in (
        World("plausible", "fixed before any learning (issue 2): a plausible toy clock; the first Table I's world",
              ClockParams()),
        *_family(),
    )
}
"""Every registered world by name."""

DEFAULT_WORLD = "drive_50mN"
"""The world a command uses when none is named: the world the learnability rule chose (notebook 04; its final choice
is ``results/learnability/choice.json``, and ``tests/test_chosen_world.py`` checks that the two agree). The first
Table I's world is named explicitly: ``--world plausible``."""


def get_world(name: str) -> World:
    """The registered world of a name; an unknown name lists the valid ones."""
    try:
        return WORLDS[name]
    except KeyError:
        raise ValueError(f"unknown world {name!r}; valid worlds are {sorted(WORLDS)}") from None


def clock_env_kwargs(world: str | None, steps_per_episode: int, **env_kwargs) -> dict:
    """The keyword arguments of :class:`~famula_lib.world.env.ClockTableEnv` (and of ``gymnasium.make(famula_lib.
    ENV_ID, ...)``) for the clock table in the registered ``world``: its constants as ``params`` (``None``: the
    ``params`` that ``env_kwargs`` give, else ``ClockParams()``), ``env_kwargs`` (``n_rays``, ``rewards``, ...) as
    given, and ``max_steps`` = ``steps_per_episode`` unless ``env_kwargs`` names it. Every clock environment of the
    experiments is made from these (:meth:`~famula_lib.experiments.registry.settings.Setting.make_env`,
    :func:`clock_env_factory`)."""
    kwargs = dict(env_kwargs)
    if world is not None:
        kwargs["params"] = get_world(world).params
    kwargs.setdefault("max_steps", int(steps_per_episode))
    return kwargs


def clock_env_factory(world: str | None, steps_per_episode: int, **env_kwargs) -> Callable[[], ClockTableEnv]:
    """``() -> ClockTableEnv`` of :func:`clock_env_kwargs` (an unknown world lists the valid ones now, not when the
    factory is called): what the experiments hand the learner, which needs a factory and knows no clock."""
    return partial(ClockTableEnv, **clock_env_kwargs(world, steps_per_episode, **env_kwargs))
