"""Open the built site in a real headless browser and check that its figures and equations render.

Usage (from the repository root, after `make site`; Chromium from the system's packages, e.g.
``apt-get install chromium``)::

    .venv/bin/python bench/check_site_browser.py [--site build/site] [--chromium /usr/bin/chromium]

It starts Chromium headless with the DevTools protocol on a pipe (``--remote-debugging-pipe``: no port, no extra
Python package), loads ``index.html`` and the notebook pages named below from ``file://``, waits for each page (and
MathJax) to finish, and asks the page itself: how many ``<img>`` elements it has, and which of them did not decode
(``complete && naturalWidth > 0`` is false); whether MathJax loaded, loaded every file it asked for, and typeset every equation. Chromium is run with
every network request outside ``file://`` blocked, so a page that needs the network fails here. Prints one line per
page and exits 1 if any image is broken, any equation is left untypeset, or a page has no figure where one is due.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PAGES = {  # page -> the least number of images it must show
    "index.html": 0,
    "paper_results.html": 1,
    "notebooks/executed/01_scenario.html": 3,
    "notebooks/executed/03_q_network.html": 1,
    "notebooks/executed/07_table_i_figure_4.html": 2,
}

PROBE = """(() => {
  const imgs = Array.from(document.images);
  const broken = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src'));
  const mj = typeof window.MathJax !== 'undefined' && window.MathJax.Hub !== undefined;
  const pending = document.querySelectorAll('span.math, div.math').length;
  const typeset = document.querySelectorAll('.MathJax, .MathJax_Display, .MathJax_SVG, .MathJax_CHTML').length;
  const log = (window.MathJax && MathJax.Message && MathJax.Message.Log) ? MathJax.Message.Log() : '';
  return JSON.stringify({failed: log.includes('failed to load'), title: document.title, images: imgs.length, broken: broken, mathjax: mj,
                         math: pending, typeset: typeset, ready: document.readyState});
})()"""


class Browser:
    """Chromium headless, spoken to over ``--remote-debugging-pipe`` (fd 3 in, fd 4 out; NUL-terminated JSON)."""

    def __init__(self, chromium: str) -> None:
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
             "--allow-file-access-from-files", "--host-resolver-rules=MAP * ~NOTFOUND", "about:blank"],
            preexec_fn=remap, pass_fds=(3, 4),  # noqa: PLW1509 (no threads exist yet in this script) stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._buf = b""
        self._id = 0
        self.session = None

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

    def close(self) -> None:
        try:
            self.send("Browser.close", timeout=5)
        except (RuntimeError, TimeoutError, OSError):  # already gone: nothing to close
            self.proc.kill()
        self.proc.wait(timeout=10)
        shutil.rmtree(self.profile, ignore_errors=True)


def probe(browser: Browser, page: Path, timeout: float = 60.0) -> dict:
    session = browser.open(page.resolve().as_uri())
    deadline = time.monotonic() + timeout
    state: dict = {}
    while time.monotonic() < deadline:
        time.sleep(0.5)
        value = browser.evaluate(session, PROBE)
        if not value:
            continue
        state = json.loads(value)
        done_math = state["typeset"] >= state["math"]
        if state["ready"] == "complete" and not state["broken"] and done_math:
            break
    return state


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--site", type=Path, default=Path("build/site"))
    parser.add_argument("--chromium", default=shutil.which("chromium") or shutil.which("chromium-browser"))
    args = parser.parse_args(argv)
    if not args.chromium:
        print("no chromium on PATH: install it from the system's packages (apt-get install chromium)", file=sys.stderr)
        return 2
    missing = [p for p in PAGES if not (args.site / p).is_file()]
    if missing:
        print(f"not built: {', '.join(missing)} in {args.site}: run `make site` first", file=sys.stderr)
        return 2
    browser = Browser(args.chromium)
    failures = 0
    try:
        for rel, least in PAGES.items():
            s = probe(browser, args.site / rel)
            ok = (bool(s) and not s["broken"] and s["images"] >= least and s["typeset"] >= s["math"]
                  and not s["failed"] and (s["math"] == 0 or s["mathjax"]))
            failures += not ok
            print(f"{'ok  ' if ok else 'FAIL'} {rel}: {s.get('images', '?')} images ({len(s.get('broken', []))} broken"
                  f"{': ' + ', '.join(s['broken'][:3]) if s.get('broken') else ''}), {s.get('math', '?')} equations, "
                  f"MathJax {'loaded' if s.get('mathjax') else 'absent'}, {s.get('typeset', '?')} typeset")
    finally:
        browser.close()
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
