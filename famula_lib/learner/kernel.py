"""The batched learner's update made fast on a CPU: stacked Adam, the fused update step with its hand-written
backward pass (checked against autograd), the target network's cache, and the probes for torch.compile and the fused
Adam kernel.

One function of tensors (:func:`make_update_step`) does the whole update for all R runs -- forward passes with batched
matmuls, the backward pass written by hand (about twice as fast as autograd at these sizes, eager), the regulariser's
gradient, Adam and the running statistics -- and :class:`~famula_lib.learner.agent.DoubleDQN` with ``compile=True``
hands it to ``torch.compile``. The online network evaluates the replayed states and, in the same pass, the next states
whose action eq. 5 selects. The target network's values of every stored next state are kept (:class:`TargetCache`):
between two copies the target network is a fixed function, so each transition's target values are computed once (the
newest one's inside its first update, all of them again after a copy).

It computes the targets (eq. 5 or 4) and the TD loss with :mod:`famula_lib.learner.losses`, differentiates that loss
and the regulariser (:func:`~famula_lib.learner.losses.regularisation_penalty`) by hand, and steps with the formula of
``torch.optim.Adam``, for R networks at once; the reference learner (:mod:`famula_lib.learner.reference`) is the same
maths through autograd, and a test runs both from the same start and finds the same weights.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor

from famula_lib.learner.config import DQNConfig
from famula_lib.learner.losses import double_dqn_target, dqn_target, td_loss
from famula_lib.learner.mlp import (
    fold_running_statistics,
    mlp_backward,
    mlp_forward,
    mlp_train_forward,
    normalise,
)

__all__ = ["HAS_FUSED_ADAM", "StackedAdam", "TargetCache", "clip_grad_norms", "compile_available", "dropout_masks",
           "make_update_step", "running_q"]


class StackedAdam:
    """Adam's state for the stacked parameters: first and second moments and the step count.

    The update itself is :func:`_adam_`, the formula of ``torch.optim.Adam`` (tested against it), applied inside the
    fused update step so that the regulariser's gradient, the moments and the parameters are updated in one pass.
    Adam is elementwise, so on stacked parameters it is R independent Adams, given the *sum* of the R losses.
    """

    def __init__(self, params: list[Tensor], lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        self.lr, self.betas, self.eps = float(lr), (float(betas[0]), float(betas[1])), float(eps)
        self.exp_avg = [torch.zeros_like(p).detach() for p in params]
        self.exp_avg_sq = [torch.zeros_like(p).detach() for p in params]
        self.step_count = 0

    def next_step_scalars(self) -> tuple[Tensor, Tensor, Tensor]:
        """Advance the step count; return this step's t, ``lr / (1 - beta1^t)`` and ``sqrt(1 - beta2^t)`` (0-d
        float32 tensors, computed in double, so a compiled step does not recompile as t changes)."""
        self.step_count += 1
        t = self.step_count
        b1, b2 = self.betas
        return (torch.tensor(float(t)), torch.tensor(self.lr / (1 - b1**t), dtype=torch.float32),
                torch.tensor(math.sqrt(1 - b2**t), dtype=torch.float32))

    def state_dict(self) -> dict:
        return {"exp_avg": [t.clone() for t in self.exp_avg], "exp_avg_sq": [t.clone() for t in self.exp_avg_sq],
                "step_count": self.step_count}

    def load_state_dict(self, state: dict) -> None:
        for name in ("exp_avg", "exp_avg_sq"):
            for dst, src in zip(getattr(self, name), state[name], strict=True):
                dst.copy_(src)
        self.step_count = int(state["step_count"])


def _adam_(params, grads, exp_avg, exp_avg_sq, step_size: Tensor, bc2_sqrt: Tensor, beta1: float, beta2: float,
           eps: float) -> None:
    """Adam, in place, as ``torch.optim.Adam`` computes it:
    ``m <- b1 m + (1 - b1) g``; ``v <- b2 v + (1 - b2) g^2``; ``p <- p - lr/(1 - b1^t) * m / (sqrt(v)/sqrt(1 - b2^t)
    + eps)``."""
    for p, g, m, v in zip(params, grads, exp_avg, exp_avg_sq):
        m.mul_(beta1).add_(g, alpha=1 - beta1)
        v.mul_(beta2).addcmul_(g, g, value=1 - beta2)
        p.sub_(step_size * m / (v.sqrt() / bc2_sqrt + eps))


def _fused_adam_step(params, grads, exp_avg, exp_avg_sq, step_t: Tensor, lr: float, beta1: float, beta2: float,
                     eps: float) -> None:
    """:func:`_adam_` through torch's fused CPU kernel (one pass per tensor), at step ``step_t`` (0-d tensor)."""
    steps = [step_t.clone() for _ in params]
    torch._fused_adam_(params, grads, exp_avg, exp_avg_sq, [], steps, lr=lr, beta1=beta1, beta2=beta2,
                       weight_decay=0.0, eps=eps, amsgrad=False, maximize=False)


