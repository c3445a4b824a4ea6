"""Where the executed copy of a notebook goes, and its links: the full profile's copies are committed under
``notebooks/executed/``; any smaller profile's go to ``build/executed/<profile>/`` so that a reader's try never
overwrites the committed reproduction; markdown links written relative to ``notebooks/`` are rewritten to resolve
from the copy's folder.

**The teach pages** (issue "course", item 3): the ``teach`` profile's executed section notebooks, published beside the
full ones. At ``full`` the section notebooks (05-07) read the committed 25-run records; a reader of the site would never see a
learner learn there. At ``teach`` they train every setting small (2 runs x 12 episodes, in the world where one run
learns within minutes) and show the curves leave the random band. ``make reproduce PROFILE=teach`` writes those
executed notebooks to ``build/executed/teach/``; :func:`publish_teach` copies the ones that train at ``teach`` (the
sources that call :data:`TRAINS_AT_TEACH`) into the committed ``notebooks/executed/teach/``, which the site renders as
a second list of pages. Nothing is re-executed; two things change, and the page says so: a first markdown cell
says what the page is and links the full page, and a link to a notebook that is not published at ``teach`` points
at its full page (``../NN_name.ipynb``). Outputs, figures and the provenance line stay as the run wrote them.

A page is published only from a run of ``profile = "teach"`` whose provenance line names a clean commit
(:func:`page_stamp`); anything else is a :class:`TeachPageError`.

    python -m famula_lib.artifact.pipeline publish-teach [--from build/executed/teach]
"""

from __future__ import annotations

import ast
import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from famula_lib.artifact.parameters import ParameterError, declared_parameters
from famula_lib.artifact.site_pages import injected_cell, parameter_assignments
from famula_lib.paths import REPO_ROOT

NOTEBOOKS_DIR = REPO_ROOT / "notebooks"
BUILD_DIR = REPO_ROOT / "build"
COMMITTED_PROFILE = "full"  # the profile whose executed notebooks are committed under notebooks/executed/
NOTEBOOK_PATTERN = re.compile(r"^(\d{2})_[A-Za-z0-9_]+\.py$")

__all__ = [
    "COMMITTED_PROFILE",
    "TEACH_PAGES_DIR",
    "TRAINS_AT_TEACH",
    "TeachPageError",
    "cell_text",
    "executed_dir_for",
    "notebook_profile",
    "page_stamp",
    "publish_teach",
    "relink_markdown",
    "teach_notebooks",
]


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


# ---------------------------------------------------------------------------------------------------------------------
# The teach pages

TEACH_PROFILE = "teach"
TEACH_PAGES_DIR = NOTEBOOKS_DIR / "executed" / TEACH_PROFILE
"""The committed teach pages: ``notebooks/executed/teach/NN_name.ipynb``."""
TRAINS_AT_TEACH = "profile_group("
"""What a section notebook calls to train its settings at the notebook's profile (``paper/sections.py``)."""
STAMP = re.compile(r"^profile (?P<profile>\S+) \| code (?P<code>\S+) \| (?P<when>[^|]+) \| wall time (?P<wall>[\d.]+) s$",
                   re.MULTILINE)
_NOTEBOOK_LINK = re.compile(r"\]\((?P<stem>\d\d_[A-Za-z0-9_]+)\.ipynb(?P<anchor>#[^)]*)?\)")


class TeachPageError(RuntimeError):
    """A teach page that cannot be published: missing, of another profile, or of uncommitted code."""


def teach_notebooks(notebooks_dir: Path = NOTEBOOKS_DIR) -> list[str]:
    """The stems of the notebook sources that train at the ``teach`` profile, in reading order."""
    return [p.stem for p in sorted(notebooks_dir.glob("[0-9][0-9]_*.py")) if TRAINS_AT_TEACH in p.read_text()]


def cell_text(cell: dict) -> str:
    """A cell's source as one string (nbformat stores it as a string or as a list of lines)."""
    source = cell.get("source", "")
    return source if isinstance(source, str) else "".join(source)


