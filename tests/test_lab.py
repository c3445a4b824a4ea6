"""`make lab` opens straight into the project: its configuration (in build/, not the user's home) makes jupytext the
viewer of the .py sources and answers JupyterLab's news prompt with "never". Checked on a real JupyterLab server
started with that configuration, through its settings API."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_lab_config_silences_the_news_prompt_on_a_real_server(tmp_path):
    config = tmp_path / "jupyter-config"
    subprocess.run(["make", "lab-config", f"LAB_CONFIG={config}", f"PY={sys.executable}",
                    f"VENV={Path(sys.executable).parents[1]}"], cwd=ROOT, check=True, capture_output=True)
    port, token = _free_port(), "famula-test"
    env = {**os.environ, "JUPYTER_CONFIG_DIR": str(config), "JUPYTER_RUNTIME_DIR": str(tmp_path / "rt")}
    server = subprocess.Popen([sys.executable, "-m", "jupyter", "lab", "--no-browser", "--ip=127.0.0.1",
                               f"--port={port}", f"--IdentityProvider.token={token}", "--allow-root",
                               f"--ServerApp.root_dir={ROOT / 'notebooks'}"],
                              env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    url = f"http://127.0.0.1:{port}/lab/api/settings/@jupyterlab/apputils-extension:notification?token={token}"
    try:
        deadline, data = time.monotonic() + 60, None
        while time.monotonic() < deadline and data is None:
            try:
                with urllib.request.urlopen(url, timeout=5) as r:
                    data = json.load(r)
            except OSError:
                time.sleep(0.5)
        assert data is not None, "JupyterLab did not answer within 60 s"
        assert data["settings"] == {"fetchNews": "false", "checkForUpdates": False}
        viewers = (config / "labconfig" / "default_setting_overrides.json").read_text()
        assert "jupytext" in viewers.lower()
    finally:
        server.terminate()
        server.wait(timeout=20)
