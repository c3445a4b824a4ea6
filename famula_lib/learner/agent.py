"""The learner of Sections III-IV: Double DQN with a target network, experience replay, Adam, L1 / L2 / dropout.

One :class:`DoubleDQN` object trains R independent runs in lock-step. Each run has its own seed, weights, target
weights, replay buffer, Adam moments and random streams; they share only the tensors they are stored in, so run r's
trajectory is the same whether it is trained alone or inside a batch of R (tested). Per update:

1. each run draws its own 32 replay indices (uniformly, :mod:`famula_lib.learner.replay`);
2. targets, eq. 5 (Double DQN): ``Y = r + gamma * Q(s', argmax_a Q(s', a; theta); theta^-)`` -- the online network
   selects the next action, the target network evaluates it (eq. 4, plain DQN, ``Y = r + gamma max_a Q(s', a;
   theta^-)``, is the ``target="dqn"`` option); both are pure functions in :mod:`famula_lib.learner.losses`,
   :func:`~famula_lib.learner.losses.double_dqn_target` and :func:`~famula_lib.learner.losses.dqn_target`;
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

**How an update is computed** (the maths above, made fast on a CPU; see ``bench/bench_learner.py``): one function of
tensors for all R runs, with a hand-written backward pass, optionally ``torch.compile``d, and a cache of the target
network's values of the stored next states (:mod:`famula_lib.learner.kernel`).

**The replay's size** is the paper's 1500 by default; a pilot outside this project learned far better with 100,000
(:class:`~famula_lib.learner.config.DQNConfig`); this project's measurements are in README.md.
"""

from __future__ import annotations

import copy
import functools
import time
import warnings
from collections.abc import Sequence

import numpy as np
import torch
from torch import Tensor

from famula_lib.checks import check_int
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.exploration import Exploration, sample_actions
from famula_lib.learner.kernel import (
    HAS_FUSED_ADAM,
    StackedAdam,
    TargetCache,
    compile_available,
    dropout_masks,
    make_update_step,
    running_q,
)
from famula_lib.learner.network import StackedQNetwork
from famula_lib.learner.replay import BatchedReplay, ReplayBatch
from famula_lib.learner.streams import CounterStreams, run_stream_seeds

