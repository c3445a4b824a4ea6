"""The trained agents a sweep kept: the best and the median run's networks of a setting, exported to ``agents.pt``,
and loaded back to act greedily.

A sweep (:mod:`famula_lib.experiments.runs.sweep_tasks`) keeps each finished chunk's last checkpoint beside its
checkpoints (``<chunk>.final.pt`` in ``build/``, not committed). :func:`export_agents` picks, by the committed records,
the **best** and the **median** run of a setting (mean training score of the last ``last`` episodes) and writes just
their online networks, with the running normalisation statistics, to ``<setting folder>/agents.pt`` (about 0.3 MB,
committed). :class:`TrainedAgent` loads one of them back; playing it is
:mod:`famula_lib.experiments.studies.trained_agent`'s (which has the command line).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from famula_lib.experiments.registry.settings import get_setting
from famula_lib.experiments.runs.records import RecordError, load_records, setting_dir
from famula_lib.experiments.runs.sweep_tasks import chunk_checkpoint_dir
from famula_lib.experiments.runs.training_path import temporary_path
from famula_lib.learner.network import StackedQNetwork

__all__ = ["ROLES", "TrainedAgent", "agents_path", "export_agents", "final_checkpoints", "load_committed_agent",
           "pick_runs"]

ROLES = ("best", "median")


def pick_runs(scores: np.ndarray, last: int = 10) -> dict[str, int]:
    """Row indices of the best run and of the median run (the lower median for an even count) by the mean of each
    run's last ``last`` episode scores. ``scores``: (runs, episodes)."""
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or scores.shape[0] < 1 or scores.shape[1] < 1:
        raise ValueError(f"scores must have shape (runs >= 1, episodes >= 1), got {scores.shape}")
    if not 1 <= last <= scores.shape[1]:
        raise ValueError(f"last must lie in 1..{scores.shape[1]}, got {last}")
    final = scores[:, -last:].mean(axis=1)
    order = np.argsort(final, kind="stable")
    return {"best": int(order[-1]), "median": int(order[(len(order) - 1) // 2])}


def agents_path(setting: str, profile: str, world: str, out: Path | None = None) -> Path:
    return setting_dir(get_setting(setting, world), profile, out, world) / "agents.pt"


def final_checkpoints(setting: str, profile: str, world: str, seed: int = 0,
                      checkpoint_dir: Path | None = None) -> list[Path]:
    """The kept final checkpoints (``<chunk>.final.pt``) of a setting's sweep chunks."""
    suffix = f"__seed{seed}" if seed else ""
    return sorted(chunk_checkpoint_dir(profile, world, checkpoint_dir).glob(f"{setting}{suffix}__runs_*.final.pt"))


def export_agents(setting: str, profile: str, world: str, seed: int = 0, last: int = 10,
                  checkpoint_dir: Path | None = None, out: Path | None = None) -> Path:
    """Write the best and the median run's trained networks of a finished setting to its ``agents.pt``. The runs are
    picked from the committed records; the networks come from the sweep's kept final checkpoints, whose identity
    (fingerprint, world, protocol, seed) must be the records'. Returns the path written."""
    records = load_records(setting, profile, out, seed=seed, world=world)
    picks = pick_runs(records.scores, last)
    run_ids = list(range(records.scores.shape[0]))
    found: dict[int, dict] = {}
    config = None
    for path in final_checkpoints(setting, profile, world, seed, checkpoint_dir):
        state = torch.load(path, weights_only=False)
        ident = state["identity"]
        for key in ("fingerprint", "world", "seed", "runs", "episodes", "steps_per_episode"):
            if key in ident and key in records.meta and ident[key] != records.meta[key]:
                raise RecordError(f"{path} was written for {key} = {ident[key]!r}, the records say {records.meta[key]!r}")
        agent = state["trainer"]["agent"]
        config = agent["config"]
        online = agent["online"]
        for i, run in enumerate(state["trainer"]["run_ids"]):
            found[int(run)] = {k: (v[i].clone() if v.dim() else v.clone()) for k, v in online.items()}
        obs_dim, n_actions = int(agent["obs_dim"]), int(agent["n_actions"])
    missing = [run_ids[r] for r in picks.values() if run_ids[r] not in found]
    if missing:
        raise RecordError(f"no kept final checkpoint holds run(s) {missing} of {setting!r} ({world}, {profile}): "
                          f"train it with `python -m famula_lib sweep` (which keeps them) and export again")
    final = records.scores[:, -last:].mean(axis=1)
    payload = {
        "setting": setting, "profile": profile, "world": world, "seed": seed,
        "fingerprint": records.meta.get("fingerprint"), "git_commit": records.meta.get("git_commit"),
        "config": config, "obs_dim": obs_dim, "n_actions": n_actions, "last": last,
        "runs": {role: {"run": run_ids[r], "train_score_last": float(final[r]),
                        "greedy_score_last": (float(records.arrays["greedy_scores"][r, -last:].mean())
                                              if "greedy_scores" in records.arrays else None),
                        "online": found[run_ids[r]]}
                 for role, r in picks.items()},
    }
    path = agents_path(setting, profile, world, out)
    tmp = temporary_path(path)
    torch.save(payload, tmp)
    tmp.replace(path)
    return path


@dataclass
class TrainedAgent:
    """One run's trained online network (Fig. 3), acting greedily with its running normalisation statistics."""

    setting: str
    world: str
    role: str
    run: int
    train_score_last: float
    greedy_score_last: float | None
    network: object  # a StackedQNetwork of one net
    config: dict | None = None  # the DQNConfig it was trained with (as a dict), what playing with learning on needs

    @classmethod
    def load(cls, path: Path, role: str = "best") -> TrainedAgent:
        if role not in ROLES:
            raise ValueError(f"role must be one of {', '.join(ROLES)}, got {role!r}")
        payload = torch.load(Path(path), weights_only=False)
        c, entry = payload["config"], payload["runs"][role]
        net = StackedQNetwork(1, payload["obs_dim"], n_actions=payload["n_actions"], hidden=c["hidden"],
                              layers=c["layers"], activation=c["activation"], bn_eps=c["bn_eps"],
                              bn_momentum=c["bn_momentum"],
                              normalise_inputs=c.get("input_normalisation", "batch") == "batch")
        net.load_state_dict({k: (v[None] if v.dim() else v) for k, v in entry["online"].items()})
        net.eval()
        return cls(payload["setting"], payload["world"], role, entry["run"], entry["train_score_last"],
                   entry["greedy_score_last"], net, dict(c))

    def act(self, obs: np.ndarray) -> int:
        """The greedy action for one observation ``(obs_dim,)``."""
        with torch.no_grad():
            q = self.network(torch.as_tensor(np.asarray(obs, dtype=np.float32))[None, None, :], mode="running")
        return int(q[0, 0].argmax())

def load_committed_agent(world: str = "drive_50mN", settings: tuple[str, ...] = ("goal_tutoring_penalty", "goal"),
                         role: str = "best", profile: str = "full", out: Path | None = None) -> TrainedAgent:
    """The ``role`` run of the first of ``settings`` whose trained agents are committed in ``world``
    (``results/<world>/<profile>/<setting>/agents.pt``). The default prefers the paper's best setting (all three
    rewards, Boltzmann, L1) in the chosen world. A world with none exported is a :class:`FileNotFoundError` that
    names the command that exports them."""
    for setting in settings:
        path = agents_path(setting, profile, world, out)
        if path.exists():
            return TrainedAgent.load(path, role)
    raise FileNotFoundError(f"no trained agents of {', '.join(settings)} are exported in {world} (profile {profile}): "
                            f"`python -m famula_lib.experiments.studies.trained_agent export --world {world} --profile "
                            f"{profile} --setting {settings[0]}` after its sweep")
