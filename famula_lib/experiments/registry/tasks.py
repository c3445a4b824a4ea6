"""The tasks a run can learn, by name: what a :class:`~famula_lib.experiments.registry.spec.RunSpec`'s ``task`` names
and how its environment is made. The learner is handed the factory and knows no task (issue "house, third pass").

==================  =========================================  ==========================================
task                environment                                reward signals
==================  =========================================  ==========================================
``keep_moving``     ``famula/ClockTable-v0`` (Section II)      the spec's: goal-derived, tutoring, penalty
``set_clock_min``   ``famula/SetTheClock-v0``, level minute    the task's own: progress, success, penalty
``set_clock_both``  ``famula/SetTheClock-v0``, level both      the task's own: progress, success, penalty
==================  =========================================  ==========================================

``keep_moving`` is the paper's task (every record of Table I, the map and the multiverse); the other two are the
follow-up of issue "set the clock" (:mod:`famula_lib.world.set_the_clock`), whose rewards are fixed by the task and
so are named, not chosen, in a spec.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

import gymnasium as gym

from famula_lib.experiments.registry.worlds import clock_env_factory, get_world
from famula_lib.world.set_the_clock import SetTheClockEnv

__all__ = ["KEEP_MOVING", "SET_THE_CLOCK_REWARDS", "TASKS", "check_task", "task_env_factory", "task_of_level"]

KEEP_MOVING = "keep_moving"
"""The paper's task: keep the clock's hands moving (``famula/ClockTable-v0``)."""

SET_THE_CLOCK_REWARDS = ("progress", "success", "penalty")
"""The reward signals of setting the clock (:class:`~famula_lib.world.set_the_clock.SetTheClockParams`), fixed by
the task."""

TASKS: dict[str, str | None] = {KEEP_MOVING: None, "set_clock_min": "minute", "set_clock_both": "both"}
"""Every task by name -> the set-the-clock level it plays (``None``: the paper's task)."""


def check_task(task: str, rewards: tuple[str, ...]) -> None:
    """Refuse an unknown task (listing the valid ones) and, for setting the clock, other rewards than its own."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; valid tasks are {sorted(TASKS)}")
    if TASKS[task] is not None and tuple(rewards) != SET_THE_CLOCK_REWARDS:
        raise ValueError(f"task {task!r} has the rewards {SET_THE_CLOCK_REWARDS}, fixed by the task; got {rewards}")


def task_of_level(level: str) -> str:
    """The set-the-clock task of a level (``"minute"`` -> ``"set_clock_min"``); an unknown level lists the valid."""
    for task, plays in TASKS.items():
        if plays == level:
            return task
    raise ValueError(f"unknown level {level!r}; valid levels are {sorted(v for v in TASKS.values() if v)}")


def task_env_factory(task: str, world: str, steps_per_episode: int, n_rays: int = 5,
                     rewards: tuple[str, ...] = ("goal", "tutoring", "penalty"), **extra) -> Callable[[], gym.Env]:
    """``() -> env`` of ``task`` in the registered ``world``: episodes of ``steps_per_episode`` steps (for setting
    the clock: at most that many, ended early when the clock is set), ``n_rays`` rays (setting the clock: the paper's
    5 only), ``rewards`` (the paper's task: the spec's signals; setting the clock: its own, checked), ``extra``: more
    keyword arguments of the environment (e.g. ``render_mode``)."""
    check_task(task, tuple(rewards))
    level = TASKS[task]
    if level is None:
        return clock_env_factory(world, steps_per_episode, n_rays=n_rays, rewards=tuple(rewards), **extra)
    if n_rays != 5:
        raise ValueError(f"task {task!r} scans with the paper's 5 rays; got n_rays={n_rays}")
    return partial(SetTheClockEnv, level=level, max_steps=int(steps_per_episode), params=get_world(world).params,
                   **extra)
