"""A trained agent, shown: the networks a sweep kept, exported for two runs, played greedily as an animated GIF.

A sweep (:mod:`famula_lib.experiments.runs.sweep_tasks`) keeps each finished chunk's last checkpoint beside its
checkpoints (``<chunk>.final.pt`` in ``build/``, not committed).
:func:`~famula_lib.experiments.runs.agents.export_agents` picks, by the committed records, the **best** and the
**median** run of a setting (mean training score of the last ``last`` episodes) and writes just their online
networks, with the running normalisation statistics, to ``<setting folder>/agents.pt`` (about 0.3 MB, committed).
:func:`save_agent_gif` plays one of them greedily (eq. 9: ``argmax_a Q(s, a)``, no exploration, no
learning) for an episode and writes the frames, with the time and the running score drawn on them.

    python -m famula_lib.experiments.studies.trained_agent export --world drive_50mN --profile full --setting goal_tutoring_penalty
    python -m famula_lib.experiments.studies.trained_agent gif --world drive_50mN --profile full --setting goal_tutoring_penalty
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from PIL import Image, ImageDraw

from famula_lib.checks import check_int
from famula_lib.experiments.reading.plots import figure_path, occupancy_figure, trace_histogram
from famula_lib.experiments.registry.settings import get_setting
from famula_lib.experiments.runs.agents import ROLES, TrainedAgent, agents_path, export_agents
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.world.policies import RandomPolicy
from famula_lib.world.render import render_scene

__all__ = ["PLAY_POLICIES", "Play", "greedy_episode", "learner_from", "parked_reading", "play_episode", "play_figure",
           "play_positions", "running_score_figure", "save_agent_gif", "show_agents", "still_tail"]


def play_positions(policy, world: str, setting: str, steps: int = 1500, seed: int = 0) -> tuple[np.ndarray, float]:
    """Play ``policy(env, obs) -> action`` for one episode in ``world`` (the setting's rays and rewards). Returns the
    fingertip's positions (steps, 2) as fractions of the operating area and the episode's score (%)."""
    env = get_setting(setting, world).make_env(world, steps)
    obs, info = env.reset(seed=seed)
    out, moving = np.empty((steps, 2)), 0
    width, height = info["area_size"]
    for t in range(steps):
        x, y = info["fingertip_position"]
        out[t] = (x / width, y / height)
        obs, _, _, _, info = env.step(policy(env, obs))
        moving += bool(info["moving"])
    return out, 100.0 * moving / steps


def greedy_episode(agent: TrainedAgent, steps: int = 1500, seed: int = 0, every: int = 5,
                   size: int = 240) -> tuple[list, float]:
    """Play ``agent`` greedily for ``steps`` steps in its world from ``reset(seed=seed)``. Returns the frames (every
    ``every``-th step, ``size`` x ``size`` pixels, the time and the running score written on each) and the episode's
    score (% of steps with a hand moving, as in training)."""
    env = get_setting(agent.setting, agent.world).make_env(agent.world, steps)
    obs, _ = env.reset(seed=seed)
    moving, frames = 0, []
    for t in range(1, steps + 1):
        obs, _, _, _, info = env.step(agent.act(obs))
        moving += bool(info["moving"])
        if t % every == 0 or t == 1:
            img = Image.fromarray(render_scene(env.world, env.world.scan(env.n_rays))).resize((size, size))
            draw = ImageDraw.Draw(img)
            draw.rectangle((0, 0, size, 16), fill=(255, 255, 255))
            draw.text((4, 3), f"{agent.role} run {agent.run}  t = {t * env.params.step_duration:5.1f} s  "
                              f"score {100 * moving / t:4.1f} %", fill=(0, 0, 0))
            frames.append(img)
    return frames, 100.0 * moving / steps


def save_agent_gif(agent: TrainedAgent, path: Path, steps: int = 1500, seed: int = 0, every: int = 5,
                   frame_ms: int = 100) -> tuple[Path, float]:
    """:func:`greedy_episode` as an animated GIF (``frame_ms`` per frame). Returns the path and the episode score."""
    frames, score = greedy_episode(agent, steps, seed, every)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=frame_ms, loop=0)
    return path, score


PLAY_POLICIES = ("greedy", "explore")
"""How :func:`play_episode` picks an action: ``"greedy"``, ``argmax_a Q(s, a)`` (eq. 9); ``"explore"``, the training
policy once its annealing is over (Boltzmann at T_end, or epsilon_end for epsilon-greedy)."""

def learner_from(agent: TrainedAgent, seed: int = 0):
    """A one-run :class:`~famula_lib.learner.agent.DoubleDQN` that starts from ``agent``'s trained network (online
    and target), configured as it was trained, its random streams from ``seed``. The replay starts empty and Adam's
    moments at zero: ``agents.pt`` keeps the network, not the replay and optimiser state of the end of training (the
    sweep's kept checkpoints, :mod:`famula_lib.experiments.studies.score_reading`, do), so learning restarts after the
    config's ``learning_starts`` steps."""
    if agent.config is None:
        raise ValueError("this TrainedAgent carries no config: load it with TrainedAgent.load")
    config = DQNConfig(**{**agent.config, "adam_betas": tuple(agent.config["adam_betas"])})
    net = agent.network
    dqn = DoubleDQN(config, 1, net.obs_dim, int(net.n_actions), seeds=[seed])
    dqn.online.load_state_dict(net.state_dict())
    dqn.update_target()
    dqn.target_copies = 0
    return dqn


@dataclass
class Play:
    """One episode of a trained agent (:func:`play_episode`): the running score and the frames shown."""

    setting: str
    world: str
    role: str
    run: int
    policy: str  # one of PLAY_POLICIES
    learning: bool
    seed: int  # the episode's start, reset(seed=seed), and the learner's random streams
    step_duration: float  # seconds per time-step
    running: np.ndarray  # (steps,): after each step, the score so far (% of the steps until then with a hand moving)
    frame_steps: list[int]  # the steps (1-based) after which the frames were drawn
    frames: list[np.ndarray]  # one (H, W, 3) uint8 image per frame step
    updates: int  # gradient updates made during the episode (0 with learning off)

    @property
    def score(self) -> float:
        """The episode's score, as in training: % of its steps in which a hand moved."""
        return float(self.running[-1])

    @property
    def label(self) -> str:
        how = "greedy (argmax Q)" if self.policy == "greedy" else "T_end (the training policy after annealing)"
        return f"{how}, learning {'on' if self.learning else 'off'}"


def play_episode(agent: TrainedAgent, policy: str = "greedy", learning: bool = False, steps: int = 1500,
                 seed: int = 0, frames: int = 8, pixels_per_metre: float = 1200.0) -> Play:
    """Play ``agent`` for one episode of ``steps`` steps in its world from ``reset(seed=seed)``, choosing actions by
    ``policy`` (:data:`PLAY_POLICIES`) and, with ``learning``, training on as in training (every transition stored,
    an update whenever one is due; :func:`learner_from` says from which state). Keeps the score so far after every
    step and ``frames`` frames, evenly spaced from the first step to the last (``pixels_per_metre``: 1200 draws the
    32 cm area at 384 pixels)."""
    if policy not in PLAY_POLICIES:
        raise ValueError(f"policy must be one of {', '.join(PLAY_POLICIES)}, got {policy!r}")
    check_int(steps, "steps", 1)
    check_int(frames, "frames", 1)
    check_int(seed, "seed", 0)
    env = get_setting(agent.setting, agent.world).make_env(agent.world, steps)
    dqn = learner_from(agent, seed)
    progress = float(dqn.config.anneal_episodes)  # the annealing is over: T_end (or epsilon_end)
    shown = sorted({int(t) for t in np.linspace(1, steps, min(frames, steps)).round()})
    obs, _ = env.reset(seed=seed)
    obs = np.asarray(obs, dtype=np.float32)[None]
    moving = np.zeros(steps, dtype=bool)
    images = []
    for t in range(1, steps + 1):
        action = dqn.greedy(obs) if policy == "greedy" else dqn.act(obs, progress)[0]
        next_obs, reward, terminated, _, info = env.step(int(action[0]))
        next_obs = np.asarray(next_obs, dtype=np.float32)[None]
        moving[t - 1] = bool(info["moving"])
        if learning:
            dqn.observe(obs, np.asarray(action, dtype=np.int64), np.array([reward], dtype=np.float32), next_obs,
                        np.array([float(terminated)], dtype=np.float32))
            dqn.learn()
        obs = next_obs
        if t in shown:
            images.append(render_scene(env.world, env.world.scan(env.n_rays), pixels_per_metre))
    running = 100.0 * np.cumsum(moving) / np.arange(1, steps + 1)
    return Play(agent.setting, agent.world, agent.role, agent.run, policy, bool(learning), seed,
                float(env.params.step_duration), running, shown, images, int(dqn.updates))


def play_figure(play: Play, columns: int = 4, panel_inches: float = 3.6, dpi: int = 100, title: str | None = None):
    """The frames of ``play`` as a grid (``columns`` wide, each panel ``panel_inches`` at ``dpi``: 360 pixels by
    default), each titled with its time and the score so far."""
    rows = -(-len(play.frames) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(columns * panel_inches, rows * (panel_inches + 0.3) + 0.4),
                             dpi=dpi, squeeze=False, layout="constrained")
    for ax in axes.flat:
        ax.axis("off")
    for ax, t, image in zip(axes.flat, play.frame_steps, play.frames):
        ax.imshow(image)
        ax.set_title(f"t = {t * play.step_duration:.1f} s: score so far {play.running[t - 1]:.1f} %", fontsize=10)
    fig.suptitle(title or (f"{play.setting} in {play.world}, {play.role} run {play.run}: {play.label}; "
                           f"play_seed {play.seed}; episode score {play.score:.1f} %"), fontsize=11)
    return fig


def running_score_figure(plays: list[Play], title: str | None = None):
    """The score so far against time, one line per play, a dot where each frame was drawn."""
    fig, ax = plt.subplots(figsize=(8, 3.4), layout="constrained")
    for k, play in enumerate(plays):
        seconds = np.arange(1, play.running.size + 1) * play.step_duration
        ax.plot(seconds, play.running, color=f"C{k}", label=f"{play.label}: {play.score:.1f} %")
        ax.plot(np.asarray(play.frame_steps) * play.step_duration, play.running[np.asarray(play.frame_steps) - 1],
                "o", color=f"C{k}", ms=4)
    ax.set(xlabel="time in the episode (s)", ylabel="score so far (%)",
           title=title or "the same trained network from the same start, two ways")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8)
    return fig


