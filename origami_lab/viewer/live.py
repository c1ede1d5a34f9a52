"""``ManipulatorViewer``: the live 3D view of the manipulator, in a notebook or a browser."""

from __future__ import annotations

import html
import json
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.viewer.page import pack_config, pack_frame, trail_message
from origami_lab.viewer.scene import ManipulatorScene, TipTrail, ViewerStyle, ghost_kind
from origami_lab.viewer.server import ViewerServer


def display_url(port: int, base_url: str | None = None, environ: Mapping | None = None) -> str:
    """The URL a notebook's IFrame should load for a viewer on ``port``.

    Parameters
    ----------
    port : int
        The viewer server's loopback port.
    base_url : str, optional
        Where the browser reaches it, with ``{port}`` standing for the port, e.g.
        ``"/user/ada/proxy/{port}/"`` or ``"https://hub.example.org/user/ada/proxy/{port}/"``.
    environ : mapping, optional
        Environment to read (default ``os.environ``).

    Returns
    -------
    str
        ``base_url`` filled in; else, on a JupyterHub or Binder (``JUPYTERHUB_SERVICE_PREFIX``
        set), the jupyter-server-proxy path ``<prefix>proxy/<port>/``; else
        ``http://127.0.0.1:<port>/`` (a local Jupyter, browser on the same machine).
    """
    env = os.environ if environ is None else environ
    if base_url is None:
        prefix = env.get("JUPYTERHUB_SERVICE_PREFIX")
        if not prefix:
            return f"http://127.0.0.1:{port}/"
        base_url = prefix.rstrip("/") + "/proxy/{port}/"
    url = base_url.replace("{port}", str(port))
    return url if url.endswith("/") else url + "/"


def frame_html(
    port: int,
    path: str = "",
    *,
    height: int = 420,
    base_url: str | None = None,
    what: str = "the 3D view",
    allow: str | None = None,
    environ: Mapping | None = None,
) -> str:
    """An ``<iframe>`` for a loopback server on ``port`` that finds its way from the browser.

    The kernel cannot know how the notebook's browser reaches its machine; the page can.
    The frame starts as a small page of its own (``srcdoc``) whose script tries, in order:
    the URL the kernel knows (``base_url``, or a hub's ``JUPYTERHUB_SERVICE_PREFIX``, see
    :func:`display_url`); the Jupyter server's own jupyter-server-proxy,
    ``<baseUrl>proxy/<port>/``, with the ``baseUrl`` read from the notebook page's
    configuration (``jupyter-config-data``, JupyterLab and Notebook 7); and
    ``http://127.0.0.1:<port>/`` (a browser on the kernel's machine). It points the frame
    at the first that answers. When none does, the frame says so in words, with what to
    do. Scripts in a ``srcdoc`` frame run inside an ipywidgets ``HTML`` as well as in an
    HTML output.

    Parameters
    ----------
    port : int
        The server's loopback port.
    path : str
        What follows the server's root: ``"plot/"``, ``"?key=…"``.
    height : int
        Height of the frame [px].
    base_url, environ
        As in :func:`display_url` (only used when they give a URL).
    what : str
        What the frame shows, for its messages ("the 3D view").
    allow : str, optional
        The frame's ``allow`` attribute (``"serial"`` for Web Serial).

    Returns
    -------
    str
        The ``<iframe>`` element.
    """
    env = os.environ if environ is None else environ
    known = None
    if base_url is not None or env.get("JUPYTERHUB_SERVICE_PREFIX"):
        known = display_url(port, base_url, env)
    params = {"port": int(port), "path": path, "known": known, "what": what}
    doc = _FRAME_DOC.replace("__PARAMS__", json.dumps(params).replace("</", "<\\/"), 1)
    direct = (known or f"http://127.0.0.1:{int(port)}/") + path
    wait = (
        f"Looking for {what}… If this stays, the notebook's page runs no scripts in frames: "
        f"open {direct} in a new tab."
    )
    doc = doc.replace("__WAIT__", html.escape(wait), 1)
    allow_attr = "" if allow is None else f' allow="{html.escape(allow, quote=True)}"'
    return (
        f'<iframe srcdoc="{html.escape(doc, quote=True)}" width="100%" height="{int(height)}"'
        f'{allow_attr} style="border:0" title="{html.escape(what, quote=True)}"></iframe>'
    )


