"""Measurements behind notebook 03 (Section IV, the Q-network): the layer table of Fig. 3, eq. 4 against eq. 5 on
the same batch, replay sampling, dead units of ReLU and ELU networks, greedy value drift, and their summary for the
results file (written and read by :mod:`famula_lib.experiments.runs.results_file`; its verdicts on C2 and C3 are
:func:`famula_lib.experiments.reading.claims.q_network_verdicts`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from famula_lib.experiments.reading.claims import q_network_verdicts
from famula_lib.experiments.registry.worlds import clock_env_factory
from famula_lib.experiments.studies.model_study import QNetworkStudySize, discounted_returns, value_horizon
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.losses import double_dqn_target, dqn_target
from famula_lib.learner.network import StackedQNetwork, parameter_count
from famula_lib.learner.streams import eval_seed
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.recording import ClockRecorder

__all__ = ["ProbedTraining", "TargetComparison", "ValueDrift", "dead_fractions_by_layer", "greedy_value_drift",
           "layer_table", "q_network_summary", "replay_sample_stats", "target_comparison", "train_probed", "visited_states"]

# --------------------------------------------------------------------------------------------------- Section IV
def layer_table(obs_dim: int = 10, n_actions: int = 6, hidden: int = 96, layers: int = 5,
                activation: str = "ELU") -> list[dict[str, Any]]:
    """Fig. 3 as rows ``{"layer", "inputs", "outputs", "activation", "parameters"}``: the input normalisation (no
    parameters), ``layers`` hidden layers and the linear output; the parameters add up to :func:`parameter_count`."""
    rows = [{"layer": "input normalisation", "inputs": obs_dim, "outputs": obs_dim,
             "activation": "(s - mean) / sqrt(var + eps)", "parameters": 0}]
    fan_in = obs_dim
    for i in range(layers):
        rows.append({"layer": f"hidden {i + 1}", "inputs": fan_in, "outputs": hidden, "activation": activation,
                     "parameters": fan_in * hidden + hidden})
        fan_in = hidden
    rows.append({"layer": "output", "inputs": fan_in, "outputs": n_actions, "activation": "linear",
                 "parameters": fan_in * n_actions + n_actions})
    assert sum(r["parameters"] for r in rows) == parameter_count(obs_dim, n_actions, hidden, layers)
    return rows


def _uniforms(agent: DoubleDQN, batch_size: int, seed: int) -> torch.Tensor:
    """Uniforms for a replay sample from a generator of our own, so the agent's own streams stay untouched."""
    rng = np.random.default_rng(seed)
    return torch.from_numpy(rng.random((agent.n_runs, batch_size)))


@dataclass
class TargetComparison:
    """Eq. 4 (plain DQN) and eq. 5 (Double DQN) targets ``(R, B)`` of the same replay batch."""

    rewards: np.ndarray
    dqn: np.ndarray  # r + gamma max_a Q(s', a; theta^-)
    double: np.ndarray  # r + gamma Q(s', argmax_a Q(s', a; theta); theta^-)
    same_action: np.ndarray  # (R, B) bool: the online and the target network pick the same next action

    @property
    def gap(self) -> np.ndarray:
        """``dqn - double`` ``(R, B)``; >= 0 always (a maximum is at least any one value), 0 where the networks agree."""
        return self.dqn - self.double

    def mean_gap(self) -> np.ndarray:
        """Per run, the mean over the batch of ``dqn - double`` ``(R,)``."""
        return self.gap.mean(axis=1)


@torch.no_grad()
def target_comparison(agent: DoubleDQN, batch_size: int = 32, seed: int = 0) -> TargetComparison:
    """Both targets on one replay batch per run (``batch_size`` transitions drawn uniformly with a generator seeded by
    ``seed``); next states are normalised with the running statistics, as in the agent's update."""
    batch = agent.replay.sample(_uniforms(agent, batch_size, seed))
    q2_target = agent.target(batch.next_states, mode="running")
    q2_online = agent.online(batch.next_states, mode="running")
    gamma = agent.config.gamma
    y4 = dqn_target(batch.rewards, q2_target, gamma, batch.terminated)
    y5 = double_dqn_target(batch.rewards, q2_online, q2_target, gamma, batch.terminated)
    same = q2_online.argmax(dim=-1) == q2_target.argmax(dim=-1)
    return TargetComparison(batch.rewards.numpy().astype(np.float64), y4.numpy().astype(np.float64),
                            y5.numpy().astype(np.float64), same.numpy())


