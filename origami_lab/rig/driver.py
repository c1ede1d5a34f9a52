"""The host driver: one :class:`Rig` for the mock, a recording, or the Arduino.

::

    from origami_lab import rig

    with rig.open_rig("mock://?seed=1&speed=max") as r:   # or "/dev/ttyACM0", "COM3"
        r.start_stream(100)
        r.set_motors([0.5, 0.0, 0.0])
        s = r.read()            # structured array: t [s], counts (3), motors (3), seq, flags
        print(r.stats)

The driver only ever talks bytes through :func:`serial.serial_for_url`, so the mock and
a replay exercise the same decoding as the board. A background thread reads the port
into a bounded buffer; when the buffer is full the oldest samples are dropped (counted in
``stats["overruns"]``). Behind ``mock://?speed=max``, whose simulated time only advances
as the host reads, the reader reads only while someone waits for data
(:meth:`Rig.read` with a timeout, :meth:`Rig.read_for`, :meth:`Rig.ping`), so the
simulation stands still between the host's calls and commands land where they were
given. Behind a port that may be read by its caller (``mock://`` in real time or slower,
see :data:`PULLED_LOOK_S`), :meth:`Rig.read` reads the port itself, in its caller's thread;
the reader then only wakes for what is due when nobody reads (a keepalive, a hold's stop,
a recording's flush) and takes over the reading when nobody has read for
:data:`PULLED_LOOK_S`.
"""

from __future__ import annotations

import math
import numbers
import threading
import time
from collections import deque
from typing import Any

import numpy as np
import serial
import serial.tools.list_ports

from origami_lab import bridge
from origami_lab.rig import readout, urls, wire
from origami_lab.rig.wire import SAMPLE_DTYPE, TimeUnwrapper, samples_from_wire

__all__ = [
    "SAMPLE_DTYPE", "Rig", "RigDisconnected", "RigError", "RigProtocolError", "RigTimeout",
    "TimeUnwrapper", "list_ports", "open_rig", "samples_from_wire",
]  # fmt: skip

# SAMPLE_DTYPE: what :meth:`Rig.read` returns on a 3-channel board; a board's own is
# :attr:`Rig.sample_dtype`, built from its HELLO (``wire.sample_dtype(n_channels)``).

HOLD_S = 0.5
"""How long a motor command lasts unless the code that gave it renews it [s] (the
default ``hold`` of :meth:`Rig.set_motors`): a loop that raises stops the motors
within this time, though the kernel lives on."""

MAX_HOLD_S = 10.0
"""The longest hold a command may ask [s]: one number must not switch off the lapse."""

KEEPALIVE_S = 0.2
"""Until its hold runs out, the driver repeats a non-zero motor command this often [s],
so that the board's 500 ms watchdog only bites when the host is gone."""

LOOK_S = 0.1
"""A reader that looks at least every 50 ms (the port's read timeout) stops a command
once less than this is left of its hold [s], so the stop lands within the hold."""

GATHER_S = 0.045
"""While a stream runs, the reader waits this long [s] after each chunk it took before it
looks again, so that one look decodes every frame that arrived meanwhile (at 50 Hz, two
or three) instead of waking for each frame, and twice per frame (its first byte, then the
rest). Samples reach :meth:`Rig.read` at most this much later: under the 50 ms of a
panel's update (20 per second), which then finds one look's frames, not one and a half
(each look costs a decode, and a simulated port's step). A :meth:`Rig.ping` wakes the
reader at once. The reader still looks within the port's 50 ms read timeout, so more
often than :data:`LOOK_S`. A port class
may set its own ``gather_s`` (``webserial://``: bytes that crossed the browser and the
network should not wait again)."""

IDLE_LOOK_S = 0.2
"""With no stream asked and no motor command to tend, the reader waits this long [s]
between looks that found nothing (a board sends nothing unasked but a HELLO after a
reset, or an ERROR): an idle rig costs next to nothing. Any command sent wakes it."""

PULLED_LOOK_S = 0.5
"""Behind a port its caller may read (a ``pull_by_caller`` port: ``mock://`` at ``speed``
≤ 1), each :meth:`Rig.read` reads what the port has, decodes it and tends the motors in
the caller's thread, as a paced port's caller does. While someone reads so, the reader
thread sleeps until the first thing the reads would no longer do for it falls due: a
keepalive (:data:`KEEPALIVE_S` after the last command sent), a hold's stop, a
recording's flush (``flush_s``), or this long [s] after the last read, when it takes
over the reading again (a lost port, a board's reset HELLO, the samples of a student who
only sleeps). So a panel reading 20 times a second wakes one thread per update, not two.
Someone waiting for data (:meth:`Rig.read` with a timeout, :meth:`Rig.read_for`,
:meth:`Rig.ping`) has the reader read for them as on any port.

Only ports that declare it are read so: behind a simulated chip (``sim://``) or a board,
board time may run faster than the wall clock the reader's sleep is planned in (a
simulated chip runs as fast as its host lets it), and a USB port's driver may block a read
that the caller's thread must not wait for."""

