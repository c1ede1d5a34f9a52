"""``webserial://`` -- the Uno on the student's laptop, reached through the notebook page.

On a JupyterHub or Binder the kernel runs in a data centre and the Arduino is plugged
into the student's laptop. Chrome, Edge and Opera give a web page the laptop's USB serial
ports (the Web Serial API), so the page relays the board's bytes to the kernel::

    from origami_lab import rig
    rig.webserial.connect()          # a cell: shows the "Connect USB board" button; click it
    with rig.open_rig("webserial://?baud=115200") as r:   # the same Rig as for mock://
        r.start_stream(100)
        samples = r.read_for(5.0)

How the bytes travel::

    Uno ─USB─ Chrome: the bridge page (Web Serial) ─websocket─ jupyter-server-proxy
        ─ this kernel's :class:`Bridge` (its own thread, 127.0.0.1) ─ the pyserial port ─ Rig

The :class:`Bridge` is a small tornado server on loopback, in a thread of its own, like
the 3D viewer's: it serves the page and its websocket. So the bytes keep flowing while a
cell blocks (``r.read_for(30)``, a closed loop): nothing waits for the kernel's main
thread. On a hub or Binder the page is loaded through jupyter-server-proxy
(``<prefix>proxy/<port>/``), whose requests Jupyter authenticates; locally it is
``http://127.0.0.1:<port>/``. Either way the page and its websocket must present the
bridge's secret token, which only the notebook's IFrame URL carries, and the websocket's
Origin must be the page's own or loopback.

The page does what Web Serial requires: it asks for the port on a click (a user gesture),
offering only the Uno's USB ids (:data:`USB_FILTERS`: the genuine boards and the CH340
clones; a tick box offers every adapter), opens it at the baud the kernel asks for, pulses
DTR/RTS with ``setSignals`` (the Uno's auto-reset, as the IDE does), and relays bytes
both ways. A port chosen once is remembered by the browser: after a reload the page takes
it again without a click.

What goes wrong, and what the student is told (each in its own words): a browser without
Web Serial (Firefox, Safari), a page that is not a secure context (http to a host other
than localhost), a chooser closed without a port, a port that another tab or program
holds, a board unplugged mid-stream and a tab closed or reloaded. The last two end the
port: the driver raises :class:`~origami_lab.rig.RigDisconnected` within a second, the
samples already buffered stay readable, and with no host renewing its commands the
board's 500 ms watchdog stops the motors.

Buffers are bounded on both sides: the kernel keeps at most ``rx_limit`` unread bytes
(the oldest are dropped and counted), the page forwards nothing while its websocket
holds more than 1 MiB unsent (counted), and a write waits while more than ``tx_limit``
bytes are on their way to the board.

URL options: ``baud=N`` (default: the baud rate the port is opened with; the firmware
talks at 115,200 or 1,000,000), ``wait=S`` (how long to wait for the page to hold a
board, default 0: fail at once with what to do), ``bridge=PORT`` (which bridge, when a
kernel runs several; default the first).

What the kit's tests cannot show: they replace ``navigator.serial`` with a fake whose
port is the simulated chip, so the page code, the websocket, the proxy, the kernel and
the firmware are real, but Chrome's own USB stack, its port chooser and a real Uno are
not; see environment.md.
"""

from __future__ import annotations

import asyncio
import json
import threading
import urllib.parse
from importlib import resources

import tornado.httpserver
import tornado.netutil
import tornado.web
import tornado.websocket
from serial.serialutil import PortNotOpenError, SerialException, SerialTimeoutException

from origami_lab import loopback
from origami_lab.rig.virtual import VirtualLine

LOOPBACK = "127.0.0.1"

USB_FILTERS = (
    {"usbVendorId": 0x2341},  # Arduino (the genuine Uno R3 and R4)
    {"usbVendorId": 0x2A03},  # Arduino.org boards
    {"usbVendorId": 0x1A86, "usbProductId": 0x7523},  # WCH CH340: most Uno clones
    {"usbVendorId": 0x1A86, "usbProductId": 0x55D4},  # WCH CH9102 (newer clones)
)
"""The USB ids the port chooser offers by default (the page's tick box lifts them)."""

MAX_WAIT_S = 600.0
"""The longest ``wait=`` a webserial:// URL may ask for the student's click [s]."""

PAGE_TX_LIMIT = 1 << 20
"""The page stops forwarding (and counts the bytes it drops) above this many unsent [B]."""


