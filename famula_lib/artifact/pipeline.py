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

`nbval-prepare` writes the notebooks for nbval to build/nbval/ with a parameter literal (the profile) replaced in their
parameters cell, since nbval itself cannot inject parameters.

    python -m famula_lib.artifact.pipeline run --profile quick [--only 01 --only 03] [-p seed 3]
    python -m famula_lib.artifact.pipeline params [--only 01]
    python -m famula_lib.artifact.pipeline nbval-prepare --profile smoke
"""

from __future__ import annotations

import argparse
import ast
import contextlib
import os
import re
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
EXECUTED_DIR = NOTEBOOKS_DIR / "executed"
BUILD_DIR = REPO_ROOT / "build"
COMMITTED_PROFILE = "full"  # the profile whose executed notebooks are committed under notebooks/executed/
KERNEL_NAME = "python3"
NOTEBOOK_PATTERN = re.compile(r"^(\d{2})_[A-Za-z0-9_]+\.py$")

# Parameter types by the names papermill infers (annotation / type comment) or that we infer from a default literal.
_TYPES_BY_NAME: dict[str, type] = {
    "str": str,
    "int": int,
    "float": float,
    "bool": bool,
    "list": list,
    "dict": dict,
    "tuple": tuple,
    "NoneType": type(None),
}


class ParameterError(ValueError):
    """An unknown parameter, or one the notebooks cannot take."""


class ParameterTypeError(ParameterError, TypeError):
    """A parameter whose value has the wrong type."""


class NotebookError(RuntimeError):
    """A notebook is malformed for the pipeline (no parameters cell, ...) or failed to execute."""


@dataclass(frozen=True)
class Declared:
    """A parameter as the notebook's parameters cell declares it."""

    name: str
    type_name: str | None  # "str", "int", ...; None if it cannot be told
    default: str  # the literal's source text

    @property
    def type(self) -> type | None:
        return _TYPES_BY_NAME.get(self.type_name or "")


# ---------------------------------------------------------------------------------------------------------------------
# Finding and converting notebooks


def discover_notebooks(notebooks_dir: Path = NOTEBOOKS_DIR, only: Sequence[str] | None = None) -> list[Path]:
    """The notebook sources `NN_name.py` in numeric order; `only` keeps those whose number or stem is listed."""
    notebooks_dir = Path(notebooks_dir)
    found = sorted(
        (p for p in notebooks_dir.glob("*.py") if NOTEBOOK_PATTERN.match(p.name)),
        key=lambda p: (int(p.name[:2]), p.name),
    )
    if not only:
        return found
    selected = []
    for key in only:
        matches = [p for p in found if key in (p.name[:2], p.stem, p.name)]
        if not matches:
            valid = ", ".join(p.stem for p in found) or "(none)"
            raise NotebookError(f"--only {key!r} matches no notebook in {notebooks_dir}; notebooks: {valid}")
        selected.extend(m for m in matches if m not in selected)
    return sorted(selected, key=lambda p: (int(p.name[:2]), p.name))


def read_source(py_path: Path):
    """The notebook of a jupytext percent source, as an nbformat node (the file is only read)."""
    import jupytext

    nb = jupytext.read(Path(py_path), fmt="py:percent")
    # The text representation / pairing metadata belongs to the source, not to the .ipynb copies made from it.
    nb.metadata.pop("jupytext", None)
    nb.metadata.setdefault(
        "kernelspec", {"name": KERNEL_NAME, "display_name": "Python 3 (ipykernel)", "language": "python"}
    )
    nb.metadata.setdefault("language_info", {"name": "python"})
    return nb


def convert(py_path: Path, out_path: Path) -> Path:
    """Write the .ipynb of the jupytext source `py_path` to `out_path`."""
    import nbformat

    nb = read_source(py_path)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(out_path))
    return out_path


# ---------------------------------------------------------------------------------------------------------------------
# Parameters


def _literal_type_name(source: str) -> str | None:
    try:
        value = ast.literal_eval(source)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None
    return type(value).__name__


def declared_parameters(ipynb_path: Path) -> dict[str, Declared]:
    """The parameters that the notebook's `parameters` cell declares (empty if it has none)."""
    import papermill

    inspected = papermill.inspect_notebook(str(ipynb_path))
    declared = {}
    for name, info in inspected.items():
        type_name = info.get("inferred_type_name")
        if type_name in (None, "None"):
            type_name = _literal_type_name(info.get("default", ""))
        declared[name] = Declared(name=name, type_name=type_name, default=info.get("default", ""))
    return declared


def has_parameters_cell(nb) -> bool:
    return any("parameters" in cell.get("metadata", {}).get("tags", []) for cell in nb.cells)


