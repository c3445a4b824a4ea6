"""One run of Double DQN (Sections III-IV), written to be read: an ``nn.Module``, autograd, ``torch.optim.Adam``.

The fast learner, :class:`~famula_lib.learner.agent.DoubleDQN`, trains R runs at once, with a hand-written backward
pass and counter-based random streams. This module is the same maths for one run, in the plain style of a teaching
script; ``tests/test_reference.py`` starts both from the same weights with the same random draws and finds the same
weights after hundreds of updates. The targets, the TD loss and the regulariser are the functions of
:mod:`famula_lib.learner.losses`, which the fast learner uses too. Every hyperparameter comes from
:class:`~famula_lib.learner.config.DQNConfig` (which says for each one whether the paper gives it or we chose it); the
network is Fig. 3's :class:`~famula_lib.learner.network.QNetwork` (batch-normalised input, 5 x 96 ELU, 6 linear
outputs).

The equations (the paper's numbers)::

    s_t = o_{t-1} (+) o_t                                        (8)   a state is two successive scans
    a_t ~ pi(. | s_t):
        pi(a) = eps / A + (1 - eps) [a = argmax_b Q(s_t, b)]     (9)   epsilon-greedy
        pi(a) = softmax_a((Q(s_t, a) - Q(s_t, a_max)) / T)       (10)  Boltzmann (T read inside the exponent)
    Y = r + gamma max_a Q(s', a; theta^-)                        (4)   DQN target (config.target == "dqn")
    Y = r + gamma Q(s', argmax_a Q(s', a; theta); theta^-)       (5)   Double DQN: theta selects, theta^- evaluates
    L(theta) = mean over the batch of huber(Q(s, a; theta) - Y)        (or the squared error)
             + lambda_1 mean |theta|   or   lambda_2 mean theta^2      (Section V-C; all weights and biases)
    H = -sum_a p(a) log p(a),  p = softmax(Q(s, .))              (11)  how little the Q-values differ

Pseudocode of one run::

    +-------------------------------------------------------------------------------------+
    |  theta <- random;  theta^- <- theta;  D <- an empty replay of capacity N            |
    |  for t = 1, 2, ...                                                                  |
    |      act:    a_t ~ pi(. | s_t)                    eq. 9 or 10, eps or T annealed    |
    |      store:  D <- D + (s_t, a_t, r_t+1, s_t+1)    the oldest leaves when D is full  |
    |      if t % tau == 0:  theta^- <- theta           target copy                       |
    |      if t >= learning_starts (every train_frequency steps):                         |
    |          sample 32 transitions from D, uniformly with replacement                   |
    |          Y <- eq. 5, without gradients                                              |
    |          theta <- theta - Adam step on grad L(theta)                                |
    +-------------------------------------------------------------------------------------+

In the update the replayed states are normalised with the batch's own statistics (which also enter the running
statistics), and dropout (rate rho, Section V-C) multiplies the hidden layers' outputs by masks ``[u >= rho] / (1 -
rho)``; acting and the targets use the full network, normalised with the running statistics
(:mod:`famula_lib.learner.network`). The random draws (replay indices, the exploration uniform, dropout masks) come
from the learner's own generator, or are given to :meth:`ReferenceDQN.act` and :meth:`ReferenceDQN.learn`: that is how
the test shares the fast learner's draws.

:func:`train_reference` is the training loop around it, for one run, in the style of CleanRL's single-file DQN: it
reads top to bottom (act, step, store, learn, record) and returns per-episode arrays. It knows the environment only
through Gymnasium's API; the episode's score is the task's, read by the recorder it is given
(:mod:`famula_lib.learner.recording`; the clock table's counts the steps in which a hand moved).
``python -m famula_lib.experiments.studies.reference_run`` runs it on the clock table of a named world.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import numpy as np
import torch
from torch import Tensor, nn

from famula_lib.checks import check_int
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.exploration import Exploration, q_entropy, sample_actions
from famula_lib.learner.losses import double_dqn_target, dqn_target, regularisation_penalty, td_loss
from famula_lib.learner.network import QNetwork
from famula_lib.learner.recording import Recorder
from famula_lib.learner.streams import env_seed, run_seed

__all__ = ["RECORD_FIELDS", "MaskDropout", "ReferenceDQN", "train_reference"]


class MaskDropout(nn.Module):
    """Inverted dropout with masks set before the forward pass, one per hidden layer, used in order."""

    def __init__(self, rate: float) -> None:
        super().__init__()
        self.rate = rate
        self.masks: list[Tensor] = []

    def forward(self, h: Tensor) -> Tensor:
        if not self.training or self.rate == 0:
            return h
        return h * self.masks.pop(0)


class ReferenceDQN:
    """One Double DQN learner. The loop: ``a, _ = act(s, progress)``; step the world; ``observe(s, a, r, s2)``;
    ``learn()``. ``progress`` is training time in episodes (fractional), which anneals eps or T."""

    def __init__(self, config: DQNConfig, obs_dim: int, n_actions: int = 6, seed: int = 0) -> None:
        c = self.config = config
        self.rng = torch.Generator().manual_seed(seed)  # replay indices, exploration uniforms, dropout masks
        self.rho = c.dropout_rate if c.regularisation == "dropout" else 0.0
        with torch.random.fork_rng(devices=[]):  # initial weights: nn.Linear's default init, from the seed
            torch.manual_seed(seed)
            self.q = QNetwork(obs_dim, n_actions, c.hidden, c.layers, c.activation, self.rho, c.bn_eps, c.bn_momentum,
                              normalise_inputs=c.normalises_inputs)
        self.q.dropout = MaskDropout(self.rho)
        self.q_target = copy.deepcopy(self.q).eval().requires_grad_(False)  # theta^-
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=c.learning_rate, betas=c.adam_betas,
                                          eps=c.adam_eps)
        self.exploration = Exploration.of(c)  # eq. 9 or 10, eps or T annealed
        self.replay: list[tuple[Tensor, int, float, Tensor, float]] = []  # a ring buffer of transitions
        self.position = 0  # the slot the next transition goes to
        self.steps = 0  # transitions observed

    def load_network(self, network: QNetwork) -> None:
        """Start from ``network``'s weights and normalisation statistics (online and target network alike)."""
        self.q.load_state_dict(network.state_dict())
        self.q_target.load_state_dict(network.state_dict())

    @torch.no_grad()
    def q_values(self, states) -> Tensor:
        """Q(s, . ; theta) of states ``(B, obs_dim)`` or ``(obs_dim,)``: running statistics, no dropout."""
        self.q.eval()
        return self.q(torch.as_tensor(states, dtype=torch.float32))

    def entropy(self, states) -> Tensor:
        """Eq. 11 of each state's Q-values."""
        return q_entropy(self.q_values(states))

    # ------------------------------------------------------------------------------------------------ act
    def act(self, obs, progress: float, u: float | None = None) -> tuple[int, Tensor]:
        """Draw a_t from eq. 9 or 10 by inverse CDF with one uniform ``u`` (drawn here unless given).
        Returns the action and the distribution pi(. | s_t) it was drawn from."""
        probs = self.exploration.probs(self.q_values(obs), progress)
        if u is None:
            u = torch.rand((), generator=self.rng)
        return int(sample_actions(probs, torch.as_tensor(u))), probs

    # ------------------------------------------------------------------------------------------------ store
    def observe(self, obs, action: int, reward: float, next_obs, terminated: bool = False) -> None:
        """Store a transition (the last ``replay_capacity`` are kept); every tau steps, theta^- <- theta."""
        c = self.config
        transition = (torch.as_tensor(obs, dtype=torch.float32).clone(), int(action), float(reward),
                      torch.as_tensor(next_obs, dtype=torch.float32).clone(), float(terminated))
        if len(self.replay) < c.replay_capacity:
            self.replay.append(transition)
        else:
            self.replay[self.position] = transition
        self.position = (self.position + 1) % c.replay_capacity
        self.steps += 1
        if self.steps % c.tau == 0:  # target copy: weights and normalisation statistics
            self.q_target.load_state_dict(self.q.state_dict())

    def ready(self) -> bool:
        """Whether :meth:`learn` updates now."""
        c = self.config
        return self.steps >= max(c.learning_starts, 1) and self.steps % c.train_frequency == 0

    # ------------------------------------------------------------------------------------------------ learn
    def learn(self, indices=None, dropout_masks=None) -> float | None:
        """One gradient update, if due. ``indices``: the replay slots to train on (drawn uniformly unless given);
        ``dropout_masks``: one ``(batch, hidden)`` mask per hidden layer (drawn unless given). Returns the TD loss
        (without the regulariser), or ``None`` when no update was due."""
        if not self.ready():
            return None
        c = self.config

        # sample: a batch of transitions, uniformly with replacement
        if indices is None:
            indices = torch.randint(len(self.replay), (c.batch_size,), generator=self.rng)
        batch = [self.replay[int(i)] for i in indices]
        s, s2 = torch.stack([b[0] for b in batch]), torch.stack([b[3] for b in batch])
        a = torch.tensor([b[1] for b in batch])
        r, done = torch.tensor([b[2] for b in batch]), torch.tensor([b[4] for b in batch])

        # target, without gradients: next states normalised with the running statistics, no dropout; no bootstrap
        # from a terminal state
        with torch.no_grad():
            self.q.eval()
            q_next_target = self.q_target(s2)  # Q(s', . ; theta^-)
            if c.target == "double":  # eq. 5: the online network selects the action, the target network evaluates it
                y = double_dqn_target(r, self.q(s2), q_next_target, c.gamma, done)
            else:  # eq. 4
                y = dqn_target(r, q_next_target, c.gamma, done)

        # loss: the TD error of the actions taken (batch statistics, dropout), plus the regulariser
        self.q.train()
        if self.rho > 0:
            self.q.dropout.masks = list(dropout_masks) if dropout_masks is not None else [
                (torch.rand(c.batch_size, c.hidden, generator=self.rng) >= self.rho).float() / (1 - self.rho)
                for _ in range(c.layers)]
        q_taken = self.q(s).gather(1, a[:, None]).squeeze(1)  # Q(s, a; theta)
        td = td_loss(q_taken, y, c.loss, c.huber_delta)  # the batch mean of huber(Q - Y) (or of (Q - Y)^2)
        # lambda_1 mean |theta| or lambda_2 mean theta^2 (0 for no regulariser and for dropout)
        penalty = regularisation_penalty(self.q, c.regularisation, c.l1_lambda, c.l2_lambda)

        # optimiser step (the whole gradient clipped to max_grad_norm where that is > 0; the paper clips nothing)
        self.optimizer.zero_grad()
        (td + penalty).backward()
        if c.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(self.q.parameters(), c.max_grad_norm)
        self.optimizer.step()
        return td.item()


