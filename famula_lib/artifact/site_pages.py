"""A committed executed notebook as a page of the site (the committed file is never edited): papermill's two
parameter cells become one that names the profile the page was executed with (:func:`merge_parameter_cells`), and
the cells that only check the parameters (``check_parameters(...)``) are left off the page
(:func:`hide_parameter_checks`)."""

from __future__ import annotations

import ast
import io
import json
import tokenize

__all__ = ["as_page", "hide_parameter_checks", "injected_cell", "is_injected", "merge_parameter_cells",
           "parameter_assignments"]

INJECTED_TAG = "injected-parameters"  # the tag of the cell papermill adds with the parameters it was given


def _tags(cell: dict) -> list[str]:
    return list(cell.get("metadata", {}).get("tags", []))


def is_injected(cell: dict) -> bool:
    """Whether ``cell`` (nbformat 4 as JSON) is a code cell papermill tagged ``injected-parameters``."""
    return cell.get("cell_type") == "code" and INJECTED_TAG in _tags(cell)


def injected_cell(nb: dict) -> dict | None:
    """The first code cell of the notebook ``nb`` (nbformat 4 as JSON) that papermill tagged ``injected-parameters``
    (``# Parameters`` / ``profile = "full"``: the parameters it executed the notebook with), the notebook's own
    cell dict (not a copy); None in a notebook papermill gave no parameters."""
    return next((c for c in nb.get("cells", []) if is_injected(c)), None)


def parameter_assignments(source: str) -> dict[str, str]:
    """``name -> source text of its value`` for the top-level ``name = value`` statements of a code cell."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return {}
    return {node.targets[0].id: ast.get_source_segment(source, node.value) for node in tree.body
            if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name)}


def _comment(line: str) -> str:
    """The comment text of one line of code (without ``#``), '' if it has none."""
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(line + "\n").readline))
    except (tokenize.TokenError, SyntaxError, IndentationError):
        return ""
    return next((t.string[1:].strip() for t in tokens if t.type == tokenize.COMMENT), "")


def _executed_with(name: str) -> str:
    return "the profile this page was executed with" if name == "profile" else f"the {name} this page was executed with"


def merge_parameter_cells(nb: dict) -> dict:
    """A copy of the notebook ``nb`` (nbformat 4 as JSON) in which papermill's two parameter cells -- the notebook's
    ``parameters`` cell (its defaults, e.g. ``profile = "quick"``) and the ``injected-parameters`` cell papermill
    added after it (``# Parameters`` / ``profile = "full"``) -- are one cell, in the default cell's place: each
    parameter papermill set is one line with the value the page was executed with, saying so and naming the
    notebook's default; the parameters it did not set keep their lines. A notebook without both cells is returned
    unchanged (as a copy)."""
    nb = json.loads(json.dumps(nb))
    cells = nb.get("cells", [])
    default = next((i for i, c in enumerate(cells) if c.get("cell_type") == "code" and "parameters" in _tags(c)), None)
    injected = injected_cell(nb)
    if default is None or injected is None:
        return nb
    source = "".join(cells[default]["source"])
    values = parameter_assignments("".join(injected["source"]))
    lines = source.splitlines()
    tree = ast.parse(source)
    out: list[str] = []
    done: set[str] = set()
    at = 0
    for node in tree.body:
        out += lines[at:node.lineno - 1]
        at = node.end_lineno
        name = node.targets[0].id if (isinstance(node, ast.Assign) and len(node.targets) == 1
                                      and isinstance(node.targets[0], ast.Name)) else None
        if name not in values:
            out += lines[node.lineno - 1:node.end_lineno]
            continue
        done.add(name)
        was = ast.get_source_segment(source, node.value)
        note = _comment(lines[node.end_lineno - 1])
        out.append(f"{name} = {values[name]}  # {_executed_with(name)} (set by papermill; the notebook's default: "
                   f"{was})" + (f"; {note}" if note else ""))
    out += lines[at:]
    out += [f"{name} = {value}  # {_executed_with(name)} (set by papermill)"
            for name, value in values.items() if name not in done]
    merged = {"cell_type": "code", "execution_count": injected.get("execution_count"),
              "metadata": {"tags": ["parameters"]},
              "outputs": cells[default].get("outputs", []) + injected.get("outputs", []),
              "source": "\n".join(out)}
    if "id" in cells[default]:
        merged["id"] = cells[default]["id"]
    cells[default] = merged
    del cells[next(i for i, c in enumerate(cells) if c is injected)]
    return nb


CHECK_CALL = "check_parameters("
REMOVE_TAG = "remove-cell"  # myst-nb leaves a cell with this tag off the page, source and outputs


def hide_parameter_checks(nb: dict) -> dict:
    """A copy of ``nb`` whose code cells that call ``check_parameters(...)`` (the notebook's guard against an unknown
    or ill-typed parameter, nothing a reader needs) carry myst-nb's ``remove-cell`` tag."""
    nb = json.loads(json.dumps(nb))
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code" and CHECK_CALL in "".join(cell.get("source", "")):
            tags = cell.setdefault("metadata", {}).setdefault("tags", [])
            if REMOVE_TAG not in tags:
                tags.append(REMOVE_TAG)
    return nb


def as_page(nb: dict) -> dict:
    """The notebook as the site shows it: one parameter cell, no parameter checks."""
    return hide_parameter_checks(merge_parameter_cells(nb))
