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

__all__ = [
    "REPO_ROOT",
    "coast_figure",
    "edge_fraction",
    "entropy_figure",
    "figure_4",
    "figure_4_names",
    "figure_path",
    "fitted_ylim",
    "heatmap_figure",
    "learning_curve_figure",
    "lever_figure",
    "occupancy_figure",
    "representative_world",
    "save_rollout_gif",
    "scene_figure",
    "scores_figure",
    "section_curves",
    "trace_histogram",
]

REPO_ROOT = Path(__file__).resolve().parents[3]


def figure_path(name: str, profile: str, root: Path | None = None) -> Path:
    """Where figure ``name`` (e.g. ``"fig2_scene.png"``) of a run under ``profile`` is saved; directories are made."""
    base = (root if root is not None else REPO_ROOT) / "figures"
    folder = base if profile == "full" else base / profile
    folder.mkdir(parents=True, exist_ok=True)
    return folder / name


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


def _random_band(random_scores) -> tuple[float, float, int] | None:
    """Mean, standard deviation and count of the random policy's per-episode scores (any shape), or None."""
    if random_scores is None:
        return None
    r = np.asarray(random_scores, dtype=float).ravel()
    r = r[~np.isnan(r)]
    return (float(r.mean()), float(r.std()), int(r.size)) if r.size else None


def fitted_ylim(values: Sequence[float], floor: float = 0.0, ceiling: float = 100.0, headroom: float = 0.15,
                minimum_span: float = 1.0) -> tuple[float, float]:
    """A y range that fits ``values`` (scores in %): from ``floor`` to the largest value plus ``headroom`` of it, at
    least ``minimum_span`` tall, at most ``ceiling``."""
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    if not v.size:
        return floor, floor + minimum_span
    top = max(float(v.max()) * (1 + headroom), floor + minimum_span)
    return floor, min(top, ceiling)


def learning_curve_figure(curves: dict[str, np.ndarray], title: str, paper_avg: dict[str, float] | None = None,
                          ylabel: str = "score (% of steps a hand moves)", random_scores=None,
                          paper_scale: bool = True, ylim: tuple[float, float] | None = None) -> Figure:
    """Fig. 4's form: score after every training episode, mean +- one standard deviation over runs, per setting.

    ``curves``: setting label -> scores of shape (runs, episodes). The main panel's y axis is fitted to our curves and
    the random band (``ylim`` overrides), so a curve at 3 % is as readable as one at 60 %. ``random_scores``: the
    random policy's per-episode scores (any shape), drawn as a grey band (mean +- one standard deviation) with its
    label. ``paper_avg``: setting label -> the paper's score_avg, each a dashed line in its setting's colour with its
    label; those that lie above the fitted range are named in the legend's title instead (and marked at the top edge).
    The legend sits below the panel, where it hides no curve. ``paper_scale``: a second,
    narrow panel on the paper's 0-100 scale, with our curves' means and the paper's values, for the size of the gap.
    """
    band = _random_band(random_scores)
    paper_avg = dict(paper_avg or {})
    if paper_scale:
        fig, (ax, ax_full) = plt.subplots(1, 2, figsize=(11, 5.4), gridspec_kw={"width_ratios": [3, 1]})
    else:
        fig, ax = plt.subplots(figsize=(8, 5.4))
        ax_full = None
    tops: list[float] = []
    finals: list[tuple[str, float, str]] = []
    for i, (label, s) in enumerate(curves.items()):
        s = np.asarray(s, dtype=float)
        x = np.arange(1, s.shape[1] + 1)
        mean, std = s.mean(axis=0), s.std(axis=0)
        color = f"C{i}"
        ax.plot(x, mean, color=color, label=f"{label} ({s.shape[0]} runs)")
        ax.fill_between(x, mean - std, mean + std, color=color, alpha=0.2)
        tops.append(float(np.max(mean + std)))
        finals.append((label, float(mean[-min(10, len(mean)):].mean()), color))
        if ax_full is not None:
            ax_full.plot(x, mean, color=color, lw=1)
    if band is not None:
        m, sd, n = band
        ax.axhspan(max(m - sd, 0.0), m + sd, color="grey", alpha=0.25, lw=0,
                   label=f"random policy: {m:.1f} ± {sd:.1f} ({n} episodes)")
        ax.axhline(m, color="grey", lw=1)
        tops.append(m + sd)
        if ax_full is not None:
            ax_full.axhspan(max(m - sd, 0.0), m + sd, color="grey", alpha=0.25, lw=0)
    low, high = ylim if ylim is not None else fitted_ylim(tops)
    colors = {label: f"C{i}" for i, label in enumerate(curves)}
    off_scale = []
    for label, value in paper_avg.items():
        color = colors.get(label, "black")
        if low <= value <= high:
            ax.axhline(value, color=color, ls="--", lw=1)
            ax.annotate(f"paper: {label} {value:g}", (1.0, value), xycoords=("axes fraction", "data"),
                        xytext=(-3, 2), textcoords="offset points", ha="right", va="bottom", fontsize=7, color=color)
        else:
            off_scale.append(f"{label} {value:g}")
        if ax_full is not None:
            ax_full.axhline(value, color=color, ls="--", lw=1)
            ax_full.annotate(f"paper {value:g}", (0.0, value), xycoords=("axes fraction", "data"), xytext=(2, 2),
                             textcoords="offset points", fontsize=7, color=color)
    if paper_avg:
        ax.plot([], [], color="black", ls="--", lw=1, label="dashed: the paper's score_avg")
    note = None
    if off_scale:
        note = _wrapped("the paper's score_avg, above this range: " + "; ".join(off_scale), 100)
        ax.annotate("paper: above ↑", (1.0, 1.0), xycoords="axes fraction", xytext=(-3, -3),
                    textcoords="offset points", ha="right", va="top", fontsize=7, color="dimgrey")
    ax.set(xlabel="training episode", ylabel=ylabel, title=title, ylim=(low, high))
    # below the panel, so that it never hides a curve; the paper's off-scale values are its title
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2, title=note, title_fontsize=7,
              frameon=False)
    if ax_full is not None:
        ax_full.set(xlabel="training episode", ylim=(0, 100), title="on the paper's scale (0-100)")
        ax_full.tick_params(labelsize=7)
    fig.tight_layout()
    return fig


