"""The viewer page: meshcat's bundled JavaScript around a small client of our own.

One template (``page.html``) serves both uses. Live, the page loads ``main.min.js`` from
its own server and opens a websocket at a URL **relative to the page** (``ws`` next to
it), so that behind jupyter-server-proxy (``…/user/x/proxy/8123/``) the proxy prefix is
kept — meshcat's stock page connects to ``ws://<host>/`` and loses it (meshcat-dev/meshcat
issue 67). Exported, the page inlines the JavaScript, the scene and the recorded frames.

Frames of transforms travel as ``FRAME_MAGIC``, a uint32 count N, then N column-major
float32 4×4 matrices in the order of the layout (the moving nodes' paths), so one update
of the whole scene is one websocket message.
"""

from __future__ import annotations

import json
import struct
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from origami_lab.loopback import KEY_PARAMETER

FRAME_MAGIC = b"OLF1"


def meshcat_js_path() -> Path:
    """The viewer bundle shipped inside the installed meshcat package."""
    from origami_lab.viewer._meshcat import meshcat

    path = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
    if not path.is_file():
        raise FileNotFoundError(f"meshcat's viewer bundle is missing: {path}")
    return path


@cache
def meshcat_js() -> bytes:
    """The bytes of meshcat's ``main.min.js`` (read once)."""
    return meshcat_js_path().read_bytes()


def _template() -> str:
    return resources.files("origami_lab.viewer").joinpath("page.html").read_text("utf-8")


def render_page(boot: str, *, inline_js: bool, title: str = "origami_lab viewer") -> str:
    """The HTML page with the client ``boot`` script; meshcat's JS inlined or linked."""
    if inline_js:
        js = meshcat_js().decode("utf-8")
        if "</script" in js.lower():  # would end the inline <script> early
            raise ValueError(f"{meshcat_js_path()} contains '</script' and cannot be inlined")
        script = f"<script>\n{js}\n</script>"
    else:
        script = '<script src="main.min.js"></script>'
    html = _template()
    for key, value in (("__TITLE__", title), ("__BOOT__", boot), ("__MESHCAT_SCRIPT__", script)):
        html = html.replace(key, value, 1)
    return html


def live_boot(key: str) -> str:
    """The live page's client script, holding the server's websocket ``key``.

    The key is what :mod:`origami_lab.loopback` checks: only a page that this server
    handed out (and a cross-origin page cannot read it) knows it.
    """
    return with_key(_LIVE_BOOT, key)


def with_key(script: str, key: str) -> str:
    """``script`` with the websocket ``key`` and its query parameter's name filled in."""
    if not key.replace("-", "").replace("_", "").isalnum():
        raise ValueError(f"the websocket key must be URL-safe base64 text, got {key!r}")
    return script.replace("__KEY__", key, 1).replace("__KEY_PARAMETER__", KEY_PARAMETER, 1)


SOCKET_URL_JS = """
const ORIGAMI_KEY = "__KEY__";
// The websocket lives next to this page: keeps any proxy prefix and the query (?token=…),
// and presents this server's key (the page is the only place it is written).
function origamiSocketUrl() {
  const url = new URL("ws", window.location.href);
  url.protocol = window.location.protocol === "https:" ? "wss:" : "ws:";
  url.search = window.location.search;
  url.searchParams.set("__KEY_PARAMETER__", ORIGAMI_KEY);
  return url.href;
}
"""
"""The script that holds a live page's key and finds its websocket (``__KEY__`` to fill)."""

_LIVE_BOOT = (
    SOCKET_URL_JS
    + """
// One message of the scene's. A page that shares the socket with more (the panel's page)
// sets window.origamiRoute, which takes its own messages and hands this the others.
function origamiReceive(data) {
  if (typeof data === "string") {
    const msg = JSON.parse(data);
    if (msg.type === "origami_layout") origami.setLayout(msg.paths);
    return;
  }
  const bytes = new Uint8Array(data);
  if (origami.isFrame(bytes)) origami.applyFrame(new Float32Array(data, 8));
  else origami.applyCommand(bytes);
}
function origamiConnect() {
  const ws = new WebSocket(origamiSocketUrl());
  ws.binaryType = "arraybuffer";
  ws.onopen = () => { origami.connected = true; origami.status("live"); };
  ws.onmessage = (event) => (window.origamiRoute || origamiReceive)(event.data);
  ws.onclose = () => {
    origami.connected = false;
    origami.status("disconnected: retrying");
    setTimeout(origamiConnect, 1000);
  };
}
origamiConnect();
"""
)


def pack_frame(transforms: np.ndarray) -> bytes:
    """One frame message from transforms (N, 4, 4)."""
    m = np.asarray(transforms, dtype="<f4")
    if m.ndim != 3 or m.shape[1:] != (4, 4):
        raise ValueError(f"transforms must have shape (N, 4, 4), got {m.shape}")
    return FRAME_MAGIC + struct.pack("<I", len(m)) + m.transpose(0, 2, 1).tobytes()


def unpack_frame(data: bytes) -> np.ndarray:
    """The transforms (N, 4, 4) of a frame message (float32)."""
    if data[:4] != FRAME_MAGIC:
        raise ValueError(f"not a frame message: starts with {data[:4]!r}, not {FRAME_MAGIC!r}")
    (n,) = struct.unpack("<I", data[4:8])
    m = np.frombuffer(data, dtype="<f4", offset=8)
    if m.size != 16 * n:
        raise ValueError(f"frame says {n} transforms but holds {m.size / 16:g}")
    return m.reshape(n, 4, 4).transpose(0, 2, 1)


def layout_message(paths) -> str:
    """The text message announcing the moving nodes, in frame order."""
    return json.dumps({"type": "origami_layout", "paths": list(paths)})