PULL_GRACE_S = 0.05
"""A reader backed off for a caller's reads (:data:`PULLED_LOOK_S`) leaves each duty this
much longer [s] to the caller's next read, as late as a reader that looks every 50 ms
(the port's read timeout) may do it: a keepalive goes out within 0.25 s of the last
command (the watchdog bites at 0.5 s), a hold's stop at least ``LOOK_S - PULL_GRACE_S``
before the hold ends."""

_MIN_LOOK_S = 0.005
"""A reader backed off for a caller's reads (:data:`PULLED_LOOK_S`) looks no more often
than this [s], whatever falls due (a duty its look could not settle is looked at again)."""

_PACED_STEP_S = 0.05
"""Board time one read of a paced port runs the simulation [s] when its read timeout is
unset (``protocol_mock``'s ``_MAX_IDLE_STEP``); with a timeout, it runs that long."""

ARDUINO_VIDS = {0x2341: "Arduino", 0x2A03: "Arduino", 0x1A86: "CH340", 0x0403: "FTDI",
                0x10C4: "CP210x"}  # fmt: skip


class RigError(Exception):
    """Anything that went wrong talking to a rig."""


class RigTimeout(RigError):
    """The rig did not answer in time."""


class RigProtocolError(RigError):
    """The rig answered in a way this driver does not speak (e.g. protocol version)."""


class RigDisconnected(RigError):
    """The port went away; samples already received stay readable."""


class RigURLError(RigError, ValueError):
    """A simulated rig's URL is wrong (an unknown option, a value out of its range)."""


def list_ports() -> list[serial.tools.list_ports_common.ListPortInfo]:
    """Serial ports that look like an Arduino (by USB vendor id or description).

    Returns
    -------
    list of ListPortInfo
        Each has ``.device`` (the name to pass to :func:`open_rig`) and ``.description``.
    """
    found = []
    for p in serial.tools.list_ports.comports():
        text = f"{p.description} {p.manufacturer or ''}".lower()
        if p.vid in ARDUINO_VIDS or "arduino" in text or "ch340" in text:
            found.append(p)
    return sorted(found, key=lambda p: p.device)


def open_rig(
    url: str,
    *,
    baudrate: int = 115200,
    timeout: float = 3.0,
    buffer_size: int = 1 << 16,
    keepalive: bool = True,
    chain=None,
) -> Rig:
    """Open a rig and handshake; use as a context manager.

    Parameters
    ----------
    url : str
        ``mock://?...`` (see :mod:`origami_lab.rig.protocol_mock`), ``replay://PATH``, or
        a serial port (``/dev/ttyACM0``, ``COM3``).
    baudrate : int
        Serial speed [bit/s]; the firmware's default is 115,200.
    timeout : float
        How long to wait for HELLO [s], long enough for the Uno's auto-reset
        (about 1.6 s from opening the port to the sketch running).
    buffer_size : int
        Samples kept between two :meth:`Rig.read` calls.
    keepalive : bool
        Tend motor commands: repeat a non-zero one every :data:`KEEPALIVE_S` until its
        hold (:meth:`Rig.set_motors`) runs out, then stop the motors (STOP_ALL). False:
        the driver sends nothing on its own, and the board's watchdog stops the motors
        500 ms after the last frame (for testing the watchdog).
    chain : ReadoutChain, optional
        The counts → ohms chain the host will use (:attr:`Rig.chain`). Default: the one
        the board's HELLO declares (:func:`origami_lab.rig.readout.chain_for_hello`), or
        the paper's when it declares none. A chain given is checked against the HELLO.

    Raises
    ------
    RigTimeout
        No HELLO within ``timeout``.
    RigProtocolError
        The board speaks another protocol version.
    RigError
        The port cannot be opened, or ``chain`` does not match the board's readout.
    """
    import origami_lab.rig  # noqa: F401  (registers mock:// and replay://)

    try:
        ser = serial.serial_for_url(url, baudrate=baudrate, timeout=0.05, write_timeout=1.0)
    except (serial.SerialException, OSError, ValueError) as e:
        why = str(e)
        if why.startswith(f"{url}: "):  # the mock and replay handlers name the URL already
            why = why[len(url) + 2 :]
        if "Inappropriate ioctl" in why:
            why = f"it is not a serial port ({why})"
        kind = RigURLError if isinstance(e, urls.URLOptionError) else RigError
        raise kind(f"cannot open {url}: {why}") from e
    try:
        r = Rig(ser, url, timeout=timeout, buffer_size=buffer_size, keepalive=keepalive)
    except BaseException:
        ser.close()
        raise
    if chain is not None:
        why = readout.check_chain(chain, r.hello)
        if why is not None:
            r.close()
            raise RigError(f"{url}: the readout chain does not match the board: {why}")
        r.chain = chain
    return r


