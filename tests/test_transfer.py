"""The transfer experiment of issue "set the clock" (famula_lib/experiments/beyond/): the familiarised networks
widened for the task act exactly as before; the task's episodes are counted per block; every outcome of the
pre-registered rule on synthetic areas."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from famula_lib.experiments.beyond.familiarised import widen
from famula_lib.experiments.beyond.transfer import (
    SMALLEST_EFFECT,
    TrialRecorder,
    area_under_curve,
    success_rates,
    transfer_verdict,
)
from famula_lib.learner.network import StackedQNetwork


def test_a_widened_network_gives_exactly_the_familiarised_q_values_whatever_the_new_inputs():
    net = StackedQNetwork(3, 10, generators=[torch.Generator().manual_seed(s) for s in range(3)])
    with torch.no_grad():
        net.running_mean.uniform_(0.1, 0.4)
        net.running_var.uniform_(0.01, 0.05)
    one = {k: (v[1].clone() if v.dim() else v.clone()) for k, v in net.state_dict().items()}
    wide = StackedQNetwork(1, 14)
    wide.load_state_dict({k: (v[None] if v.dim() else v) for k, v in widen(one, 4).items()})
    states = torch.rand(1, 50, 10) * 0.5
    extra = torch.randn(1, 50, 4) * 3.0
    narrow = StackedQNetwork(1, 10)
    narrow.load_state_dict({k: (v[None] if v.dim() else v) for k, v in one.items()})
    assert torch.equal(wide(torch.cat([states, extra], dim=2)), narrow(states))  # bit for bit
    with pytest.raises(ValueError):
        widen(one, -1)


class Trials:
    """Episodes of a fixed length that succeed on odd resets; the recorder is fed as the trainer feeds it."""

    def __init__(self, length):
        self.length, self.t, self.k = length, 0, 0

    def step(self):
        self.t += 1
        if self.t == self.length:
            self.t, self.k = 0, self.k + 1
            return {"success": self.k % 2 == 1}, self.k % 2 == 1, self.k % 2 == 0
        return {"success": False}, False, False


def test_the_recorder_counts_the_tasks_episodes_per_block():
    rec, envs = TrialRecorder(2), [Trials(4), Trials(5)]
    for _ in range(2):  # two blocks of 10 steps
        rec.begin([{}, {}])
        for _ in range(10):
            for i, env in enumerate(envs):
                info, term, trunc = env.step()
                rec.step(i, info, term, trunc)
        assert rec.end()["trials"].shape == (2,)
        envs = [Trials(4), Trials(5)]  # each block starts with fresh episodes, as the trainer resets
    rec.begin([{}, {}], greedy=True)  # a greedy block is not counted
    rec.step(0, {"success": True}, True, False)
    assert rec.end() == {}
    a = rec.arrays()
    # run 0: episodes end at 4 (success), 8 (not); a third runs from 9: 3 started, 1 set in 4 steps
    # run 1: ends at 5 (success) and 10, the block's last step: 2 started, 1 set in 5 steps
    assert a["trials"].tolist() == [[3, 3], [2, 2]] and a["successes"].tolist() == [[1, 1], [1, 1]]
    assert a["success_steps"].tolist() == [[4, 4], [5, 5]]
    np.testing.assert_allclose(success_rates(a), [[1 / 3, 1 / 3], [0.5, 0.5]])
    np.testing.assert_allclose(area_under_curve(a), [1 / 3, 0.5])


@pytest.mark.parametrize(("shift", "spread", "verdict"), [(0.2, 0.05, "reproduced"), (-0.2, 0.05, "not reproduced"),
                                                          (0.0, 0.02, "not reproduced"), (0.03, 0.2, "inconclusive"),
                                                          (0.025, 0.01, "not reproduced")])  # above 0, too small
def test_every_outcome_of_the_transfer_rule(shift, spread, verdict):
    rng = np.random.default_rng(1)
    scratch = rng.uniform(0.2, 0.4, 17)
    noise = rng.standard_normal(17)
    noise = (noise - noise.mean()) / noise.std(ddof=1)
    got, c = transfer_verdict(scratch + shift + spread * noise, scratch)
    assert got == verdict, c
    assert c.difference == pytest.approx(shift)
    assert SMALLEST_EFFECT == 0.05
    with pytest.raises(ValueError):
        transfer_verdict(scratch[:5], scratch)


def test_the_rule_that_fixes_the_number_of_blocks():
    from famula_lib.experiments.beyond.transfer import blocks_from_pilot

    rise = np.minimum(np.arange(60) / 25, 1.0) * 0.6  # reaches its plateau of 0.6 at block 25
    assert blocks_from_pilot(np.stack([rise, rise])) == 30  # 80 % of 0.6 smoothed over 5 blocks: block 24 -> 30
    assert blocks_from_pilot(np.zeros((4, 40))) == 40  # never sets the clock: the pilot's length
    assert blocks_from_pilot(np.full((4, 40), 0.3)) == 20  # flat from the start: at least 20
    with pytest.raises(ValueError):
        blocks_from_pilot(np.zeros((4, 5)))


def test_the_familiarised_arm_starts_as_the_familiarised_network_and_the_arms_record(tmp_path):
    from famula_lib.experiments.beyond.transfer import load_arm, make_trainer, run_arm, transfer_spec
    from famula_lib.experiments.registry.spec import RunSpec

    source = StackedQNetwork(2, 10, generators=[torch.Generator().manual_seed(s) for s in (8, 9)])
    with torch.no_grad():
        source.running_mean.uniform_(0.1, 0.4)
    payload = {"obs_dim": 10, "runs": {8 + r: {k: (v[r].clone() if v.dim() else v.clone())
                                                for k, v in source.state_dict().items()} for r in range(2)}}
    trainer = make_trainer("familiarised", "minute", [8, 9], networks=payload, compile=False, steps=60)
    obs = trainer._reset(trainer.envs, [1, 2])
    assert obs.shape == (2, 14)
    q_task = trainer.agent.q_values(obs)
    q_source = source(torch.as_tensor(obs[:, None, :10]), mode="running")[:, 0].detach().numpy()
    assert np.array_equal(q_task, q_source)  # at step 0 it acts exactly as the familiarised network did
    scratch = make_trainer("scratch", "minute", [8, 9], compile=False, steps=60)
    assert not np.array_equal(scratch.agent.q_values(obs), q_source)
    folder = run_arm("frozen", "minute", 2, (8, 9), out=tmp_path, networks=payload, compile=False, progress=False,
                     steps=60)
    arrays = load_arm("frozen", "minute", tmp_path)
    assert folder.name == "frozen" and arrays["trials"].shape == (2, 2) and (arrays["trials"] >= 1).all()
    spec = RunSpec.from_json(json.loads((folder / "meta.json").read_text())["spec"])  # the record's whole spec
    assert spec == transfer_spec("minute", (8, 9), 2, steps=60) and spec.task == "set_clock_min"
    assert (spec.protocol.runs, spec.protocol.episodes, spec.protocol.steps_per_episode) == (2, 2, 60)
    assert spec.dqn == trainer.config and spec.dqn.replay_capacity == 100_000  # the familiarised networks' learner
    from famula_lib.experiments.beyond.clock_play import watch

    frames, done = watch("frozen", "minute", "3:15", steps=30, every=10, out=tmp_path)  # its best run's network
    assert len(frames) == 4 and frames[0].size == (240, 240) and done["steps"] <= 30
    assert len(done["errors_deg"]) == 2
    with pytest.raises(FileNotFoundError, match="run the arm first"):
        watch("scratch", "minute", "3:15", out=tmp_path)
    assert run_arm("frozen", "minute", 2, (8, 9), out=tmp_path, networks=payload, compile=False, progress=False,
                   steps=60) == folder  # found done, not trained again
    with pytest.raises(ValueError, match="unknown arm"):
        make_trainer("warm", "minute", [8])
    with pytest.raises(ValueError, match="no familiarised network"):
        make_trainer("familiarised", "minute", [3], networks=payload, compile=False, steps=60)


def test_the_section_and_notebook_09_tell_the_verdict_from_the_arms_records(tmp_path):
    import json

    from famula_lib.experiments.beyond.transfer import arm_folder
    from famula_lib.experiments.paper.transfer_report import (
        TRANSFER_HEADING,
        arms_figure,
        play_gif,
        transfer_answer,
        transfer_markdown,
    )

    assert transfer_answer("minute", tmp_path) is None
    assert "Not answered yet" in transfer_markdown(tmp_path)[2]
    rng = np.random.default_rng(0)
    for arm, p in (("familiarised", 0.6), ("scratch", 0.3), ("frozen", 0.05)):
        folder = arm_folder(arm, "minute", tmp_path)
        folder.mkdir(parents=True)
        trials = np.full((17, 20), 4)
        successes = rng.binomial(4, p, (17, 20))
        np.savez(folder / "records.npz", trials=trials, successes=successes, success_steps=successes * 300)
        (folder / "meta.json").write_text(json.dumps({"arm": arm}))
    answer = transfer_answer("minute", tmp_path)
    assert answer.startswith("Setting the clock (level 'minute', beyond the paper): familiarisation speeds learning")
    assert "(reproduced: " in answer and "17 runs" in answer and "frozen" in answer
    lines = transfer_markdown(tmp_path)
    assert lines[0].startswith(TRANSFER_HEADING) and lines[2] == answer
    assert "| minute | familiarised | 17 x 20 |" in "\n".join(lines)
    assert len(arms_figure("minute", tmp_path).axes[0].lines) == 3
    gif, told = play_gif("familiarised", "minute", "4:30", False, out=tmp_path)
    assert gif is None and told.startswith("Nothing to watch yet")
