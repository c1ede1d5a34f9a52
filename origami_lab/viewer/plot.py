"""The live plot drawn by the browser: a description once, then rows of numbers.

The kernel renders no picture. :class:`~origami_lab.viewer.server.ViewerServer` serves
the plot in two pages, whose script (``plot.js``, drawing into ``plot_pane.html``) draws
SVG lines from the rows it receives on its websocket; the server keeps a fixed window of
rows and sends each page only what it lacks, so one tick of the panel costs one row of
floats:

* the plot alone (``plot.html`` at ``/plot/``, websocket ``/plot/ws``), for a panel
  without a 3D view;
* the panel's page (``/panel/``, websocket ``/panel/ws``, :func:`render_panel_page`): the
  plot above the 3D view (``page.html`` with the plot in its slots), both fed by one
  websocket. It carries the 3D page's messages and the plot's, and a tick's frame and row
  go in one message, a *bundle*: ``BUNDLE_MAGIC``, uint32 count K, then K times (uint32
  length, that many bytes of one message). The page hands every message that is not the
  plot's (and every part of a bundle that is not) to the 3D page's client.

The plot's messages:

* text: the layout, JSON (:func:`plot_layout`): the columns of a row, the window [s], the
  series of the tendon-length axes (colour, and the columns of estimate, target and
  truth) and the tip's top view (columns of estimate and truth, its half-width);
* binary: ``PLOT_MAGIC``, uint32 flags (bit 0: *reset*, the rows replace what the page
  holds), uint32 row count N, uint32 column count C, then N×C float32, row-major, in the
  layout's display units (s, mm).
"""

from __future__ import annotations

import json
import struct
from importlib import resources

import numpy as np

from origami_lab.viewer.page import SOCKET_URL_JS, live_boot, render_page, with_key

PLOT_MAGIC = b"OLP1"
BUNDLE_MAGIC = b"OLB1"
PANEL_PLOT_HEIGHT = 270
"""Height of the plot above the 3D view on the panel's page [px] (the view takes the rest)."""
DEFAULT_WINDOW_S = 20.0
"""Time the plot shows by default [s]."""
MAX_ROWS = 4096
"""At most this many rows are kept, whatever the window (a fast mock ticks often)."""

# matplotlib's tab10, so the browser draws the tendons in the colours of the kit's figures
_TAB10 = {
    "tab:blue": "#1f77b4",
    "tab:orange": "#ff7f0e",
    "tab:green": "#2ca02c",
    "tab:red": "#d62728",
    "tab:purple": "#9467bd",
    "tab:brown": "#8c564b",
    "tab:pink": "#e377c2",
    "tab:gray": "#7f7f7f",
    "tab:olive": "#bcbd22",
    "tab:cyan": "#17becf",
}


def css_colour(colour: str) -> str:
    """A matplotlib ``tab:`` colour as CSS hex; any other name or hex is passed through."""
    return _TAB10.get(colour, colour)


def plot_layout(
    n_tendons: int,
    colours,
    *,
    ylim_mm: tuple[float, float],
    tip_half_width_mm: float,
    window_s: float = DEFAULT_WINDOW_S,
    truth: bool = True,
) -> dict:
    """The layout of the panel's live plot for ``n_tendons`` tendons.

    Rows are ``t`` [s], the estimated lengths ``l1…ln``, the targets ``target1…n``, the
    true lengths ``true1…n`` [mm], then the tip ``x, y`` and the true tip ``true_x,
    true_y`` [mm] (NaN where unknown: no target, no truth off the mock). ``truth``: the
    rig has a truth to draw (a simulated one), so the legend names it.
    """
    n = int(n_tendons)
    if n < 1:
        raise ValueError(f"the plot needs at least one tendon, got {n_tendons!r}")
    if not window_s > 0:
        raise ValueError(f"the plot's window must be positive, got {window_s!r} s")
    colours = [css_colour(c) for c in colours]
    cols = ["t"]
    cols += [f"l{i + 1}" for i in range(n)]
    cols += [f"target{i + 1}" for i in range(n)]
    cols += [f"true{i + 1}" for i in range(n)]
    cols += ["x", "y", "true_x", "true_y"]
    return {
        "type": "origami_plot",
        "window_s": float(window_s),
        "truth": bool(truth),
        "columns": cols,
        "lengths": {
            "ylabel": "tendon length [mm]",
            "ylim": [float(ylim_mm[0]), float(ylim_mm[1])],
            "series": [
                {
                    "name": f"tendon {i + 1}",
                    "colour": colours[i % len(colours)],
                    "estimate": 1 + i,
                    "target": 1 + n + i,
                    "truth": 1 + 2 * n + i,
                }
                for i in range(n)
            ],
        },
        "tip": {
            "half_width": float(tip_half_width_mm),
            "estimate": [1 + 3 * n, 2 + 3 * n],
            "truth": [3 + 3 * n, 4 + 3 * n],
        },
    }


def layout_message(layout: dict) -> str:
    """The layout as the page's text message (NaN-free JSON)."""
    return json.dumps(layout, allow_nan=False)


def pack_rows(rows, n_columns: int, *, reset: bool = False) -> bytes:
    """One binary plot message from rows (N, n_columns) (a list of rows or an array)."""
    a = np.asarray(rows, dtype="<f4").reshape(-1, int(n_columns))
    return PLOT_MAGIC + struct.pack("<III", int(reset), len(a), a.shape[1]) + a.tobytes()


