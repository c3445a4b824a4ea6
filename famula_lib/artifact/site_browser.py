"""Open the built site in a real headless browser and check what a reader sees: figures, equations, tables, code.

Usage (from the repository root, after `make site`; Chromium from the system's packages, e.g.
``apt-get install chromium``)::

    .venv/bin/python -m famula_lib.artifact.site_browser [--site build/site] [--root .] [--chromium /usr/bin/chromium]

It starts Chromium headless with the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no extra
Python package), loads every page of the site (:func:`famula_lib.artifact.site.expected_pages`) from ``file://``,
waits for each page (and MathJax) to finish, and asks the page itself:

* how many ``<img>`` elements it has, and which of them did not decode (``complete && naturalWidth > 0`` is false);
* whether MathJax loaded, loaded every file it asked for, and typeset every equation (each ``span.math`` /
  ``div.math`` of the page holds MathJax's output, and none is a MathJax error);
* how many ``<table>`` elements it shows, against the least its source asks for (as many as the source notebook's
  cells and outputs, or the markdown file, have markdown tables: :func:`famula_lib.artifact.site.expected_tables`);
* whether a markdown table was left as text: a paragraph, preformatted block, list item or text node of the page's
  body with a line ``| ... |`` followed by a delimiter line ``|---|...`` (or ``|—|``, after smart quotes);
* how many code blocks are clipped (a ``<pre>`` wider than its box: long lines must wrap).

:func:`reader_sees` asks, on the pages of :data:`READER_SEES` (the index, 03 and 08), whether what a reader comes
for -- the answer table, Figure 4, the trained agent's animation -- is on screen when scrolled to: drawn with a
size, not hidden, decoded, and not covered by another element (``tests/test_site.py`` runs it on the built site).

Chromium is run with every network request outside ``file://`` blocked, so a page that needs the network fails
here. Prints one line per page and exits 1 if any page fails (``FAIL`` and the page's name, and why).
"""

from __future__ import annotations

import argparse
import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from famula_lib.artifact.site import REPO_ROOT, SITE_DIR, expected_pages, expected_tables

IMAGES = {  # page -> the least number of images it must show (pages not named: none)
    "paper_results.html": 1,
    "notebooks/executed/01_scenario.html": 3,
    "notebooks/executed/03_q_network.html": 1,
    "notebooks/executed/08_table_i_figure_4.html": 2,
}

PROBE = r"""(() => {
  const imgs = Array.from(document.images);
  const broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
  const mj = typeof window.MathJax !== 'undefined' && window.MathJax.Hub !== undefined;
  // the page's equations are its span.math / div.math elements; MathJax 2 typesets each inside the element (and its
  // own output holds span.math elements too, which are not equations of the page)
  const out = '.MathJax, .MathJax_Display, .MathJax_SVG, .MathJax_SVG_Display, .MathJax_CHTML';
  const equations = Array.from(document.querySelectorAll('span.math, div.math')).filter(e => !e.closest(out));
  const pending = equations.length;
  const typeset = equations.filter(e => e.querySelector(out)).length;
  const errors = document.querySelectorAll('.MathJax_Error, .merror').length;
  const log = (window.MathJax && MathJax.Message && MathJax.Message.Log) ? MathJax.Message.Log() : '';
  const body = document.querySelector('div.body') || document.body;
  const row = /^\s*\|.*\|\s*$/, delimiter = /^\s*\|(?:\s*:?[-\u2013\u2014]+:?\s*\|)+\s*$/;
  const raw = new Set();
  const scan = text => {
    const lines = text.split('\n');
    for (let i = 0; i + 1 < lines.length; i++)
      if (row.test(lines[i]) && delimiter.test(lines[i + 1])) raw.add(lines[i].trim().slice(0, 80));
  };
  body.querySelectorAll('p, pre, li, blockquote').forEach(el => scan(el.textContent));
  const walker = document.createTreeWalker(body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) scan(node.data);
  const clipped = Array.from(body.querySelectorAll('pre')).filter(p => p.scrollWidth > p.clientWidth + 2).length;
  return JSON.stringify({failed: log.includes('failed to load'), title: document.title, images: imgs.length,
                         broken: broken, mathjax: mj, math: pending, typeset: typeset, errors: errors,
                         ready: document.readyState,
                         tables: document.querySelectorAll('table').length, raw: Array.from(raw),
                         pre: body.querySelectorAll('pre').length, clipped: clipped});
})()"""