def frame_widget(port: int, path: str = "", **kwargs):
    """:func:`frame_html` in an ipywidgets ``HTML`` (full width), for a panel."""
    import ipywidgets

    return ipywidgets.HTML(frame_html(port, path, **kwargs), layout=ipywidgets.Layout(width="100%"))


# The frame's first page: find a URL of the server that this browser reaches, then load it
# in the frame itself (src replaces srcdoc, so allow="…" applies to the server's page).
_FRAME_DOC = """<!DOCTYPE html><html><head><meta charset="utf-8"><style>
body { margin: 0; padding: 10px 12px; font: 13px system-ui, sans-serif; color: #1f2328; }
#why { color: #57606a; } code { background: #f6f8fa; padding: 0 3px; }
</style></head><body><div id="msg">__WAIT__</div><div id="why"></div>
<script>
"use strict";
const P = __PARAMS__;
function candidates() {
  const out = [];
  if (P.known) out.push(new URL(P.known, parent.location.href).href);
  let base = null;
  try {
    const cfg = parent.document.getElementById("jupyter-config-data");
    if (cfg) base = JSON.parse(cfg.textContent).baseUrl;
  } catch (e) { /* not in a Jupyter page, or another origin */ }
  if (base) {
    const root = new URL(base.endsWith("/") ? base : base + "/", parent.location.href);
    out.push(new URL(`proxy/${P.port}/`, root).href);
  }
  out.push(`http://127.0.0.1:${P.port}/`);
  return [...new Set(out)];
}
async function answers(url) {
  const abort = new AbortController();
  const timer = setTimeout(() => abort.abort(), 5000);
  try {
    const same = new URL(url).origin === parent.location.origin;
    const r = await fetch(url, same ? {signal: abort.signal, credentials: "same-origin"}
                                    : {signal: abort.signal, mode: "no-cors"});
    // a redirect is a login page (a hub's, a server's), not the page; another origin
    // answers opaquely: it answered
    return same ? r.ok && !r.redirected : true;
  } catch (e) {
    return false;
  } finally {
    clearTimeout(timer);
  }
}
async function find() {
  document.getElementById("msg").textContent = `Looking for ${P.what}…`;
  document.getElementById("why").textContent = "";
  const tried = candidates();
  for (const c of tried) {
    const url = c + P.path;
    if (await answers(url)) {
      window.origamiFrameUrl = url;
      const frame = window.frameElement;
      if (frame) { frame.removeAttribute("srcdoc"); frame.src = url; }
      else location.replace(url);
      return;
    }
  }
  const proxy = tried.find(u => u.includes("/proxy/"));
  document.getElementById("msg").textContent =
    `${P.what[0].toUpperCase() + P.what.slice(1)} cannot load: this browser reaches none of ` +
    tried.join(", ") + ".";
  document.getElementById("why").innerHTML =
    (proxy ? "The Jupyter server has no <code>jupyter-server-proxy</code>: install it where " +
             "the server runs (<code>pip install jupyter-server-proxy</code>) and restart " +
             "the server. "
           : "Open the notebook in JupyterLab or Notebook 7 with " +
             "<code>jupyter-server-proxy</code> installed. ") +
    "Or open the notebook in a browser on the kernel's machine, where " +
    `<code>http://127.0.0.1:${P.port}/${P.path}</code> works. The kernel still runs. ` +
    "<button id=retry>Try again</button>";
  document.getElementById("retry").onclick = find;
}
find();
</script></body></html>"""


