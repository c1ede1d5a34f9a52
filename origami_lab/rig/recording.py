"""Recordings: the bytes a rig sent, with what is needed to read them again.

A recording file is

1. one line of JSON, the header: ``{"format": "origami_lab rig recording", "version": 1,
   "hello": {...}, "calibration": ..., "schedule": ..., "url": ..., "started_utc": ...}``;
2. then, appended as they arrive, the raw frames from the board (COBS, 0x00-delimited),
   starting at a frame boundary.

Keeping the wire bytes, not a table, means a replay goes through the very decoder a live
rig does (the header's ``protocol`` says which layout; version 1's frames are rewritten in
the current one by :func:`origami_lab.rig.wire.upgrade_v1` as they are read), and a
crash costs at most the frame being written: everything before the last 0x00 on disk
decodes. :class:`Recorder` writes in chunks (every ``flush_s`` seconds or
64 KiB), each followed by ``flush()`` so a ``kill -9`` of the writer loses only what was
not yet flushed (``fsync=True`` also survives a power cut).

Read a recording with :func:`read_recording`, or play it through the driver with
``open_rig("replay://PATH")`` (:mod:`origami_lab.rig.protocol_replay`).

Sizes: :func:`read_recording` streams the file in :data:`READ_CHUNK_BYTES` pieces, so it
holds little more than the samples it returns (41 bytes each, from 25 on disk): about
twice the file (1.7x measured on 100 MB). A replay keeps the whole file in memory to pace
it (about 5x its size while it indexes the frames), so :func:`read_header` (which it
uses) refuses files over :data:`MAX_REPLAY_BYTES`. The
header line is at most :data:`MAX_HEADER_BYTES`.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import threading
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from tqdm.auto import tqdm

from origami_lab import __version__, _json
from origami_lab.rig import wire

FORMAT = "origami_lab rig recording"
VERSION = 1
CHUNK_BYTES = 1 << 16
#: Bytes read at a time by :func:`read_recording`.
READ_CHUNK_BYTES = 1 << 18
#: Largest header line read [bytes] (a HELLO, a calibration and a schedule take a few kB).
MAX_HEADER_BYTES = 8 << 20
#: Largest recording :func:`read_header` (and so ``replay://``) reads whole [bytes]: 64 MiB,
#: 2.7 M samples, 15 h at 50 Hz.
MAX_REPLAY_BYTES = 64 << 20


class RecordingError(ValueError):
    """A file that is not a readable recording, or one that could not be written; the
    message names the file."""


def _jsonable(x: Any, what: str) -> Any:
    """``x`` as JSON-ready data: objects with ``to_dict()`` (schedules, calibrations) too."""
    if x is None or isinstance(x, (str, int, float, bool, list, dict)):
        return x
    if hasattr(x, "to_dict"):
        return x.to_dict()
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    raise TypeError(f"{what} must be JSON data or have .to_dict(), got {type(x).__name__}")


class Recorder:
    """Append a rig's bytes to ``path`` (see the module docstring).

    Parameters
    ----------
    path : path-like
        The file; it is created (an existing file is replaced).
    hello : dict
        The rig's HELLO (:attr:`Rig.hello`).
    url : str
        Where the bytes came from.
    calibration, schedule : optional
        JSON data or objects with ``to_dict()``, stored in the header.
    flush_s : float
        Longest time [s] received bytes wait in memory before being written.
    fsync : bool
        Also ``os.fsync`` each chunk.

    Attributes
    ----------
    flushed_bytes : int
        Size of the file as of the last flush [bytes].
    """

    def __init__(self, path, *, hello: dict, url: str = "", calibration=None, schedule=None,
                 flush_s: float = 0.25, fsync: bool = False) -> None:  # fmt: skip
        self.path = Path(path)
        self.flush_s = flush_s
        self.fsync = fsync
        header = {
            "format": FORMAT,
            "version": VERSION,
            "protocol": wire.PROTOCOL_VERSION,
            "origami_lab": __version__,
            "url": url,
            "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(),
            "hello": hello,
            "calibration": _jsonable(calibration, "calibration"),
            "schedule": _jsonable(schedule, "schedule"),
        }
        self._lock = threading.Lock()
        self._pending = bytearray(b"\x00")  # a delimiter: the bytes start at a frame boundary
        self._f = open(self.path, "wb")
        self._f.write(json.dumps(header, ensure_ascii=True).encode("ascii") + b"\n")
        self._last_flush = -np.inf
        self.flushed_bytes = 0
        self._flush()

    def write(self, data: bytes) -> None:
        """Queue ``data`` (may be empty) and flush if a chunk is due."""
        with self._lock:
            if self._f is None:
                return
            self._pending += data
            due = time.monotonic() - self._last_flush >= self.flush_s
            if self._pending and (due or len(self._pending) >= CHUNK_BYTES):
                self._flush()

    def _flush(self) -> None:
        try:
            self._f.write(self._pending)
            self._f.flush()
            if self.fsync:
                os.fsync(self._f.fileno())
        except OSError as e:  # disk full, stick pulled out: stop, keep what is on disk
            f, self._f = self._f, None
            with contextlib.suppress(OSError):
                f.close()
            raise RecordingError(
                f"{self.path}: the recording stopped ({e.strerror or e}); the first "
                f"{self.flushed_bytes} bytes written are kept"
            ) from e
        self._pending.clear()
        self._last_flush = time.monotonic()
        self.flushed_bytes = self._f.tell()

    def close(self) -> None:
        """Write what is pending and close the file."""
        with self._lock:
            if self._f is not None:
                self._flush()
                self._f.close()
                self._f = None

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _open(path: Path):
    """The recording's file, open for binary reading; errors name the file."""
    try:
        return open(path, "rb")
    except IsADirectoryError:
        raise RecordingError(f"{path}: is a folder, not a recording") from None
    except OSError as e:
        raise RecordingError(f"{path}: cannot read the recording ({e.strerror or e})") from e


