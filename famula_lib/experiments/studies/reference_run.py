"""The readable learner trained on the clock table: notebook 03's teaching run, and its command line.

    python -m famula_lib.experiments.studies.reference_run --world drive_100mN --episodes 14 --replay 100000 \\
        --anneal-episodes 5 --seed 0 --out run.json

:func:`famula_lib.learner.reference.train_reference` is the loop (one run of :class:`~famula_lib.learner.reference.
ReferenceDQN`: autograd, ``torch.optim.Adam``); the learner knows no clock, so this module gives it the clock table
of a registered world (:func:`world_env_factory`), the random policy's band in that world (:func:`random_band`), the
teaching run's world, learner and size by profile (:data:`TEACHING_WORLD`, :func:`teaching_config`,
:data:`TEACHING_RUNS`), a figure of a run (:func:`training_figure`) and the command line (:func:`main`).

Every hyperparameter of the command line is a field of :class:`~famula_lib.learner.config.DQNConfig`, under its own
name (``--replay-capacity``, ``--anneal-episodes``, ...; ``--replay`` is short for ``--replay-capacity``), with
DQNConfig's default (the paper's value where it gives one): the teaching run's changes are named on the command line.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path

import gymnasium as gym
import matplotlib.pyplot as plt
import numpy as np
from PIL import Image, ImageDraw

from famula_lib import ENV_ID
from famula_lib.experiments.reading.plots import leaves_band
from famula_lib.experiments.registry.settings import TEACH
from famula_lib.experiments.registry.spec import add_dqn_flags, dqn_changes_from_args
from famula_lib.experiments.registry.worlds import WORLDS, clock_env_kwargs, get_world
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.reference import train_reference
from famula_lib.world.policies import RandomPolicy, evaluate_policy
from famula_lib.world.recording import ClockRecorder
from famula_lib.world.render import render_scene
from famula_lib.world.rewards import REWARD_TERMS

__all__ = [
    "TEACHING_CHANGES", "TEACHING_RUNS", "TEACHING_WORLD", "RandomBand", "TeachingRun", "build_parser", "main",
    "random_band", "run_reading", "save_gif", "teaching_config", "teaching_run", "training_figure", "watch",
    "world_env_factory",
]

TEACHING_WORLD = TEACH.world
"""The world of the teaching run: the learnability map's fastest learner (notebook 04: at 100 mN with a replay of
100,000 its 4 runs rose from the random policy's ~19 % to ~37 % at episode 10 and ~77 % over episodes 31-40)."""

TEACHING_CHANGES: dict[str, object] = {"replay_capacity": 100_000, "anneal_episodes": 5.0}
"""The teaching run's changes to DQNConfig's defaults: the map's long replay (the open choice that changed learning
most), and Boltzmann's temperature annealed over 5 episodes instead of the paper's 10, so that one run of a few minutes
shows the learned policy rather than mostly exploration. Everything else is DQNConfig's (the paper's learner: Double DQN,
eq. 5; Boltzmann, eq. 10; L1; batches of 32; one update per step)."""


@dataclass(frozen=True)
class TeachingRun:
    """The size of the teaching run under a profile: episodes x steps of one run, and the random policy's episodes."""

    episodes: int
    steps_per_episode: int
    random_episodes: int


TEACHING_RUNS: dict[str, TeachingRun] = {
    "smoke": TeachingRun(episodes=2, steps_per_episode=100, random_episodes=2),  # seconds: the tests and nbval
    "quick": TeachingRun(episodes=14, steps_per_episode=1500, random_episodes=5),  # ~4.3 minutes of one core
    "full": TeachingRun(episodes=14, steps_per_episode=1500, random_episodes=5),  # the same: one run, a few minutes
    "teach": TeachingRun(episodes=10, steps_per_episode=1500, random_episodes=3),  # ~2.5 minutes of one core
}
"""Sizes by profile (data, not code paths). quick and full: the measured few-minute run of notebook 03."""


def teaching_run(profile: str) -> TeachingRun:
    """The teaching run's size under ``profile``; an unknown profile lists the valid ones."""
    try:
        return TEACHING_RUNS[profile]
    except KeyError:
        raise ValueError(f"unknown profile {profile!r} for the teaching run; valid: {sorted(TEACHING_RUNS)}") from None


def teaching_config(**changes) -> DQNConfig:
    """DQNConfig with :data:`TEACHING_CHANGES` (and then ``changes``) applied."""
    return DQNConfig().replace(**{**TEACHING_CHANGES, **changes})


def world_env_factory(world: str, steps_per_episode: int = 1500, rewards: Sequence[str] = REWARD_TERMS,
                      n_rays: int = 5) -> Callable[[], object]:
    """``() -> env``: the clock table ``famula/ClockTable-v0`` in the registered ``world``, episodes of
    ``steps_per_episode`` steps (an unknown world lists the valid ones, now rather than when the factory is called)."""
    kwargs = clock_env_kwargs(world, steps_per_episode, rewards=tuple(rewards), n_rays=int(n_rays))

    def make():
        return gym.make(ENV_ID, disable_env_checker=True, **kwargs)

    return make


