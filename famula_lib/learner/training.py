"""The training protocol of Section V, for R runs in lock-step: episodes of 1500 steps, one update per step.

"Each setting is trained for 100 episodes, where every episode is a complete run of the simulation scenario for 1500
time-steps ... we ran each experiment 25 times." :class:`LockstepTrainer` advances R runs together -- R environments
(stepped one after another in a Python loop; ~25-40 us each) and one :class:`~famula_lib.learner.agent.DoubleDQN` of R
networks -- and yields one :class:`EpisodeRecord` per episode: every run's training score (the percentage of the
episode's steps in which a clock hand moved, :func:`famula_lib.world.env.episode_score`), its return, mean TD loss and mean
Q-value entropy (eq. 11), and, if asked, the score of a greedy evaluation episode of the network as it stands.

**Seeds.** Run ``run_id`` of a setting trained with ``seed`` gets its own seed ``run_seed(seed, run_id)`` for the
agent's streams, and its environment is reset at the start of episode e with ``env_seed(seed, run_id, e)`` (the greedy
evaluation episode with its own ``eval_seed``). So run 7 of a batch of 25 is the same run as run 7 trained alone
(``run_ids=[7]``), and every episode starts from a state that depends only on (seed, run, episode).

**Checkpoints** (issue 4): at an episode boundary the environments hold nothing that the next episode needs (they are
reset with a derived seed; the physics is rebuilt at reset), so :meth:`LockstepTrainer.state_dict` -- the agent's
complete state, the episode counter and the records so far -- is enough to resume bit-identically.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import torch

from famula_lib.checks import check_int
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.exploration import q_entropy

__all__ = ["EpisodeRecord", "LockstepTrainer", "env_seed", "eval_seed", "run_seed"]

_STREAM_AGENT, _STREAM_ENV, _STREAM_EVAL = 0, 1, 2
POSITION_BINS = 8  # the fingertip-position histogram is POSITION_BINS x POSITION_BINS cells over the operating area


def _derive(seed: int, *key: int) -> int:
    check_int(seed, "seed", 0)
    return int(np.random.SeedSequence(int(seed), spawn_key=tuple(int(k) for k in key)).generate_state(1)[0])


def run_seed(seed: int, run_id: int) -> int:
    """The seed of run ``run_id``'s agent (weights, replay, exploration, dropout streams)."""
    return _derive(seed, run_id, _STREAM_AGENT)


def env_seed(seed: int, run_id: int, episode: int, reset: int = 0) -> int:
    """The reset seed of run ``run_id``'s environment at training episode ``episode`` (``reset`` > 0 only for an
    environment that ends within an episode and is reset again, as the reference learner's may; the lock-step
    trainer's episodes are its environments' own)."""
    return _derive(seed, run_id, _STREAM_ENV, episode, reset)


def eval_seed(seed: int, run_id: int, episode: int) -> int:
    """The reset seed of run ``run_id``'s greedy evaluation episode after training episode ``episode``."""
    return _derive(seed, run_id, _STREAM_EVAL, episode, 0)  # the key's 0: the first (and only) reset of the episode


@dataclass
class EpisodeRecord:
    """What one episode of R runs produced; arrays have one entry per run."""

    episode: int  # 0-based index of the training episode
    scores: np.ndarray  # training score: % of the episode's steps in which a hand moved
    returns: np.ndarray  # undiscounted sum of the episode's rewards
    mean_loss: np.ndarray  # mean TD loss of the episode's updates (nan where none was made)
    mean_entropy: np.ndarray  # mean eq. 11 entropy of softmax(Q) over the states acted in
    greedy_scores: np.ndarray | None  # score of a greedy evaluation episode after this one, if asked
    seconds: float  # wall-clock time of the episode (and its evaluation)
    # on the clock table only (None for other environments):
    positions: np.ndarray | None = None  # (R, B, B) visit counts of the fingertip over the area, B = POSITION_BINS
    entropy_near: np.ndarray | None = None  # mean eq. 11 entropy in states with the fingertip near a hand (nan: none)
    entropy_far: np.ndarray | None = None  # ... and in all other states

    def to_dict(self) -> dict:
        out = {"episode": self.episode, "seconds": self.seconds}
        for name in ("scores", "returns", "mean_loss", "mean_entropy", "greedy_scores", "positions", "entropy_near",
                     "entropy_far"):
            v = getattr(self, name)
            out[name] = None if v is None else v.tolist()
        return out


