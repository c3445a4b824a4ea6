"""The familiarised networks (issue "set the clock"): Table I's runs 8-24 of the paper's best configuration, trained
again with their final networks kept, checked bit for bit against the committed records (the check that they *are*
Table I's networks), exported with their normalisation statistics, and widened for a task with more inputs.

The retraining is the sweep's own task (:class:`~famula_lib.experiments.runs.sweep_tasks.Task`, chunks of runs 8-16
and 17-24 at replay 100,000; 8-24 at 1500), into a scratch results folder and a scratch checkpoint folder, never over
the committed records::

    python -m famula_lib.experiments.beyond.familiarised retrain --variant replay100k --runs 8 16 --into /tmp/retrain
    python -m famula_lib.experiments.beyond.familiarised export --variant replay100k --into /tmp/retrain

``export`` compares every record array of the retrained chunks with the committed record's rows of the same runs
(scores, greedy scores, returns, losses, entropies, visits) and refuses unless all are equal; it then writes
``networks.pt`` beside the committed record: per run the online network's weights, biases and running statistics
(about 0.16 MB a run), the config, and where they came from.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.registry.settings import BEST, variant_setting
from famula_lib.experiments.runs.records import RecordError, load_records, setting_dir
from famula_lib.experiments.runs.sweep_tasks import Task, run_task
from famula_lib.experiments.runs.training_path import code_version, temporary_path

__all__ = ["NETWORKS_FILE", "PROFILE", "RUN_IDS", "SEED", "WORLD", "check_retrained", "export_networks",
           "load_networks", "networks_path", "retrain", "widen"]

WORLD = "drive_50mN"
PROFILE = "full"  # Table I
SEED = 0
RUN_IDS = tuple(range(8, 25))  # the runs whose final networks the kept checkpoints can hold (0-7 were adopted)
CHUNKS: dict[str, tuple[tuple[int, ...], ...]] = {"replay100k": (tuple(range(8, 17)), tuple(range(17, 25))),
                                                  "faithful": (RUN_IDS,)}
"""The retraining's chunks per variant (a run's records do not depend on its batch)."""
NETWORKS_FILE = "networks.pt"


def _setting(variant: str):
    return variant_setting(BEST, variant, WORLD)


def networks_path(variant: str, out: Path | None = None) -> Path:
    """``results/drive_50mN/full/<best setting>[__variant]/networks.pt``."""
    return setting_dir(_setting(variant), PROFILE, out, WORLD) / NETWORKS_FILE


def _task(variant: str, run_ids: Sequence[int], into: Path):
    return Task(BEST, WORLD, PROFILE, SEED, tuple(run_ids), variant, str(into / "results"), str(into / "checkpoints"),
                True)


def retrain(variant: str, run_ids: Sequence[int], into: Path) -> dict:
    """Train the runs again as a sweep task of their own (compiled, as Table I), records under ``into/results``,
    the kept final network under ``into/checkpoints``. Resumable; a finished chunk is not trained again."""
    return run_task(_task(variant, run_ids, Path(into)))


def check_retrained(variant: str, into: Path, out: Path | None = None) -> dict:
    """Every record array of each retrained chunk against the committed record's rows of its runs. Returns
    ``{"equal": bool, "chunks": {chunk: {array: bool}}, "missing": [chunks not retrained]}``."""
    committed = load_records(_setting(variant), PROFILE, out, SEED, world=WORLD)
    report: dict = {"equal": True, "chunks": {}, "missing": []}
    for run_ids in CHUNKS[variant]:
        task = _task(variant, run_ids, Path(into))
        folder = task.folder()
        if not (folder / "meta.json").exists():
            report["missing"].append(task.chunk)
            report["equal"] = False
            continue
        with np.load(folder / "records.npz") as fresh:
            rows = np.asarray(run_ids)
            same = {k: bool(np.array_equal(fresh[k], committed.arrays[k][rows], equal_nan=True))
                    for k in fresh.files if k in committed.arrays}
        report["chunks"][task.chunk] = same
        report["equal"] &= bool(same) and all(same.values())
    return report


def export_networks(variant: str, into: Path, out: Path | None = None) -> Path:
    """Write ``networks.pt`` of the retrained runs, refused (:class:`RecordError`) unless :func:`check_retrained`
    finds every chunk retrained and equal to the committed record."""
    report = check_retrained(variant, into, out)
    if not report["equal"]:
        raise RecordError(f"the retrained runs are not Table I's: {report}")
    runs, config, sizes = {}, None, None
    for run_ids in CHUNKS[variant]:
        state = torch.load(_task(variant, run_ids, Path(into)).final_checkpoint(), weights_only=False)
        agent = state["trainer"]["agent"]
        config, sizes = agent["config"], (int(agent["obs_dim"]), int(agent["n_actions"]))
        for i, run in enumerate(state["trainer"]["run_ids"]):
            runs[int(run)] = {k: (v[i].clone() if v.dim() else v.clone()) for k, v in agent["online"].items()}
    committed = load_records(_setting(variant), PROFILE, out, SEED, world=WORLD)
    payload = {"setting": _setting(variant).name, "world": WORLD, "profile": PROFILE, "seed": SEED,
               "fingerprint": committed.meta.get("fingerprint"), "config": config, "obs_dim": sizes[0],
               "n_actions": sizes[1], "runs": runs,
               "retrained": {"git_commit": code_version(), "chunks": sorted(report["chunks"]),
                             "equal_to_committed_records": True}}
    path = networks_path(variant, out)
    tmp = temporary_path(path)
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


def load_networks(variant: str = "replay100k", out: Path | None = None) -> dict:
    """The committed ``networks.pt`` (see :func:`export_networks`); a missing file names the commands."""
    path = networks_path(variant, out)
    if not path.exists():
        raise FileNotFoundError(f"{path} is not there: retrain and export it (python -m "
                                f"famula_lib.experiments.beyond.familiarised --help)")
    return torch.load(path, weights_only=False)


def widen(online: dict, new_inputs: int) -> dict:
    """One run's online network (``weights.0`` ``(in, hidden)``, ``biases.*``, ``running_mean`` / ``running_var``
    ``(1, in)``, ...) with ``new_inputs`` more inputs after its own: their weights 0, their running mean 0 and
    variance 1, so that on any state the widened network's Q-values are the familiarised one's exactly (the new
    inputs add exact zeros)."""
    if new_inputs < 0:
        raise ValueError(f"new_inputs must be >= 0, got {new_inputs}")

    wide = {k: v.clone() for k, v in online.items()}
    w = online["weights.0"]
    wide["weights.0"] = torch.cat([w, torch.zeros(new_inputs, w.shape[1], dtype=w.dtype)], dim=0)
    for key, fill in (("running_mean", 0.0), ("running_var", 1.0)):
        v = online[key]
        wide[key] = torch.cat([v, torch.full((*v.shape[:-1], new_inputs), fill, dtype=v.dtype)], dim=-1)
    return wide


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.beyond.familiarised",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("command", choices=("retrain", "check", "export"))
    parser.add_argument("--variant", choices=sorted(CHUNKS), default="replay100k")
    parser.add_argument("--runs", type=int, nargs=2, metavar=("FIRST", "LAST"), help="retrain: the chunk's runs")
    parser.add_argument("--into", type=Path, required=True, help="the scratch folder of the retraining")
    args = parser.parse_args(argv)
    if args.command == "retrain":
        if args.runs is None or tuple(range(args.runs[0], args.runs[1] + 1)) not in CHUNKS[args.variant]:
            parser.error(f"--runs must be one of the chunks {CHUNKS[args.variant]}")
        print(retrain(args.variant, range(args.runs[0], args.runs[1] + 1), args.into))
        return 0
    if args.command == "check":
        report = check_retrained(args.variant, args.into)
        print(report)
        return 0 if report["equal"] else 1
    print(export_networks(args.variant, args.into))
    return 0


if __name__ == "__main__":
    sys.exit(main())
