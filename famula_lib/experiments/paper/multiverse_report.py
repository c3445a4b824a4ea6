"""The section "Is it our world?" of ``paper_results.md`` (issue "robust"): every claim of Table I read at every point
of the multiverse (the table points, ``drive_50mN`` at replay 1500 and 100,000, and the points the pre-registered rule
picks from the learnability map), its verdict across them, the secondary readings and the claims not judged before,
all from the records and the rules committed before them (:mod:`famula_lib.experiments.registry.multiverse_plan`,
:mod:`famula_lib.experiments.reading.multiverse_rules`). A point whose records are still running is named pending."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.reading.claims import C8_SMALLEST_EFFECT, TABLE_CLAIMS, c8_limited_area, c9_as_stated
from famula_lib.experiments.reading.multiverse_rules import (
    PointReading,
    across_verdict,
    c6_best_verdict,
    c9_differentiation_verdict,
    c10b_signed_verdict,
    floor_adjusted_compare,
    highest_max_verdict,
    map_point_rows,
    multiverse_points,
    point_is_learnable,
    spread_verdict,
)
from famula_lib.experiments.reading.relative import (
    C10B_CONFIDENCE,
    C10B_MARGIN,
    c10b_relative_verdict,
    paper_relative_effect,
    relative_claim_verdict,
)
from famula_lib.experiments.reading.statistics import relative_compare, run_means
from famula_lib.experiments.reading.tables import markdown_table, measure_scores, run_scores
from famula_lib.experiments.registry import multiverse_plan as mp
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY, get_protocol, variant_setting
from famula_lib.experiments.runs.records import RESULTS_DIR, RecordError, load_records
from famula_lib.experiments.studies.learning_networks import learning_networks_lines

__all__ = ["MULTIVERSE_FIGURE", "MULTIVERSE_HEADING", "SEEN_CLAIMS", "Point", "across_rows", "by_memory", "cost_rows",
           "learning_networks_lines", "multiverse_answer", "multiverse_figure", "multiverse_markdown", "multiverse_note", "multiverse_paragraph",
           "points_with_records", "seen_reading"]

MULTIVERSE_HEADING = "## Is it our world?"
MULTIVERSE_FIGURE = "multiverse_claims.png"
PAPER_SIGMA, PAPER_AVG = 3.16, 59.0  # Table I, the best configuration


@dataclass
class Point:
    """One point of the multiverse and its records (setting name -> records; absent: not recorded yet)."""

    point: mp.MultiversePoint
    table: bool  # one of the table points (25 runs, seed 0), else a new point (10 runs, seed 200)
    records: dict
    learnable: bool = True  # passes the point rule on the map's stage 1; else drawn beside, outside the verdict

    @property
    def label(self) -> str:
        memory = "1500" if self.point.variant == "faithful" else "100k"
        return f"{self.point.world.removeprefix('drive_')}/{memory}"

    def scores(self, name: str, measure: str = "train", last: int = 10) -> np.ndarray | None:
        rec = self.records.get(name)
        return None if rec is None else run_scores(measure_scores(rec, measure), last)


def multiverse_note(world: str, out: Path | None = None) -> str:
    """Where the multiverse ran Table I's settings in ``world`` (a complete record under ``results/<world>/multiverse``):
    " at 25 runs (its settings ran there at 10 runs in the multiverse: "Is it our world?")", to follow a sentence that
    says Table I has not been run there; else ""."""
    root = (out if out is not None else RESULTS_DIR) / world / mp.PROFILE
    done = [m for m in root.glob("*/meta.json") if json.loads(m.read_text()).get("complete")] if root.is_dir() else []
    if not done:
        return ""
    return (f" at {get_protocol('full').runs} runs (its settings ran there at {get_protocol(mp.PROFILE).runs} runs in "
            f"the multiverse: \"Is it our world?\")")


def _load(point: mp.MultiversePoint, table: bool, out: Path | None) -> dict:
    profile, seed = ("full", 0) if table else (mp.PROFILE, mp.SEED)
    found = {}
    for name in mp.SETTINGS:
        variant = "faithful" if name == "random" else point.variant
        try:
            found[name] = load_records(variant_setting(name, variant, point.world), profile, out, seed,
                                       world=point.world)
        except RecordError:
            continue
    return found


def points_with_records(out: Path | None = None) -> list[Point]:
    """The table points, then the rule's points (from the map's records), each with what is recorded of it."""
    rows = map_point_rows(out)
    new = multiverse_points(rows)
    stage1 = {(r["world"], r["variant"]): r for r in rows}

    def learnable(p: mp.MultiversePoint) -> bool:
        row = stage1.get((p.world, p.variant))
        return row is not None and point_is_learnable(row["best"], row["random"])

    return ([Point(p, True, _load(p, True, out), learnable(p)) for p in mp.TABLE_POINTS] +
            [Point(p, False, _load(p, False, out)) for p in new])


def _reading(pt: Point, claim, measure: str = "train") -> PointReading:
    a, b = pt.scores(claim.a, measure), pt.scores(claim.b, measure)
    if a is None or b is None:
        return PointReading(pt.label, "not run", None)
    if claim.kind == "minimally_worse":
        rel = relative_compare(a, b, confidence=C10B_CONFIDENCE)
        return PointReading(pt.label, c10b_relative_verdict(rel), rel)
    rel = relative_compare(a, b)
    return PointReading(pt.label, relative_claim_verdict(rel, paper_relative_effect(claim)), rel)


SEEN_CLAIMS = {"C8": ("epsilon_greedy", BEST), "C9": (BEST, "no_regularization")}
"""The claims the paper saw but gave no number for (their sides); read at every point by their 25-run primary rules
(:func:`~famula_lib.experiments.reading.claims.c8_limited_area`, :func:`~famula_lib.experiments.reading.claims.
c9_as_stated`), train reading only (they read visits and Q-values, not scores). Added to the table across on
2026-12-25, after most of the multiverse's records: the pre-registered rule reads "per claim", the first report read
only the claims with a paper's number."""


