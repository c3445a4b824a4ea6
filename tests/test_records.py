"""Records and checkpoints are written safely when two processes finish the same one at once (two notebooks of
`make test`'s parallel nbval training the same smoke setting, or two users' `make reproduce`)."""

import json
import multiprocessing as mp

import numpy as np
import torch

from famula_lib.experiments.runs.records import write_record
from famula_lib.experiments.runs.training_path import save_checkpoint


class _Trainer:
    def __init__(self, value: float):
        self.value = value

    def state_dict(self) -> dict:
        return {"weights": torch.full((64, 64), self.value)}


def _write_many(folder: str, barrier, n: int) -> None:
    from pathlib import Path

    barrier.wait(timeout=60)
    for i in range(n):
        arrays = {"scores": np.full((3, 200), 7.0), "positions": np.arange(4000.0)}
        write_record(Path(folder), arrays, {"complete": True, "round": "same for everyone"})
        save_checkpoint(Path(folder) / "setting.pt", {"setting": "goal"}, _Trainer(1.0))


def test_two_processes_writing_the_same_record_and_checkpoint_at_once(tmp_path):
    ctx = mp.get_context("spawn")
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_write_many, args=(str(tmp_path), barrier, 40), daemon=True) for _ in range(2)]
    try:
        for p in procs:
            p.start()
        for p in procs:
            p.join(120)
    finally:
        for p in procs:
            p.terminate()
    assert [p.exitcode for p in procs] == [0, 0]  # a shared temporary file makes one rename fail (FileNotFoundError)
    with np.load(tmp_path / "records.npz") as data:
        assert (data["scores"] == 7.0).all() and data["positions"].shape == (4000,)
    assert json.loads((tmp_path / "meta.json").read_text()) == {"complete": True, "round": "same for everyone"}
    state = torch.load(tmp_path / "setting.pt")
    assert state["identity"] == {"setting": "goal"} and (state["trainer"]["weights"] == 1.0).all()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["meta.json", "records.npz", "setting.pt"]  # no temporary left


def _stale_copy(tmp_path):
    """A copy of the committed record of goal (full, plausible) whose stored learner fingerprint says other code."""
    import shutil

    from famula_lib.experiments.runs.records import RESULTS_DIR

    folder = tmp_path / "full" / "goal"
    shutil.copytree(RESULTS_DIR / "full" / "goal", folder, ignore=shutil.ignore_patterns("chunks", "*.pt"))
    meta = json.loads((folder / "meta.json").read_text())
    meta["behaviour"]["learner"] = {"digest": "other code", "values": [1.0]}
    (folder / "meta.json").write_text(json.dumps(meta))
    return folder


def test_loading_a_record_runs_no_update_and_the_check_is_an_explicit_step(tmp_path, monkeypatch):
    import pytest

    from famula_lib.experiments.runs import provenance, records

    _stale_copy(tmp_path)
    computed = []

    def parts_for_world(world, *args, **kwargs):  # what computes the fingerprint: DQN updates
        computed.append(world)
        return {"learner": {"digest": "current", "values": [2.0]}}

    monkeypatch.setattr(provenance, "parts_for_world", parts_for_world)
    found = records.load_records("goal", "full", out=tmp_path)  # reading: no fingerprint, no update
    assert found.scores.shape == (25, 100) and computed == []
    with pytest.raises(records.RecordError, match="computes something else"):
        records.load_records("goal", "full", out=tmp_path, check_code=True)
    assert computed == ["plausible"]
    with pytest.raises(records.RecordError, match="computes something else"):  # training never builds on it
        records.run_setting("goal", "full", out=tmp_path, checkpoint_dir=tmp_path / "ckpt", progress=False)
    assert provenance.check_results(tmp_path) == {tmp_path / "full" / "goal": ["learner"]}
