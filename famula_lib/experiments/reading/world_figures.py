"""Figures of the world (notebook 01): the scene (Fig. 2), the clock's measured properties, calibration scores,
rollout animations.

Every function returns a matplotlib Figure (or writes a file) and computes nothing a test cannot reach elsewhere;
the figures of the records (learning curves, Figure 4, where the fingertip went) are
:mod:`famula_lib.experiments.reading.plots`'.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from PIL import Image

from famula_lib.world.clock import ClockWorld
from famula_lib.world.env import ACTION_ANGLES_DEG, ClockTableEnv
from famula_lib.world.render import render_scene

__all__ = [
    "coast_figure",
    "lever_figure",
    "representative_world",
    "save_rollout_gif",
    "scene_figure",
    "scores_figure",
]


REPRESENTATIVE_HANDS_DEG = (60.0, 170.0)
"""The hands' angles of :func:`representative_world` (degrees, counter-clockwise from +x): apart, as in Fig. 2."""
REPRESENTATIVE_FINGERTIP = (0.85, -20.0)
"""Where :func:`representative_world` puts the fingertip's centre: at this fraction of the long hand's length from
the clock's centre, this many degrees off the long hand (negative: clockwise), i.e. beside its outer part."""


def representative_world(params=None) -> ClockWorld:
    """A world posed for Fig. 2: the fingertip in open space beside the long hand's outer part (neither in a corner
    nor touching), the two hands apart, so that the scan shows a hand, the other hand and the boundary."""
    world = ClockWorld(params)
    p = world.params
    frac, off = REPRESENTATIVE_FINGERTIP
    a = math.radians(REPRESENTATIVE_HANDS_DEG[0] + off)
    r = frac * p.hand_length(0)
    cx, cy = p.centre
    world.reset((cx + r * math.cos(a), cy + r * math.sin(a)), tuple(math.radians(d) for d in REPRESENTATIVE_HANDS_DEG))
    return world


def _ray_label_positions(fx: float, fy: float, ends: Sequence[tuple[float, float]], min_gap: float,
                         bounds: tuple[float, float, float, float], clearance: float) -> list[tuple[float, float]]:
    """Label positions for the rays' numbers: on its own ray where it can be (just past the ray's end, else further
    out, else back along the ray), at least ``clearance`` from the fingertip's centre, ``min_gap`` from every
    earlier label and inside ``bounds`` (x0, x1, y0, y1); where no place on the ray is free (a fingertip in a
    corner), the label turns away from the ray, a step at a time."""
    n = len(ends)
    out: list[tuple[float, float]] = []
    x0, x1, y0, y1 = bounds
    turns = [0.0] + [sign * k * math.pi / 12 for k in range(1, 13) for sign in (1, -1)]
    for k, (ex, ey) in enumerate(ends):
        a = 2 * math.pi * k / n
        r0 = max(math.hypot(ex - fx, ey - fy) + 0.6 * min_gap, clearance)
        # on the ray itself first (outwards from past its end, then back towards the fingertip), then turned away
        along = [(0.0, r0 + 0.5 * min_gap * i) for i in range(30)]
        along += [(0.0, r0 - 0.5 * min_gap * i) for i in range(1, 60) if r0 - 0.5 * min_gap * i >= clearance]
        turned = [(turn, r0 + 0.5 * min_gap * i) for i in range(30) for turn in turns[1:]]
        best = None
        for turn, r in along + turned:
            x, y = fx + r * math.cos(a + turn), fy + r * math.sin(a + turn)
            if x0 <= x <= x1 and y0 <= y <= y1 and all(math.hypot(x - u, y - v) >= min_gap for u, v in out):
                best = (x, y)
                break
        if best is None:  # no free place found: clamp into the bounds
            best = (min(max(fx + r0 * math.cos(a), x0), x1), min(max(fy + r0 * math.sin(a), y0), y1))
        out.append(best)
    return out


def scene_figure(world: ClockWorld, n_rays: int = 10) -> Figure:
    """Fig. 2 redrawn, in three panels: the table with the clock and the fingertip with its star-shaped scan (each
    ray numbered at its end), the scan as the distances it reads (cm, one bar per ray) and the 6 actions.

    The labels never pile up: each ray's number sits on its own ray, past its end, spaced from the others; the
    distances are read off the bar chart. Pass :func:`representative_world` for a readable scene."""
    p = world.params
    scan = np.asarray(world.scan(n_rays), dtype=float)
    fig, (ax, ax_scan, ax2) = plt.subplots(1, 3, figsize=(13, 4.6), gridspec_kw={"width_ratios": [1.35, 1, 0.9]})
    img = render_scene(world, scan)
    w_cm, h_cm = p.area_width * 100, p.area_height * 100
    ax.imshow(img, extent=(0, w_cm, 0, h_cm))
    fx, fy = (100 * v for v in world.fingertip_position)
    ends = []
    for k, d in enumerate(scan):
        a = 2 * math.pi * k / n_rays
        r = 100 * (p.fingertip_radius + float(d))
        ends.append((fx + r * math.cos(a), fy + r * math.sin(a)))
    gap = 0.055 * max(w_cm, h_cm)
    spots = _ray_label_positions(fx, fy, ends, gap, (0.04 * w_cm, 0.96 * w_cm, 0.04 * h_cm, 0.96 * h_cm),
                                 100 * p.fingertip_radius + gap)
    for k, ((ex, ey), (lx, ly)) in enumerate(zip(ends, spots)):
        ax.annotate(str(k), (ex, ey), (lx, ly), fontsize=8, color="darkgreen", ha="center", va="center",
                    bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
                    arrowprops={"arrowstyle": "-", "color": "darkgreen", "lw": 0.5, "alpha": 0.6})
    ax.set(xlabel="x (cm)", ylabel="y (cm)", xlim=(0, w_cm), ylim=(0, h_cm),
           title=f"the scene, a {n_rays}-ray scan (rays numbered)")
    ax_scan.barh(np.arange(n_rays), 100 * scan, color="tab:green")
    for k, d in enumerate(scan):
        ax_scan.text(100 * d, k, f" {100 * d:.1f}", va="center", fontsize=8)
    ax_scan.set_yticks(np.arange(n_rays), [f"ray {k} ({360 * k / n_rays:.0f}°)" for k in range(n_rays)], fontsize=8)
    ax_scan.invert_yaxis()
    ax_scan.set(xlabel="distance from the fingertip's rim (cm)", title="what the scan reads",
                xlim=(0, 100 * max(float(scan.max()), 1e-3) * 1.25))
    ax2.set_aspect("equal")
    for k, deg in enumerate(ACTION_ANGLES_DEG):
        a = math.radians(deg)
        ax2.annotate("", (math.cos(a), math.sin(a)), (0, 0), arrowprops={"arrowstyle": "->", "lw": 2})
        ax2.text(1.25 * math.cos(a), 1.25 * math.sin(a), f"{k}: {deg}°", ha="center", va="center", fontsize=9)
    ax2.plot(0, 0, "o", color="green", ms=14)
    ax2.text(0, -0.5, "5: nothing", ha="center", fontsize=9)
    ax2.set(xlim=(-1.7, 1.7), ylim=(-1.7, 1.7), title="the 6 actions (force directions)")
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
