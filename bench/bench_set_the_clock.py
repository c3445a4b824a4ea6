"""Speed of ``famula/SetTheClock-v0`` beside ``famula/ClockTable-v0``: environment steps per second, alone and inside
the batched trainer.

Usage (from the repository root)::

    .venv/bin/python bench/bench_set_the_clock.py                         # defaults below
    .venv/bin/python bench/bench_set_the_clock.py --steps 6000 --repeats 6 --runs 25 --episode-steps 1500

* **Alone**: ``--steps`` uniformly random actions (the same pre-drawn sequence for both), each environment as
  ``gymnasium.make(id).unwrapped`` with its defaults (ClockTable-v0: all three reward signals; SetTheClock-v0: level
  "minute", observe "differences"), episodes of 1500 steps from the same start states (fingertip, hands) for both,
  so that both simulate the same physics (an episode that sets the clock ends early and the next one starts). The
  two are timed alternately, ``--repeats`` times each; each one's best and median are reported (on a shared machine
  the best is the least disturbed). Then what the task adds to a step, on one instance with exactly the same physics:
  the base class's ``step`` against SetTheClock's, best of ``--repeats`` x 1500 steps each.
* **In the trainer**: :class:`famula_lib.learner.training.LockstepTrainer` (default :class:`DQNConfig`, eager update,
  one torch thread) with ``--runs`` runs and ``--episode-steps`` steps per episode, one warm-up episode, then
  ``--episodes`` timed episodes per environment, alternating. The trainer's episode is its environments' own (it
  refuses one that ends early), so both environments are wrapped alike in :class:`Continuing`, which resets one that
  sets the clock and carries on; ClockTable-v0 never terminates, so the wrapper only costs it a call.

The issue's target: SetTheClock-v0 trains at >= 90 % of ClockTable-v0's environment steps per second.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from collections.abc import Callable

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import gymnasium as gym
import numpy as np
import torch

import famula_lib
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.env import ClockTableEnv
from famula_lib.world.recording import ClockRecorder
from famula_lib.world.set_the_clock import SetTheClockEnv

IDS = (famula_lib.ENV_ID, famula_lib.SET_THE_CLOCK_ID)


class Continuing:
    """An environment whose terminations are hidden: on ``terminated`` it is reset (seeded from its own stream) and
    the first observation of the new episode is returned instead, as a Gymnasium vector env's autoreset does."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self.action_space, self.observation_space = env.action_space, env.observation_space

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        return self.env.reset(seed=seed, options=options)

    def step(self, action: int):
        obs, reward, terminated, truncated, info = self.env.step(action)
        if terminated:
            obs, _ = self.env.reset()
        return obs, reward, False, truncated, info


def make(env_id: str, max_steps: int | None = None) -> gym.Env:
    kwargs = {} if max_steps is None else {"max_steps": max_steps}
    return gym.make(env_id, disable_env_checker=True, **kwargs).unwrapped


def starts(n: int) -> list[dict]:
    """``n`` start states (fingertip position, hand angles) as the base task draws them (seeds 0..n-1): both
    environments start each episode from the same one, so the physics they simulate is the same (a random
    fingertip's contacts, which cost pymunk time, differ from one start to another)."""
    env = make(famula_lib.ENV_ID)
    out = []
    for seed in range(n):
        env.reset(seed=seed)
        out.append({"fingertip_position": env.world.fingertip_position, "hand_angles": env.world.hand_angles})
    return out


def alone(env_id: str, actions: list[int], start_states: list[dict]) -> tuple[float, np.ndarray]:
    """(env steps per second over ``actions``, each step's duration in us); each episode, and one that ends early,
    starts from the next of ``start_states``."""
    env = make(env_id)
    episode = 0
    env.reset(seed=episode, options=start_states[episode])
    step, reset, clock = env.step, env.reset, time.perf_counter
    durations = np.empty(len(actions))
    t_start = clock()
    for i, a in enumerate(actions):
        t0 = clock()
        _, _, terminated, truncated, _ = step(a)
        durations[i] = clock() - t0
        if terminated or truncated:
            episode += 1
            reset(seed=episode, options=start_states[episode % len(start_states)])
    return len(actions) / (clock() - t_start), 1e6 * durations


def task_overhead(actions: list[int], start: dict, repeats: int) -> np.ndarray:
    """What the task adds to a step (us): on one SetTheClockEnv instance, from the same start and with the same
    actions, so that both simulate exactly the same physics, the base class's ``step`` and SetTheClock's are timed
    step by step, alternately; returns the per-step differences, (repeats x len(actions),)."""
    env = SetTheClockEnv()
    options = {**start, "target_time": (3, 0)}
    base_step, clock = ClockTableEnv.step, time.perf_counter
    durations = np.empty((2, repeats, len(actions)))
    for r in range(repeats):
        for i in (0, 1) if r % 2 == 0 else (1, 0):
            step = env.step if i else (lambda a: base_step(env, a))
            env.reset(seed=0, options=options)
            for t, a in enumerate(actions):
                t0 = clock()
                step(a)
                durations[i, r, t] = clock() - t0
    return 1e6 * (durations[1] - durations[0]).ravel()


