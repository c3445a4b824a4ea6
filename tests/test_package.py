"""A package that installs (issue "house, third pass", item 3): the wheel built from pyproject.toml holds every module
of famula_lib, declares what it needs, and imports whole from a fresh virtual environment, not from this checkout."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "famula_lib").rglob("*.py"))


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel, built from a copy of the sources alone (setuptools would reuse a stale ``build/lib`` here)."""
    src, out = tmp_path_factory.mktemp("src"), tmp_path_factory.mktemp("wheel")
    shutil.copy(ROOT / "pyproject.toml", src)
    shutil.copytree(ROOT / "famula_lib", src / "famula_lib", ignore=shutil.ignore_patterns("__pycache__"))
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--quiet",
                           "--wheel-dir", str(out), str(src)], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    (path,) = out.glob("famula_lib-*.whl")
    return path


def test_the_wheel_holds_every_module_and_declares_its_dependencies(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert [m for m in MODULES if m not in names] == []
    metadata = next(n for n in names if n.endswith(".dist-info/METADATA"))
    text = zipfile.ZipFile(wheel).read(metadata).decode()
    declared = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    for requirement in declared:
        assert f"Requires-Dist: {requirement}" in text
    assert {"torch>=2.13", "pymunk>=7", "gymnasium>=1.0"} <= set(declared)


def test_the_installed_wheel_imports_every_module_from_a_fresh_environment(wheel, tmp_path):
    env = tmp_path / "fresh"
    venv.create(env, with_pip=False)
    python = env / "bin" / "python"
    site = next((env / "lib").glob("python3*/site-packages"))
    # the wheel goes into the fresh environment; its dependencies (torch, pymunk, ...) are read from this one's
    # site-packages, added as a plain path (a .pth line adds the folder, it does not run that folder's .pth files,
    # so this checkout's editable install stays out of sight)
    ours = next(p for p in map(Path, sys.path) if p.name == "site-packages" and (p / "torch").is_dir())
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(site),
                           str(wheel)], capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    (site / "zz_dependencies.pth").write_text(f"{ours}\n")
    # every module but __main__ (importing it runs the command line)
    modules = [m[:-3].replace("/", ".").removesuffix(".__init__") for m in MODULES if not m.endswith("__main__.py")]
    script = ("import importlib, famula_lib, gymnasium\n"
              f"mods = {modules!r}\n"
              "for m in mods: importlib.import_module(m)\n"
              "print(famula_lib.__file__)\n"
              "gymnasium.make(famula_lib.ENV_ID).reset(seed=0)\n")
    done = subprocess.run([str(python), "-c", script], capture_output=True, text=True, timeout=300, cwd=tmp_path, check=False,
                          env={"PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1", "MPLBACKEND": "Agg"})
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.strip().startswith(str(site))  # the installed copy, not this checkout
