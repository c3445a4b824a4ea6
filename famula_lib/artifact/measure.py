"""How much a reader meets in each executed notebook: the words it was written with (markdown cells), the words its
cells print or display (outputs), and the tables it shows (markdown tables in text/markdown outputs and in markdown
cells, HTML tables in text/html outputs).

    python -m famula_lib.artifact.measure [notebooks/executed]      # one line per notebook
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path

from famula_lib.paths import REPO_ROOT

__all__ = ["NotebookSize", "measure_dir", "measure_notebook", "size_table"]

_WORD = re.compile(r"[A-Za-z0-9][A-Za-z0-9'%.,+\-]*")
_TABLE_DELIMITER = re.compile(r"^\s*\|(?:\s*:?-+:?\s*\|)+\s*$", re.MULTILINE)
_HTML_TABLE = re.compile(r"<table\b", re.IGNORECASE)
_CODE_FENCE = re.compile(r"```.*?```", re.DOTALL)
_TAGS = re.compile(r"<[^>]+>")
_IMAGE = re.compile(r"!\[[^\]]*\]\([^)]*\)")


@dataclass(frozen=True)
class NotebookSize:
    name: str
    authored_words: int  # markdown cells
    output_words: int  # what the cells print or display (text/markdown, text/plain streams and results)
    tables: int  # markdown or HTML tables in the outputs and the markdown cells

    def row(self) -> str:
        return f"| {self.name} | {self.authored_words:,} | {self.output_words:,} | {self.tables} |"


def _words(text: str) -> int:
    text = _IMAGE.sub(" ", _TAGS.sub(" ", text))
    return len(_WORD.findall(text))


def _text(value) -> str:
    return "".join(value) if isinstance(value, list) else str(value)


def _output_texts(output: dict) -> list[tuple[str, str]]:
    """(kind, text) of one output: its markdown, else its plain text, else its stream."""
    if output.get("output_type") == "stream":
        return [("plain", _text(output.get("text", "")))]
    data = output.get("data", {})
    if "text/markdown" in data:
        return [("markdown", _text(data["text/markdown"]))]
    if "text/html" in data:
        return [("html", _text(data["text/html"]))]
    if "text/plain" in data and "image/png" not in data:
        return [("plain", _text(data["text/plain"]))]
    return []


def measure_notebook(path: Path) -> NotebookSize:
    nb = json.loads(Path(path).read_text())
    authored = output = tables = 0
    for cell in nb.get("cells", []):
        if cell["cell_type"] == "markdown":
            source = _text(cell["source"])
            authored += _words(_CODE_FENCE.sub(" ", source))
            tables += len(_TABLE_DELIMITER.findall(source))
        elif cell["cell_type"] == "code":
            for out in cell.get("outputs", []):
                for kind, text in _output_texts(out):
                    output += _words(text)
                    if kind == "markdown":
                        tables += len(_TABLE_DELIMITER.findall(text))
                    elif kind == "html":
                        tables += len(_HTML_TABLE.findall(text))
    return NotebookSize(Path(path).stem, authored, output, tables)


def measure_dir(folder: Path) -> list[NotebookSize]:
    return [measure_notebook(p) for p in sorted(Path(folder).glob("[0-9][0-9]_*.ipynb"))]


def size_table(sizes: list[NotebookSize]) -> str:
    head = ["| notebook | authored words | output words | tables |", "|---|---|---|---|"]
    return "\n".join(head + [s.row() for s in sizes])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default=str(REPO_ROOT / "notebooks" / "executed"))
    args = parser.parse_args(argv)
    print(size_table(measure_dir(Path(args.folder))))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