class WebSerialError(SerialException):
    """The browser side of ``webserial://`` cannot give the kernel a port (the message says why)."""


# ----------------------------------------------------------------------------- the bridge


class _PageSocket(tornado.websocket.WebSocketHandler):
    def initialize(self, bridge: Bridge) -> None:
        self.bridge = bridge

    def prepare(self):
        if self.request.headers.get("Origin") is None:  # every browser page sends one
            self.set_status(403)
            self.finish("not a browser page: no Origin\n")
            return
        loopback.refuse_unless_allowed(self, self.bridge.guard, need_key=True)

    def check_origin(self, origin: str) -> bool:
        return True  # prepare() checked Host, Origin and the key

    def open(self) -> None:
        self.set_nodelay(True)
        self.bridge._page_opened(self)

    def on_message(self, message) -> None:
        if isinstance(message, bytes):
            self.bridge._rx_bytes(self, message)
        else:
            try:
                msg = json.loads(message)
            except ValueError:
                return
            if isinstance(msg, dict):
                self.bridge._control(self, msg)

    def on_close(self) -> None:
        self.bridge._page_closed(self)


class _Html(tornado.web.RequestHandler):
    def initialize(self, body: bytes, bridge: Bridge) -> None:
        self.body = body
        self.bridge = bridge

    def prepare(self):
        # The page too needs the key (it is in the notebook's IFrame URL, not in the page),
        # so a page elsewhere learns nothing by fetching it.
        loopback.refuse_unless_allowed(self, self.bridge.guard, need_key=True)

    def get(self) -> None:
        self.set_header("Content-Type", "text/html; charset=utf-8")
        self.set_header("Cache-Control", "no-store")
        self.write(self.body)


def _retrieve(future) -> None:
    future.exception()  # a page gone mid-write is handled by on_close; no log noise


