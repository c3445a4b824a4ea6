"""The training protocol of Section V, for R runs in lock-step: episodes of 1500 steps, one update per step.

"Each setting is trained for 100 episodes, where every episode is a complete run of the simulation scenario for 1500
time-steps ... we ran each experiment 25 times." :class:`LockstepTrainer` advances R runs together -- R environments
(stepped one after another in a Python loop; ~25-40 us each) and one :class:`~famula_lib.learner.agent.DoubleDQN` of R
networks -- and yields one :class:`EpisodeRecord` per episode: every run's return, mean TD loss and mean Q-value
entropy (eq. 11), and what the task's recorder read of the episode (:mod:`famula_lib.learner.recording`): its score
and the task's other readings, and, if asked, the score of a greedy evaluation episode of the network as it stands.

**The task is the caller's.** The trainer is handed an environment factory (``() -> env`` with Gymnasium's ``reset``,
``step`` and a discrete ``action_space``) and a recorder; it knows nothing of what either is. The experiments hand it
the clock table's (:func:`famula_lib.experiments.registry.worlds.clock_env_factory`,
:class:`famula_lib.world.recording.ClockRecorder`).

**Seeds** (:mod:`famula_lib.learner.streams`): run ``run_id``'s agent gets ``run_seed(seed, run_id)``, its
environment is reset at the start of episode e with ``env_seed(seed, run_id, e)`` and its greedy evaluation episode
with ``eval_seed``. So run 7 of a batch of 25 is the same run as run 7 trained alone (``run_ids=[7]``).

**Checkpoints** (issue 4): at an episode boundary the environments hold nothing that the next episode needs (they are
reset with a derived seed; the physics is rebuilt at reset), so :meth:`LockstepTrainer.state_dict` -- the agent's
complete state, the episode counter and the records so far -- is enough to resume bit-identically.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch

from famula_lib.checks import check_int
from famula_lib.learner.agent import DoubleDQN
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.exploration import q_entropy
from famula_lib.learner.recording import Recorder
from famula_lib.learner.streams import env_seed, eval_seed, run_seed

__all__ = ["EpisodeRecord", "LockstepTrainer"]

_OWN = ("scores", "returns", "mean_loss", "mean_entropy", "greedy_scores")  # the per-run arrays of every record


@dataclass
class EpisodeRecord:
    """What one episode of R runs produced; arrays have one entry per run (along their first axis)."""

    episode: int  # 0-based index of the training episode
    scores: np.ndarray | None  # the task's score of the episode, as its recorder read it (None: it reads none)
    returns: np.ndarray  # undiscounted sum of the episode's rewards
    mean_loss: np.ndarray  # mean TD loss of the episode's updates (nan where none was made)
    mean_entropy: np.ndarray  # mean eq. 11 entropy of softmax(Q) over the states acted in
    greedy_scores: np.ndarray | None  # the task's score of a greedy evaluation episode after this one, if asked
    seconds: float  # wall-clock time of the episode (and its evaluation)
    readings: dict[str, np.ndarray] = field(default_factory=dict)  # the recorder's other readings, by name

    def arrays(self) -> dict[str, np.ndarray | None]:
        """Every per-run array by name: the record's own and the recorder's readings."""
        return {**{name: getattr(self, name) for name in _OWN}, **self.readings}

    def to_dict(self) -> dict:
        """Plain lists, one key per array (the readings beside the record's own: a checkpoint's form)."""
        out = {"episode": self.episode, "seconds": self.seconds}
        for name, v in self.arrays().items():
            out[name] = None if v is None else v.tolist()
        return out

    @classmethod
    def from_dict(cls, d: dict) -> EpisodeRecord:
        """The record of :meth:`to_dict`'s form (integer readings stay integer: a histogram's counts)."""

        def array(v):
            return None if v is None else np.asarray(v)

        readings = {k: array(v) for k, v in d.items() if k not in (*_OWN, "episode", "seconds") and v is not None}
        return cls(episode=d["episode"], scores=array(d["scores"]), returns=np.asarray(d["returns"]),
                   mean_loss=np.asarray(d["mean_loss"], dtype=float), mean_entropy=np.asarray(d["mean_entropy"]),
                   greedy_scores=array(d["greedy_scores"]), seconds=d["seconds"],
                   readings={k: v.astype(np.int64 if v.dtype.kind in "iub" else float) for k, v in readings.items()})


class LockstepTrainer:
    """R runs of one setting, trained in lock-step, one episode at a time.

    Args:
        config: the learner's hyperparameters.
        env_factory: ``() -> env`` building one environment: any object with Gymnasium's ``reset(seed=...)``,
            ``step(action)`` and a discrete ``action_space`` (the experiments: the clock table of a world, whose
            episodes last ``steps_per_episode`` steps).
        n_runs: R; runs ``0 .. R-1`` unless ``run_ids`` names them.
        seed: the setting's seed; every run's streams derive from (seed, run id).
        run_ids: which runs of the setting these are (to train a subset, e.g. run 7 alone: ``[7]``).
        steps_per_episode: time-steps per episode (the paper: 1500).
        eval_greedy: after each training episode, also play one greedy episode per run (not learned from).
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
        recorder: the task's recorder (:mod:`famula_lib.learner.recording`), called around every step of every run,
            training and greedy; ``None``: none (the records then hold no score and no readings).
        learning: ``False`` acts with the exploration schedule but stores no transition and makes no update (a frozen
            network's episodes).
    """

    def __init__(
        self,
        config: DQNConfig,
        env_factory: Callable[[], object] | None = None,
        n_runs: int | None = None,
        seed: int = 0,
        run_ids: Sequence[int] | None = None,
        steps_per_episode: int = 1500,
        eval_greedy: bool = False,
        compile: bool = False,
        target_cache: bool | None = None,
        timings: dict | None = None,
        torch_threads: int | None = 1,
        env_factories: Sequence[Callable[[], object]] | None = None,
        autoreset: bool = False,
        recorder: Recorder | None = None,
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
        group = env_factories is not None  # a group of tasks: one factory per run, run ids may repeat
        if not group:
            if env_factory is None:
                raise ValueError("give env_factory (or env_factories, one per run): the trainer knows no environment "
                                 "of its own, the task's side supplies it")
            env_factories = [env_factory] * len(run_ids)
        elif len(env_factories) != len(run_ids):
            raise ValueError(f"env_factories needs one factory per run: {len(run_ids)} runs, {len(env_factories)} given")
        distinct = group or len(set(run_ids)) == len(run_ids)
        if not run_ids or not distinct or min(run_ids) < 0:
            raise ValueError(f"run_ids must be distinct integers >= 0, at least one, got {run_ids}")
        check_int(steps_per_episode, "steps_per_episode", 1)
        if torch_threads is not None:
            torch.set_num_threads(int(torch_threads))
        self.config, self.seed, self.run_ids = config, int(seed), run_ids
        self.steps_per_episode, self.eval_greedy = int(steps_per_episode), bool(eval_greedy)
        self.envs = [make() for make in env_factories]
        self.eval_envs = [make() for make in env_factories] if eval_greedy else []
        obs, _ = self.envs[0].reset(seed=env_seed(self.seed, run_ids[0], 0))
        obs_dim = int(np.asarray(obs).shape[-1])
        n_actions = int(self.envs[0].action_space.n)
        self.seeds = [run_seed(self.seed, r) for r in run_ids]
        self.agent = DoubleDQN(config, len(run_ids), obs_dim, n_actions, seeds=self.seeds, compile=compile,
                               target_cache=target_cache)
        self.episode = 0  # training episodes completed
        self.records: list[EpisodeRecord] = []
        self.timings = timings
        self.agent.timings = timings
        self.autoreset, self.learning = bool(autoreset), bool(learning)
        self.recorder = recorder if recorder is not None else Recorder()

    @property
    def n_runs(self) -> int:
        return len(self.run_ids)

    def _reset(self, envs, seeds, greedy: bool = False) -> np.ndarray:
        obs = np.empty((self.n_runs, self.agent.obs_dim), dtype=np.float32)
        infos = []
        for i, (env, s) in enumerate(zip(envs, seeds)):
            obs[i], info = env.reset(seed=s)
            infos.append(info)
        self.recorder.begin(infos, greedy)
        return obs

    def run_episode(self) -> EpisodeRecord:
        """Train every run for one episode (and evaluate it greedily if asked); returns its record."""
        t_start = time.perf_counter()
        agent, envs, n, T, recorder = self.agent, self.envs, self.n_runs, self.steps_per_episode, self.recorder
        e = self.episode
        obs = self._reset(envs, [env_seed(self.seed, r, e) for r in self.run_ids], greedy=False)
        next_obs = np.empty_like(obs)
        rewards = np.empty(n, dtype=np.float32)
        terminated = np.zeros(n, dtype=np.float32)
        ended = np.zeros(n, dtype=bool)
        resets = np.zeros(n, dtype=np.int64)
        returns = np.zeros(n)
        loss_sum, loss_n = np.zeros(n), 0
        entropy_sum = torch.zeros(n)
        tm = self.timings
        clock = time.perf_counter
        for t in range(T):
            t0 = clock()
            actions, _ = agent.act(obs, e + t / T)
            entropy = q_entropy(agent.last_q)
            entropy_sum += entropy
            recorder.act(entropy.numpy())  # the task's readings of the state acted in (the clock's: where, how near)
            t1 = clock()
            for i, env in enumerate(envs):
                o, r, term, trunc, info = env.step(int(actions[i]))
                next_obs[i] = o
                rewards[i] = r
                terminated[i] = term
                ended[i] = term or trunc
                recorder.step(i, info, bool(term), bool(trunc))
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
                    recorder.restart(int(i), info)
            if tm is not None:
                tm["act"] = tm.get("act", 0.0) + (t1 - t0)
                tm["env"] = tm.get("env", 0.0) + (t2 - t1)
                tm["observe"] = tm.get("observe", 0.0) + (t3 - t2)
                tm["learn"] = tm.get("learn", 0.0) + (t4 - t3)
        readings = dict(recorder.end())
        greedy = self.evaluate_greedy(e) if self.eval_greedy else None
        with np.errstate(invalid="ignore"):
            mean_loss = loss_sum / loss_n if loss_n else np.full(n, np.nan)
        record = EpisodeRecord(
            episode=e, scores=readings.pop("scores", None), returns=returns, mean_loss=mean_loss,
            mean_entropy=(entropy_sum / T).numpy().astype(np.float64), greedy_scores=greedy,
            seconds=time.perf_counter() - t_start, readings=readings,
        )
        self.records.append(record)
        self.episode += 1
        return record

    def evaluate_greedy(self, episode: int | None = None) -> np.ndarray | None:
        """The task's score of one greedy episode (eq. 9, no exploration, no learning) per run, on the evaluation
        environments, reset with ``eval_seed(seed, run, episode)`` (``None`` where the recorder reads no score)."""
        if not self.eval_envs:  # evaluating on the training environments would disturb them: refuse
            raise RuntimeError("greedy evaluation needs its own environments: build the trainer with eval_greedy=True")
        e = self.episode if episode is None else episode
        T, recorder = self.steps_per_episode, self.recorder
        obs = self._reset(self.eval_envs, [eval_seed(self.seed, r, e) for r in self.run_ids], greedy=True)
        for t in range(T):
            actions = self.agent.greedy(obs)
            for i, env in enumerate(self.eval_envs):
                o, _, term, trunc, info = env.step(int(actions[i]))
                obs[i] = o
                recorder.step(i, info, bool(term), bool(trunc))
                if (term or trunc) and t + 1 < T:
                    self._ended_early(i, t)
        return recorder.end().get("scores")

    def _ended_early(self, i: int, t: int) -> None:
        raise RuntimeError(
            f"run {self.run_ids[i]}'s environment ended at step {t + 1} of an episode of {self.steps_per_episode}: "
            f"the trainer's episode is the environment's, so it must last steps_per_episode steps (make the "
            f"environment's episodes that long, or train with autoreset=True)")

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
        self.records = [EpisodeRecord.from_dict(d) for d in state["records"]]
