"""The live plot drawn by the browser: a description once, then rows of numbers.

The kernel renders no picture. :class:`~origami_lab.viewer.server.ViewerServer` serves a
small page (``plot.html``, at ``/plot/`` next to the 3D view) whose script draws SVG
lines from the rows it receives on its websocket; the server keeps a fixed window of rows
and sends each page only what it lacks, so one tick of the panel costs one row of floats.

Messages on ``/plot/ws``:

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

from origami_lab.viewer.page import SOCKET_URL_JS, with_key

PLOT_MAGIC = b"OLP1"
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


def render_plot_page(key: str) -> str:
    """The plot page, holding the server's websocket ``key`` (as the 3D page does)."""
    page = resources.files("origami_lab.viewer").joinpath("plot.html").read_text("utf-8")
    return page.replace("__SOCKET_URL_JS__", with_key(SOCKET_URL_JS, key), 1)