def _header(path: Path, f) -> dict:
    """Read and check the header line from ``f``; leaves ``f`` at the first wire byte."""
    not_ours = (
        f"{path}: not an origami_lab recording (line 1 should be its JSON header "
        f'with "format": "{FORMAT}")'
    )
    line = f.readline(MAX_HEADER_BYTES + 1)
    if not line.endswith(b"\n"):
        if len(line) > MAX_HEADER_BYTES:
            raise RecordingError(f"{not_ours}; line 1 is over {MAX_HEADER_BYTES} bytes")
        raise RecordingError(not_ours)
    try:
        header = _json.loads(line.decode("ascii"))
    except UnicodeDecodeError:
        raise RecordingError(not_ours) from None
    except _json.JSONTextError as e:
        if not line.startswith(b'{"format": "' + FORMAT.encode()):
            raise RecordingError(not_ours) from None
        raise RecordingError(f"{path}: the header (line 1) is damaged: {e}") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        raise RecordingError(not_ours)
    version = header.get("version")
    if isinstance(version, bool) or version != VERSION:
        raise RecordingError(
            f"{path}: recording format version {json.dumps(version)}, expected {VERSION}"
        )
    if not isinstance(header.get("hello"), dict):
        raise RecordingError(f"{path}: the header has no 'hello' record of the rig")
    return header


def read_header(path) -> tuple[dict, bytes]:
    """The header and the raw wire bytes of the recording at ``path``.

    The whole file is read: files over :data:`MAX_REPLAY_BYTES` are refused (read those
    with :func:`read_recording`, which streams).
    """
    path = Path(path)
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        if size > MAX_REPLAY_BYTES:
            raise RecordingError(
                f"{path}: {size / 1e6:.1f} MB is too long to replay (at most "
                f"{MAX_REPLAY_BYTES / 1e6:.1f} MB); read it with read_recording, which streams"
            )
        header = _header(path, f)
        try:
            body = f.read()
        except OSError as e:
            raise RecordingError(f"{path}: cannot read the recording ({e.strerror or e})") from e
    if _protocol(header) == 1:
        body = wire.upgrade_v1(body)
    return header, body


