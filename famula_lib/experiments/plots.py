"""Figures: the scene (Fig. 2), the clock's measured properties, calibration scores, rollout animations.

Every function returns a matplotlib Figure (or writes a file) and computes nothing a test cannot reach elsewhere.
:func:`figure_path` decides where a figure of a profile goes: ``figures/`` for the paper's full profile (the committed
reproduction), ``figures/<profile>/`` for smaller ones, so that ``make test`` never overwrites committed figures.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from famula_lib.world.clock import ClockWorld
from famula_lib.world.env import ACTION_ANGLES_DEG, ClockTableEnv
from famula_lib.world.render import render_scene

__all__ = ["REPO_ROOT", "coast_figure", "figure_path", "lever_figure", "save_rollout_gif", "scene_figure", "scores_figure"]

REPO_ROOT = Path(__file__).resolve().parents[2]


def figure_path(name: str, profile: str, root: Path | None = None) -> Path:
    """Where figure ``name`` (e.g. ``"fig2_scene.png"``) of a run under ``profile`` is saved; directories are made."""
    base = (root if root is not None else REPO_ROOT) / "figures"
    folder = base if profile == "full" else base / profile
    folder.mkdir(parents=True, exist_ok=True)
    return folder / name


def scene_figure(world: ClockWorld, n_rays: int = 10) -> Figure:
    """Fig. 2 redrawn: the table, the clock, the fingertip with its star-shaped scan, and the 5 action directions."""
    p = world.params
    scan = world.scan(n_rays)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(10, 4.8), gridspec_kw={"width_ratios": [1.4, 1]})
    img = render_scene(world, scan)
    ax.imshow(img, extent=(0, p.area_width * 100, 0, p.area_height * 100))
    fx, fy = world.fingertip_position
    for k, d in enumerate(scan):
        a = 2 * math.pi * k / n_rays
        r = p.fingertip_radius + float(d)
        ax.annotate(f"{100 * d:.1f}", (100 * (fx + r * math.cos(a)), 100 * (fy + r * math.sin(a))), fontsize=7,
                    color="darkgreen")
    ax.set(xlabel="x (cm)", ylabel="y (cm)", title=f"scene with a {n_rays}-ray scan (distances in cm)")
    ax2.set_aspect("equal")
    for k, deg in enumerate(ACTION_ANGLES_DEG):
        a = math.radians(deg)
        ax2.annotate("", (math.cos(a), math.sin(a)), (0, 0), arrowprops={"arrowstyle": "->", "lw": 2})
        ax2.text(1.2 * math.cos(a), 1.2 * math.sin(a), f"{k}: {deg}°", ha="center", va="center")
    ax2.plot(0, 0, "o", color="green", ms=14)
    ax2.text(0, -0.35, "5: nothing", ha="center")
    ax2.set(xlim=(-1.6, 1.6), ylim=(-1.6, 1.6), title="the 6 actions (force directions)")
    ax2.axis("off")
    fig.tight_layout()
    return fig


def lever_figure(fractions: Sequence[float], impulses: Sequence[float], forces: Sequence[float],
                 fingertip_force: float) -> Figure:
    """The law of the lever: the smallest impulse and steady fingertip force that start the long hand, by position."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    f = np.asarray(fractions)
    a1.plot(f, 1e3 * np.asarray(impulses), "o-")
    a1.set(xlabel="where the impulse acts (fraction of the hand's length)", ylabel="smallest impulse (mN s)",
           title="impulse that starts the long hand")
    a2.plot(f, 1e3 * np.asarray(forces), "o-", label="smallest steady push")
    a2.axhline(1e3 * fingertip_force, color="grey", ls="--", label="the fingertip's action force")
    a2.set(xlabel="where the fingertip pushes (fraction of the hand's length)", ylabel="force (mN)",
           title="steady fingertip push that starts the long hand")
    a2.legend()
    fig.tight_layout()
    return fig


def coast_figure(speeds: Sequence[float], steps: Sequence[int], step_duration: float,
                 traces: dict[float, np.ndarray]) -> Figure:
    """Inertia against friction: angular speed after a push, and how long each hand coasts."""
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 3.6))
    for w0, trace in traces.items():
        a1.plot(np.arange(len(trace)) * step_duration, trace, label=f"{w0:g} rad/s")
    a1.set(xlabel="time after the push (s)", ylabel="angular speed (rad/s)", title="long hand coasting down")
    a1.legend()
    a2.plot(speeds, np.asarray(steps) * step_duration, "o-")
    a2.set(xlabel="angular speed right after the push (rad/s)", ylabel="coasting time (s)",
           title="time the long hand keeps moving")
    fig.tight_layout()
    return fig


