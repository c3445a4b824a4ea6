"""The lock-step training loop: shapes, seeds, run subsets, resuming from a checkpoint, and a short training on
the clock table that beats the random policy."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch
from _fakes import Chain

from famula_lib.experiments.registry.worlds import clock_env_factory
from famula_lib.learner.config import DQNConfig
from famula_lib.learner.recording import Recorder
from famula_lib.learner.streams import env_seed, eval_seed, run_seed
from famula_lib.learner.training import LockstepTrainer
from famula_lib.world.recording import POSITION_BINS, ClockRecorder

torch.set_num_threads(1)  # the project's default (one thread per process); 2-core CI


class Paid(Recorder):
    """The chain's score, read by a recorder of the test's own (the trainer knows no task): % of the steps that
    paid, per run."""

    def begin(self, infos, greedy=False):
        self.paid = [[] for _ in infos]

    def step(self, index, info, terminated, truncated):
        self.paid[index].append(info["paid"])

    def end(self):
        return {"scores": np.array([100.0 * np.mean(p) for p in self.paid])}


CONFIG = DQNConfig(gamma=0.9, tau=100, learning_starts=50, anneal_episodes=2.0)


def lockstep(config, episodes=1, **trainer_kwargs) -> SimpleNamespace:
    """``episodes`` episodes of a :class:`LockstepTrainer` (with the :class:`Paid` recorder unless another is given):
    its records' arrays stacked per run and episode ``(R, episodes)``, and the runs' seeds."""
    trainer = LockstepTrainer(config, **{"recorder": Paid(), **trainer_kwargs})
    records = list(trainer.episodes(episodes))
    assert [r.episode for r in records] == list(range(episodes))
    names = ("scores", "returns", "mean_loss", "mean_entropy", *(("greedy_scores",) if trainer.eval_greedy else ()))
    return SimpleNamespace(seeds=trainer.seeds, **{n: np.stack([getattr(r, n) for r in records], axis=1) for n in names})


def test_seeds_are_derived_per_run_and_episode():
    assert run_seed(0, 3) == run_seed(0, 3) != run_seed(0, 4) != run_seed(1, 3)
    assert env_seed(0, 3, 1) != env_seed(0, 3, 2) and env_seed(0, 3, 1) != eval_seed(0, 3, 1)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        run_seed(-1, 0)


def test_the_trainer_records_per_run_per_episode_scores_and_learns_the_chain():
    res = lockstep(CONFIG, n_runs=2, episodes=5, steps_per_episode=200, seed=0, eval_greedy=True, env_factory=Chain)
    assert res.scores.shape == res.greedy_scores.shape == res.returns.shape == (2, 5)
    assert res.mean_loss.shape == (2, 5) and np.all(np.isfinite(res.mean_loss))
    # a score here is the % of steps that paid: random ~6 %, optimal 1 step in 2.5 on average (~40 %)
    np.testing.assert_allclose(res.returns, res.scores * 2.0)
    assert np.all(res.greedy_scores[:, -1] > 30), res.greedy_scores
    assert res.scores[:, -1].mean() > 3 * res.scores[:, 0].mean()
    assert np.all(res.mean_entropy > 0) and np.all(res.mean_entropy <= np.log(6) + 1e-6)


def test_a_run_trained_alone_equals_the_same_run_in_a_batch():
    batch = lockstep(CONFIG, n_runs=3, episodes=2, steps_per_episode=150, seed=4, env_factory=Chain)
    alone = lockstep(CONFIG, run_ids=[2], episodes=2, steps_per_episode=150, seed=4, env_factory=Chain)
    np.testing.assert_array_equal(batch.scores[2], alone.scores[0])
    np.testing.assert_allclose(batch.mean_loss[2], alone.mean_loss[0], rtol=1e-5)
    assert batch.seeds[2] == alone.seeds[0]
    again = lockstep(CONFIG, n_runs=3, episodes=2, steps_per_episode=150, seed=4, env_factory=Chain)
    np.testing.assert_array_equal(batch.mean_loss, again.mean_loss)  # determinism


def test_resume_from_an_episode_boundary_is_bit_identical():
    kwargs = {"n_runs": 2, "seed": 1, "steps_per_episode": 120, "env_factory": Chain, "eval_greedy": True}
    full = LockstepTrainer(CONFIG, **kwargs, recorder=Paid())
    records = list(full.episodes(4))
    part = LockstepTrainer(CONFIG, **kwargs, recorder=Paid())
    list(part.episodes(2))
    state = part.state_dict()
    resumed = LockstepTrainer(CONFIG, **kwargs, recorder=Paid())
    resumed.load_state_dict(state)
    assert resumed.episode == 2 and len(resumed.records) == 2
    later = list(resumed.episodes(2))
    for a, b in zip(records[2:], later):
        assert a.episode == b.episode
        np.testing.assert_array_equal(a.scores, b.scores)
        np.testing.assert_array_equal(a.greedy_scores, b.greedy_scores)
        np.testing.assert_array_equal(a.mean_loss, b.mean_loss)
    other = LockstepTrainer(CONFIG, n_runs=2, seed=2, steps_per_episode=120, env_factory=Chain)
    with pytest.raises(ValueError, match="seed"):
        other.load_state_dict(state)


class EndsEarly(Chain):
    """The chain, truncated after 10 steps."""

    def reset(self, seed=None):
        self.t = 0
        return super().reset(seed)

    def step(self, action):
        self.t += 1
        obs, reward, terminated, _, info = super().step(action)
        return obs, reward, terminated, self.t >= 10, info


def test_episodes_yield_at_episode_boundaries_and_bad_input():
    trainer = LockstepTrainer(CONFIG, n_runs=1, steps_per_episode=60, env_factory=Chain)
    seen = [(trainer.episode, rec.episode) for rec in trainer.episodes(2)]
    assert seen == [(1, 0), (2, 1)]  # each record is yielded with the trainer at the boundary after it
    with pytest.raises(ValueError, match="R must be an integer >= 1"):
        LockstepTrainer(CONFIG, n_runs=0, env_factory=Chain)
    with pytest.raises(ValueError, match="distinct"):
        LockstepTrainer(CONFIG, run_ids=[1, 1], env_factory=Chain)
    with pytest.raises(ValueError, match="episodes must be"):
        list(LockstepTrainer(CONFIG, n_runs=1, env_factory=Chain).episodes(-1))
    with pytest.raises(RuntimeError, match="ended at step 10 of an episode of 20"):  # the episode is the env's
        LockstepTrainer(CONFIG, n_runs=1, steps_per_episode=20, env_factory=EndsEarly).run_episode()
    with pytest.raises(RuntimeError, match="ended at step 10 of an episode of 20"):
        LockstepTrainer(CONFIG, n_runs=1, steps_per_episode=20, env_factory=EndsEarly, eval_greedy=True).evaluate_greedy()
    with pytest.raises(RuntimeError, match="eval_greedy=True"):
        LockstepTrainer(CONFIG, n_runs=1, steps_per_episode=10, env_factory=Chain).evaluate_greedy()
    with pytest.raises(ValueError, match="give env_factory"):  # the trainer has no environment of its own
        LockstepTrainer(CONFIG, n_runs=1)


def test_without_a_recorder_a_record_holds_the_learners_arrays_alone():
    record = LockstepTrainer(CONFIG, n_runs=2, steps_per_episode=30, env_factory=Chain, eval_greedy=True).run_episode()
    assert record.scores is None and record.greedy_scores is None and record.readings == {}
    assert record.returns.shape == record.mean_entropy.shape == (2,)


class Log(Recorder):
    """A recorder: what the trainer hands it (the task's own readings, which the learner does not know)."""

    def __init__(self):
        self.steps, self.ends, self.restarts, self.blocks, self.acts = 0, [], [], [], 0

    def begin(self, infos, greedy=False):
        self.blocks.append((len(infos), greedy))

    def act(self, entropy):
        self.acts += 1
        assert entropy.shape == (2,)

    def step(self, i, info, terminated, truncated):
        self.steps += 1
        if terminated or truncated:
            self.ends.append((i, terminated, truncated))

    def restart(self, i, info):
        self.restarts.append(i)

    def end(self):
        return {"steps": np.full(2, self.steps)}


def test_an_episode_that_ends_early_is_reset_and_recorded_where_the_task_asks_for_it():
    log = Log()
    config = CONFIG.replace(learning_starts=5)
    trainer = LockstepTrainer(config, run_ids=[3, 4], steps_per_episode=25, env_factory=EndsEarly, autoreset=True,
                              recorder=log)
    first = trainer.run_episode()
    assert log.steps == 50 and log.acts == 25 and log.blocks == [(2, False)]
    assert sorted(log.ends) == [(0, False, True), (0, False, True), (1, False, True), (1, False, True)]  # 10, 20
    assert sorted(log.restarts) == [0, 0, 1, 1]  # at 10 and 20; the one at 30 would be the next episode's
    assert first.scores is None and first.readings["steps"].tolist() == [50, 50]  # the recorder's readings, kept
    state = trainer.state_dict()
    trainer.load_state_dict(state)
    assert trainer.records[0].readings["steps"].tolist() == [50, 50]  # and through a checkpoint
    assert trainer.agent.steps == 25 and trainer.agent.updates > 0
    again = LockstepTrainer(config, run_ids=[3, 4], steps_per_episode=25, env_factory=EndsEarly, autoreset=True)
    np.testing.assert_array_equal(again.run_episode().returns, first.returns)  # its resets derive from the seed
    frozen = LockstepTrainer(CONFIG, run_ids=[3], steps_per_episode=60, env_factory=Chain, learning=False)
    frozen.run_episode()
    assert frozen.agent.steps == 0 and frozen.agent.updates == 0 and len(frozen.agent.replay) == 0


# ------------------------------------------------------------------------------------------------- the clock table
ALL_REWARDS = {"n_rays": 5, "rewards": ("goal", "tutoring", "penalty")}


def test_the_loop_runs_on_the_clock_table():
    """One short episode with every reward on famula/ClockTable-v0 (the raw env class, 2 runs) and the clock's
    recorder: shapes, bounds, finite losses, a greedy evaluation and the clock's readings."""
    pytest.importorskip("pymunk")
    cfg = DQNConfig(learning_starts=50)
    trainer = LockstepTrainer(cfg, clock_env_factory(None, 250, **ALL_REWARDS), n_runs=2, steps_per_episode=250,
                              seed=0, eval_greedy=True, recorder=ClockRecorder())
    record = trainer.run_episode()
    assert record.readings["positions"].shape == (2, POSITION_BINS, POSITION_BINS)
    assert record.readings["positions"].sum(axis=(1, 2)).tolist() == [250, 250]  # one visit per state acted in
    assert record.readings["entropy_near"].shape == record.readings["entropy_far"].shape == (2,)
    res = SimpleNamespace(**{k: np.asarray(v)[:, None] for k, v in record.arrays().items()})
    assert res.scores.shape == res.greedy_scores.shape == (2, 1)
    assert np.all((0 <= res.scores) & (res.scores <= 100)) and np.all(np.isfinite(res.mean_loss))
    assert np.all(np.isfinite(res.returns)) and np.all(res.mean_entropy > 1.0)


@pytest.mark.skipif(bool(__import__("os").environ.get("FAMULA_FAST_TESTS")),
                    reason="~1-2 minutes; skipped when FAMULA_FAST_TESTS=1 (a few episodes do not suffice)")
@pytest.mark.long
def test_training_on_the_clock_table_beats_the_random_policy():
    """The teach profile's learner (a replay of 100,000, the temperature annealed over 5 episodes; everything else
    the paper's) with every reward in ``drive_100mN``, 2 runs x 10 episodes of 1500 steps, built as the experiments
    build it (the registry's setting and env factory): the last 3 episodes' training score is far above the random
    policy's. Measured while writing this (seed 1, 2026-12-17, 99 s on 2 busy cores, before the walls'
    containment): the runs left the random policy's ~19 % after 5-7 episodes and scored 44 % over episodes 8-10. The suite's longest test; it replaced one of
    4 runs x 30 episodes in the first world (where learning shows only after ~25 episodes), ~10x its cost."""
    from famula_lib.experiments.registry.settings import TEACH, variant_setting
    from famula_lib.experiments.studies.reference_run import random_band

    setting = variant_setting("goal_tutoring_penalty", TEACH.variant, TEACH.world)
    make = setting.env_factory(TEACH.world, 1500)
    trainer = LockstepTrainer(setting.config(), seed=1, run_ids=[0, 1], steps_per_episode=1500,
                              env_factories=[make, make], recorder=ClockRecorder())
    scores = np.stack([r.scores for r in trainer.episodes(10)], axis=1)
    assert scores.shape == (2, 10)
    trained, random = scores[:, -3:].mean(), random_band(TEACH.world, episodes=5, seed=1).mean
    assert trained > 1.5 * random and trained > random + 10, (trained, random)
