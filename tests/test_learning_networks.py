"""C2 and C3 on networks that learn (issue "robust", item 4): the three twin sweeps' final networks restored from
their kept checkpoints, measured by notebook 03's measurements and read by its rules; driven through the command
line (``python -m famula_lib sweep``, ``python -m famula_lib.experiments.studies.learning_networks``)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from famula_lib.experiments.registry import multiverse_plan as mp
from famula_lib.experiments.studies import learning_networks as ln

PROFILE = "smoke"  # 2 runs x 2 episodes x 100 steps


def _cli(*args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=timeout, check=False)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """The three twins of the best setting, swept at the smoke profile into a scratch results and checkpoint folder."""
    root = tmp_path_factory.mktemp("twins")
    out, ckpt = root / "results", root / "checkpoints"
    for variant in ln.TWINS.values():
        done = _cli("famula_lib", "sweep", "--profile", PROFILE, "--world", ln.WORLD, "--setting",
                    "goal_tutoring_penalty", "--variant", variant, "--seed", str(mp.SEED), "--out", str(out),
                    "--checkpoint-dir", str(ckpt), "--no-progress")
        assert done.returncode == 0, done.stderr[-2000:]
    return out, ckpt


def test_the_initial_agent_is_the_final_ones_start_and_the_final_one_its_checkpoint(swept):
    out, ckpt = swept
    initial, final = ln.restore_agents("c2_relu", ckpt, out, PROFILE)
    assert initial.config.activation == final.config.activation == "relu"
    assert initial.steps == 0 and final.steps == 2 * 100  # two episodes of 100 steps
    # the initial weights are those the constructor draws from the runs' seeds, not the trained ones
    fresh, _ = ln.restore_agents("c2_relu", ckpt, out, PROFILE)
    for a, b in zip(initial.online.weights, fresh.online.weights):
        assert torch.equal(a, b)
    # the eq. 4 twin shares the best setting's seeds and architecture: the same initial networks
    elu_initial, _ = ln.restore_agents("replay100k", ckpt, out, PROFILE)
    dqn_initial, _ = ln.restore_agents("c3_dqn", ckpt, out, PROFILE)
    for a, b in zip(elu_initial.online.weights, dqn_initial.online.weights):
        assert torch.equal(a, b)


def test_the_command_writes_a_reading_that_notebook_03s_rules_read(swept):
    out, ckpt = swept
    done = _cli("famula_lib.experiments.studies.learning_networks", "--checkpoint-dir", str(ckpt), "--out", str(out),
                "--profile", PROFILE)
    assert done.returncode == 0, done.stderr[-2000:]
    path = ln.reading_path(out, PROFILE)
    assert done.stdout.strip() == str(path)
    reading = json.loads(path.read_text())
    assert reading == ln.load_reading(out, PROFILE)
    for key in ("dead_fraction_relu_runs", "dead_fraction_elu_runs", "dead_fraction_relu_init_runs",
                "mean_max_q_dqn_runs", "mean_max_q_double_runs", "q_minus_return_dqn_runs", "q_minus_return_double_runs"):
        values = np.asarray(reading[key], float)
        assert values.shape == (2,) and np.isfinite(values).all(), key
    for key in ("dead_fraction_relu_runs", "dead_fraction_elu_init_runs"):
        assert ((0 <= np.asarray(reading[key])) & (np.asarray(reading[key]) <= 1)).all()
    valid = {"reproduced", "not reproduced", "inconclusive", "no data"}
    assert {reading["verdict_c2"], reading["verdict_c3"], reading["verdict_c3_greedy"]} <= valid
    assert reading["verdict_c2_quarter"] in {"reproduced", "fewer than stated", "more than stated"}
    assert reading["twins"] == ln.TWINS and reading["seed"] == mp.SEED
    # the report's lines read the same file: its verdicts, no longer "pending"
    from famula_lib.experiments.paper.multiverse_report import learning_networks_lines

    text = "\n".join(learning_networks_lines(out, PROFILE))
    assert "pending" not in text and reading["verdict_c2_quarter"] in text and reading["verdict_c3_greedy"] in text
    assert "pending" in learning_networks_lines(out / "elsewhere", PROFILE)[0]


def test_the_same_checkpoints_give_the_same_reading(swept):
    out, ckpt = swept
    a, b = (ln.learning_networks_summary(ckpt, out, PROFILE) for _ in range(2))
    assert a == b


def test_a_missing_sweep_names_the_command_that_makes_it(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"famula_lib sweep --profile smoke .*--variant c2_relu"):
        ln.restore_agents("c2_relu", tmp_path, tmp_path, PROFILE)
    assert ln.load_reading(tmp_path, PROFILE) is None
    ln.reading_path(tmp_path, PROFILE).parent.mkdir(parents=True)
    ln.reading_path(tmp_path, PROFILE).write_text("{not json")
    with pytest.raises(Exception, match="not valid JSON"):
        ln.load_reading(tmp_path, PROFILE)


def test_if_missing_keeps_a_reading_that_is_there_and_reads_where_there_is_none(tmp_path, capsys):
    """``--if-missing`` (the multiverse plan's last step): a clone has the committed reading and not the networks, so
    the step keeps it; with no reading it measures, and here, with no networks either, it names the sweep."""
    argv = ["--checkpoint-dir", str(tmp_path / "ckpt"), "--out", str(tmp_path), "--profile", PROFILE, "--if-missing"]
    with pytest.raises(FileNotFoundError, match="famula_lib sweep --profile smoke"):
        ln.main(argv)
    path = ln.reading_path(tmp_path, PROFILE)
    path.parent.mkdir(parents=True)
    path.write_text('{"kept": true}')
    assert ln.main(argv) == 0 and "kept (--if-missing)" in capsys.readouterr().out
    assert path.read_text() == '{"kept": true}'