def seen_reading(pt: Point, cid: str) -> PointReading:
    """C8 (epsilon-greedy's area relative to Boltzmann's) or C9 (L1's entropy near a hand minus no
    regularisation's, nats) at one point, by the claim's own 25-run rule."""
    a, b = (pt.records.get(n) for n in SEEN_CLAIMS[cid])
    if a is None or b is None:
        return PointReading(pt.label, "not run", None)
    with np.errstate(invalid="ignore"):
        result = c8_limited_area(a, b) if cid == "C8" else c9_as_stated(a, b)[0]
    return PointReading(pt.label, result.verdict, result.comparisons["relative" if cid == "C8" else "near"])


def across_rows(points: list[Point], measure: str = "train") -> list[list[str]]:
    """One row per claim of Table I (and, on the train reading, C8 and C9: :data:`SEEN_CLAIMS`): its reading at every
    point and its verdict across the multiverse, which reads only the points where the paper's learner learns
    (those that pass the point rule; the others are drawn beside)."""
    rows = []
    for claim in TABLE_CLAIMS:
        readings = [_reading(pt, claim, measure) for pt in points]
        cells = ["-" if r.comparison is None else f"{r.comparison.percent()}: {r.verdict}" for r in readings]
        inside = [r for r, pt in zip(readings, points) if pt.learnable]
        rows.append([claim.id, *cells, across_verdict(inside, paper_relative_effect(claim))])
    for cid in SEEN_CLAIMS if measure == "train" else ():
        readings = [seen_reading(pt, cid) for pt in points]
        text = (lambda c: c.percent()) if cid == "C8" else (lambda c: f"{c.text(2)} nats")
        cells = ["-" if r.comparison is None else f"{text(r.comparison)}: {r.verdict}" for r in readings]
        inside = [r for r, pt in zip(readings, points) if pt.learnable]
        rows.append([cid, *cells, across_verdict(inside, None)])
    return rows


