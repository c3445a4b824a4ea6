"""Sweeps as tasks (famula_lib/experiments/runs/sweep*.py): chunks merge into the ordinary record, finished chunks are
skipped, a killed task resumes from its checkpoint, bad input is refused before training; on a process pool and on a
Dask LocalCluster a killed worker process is replaced and its task rerun, while a failing task is retried and then
reported. Profile ``smoke`` throughout (2 runs x 2 episodes x 100 steps).

The backends' tests hand their workers this process's behaviour fingerprints (:class:`HandedFingerprints`): a fresh
interpreter computes them in ~10-30 s, and what those tests check is the backend's part. One test lets a worker
compute its own: test_cli_dask_backend_starts_its_own_cluster."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from famula_lib.experiments.command.cli import main
from famula_lib.experiments.runs import sweep, sweep_backends, sweep_merge, sweep_tasks
from famula_lib.experiments.runs.records import RecordError, load_records, run_setting

EXACT = ("scores", "greedy_scores", "returns", "positions")
FLOATS = ("mean_loss", "mean_entropy", "entropy_near", "entropy_far")


def assert_same(a, b) -> None:
    assert set(a.arrays) == set(b.arrays)
    for name in EXACT:
        np.testing.assert_array_equal(a.arrays[name], b.arrays[name], err_msg=name)
    for name in FLOATS:
        np.testing.assert_allclose(a.arrays[name], b.arrays[name], rtol=1e-6, equal_nan=True, err_msg=name)


def plan(tmp: Path, chunk_runs: int | None, settings=("goal",)) -> list[sweep_tasks.Task]:
    return sweep_tasks.plan_sweep("smoke", list(settings), chunk_runs=chunk_runs, out=tmp / "res",
                                  checkpoint_dir=tmp / "ck")


def run(tmp: Path, tasks, **kwargs) -> sweep.SweepResult:
    kwargs.setdefault("progress", False)
    return sweep.run_sweep(tasks, log=tmp / "sweep.log", **kwargs)


def records(tmp: Path, name: str = "goal"):
    return load_records(name, "smoke", out=tmp / "res")


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The ordinary records of goal and random (records.run_setting, all runs in one batch)."""
    out = tmp_path_factory.mktemp("reference")
    return {name: run_setting(name, "smoke", out=out, checkpoint_dir=out / "ck", progress=False)
            for name in ("goal", "random")}


class HandedFingerprints:
    """``run_task`` in a worker process that takes the behaviour fingerprints of the records it writes from this
    process (``parts``: world -> :func:`~famula_lib.experiments.runs.provenance.parts_for_world`) instead of computing
    them. The merge in this process still checks them against its own."""

    def __init__(self, parts: dict) -> None:
        self.parts, self.pid = parts, os.getpid()

    def __call__(self, task: sweep_tasks.Task) -> dict:
        from famula_lib.experiments.runs import provenance

        assert os.getpid() != self.pid, "for worker processes only: it would patch this process's fingerprints"
        provenance.parts_for_world = lambda world, *args: self.parts[world]  # this worker's only: it runs tasks only
        return sweep_tasks.run_task(task)


@pytest.fixture(scope="module")
def handed(reference):
    from famula_lib.experiments.runs.provenance import parts_for_world

    return HandedFingerprints({"plausible": parts_for_world("plausible")})  # computed for the reference already


# --------------------------------------------------------------------------------------------------- in process
def test_two_chunks_equal_one_chunk_and_the_ordinary_record(tmp_path, reference, capsys):
    one, two = tmp_path / "one", tmp_path / "two"
    r1 = run(one, plan(one, None, ("goal", "random")), progress=True)
    r2 = run(two, plan(two, 1, ("goal", "random")))
    assert r1.ok and r2.ok and len(r1.done) == 2 and len(r2.done) == 4
    assert sorted(r2.merged) == ["plausible/smoke/goal", "plausible/smoke/random"]
    assert "sweep [smoke]" in capsys.readouterr().err  # the tqdm bar over the sweep's tasks
    for name in ("goal", "random"):
        a, b = records(one, name), records(two, name)
        assert_same(a, b)
        assert_same(a, reference[name])
        assert set(reference[name].meta) <= set(b.meta)  # the ordinary record's fields, plus its chunks
        assert [c["run_ids"] for c in b.meta["chunks"]] == [[0], [1]]
        assert not (two / "res" / "smoke" / name / "chunks").exists()
    log = (two / "sweep.log").read_text()
    assert log.count(" done plausible/smoke/") == 4 and "merged plausible/smoke/goal" in log
    kept = sorted(p.name for p in (two / "ck").rglob("*.pt"))  # only the finished learning chunks' final networks
    assert kept == ["goal__runs_000-000.final.pt", "goal__runs_001-001.final.pt"]


