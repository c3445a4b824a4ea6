"""What the site holds: its pages (the README, the report, ``docs/*.md``, ``famula_lib/README.md`` and the executed
notebooks), the least number of tables each must show, and the answer its index opens with (read from
``paper_results.md``, never typed here)."""

from __future__ import annotations

import json
import re
from pathlib import Path

from famula_lib.artifact.site_tables import count_markdown_tables, notebook_tables, table_spans
from famula_lib.paths import REPO_ROOT

__all__ = ["REPO_ROOT", "TEACH_FOLDER", "SiteError", "documents", "expected_pages", "expected_tables", "index_answer",
           "markdown_pages", "notebooks", "teach_pages"]


class SiteError(RuntimeError):
    """The site could not be built, or a built page has a missing page, image or link."""


def notebooks(root: Path) -> list[Path]:
    found = sorted((root / "notebooks" / "executed").glob("[0-9][0-9]_*.ipynb"))
    if not found:
        raise SiteError(f"no executed notebooks in {root / 'notebooks' / 'executed'}: run `make reproduce` first")
    return found


TEACH_FOLDER = "teach"
"""``notebooks/executed/teach/``: the teach profile's section notebooks (:func:`famula_lib.artifact.outputs.publish_teach`)."""


def teach_pages(root: Path) -> list[Path]:
    """The committed teach pages, in reading order (none is an empty list: the site then has no second list)."""
    return sorted((root / "notebooks" / "executed" / TEACH_FOLDER).glob("[0-9][0-9]_*.ipynb"))


def _page(nb: Path, root: Path) -> str:
    return nb.relative_to(root).with_suffix(".html").as_posix()


def documents(root: Path) -> list[str]:
    """The markdown pages beside the README and the report: ``docs/*.md`` (not ``docs/_*``) and
    ``famula_lib/README.md``, those that exist, relative to ``root``."""
    docs = [p for p in sorted((root / "docs").glob("*.md")) if not p.name.startswith("_")]
    docs += [p for p in [root / "famula_lib" / "README.md"] if p.is_file()]
    return [p.relative_to(root).as_posix() for p in docs]


def markdown_pages(root: Path) -> list[str]:
    return ["README.md", "paper_results.md", *documents(root)]


def expected_pages(root: Path = REPO_ROOT) -> list[str]:
    """The HTML pages the site must have, relative to its root."""
    return (["index.html"] + [name.removesuffix(".md") + ".html" for name in markdown_pages(root)]
            + [_page(nb, root) for nb in notebooks(root) + teach_pages(root)])


def expected_tables(root: Path = REPO_ROOT) -> dict[str, int]:
    """For every page of the site, the least number of ``<table>`` elements it must show: as many as its source
    has markdown tables (the index: its answer's)."""
    report = (root / "paper_results.md").read_text()
    out = {"index.html": count_markdown_tables(index_answer(report))}
    for name in markdown_pages(root):
        out[name.removesuffix(".md") + ".html"] = count_markdown_tables((root / name).read_text())
    for nb in notebooks(root) + teach_pages(root):
        out[_page(nb, root)] = notebook_tables(json.loads(nb.read_text()))
    return out


_REPORT_LINK = "[reproducibility report](paper_results.md)"
_ANSWER = re.compile(r"<!--\s*answer\b[^>]*-->(.*?)<!--\s*/answer\s*-->", re.DOTALL)


def index_answer(paper_results_text: str) -> str:
    """The markdown the index opens with, read from ``paper_results.md`` (never typed here).

    The report's answer screen is what stands between its first line (the title) and its first ``## `` section (of
    that, only what stands between ``<!-- answer ... -->`` and ``<!-- /answer -->`` where the report marks it so):
    if that holds a markdown table, all of it is the answer. Until it does, the answer is the report's first
    markdown table, under the heading it stands under. Either is followed by a sentence linking to the report; a
    report with no table gives the sentence alone."""
    lines = paper_results_text.splitlines()
    head_end = next((i for i, line in enumerate(lines) if line.startswith("## ")), len(lines))
    head = "\n".join(lines[1:head_end]).strip()
    marked = _ANSWER.search(head)
    if marked:
        head = marked.group(1).strip()
    if table_spans(head):
        return f"{head}\n\nEvery number above, how it was measured and the claims' verdicts: the {_REPORT_LINK}.\n"
    spans = table_spans(paper_results_text)
    if not spans:
        return f"The results are in the {_REPORT_LINK}.\n"
    first, last = spans[0]
    heading = next((line.lstrip("#").strip() for line in reversed(lines[:first]) if re.match(r"#{1,6} ", line)), "")
    table = "\n".join(lines[first:last])
    where = f"*{heading}*, the first table of the {_REPORT_LINK}" if heading else f"the first table of the {_REPORT_LINK}"
    return (f"{table}\n\nThis is {where}; the report has every number, how it was measured and the claims' "
            f"verdicts.\n")