@dataclass(frozen=True)
class RandomBand:
    """The uniformly random policy's training score in a world: per-episode scores, their mean and std (percent)."""

    world: str
    scores: np.ndarray

    @property
    def mean(self) -> float:
        return float(self.scores.mean())

    @property
    def std(self) -> float:
        return float(self.scores.std())

    def __str__(self) -> str:
        return (f"random policy in {self.world}: {self.mean:.1f} +- {self.std:.1f} % over {self.scores.size} "
                f"episode(s)")


def random_band(world: str, episodes: int = 5, steps_per_episode: int = 1500, seed: int = 0) -> RandomBand:
    """The random policy's scores over ``episodes`` episodes of ``world`` (:func:`famula_lib.world.policies.
    evaluate_policy`, episode i reset with seed ``seed + i``): the floor a learner must rise above."""
    scores = evaluate_policy(RandomPolicy, episodes, seed, steps_per_episode, params=get_world(world).params)
    return RandomBand(world, scores)


def training_figure(records: dict[str, np.ndarray], band: RandomBand | None = None, title: str = "",
                    anneal_episodes: float | None = None):
    """Two panels: the training score per episode against the random policy's band (mean +- std), and the mean TD
    loss per episode; ``anneal_episodes`` marks where the exploration's annealing ends. Returns the Figure."""
    episode = records["episode"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 3.8))
    if band is not None:
        a1.axhspan(band.mean - band.std, band.mean + band.std, color="grey", alpha=0.25,
                   label=f"random policy, mean +- std ({band.scores.size} episodes)")
        a1.axhline(band.mean, color="grey", lw=1)
    if anneal_episodes:
        for ax in (a1, a2):
            ax.axvline(anneal_episodes + 0.5, color="k", ls=":", lw=1)
        a1.text(anneal_episodes + 0.6, 3, "annealing ends", fontsize=8)
    a1.plot(episode, records["score"], "o-", color="C0", label="reference DQN, training score")
    a1.set(xlabel="training episode", ylabel="% of steps a hand moves", title=title or "training score",
           ylim=(0, max(100.0, float(np.nanmax(records["score"])) + 5)))
    a1.legend(fontsize=8, loc="upper left")
    a2.plot(episode, records["td_loss"], "o-", color="C1")
    a2.set(xlabel="training episode", ylabel="mean TD loss (Huber)", title="TD loss per episode")
    fig.tight_layout()
    return fig


def run_reading(records: dict[str, np.ndarray], band: RandomBand) -> str:
    """What one run's training curve shows against the random band, in a sentence with its numbers: the episodes
    before it leaves the band for good (:func:`~famula_lib.experiments.reading.plots.leaves_band`: from then on
    above the band's top, mean + std), where it ends, and the TD loss's first and last episode."""
    score, loss, episode = (np.asarray(records[k], dtype=float) for k in ("score", "td_loss", "episode"))
    top = band.mean + band.std
    k = leaves_band(score[None, :], band.scores)
    text = (f"Against the random band ({band.mean:.1f} +- {band.std:.1f} % over {band.scores.size} episodes, its top "
            f"{top:.1f} %), ")
    if k is None:
        text += (f"the training score did not stay above the band: it scored {score.min():.0f}-{score.max():.0f} % "
                 f"and ended at {score[-1]:.0f} % in episode {int(episode[-1])}")
    elif k == 1:
        text += f"the training score was above the band's top in every episode, ending at {score[-1]:.0f} %"
    else:
        text += (f"the training score stayed within reach of the random policy in episodes 1-{k - 1} "
                 f"({score[:k - 1].min():.0f}-{score[:k - 1].max():.0f} %), and from episode {k} on above the band's "
                 f"top ({score[k - 1:].min():.0f}-{score[k - 1:].max():.0f} %), ending at {score[-1]:.0f} % in "
                 f"episode {int(episode[-1])}")
    return text + f". The TD loss went from {loss[0]:.2f} to {loss[-1]:.2f}."