def trainer_for(env_id: str, runs: int, episode_steps: int) -> LockstepTrainer:
    factory: Callable[[], Continuing] = lambda: Continuing(make(env_id, episode_steps))
    return LockstepTrainer(DQNConfig(), seed=0, run_ids=list(range(runs)), steps_per_episode=episode_steps,
                           env_factory=factory, torch_threads=1, recorder=ClockRecorder())


def in_trainer(trainer: LockstepTrainer, timings: dict) -> tuple[float, float]:
    """(env steps per second of one training episode, env steps per second of its environment phase alone)."""
    timings.clear()
    trainer.timings = trainer.agent.timings = timings
    t0 = time.perf_counter()
    trainer.run_episode()
    seconds = time.perf_counter() - t0
    steps = trainer.n_runs * trainer.steps_per_episode
    return steps / seconds, steps / timings["env"]


def report(sps: dict[str, list[float]]) -> float:
    """Print each environment's best and median env steps/s and the ratios; returns the ratio of the bests."""
    for env_id in IDS:
        best, median = max(sps[env_id]), float(np.median(sps[env_id]))
        print(f"    {env_id:24s} best {best:8.0f} ({1e6 / best:6.1f} us/step), median {median:8.0f}")
    new, base = sps[IDS[1]], sps[IDS[0]]
    ratio = max(new) / max(base)
    print(f"    ratio SetTheClock / ClockTable: best {ratio:.3f}, median {float(np.median(new) / np.median(base)):.3f}")
    return ratio


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1500, help="random-action steps per timed repeat, alone")
    ap.add_argument("--repeats", type=int, default=10, help="alternating repeats alone")
    ap.add_argument("--runs", type=int, default=5, help="runs in lock-step in the trainer")
    ap.add_argument("--episode-steps", type=int, default=200, help="steps per trainer episode")
    ap.add_argument("--episodes", type=int, default=8, help="timed trainer episodes per environment, alternating")
    args = ap.parse_args(argv)
    if min(args.steps, args.repeats, args.runs, args.episode_steps, args.episodes) < 1:
        ap.error("every count must be >= 1")
    torch.set_num_threads(1)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}, python {platform.python_version()}, torch {torch.__version__}, "
          f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores; 1 torch thread")

    actions = np.random.default_rng(0).integers(6, size=args.steps).tolist()
    start_states = starts(args.steps // 1500 + 2)
    alone_sps: dict[str, list[float]] = {env_id: [] for env_id in IDS}
    step_us: dict[str, list[np.ndarray]] = {env_id: [] for env_id in IDS}
    for r in range(args.repeats):
        for env_id in IDS if r % 2 == 0 else IDS[::-1]:
            sps, durations = alone(env_id, actions, start_states)
            alone_sps[env_id].append(sps)
            step_us[env_id].append(durations)
    print(f"\nalone, random actions, {args.repeats} alternating repeats of {args.steps} steps:")
    print("  throughput of each repeat (env steps/s; on a busy machine every repeat is preempted now and then):")
    report(alone_sps)
    typical = {env_id: float(np.median(np.concatenate(step_us[env_id]))) for env_id in IDS}
    print("  the median step (us), which preemptions do not move:")
    for env_id in IDS:
        print(f"    {env_id:24s} {typical[env_id]:6.1f} us = {1e6 / typical[env_id]:8.0f} steps/s")
    print(f"    ratio SetTheClock / ClockTable (steps/s): {typical[IDS[0]] / typical[IDS[1]]:.3f}")
    added = task_overhead(actions[:1500], start_states[0], args.repeats)
    print(f"  one instance, the same start and actions (the same physics), {args.repeats} x 1500 steps each, "
          f"alternating: the task adds a median {np.median(added):.1f} us per step (quartiles "
          f"{np.percentile(added, 25):.1f}, {np.percentile(added, 75):.1f})")

    trainers = {env_id: trainer_for(env_id, args.runs, args.episode_steps) for env_id in IDS}
    timings: dict = {}
    for env_id in IDS:
        in_trainer(trainers[env_id], timings)  # warm-up: replay filling, first updates
    total: dict[str, list[float]] = {env_id: [] for env_id in IDS}
    env_phase: dict[str, list[float]] = {env_id: [] for env_id in IDS}
    for e in range(args.episodes):
        for env_id in IDS if e % 2 == 0 else IDS[::-1]:
            sps, env_sps = in_trainer(trainers[env_id], timings)
            total[env_id].append(sps)
            env_phase[env_id].append(env_sps)
    print(f"\nin LockstepTrainer ({args.runs} runs x {args.episode_steps} steps per episode, default DQNConfig, eager, "
          f"1 thread), {args.episodes} alternating episodes after one warm-up each:")
    print("  training (env steps/s of the whole loop):")
    ratio = report(total)
    print("  its environment phase alone (env steps/s):")
    report(env_phase)
    print(f"\ntarget: SetTheClock-v0 trains at >= 90 % of ClockTable-v0's env steps/s: best-of ratio {ratio:.3f} "
          f"({'met' if ratio >= 0.9 else 'NOT met'}; on a busy machine read the medians beside it)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