class Bridge:
    """The kernel's end of ``webserial://``: a page server and websocket on 127.0.0.1.

    Parameters
    ----------
    port : int
        TCP port on 127.0.0.1 (0 picks a free one, see :attr:`port`).
    rx_limit : int
        Unread bytes kept from the board [B]; beyond it the oldest are dropped (counted
        in ``stats["rx_dropped"]``).
    tx_limit : int
        Bytes on their way to the board [B] above which a write waits.
    base_url : str, optional
        Where the browser finds the page, ``{port}`` standing for the port (see
        :func:`origami_lab.viewer.live.display_url`; default: the hub's proxy, or
        loopback).

    Attributes
    ----------
    token : str
        The secret in the page's URL (the widget's IFrame has it; a page elsewhere, even
        one that rebinds its DNS name to 127.0.0.1, cannot learn it), which the page and
        its websocket must present.
    url : str
        The page on loopback, token included.
    page : dict
        What the connected page reported: ``secure`` (a secure context), ``serial``
        (Web Serial present), ``user_agent``; empty before a page connects.
    port_info : dict or None
        The USB ids of the board the page holds (``usbVendorId``, ``usbProductId``).
    problem : dict or None
        The last thing that went wrong on the page: ``kind`` (``unsupported``,
        ``insecure``, ``policy``, ``cancelled``, ``busy``, ``lost``, ``closed``, …) and
        ``message``, in words for the student.
    """

    def __init__(self, port: int = 0, *, rx_limit: int = 1 << 20, tx_limit: int = 1 << 16,
                 base_url: str | None = None) -> None:  # fmt: skip
        self.token = loopback.new_secret()
        self.rx_limit = int(rx_limit)
        self.tx_limit = int(tx_limit)
        self.base_url = base_url
        self.page: dict = {}
        self.port_info: dict | None = None
        self.problem: dict | None = None
        self._cond = threading.Condition()
        self._socket: _PageSocket | None = None
        self._rx = bytearray()
        self._session = 0  # counts port openings; a Serial only reads its own session
        self._state = "closed"  # closed | opening | open | lost
        self._reply: dict | None = None
        self._lost_why = ""
        self._tx_pending = 0
        self._stats = {"rx_bytes": 0, "tx_bytes": 0, "rx_dropped": 0, "page_dropped": 0,
                       "pages": 0, "line_errors": 0}  # fmt: skip
        self._closed = False
        sockets = tornado.netutil.bind_sockets(int(port), address=LOOPBACK)
        self.port = sockets[0].getsockname()[1]
        self.guard = loopback.LoopbackGuard(self.port, self.token)
        self.url = f"http://{LOOPBACK}:{self.port}/?{loopback.KEY_PARAMETER}={self.token}"
        self._loop = asyncio.new_event_loop()
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(sockets, ready), name=f"origami-webserial-{self.port}",
            daemon=True,
        )  # fmt: skip
        self._thread.start()
        if not ready.wait(timeout=10.0):
            raise RuntimeError(f"the Web Serial bridge on {self.url} did not start within 10 s")
        _BRIDGES[self.port] = self

    # -- event-loop side ------------------------------------------------------------

    def _run(self, sockets, ready: threading.Event) -> None:
        asyncio.set_event_loop(self._loop)
        app = tornado.web.Application(
            [
                (r"/", _Html, {"body": page_html(), "bridge": self}),
                (r"/ws", _PageSocket, {"bridge": self}),
                (r"/favicon\.ico", loopback.NoContent),
            ],
            log_function=lambda handler: None,
            websocket_max_message_size=1 << 20,
        )  # fmt: skip
        self._http = tornado.httpserver.HTTPServer(app)
        self._http.add_sockets(sockets)
        ready.set()
        try:
            self._loop.run_forever()
        finally:
            self._loop.run_until_complete(self._loop.shutdown_asyncgens())
            self._loop.close()

    def _page_opened(self, sock: _PageSocket) -> None:
        with self._cond:
            old, self._socket = self._socket, sock
            self._stats["pages"] += 1
            self.page, self.port_info = {}, None
            if old is not None:
                why = "the bridge page was opened again (a reload or a second view)"
                self._lose_locked("replaced", f"{why}: the newest page holds the board now")
            self._cond.notify_all()
        if old is not None:
            old.write_message(json.dumps({"op": "replaced"}))
            old.close()

    def _page_closed(self, sock: _PageSocket) -> None:
        with self._cond:
            if sock is not self._socket:
                return
            self._socket = None
            self.port_info = None
            self._lose_locked("closed", "the browser tab with the board was closed or reloaded")
            self._cond.notify_all()

    def _lose_locked(self, kind: str, message: str) -> None:
        if self._state in ("open", "opening"):
            self._state = "lost"
            self._lost_why = message  # kept for the open session, whatever the page does next
        self.problem = {"kind": kind, "message": message}
        self._reply = {"op": "error", "kind": kind, "message": message}

    def _rx_bytes(self, sock: _PageSocket, data: bytes) -> None:
        with self._cond:
            if sock is not self._socket or self._state != "open":
                return
            self._stats["rx_bytes"] += len(data)
            self._rx += data
            over = len(self._rx) - self.rx_limit
            if over > 0:
                del self._rx[:over]
                self._stats["rx_dropped"] += over
            self._cond.notify_all()

    def _control(self, sock: _PageSocket, msg: dict) -> None:
        op = msg.get("op")
        with self._cond:
            if sock is not self._socket:
                return
            if op == "hello":
                self.page = {k: msg.get(k) for k in ("secure", "serial", "user_agent", "origin")}
                if msg.get("problem"):
                    self.problem = dict(msg["problem"])
            elif op == "port":
                self.port_info = dict(msg.get("info") or {})
                self.problem = None
            elif op in ("problem", "cancelled"):
                self.problem = {"kind": msg.get("kind", op), "message": str(msg.get("message"))}
            elif op in ("opened", "error"):
                if self._state == "opening":  # the answer to this opening, not a stale one
                    self._reply = msg
                if op == "error":
                    self.problem = {"kind": msg.get("kind"), "message": str(msg.get("message"))}
            elif op == "lost":
                self.port_info = None if msg.get("kind") == "unplugged" else self.port_info
                self._lose_locked(str(msg.get("kind", "lost")), str(msg.get("message")))
            elif op == "dropped":
                self._stats["page_dropped"] = int(msg.get("bytes", 0))
            elif op == "line-error":
                self._stats["line_errors"] += 1
            self._cond.notify_all()

    def _send_control(self, msg: dict) -> None:
        sock = self._socket
        if sock is not None:
            try:
                sock.write_message(json.dumps(msg)).add_done_callback(_retrieve)
            except tornado.websocket.WebSocketClosedError:
                pass

    def _send_data(self, data: bytes) -> None:
        sock = self._socket
        if sock is None:
            self._tx_done(len(data))
            return
        try:
            future = sock.write_message(data, binary=True)
        except tornado.websocket.WebSocketClosedError:
            self._tx_done(len(data))
            return
        future.add_done_callback(lambda f: (f.exception(), self._tx_done(len(data))))

    def _tx_done(self, n: int) -> None:
        with self._cond:
            self._tx_pending -= n
            self._cond.notify_all()

    # -- any thread -----------------------------------------------------------------

    def _call(self, fn, *args) -> None:
        if self._closed:
            raise WebSerialError(f"the Web Serial bridge on port {self.port} is closed")
        self._loop.call_soon_threadsafe(fn, *args)

    @property
    def display_url(self) -> str:
        """The URL the notebook's IFrame loads (proxy-aware, as the viewer's)."""
        from origami_lab.viewer.live import display_url

        return display_url(self.port, self.base_url) + f"?{loopback.KEY_PARAMETER}={self.token}"

    def frame_html(self, height: int = 90) -> str:
        """The ``<iframe>`` of the bridge page (``allow="serial"``: Web Serial in a frame)."""
        import html

        src = html.escape(self.display_url, quote=True)
        return (f'<iframe src="{src}" allow="serial" width="100%" height="{int(height)}" '
                'style="border:1px solid #ccc;border-radius:4px" '
                'title="USB board (Web Serial)"></iframe>')  # fmt: skip

    def show(self, height: int = 90):
        """The bridge page as a notebook output (``display(bridge.show())``).

        A plain HTML output, not a widget: JupyterLab draws it at once, even while the
        next cell keeps the kernel busy (``open_rig("webserial://?wait=60")`` after Run
        All), whereas a widget waits for the kernel to answer before it is drawn.
        """
        from IPython.display import IFrame

        extras = ['allow="serial"', 'title="USB board (Web Serial)"',
                  'style="border:1px solid #ccc;border-radius:4px"']  # fmt: skip
        return IFrame(self.display_url, width="100%", height=int(height), extras=extras)

    def widget(self, height: int = 90):
        """The bridge page in an ipywidgets HTML, for a panel of widgets (``LabPanel``)."""
        import ipywidgets

        return ipywidgets.HTML(self.frame_html(height), layout=ipywidgets.Layout(width="100%"))

    @property
    def connected(self) -> bool:
        """A page is connected to the bridge now."""
        return self._socket is not None

    @property
    def has_board(self) -> bool:
        """The connected page holds a board's port (chosen or remembered)."""
        return self._socket is not None and self.port_info is not None

    @property
    def stats(self) -> dict[str, int]:
        """Bytes relayed each way, bytes dropped on either side, pages seen, line errors."""
        with self._cond:
            return dict(self._stats)

    def explain(self) -> str:
        """In words: why no board is available now, and what to do."""
        if self._socket is None:
            if self.problem and self.problem["kind"] in ("closed", "replaced"):
                return f"{self.problem['message']}; run rig.webserial.connect() again"
            return ("no browser page holds a USB board: run `rig.webserial.connect()` in a "
                    "cell (or choose 'webserial:// (USB board in this browser)' in the "
                    "panel) and click Connect USB board, in Chrome, Edge or Opera")  # fmt: skip
        if self.problem and self.port_info is None:
            return self.problem["message"]
        return "the page holds no board yet: click Connect USB board and pick the Uno"

    def wait_for_board(self, timeout: float = 0.0) -> None:
        """Wait up to ``timeout`` [s] until the page holds a board; else raise, saying why.

        Raises
        ------
        WebSerialError
        """
        with self._cond:
            if not self._cond.wait_for(lambda: self.has_board, max(0.0, timeout)):
                raise WebSerialError(self.explain())

    def open_port(self, baud: int, timeout: float = 10.0) -> int:
        """Ask the page to open the board at ``baud`` [bit/s]; returns the session number.

        Raises
        ------
        WebSerialError
            The page reports why it cannot (the port is held elsewhere, …) or does not answer.
        """
        self.wait_for_board(0.0)
        with self._cond:
            if self._state in ("open", "opening"):
                raise WebSerialError(
                    "the board is already open in this kernel (another Rig, or a flash under "
                    "way): close that one first (r.close())"
                )
            self._reply = None
            self._state = "opening"
            self._rx.clear()
            self._call(self._send_control, {"op": "open", "baud": int(baud)})
            if not self._cond.wait_for(lambda: self._reply is not None, timeout):
                self._state = "closed"
                raise WebSerialError(f"the page did not open the board within {timeout:g} s")
            reply = self._reply
            if reply.get("op") != "opened":
                self._state = "closed"
                raise WebSerialError(str(reply.get("message") or reply))
            self._state = "open"
            self._session += 1
            return self._session

    def close_port(self, session: int) -> None:
        """Ask the page to close the board (if ``session`` is still the open one)."""
        with self._cond:
            if session != self._session or self._state not in ("open", "lost"):
                return
            was_open = self._state == "open"
            self._state = "closed"
            self._rx.clear()
        if was_open and not self._closed:
            self._call(self._send_control, {"op": "close"})

    def _alive(self, session: int) -> None:
        if session != self._session:
            raise SerialException("this webserial:// port was closed: the bridge opened another")
        if self._state == "lost":
            raise SerialException(self._lost_why)
        if self._state != "open":
            raise PortNotOpenError()

    def read(self, session: int, size: int, timeout: float | None) -> bytes:
        """Up to ``size`` bytes received, waiting up to ``timeout`` [s] (None: for ever)."""
        with self._cond:

            def ready():
                return len(self._rx) >= size or self._state != "open" or session != self._session

            self._cond.wait_for(ready, timeout)
            if not self._rx:
                self._alive(session)
            out = bytes(self._rx[:size])
            del self._rx[:size]
            return out

    def in_waiting(self, session: int) -> int:
        with self._cond:
            if not self._rx:
                self._alive(session)
            return len(self._rx)

    def write(self, session: int, data: bytes, timeout: float | None) -> int:
        """Send ``data`` to the board; waits while more than ``tx_limit`` bytes are in flight."""
        with self._cond:
            self._alive(session)
            if not self._cond.wait_for(lambda: self._tx_pending < self.tx_limit, timeout):
                raise SerialTimeoutException("Write timeout: the browser page is not taking bytes")
            self._alive(session)
            self._tx_pending += len(data)
            self._stats["tx_bytes"] += len(data)
        self._call(self._send_data, bytes(data))
        return len(data)

    def set_signals(self, session: int, **signals: bool) -> None:
        """Drive the port's control lines (``dtr``, ``rts``) through the page's ``setSignals``."""
        with self._cond:
            if session != self._session or self._state != "open":
                return
        lines = {k: bool(v) for k, v in signals.items()}
        self._call(self._send_control, {"op": "signals", **lines})

    def clear_input(self, session: int) -> None:
        with self._cond:
            if session == self._session:
                self._rx.clear()

    def close(self) -> None:
        """Stop the bridge (the page is told the kernel's side is gone)."""
        if self._closed:
            return
        self._closed = True

        async def shutdown():
            self._http.stop()
            if self._socket is not None:
                self._socket.close()
            await self._http.close_all_connections()
            self._loop.stop()

        asyncio.run_coroutine_threadsafe(shutdown(), self._loop)
        self._thread.join(timeout=10)
        with self._cond:
            self._socket = None
            self._lose_locked("closed", "the Web Serial bridge was closed")
            self._cond.notify_all()
        _BRIDGES.pop(self.port, None)

    def __enter__(self) -> Bridge:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        page = "yes" if self.connected else "no"
        return f"<webserial Bridge port {self.port} page={page} board={self.port_info}>"


