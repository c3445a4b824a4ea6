"""The built site checked without a browser: every page is there, every image, script, stylesheet and internal link
resolves (an ``#anchor`` to an id of its page), nothing comes from the network, and no markdown table is left as
text (:func:`check_site`)."""

from __future__ import annotations

import html.parser
from pathlib import Path
from urllib.parse import unquote, urlsplit

from famula_lib.artifact.site_layout import REPO_ROOT, SiteError, expected_pages, expected_tables
from famula_lib.artifact.site_tables import raw_markdown_tables

__all__ = ["SITE_DIR", "check_site"]

SITE_DIR = REPO_ROOT / "build" / "site"


class _Refs(html.parser.HTMLParser):
    _BLOCKS = ("p", "pre")  # where a markdown table left unparsed ends up

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.images: list[str] = []
        self.scripts: list[str] = []
        self.ids: set[str] = set()
        self.tables = 0
        self.raw_tables: list[str] = []
        self._block: list[str] | None = None
        self._depth = 0

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if a.get("id"):
            self.ids.add(a["id"])
        if tag == "table":
            self.tables += 1
        if tag in self._BLOCKS:
            if self._block is None:
                self._block = []
            self._depth += 1
        if tag == "a" and a.get("href"):
            self.links.append(a["href"])
        elif tag == "img" and a.get("src"):
            self.images.append(a["src"])
        elif tag == "script" and a.get("src"):
            self.scripts.append(a["src"])
        elif tag == "link" and a.get("href"):
            self.scripts.append(a["href"])

    def handle_data(self, data):
        if self._block is not None:
            self._block.append(data)

    def handle_endtag(self, tag):
        if tag in self._BLOCKS and self._block is not None:
            self._depth -= 1
            if self._depth <= 0:
                self.raw_tables += raw_markdown_tables("".join(self._block))
                self._block, self._depth = None, 0


def _parse(page: Path) -> _Refs:
    refs = _Refs()
    refs.feed(page.read_text(errors="replace"))
    return refs


def check_site(out: Path = SITE_DIR, root: Path = REPO_ROOT) -> dict:
    """Every expected page exists; every image, script, stylesheet and internal link of every page resolves to a
    file of the site (and an ``#anchor`` to an id of its page); nothing is loaded from the network; no page holds a
    markdown table left as text (:func:`raw_markdown_tables`), and every page has at least as many ``<table>``
    elements as its source has markdown tables (:func:`expected_tables`). Returns counts (``tables``: page -> its
    ``<table>`` elements); raises :class:`SiteError` listing every problem."""
    problems: list[str] = []
    for rel in expected_pages(root):
        if not (out / rel).is_file():
            problems.append(f"missing page {rel}")
    pages = sorted(out.rglob("*.html"))
    parsed = {p: _parse(p) for p in pages}
    least = expected_tables(root)
    tables: dict[str, int] = {}
    n_links = n_images = 0
    for page, refs in parsed.items():
        rel = page.relative_to(out)
        if rel.as_posix() in least:
            tables[rel.as_posix()] = refs.tables
            if refs.tables < least[rel.as_posix()]:
                problems.append(f"{rel}: {refs.tables} <table> elements, but its source has "
                                f"{least[rel.as_posix()]} markdown tables")
        for row in refs.raw_tables:
            problems.append(f"{rel}: a markdown table left as text: {row[:80]}")
        for src in refs.images + refs.scripts:
            parts = urlsplit(src)
            if parts.scheme in ("http", "https") or src.startswith("//"):
                problems.append(f"{rel}: loads {src} from the network")
                continue
            if parts.scheme == "data" or not parts.path:
                continue
            n_images += src in refs.images
            if not (page.parent / unquote(parts.path)).resolve().is_file():
                problems.append(f"{rel}: {src} does not resolve")
        for href in refs.links:
            parts = urlsplit(href)
            if parts.scheme or href.startswith("//"):
                continue
            n_links += 1
            target = (page.parent / unquote(parts.path)).resolve() if parts.path else page.resolve()
            if not target.is_file():
                problems.append(f"{rel}: link {href} does not resolve")
            elif parts.fragment and target.suffix == ".html":
                ids = parsed[target].ids if target in parsed else _parse(target).ids
                if parts.fragment not in ids:
                    problems.append(f"{rel}: link {href}: no id {parts.fragment!r} in {target.name}")
    if problems:
        raise SiteError(f"{len(problems)} problem(s) in {out}:\n  " + "\n  ".join(problems[:50]))
    return {"pages": len(pages), "links": n_links, "images": n_images, "tables": tables}
