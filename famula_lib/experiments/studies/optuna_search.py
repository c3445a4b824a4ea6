"""A search that can rank: Optuna over the learner's open choices in a world, instead of a hand-rolled grid.

The paper tuned its model "by a combination of manual optimization and randomized grid search" (Section V) and gives
few of the values it found. This search asks which of the learner's open choices matter in a world of the
learnability family, on the paper's best setting (all rewards, Boltzmann, L1), on seeds of its own
(:data:`SEARCH_SEED`, disjoint from Table I's 0-24 and the map's 100+):

- **sampler**: TPE (``optuna.samplers.TPESampler``, seeded), after ``n_startup`` random trials;
- **pruner**: median (``optuna.pruners.MedianPruner``) on the per-episode training score (mean over the trial's runs),
  after ``warmup`` episodes: a trial below the median of earlier trials at the same episode stops;
- **storage**: SQLite (``results/<world>/optuna/study.db``), so a killed search resumes where it stopped (a trial
  that was running is marked failed and a new one takes its place);
- **objective**: the mean training score of the trial's runs over its last 5 episodes.

The space: learning rate, gamma, tau, the temperature's start and end, train frequency 1/2/4, Huber or MSE. The
world's constants are never searched. The study's choice is **not** used by Table I in the chosen world, whose runs
began before this search (the rule: Table I uses a search's choice only if it was fixed before Table I ran).

    python -m famula_lib.experiments.studies.optuna_search --world drive_50mN --trials 24 --runs 2 --episodes 30
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from famula_lib.experiments.registry.settings import get_setting
from famula_lib.experiments.registry.worlds import get_world
from famula_lib.experiments.runs.training_path import code_version
from famula_lib.learner.training import LockstepTrainer
from famula_lib.paths import REPO_ROOT
from famula_lib.world.recording import ClockRecorder

__all__ = ["SEARCH_SEED", "SPACE", "by_category", "load_summary", "objective", "run_study", "sample_config", "study_summary",
           "summary_figure"]

SEARCH_SEED = 300
RESULTS_DIR = REPO_ROOT / "results"
SPACE = {  # name -> (kind, arguments); what sample_config draws
    "learning_rate": ("log", 1e-4, 3e-3),
    "gamma": ("float", 0.9, 0.995),
    "tau": ("categorical", (250, 500, 1000, 2000)),
    "temperature_start": ("log", 0.1, 3.0),
    "temperature_end": ("log", 1e-3, 0.1),
    "train_frequency": ("categorical", (1, 2, 4)),
    "loss": ("categorical", ("huber", "mse")),
}



def _optuna():
    """The optuna module, imported on first use: importing it imports ``tqdm.auto``, which writes a warning to stderr in
    a notebook kernel without ipywidgets; the reports that read a search's summary never need optuna itself."""
    import optuna  # lazy: optuna imports tqdm.auto, which warns on stderr in every notebook that reads a summary

    return optuna

def sample_config(trial) -> dict:
    """Draw the learner's open choices of :data:`SPACE` from an Optuna trial."""
    out = {}
    for name, (kind, *args) in SPACE.items():
        if kind == "log":
            out[name] = trial.suggest_float(name, args[0], args[1], log=True)
        elif kind == "float":
            out[name] = trial.suggest_float(name, args[0], args[1])
        else:
            out[name] = trial.suggest_categorical(name, list(args[0]))
    return out


def objective(trial, world: str, runs: int, episodes: int, steps: int, setting: str = "goal_tutoring_penalty",
              compile: bool = False) -> float:
    """Train ``runs`` runs of ``setting`` with the trial's choices for ``episodes`` episodes of ``steps`` steps,
    reporting the mean training score after each episode (the pruner's signal); returns the mean over the last 5."""
    changes = sample_config(trial)
    s = get_setting(setting, world).with_dqn(**changes)
    trainer = LockstepTrainer(s.config(), n_runs=runs, seed=SEARCH_SEED, steps_per_episode=steps, compile=compile,
                              env_factory=s.env_factory(world, steps), recorder=ClockRecorder())
    scores = []
    for e in range(episodes):
        scores.append(float(np.mean(trainer.run_episode().scores)))
        trial.report(scores[-1], e)
        if trial.should_prune():
            raise _optuna().TrialPruned()
    return float(np.mean(scores[-5:]))


def _study(world: str, storage: str, n_startup: int, warmup: int):
    return _optuna().create_study(
        study_name=f"famula-{world}", storage=storage, load_if_exists=True, direction="maximize",
        sampler=_optuna().samplers.TPESampler(seed=SEARCH_SEED, n_startup_trials=n_startup),
        pruner=_optuna().pruners.MedianPruner(n_startup_trials=n_startup, n_warmup_steps=warmup))


def study_dir(world: str, out: Path | None = None) -> Path:
    return (out if out is not None else RESULTS_DIR) / world / "optuna"


def load_summary(world: str, out: Path | None = None) -> dict | None:
    """The summary of the study in ``world`` (``summary.json`` under ``out``, default ``results/``: the committed
    one), or ``None`` where the study has not finished."""
    path = study_dir(world, out) / "summary.json"
    return json.loads(path.read_text()) if path.exists() else None


