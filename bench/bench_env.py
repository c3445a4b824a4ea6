"""Benchmark: the cost of one full environment step (action, physics substeps, scans, rewards).

Prints microseconds per step for 5 and 10 rays under a uniformly random policy, and the share of the analytic scan
against pymunk's ray queries. Run: ``make bench`` or ``.venv/bin/python bench/bench_env.py``. Target: <= 40 us.
"""

import time

import numpy as np

from famula_lib.world.env import ClockTableEnv


def per_step_us(n_rays: int, steps: int = 30_000, repeats: int = 3) -> float:
    env = ClockTableEnv(n_rays=n_rays)
    actions = np.random.default_rng(0).integers(6, size=steps).tolist()
    best = float("inf")
    for r in range(repeats):
        env.reset(seed=r)
        start = time.perf_counter()
        for a in actions:
            if env.step(a)[3]:
                env.reset()
        best = min(best, (time.perf_counter() - start) / steps * 1e6)
    return best


def scan_us(n_rays: int, method: str, n: int = 20_000) -> float:
    env = ClockTableEnv(n_rays=n_rays)
    env.reset(seed=0)
    fn = getattr(env.world, method)
    start = time.perf_counter()
    for _ in range(n):
        fn(n_rays)
    return (time.perf_counter() - start) / n * 1e6


if __name__ == "__main__":
    print(f"date: {time.strftime('%Y-%m-%d')}, best of 3 runs of 30,000 random-policy steps")
    for n in (5, 10):
        print(f"env step, {n:2d} rays: {per_step_us(n):6.1f} us   (scan: analytic {scan_us(n, 'scan'):5.1f} us,"
              f" pymunk queries {scan_us(n, 'scan_pymunk'):5.1f} us)")