class ManipulatorViewer:
    """A live meshcat scene of the folded manipulator, served on loopback.

    The scene (units along the PCC backbone, rings, tendons, base and motor box, tip
    and its fading trail, optional ghost) is built once; each :meth:`update` then sends
    one small message, never geometry: a config frame (the configuration and the ghost,
    64 bytes at most), from which the page computes the transforms of every moving part
    itself (:func:`~origami_lab.viewer.page.pack_config`). A scene the page cannot compute
    (:meth:`ManipulatorScene.page_layout` None) sends the transforms instead.
    :attr:`transforms` computes them in Python too, when asked.

    Parameters
    ----------
    geometry : ManipulatorGeometry, optional
        Dimensions for the kinematics; the paper's defaults when omitted.
    pattern : fabrication.YoshimuraPattern, optional
        The tube whose unit is drawn, once per link; default ``YoshimuraPattern()``.
    style : ViewerStyle, optional
        Colours and sizes.
    unit_mesh, ring_height : optional
        Instead of ``pattern``, any unit mesh (see :class:`ManipulatorScene`).
    port : int
        Loopback port for the page and its websocket; 0 picks a free one.
    base_url : str, optional
        How the notebook's browser reaches the server, see :func:`display_url`.

    Examples
    --------
    >>> v = ManipulatorViewer()                       # doctest: +SKIP
    >>> v                                             # last line of a cell: shows it inline
    >>> v.update(kinematics.Config(0.16, 0.3, 0.5))   # or v.update_tendons([l1, l2, l3])
    >>> v.update(cfg_estimate, ghost=cfg_truth)       # the truth as an orange ghost
    >>> v.close()
    """

    def __init__(
        self,
        geometry: ManipulatorGeometry | None = None,
        *,
        pattern=None,
        style: ViewerStyle | None = None,
        port: int = 0,
        base_url: str | None = None,
        unit_mesh=None,
        ring_height: float | None = None,
    ) -> None:
        self.scene = self._make_scene(pattern, geometry, style, unit_mesh, ring_height)
        self.geometry = self.scene.geometry
        self.base_url = base_url
        self._trail = TipTrail(self.scene.style.trail_length, self.scene.style.trail_step)
        self._ghost_kind = "none"
        self._ghost = None
        self._trail_epoch = 0  # clear_trail()s, for the page
        self.config: kinematics.Config | None = None
        self.tip: np.ndarray | None = None
        self.n_updates = 0
        self._drawn: _Drawn | None = None
        self._page_layout = self.scene.page_layout()
        self._server = ViewerServer(port)
        self._sent_trail: tuple | None = None  # the last config frame's trail and counts
        self._server.greeting = self._greeting
        self._server.send_commands(self.scene.static_commands())
        self._server.set_layout(self.scene.paths, self._page_layout)
        self.update(self._rest_config())
        self.clear_trail()

    def _make_scene(self, pattern, geometry, style, unit_mesh, ring_height) -> ManipulatorScene:
        """The scene this viewer draws (a subclass may draw another)."""
        return ManipulatorScene(
            pattern, geometry, style, unit_mesh=unit_mesh, ring_height=ring_height
        )

    def _rest_config(self) -> kinematics.Config:
        """The shape drawn first: the tube at rest."""
        return kinematics.Config(self.geometry.rest_length, 0.0, 0.0)

    # -- where to look ---------------------------------------------------------------

    @property
    def port(self) -> int:
        """The loopback port of the page and its websocket."""
        return self._server.port

    @property
    def server(self) -> ViewerServer:
        """The page's server (a :class:`LabPanel` also streams its live plot through it)."""
        return self._server

    @property
    def url(self) -> str:
        """``http://127.0.0.1:<port>/``: the page, for a browser on this machine."""
        return self._server.url

    @property
    def display_url(self) -> str:
        """The URL the inline IFrame loads (proxy-aware, see :func:`display_url`)."""
        return display_url(self.port, self.base_url)

    def show(self, height: int = 420):
        """The viewer inline, for a notebook cell (``display(v.show())``).

        An HTML output holding :func:`frame_html`: the frame finds the viewer through a
        hub's or the Jupyter server's proxy, or on loopback, and says what to do when the
        browser reaches none.
        """
        from IPython.display import HTML

        return HTML(f"<div>{self.frame_html(height)}</div>")  # IPython warns on a bare <iframe

    def frame_html(self, height: int = 420) -> str:
        """The ``<iframe>`` of :meth:`show` (see :func:`frame_html`)."""
        return frame_html(self.port, height=height, base_url=self.base_url, what="the 3D view")

    def _repr_html_(self) -> str:
        return self.frame_html()

    # -- drawing -------------------------------------------------------------------

    def update(self, cfg: kinematics.Config, ghost=None) -> None:
        """Draw configuration ``cfg`` (and a ghost): one config frame to the page.

        Parameters
        ----------
        cfg : Config
            Scalars L [m], φ [rad], θ [rad]: the shape to draw (e.g. the estimate).
        ghost : Config, array (3,), or None
            A second shape (e.g. the plant's truth), a tip position [m] (e.g. motion
            capture, in the base frame), or None to hide the ghost.
        """
        cfg = self.scene.check_config(cfg, "cfg")
        kind = ghost_kind(ghost)
        if kind == "shape":
            ghost = self.scene.check_config(ghost, "ghost")
        elif kind == "tip":
            ghost = np.array(ghost, dtype=float)  # a copy: drawn later, when asked
        tip = self.scene.tip(cfg)
        self._drawn = _Drawn(cfg, ghost, self._trail.push(tip))
        if kind != self._ghost_kind:
            self._server.send_commands(self.scene.ghost_commands(kind))
            self._ghost_kind = kind
        self._send(kind)
        self.config, self.tip, self._ghost = cfg, tip, ghost
        self.n_updates += 1

    def _send(self, kind: str) -> None:
        """Send the page the frame of :attr:`_drawn`: a config frame, or its transforms."""
        drawn = self._drawn
        if self._page_layout is None:
            self._server.send_frame(pack_frame(self.transforms))
            return
        ghost = () if drawn.ghost is None else _module_major(drawn.ghost)
        frame = pack_config(
            _module_major(drawn.cfg),
            kind,
            ghost,
            trail_epoch=self._trail_epoch,
            trail_pushes=self._trail.n_pushed,
            n_modules=len(self._page_layout["modules"]),
        )
        self._server.send_frame(frame)
        # after the frame: a page greeted with an older trail pushes this frame's tip itself
        self._sent_trail = (drawn.trail, self._trail_epoch, self._trail.n_pushed)

    def _greeting(self) -> str | None:
        """What a page that connects now needs besides the newest frame: the trail's tips
        so far (its own trail grows from the frames it gets), built only then."""
        sent = self._sent_trail
        if sent is None:
            return None
        points, epoch, pushes = sent
        return trail_message(points, trail_epoch=epoch, trail_pushes=pushes)

    @property
    def transforms(self) -> np.ndarray | None:
        """The transforms (len(scene.paths), 4, 4) of the last frame, trail included,
        as :meth:`ManipulatorScene.transforms` gives them (the page computes the same
        from the config frame). Computed when first asked after an update."""
        drawn = self._drawn
        if drawn is None:
            return None
        if drawn.transforms is None:
            drawn.transforms = self.scene.transforms(drawn.cfg, drawn.ghost, drawn.trail)
        return drawn.transforms

    def update_tendons(self, lengths, ghost=None) -> None:
        """Draw the shape of tendon lengths ``lengths`` (3,) [m], through eq. (3).

        ``ghost`` is as in :meth:`update` (a Config, a tip position, or None).
        """
        self.update(kinematics.tendons_to_config(lengths, self.geometry.d), ghost)

    def clear_trail(self) -> None:
        """Forget the tip's trail (it restarts at the current tip)."""
        self._trail.clear()
        self._trail_epoch += 1
        if self.config is not None:
            self._drawn = _Drawn(self.config, self._ghost, self._trail.push(self.tip))
            self._send(self._ghost_kind)

    def transform(self, path: str) -> np.ndarray:
        """The last transform (4, 4) sent for moving node ``path`` (e.g. ``"/origami/tip"``)."""
        try:
            i = self.scene.paths.index(path)
        except ValueError:
            raise ValueError(
                f"{path!r} is not a moving node; moving nodes: {', '.join(self.scene.paths)}"
            ) from None
        return self.transforms[i]

    # -- connections -----------------------------------------------------------------

    @property
    def n_clients(self) -> int:
        """Browsers connected now."""
        return self._server.n_clients

    def wait_for_client(self, timeout: float = 10.0) -> bool:
        """Wait until a browser is connected; True if one is, False on timeout [s]."""
        end = time.monotonic() + timeout
        while self._server.n_clients == 0:
            if time.monotonic() > end:
                return False
            time.sleep(0.02)
        return True

    def close(self) -> None:
        """Stop the server (the page shows "disconnected")."""
        self._server.close()

    def __enter__(self) -> ManipulatorViewer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"<ManipulatorViewer at {self.url} ({self.n_clients} browser(s))>"


def _module_major(x) -> tuple[float, ...]:
    """A Config's L, φ, θ module after module (one module: its three floats), or a tip."""
    return tuple(np.asarray(np.stack(x, axis=-1), dtype=float).ravel().tolist())


@dataclass(eq=False)
class _Drawn:
    """What the last frame drew: the shape, the ghost, the trail's points (newest first),
    and its transforms once asked for (:attr:`ManipulatorViewer.transforms`)."""

    cfg: kinematics.Config
    ghost: object
    trail: np.ndarray
    transforms: np.ndarray | None = None