def make_update_step(config: DQNConfig, n_params: int, fused_adam: bool = False):
    """The whole update for all R runs as one function of tensors, with the configuration's constants baked in:

    1. targets, eq. 5 (or 4), from the next states normalised with the *running* statistics (of the target network
       for evaluation, of the online one for eq. 5's selection); ``q2_t``, the target network's values of the next
       states, may be given (the agent's cache) instead of computed, with the newest transition's next state
       ``new_s2`` evaluated here (``is_new`` marks where it was sampled);
    2. the online forward pass on the replayed states, normalised with the batch's own statistics;
    3. the TD loss, :func:`~famula_lib.learner.losses.td_loss`, and its gradient by hand (Huber: the clipped error;
       MSE: twice the error; each over the batch mean), the backward pass by hand
       (:func:`~famula_lib.learner.mlp.mlp_backward`);
    4. the regulariser's gradient, that of :func:`~famula_lib.learner.losses.regularisation_penalty`:
       ``lambda / n sign(theta)`` (L1) or ``2 lambda / n theta`` (L2), n = parameters per network; where
       ``max_grad_norm`` > 0, each run's whole gradient rescaled to at most that norm (:func:`clip_grad_norms`);
    5. Adam (:func:`_adam_`) and the running statistics' update (weight ``momentum``, 1 at the first update).

    With ``input_normalisation="none"`` the states enter the network raw (no statistics are used or updated).

    Mutates parameters, moments and running statistics in place; returns the TD loss per run and the target
    values of ``new_s2`` (or ``None``).

    ``fused_adam``: apply steps 4-5 with torch's fused Adam kernel and ``torch._foreach`` ops (the fastest eager
    form), instead of the same formulas written out (which ``torch.compile`` fuses with the regulariser into one pass
    per tensor). The two agree to float round-off.
    """
    gamma, bn_eps, activation, loss = config.gamma, config.bn_eps, config.activation, config.loss
    delta, double, reg = config.huber_delta, config.target == "double", config.regularisation
    lam = (config.l1_lambda if reg == "l1" else config.l2_lambda) / n_params
    beta1, beta2 = config.adam_betas
    adam_eps, lr = config.adam_eps, config.learning_rate
    norm, max_norm = config.normalises_inputs, float(config.max_grad_norm)

    def update_step(ws, bs, wt, bt, exp_avg, exp_avg_sq, run_mean, run_var, t_mean, t_var, s, a, r, s2, term, q2_t,
                    new_s2, is_new, masks, momentum, step_t, step_size, bc2_sqrt):
        batch = s.shape[1]
        q_new = None
        if q2_t is None:
            q2_t = running_q(wt, bt, t_mean, t_var, s2, bn_eps=bn_eps, activation=activation, normalise_inputs=norm)
        else:  # cached values, but the newest transition's are computed here
            q_new = running_q(wt, bt, t_mean, t_var, new_s2, bn_eps=bn_eps, activation=activation,
                               normalise_inputs=norm)
            q2_t = torch.where(is_new, q_new, q2_t)
        if norm:
            var, mean = torch.var_mean(s, dim=1, keepdim=True, correction=0)
            x = normalise(s, mean, var, bn_eps)
        else:
            x = s
        mask_list = None if masks is None else [masks[:, i] for i in range(masks.shape[1])]
        if double:  # the online network's pass over the replayed states also evaluates the next states (eq. 5)
            x2 = normalise(s2, run_mean, run_var, bn_eps) if norm else s2
            q_all, inputs, gates = mlp_train_forward(ws, bs, torch.cat([x, x2], dim=1), activation, mask_list, batch)
            q, q2_o = q_all[:, :batch], q_all[:, batch:]
            y = double_dqn_target(r, q2_o, q2_t, gamma, term)
        else:
            q, inputs, gates = mlp_train_forward(ws, bs, x, activation, mask_list)
            y = dqn_target(r, q2_t, gamma, term)
        idx = a[..., None]
        q_taken = q.gather(-1, idx).squeeze(-1)
        td = td_loss(q_taken, y, loss, delta)
        err = q_taken - y  # td's derivative by hand: the clipped error (Huber), twice the error (MSE); batch mean
        d_err = err.clamp(-delta, delta) / batch if loss == "huber" else err * (2.0 / batch)
        grad_q = torch.zeros_like(q).scatter_(-1, idx, d_err[..., None])
        gw, gb = mlp_backward(ws, inputs, gates, grad_q)
        params, grads = list(ws) + list(bs), gw + gb
        if fused_adam:
            if reg == "l1":
                torch._foreach_add_(grads, torch._foreach_sign(params), alpha=lam)
            elif reg == "l2":
                torch._foreach_add_(grads, params, alpha=2.0 * lam)
            if max_norm > 0:
                grads = clip_grad_norms(grads, max_norm)
            _fused_adam_step(params, grads, exp_avg, exp_avg_sq, step_t, lr, beta1, beta2, adam_eps)
        else:
            if reg == "l1":
                grads = [g + lam * p.sign() for g, p in zip(grads, params)]
            elif reg == "l2":
                grads = [g + (2.0 * lam) * p for g, p in zip(grads, params)]
            if max_norm > 0:
                grads = clip_grad_norms(grads, max_norm)
            _adam_(params, grads, exp_avg, exp_avg_sq, step_size, bc2_sqrt, beta1, beta2, adam_eps)
        if norm:
            fold_running_statistics(run_mean, run_var, mean, var, batch, momentum)
        return td, q_new

    return update_step


