"""The USB board through JupyterLab under a hub prefix: a real lab, a real kernel, the real page.

JupyterLab runs as a JupyterHub single-user server would (``base_url=/user/student/``,
jupyter-server-proxy, ``JUPYTERHUB_SERVICE_PREFIX`` in the kernel's environment).
Chromium opens a notebook, runs it, and clicks **Connect USB board** in the widget's
frame; ``navigator.serial`` is faked, its port the firmware on the simulated chip
(:mod:`origami_lab.rig.webserial_fake`). The notebook's second cell then blocks for 30 s
of board time in ``r.read_for(30)`` while the bytes keep arriving: they travel through
the bridge's own thread, never waiting for the kernel's main thread.
"""

from __future__ import annotations

import json
import os
import secrets
import subprocess
import sys
import time
import urllib.request

import nbformat
import pytest
from conftest import require, require_tool
from test_viewer_browser import free_port
from test_webserial import SIM_TOOLS

from origami_lab.viewer.headless import CHROMIUM_ARGS

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None

pytestmark = [pytest.mark.tool, pytest.mark.slow]
PREFIX = "/user/student/"

CELLS = [
    """import json
from origami_lab import rig
w = rig.webserial.connect()
json.dump(rig.webserial.bridge().display_url, open("url.json", "w"))""",
    """with rig.open_rig("webserial://?baud=115200&wait=90", timeout=10) as r:
    r.start_stream(400)
    r.read(timeout=2.0)
    s = r.read_for(30.0)          # the cell blocks for 30 s of board time
    st = r.stats
    result = {"firmware": r.hello["firmware"], "n": len(s),
              "span": float(s["t"][-1] - s["t"][0]), "seq_gaps": st["seq_gaps"],
              "crc_errors": st["crc_errors"], "overruns": st["overruns"]}
with open("result.json", "w") as f:
    json.dump(result, f)""",
]


@pytest.fixture
def lab(tmp_path):
    try:
        import jupyter_server_proxy  # noqa: F401
        import jupyterlab  # noqa: F401
    except ImportError:
        require(False, "needs jupyterlab and jupyter-server-proxy (pip install -e '.[test]')")
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(c) for c in CELLS]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3"}
    nbformat.write(nb, tmp_path / "usb.ipynb")
    port, token = free_port(), secrets.token_hex(16)
    cmd = [
        sys.executable, "-m", "jupyterlab",
        "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}", "--ServerApp.port_retries=0",
        f"--IdentityProvider.token={token}", "--ServerApp.open_browser=False", "--allow-root",
        f"--ServerApp.base_url={PREFIX}", f"--ServerApp.root_dir={tmp_path}",
        "--LabApp.expose_app_in_browser=True",
        "--ServerApp.jpserver_extensions={'jupyter_server_proxy': True, 'jupyterlab': True}",
    ]  # fmt: skip
    env = {
        **os.environ,
        "JUPYTERHUB_SERVICE_PREFIX": PREFIX,  # what a hub's single-user server and kernel see
        "JUPYTER_CONFIG_DIR": str(tmp_path / "config"),
        "JUPYTER_RUNTIME_DIR": str(tmp_path / "runtime"),
        "JUPYTER_NO_CONFIG": "1",
    }
    log = open(tmp_path / "lab.log", "w")
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env)
    base = f"http://127.0.0.1:{port}{PREFIX}"
    try:
        deadline = time.monotonic() + 90
        while True:
            try:
                with urllib.request.urlopen(f"{base}api/status?token={token}", timeout=2):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    log.flush()
                    pytest.fail(f"jupyter lab did not start:\n{(tmp_path / 'lab.log').read_text()}")
                time.sleep(0.25)
        yield base, token, tmp_path
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


def run_in_kernel(kc, code: str, timeout: float) -> None:
    reply = kc.execute_interactive(code, timeout=timeout, output_hook=lambda msg: None)
    assert reply["content"]["status"] == "ok", reply["content"]


def test_the_board_streams_through_a_cell_blocking_30_s_under_a_hub_prefix(lab, monkeypatch):
    chromium = require_tool("chromium", *SIM_TOOLS)["chromium"]
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    from jupyter_client.manager import start_new_kernel

    from origami_lab.rig.webserial_fake import FakeBoard

    base, token, folder = lab
    origin = base[: -len(PREFIX)]
    monkeypatch.setenv("JUPYTERHUB_SERVICE_PREFIX", PREFIX)  # the kernel's environment on a hub
    km, kc = start_new_kernel(kernel_name="python3", cwd=str(folder))
    try:
        with FakeBoard("sim://?seed=1") as board, sync_playwright() as p:
            run_in_kernel(kc, CELLS[0], 60)
            url = json.loads((folder / "url.json").read_text())
            assert url.startswith(f"{PREFIX}proxy/")
            browser = p.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
            context = browser.new_context()
            context.add_init_script(board.init_script())
            page = context.new_page()
            page.goto(f"{origin}{url}&token={token}")  # through the hub's proxy, logged in
            page.click("#connect")  # the student's click
            run_in_kernel(kc, CELLS[1], 120)  # blocks for 30 s of board time
            browser.close()
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    result = json.loads((folder / "result.json").read_text())
    assert result["firmware"] == "origami_rig"
    assert result["span"] >= 30.0 and result["n"] >= 30 * 400
    assert result["seq_gaps"] == 0 and result["crc_errors"] == 0 and result["overruns"] == 0