__all__ = ["DoubleDQN"]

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
        check_int(n_runs, "the number of runs R", 1)
        for name, value in (("obs_dim", obs_dim), ("n_actions", n_actions)):
            check_int(value, f"{name}", 1)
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
                  "activation": config.activation, "bn_eps": config.bn_eps, "bn_momentum": config.bn_momentum,
                  "normalise_inputs": config.normalises_inputs}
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
        self.exploration = Exploration.of(config)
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
        self._cache = TargetCache(n_runs, config.replay_capacity, n_actions, self.target_cache)
        self._eager_step = make_update_step(config, self.online.parameter_count(), fused_adam=HAS_FUSED_ADAM)
        self._inline_step = make_update_step(config, self.online.parameter_count(), fused_adam=False)
        self._eager_q = functools.partial(running_q, bn_eps=config.bn_eps, activation=config.activation,
                                          normalise_inputs=config.normalises_inputs)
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

    def observe(self, obs, actions, rewards, next_obs, terminated=None) -> None:
        """Store one transition per run; copies the target network when ``steps`` reaches a multiple of tau."""
        s, s2 = self._states(obs, "obs"), self._states(next_obs, "next_obs")
        a = np.asarray(actions)
        if a.shape != (self.n_runs,) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"actions must be integers of shape (R={self.n_runs},), got {a.dtype} {a.shape}")
        if a.min() < 0 or a.max() >= self.n_actions:
            raise ValueError(f"actions must lie in [0, {self.n_actions}), got {a}")
        slot = self.replay.add(s, a, rewards, s2, terminated)
        self._cache.stale[slot] = True
        self.steps += 1
        if self.steps % self.config.tau == 0:
            self.update_target()

    def update_target(self) -> None:
        """theta^- <- theta, with the normalisation statistics."""
        self.target.copy_from(self.online)
        self.target_copies += 1
        self._cache.stale[:] = True

    def ready(self) -> bool:
        """Whether :meth:`learn` would update now."""
        c = self.config
        return (self.steps >= max(c.learning_starts, 1) and self.steps % c.train_frequency == 0
                and len(self.replay) > 0)

    # ------------------------------------------------------------------------------------------------ learning
    def learn(self) -> np.ndarray | None:
        """One update of every run, if due (see :meth:`ready`): targets, loss, hand-written gradients, the
        regulariser's gradient and Adam, in one function (``torch.compile``d when the agent was built with
        ``compile=True``). Returns the TD loss per run ``(R,)`` (without the regulariser), or ``None`` when no update
        was due."""
        if not self.ready():
            return None
        c = self.config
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
            cache = self._cache
            cache.stale[newest] = False
            cache.refresh(self.replay.next_states, len(self.replay), self._target_q)
            cache.stale[newest] = True
            flat = self.replay.flat_indices(idx)
            q2_target = cache.values.view(-1, self.n_actions).index_select(0, flat).view(*idx.shape, self.n_actions)
            new_s2 = self.replay.next_states[:, newest: newest + 1]
            is_new = torch.from_numpy(idx_np == newest)[..., None]
        if tm is not None:
            t1 = time.perf_counter()
            tm["replay_sample"] = tm.get("replay_sample", 0.0) + (t1 - t0)
        td, q_new = self._update(batch, q2_target, new_s2, is_new)
        if q_new is not None:
            self._cache.store(newest, q_new[:, 0])
        if tm is not None:
            tm["update"] = tm.get("update", 0.0) + (time.perf_counter() - t1)
        return td.numpy()

    def learn_on(self, batch: ReplayBatch) -> np.ndarray:
        """One update of every run on a given ``batch`` (:class:`~famula_lib.learner.replay.ReplayBatch`, shapes
        ``(R, B, ...)``) instead of one drawn from the replay: the same update step as :meth:`learn` (targets from
        the target network, not from its cache; dropout masks drawn as there). For comparing our update with
        another implementation's on the same batch and weights (issue "trust"). Returns the TD loss per run."""
        td, _ = self._update(batch, None, None, None)
        return td.numpy()

    def _update(self, batch: ReplayBatch, q2_target, new_s2, is_new):
        """The update step on ``batch`` (with the target cache's values where given); advances Adam's step count,
        the statistics' count and :attr:`updates`. Returns the TD loss per run and the newest next state's target
        values (or ``None``)."""
        c, on, tg, opt = self.config, self.online, self.target, self.optimizer
        masks = dropout_masks(self.config, self._dropout_gens, int(batch.states.shape[1]))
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
        on.stat_updates += 1
        self.updates += 1
        return td, q_new

    def _run_step(self, args):
        if self._compiled_step is not None:
            try:
                return self._compiled_step(*args)
            except Exception as exc:  # noqa: BLE001 -- any compiler failure: the same maths, eager
                self._compile_failed(exc)
        return self._eager_step(*args)

    def _target_q(self, s2: Tensor) -> Tensor:
        """Target Q-values ``(R, B, A)`` of states ``(R, B, obs_dim)``, running statistics (the cache's refresh)."""
        tg = self.target
        return self._eager_q(list(tg.weights), list(tg.biases), tg.running_mean, tg.running_var, s2)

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
            **self._cache.state_dict(),
        })

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`'s output; the configuration, R, sizes and seeds must match."""
        mine = {"config": self.config.to_dict(), "n_runs": self.n_runs, "obs_dim": self.obs_dim,
                "n_actions": self.n_actions, "seeds": list(self.seeds)}
        for key, value in mine.items():
            theirs = state.get(key)
            if key == "config" and theirs is not None:  # fields added since with their defaults: the same learner
                theirs = {**DQNConfig().to_dict(), **theirs, "adam_betas": tuple(theirs["adam_betas"])}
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
        self._cache.load_state_dict(state)