# ------------------------------------------------------------------------------------------------ command line
def _count(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be an integer >= {minimum}, got {value}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    """The command line: the run (world, episodes, steps, seed, output) and every DQNConfig field."""
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.reference_run", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    run = parser.add_argument_group("the run")
    run.add_argument("--world", default=TEACHING_WORLD, choices=sorted(WORLDS), metavar="WORLD",
                     help=f"a registered world (famula_lib/experiments/registry/worlds.py): {', '.join(sorted(WORLDS))}; "
                          f"default {TEACHING_WORLD}")
    run.add_argument("--episodes", type=_count(1), default=TEACHING_RUNS["quick"].episodes,
                     help="training episodes (default %(default)s)")
    run.add_argument("--steps", type=_count(1), default=1500, help="time-steps per episode (the paper: 1500)")
    run.add_argument("--seed", type=_count(0), default=0, help="the run's seed (learner and environment resets)")
    run.add_argument("--rewards", nargs="+", choices=REWARD_TERMS, default=list(REWARD_TERMS),
                     help="reward signals (default: all three, the paper's best)")
    run.add_argument("--random-episodes", type=_count(0), default=5,
                     help="episodes of the random policy to print its band for comparison (0: none)")
    run.add_argument("--out", type=Path, default=None, help="write the records as JSON to this file")
    run.add_argument("--no-progress", action="store_true", help="no tqdm progress bar")
    add_dqn_flags(parser, {"replay_capacity": ["--replay"]},
                  "hyperparameters (DQNConfig, famula_lib/learner/config.py; defaults: its own)")
    return parser


def _config(args: argparse.Namespace) -> DQNConfig:
    return DQNConfig().replace(**dqn_changes_from_args(args))


def _jsonable(records: dict[str, np.ndarray]) -> dict[str, list]:
    return {k: [None if isinstance(x, float) and math.isnan(x) else x for x in v.tolist()] for k, v in records.items()}


def watch(agent, make_env: Callable[[], object], steps: int = 1500, seed: int = 0, learning: bool = False,
          every: int = 10, size: int = 240, label: str = "") -> tuple[list, float, int]:
    """Play a :class:`~famula_lib.learner.reference.ReferenceDQN` (``agent``, just trained) greedily for one episode
    from ``reset(seed=seed)`` of ``make_env()``: ``argmax_a Q(s, a)`` (eq. 9 without exploration); with ``learning``
    it also stores every transition and learns whenever an update is due, as in training (the agent itself then
    changes: pass a copy to keep it). Returns the frames (every ``every``-th step, ``size`` pixels square, the time
    and the running score written on each, PIL images), the episode's score (%) and the updates made."""
    env = make_env()
    world = env.unwrapped
    obs, _ = env.reset(seed=seed)
    moving, updates, frames = 0, 0, []
    for t in range(1, steps + 1):
        action = int(agent.q_values(obs).argmax())
        next_obs, reward, terminated, _, info = env.step(action)
        moving += bool(info["moving"])
        if learning:
            agent.observe(obs, action, reward, next_obs, terminated)
            updates += agent.learn() is not None
        obs = next_obs
        if t % every == 0 or t == 1:
            img = Image.fromarray(render_scene(world.world, world.world.scan(world.n_rays))).resize((size, size))
            draw = ImageDraw.Draw(img)
            draw.rectangle((0, 0, size, 16), fill=(255, 255, 255))
            draw.text((4, 3), f"{label}t = {t * world.params.step_duration:5.1f} s  score {100 * moving / t:4.1f} %",
                      fill=(0, 0, 0))
            frames.append(img)
    return frames, 100.0 * moving / steps, updates


def save_gif(frames: list, path: Path, frame_ms: int = 100) -> Path:
    """The frames (PIL images) as an animated GIF at ``path`` (folders made), looping."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=frame_ms, loop=0)
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """Train one run of the reference learner and print its per-episode score and mean TD loss. Bad arguments exit
    with status 2 and a message (argparse), an out-of-range hyperparameter included."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        config = _config(args)
    except ValueError as error:
        parser.error(str(error))
    if args.out is not None and args.out.suffix != ".json":
        parser.error(f"--out must name a .json file, got {str(args.out)!r}")
    changed = {f.name: getattr(config, f.name) for f in fields(DQNConfig)
               if getattr(config, f.name) != getattr(DQNConfig(), f.name)}
    print(f"reference DQN in {args.world}: {args.episodes} episode(s) x {args.steps} steps, seed {args.seed}, "
          f"rewards {tuple(args.rewards)}; changes to DQNConfig's defaults: {changed or 'none'}", flush=True)
    band = None
    if args.random_episodes:
        band = random_band(args.world, args.random_episodes, args.steps, seed=args.seed)
        print(band, flush=True)
    start = time.perf_counter()
    records = train_reference(config, world_env_factory(args.world, args.steps, args.rewards), args.episodes,
                              args.steps, seed=args.seed, progress=not args.no_progress, verbose=True,
                              recorder=ClockRecorder())
    seconds = time.perf_counter() - start
    score, per_episode = records["score"], float(records["seconds"].mean())
    print(f"done in {seconds:.1f} s ({per_episode:.1f} s per episode): training score first "
          f"{score[0]:.1f} %, last {score[-1]:.1f} %, best {score.max():.1f} %"
          + (f"; random {band.mean:.1f} +- {band.std:.1f} %" if band is not None else ""), flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        doc = {"world": args.world, "episodes": args.episodes, "steps_per_episode": args.steps, "seed": args.seed,
               "rewards": list(args.rewards), "config": {k: list(v) if isinstance(v, tuple) else v
                                                          for k, v in config.to_dict().items()},
               "seconds": seconds, "records": _jsonable(records),
               "random": None if band is None else {"mean": band.mean, "std": band.std,
                                                    "scores": band.scores.tolist()}}
        args.out.write_text(json.dumps(doc, indent=1) + "\n")
        print(f"records: {args.out}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
