"""``replay://PATH[?speed=1|N|max]`` -- a recording played back as if it were the rig.

The port first says the recorded HELLO, then gives the recorded bytes (a recording of
protocol 1, from before the board declared its channels and readout, rewritten in the
current layout by :func:`origami_lab.rig.wire.upgrade_v1` as it is read): at the pace of
the board's own time stamps (``speed=1``, the default), N times faster, or as fast as the
host reads (``speed=max``). Commands written to it are accepted and ignored (a recording
cannot be steered). When every byte has been read the port reports itself disconnected,
so :meth:`Rig.read` raises :class:`~origami_lab.rig.RigDisconnected` ("end of
recording") once the last sample has been handed out. A recording carries no truth:
:meth:`Rig.truth` is None.
"""

from __future__ import annotations

import threading
import time

import numpy as np
from serial.serialutil import PortNotOpenError, SerialException

from origami_lab.rig import urls, wire
from origami_lab.rig.recording import RecordingError, read_header
from origami_lab.rig.virtual import VirtualLine

OPTIONS = {"speed": urls.SPEED}
"""The options ``replay://`` takes (:mod:`origami_lab.rig.urls`: ``speed`` as everywhere)."""


def _parse(url: str) -> tuple[str, float | None]:
    path, opts = urls.parse_url(url, "replay", OPTIONS, path=True)
    return path, opts["speed"]


def _rate_hz(t: np.ndarray) -> int | None:
    """The stream rate [Hz] of frames at board times ``t`` [s]: one over the median step
    between samples (frames that are not samples take no time), to a whole Hz as boards
    stream; None without two samples."""
    dt = np.diff(t)
    dt = dt[dt > 0]
    return max(1, round(1.0 / float(np.median(dt)))) if len(dt) else None


class Serial(VirtualLine):
    """A serial port that plays back a recording (see the module docstring).

    Attributes
    ----------
    header : dict
        The recording's header (:func:`~origami_lab.rig.recording.read_header`).
    rate_hz : int or None
        The rate the recording streamed at [Hz], from its samples' board times (a take
        streamed at several rates gives the rate of most of its samples); None without two
        samples.
    """

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        path, self.speed = _parse(self._port)
        try:
            self.header, body = read_header(path)
        except RecordingError as e:
            raise SerialException(str(e)) from e
        h = dict(self.header["hello"])
        if h.get("protocol") == 1:  # an old recording: read_header rewrote its frames
            h["protocol"] = wire.PROTOCOL_VERSION
        try:
            fields = {f.name: h[f.name] for f in wire.MESSAGES["HELLO"].fields if f.name in h}
            hello = wire.encode("HELLO", 0, **fields)
        except ValueError as e:
            raise SerialException(f"{path}: the header's 'hello' is not the rig's: {e}") from None
        self._data = hello + body
        # the recording's channels, as the driver reads them from this HELLO (a stack's: 6…)
        n_channels = wire.Decoder(check=False).feed(hello).messages[0].fields["n_channels"]
        ends, t, self._n_samples = wire.sample_times(body, n_channels)
        self._ends = np.concatenate([[len(hello)], ends + len(hello)])
        # paced on board time that never runs back: a board that rebooted mid-recording
        # starts its clock again, and its second boot follows the first
        t = np.concatenate([[0.0], np.cumsum(np.maximum(np.diff(t), 0.0))])
        self._times = np.concatenate([[0.0], t])
        self.rate_hz = _rate_hz(t)
        self._pos = 0
        self.paced_by_reader = self.speed is None
        self._lock = threading.Lock()
        self._wall0 = time.monotonic()
        self.is_open = True

    def close(self) -> None:
        self.is_open = False
        super().close()

    def _available_end(self) -> int:
        """How far into the data the host may read now [bytes]."""
        if self._pos < self._ends[0]:
            return int(self._ends[0])  # HELLO alone first, as a booting board
        if self.speed is None:
            return len(self._data)
        t = (time.monotonic() - self._wall0) * self.speed
        k = int(np.searchsorted(self._times, t, side="right"))
        return int(self._ends[max(k - 1, 0)])

    def _check(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        if self._pos >= len(self._data):
            what = f"after {self._n_samples} SAMPLE frames"
            if not self._n_samples:
                what = "it holds no SAMPLE frame (damaged, or stopped before streaming began)"
            raise SerialException(f"{self._port}: end of recording, {what}")

    @property
    def in_waiting(self) -> int:
        with self._lock:
            self._check()
            return self._available_end() - self._pos

    def read(self, size: int = 1) -> bytes:
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        while True:
            with self._lock:
                self._check()
                end = min(self._available_end(), self._pos + size)
                if end > self._pos:
                    data = self._data[self._pos : end]
                    self._pos = end
                    return data
            if deadline is not None and time.monotonic() >= deadline:
                return b""
            time.sleep(0.002)

    def write(self, data) -> int:
        """Accepted and ignored: a recording cannot be steered."""
        with self._lock:
            if not self.is_open:
                raise PortNotOpenError()
        return len(data)

    def reset_input_buffer(self) -> None:
        pass

    def reset_output_buffer(self) -> None:
        pass
