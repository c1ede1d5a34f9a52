"""The panel's page: the live plot above the 3D view, on one websocket (no browser here;
tests/test_viewer_browser.py draws it in Chromium)."""

from __future__ import annotations

import asyncio
import json
import re
import threading
import urllib.request

import numpy as np
import pytest
import tornado.websocket
import umsgpack
from test_viewer import _close, _receive, frame_params

from origami_lab import kinematics
from origami_lab.viewer import ManipulatorViewer, ViewerServer
from origami_lab.viewer.page import CONFIG_MAGIC, unpack_config
from origami_lab.viewer.plot import (
    BUNDLE_MAGIC,
    PLOT_MAGIC,
    pack_bundle,
    plot_layout,
    render_panel_page,
    unpack_bundle,
    unpack_rows,
)
from origami_lab.widgets import LabPanel, mock_calibration

BENT = kinematics.Config(0.155, 0.6, 0.8)
LAYOUT = plot_layout(3, ["tab:red", "tab:green", "tab:blue"], ylim_mm=(0, 1), tip_half_width_mm=1)
N_COLS = len(LAYOUT["columns"])


@pytest.fixture
def viewer():
    with ManipulatorViewer() as v:
        v.server.set_plot(LAYOUT)
        yield v


def get(url: str) -> str:
    with urllib.request.urlopen(url, timeout=5) as response:
        return response.read().decode("utf-8", errors="replace")


def kind(message) -> str:
    """What a websocket message is: a layout (its type), rows, a frame, a bundle, a command."""
    if isinstance(message, str):
        return json.loads(message)["type"]
    for magic, name in ((PLOT_MAGIC, "rows"), (CONFIG_MAGIC, "frame"), (BUNDLE_MAGIC, "bundle")):
        if message.startswith(magic):
            return name
    umsgpack.unpackb(message)  # else meshcat's command, msgpack
    return "command"


async def _read(url, n_before, act, timeout=10.0):
    """A websocket's first ``n_before`` messages (the replay), then, after ``act()``, one more."""
    ws = await tornado.websocket.websocket_connect(url)
    try:
        got = [await asyncio.wait_for(ws.read_message(), timeout) for _ in range(n_before)]
        act()
        got.append(await asyncio.wait_for(ws.read_message(), timeout))
    finally:
        await _close(ws)
    assert None not in got, "the server closed the websocket"
    return got


def test_the_panel_page_is_the_3d_page_with_the_plot_in_its_slots(viewer):
    server = viewer.server
    assert server.panel_url == f"http://127.0.0.1:{viewer.port}/panel/"
    page = get(server.panel_url)
    key = server.socket_url.split("=")[-1]
    assert f'const ORIGAMI_KEY = "{key}";' in page
    assert '<script src="main.min.js">' in page and "new MeshCat.Viewer" in page  # the 3D page
    assert 'id="plot-pane"' in page and 'id="lengths"' in page  # the plot's pane
    assert "window.plot = plot" in page and "window.origamiRoute" in page  # its script, routed
    assert "--plot-height: 270px" in page and "<!--EXTRA_" not in page
    # the pane comes before the 3D view, and the plot's script before the socket opens
    assert page.index('id="plot-pane"') < page.index('id="meshcat-pane"')
    assert page.index("window.origamiRoute") < page.index("origamiConnect();")
    assert "MeshCat" in get(server.panel_url + "main.min.js")
    # the plot's own page and the 3D page share the pieces, not the routing
    plot_page, page_3d = get(server.plot_url), get(viewer.url)
    assert 'id="plot-pane"' in plot_page and "window.plot = plot" in plot_page
    assert "origamiRoute =" not in plot_page and 'id="plot-pane"' not in page_3d
    with pytest.raises(ValueError, match="plot_height"):
        render_panel_page(key, plot_height=0)


def test_a_server_without_a_scene_has_no_panel_page():
    with ViewerServer(scene=False) as server:
        assert server.panel_url is None and server.panel_socket_url is None
        with pytest.raises(urllib.error.HTTPError) as err:
            get(server.url + "panel/")
        assert err.value.code == 404
        err.value.close()


