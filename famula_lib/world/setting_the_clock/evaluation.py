"""How a policy sets the clock: success and steps over seeded episodes of ``famula/SetTheClock-v0``, and the command
line that measures the scripted controller against the random policy (``python -m famula_lib.world.set_the_clock``)."""

from __future__ import annotations

import argparse
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from famula_lib.checks import check_int
from famula_lib.world.clock import ClockParams
from famula_lib.world.policies import RandomPolicy
from famula_lib.world.setting_the_clock.controller import SetTheClockController
from famula_lib.world.setting_the_clock.env import SetTheClockEnv
from famula_lib.world.setting_the_clock.face import LEVELS, SetTheClockParams

__all__ = ["SettingResult", "evaluate_setting", "main"]


@dataclass(frozen=True)
class SettingResult:
    """How a policy set the clock over a set of episodes.

    seeds: the episodes' reset seeds, shape (N,). success: whether each set the clock, (N,) bool. steps: the time-steps
    each took (the step it succeeded at, or max_steps), (N,) int.
    """

    level: str
    seeds: tuple[int, ...]
    success: np.ndarray
    steps: np.ndarray

    @property
    def success_rate(self) -> float:
        """The fraction of episodes (0..1) that set the clock."""
        return float(self.success.mean())

    @property
    def mean_steps(self) -> float:
        """Mean time-steps to set the clock over the successful episodes (nan if none succeeded)."""
        return float(self.steps[self.success].mean()) if self.success.any() else math.nan

    def summary(self) -> str:
        """One line: how many episodes set the clock, and in how many steps on average."""
        n = len(self.seeds)
        steps = f"mean {self.mean_steps:.1f} steps to set" if self.success.any() else "none set"
        return f"level {self.level!r}: {int(self.success.sum())}/{n} set ({100 * self.success_rate:.1f} %), {steps}"


def evaluate_setting(
    make_policy: Callable[[int], Callable[[SetTheClockEnv, np.ndarray], int]],
    seeds: Sequence[int],
    level: str = "minute",
    observe: str = "differences",
    task: SetTheClockParams | None = None,
    params: ClockParams | None = None,
) -> SettingResult:
    """Play one episode per seed: the env resets with the seed and the policy is ``make_policy(seed)``, a callable
    ``(env, obs) -> action`` (e.g. ``lambda s: SetTheClockController()`` or ``RandomPolicy``)."""
    seeds = tuple(check_int(s, "seed", 0) for s in seeds)
    if not seeds:
        raise ValueError("evaluate_setting needs at least one seed")
    env = SetTheClockEnv(level=level, observe=observe, task=task, params=params)
    success = np.zeros(len(seeds), dtype=bool)
    steps = np.zeros(len(seeds), dtype=np.int64)
    for i, seed in enumerate(seeds):
        policy = make_policy(seed)
        obs, _ = env.reset(seed=seed)
        for t in range(env.max_steps):
            obs, _, terminated, truncated, info = env.step(policy(env, obs))
            if terminated or truncated:
                break
        success[i], steps[i] = info["success"], t + 1
    return SettingResult(level, seeds, success, steps)


def main(argv: Sequence[str] | None = None) -> int:
    """Measure the scripted controller and the random policy: ``python -m famula_lib.world.set_the_clock``."""
    ap = argparse.ArgumentParser(description="Success rate and steps to set the clock: scripted controller vs random.")
    ap.add_argument("--level", choices=(*LEVELS, "all"), default="all")
    ap.add_argument("--episodes", type=int, default=40, help="episodes per policy and level (seeds seed..seed+N-1)")
    ap.add_argument("--seed", type=int, default=0, help="first reset seed (default 0)")
    args = ap.parse_args(argv)
    seeds = range(args.seed, args.seed + check_int(args.episodes, "--episodes", 1))
    levels = LEVELS if args.level == "all" else (args.level,)
    for level in levels:
        for name, make in (("scripted", lambda s: SetTheClockController()), ("random", RandomPolicy)):
            t0 = time.perf_counter()
            result = evaluate_setting(make, seeds, level=level)
            print(f"{name:8s} {result.summary()}  [seeds {seeds.start}..{seeds.stop - 1}, "
                  f"{time.perf_counter() - t0:.1f} s]")
    return 0

