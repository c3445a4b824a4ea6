"""Environment steps per second: Stable-Baselines3's DQN against ours, in one process, on the same machine.

Usage (from the repository root)::

    .venv/bin/python bench/bench_sb3.py [--world drive_50mN] [--steps 1500] [--runs 5]

Both learn on ``famula/ClockTable-v0`` in the same world with one gradient update per environment step, one torch
thread. SB3 (``famula_lib.experiments.studies.sb3_baseline``, the paper's values mapped to its options) trains one run at a
time, as SB3 does; ours trains the same number of runs in lock-step (``LockstepTrainer``, our epsilon-greedy setting,
compiled update where available) and, for reference, one run alone. Each is timed over one episode of ``--steps``
steps after a warm-up episode (the replay filled, the first updates made, compilation done). On a shared machine
the numbers are noisy; the ratio, measured minutes apart in one process, less so.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import torch


def sb3_steps_per_second(world: str, steps: int) -> float:
    from stable_baselines3 import DQN

    from famula_lib.experiments.studies.sb3_baseline import make_env, sb3_options

    env = make_env(world, steps)
    model = DQN("MlpPolicy", env, seed=0, device="cpu", verbose=0, **sb3_options(steps_per_episode=steps))
    model.learn(total_timesteps=steps)  # warm-up episode
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    return steps / (time.perf_counter() - t0)


def ours_steps_per_second(world: str, steps: int, runs: int, compile: bool) -> float:
    from famula_lib.experiments.registry.settings import PAPER_SETTINGS
    from famula_lib.learner.training import LockstepTrainer
    from famula_lib.world.recording import ClockRecorder

    setting = PAPER_SETTINGS["epsilon_greedy"]
    trainer = LockstepTrainer(setting.config(), n_runs=runs, seed=0, steps_per_episode=steps, compile=compile,
                              env_factory=setting.env_factory(world, steps), recorder=ClockRecorder())
    trainer.run_episode()
    t0 = time.perf_counter()
    trainer.run_episode()
    return runs * steps / (time.perf_counter() - t0)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--no-compile", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    import stable_baselines3

    from famula_lib.learner.kernel import compile_available

    compile = not args.no_compile and compile_available()
    print(f"{platform.processor() or platform.machine()}, torch {torch.__version__}, SB3 {stable_baselines3.__version__},"
          f" 1 thread, world {args.world}, {args.steps} steps timed after a warm-up episode")
    sb3 = sb3_steps_per_second(args.world, args.steps)
    batched = ours_steps_per_second(args.world, args.steps, args.runs, compile)
    single = ours_steps_per_second(args.world, args.steps, 1, compile)
    print(f"SB3 DQN, one run:                       {sb3:7.0f} env steps/s")
    print(f"ours, {args.runs} runs in lock-step ({'compiled' if compile else 'eager'}): {batched:7.0f} env steps/s"
          f"  ({batched / sb3:.1f}x SB3)")
    print(f"ours, one run ({'compiled' if compile else 'eager'}):              {single:7.0f} env steps/s"
          f"  ({single / sb3:.1f}x SB3)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
