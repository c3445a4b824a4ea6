"""A trusted DQN beside ours: Stable-Baselines3's ``DQN`` on the same Gymnasium environment, in the same world.

It answers a reader's first question about a reproduction that does not learn: is it the method or our code? SB3 gets
the paper's values where it has an option for them (:func:`sb3_options`), taken from our epsilon-greedy setting (the
closest of Table I's settings to what SB3 can express):

====================  ==================================  ==============================================
paper / ours          SB3 option                          value
====================  ==================================  ==============================================
replay, last 1500     ``buffer_size``                     1500
batch of 32           ``batch_size``                      32
Fig. 3: 5 x 96 ELU    ``policy_kwargs``                   ``net_arch=[96]*5, activation_fn=nn.ELU``
one update per step   ``train_freq``, ``gradient_steps``  1, 1
target copy / tau     ``target_update_interval``          tau (1000 steps)
epsilon 1 -> 0.01     ``exploration_*``                   linear over the first 10 of 100 episodes
gamma, Adam lr        ``gamma``, ``learning_rate``        0.99, 1e-3 (Adam is SB3's default optimiser)
Huber loss            (SB3's loss)                        smooth L1 = Huber with delta 1 (SB3's fixed loss)
====================  ==================================  ==============================================

What cannot be mapped, and so differs: **Double DQN** (eq. 5; SB3's DQN bootstraps with ``max_a Q_target``, eq. 4),
**Boltzmann** exploration (eq. 10), the **L1 penalty**, the **per-batch input normalisation** of Fig. 3 (SB3 feeds the
raw distances), and SB3's gradient-norm clipping at 10 (``max_grad_norm``), which ours does not do.

Readings, as in Table I: the **train** reading is the score (% of steps with a hand moving) of each training episode;
the **greedy** reading plays one evaluation episode with ``predict(deterministic=True)`` (no exploration, no
learning) after each of the last ``greedy_last`` training episodes. Seeds: the run's seed is ``SB3_SEED + run``
(disjoint from Table I's 0-24 and the map's 100+).

    python -m famula_lib.experiments.studies.sb3_baseline --world drive_50mN --runs 5 --episodes 100   # resumable per run
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from torch import nn

from famula_lib import ENV_ID
from famula_lib.experiments.registry.settings import PAPER_SETTINGS, VARIANTS, Protocol, get_setting
from famula_lib.experiments.registry.spec import RunSpec, spec_of_setting
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.provenance import parts_for_world
from famula_lib.experiments.runs.records import write_record
from famula_lib.experiments.runs.training_path import code_version, temporary_path
from famula_lib.paths import REPO_ROOT

__all__ = ["SB3_LEARNER", "SB3_PROTOCOL", "SB3_SEED", "ScoreCallback", "load_sb3_records", "make_env", "run_sb3",
           "sb3_options", "sb3_spec", "sb3_spec_of_record", "train_sb3_run"]

SB3_SEED = 500
SB3_LEARNER = "sb3_dqn"
"""The learner of an SB3 record's spec (:data:`~famula_lib.experiments.registry.spec.LEARNERS`)."""
SB3_PROTOCOL = "sb3"
"""The protocol name of an SB3 record's spec: runs x episodes x steps as run (no calibration: its floor of 1)."""
SB3_SETTING = "epsilon_greedy"
"""The setting whose DQNConfig SB3 is given (:func:`sb3_options`): the closest of Table I's to what SB3 can express."""
RESULTS_DIR = REPO_ROOT / "results"


