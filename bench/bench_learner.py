"""Speed of the learner: environment steps per second, 25 runs in lock-step vs one run alone.

Usage (from the repository root)::

    .venv/bin/python bench/bench_learner.py                  # compiled update, 25 runs, 600 timed steps
    .venv/bin/python bench/bench_learner.py --no-compile     # the eager fallback
    .venv/bin/python bench/bench_learner.py --steps 1500 --repeats 3

Each measurement runs the real training loop (:class:`famula_lib.learner.training.LockstepTrainer` on
``famula/ClockTable-v0``, all rewards, the default :class:`~famula_lib.learner.agent.DQNConfig`: Double DQN, Boltzmann,
L1, replay 1500, one update per environment step): a first episode warms up (and compiles), then ``--repeats``
episodes of ``--steps`` steps are timed and the best is reported (the machine is shared; the best is the least
disturbed). The naive loop is one run written the textbook way (an ``nn.Module``, autograd, ``torch.optim.Adam``);
for reference the batched code with a single run is timed too (what training the runs one after another with this
code would cost).
Targets of issue 3: >= 5,000 steps/s for the batched loop on one core, >= 8x the naive loop.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import time
from functools import partial

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

import torch

from famula_lib.learner.config import DQNConfig
from famula_lib.learner.kernel import compile_available
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.env import ClockTableEnv
from famula_lib.world.recording import ClockRecorder

PHASES = ("env", "act", "observe", "learn", "replay_sample", "update")


def measure_textbook(steps: int, repeats: int, replay: int, env_kwargs: dict) -> float:
    """The naive way: one run, one ``nn.Module`` (:class:`famula_lib.learner.network.QNetwork`), autograd and
    ``torch.optim.Adam``, a numpy replay, one update per step -- the same maths (eq. 5, Huber, L1 on the mean
    |theta|, Boltzmann) written plainly. Returns the best env steps/s over ``repeats`` episodes."""
    import copy

    import numpy as np

    from famula_lib.learner.network import QNetwork

    c = DQNConfig(replay_capacity=replay)
    env = ClockTableEnv(**env_kwargs, max_steps=steps)
    obs, _ = env.reset(seed=0)
    d = obs.shape[0]
    net = QNetwork(d, activation=c.activation)
    target = copy.deepcopy(net).eval()
    opt = torch.optim.Adam(net.parameters(), lr=c.learning_rate)
    n_params = net.parameter_count()
    S, S2 = np.zeros((replay, d), np.float32), np.zeros((replay, d), np.float32)
    A, Rw = np.zeros(replay, np.int64), np.zeros(replay, np.float32)
    rng = np.random.default_rng(0)
    size = pos = t_total = 0
    best = 0.0
    for episode in range(repeats + 1):
        obs, _ = env.reset(seed=episode)
        t0 = time.perf_counter()
        for _ in range(steps):
            net.eval()
            with torch.no_grad():
                q = net(torch.from_numpy(obs))
            p = torch.softmax((q - q.max()) / 0.5, dim=-1).numpy().astype(np.float64)
            a = int(rng.choice(6, p=p / p.sum()))
            nxt, r, _, _, _ = env.step(a)
            S[pos], A[pos], Rw[pos], S2[pos] = obs, a, r, nxt
            pos, size, t_total = (pos + 1) % replay, min(size + 1, replay), t_total + 1
            obs = nxt
            if t_total % c.tau == 0:
                target.load_state_dict(net.state_dict())
            if t_total < c.learning_starts:
                continue
            i = rng.integers(0, size, c.batch_size)
            s, a_, r_, s2 = (torch.from_numpy(x[i]) for x in (S, A, Rw, S2))
            with torch.no_grad():
                a_star = net(s2).argmax(-1, keepdim=True)
                y = r_ + c.gamma * target(s2).gather(-1, a_star).squeeze(-1)
            net.train()
            q_sa = net(s).gather(-1, a_[:, None]).squeeze(-1)
            loss = torch.nn.functional.huber_loss(q_sa, y) + c.l1_lambda * sum(
                p_.abs().sum() for p_ in net.parameters()) / n_params
            opt.zero_grad()
            loss.backward()
            opt.step()
        if episode > 0:  # the first episode warms up
            best = max(best, steps / (time.perf_counter() - t0))
    return best


def measure(n_runs: int, steps: int, repeats: int, compile: bool, replay: int, env_kwargs: dict,
            torch_profile: bool = False) -> dict:
    config = DQNConfig(replay_capacity=replay)
    timings: dict = {}
    trainer = LockstepTrainer(config, partial(ClockTableEnv, **env_kwargs, max_steps=steps), n_runs=n_runs,
                              seed=0, steps_per_episode=steps, compile=compile, timings=timings,
                              recorder=ClockRecorder())
    t0 = time.perf_counter()
    trainer.run_episode()  # warm-up: replay filling, first updates, compilation
    warmup = time.perf_counter() - t0
    best = None
    for _ in range(repeats):
        timings.clear()
        t0 = time.perf_counter()
        trainer.run_episode()
        dt = time.perf_counter() - t0
        if best is None or dt < best["seconds"]:
            best = {"seconds": dt, "timings": dict(timings)}
    assert best is not None
    if torch_profile:
        from torch.profiler import profile

        with profile() as prof:  # one more episode, after the timed ones (the profiler slows it down)
            trainer.run_episode()
        print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=15))
    best["steps_per_s"] = n_runs * steps / best["seconds"]
    best["warmup_s"] = warmup
    best["compiled"] = trainer.agent.compiled
    best["target_cache"] = trainer.agent.target_cache
    return best


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=25, help="runs in the batched loop (default 25)")
    ap.add_argument("--steps", type=int, default=600, help="steps per timed episode (default 600)")
    ap.add_argument("--repeats", type=int, default=2, help="timed episodes per loop; the best is reported")
    ap.add_argument("--no-compile", action="store_true", help="eager update (the fallback without torch.compile)")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--replay", type=int, default=1500, help="replay capacity (default the paper's 1500)")
    ap.add_argument("--n-rays", type=int, default=5)
    ap.add_argument("--skip-naive", action="store_true")
    ap.add_argument("--torch-profile", action="store_true",
                    help="also print torch.profiler's top operations over one more episode of the batched loop")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.steps < 1 or args.repeats < 1 or args.threads < 1:
        ap.error("--runs, --steps, --repeats and --threads must be >= 1")
    torch.set_num_threads(args.threads)
    compile = not args.no_compile
    env_kwargs = {"n_rays": args.n_rays, "rewards": ("goal", "tutoring", "penalty")}
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), python {platform.python_version()}, "
          f"{platform.processor() or platform.machine()}; compile requested: {compile} "
          f"(available: {compile_available()}); replay {args.replay}; {args.steps} steps per timed episode")

    batched = measure(args.runs, args.steps, args.repeats, compile, args.replay, env_kwargs, args.torch_profile)
    print(f"\nbatched, {args.runs} runs: {batched['steps_per_s']:8.0f} env steps/s "
          f"(warm-up episode incl. compile {batched['warmup_s']:.1f} s; compiled: {batched['compiled']}; "
          f"target cache: {batched['target_cache']})")
    lock_steps = args.steps
    tm = batched["timings"]
    total_ms = 1e3 * batched["seconds"] / lock_steps
    print(f"  per lock-step of {args.runs} env steps: {total_ms:.2f} ms")
    for phase in PHASES:
        if phase in tm:
            ms = 1e3 * tm[phase] / lock_steps
            indent = "    " if phase in ("replay_sample", "update") else "  "
            print(f"{indent}{phase:<14s}{ms:7.3f} ms  {100 * ms / total_ms:5.1f} %")
    other = total_ms - sum(1e3 * tm.get(p, 0.0) / lock_steps for p in ("env", "act", "observe", "learn"))
    print(f"  {'loop/other':<14s}{other:7.3f} ms  {100 * other / total_ms:5.1f} %")

    if not args.skip_naive:
        naive = measure_textbook(args.steps, args.repeats, args.replay, env_kwargs)
        print(f"\nnaive one-run loop (nn.Module, autograd, torch.optim.Adam): {naive:8.0f} env steps/s")
        print(f"ratio batched / naive: {batched['steps_per_s'] / naive:.1f}x")
        one = measure(1, args.steps, args.repeats, compile, args.replay, env_kwargs)
        print(f"this code with R = 1 (one run alone, same path as batched): {one['steps_per_s']:8.0f} env steps/s; "
              f"ratio batched / R=1: {batched['steps_per_s'] / one['steps_per_s']:.1f}x")
    print("\ntargets: >= 5000 steps/s batched on one core, >= 8x the naive loop")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
