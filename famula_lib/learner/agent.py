"""The learner of Sections III-IV: Double DQN with a target network, experience replay, Adam, L1 / L2 / dropout.

One :class:`DoubleDQN` object trains R independent runs in lock-step. Each run has its own seed, weights, target
weights, replay buffer, Adam moments and random streams; they share only the tensors they are stored in, so run r's
trajectory is the same whether it is trained alone or inside a batch of R (tested). Per update:

1. each run draws its own 32 replay indices (uniformly, :mod:`famula_lib.learner.replay`);
2. targets, eq. 5 (Double DQN): ``Y = r + gamma * Q(s', argmax_a Q(s', a; theta); theta^-)`` -- the online network
   selects the next action, the target network evaluates it (eq. 4, plain DQN, ``Y = r + gamma max_a Q(s', a;
   theta^-)``, is the ``target="dqn"`` option); both are pure functions here, :func:`double_dqn_target` and
   :func:`dqn_target`;
3. loss of run r: the mean over its batch of Huber(Q(s, a; theta) - Y) (or squared error), plus its regulariser;
4. one Adam step on the stacked parameters for the *sum* of the R losses. Adam is elementwise, so this is exactly R
   separate Adam steps, each on its own loss (a mean over runs would scale every gradient by 1/R, and Adam's epsilon
   would then make the runs depend on R);
5. every ``tau`` environment steps the target network becomes a copy of the online one (weights and normalisation
   statistics).

**The L1 term.** Section V-C: "The regularization strength (lambda = 0.1) was optimized by grid search", over
"weights and biases". Read as ``0.1 * sum |theta|`` over the 38,886 parameters, the penalty's gradient (0.1 per
parameter) dwarfs the TD-error's: in a pilot every weight was ~1e-4 within one episode, Q-values became uniform and
behaviour random. We use ``lambda * mean |theta|`` (i.e. the sum divided by the parameter count), which keeps the
paper's lambda = 0.1 and lets learning happen; a test checks that the default does not collapse the network. L2 is
the same form, ``lambda_2 * mean theta^2``.

**Random streams.** Every run's streams derive from its seed alone (``numpy.random.SeedSequence(seed)``):
initial weights (a ``torch.Generator``), dropout masks (another ``torch.Generator``), replay indices and exploration
draws (two counter-based splitmix64 streams, :class:`CounterStreams`: the k-th number of a stream is a hash of the
stream's key and k, computed for all runs at once in numpy, so there is no Python loop over runs and a checkpoint
needs only the counters).

**Acting** uses the online network with its running normalisation statistics and no dropout
(:mod:`famula_lib.learner.network`); exploration draws one uniform per run per step (:mod:`famula_lib.learner.exploration`).

**How an update is computed** (the maths above, made fast on a CPU; see ``bench/bench_learner.py``): one function
of tensors does the whole update for all R runs -- forward passes with batched matmuls, the backward pass written by
hand (about twice as fast as autograd at these sizes, eager), the regulariser's gradient, Adam and the running statistics -- and
``compile=True`` hands it to ``torch.compile``. The online network evaluates the replayed states and, in the same
pass, the next states whose action eq. 5 selects. The target network's values of every stored next state are kept
(``target_cache``): between two copies the target network is a fixed function, so each transition's target values
are computed once (the newest one's inside its first update, all of them again after a copy).

**What a pilot outside this project found** (DESIGN.md): with the paper's replay of 1500 transitions training scores
stayed near random; with 100,000 they reached 40-50 % in 100 episodes. ``replay_capacity`` is therefore a parameter.
Greedy evaluation of the networks scored far below the training episodes.
"""

from __future__ import annotations

import copy
import functools
import math
import time
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, fields

import numpy as np
import torch
from torch import Tensor

from famula_lib.learner.exploration import EXPLORATIONS, Exploration, q_entropy, sample_actions
from famula_lib.learner.network import ACTIVATIONS, StackedQNetwork, mlp_backward, mlp_forward, mlp_train_forward
from famula_lib.learner.replay import BatchedReplay

__all__ = [
    "LOSSES",
    "REGULARISATIONS",
    "TARGETS",
    "CounterStreams",
    "DQNConfig",
    "DoubleDQN",
    "double_dqn_target",
    "dqn_target",
    "regularisation_penalty",
    "td_loss",
]

LOSSES: tuple[str, ...] = ("huber", "mse")
REGULARISATIONS: tuple[str, ...] = ("none", "l1", "l2", "dropout")
TARGETS: tuple[str, ...] = ("double", "dqn")