def page_html() -> bytes:
    """The bridge page with its USB filters filled in (it takes the token from its own URL)."""
    text = resources.files("origami_lab.rig").joinpath("webserial_page.html").read_text("utf-8")
    return (
        text.replace("__FILTERS__", json.dumps(list(USB_FILTERS)), 1)
        .replace("__PAGE_TX_LIMIT__", str(PAGE_TX_LIMIT), 1)
        .encode("utf-8")
    )


# The bridges of this kernel, by port: a webserial:// URL names no port, so it must find
# the one whose page the student clicked (the one piece of state besides pyserial's list).
_BRIDGES: dict[int, Bridge] = {}


def bridge(port: int | None = None, *, create: bool = True, **kwargs) -> Bridge:
    """This kernel's bridge on ``port`` (default: the first), started if there is none."""
    if port is not None and port in _BRIDGES:
        return _BRIDGES[port]
    if port is None and _BRIDGES:
        return next(iter(_BRIDGES.values()))
    if not create:
        if _BRIDGES:
            raise WebSerialError(
                f"no Web Serial bridge on port {port} in this kernel; its bridges are on "
                f"{', '.join(map(str, _BRIDGES))} (or leave out bridge=)"
            )
        where = (
            ""
            if _in_kernel()
            else (
                " -- webserial:// works from a notebook, whose page reaches the board: a "
                "command in a shell has no page (use flash.flash_firmware('webserial://', "
                "via='builtin') in a cell)"
            )
        )
        raise WebSerialError(
            "no Web Serial bridge in this kernel: run `rig.webserial.connect()` in a cell "
            f"and click Connect USB board (Chrome, Edge or Opera){where}"
        )
    return Bridge(port or 0, **kwargs)


