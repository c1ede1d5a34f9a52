"""A class of three on a real JupyterHub: every student's panel streams, and its viewer loads.

The rig is ``benchmarks/hub.py`` (which measures the same for N = 1, 5 and 10): a
JupyterHub on 127.0.0.1 with configurable-http-proxy, a local spawner and the dummy
authenticator. Each student logs in through the login form, runs notebook 06 up to
``panel.start_updates()`` in a kernel reached through the hub, loads every page the
panel's frames show through jupyter-server-proxy (``/user/<name>/proxy/<port>/…``) and
reads each page's websocket.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from conftest import require, require_tool

pytestmark = [pytest.mark.tool, pytest.mark.slow]
BENCH = Path(__file__).resolve().parent.parent / "benchmarks" / "hub.py"


def load_rig():
    """benchmarks/hub.py, with what a hub needs checked (else skip, or fail in CI)."""
    for name in ("jupyterhub", "jupyter_server_proxy", "jupyterlab"):
        if importlib.util.find_spec(name) is None:
            require(False, f"needs {name} (pip install -e '.[test]')")
    return bench_module()


def bench_module():
    """benchmarks/hub.py as a module (benchmarks/ is not a package)."""
    if "benchmarks_hub" in sys.modules:
        return sys.modules["benchmarks_hub"]
    spec = importlib.util.spec_from_file_location("benchmarks_hub", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_notebook_cells_end_with_start_updates():
    rig = load_rig()
    cells = rig.notebook_cells()
    assert "panel.start_updates()" in cells[-1]
    assert any('RIG_URL = "mock://?seed=1&speed=1"' in c for c in cells)
    assert any("widgets.LabPanel(" in c for c in cells)


def test_three_students_stream_and_see_their_viewers_through_the_hub(tmp_path):
    require_tool("configurable-http-proxy")
    rig = load_rig()
    fig = rig.run_class(3, seconds=10.0, workdir=tmp_path, settle=1.0)
    print(rig.report(fig))
    assert [u.name for u in fig.users] == ["student1", "student2", "student3"]
    for u in fig.users:
        # the updater is alive, nothing raised in the kernel's threads, and it stepped
        assert u.updating, (u.name, u.message)
        assert not u.thread_errors, (u.name, u.thread_errors)
        assert "stopped" not in u.message, (u.name, u.message)
        assert u.updates_per_s * fig.seconds >= 5, (u.name, u.updates_per_s)
        # the panel with its 3D view shows one page, through the hub's proxy, whose one
        # websocket kept sending both the plot's rows and the scene's frames
        assert [s.page.split("?")[0] for s in u.sockets] == [
            f"/user/{u.name}/proxy/{u.sockets[0].page.split('/')[4]}/panel/"
        ], u.sockets
        (sock,) = u.sockets
        assert sock.rows_per_s * fig.seconds >= 5, (u.name, sock)
        assert sock.frames_per_s * fig.seconds >= 5, (u.name, sock)
        # a tick's row and frame travel in one message (a few ticks may be split)
        assert sock.messages_per_s < 0.8 * (sock.rows_per_s + sock.frames_per_s), sock
        assert u.kernel_mb > 50 and u.server_mb > 20  # the processes measured are the real ones
