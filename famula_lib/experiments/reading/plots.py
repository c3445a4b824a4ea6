"""Figures of the records: learning curves and Figure 4, where the fingertip went, Q-value entropies; and where a
figure goes.

Every function returns a matplotlib Figure and computes nothing a test cannot reach elsewhere. :func:`figure_path`
decides where a figure of a profile goes: ``figures/`` for the paper's full profile (the committed reproduction),
``figures/<profile>/`` for smaller ones, so that ``make test`` never overwrites committed figures. The figures of the
world (the scene, the clock's properties, calibration, rollouts) are :mod:`famula_lib.experiments.reading.world_figures`'.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure

from famula_lib.paths import REPO_ROOT

__all__ = [
    "REPO_ROOT",
    "edge_fraction",
    "entropy_figure",
    "figure_4",
    "figure_4_names",
    "figure_path",
    "fitted_ylim",
    "heatmap_figure",
    "learning_curve_figure",
    "leaves_band",
    "occupancy_figure",
    "section_curves",
    "small_multiples",
    "trace_histogram",
]


def figure_path(name: str, profile: str, root: Path | None = None) -> Path:
    """Where figure ``name`` (e.g. ``"fig2_scene.png"``) of a run under ``profile`` is saved; directories are made."""
    base = (root if root is not None else REPO_ROOT) / "figures"
    folder = base if profile == "full" else base / profile
    folder.mkdir(parents=True, exist_ok=True)
    return folder / name


def _random_band(random_scores) -> tuple[float, float, int] | None:
    """Mean, standard deviation and count of the random policy's per-episode scores (any shape), or None."""
    if random_scores is None:
        return None
    r = np.asarray(random_scores, dtype=float).ravel()
    r = r[~np.isnan(r)]
    return (float(r.mean()), float(r.std()), int(r.size)) if r.size else None


def leaves_band(scores: np.ndarray, random_scores) -> int | None:
    """The training episode (1-based) from which a setting's curve -- the mean over runs of ``scores``, shape
    (runs, episodes) -- stays above the random policy's band as the learning-curve figures draw it (mean + one
    standard deviation of ``random_scores``, any shape) through its last episode; ``None`` where its last episode is
    not above it. (A single episode above the band's top is often noise; the curve has left the band when it stays
    out.)"""
    band = _random_band(random_scores)
    if band is None:
        raise ValueError("leaves_band needs the random policy's scores")
    above = np.nanmean(np.asarray(scores, dtype=float), axis=0) > band[0] + band[1]
    if not above[-1]:
        return None
    below = np.flatnonzero(~above)
    return int(below[-1]) + 2 if below.size else 1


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


def small_multiples(records: dict, title: str, random_name: str = "random", columns: int = 4) -> Figure:
    """Every setting's training curve in a panel of its own (mean +- one standard deviation over runs), on one shared
    y axis, each with the paper's score_avg for that setting as a labelled dashed line (raised to fit when it is
    above our curves) and the random policy's band (the record named ``random_name``) behind it. One panel per
    learning setting, in the order of ``records``; no label can sit on another's."""
    band = _random_band(records[random_name].scores) if random_name in records else None
    learners = {n: r for n, r in records.items() if n != random_name}
    n = max(len(learners), 1)
    cols = min(columns, n)
    rows = -(-n // cols)
    tops = [band[0] + band[1]] if band is not None else []
    for r in learners.values():
        s = np.asarray(r.scores, dtype=float)
        tops.append(float(np.nanmax(np.nanmean(s, axis=0) + np.nanstd(s, axis=0))))
        if r.setting.paper:
            tops.append(float(r.setting.paper[1]))
    low, high = fitted_ylim(tops, headroom=0.12)
    fig, axes = plt.subplots(rows, cols, figsize=(3.0 * cols, 2.5 * rows + 0.6), sharex=True, sharey=True,
                             squeeze=False)
    for ax in axes.ravel()[len(learners):]:
        ax.set_visible(False)
    for ax, rec in zip(axes.ravel(), learners.values()):
        s = np.asarray(rec.scores, dtype=float)
        x = np.arange(1, s.shape[1] + 1)
        mean, std = np.nanmean(s, axis=0), np.nanstd(s, axis=0)
        if band is not None:
            m, sd, _ = band
            ax.axhspan(max(m - sd, 0.0), m + sd, color="grey", alpha=0.25, lw=0)
            ax.axhline(m, color="grey", lw=0.8)
        ax.plot(x, mean, color="C0", lw=1.2)
        ax.fill_between(x, mean - std, mean + std, color="C0", alpha=0.25)
        ours = float(mean[-min(10, len(mean)):].mean())
        if rec.setting.paper:
            paper = float(rec.setting.paper[1])
            ax.axhline(paper, color="C3", ls="--", lw=1)
            ax.annotate(f"paper {paper:g}", (0.02, paper), xycoords=("axes fraction", "data"), xytext=(0, 2),
                        textcoords="offset points", fontsize=7, color="C3", va="bottom")
        ax.set_title(f"{_wrapped(rec.setting.label, 34)}\nours {ours:.1f} % ({s.shape[0]} runs)"
                     + (f", paper {rec.setting.paper[1]:g} %" if rec.setting.paper else ""), fontsize=8)
        ax.tick_params(labelsize=7)
        ax.set_ylim(low, high)
    for ax in axes[-1]:
        ax.set_xlabel("training episode", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_ylabel("score (%)", fontsize=8)
    note = (f"; grey: the random policy, {band[0]:.1f} ± {band[1]:.1f}" if band is not None else "")
    fig.suptitle(f"{title}\nblue: mean ± one s.d. over runs; dashed red: the paper's score_avg{note}", fontsize=9)
    fig.tight_layout()
    return fig


def figure_4_names(world: str | None = None) -> dict[str, str]:
    """The file names of Figure 4's two panels (:func:`figure_4`): the best setting (``"best"``) and every setting
    (``"all"``); the first world's keep their first names, another world's carry its name."""
    suffix = "" if world in (None, "plausible") else f"_{world}"
    return {"best": f"fig4_best_setting{suffix}.png", "all": f"fig4_all_settings{suffix}.png"}


def figure_4(records: dict, best: str, where: str) -> dict[str, Figure]:
    """Figure 4 from a world's records (name -> SettingRecords): ``"best"``, the best setting's training and greedy
    scores per episode (mean +- one standard deviation over runs) against the paper's 59 % and the random policy's
    band, where both records exist; ``"all"``, every setting's training curve in a panel of its own, the paper's level
    in each (:func:`small_multiples`). ``where``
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
        figures["all"] = small_multiples(records, f"Figure 4, every setting: training score per episode ({where})")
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