# What a reader must see (issue "course", item 6): page -> (what, how to find it). Seen means found, drawn with a size,
# not hidden (display, visibility, opacity), an image decoded, and, scrolled into view, the element the page shows at
# its first visible point (nothing lies over it).
READER_SEES = {
    "index.html": [("the answer table", "table", "C4 goal-derived reward alone is insufficient")],
    "notebooks/executed/03_q_network.html": [("the trained agent's animation", "gif", "")],
    "notebooks/executed/08_table_i_figure_4.html": [("Figure 4", "image after", "Figure 4, the long memory"),
                                                    ("the trained agent's animation", "gif", "")],
}

SEEN = r"""((kind, text) => {
  let el = null;
  if (kind === 'table') el = Array.from(document.querySelectorAll('table')).find(t => t.textContent.includes(text));
  else if (kind === 'gif') el = Array.from(document.images).find(i => /\.gif$/i.test(i.getAttribute('src') || ''));
  else if (kind === 'image after') {
    const h = Array.from(document.querySelectorAll('h1, h2, h3, h4')).find(h => h.textContent.includes(text));
    el = h ? Array.from(document.images).find(i => h.compareDocumentPosition(i) & Node.DOCUMENT_POSITION_FOLLOWING)
           : null;
  }
  if (!el) return JSON.stringify({found: false});
  el.scrollIntoView({block: 'center'});
  const r = el.getBoundingClientRect(), st = getComputedStyle(el);
  const decoded = el.tagName !== 'IMG' || (el.complete && el.naturalWidth > 0);
  const x = Math.max(r.left, 0) + Math.min(r.width, 40) / 2, y = Math.max(r.top, 0) + Math.min(r.height, 40) / 2;
  const hit = document.elementFromPoint(x, y);
  return JSON.stringify({found: true, width: r.width, height: r.height, decoded: decoded,
                         hidden: st.display === 'none' || st.visibility === 'hidden' || +st.opacity === 0,
                         on_top: hit !== null && (hit === el || el.contains(hit))});
})"""


def seen(state: dict) -> bool:
    """Whether :data:`SEEN`'s answer says a reader sees the element."""
    return bool(state.get("found") and state["width"] >= 2 and state["height"] >= 2 and state["decoded"]
                and not state["hidden"] and state["on_top"])


class Browser:
    """Chromium headless, spoken to over ``--remote-debugging-pipe`` (fd 3 in, fd 4 out; NUL-terminated JSON)."""

    def __init__(self, chromium: str, window: tuple[int, int] = (1280, 1000)) -> None:
        self.profile = tempfile.mkdtemp(prefix="famula-chromium-")
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()

        # the child sees the DevTools pipe as fds 3 (it reads) and 4 (it writes)
        def remap():  # runs in the child before exec; fds 3 and 4 survive because pass_fds names them
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [chromium, "--headless=new", "--remote-debugging-pipe", "--no-sandbox", "--disable-gpu",
             "--no-first-run", "--no-default-browser-check", f"--user-data-dir={self.profile}",
             f"--window-size={window[0]},{window[1]}", "--hide-scrollbars",
             "--allow-file-access-from-files", "--host-resolver-rules=MAP * ~NOTFOUND", "about:blank"],
            preexec_fn=remap, pass_fds=(3, 4),  # noqa: PLW1509 (no threads exist yet in this process's use)
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0

    def send(self, method: str, params: dict | None = None, session: str | None = None, timeout: float = 30) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            while b"\0" in self._buf:
                raw, self._buf = self._buf.split(b"\0", 1)
                reply = json.loads(raw)
                if reply.get("id") == self._id:
                    if "error" in reply:
                        raise RuntimeError(f"{method}: {reply['error']}")
                    return reply.get("result", {})
            chunk = os.read(self._r, 1 << 16)
            if not chunk:
                raise RuntimeError("chromium closed the DevTools pipe")
            self._buf += chunk
        raise TimeoutError(method)

    def open(self, url: str) -> str:
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        self.send("Page.enable", session=session)
        self.send("Page.navigate", {"url": url}, session=session)
        return session

    def evaluate(self, session: str, expression: str):
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True}, session=session)
        return result["result"].get("value")

    def screenshot(self, session: str, path: Path) -> Path:
        """The page's viewport as it is now (scroll it first with :meth:`evaluate`), as a PNG."""
        data = self.send("Page.captureScreenshot", {"format": "png"}, session=session)["data"]
        path.write_bytes(base64.b64decode(data))
        return path

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=5)
        except (RuntimeError, TimeoutError, OSError):  # already gone: nothing to close
            self.proc.kill()
        self.proc.wait(timeout=10)
        shutil.rmtree(self.profile, ignore_errors=True)


