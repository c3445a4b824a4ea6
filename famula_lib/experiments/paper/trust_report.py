"""The section "Is it our code?" of ``paper_results.md`` (issue "trust"), from the committed records and the rules
pre-registered before them (:mod:`famula_lib.experiments.registry.trust_plan`,
:mod:`famula_lib.experiments.reading.trust_rules`): our learner configured as SB3's DQN against SB3 (the equivalence
verdict), the ladder from it to the paper's best configuration (one figure, one generated sentence), both readings.
Where records are still missing the section says which, and judges nothing."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.reading.statistics import mean_ci
from famula_lib.experiments.reading.tables import markdown_table, measure_scores, run_scores
from famula_lib.experiments.reading.trust_rules import (
    EQUIVALENCE_CONFIDENCE,
    EQUIVALENCE_MARGIN,
    equivalence_verdict,
    ladder_reading,
    rival_reading,
)
from famula_lib.experiments.registry import trust_plan as tp
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY, get_protocol, variant_setting
from famula_lib.experiments.registry.spec import registered_spec
from famula_lib.experiments.runs.records import RecordError, load_records
from famula_lib.experiments.studies.sb3_baseline import load_sb3_records
from famula_lib.experiments.studies.score_reading import load_reading

__all__ = ["TRUST_FIGURE", "TRUST_HEADING", "TrustRecords", "ladder_figure", "rival_lines", "trust_answer",
           "trust_markdown", "trust_records"]

TRUST_HEADING = "## Is it our code?"
TRUST_FIGURE = "trust_ladder_drive_50mN.png"
PAPER_LEVEL = 59.0  # Table I, the best configuration's score_avg


@dataclass(frozen=True)
class TrustRecords:
    """One score per run (the mean of its last episodes) of each rung and of SB3, per reading; ``None`` where a
    record is not there yet (or holds fewer runs than the protocol)."""

    rungs: dict[str, dict[str, np.ndarray] | None]  # rung name -> {"train", "greedy"} -> (runs,)
    sb3: dict[str, np.ndarray] | None

    @property
    def missing(self) -> list[str]:
        gone = [f"rung {name}" for name, r in self.rungs.items() if r is None]
        return gone + ([] if self.sb3 is not None else [f"SB3 at {tp.SB3_RUNS} runs"])


def _rung_scores(rung: tp.Rung, out: Path | None, last: int) -> dict[str, np.ndarray] | None:
    runs = get_protocol(tp.PROFILE).runs
    try:
        if rung.variant:
            rec = load_records(variant_setting(tp.SETTING, rung.variant, tp.WORLD), tp.PROFILE, out, tp.SEED,
                               world=tp.WORLD)
        else:
            rec = load_records(variant_setting(rung.table_setting, "replay100k", tp.WORLD), tp.TABLE_I_PROFILE, out,
                               tp.SEED, world=tp.WORLD)
    except RecordError:
        return None
    if rec.scores.shape[0] < runs:  # a record of fewer runs than the protocol's is not read
        return None
    return {m: run_scores(measure_scores(rec, m)[:runs], last) for m in ("train", "greedy")}


def trust_records(out: Path | None = None, last: int = 10) -> TrustRecords:
    """The rungs' and SB3's scores per run, read from the committed records (rungs 4-5: Table I's runs 0-9)."""
    rungs = {r.name: _rung_scores(r, out, last) for r in tp.LADDER}
    found = load_sb3_records(tp.WORLD, out, replay=int(tp.SB3_EQUIVALENT["replay_capacity"]))
    sb3 = None
    if found is not None and found[0]["scores"].shape[0] >= tp.SB3_RUNS:
        arrays = found[0]
        sb3 = {"train": run_scores(arrays["scores"][: tp.SB3_RUNS], last),
               "greedy": arrays["greedy"][: tp.SB3_RUNS].mean(axis=1)}
    return TrustRecords(rungs, sb3)


def trust_answer(records: TrustRecords, measure: str = "train") -> str | None:
    """The section's first sentence (also the answer screen's): the equivalence verdict and the ladder's sentence,
    or ``None`` while the equivalence test's records are missing."""
    first = records.rungs[tp.LADDER[0].name]
    if first is None or records.sb3 is None:
        return None
    verdict, rel = equivalence_verdict(first[measure], records.sb3[measure])
    how = {"equivalent": "scores as SB3 does", "below SB3": "scores below SB3",
           "above SB3": "scores above SB3", "inconclusive": "neither scores as SB3 does nor is shown to differ"}[verdict]
    text = (f"Our code, configured as SB3's DQN, {how} ({measure} reading: ours / SB3 - 1 = {rel.percent()}, "
            f"{EQUIVALENCE_CONFIDENCE:.0%} interval, margin +-{EQUIVALENCE_MARGIN:.0%}).")
    if all(records.rungs[r.name] is not None for r in tp.LADDER):
        text += " " + _ladder(records, measure).sentence()
    return text


def _ladder(records: TrustRecords, measure: str):
    return ladder_reading([(r.name, r.change, r.source, records.rungs[r.name][measure]) for r in tp.LADDER],
                          records.sb3[measure])


def ladder_figure(records: TrustRecords, measure: str = "train"):
    """Each recorded rung's mean score with its 95 % interval, SB3's level and band, and the paper's 59 %."""
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    names = [r.name for r in tp.LADDER]
    for i, name in enumerate(names):
        r = records.rungs[name]
        if r is None:
            continue
        x = r[measure]
        low, high = mean_ci(x)
        ax.errorbar([i], [x.mean()], yerr=[[x.mean() - low], [high - x.mean()]], fmt="o", color="C0", capsize=4)
    if records.sb3 is not None:
        s = records.sb3[measure]
        low, high = mean_ci(s)
        ax.axhspan(low, high, color="C1", alpha=0.2)
        ax.axhline(s.mean(), color="C1", label=f"SB3's DQN ({len(s)} runs)")
    ax.axhline(PAPER_LEVEL, color="k", ls="--", label="the paper's best, 59 %")
    ax.set_xticks(range(len(names)), [f"{i}: {n}" for i, n in enumerate(names)], rotation=15)
    ax.set_ylabel(f"{measure} score, % (last 10 episodes)")
    ax.set_title(f"The ladder in {tp.WORLD}, replay {LONG_REPLAY:,} ({get_protocol(tp.PROFILE).runs} runs a rung; "
                 f"mean and 95 % interval)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def _memory_text(variant: str, out: Path | None) -> str:
    """The replay capacity (transitions) of the best setting's Table I record under ``variant``, as the prose writes
    it ("100,000", "1500"): read from the record's stored spec, or from the spec planned for it where it is missing."""
    planned = registered_spec(BEST, tp.TABLE_I_PROFILE, tp.WORLD, tp.SEED, variant)
    try:
        replay = load_records(planned, out=out).spec.dqn.replay_capacity
    except RecordError:
        replay = planned.dqn.replay_capacity
    return f"{replay:,}" if replay >= 10_000 else str(replay)


def rival_lines(out: Path | None = None) -> list[str]:
    """The rival explanation's reading (modes a, d, e, f of the score reading, ``score_reading_rival.json``) at each
    memory of :data:`~famula_lib.experiments.registry.trust_plan.RIVAL_VARIANTS` that has one: the explanation the
    records support, and the modes' means."""
    lines = []
    for variant in tp.RIVAL_VARIANTS:
        data = load_reading(BEST, tp.TABLE_I_PROFILE, tp.WORLD, out, variant, rival=True)
        memory = _memory_text(variant, out)
        if data is None:
            lines.append(f"- replay {memory}: pending (`python -m famula_lib.experiments.studies.score_reading "
                         f"--variant {variant} --rival ...` on the retrained networks).")
            continue
        scores = {m: np.asarray(v, float) for m, v in data["scores"].items()}
        reading = rival_reading(scores)
        means = ", ".join(f"({m}) {scores[m].mean():.1f} %" for m in ("a", "d", "e", "f"))
        shares = "; ".join(f"{m} keeps {reading['shares'][m][0]:.2f} [{reading['shares'][m][1]:.2f}, "
                           f"{reading['shares'][m][2]:.2f}] of the gain: {reading['verdicts'][m]}"
                           for m in reading["shares"])
        lines.append(f"- replay {memory} ({len(scores['a'])} networks, runs {data['run_ids'][0]}-"
                     f"{data['run_ids'][-1]}, at {data['git_commit']}): {reading['explanation']}. {means}"
                     + (f"; {shares}." if shares else "."))
    return lines


def trust_markdown(out: Path | None = None, last: int = 10, figure_links: bool = True,
                   records: TrustRecords | None = None) -> list[str]:
    """The section: the answer, the figure, the ladder's table (both readings), what is pending (``records``: read
    from ``out`` unless given)."""
    records = records if records is not None else trust_records(out, last)
    lines = [f"{TRUST_HEADING} (issue \"trust\", pre-registered)", ""]
    answer = trust_answer(records)
    lines += [answer if answer else "Not answered yet: its records are still running.", ""]
    if records.missing:
        lines += [f"Pending: {', '.join(records.missing)} (`python -m famula_lib plan trust` lists the runs).", ""]
    if figure_links and any(r is not None for r in records.rungs.values()):
        lines += [f"![the ladder](figures/{TRUST_FIGURE})", ""]
    def level(r: dict | None, m: str) -> str:
        if r is None:
            return "-"
        low, high = mean_ci(r[m])
        return f"{r[m].mean():.1f} [{low:.1f}, {high:.1f}]"

    last = len(tp.LADDER) - 1
    rows = [[f"{i}: {rung.name}" + (" (the paper's best configuration)" if i == last else ""), rung.change,
             rung.source, *(level(records.rungs[rung.name], m) for m in ("train", "greedy"))]
            for i, rung in enumerate(tp.LADDER)]
    if records.sb3 is not None:
        rows.append(["SB3", "Stable-Baselines3's DQN as our baseline configures it", "-",
                     *(level(records.sb3, m) for m in ("train", "greedy"))])
    lines += [markdown_table(["rung", "what it changes from the one before", "whose choice", "train, % [95 % CI]",
                              "greedy, % [95 % CI]"], rows), ""]
    lines += [("The rival explanation of the score reading (frozen, the best networks lose most of their training "
               "score): (a) as in training, (d) learning off, (e) learning on with the episode withheld from the "
               "replay, (f) learning off with update-sized noise on the weights (pre-registered rule: "
               "`trust_rules.rival_reading`):"), "", *rival_lines(out), ""]
    protocol = get_protocol(tp.PROFILE)
    lines += [(f"Protocol: `{tp.WORLD}`, replay {LONG_REPLAY:,}, seed {tp.SEED}, {protocol.runs} runs x {protocol.episodes} "
               f"episodes a rung; rungs 4 and 5 are Table I's runs 0-9; SB3 on seeds 500-509. Rules: "
               f"`famula_lib/experiments/reading/trust_rules.py`, committed before the records "
               f"(`docs/preregistration.md`)."), ""]
    return lines