class Rig:
    """A connected rig (see :func:`open_rig`, which builds it).

    Attributes
    ----------
    port : str
        The URL or port name it was opened with.
    hello : dict
        The board's HELLO: ``firmware``, ``fw_version``, ``protocol``, ``board_id``,
        ``adc_bits``, ``n_channels``, ``rate_min_hz``, ``rate_max_hz``.
    n_channels : int
        Channels (tendons, motors) the board declared in its HELLO.
    chain : ReadoutChain
        Counts → ohms for this board (:func:`open_rig` builds it from the HELLO).
    sample_dtype : numpy.dtype
        What :meth:`read` returns for this board (``wire.sample_dtype(n_channels)``).
    serial : serial.SerialBase
        The port. What a simulated port knows beyond the bytes, the plant's truth, comes
        out through :meth:`truth` and :attr:`truth_source` only.
    """

    def __init__(self, ser, port: str, *, timeout: float = 3.0, buffer_size: int = 1 << 16,
                 keepalive: bool = True) -> None:  # fmt: skip
        self.serial = ser
        self.port = port
        self._decoder = wire.Decoder()
        self._seq = 0
        self._write_lock = threading.RLock()  # held across a duty change and its frame
        self._cond = threading.Condition()
        self._head = 0  # samples ever stored
        self._tail = 0  # samples ever handed out (or dropped)
        self._overruns = 0
        self._messages: deque[wire.Message] = deque(maxlen=256)
        self.board_errors: deque[tuple[str, str]] = deque(maxlen=64)
        """(error name, offending message name) of the board's ERROR frames, newest last."""
        self._n_board_errors = 0
        self._board_resets = 0
        self._stream_rate: int | None = None  # what start_stream asked, resumed after a reset
        self._unwrap = TimeUnwrapper()
        self._keepalive = keepalive
        self._last_tx_wall = 0.0
        self._last_tx_board = 0.0
        self._paced = bool(getattr(ser, "paced_by_reader", False))
        self._gather_s = float(getattr(ser, "gather_s", GATHER_S))
        self._board_clock = 0.0  # paced: board time the reads have run [s] (exact)
        self._last_rx_wall = -math.inf  # wall time the newest sample arrived
        self._look = (math.nan, math.nan, 1.0)  # a look's wall [s], board [s], the pace
        self._hold: list[float] | None = None  # [hold s, wall at send, board at send or nan]
        self._lapsed = 0
        self._pump_lock = threading.Lock()  # one thread at a time reads, decodes, stores
        self._pull = not self._paced and bool(getattr(ser, "pull_by_caller", False))
        self._last_pull = -math.inf  # wall time a caller's read() last read the port
        self._waiters = 0  # callers waiting for the reader (read with a timeout, ping)
        self._plan: float | None = None  # wall time a backed-off reader will look next
        self._looked = -math.inf  # wall time a backed-off reader last read the port
        self.reader_looks = 0
        """How many times the reader thread has woken to look at the port or its duties."""
        self._recorder = None
        self._rec_lock = threading.Lock()
        self._closing = False
        self._wake = threading.Event()  # cuts the reader's gathering or idle wait short
        self._idle = False  # the reader waits IDLE_LOOK_S: a command wakes it
        self._gone: BaseException | None = None
        self.hello = self._handshake(timeout)
        self.n_channels = int(self.hello["n_channels"])
        self.sample_dtype = wire.sample_dtype(self.n_channels)
        self._buf = np.zeros(int(buffer_size), dtype=self.sample_dtype)
        self._duties = np.zeros(self.n_channels, dtype=np.int64)
        self._truth = getattr(ser, "truth_source", None)
        self.chain = readout.chain_for_hello(self.hello) or bridge.paper_chain()
        self._thread = None
        if not self._paced:  # paced ports are read by the caller's own thread (_pump)
            self._thread = threading.Thread(
                target=self._reader, name=f"rig reader {port}", daemon=True
            )
            self._thread.start()

    # ------------------------------------------------------------------- handshake

    def _handshake(self, timeout: float) -> dict[str, Any]:
        deadline = time.monotonic() + timeout
        next_ask = time.monotonic() + 0.3  # a board that just reset sends HELLO itself
        while time.monotonic() < deadline:
            try:
                data = self.serial.read(max(1, min(self.serial.in_waiting, 4096)))
            except (serial.SerialException, OSError) as e:
                raise RigDisconnected(f"{self.port}: lost during the handshake: {e}") from e
            for m in self._decoder.feed(data).messages:
                if m.name == "HELLO":
                    return self._check_hello(m)
            if self._decoder.foreign_version is not None:
                self._wrong_version(self._decoder.foreign_version)
            if time.monotonic() >= next_ask:
                self._send("GET_HELLO")
                next_ask = time.monotonic() + 0.3
        how = (
            "flash.flash_firmware('webserial://', via='builtin') in a cell"
            if str(self.port).startswith("webserial:")
            else "origami-lab flash"
        )
        raise RigTimeout(
            f"{self.port}: no HELLO within {timeout:g} s at {self.serial.baudrate} baud -- "
            f"is the origami_rig firmware flashed ({how}) and the port right? "
            f"(decoder saw {self._decoder.stats['bytes']} bytes)"
        )

    def _check_hello(self, m: wire.Message) -> dict[str, Any]:
        hello = dict(m.fields)
        if hello["protocol"] != wire.PROTOCOL_VERSION:
            self._wrong_version(hello["protocol"])
        if not 1 <= hello["n_channels"] <= wire.MAX_CHANNELS:
            raise RigProtocolError(
                f"{self.port}: the board declares {hello['n_channels']} channels, this "
                f"driver takes 1 to {wire.MAX_CHANNELS}"
            )
        return hello

    def _wrong_version(self, version: int) -> None:
        raise RigProtocolError(
            f"{self.port}: the board speaks protocol version {version}, this driver speaks "
            f"{wire.PROTOCOL_VERSION}: flash the firmware that ships with this origami_lab"
        )

    # ---------------------------------------------------------------------- writing

    def _send(self, name: str, **fields) -> None:
        with self._write_lock:
            # A leading delimiter ends whatever half frame a glitch left in the board's
            # buffer, so the command itself is never swallowed (costs one byte).
            frame = b"\x00" + wire.encode(name, self._seq, **fields)
            self._seq = (self._seq + 1) & 0xFFFF
            try:
                self.serial.write(frame)
            except (serial.SerialException, OSError) as e:
                self._gone = self._gone or e
                raise RigDisconnected(f"{self.port}: disconnected ({e})") from e
            self._last_tx_wall = time.monotonic()
            self._last_tx_board = self._board_clock if self._paced else self._unwrap.last_t
        if self._idle:  # an answer, a stream or a command to tend may follow: look now
            self._wake.set()

    def _check_alive(self) -> None:
        if self._gone is not None:
            raise RigDisconnected(f"{self.port}: disconnected ({self._gone})")

    def start_stream(self, rate_hz: float) -> None:
        """Ask the board to send SAMPLE frames at ``rate_hz`` [Hz].

        The request stands until :meth:`stop_stream`: a board that resets (the auto-reset
        of a port opening, a brown-out) boots silent, so the driver asks it again when its
        new HELLO arrives. A STREAM that reached the bootloader instead of the firmware is
        not lost that way.
        """
        lo, hi = self.hello["rate_min_hz"], self.hello["rate_max_hz"]
        if not lo <= rate_hz <= hi or int(rate_hz) != rate_hz:
            raise ValueError(f"rate_hz must be a whole number in [{lo}, {hi}] Hz, got {rate_hz!r}")
        self._check_alive()
        self._stream_rate = int(rate_hz)
        self._send("STREAM", enable=1, rate_hz=int(rate_hz))

    def stop_stream(self) -> None:
        """Stop the SAMPLE frames (already received ones stay readable)."""
        self._check_alive()
        self._stream_rate = None
        self._send("STREAM", enable=0, rate_hz=0)

    def set_motors(self, duties, hold: float = HOLD_S) -> None:
        """Drive the motors for ``hold`` seconds, unless renewed by another call.

        Parameters
        ----------
        duties : array_like (n_channels,)
            Duty of each motor in [-1, 1], positive pulls its tendon in. Numbers only:
            bools and strings are refused.
        hold : float
            How long the command lasts [s], default :data:`HOLD_S`. Until then the
            driver keeps it alive (the board's watchdog would stop it after 500 ms);
            then it stops the motors (STOP_ALL), so a loop that raises leaves them
            running at most ``hold``. A loop renews the command by calling again before
            the hold runs out. The hold is board time: behind a paced port
            (``mock://?speed=max``) exactly, elsewhere as the streamed samples show it,
            and wall time while no samples arrive. The stop lands within the hold, up to
            :data:`LOOK_S` early. A board that resets (a new HELLO) drops the command.

        Raises
        ------
        TypeError
            A duty or ``hold`` that is not a number.
        ValueError
            Not one duty per channel, a duty outside [-1, 1], or ``hold`` not a positive time.
        RigDisconnected
            The port is gone.
        """
        d = _duties(duties, self.n_channels)
        if isinstance(hold, (bool, np.bool_)) or not isinstance(hold, numbers.Real):
            raise TypeError(f"hold must be a time in seconds, got {hold!r}")
        if not 0 < hold <= MAX_HOLD_S:
            raise ValueError(
                f"hold must be a positive time of at most {MAX_HOLD_S:g} s (MAX_HOLD_S), got "
                f"{hold!r}: renew a longer command by calling set_motors again"
            )
        self._check_alive()
        with self._write_lock:  # a keepalive must not slip an older command in between
            self._duties = np.round(d * wire.DUTY_FULL_SCALE).astype(np.int64)
            self._send("SET_MOTORS", duties=self._duties)
            running = bool(self._duties.any())  # all off: nothing to hold, nothing to lapse
            self._hold = (
                [float(hold), self._last_tx_wall, self._board_at_send()] if running else None
            )
        self._replan()

    def _board_at_send(self) -> float:
        """Board time [s] of a command sent now, as far as the host knows (else NaN)."""
        if self._paced:
            return self._board_clock
        if time.monotonic() - self._last_rx_wall < LOOK_S:  # samples are flowing
            return self._unwrap.last_t
        return math.nan  # taken from the first sample that arrives

    def stop(self) -> None:
        """Stop every motor now (STOP_ALL)."""
        with self._write_lock:
            self._duties = np.zeros(self.n_channels, dtype=np.int64)
            self._hold = None
            self._check_alive()
            self._send("STOP_ALL")

    def ping(self, timeout: float = 1.0) -> float:
        """Round-trip time of a PING [s] (wall clock)."""
        token = int(time.monotonic_ns() & 0xFFFFFFFF)
        t0 = time.monotonic()
        with self._cond:
            self._waiters += 1  # a reader backed off for a caller's reads reads again
        try:
            self._send("PING", token=token)
            self._wake.set()  # the reader looks now, not after its gathering wait
            return self._await_pong(token, t0, timeout)
        finally:
            with self._cond:
                self._waiters -= 1

    def _await_pong(self, token: int, t0: float, timeout: float) -> float:
        deadline = t0 + timeout
        while True:
            with self._cond:
                if any(m.name == "PONG" and m.fields["token"] == token for m in self._messages):
                    return time.monotonic() - t0
                left = deadline - time.monotonic()
                if left <= 0 or self._gone is not None:
                    break
                if not self._paced:
                    self._cond.wait(left)
            if self._paced:
                self._pump()
        self._check_alive()
        raise RigTimeout(f"{self.port}: no PONG within {timeout:g} s")

    # ---------------------------------------------------------------------- reading

    def _reader(self) -> None:
        """The background thread of an ordinary port."""
        stats = self._decoder.stats
        seen = stats["bytes"]
        while not self._closing:
            self.reader_looks += 1
            if self._pull and self._backed_off():
                seen = stats["bytes"]
                continue
            if self._gone is not None:  # a caller's read found the port gone
                break
            with self._pump_lock:
                if not self._read_once():
                    break
            if self._stream_rate is not None and stats["bytes"] != seen:
                # bytes came in just now: let the next frames gather (see GATHER_S)
                self._wake.wait(self._gather_s)
                self._wake.clear()
            elif self._stream_rate is None and self._hold is None and stats["bytes"] == seen:
                # nothing asked, nothing to tend, nothing came: look less often
                self._idle = True
                self._wake.wait(IDLE_LOOK_S)
                self._idle = False
                self._wake.clear()
            seen = stats["bytes"]

    def _backed_off(self) -> bool:
        """While a caller reads the port itself (:data:`PULLED_LOOK_S`): sleep until
        the first duty its reads would leave undone falls due, then do it (read what the
        port has, tend the motors, feed the recording) and return True. False once nobody
        has read for :data:`PULLED_LOOK_S`, or someone waits for the reader."""
        self._plan = None  # a command given from here on wakes the sleep planned below
        self._wake.clear()
        now = time.monotonic()
        if self._waiters or self._gone is not None or now - self._last_pull >= PULLED_LOOK_S:
            return False
        due = max(self._due_at(now), self._looked + _MIN_LOOK_S)
        if due > now:
            self._plan = due
            self._wake.wait(due - now)
            return True
        with self._pump_lock:  # due now: what the caller's next read would have done
            if not self._closing:
                self._looked = time.monotonic()
                self._read_once(pull=True)
        return True

    def _due_at(self, now: float) -> float:
        """Wall time [s] of the first thing a caller's reads do that the reader must do
        if they stop: a keepalive, a hold's stop (as :meth:`_tend_motors` decides it,
        board time taken to run no faster than wall time), a recording's flush, or the
        look that finds nobody reads any more."""
        due = self._last_pull + PULLED_LOOK_S - PULL_GRACE_S
        hold = self._hold
        if hold is not None and self._keepalive:
            length, wall0, board0 = hold
            if not math.isnan(board0) and now - self._last_rx_wall < 2 * LOOK_S:
                left = board0 + length - self._unwrap.last_t  # as of the newest sample
                due = min(due, self._last_rx_wall + left - LOOK_S)
            else:
                due = min(due, wall0 + length - LOOK_S)
            if self._duties.any():
                due = min(due, self._last_tx_wall + KEEPALIVE_S)
        rec = self._recorder
        if rec is not None:  # (a look that found nothing to flush counts as one)
            due = min(due, max(rec._last_flush, self._looked) + rec.flush_s)
        return due + PULL_GRACE_S

    def _replan(self) -> None:
        """Wake a backed-off reader whose planned look comes after a duty just given."""
        if self._pull:
            plan = self._plan
            if plan is None or self._due_at(time.monotonic()) < plan:
                self._wake.set()

    def _pump(self) -> None:
        """One read of a paced port (mock speed=max), in the caller's thread."""
        with self._pump_lock:
            if self._gone is None and not self._closing:
                self._read_once()

    def _pull_now(self) -> None:
        """Read what a ``pull_by_caller`` port has, in the caller's thread, unless the
        reader is reading it right now (its samples then come with the next read)."""
        if not self._pump_lock.acquire(blocking=False):
            return
        try:
            if self._gone is None and not self._closing:
                self._last_pull = time.monotonic()
                self._read_once(pull=True)
        finally:
            self._pump_lock.release()

    def _read_once(self, pull: bool = False) -> bool:
        """Read what the port has, decode and store it; False once the port is gone.

        ``pull``: only what is waiting, without waiting (the caller's thread, or a reader
        backed off for it). The pump lock is held."""
        ser = self.serial
        try:
            if pull:
                n = ser.in_waiting
                data = ser.read(n) if n else b""
            else:  # paced: one read runs the simulation for a read timeout (or 4 KiB)
                data = ser.read(4096 if self._paced else max(1, min(ser.in_waiting, 4096)))
            if self._paced:
                self._board_clock += self._paced_step()
        except Exception as e:
            with self._cond:
                self._gone = e
                self._cond.notify_all()
            return False
        try:
            if data:
                self._take(data)
            else:
                with self._rec_lock:
                    if self._recorder is not None:
                        self._recorder.write(b"")  # a chunk may be due
            if self._keepalive:
                self._tend_motors()
        except Exception as e:  # a failing recorder or decoder: never a silent dead reader
            with self._cond:
                self._gone = e
                self._cond.notify_all()
            return False
        return True

    def _take(self, data: bytes) -> None:
        with self._rec_lock:
            out = self._decoder.feed(data)
            if self._recorder is not None:
                self._recorder.write(data)
        # Samples are timed before a HELLO in the same chunk resets the clock: a board
        # that has just booted streams nothing until the host asks again, so every sample
        # of such a chunk came before its HELLO.
        rows = samples_from_wire(out.samples, self._unwrap) if len(out.samples) else None
        with self._cond:
            if rows is not None:
                self._last_rx_wall = time.monotonic()
                hold = self._hold
                if hold is not None and math.isnan(hold[2]):
                    hold[2] = float(rows["t"][0])
                self._store(rows)
            for m in out.messages:
                self._messages.append(m)
                if m.name == "ERROR":
                    self._n_board_errors += 1
                    typ = wire.BY_CODE.get(m.fields["offending_type"])
                    self.board_errors.append(
                        (wire.ERROR_NAMES.get(m.fields["code"], str(m.fields["code"])),
                         typ.name if typ else hex(m.fields["offending_type"]))
                    )  # fmt: skip
                elif m.name == "HELLO":
                    if m.fields["n_channels"] != self.n_channels and self._gone is None:
                        self._gone = RigProtocolError(
                            f"the board came back with {m.fields['n_channels']} channels "
                            f"instead of {self.n_channels}: open the rig again"
                        )
                    self._board_resets += 1
                    self._unwrap.reset()
                    with self._write_lock:  # it booted with its motors off: keep them so
                        self._hold = None
                        self._duties = np.zeros(self.n_channels, dtype=np.int64)
                    if self._stream_rate is not None and self._gone is None:
                        try:  # it booted silent: ask again for what the host still wants
                            self._send("STREAM", enable=1, rate_hz=self._stream_rate)
                        except RigDisconnected:
                            pass  # _gone is set: the next call says so
            self._cond.notify_all()

    def _store(self, rows: np.ndarray) -> None:
        cap, n = len(self._buf), len(rows)
        rows = rows[-cap:]  # a chunk larger than the buffer keeps its newest rows...
        done = 0
        for part in _ring(self._head + n - len(rows), len(rows), cap):
            self._buf[part] = rows[done : done + part.stop - part.start]
            done += part.stop - part.start
        self._head += n  # ...and the ones it skips count as overruns below
        if self._head - self._tail > cap:
            self._overruns += self._head - self._tail - cap
            self._tail = self._head - cap

    def _paced_step(self) -> float:
        """Board time the next read of a paced port will run [s]."""
        return self.serial.timeout or _PACED_STEP_S

    def _board_rate(self, now: float, board_t: float) -> float:
        """Board seconds per wall second since the first look (or a reset), at least 1.

        A chip faster than real time (``sim://?speed=max``) runs more than LOOK_S of
        board time until the next look: the hold's stop then goes out that much earlier,
        so that it still lands before the hold ends.
        """
        wall0, board0, rate = self._look
        if math.isnan(wall0) or board_t < board0:  # the first look, or a reset
            self._look = (now, board_t, 1.0)
        elif now - wall0 >= 0.02:  # looks a moment apart say nothing of the pace
            rate = max(1.0, (board_t - board0) / (now - wall0))
            self._look = (wall0, board0, rate)
        return rate

    def _tend_motors(self) -> None:
        """Stop a command whose hold runs out before the next look; else keep it alive."""
        with self._write_lock:  # the duties read here are the ones last sent
            hold = self._hold
            now, rate = time.monotonic(), 1.0
            if not self._paced and now - self._last_rx_wall < 2 * LOOK_S:
                rate = self._board_rate(now, self._unwrap.last_t)  # at every look
            if hold is None:
                return
            length, wall0, board0 = hold
            if self._paced:  # only board time passes between the host's calls
                due = self._board_clock + self._paced_step() > board0 + length + 1e-9
            else:  # board time while samples flow (a simulated chip may run slow or fast)
                margin = LOOK_S
                if not math.isnan(board0) and now - self._last_rx_wall < 2 * LOOK_S:
                    left = board0 + length - self._unwrap.last_t
                    margin = LOOK_S * rate
                else:  # the board's clock is out of sight: the wall clock decides
                    left = wall0 + length - now
                due = left <= margin
            try:
                if due:
                    self._duties = np.zeros(self.n_channels, dtype=np.int64)
                    self._hold = None
                    self._lapsed += 1
                    self._send("STOP_ALL")
                    return
                if not self._duties.any():
                    return
                board_age = (
                    self._board_clock if self._paced else self._unwrap.last_t
                ) - self._last_tx_board
                wall_age = -np.inf if self._paced else time.monotonic() - self._last_tx_wall
                if wall_age >= KEEPALIVE_S or board_age >= KEEPALIVE_S:
                    self._send("SET_MOTORS", duties=self._duties)
            except RigDisconnected:
                pass

    def read(self, timeout: float = 0.0) -> np.ndarray:
        """Samples that arrived since the last call (structured array, :attr:`sample_dtype`).

        Behind a paced port (``mock://?speed=max``) each call with nothing buffered runs
        the simulation one read further (a read timeout of board time, 50 ms), so a
        ``while`` loop of ``read()`` moves the rig along. Behind a port its caller may
        read (``mock://`` in real time, :data:`PULLED_LOOK_S`) each call first reads what
        the port has, in the caller's thread, so that a loop that reads regularly wakes
        no other thread.

        Parameters
        ----------
        timeout : float
            Wait up to this long [s] for at least one sample.

        Raises
        ------
        RigDisconnected
            Once the port is gone and every buffered sample has been read.
        """
        if self._paced and self._head == self._tail:
            self._pump()
        elif self._pull:
            self._pull_now()
        with self._cond:
            if timeout > 0 and self._head == self._tail and self._gone is None:
                if self._pull:  # the reader reads for a caller who waits
                    self._waiters += 1
                    self._wake.set()
                    try:
                        self._cond.wait_for(self._wait_is_over, timeout)
                    finally:
                        self._waiters -= 1
                elif self._paced:
                    self._cond.release()
                    try:
                        end = time.monotonic() + timeout
                        while self._head == self._tail and time.monotonic() < end:
                            self._pump()
                            if self._gone is not None or self._closing:
                                break
                    finally:
                        self._cond.acquire()
                else:
                    self._cond.wait_for(self._wait_is_over, timeout)
            n = self._head - self._tail
            if n == 0 and self._gone is not None:
                raise RigDisconnected(f"{self.port}: disconnected ({self._gone})")
            parts = [self._buf[part] for part in _ring(self._tail, n, len(self._buf))]
            out = parts[0].copy() if len(parts) == 1 else np.concatenate(parts)
            self._tail = self._head
            self._cond.notify_all()
        return out

    def _wait_is_over(self) -> bool:
        """A read with a timeout stops waiting: samples came, the port is gone, or another
        thread closes the rig (nothing will come; the reads after find it closed)."""
        return self._head > self._tail or self._gone is not None or self._closing

    def read_for(self, duration: float, timeout: float | None = None) -> np.ndarray:
        """All samples until board time has moved ``duration`` [s] past the first one.

        ``timeout`` [s] of wall time (default: 2 × duration + 2 s) raises :class:`RigTimeout`.
        """
        wall_end = time.monotonic() + (2 * duration + 2.0 if timeout is None else timeout)
        parts: list[np.ndarray] = []
        t0 = None
        while True:
            chunk = self.read(timeout=0.05)
            if len(chunk):
                parts.append(chunk)
                t0 = chunk["t"][0] if t0 is None else t0
                if chunk["t"][-1] - t0 >= duration:
                    return np.concatenate(parts)
            if time.monotonic() > wall_end:
                raise RigTimeout(f"{self.port}: {duration:g} s of samples did not arrive in time")

    def latest(self) -> np.void | None:
        """The newest sample received (it stays in the buffer for :meth:`read`), or None."""
        if self._pull:  # as read(): a reader backed off for the caller's reads has not looked
            self._pull_now()
        with self._cond:
            if self._head == 0:
                return None
            return self._buf[(self._head - 1) % len(self._buf)].copy()

    @property
    def stats(self) -> dict[str, int]:
        """Link health: ``frames``, ``crc_errors``, ``seq_gaps``, ``resyncs`` and more.

        See :class:`origami_lab.rig.wire.Decoder` for the decoder's counters; added here
        are ``overruns`` (samples dropped from a full buffer), ``board_errors`` (ERROR
        frames), ``board_resets`` (HELLOs after the handshake) and ``lapsed_commands``
        (motor commands the driver stopped when their hold ran out).
        """
        if self._pull:  # counts up to now, as latest()
            self._pull_now()
        with self._cond:
            out = dict(self._decoder.stats)
            out["overruns"] = self._overruns
            out["board_errors"] = self._n_board_errors
            out["board_resets"] = self._board_resets
            out["lapsed_commands"] = self._lapsed
            out["connected"] = int(self._gone is None)
        return out

    # ------------------------------------------------------------------- the truth

    @property
    def truth_source(self):
        """The plant's truth a simulated port declares (a
        :class:`~origami_lab.rig.truth.TruthSource`), or None on a board, through the
        browser, and on a recording. For scoring, ghosts and the tracker simulators
        (:class:`~origami_lab.rig.trackers.MocapTracker`,
        :class:`~origami_lab.rig.trackers.VideoTracker`); never for estimating."""
        return self._truth

    def truth(self, t=None):
        """The plant's state at board time(s) ``t`` [s], or now; None without a plant.

        Returns a :class:`~origami_lab.rig.plant.Truth` on the board's clock: fields of
        shape ``np.shape(t) + ...`` (now: ``t`` a float, ``lengths`` (n,), ``tip`` (3,)).
        None on hardware, through ``webserial://`` and on ``replay://`` (recordings
        carry no truth): the one side channel, declared, never reached through the port.
        """
        return None if self._truth is None else self._truth.at(t)

    @property
    def paced_by_reader(self) -> bool:
        """Whether the port's time only moves as the host reads (``mock://?speed=max``,
        ``replay://?speed=max``): then :meth:`read` runs it along."""
        return self._paced

    # ------------------------------------------------------------------- recording

    def record(self, path, *, calibration=None, schedule=None, flush_s: float = 0.25,
               fsync: bool = False):  # fmt: skip
        """Append everything received from now on to ``path``; returns the Recorder.

        The header stores :attr:`hello`, ``calibration`` and ``schedule`` (JSON data or
        objects with ``to_dict()``); see :mod:`origami_lab.rig.recording`. Stop with
        :meth:`stop_recording` (or :meth:`close`).
        """
        from origami_lab.rig.recording import Recorder

        self.stop_recording()
        rec = Recorder(path, hello=self.hello, url=self.port, calibration=calibration,
                       schedule=schedule, flush_s=flush_s, fsync=fsync)  # fmt: skip
        with self._rec_lock:
            rec.write(self._decoder.pending)  # the frame now arriving starts on disk too
            self._recorder = rec
        self._replan()  # its flushes are due even while nobody reads
        return rec

    def stop_recording(self) -> None:
        """Flush and close the recording, if any."""
        if self._pull and self._recorder is not None:
            # a reader backed off for the caller's reads may not have looked for up to
            # PULLED_LOOK_S: what waits in the port arrived before this call, keep it
            if self._pump_lock.acquire(timeout=2.0):  # (a hung read must not hang this)
                try:
                    if self._gone is None:
                        self._read_once(pull=True)
                finally:
                    self._pump_lock.release()
        with self._rec_lock:
            rec, self._recorder = self._recorder, None
        if rec is not None:
            rec.close()

    # ----------------------------------------------------------------------- closing

    def close(self) -> None:
        """Stop the motors and the stream, end the reader, close the port."""
        if self._closing:
            return
        with self._write_lock:
            self._duties = np.zeros(self.n_channels, dtype=np.int64)  # no keepalive after this
            self._hold = None
            self._stream_rate = None
        if self._gone is None:
            for name, fields in (("STOP_ALL", {}), ("STREAM", {"enable": 0, "rate_hz": 0})):
                try:
                    self._send(name, **fields)
                except RigDisconnected:
                    break
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self.stop_recording()
        # no read of another thread's (a pull, a pump) still under way; but a read that
        # hangs (a reader the join above gave up on) must not hang the close too
        locked = self._pump_lock.acquire(timeout=2.0)
        try:
            self.serial.close()
        finally:
            if locked:
                self._pump_lock.release()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        h = self.hello
        return (f"<Rig {self.port}: {h['firmware']} {'.'.join(map(str, h['fw_version']))}, "
                f"board {h['board_id']:#010x}>")  # fmt: skip


