"""The viewer page: meshcat's bundled JavaScript around a small client of our own.

One template (``page.html``) serves both uses. Live, the page loads ``main.min.js`` from
its own server and opens a websocket at a URL **relative to the page** (``ws`` next to
it), so that behind jupyter-server-proxy (``…/user/x/proxy/8123/``) the proxy prefix is
kept — meshcat's stock page connects to ``ws://<host>/`` and loses it (meshcat-dev/meshcat
issue 67). Exported, the page inlines the JavaScript, the scene and the recorded frames.

One update of the whole scene is one websocket message, a frame of one of two kinds, whose
nodes are those of the layout (the moving nodes' paths, :func:`layout_message`), in order:

* a **config frame** (:func:`pack_config`, ``CONFIG_MAGIC``): the configuration and the
  ghost, 40 or 64 bytes for one module, from which the page computes every transform
  itself (``scene.js``, the same numbers as :meth:`ManipulatorScene.transforms
  <origami_lab.viewer.scene.ManipulatorScene.transforms>`, or a stack's) with the scene's
  fixed parameters, sent once in the layout. The live viewers send these.
* a **frame of transforms** (:func:`pack_frame`, ``FRAME_MAGIC``): a uint32 count N, then
  N column-major float32 4×4 matrices. The HTML export plays these (and a live scene
  whose :meth:`~origami_lab.viewer.scene.ManipulatorScene.page_layout` is None).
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
CONFIG_MAGIC = b"OLC1"
GHOST_KINDS = ("none", "shape", "tip")
"""The ghost's kinds, by their number in a config frame."""
_CONFIG_HEADER = struct.Struct("<4sB3xII")  # magic, ghost kind, trail epoch, trail pushes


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


def scene_js() -> str:
    """``scene.js``: the page's computation of a config frame's transforms."""
    return resources.files("origami_lab.viewer").joinpath("scene.js").read_text("utf-8")


def render_page(boot: str, *, inline_js: bool, title: str = "origami_lab viewer") -> str:
    """The HTML page with the client ``boot`` script; meshcat's JS inlined or linked
    (``scene.js`` is always inlined)."""
    if inline_js:
        js = meshcat_js().decode("utf-8")
        if "</script" in js.lower():  # would end the inline <script> early
            raise ValueError(f"{meshcat_js_path()} contains '</script' and cannot be inlined")
        script = f"<script>\n{js}\n</script>"
    else:
        script = '<script src="main.min.js"></script>'
    html = _template()
    for key, value in (
        ("__TITLE__", title),
        ("__BOOT__", boot),
        ("__SCENE_JS__", scene_js()),
        ("__MESHCAT_SCRIPT__", script),
    ):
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
    if (msg.type === "origami_layout") origami.setLayout(msg.paths, msg.scene);
    if (msg.type === "origami_trail" && origami.scene) origami.scene.seedTrail(msg);
    return;
  }
  origami.receive(data);  // frames of transforms or of configurations, meshcat's commands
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


def pack_config(
    cfg,
    kind: str = "none",
    ghost=(),
    *,
    trail_epoch: int = 0,
    trail_pushes: int = 0,
    n_modules: int = 1,
) -> bytes:
    """One config frame: the shape to draw, and the ghost, for the page to compute.

    Parameters
    ----------
    cfg : sequence of 3·n_modules floats
        L [m], φ [rad], θ [rad] of the estimate, module after module from the base
        (checked by the caller).
    kind : {"none", "shape", "tip"}
        The ghost's kind (:func:`~origami_lab.viewer.scene.ghost_kind`).
    ghost : sequence of floats, or empty for no ghost
        The ghost's L [m], φ, θ [rad] of each module (shape) or its x, y, z [m] (tip).
    trail_epoch, trail_pushes : int
        How many times the trail was cleared, and how many tips it took since (the page
        keeps its own tip as the trail's newest whenever ``trail_pushes`` moves on, and
        starts a new trail whenever ``trail_epoch`` does). Kept modulo 2³².

    n_modules : int
        Modules of the stack (1: one module).

    Returns
    -------
    bytes
        ``CONFIG_MAGIC``, the ghost's kind (uint8), 3 zero bytes, the two counts (uint32),
        then the numbers as little-endian float64: one module's are 40 bytes, or 64 with
        a ghost.
    """
    values = (*cfg, *ghost)
    m = n_modules
    sizes = {"none": 3 * m, "shape": 6 * m, "tip": 3 * m + 3}
    if kind not in sizes or len(cfg) != 3 * m or len(values) != sizes[kind]:
        raise ValueError(
            f"a config frame of {m} module(s) needs {3 * m} numbers of the shape and a ghost "
            f"of kind none, or {sizes['shape']} numbers with a ghost of kind shape, or "
            f"{sizes['tip']} with one of kind tip; got {len(cfg)} + {len(ghost)} numbers "
            f"and kind {kind!r}"
        )
    head = _CONFIG_HEADER.pack(
        CONFIG_MAGIC, GHOST_KINDS.index(kind), trail_epoch % 2**32, trail_pushes % 2**32
    )
    return head + struct.pack(f"<{len(values)}d", *values)


def unpack_config(data: bytes, n_modules: int = 1) -> dict:
    """The contents of a config frame: ``cfg`` (3·n_modules,), ``kind``, ``ghost`` or None,
    ``trail_epoch``, ``trail_pushes``."""
    if data[:4] != CONFIG_MAGIC:
        raise ValueError(f"not a config frame: starts with {data[:4]!r}, not {CONFIG_MAGIC!r}")
    _, kind, epoch, pushes = _CONFIG_HEADER.unpack_from(data)
    values = np.frombuffer(data, dtype="<f8", offset=_CONFIG_HEADER.size)
    m = n_modules
    if kind >= len(GHOST_KINDS) or len(values) != (3 * m, 6 * m, 3 * m + 3)[kind]:
        raise ValueError(
            f"config frame of {m} module(s) and ghost kind {kind} holds {len(values)} numbers"
        )
    return {
        "cfg": values[: 3 * m],
        "kind": GHOST_KINDS[kind],
        "ghost": values[3 * m :] if kind else None,
        "trail_epoch": epoch,
        "trail_pushes": pushes,
    }


def trail_message(points, *, trail_epoch: int, trail_pushes: int) -> str:
    """The text message that gives a page connecting late the trail's tips ``points``
    (k, 3) [m], newest first, as of the config frame of counts ``trail_epoch`` and
    ``trail_pushes`` (see :func:`pack_config`): its own trail then goes on from them."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    points = points[np.isfinite(points).all(axis=1)]  # JSON has no inf (a tube of L = 1e308)
    return json.dumps(
        {
            "type": "origami_trail",
            "points": points.tolist(),
            "epoch": trail_epoch % 2**32,
            "pushes": trail_pushes % 2**32,
        }
    )


def layout_message(paths, scene: dict | None = None) -> str:
    """The text message announcing the moving nodes, in frame order, and, for config
    frames, the scene's fixed parameters (:meth:`ManipulatorScene.page_layout
    <origami_lab.viewer.scene.ManipulatorScene.page_layout>`)."""
    return json.dumps({"type": "origami_layout", "paths": list(paths), "scene": scene})