# ---------------------------------------------------------------------------------------------------- the loop
RECORD_FIELDS: tuple[str, ...] = ("episode", "score", "td_loss", "return", "exploration", "updates", "seconds")
"""What :func:`train_reference` records per episode (one array each): the episode's number (1-based), its training
score (the recorder's ``"scores"``: on the clock table, the % of its steps in which a hand moved), its mean TD loss (nan before the first update), its
undiscounted return, eps or T at its end, the gradient updates made so far, and its wall-clock seconds."""


def train_reference(config: DQNConfig, make_env: Callable[[], object], episodes: int, steps_per_episode: int = 1500,
                    seed: int = 0, progress: bool = False, verbose: bool = False, *,
                    recorder: Recorder) -> dict[str, np.ndarray]:
    """Train one run of :class:`ReferenceDQN` for ``episodes`` episodes of ``steps_per_episode`` steps; returns the
    per-episode records of :data:`RECORD_FIELDS`, each an array of length ``episodes``.

    ``make_env()`` builds the environment (Gymnasium's ``reset(seed=...)`` and ``step(action)``); ``recorder`` reads
    each episode's score from its steps (the task's; the clock table's is
    :class:`famula_lib.world.recording.ClockRecorder`). Seeds (:mod:`famula_lib.learner.streams`): the learner gets
    ``run_seed(seed, 0)`` and episode e resets the environment with ``env_seed(seed, 0, e)``, as run 0 of the batched
    trainer does (the two learners' initial weights differ). ``progress``: a tqdm bar over the episodes; ``verbose``: one line per episode.
    """
    check_int(episodes, "episodes", 1)
    check_int(steps_per_episode, "steps_per_episode", 1)
    c = config  # every hyperparameter, each named once: famula_lib/learner/config.py
    T = int(steps_per_episode)
    env = make_env()
    obs, _ = env.reset(seed=env_seed(seed, 0, 0))
    agent = ReferenceDQN(c, obs_dim=int(np.asarray(obs).shape[-1]), n_actions=int(env.action_space.n),
                         seed=run_seed(seed, 0))  # theta random, theta^- <- theta, D empty (capacity N)
    records = {name: np.zeros(episodes) for name in RECORD_FIELDS}
    updates = 0
    bar = None
    if progress:
        from tqdm.auto import tqdm  # lazy: tqdm.auto's import writes to stderr in a notebook

        bar = tqdm(total=episodes, desc="reference DQN", unit="episode")
    write = bar.write if bar is not None else print  # one line per episode, beside the bar if there is one

    for episode in range(episodes):
        start = time.perf_counter()
        obs, info = env.reset(seed=env_seed(seed, 0, episode))  # s_0 = o_0 (+) o_0, eq. 8 (the env stacks the frames)
        recorder.begin([info])  # the task's reading of the episode starts (one run)
        losses, episode_return, resets = [], 0.0, 0
        for t in range(T):
            # act: a_t ~ pi(. | s_t), eq. 9 (epsilon-greedy) or eq. 10 (Boltzmann); eps or T anneals linearly over
            # the first c.anneal_episodes episodes (progress counts episodes, fractionally)
            action, _ = agent.act(obs, progress=episode + t / T)

            # environment step: r_{t+1}, s_{t+1}; the recorder reads what the score counts (the clock: a hand moved)
            next_obs, reward, terminated, truncated, info = env.step(action)
            recorder.step(0, info, bool(terminated), bool(truncated))
            episode_return += float(reward)

            # store (s_t, a_t, r_{t+1}, s_{t+1}) in the replay D of the last c.replay_capacity transitions; only
            # `terminated` stops the bootstrap (a time limit, `truncated`, is not the end of the task). Every c.tau
            # steps the target network becomes a copy: theta^- <- theta
            agent.observe(obs, action, reward, next_obs, terminated)

            # learn, once c.learning_starts transitions are stored and every c.train_frequency steps: sample
            # c.batch_size transitions uniformly; Y = r + gamma Q(s', argmax_a Q(s', a; theta); theta^-) without
            # gradients (eq. 5; eq. 4 if c.target == "dqn"); loss = huber(Q(s, a; theta) - Y) + lambda_1 mean |theta|;
            # one Adam step (ReferenceDQN.learn above, line by line)
            loss = agent.learn()
            if loss is not None:
                losses.append(loss)
                updates += 1

            obs = next_obs
            if (terminated or truncated) and t + 1 < T:  # an episode that ends early starts again (the clock's doesn't)
                resets += 1
                obs, info = env.reset(seed=env_seed(seed, 0, episode, resets))
                recorder.restart(0, info)

        # record the episode
        records["episode"][episode] = episode + 1
        records["score"][episode] = recorder.end()["scores"][0]
        records["td_loss"][episode] = float(np.mean(losses)) if losses else float("nan")
        records["return"][episode] = episode_return
        records["exploration"][episode] = agent.exploration.parameter(episode + 1)
        records["updates"][episode] = updates
        records["seconds"][episode] = time.perf_counter() - start
        if verbose:
            write(f"episode {episode + 1:4d}  score {records['score'][episode]:5.1f} %  TD loss "
                  f"{records['td_loss'][episode]:.4f}  return {episode_return:8.1f}  "
                  f"{agent.exploration.name} {records['exploration'][episode]:.3f}  "
                  f"{records['seconds'][episode]:.1f} s")
        if bar is not None:
            bar.set_postfix(score=f"{records['score'][episode]:.1f}%", loss=f"{records['td_loss'][episode]:.3f}")
            bar.update(1)
    if bar is not None:
        bar.close()
    return records
