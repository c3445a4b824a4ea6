"""The hyperparameter search: "Network topology and hyperparameters have been optimized separately by a combination
of manual optimization and randomized grid search" (Section V).

A randomized grid search over the learner's open choices, on the paper's best setting (all rewards, Boltzmann, L1),
with seeds disjoint from the evaluation seeds (:data:`SEARCH_SEED`; the experiments use seed 0), under the ``search``
profile. Each candidate is an ordinary setting run (resumable, records under ``results/search/``). The objective is
the mean training score over the candidate's runs and last 5 episodes. The world's physical constants are never
searched.

    python -m famula_lib.experiments.studies.search --candidates 12 --workers 2
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.registry.settings import BEST, Setting, get_setting
from famula_lib.experiments.runs.records import RESULTS_DIR, load_records, run_setting

__all__ = ["GRID", "SEARCH_SEED", "candidate_setting", "candidates", "run_search", "summarise"]

SEARCH_SEED = 1000  # disjoint from the evaluation seed 0: no run of the search is a run of Table I
PROFILE = "search"
GRID: dict[str, tuple] = {
    "gamma": (0.95, 0.99),
    "learning_rate": (3e-4, 1e-3),
    "tau": (500, 1000, 2000),
    "train_frequency": (2, 4),  # 1 (one update per step) does not fit the full protocol into the time budget
    "temperature_start": (0.3, 1.0, 3.0),
    "loss": ("huber", "mse"),
}


def candidates(n: int, seed: int = 0) -> list[dict]:
    """``n`` distinct points of :data:`GRID`, drawn uniformly without replacement (deterministic in ``seed``)."""
    names = list(GRID)
    points = [dict(zip(names, values)) for values in itertools.product(*GRID.values())]
    order = np.random.default_rng(seed).permutation(len(points))
    return [points[i] for i in order[:n]]


def candidate_setting(point: dict) -> Setting:
    name = "search_" + "_".join(f"{k}={point[k]}" for k in sorted(point))
    return get_setting(BEST).with_dqn(name=name, **point)


def run_search(n: int, workers: int = 1, out: Path | None = None, progress: bool = True) -> list[dict]:
    """Run (or load) ``n`` candidates; returns them sorted by objective, best first."""
    points = candidates(n)
    settings = [candidate_setting(p) for p in points]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            list(pool.map(_run_one, settings, [out] * len(settings), [progress] * len(settings),
                          range(len(settings))))
    else:
        for i, s in enumerate(settings):
            _run_one(s, out, progress, i)
    return summarise(points, out)


def _run_one(setting: Setting, out: Path | None, progress: bool, position: int) -> None:
    torch.set_num_threads(1)
    run_setting(setting, PROFILE, out=out, seed=SEARCH_SEED, progress=progress, position=position % 2)


def summarise(points: Sequence[dict], out: Path | None = None) -> list[dict]:
    rows = []
    for p in points:
        rec = load_records(candidate_setting(p), PROFILE, out, seed=SEARCH_SEED)
        train = rec.scores[:, -5:].mean()
        greedy = rec.greedy_scores[:, -5:].mean()
        rows.append({**p, "objective_train_score": float(train), "greedy_score": float(greedy),
                     "train_seconds": rec.meta.get("train_seconds")})
    rows.sort(key=lambda r: -r["objective_train_score"])
    folder = (out if out is not None else RESULTS_DIR) / PROFILE
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(rows, indent=1) + "\n")
    return rows


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.search", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--candidates", type=int, default=12)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    rows = run_search(args.candidates, args.workers, args.out)
    for r in rows:
        print(json.dumps(r))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
