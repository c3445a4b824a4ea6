"""Notebook parameters: what each notebook's ``parameters`` cell declares, checking what a caller gives against it
(papermill itself only warns on an unknown parameter), and rewriting a literal in place (for nbval, which cannot
inject parameters). Used by :mod:`famula_lib.artifact.pipeline`."""

from __future__ import annotations

import ast
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from famula_lib.artifact.notebook import type_ok
from famula_lib.experiments.registry.settings import PROFILES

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
# Parameters


def _literal_type_name(source: str) -> str | None:
    try:
        value = ast.literal_eval(source)
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError):
        return None
    return type(value).__name__


def declared_parameters(ipynb_path: Path) -> dict[str, Declared]:
    """The parameters that the notebook's `parameters` cell declares (empty if it has none)."""
    import papermill  # lazy: papermill (5 s), to inspect a notebook only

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
    expected = declared.type
    if expected is None or expected is type(None):  # no type to check against (default None or an expression)
        return True
    return type_ok(value, expected)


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
    """The profile names of :data:`famula_lib.experiments.registry.settings.PROFILES` (``None``: none defined, nothing
    to check against)."""
    return tuple(PROFILES) if PROFILES else None


def check_profile(profile: str) -> None:
    profiles = known_profiles()
    if profiles is not None and profile not in profiles:
        raise ParameterError(f"unknown profile {profile!r}; valid profiles: {', '.join(profiles)}")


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