def sb3_spec(world: str, runs: int, episodes: int = 100, steps_per_episode: int = 1500,
             replay: int | None = None) -> RunSpec:
    """The run spec of an SB3 record: :data:`SB3_SETTING`'s config (with ``replay_capacity=replay`` where given:
    the registered variant of that memory, ``replay100k`` for 100,000, else a variant of its own named
    ``replay_capacity=<N>``), learner ``"sb3_dqn"``, ``runs`` x ``episodes`` x ``steps_per_episode``, seed
    :data:`SB3_SEED`. What the SB3 record stores (``meta.json``'s ``spec``), what a reader finds it by, and what
    :func:`train_sb3_run` gives SB3 (:func:`sb3_options` of ``spec.dqn``)."""
    protocol = Protocol(SB3_PROTOCOL, runs=int(runs), episodes=int(episodes), steps_per_episode=int(steps_per_episode),
                        calibration_episodes=1)
    spec = replace(spec_of_setting(get_setting(SB3_SETTING, world), world, protocol, SB3_SEED), learner=SB3_LEARNER)
    if replay is None or int(replay) == spec.dqn.replay_capacity:
        return spec
    named = [v for v, changes in VARIANTS.items() if changes == {"replay_capacity": int(replay)}]
    return spec.with_changes(named[0] if named else f"replay_capacity={int(replay)}", replay_capacity=int(replay))


def sb3_spec_of_record(meta: dict) -> RunSpec:
    """The spec of an SB3 record written before specs were stored, from its identity (world, runs, episodes, steps
    per episode, ``buffer_size`` where not the paper's); a seed other than :data:`SB3_SEED` is a ValueError."""
    if meta.get("seed") != SB3_SEED:
        raise ValueError(f"an SB3 record of seed {meta.get('seed')!r}; SB3's runs have seed {SB3_SEED}")
    return sb3_spec(meta["world"], meta["runs"], meta["episodes"], meta["steps_per_episode"], meta.get("buffer_size"))


def sb3_options(config=None, steps_per_episode: int = 1500, episodes: int = 100) -> dict:
    """The keyword arguments of ``stable_baselines3.DQN`` that carry the paper's values (from ``config``, default: our
    epsilon-greedy setting's :class:`~famula_lib.learner.config.DQNConfig`)."""
    if config is None:
        config = PAPER_SETTINGS[SB3_SETTING].config()
    return {
        "buffer_size": config.replay_capacity,
        "batch_size": config.batch_size,
        "learning_rate": config.learning_rate,
        "gamma": config.gamma,
        "train_freq": config.train_frequency,
        "gradient_steps": 1,
        "target_update_interval": config.tau,
        "learning_starts": config.learning_starts,
        "exploration_initial_eps": config.epsilon_start,
        "exploration_final_eps": config.epsilon_end,
        "exploration_fraction": config.anneal_episodes / episodes,
        "policy_kwargs": {"net_arch": [config.hidden] * config.layers, "activation_fn": nn.ELU},
        # SB3 always clips the gradient's norm; a config that clips nothing gets SB3's default of 10
        "max_grad_norm": config.max_grad_norm if config.max_grad_norm > 0 else 10.0,
    }


def make_env(world: str, steps_per_episode: int = 1500):
    """``gymnasium.make("famula/ClockTable-v0")`` in ``world``, with all the rewards and the Table I rays."""
    return gym.make(ENV_ID, **PAPER_SETTINGS[SB3_SETTING].env_kwargs(world, steps_per_episode))


