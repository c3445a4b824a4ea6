"""The notebooks' sources and their copies for nbval: `notebooks/NN_name.py` (jupytext percent scripts), found in
numeric order, read as nbformat nodes (the .py is only read, never written) and written as .ipynb under build/.

nbval's half of `make test` (:func:`nbval_prepare`): the notebooks written to build/nbval/ with a parameter literal
(the profile) set in their parameters cell, since nbval itself cannot inject parameters. A code cell that starts with
the line `# NBVAL_CHECK_OUTPUT` (its output depends on neither the profile nor the clock: a table computed from
committed records, a source listing) gets the outputs of the same cell in the committed executed notebook
(`notebooks/executed/NN_name.ipynb`; the mark line itself is not compared), and nbval (run with `--nbval-lax`, which
compares just those cells) checks that today's code prints exactly that again; `tests/nbval_sanitize.cfg` lists what
may legitimately differ. A marked cell with no identical source in the executed copy is an error: the committed
reading is stale (`make reproduce ONLY=NN`).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import jupytext
import nbformat

from famula_lib.artifact.outputs import NOTEBOOK_PATTERN, cell_text
from famula_lib.artifact.parameters import NotebookError, check_profile, set_parameter_literal
from famula_lib.artifact.site_pages import is_injected
from famula_lib.paths import REPO_ROOT

__all__ = ["BUILD_DIR", "CHECK_OUTPUT_MARK", "EXECUTED_DIR", "KERNEL_NAME", "NOTEBOOKS_DIR", "StaleExecutedCopy",
           "convert", "discover_notebooks", "inject_reference_outputs", "log", "nbval_prepare", "read_source",
           "repo_relative", "stale_code_cells"]

NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
EXECUTED_DIR = NOTEBOOKS_DIR / "executed"
BUILD_DIR = REPO_ROOT / "build"
KERNEL_NAME = "python3"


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
    nb = read_source(py_path)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, str(out_path))
    return out_path


def log(message: str) -> None:
    """A line of the pipeline's progress, on stderr."""
    print(message, file=sys.stderr, flush=True)


def repo_relative(path: Path) -> str:
    """``path`` relative to the repository where it lies inside it (for messages), else as given."""
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


# ---------------------------------------------------------------------------------------------------------------------
# nbval
CHECK_OUTPUT_MARK = "# NBVAL_CHECK_OUTPUT"


class StaleExecutedCopy(RuntimeError):
    """A cell marked for output checking differs from (or is missing in) the committed executed notebook."""


def inject_reference_outputs(nb, executed_path: Path, notebook: str) -> int:
    """Copy, into every code cell of ``nb`` marked with ``# NBVAL_CHECK_OUTPUT``, the outputs of the code cell with
    the identical source in the committed executed notebook ``executed_path``. Returns how many cells were marked."""
    marked = [c for c in nb.cells if c.cell_type == "code" and c.source.lstrip().startswith(CHECK_OUTPUT_MARK)]
    if not marked:
        return 0
    if not executed_path.exists():
        raise StaleExecutedCopy(f"{notebook}: {len(marked)} cell(s) are marked {CHECK_OUTPUT_MARK} but there is no "
                                f"executed copy {repo_relative(executed_path)}: run `make reproduce ONLY={notebook[:2]}`")
    def unmarked(source: str) -> str:  # the mark itself may be absent from an executed copy made before it was added
        return "\n".join(line for line in source.strip().splitlines() if line.strip() != CHECK_OUTPUT_MARK).strip()

    executed = {unmarked(c.source): c for c in nbformat.read(str(executed_path), as_version=4).cells
                if c.cell_type == "code"}
    for cell in marked:
        ref = executed.get(unmarked(cell.source))
        if ref is None:
            first = cell.source.strip().splitlines()[1:2] or [""]
            raise StaleExecutedCopy(f"{notebook}: the cell marked {CHECK_OUTPUT_MARK} that begins {first[0]!r} has no "
                                    f"identical cell in {repo_relative(executed_path)}: the committed reading is stale; "
                                    f"run `make reproduce ONLY={notebook[:2]}`")
        cell.execution_count = ref.execution_count or 1  # nbval treats a cell without a count as never run
        cell.outputs = [o for o in ref.outputs if o.get("output_type") != "display_data"
                        or "text/markdown" in o.get("data", {}) or "text/plain" in o.get("data", {})]
    return len(marked)


def nbval_prepare(
    profile: str | None = "smoke",
    parameters: Mapping[str, Any] | None = None,
    notebooks_dir: Path = NOTEBOOKS_DIR,
    out_dir: Path = BUILD_DIR / "nbval",
    only: Sequence[str] | None = None,
    executed_dir: Path | None = None,
) -> list[Path]:
    """Write `out_dir/NN_name.ipynb` for every notebook, with the given parameter literals set and the reference
    outputs of its ``# NBVAL_CHECK_OUTPUT`` cells taken from `executed_dir` (default `notebooks/executed/` beside
    `notebooks_dir`); return the paths.

    Stale .ipynb files in `out_dir` are removed first, so nbval runs exactly the current notebooks.
    """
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
        executed = (executed_dir if executed_dir is not None else Path(notebooks_dir) / "executed") / f"{src.stem}.ipynb"
        inject_reference_outputs(nb, executed, src.name)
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
    log(f"nbval-prepare: {len(prepared)} notebook(s) ({shown}) -> {repo_relative(out_dir)}")
    return prepared


def stale_code_cells(executed: dict, py_path: Path) -> list[int]:
    """Where an executed notebook (nbformat 4 as JSON) no longer runs its source's code: the indices (among the code
    cells) at which its code cells, papermill's injected parameters left out, differ from those of the jupytext
    source ``py_path``, the count differing too; [] for an executed copy of the current source. Markdown is not
    compared (the executed copy's links are rewritten; a published page may carry a note)."""
    def code(cells) -> list[str]:
        return [cell_text(c) for c in cells if c["cell_type"] == "code" and not is_injected(c)]
    ran, now = code(executed.get("cells", [])), code(read_source(py_path).cells)
    differ = [i for i, (a, b) in enumerate(zip(ran, now)) if a.strip() != b.strip()]
    return differ + ([min(len(ran), len(now))] if len(ran) != len(now) else [])