def probe(browser: Browser, page: Path, timeout: float = 60.0) -> tuple[dict, str]:
    """What the page shows once it has loaded and MathJax has finished (or ``timeout`` passed), and its session."""
    session = browser.open(page.resolve().as_uri())
    deadline = time.monotonic() + timeout
    state: dict = {}
    while time.monotonic() < deadline:
        time.sleep(0.5)
        value = browser.evaluate(session, PROBE)
        if not value:
            continue
        state = json.loads(value)
        if state["ready"] == "complete" and not state["broken"] and state["typeset"] >= state["math"]:
            break
    return state, session


def verdict(state: dict, least_images: int, least_tables: int) -> list[str]:
    """Why a page's probe fails ([] when it passes)."""
    if not state:
        return ["the page did not load"]
    why = []
    if state["broken"]:
        why.append(f"{len(state['broken'])} broken images ({', '.join(state['broken'][:3])})")
    if state["images"] < least_images:
        why.append(f"{state['images']} images, at least {least_images} due")
    if (state["typeset"] < state["math"] or state["errors"] or state["failed"]
            or (state["math"] and not state["mathjax"])):
        why.append(f"{state['math']} equations, {state['typeset']} typeset, {state['errors']} with errors, MathJax "
                   f"{'loaded' if state['mathjax'] else 'absent'}{', a file failed to load' if state['failed'] else ''}")
    if state["tables"] < least_tables:
        why.append(f"{state['tables']} <table> elements, its source has {least_tables} markdown tables")
    if state["raw"]:
        why.append(f"{len(state['raw'])} markdown tables left as text (first: {state['raw'][0]!r})")
    if state["clipped"]:
        why.append(f"{state['clipped']} of {state['pre']} code blocks clipped (their lines do not wrap)")
    return why


def check(site: Path, root: Path, chromium: str, screenshots: Path | None = None, out=sys.stdout,
          images: dict[str, int] | None = None) -> int:
    """Probe every page of the site built from ``root``; print one line per page; return how many failed.
    ``images``: page -> the least number of images it must show (default :data:`IMAGES`, this repository's)."""
    images = IMAGES if images is None else images
    pages = expected_pages(root)
    tables = expected_tables(root)
    missing = [p for p in pages if not (site / p).is_file()]
    if missing:
        raise FileNotFoundError(f"not built: {', '.join(missing)} in {site}: run `make site` first")
    browser = Browser(chromium)
    failures = 0
    try:
        for rel in pages:
            state, session = probe(browser, site / rel)
            why = verdict(state, images.get(rel, 0), tables.get(rel, 0))
            failures += bool(why)
            s = state or {}
            print(f"{'FAIL' if why else 'ok  '} {rel}: {s.get('images', '?')} images, {s.get('math', '?')} equations "
                  f"({s.get('typeset', '?')} typeset), {s.get('tables', '?')} tables (at least {tables.get(rel, 0)}), "
                  f"{len(s.get('raw', []))} left as text, {s.get('clipped', '?')} of {s.get('pre', '?')} code "
                  f"blocks clipped" + (f": {'; '.join(why)}" if why else ""), file=out)
            if screenshots is not None:
                screenshots.mkdir(parents=True, exist_ok=True)
                browser.screenshot(session, screenshots / (rel.replace("/", "_").removesuffix(".html") + ".png"))
    finally:
        browser.close()
    return failures


def reader_sees(site: Path, chromium: str, wanted: dict | None = None, timeout: float = 60.0) -> dict[str, dict]:
    """For each page of ``wanted`` (default :data:`READER_SEES`), loaded in headless Chromium until it and its
    images are complete: what -> :data:`SEEN`'s answer, with ``"seen"`` (:func:`seen`) added."""
    wanted = READER_SEES if wanted is None else wanted
    browser = Browser(chromium)
    found: dict[str, dict] = {}
    try:
        for rel, checks in wanted.items():
            _, session = probe(browser, site / rel, timeout)
            found[rel] = {}
            for what, kind, text in checks:
                value = browser.evaluate(session, f"{SEEN}({json.dumps(kind)}, {json.dumps(text)})")
                state = json.loads(value) if value else {"found": False}
                found[rel][what] = {**state, "seen": seen(state)}
    finally:
        browser.close()
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m famula_lib.artifact.site_browser", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=SITE_DIR)
    parser.add_argument("--root", type=Path, default=REPO_ROOT, help="the repository the site was built from")
    parser.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    parser.add_argument("--screenshots", type=Path, default=None, help="save each page's first screen here (PNG)")
    args = parser.parse_args(argv)
    if not args.chromium:
        print("no chromium on PATH: install it from the system's packages (apt-get install chromium)", file=sys.stderr)
        return 2
    try:
        failures = check(args.site, args.root, args.chromium, args.screenshots)
    except FileNotFoundError as err:
        print(err, file=sys.stderr)
        return 2
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
