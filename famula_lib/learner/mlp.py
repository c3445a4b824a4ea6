"""Fig. 3's network as functions of stacked tensors: the input normalisation, the activations (ELU, eq. 6; ReLU,
eq. 7), the forward pass of R networks at once (batched matmuls), the training pass with dropout, and its backward
pass written by hand (checked against autograd in tests/test_network.py). :mod:`famula_lib.learner.network` holds
the weights; the batched learner's kernel uses these functions directly.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import torch
from torch import Tensor

from famula_lib.checks import check_int

__all__ = [
    "ACTIVATIONS", "BN_EPS", "BN_MOMENTUM", "NORMALISATIONS", "activate", "activation_grad", "check_activation",
    "check_architecture", "elu", "fold_running_statistics", "mlp_backward", "mlp_forward", "mlp_train_forward",
    "normalise", "parameter_count",
]

ACTIVATIONS: tuple[str, ...] = ("elu", "relu")
NORMALISATIONS: tuple[str, ...] = ("batch", "running")
BN_EPS = 1e-3  # Keras' BatchNormalization epsilon (see the module docstring)
BN_MOMENTUM = 0.01  # weight of a new batch in the running statistics (Keras momentum 0.99)


def normalise(x: Tensor, mean: Tensor, var: Tensor, eps: float) -> Tensor:
    """The input normalisation of Fig. 3, the one formula every path uses: ``(x - mean) / sqrt(var + eps)``, with a
    batch's own (biased) statistics in training and the running statistics when acting or computing targets."""
    return (x - mean) * torch.rsqrt(var + eps)


def fold_running_statistics(run_mean: Tensor, run_var: Tensor, mean: Tensor, var: Tensor, batch: int,
                            momentum: float | Tensor) -> None:
    """Fold one training batch's biased statistics into the running ones, in place: an exponential moving average of
    the mean and of the *unbiased* variance, weight ``momentum`` on the new batch (1 for the first batch, which then
    replaces the initial statistics)."""
    unbiased = var * (batch / (batch - 1))
    run_mean.copy_(run_mean * (1 - momentum) + mean * momentum)
    run_var.copy_(run_var * (1 - momentum) + unbiased * momentum)


def parameter_count(obs_dim: int, n_actions: int = 6, hidden: int = 96, layers: int = 5) -> int:
    """Weights and biases of one network of Fig. 3: 38,886 for 10 inputs, 5 x 96 hidden units and 6 actions."""
    sizes = [obs_dim] + [hidden] * layers + [n_actions]
    return sum(i * o + o for i, o in itertools.pairwise(sizes))


def elu(x: Tensor) -> Tensor:
    """ELU of eq. 6 with alpha = 1, ``x if x > 0 else exp(x) - 1``.

    Written as ``exp(min(x, 0)) - 1 + max(x, 0)`` rather than ``torch.nn.functional.elu`` or ``torch.where``: on this
    CPU build torch's ELU goes through a scalar ``expm1`` (~8x slower than the vectorised ``exp``) and ``where`` through
    a slow path. For x > 0 the result is exactly x; for x near 0 from below, ``exp(x) - 1`` loses relative (not
    absolute, ~1e-7) precision, which does not matter here. Its derivative is 1 for x > 0 and exp(x) = 1 + elu(x)
    otherwise, i.e. ``min(1 + elu(x), 1)`` (:func:`activation_grad`).
    """
    return torch.exp(torch.clamp(x, max=0.0)) - 1.0 + torch.clamp(x, min=0.0)


def activation_grad(h: Tensor, activation: str) -> Tensor:
    """The activation's derivative, written in terms of its *output* h: ELU ``min(1 + h, 1)``, ReLU ``[h > 0]``."""
    if activation == "elu":
        return torch.clamp(h + 1.0, max=1.0)
    return (h > 0).to(h.dtype)


def check_activation(activation: str) -> None:
    if activation not in ACTIVATIONS:
        raise ValueError(f"unknown activation {activation!r}; valid: {ACTIVATIONS}")


def check_architecture(obs_dim: int, n_actions: int, hidden: int, layers: int) -> None:
    for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions), ("hidden", hidden), ("layers", layers)):
        check_int(value, f"{name}", 1)