def test_finished_chunks_are_skipped_and_finished_settings_loaded(tmp_path, reference):
    tasks = plan(tmp_path, 1)
    info = sweep_tasks.run_task(tasks[0])  # chunk 0 done before the sweep
    assert not info["skipped"] and info["resumed_from_episode"] == 0
    result = run(tmp_path, tasks)
    assert list(result.done) == [tasks[1].label] and result.merged == ["plausible/smoke/goal"]
    assert_same(records(tmp_path), reference["goal"])
    again = run(tmp_path, tasks)
    assert again.ok and not again.done and not again.merged


def test_a_task_killed_between_episodes_resumes_from_its_checkpoint(tmp_path, reference, monkeypatch):
    """A learner's chunk and a random-policy chunk (no networks, but as much environment time as a learner: it too
    saves its arrays after every episode), killed after their first episode's checkpoint, go on from it to the records
    of an uninterrupted sweep; the learner's checkpoint is then kept as its .final.pt, the random policy's removed.
    In this process: the backends' tests below kill real worker processes."""
    tasks = plan(tmp_path, 1, ("goal", "random"))
    killed = [t for t in tasks if t.run_ids == (1,)]

    def killed_after_a_checkpoint(task):
        raise KeyboardInterrupt("killed")  # the process dies after episode 0's checkpoint: its memory is lost

    monkeypatch.setattr(sweep_tasks, "_pause", killed_after_a_checkpoint)
    for t in killed:
        with pytest.raises(KeyboardInterrupt):
            sweep_tasks.run_task(t)
        assert t.checkpoint().exists() and not (t.folder() / "meta.json").exists()
    monkeypatch.undo()
    result = run(tmp_path, tasks)
    assert result.ok and sorted(result.merged) == ["plausible/smoke/goal", "plausible/smoke/random"]
    assert [result.done[t.label]["resumed_from_episode"] for t in killed] == [1, 1]
    for name in ("goal", "random"):
        got = records(tmp_path, name)
        assert_same(got, reference[name])
        assert {c["chunk"]: c["attempts"] for c in got.meta["chunks"]} == {"runs_000-000": 1, "runs_001-001": 2}
    kept = sorted(p.name for p in (tmp_path / "ck").rglob("*.pt"))
    assert kept == ["goal__runs_000-000.final.pt", "goal__runs_001-001.final.pt"]


def test_chunk_plan_keeps_the_finished_chunks_and_cuts_the_rest_at_their_edges():
    from famula_lib.experiments.runs.sweep_tasks import _chunk_plan

    assert _chunk_plan(25, 25, [range(5), range(5, 10)]) == [tuple(range(5)), tuple(range(5, 10)),
                                                                 tuple(range(10, 25))]
    assert _chunk_plan(25, 5, []) == [tuple(range(a, a + 5)) for a in range(0, 25, 5)]
    assert _chunk_plan(10, 3, [(3, 4)]) == [(0, 1, 2), (3, 4), (5, 6, 7), (8, 9)]
    assert _chunk_plan(4, 2, [(0, 1), (2, 3)]) == [(0, 1), (2, 3)]


def test_a_sweep_finishes_a_setting_around_its_finished_chunks(tmp_path, reference):
    sweep_tasks.run_task(plan(tmp_path, 1)[0])  # runs_000-000, as a sweep with --chunk-runs 1 (or a commit) left it
    with pytest.raises(RecordError, match=r"finished chunks of a sweep \(runs_000-000\).*famula_lib sweep"):
        run_setting("goal", "smoke", out=tmp_path / "res", checkpoint_dir=tmp_path / "ck", progress=False)
    tasks = plan(tmp_path, None)  # one task per setting asked: only the missing run is planned beside the chunk
    assert [t.run_ids for t in tasks] == [(0,), (1,)]
    meta_path = tmp_path / "res" / "smoke" / "goal" / "chunks" / "runs_000-000" / "meta.json"
    good = meta_path.read_text()
    meta_path.write_text(json.dumps({**json.loads(good), "update": "compiled"}))
    with pytest.raises(ValueError, match="trained with the compiled update: sweep with --compile"):
        plan(tmp_path, None)
    meta_path.write_text(good)
    result = run(tmp_path, tasks)
    assert result.ok and list(result.done) == [tasks[1].label] and result.merged == ["plausible/smoke/goal"]
    assert_same(records(tmp_path), reference["goal"])


