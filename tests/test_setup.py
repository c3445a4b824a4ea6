"""`make setup` installs the lock with uv (pinned in tools.lock, which pip installs first) or, with INSTALLER=pip, with
pip, and finds the CPU build of torch by itself: the local wheel folder where it holds the wheel, else PyTorch's CPU
index as an extra index -- hashes required either way. Tested offline, on the commands make would run."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setup_commands(**variables: str) -> str:
    variables = {"INSTALLER": "uv", "TORCH": "cpu", **variables}  # not the caller's environment's
    args = ["make", "-n", "-B", "setup", *(f"{k}={v}" for k, v in variables.items())]
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, check=True).stdout


def _install_line(text: str) -> str:
    lines = [line for line in text.splitlines() if "pip install" in line and "-r environment.lock" in line]
    assert len(lines) == 1, text
    return lines[0]


def test_without_the_local_wheel_folder_setup_uses_pytorchs_cpu_index(tmp_path):
    line = _install_line(_setup_commands(WHEELS=str(tmp_path / "absent")))
    assert "--require-hashes" in line and "--extra-index-url https://download.pytorch.org/whl/cpu" in line
    assert "--find-links" not in line and "cu1" not in line


def test_with_the_local_wheel_setup_takes_it_from_there(tmp_path):
    (tmp_path / "torch-2.13.0+cpu-cp311-cp311-manylinux_2_28_x86_64.whl").write_bytes(b"")
    line = _install_line(_setup_commands(WHEELS=str(tmp_path)))
    assert f"--find-links {tmp_path}" in line and "--require-hashes" in line and "extra-index-url" not in line


def test_setup_installs_the_lock_with_uv_which_pip_installs_first_from_its_own_lock():
    lines = _setup_commands().splitlines()
    tools = next(i for i, line in enumerate(lines) if "-m pip install" in line and "-r tools.lock" in line)
    lock = lines.index(_install_line("\n".join(lines)))
    assert "--require-hashes" in lines[tools] and tools < lock
    assert lines[lock].startswith(".venv/bin/uv pip install --python .venv/bin/python")
    assert "--require-hashes" in lines[lock] and "--compile-bytecode" in lines[lock]
    uv_part, pip_instead = lines[lock].split(" || ")  # where uv cannot, pip installs the same lock
    assert pip_instead.count(".venv/bin/python -m pip install --quiet --require-hashes --find-links") == 1
    assert pip_instead.count("-r environment.lock") == 1 and "--find-links" in uv_part
    preinstalled = [line for line in _setup_commands(TORCH="preinstalled").splitlines()
                    if line.startswith(".venv/bin/uv pip install") and "environment-without-torch.lock" in line]
    assert len(preinstalled) == 1 and "--require-hashes" in preinstalled[0] and "--no-deps" in preinstalled[0]
    pinned = (ROOT / "tools.lock").read_text()
    assert re.search(r"^uv==[0-9.]+ \\$", pinned, re.MULTILINE) and "--hash=sha256:" in pinned


def test_installer_pip_installs_the_lock_as_before_and_an_unknown_installer_is_refused():
    text = _setup_commands(INSTALLER="pip")
    line = _install_line(text)
    assert line.startswith(".venv/bin/python -m pip install --quiet --require-hashes")
    assert "bin/uv " not in text and "tools.lock" not in text  # neither uv nor its installation
    assert " || " not in line  # no fallback
    refused = subprocess.run(["make", "-n", "setup", "INSTALLER=conda"], cwd=ROOT, capture_output=True, text=True,
                             check=False)
    assert refused.returncode != 0 and "INSTALLER must be uv or pip, not 'conda'" in refused.stderr
    shown = subprocess.run(["make", "help", "INSTALLER=conda"], cwd=ROOT, capture_output=True, text=True, check=True)
    assert "make setup" in shown.stdout  # refused where it installs, not where the Makefile is read


def test_the_lock_pins_the_cpu_build_with_its_hash():
    lock = (ROOT / "environment.lock").read_text()
    entry = lock[lock.index("torch==") :].split("\n\n")[0]
    assert entry.startswith("torch==2.13.0+cpu") and "--hash=sha256:" in entry


def test_make_reproduce_trains_both_worlds_then_runs_the_notebooks():
    import os

    env = {k: v for k, v in os.environ.items()
           if k not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL", "PROFILE", "WORKERS", "BACKEND", "CHUNK_RUNS", "ONLY")}

    def commands(*variables: str) -> list[str]:
        args = ["make", "-n", "reproduce", "WORKERS=2", *variables]  # -n: printed, not run (setup may print too)
        out = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, check=True, env=env).stdout
        return [line for line in out.splitlines() if "-m famula_lib" in line and "pip install" not in line]

    train = commands()  # PROFILE=full by default
    assert train[0].endswith("-m famula_lib train --world plausible --profile full --workers 2 --sensitivity")
    # the chosen world (the commands' default): always a sweep, compiled, as its committed records were made
    assert " ".join(train[1].split()).endswith("-m famula_lib sweep --backend local --compile --profile full "
                                               "--workers 2 --sensitivity")
    # every committed record checked against the code that runs now, before the notebooks read them (reading runs no
    # learner: a stale record stops make reproduce here)
    assert train[2].endswith("-m famula_lib provenance --check results")
    assert "famula_lib.artifact.pipeline run --profile full" in train[3] and len(train) == 4
    swept = [" ".join(line.split()) for line in commands("PROFILE=quick", "BACKEND=dask", "CHUNK_RUNS=5")]
    assert "sweep --backend dask --chunk-runs 5 --world plausible --profile quick" in swept[0]
    assert "sweep --backend dask --chunk-runs 5 --compile --profile quick" in swept[1]
    teach = [" ".join(line.split()) for line in commands("PROFILE=teach")]  # only notebooks 05-07's small records
    assert len(teach) == 3 and teach[0].endswith("-m famula_lib train --world drive_100mN --profile teach --variant "
                                                 "teach --batch --workers 2")
    assert teach[1].endswith("provenance --check results") and "pipeline run --profile teach" in teach[2]
    only = commands("ONLY=08")
    assert len(only) == 2 and only[0].endswith("provenance --check results")  # no training
    assert only[1].endswith("pipeline run --profile full --only 08")