def ScoreCallback(steps_per_episode: int, episodes: int, greedy_last: int, eval_env, seed: int, bar=None):
    """An SB3 callback that records each training episode's score and, after each of the last ``greedy_last``
    episodes, plays one greedy evaluation episode on ``eval_env``. Its ``scores`` and ``greedy`` lists fill as
    training goes; ``bar`` (a tqdm bar over the episodes, or None) advances with them. SB3's own progress bar needs
    ``rich``, which the lock does not hold, so it stays off."""
    from stable_baselines3.common.callbacks import BaseCallback  # lazy: stable_baselines3 (1-4 s), to train only

    class _ScoreCallback(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.scores: list[float] = []
            self.greedy: list[float] = []
            self._moving = 0
            self._steps = 0

        def _on_step(self) -> bool:
            info = self.locals["infos"][0]
            self._moving += bool(info.get("moving", False))
            self._steps += 1
            if self.locals["dones"][0]:
                self.scores.append(100.0 * self._moving / self._steps)
                self._moving = self._steps = 0
                episode = len(self.scores)
                if episode > episodes - greedy_last:
                    self.greedy.append(self._evaluate(episode))
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(score=f"{self.scores[-1]:.1f}%")
            return True

        def _evaluate(self, episode: int) -> float:
            obs, _ = eval_env.reset(seed=seed * 1000 + episode)
            moving = 0
            for _ in range(steps_per_episode):
                action, _ = self.model.predict(obs, deterministic=True)
                obs, _, term, trunc, info = eval_env.step(int(action))
                moving += bool(info.get("moving", False))
                if term or trunc:
                    break
            return 100.0 * moving / steps_per_episode

    return _ScoreCallback()


def train_sb3_run(world: str, run: int, episodes: int = 100, steps_per_episode: int = 1500, greedy_last: int = 10,
                  progress: bool = False, replay: int | None = None) -> dict:
    """Train one SB3 DQN run; returns ``scores`` (episodes,), ``greedy`` (greedy_last,), ``seconds`` and ``steps``.
    ``replay``: SB3's ``buffer_size`` (default: the paper's 1500, from our config)."""
    from stable_baselines3 import DQN  # lazy: stable_baselines3 (1-4 s), to train only

    seed = SB3_SEED + run
    torch.set_num_threads(1)
    env, eval_env = make_env(world, steps_per_episode), make_env(world, steps_per_episode)
    env.reset(seed=seed)
    config = sb3_spec(world, 1, episodes, steps_per_episode, replay).dqn  # the record's spec's config (one run's)
    options = sb3_options(config, steps_per_episode=steps_per_episode, episodes=episodes)
    model = DQN("MlpPolicy", env, seed=seed, device="cpu", verbose=0, **options)
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

        bar = tqdm(total=episodes, desc=f"sb3 run {run} [{world}]", unit="episode")
    callback = ScoreCallback(steps_per_episode, episodes, greedy_last, eval_env, seed, bar)
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=episodes * steps_per_episode, callback=callback, progress_bar=False)
    finally:
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - start
    return {"scores": np.asarray(callback.scores), "greedy": np.asarray(callback.greedy), "seconds": seconds,
            "steps": episodes * steps_per_episode}


def _folder(world: str, out: Path | None, replay: int | None = None) -> Path:
    """``results/<world>/sb3_dqn`` (the paper's replay of 1500), ``sb3_dqn_replay<N>`` for another ``buffer_size``."""
    name = "sb3_dqn" if replay is None else f"sb3_dqn_replay{int(replay)}"
    return (out if out is not None else RESULTS_DIR) / world / name


def run_sb3(world: str = "drive_50mN", runs: int = 5, episodes: int = 100, steps_per_episode: int = 1500,
            greedy_last: int = 10, out: Path | None = None, progress: bool = True, replay: int | None = None,
            only: int | None = None) -> Path | None:
    """Train ``runs`` SB3 runs, each saved as it finishes (``run_NN.npz``; a finished run is not rerun), then write the
    setting's ``meta.json`` and ``records.npz`` (scores (runs, episodes); greedy (runs, greedy_last)). ``only``: train
    just that run's file (for several processes beside each other) and write no record (returns ``None``)."""
    import stable_baselines3  # lazy: stable_baselines3 (1-4 s), to train only

    folder = _folder(world, out, replay)
    folder.mkdir(parents=True, exist_ok=True)
    identity = {"world": world, "runs": runs, "episodes": episodes, "steps_per_episode": steps_per_episode,
                "greedy_last": greedy_last, "seed": SB3_SEED, "sb3": stable_baselines3.__version__,
                **({} if replay is None else {"buffer_size": int(replay)})}
    def same_protocol(stored: dict) -> bool:  # a run's file does not depend on how many runs the record has
        return {k: v for k, v in stored.items() if k != "runs"} == {k: v for k, v in identity.items() if k != "runs"}

    for r in (range(runs) if only is None else [only]):
        path = folder / f"run_{r:02d}.npz"
        if path.exists():
            with np.load(path) as d:
                if same_protocol(json.loads(str(d["identity"]))):
                    continue
            raise RuntimeError(f"{path} was written for another protocol: move it away")
        res = train_sb3_run(world, r, episodes, steps_per_episode, greedy_last, progress, replay)
        tmp = temporary_path(path)
        np.savez(tmp, scores=res["scores"], greedy=res["greedy"], seconds=res["seconds"],
                 identity=json.dumps(identity))
        tmp.replace(path)
        print(f"sb3 run {r}: last-{greedy_last} train {res['scores'][-greedy_last:].mean():.1f} %, greedy "
              f"{res['greedy'].mean():.1f} %, {res['seconds']:.0f} s ({res['steps'] / res['seconds']:.0f} steps/s)")
    if only is not None:
        return None
    loaded = [np.load(folder / f"run_{r:02d}.npz") for r in range(runs)]
    scores = np.stack([d["scores"] for d in loaded])
    greedy = np.stack([d["greedy"] for d in loaded])
    seconds = float(sum(float(d["seconds"]) for d in loaded))

    # provenance by behaviour: the record depends on our world (its env), not on our learner or trainer
    behaviour = parts_for_world(world, depends_on=())
    if _same_record(folder, identity, behaviour, scores, greedy):
        return folder  # run again on a finished record: it stays as it was written (its commit, its spec)
    write_record(folder, {"scores": scores, "greedy": greedy},
                 {**identity, "complete": True, "git_commit": code_version(), "train_seconds": seconds,
                  "depends_on": [], "behaviour": behaviour,
                  "spec": sb3_spec(world, runs, episodes, steps_per_episode, replay).to_json()})
    return folder