def _in_kernel() -> bool:
    """This process is a Jupyter kernel (a page may hold a board for it)."""
    import sys

    shell = sys.modules.get("IPython")
    return shell is not None and getattr(shell.get_ipython(), "kernel", None) is not None


def connect(height: int = 90, **kwargs) -> Bridge:
    """Show the **Connect USB board** button in a notebook; returns the bridge.

    Click it, pick the Uno in the browser's chooser; then ``open_rig("webserial://")``.
    ``kwargs`` go to :class:`Bridge` the first time (``base_url``, …).
    """
    b = bridge(**kwargs)
    try:
        from IPython.display import display

        display(b.show(height))
    except ImportError:  # pragma: no cover - not in a notebook
        pass
    return b


# ----------------------------------------------------------------------------- pyserial


def _parse(url: str) -> dict:
    parts = urllib.parse.urlsplit(url)
    if parts.scheme != "webserial":
        raise SerialException(f"expected a webserial://?... URL, got {url!r}")
    if parts.netloc or parts.path.strip("/"):
        raise SerialException(f"{url}: options go after '?', as in webserial://?baud=115200")
    opts: dict = {"baud": None, "wait": 0.0, "bridge": None}
    for key, values in urllib.parse.parse_qs(parts.query, keep_blank_values=True).items():
        if key not in opts:
            raise SerialException(f"{url}: unknown option {key!r}, expected one of {list(opts)}")
        v = values[-1]
        try:
            opts[key] = float(v) if key == "wait" else int(v)
            if not 0 <= opts[key] <= (MAX_WAIT_S if key == "wait" else 1 << 24):
                raise ValueError
            if key == "baud" and opts[key] == 0:
                raise ValueError
        except ValueError:
            raise SerialException(
                f"{url}: option {key}={v!r} is not valid (a positive number"
                + (f" of at most {MAX_WAIT_S:g} s)" if key == "wait" else ")")
            ) from None
    return opts


