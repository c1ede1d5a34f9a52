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
import time

import nbformat
import pytest
from conftest import jupyter_server_process, require, require_tool
from test_webserial import SIM_TOOLS

from origami_lab.viewer.headless import CHROMIUM_ARGS

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None

pytestmark = [pytest.mark.tool, pytest.mark.slow]
PREFIX = "/user/student/"

CELLS = [
    # 1. the panel, its chooser on the USB board in this browser: its page shows at once
    """from origami_lab import rig, widgets
panel = widgets.LabPanel(url=widgets.USB_BROWSER, connect_timeout=20)
panel""",
    # 2. after the student's click: a cell that blocks for 30 s of board time
    """import json
with rig.open_rig("webserial://?baud=115200&wait=60", timeout=10) as r:
    r.start_stream(400)
    r.read(timeout=2.0)
    st0 = r.stats  # the 30 s stretch alone: the auto-reset may cut a frame before it
    s = r.read_for(30.0)
    st = {k: v - st0[k] for k, v in r.stats.items()}
    result = {"firmware": r.hello["firmware"], "n": len(s),
              "span": float(s["t"][-1] - s["t"][0]), "seq_gaps": st["seq_gaps"],
              "crc_errors": st["crc_errors"], "overruns": st["overruns"],
              "url": rig.webserial.bridge().display_url}
with open("result.json", "w") as f:
    json.dump(result, f)""",
    # 3. the panel drives the board through the page
    """import numpy as np
assert panel.connect(), panel.message
panel.start_streaming()
panel.set_config(theta=np.radians(15), phi=np.radians(90), delta_L=-0.005)
panel.start_updates()
with open("panel.json", "w") as f:
    json.dump({"port": panel.rig.port, "message": panel.message}, f)""",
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
    with jupyter_server_process(
        tmp_path,
        "jupyterlab",
        PREFIX,
        "--LabApp.expose_app_in_browser=True",
        "--ServerApp.allow_remote_access=True",  # the hub at http://insecure.test (below)
        "--ServerApp.jpserver_extensions={'jupyter_server_proxy': True, 'jupyterlab': True}",
        # what a hub's single-user server and kernel see
        env={"JUPYTERHUB_SERVICE_PREFIX": PREFIX},
    ) as (base, token):
        yield base, token, tmp_path


def run_cell(page, folder, index: int, done: str, timeout: float) -> None:
    """Run notebook cell ``index`` from JupyterLab's own UI; wait for the file it writes."""
    page.evaluate(
        """(i) => { const nb = jupyterapp.shell.currentWidget.content;
                    nb.activeCellIndex = i;
                    jupyterapp.commands.execute('notebook:run-cell'); }""",
        index,
    )  # not awaited: the command's promise ends only when the cell has run
    deadline = time.monotonic() + timeout
    while not (folder / done).exists():
        if time.monotonic() > deadline:
            page.screenshot(path=str(folder / "lab.png"))
            outputs = page.locator(".jp-OutputArea").all_inner_texts()
            pytest.fail(f"cell {index + 1} did not finish; outputs: {outputs}")
        time.sleep(0.5)


def test_the_panel_and_a_cell_blocking_30_s_stream_the_board_under_a_hub_prefix(lab):
    chromium = require_tool("chromium", *SIM_TOOLS)["chromium"]
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    from origami_lab.rig.webserial_fake import FakeBoard

    base, token, folder = lab
    with FakeBoard("sim://?seed=1") as board, sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
        context = browser.new_context(viewport={"width": 1100, "height": 1300})
        context.add_init_script(board.init_script())
        page = context.new_page()
        errors = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"{base}lab/tree/usb.ipynb?token={token}")
        page.wait_for_function(
            """() => { const w = window.jupyterapp && jupyterapp.shell.currentWidget;
                       const k = w && w.sessionContext && w.sessionContext.session &&
                                 w.sessionContext.session.kernel;
                       return k && k.connectionStatus === 'connected' && k.status === 'idle'; }""",
            timeout=120_000,
        )
        page.evaluate(
            """() => { const nb = jupyterapp.shell.currentWidget.content; nb.activeCellIndex = 0;
                       jupyterapp.commands.execute('notebook:run-cell'); }"""
        )
        frame = page.frame_locator('iframe[title="USB board (Web Serial)"]')
        frame.locator("#connect").click(timeout=120_000)  # the student's click, in the panel
        frame.locator("text=chosen").wait_for(timeout=30_000)
        run_cell(page, folder, 1, "result.json", 150)
        run_cell(page, folder, 2, "panel.json", 60)
        time.sleep(4)  # the panel streams and bends the tube
        page.evaluate(
            """() => document.querySelector('iframe[title="USB board (Web Serial)"]')
                      .scrollIntoView({block: 'start'})"""
        )
        page.screenshot(path=str(folder / "lab.png"))  # for the eye: the panel on the board
        browser.close()
    result = json.loads((folder / "result.json").read_text())
    assert result["firmware"] == "origami_rig"
    assert result["url"].startswith(f"{PREFIX}proxy/")  # the page came through the hub's proxy
    assert result["span"] >= 30.0 and result["n"] >= 30 * 400
    assert result["seq_gaps"] == 0 and result["crc_errors"] == 0 and result["overruns"] == 0
    assert json.loads((folder / "panel.json").read_text())["port"] == "webserial://"
    assert not errors, errors


def test_a_hub_over_plain_http_says_why_the_chooser_cannot_open(lab):
    """http to a host other than localhost is no secure context: no Web Serial, in words."""
    chromium = require_tool("chromium")["chromium"]
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    from origami_lab import rig
    from origami_lab.rig import webserial

    base, token, _ = lab
    insecure = base.replace("127.0.0.1", "insecure.test")  # the hub by a plain-http name
    with webserial.Bridge(base_url=PREFIX + "proxy/{port}/") as bridge, sync_playwright() as p:
        args = [*CHROMIUM_ARGS, "--host-resolver-rules=MAP insecure.test 127.0.0.1"]
        browser = p.chromium.launch(executable_path=chromium, args=args)
        page = browser.new_page()
        page.goto(f"{insecure[: -len(PREFIX)]}{bridge.display_url}&token={token}")
        page.wait_for_function("origamiSerial.kind === 'insecure'", timeout=30_000)
        assert page.evaluate("window.isSecureContext") is False
        message = page.evaluate("origamiSerial.message")
        assert "not a secure context" in message and "https" in message
        # the page said so to the page's reader; the bridge hears it over the websocket
        deadline = time.monotonic() + 30
        while (bridge.problem or {}).get("kind") != "insecure" and time.monotonic() < deadline:
            time.sleep(0.05)
        bridge_sees = bridge.page
        with pytest.raises(rig.RigError, match="not a secure context"):
            rig.open_rig(f"webserial://?bridge={bridge.port}")
        browser.close()
    assert bridge_sees["secure"] is False