@dataclass(frozen=True)
class DQNConfig:
    """Every hyperparameter of the learner. The paper's value is the default where it gives one ("paper:"); every other
    default is an open choice of ours ("open:"), named as such.

    Attributes:
        gamma: discount per time-step, eq. 1. Open: 0.99 (0.95 made no visible difference in a pilot).
        learning_rate: Adam's step size. Open: 1e-3 (Adam's default; the paper names Adam, not its settings).
        adam_betas, adam_eps: Adam's moment decays and epsilon. Open: the defaults of Kingma & Ba, (0.9, 0.999), 1e-8.
        batch_size: paper: "batches of 32 examples".
        replay_capacity: paper: "transitions from the last 1500 time-steps". A pilot learned far better with 100,000.
        tau: period of the target-network copy, in environment steps (paper: "every tau time-steps", no value).
            Open: 1000 (500 made no visible difference in a pilot).
        train_frequency: one gradient update every this many environment steps. Open: 1.
        learning_starts: environment steps (per run) before the first update. Open: 100; the first batches repeat
            transitions often, which uniform sampling with replacement allows.
        loss: ``"huber"`` (open choice; the DQN of [6] clips the TD error, which is the Huber loss) or ``"mse"``.
        huber_delta: where the Huber loss turns from quadratic to linear. Open: 1.0.
        target: ``"double"`` (paper: eq. 5) or ``"dqn"`` (eq. 4), for comparison.
        exploration: ``"boltzmann"`` (paper's best, Table I) or ``"epsilon_greedy"``.
        epsilon_start, epsilon_end: paper: "initially set to 1 and linearly decays to 0.01".
        temperature_start, temperature_end: Boltzmann's T0 and T_end. Open: 1.0 and 0.01, mirroring epsilon's end
            points (the paper gives no temperatures). Q-values here are of order 1-10; T = 1 is then already fairly
            greedy where the values differ, and near-uniform where they do not -- the adaptivity of Section V-B.
        anneal_episodes: paper: epsilon and T decay "within the first 10 episodes".
        regularisation: ``"none"``, ``"l1"`` (paper's best, Table I), ``"l2"`` or ``"dropout"``.
        l1_lambda: paper: lambda = 0.1, applied to the *mean* |theta| over weights and biases (module docstring).
        l2_lambda: open: 0.1 on the mean theta^2 (the paper gives no strength for L2).
        dropout_rate: paper: rho = 0.5, on the hidden layers' outputs, during training.
        activation: ``"elu"`` (paper, eq. 6) or ``"relu"`` (eq. 7).
        hidden, layers: paper (Fig. 3): 5 hidden layers of 96 units.
        bn_momentum, bn_eps: input normalisation's running statistics; see :mod:`famula_lib.learner.network`.
    """

    gamma: float = 0.99
    learning_rate: float = 1e-3
    adam_betas: tuple[float, float] = (0.9, 0.999)
    adam_eps: float = 1e-8
    batch_size: int = 32
    replay_capacity: int = 1500
    tau: int = 1000
    train_frequency: int = 1
    learning_starts: int = 100
    loss: str = "huber"
    huber_delta: float = 1.0
    target: str = "double"
    exploration: str = "boltzmann"
    epsilon_start: float = 1.0
    epsilon_end: float = 0.01
    temperature_start: float = 1.0
    temperature_end: float = 0.01
    anneal_episodes: float = 10.0
    regularisation: str = "l1"
    l1_lambda: float = 0.1
    l2_lambda: float = 0.1
    dropout_rate: float = 0.5
    activation: str = "elu"
    hidden: int = 96
    layers: int = 5
    bn_momentum: float = 0.01
    bn_eps: float = 1e-3

    def __post_init__(self) -> None:
        for name, valid in (("loss", LOSSES), ("target", TARGETS), ("exploration", EXPLORATIONS),
                            ("regularisation", REGULARISATIONS), ("activation", ACTIVATIONS)):
            if getattr(self, name) not in valid:
                raise ValueError(f"DQNConfig.{name}: unknown value {getattr(self, name)!r}; valid: {valid}")
        for name in ("batch_size", "replay_capacity", "tau", "train_frequency", "hidden", "layers"):
            v = getattr(self, name)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
                raise ValueError(f"DQNConfig.{name} must be an integer >= 1, got {v!r}")
        v = self.learning_starts
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 0:
            raise ValueError(f"DQNConfig.learning_starts must be an integer >= 0, got {v!r}")
        for name in ("learning_rate", "adam_eps", "huber_delta", "bn_eps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"DQNConfig.{name} must be a positive finite number, got {v!r}")
        for name in ("temperature_start", "temperature_end", "anneal_episodes", "l1_lambda", "l2_lambda"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"DQNConfig.{name} must be a finite number >= 0, got {v!r}")
        for name in ("gamma", "epsilon_start", "epsilon_end"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and 0 <= v <= 1):
                raise ValueError(f"DQNConfig.{name} must lie in [0, 1], got {v!r}")
        if not (isinstance(self.dropout_rate, (int, float)) and 0 <= self.dropout_rate < 1):
            raise ValueError(f"DQNConfig.dropout_rate must lie in [0, 1), got {self.dropout_rate!r}")
        if not (isinstance(self.bn_momentum, (int, float)) and 0 < self.bn_momentum <= 1):
            raise ValueError(f"DQNConfig.bn_momentum must lie in (0, 1], got {self.bn_momentum!r}")
        b = tuple(self.adam_betas)
        if len(b) != 2 or not all(0 <= x < 1 for x in b):
            raise ValueError(f"DQNConfig.adam_betas must be two numbers in [0, 1), got {self.adam_betas!r}")

    def replace(self, **changes) -> DQNConfig:
        """A copy with some fields changed (unknown names are an error that lists the valid ones)."""
        names = {f.name for f in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"unknown DQNConfig field(s) {unknown}; valid: {sorted(names)}")
        return DQNConfig(**{**asdict(self), **changes})

    def to_dict(self) -> dict:
        return asdict(self)


# --------------------------------------------------------------------------------------------------- pure maths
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


def regularisation_penalty(network: StackedQNetwork, kind: str, l1_lambda: float, l2_lambda: float) -> Tensor:
    """Per-network penalty ``(R,)``: ``l1_lambda * mean|theta|`` or ``l2_lambda * mean theta^2`` over all weights and
    biases of each network (zeros for ``"none"`` and ``"dropout"``)."""
    if kind not in REGULARISATIONS:
        raise ValueError(f"unknown regularisation {kind!r}; valid: {REGULARISATIONS}")
    n = network.parameter_count()
    if kind == "l1":
        total = sum(p.abs().sum(dim=(1, 2)) for p in network.parameters())
        return l1_lambda * total / n
    if kind == "l2":
        total = sum((p * p).sum(dim=(1, 2)) for p in network.parameters())
        return l2_lambda * total / n
    return torch.zeros(network.n_nets)


# --------------------------------------------------------------------------------------------------- random streams
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)


