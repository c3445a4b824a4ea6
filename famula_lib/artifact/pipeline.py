"""Run the notebooks headlessly: `make reproduce` and the nbval half of `make test`.

The notebooks' sources are jupytext percent scripts, `notebooks/NN_name.py`, read in numeric order. This module

- converts each source to an .ipynb under build/ (the .py is only read, never written),
- reads the parameters it declares (papermill's `inspect_notebook`; a type is the annotation or `# type:` comment
  when there is one, else the type of the default literal) and refuses unknown or ill-typed parameters for *all*
  notebooks before it executes any,
- executes each with papermill into `notebooks/executed/NN_name.ipynb` when it runs under the paper's `full` profile
  (the committed reproduction a reader opens), and into `build/executed/<profile>/NN_name.ipynb` under any smaller
  profile (:func:`executed_dir_for`), so that `make reproduce PROFILE=quick` never overwrites the committed copies, as
  figures go to `figures/<profile>/` and paper_results to `build/paper_results_<profile>.md`. A failed run leaves the
  previous executed copy alone and keeps the failed one under build/ for inspection.
- rewrites the relative links of the markdown cells (written relative to `notebooks/`, where the sources live) so
  that they resolve from the executed copy's folder (:func:`relink_markdown`): `[r](../paper_results.md)` becomes
  `../../paper_results.md` in `notebooks/executed/`; a link to another notebook, `[03](03_q_network.ipynb)`, names
  its executed copy beside this one and is kept.

`nbval-prepare` writes the notebooks for nbval to build/nbval/ with the profile set and the committed outputs of
their checked cells; both the sources and the nbval copies are :mod:`famula_lib.artifact.notebook_sources`'s.

    python -m famula_lib.artifact.pipeline run --profile quick [--only 01 --only 03] [-p seed 3]
    python -m famula_lib.artifact.pipeline params [--only 01]
    python -m famula_lib.artifact.pipeline nbval-prepare --profile smoke
    python -m famula_lib.artifact.pipeline publish-teach    # after a teach run: notebooks/executed/teach/
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import nbformat

from famula_lib.artifact.notebook_sources import (  # noqa: F401  (re-exported: the notebooks' sources, nbval's half)
    BUILD_DIR,
    CHECK_OUTPUT_MARK,
    EXECUTED_DIR,
    KERNEL_NAME,
    NOTEBOOKS_DIR,
    StaleExecutedCopy,
    convert,
    discover_notebooks,
    inject_reference_outputs,
    log,
    nbval_prepare,
    read_source,
    repo_relative,
)
from famula_lib.artifact.outputs import (  # noqa: F401  (re-exported: where executed copies go)
    COMMITTED_PROFILE,
    NOTEBOOK_PATTERN,
    TEACH_PAGES_DIR,
    TeachPageError,
    executed_dir_for,
    notebook_profile,
    publish_teach,
    relink_markdown,
)
from famula_lib.artifact.parameters import (  # noqa: F401  (re-exported: the pipeline's parameter API)
    Declared,
    NotebookError,
    ParameterError,
    ParameterTypeError,
    check_given,
    check_profile,
    declared_names_in,
    declared_parameters,
    has_parameters_cell,
    known_profiles,
    parse_value,
    set_parameter_literal,
)

# ---------------------------------------------------------------------------------------------------------------------
# The kernel


def _local_kernel_manager():
    from jupyter_client.manager import AsyncKernelManager  # lazy: jupyter_client, a notebook-time dependency

    class LocalKernelManager(AsyncKernelManager):
        """The kernel talks to papermill over Unix sockets in build/ (``transport = "ipc"``), not unencrypted TCP."""

        def __init__(self, **kwargs):
            kwargs.setdefault("transport", "ipc")
            super().__init__(**kwargs)
            folder = Path(os.environ.get("JUPYTER_RUNTIME_DIR", BUILD_DIR / "jupyter-runtime")).resolve()
            name = f"kernel-{os.getpid()}-{id(self) % 10**6}"
            if len(str(folder / name)) > 90:  # a Unix socket's path must stay short (~107 bytes with its suffix)
                folder = Path(tempfile.gettempdir()) / "famula-kernels"
            folder.mkdir(parents=True, exist_ok=True)
            self.ip = str(folder / name)

    return LocalKernelManager


def __getattr__(name: str):
    if name == "LocalKernelManager":  # imported lazily: jupyter_client is a notebook-time dependency
        return _local_kernel_manager()
    raise AttributeError(name)


# ---------------------------------------------------------------------------------------------------------------------
# Executing


@contextlib.contextmanager
def kernel_environment(build_dir: Path = BUILD_DIR):
    """Environment that the kernels inherit, while the context lasts: a repo-local inductor cache and IPython dir, one
    OpenMP thread per process. A variable that is already set (by the Makefile, or by the user) is kept."""
    build_dir = Path(build_dir).resolve()
    wanted = {
        "TORCHINDUCTOR_CACHE_DIR": str(build_dir / "inductor-cache"),
        "OMP_NUM_THREADS": "1",
        "IPYTHONDIR": str(build_dir / "ipython"),
        "JUPYTER_PREFER_ENV_PATH": "1",  # this venv's python3 kernel, not a user-wide one
        "PYDEVD_DISABLE_FILE_VALIDATION": "1",  # silences debugpy's frozen-modules warning
    }
    added = [name for name in wanted if name not in os.environ]
    for name in added:
        os.environ[name] = wanted[name]
    Path(os.environ["IPYTHONDIR"]).mkdir(parents=True, exist_ok=True)
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def run(
    profile: str | None = None,
    only: Sequence[str] | None = None,
    parameters: Mapping[str, Any] | None = None,
    notebooks_dir: Path = NOTEBOOKS_DIR,
    executed_dir: Path | None = None,
    build_dir: Path = BUILD_DIR,
    kernel_name: str = KERNEL_NAME,
    progress_bar: bool | None = None,
) -> list[Path]:
    """Execute the notebooks with papermill, in numeric order, into `executed_dir`; return the executed paths.

    Without `executed_dir`, each notebook goes where :func:`executed_dir_for` puts its profile (the given one, else its
    declared default): `<notebooks_dir>/executed/` for `full`, `<build_dir>/executed/<profile>/` otherwise.

    Every given parameter (and `profile`, if given) must be declared by every selected notebook with a matching type;
    all notebooks are checked before the first one runs. Stops at the first notebook that fails.
    """
    import papermill  # lazy: papermill (5 s), to execute a notebook only

    notebooks_dir = Path(notebooks_dir).resolve()
    explicit_dir = Path(executed_dir).resolve() if executed_dir else None
    work_dir = Path(build_dir).resolve() / "papermill"
    given = dict(parameters or {})
    if profile is not None:
        if not isinstance(profile, str):
            raise ParameterTypeError(f"profile must be a str, got {type(profile).__name__} {profile!r}")
        check_profile(profile)
        given["profile"] = profile

    sources = discover_notebooks(notebooks_dir, only)
    if not sources:
        raise NotebookError(f"no notebooks NN_name.py in {notebooks_dir}")

    # 1. Convert and check everything before running anything.
    converted = []
    for src in sources:
        ipynb = convert(src, work_dir / f"{src.stem}.ipynb")
        if given and not has_parameters_cell(nbformat.read(str(ipynb), as_version=4)):
            raise NotebookError(f"{src.name}: no cell tagged 'parameters', so it takes no parameters")
        check_given(declared_parameters(ipynb), given, src.name)
        out_dir = explicit_dir or executed_dir_for(notebook_profile(ipynb, given), notebooks_dir, build_dir).resolve()
        converted.append((src, ipynb, out_dir))

    # 2. Execute.
    if progress_bar is None:
        progress_bar = sys.stderr.isatty()
    shown = ", ".join(f"{k}={v!r}" for k, v in given.items()) or "defaults"
    done = []
    t_all = time.perf_counter()
    with kernel_environment(build_dir):
        for i, (src, ipynb, out_dir) in enumerate(converted, start=1):
            log(f"[{i}/{len(converted)}] {src.stem} ({shown}) ...")
            attempt = work_dir / f"{src.stem}.executed.ipynb"
            t0 = time.perf_counter()
            try:
                papermill.execute_notebook(
                    str(ipynb),
                    str(attempt),
                    parameters=given,
                    kernel_name=kernel_name,
                    cwd=str(notebooks_dir),
                    progress_bar=progress_bar,
                    log_output=False,
                    kernel_manager_class="famula_lib.artifact.pipeline.LocalKernelManager",
                )
            except Exception as error:  # papermill.PapermillExecutionError and kernel failures
                elapsed = time.perf_counter() - t0
                log(
                    f"[{i}/{len(converted)}] {src.stem} FAILED after {elapsed:.1f} s; the failed notebook is "
                    f"{repo_relative(attempt)}; the previous {repo_relative(out_dir / (src.stem + '.ipynb'))}, if any, is kept"
                )
                raise NotebookError(f"{src.name} failed: {error}") from error
            elapsed = time.perf_counter() - t0
            # Machine-independent provenance in the committed copy.
            nb = nbformat.read(str(attempt), as_version=4)
            target = out_dir / f"{src.stem}.ipynb"
            pm = nb.metadata.get("papermill", {})
            pm["input_path"] = repo_relative(src)
            pm["output_path"] = repo_relative(target)
            relink_markdown(nb, notebooks_dir, out_dir)
            out_dir.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, str(attempt))
            os.replace(attempt, target)
            done.append(target)
            log(f"[{i}/{len(converted)}] {src.stem} done in {elapsed:.1f} s -> {repo_relative(target)}")
    log(f"{len(done)} notebook(s) executed in {time.perf_counter() - t_all:.1f} s")
    return done


# ---------------------------------------------------------------------------------------------------------------------
# Command line


def _parameters_from_args(pairs: Iterable[Sequence[str]] | None) -> dict[str, Any]:
    return {name: parse_value(value) for name, value in (pairs or [])}


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.artifact.pipeline", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    def common(p: argparse.ArgumentParser, profile_default: str | None) -> None:
        p.add_argument("--profile", default=profile_default, help="value of the notebooks' `profile` parameter")
        p.add_argument("--only", action="append", metavar="NN", help="only this notebook (number or name); repeatable")
        p.add_argument(
            "-p",
            "--parameter",
            nargs=2,
            action="append",
            metavar=("NAME", "VALUE"),
            help="another parameter; VALUE is read as a Python literal if it is one, else as a string",
        )
        p.add_argument("--notebooks-dir", type=Path, default=NOTEBOOKS_DIR)

    p_run = sub.add_parser(
        "run", help="execute the notebooks with papermill into notebooks/executed/ (full) or build/executed/<profile>/"
    )
    common(p_run, None)
    p_run.add_argument(
        "--executed-dir",
        type=Path,
        default=None,
        help="default: <notebooks-dir>/executed for profile full, <build-dir>/executed/<profile> for any other",
    )
    p_run.add_argument("--build-dir", type=Path, default=BUILD_DIR)

    p_nbval = sub.add_parser("nbval-prepare", help="write the notebooks with parameters set for nbval")
    common(p_nbval, "smoke")
    p_nbval.add_argument("--out-dir", type=Path, default=BUILD_DIR / "nbval")

    p_params = sub.add_parser("params", help="list each notebook's declared parameters")
    p_params.add_argument("--only", action="append", metavar="NN")
    p_params.add_argument("--notebooks-dir", type=Path, default=NOTEBOOKS_DIR)

    p_teach = sub.add_parser("publish-teach", help="copy the teach run's section notebooks into notebooks/executed/teach/")
    p_teach.add_argument("--from", dest="source", type=Path, default=BUILD_DIR / "executed" / "teach")
    p_teach.add_argument("--out", type=Path, default=TEACH_PAGES_DIR)

    args = parser.parse_args(argv)
    try:
        if args.command == "run":
            run(
                args.profile,
                args.only,
                _parameters_from_args(args.parameter),
                args.notebooks_dir,
                args.executed_dir,
                args.build_dir,
            )
        elif args.command == "nbval-prepare":
            nbval_prepare(
                args.profile, _parameters_from_args(args.parameter), args.notebooks_dir, args.out_dir, args.only
            )
        elif args.command == "params":
            for src in discover_notebooks(args.notebooks_dir, args.only):
                ipynb = convert(src, BUILD_DIR / "papermill" / f"{src.stem}.ipynb")
                declared = declared_parameters(ipynb)
                shown = ", ".join(f"{d.name}: {d.type_name or 'any'} = {d.default}" for d in declared.values())
                print(f"{src.stem}: {shown or '(no parameters)'}")
        elif args.command == "publish-teach":
            for path in publish_teach(args.source, args.out):
                print(f"published {repo_relative(path)}")
    except (ParameterError, NotebookError, StaleExecutedCopy, TeachPageError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
