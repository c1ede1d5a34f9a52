"""A stand-in USB board for the Web Serial page: ``navigator.serial`` faked, its port a chip.

Headless Chromium has ``navigator.serial`` on a secure origin but cannot show the port
chooser, and this machine has no Uno. So the tests and ``benchmarks/webserial.py``
inject :meth:`FakeBoard.init_script` into the browser before any page script runs
(Playwright's ``add_init_script``). It replaces ``navigator.serial`` with a fake whose one
port connects, through a websocket on loopback, to :class:`FakeBoard`, which holds a
real pyserial port: by default ``sim://``, the kit's firmware on the simulated
ATmega328P. So the bridge page's code, the kernel's bridge and the firmware are real;
what the fake cannot show is Chrome's own USB stack and chooser, and a real board.

The fake port behaves as Chrome's does where the page depends on it:

- ``requestPort`` resolves with the port, or rejects with ``NotFoundError`` when the test
  sets ``window.__fakeSerial.chooser = "cancel"`` (the student closed the chooser);
- ``open`` rejects with ``NetworkError`` when another page holds the port (:attr:`busy`);
- ``setSignals({dataTerminalReady})``: DTR going high resets the chip, as the Uno's
  auto-reset capacitor does;
- :meth:`FakeBoard.unplug`: the readable stream errors with ``NetworkError`` ("The device
  has been lost") and ``navigator.serial`` fires ``disconnect``.

The board stays powered when the page goes away: the chip keeps running, so a test can
watch its watchdog stop the motors.
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections import deque

import serial
import tornado.httpserver
import tornado.netutil
import tornado.web
import tornado.websocket

LOOPBACK = "127.0.0.1"
UNO_R3 = {"usbVendorId": 0x2341, "usbProductId": 0x0043}


class _PortSocket(tornado.websocket.WebSocketHandler):
    def initialize(self, board: FakeBoard) -> None:
        self.board = board

    def check_origin(self, origin: str) -> bool:
        return True  # a test fixture on loopback

    def open(self) -> None:
        self.set_nodelay(True)
        self.board._page_opened(self, int(self.get_query_argument("baud", "0")))

    def on_message(self, message) -> None:
        if isinstance(message, bytes):
            self.board._to_chip(message)
        else:
            self.board._signals(json.loads(message).get("signals", {}))

    def on_close(self) -> None:
        self.board._page_closed(self)


class FakeBoard:
    """The far end of the fake ``navigator.serial`` port: a websocket relay to a serial URL.

    Parameters
    ----------
    url : str
        What the board is: default the firmware on the simulated chip.
    baudrate : int
        The board's firmware speed [bit/s] (for ``sim://``, which build runs).
    info : dict
        The USB ids the fake port reports (``getInfo()``).
    granted : bool
        The browser remembers the port from before (``getPorts()`` lists it).

    Attributes
    ----------
    ser : serial.SerialBase
        The board's port (for ``sim://``: ``ser.harness`` has the pins, ``ser.plant`` the truth).
    resets : int
        DTR pulses that reset the chip.
    busy : bool
        Pretend another program holds the port: ``open`` fails with ``NetworkError``.
    sent : deque of (float, list of int)
        Wall time [s] each chunk was sent to the page, with the SAMPLE seqs it held (when
        ``track_seqs``), for latency figures.
    """

    def __init__(self, url: str = "sim://?seed=1", *, baudrate: int = 115200,
                 info: dict | None = None, granted: bool = False,
                 track_seqs: bool = False) -> None:  # fmt: skip
        import origami_lab.rig  # noqa: F401  (registers sim:// and mock://)

        self.info = dict(UNO_R3 if info is None else info)
        self.granted = granted
        self.baudrate = baudrate
        self.busy = False
        self.resets = 0
        self.sent: deque = deque(maxlen=500_000)
        self._track = track_seqs
        self._decoder = None
        if track_seqs:
            from origami_lab.rig import wire

            self._decoder = wire.Decoder()
        self.ser = serial.serial_for_url(url, baudrate=baudrate, timeout=0.005)
        self._page: _PortSocket | None = None
        self._dtr = False
        self._stop = threading.Event()
        self._lock = threading.Lock()
        sockets = tornado.netutil.bind_sockets(0, address=LOOPBACK)
        self.port = sockets[0].getsockname()[1]
        self._loop = asyncio.new_event_loop()
        ready = threading.Event()
        threading.Thread(target=self._run, args=(sockets, ready), daemon=True,
                         name="fake usb board").start()  # fmt: skip
        ready.wait(10)
        self._pump = threading.Thread(target=self._from_chip, daemon=True, name="fake usb pump")
        self._pump.start()

    def init_script(self) -> str:
        """The JavaScript to inject before the page's scripts (Playwright ``add_init_script``)."""
        from importlib import resources

        js = resources.files("origami_lab.rig").joinpath("webserial_fake.js").read_text("utf-8")
        return (
            js.replace("__RELAY__", f"ws://{LOOPBACK}:{self.port}/port")
            .replace("__INFO__", json.dumps(self.info))
            .replace("__GRANTED__", json.dumps(bool(self.granted)))
        )

    def _run(self, sockets, ready) -> None:
        asyncio.set_event_loop(self._loop)
        app = tornado.web.Application([(r"/port", _PortSocket, {"board": self})])
        server = tornado.httpserver.HTTPServer(app)
        server.add_sockets(sockets)
        ready.set()
        self._loop.run_forever()

    # -- relay ----------------------------------------------------------------------

    def _page_opened(self, sock: _PortSocket, baud: int) -> None:
        if self.busy or self._page is not None:
            sock.write_message(json.dumps({"error": "busy"}))
            return
        with self._lock:
            self._page = sock
            self._dtr = False
        self.ser.reset_input_buffer()  # what the chip said while nobody listened is lost
        sock.write_message(json.dumps({"ok": True, "baud": baud}))

    def _page_closed(self, sock: _PortSocket) -> None:
        with self._lock:
            if self._page is sock:
                self._page = None

    def _to_chip(self, data: bytes) -> None:
        try:
            self.ser.write(data)
        except serial.SerialException:
            pass

    def _signals(self, sig: dict) -> None:
        dtr = sig.get("dataTerminalReady")
        if dtr is None:
            return
        rising = bool(dtr) and not self._dtr
        self._dtr = bool(dtr)
        if rising:  # the auto-reset capacitor turns DTR's edge into a reset pulse
            self.resets += 1
            self.reset_chip()

    def reset_chip(self) -> None:
        """An external reset of the chip (what the Uno's DTR edge does)."""
        harness = getattr(self.ser, "harness", None)
        if harness is not None:
            harness.reset()
        else:  # another kind of port: let pyserial drive the line
            self.ser.dtr = False
            self.ser.dtr = True

    def _from_chip(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.ser.read(max(1, min(self.ser.in_waiting, 4096)))
            except (serial.SerialException, OSError, TypeError, AttributeError):
                if self._stop.is_set():
                    return
                time.sleep(0.01)
                continue
            page = self._page
            if not data or page is None:
                continue
            if self._decoder is not None:
                seqs = [int(x) for x in self._decoder.feed(data).samples["seq"]]
                self.sent.append((time.time(), seqs))
            self._loop.call_soon_threadsafe(self._send, page, data)

    @staticmethod
    def _send(page: _PortSocket, data: bytes) -> None:
        try:
            page.write_message(data, binary=True).add_done_callback(lambda f: f.exception())
        except tornado.websocket.WebSocketClosedError:
            pass

    def unplug(self) -> None:
        """Pull the USB cable: the page's port errors and ``disconnect`` fires."""
        page = self._page
        with self._lock:
            self._page = None
        if page is not None:
            self._loop.call_soon_threadsafe(page.write_message, json.dumps({"unplug": True}))

    @property
    def page_connected(self) -> bool:
        """A page has the port open now."""
        return self._page is not None

    def close(self) -> None:
        """Power the board off and stop the relay."""
        self._stop.set()
        self._pump.join(timeout=2)
        try:
            self.ser.close()
        finally:
            self._loop.call_soon_threadsafe(self._loop.stop)

    def __enter__(self) -> FakeBoard:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
