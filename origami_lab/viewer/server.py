"""A small tornado server for the viewer page, on loopback, in a background thread.

It serves the 3D page (``/``), meshcat's JavaScript (``/main.min.js``) and a websocket
(``/ws``) that sends meshcat's msgpack command frames (as meshcat-python's zmq bridge
does, but with no zmq process) plus our frames of transforms. Each new browser gets the
current scene replayed: every stored command, the layout, the latest frame.

Beside it, the same server serves a live plot drawn by the browser (``/plot/``, its
websocket ``/plot/ws``): the kernel sends the plot's description once (JSON) and then
rows of numbers; the server keeps a fixed window of rows and sends each page the rows it
has not had yet (all of the window to a new page), so the kernel never renders a picture
(see :mod:`origami_lab.viewer.plot`). ``ViewerServer(scene=False)`` serves the plot alone.

A panel with a 3D view shows both on one page, ``/panel/`` (the plot above the scene), fed
by one websocket, ``/panel/ws``: the scene's commands and layout, the plot's layout, and
for each wake-up of the server's thread the newest frame and the rows the page lacks in
one message (a bundle, see :mod:`origami_lab.viewer.plot`), so the browser and a proxy
between pay for one message per tick, not two.

The websocket is read-only — the server never acts on what a page sends — and the
server listens on 127.0.0.1 only. Loopback is not private from the browser, though: any
page the student visits may dial ``ws://127.0.0.1:PORT/ws``. So every request is checked
by :mod:`origami_lab.loopback` (a :class:`~origami_lab.loopback.LoopbackGuard` per server):

* ``Host`` must be a loopback name whenever it names our port (a DNS-rebound name would
  make a foreign page same-origin with ours); another port or none means the request came
  through jupyter-server-proxy (``/user/NAME/proxy/PORT/``), which forwards the browser's
  own Host and Origin after the Jupyter server has authenticated it;
* ``Origin``, when present, must be the origin the page was reached by (equal to Host);
* the websocket must present the server's random key (``?origami_key=…``), which only
  the page this server handed out carries: a cross-origin page cannot read that page.

Refusals are HTTP 403 with the reason as text, and log nothing. Python clients on this machine
use :attr:`ViewerServer.socket_url`, which holds the key. The exported HTML (``file://``)
opens no websocket and needs none of this. Frames are "latest wins": a browser that is still
receiving one gets the newest when it is done, so a slow client (or a proxy) never
builds a queue, while scene commands are always delivered, in order. Plot rows are the
same: a page that is still receiving gets, when it is done, every row it lacks in one
message.

Threads: the public methods may be called from any thread; every piece of state they
touch lives on the server's own event loop and is changed only there.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import tornado.httpserver
import tornado.ioloop
import tornado.netutil
import tornado.web
import tornado.websocket
import umsgpack

from origami_lab.loopback import KEY_PARAMETER, LoopbackGuard, NoContent, refuse_unless_allowed
from origami_lab.viewer import plot
from origami_lab.viewer.page import layout_message, live_boot, meshcat_js, render_page

LOOPBACK = "127.0.0.1"


def command_key(cmd: dict) -> tuple:
    """Which earlier command a meshcat command replaces when a new client is replayed."""
    kind, path = cmd["type"], cmd.get("path", "")
    if kind == "set_property":
        return (kind, path, cmd["property"])
    return (kind, path)


class _Client(tornado.websocket.WebSocketHandler):
    """One browser's websocket: the 3D scene's (``stream="scene"``), the plot's
    (``"plot"``) or the panel's (``"panel"``: both)."""

    def initialize(self, server: ViewerServer, stream: str) -> None:
        self.server = server
        self.stream = stream
        self.writing = False
        self.frame_no = 0  # the scene's frames: the number of the last one sent
        self.plot_epoch = -1  # the plot's rows: which window, and the last row sent
        self.plot_seq = 0
        self.sending_frame = False  # the message being written holds a frame

    def prepare(self) -> None:
        refuse_unless_allowed(self, self.server._guard, need_key=True)

    def check_origin(self, origin: str) -> bool:
        # prepare() has checked Origin against Host (behind jupyter-server-proxy both are
        # the hub's), and the key, which tornado's own check cannot know about.
        return True

    def open(self) -> None:
        self.server._replay(self)

    def on_message(self, message) -> None:
        pass  # read-only

    def on_close(self) -> None:
        self.server._clients.discard(self)

    def kick(self) -> None:
        """Send the newest of what this page lacks, unless a message is still going out."""
        if self.writing:
            return  # _written kicks again
        data = self.server._next_for(self)
        if data is None:
            return
        try:
            future = self.write_message(data, binary=True)
        except tornado.websocket.WebSocketClosedError:
            return
        self.writing = True
        future.add_done_callback(self._written)

    def _written(self, future) -> None:
        self.writing = False
        if future.exception() is None and self.sending_frame:
            self.server.frames_sent += 1
        self.kick()

    @property
    def scene(self) -> bool:
        """This page shows the 3D scene (its commands, layout and frames go to it)."""
        return self.stream != "plot"

    @property
    def plot(self) -> bool:
        """This page shows the live plot (its layout and rows go to it)."""
        return self.stream != "scene"

    def send_bytes(self, data: bytes | str) -> None:
        try:
            self.write_message(data, binary=isinstance(data, bytes))
        except tornado.websocket.WebSocketClosedError:
            pass