def _same_record(folder: Path, identity: dict, behaviour: dict, scores: np.ndarray, greedy: np.ndarray) -> bool:
    """Whether ``folder`` already holds the complete record of this identity, with the current world's behaviour
    fingerprint and these very scores (so writing it again would change only its commit)."""
    meta_path, arrays = folder / "meta.json", folder / "records.npz"
    if not (meta_path.exists() and arrays.exists()):
        return False
    meta, behaviour = json.loads(meta_path.read_text()), json.loads(json.dumps(behaviour))  # as stored: lists
    if not meta.get("complete") or meta.get("behaviour") != behaviour or any(meta.get(k) != v for k, v in identity.items()):
        return False
    with np.load(arrays) as d:
        return np.array_equal(d["scores"], scores) and np.array_equal(d["greedy"], greedy)


def load_sb3_records(world: str = "drive_50mN", out: Path | None = None, replay: int | None = None
                     ) -> tuple[dict, dict] | None:
    """``(arrays, meta)`` of the finished SB3 record in ``world`` whose stored spec has ``replay_capacity=replay``
    (default: :data:`SB3_SETTING`'s, the paper's 1500), found by its spec, not by its folder's name; ``None`` where
    there is none. Two such records are an error that names them."""
    wanted = sb3_spec(world, 1, replay=replay).dqn.replay_capacity
    root = (out if out is not None else RESULTS_DIR) / world
    found = []
    for path in sorted(root.glob("*/meta.json")) if root.is_dir() else []:
        meta = json.loads(path.read_text())
        if "spec" not in meta or meta["spec"].get("learner") != SB3_LEARNER:
            continue
        spec = RunSpec.from_json(meta["spec"])
        if spec.world == world and spec.dqn.replay_capacity == wanted:
            found.append((path.parent, meta))
    if len(found) > 1:
        raise ValueError(f"{len(found)} SB3 records of replay {wanted} in {root}: {[str(f) for f, _ in found]}")
    if not found:
        return None
    folder, meta = found[0]
    with np.load(folder / "records.npz") as d:
        return {k: d[k] for k in d.files}, meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.sb3_baseline", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--replay", type=int, default=None,
                        help="SB3's buffer_size (default: the paper's 1500); e.g. 100000 for the peer with the same "
                             "memory as Table I with a replay of 100,000")
    parser.add_argument("--only", type=int, default=None,
                        help="train just this run's file (0-based, below --runs) and write no record: for several "
                             "processes beside each other; the run that follows them all writes the record")
    args = parser.parse_args(argv)

    get_world(args.world)  # an unknown world lists the valid ones
    for name in ("runs", "episodes", "steps", "replay"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1")
    if args.only is not None and not 0 <= args.only < args.runs:
        parser.error(f"--only must lie in 0..{args.runs - 1}")
    print(run_sb3(args.world, args.runs, args.episodes, args.steps, min(10, args.episodes), args.out,
                  replay=args.replay, only=args.only))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