def _wrapped(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width)) or text


def heatmap_figure(maps: dict[str, np.ndarray], title: str, colorbar_label: str = "fraction of the steps in the cell"
                   ) -> Figure:
    """Where the fingertip went: visit frequency over the operating area (bins x bins), one panel per entry, every
    panel on one shared colour scale (0 to the largest cell of any panel) with one labelled colour bar; long titles
    are wrapped, not clipped."""
    fig, axes = plt.subplots(1, len(maps), figsize=(3.8 * len(maps) + 1.2, 4.2), squeeze=False, layout="constrained")
    normalised = {label: np.asarray(m, dtype=float) / max(float(np.asarray(m, dtype=float).sum()), 1.0)
                  for label, m in maps.items()}
    vmax = max((float(m.max()) for m in normalised.values()), default=1.0) or 1.0
    im = None
    for j, (ax, (label, m)) in enumerate(zip(axes[0], normalised.items())):
        im = ax.imshow(m.T, origin="lower", cmap="viridis", extent=(0, 1, 0, 1), vmin=0.0, vmax=vmax)
        ax.set_title(_wrapped(label, 30), fontsize=9)
        ax.set(xlabel="x (fraction of the area)")
        if j == 0:
            ax.set(ylabel="y (fraction of the area)")
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), label=colorbar_label, shrink=0.85)
    fig.suptitle(_wrapped(title, 110))
    return fig


def edge_fraction(histogram: np.ndarray) -> float:
    """The fraction of the visits in the outer ring of cells of a (B, B) histogram (B >= 3): the area's edge."""
    h = np.asarray(histogram, dtype=float)
    if h.ndim != 2 or min(h.shape) < 3:
        raise ValueError(f"need a (B, B) histogram with B >= 3, got shape {h.shape}")
    total = h.sum()
    return float((total - h[1:-1, 1:-1].sum()) / total) if total > 0 else float("nan")


def occupancy_figure(histograms: dict[str, np.ndarray], title: str) -> Figure:
    """Where the fingertip spent its steps, one panel per entry on one shared colour scale, each titled with the
    fraction of its steps in the edge cells (the outer ring)."""
    labelled = {f"{label}\n({100 * edge_fraction(h):.0f} % of steps at the edge)": h for label, h in histograms.items()}
    return heatmap_figure(labelled, title)


def trace_histogram(positions: np.ndarray, bins: int = 8) -> np.ndarray:
    """A (bins, bins) visit count of positions (steps, 2) given as fractions of the area, x first (as the records')."""
    p = np.clip(np.asarray(positions, dtype=float), 0.0, 1.0 - 1e-9)
    h, _, _ = np.histogram2d(p[:, 0], p[:, 1], bins=bins, range=((0, 1), (0, 1)))
    return h


def section_curves(records: dict, title: str, random_scores=None, random_name: str = "random") -> Figure:
    """The learning curves of a section's settings (records: name -> SettingRecords) with the paper's score_avg as
    labelled dashed lines. The random policy is a labelled band, not a curve: ``random_scores`` when given, else the
    training scores of the record named ``random_name`` if there is one."""
    from_record = random_scores is None and random_name in records
    if from_record:
        random_scores = records[random_name].scores
    learners = {n: r for n, r in records.items() if not (from_record and n == random_name)}
    curves = {r.setting.label: r.scores for r in learners.values()}
    paper = {r.setting.label: r.setting.paper[1] for r in learners.values() if r.setting.paper}
    return learning_curve_figure(curves, title, paper, random_scores=random_scores)


def figure_4_names(world: str | None = None) -> dict[str, str]:
    """The file names of Figure 4's two panels (:func:`figure_4`): the best setting (``"best"``) and every setting
    (``"all"``); the first world's keep their first names, another world's carry its name."""
    suffix = "" if world in (None, "plausible") else f"_{world}"
    return {"best": f"fig4_best_setting{suffix}.png", "all": f"fig4_all_settings{suffix}.png"}


def figure_4(records: dict, best: str, where: str) -> dict[str, Figure]:
    """Figure 4 from a world's records (name -> SettingRecords): ``"best"``, the best setting's training and greedy
    scores per episode (mean +- one standard deviation over runs) against the paper's 59 % and the random policy's
    band, where both records exist; ``"all"``, every setting's training curve (:func:`section_curves`). ``where``
    names the world and profile in the titles."""
    figures = {}
    if best in records:
        rec = records[best]
        random_scores = records["random"].scores if "random" in records else None
        paper = {"training episodes": rec.setting.paper[1]} if rec.setting.paper else None
        figures["best"] = learning_curve_figure({"training episodes": rec.scores,
                                                 "greedy evaluation": rec.greedy_scores},
                                                f"Figure 4: {rec.setting.label} ({where})", paper,
                                                random_scores=random_scores)
    if records:
        figures["all"] = section_curves(records, f"every setting, training score per episode ({where})")
    return figures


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
