"""C2 and C3 measured on networks that learn (issue "robust", item 4; pre-registered in
:data:`famula_lib.experiments.registry.multiverse_plan.C2_C3_RUNS`).

Notebook 03's model study measured C2 (ELU instead of ReLU: "up to 1/4" of a ReLU network's units become constantly
negative) and C3 (Double DQN limits the overestimation of action values) in the first world, where nothing learned.
Here the same measurements of :mod:`famula_lib.experiments.studies.q_network_study` read the kept final networks of
three sweeps of the best setting in ``drive_50mN`` with replay 100,000 (profile ``multiverse``, seed 200) that
differ in one choice each: the best setting itself (ELU, eq. 5), its ReLU twin ``c2_relu`` and its eq. 4 twin
``c3_dqn``. The twins share the best setting's seeds, so run r of each starts from the same first episode (and,
for ``c3_dqn``, the same initial weights).

Per run, from each sweep's final checkpoint (weights, running statistics and the replay's last 100,000 states):

* **C2**: the fraction of the 5 x 96 hidden units that never activate on the replay's states, after training (the
  running statistics, as when acting) and for the same run's *initial* network (rebuilt from the run's seeds, the
  states normalised by their own statistics, as notebook 03 does for an untrained network). One difference from
  notebook 03: the initial network is read on the final replay's states, not on the first episode's;
* **C3**: the mean over the replay's states of max_a Q (train) and the greedy policy's Q(s_t, a_t) minus the
  discounted return it then observed, over one evaluation episode from a start no training episode used (greedy).

The summary has notebook 03's keys, so :func:`famula_lib.experiments.reading.claims.q_network_verdicts` reads it by
the same rules; :func:`~famula_lib.experiments.reading.multiverse_rules.quarter_verdict` reads C2's "up to 1/4".
It is written to ``results/drive_50mN/multiverse/learning_networks.json``::

    python -m famula_lib.experiments.studies.learning_networks --checkpoint-dir build/checkpoints
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.reading.claims import q_network_verdicts
from famula_lib.experiments.reading.multiverse_rules import QUARTER_BAND, quarter_verdict
from famula_lib.experiments.reading.tables import markdown_table
from famula_lib.experiments.registry import multiverse_plan as mp
from famula_lib.experiments.registry.settings import BEST, LONG_REPLAY, get_protocol
from famula_lib.experiments.runs.records import RESULTS_DIR, RecordError, load_records
from famula_lib.experiments.runs.sweep_tasks import Task
from famula_lib.experiments.runs.training_path import code_version, temporary_path
from famula_lib.experiments.studies.q_network_study import dead_fractions_by_layer, greedy_value_drift, visited_states
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig

__all__ = ["READING_FILE", "TWINS", "WORLD", "learning_networks_lines", "learning_networks_summary", "load_reading",
           "reading_path",
           "restore_agents", "write_reading"]

WORLD = mp.TABLE_POINTS[1].world  # drive_50mN, the table point at replay 100,000
TWINS: dict[str, str] = {"elu": "replay100k", "relu": "c2_relu", "dqn": "c3_dqn"}
"""Which sweep of the best setting gives which network: ``elu`` (the best setting, also eq. 5's ``double``)."""
READING_FILE = "learning_networks.json"


def reading_path(out: Path | None = None, profile: str = mp.PROFILE) -> Path:
    """``results/drive_50mN/<profile>/learning_networks.json``."""
    return (out or RESULTS_DIR) / WORLD / profile / READING_FILE


def _task(variant: str, profile: str, out: Path | None, checkpoint_dir: Path | None) -> Task:
    runs = get_protocol(profile).runs
    return Task(BEST, WORLD, profile, mp.SEED, tuple(range(runs)), variant, None if out is None else str(out),
                None if checkpoint_dir is None else str(checkpoint_dir), True)


def restore_agents(variant: str, checkpoint_dir: Path | None = None, out: Path | None = None,
                   profile: str = mp.PROFILE) -> tuple[DoubleDQN, DoubleDQN]:
    """The ``(initial, final)`` agents of the sweep ``variant`` of the best setting: the final one from the finished
    chunk's kept checkpoint (``<checkpoint_dir>/multiverse/drive_50mN/chunks/<setting>__seed200__runs_000-009.final.pt``),
    the initial one rebuilt from the same seeds (the agent's constructor draws the initial weights from them).
    A missing checkpoint names the sweep that makes it."""
    path = _task(variant, profile, out, checkpoint_dir).final_checkpoint()
    if not path.exists():
        raise FileNotFoundError(f"{path} is not there: run `python -m famula_lib sweep --profile {profile} --world "
                                f"{WORLD} --setting {BEST} --variant {variant} --seed {mp.SEED} --compile` first")
    state = torch.load(path, weights_only=False)["trainer"]["agent"]
    config = DQNConfig(**{**state["config"], "adam_betas": tuple(state["config"]["adam_betas"])})
    initial, final = (DoubleDQN(config, state["n_runs"], state["obs_dim"], state["n_actions"], seeds=state["seeds"])
                      for _ in range(2))
    final.load_state_dict(state)
    return initial, final


def _dead(initial: DoubleDQN, final: DoubleDQN) -> tuple[np.ndarray, np.ndarray]:
    states = visited_states(final)
    return (dead_fractions_by_layer(initial.online, states, mode="batch").mean(axis=1),
            dead_fractions_by_layer(final.online, states, mode="running").mean(axis=1))


@torch.no_grad()
def _mean_max_q(agent: DoubleDQN) -> np.ndarray:
    return agent.online(visited_states(agent), mode="running").amax(dim=-1).mean(dim=1).numpy().astype(np.float64)


def learning_networks_summary(checkpoint_dir: Path | None = None, out: Path | None = None,
                              profile: str = mp.PROFILE) -> dict:
    """C2 and C3 on the three sweeps' final networks, in notebook 03's keys (``dead_fraction_<relu|elu>[_runs|_max|
    _init|_init_runs]``, ``mean_max_q_<double|dqn>[_runs]``, ``q_minus_return_<double|dqn>[_runs|_median]``), their
    verdicts by notebook 03's rules (``verdict_c2``, ``verdict_c3``, ``verdict_c3_greedy``), C2's "up to 1/4"
    (``verdict_c2_quarter``) and each sweep's score (the records' train reading, last 10 episodes)."""
    protocol = get_protocol(profile)
    agents = {name: restore_agents(variant, checkpoint_dir, out, profile) for name, variant in TWINS.items()}
    summary: dict = {"world": WORLD, "profile": profile, "seed": mp.SEED, "runs": protocol.runs,
                     "twins": dict(TWINS), "code": code_version(), "eval_steps": protocol.steps_per_episode}
    for name in ("relu", "elu"):
        init, final = _dead(*agents[name])
        summary.update({f"dead_fraction_{name}": float(final.mean()), f"dead_fraction_{name}_runs": final.tolist(),
                        f"dead_fraction_{name}_max": float(final.max()),
                        f"dead_fraction_{name}_init": float(init.mean()), f"dead_fraction_{name}_init_runs": init.tolist()})
    for name, twin in (("double", "elu"), ("dqn", "dqn")):
        final, setting = agents[twin][1], _task(TWINS[twin], profile, out, checkpoint_dir).resolve()
        records = load_records(setting, profile, out, mp.SEED, world=WORLD)
        summary[f"train_score_{name}"] = float(records.arrays["scores"][:, -10:].mean())
        max_q = _mean_max_q(final)
        drift = greedy_value_drift(final, protocol.steps_per_episode, seed=mp.SEED,
                                   env_kwargs=setting.env_kwargs(WORLD, protocol.steps_per_episode)).drift()
        summary.update({f"mean_max_q_{name}": float(max_q.mean()), f"mean_max_q_{name}_runs": max_q.tolist(),
                        f"q_minus_return_{name}": float(drift.mean()), f"q_minus_return_{name}_runs": drift.tolist(),
                        f"q_minus_return_{name}_median": float(np.median(drift))})
    verdicts = q_network_verdicts(summary)
    summary.update({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in verdicts.items()})
    summary["verdict_c2_quarter"] = quarter_verdict(np.asarray(summary["dead_fraction_relu_runs"]))
    return summary


def write_reading(summary: dict, out: Path | None = None) -> Path:
    """Write the summary to :func:`reading_path` of its profile (atomically)."""
    path = reading_path(out, summary["profile"])
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path)
    tmp.write_text(json.dumps(summary, indent=1, default=float) + "\n")
    tmp.replace(path)
    return path


