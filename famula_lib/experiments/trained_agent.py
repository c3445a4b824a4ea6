"""A trained agent, shown: the networks a sweep kept, exported for two runs, played greedily as an animated GIF.

A sweep (:mod:`famula_lib.experiments.sweep_tasks`) keeps each finished chunk's last checkpoint beside its
checkpoints (``<chunk>.final.pt`` in ``build/``, not committed). :func:`export_agents` picks, by the committed records,
the **best** and the **median** run of a setting (mean training score of the last ``last`` episodes) and writes just
their online networks, with the running normalisation statistics, to ``<setting folder>/agents.pt`` (about 0.3 MB,
committed). :func:`save_agent_gif` plays one of them greedily (eq. 9: ``argmax_a Q(s, a)``, no exploration, no
learning) for an episode and writes the frames, with the time and the running score drawn on them.

    python -m famula_lib.experiments.trained_agent export --world drive_50mN --profile full --setting goal_tutoring_penalty
    python -m famula_lib.experiments.trained_agent gif --world drive_50mN --profile full --setting goal_tutoring_penalty
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from famula_lib.experiments.records import temporary_path

__all__ = ["ROLES", "TrainedAgent", "agents_path", "export_agents", "final_checkpoints", "greedy_episode", "pick_runs", "play_positions",
           "save_agent_gif", "show_agents"]

ROLES = ("best", "median")


def pick_runs(scores: np.ndarray, last: int = 10) -> dict[str, int]:
    """Row indices of the best run and of the median run (the lower median for an even count) by the mean of each
    run's last ``last`` episode scores. ``scores``: (runs, episodes)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or scores.shape[0] < 1 or scores.shape[1] < 1:
        raise ValueError(f"scores must have shape (runs >= 1, episodes >= 1), got {scores.shape}")
    if not 1 <= last <= scores.shape[1]:
        raise ValueError(f"last must lie in 1..{scores.shape[1]}, got {last}")
    final = scores[:, -last:].mean(axis=1)
    order = np.argsort(final, kind="stable")
    return {"best": int(order[-1]), "median": int(order[(len(order) - 1) // 2])}


def agents_path(setting: str, profile: str, world: str, out: Path | None = None) -> Path:
    from famula_lib.experiments.records import setting_dir
    from famula_lib.experiments.settings import get_setting

    return setting_dir(get_setting(setting, world), profile, out, world) / "agents.pt"


def final_checkpoints(setting: str, profile: str, world: str, seed: int = 0,
                      checkpoint_dir: Path | None = None) -> list[Path]:
    """The kept final checkpoints (``<chunk>.final.pt``) of a setting's sweep chunks."""
    from famula_lib.experiments.sweep_tasks import chunk_checkpoint_dir

    suffix = f"__seed{seed}" if seed else ""
    return sorted(chunk_checkpoint_dir(profile, world, checkpoint_dir).glob(f"{setting}{suffix}__runs_*.final.pt"))


def export_agents(setting: str, profile: str, world: str, seed: int = 0, last: int = 10,
                  checkpoint_dir: Path | None = None, out: Path | None = None) -> Path:
    """Write the best and the median run's trained networks of a finished setting to its ``agents.pt``. The runs are
    picked from the committed records; the networks come from the sweep's kept final checkpoints, whose identity
    (fingerprint, world, protocol, seed) must be the records'. Returns the path written."""
    import torch

    from famula_lib.experiments.records import RecordError, load_records

    records = load_records(setting, profile, out, seed=seed, world=world)
    picks = pick_runs(records.scores, last)
    run_ids = list(range(records.scores.shape[0]))
    found: dict[int, dict] = {}
    config = None
    for path in final_checkpoints(setting, profile, world, seed, checkpoint_dir):
        state = torch.load(path, weights_only=False)
        ident = state["identity"]
        for key in ("fingerprint", "world", "seed", "runs", "episodes", "steps_per_episode"):
            if key in ident and key in records.meta and ident[key] != records.meta[key]:
                raise RecordError(f"{path} was written for {key} = {ident[key]!r}, the records say {records.meta[key]!r}")
        agent = state["trainer"]["agent"]
        config = agent["config"]
        online = agent["online"]
        for i, run in enumerate(state["trainer"]["run_ids"]):
            found[int(run)] = {k: (v[i].clone() if v.dim() else v.clone()) for k, v in online.items()}
        obs_dim, n_actions = int(agent["obs_dim"]), int(agent["n_actions"])
    missing = [run_ids[r] for r in picks.values() if run_ids[r] not in found]
    if missing:
        raise RecordError(f"no kept final checkpoint holds run(s) {missing} of {setting!r} ({world}, {profile}): "
                          f"train it with `python -m famula_lib sweep` (which keeps them) and export again")
    final = records.scores[:, -last:].mean(axis=1)
    payload = {
        "setting": setting, "profile": profile, "world": world, "seed": seed,
        "fingerprint": records.meta.get("fingerprint"), "git_commit": records.meta.get("git_commit"),
        "config": config, "obs_dim": obs_dim, "n_actions": n_actions, "last": last,
        "runs": {role: {"run": run_ids[r], "train_score_last": float(final[r]),
                        "greedy_score_last": (float(records.arrays["greedy_scores"][r, -last:].mean())
                                              if "greedy_scores" in records.arrays else None),
                        "online": found[run_ids[r]]}
                 for role, r in picks.items()},
    }
    path = agents_path(setting, profile, world, out)
    tmp = temporary_path(path)
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


@dataclass
class TrainedAgent:
    """One run's trained online network (Fig. 3), acting greedily with its running normalisation statistics."""

    setting: str
    world: str
    role: str
    run: int
    train_score_last: float
    greedy_score_last: float | None
    network: object  # a StackedQNetwork of one net

    @classmethod
    def load(cls, path: Path, role: str = "best") -> TrainedAgent:
        import torch

        from famula_lib.learner.network import StackedQNetwork

        if role not in ROLES:
            raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
        payload = torch.load(Path(path), weights_only=False)
        c, entry = payload["config"], payload["runs"][role]
        net = StackedQNetwork(1, payload["obs_dim"], n_actions=payload["n_actions"], hidden=c["hidden"],
                              layers=c["layers"], activation=c["activation"], bn_eps=c["bn_eps"],
                              bn_momentum=c["bn_momentum"])
        net.load_state_dict({k: (v[None] if v.dim() else v) for k, v in entry["online"].items()})
        net.eval()
        return cls(payload["setting"], payload["world"], role, entry["run"], entry["train_score_last"],
                   entry["greedy_score_last"], net)

    def act(self, obs: np.ndarray) -> int:
        """The greedy action for one observation ``(obs_dim,)``."""
        import torch

        with torch.no_grad():
            q = self.network(torch.as_tensor(np.asarray(obs, dtype=np.float32))[None, None, :], mode="running")
        return int(q[0, 0].argmax())


def play_positions(policy, world: str, setting: str, steps: int = 1500, seed: int = 0) -> tuple[np.ndarray, float]:
    """Play ``policy(env, obs) -> action`` for one episode in ``world`` (the setting's rays and rewards). Returns the
    fingertip's positions (steps, 2) as fractions of the operating area and the episode's score (%)."""
    from famula_lib.experiments.settings import get_setting
    from famula_lib.experiments.worlds import get_world
    from famula_lib.world.env import ClockTableEnv

    s = get_setting(setting, world)
    env = ClockTableEnv(n_rays=s.n_rays, rewards=s.rewards, params=get_world(world).params, max_steps=steps)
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
    from PIL import Image, ImageDraw

    from famula_lib.experiments.settings import get_setting
    from famula_lib.experiments.worlds import get_world
    from famula_lib.world.env import ClockTableEnv
    from famula_lib.world.render import render_scene

    setting = get_setting(agent.setting, agent.world)
    env = ClockTableEnv(n_rays=setting.n_rays, rewards=setting.rewards, params=get_world(agent.world).params,
                        max_steps=steps)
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


def show_agents(world: str, profile: str, settings: tuple[str, ...], steps: int = 1500, seed: int = 0,
                every: int = 10, out: Path | None = None):
    """For the first of ``settings`` whose ``agents.pt`` exists in ``world``: an animated GIF of the best and of the
    median run's greedy episode (saved under ``figures/``), and a figure of where each went beside the random
    policy from the same start. Returns ``(markdown, gif paths, figure)``; ``(markdown, [], None)`` where no setting
    has exported agents yet."""
    from famula_lib.experiments.plots import figure_path, occupancy_figure, trace_histogram
    from famula_lib.world.policies import RandomPolicy

    found = next((s for s in settings if agents_path(s, profile, world, out).exists()), None)
    if found is None:
        missing = (f"No trained agents are exported in `{world}` (profile `{profile}`) yet: after its sweep, "
                   f"`python -m famula_lib.experiments.trained_agent export --world {world} --profile {profile} "
                   f"--setting {settings[0]}`.")
        return missing, [], None
    lines, gifs, hists = [], [], {}
    for role in ROLES:
        agent = TrainedAgent.load(agents_path(found, profile, world, out), role)
        path, score = save_agent_gif(agent, figure_path(f"trained_{role}_{world}.gif", profile), steps, seed, every)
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
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.trained_agent", description=__doc__,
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
    from famula_lib.experiments.plots import figure_path

    for role in ROLES:
        agent = TrainedAgent.load(agents_path(args.setting, args.profile, args.world), role)
        path, score = save_agent_gif(agent, figure_path(f"trained_{role}_{args.world}.gif", args.profile))
        print(f"{path}: {role} run {agent.run}, greedy episode score {score:.1f} %")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