def _mix64(z: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser on uint64 arrays (wrapping arithmetic)."""
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


class CounterStreams:
    """R counter-based random streams: number k of run r's stream is ``splitmix64(key_r + (k + 1) * golden)``,
    53 bits of it as a double in [0, 1). All runs draw together (same counter), without a loop over runs; the state is
    the counter alone.
    """

    def __init__(self, keys: Sequence[int]) -> None:
        self.keys = np.asarray([int(k) & 0xFFFFFFFFFFFFFFFF for k in keys], dtype=np.uint64)
        self.counter = 0

    def uniforms(self, n: int) -> np.ndarray:
        """The next ``n`` numbers of every stream, ``(R, n)`` float64 in [0, 1)."""
        k = np.arange(self.counter + 1, self.counter + 1 + n, dtype=np.uint64)
        self.counter += n
        with np.errstate(over="ignore"):
            x = _mix64(self.keys[:, None] + k[None, :] * _GOLDEN)
        return (x >> np.uint64(11)).astype(np.float64) * (1.0 / 9007199254740992.0)


def run_stream_seeds(seed: int) -> dict[str, int]:
    """The independent seeds of one run's streams, derived from the run's seed alone."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise ValueError(f"a run's seed must be an integer >= 0, got {seed!r}")
    words = np.random.SeedSequence(int(seed)).generate_state(4, dtype=np.uint64)
    return {
        "init": int(words[0]) & 0x7FFFFFFFFFFFFFFF,
        "dropout": int(words[1]) & 0x7FFFFFFFFFFFFFFF,
        "replay": int(words[2]),
        "explore": int(words[3]),
    }


# --------------------------------------------------------------------------------------------------- the agent
class DoubleDQN:
    """R independent Double DQN learners advancing in lock-step.

    Args:
        config: the hyperparameters.
        n_runs: R >= 1.
        obs_dim: state length (2 x n rays).
        n_actions: number of actions (6).
        seeds: one non-negative integer seed per run; default ``range(n_runs)``. Run r's whole trajectory is a function
            of ``seeds[r]`` (and of what its environment returns), not of the other runs.
        compile: ``torch.compile`` the update step (~2x faster on a CPU; ~30 s to compile the first time, a few
            seconds with a warm cache). Falls back to eager, with a warning, where compiling is unavailable or fails.
            Compiled and eager updates agree to float precision, not bit for bit.
        target_cache: keep the target network's Q-values of every stored next state (the target network is a fixed
            function between two copies), so an update needs no target forward pass; refreshed for all slots after
            each copy and for each new transition. Pays when the replay is small against tau x batch (the paper's
            1500 against 1000 x 32), not with a replay of 100,000. ``None`` decides by that cost; the choice changes
            results only in float round-off.

    The loop, per environment step: ``actions, probs = agent.act(obs, progress)``; step the R environments;
    ``agent.observe(obs, actions, rewards, next_obs)``; ``agent.learn()``.
    """

    def __init__(
        self,
        config: DQNConfig,
        n_runs: int,
        obs_dim: int,
        n_actions: int = 6,
        seeds: Sequence[int] | None = None,
        compile: bool = False,
        target_cache: bool | None = None,
    ) -> None:
        if not isinstance(config, DQNConfig):
            raise TypeError(f"config must be a DQNConfig, got {type(config).__name__}")
        if not isinstance(n_runs, (int, np.integer)) or isinstance(n_runs, bool) or n_runs < 1:
            raise ValueError(f"the number of runs R must be an integer >= 1, got {n_runs!r}")
        for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions)):
            if not isinstance(value, (int, np.integer)) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        n_runs, obs_dim, n_actions = int(n_runs), int(obs_dim), int(n_actions)
        seeds = list(range(n_runs)) if seeds is None else [int(s) for s in seeds]
        if len(seeds) != n_runs:
            raise ValueError(f"need one seed per run: R = {n_runs}, got {len(seeds)} seeds")
        self.config, self.n_runs, self.obs_dim, self.n_actions = config, n_runs, obs_dim, n_actions
        self.seeds = seeds
        streams = [run_stream_seeds(s) for s in seeds]
        init_gens = [torch.Generator().manual_seed(st["init"]) for st in streams]
        self._dropout_gens = [torch.Generator().manual_seed(st["dropout"]) for st in streams]
        self._replay_rng = CounterStreams([st["replay"] for st in streams])
        self._explore_rng = CounterStreams([st["explore"] for st in streams])
        net_kw = {"n_actions": n_actions, "hidden": config.hidden, "layers": config.layers,
                  "activation": config.activation, "bn_eps": config.bn_eps, "bn_momentum": config.bn_momentum}
        self.online = StackedQNetwork(n_runs, obs_dim, generators=init_gens, **net_kw)
        self.target = StackedQNetwork(n_runs, obs_dim, **net_kw)
        self.target.copy_from(self.online)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.optimizer = StackedAdam(
            list(self.online.parameters()), lr=config.learning_rate, betas=tuple(config.adam_betas),
            eps=config.adam_eps,
        )
        self.replay = BatchedReplay(n_runs, config.replay_capacity, obs_dim)
        self.exploration = Exploration(
            config.exploration,
            config.epsilon_start if config.exploration == "epsilon_greedy" else config.temperature_start,
            config.epsilon_end if config.exploration == "epsilon_greedy" else config.temperature_end,
            config.anneal_episodes,
        )
        self.steps = 0  # environment steps observed (per run)
        self.updates = 0  # gradient updates made
        self.target_copies = 0
        self.last_q: Tensor | None = None  # the online Q-values (R, A) of the last act()
        self.timings: dict | None = None  # set to a dict to accumulate seconds of learn()'s phases in it
        # detached aliases of the parameters (same storage) for the hand-written update
        self._online_ws = [w.detach() for w in self.online.weights]
        self._online_bs = [b.detach() for b in self.online.biases]
        self._target_ws, self._target_bs = list(self.target.weights), list(self.target.biases)
        if target_cache is None:
            target_cache = 2 * config.replay_capacity < config.tau * config.batch_size / config.train_frequency
        self.target_cache = bool(target_cache)
        self._tq = torch.zeros(n_runs, config.replay_capacity, n_actions) if self.target_cache else None
        self._tq_stale = np.ones(config.replay_capacity, dtype=bool)
        self._eager_step = _make_update_step(config, self.online.parameter_count(), fused_adam=_HAS_FUSED_ADAM)
        self._inline_step = _make_update_step(config, self.online.parameter_count(), fused_adam=False)
        self._eager_q = functools.partial(_running_q, bn_eps=config.bn_eps, activation=config.activation)
        self.compiled = bool(compile) and compile_available()
        # only the update is compiled: acting (one state per run) streams the weights once and is memory-bound, and a
        # compiled graph's call overhead there costs more than it saves
        self._compiled_step = torch.compile(self._inline_step, dynamic=False) if self.compiled else None

    # ------------------------------------------------------------------------------------------------ helpers
    def _states(self, obs, name: str = "obs") -> Tensor:
        arr = np.ascontiguousarray(obs.numpy() if isinstance(obs, Tensor) else obs, dtype=np.float32)
        if arr.shape != (self.n_runs, self.obs_dim):
            raise ValueError(f"{name} must have shape (R={self.n_runs}, obs_dim={self.obs_dim}), got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} contains non-finite values")
        return torch.from_numpy(arr)

    @torch.no_grad()
    def q_values(self, obs, target: bool = False) -> np.ndarray:
        """Q-values of the online (or target) networks, normalised with running statistics, without dropout.

        ``obs``: ``(R, obs_dim)`` (one state per run; returns ``(R, A)``) or ``(R, B, obs_dim)`` (returns
        ``(R, B, A)``).
        """
        t = torch.as_tensor(np.asarray(obs), dtype=torch.float32)
        if t.dim() == 2:
            return self.q_values(t[:, None, :], target)[:, 0, :]
        if t.dim() != 3 or t.shape[0] != self.n_runs or t.shape[2] != self.obs_dim:
            raise ValueError(
                f"states must have shape (R={self.n_runs}, obs_dim={self.obs_dim}) or (R, B, obs_dim), "
                f"got {tuple(t.shape)}"
            )
        net = self.target if target else self.online
        return net(t, mode="running").numpy()

    @torch.no_grad()
    def act(self, obs, episode_progress: float) -> tuple[np.ndarray, np.ndarray]:
        """Draw one action per run from the exploration policy at ``episode_progress`` (episodes of training so far,
        fractional). Returns ``actions`` ``(R,)`` int64 and the probabilities ``(R, A)`` they were drawn from."""
        q = self._q1(self._states(obs))
        self.last_q = q
        probs = self.exploration.probs(q, episode_progress)
        u = torch.from_numpy(self._explore_rng.uniforms(1)[:, 0])
        actions = sample_actions(probs, u)
        return actions.numpy(), probs.numpy()

    @torch.no_grad()
    def greedy(self, obs) -> np.ndarray:
        """The greedy action ``argmax_a Q(s, a)`` (eq. 9) per run; draws no random numbers."""
        return self._q1(self._states(obs)).argmax(dim=-1).numpy()

    def _q1(self, s: Tensor) -> Tensor:
        """Online Q-values ``(R, A)`` of one state per run ``(R, obs_dim)``, running statistics, no dropout."""
        on = self.online
        return self._eager_q(self._online_ws, self._online_bs, on.running_mean, on.running_var, s[:, None, :])[:, 0, :]

    def _compile_failed(self, exc: Exception) -> None:
        warnings.warn(f"torch.compile failed ({type(exc).__name__}: {exc}); running eagerly", RuntimeWarning,
                      stacklevel=3)
        self._compiled_step = None
        self.compiled = False

    @torch.no_grad()
    def q_entropy(self, obs) -> np.ndarray:
        """Eq. 11 per run for states ``(R, obs_dim)`` or ``(R, B, obs_dim)``."""
        return q_entropy(torch.from_numpy(self.q_values(obs))).numpy()

    def observe(self, obs, actions, rewards, next_obs, terminated=None) -> None:
        """Store one transition per run; copies the target network when ``steps`` reaches a multiple of tau."""
        s, s2 = self._states(obs, "obs"), self._states(next_obs, "next_obs")
        a = np.asarray(actions)
        if a.shape != (self.n_runs,) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"actions must be integers of shape (R={self.n_runs},), got {a.dtype} {a.shape}")
        if a.min() < 0 or a.max() >= self.n_actions:
            raise ValueError(f"actions must lie in [0, {self.n_actions}), got {a}")
        slot = self.replay.add(s, a, rewards, s2, terminated)
        self._tq_stale[slot] = True
        self.steps += 1
        if self.steps % self.config.tau == 0:
            self.update_target()

    def update_target(self) -> None:
        """theta^- <- theta, with the normalisation statistics."""
        self.target.copy_from(self.online)
        self.target_copies += 1
        self._tq_stale[:] = True

    def ready(self) -> bool:
        """Whether :meth:`learn` would update now."""
        c = self.config
        return (self.steps >= max(c.learning_starts, 1) and self.steps % c.train_frequency == 0
                and len(self.replay) > 0)

    # ------------------------------------------------------------------------------------------------ learning
    def _dropout_masks(self, batch: int) -> Tensor | None:
        """Scaled keep-masks ``(R, layers, B, hidden)`` (0 or 1 / (1 - rho)), each run's from its own generator."""
        c = self.config
        if c.regularisation != "dropout" or c.dropout_rate == 0:
            return None
        u = torch.empty(self.n_runs, c.layers, batch, c.hidden)
        for r, g in enumerate(self._dropout_gens):
            torch.rand(c.layers, batch, c.hidden, generator=g, out=u[r])
        return (u >= c.dropout_rate).to(torch.float32) * (1.0 / (1.0 - c.dropout_rate))

    def sample_batch(self):
        """The next replay batch of every run (draws from the runs' replay streams)."""
        u = torch.from_numpy(self._replay_rng.uniforms(self.config.batch_size))
        return self.replay.sample(u)

    @torch.no_grad()
    def targets(self, batch) -> Tensor:
        """Eq. 5 (or eq. 4) targets ``(R, B)`` for a replay batch; next states use the running statistics."""
        c = self.config
        q2_target = self.target(batch.next_states, mode="running")
        if c.target == "dqn":
            return dqn_target(batch.rewards, q2_target, c.gamma, batch.terminated)
        q2_online = self.online(batch.next_states, mode="running")
        return double_dqn_target(batch.rewards, q2_online, q2_target, c.gamma, batch.terminated)

    def learn(self) -> np.ndarray | None:
        """One update of every run, if due (see :meth:`ready`): targets, loss, hand-written gradients, the
        regulariser's gradient and Adam, in one function (``torch.compile``d when the agent was built with
        ``compile=True``). Returns the TD loss per run ``(R,)`` (without the regulariser, which :meth:`penalty`
        gives), or ``None`` when no update was due."""
        if not self.ready():
            return None
        c = self.config
        on, tg, opt = self.online, self.target, self.optimizer
        tm = self.timings
        t0 = time.perf_counter() if tm is not None else 0.0
        idx_np = self.replay.indices_np(self._replay_rng.uniforms(c.batch_size))
        idx = torch.from_numpy(idx_np)
        batch = self.replay.gather(idx)
        q2_target = new_s2 = is_new = None
        newest = (self.replay.position - 1) % self.replay.capacity
        if self.target_cache:
            # the newest transition's target values are computed inside the update (one more row through the target
            # network); any other out-of-date slot (all of them after a copy) is refreshed here first
            self._tq_stale[newest] = False
            if self._tq_stale[: len(self.replay)].any():
                self._refresh_target_cache()
            self._tq_stale[newest] = True
            flat = self.replay.flat_indices(idx)
            q2_target = self._tq.view(-1, self.n_actions).index_select(0, flat).view(*idx.shape, self.n_actions)
            new_s2 = self.replay.next_states[:, newest: newest + 1]
            is_new = torch.from_numpy(idx_np == newest)[..., None]
        masks = self._dropout_masks(c.batch_size)
        if tm is not None:
            t1 = time.perf_counter()
            tm["replay_sample"] = tm.get("replay_sample", 0.0) + (t1 - t0)
        step_t, step_size, bc2_sqrt = opt.next_step_scalars()
        momentum = torch.tensor(1.0 if int(on.stat_updates) == 0 else c.bn_momentum)
        args = (
            self._online_ws, self._online_bs, self._target_ws, self._target_bs, opt.exp_avg, opt.exp_avg_sq,
            on.running_mean, on.running_var, tg.running_mean, tg.running_var, batch.states, batch.actions,
            batch.rewards, batch.next_states, batch.terminated, q2_target, new_s2, is_new, masks, momentum, step_t,
            step_size, bc2_sqrt,
        )
        with torch.no_grad():
            td, q_new = self._run_step(args)
        if q_new is not None:
            self._tq[:, newest] = q_new[:, 0]
            self._tq_stale[newest] = False
        on.stat_updates += 1
        self.updates += 1
        if tm is not None:
            tm["update"] = tm.get("update", 0.0) + (time.perf_counter() - t1)
        return td.numpy()

    def _run_step(self, args):
        if self._compiled_step is not None:
            try:
                return self._compiled_step(*args)
            except Exception as exc:  # noqa: BLE001 -- any compiler failure: the same maths, eager
                self._compile_failed(exc)
        return self._eager_step(*args)

    @torch.no_grad()
    def _refresh_target_cache(self) -> None:
        """Target Q-values of the stored next states written since the last refresh (all of them after a copy).

        Normally there is none: each update computes its newest transition's values itself. After a target copy all
        slots are out of date and are recomputed in one pass."""
        stale = np.flatnonzero(self._tq_stale[: len(self.replay)])
        if stale.size == 0:
            return
        tg = self.target
        idx = torch.from_numpy(stale)
        s2 = self.replay.next_states.index_select(1, idx)
        q = self._eager_q(list(tg.weights), list(tg.biases), tg.running_mean, tg.running_var, s2)
        self._tq.index_copy_(1, idx, q)
        self._tq_stale[stale] = False

    def learn_autograd(self) -> np.ndarray | None:
        """:meth:`learn` through autograd and the module's forward pass: the reference the hand-written gradients are
        tested against (same random draws; the same result to float precision). Returns TD loss + penalty per run."""
        if not self.ready():
            return None
        c = self.config
        batch = self.sample_batch()
        y = self.targets(batch)
        masks = self._dropout_masks(c.batch_size)
        q = self.online(batch.states, mode="batch", update_stats=True,
                        dropout_masks=None if masks is None else [masks[:, i] for i in range(c.layers)])
        q_taken = q.gather(-1, batch.actions[..., None]).squeeze(-1)
        per_run = td_loss(q_taken, y, c.loss, c.huber_delta)
        penalty = regularisation_penalty(self.online, c.regularisation, c.l1_lambda, c.l2_lambda)
        total = per_run + penalty
        params = list(self.online.parameters())
        grads = torch.autograd.grad(total.sum(), params)
        _, step_size, bc2_sqrt = self.optimizer.next_step_scalars()
        with torch.no_grad():
            _adam_([p.detach() for p in params], list(grads), self.optimizer.exp_avg, self.optimizer.exp_avg_sq,
                   step_size, bc2_sqrt, *self.optimizer.betas, self.optimizer.eps)
        self.updates += 1
        return total.detach().numpy()

    def penalty(self) -> np.ndarray:
        """The regularisation term of every run's loss now, ``(R,)``."""
        c = self.config
        with torch.no_grad():
            return regularisation_penalty(self.online, c.regularisation, c.l1_lambda, c.l2_lambda).numpy()

    # ------------------------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """Everything needed to continue bit-identically: weights, target, normalisation statistics, Adam moments,
        replay contents, every random stream's state and the counters (deep copies)."""
        return copy.deepcopy({
            "config": self.config.to_dict(),
            "n_runs": self.n_runs, "obs_dim": self.obs_dim, "n_actions": self.n_actions, "seeds": list(self.seeds),
            "online": self.online.state_dict(), "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(), "replay": self.replay.state_dict(),
            "replay_counter": self._replay_rng.counter, "explore_counter": self._explore_rng.counter,
            "dropout_generators": [g.get_state() for g in self._dropout_gens],
            "steps": self.steps, "updates": self.updates, "target_copies": self.target_copies,
            "target_cache": None if self._tq is None else self._tq.clone(), "target_cache_stale": self._tq_stale.copy(),
        })

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output; the configuration, R, sizes and seeds must match."""
        mine = {"config": self.config.to_dict(), "n_runs": self.n_runs, "obs_dim": self.obs_dim,
                "n_actions": self.n_actions, "seeds": list(self.seeds)}
        for key, value in mine.items():
            theirs = state.get(key)
            if key == "config" and theirs is not None:
                theirs = {**theirs, "adam_betas": tuple(theirs["adam_betas"])}
            if theirs != value:
                raise ValueError(f"agent state does not match this agent: {key} is {theirs!r}, expected {value!r}")
        self.online.load_state_dict(state["online"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(copy.deepcopy(state["optimizer"]))
        self.replay.load_state_dict(state["replay"])
        self._replay_rng.counter = int(state["replay_counter"])
        self._explore_rng.counter = int(state["explore_counter"])
        for g, st in zip(self._dropout_gens, state["dropout_generators"]):
            g.set_state(st)
        self.steps, self.updates = int(state["steps"]), int(state["updates"])
        self.target_copies = int(state["target_copies"])
        if self._tq is not None and state.get("target_cache") is not None:
            self._tq.copy_(state["target_cache"])
            self._tq_stale[:] = state["target_cache_stale"]
        else:  # a state saved without the cache (or a cache-less agent): recompute it at the next update
            self._tq_stale[:] = True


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


def _make_update_step(config: DQNConfig, n_params: int, fused_adam: bool = False):
    """The whole update for all R runs as one function of tensors, with the configuration's constants baked in:

    1. targets, eq. 5 (or 4), from the next states normalised with the *running* statistics (of the target network
       for evaluation, of the online one for eq. 5's selection); ``q2_t``, the target network's values of the next
       states, may be given (the agent's cache) instead of computed, with the newest transition's next state
       ``new_s2`` evaluated here (``is_new`` marks where it was sampled);
    2. the online forward pass on the replayed states, normalised with the batch's own statistics;
    3. the loss's gradient by hand (Huber: the clipped error; MSE: twice the error; each over the batch mean), the
       backward pass by hand (:func:`~famula_lib.learner.network.mlp_backward`);
    4. the regulariser's gradient: ``lambda / n sign(theta)`` (L1) or ``2 lambda / n theta`` (L2), n = parameters
       per network;
    5. Adam (:func:`_adam_`) and the running statistics' update (weight ``momentum``, 1 at the first update).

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

    def update_step(ws, bs, wt, bt, exp_avg, exp_avg_sq, run_mean, run_var, t_mean, t_var, s, a, r, s2, term, q2_t,
                    new_s2, is_new, masks, momentum, step_t, step_size, bc2_sqrt):
        batch = s.shape[1]
        q_new = None
        if q2_t is None:
            q2_t = mlp_forward(wt, bt, (s2 - t_mean) * torch.rsqrt(t_var + bn_eps), activation)
        else:  # cached values, but the newest transition's are computed here
            q_new = mlp_forward(wt, bt, (new_s2 - t_mean) * torch.rsqrt(t_var + bn_eps), activation)
            q2_t = torch.where(is_new, q_new, q2_t)
        var, mean = torch.var_mean(s, dim=1, keepdim=True, correction=0)
        x = (s - mean) * torch.rsqrt(var + bn_eps)
        mask_list = None if masks is None else [masks[:, i] for i in range(masks.shape[1])]
        if double:  # the online network's pass over the replayed states also evaluates the next states (eq. 5)
            x2 = (s2 - run_mean) * torch.rsqrt(run_var + bn_eps)
            q_all, inputs, gates = mlp_train_forward(ws, bs, torch.cat([x, x2], dim=1), activation, mask_list, batch)
            q, q2_o = q_all[:, :batch], q_all[:, batch:]
            y = double_dqn_target(r, q2_o, q2_t, gamma, term)
        else:
            q, inputs, gates = mlp_train_forward(ws, bs, x, activation, mask_list)
            y = dqn_target(r, q2_t, gamma, term)
        idx = a[..., None]
        err = q.gather(-1, idx).squeeze(-1) - y
        if loss == "huber":
            absn = err.abs()
            td = torch.where(absn <= delta, 0.5 * err * err, delta * (absn - 0.5 * delta)).mean(dim=-1)
            d_err = err.clamp(-delta, delta) / batch
        else:
            td = (err * err).mean(dim=-1)
            d_err = err * (2.0 / batch)
        grad_q = torch.zeros_like(q).scatter_(-1, idx, d_err[..., None])
        gw, gb = mlp_backward(ws, inputs, gates, grad_q)
        params, grads = list(ws) + list(bs), gw + gb
        if fused_adam:
            if reg == "l1":
                torch._foreach_add_(grads, torch._foreach_sign(params), alpha=lam)
            elif reg == "l2":
                torch._foreach_add_(grads, params, alpha=2.0 * lam)
            _fused_adam_step(params, grads, exp_avg, exp_avg_sq, step_t, lr, beta1, beta2, adam_eps)
        else:
            if reg == "l1":
                grads = [g + lam * p.sign() for g, p in zip(grads, params)]
            elif reg == "l2":
                grads = [g + (2.0 * lam) * p for g, p in zip(grads, params)]
            _adam_(params, grads, exp_avg, exp_avg_sq, step_size, bc2_sqrt, beta1, beta2, adam_eps)
        unbiased = var * (batch / (batch - 1))
        run_mean.copy_(run_mean * (1 - momentum) + mean * momentum)
        run_var.copy_(run_var * (1 - momentum) + unbiased * momentum)
        return td, q_new

    return update_step


def _running_q(ws, bs, mean, var, x, *, bn_eps: float, activation: str) -> Tensor:
    """Q-values ``(R, B, A)`` of states ``x`` normalised with running statistics ``mean``, ``var``; no dropout."""
    return mlp_forward(ws, bs, (x - mean) * torch.rsqrt(var + bn_eps), activation)


def _has_fused_adam() -> bool:
    try:
        torch._fused_adam_([torch.zeros(2)], [torch.ones(2)], [torch.zeros(2)], [torch.zeros(2)], [],
                           [torch.ones(())], lr=1e-3, beta1=0.9, beta2=0.999, weight_decay=0.0, eps=1e-8,
                           amsgrad=False, maximize=False)
        return True
    except (AttributeError, RuntimeError, TypeError, NotImplementedError):
        return False


_HAS_FUSED_ADAM = _has_fused_adam()


def compile_available() -> bool:
    """Whether ``torch.compile`` can be tried here (the inductor backend needs a C++ compiler)."""
    import shutil

    return hasattr(torch, "compile") and any(shutil.which(cc) for cc in ("g++", "c++", "clang++"))
