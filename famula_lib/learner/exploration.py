"""Action selection of Section V-B: epsilon-greedy (eq. 9) and Boltzmann (eq. 10), with their annealing schedules.

Both strategies are written as a *distribution* over actions, ``pi_t(a | s)``, from which one action is drawn by
inverse-CDF sampling with one uniform number per run. So every strategy returns the probabilities it sampled from
(useful for notebooks and tests) and the same uniform stream drives either strategy.

* **Epsilon-greedy** (eq. 9): the greedy action ``argmax_a Q(s, a)`` with probability 1 - eps, a uniformly random
  action with probability eps; as a distribution ``pi(a) = eps / A + (1 - eps) [a = a_max]``. "The exploration factor
  eps is initially set to 1 and linearly decays to 0.01 within the first 10 episodes of training."
* **Boltzmann** (eq. 10): as printed, eq. 10 divides ``exp(Q - Q_max)`` by T, which would cancel between numerator and
  denominator and leave T without effect; the text ("with temperatures close to zero, this exploration scheme behaves
  like Equation 9") requires T inside the exponent, so we read it as
  ``pi(a) = softmax((Q(s, a) - Q(s, a_max)) / T)``. Subtracting Q_max does not change the softmax; it keeps the
  exponentials <= 1 (no overflow at small T). T is annealed linearly over the first 10 episodes from ``T0`` to
  ``T_end``; the paper gives no temperatures, so both are named choices of :class:`~famula_lib.learner.agent.DQNConfig`.
  T = 0 is the greedy policy.
* Ties in ``argmax`` go to the lowest action index (``torch.argmax``).

:func:`q_entropy` is eq. 11, the entropy of ``softmax(Q)`` (no temperature), the paper's diagnostic of how little the
Q-values of a state differ (Section V-C).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = [
    "EXPLORATIONS",
    "Exploration",
    "boltzmann_probs",
    "epsilon_greedy_probs",
    "greedy_probs",
    "linear_anneal",
    "q_entropy",
    "sample_actions",
]

EXPLORATIONS: tuple[str, ...] = ("boltzmann", "epsilon_greedy")


def linear_anneal(progress: float, start: float, end: float, duration: float) -> float:
    """``start`` at progress 0, ``end`` from progress ``duration`` on, linear in between.

    ``progress`` is training time in episodes (fractional: episode k, step t of T is ``k + t / T``).
    """
    if not math.isfinite(progress) or progress < 0:
        raise ValueError(f"progress (episodes of training so far) must be a finite number >= 0, got {progress!r}")
    if duration <= 0:
        return float(end)
    frac = min(progress / duration, 1.0)
    return float(start + (end - start) * frac)


def greedy_probs(q: Tensor) -> Tensor:
    """One-hot on ``argmax_a Q`` (eq. 9); ``q``: ``(..., A)``."""
    return torch.nn.functional.one_hot(q.argmax(dim=-1), q.shape[-1]).to(q.dtype)


def epsilon_greedy_probs(q: Tensor, epsilon: float | Tensor) -> Tensor:
    """``eps / A + (1 - eps) [a = argmax Q]`` for Q-values ``(..., A)``."""
    eps = torch.as_tensor(epsilon, dtype=q.dtype)
    if torch.any(eps < 0) or torch.any(eps > 1):
        raise ValueError(f"epsilon must lie in [0, 1], got {epsilon!r}")
    if eps.dim() > 0:
        eps = eps.reshape(eps.shape + (1,) * (q.dim() - eps.dim()))
    return eps / q.shape[-1] + (1 - eps) * greedy_probs(q)


def boltzmann_probs(q: Tensor, temperature: float) -> Tensor:
    """Eq. 10 read as ``softmax((Q - Q_max) / T)`` over the last axis; T = 0 gives the greedy distribution."""
    t = float(temperature)
    if not (t >= 0 and math.isfinite(t)):
        raise ValueError(f"the Boltzmann temperature must be a finite number >= 0, got {temperature!r}")
    if t == 0:
        return greedy_probs(q)
    z = (q - q.amax(dim=-1, keepdim=True)) / t
    return torch.softmax(z, dim=-1)


def sample_actions(probs: Tensor, uniforms: Tensor) -> Tensor:
    """Inverse-CDF draw: for each row of ``probs`` ``(R, A)`` and uniform ``u`` in [0, 1), the first action whose
    cumulative probability exceeds ``u`` (times the row's total, which absorbs float round-off). Returns ``(R,)``."""
    cdf = torch.cumsum(probs, dim=-1)
    target = uniforms.to(cdf.dtype) * cdf[..., -1]
    a = (cdf <= target[..., None]).sum(dim=-1)
    return a.clamp_(max=probs.shape[-1] - 1)


def q_entropy(q: Tensor) -> Tensor:
    """Eq. 11: ``H = -sum_a p(a) log p(a)`` with ``p = softmax(Q)``, in nats, over the last axis.

    0 when one action's value dominates; ``log A`` (1.79 for 6 actions) when all Q-values are equal.
    """
    logp = torch.log_softmax(q, dim=-1)
    return -(logp.exp() * logp).sum(dim=-1)


class Exploration:
    """A strategy and its linear schedule: ``probs(q, progress)``.

    Args:
        name: ``"boltzmann"`` or ``"epsilon_greedy"``.
        start, end: epsilon (or T) at progress 0 and after ``anneal_episodes``.
        anneal_episodes: episodes over which the parameter decays linearly (the paper: 10).
    """

    def __init__(self, name: str, start: float, end: float, anneal_episodes: float) -> None:
        if name not in EXPLORATIONS:
            raise ValueError(f"unknown exploration {name!r}; valid: {EXPLORATIONS}")
        if anneal_episodes < 0:
            raise ValueError(f"anneal_episodes must be >= 0, got {anneal_episodes!r}")
        if name == "epsilon_greedy" and not (0 <= start <= 1 and 0 <= end <= 1):
            raise ValueError(f"epsilon must lie in [0, 1], got start={start!r}, end={end!r}")
        if name == "boltzmann" and not (start >= 0 and end >= 0):
            raise ValueError(f"Boltzmann temperatures must be >= 0, got start={start!r}, end={end!r}")
        self.name, self.start, self.end, self.anneal_episodes = name, float(start), float(end), float(anneal_episodes)

    @classmethod
    def of(cls, config) -> Exploration:
        """The strategy and schedule that a :class:`~famula_lib.learner.config.DQNConfig` names."""
        greedy = config.exploration == "epsilon_greedy"
        return cls(config.exploration, config.epsilon_start if greedy else config.temperature_start,
                   config.epsilon_end if greedy else config.temperature_end, config.anneal_episodes)

    def parameter(self, progress: float) -> float:
        """Epsilon or temperature at ``progress`` episodes of training."""
        return linear_anneal(progress, self.start, self.end, self.anneal_episodes)

    def probs(self, q: Tensor, progress: float) -> Tensor:
        """The action distribution ``(..., A)`` for Q-values ``(..., A)`` at ``progress`` episodes."""
        p = self.parameter(progress)
        if self.name == "epsilon_greedy":
            return epsilon_greedy_probs(q, p)
        return boltzmann_probs(q, p)

    def __repr__(self) -> str:
        return f"Exploration({self.name!r}, {self.start} -> {self.end} over {self.anneal_episodes} episodes)"
