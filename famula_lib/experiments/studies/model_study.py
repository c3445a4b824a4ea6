"""Measurements behind notebook 02 (Section III, the model): returns (eq. 1), rollouts with reward events,
Q-values and the policies of eq. 9 and eq. 10, and the studies' sizes by profile (also notebook 03's)."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from famula_lib.experiments.registry.worlds import clock_env_factory
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.exploration import boltzmann_probs, epsilon_greedy_probs, q_entropy
from famula_lib.learner.streams import run_seed
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.env import NOTHING, ClockTableEnv, episode_score
from famula_lib.world.recording import ClockRecorder

__all__ = ["EVENT_NAMES", "MODEL_SIZES", "Q_NETWORK_SIZES", "ModelStudySize", "QNetworkStudySize", "Rollout", "brief_training_reading", "constant_policy", "discounted_return", "discounted_returns", "idle_policy", "model_study_size", "policy_probabilities", "printed_boltzmann_probs", "q_network_study_size", "q_values_along", "record_rollout", "reward_event_counts", "train_briefly", "untrained_agent", "value_horizon"]


EVENT_NAMES: tuple[str, ...] = ("goal", "tutoring", "boundary_penalty", "stall_penalty")
"""The reward terms an environment step reports in ``info`` (see :mod:`famula_lib.world.rewards`)."""


# --------------------------------------------------------------------------------------------------- sizes
@dataclass(frozen=True)
class ModelStudySize:
    """Sizes of notebook 02: the recorded episode, the brief training, and the phases of the reward rollout."""

    episode_steps: int  # the scripted episode whose returns and Q-values are shown
    train_episodes: int  # the "briefly trained" network: episodes of one run
    train_steps: int  # steps per training episode
    phase_steps: tuple[int, int, int, int]  # scripted, random, push into the wall, idle


@dataclass(frozen=True)
class QNetworkStudySize:
    """Sizes of notebook 03: R runs x episodes x steps for each trained agent (ELU, ReLU, ELU with eq. 4), and the
    greedy evaluation steps over which Q-values are compared with observed returns."""

    runs: int
    episodes: int
    steps_per_episode: int
    eval_steps: int


MODEL_SIZES: dict[str, ModelStudySize] = {
    "smoke": ModelStudySize(episode_steps=100, train_episodes=1, train_steps=150, phase_steps=(40, 40, 30, 30)),
    "quick": ModelStudySize(episode_steps=1500, train_episodes=2, train_steps=1500, phase_steps=(300, 300, 100, 100)),
    "teach": ModelStudySize(episode_steps=1500, train_episodes=2, train_steps=1500, phase_steps=(300, 300, 100, 100)),
    "full": ModelStudySize(episode_steps=1500, train_episodes=5, train_steps=1500, phase_steps=(300, 300, 100, 100)),
}

Q_NETWORK_SIZES: dict[str, QNetworkStudySize] = {
    "smoke": QNetworkStudySize(runs=2, episodes=2, steps_per_episode=150, eval_steps=50),
    "quick": QNetworkStudySize(runs=4, episodes=5, steps_per_episode=1500, eval_steps=500),
    # teach spends its minutes on the reference run and notebooks 05-07: the study at smoke's size, the full one read
    "teach": QNetworkStudySize(runs=2, episodes=2, steps_per_episode=150, eval_steps=50),
    # ~3 x 60 s of training on one CPU core (one update every 4 steps): 10 runs x 20 episodes, the paper's 25 x 100
    # scaled by 2/5 x 1/5
    "full": QNetworkStudySize(runs=10, episodes=20, steps_per_episode=1500, eval_steps=1500),
}


def _size(table: Mapping[str, Any], profile: str, what: str):
    try:
        return table[profile]
    except KeyError:
        raise ValueError(f"unknown profile {profile!r} for {what}; valid profiles are {sorted(table)}") from None


def model_study_size(profile: str) -> ModelStudySize:
    """Notebook 02's sizes under ``profile`` (smoke, quick, teach or full)."""
    return _size(MODEL_SIZES, profile, "notebook 02")


def q_network_study_size(profile: str) -> QNetworkStudySize:
    """Notebook 03's sizes under ``profile`` (smoke, quick, teach or full)."""
    return _size(Q_NETWORK_SIZES, profile, "notebook 03")


# --------------------------------------------------------------------------------------------------- eq. 1
def _check_gamma(gamma: float) -> float:
    g = float(gamma)
    if not 0.0 <= g <= 1.0:
        raise ValueError(f"the discount gamma must lie in [0, 1], got {gamma!r}")
    return g


def _rewards_1d(rewards) -> np.ndarray:
    r = np.asarray(rewards, dtype=np.float64)
    if r.ndim != 1:
        raise ValueError(f"rewards must be a 1-d sequence, got shape {r.shape}")
    return r


def discounted_return(rewards: Sequence[float] | np.ndarray, gamma: float) -> float:
    """Eq. 1: ``R = sum_t gamma^t r_t`` of one episode's rewards (t from 0)."""
    r, g = _rewards_1d(rewards), _check_gamma(gamma)
    return float(np.sum(r * g ** np.arange(r.size)))