def page_stamp(nb: dict) -> dict[str, str] | None:
    """The provenance line an executed notebook printed last (``profile P | code C | date | wall time W s``), as its
    fields; None where it printed none."""
    found = None
    for cell in nb.get("cells", []):
        for output in cell.get("outputs", []) if cell.get("cell_type") == "code" else []:
            text = output.get("text", "") or "".join(output.get("data", {}).get("text/plain", ""))
            for match in STAMP.finditer(text if isinstance(text, str) else "".join(text)):
                found = match.groupdict()
    return found


def _injected_profile(nb: dict) -> str | None:
    """The profile papermill executed ``nb`` with (its injected-parameters cell's ``profile``); None where none."""
    cell = injected_cell(nb)
    value = parameter_assignments(cell_text(cell)).get("profile") if cell is not None else None
    return value.strip("\"'") if value else None


def _to_full_pages(text: str, published: set[str]) -> str:
    """Links to a notebook that is not published at teach name its full page, one folder up."""
    def full(match: re.Match) -> str:
        if match["stem"] in published:
            return match[0]
        return f"](../{match['stem']}.ipynb{match['anchor'] or ''})"
    return _NOTEBOOK_LINK.sub(full, text)


def _banner(stem: str, stamp: dict[str, str]) -> dict:
    return {"cell_type": "markdown", "metadata": {"tags": ["teach-banner"]},
            "source": (f"**Trained small while you watch.** This page is notebook {stem[:2]} executed with `profile = "
                       f"\"teach\"` (code {stamp['code']}, {stamp['when'].strip()}, {stamp['wall']} s of wall time): "
                       f"every setting trained for 2 runs x 12 episodes in the world where one run learns within "
                       f"minutes, so the curves below show learning. Two runs are not evidence; the claims are read "
                       f"on the committed 25-run records, on [the full page](../{stem}.ipynb).")}


def publish_teach(source_dir: Path = BUILD_DIR / "executed" / TEACH_PROFILE, out: Path = TEACH_PAGES_DIR,
            notebooks_dir: Path = NOTEBOOKS_DIR) -> list[Path]:
    """Copy the teach run's executed section notebooks from ``source_dir`` into ``out`` as teach pages; returns their
    paths. Every page is checked before any is written."""
    stems = teach_notebooks(notebooks_dir)
    if not stems:
        raise TeachPageError(f"no notebook in {notebooks_dir} trains at teach (none calls {TRAINS_AT_TEACH!r})")
    pages = {}
    for stem in stems:
        path = source_dir / f"{stem}.ipynb"
        if not path.is_file():
            raise TeachPageError(f"{path} is missing: run `make reproduce PROFILE=teach` first")
        nb = json.loads(path.read_text())
        profile, stamp = _injected_profile(nb), page_stamp(nb)
        if profile != TEACH_PROFILE or stamp is None or stamp["profile"] != TEACH_PROFILE:
            raise TeachPageError(f"{path} was not executed with profile teach (parameter {profile!r}, provenance "
                                 f"{stamp and stamp['profile']!r})")
        if stamp["code"].endswith("+dirty") or stamp["code"] == "unknown":
            raise TeachPageError(f"{path} was executed from uncommitted code ({stamp['code']}): commit, then rerun")
        pages[stem] = (nb, stamp)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, (nb, stamp) in pages.items():
        for cell in nb["cells"]:
            if cell.get("cell_type") == "markdown":
                cell["source"] = _to_full_pages(cell_text(cell), set(stems))
        nb["cells"].insert(0, _banner(stem, stamp))
        target = out / f"{stem}.ipynb"
        target.write_text(json.dumps(nb, indent=1, ensure_ascii=False) + "\n")
        written.append(target)
    for stale in set(out.glob("[0-9][0-9]_*.ipynb")) - set(written):
        stale.unlink()
    return written