class Serial(VirtualLine):
    """A serial port whose far end is the board on the student's laptop (module docstring).

    Its modem lines read "ready"; DTR and RTS go to the board through ``setSignals``.
    """

    gather_s = 0.005
    """The driver's wait after each chunk [s] (see :data:`~origami_lab.rig.driver.GATHER_S`):
    short, since the page already sends what the board sent in one message per read
    (``benchmarks/webserial.py``: 30 ms put the median latency above its 20 ms goal)."""

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        o = _parse(self._port)
        if o["baud"] is not None:
            self._baudrate = o["baud"]
        try:
            self._bridge = bridge(o["bridge"], create=False)
            self._bridge.wait_for_board(o["wait"])
            self._session = self._bridge.open_port(self._baudrate)
        except WebSerialError as e:
            raise SerialException(f"{self._port}: {e}") from None
        self.is_open = True

    def close(self) -> None:
        if self.is_open:
            self._bridge.close_port(self._session)
        self.is_open = False

    def _update_dtr_state(self) -> None:
        if self.is_open:
            self._bridge.set_signals(self._session, dtr=self._dtr_state)

    def _update_rts_state(self) -> None:
        if self.is_open:
            self._bridge.set_signals(self._session, rts=self._rts_state)

    def _update_break_state(self) -> None:
        raise SerialException("webserial:// cannot send a break")

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        return self._bridge.in_waiting(self._session)

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        return self._bridge.read(self._session, size, self._timeout)

    def write(self, data) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        return self._bridge.write(self._session, bytes(data), self._write_timeout)

    def flush(self) -> None:
        pass

    def reset_input_buffer(self) -> None:
        if self.is_open:
            self._bridge.clear_input(self._session)

    def reset_output_buffer(self) -> None:
        pass


__all__ = ["USB_FILTERS", "Bridge", "Serial", "WebSerialError", "bridge", "connect"]