def load_reading(out: Path | None = None, profile: str = mp.PROFILE) -> dict | None:
    """The committed reading, or ``None`` while it is not there; a corrupt file is a :class:`RecordError`."""
    path = reading_path(out, profile)
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise RecordError(f"{path} is not valid JSON ({exc}); delete it and measure again") from exc


def learning_networks_lines(out: Path | None = None, profile: str = mp.PROFILE) -> list[str]:
    """C2 and C3 on networks that learn (the twins of :data:`~famula_lib.experiments.registry.multiverse_plan.
    C2_C3_RUNS`), read by notebook 03's rules from ``learning_networks.json``; pending while it is not there."""
    reading = load_reading(out, profile)
    twins = ", ".join(f"`{v}`" for v in mp.C2_C3_RUNS)
    if reading is None:
        return [(f"C2 and C3 on networks that learn (the paper's best configuration in `{WORLD}`, replay {LONG_REPLAY:,}, and its twins "
                 f"{twins}): pending (the three sweeps of `python -m famula_lib plan multiverse`, then `python -m "
                 f"famula_lib.experiments.studies.learning_networks`).")]
    rows = [["C2 (change of never-active units from initialisation, ReLU vs ELU)", reading["verdict_c2_evidence"],
             reading["verdict_c2"]],
            ["C2's \"up to 1/4\" (the largest ReLU run's never-active fraction)",
             f"{reading['dead_fraction_relu_max']:.3f} (band {QUARTER_BAND[0]:.3f}-{QUARTER_BAND[1]:.3f})",
             reading["verdict_c2_quarter"]],
            ["C3, train (replay states)", reading["verdict_c3_evidence"], reading["verdict_c3"]],
            ["C3, greedy (rollouts)", reading["verdict_c3_greedy_evidence"], reading["verdict_c3_greedy"]]]
    return [(f"C2 and C3 on networks that learn: the paper's best configuration in `{WORLD}` at replay {LONG_REPLAY:,} (train "
             f"{reading['train_score_double']:.1f} %) and its twins {twins} (eq. 4: train "
             f"{reading['train_score_dqn']:.1f} %), {reading['runs']} runs each, seed {reading['seed']}, their "
             f"final networks measured as notebook 03 measures (at {reading['code']}); notebook 03's rules:"), "",
            markdown_table(["claim", "measured", "verdict"], rows)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.experiments.studies.learning_networks",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkpoint-dir", type=Path, default=None,
                        help="where the three sweeps kept their final checkpoints (default: build/checkpoints)")
    parser.add_argument("--out", type=Path, default=None, help="the results folder (default: results/)")
    parser.add_argument("--profile", default=mp.PROFILE, help=f"the sweeps' profile (default: {mp.PROFILE})")
    parser.add_argument("--if-missing", action="store_true",
                        help="keep a reading that is already there (a clone has the committed reading, not the "
                             "networks it was read from)")
    args = parser.parse_args(argv)
    if args.if_missing and reading_path(args.out, args.profile).exists():
        print(f"{reading_path(args.out, args.profile)}: kept (--if-missing)")
        return 0
    path = write_reading(learning_networks_summary(args.checkpoint_dir, args.out, args.profile), args.out)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
