"""Where the executed copy of a notebook goes, and its links: the full profile's copies are committed under
``notebooks/executed/``; any smaller profile's go to ``build/executed/<profile>/`` so that a reader's try never
overwrites the committed reproduction; markdown links written relative to ``notebooks/`` are rewritten to resolve
from the copy's folder."""

from __future__ import annotations

import ast
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from famula_lib.artifact.parameters import ParameterError, declared_parameters
from famula_lib.paths import REPO_ROOT

NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
BUILD_DIR = REPO_ROOT / "build"
COMMITTED_PROFILE = "full"  # the profile whose executed notebooks are committed under notebooks/executed/
NOTEBOOK_PATTERN = re.compile(r"^(\d{2})_[A-Za-z0-9_]+\.py$")

__all__ = ["COMMITTED_PROFILE", "executed_dir_for", "notebook_profile", "relink_markdown"]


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