def clip_grad_norms(grads: list[Tensor], max_norm: float) -> list[Tensor]:
    """Each run's gradient (over all of its stacked tensors ``(R, ...)``) rescaled to Euclidean norm at most
    ``max_norm``, with the factor ``min(1, max_norm / (norm + 1e-6))`` of ``torch.nn.utils.clip_grad_norm_``."""
    total = torch.sqrt(sum((g * g).flatten(1).sum(dim=1) for g in grads))
    factor = torch.clamp(max_norm / (total + 1e-6), max=1.0)
    return [g * factor.view(-1, *([1] * (g.dim() - 1))) for g in grads]


def running_q(ws, bs, mean, var, x, *, bn_eps: float, activation: str, normalise_inputs: bool = True) -> Tensor:
    """Q-values ``(R, B, A)`` of states ``x`` normalised with running statistics ``mean``, ``var`` (raw where
    ``normalise_inputs`` is false); no dropout."""
    return mlp_forward(ws, bs, normalise(x, mean, var, bn_eps) if normalise_inputs else x, activation)


def dropout_masks(config: DQNConfig, generators: list[torch.Generator], batch: int) -> Tensor | None:
    """Scaled keep-masks ``(R, layers, B, hidden)`` (0 or 1 / (1 - rho)), run r's from ``generators[r]`` alone;
    ``None`` without dropout."""
    c = config
    if c.regularisation != "dropout" or c.dropout_rate == 0:
        return None
    u = torch.empty(len(generators), c.layers, batch, c.hidden)
    for r, g in enumerate(generators):
        torch.rand(c.layers, batch, c.hidden, generator=g, out=u[r])
    return (u >= c.dropout_rate).to(torch.float32) * (1.0 / (1.0 - c.dropout_rate))


def _has_fused_adam() -> bool:
    try:
        torch._fused_adam_([torch.zeros(2)], [torch.ones(2)], [torch.zeros(2)], [torch.zeros(2)], [],
                           [torch.ones(())], lr=1e-3, beta1=0.9, beta2=0.999, weight_decay=0.0, eps=1e-8,
                           amsgrad=False, maximize=False)
        return True
    except (AttributeError, RuntimeError, TypeError, NotImplementedError):
        return False


HAS_FUSED_ADAM = _has_fused_adam()


class TargetCache:
    """The target network's Q-values of every stored next state: ``values`` ``(R, capacity, A)`` (``None`` when the
    cache is off) and ``stale`` ``(capacity,)`` bool, the replay slots whose values are out of date (a new
    transition's, until its first update computes them; all of them after a target copy)."""

    def __init__(self, n_runs: int, capacity: int, n_actions: int, on: bool) -> None:
        self.values = torch.zeros(n_runs, capacity, n_actions) if on else None
        self.stale = np.ones(capacity, dtype=bool)

    @torch.no_grad()
    def refresh(self, next_states: Tensor, stored: int, target_q: Callable[[Tensor], Tensor]) -> None:
        """Recompute the stale slots among the first ``stored`` of ``next_states`` ``(R, capacity, obs_dim)`` with
        ``target_q`` (states ``(R, B, obs_dim)`` -> ``(R, B, A)``). Normally there is none: each update computes its
        newest transition's values itself; after a target copy all slots are recomputed in one pass."""
        stale = np.flatnonzero(self.stale[:stored])
        if stale.size == 0:
            return
        idx = torch.from_numpy(stale)
        self.values.index_copy_(1, idx, target_q(next_states.index_select(1, idx)))
        self.stale[stale] = False

    def store(self, slot: int, q: Tensor) -> None:
        """The values ``(R, A)`` of slot ``slot``'s next state, computed by an update."""
        self.values[:, slot] = q
        self.stale[slot] = False

    def state_dict(self) -> dict:
        return {"target_cache": None if self.values is None else self.values.clone(),
                "target_cache_stale": self.stale.copy()}

    def load_state_dict(self, state: dict) -> None:
        if self.values is not None and state.get("target_cache") is not None:
            self.values.copy_(state["target_cache"])
            self.stale[:] = state["target_cache_stale"]
        else:  # a state saved without the cache (or a cache-less agent): recompute it at the next update
            self.stale[:] = True


def compile_available() -> bool:
    """Whether ``torch.compile`` can be tried here (the inductor backend needs a C++ compiler)."""
    return hasattr(torch, "compile") and any(shutil.which(cc) for cc in ("g++", "c++", "clang++"))