def show_agents(world: str, profile: str, settings: tuple[str, ...], steps: int = 1500, seed: int = 0,
                every: int = 10, out: Path | None = None, figures: str | None = None):
    """For the first of ``settings`` whose ``agents.pt`` exists in ``world`` at ``profile``: an animated GIF of the
    best and of the median run's greedy episode (saved under the figures of profile ``figures``, default
    ``profile``), and a figure of where each went beside the random policy from the same start. Returns
    ``(markdown, gif paths, figure)``; ``(markdown, [], None)`` where no setting has exported agents yet."""
    found = next((s for s in settings if agents_path(s, profile, world, out).exists()), None)
    if found is None:
        missing = (f"No trained agents are exported in `{world}` (profile `{profile}`) yet: after its sweep, "
                   f"`python -m famula_lib.experiments.studies.trained_agent export --world {world} --profile {profile} "
                   f"--setting {settings[0]}`.")
        return missing, [], None
    lines, gifs, hists = [], [], {}
    for role in ROLES:
        agent = TrainedAgent.load(agents_path(found, profile, world, out), role)
        path, score = save_agent_gif(agent, figure_path(f"trained_{role}_{world}.gif", figures or profile), steps, seed,
                                     every)
        gifs.append(path)
        trace, _ = play_positions(lambda env, obs, a=agent: a.act(obs), world, found, steps, seed)
        hists[f"{role} run {agent.run}: greedy, {score:.1f} %"] = trace_histogram(trace)
        lines.append(f"- **{role} run** (run {agent.run} of `{found}`): {agent.train_score_last:.1f} % over its last "
                     f"training episodes, {agent.greedy_score_last:.1f} % in its greedy evaluations; this greedy "
                     f"episode from `reset(seed={seed})`: {score:.1f} %.")
    trace, random_score = play_positions(RandomPolicy(seed), world, found, steps, seed)
    hists[f"random policy: {random_score:.1f} %"] = trace_histogram(trace)
    fig = occupancy_figure(hists, f"where the fingertip went in one episode of {steps} steps ({world}, same start)")
    return "\n".join(lines), gifs, fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.trained_agent", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("command", choices=("export", "gif"))
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--profile", default="full")
    parser.add_argument("--setting", default="goal_tutoring_penalty")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--checkpoint-dir", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.command == "export":
        print(export_agents(args.setting, args.profile, args.world, args.seed, checkpoint_dir=args.checkpoint_dir))
        return 0

    for role in ROLES:
        agent = TrainedAgent.load(agents_path(args.setting, args.profile, args.world), role)
        path, score = save_agent_gif(agent, figure_path(f"trained_{role}_{args.world}.gif", args.profile))
        print(f"{path}: {role} run {agent.run}, greedy episode score {score:.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def still_tail(play: Play) -> dict:
    """How an episode's score ends (:class:`Play`'s running score only): its peak (%, and the time in s when the
    running score reached it), the score at the end, and the last stretch with no hand moving (``still_s``, from
    the last step in which a hand moved to the end; 0 where one moved in the last step)."""
    moved = np.diff(np.concatenate([[0.0], play.running * np.arange(1, len(play.running) + 1) / 100.0])) > 0.5
    peak = int(np.argmax(play.running))
    last = int(np.flatnonzero(moved)[-1]) + 1 if moved.any() else 0
    return {"peak": float(play.running[peak]), "peak_s": (peak + 1) * play.step_duration,
            "end": float(play.running[-1]), "still_s": (len(moved) - last) * play.step_duration,
            "episode_s": len(moved) * play.step_duration}


def parked_reading(agent: TrainedAgent, play: Play, near_cm: float = 2.0) -> str:
    """What notebook 06 points out in a greedy episode with learning off (``play``, of ``agent``): where the running
    score peaked, how long no hand moved at the end and, from the same episode played again for the fingertip's
    positions (:func:`play_positions`), whether the fingertip stood still at the clock's pivot meanwhile (within
    ``near_cm``), and what that does to the score. A sentence from the numbers; empty where nothing stands still."""
    tail = still_tail(play)
    steps = len(play.running)
    if tail["still_s"] < 0.1 * tail["episode_s"]:
        return ""
    positions, _ = play_positions(lambda env, obs: agent.act(obs), play.world, play.setting, steps, play.seed)
    env = get_setting(play.setting, play.world).make_env(play.world, steps)
    p = env.params
    still = positions[steps - round(tail["still_s"] / play.step_duration):]
    metres = still * np.array([p.area_width, p.area_height])
    drift_cm = 100.0 * float(np.linalg.norm(metres - metres[0], axis=1).max())
    pivot_cm = 100.0 * float(np.linalg.norm(metres[-1] - np.asarray(p.centre)))
    where = (f"with the fingertip parked at the clock's pivot ({pivot_cm:.1f} cm from it, moving at most "
             f"{drift_cm:.1f} cm), where a push turns neither hand" if pivot_cm <= near_cm and drift_cm <= near_cm else
             f"with the fingertip {pivot_cm:.1f} cm from the pivot (moving at most {drift_cm:.1f} cm)")
    return (f"The running score peaks at {tail['peak']:.1f} % after {tail['peak_s']:.0f} s; then no hand moves for "
            f"the last {tail['still_s']:.0f} s of the {tail['episode_s']:.0f} s episode, {where}. The score is a share "
            f"of the whole episode, so it falls to {tail['end']:.1f} %. A frozen greedy network that reaches a state its "
            f"own action does not change repeats that action for good (the same input, the same choice): the greedy "
            f"reading counts the time stuck, not what the network knows of the hands.")

