"""The Q-network of Section IV (Fig. 3), and the same maths for R independent networks at once.

Fig. 3, read as code::

    s_t = o_{t-1} (+) o_t                 2 frames x n rays (eq. 8), 10 inputs with the paper's 5 rays
    x   = (s - mean) / sqrt(var + eps)    "normalized to zero mean and unit variance with per-batch normalization"
    h_1 = f(x W_1 + b_1)                  f = ELU (eq. 6), alpha = 1; ReLU (eq. 7) as an option
    ...
    h_5 = f(h_4 W_5 + b_5)                5 hidden layers of 96 units
    Q   = h_5 W_6 + b_6                   a linear output: one Q-value per action (6), Q(s, . ; theta)

Two forms of the same function:

* :class:`StackedQNetwork` holds the weights of R networks stacked along a leading axis (``W_l`` of shape
  ``(R, in, out)``) and evaluates all of them with batched matmuls (``torch.baddbmm``). Training uses this form: the
  R runs of a setting are R independent networks that share nothing but the tensors they are stored in.
* :class:`QNetwork` is one ordinary ``torch.nn.Module`` (``nn.Linear`` layers), for reading, for notebooks and for
  tests; :meth:`StackedQNetwork.network` extracts run r as a :class:`QNetwork` and the two agree to float precision.

**Normalisation (batch norm on the input), the choices the paper leaves open.**

* Training batches (the 32 replayed states of the online network's loss) are normalised with their own per-feature
  mean and (biased) variance, per network. The statistics are computed by hand on the ``(R, B, D)`` tensor, not with
  ``nn.BatchNorm`` (whose shared buffers do not batch over networks).
* A single state, when acting, has no batch statistics, so acting (and every evaluation outside the loss: the
  next-state values of the Double DQN target, greedy evaluation) uses *running statistics*: an exponential moving
  average of the training batches' mean and unbiased variance, ``m <- (1 - momentum) m + momentum m_batch``, momentum
  0.01 (Keras' 0.99 convention; PyTorch's default would be 0.1). The running statistics are set to the first training
  batch's statistics instead of being averaged in from (0, 1), so acting is normalised sensibly from the first update;
  before any update they are mean 0, variance 1 (the identity, raw distances in metres).
* ``eps = 1e-3`` (Keras' default): a scan ray that reads the same distance throughout a batch has variance ~0, and a
  small eps would blow its noise up by 1/sqrt(eps) when acting.
* No learnable scale and shift after the normalisation: the first linear layer can absorb them.
* The statistics belong to the network: the target network's copy (:meth:`StackedQNetwork.copy_from`) copies the
  running statistics together with the weights, so the target network is a fixed function between two copies.

**Dropout** (Section V-C, rate rho) acts on the outputs of the 5 hidden layers during training only (inverted dropout:
kept units are scaled by 1 / (1 - rho)); acting and target values use the full network. Masks are drawn from one
``torch.Generator`` per network, so run r's masks do not depend on which other runs share its batch.

**Initialisation**: the ``nn.Linear`` default (weights and biases uniform in +-1/sqrt(fan_in)), drawn from one
``torch.Generator`` per network seeded by the run's seed (an open choice; Keras would use Glorot-uniform weights and
zero biases).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import torch
from torch import Tensor, nn

from famula_lib.checks import check_int
from famula_lib.learner.mlp import (
    ACTIVATIONS,
    BN_EPS,
    BN_MOMENTUM,
    NORMALISATIONS,
    activate,
    check_activation,
    check_architecture,
    fold_running_statistics,
    mlp_forward,
    normalise,
    parameter_count,
)

# ACTIVATIONS and parameter_count are used from here too (the configuration, the notebooks, the studies)
__all__ = ["ACTIVATIONS", "QNetwork", "StackedQNetwork", "dead_unit_fraction", "parameter_count"]


class StackedQNetwork(nn.Module):
    """R independent Q-networks of Fig. 3, stored stacked, evaluated with batched matmuls.

    Args:
        n_nets: R, the number of networks (>= 1).
        obs_dim: input size, 2 frames x n rays.
        n_actions: output size (6 in the paper).
        hidden, layers: hidden units per layer and hidden layers (96 and 5 in Fig. 3).
        activation: ``"elu"`` (the paper's) or ``"relu"``.
        generators: one ``torch.Generator`` per network for the initial weights; ``None`` uses torch's global one.
        bn_eps, bn_momentum: see the module docstring.

    Parameters: ``weights[l]`` of shape ``(R, in_l, out_l)`` and ``biases[l]`` of shape ``(R, 1, out_l)``; buffers
    ``running_mean`` and ``running_var`` of shape ``(R, 1, obs_dim)`` and ``stat_updates`` (how many training batches
    have entered the running statistics).
    """

    def __init__(
        self,
        n_nets: int,
        obs_dim: int,
        n_actions: int = 6,
        hidden: int = 96,
        layers: int = 5,
        activation: str = "elu",
        generators: Sequence[torch.Generator] | None = None,
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
        normalise_inputs: bool = True,
    ) -> None:
        super().__init__()
        check_int(n_nets, "the number of networks R", 1)
        check_architecture(obs_dim, n_actions, hidden, layers)
        check_activation(activation)
        if generators is not None and len(generators) != n_nets:
            raise ValueError(f"need one generator per network: {n_nets} networks, {len(generators)} generators")
        if not (bn_eps > 0 and 0 < bn_momentum <= 1):
            raise ValueError(f"bn_eps must be > 0 and bn_momentum in (0, 1], got {bn_eps}, {bn_momentum}")
        self.n_nets, self.obs_dim, self.n_actions = n_nets, obs_dim, n_actions
        self.hidden, self.layers, self.activation = hidden, layers, activation
        self.bn_eps, self.bn_momentum = float(bn_eps), float(bn_momentum)
        self.normalise_inputs = bool(normalise_inputs)
        sizes = [obs_dim] + [hidden] * layers + [n_actions]
        self.sizes = tuple(sizes)
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in itertools.pairwise(sizes):
            bound = 1.0 / math.sqrt(fan_in)
            w = torch.empty(n_nets, fan_in, fan_out)
            b = torch.empty(n_nets, 1, fan_out)
            for r in range(n_nets):
                g = None if generators is None else generators[r]
                # nn.Linear's default init, drawn in (out, in) order so that a QNetwork drawn from the same generator
                # state would get the same numbers
                w[r] = (torch.rand(fan_out, fan_in, generator=g) * 2 - 1).mul_(bound).T
                b[r, 0] = (torch.rand(fan_out, generator=g) * 2 - 1).mul_(bound)
            self.weights.append(nn.Parameter(w))
            self.biases.append(nn.Parameter(b))
        self.register_buffer("running_mean", torch.zeros(n_nets, 1, obs_dim))
        self.register_buffer("running_var", torch.ones(n_nets, 1, obs_dim))
        self.register_buffer("stat_updates", torch.zeros((), dtype=torch.int64))

    # ----------------------------------------------------------------------------------------------- evaluation
    def parameter_count(self) -> int:
        """Weights and biases of one of the R networks."""
        return parameter_count(self.obs_dim, self.n_actions, self.hidden, self.layers)

    def normalise(self, x: Tensor, mode: str = "running", update_stats: bool = False) -> Tensor:
        """The input normalisation. ``x``: ``(R, B, obs_dim)``. ``mode``: ``"batch"`` or ``"running"``.

        With ``mode="batch"`` and ``update_stats=True`` the batch's statistics enter the running statistics. A network
        built with ``normalise_inputs=False`` returns ``x`` as it is, in either mode.
        """
        if mode not in NORMALISATIONS:
            raise ValueError(f"unknown normalisation mode {mode!r}; valid: {NORMALISATIONS}")
        if not self.normalise_inputs:
            return x
        if mode == "running":
            return normalise(x, self.running_mean, self.running_var, self.bn_eps)
        if x.shape[1] < 2:
            raise ValueError("batch normalisation needs at least 2 states per network; act with mode='running'")
        var, mean = torch.var_mean(x, dim=1, keepdim=True, correction=0)
        if update_stats:
            self.update_running_stats(mean, var, x.shape[1])
        return normalise(x, mean, var, self.bn_eps)

    @torch.no_grad()
    def update_running_stats(self, mean: Tensor, var: Tensor, batch: int) -> None:
        """Fold one training batch's (biased) statistics into the running ones (:func:`fold_running_statistics`)."""
        momentum = 1.0 if int(self.stat_updates) == 0 else self.bn_momentum
        fold_running_statistics(self.running_mean, self.running_var, mean, var, batch, momentum)
        self.stat_updates += 1

    def forward(self, x: Tensor, mode: str = "running", update_stats: bool = False) -> Tensor:
        """Q-values ``(R, B, n_actions)`` of states ``x`` ``(R, B, obs_dim)``: state b of network r in ``x[r, b]``; no
        dropout (the training pass, with dropout, is :func:`~famula_lib.learner.mlp.mlp_train_forward`)."""
        return self.forward_with_hidden(x, mode, update_stats)[0]

    def forward_with_hidden(self, x: Tensor, mode: str = "running",
                            update_stats: bool = False) -> tuple[Tensor, list[Tensor]]:
        """Like :meth:`forward`, also returning each hidden layer's pre-activations ``(R, B, hidden)``."""
        if x.dim() != 3 or x.shape[0] != self.n_nets or x.shape[2] != self.obs_dim:
            raise ValueError(
                f"states must have shape (R={self.n_nets}, B, obs_dim={self.obs_dim}), got {tuple(x.shape)}"
            )
        pre: list[Tensor] = []
        q = mlp_forward(self.weights, self.biases, self.normalise(x, mode, update_stats), self.activation, pre,
                        baddbmm=True)
        return q, pre

    # ----------------------------------------------------------------------------------------------- copies
    @torch.no_grad()
    def copy_from(self, other: StackedQNetwork) -> None:
        """Make this network equal to ``other``: weights, biases and normalisation statistics (the target copy)."""
        if other.sizes != self.sizes or other.n_nets != self.n_nets:
            raise ValueError("copy_from needs a network of the same architecture and number of runs")
        for dst, src in zip(self.parameters(), other.parameters()):
            dst.copy_(src)
        for dst, src in zip(self.buffers(), other.buffers()):
            dst.copy_(src)

    def network(self, r: int) -> QNetwork:
        """Network r as a standalone :class:`QNetwork` (a copy; in eval mode)."""
        if not 0 <= r < self.n_nets:
            raise IndexError(f"network index {r} out of range for R = {self.n_nets}")
        net = QNetwork(self.obs_dim, self.n_actions, self.hidden, self.layers, self.activation,
                       bn_eps=self.bn_eps, bn_momentum=self.bn_momentum, normalise_inputs=self.normalise_inputs)
        with torch.no_grad():
            for lin, w, b in zip(net.linears, self.weights, self.biases):
                lin.weight.copy_(w[r].T)
                lin.bias.copy_(b[r, 0])
            net.running_mean.copy_(self.running_mean[r, 0])
            net.running_var.copy_(self.running_var[r, 0])
            net.stat_updates.copy_(self.stat_updates)
        return net.eval()


class QNetwork(nn.Module):
    """One Q-network of Fig. 3 as an ordinary module (``nn.Linear`` layers), for reading and for tests.

    ``train()`` mode normalises each batch with its own statistics (and updates the running ones) and applies dropout;
    ``eval()`` mode normalises with the running statistics and applies no dropout, as the agent does when acting. The
    maths is that of :class:`StackedQNetwork` with R = 1.

    Args:
        obs_dim, n_actions, hidden, layers, activation: as for :class:`StackedQNetwork`.
        dropout_rate: rho of the hidden layers' dropout, 0 for none.
        normalise_inputs: False feeds the states raw (``DQNConfig.input_normalisation="none"``).
    """

    def __init__(
        self,
        obs_dim: int,
        n_actions: int = 6,
        hidden: int = 96,
        layers: int = 5,
        activation: str = "elu",
        dropout_rate: float = 0.0,
        bn_eps: float = BN_EPS,
        bn_momentum: float = BN_MOMENTUM,
        normalise_inputs: bool = True,
    ) -> None:
        super().__init__()
        check_architecture(obs_dim, n_actions, hidden, layers)
        check_activation(activation)
        if not 0 <= dropout_rate < 1:
            raise ValueError(f"dropout_rate must lie in [0, 1), got {dropout_rate!r}")
        self.obs_dim, self.n_actions, self.hidden, self.layers = obs_dim, n_actions, hidden, layers
        self.activation, self.dropout_rate = activation, dropout_rate
        self.bn_eps, self.bn_momentum = bn_eps, bn_momentum
        self.normalise_inputs = bool(normalise_inputs)
        sizes = [obs_dim] + [hidden] * layers + [n_actions]
        self.linears = nn.ModuleList(nn.Linear(i, o) for i, o in itertools.pairwise(sizes))
        self.dropout = nn.Dropout(dropout_rate)
        self.register_buffer("running_mean", torch.zeros(obs_dim))
        self.register_buffer("running_var", torch.ones(obs_dim))
        self.register_buffer("stat_updates", torch.zeros((), dtype=torch.int64))

    def parameter_count(self) -> int:
        return sum(p.numel() for p in self.parameters())

    def normalise(self, s: Tensor) -> Tensor:
        if not self.normalise_inputs:
            return s
        if not self.training:
            return normalise(s, self.running_mean, self.running_var, self.bn_eps)
        if s.shape[0] < 2:
            raise ValueError("batch normalisation needs at least 2 states; use eval() mode for a single state")
        var, mean = torch.var_mean(s, dim=0, correction=0)
        with torch.no_grad():
            momentum = 1.0 if int(self.stat_updates) == 0 else self.bn_momentum
            fold_running_statistics(self.running_mean, self.running_var, mean, var, s.shape[0], momentum)
            self.stat_updates += 1
        return normalise(s, mean, var, self.bn_eps)

    def hidden_preactivations(self, s: Tensor) -> list[Tensor]:
        """Each hidden layer's pre-activations ``(B, hidden)`` for states ``s`` ``(B, obs_dim)``."""
        return self._run(s)[1]

    def forward(self, s: Tensor) -> Tensor:
        """Q-values ``(B, n_actions)`` of states ``(B, obs_dim)`` (or ``(n_actions,)`` of one state ``(obs_dim,)``)."""
        if s.dim() == 1:
            return self.forward(s[None])[0]
        return self._run(s)[0]

    def _run(self, s: Tensor) -> tuple[Tensor, list[Tensor]]:
        if s.dim() != 2 or s.shape[1] != self.obs_dim:
            raise ValueError(f"states must have shape (B, obs_dim={self.obs_dim}), got {tuple(s.shape)}")
        h = self.normalise(s)
        pre = []
        for lin in self.linears[:-1]:
            z = lin(h)
            pre.append(z)
            h = self.dropout(activate(z, self.activation))
        return self.linears[-1](h), pre


@torch.no_grad()
def dead_unit_fraction(network: StackedQNetwork | QNetwork, states: Tensor) -> Tensor:
    """Fraction of hidden units that never activate on ``states``: output <= 0 for every state (Section IV's claim
    that with ReLU "up to 1/4 of the network became constantly negative").

    A unit's output is <= 0 exactly when its pre-activation is <= 0, for ReLU (output 0, gradient 0: it cannot
    recover) and for ELU (output in (-1, 0], gradient exp(z) > 0: it can). States are normalised with the running
    statistics, as when acting.

    Args:
        network: a :class:`QNetwork` (states ``(B, obs_dim)``; returns a 0-d tensor) or a :class:`StackedQNetwork`
            (states ``(R, B, obs_dim)``, or ``(B, obs_dim)`` shared by all R; returns ``(R,)``).
    """
    if isinstance(network, QNetwork):
        was_training = network.training
        network.eval()
        try:
            pre = network.hidden_preactivations(torch.as_tensor(states, dtype=torch.float32))
        finally:
            network.train(was_training)
        dead = torch.cat([(z <= 0).all(dim=0) for z in pre])
        return dead.float().mean()
    states = torch.as_tensor(states, dtype=torch.float32)
    if states.dim() == 2:
        states = states.expand(network.n_nets, *states.shape)
    _, pre = network.forward_with_hidden(states, mode="running")
    dead = torch.cat([(z <= 0).all(dim=1) for z in pre], dim=1)  # (R, layers * hidden)
    return dead.float().mean(dim=1)
