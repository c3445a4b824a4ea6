"""Helpers that notebooks call at run time.

`check_parameters` is the notebooks' own guard against bad papermill parameters. Papermill only *warns* about a
parameter that the notebook does not declare (it injects it anyway, in a cell after the `parameters` cell) and it never
checks types. A notebook therefore calls, in the cell right after its `parameters` cell::

    params = check_parameters(globals(), profile=str, seed=int)

which stops with a message naming the bad parameter, whether the notebook was run by `make reproduce`
(`famula_lib.artifact.pipeline`, which also checks before it starts), by nbval, in JupyterLab, or by papermill directly.
"""

from __future__ import annotations

import builtins
import inspect
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from typing import Any

# the records' stamp (notebooks import it from here too)
from famula_lib.experiments.runs.training_path import code_version

# Names that IPython / ipykernel put into a kernel's user namespace. Anything else that is a plain value and was not
# declared is a parameter that somebody injected (or a typo in the parameters cell).
IPYTHON_NAMES = frozenset({"In", "Out", "get_ipython", "exit", "quit", "open", "display"})
_MISSING = object()


def _is_code_object(value: Any) -> bool:
    """Modules, functions, classes and builtins are what imports leave in a namespace; they are not parameters."""
    return (
        inspect.ismodule(value)
        or inspect.isroutine(value)  # functions, methods, builtins
        or inspect.isclass(value)
        or type(value).__module__ == "typing"  # typing.Optional and the like
    )


def type_ok(value: Any, expected: type | tuple[type, ...]) -> bool:
    expected_types = expected if isinstance(expected, tuple) else (expected,)
    for t in expected_types:
        if t is float:
            # An int is an acceptable float (seed-like literals, "1" for "1.0"); a bool is not.
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return True
        elif t is int:
            # bool is a subclass of int, but `runs=True` is a mistake, not a count.
            if isinstance(value, int) and not isinstance(value, bool):
                return True
        elif t is type(None) or t is None:
            if value is None:
                return True
        elif isinstance(value, t):
            return True
    return False


def _type_name(expected: type | tuple[type, ...]) -> str:
    expected_types = expected if isinstance(expected, tuple) else (expected,)
    return " or ".join("None" if t is None or t is type(None) else t.__name__ for t in expected_types)


def check_parameters(namespace: Mapping[str, Any], **declared_types: type | tuple[type, ...]) -> dict[str, Any]:
    """Check a notebook's parameters and return them as a dict.

    `namespace` is the notebook's `globals()`; each keyword names a declared parameter and its type (or a tuple of
    types; `None` stands for NoneType). Raises

    - ValueError naming every non-underscore global that is neither declared nor a module, function, class, builtin or
      IPython name (`In`, `Out`, `get_ipython`, `exit`, `quit`, `open`, ...): an unknown injected parameter;
    - ValueError naming a declared parameter that the namespace does not define (the parameters cell lacks it);
    - TypeError naming every declared parameter whose value has the wrong type. An int is accepted where a float is
      declared (and returned as a float); a bool is never accepted where an int or float is declared.
    """
    for name, expected in declared_types.items():
        expected_types = expected if isinstance(expected, tuple) else (expected,)
        if not all(t is None or isinstance(t, type) for t in expected_types):
            raise TypeError(f"check_parameters: the declared type of {name!r} must be a type, got {expected!r}")

    valid = ", ".join(sorted(declared_types)) or "(none)"
    unknown = sorted(
        name
        for name, value in namespace.items()
        if not name.startswith("_")
        and name not in declared_types
        and name not in IPYTHON_NAMES
        and value is not getattr(builtins, name, _MISSING)
        and not _is_code_object(value)
    )
    if unknown:
        plural = "s" if len(unknown) > 1 else ""
        raise ValueError(f"unknown parameter{plural} {', '.join(map(repr, unknown))}; valid parameters: {valid}")

    missing = sorted(name for name in declared_types if name not in namespace)
    if missing:
        raise ValueError(
            f"declared parameter(s) {', '.join(map(repr, missing))} not defined; the notebook's parameters cell must "
            f"assign every one of: {valid}"
        )

    bad = [
        f"{name!r} must be {_type_name(expected)}, got {type(namespace[name]).__name__} {namespace[name]!r}"
        for name, expected in declared_types.items()
        if not type_ok(namespace[name], expected)
    ]
    if bad:
        raise TypeError("ill-typed parameter: " + "; ".join(bad))

    result = {}
    for name, expected in declared_types.items():
        value = namespace[name]
        expected_types = expected if isinstance(expected, tuple) else (expected,)
        if float in expected_types and int not in expected_types and isinstance(value, int):
            value = float(value)
        result[name] = value
    return result


_STARTED = time.perf_counter()


def provenance(profile: str) -> str:
    """One line for the end of a notebook: the profile, commit, date and wall time (since famula_lib.artifact.notebook was
    imported, i.e. the notebook's start) that produced its outputs."""
    line = (f"profile {profile} | code {code_version()} | {datetime.now(UTC):%Y-%m-%d %H:%M} UTC | "
            f"wall time {time.perf_counter() - _STARTED:.1f} s")
    print(line)
    return line


def folded(summary: str, body: str) -> str:
    """Markdown that shows ``summary`` and keeps ``body`` (markdown: tables, paragraphs) folded until a reader opens
    it: an HTML ``<details>`` block, which Jupyter and the site (myst-nb) both render, the blank lines letting the
    markdown inside be parsed as markdown."""
    if not summary.strip():
        raise ValueError("a folded block needs a summary line to open it by")
    return f"<details><summary>{summary}</summary>\n\n{body.strip()}\n\n</details>"