def test_the_panel_socket_replays_both_then_sends_a_tick_as_one_message(viewer):
    server = viewer.server
    n_static = len(viewer.scene.static_commands())
    with server.together():
        server.plot_rows(np.full(N_COLS, 1.0))
    replay = asyncio.run(_receive(server.panel_socket_url, n_static + 4))
    kinds = [kind(m) for m in replay]
    # every scene command, the scene's layout and trail, the plot's layout, frame and rows
    assert kinds == ["command"] * n_static + [
        "origami_layout", "origami_trail", "origami_plot", "bundle"
    ]  # fmt: skip
    frame, rows = unpack_bundle(replay[-1])
    np.testing.assert_array_equal(unpack_config(frame)["cfg"], list(viewer.config))
    window, reset = unpack_rows(rows)
    assert reset and window[:, 0].tolist() == [1.0]

    def tick():
        with server.together():  # a panel's tick: a frame and a row
            viewer.update(BENT)
            server.plot_rows(np.full(N_COLS, 2.0))

    got = asyncio.run(_read(server.panel_socket_url, n_static + 4, tick))
    frame, rows = unpack_bundle(got[-1])  # one message, both in it
    np.testing.assert_array_equal(unpack_config(frame)["cfg"], list(viewer.config))
    new, reset = unpack_rows(rows)
    assert not reset and new[:, 0].tolist() == [2.0]
    # rows alone, or a frame alone, go as themselves
    only_rows = asyncio.run(
        _read(server.panel_socket_url, n_static + 4, lambda: server.plot_rows([3.0] * N_COLS))
    )
    assert kind(only_rows[-1]) == "rows" and unpack_rows(only_rows[-1])[0][0, 0] == 3.0
    sent = server.frames_sent
    only_frame = asyncio.run(
        _read(server.panel_socket_url, n_static + 4, lambda: viewer.update(BENT._replace(phi=1)))
    )
    assert kind(only_frame[-1]) == "frame"
    assert server.frames_sent > sent  # a panel page's frames count as frames sent


def test_each_page_gets_only_what_it_shows(viewer):
    """The scene's commands and layout go to the 3D and panel pages, the plot's layout and
    rows to the plot and panel pages (the plot's page was sent the scene's commands)."""
    server = viewer.server
    n_static = len(viewer.scene.static_commands())

    def change_both():
        viewer.update(BENT, ghost=kinematics.Config(0.16, 1.0, 0.6))  # a command, and a frame
        server.plot_rows(np.full(N_COLS, 5.0))

    plot_got = asyncio.run(_read(server.plot_socket_url, 2, change_both))
    assert [kind(m) for m in plot_got] == ["origami_plot", "rows", "rows"]
    scene_got = asyncio.run(_receive(server.socket_url, n_static + 3))
    assert {kind(m) for m in scene_got} == {"command", "origami_layout", "origami_trail", "frame"}


def test_a_bundle_round_trips_and_a_cut_one_is_refused():
    parts = [b"OLF1" + bytes(8), b"", PLOT_MAGIC + bytes(12)]
    assert unpack_bundle(pack_bundle(parts)) == parts
    with pytest.raises(ValueError, match="past the end"):
        unpack_bundle(pack_bundle(parts)[:-1])
    with pytest.raises(ValueError, match="not a bundle"):
        unpack_bundle(parts[0])


def test_a_panel_with_a_3d_view_shows_one_frame_of_its_page():
    maps = mock_calibration()
    with_view = LabPanel(maps=maps)
    without = LabPanel(maps=maps, viewer=False)
    try:
        for panel, path, height in ((with_view, "panel/", 690), (without, "plot/", 270)):
            frames = [c for c in panel.widget.children if "<iframe" in getattr(c, "value", "")]
            assert frames == [panel.frame], frames
            assert f'height="{height}"' in panel.frame.value
            params = frame_params(panel.frame.value)
            assert params["port"] == panel._plot_server.port and params["path"] == path
        assert re.search(r"live plot and 3D view", with_view.frame.value)
    finally:
        with_view.close()
        without.close()


def test_a_row_sent_after_the_plots_layout_is_drawn_on_it_whatever_the_loop_runs_first():
    """A flush already due when the layout comes took the rows sent after the layout and
    dropped them, as rows of the layout before (a new panel's first rows, on a busy loop)."""
    with ViewerServer(scene=False) as server:
        go = threading.Event()
        server._call(go.wait, 10.0)  # the server's loop is busy: what follows waits in line
        server.plot_rows(np.zeros(N_COLS))  # before any layout: not drawn; a flush is due
        server.set_plot(LAYOUT)
        server.plot_rows(np.full(N_COLS, 1.0))
        go.set()
        layout, window = asyncio.run(_receive(server.plot_socket_url, 2))
        assert json.loads(layout)["columns"] == LAYOUT["columns"]
        rows, reset = unpack_rows(window)
        assert reset and rows[:, 0].tolist() == [1.0]
