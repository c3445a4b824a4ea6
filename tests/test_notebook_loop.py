"""Notebook 03's editable training loop (issue "course", item 2): the cell that defines ``train_loop``, as committed,
trains exactly as ``famula_lib.learner.reference.train_reference`` does; and the agent it returns can be watched
(``reference_run.watch``), greedily, with learning off and on."""

from __future__ import annotations

import ast

import numpy as np
import pytest

from famula_lib.experiments.runs.records import REPO_ROOT
from famula_lib.experiments.studies.reference_run import save_gif, teaching_config, watch, world_env_factory
from famula_lib.learner.reference import RECORD_FIELDS, ReferenceDQN, train_reference
from famula_lib.world.recording import ClockRecorder

NOTEBOOK = REPO_ROOT / "notebooks" / "03_q_network.py"


def _loop_cell() -> str:
    cells = NOTEBOOK.read_text().split("\n# %%")
    found = [c.split("\n", 1)[1] for c in cells if "\ndef train_loop(" in c]
    assert len(found) == 1, "notebook 03 has one cell that defines train_loop"
    return found[0]


@pytest.fixture(scope="module")
def train_loop():
    source = _loop_cell()
    ast.parse(source)
    import time

    namespace: dict = {"np": np, "time": time}  # what the notebook imported before the cell
    exec(compile(source, str(NOTEBOOK), "exec"), namespace)  # noqa: S102 (the cell as the notebook runs it)
    return namespace["train_loop"]


def test_the_notebooks_loop_trains_as_train_reference_does(train_loop):
    config = teaching_config(learning_starts=20, tau=25)
    make_env = world_env_factory("drive_100mN", 60)
    ours, agent = train_loop(config, make_env, 2, 60, seed=3)
    reference = train_reference(config, make_env, 2, 60, seed=3, recorder=ClockRecorder())
    assert isinstance(agent, ReferenceDQN) and set(ours) == set(RECORD_FIELDS)
    for name in RECORD_FIELDS:
        if name != "seconds":
            np.testing.assert_array_equal(ours[name], reference[name], err_msg=name)
    assert ours["updates"][-1] > 0


def test_the_trained_agent_can_be_watched_with_learning_off_and_on(train_loop, tmp_path):
    import copy

    import torch

    _, agent = train_loop(teaching_config(learning_starts=20, tau=25), world_env_factory("drive_100mN", 40), 1, 40)
    before = {k: v.clone() for k, v in agent.q.state_dict().items()}
    frames, score, updates = watch(agent, world_env_factory("drive_100mN", 40), 40, seed=5, every=10)
    assert len(frames) == 5 and frames[0].size == (240, 240) and 0 <= score <= 100 and updates == 0
    assert all(torch.equal(v, before[k]) for k, v in agent.q.state_dict().items())  # learning off: unchanged
    again = watch(agent, world_env_factory("drive_100mN", 40), 40, seed=5, every=10)[1]
    assert again == score  # greedy and frozen: the same episode
    learner = copy.deepcopy(agent)
    _, _, learned = watch(learner, world_env_factory("drive_100mN", 40), 40, seed=5, learning=True)
    assert learned > 0 and not all(torch.equal(v, before[k]) for k, v in learner.q.state_dict().items())
    gif = save_gif(frames, tmp_path / "a" / "watch.gif")
    from PIL import Image

    with Image.open(gif) as img:
        assert img.format == "GIF" and img.n_frames == 5