def test_merge_refuses_gaps_overlaps_and_foreign_chunks(tmp_path, reference):
    tasks = plan(tmp_path, 1)
    for t in tasks:
        sweep_tasks.run_task(t)
    chunks = tmp_path / "res" / "smoke" / "goal" / "chunks"
    aside = tmp_path / "aside"
    shutil.move(chunks / "runs_001-001", aside)
    with pytest.raises(RecordError, match=r"leave runs \[1\] out"):
        sweep_merge.merge_setting("goal", "smoke", out=tmp_path / "res")
    shutil.move(aside, chunks / "runs_001-001")
    both = replace(tasks[0], run_ids=(0, 1))  # (plan_sweep itself would keep the finished chunks' edges)
    sweep_tasks.run_task(both)  # runs_000-001 beside runs_000-000 and runs_001-001
    with pytest.raises(RecordError, match="overlap"):
        sweep_merge.merge_setting("goal", "smoke", out=tmp_path / "res")
    shutil.move(chunks / "runs_000-001", aside)
    meta_path = chunks / "runs_000-000" / "meta.json"
    good = meta_path.read_text()
    meta_path.write_text(json.dumps({**json.loads(good), "seed": 1}))
    with pytest.raises(RecordError, match=f"{meta_path}.*seed"):
        sweep_merge.merge_setting("goal", "smoke", out=tmp_path / "res")
    with pytest.raises(RecordError, match="runs_000-000"):  # the sweep checks a finished chunk before training
        run(tmp_path, tasks)
    meta_path.write_text(json.dumps({**json.loads(good), "behaviour": {}}))
    with pytest.raises(RecordError, match="behaviour"):
        sweep_merge.merge_setting("goal", "smoke", out=tmp_path / "res")
    meta_path.write_text(good)
    assert_same(sweep_merge.merge_setting("goal", "smoke", out=tmp_path / "res"), reference["goal"])


