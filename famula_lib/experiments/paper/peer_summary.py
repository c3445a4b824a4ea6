"""What runs beside Table I, in the reproducibility summary's words: the trusted DQN (Stable-Baselines3) against our
closest setting and the random policy, at the paper's replay and at 100,000, and the search over the learner's open
choices; each sentence computed from the records, *pending* where a record is not there.
"""

from __future__ import annotations

from pathlib import Path

from famula_lib.experiments.paper.paper_scale_report import SB3_REPLAY, long_memory_peer
from famula_lib.experiments.reading.relative import peer_reading
from famula_lib.experiments.reading.tables import MEASURES, compare, measure_scores, run_scores
from famula_lib.experiments.registry.settings import get_setting
from famula_lib.experiments.runs.records import RecordError, load_records
from famula_lib.experiments.studies import paper_scale as ps
from famula_lib.experiments.studies.optuna_search import load_summary
from famula_lib.experiments.studies.sb3_baseline import load_sb3_records

__all__ = ["beside_table_i_summary"]


def _long_memory_peer(world: str, out: Path | None, last: int) -> str:
    """The peer with the same memory as Table I at the paper's scale
    (:func:`~famula_lib.experiments.paper.paper_scale_report.long_memory_peer`), in the summary's words; empty where
    its records are missing or ``world`` is not the paper-scale world."""
    found = long_memory_peer(out, last) if world == ps.WORLD else None
    if found is None or found["ours"] is None:
        return ""
    _, sentence = peer_reading(found["peer"], found["ours"], found["random"],
                               f"With the same memory as Table I at replay {SB3_REPLAY:,} (a deviation from the paper's 1500), SB3's DQN",
                               "our epsilon-greedy setting there")
    return " " + sentence


def beside_table_i_summary(world: str, profile: str = "full", seed: int = 0, last: int = 10,
                           out: Path | None = None) -> str:
    """The reproducibility summary's sentences on what runs beside Table I in ``world``, from their records: the
    trusted DQN (SB3) against our closest setting (epsilon-greedy) and the random policy, and the search's best trial
    and most important open choice. Each says *pending* where its record is not there."""
    def ours(name):
        try:
            return load_records(get_setting(name, world), profile, out, seed=seed, world=world)
        except RecordError:
            return None

    found, eps, rnd = load_sb3_records(world, out), ours("epsilon_greedy"), ours("random")
    if found is None:
        text = ("A trusted DQN (Stable-Baselines3) on the same environment is pending "
                "(`python -m famula_lib.experiments.studies.sb3_baseline`).")
    else:
        arrays, meta = found
        sb3 = {"train": run_scores(arrays["scores"], last), "greedy": arrays["greedy"][:, -last:].mean(axis=1)}
        text = (f"A trusted DQN, Stable-Baselines3 {meta['sb3']}'s DQN (epsilon-greedy, the eq. 4 target, no L1 or input "
                f"normalisation; {meta['runs']} runs x {meta['episodes']} episodes on seeds of its own), ends at "
                f"{sb3['train'].mean():.1f} % in training and {sb3['greedy'].mean():.1f} % greedily in `{world}`")
        both = eps is not None and rnd is not None  # then peer_reading's sentence gives the train comparisons
        if eps is not None:
            e = {m: run_scores(measure_scores(eps, m), last) for m in MEASURES}
            train = "" if both else f"train: {compare(sb3['train'], e['train']).text(1)}; "
            text += (f"; our epsilon-greedy setting, the closest it can express, {e['train'].mean():.1f} % and "
                     f"{e['greedy'].mean():.1f} % (SB3 minus ours, {train}greedy: "
                     f"{compare(sb3['greedy'], e['greedy']).text(1)})")
        if rnd is not None:
            r = run_scores(measure_scores(rnd, "train"), last)
            text += f"; the random policy {r.mean():.1f} %"
            if not both:
                text += f" (SB3 minus random, train: {compare(sb3['train'], r).text(1)})"
        text += "."
        if both:
            _, sentence = peer_reading(sb3["train"], e["train"], r, "With the paper's replay of 1500, SB3's DQN",
                                       "ours")
            text += " " + sentence
        text += _long_memory_peer(world, out, last)
        text += (" What the peer's rows show is only this; they do not say whether what SB3 cannot express (Double "
                 "DQN, Boltzmann, L1, the input normalisation, its gradient clipping) or our code accounts for a "
                 "difference.")
    summary = load_summary(world, out)
    if summary is None:
        return text + (" The search over the learner's open choices (Optuna) is pending "
                       "(`python -m famula_lib.experiments.studies.optuna_search`).")
    n = summary["states"].get("complete", 0) + summary["states"].get("pruned", 0)
    text += f" The search over the learner's open choices (Optuna, {n} trials on seeds of its own)"
    best = summary.get("best")
    if best is not None:
        text += (f" found at best {best['value']:.1f} % (train reading, its own shorter protocol: "
                 f"{summary['runs']} runs x {summary['episodes']} episodes) with train frequency "
                 f"{best['params'].get('train_frequency')}")
    if summary.get("importances"):
        top = max(summary["importances"], key=summary["importances"].get)
        text += f"; the open choice that mattered most: {top} (PED-ANOVA {summary['importances'][top]:.2f})"
    return text + ". Table I does not use its choice (Table I began first)."