def run_study(world: str = "drive_50mN", trials: int = 24, runs: int = 2, episodes: int = 30, steps: int = 1500,
              n_startup: int = 6, warmup: int = 10, out: Path | None = None, compile: bool = False) -> dict:
    """Run (or continue) the study until it holds ``trials`` finished (complete or pruned) trials; write and return
    its summary (``summary.json`` beside the database)."""
    folder = study_dir(world, out)
    folder.mkdir(parents=True, exist_ok=True)
    storage = f"sqlite:///{folder / 'study.db'}"
    study = _study(world, storage, n_startup, warmup)
    done = {_optuna().trial.TrialState.COMPLETE, _optuna().trial.TrialState.PRUNED}
    for t in study.get_trials(deepcopy=False, states=(_optuna().trial.TrialState.RUNNING,)):
        study.tell(t.number, state=_optuna().trial.TrialState.FAIL)  # a trial killed with the search: not resumable
    start = time.perf_counter()
    while sum(t.state in done for t in study.get_trials(deepcopy=False)) < trials:
        study.optimize(lambda tr: objective(tr, world, runs, episodes, steps, compile=compile), n_trials=1)
    summary = study_summary(study, {"world": world, "runs": runs, "episodes": episodes, "steps": steps,
                                    "seed": SEARCH_SEED, "n_startup": n_startup, "warmup": warmup,
                                    "seconds_this_session": time.perf_counter() - start})
    (folder / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    return summary


def study_summary(study, protocol: dict) -> dict:
    """Trials by state, the best trial, every finished trial's parameters and value, and the parameter
    importances (Optuna's PED-ANOVA evaluator, which needs no scikit-learn, over complete trials; absent with fewer
    than 2)."""
    trials = study.get_trials(deepcopy=False)
    states = {s.name.lower(): sum(t.state == s for t in trials) for s in _optuna().trial.TrialState}
    complete = [t for t in trials if t.state == _optuna().trial.TrialState.COMPLETE]
    importances = None
    if len(complete) >= 2:
        importances = {k: float(v) for k, v in _optuna().importance.get_param_importances(
            study, evaluator=_optuna().importance.PedAnovaImportanceEvaluator()).items()}
    best = study.best_trial if complete else None
    return {
        **protocol, "git_commit": code_version(), "states": states,
        "best": None if best is None else {"number": best.number, "value": best.value, "params": best.params},
        "importances": importances,
        "trials": [{"number": t.number, "state": t.state.name.lower(), "value": t.value, "params": t.params,
                    "episodes": len(t.intermediate_values),
                    "seconds": None if t.duration is None else t.duration.total_seconds()} for t in trials],
    }


def by_category(summary: dict) -> dict[str, list[tuple[object, int, float]]]:
    """Per categorical choice of :data:`SPACE`: ``[(value, n, mean objective), ...]`` over the complete trials that
    drew it (values no complete trial drew are left out). A plain reading beside the importances: PED-ANOVA compares
    the best trials' distribution with all trials', so a value that TPE settled on early reads as unimportant even
    where the few trials away from it scored far lower."""
    done = [t for t in summary["trials"] if t["state"] == "complete"]
    out = {}
    for name, (kind, *args) in SPACE.items():
        if kind != "categorical":
            continue
        rows = []
        for value in args[0]:
            vals = [t["value"] for t in done if t["params"].get(name) == value]
            if vals:
                rows.append((value, len(vals), float(np.mean(vals))))
        out[name] = rows
    return out


def summary_figure(summary: dict):
    """Two panels: each finished trial's objective, coloured by its train frequency (pruned trials hollow, at the
    last score they reported, which Optuna keeps as their value), with the best so far; and the parameter
    importances."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 3.8), layout="constrained")
    colours = {f: f"C{i}" for i, f in enumerate(SPACE["train_frequency"][1])}
    best, xs, ys, labelled = -np.inf, [], [], set()
    for t in summary["trials"]:
        if t["state"] not in ("complete", "pruned") or t["value"] is None:
            continue
        freq = t["params"].get("train_frequency")
        label = None if freq in labelled else f"train frequency {freq}"
        labelled.add(freq)
        pruned = t["state"] == "pruned"
        ax.plot(t["number"], t["value"], "o", color=colours.get(freq, "k"), mfc="none" if pruned else None,
                label=label)
        if not pruned:
            best = max(best, t["value"])
            xs.append(t["number"])
            ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", color="0.5", alpha=0.6, label="best so far")
    n_pruned = sum(t["state"] == "pruned" for t in summary["trials"])
    ax.set(xlabel="trial", ylabel="training score, last 5 episodes (%)",
           title=f"{summary['world']}: {len(xs)} complete, {n_pruned} pruned (hollow) trials")
    if xs:
        ax.legend(loc="lower right", fontsize="small")
    imp = summary.get("importances") or {}
    bx.barh(list(imp)[::-1], list(imp.values())[::-1], color="C2")
    bx.set(xlabel="importance (PED-ANOVA)", title="which open choices matter (PED-ANOVA)")
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.optuna_search", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--world", default="drive_50mN")
    parser.add_argument("--trials", type=int, default=24)
    parser.add_argument("--runs", type=int, default=2)
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--steps", type=int, default=1500)
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args(argv)

    get_world(args.world)
    for name in ("trials", "runs", "episodes", "steps"):
        if getattr(args, name) < 1:
            parser.error(f"--{name} must be >= 1")
    summary = run_study(args.world, args.trials, args.runs, args.episodes, args.steps, compile=args.compile)
    print(json.dumps({k: summary[k] for k in ("states", "best", "importances")}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