def _protocol(header: dict) -> int:
    """The wire protocol a recording's bytes are in (1 for files from before it was kept
    in the header's ``hello``, as its ``protocol``)."""
    p = header.get("protocol", header["hello"].get("protocol", 1))
    return p if isinstance(p, int) and not isinstance(p, bool) else 1


class Recording(NamedTuple):
    """A recording read back."""

    header: dict
    """The JSON header: ``hello``, ``calibration``, ``schedule``, ``url``, ``started_utc``."""
    samples: np.ndarray
    """Every intact SAMPLE, ``wire.sample_dtype(hello["n_channels"])`` (the rows
    :meth:`Rig.read` gives)."""
    stats: dict
    """The decoder's counters (a crash shows as at most one damaged frame at the end)."""


def read_recording(path, *, progress: bool = True) -> Recording:
    """Read the recording at ``path`` (a crashed writer's file too), streaming its bytes.

    With ``progress``, a :mod:`tqdm` bar (a widget in a notebook) shows once the reading
    has taken 2 s (about 15 MB).

    Raises :class:`RecordingError` naming the file if it is not a recording, its header is
    damaged, or not one frame decodes from more than a frame's worth of bytes after the
    header (garbage, not a writer interrupted in its first frame).
    """
    path = Path(path)
    with _open(path) as f:
        header = _header(path, f)
        left = os.fstat(f.fileno()).st_size - f.tell()
        n_ch = header["hello"].get("n_channels", wire.N_CHANNELS)
        n_ch = n_ch if isinstance(n_ch, int) and 1 <= n_ch <= wire.MAX_CHANNELS else 3
        dtype = wire.sample_dtype(n_ch)
        rows = np.empty(left // (wire.frame_size("SAMPLE", n_ch)) + 1, dtype=dtype)
        n, dec, unwrap = 0, wire.Decoder(n_channels=n_ch), wire.TimeUnwrapper()
        old = _protocol(header) == 1
        carry = b""  # an old recording is rewritten frame by frame: keep the torn end
        bar = tqdm(total=left, desc=f"reading {path.name}", unit="B", unit_scale=True,
                   delay=2.0, leave=False, disable=not progress)  # fmt: skip
        while True:
            try:
                chunk = f.read(READ_CHUNK_BYTES)
            except OSError as e:
                raise RecordingError(f"{path}: cannot read the recording ({e.strerror})") from e
            # the final delimiter reports a torn last frame instead of keeping it
            data = chunk if chunk else b"\x00"
            if old and chunk:
                head, sep, carry = (carry + chunk).rpartition(b"\x00")
                data = wire.upgrade_v1(head) + sep
            elif old:
                data, carry = wire.upgrade_v1(carry) + b"\x00", b""
            got = dec.feed(data).samples
            if len(got):
                if n + len(got) > len(rows):  # the file grew while read: a live recording
                    rows = np.concatenate([rows, np.empty(len(got) + n, dtype)])
                rows[n : n + len(got)] = wire.samples_from_wire(got, unwrap)
                n += len(got)
            bar.update(len(chunk))
            if not chunk:
                break
        bar.close()
    stats = dict(dec.stats)
    if stats["frames"] == 0 and stats["bytes"] > wire.MAX_FRAME + 2:
        raise RecordingError(
            f"{path}: no frame decodes in the {stats['bytes'] - 1} bytes after the header: "
            "the file is damaged, or not a recording's wire bytes"
        )
    return Recording(header, rows[:n].copy() if n < len(rows) // 2 else rows[:n], stats)
