"""Markdown tables on the site's pages: where a source has them (the parser myst uses, so a table here is a table on
the page), how many a notebook's page must show, and which a rendered page left as text."""

from __future__ import annotations

import itertools
import re

from markdown_it import MarkdownIt

__all__ = ["count_markdown_tables", "notebook_tables", "raw_markdown_tables", "table_spans"]


def _markdown_parser():
    return MarkdownIt("commonmark").enable("table")


def table_spans(text: str) -> list[tuple[int, int]]:
    """The ``(first, past-last)`` line ranges of the markdown tables of ``text`` (none inside code blocks)."""
    return [tuple(tok.map) for tok in _markdown_parser().parse(text) if tok.type == "table_open" and tok.map]


def count_markdown_tables(text: str) -> int:
    return len(table_spans(text))


_ROW = re.compile(r"^\s*\|.*\|\s*$")
# a delimiter row; "---" may have become an em or en dash (smart quotes) on its way into the page
_DELIMITER = re.compile(r"^\s*\|(?:\s*:?[-\u2013\u2014]+:?\s*\|)+\s*$")


def raw_markdown_tables(text: str) -> list[str]:
    """The header rows of the markdown tables left as text in ``text`` (a page's paragraph or preformatted block):
    a line ``| ... |`` followed by a delimiter line ``|---|...``."""
    lines = text.splitlines()
    return [a.strip() for a, b in itertools.pairwise(lines) if _ROW.match(a) and _DELIMITER.match(b)]


def notebook_tables(nb: dict) -> int:
    """How many tables the notebook's page must show: the markdown tables of its markdown cells and of its
    ``text/markdown`` outputs, and the ``<table>`` elements of its ``text/html`` outputs (which win over markdown)."""
    n = 0
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "markdown":
            n += count_markdown_tables("".join(cell.get("source", "")))
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if "text/html" in data:
                n += "".join(data["text/html"]).lower().count("<table")
            elif "text/markdown" in data:
                n += count_markdown_tables("".join(data["text/markdown"]))
    return n