def discounted_returns(rewards: Sequence[float] | np.ndarray, gamma: float) -> np.ndarray:
    """The return from each step on, ``G_t = sum_{k >= t} gamma^(k - t) r_k`` (so ``G_0`` is eq. 1), by the
    recursion ``G_t = r_t + gamma G_{t+1}`` backwards from the episode's end (where the sum is truncated)."""
    r, g = _rewards_1d(rewards), _check_gamma(gamma)
    out = np.empty_like(r)
    acc = 0.0
    for t in range(r.size - 1, -1, -1):
        acc = r[t] + g * acc
        out[t] = acc
    return out


def value_horizon(gamma: float, tolerance: float = 1e-3) -> int:
    """Steps after which the discount ``gamma^k`` falls below ``tolerance``: a return observed for this many more steps
    than it is used differs from the infinite one by less than ``tolerance * max|r| / (1 - gamma)``."""
    g = _check_gamma(gamma)
    if not 0 < tolerance < 1:
        raise ValueError(f"tolerance must lie in (0, 1), got {tolerance!r}")
    if g == 0:
        return 1
    if g == 1:
        raise ValueError("gamma = 1 has no finite horizon")
    return math.ceil(math.log(tolerance) / math.log(g))


# --------------------------------------------------------------------------------------------------- rollouts
def idle_policy(env: ClockTableEnv, obs: np.ndarray) -> int:
    """The sixth action, "nothing", always: the fingertip coasts to rest and stalls."""
    return NOTHING


def constant_policy(action: int) -> Callable[[ClockTableEnv, np.ndarray], int]:
    """A policy that always takes ``action`` (e.g. 0: push along +x, into the right-hand boundary)."""
    if not isinstance(action, (int, np.integer)) or not 0 <= action <= NOTHING:
        raise ValueError(f"action must be an integer in 0..{NOTHING}, got {action!r}")

    def policy(env: ClockTableEnv, obs: np.ndarray) -> int:
        return int(action)

    return policy


@dataclass
class Rollout:
    """One recorded episode: ``states[t]`` is the state acted in at step t, ``next_states[t]`` the one it led to."""

    states: np.ndarray  # (T, obs_dim) float32
    actions: np.ndarray  # (T,) int64
    rewards: np.ndarray  # (T,) float64
    next_states: np.ndarray  # (T, obs_dim) float32
    events: dict[str, np.ndarray]  # EVENT_NAMES and "moving" -> (T,) bool
    phases: list[tuple[str, int, int]] = field(default_factory=list)  # (label, first step, end step)

    def __len__(self) -> int:
        return int(self.actions.size)

    @property
    def score(self) -> float:
        """The paper's score of the rollout: % of its steps in which a hand moved."""
        return episode_score(self.events["moving"])

    def phase_of(self) -> np.ndarray:
        """The phase label of every step ``(T,)``."""
        labels = np.empty(len(self), dtype=object)
        for label, a, b in self.phases:
            labels[a:b] = label
        return labels


def record_rollout(
    env: ClockTableEnv,
    phases: Sequence[tuple[str, Callable[[ClockTableEnv, np.ndarray], int], int]],
    seed: int = 0,
    options: dict | None = None,
) -> Rollout:
    """Reset ``env`` once (``seed``, ``options``) and play each phase ``(label, policy, steps)`` in turn, with
    ``policy(env, obs) -> action``; the phases' steps must fit in one episode (``env.max_steps``)."""
    total = sum(int(n) for _, _, n in phases)
    if total < 1:
        raise ValueError("the phases must have at least one step in all")
    if any(int(n) < 0 for _, _, n in phases):
        raise ValueError("a phase cannot have a negative number of steps")
    if total > env.max_steps:
        raise ValueError(f"the phases take {total} steps, more than the episode's {env.max_steps}")
    obs, _ = env.reset(seed=seed, options=options)
    dim = obs.shape[0]
    states = np.empty((total, dim), dtype=np.float32)
    next_states = np.empty((total, dim), dtype=np.float32)
    actions = np.empty(total, dtype=np.int64)
    rewards = np.empty(total, dtype=np.float64)
    events = {name: np.zeros(total, dtype=bool) for name in (*EVENT_NAMES, "moving")}
    spans = []
    t = 0
    for label, policy, n in phases:
        start = t
        for _ in range(int(n)):
            a = int(policy(env, obs))
            states[t], actions[t] = obs, a
            obs, r, _, _, info = env.step(a)
            next_states[t], rewards[t] = obs, r
            for name, flags in events.items():
                flags[t] = bool(info.get(name, False))
            t += 1
        spans.append((str(label), start, t))
    return Rollout(states, actions, rewards, next_states, events, spans)


def reward_event_counts(rollout: Rollout) -> dict[str, dict[str, int]]:
    """How often each reward term fired in each phase: ``{phase: {term: count}}`` (plus ``"moving"``)."""
    out = {}
    for label, a, b in rollout.phases:
        out[label] = {name: int(flags[a:b].sum()) for name, flags in rollout.events.items()}
    return out