@dataclass(frozen=True)
class _PlotLayout:
    """A new layout of the live plot, queued in order with its rows."""

    text: str  # the page's message (JSON)
    n_columns: int
    window: float  # [s]


class _Page(tornado.web.RequestHandler):
    def initialize(self, body: bytes, content_type: str, guard: LoopbackGuard) -> None:
        self.body = body
        self.content_type = content_type
        self.guard = guard

    def prepare(self) -> None:
        refuse_unless_allowed(self, self.guard, need_key=False)  # no rebound Host reads the key

    def get(self) -> None:
        self.set_header("Content-Type", self.content_type)
        self.set_header("Cache-Control", "no-store")
        self.write(self.body)


class ViewerServer:
    """Serve the viewer page and stream meshcat commands and frames to every browser.

    Parameters
    ----------
    port : int
        TCP port on 127.0.0.1; 0 picks a free one (see :attr:`port`).
    title : str
        Title of the 3D page.
    scene : bool
        Serve the 3D page and the panel's page (else only the plot's).

    Attributes
    ----------
    address : str
        The address bound: always 127.0.0.1 (loopback only).
    port : int
        The port actually bound.
    url : str
        ``http://127.0.0.1:<port>/``, the 3D page.
    plot_url, panel_url : str
        ``<url>plot/``, the live plot alone; ``<url>panel/``, the plot above the 3D view
        (``None`` with ``scene=False``).
    socket_url, plot_socket_url, panel_socket_url : str
        ``ws://127.0.0.1:<port>/ws?origami_key=<key>``, ``…/plot/ws?…``, ``…/panel/ws?…``
        (``None`` with ``scene=False``): the pages' websockets, with this server's key, for
        clients on this machine other than the pages (tests, benchmarks).
    frames_sent : int
        Frames written to browsers so far (summed over browsers).
    """

    def __init__(
        self, port: int = 0, title: str = "origami_lab viewer", *, scene: bool = True
    ) -> None:
        if isinstance(port, bool) or int(port) != port or not 0 <= port < 65536:
            raise ValueError(f"port must be an integer in [0, 65535] (0: any free), got {port!r}")
        self.frames_sent = 0
        self.scene = bool(scene)
        # here, so a missing bundle raises in the caller's thread
        self._js = meshcat_js() if self.scene else b""
        self._commands: dict[tuple, bytes] = {}
        self._layout: str | None = None
        self._frame: bytes | None = None
        self._frame_no = 0
        self._frame_dirty = False
        self._woken = False  # a flush of frames and plot rows is due on the loop
        self._holding = 0  # blocks of together() open: wake-ups wait for the last to end
        self._held = False  # a wake-up waits for together() to end
        self._plot_layout: str | None = None
        self._plot_rows: deque = deque()  # (seq, row float32 (n_cols,)) on the loop only
        self._plot_window = plot.DEFAULT_WINDOW_S
        self._plot_columns = 0
        self._plot_epoch = 0
        self._plot_seq = 0
        # rows (None: clear; a _PlotLayout: a new layout) from any thread, not yet on the loop
        self._plot_pending: list = []
        self._clients: set[_Client] = set()
        self.greeting = None
        """None, or a function (called in the server's thread) that returns the text
        message a new 3D page gets after the layout and before the newest frame (the
        viewer's trail so far), or None."""
        self._lock = threading.Lock()
        self._closed = False
        sockets = tornado.netutil.bind_sockets(int(port), address=LOOPBACK)
        self.address, self.port = sockets[0].getsockname()[:2]
        self.url = f"http://{LOOPBACK}:{self.port}/"
        self._guard = LoopbackGuard(self.port)
        key = self._guard.secret
        query = f"ws?{KEY_PARAMETER}={key}"
        self.socket_url = f"ws://{LOOPBACK}:{self.port}/{query}"
        self.plot_socket_url = f"ws://{LOOPBACK}:{self.port}/plot/{query}"
        self.panel_socket_url = f"ws://{LOOPBACK}:{self.port}/panel/{query}" if scene else None
        if self.scene:
            self._page = render_page(live_boot(key), inline_js=False, title=title).encode()
            self._panel_page = plot.render_panel_page(key).encode("utf-8")
        self._plot_page = plot.render_plot_page(key).encode("utf-8")
        self.plot_url = self.url + "plot/"
        self.panel_url = self.url + "panel/" if self.scene else None
        self._loop = asyncio.new_event_loop()
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(sockets, ready), name=f"origami-viewer-{self.port}", daemon=True
        )
        self._thread.start()
        if not ready.wait(timeout=10.0):
            for sock in sockets:
                sock.close()
            raise RuntimeError(f"the viewer server on {self.url} did not start within 10 s")

    # -- event-loop side ------------------------------------------------------------

    def _run(self, sockets, ready: threading.Event) -> None:
        asyncio.set_event_loop(self._loop)
        guard = {"guard": self._guard}
        html = "text/html; charset=utf-8"
        routes = [
            (r"/plot/", _Page, {"body": self._plot_page, "content_type": html, **guard}),
            (r"/plot/ws", _Client, {"server": self, "stream": "plot"}),
            (r"/favicon\.ico", NoContent),
        ]
        if self.scene:
            js = {"body": self._js, "content_type": "application/javascript", **guard}
            routes += [
                (r"/", _Page, {"body": self._page, "content_type": html, **guard}),
                (r"/main\.min\.js", _Page, js),
                (r"/ws", _Client, {"server": self, "stream": "scene"}),
                (r"/panel/", _Page, {"body": self._panel_page, "content_type": html, **guard}),
                (r"/panel/main\.min\.js", _Page, js),  # the page links it next to itself
                (r"/panel/ws", _Client, {"server": self, "stream": "panel"}),
            ]
        app = tornado.web.Application(
            routes, log_function=lambda handler: None
        )  # no access log in the notebook's output
        self._http = tornado.httpserver.HTTPServer(app)
        self._http.add_sockets(sockets)
        ready.set()
        try:
            self._loop.run_forever()
        finally:
            self._loop.run_until_complete(self._loop.shutdown_asyncgens())
            self._loop.close()

    def _replay(self, client: _Client) -> None:
        self._clients.add(client)
        if client.scene:
            for data in self._commands.values():
                client.send_bytes(data)
            if self._layout is not None:
                client.send_bytes(self._layout)
            greeting = self.greeting() if self.greeting is not None else None
            if greeting is not None:
                client.send_bytes(greeting)
        if client.plot and self._plot_layout is not None:
            client.send_bytes(self._plot_layout)
        client.kick()

    def _next_for(self, client: _Client) -> bytes | None:
        """What ``client`` lacks: the newest frame and the plot rows it has not had, as
        one message (both in a bundle, for a panel's page), or None."""
        frame = self._next_frame(client) if client.scene else None
        rows = self._next_rows(client) if client.plot else None
        client.sending_frame = frame is not None
        if frame is None or rows is None:
            return frame if rows is None else rows
        return plot.pack_bundle([frame, rows])

    def _next_frame(self, client: _Client) -> bytes | None:
        if self._frame is None or client.frame_no == self._frame_no:
            return None
        client.frame_no = self._frame_no
        return self._frame

    def _next_rows(self, client: _Client) -> bytes | None:
        if self._plot_layout is None:
            return None
        reset = client.plot_epoch != self._plot_epoch
        # the rows' numbers run on by one, so what the page lacks is the newest few
        held = self._plot_rows
        k = len(held) if reset else min(len(held), self._plot_seq - client.plot_seq)
        if k == 0 and not reset:
            return None
        rows = [held[i][1] for i in range(len(held) - k, len(held))]
        client.plot_epoch, client.plot_seq = self._plot_epoch, self._plot_seq
        return plot.pack_rows(rows, self._plot_columns, reset=reset)

    def _store_and_send(self, items: list[tuple[tuple, bytes]]) -> None:
        for key, data in items:
            if key[0] == "delete":
                prefix = key[1].rstrip("/") + "/"
                self._commands = {
                    k: v
                    for k, v in self._commands.items()
                    if not (k[1] == key[1] or k[1].startswith(prefix))
                }
            else:
                self._commands[key] = data
            for client in list(self._clients):
                if client.scene:
                    client.send_bytes(data)

    def _set_layout(self, text: str) -> None:
        self._layout = text
        for client in list(self._clients):
            if client.scene:
                client.send_bytes(text)

    def _flush(self) -> None:
        with self._lock:
            self._woken = False
            frame_dirty, self._frame_dirty = self._frame_dirty, False
            rows, self._plot_pending = self._plot_pending, []
        if frame_dirty:
            self._frame_no += 1
        if rows:
            self._add_plot_rows(rows)
        for client in list(self._clients):  # after both: a panel's page gets them together
            if (frame_dirty and client.scene) or (rows and client.plot):
                client.kick()

    def _set_plot_layout(self, layout: _PlotLayout) -> None:
        self._plot_layout = layout.text
        self._plot_columns, self._plot_window = layout.n_columns, layout.window
        self._plot_rows.clear()
        self._plot_epoch += 1
        for client in list(self._clients):
            if client.plot:
                client.send_bytes(layout.text)  # _flush kicks them after

    def _add_plot_rows(self, rows: list) -> None:
        for row in rows:
            if isinstance(row, _PlotLayout):
                self._set_plot_layout(row)
                continue
            if row is None:  # clear
                self._plot_rows.clear()
                self._plot_epoch += 1
                continue
            if len(row) != self._plot_columns:
                continue  # from before a new layout
            self._plot_seq += 1
            self._plot_rows.append((self._plot_seq, row))
        if self._plot_rows:  # a fixed window of time behind the newest row (column 0)
            t_min = self._plot_rows[-1][1][0] - self._plot_window
            while self._plot_rows[0][1][0] < t_min or len(self._plot_rows) > plot.MAX_ROWS:
                self._plot_rows.popleft()

    async def _shutdown(self) -> None:
        self._http.stop()
        for client in list(self._clients):
            client.close()
        await self._http.close_all_connections()
        self._loop.stop()

    # -- any thread -----------------------------------------------------------------

    def send_commands(self, commands: Iterable[dict]) -> None:
        """Send lowered meshcat commands (``SetObject(...).lower()`` …) and keep them."""
        items = [(command_key(c), umsgpack.packb(c)) for c in commands]
        self._call(self._store_and_send, items)

    def set_layout(self, paths: Iterable[str], scene: dict | None = None) -> None:
        """Announce the moving nodes, in the order of the rows of each frame, and the
        scene's fixed parameters for config frames (see :func:`.page.layout_message`)."""
        self._call(self._set_layout, layout_message(paths, scene))

    def send_frame(self, frame: bytes) -> None:
        """Send a frame of transforms (see :func:`~origami_lab.viewer.page.pack_frame`).

        Cheap and non-blocking: only the newest frame not yet sent is kept, and a frame
        equal to the newest (a scene that did not move) is not sent again.
        """
        with self._lock:
            if frame == self._frame:
                return
            self._frame = frame
            self._frame_dirty = True
        self._wake()

    def set_plot(self, layout: dict) -> None:
        """Describe the live plot (see :func:`~origami_lab.viewer.plot.plot_layout`); clears it.

        It takes its place among the rows: a row given after it (from any thread) is drawn
        on it, one given before is not.
        """
        text = plot.layout_message(layout)
        new = _PlotLayout(text, len(layout["columns"]), float(layout["window_s"]))
        with self._lock:
            self._plot_pending.append(new)
        self._wake()

    def plot_rows(self, rows, *, clear: bool = False) -> None:
        """Add rows (k, n_columns) to the live plot, first column the time [s].

        Cheap and non-blocking, like :meth:`send_frame`; ``clear`` first empties the
        window (a new stream, a clock that went back).
        """
        rows = np.atleast_2d(np.asarray(rows, dtype="<f4"))
        with self._lock:
            if clear:
                self._plot_pending.append(None)
            self._plot_pending.extend(rows)
        self._wake()

    @contextlib.contextmanager
    def together(self):
        """A block whose frames and plot rows go out together, in one wake-up of the loop.

        A panel's tick sends a frame and a plot row: each wake-up of the server's thread
        costs a write to its pipe and a switch of threads, so the tick wakes it once, when
        the block ends. Frames and rows sent from other threads meanwhile wait for it too.
        """
        with self._lock:
            self._holding += 1
        try:
            yield self
        finally:
            with self._lock:
                self._holding -= 1
                due = self._held and self._holding == 0
                if due:
                    self._held = False
            if due:
                self._wake()

    def _wake(self) -> None:
        """Have the loop flush frames and rows: one wake-up for what comes before it runs
        (or in a :meth:`together` block)."""
        if self._closed:
            raise RuntimeError(f"the viewer server on port {self.port} is closed")
        with self._lock:
            if self._holding:
                self._held = True
                return
            if self._woken:
                return
            self._woken = True
        self._call(self._flush)

    @property
    def n_clients(self) -> int:
        """Browsers connected now (3D pages, plot pages and panel pages)."""
        return len(self._clients)

    def _call(self, fn, *args) -> None:
        if self._closed:
            raise RuntimeError(f"the viewer server on port {self.port} is closed")
        self._loop.call_soon_threadsafe(fn, *args)

    def close(self) -> None:
        """Stop the server and its thread (idempotent)."""
        if self._closed:
            return
        self._closed = True
        asyncio.run_coroutine_threadsafe(self._shutdown(), self._loop)
        self._thread.join(timeout=10)

    def __enter__(self) -> ViewerServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