def _told(rows: list[list[str]]) -> str:
    groups: dict[str, list[str]] = {}
    for row in rows:
        groups.setdefault(row[-1].split(":")[0], []).append(row[0])
    return "; ".join(f"{verdict}: {', '.join(ids)}" for verdict, ids in groups.items())


def by_memory(points: list[Point]) -> str:
    """The verdicts across, read separately at each memory (a reading added after the records, not pre-registered;
    it decides nothing): which claims the memory, rather than the world, decides."""
    parts = []
    for variant, name in (("faithful", "replay 1500"), ("replay100k", f"replay {LONG_REPLAY:,}")):
        inside = [p for p in points if p.point.variant == variant and p.learnable]
        if inside:
            parts.append(f"at {name} ({', '.join(p.label for p in inside)}): {_told(across_rows(inside))}")
    return ("Read at each memory apart (a reading added after the records, not pre-registered; it decides nothing), "
            "the same rule gives " + "; and ".join(parts) + ".")


def _column(pt: Point) -> str:
    return pt.label if pt.learnable else f"{pt.label} (beside)"


def multiverse_answer(points: list[Point]) -> str:
    """One sentence: which claims hold where, by the verdict across the multiverse."""
    inside = [p for p in points if p.learnable]
    recorded = [p for p in inside if BEST in p.records]
    pending = [p.label for p in inside if len(p.records) < len(mp.SETTINGS)]
    text = (f"Across the {len(inside)} points of the multiverse where the paper's learner learns ({len(recorded)} "
            f"with the best configuration recorded), the claims of Table I read: {_told(across_rows(points))}.")
    if pending:
        text += f" Still pending (world/replay): {', '.join(pending)}."
    return text


def multiverse_paragraph(points: list[Point]) -> str:
    """The verdicts across the multiverse (:func:`multiverse_answer`), then the same read at each memory apart
    (:func:`by_memory`): the paragraph the answer screen and the reproducibility summary share."""
    return f"{multiverse_answer(points)} {by_memory(points)}"


def multiverse_figure(points: list[Point], measure: str = "train"):
    """A specification curve per claim: its effect with its interval at every point (C4-C11 relative, A / B - 1; C9 in
    nats), the paper's effect as a dashed line (C10b: its margin; C8: the smallest effect that counts), 0 as a thin
    line; each point's best-configuration level and random floor under its label."""
    claims = [*TABLE_CLAIMS, *SEEN_CLAIMS]
    fig, grid = plt.subplots(2, 5, figsize=(14.0, 6.4), layout="constrained")
    axes, key = list(grid.flat[: len(claims)]), grid.flat[-1]
    labels = []
    for pt in points:
        best, rnd = pt.scores(BEST, measure), pt.scores("random", measure)
        level = "-" if best is None else f"{best.mean():.0f}"
        floor = "-" if rnd is None else f"{rnd.mean():.0f}"
        labels.append(f"{pt.label}\n{level} / {floor} %")
    for ax, claim in zip(axes, claims):
        seen = isinstance(claim, str)
        for i, pt in enumerate(points):
            r = seen_reading(pt, claim) if seen else _reading(pt, claim, measure)
            if r.comparison is None:
                continue
            c = r.comparison
            ax.errorbar([i], [c.difference], yerr=[[c.difference - c.ci_low], [c.ci_high - c.difference]], fmt="o",
                        color="0.6" if not pt.learnable else "C0" if pt.table else "C2", capsize=3)
        paper = C8_SMALLEST_EFFECT if claim == "C8" else None if seen else paper_relative_effect(claim)
        if not seen and paper is None:
            ax.axhspan(-C10B_MARGIN, C10B_MARGIN, color="k", alpha=0.08)
        elif paper is not None:
            ax.axhline(paper, color="k", ls="--", lw=1)
        ax.axhline(0, color="k", lw=0.5)
        ax.set_title(claim if seen else claim.id, fontsize=9)
        ax.set_xticks(range(len(points)), labels, fontsize=6, rotation=90)
        ax.set_xlim(-0.5, len(points) - 0.5)
        ax.tick_params(axis="y", labelsize=7)
    for ax in (axes[0], axes[5]):
        ax.set_ylabel("effect, A / B - 1")
    axes[-1].set_ylabel("entropy, L1 - none (nats)", fontsize=8)
    key.axis("off")
    key.text(0, 0.5, "blue: the table points (25 runs, seed 0)\ngreen: the rule's points (10 runs, seed 200)\n"
             "grey: beside (fails the point rule;\nnot in the verdict)\n"
             "dashed: the paper's effect (C8: the\nsmallest effect that counts);\ngrey band: C10b's margin\n"
             "under each point: world/replay,\nbest level / random floor (%)", fontsize=8, va="center")
    fig.suptitle(f"Each claim at every point of the multiverse ({measure} reading; world, memory; best level / random "
                 "floor); dashed: the paper's effect", fontsize=9)
    return fig