def unpack_rows(data: bytes) -> tuple[np.ndarray, bool]:
    """(rows (N, C) float32, reset) of a binary plot message."""
    if data[:4] != PLOT_MAGIC:
        raise ValueError(f"not a plot message: starts with {data[:4]!r}, not {PLOT_MAGIC!r}")
    flags, n, c = struct.unpack("<III", data[4:16])
    a = np.frombuffer(data, dtype="<f4", offset=16)
    if a.size != n * c:
        raise ValueError(f"plot message says {n}×{c} values but holds {a.size}")
    return a.reshape(n, c), bool(flags & 1)


def pack_bundle(parts) -> bytes:
    """One message holding the binary messages ``parts`` (a panel's tick: frame and rows)."""
    out = [BUNDLE_MAGIC, struct.pack("<I", len(parts))]
    for part in parts:
        out += [struct.pack("<I", len(part)), bytes(part)]
    return b"".join(out)


def unpack_bundle(data: bytes) -> list[bytes]:
    """The messages inside a bundle (see :func:`pack_bundle`)."""
    if data[:4] != BUNDLE_MAGIC:
        raise ValueError(f"not a bundle: starts with {data[:4]!r}, not {BUNDLE_MAGIC!r}")
    (k,) = struct.unpack_from("<I", data, 4)
    parts, at = [], 8
    for i in range(k):
        (size,) = struct.unpack_from("<I", data, at)
        if at + 4 + size > len(data):
            raise ValueError(f"bundle part {i + 1} of {k} says {size} bytes, past the end")
        parts.append(bytes(data[at + 4 : at + 4 + size]))
        at += 4 + size
    return parts


def _asset(name: str) -> str:
    return resources.files("origami_lab.viewer").joinpath(name).read_text("utf-8")


def render_plot_page(key: str) -> str:
    """The plot page, holding the server's websocket ``key`` (as the 3D page does)."""
    page = _asset("plot.html").replace("__PLOT_PANE__", _asset("plot_pane.html"), 1)
    page = page.replace("__PLOT_JS__", _asset("plot.js"), 1)
    return page.replace("__SOCKET_URL_JS__", with_key(SOCKET_URL_JS, key), 1)


# The panel's page: its one socket's messages go to the plot or to the 3D page's client.
_PANEL_SCRIPT = """
function origamiPanelRoute(data) {
  if (plot.receive(data)) return;
  if (typeof data !== "string" && data.byteLength >= 8
      && String.fromCharCode(...new Uint8Array(data, 0, 4)) === "OLB1") {
    const head = new DataView(data);
    let at = 8;
    for (let i = 0, k = head.getUint32(4, true); i < k; i++) {
      const size = head.getUint32(at, true);
      origamiPanelRoute(data.slice(at + 4, at + 4 + size));
      at += 4 + size;
    }
    origami.bundles = (origami.bundles || 0) + 1;
    return;
  }
  origamiReceive(data);  // the scene's: commands, its layout, frames
}
window.origamiRoute = origamiPanelRoute;
{
  const sceneStatus = origami.status.bind(origami);
  origami.status = (text) => { sceneStatus(text); plot.status(text); };
  // meshcat sizes its canvas to the window's height: here the view has the pane's
  const pane = document.getElementById("meshcat-pane");
  const size = viewer.set_3d_pane_size.bind(viewer);
  viewer.set_3d_pane_size = (w, h) => size(w ?? pane.offsetWidth, h ?? pane.offsetHeight);
  viewer.set_3d_pane_size();
}
"""


def render_panel_page(
    key: str, *, title: str = "origami_lab panel", plot_height: int = PANEL_PLOT_HEIGHT
) -> str:
    """The panel's page: the live plot, ``plot_height`` [px] high, above the 3D view, on
    one websocket (``ws`` next to the page) holding the server's ``key``.

    It is the 3D page (``page.html`` and its live client) with the plot's pane and script
    in its slots.
    """
    if isinstance(plot_height, bool) or int(plot_height) != plot_height or plot_height <= 0:
        raise ValueError(f"plot_height must be a positive number of pixels, got {plot_height!r}")
    page = render_page(live_boot(key), inline_js=False, title=title)
    script = _asset("plot.js") + _PANEL_SCRIPT
    if "</script" in script.lower():
        raise ValueError("the plot's script contains '</script' and cannot be inlined")
    style = (
        f"<style>\n  :root {{ --plot-height: {int(plot_height)}px; }}\n"
        "  #meshcat-pane { height: calc(100vh - var(--plot-height)); }\n"
        "  /* meshcat's controls sit at the top of the page: here, of the view */\n"
        "  body > .dg { top: var(--plot-height) !important; }\n  </style>"
    )
    for slot, value in (
        ("<!--EXTRA_HEAD-->", style),
        ("<!--EXTRA_PANE-->", _asset("plot_pane.html")),
        ("<!--EXTRA_SCRIPT-->", f'<script>\n"use strict";\n{script}</script>'),
    ):
        if slot not in page:
            raise RuntimeError(f"page.html has no {slot} slot for the panel's page")
        page = page.replace(slot, value, 1)
    return page