def parse_value(text: str) -> Any:
    """A command-line parameter value: a Python literal if it is one (3, 0.5, True, [1, 2]), else the string."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return text


def _accepts(declared: Declared, value: Any) -> bool:
    from famula_lib.artifact.notebook import _type_ok

    expected = declared.type
    if expected is None or expected is type(None):  # no type to check against (default None or an expression)
        return True
    return _type_ok(value, expected)


def check_given(declared: Mapping[str, Declared], given: Mapping[str, Any], notebook: str) -> None:
    """Raise ParameterError for a given parameter the notebook does not declare, ParameterTypeError for a wrong type."""
    valid = ", ".join(f"{d.name}: {d.type_name or 'any'} (default {d.default})" for d in declared.values()) or "(none)"
    unknown = [name for name in given if name not in declared]
    if unknown:
        raise ParameterError(
            f"{notebook}: unknown parameter {', '.join(map(repr, unknown))}; valid parameters: {valid}"
        )
    for name, value in given.items():
        if not _accepts(declared[name], value):
            raise ParameterTypeError(
                f"{notebook}: parameter {name!r} must be {declared[name].type_name} "
                f"(default {declared[name].default}), got {type(value).__name__} {value!r}; valid parameters: {valid}"
            )


def known_profiles() -> tuple[str, ...] | None:
    """The profile names that famula_lib.experiments.experiment defines as PROFILES, if it does (None: not checked here)."""
    import importlib

    try:
        experiment = importlib.import_module("famula_lib.experiments.experiment")
    except ModuleNotFoundError as error:
        if error.name == "famula_lib.experiments.experiment":
            return None
        raise
    profiles = getattr(experiment, "PROFILES", None)
    return tuple(profiles) if profiles else None


def check_profile(profile: str) -> None:
    profiles = known_profiles()
    if profiles is not None and profile not in profiles:
        raise ParameterError(f"unknown profile {profile!r}; valid profiles: {', '.join(profiles)}")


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


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _relative(path: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def notebook_profile(ipynb_path: Path, given: Mapping[str, Any]) -> str | None:
    """The profile a notebook runs under: the given one, else the literal default of its `profile` parameter (None if
    it declares no profile, or not as a string literal)."""
    if "profile" in given:
        return given["profile"]
    declared = declared_parameters(ipynb_path).get("profile")
    if declared is None:
        return None
    try:
        value = ast.literal_eval(declared.default)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None
    return value if isinstance(value, str) else None


def executed_dir_for(profile: str | None, notebooks_dir: Path = NOTEBOOKS_DIR, build_dir: Path = BUILD_DIR) -> Path:
    """Where the executed copy of a notebook run under `profile` goes: `<notebooks_dir>/executed/` (committed) for the
    paper's full profile and for a notebook that takes no profile, `<build_dir>/executed/<profile>/` (ignored) for
    any other, so that a smaller profile never overwrites the committed full reproduction."""
    if profile is None or profile == COMMITTED_PROFILE:
        return Path(notebooks_dir) / "executed"
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", profile) or profile in (".", ".."):
        raise ParameterError(f"profile {profile!r} cannot name a folder")
    return Path(build_dir) / "executed" / profile


_LINK = re.compile(r"(!?\[[^\]]*\]\()(<[^>]*>|[^)\s]+)")
_HTML_LINK = re.compile(r"""((?:href|src)=["'])([^"']+)""")


def _relink(target: str, source_dir: Path, out_dir: Path) -> str:
    bare = target[1:-1] if target.startswith("<") and target.endswith(">") else target
    path, hash_, fragment = bare.partition("#")
    if not path or re.match(r"^[A-Za-z][A-Za-z0-9+.-]*:", path) or path.startswith(("/", "~")):
        return target  # an anchor, a URL (http:, mailto:, attachment:), an absolute path: left alone
    if "/" not in path and path.endswith(".ipynb") and NOTEBOOK_PATTERN.match(path[: -len(".ipynb")] + ".py"):
        return target  # another notebook's executed copy (`03_q_network.ipynb`): a sibling in the same folder
    new = Path(os.path.relpath(Path(source_dir) / path, Path(out_dir))).as_posix() + hash_ + fragment
    return f"<{new}>" if target.startswith("<") else new


def relink_markdown(nb, source_dir: Path, out_dir: Path) -> int:
    """Rewrite, in place, the relative links (markdown `[text](path)`, `![alt](path)` and HTML `href=`/`src=`) of the
    notebook's markdown cells, written relative to `source_dir`, so that they resolve from `out_dir`; return how many
    changed. URLs, anchors, absolute paths and links to another notebook's executed copy (`NN_name.ipynb`, which
    lies beside this one in `out_dir`) are left alone."""
    changed = 0
    if Path(source_dir).resolve() == Path(out_dir).resolve():
        return 0
    for cell in nb.cells:
        if cell.cell_type != "markdown":
            continue
        def sub(m: re.Match) -> str:
            nonlocal changed
            new = _relink(m.group(2), source_dir, out_dir)
            changed += new != m.group(2)
            return m.group(1) + new
        cell.source = _HTML_LINK.sub(sub, _LINK.sub(sub, cell.source))
    return changed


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
    import nbformat
    import papermill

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
            _log(f"[{i}/{len(converted)}] {src.stem} ({shown}) ...")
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
                )
            except Exception as error:  # papermill.PapermillExecutionError and kernel failures
                elapsed = time.perf_counter() - t0
                _log(
                    f"[{i}/{len(converted)}] {src.stem} FAILED after {elapsed:.1f} s; the failed notebook is "
                    f"{_relative(attempt)}; the previous {_relative(out_dir / (src.stem + '.ipynb'))}, if any, is kept"
                )
                raise NotebookError(f"{src.name} failed: {error}") from error
            elapsed = time.perf_counter() - t0
            # Machine-independent provenance in the committed copy.
            nb = nbformat.read(str(attempt), as_version=4)
            target = out_dir / f"{src.stem}.ipynb"
            pm = nb.metadata.get("papermill", {})
            pm["input_path"] = _relative(src)
            pm["output_path"] = _relative(target)
            relink_markdown(nb, notebooks_dir, out_dir)
            out_dir.mkdir(parents=True, exist_ok=True)
            nbformat.write(nb, str(attempt))
            os.replace(attempt, target)
            done.append(target)
            _log(f"[{i}/{len(converted)}] {src.stem} done in {elapsed:.1f} s -> {_relative(target)}")
    _log(f"{len(done)} notebook(s) executed in {time.perf_counter() - t_all:.1f} s")
    return done


# ---------------------------------------------------------------------------------------------------------------------
# nbval


def set_parameter_literal(nb, name: str, value: Any, notebook: str = "notebook") -> None:
    """Replace the literal assigned to `name` in the notebook's parameters cell by `repr(value)`, in place.

    The new value must have the type of the old literal (int accepted for float); the rest of the cell is untouched.
    """
    cells = [c for c in nb.cells if "parameters" in c.get("metadata", {}).get("tags", [])]
    if not cells:
        raise NotebookError(f"{notebook}: no cell tagged 'parameters'")
    cell = cells[0]
    source = cell.source
    tree = ast.parse(source)
    for node in tree.body:
        targets = (
            node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        )
        if not any(isinstance(t, ast.Name) and t.id == name for t in targets) or node.value is None:
            continue
        old = ast.get_source_segment(source, node.value)
        declared = Declared(name, _literal_type_name(old or ""), old or "")
        if declared.type_name is None:
            raise NotebookError(f"{notebook}: parameter {name!r} is not assigned a literal ({old!r})")
        if not _accepts(declared, value):
            raise ParameterTypeError(
                f"{notebook}: parameter {name!r} must be {declared.type_name} (default {old}), got "
                f"{type(value).__name__} {value!r}"
            )
        starts = _line_starts(source)
        start = starts[node.value.lineno - 1] + _char_offset(source, starts, node.value.lineno, node.value.col_offset)
        end = starts[node.value.end_lineno - 1] + _char_offset(
            source, starts, node.value.end_lineno, node.value.end_col_offset
        )
        cell.source = source[:start] + repr(value) + source[end:]
        return
    valid = ", ".join(declared_names_in(source)) or "(none)"
    raise ParameterError(f"{notebook}: parameters cell does not assign {name!r}; it declares: {valid}")


def _line_starts(source: str) -> list[int]:
    """Character index at which each line (as ast counts lines) starts."""
    return [0] + [m.end() for m in re.finditer(r"\r\n|\r|\n", source)]


def _char_offset(source: str, starts: list[int], lineno: int, utf8_offset: int) -> int:
    """ast's col_offset counts UTF-8 bytes within its line; convert it to a count of characters."""
    line = source[starts[lineno - 1] :]
    return len(line.encode("utf-8")[:utf8_offset].decode("utf-8"))


def declared_names_in(source: str) -> list[str]:
    names = []
    for node in ast.parse(source).body:
        targets = (
            node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        )
        names.extend(t.id for t in targets if isinstance(t, ast.Name))
    return names


def nbval_prepare(
    profile: str | None = "smoke",
    parameters: Mapping[str, Any] | None = None,
    notebooks_dir: Path = NOTEBOOKS_DIR,
    out_dir: Path = BUILD_DIR / "nbval",
    only: Sequence[str] | None = None,
) -> list[Path]:
    """Write `out_dir/NN_name.ipynb` for every notebook, with the given parameter literals set; return the paths.

    Stale .ipynb files in `out_dir` are removed first, so nbval runs exactly the current notebooks.
    """
    import nbformat

    given = dict(parameters or {})
    if profile is not None:
        check_profile(profile)
        given["profile"] = profile
    out_dir = Path(out_dir)
    sources = discover_notebooks(notebooks_dir, only)
    prepared = []
    notebooks = []
    for src in sources:  # everything checked before anything is written
        nb = read_source(src)
        for name, value in given.items():
            set_parameter_literal(nb, name, value, notebook=src.name)
        notebooks.append((src, nb))
    if out_dir.exists():
        for stale in out_dir.glob("*.ipynb"):
            stale.unlink()
    out_dir.mkdir(parents=True, exist_ok=True)
    for src, nb in notebooks:
        target = out_dir / f"{src.stem}.ipynb"
        nbformat.write(nb, str(target))
        prepared.append(target)
    shown = ", ".join(f"{k}={v!r}" for k, v in given.items()) or "defaults"
    _log(f"nbval-prepare: {len(prepared)} notebook(s) ({shown}) -> {_relative(out_dir)}")
    return prepared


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
    except (ParameterError, NotebookError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