def activate(z: Tensor, activation: str) -> Tensor:
    return elu(z) if activation == "elu" else torch.relu(z)


# ------------------------------------------------------------------------------------------- the maths, by hand
# The training update does not use autograd: for this small MLP the whole hand-written update (below, and the agent's
# step function) runs about twice as fast on the CPU as the same update through autograd, and it compiles into one
# graph with ``torch.compile``. Tests check it against autograd.
def mlp_forward(weights: Sequence[Tensor], biases: Sequence[Tensor], x: Tensor, activation: str,
                pre: list[Tensor] | None = None, baddbmm: bool = False) -> Tensor:
    """Q-values ``(R, B, A)`` of already normalised inputs ``x`` ``(R, B, D)``; no dropout.

    ``pre``: a list that receives each hidden layer's pre-activations ``(R, B, hidden)``. ``baddbmm``: each layer as
    ``torch.baddbmm(b, h, w)`` (:class:`~famula_lib.learner.network.StackedQNetwork`'s form) instead of
    ``torch.bmm(h, w) + b`` (the agent's: acting and targets); the two round differently, and each path keeps the
    rounding its recorded results were computed with.
    """
    h = x
    last = len(weights) - 1
    for i, (w, b) in enumerate(zip(weights, biases)):
        h = torch.baddbmm(b, h, w) if baddbmm else torch.bmm(h, w) + b
        if i < last:
            if pre is not None:
                pre.append(h)
            h = activate(h, activation)
    return h


def mlp_train_forward(
    weights: Sequence[Tensor],
    biases: Sequence[Tensor],
    x: Tensor,
    activation: str,
    dropout_masks: Sequence[Tensor] | None = None,
    n_train: int | None = None,
) -> tuple[Tensor, list[Tensor], list[Tensor]]:
    """Forward pass that keeps what the backward pass needs.

    Returns ``q`` ``(R, B, A)``, ``inputs`` (the input of every layer: ``x`` and each hidden layer's masked output)
    and ``gates`` (per hidden layer, d(masked output)/d(pre-activation): the activation's derivative times the mask).

    ``n_train``: only the first ``n_train`` rows of ``x`` are trained on (``inputs``, ``gates`` and the dropout masks,
    ``(R, n_train, hidden)``, cover those rows); the other rows are merely evaluated, without dropout. The agent puts
    the replayed next states there (eq. 5's action selection by the online network), so both row sets share one pass
    over the weights -- on a CPU the weights' memory traffic costs as much as the arithmetic.
    """
    n_rows = x.shape[1]
    n_train = n_rows if n_train is None else n_train
    inputs = [x[:, :n_train]]
    gates = []
    h = x
    last = len(weights) - 1
    for i, (w, b) in enumerate(zip(weights, biases)):
        z = torch.bmm(h, w) + b  # not baddbmm: under torch.compile the bias add fuses into the activation
        if i == last:
            return z, inputs, gates
        h = activate(z, activation)
        h_train = h[:, :n_train]
        d = activation_grad(h_train, activation)
        if dropout_masks is not None:
            h_train = h_train * dropout_masks[i]
            d = d * dropout_masks[i]
            h = h_train if n_train == n_rows else torch.cat([h_train, h[:, n_train:]], dim=1)
        inputs.append(h_train)
        gates.append(d)
    raise AssertionError("unreachable")


def mlp_backward(
    weights: Sequence[Tensor], inputs: Sequence[Tensor], gates: Sequence[Tensor], grad_q: Tensor
) -> tuple[list[Tensor], list[Tensor]]:
    """Gradients of a loss w.r.t. every weight and bias, given dLoss/dQ ``grad_q`` ``(R, B, A)`` and what
    :func:`mlp_train_forward` kept. Returns ``(grad_weights, grad_biases)`` in the parameters' shapes."""
    n = len(weights)
    gw: list[Tensor] = [None] * n  # type: ignore[list-item]
    gb: list[Tensor] = [None] * n  # type: ignore[list-item]
    g = grad_q
    for i in range(n - 1, -1, -1):
        gw[i] = torch.bmm(inputs[i].transpose(1, 2), g)
        gb[i] = g.sum(dim=1, keepdim=True)
        if i > 0:
            g = torch.bmm(g, weights[i].transpose(1, 2)) * gates[i - 1]
    return gw, gb