# --------------------------------------------------------------------------------------------------- Q and policies
def train_briefly(config: DQNConfig, runs: int, episodes: int, steps: int, seed: int = 0,
                  env_kwargs: dict | None = None) -> LockstepTrainer:
    """Train ``runs`` runs for ``episodes`` episodes of ``steps`` steps; returns the trainer (``.agent``, ``.records``)."""
    trainer = LockstepTrainer(config, n_runs=runs, seed=seed, steps_per_episode=steps,
                              env_factory=clock_env_factory(None, steps, **(env_kwargs or {})), recorder=ClockRecorder())
    for _ in trainer.episodes(episodes):
        pass
    return trainer


def untrained_agent(config: DQNConfig, runs: int, obs_dim: int, seed: int = 0, n_actions: int = 6) -> DoubleDQN:
    """The agent that :func:`train_briefly` (with the same seed) starts from: the same initial weights."""
    return DoubleDQN(config, runs, obs_dim, n_actions, seeds=[run_seed(seed, r) for r in range(runs)])


def q_values_along(agent: DoubleDQN, states: np.ndarray, target: bool = False) -> np.ndarray:
    """Q-values ``(R, T, A)`` of every run's online (or target) network on states ``(T, obs_dim)`` shared by all runs
    (or ``(R, T, obs_dim)``), normalised with the running statistics, as when acting."""
    s = np.asarray(states, dtype=np.float32)
    if s.ndim == 2:
        s = np.repeat(s[None], agent.n_runs, axis=0)
    return agent.q_values(s, target=target)


def policy_probabilities(q: np.ndarray | torch.Tensor, epsilons: Sequence[float] = (),
                         temperatures: Sequence[float] = ()) -> dict[str, np.ndarray]:
    """The action distributions of eq. 9 (epsilon-greedy) and eq. 10 (Boltzmann, read as softmax((Q - Q_max) / T))
    for Q-values ``(..., A)``: ``{"epsilon = 0.1": probs, ..., "T = 1": probs, ...}``, each ``(..., A)``."""
    qt = torch.as_tensor(np.asarray(q, dtype=np.float64))
    out = {}
    for e in epsilons:
        out[f"epsilon = {e:g}"] = epsilon_greedy_probs(qt, float(e)).numpy()
    for t in temperatures:
        out[f"T = {t:g}"] = boltzmann_probs(qt, float(t)).numpy()
    return out


def printed_boltzmann_probs(q: np.ndarray, temperature: float) -> np.ndarray:
    """Eq. 10 exactly as printed: ``(e^(Q - Q_max) / T) / sum_a (e^(Q - Q_max) / T)``. T divides numerator and
    denominator alike and cancels: the result is ``softmax(Q)`` for every T > 0 (see :func:`policy_probabilities`)."""
    t = float(temperature)
    if not t > 0:
        raise ValueError(f"the printed formula needs T > 0, got {temperature!r}")
    q = np.asarray(q, dtype=np.float64)
    num = np.exp(q - q.max(axis=-1, keepdims=True)) / t
    return num / num.sum(axis=-1, keepdims=True)


def brief_training_reading(scores: Sequence[float], q_untrained: np.ndarray, q_trained: np.ndarray) -> str:
    """What notebook 02's briefly trained network shows, in two sentences from its numbers: how its training score
    went over its few episodes (``scores``, %), and what the training changed in its Q-values (``(T, 6)`` each, on
    the same states): their level and spread across actions, and how far softmax(Q) (eq. 11) is from uniform."""
    s = [float(x) for x in scores]
    first, last = s[0], s[-1]
    trend = (f"fell from {first:.1f} % in its first episode to {last:.1f} % in its last" if last < first else
             f"went from {first:.1f} % in its first episode to {last:.1f} % in its last")
    verdict = ("these episodes did not teach it to keep a hand moving" if last <= first else
               "it kept a hand moving more often as it trained")
    uniform = math.log(q_trained.shape[-1])
    ent = {k: float(q_entropy(torch.from_numpy(np.ascontiguousarray(q))).mean())
           for k, q in (("untrained", q_untrained), ("trained", q_trained))}
    spread = {k: float((q.max(axis=1) - q.min(axis=1)).mean())
              for k, q in (("untrained", q_untrained), ("trained", q_trained))}
    flat = ent["trained"] > 0.98 * uniform
    lead = ("What changed is the size of its values, not its choice" if flat else
            "Its values changed, and its choice with them")
    return (f"Its training score {trend}: {verdict}. {lead}: mean Q went from {float(q_untrained.mean()):.2f} to "
            f"{float(q_trained.mean()):.2f} and the spread across the six actions from {spread['untrained']:.2f} to "
            f"{spread['trained']:.2f}, while softmax(Q) "
            + (f"stayed nearly uniform ({ent['trained']:.3f} nats against the uniform {uniform:.3f}), so a Boltzmann "
               f"policy at T = 1 on these values still picks almost at random." if flat else
               f"moved away from uniform ({ent['trained']:.3f} nats against {uniform:.3f}): the network now prefers "
               f"some actions."))