def _secondary_rows(points: list[Point]) -> list[list[str]]:
    rows = []
    for pt in points:
        rnd = pt.scores("random")
        cells = [pt.label]
        for claim in TABLE_CLAIMS:
            a, b = pt.scores(claim.a), pt.scores(claim.b)
            if claim.kind == "minimally_worse":
                if a is None or b is None:
                    cells.append("-")
                    continue
                rel = relative_compare(a, b, confidence=C10B_CONFIDENCE)
                cells.append(f"{rel.percent()}: {c10b_signed_verdict(rel, C10B_MARGIN)}")
                continue
            if a is None or b is None or rnd is None:
                cells.append("-")
                continue
            cells.append(floor_adjusted_compare(a, b, rnd).percent())
        best, gt, goal = pt.scores(BEST), pt.scores("goal_tutoring"), pt.scores("goal")
        cells.append("-" if any(x is None for x in (best, gt, goal)) else
                     c6_best_verdict(relative_compare(best, gt), relative_compare(best, goal)))
        l1, none = pt.records.get(BEST), pt.records.get("no_regularization")
        if l1 is None or none is None:
            cells.append("-")
        else:
            with np.errstate(invalid="ignore"):
                verdict, c = c9_differentiation_verdict(run_means(l1.entropy_near, 10), run_means(none.entropy_near, 10))
            cells.append(f"{c.percent()}: {verdict}")
        rows.append(cells)
    return rows


def _new_claim_rows(points: list[Point]) -> list[list[str]]:
    rows = []
    for pt in points:
        learners = {n: pt.scores(n) for n in mp.SETTINGS if n != "random" and pt.scores(n) is not None}
        if "goal_tutoring" in learners and len(learners) == len(mp.SETTINGS) - 1:
            verdict, p = highest_max_verdict(learners)
            top = max(learners, key=lambda n: learners[n].max())
            high = f"P = {p:.2f} (highest: {top}, {learners[top].max():.1f} %): {verdict}"
        else:
            high = "-"
        best = learners.get(BEST)
        if best is None:
            spread = "-"
        else:
            verdict, (cv, low, high_cv) = spread_verdict(best, PAPER_SIGMA, PAPER_AVG)
            spread = f"{cv:.3f} [{low:.3f}, {high_cv:.3f}] (paper {PAPER_SIGMA / PAPER_AVG:.3f}): {verdict}"
        rows.append([pt.label, high, spread])
    return rows