def replay_sample_stats(agent: DoubleDQN, batch_size: int = 32, n_batches: int = 100, seed: int = 0) -> dict:
    """What uniform replay draws: the age (steps since stored; 0 = newest) of every sampled transition ``(R, n, B)``
    and the fraction of a batch's sorted ages that are successive time-steps ("mostly non-successive")."""
    replay = agent.replay
    if len(replay) == 0:
        raise ValueError("the replay buffer is empty")
    rng = np.random.default_rng(seed)
    u = rng.random((agent.n_runs, n_batches, batch_size))
    idx = replay.indices_np(u.reshape(agent.n_runs, -1)).reshape(u.shape)
    ages = (replay.position - 1 - idx) % replay.capacity  # slots are written in order, wrapping at capacity
    sorted_ages = np.sort(ages, axis=-1)
    successive = (np.diff(sorted_ages, axis=-1) == 1).mean()
    return {"ages": ages, "size": len(replay), "capacity": replay.capacity, "successive_fraction": float(successive)}


def visited_states(agent: DoubleDQN) -> torch.Tensor:
    """The states in each run's replay buffer ``(R, n, obs_dim)``: the last ``capacity`` states it acted in."""
    return agent.replay.states[:, : len(agent.replay)]


@torch.no_grad()
def dead_fractions_by_layer(network: StackedQNetwork, states: torch.Tensor, mode: str = "running") -> np.ndarray:
    """Per network and hidden layer, the fraction of units that never activate on ``states`` ``(R, B, obs_dim)``:
    pre-activation <= 0 for every state (output 0 and gradient 0 for ReLU; negative output, positive gradient for
    ELU). Returns ``(R, layers)``; layers have equal widths, so the row mean is the whole network's fraction, which
    :func:`famula_lib.learner.network.dead_unit_fraction` gives too.

    ``mode="running"`` normalises the states with the network's running statistics (as when acting); ``"batch"``
    with the states' own (for an untrained network, whose running statistics are still the identity).
    """
    s = torch.as_tensor(states, dtype=torch.float32)
    if s.dim() == 2:
        s = s.expand(network.n_nets, *s.shape)
    if s.shape[1] < 1:
        raise ValueError("need at least one state per network")
    _, pre = network.forward_with_hidden(s, mode=mode)
    return torch.stack([(z <= 0).all(dim=1).float().mean(dim=1) for z in pre], dim=1).numpy().astype(np.float64)


@dataclass
class ProbedTraining:
    """R runs trained with probes after every episode: dead hidden units, value estimates, both targets."""

    trainer: LockstepTrainer
    dead_init: np.ndarray  # (R, layers): the initial networks on the visited states of the first episode (batch mode)
    dead: np.ndarray  # (R, episodes, layers): after each episode, on the replay's states (running statistics)
    scores: np.ndarray  # (R, episodes): training scores
    mean_max_q: np.ndarray  # (R, episodes): mean over the replay's states of max_a Q(s, a; theta)
    targets: list[TargetComparison]  # per episode: eq. 4 and eq. 5 on one replay batch
    target_age: np.ndarray  # (episodes,): environment steps since the last target copy when the targets were taken

    @property
    def agent(self) -> DoubleDQN:
        return self.trainer.agent

    def final_dead(self) -> np.ndarray:
        """Whole-network fraction per run after the last episode ``(R,)``."""
        return self.dead[:, -1].mean(axis=1)

    def target_gaps(self) -> np.ndarray:
        """Mean eq. 4 - eq. 5 gap per run and episode ``(R, episodes)``."""
        return np.stack([t.mean_gap() for t in self.targets], axis=1)

    def stale(self) -> np.ndarray:
        """Indices of the episodes whose targets were taken with a target network older than 0 steps: right after a
        copy (episode ends that fall on a multiple of tau) the two networks are equal and the targets agree trivially."""
        return np.flatnonzero(self.target_age > 0)