def test_a_failing_task_is_retried_then_reported_on_the_local_backend(tmp_path):
    tasks = plan(tmp_path, 1, ("goal", "random"))
    tasks[0].checkpoint().parent.mkdir(parents=True)
    tasks[0].checkpoint().write_bytes(b"not a checkpoint")
    result = run(tmp_path, tasks, retries=1)
    assert list(result.failed) == [tasks[0].label] and "corrupt checkpoint" in result.failed[tasks[0].label]
    assert len(result.done) == 3 and result.merged == ["plausible/smoke/random"]
    assert len((tasks[0].folder() / "attempts.log").read_text().splitlines()) == 2  # 1 + 1 retry
    assert "FAILED plausible/smoke/goal/runs_000-000" in (tmp_path / "sweep.log").read_text()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_bad_input_is_refused_before_any_training(tmp_path, capsys, monkeypatch):
    base = ["sweep", "--profile", "smoke", "--setting", "goal", "--out", str(tmp_path / "res"), "--checkpoint-dir",
            str(tmp_path / "ck"), "--log", str(tmp_path / "sweep.log"), "--no-progress"]
    cases = [
        (["--backend", "spark"], "unknown backend 'spark'"),
        (["--workers", "0"], "--workers must be an integer >= 1"),
        (["--chunk-runs", "0"], "--chunk-runs"),
        (["--backend", "local", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --backend dask"),
        (["--setting", "nope"], "unknown setting 'nope'"),
        (["--print-job-script"], "--print-job-script needs --backend slurm"),
    ]
    for extra, message in cases:
        assert main(base + extra) == 2
        assert message in capsys.readouterr().err
    monkeypatch.setattr(sweep_backends, "SCHEDULER_TIMEOUT_S", 0.5)  # the command's wait, shortened (5 s by default)
    start = time.perf_counter()
    assert main(base + ["--backend", "dask", "--scheduler", f"tcp://127.0.0.1:{_free_port()}"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler" in err and "within 0.5 s" in err, err
    assert time.perf_counter() - start < 15
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert main(base[:5] + ["--out", str(blocker / "res")] + base[7:]) == 2
    assert f"cannot write in {blocker / 'res'}" in capsys.readouterr().err
    assert not list(tmp_path.rglob("*.pt")) and not list(tmp_path.rglob("attempts.log"))


def test_print_job_script_for_slurm(capsys):
    assert main(["sweep", "--profile", "smoke", "--backend", "slurm", "--print-job-script", "--slurm-queue", "cpu",
                 "--slurm-walltime", "01:30:00", "--slurm-memory", "3GB"]) == 0
    script = capsys.readouterr().out
    assert script.startswith("#!/usr/bin/env bash") and "#SBATCH -p cpu" in script and "#SBATCH -t 01:30:00" in script
    assert "export OMP_NUM_THREADS=1" in script and f"cd {sweep_backends.REPO_ROOT}" in script
    assert f"{sys.executable} -m distributed.cli.dask_worker tcp://127.0.0.1:" in script and "--nthreads 1" in script


def test_slurm_scheduler_listens_where_asked_and_its_dashboard_on_loopback():
    before = _sockets(os.getpid())
    with sweep_backends.slurm_cluster(listen="127.0.0.2") as cluster:  # another loopback address stands for a node's own
        assert cluster.scheduler_address.startswith("tcp://127.0.0.2:")
        assert "dask_worker tcp://127.0.0.2:" in cluster.job_script()
        assert {ip for ip, _ in _sockets(os.getpid()) - before} == {"127.0.0.1", "127.0.0.2"}  # HTTP on loopback


def _pause_and_kill(tmp_path: Path, tasks: list, target, allowed_pids) -> tuple[dict, int]:
    """Run the sweep ``target(tasks)`` in a thread with task 1 paused after its first checkpoint; kill the process
    that runs it (one of ``allowed_pids()``, never this one), then let the sweep go on."""
    flag = tmp_path / "pause"
    flag.write_text("")
    tasks[1] = replace(tasks[1], pause_file=str(flag))  # waits after each episode's checkpoint while the flag is there
    out: dict = {}
    thread = threading.Thread(target=lambda: out.update(result=target(tasks)))
    thread.start()
    pid_file = Path(f"{flag}.pid")
    try:
        deadline = time.monotonic() + 120  # a fresh worker process starts in seconds, in ~45 s on a loaded machine
        while not pid_file.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert pid_file.exists(), "the paused task never reached its first checkpoint"
        pid = int(pid_file.read_text())
        assert pid in allowed_pids() and pid != os.getpid()  # a worker's process, never this one
        assert tasks[1].checkpoint().exists()
        os.kill(pid, signal.SIGKILL)
        while _alive(pid):
            time.sleep(0.05)
    finally:
        flag.unlink(missing_ok=True)  # (on a failure too: the sweep's thread then ends soon)
    thread.join(timeout=300)  # a new worker process imports torch first: slow on a loaded machine (a hang fails)
    assert not thread.is_alive()
    return out["result"], pid


def _alive(pid: int) -> bool:
    import psutil

    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _children() -> set[int]:
    import psutil

    return {p.pid for p in psutil.Process().children(recursive=True)}


def test_a_killed_pool_process_is_replaced_and_the_sweep_completes(tmp_path, reference, handed):
    """The local backend's part: the tasks run in a pool of worker processes (a learner's chunks trained there give
    the ordinary record); a process killed in a task is replaced by a new pool, and its task reruns from its
    checkpoint (that a resumed task's records are an uninterrupted one's: the in-process test above)."""
    tasks = plan(tmp_path, 1, ("random", "goal"))  # tasks[1], the one killed: the cheapest, random's runs_001-001
    result, pid = _pause_and_kill(tmp_path, tasks, lambda ts: run(tmp_path, ts, workers=2, task_fn=handed),
                                  _children)
    assert result.ok and sorted(result.merged) == ["plausible/smoke/goal", "plausible/smoke/random"]
    info = result.done[tasks[1].label]
    assert info["resumed_from_episode"] == 1 and info["pid"] != pid
    assert os.getpid() not in {i["pid"] for i in result.done.values()}
    assert {c["chunk"]: c["attempts"] for c in records(tmp_path, "random").meta["chunks"]}["runs_001-001"] == 2
    assert "a worker process died" in (tmp_path / "sweep.log").read_text()
    for name in ("goal", "random"):
        assert_same(records(tmp_path, name), reference[name])


# --------------------------------------------------------------------------------------------------- Dask
@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    with sweep_backends.local_cluster(2) as cluster, distributed.Client(cluster) as c:
        c.wait_for_workers(2, timeout=60)
        yield c


def _sockets(pid: int) -> set[tuple[str, int]]:
    """(address, port) of every socket that process ``pid`` listens on."""
    import psutil

    return {(c.laddr.ip, c.laddr.port) for c in psutil.Process(pid).net_connections("inet") if c.status == "LISTEN"}


def _listening(pid: int) -> set[str]:
    return {ip for ip, _ in _sockets(pid)}


def test_local_cluster_listens_on_loopback_only(client):
    assert client.scheduler.address.startswith("tcp://127.0.0.1:")
    workers = client.run(os.getpid)
    assert all(address.startswith("tcp://127.0.0.1:") for address in workers)
    for pid in [os.getpid(), *workers.values()]:  # the scheduler runs in this process
        assert _listening(pid) <= {"127.0.0.1"}


def test_a_killed_worker_is_replaced_and_its_task_resumes_from_its_checkpoint(tmp_path, client, handed):
    """Dask's part, with the cheapest task (a random-policy chunk): the nanny replaces a killed worker and the
    scheduler reruns its task, which goes on from its checkpoint and completes."""
    tasks = plan(tmp_path, 1, ("random",))
    before = set(client.scheduler_info()["workers"])
    result, pid = _pause_and_kill(tmp_path, tasks, lambda ts: run(tmp_path, ts, client=client, task_fn=handed),
                                  lambda: set(client.run(os.getpid).values()))
    assert result.ok and result.merged == ["plausible/smoke/random"]
    info = result.done[tasks[1].label]
    assert info["resumed_from_episode"] == 1 and info["pid"] != pid
    chunks = {c["chunk"]: c for c in records(tmp_path, "random").meta["chunks"]}
    assert chunks["runs_001-001"]["attempts"] == 2 and chunks["runs_000-000"]["attempts"] == 1
    client.wait_for_workers(2, timeout=30)  # Dask's nanny replaced the killed worker
    assert set(client.scheduler_info()["workers"]) != before


def test_a_failing_task_is_retried_then_reported_on_dask(tmp_path, client, reference, handed):
    tasks = plan(tmp_path, None, ("goal",)) + plan(tmp_path, 1, ("random",))  # no learner trains: cheapest
    tasks[0].checkpoint().parent.mkdir(parents=True)
    tasks[0].checkpoint().write_bytes(b"not a checkpoint")
    result = run(tmp_path, tasks, client=client, retries=2, task_fn=handed)
    assert list(result.failed) == [tasks[0].label] and "corrupt checkpoint" in result.failed[tasks[0].label]
    assert set(result.done) == {tasks[1].label, tasks[2].label} and result.merged == ["plausible/smoke/random"]
    assert len((tasks[0].folder() / "attempts.log").read_text().splitlines()) == 3  # 1 + 2 retries
    assert not (tmp_path / "res" / "smoke" / "goal" / "meta.json").exists()
    assert_same(records(tmp_path, "random"), reference["random"])


def test_cli_dask_backend_starts_its_own_cluster(tmp_path, reference, capsys):
    """``sweep --backend dask`` starts a LocalCluster of its own; its worker computes the fingerprints of the records
    it writes itself (the one test that lets a worker process do so), and the merge here accepts them."""
    assert main(["sweep", "--profile", "smoke", "--setting", "random", "--chunk-runs", "1", "--backend", "dask",
                 "--world", "plausible", "--workers", "1", "--out", str(tmp_path / "res"), "--checkpoint-dir", str(tmp_path / "ck"),
                 "--log", str(tmp_path / "sweep.log")]) == 0
    captured = capsys.readouterr()
    assert "2 tasks done, 0 failed, 1 settings merged" in captured.out and "sweep [smoke]" in captured.err
    assert_same(records(tmp_path, "random"), reference["random"])


def test_a_worker_refuses_an_environment_other_than_the_locks(tmp_path):
    import hashlib

    from famula_lib.experiments.runs.sweep_tasks import EnvironmentMismatch, check_environment

    (tmp_path / "environment.lock").write_text("numpy==1\n")
    venv = tmp_path / "venv"
    venv.mkdir()
    with pytest.raises(EnvironmentMismatch, match="make setup"):
        check_environment(tmp_path, venv)  # no stamp
    (venv / ".stamp").write_text("0" * 64 + "\n")
    with pytest.raises(EnvironmentMismatch, match="not the one environment.lock"):
        check_environment(tmp_path, venv)
    good = hashlib.sha256(b"numpy==1\n").hexdigest()
    (venv / ".stamp").write_text(good + "\n")
    assert check_environment(tmp_path, venv) == good