def _default_env_factory(env_kwargs: dict, steps_per_episode: int) -> Callable[[], object]:
    """``gymnasium.make(env_id, **env_kwargs)`` without wrappers: the learner knows the environment by its registered
    id only (``famula/ClockTable-v0`` unless ``env_kwargs`` names another under ``"id"``), which whoever made the
    ``env_kwargs`` has registered (``import famula_lib`` registers the clock table; the experiments pass a factory)."""
    import gymnasium as gym

    kwargs = dict(env_kwargs)
    env_id = kwargs.pop("id", "famula/ClockTable-v0")
    kwargs.setdefault("max_steps", steps_per_episode)

    def make():
        return gym.make(env_id, disable_env_checker=True, **kwargs).unwrapped

    return make


class LockstepTrainer:
    """R runs of one setting, trained in lock-step, one episode at a time.

    Args:
        config: the learner's hyperparameters.
        env_kwargs: keyword arguments of :class:`famula_lib.world.env.ClockTableEnv` (``n_rays``, ``rewards``, ...).
        n_runs: R; runs ``0 .. R-1`` unless ``run_ids`` names them.
        seed: the setting's seed; every run's streams derive from (seed, run id).
        run_ids: which runs of the setting these are (to train a subset, e.g. run 7 alone: ``[7]``).
        steps_per_episode: time-steps per episode (the paper: 1500).
        eval_greedy: after each training episode, also play one greedy episode per run (not learned from).
        env_factory: ``() -> env`` building one environment (default: the registered ``famula/ClockTable-v0`` made
            with ``env_kwargs``, see ``_default_env_factory``); any object with Gymnasium's ``reset(seed=...)`` and
            ``step(action)``; ``info["moving"]`` feeds the score.
        compile, target_cache: passed to :class:`~famula_lib.learner.agent.DoubleDQN`.
        torch_threads: ``torch.set_num_threads`` for this process (default 1: the update's small matmuls do not scale
            over threads, and runs scale over processes instead); ``None`` leaves torch's setting alone.
        env_factories: one factory per run instead of ``env_factory`` -- a *group* of tasks trained in one batch
            (runs of several worlds or reward schemes that share the learner's config); ``run_ids`` may then repeat
            (run 0 of one task beside run 0 of another): each run still equals itself trained alone.
        timings: a dict to accumulate seconds per phase into (``env``, ``act``, ``observe``, ``learn``, and within
            ``learn`` ``replay_sample`` and ``update``), or ``None``.
        autoreset: an environment whose episode ends (terminated or truncated) before the trainer's does is reset at
            once, with ``env_seed(seed, run, episode, reset=k)`` for its k-th reset within the trainer's episode, and
            the run goes on: the trainer's episode is then a block of ``steps_per_episode`` steps holding the task's
            own episodes (a task that ends on success, such as setting the clock). Off (the paper's protocol): an
            early end is an error.
        recorder: an object whose ``step(run_index, info, terminated, truncated)`` is called after every environment
            step of every run (the task's own readings, which the learner does not know) and ``end_episode(episode)``
            after each training episode; ``None`` for none.
        learning: ``False`` acts with the exploration schedule but stores no transition and makes no update (a frozen
            network's episodes).
    """

    def __init__(
        self,
        config: DQNConfig,
        env_kwargs: dict | None = None,
        n_runs: int | None = None,
        seed: int = 0,
        run_ids: Sequence[int] | None = None,
        steps_per_episode: int = 1500,
        eval_greedy: bool = False,
        env_factory: Callable[[], object] | None = None,
        compile: bool = False,
        target_cache: bool | None = None,
        timings: dict | None = None,
        torch_threads: int | None = 1,
        env_factories: Sequence[Callable[[], object]] | None = None,
        autoreset: bool = False,
        recorder: object | None = None,
        learning: bool = True,
    ) -> None:
        if run_ids is None:
            if n_runs is None:
                raise ValueError("give n_runs or run_ids")
            check_int(n_runs, "the number of runs R", 1)
            run_ids = list(range(int(n_runs)))
        run_ids = [int(r) for r in run_ids]
        if n_runs is not None and n_runs != len(run_ids):
            raise ValueError(f"n_runs = {n_runs} does not match {len(run_ids)} run_ids")
        if env_factories is not None and len(env_factories) != len(run_ids):
            raise ValueError(f"env_factories needs one factory per run: {len(run_ids)} runs, {len(env_factories)} given")
        distinct = env_factories is not None or len(set(run_ids)) == len(run_ids)  # one id per task of a group
        if not run_ids or not distinct or min(run_ids) < 0:
            raise ValueError(f"run_ids must be distinct integers >= 0, at least one, got {run_ids}")
        check_int(steps_per_episode, "steps_per_episode", 1)
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        self.config, self.seed, self.run_ids = config, int(seed), run_ids
        self.steps_per_episode, self.eval_greedy = int(steps_per_episode), bool(eval_greedy)
        if env_factories is None:
            make = env_factory if env_factory is not None else _default_env_factory(env_kwargs or {}, steps_per_episode)
            env_factories = [make] * len(run_ids)
        self.envs = [make() for make in env_factories]
        self.eval_envs = [make() for make in env_factories] if eval_greedy else []
        obs, _ = self.envs[0].reset(seed=env_seed(self.seed, run_ids[0], 0))
        obs_dim = int(np.asarray(obs).shape[-1])
        n_actions = int(getattr(getattr(self.envs[0], "action_space", None), "n", 6))
        self.seeds = [run_seed(self.seed, r) for r in run_ids]
        self.agent = DoubleDQN(config, len(run_ids), obs_dim, n_actions, seeds=self.seeds, compile=compile,
                               target_cache=target_cache)
        self.episode = 0  # training episodes completed
        self.records: list[EpisodeRecord] = []
        self.timings = timings
        self.agent.timings = timings
        self.autoreset, self.recorder, self.learning = bool(autoreset), recorder, bool(learning)

    @property
    def n_runs(self) -> int:
        return len(self.run_ids)

    def _reset(self, envs, seeds) -> np.ndarray:
        obs = np.empty((self.n_runs, self.agent.obs_dim), dtype=np.float32)
        self._last_infos = [{} for _ in envs]
        for i, (env, s) in enumerate(zip(envs, seeds)):
            obs[i], info = env.reset(seed=s)
            self._last_infos[i] = dict(info)
        return obs

    def run_episode(self) -> EpisodeRecord:
        """Train every run for one episode (and evaluate it greedily if asked); returns its record."""
        t_start = time.perf_counter()
        agent, envs, n, T = self.agent, self.envs, self.n_runs, self.steps_per_episode
        e = self.episode
        obs = self._reset(envs, [env_seed(self.seed, r, e) for r in self.run_ids])
        next_obs = np.empty_like(obs)
        rewards = np.empty(n, dtype=np.float32)
        terminated = np.zeros(n, dtype=np.float32)
        ended = np.zeros(n, dtype=bool)
        resets = np.zeros(n, dtype=np.int64)
        moving = np.zeros((n, T), dtype=bool)
        returns = np.zeros(n)
        loss_sum, loss_n = np.zeros(n), 0
        entropy_sum = torch.zeros(n)
        # Where the agent is, and whether it is near an object, in each state acted in -- as the environment reports
        # them in ``info`` (the clock table: ``fingertip_position`` in m within ``area_size``, and ``near_hand``).
        # An environment that reports neither gets no such records; the learner knows no clock.
        infos = self._last_infos
        tracked = all("fingertip_position" in inf and "near_hand" in inf for inf in infos)
        B = POSITION_BINS
        positions = np.zeros((n, B, B), dtype=np.int64)
        near = np.zeros(n, dtype=bool)
        near_sum, near_n = np.zeros(n), np.zeros(n)
        far_sum, far_n = np.zeros(n), np.zeros(n)
        if tracked:
            width, height = infos[0]["area_size"]
            sx, sy = B / width, B / height
        tm = self.timings
        clock = time.perf_counter
        for t in range(T):
            t0 = clock()
            actions, _ = agent.act(obs, e + t / T)
            entropy = q_entropy(agent.last_q)
            entropy_sum += entropy
            if tracked:  # where the fingertip is, and whether it is near a hand, in the state acted in
                for i, inf in enumerate(infos):
                    x, y = inf["fingertip_position"]
                    positions[i, min(max(int(x * sx), 0), B - 1), min(max(int(y * sy), 0), B - 1)] += 1
                    near[i] = inf["near_hand"]
                ent = entropy.numpy()
                near_sum += np.where(near, ent, 0.0)
                near_n += near
                far_sum += np.where(near, 0.0, ent)
                far_n += ~near
            t1 = clock()
            for i, env in enumerate(envs):
                o, r, term, trunc, info = env.step(int(actions[i]))
                infos[i] = info
                next_obs[i] = o
                rewards[i] = r
                terminated[i] = term
                ended[i] = term or trunc
                moving[i, t] = bool(info.get("moving", False))
                if self.recorder is not None:
                    self.recorder.step(i, info, bool(term), bool(trunc))
            t2 = clock()
            if self.learning:
                agent.observe(obs, actions, rewards, next_obs, terminated)
            t3 = clock()
            loss = agent.learn() if self.learning else None
            t4 = clock()
            if loss is not None:
                loss_sum += loss
                loss_n += 1
            returns += rewards
            obs, next_obs = next_obs, obs
            if t + 1 < T and ended.any():
                if not self.autoreset:
                    self._ended_early(int(np.flatnonzero(ended)[0]), t)
                for i in np.flatnonzero(ended):  # the task's episode ended: its next one starts now
                    resets[i] += 1
                    obs[i], info = envs[i].reset(seed=env_seed(self.seed, self.run_ids[i], e, int(resets[i])))
                    infos[i] = dict(info)
            if tm is not None:
                tm["act"] = tm.get("act", 0.0) + (t1 - t0)
                tm["env"] = tm.get("env", 0.0) + (t2 - t1)
                tm["observe"] = tm.get("observe", 0.0) + (t3 - t2)
                tm["learn"] = tm.get("learn", 0.0) + (t4 - t3)
        greedy = self.evaluate_greedy(e) if self.eval_greedy else None
        with np.errstate(invalid="ignore"):
            mean_loss = loss_sum / loss_n if loss_n else np.full(n, np.nan)
        record = EpisodeRecord(
            episode=e, scores=100.0 * moving.mean(axis=1), returns=returns, mean_loss=mean_loss,
            mean_entropy=(entropy_sum / T).numpy().astype(np.float64), greedy_scores=greedy,
            seconds=time.perf_counter() - t_start,
        )
        if tracked:
            with np.errstate(invalid="ignore", divide="ignore"):
                record.positions = positions
                record.entropy_near = np.where(near_n > 0, near_sum / np.maximum(near_n, 1), np.nan)
                record.entropy_far = np.where(far_n > 0, far_sum / np.maximum(far_n, 1), np.nan)
        self.records.append(record)
        if self.recorder is not None:
            self.recorder.end_episode(e)
        self.episode += 1
        return record

    def evaluate_greedy(self, episode: int | None = None) -> np.ndarray:
        """Score of one greedy episode (eq. 9, no exploration, no learning) per run, on the evaluation environments,
        reset with ``eval_seed(seed, run, episode)``."""
        if not self.eval_envs:  # evaluating on the training environments would disturb them: refuse
            raise RuntimeError("greedy evaluation needs its own environments: build the trainer with eval_greedy=True")
        e = self.episode if episode is None else episode
        n, T = self.n_runs, self.steps_per_episode
        obs = self._reset(self.eval_envs, [eval_seed(self.seed, r, e) for r in self.run_ids])
        moving = np.zeros((n, T), dtype=bool)
        for t in range(T):
            actions = self.agent.greedy(obs)
            for i, env in enumerate(self.eval_envs):
                o, _, term, trunc, info = env.step(int(actions[i]))
                obs[i] = o
                moving[i, t] = bool(info.get("moving", False))
                if (term or trunc) and t + 1 < T:
                    self._ended_early(i, t)
        return 100.0 * moving.mean(axis=1)

    def _ended_early(self, i: int, t: int) -> None:
        raise RuntimeError(
            f"run {self.run_ids[i]}'s environment ended at step {t + 1} of an episode of {self.steps_per_episode}: "
            f"the trainer's episode is the environment's, so it must last steps_per_episode steps (the clock table: "
            f"max_steps = steps_per_episode, which the default factory sets)")

    def episodes(self, n: int) -> Iterator[EpisodeRecord]:
        """Train ``n`` more episodes, yielding each record; between two yields the trainer is at an episode boundary,
        where :meth:`state_dict` may be taken (a checkpoint, a progress bar)."""
        check_int(n, "episodes", 0)
        for _ in range(int(n)):
            yield self.run_episode()

    # ------------------------------------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        """The agent's complete state, the episode counter and the records: all a resumed trainer needs (taken at an
        episode boundary)."""
        return {
            "seed": self.seed, "run_ids": list(self.run_ids), "steps_per_episode": self.steps_per_episode,
            "episode": self.episode, "agent": self.agent.state_dict(),
            "records": [r.to_dict() for r in self.records],
        }

    def load_state_dict(self, state: dict) -> None:
        for key in ("seed", "run_ids", "steps_per_episode"):
            mine = getattr(self, key)
            if state[key] != mine:
                raise ValueError(f"trainer state does not match: {key} is {state[key]!r}, expected {mine!r}")
        self.agent.load_state_dict(state["agent"])
        self.episode = int(state["episode"])
        self.records = [
            EpisodeRecord(
                episode=d["episode"], scores=np.asarray(d["scores"]), returns=np.asarray(d["returns"]),
                mean_loss=np.asarray(d["mean_loss"], dtype=float), mean_entropy=np.asarray(d["mean_entropy"]),
                greedy_scores=None if d["greedy_scores"] is None else np.asarray(d["greedy_scores"]),
                seconds=d["seconds"],
                **{k: None if d.get(k) is None else np.asarray(d[k], dtype=float if k != "positions" else np.int64)
                   for k in ("positions", "entropy_near", "entropy_far")},
            )
            for d in state["records"]
        ]