def train_probed(config: DQNConfig, size: QNetworkStudySize, seed: int = 0, env_kwargs: dict | None = None,
                 batch_size: int | None = None) -> ProbedTraining:
    """Train ``size.runs`` runs in lock-step for ``size.episodes`` episodes and probe them after each: the hidden
    units that never activate on the replay's states (:func:`dead_fractions_by_layer`), the mean greedy value
    ``max_a Q`` over those states, and both targets on one replay batch of ``batch_size`` (default: the config's)
    transitions (:func:`target_comparison`, seeded by (seed, episode)).

    The runs' seeds derive from (seed, run) only, so agents of different configurations trained with the same seed
    start from the same initial weights (the architecture is the same) and the same first episode.
    """
    trainer = LockstepTrainer(config, n_runs=size.runs, seed=seed, steps_per_episode=size.steps_per_episode,
                              env_factory=clock_env_factory(None, size.steps_per_episode, **(env_kwargs or {})),
                              recorder=ClockRecorder())
    agent = trainer.agent
    init = StackedQNetwork(size.runs, agent.obs_dim, agent.n_actions, config.hidden, config.layers,
                           config.activation, bn_eps=config.bn_eps, bn_momentum=config.bn_momentum,
                           normalise_inputs=config.normalises_inputs)
    init.copy_from(agent.online)  # the initial weights, before any update
    batch = config.batch_size if batch_size is None else int(batch_size)
    dead, scores, max_q, targets, ages = [], [], [], [], []
    dead_init = None
    for record in trainer.episodes(size.episodes):
        states = visited_states(agent)
        if dead_init is None:
            dead_init = dead_fractions_by_layer(init, states, mode="batch")
        dead.append(dead_fractions_by_layer(agent.online, states, mode="running"))
        scores.append(record.scores)
        with torch.no_grad():
            max_q.append(agent.online(states, mode="running").amax(dim=-1).mean(dim=1).numpy().astype(np.float64))
        targets.append(target_comparison(agent, batch, seed=int(seed) * 100003 + record.episode))
        ages.append(agent.steps % config.tau)
    if dead_init is None:
        raise ValueError("train at least one episode")
    return ProbedTraining(trainer, dead_init, np.stack(dead, axis=1), np.stack(scores, axis=1),
                          np.stack(max_q, axis=1), targets, np.asarray(ages))


@dataclass
class ValueDrift:
    """The greedy policy's own value estimates against the discounted returns it then observed, ``(R, n)``."""

    q_taken: np.ndarray  # Q(s_t, a_t) of the online network, a_t = argmax_a Q(s_t, a)
    returns: np.ndarray  # G_t observed from step t on (over the first n steps of a longer rollout)
    scores: np.ndarray  # (R,) score of the greedy rollout (% of steps a hand moved), over all its steps

    def drift(self) -> np.ndarray:
        """Per run, the mean over steps of ``Q(s_t, a_t) - G_t`` ``(R,)``: > 0 is overestimation."""
        return (self.q_taken - self.returns).mean(axis=1)


@torch.no_grad()
def greedy_value_drift(agent: DoubleDQN, eval_steps: int, seed: int = 0, env_kwargs: dict | None = None,
                       tolerance: float = 1e-3, episode: int = 10**6) -> ValueDrift:
    """Play each run's greedy policy (eq. 9, no exploration, no learning) for ``eval_steps`` plus
    :func:`value_horizon` steps and compare Q(s_t, a_t) with the discounted return G_t over the first ``eval_steps``
    (the rest only completes those returns, to within ``tolerance * max|r| / (1 - gamma)``). Run r's environment is
    reset with ``eval_seed(seed, r, episode)``: a start no training episode used."""
    if eval_steps < 1:
        raise ValueError(f"eval_steps must be >= 1, got {eval_steps!r}")
    gamma = agent.config.gamma
    total = int(eval_steps) + value_horizon(gamma, tolerance)
    R = agent.n_runs
    make = clock_env_factory(None, total, **{**(env_kwargs or {}), "max_steps": total})
    envs = [make() for _ in range(R)]
    obs = np.stack([env.reset(seed=eval_seed(seed, r, episode))[0] for r, env in enumerate(envs)])
    q_taken = np.empty((R, total))
    rewards = np.empty((R, total))
    moving = np.zeros((R, total), dtype=bool)
    rows = np.arange(R)
    for t in range(total):
        q = agent.q_values(obs)
        a = q.argmax(axis=1)
        q_taken[:, t] = q[rows, a]
        for r, env in enumerate(envs):
            o, rew, _, _, info = env.step(int(a[r]))
            obs[r], rewards[r, t], moving[r, t] = o, rew, info["moving"]
    returns = np.stack([discounted_returns(rewards[r], gamma) for r in range(R)])
    n = int(eval_steps)
    return ValueDrift(q_taken[:, :n], returns[:, :n], 100.0 * moving.mean(axis=1))