def _ring(start: int, n: int, cap: int) -> list[slice]:
    """The one or two slices of a ring buffer of ``cap`` rows that hold the ``n`` rows
    from row number ``start`` (counted since the start, not wrapped) on, in order."""
    first = start % cap
    if first + n <= cap:
        return [slice(first, first + n)]
    return [slice(first, cap), slice(0, first + n - cap)]


def _duties(duties, n: int = wire.N_CHANNELS) -> np.ndarray:
    """``duties`` as ``n`` floats in [-1, 1], or a clear error (bools and strings refused)."""
    if isinstance(duties, (str, bytes)):
        raise TypeError(f"duties must be numbers, got a str: {duties!r}")
    if not (isinstance(duties, np.ndarray) and duties.dtype.kind == "f"):  # floats are numbers
        for x in np.asarray(duties, dtype=object).reshape(-1):
            if isinstance(x, (bool, np.bool_, str, bytes, np.str_)) or not isinstance(
                x, numbers.Real
            ):
                raise TypeError(
                    f"duties must be numbers, got a {type(x).__name__} ({x!r}) in {duties!r}"
                )
    d = np.asarray(duties, dtype=float)
    if d.shape != (n,):
        raise ValueError(f"duties needs {n} values (one per motor), got shape {d.shape}")
    bad = ~(np.abs(d) <= 1.0)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"duty of motor {i + 1} must be in [-1, 1], got {float(d[i])!r}")
    return d
