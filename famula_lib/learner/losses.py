"""The paper's equations of the learner as pure functions of tensors: the targets of eq. 4 (DQN) and eq. 5 (Double
DQN), the TD loss, and the L1 / L2 regularisers. The reference learner (:mod:`famula_lib.learner.reference`) uses all
of them through autograd; the batched one's update (:mod:`famula_lib.learner.kernel`) uses the targets and the TD loss,
and differentiates the TD loss and the regulariser by hand.
"""

from __future__ import annotations

import torch
from torch import Tensor

from famula_lib.learner.config import LOSSES, REGULARISATIONS
from famula_lib.learner.network import QNetwork, StackedQNetwork

__all__ = ["double_dqn_target", "dqn_target", "regularisation_penalty", "td_loss"]


def dqn_target(rewards: Tensor, next_q_target: Tensor, gamma: float, terminated: Tensor | None = None) -> Tensor:
    """Eq. 4: ``Y = r + gamma * max_a Q(s', a; theta^-)``; ``next_q_target`` ``(..., A)``, ``rewards`` ``(...)``."""
    bootstrap = next_q_target.amax(dim=-1)
    if terminated is not None:
        bootstrap = bootstrap * (1 - terminated)
    return rewards + gamma * bootstrap


def double_dqn_target(
    rewards: Tensor, next_q_online: Tensor, next_q_target: Tensor, gamma: float, terminated: Tensor | None = None
) -> Tensor:
    """Eq. 5: ``Y = r + gamma * Q(s', argmax_a Q(s', a; theta); theta^-)``: the online network's Q-values
    ``next_q_online`` select the next action, the target network's ``next_q_target`` evaluate it."""
    a_star = next_q_online.argmax(dim=-1, keepdim=True)
    bootstrap = next_q_target.gather(-1, a_star).squeeze(-1)
    if terminated is not None:
        bootstrap = bootstrap * (1 - terminated)
    return rewards + gamma * bootstrap


def td_loss(q_taken: Tensor, targets: Tensor, loss: str = "huber", delta: float = 1.0) -> Tensor:
    """Per-run loss ``(R,)``: the mean over the batch axis (last) of Huber(q - Y) or (q - Y)^2.

    Huber: ``0.5 e^2`` for ``|e| <= delta``, ``delta (|e| - 0.5 delta)`` beyond; MSE: ``e^2``.
    """
    if loss == "huber":
        return torch.nn.functional.huber_loss(q_taken, targets, reduction="none", delta=delta).mean(dim=-1)
    if loss == "mse":
        return ((q_taken - targets) ** 2).mean(dim=-1)
    raise ValueError(f"unknown loss {loss!r}; valid: {LOSSES}")


def regularisation_penalty(network: StackedQNetwork | QNetwork, kind: str, l1_lambda: float,
                           l2_lambda: float) -> Tensor:
    """Per-network penalty: ``l1_lambda * mean|theta|`` or ``l2_lambda * mean theta^2`` over all weights and biases of
    each network, ``(R,)`` for a :class:`StackedQNetwork` and 0-d for one :class:`QNetwork` (zeros for ``"none"`` and
    ``"dropout"``)."""
    if kind not in REGULARISATIONS:
        raise ValueError(f"unknown regularisation {kind!r}; valid: {REGULARISATIONS}")
    stacked = isinstance(network, StackedQNetwork)
    if kind not in ("l1", "l2"):
        return torch.zeros(network.n_nets) if stacked else torch.zeros(())
    lam = l1_lambda if kind == "l1" else l2_lambda
    terms = (p.abs() if kind == "l1" else p * p for p in network.parameters())
    return lam * sum(t.sum(dim=(1, 2)) if stacked else t.sum() for t in terms) / network.parameter_count()
