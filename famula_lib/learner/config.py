"""Every hyperparameter of the learner, in one frozen dataclass (:class:`DQNConfig`), and the names of its choices.

Each field says where its default comes from: "paper:" (a value Sections III-V give) or "open:" (a choice the paper
leaves open, made by us and named as such).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

from famula_lib.checks import check_int
from famula_lib.learner.exploration import EXPLORATIONS
from famula_lib.learner.network import ACTIVATIONS

__all__ = ["INPUT_NORMALISATIONS", "LOSSES", "REGULARISATIONS", "TARGETS", "DQNConfig"]

LOSSES: tuple[str, ...] = ("huber", "mse")
REGULARISATIONS: tuple[str, ...] = ("none", "l1", "l2", "dropout")
TARGETS: tuple[str, ...] = ("double", "dqn")
INPUT_NORMALISATIONS: tuple[str, ...] = ("batch", "none")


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
        input_normalisation: paper (Section IV, eq. 8): ``"batch"``, the states "normalized to zero mean and unit
            variance with per-batch normalization"; ``"none"`` feeds the raw distances, as Stable-Baselines3's DQN
            does (issue "trust": our learner configured as SB3's).
        max_grad_norm: open: 0 (no clipping; the paper names none). A positive value rescales each run's whole
            gradient (TD loss and regulariser, every weight and bias) to at most this Euclidean norm before Adam,
            as ``torch.nn.utils.clip_grad_norm_`` does (SB3's DQN: 10).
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
    input_normalisation: str = "batch"
    max_grad_norm: float = 0.0

    def __post_init__(self) -> None:
        for name, valid in (("loss", LOSSES), ("target", TARGETS), ("exploration", EXPLORATIONS),
                            ("regularisation", REGULARISATIONS), ("activation", ACTIVATIONS),
                            ("input_normalisation", INPUT_NORMALISATIONS)):
            if getattr(self, name) not in valid:
                raise ValueError(f"DQNConfig.{name}: unknown value {getattr(self, name)!r}; valid: {valid}")
        for name in ("batch_size", "replay_capacity", "tau", "train_frequency", "hidden", "layers"):
            v = getattr(self, name)
            check_int(v, f"DQNConfig.{name}", 1)
        v = self.learning_starts
        check_int(v, "DQNConfig.learning_starts", 0)
        for name in ("learning_rate", "adam_eps", "huber_delta", "bn_eps"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"DQNConfig.{name} must be a positive finite number, got {v!r}")
        for name in ("temperature_start", "temperature_end", "anneal_episodes", "l1_lambda", "l2_lambda",
                     "max_grad_norm"):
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

    @property
    def normalises_inputs(self) -> bool:
        """Whether states enter the network normalised (eq. 8's per-batch normalisation)."""
        return self.input_normalisation == "batch"

    def to_dict(self) -> dict:
        return asdict(self)