def cost_rows(points: list[Point]) -> list[list[str]]:
    """What each point cost, from its records' own ``meta.json``: the settings recorded of the plan's
    (:data:`~famula_lib.experiments.registry.multiverse_plan.SETTINGS`), their training time summed (``train_seconds``:
    every attempt, the greedy evaluation episodes included), the env steps trained (runs x episodes x steps per
    episode, summed) and the hosts whose chunks ran them (one torch thread each)."""
    rows = []
    for pt in points:
        recs = list(pt.records.values())
        seconds = sum(float(r.meta.get("train_seconds", 0.0)) for r in recs)
        steps = sum(int(np.prod(r.scores.shape[:2])) * int(r.meta["protocol"]["steps_per_episode"]) for r in recs)
        hosts = sorted({str(c.get("host", "?")) for r in recs for c in r.meta.get("chunks", [])})
        rows.append([_column(pt), f"{len(recs)} of {len(mp.SETTINGS)}", f"{seconds / 3600:.1f}",
                     f"{steps / 1e6:.1f}", ", ".join(hosts) or "-"])
    return rows


def multiverse_markdown(out: Path | None = None, figure_links: bool = True, points: list[Point] | None = None
                        ) -> list[str]:
    """The section: the answer, the figure, the claims at every point with their verdict across, the secondary
    readings, the claims not judged before, what is pending."""
    points = points if points is not None else points_with_records(out)
    lines = [f"{MULTIVERSE_HEADING} (issue \"robust\", pre-registered)", "", multiverse_answer(points), "",
             by_memory(points), ""]
    if figure_links:
        lines += [f"![each claim across the multiverse](figures/{MULTIVERSE_FIGURE})", ""]
    header = ["claim", *(_column(p) for p in points), "across the multiverse"]
    lines += [("The primary reading at every point (relative effect [95 % interval; C10b 90 %]: verdict), train "
               "reading; the table points are Table I's (25 runs, seed 0), the others 10 runs, seed 200; a point "
               "marked beside fails the point rule (the paper's learner does not learn there) and is left out of "
               "the verdict across:"), "",
              markdown_table(header, across_rows(points)), "",
              ("C8 and C9 (the claims the paper saw without a number) are read at every point by their 25-run rules "
               "(C8: epsilon-greedy's area relative to Boltzmann's; C9: the entropy near a hand, L1 minus none); "
               "they joined this table after most of the records, by the pre-registered rule across. The same "
               "claims on the greedy reading (secondary: it decides nothing):"), "",
              markdown_table(header, across_rows(points, "greedy")), ""]
    lines += [("Secondary readings (named as such; they decide nothing): the effect above the random floor, (A - r) "
               "/ (B - r) - 1; C10b with its sign; C6 as best among the reward settings; C9 with a smallest effect "
               "that counts (differentiation ln 6 - H at least 25 % above no regularisation's):"), "",
              markdown_table(["point", *(f"{c.id} above the floor" if c.kind != "minimally_worse" else "C10b signed"
                                         for c in TABLE_CLAIMS), "C6 best of all", "C9 (smallest effect)"],
                             _secondary_rows(points)), ""]
    lines += [("Claims not judged before: goal + tutoring's highest maximum score of all models (the bootstrap "
               "probability that its score_max is the highest; prone to chance, as the paper says) and the spread "
               "of the best configuration (the coefficient of variation, sigma / mean, against the paper's):"), "",
              markdown_table(["point", "highest score_max", "spread (CV) of the best configuration"],
                             _new_claim_rows(points)), ""]
    lines += [*learning_networks_lines(out), ""]
    lines += [("What each point cost (from the records' own meta.json: training time summed over its settings, "
               "every attempt and the greedy episodes included; hours of one core each):"), "",
              markdown_table(["point", "settings recorded", "training time (h)", "env steps trained (M)", "hosts"],
                             cost_rows(points)), ""]
    protocol = get_protocol(mp.PROFILE)
    lines += [(f"Points: the rule of `famula_lib/experiments/reading/multiverse_rules.py` on the map's stage-1 "
               f"records; new points {protocol.runs} runs x {protocol.episodes} episodes, seed {mp.SEED} "
               f"(`python -m famula_lib plan multiverse` lists the runs)."), ""]
    return lines
