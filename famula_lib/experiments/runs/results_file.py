"""Notebook 03's results file (``results/<profile>/q_network.json``): where it goes, written atomically as JSON
(numpy and torch values as lists and numbers), read back with an error that names it. What goes into it is
:func:`famula_lib.experiments.studies.q_network_study.q_network_summary`."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from famula_lib.experiments.runs.records import RESULTS_DIR, write_text_atomically

__all__ = ["q_network_results_path", "read_results", "write_results"]


def q_network_results_path(profile: str, root: Path | None = None) -> Path:
    """Where notebook 03 writes its numbers: ``results/<profile>/q_network.json`` (under ``root`` instead of
    :data:`famula_lib.experiments.runs.records.RESULTS_DIR` if given)."""
    if not isinstance(profile, str) or not profile or "/" in profile or profile.startswith("."):
        raise ValueError(f"not a profile name: {profile!r}")
    return (Path(root) if root is not None else RESULTS_DIR) / profile / "q_network.json"


def _jsonable(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        if not math.isfinite(v):
            raise ValueError(f"a non-finite number ({v}) cannot go into the results file")
        return v
    if value is None or isinstance(value, str):
        return value
    raise TypeError(f"cannot write a {type(value).__name__} into the results file")


def write_results(path: Path, results: Mapping[str, Any]) -> Path:
    """Write ``results`` as JSON (numpy and torch values as lists and numbers) atomically: a failure leaves any
    previous file untouched. Returns the path."""
    path = Path(path)
    text = json.dumps(_jsonable(results), indent=1, sort_keys=True) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, text)
    return path


def read_results(path: Path) -> dict[str, Any]:
    """Read a results file written by :func:`write_results`; a missing or corrupt one is an error naming it."""
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"no results file {path}; run notebook 03_q_network with this profile") from None
    except json.JSONDecodeError as error:
        raise ValueError(f"corrupt results file {path}: {error}") from error
    if not isinstance(data, dict):
        raise ValueError(f"corrupt results file {path}: expected a JSON object")  # noqa: TRY004 (bad content)
    return data