# --------------------------------------------------------------------------------------------------- summary
def q_network_summary(profile: str, seed: int, size: QNetworkStudySize, relu: ProbedTraining, elu: ProbedTraining,
                      dqn: ProbedTraining, drift_double: ValueDrift, drift_dqn: ValueDrift,
                      code: str, world: str = "plausible") -> dict[str, Any]:
    """The numbers of notebook 03 for the report (claims C2 and C3), with what made them.

    * ``dead_fraction_<relu|elu>``: the fraction of the 5 x 96 hidden units that never activate on the replay's states
      after the last training episode, mean over runs; also each run's (``_runs``), the largest run's (``_max``), per
      layer, after every episode (``_by_episode``) and of the initial networks (``_init``, per run ``_init_runs``).
    * ``overestimation_dqn_minus_double``: eq. 4's target minus eq. 5's on one replay batch per run of the agent
      trained with eq. 5 (``elu``), averaged over runs, batch, and the probes whose target network was not fresh from a
      copy (``target_ages`` gives every probe's age; one probe with age 0 would add a trivial 0).
    * ``mean_max_q_<double|dqn>``: mean over the replay's states of max_a Q after the last episode, for the agents
      trained with eq. 5 and eq. 4; ``q_minus_return_<double|dqn>``: the greedy policy's Q(s_t, a_t) minus the
      discounted return it then observed.
    """
    out: dict[str, Any] = {
        "profile": profile, "world": world, "seed": seed, "runs": size.runs, "episodes": size.episodes,
        "steps_per_episode": size.steps_per_episode, "eval_steps": size.eval_steps, "code": code,
        "hidden_units": int(relu.dead.shape[2] * relu.agent.config.hidden),
        "gamma": relu.agent.config.gamma, "tau": elu.agent.config.tau,
        "target_batch_size": int(elu.targets[-1].dqn.shape[1]),
    }
    for name, study in (("relu", relu), ("elu", elu)):
        final = study.final_dead()
        out[f"dead_fraction_{name}"] = float(final.mean())
        out[f"dead_fraction_{name}_runs"] = final
        out[f"dead_fraction_{name}_max"] = float(final.max())
        out[f"dead_fraction_{name}_per_layer"] = study.dead[:, -1].mean(axis=0)
        out[f"dead_fraction_{name}_by_episode"] = study.dead.mean(axis=(0, 2))
        out[f"dead_fraction_{name}_init"] = float(study.dead_init.mean())
        out[f"dead_fraction_{name}_init_runs"] = study.dead_init.mean(axis=1)
        out[f"score_{name}_last_episode"] = float(study.scores[:, -1].mean())
    out["score_dqn_last_episode"] = float(dqn.scores[:, -1].mean())
    gaps = elu.target_gaps()  # (R, episodes)
    stale = elu.stale()
    used = gaps[:, stale] if stale.size else gaps
    out["overestimation_dqn_minus_double"] = float(used.mean())
    out["overestimation_dqn_minus_double_runs"] = used.mean(axis=1)
    out["overestimation_dqn_minus_double_by_episode"] = gaps.mean(axis=0)
    out["target_ages"] = elu.target_age
    out["target_same_action_fraction"] = float(np.mean([elu.targets[i].same_action.mean() for i in stale])
                                               if stale.size else elu.targets[-1].same_action.mean())
    for name, study in (("double", elu), ("dqn", dqn)):
        out[f"mean_max_q_{name}"] = float(study.mean_max_q[:, -1].mean())
        out[f"mean_max_q_{name}_runs"] = study.mean_max_q[:, -1]
        out[f"mean_max_q_{name}_by_episode"] = study.mean_max_q.mean(axis=0)
    for name, d in (("double", drift_double), ("dqn", drift_dqn)):
        per_run = d.drift()
        out[f"q_minus_return_{name}"] = float(per_run.mean())
        out[f"q_minus_return_{name}_runs"] = per_run
        out[f"mean_q_greedy_{name}"] = float(d.q_taken.mean())
        out[f"mean_return_greedy_{name}"] = float(d.returns.mean())
        out[f"greedy_score_{name}"] = float(d.scores.mean())
        out[f"q_minus_return_{name}_median"] = float(np.median(per_run))
    out.update(q_network_verdicts(out))
    return out