def scores_figure(scores: dict[str, np.ndarray], reference: dict[str, float] | None = None) -> Figure:
    """Per-episode scores of a few policies as strip plots with their means, and reference lines (paper values)."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for i, (name, s) in enumerate(scores.items()):
        s = np.asarray(s)
        ax.plot(np.full(len(s), i) + np.linspace(-0.15, 0.15, len(s)), s, "o", alpha=0.6)
        ax.plot([i - 0.25, i + 0.25], [s.mean(), s.mean()], "k-", lw=2)
    for label, value in (reference or {}).items():
        ax.axhline(value, ls="--", color="grey")
        ax.text(len(scores) - 0.5, value, label, va="bottom", ha="right", fontsize=8, color="grey")
    ax.set_xticks(range(len(scores)), list(scores))
    ax.set(ylabel="score (% of steps a hand moves)", ylim=(0, 100), xlim=(-0.5, len(scores) - 0.5))
    fig.tight_layout()
    return fig


def save_rollout_gif(env: ClockTableEnv, policy: Callable, path: Path, steps: int = 100, seed: int = 0,
                     every: int = 1) -> Path:
    """Run ``policy(env, obs)`` for ``steps`` steps and save the rendered frames as an animated GIF (Pillow)."""
    from PIL import Image

    obs, _ = env.reset(seed=seed)
    frames = [Image.fromarray(render_scene(env.world, env.world.scan(env.n_rays)))]
    for t in range(steps):
        obs, *_ = env.step(policy(env, obs))
        if t % every == 0:
            frames.append(Image.fromarray(render_scene(env.world, env.world.scan(env.n_rays))).resize((240, 240)))
    frames[0] = frames[0].resize((240, 240))
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(1000 * env.params.step_duration * every),
                   loop=0)
    return path


def learning_curve_figure(curves: dict[str, np.ndarray], title: str, paper_avg: dict[str, float] | None = None,
                          ylabel: str = "score (% of steps a hand moves)") -> Figure:
    """Fig. 4's form: score after every training episode, mean +- one standard deviation over runs, per setting.
    ``curves``: setting label -> scores of shape (runs, episodes)."""
    fig, ax = plt.subplots(figsize=(8, 4.2))
    for i, (label, s) in enumerate(curves.items()):
        s = np.asarray(s, dtype=float)
        x = np.arange(1, s.shape[1] + 1)
        mean, std = s.mean(axis=0), s.std(axis=0)
        color = f"C{i}"
        ax.plot(x, mean, color=color, label=f"{label} ({s.shape[0]} runs)")
        ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2)
        if paper_avg and label in paper_avg:
            ax.axhline(paper_avg[label], color=color, ls=":", lw=1)
    ax.set(xlabel="training episode", ylabel=ylabel, title=title, ylim=(0, 100))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    return fig


def heatmap_figure(maps: dict[str, np.ndarray], title: str) -> Figure:
    """Where the fingertip went: visit frequency over the operating area (bins x bins), one panel per entry."""
    fig, axes = plt.subplots(1, len(maps), figsize=(4.2 * len(maps), 3.8), squeeze=False)
    for ax, (label, m) in zip(axes[0], maps.items()):
        m = np.asarray(m, dtype=float)
        im = ax.imshow(m.T / max(m.sum(), 1), origin="lower", cmap="viridis", extent=(0, 1, 0, 1))
        ax.set(title=label, xlabel="x (fraction of the area)", ylabel="y")
        fig.colorbar(im, ax=ax, fraction=0.046)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def section_curves(records: dict, title: str) -> Figure:
    """The learning curves of a section's settings (records: name -> SettingRecords), the paper's score_avg dotted."""
    curves = {r.setting.label: r.scores for r in records.values()}
    paper = {r.setting.label: r.setting.paper[1] for r in records.values() if r.setting.paper}
    return learning_curve_figure(curves, title, paper)


def entropy_figure(near: dict[str, np.ndarray], far: dict[str, np.ndarray], title: str) -> Figure:
    """Mean Q-value entropy (eq. 11) per setting, near a hand and elsewhere, against the uniform maximum log 6.
    ``near``/``far``: setting label -> one value per run."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    labels = list(near)
    x = np.arange(len(labels))
    ax.bar(x - 0.2, [np.nanmean(near[k]) for k in labels], 0.4, label="near a hand (< 3 cm)")
    ax.bar(x + 0.2, [np.nanmean(far[k]) for k in labels], 0.4, label="elsewhere")
    ax.axhline(np.log(6), color="grey", ls="--", label="uniform (log 6)")
    ax.set_xticks(x, labels, rotation=15, fontsize=8)
    ax.set(ylabel="entropy of softmax(Q)", title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
