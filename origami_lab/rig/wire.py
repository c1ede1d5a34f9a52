"""The rig's wire format: one message table, frames, and a streaming decoder.

A frame on the wire is ``COBS(payload) + b"\\x00"``, where ``payload`` is::

    version u8 | type u8 | seq u16 | body (fixed layout per type) | crc u16

All integers are little-endian (the ATmega328P's own order, so the firmware can lay a
packed C struct over the bytes). The CRC is **CRC-16/CCITT-FALSE** (polynomial 0x1021,
init 0xFFFF, no reflection, no final XOR; check value 0x29B1 for ``b"123456789"``) over
``version .. body``, computed here by :func:`binascii.crc_hqx` with init 0xFFFF. COBS
(consistent overhead byte stuffing) removes every 0x00 from the payload, so 0x00 only
ever marks the end of a frame and a receiver resynchronises at the next one.

Each side numbers the frames it sends with its own 16-bit ``seq`` (wrapping); gaps in the
board's numbers tell the host how many frames were lost. No floats travel: motor duties
are signed per-mille (``DUTY_FULL_SCALE``), times are microseconds, readings are ADC
counts.

The C header of the firmware is generated from :data:`MESSAGES`::

    python -m origami_lab.rig --header > hardware/firmware/origami_rig/protocol.h
"""

from __future__ import annotations

import argparse
import binascii
import struct
import sys
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from cobs import cobs

PROTOCOL_VERSION = 1
"""Bumped whenever a layout in :data:`MESSAGES` changes."""

CRC_NAME = "CRC-16/CCITT-FALSE"
CRC_INIT = 0xFFFF
DUTY_FULL_SCALE = 1000
"""A duty of 1.0 travels as 1000 (signed per-mille)."""
WATCHDOG_MS = 500
"""The board stops every motor when no valid frame arrives for this long [ms]."""
MAX_PAYLOAD = 64
"""Largest payload of any message [bytes]; longer garbage is dropped without decoding."""

HEADER = struct.Struct("<BBH")
CRC = struct.Struct("<H")

#: C type name → (struct code, numpy code)
_CTYPES = {
    "uint8_t": ("B", "u1"),
    "int8_t": ("b", "i1"),
    "uint16_t": ("H", "<u2"),
    "int16_t": ("h", "<i2"),
    "uint32_t": ("I", "<u4"),
    "int32_t": ("i", "<i4"),
    "char": ("s", "S1"),
}


@dataclass(frozen=True)
class Field:
    """One field of a message body: a C type and an array length (1 = scalar)."""

    name: str
    ctype: str
    count: int = 1
    doc: str = ""


@dataclass(frozen=True)
class MessageSpec:
    """One row of the message table.

    Parameters
    ----------
    name : str
        Upper-case name, e.g. ``"SAMPLE"``; the C enum is ``MSG_SAMPLE``.
    code : int
        The ``type`` byte on the wire.
    direction : str
        ``"board"`` (board → host) or ``"host"`` (host → board).
    fields : tuple of Field
        The body, in wire order.
    doc : str
        What the message means; copied into the C header.
    """

    name: str
    code: int
    direction: str
    fields: tuple[Field, ...]
    doc: str

    @cached_property
    def body(self) -> struct.Struct:
        """The body's :class:`struct.Struct` (little-endian, packed)."""
        parts = []
        for f in self.fields:
            code = _CTYPES[f.ctype][0]
            parts.append(f"{f.count}s" if code == "s" else (code * f.count))
        return struct.Struct("<" + "".join(parts))

    @cached_property
    def payload_size(self) -> int:
        """Bytes from the version byte to the CRC, inclusive."""
        return HEADER.size + self.body.size + CRC.size

    def dtype(self) -> np.dtype:
        """numpy dtype of the whole payload (header, body, crc), packed little-endian."""
        items = [("version", "u1"), ("type", "u1"), ("seq", "<u2")]
        for f in self.fields:
            np_code = _CTYPES[f.ctype][1]
            if f.ctype == "char":
                items.append((f.name, f"S{f.count}"))
            elif f.count == 1:
                items.append((f.name, np_code))
            else:
                items.append((f.name, np_code, (f.count,)))
        items.append(("crc", "<u2"))
        return np.dtype(items)


_F = Field
MESSAGES: dict[str, MessageSpec] = {
    m.name: m
    for m in (
        MessageSpec(
            "HELLO",
            0x01,
            "board",
            (
                _F("firmware", "char", 12, "firmware name, NUL-padded ASCII"),
                _F("fw_version", "uint8_t", 3, "major, minor, patch"),
                _F("protocol", "uint8_t", 1, "PROTOCOL_VERSION the firmware speaks"),
                _F("board_id", "uint32_t", 1, "serial number of the board"),
                _F("adc_bits", "uint8_t", 1, "ADC resolution [bits]"),
                _F("n_channels", "uint8_t", 1, "number of tendon channels (3)"),
                _F("rate_min_hz", "uint16_t", 1, "slowest stream rate [Hz]"),
                _F("rate_max_hz", "uint16_t", 1, "fastest stream rate [Hz]"),
            ),
            "Sent once at boot and on GET_HELLO.",
        ),
        MessageSpec(
            "SAMPLE",
            0x02,
            "board",
            (
                _F("t_us", "uint32_t", 1, "board time [us], wraps after 2^32"),
                _F("counts", "uint16_t", 3, "ADC counts of tendons 1, 2, 3"),
                _F("motors", "int16_t", 3, "applied duties [1/DUTY_FULL_SCALE]"),
                _F("flags", "uint8_t", 1, "FLAG_* bits"),
            ),
            "One reading of the three channels, sent at the stream rate.",
        ),
        MessageSpec(
            "PONG",
            0x03,
            "board",
            (
                _F("token", "uint32_t", 1, "copied from PING"),
                _F("t_us", "uint32_t", 1, "board time [us]"),
            ),
            "Answer to PING.",
        ),
        MessageSpec(
            "ERROR",
            0x04,
            "board",
            (
                _F("code", "uint8_t", 1, "ERR_* code"),
                _F("offending_type", "uint8_t", 1, "type byte of the frame refused"),
            ),
            "The board refused a frame.",
        ),
        MessageSpec(
            "SET_MOTORS",
            0x10,
            "host",
            (_F("duties", "int16_t", 3, "signed duty per motor, +pulls [1/DUTY_FULL_SCALE]"),),
            "Set the three motor duties; also feeds the watchdog.",
        ),
        MessageSpec(
            "STREAM",
            0x11,
            "host",
            (
                _F("enable", "uint8_t", 1, "1 start, 0 stop"),
                _F("rate_hz", "uint16_t", 1, "sample rate [Hz]"),
            ),
            "Start or stop streaming SAMPLE frames.",
        ),
        MessageSpec(
            "PING",
            0x12,
            "host",
            (_F("token", "uint32_t", 1, "any number, echoed in PONG"),),
            "Ask for a PONG; feeds the watchdog.",
        ),
        MessageSpec("STOP_ALL", 0x13, "host", (), "Stop every motor now."),
        MessageSpec("GET_HELLO", 0x14, "host", (), "Ask for HELLO again."),
    )
}
BY_CODE: dict[int, MessageSpec] = {m.code: m for m in MESSAGES.values()}

FLAGS = {
    "WATCHDOG": (0x01, "the watchdog stopped the motors (cleared by SET_MOTORS)"),
    "LIMIT_1": (0x02, "tendon 1 is at a travel limit"),
    "LIMIT_2": (0x04, "tendon 2 is at a travel limit"),
    "LIMIT_3": (0x08, "tendon 3 is at a travel limit"),
    "OVERRUN": (0x10, "the board could not keep the requested rate"),
}
FLAG_WATCHDOG = FLAGS["WATCHDOG"][0]
FLAG_LIMITS = (FLAGS["LIMIT_1"][0], FLAGS["LIMIT_2"][0], FLAGS["LIMIT_3"][0])
FLAG_OVERRUN = FLAGS["OVERRUN"][0]
FLAG_MASK = sum(bit for bit, _ in FLAGS.values())
"""Every bit a SAMPLE's ``flags`` may carry."""
DEFAULT_RATE_MIN_HZ = 1
"""The slowest stream rate assumed before a HELLO says it [Hz]."""

ERRORS = {
    "BAD_LENGTH": (1, "the body length does not match the type"),
    "UNKNOWN_TYPE": (2, "no such message type"),
    "BAD_VERSION": (3, "the frame's protocol version is not PROTOCOL_VERSION"),
    "BAD_RATE": (4, "stream rate outside [rate_min_hz, rate_max_hz]"),
    "BAD_DUTY": (5, "a duty outside [-DUTY_FULL_SCALE, DUTY_FULL_SCALE]"),
}
ERROR_NAMES = {code: name for name, (code, _) in ERRORS.items()}

SAMPLE = MESSAGES["SAMPLE"]
SAMPLE_DTYPE = SAMPLE.dtype()
MAX_FRAME = MAX_PAYLOAD + MAX_PAYLOAD // 254 + 2
"""Largest encoded frame, delimiter included [bytes]."""


class Message(NamedTuple):
    """A decoded frame that is not a SAMPLE (SAMPLEs come out as arrays)."""

    name: str
    seq: int
    fields: dict[str, Any]


def encode(name: str, seq: int = 0, **fields: Any) -> bytes:
    """Encode one message as a frame ready for the wire (delimiter included).

    Parameters
    ----------
    name : str
        A key of :data:`MESSAGES`.
    seq : int
        Sender's frame number; taken modulo 2**16.
    **fields
        One value per field of the body; arrays as sequences, ``char`` fields as str or
        bytes.

    Returns
    -------
    bytes
        ``COBS(payload) + b"\\x00"``.
    """
    spec = MESSAGES.get(name)
    if spec is None:
        raise ValueError(f"unknown message {name!r}, expected one of {sorted(MESSAGES)}")
    expected = {f.name for f in spec.fields}
    if set(fields) != expected:
        missing, extra = sorted(expected - set(fields)), sorted(set(fields) - expected)
        raise ValueError(f"{name} needs fields {sorted(expected)}: missing {missing}, "
                         f"unknown {extra}")  # fmt: skip
    values: list[Any] = []
    for f in spec.fields:
        v = fields[f.name]
        try:
            if f.ctype == "char":
                values.append(v.encode("ascii") if isinstance(v, str) else bytes(v))
            elif f.count == 1:
                values.append(int(v))
            else:
                seq_v = [int(x) for x in np.asarray(v).reshape(-1)]
                if len(seq_v) != f.count:
                    raise ValueError(f"needs {f.count} values, got {len(seq_v)}")
                values.extend(seq_v)
        except (TypeError, ValueError, UnicodeEncodeError) as e:
            raise ValueError(f"{name}.{f.name} = {v!r}: {e}") from None
    try:
        body = spec.body.pack(*values)
    except struct.error as e:
        raise ValueError(f"{name}: a value does not fit its field ({e})") from None
    head = HEADER.pack(PROTOCOL_VERSION, spec.code, seq & 0xFFFF) + body
    return cobs.encode(head + CRC.pack(binascii.crc_hqx(head, CRC_INIT))) + b"\x00"


_SAMPLE_PACK = struct.Struct("<BBHI3H3hB")


def encode_sample(seq: int, t_us: int, counts, motors, flags: int) -> bytes:
    """``encode("SAMPLE", ...)`` without the generic checks, for the mock's hot path."""
    c0, c1, c2 = (int(c) for c in counts)
    m0, m1, m2 = (int(m) for m in motors)
    head = _SAMPLE_PACK.pack(PROTOCOL_VERSION, SAMPLE.code, seq & 0xFFFF, t_us, c0, c1, c2,
                             m0, m1, m2, flags)  # fmt: skip
    return cobs.encode(head + CRC.pack(binascii.crc_hqx(head, CRC_INIT))) + b"\x00"


def _unpack_message(spec: MessageSpec, payload: bytes) -> Message:
    seq = HEADER.unpack_from(payload)[2]
    raw = spec.body.unpack_from(payload, HEADER.size)
    out: dict[str, Any] = {}
    i = 0
    for f in spec.fields:
        if f.ctype == "char":
            out[f.name] = raw[i].rstrip(b"\x00").decode("ascii", "replace")
            i += 1
        elif f.count == 1:
            out[f.name] = raw[i]
            i += 1
        else:
            out[f.name] = tuple(raw[i : i + f.count])
            i += f.count
    return Message(spec.name, seq, out)


class Decoded(NamedTuple):
    """What one :meth:`Decoder.feed` call found."""

    samples: np.ndarray
    """SAMPLE payloads as a structured array of :data:`SAMPLE_DTYPE`, in arrival order."""
    messages: list[Message]
    """Every other valid frame, in arrival order."""
    rejected: list[tuple[str, int]]
    """(ERRORS key, type byte) of frames with a good CRC that could not be used."""


class Decoder:
    """Turn a byte stream into messages; never raises on bad input.

    Bytes are split on the 0x00 delimiter in bulk; each piece is COBS-decoded and its
    CRC checked by C code (``cobs``, ``binascii``); SAMPLE frames are then read in one
    ``numpy.frombuffer``. A damaged frame is counted and dropped, and decoding carries
    on at the next delimiter. Every count is a function of the bytes alone, never of how
    they were split into :meth:`feed` calls.

    With ``check`` (the default), a frame that passes the CRC must also make sense:

    - an exact repeat of the frame just before it (same seq, same payload) is dropped;
    - a SAMPLE must fit the limits of the last HELLO: every duty within
      ±:data:`DUTY_FULL_SCALE`, counts below ``2**adc_bits``, channels past
      ``n_channels`` empty, only the bits of :data:`FLAGS`;
    - its ``t_us`` must move forward from the last sample accepted by at most
      ``Δseq / rate_min_hz`` (+10 %): a clock wrap is a small step modulo 2**32, so only
      a previous time near 2**32 followed by one near 0 is taken as one. A sample that
      jumps (a stream resumed after a pause, a board reset whose HELLO was lost) is held
      back until the next one: if that one follows on from it, both are delivered, if
      it follows on from the earlier samples, the one that jumped is refused.

    Random damage gets past a 16-bit CRC about 7 times per million damaged frames;
    these checks keep such a frame's values out of the data. Without ``check`` the
    decoder is a bare framing layer (the firmware model's view of host frames).

    Attributes
    ----------
    stats : dict
        ``bytes``, ``frames`` (valid), ``crc_errors``, ``cobs_errors`` (not valid COBS),
        ``length_errors`` (wrong size for the type or too long), ``version_errors``,
        ``unknown_types``, ``seq_gaps`` (frames missing by the sender's numbers),
        ``seq_restarts`` (a number stepping back: the sender restarted),
        ``resyncs`` (times a damaged stretch was skipped to the next delimiter),
        ``duplicates`` (exact repeats dropped), ``implausible_samples`` (SAMPLEs with a
        good CRC refused for their values or their time).
    foreign_version : int or None
        The last protocol version seen that is not :data:`PROTOCOL_VERSION`.
    """

    def __init__(self, check: bool = True) -> None:
        self.check = check
        self._rest = b""
        self._overlong = False  # the frame now arriving is already too long: skip to 0x00
        self._last_seq: int | None = None
        self._last_payload: bytes | None = None
        self._limits: tuple[int, int, float] | None = None  # adc_bits, n_channels, period
        self._t_ref: tuple[int, int] | None = None  # (t_us, seq) of the last sample accepted
        self._suspect: tuple[bytes, int, int] | None = None  # a sample that jumped, held
        self.foreign_version: int | None = None
        self.stats = dict.fromkeys(
            (
                "bytes",
                "frames",
                "crc_errors",
                "cobs_errors",
                "length_errors",
                "version_errors",
                "unknown_types",
                "seq_gaps",
                "seq_restarts",
                "resyncs",
                "duplicates",
                "implausible_samples",
            ),
            0,
        )

    @property
    def pending(self) -> bytes:
        """Bytes of a frame begun but not yet ended by its delimiter."""
        return self._rest

    def feed(self, data: bytes) -> Decoded:
        """Decode every complete frame in ``self``'s leftover bytes + ``data``."""
        st = self.stats
        st["bytes"] += len(data)
        *ended, tail = data.split(b"\x00")
        rest, overlong = self._rest, self._overlong
        if ended:
            if overlong:  # this delimiter ends a stretch counted when it grew too long
                ended[0], overlong = b"", False
            else:
                ended[0] = rest + ended[0]
            rest = b""
        payloads = []
        bad = 0
        decode, crc = cobs.decode, binascii.crc_hqx
        for piece in ended:
            if not piece:  # back-to-back delimiters: nothing lost
                continue
            if len(piece) > MAX_FRAME:
                st["length_errors"] += 1
                bad += 1
                continue
            try:
                p = decode(piece)
            except cobs.DecodeError:
                st["cobs_errors"] += 1
                bad += 1
                continue
            if len(p) < HEADER.size + CRC.size or crc(p[:-2], CRC_INIT) != int.from_bytes(
                p[-2:], "little"
            ):
                st["crc_errors"] += 1
                bad += 1
                continue
            payloads.append(p)
        st["resyncs"] += bad
        if not overlong:
            rest += tail
            if len(rest) > MAX_FRAME:  # garbage without a delimiter: do not hoard it
                st["length_errors"] += 1
                st["resyncs"] += 1
                rest, overlong = b"", True
        self._rest, self._overlong = rest, overlong
        return self._parse(payloads)

    def _parse(self, payloads: list[bytes]) -> Decoded:
        st = self.stats
        samples: list[bytes] = []
        messages: list[Message] = []
        rejected: list[tuple[str, int]] = []
        segment: list[bytes] = []  # SAMPLE payloads since the last HELLO (or this call)
        order: list[int] = []  # seq of a message, or -1 - i for segment[i]
        seqs: list[int] = []

        def flush() -> None:
            kept, released = self._check_samples(segment)
            if len(order) == len(segment) and not released and kept.all():  # samples only
                samples.extend(segment)
                seqs.extend(p[2] | (p[3] << 8) for p in segment)
                segment.clear()
                order.clear()
                return
            for k in order:
                if k >= 0:
                    seqs.append(k)
                    continue
                i = -1 - k
                if i in released:  # a held sample this one confirmed comes first
                    samples.append(released[i])
                if kept[i]:
                    samples.append(segment[i])
                    seqs.append(segment[i][2] | (segment[i][3] << 8))
            segment.clear()
            order.clear()

        for p in payloads:
            if p[0] != PROTOCOL_VERSION:
                st["version_errors"] += 1
                self.foreign_version = p[0]
                rejected.append(("BAD_VERSION", p[1]))
                continue
            spec = BY_CODE.get(p[1])
            if spec is None:
                st["unknown_types"] += 1
                rejected.append(("UNKNOWN_TYPE", p[1]))
                continue
            if len(p) != spec.payload_size:
                st["length_errors"] += 1
                rejected.append(("BAD_LENGTH", p[1]))
                continue
            if self.check and spec.name != "HELLO":
                # a board that reboots says the very same HELLO again: that is news
                if p == self._last_payload:
                    st["duplicates"] += 1
                    continue
                self._last_payload = p
            elif spec.name == "HELLO":
                self._last_payload = None
            if spec is SAMPLE:
                order.append(-1 - len(segment))
                segment.append(p)
                continue
            st["frames"] += 1
            m = _unpack_message(spec, p)
            if spec.name == "HELLO":  # a (re)booted sender starts counting again
                flush()
                self._count_gaps(seqs)
                seqs, self._last_seq = [], None
                self._new_board(m.fields)
            messages.append(m)
            order.append(m.seq)
        flush()
        self._count_gaps(seqs)
        arr = np.frombuffer(b"".join(samples), dtype=SAMPLE_DTYPE)
        st["frames"] += len(arr)
        return Decoded(arr, messages, rejected)

    def _new_board(self, hello: dict[str, Any]) -> None:
        """A HELLO: its limits from now on, and a clock that starts again."""
        if not self.check:
            return
        if self._suspect is not None:  # it jumped, and nothing came to vouch for it
            self.stats["implausible_samples"] += 1
        self._suspect, self._t_ref = None, None
        bits, n, rate_min = hello["adc_bits"], hello["n_channels"], hello["rate_min_hz"]
        if 1 <= bits <= 16 and 1 <= n <= SAMPLE_DTYPE["counts"].shape[0] and rate_min:
            self._limits = (bits, n, 1e6 / rate_min)  # (one that makes no sense changes none)

    def _check_samples(self, payloads: list[bytes]) -> tuple[np.ndarray, dict[int, bytes]]:
        """Which of ``payloads`` (in order) to deliver, and held ones released before them."""
        n = len(payloads)
        if not n or not self.check:
            return np.ones(n, dtype=bool), {}
        s = np.frombuffer(b"".join(payloads), dtype=SAMPLE_DTYPE)
        motors = s["motors"].astype(np.int32)
        ok = np.all(np.abs(motors) <= DUTY_FULL_SCALE, axis=1)
        ok &= (s["flags"] & (0xFF ^ FLAG_MASK)) == 0
        period = 1e6 / DEFAULT_RATE_MIN_HZ
        if self._limits is not None:
            bits, n_ch, period = self._limits
            ok &= np.all(s["counts"] < (1 << bits), axis=1)
            ok &= ~np.any(s["counts"][:, n_ch:], axis=1) & ~np.any(motors[:, n_ch:], axis=1)
        self.stats["implausible_samples"] += int(n - ok.sum())
        idx = np.flatnonzero(ok)
        t = s["t_us"][idx].astype(np.int64)
        q = s["seq"][idx].astype(np.int64)
        released: dict[int, bytes] = {}
        if not len(idx):
            return ok, released
        if self._suspect is None and self._t_ref is not None:  # the usual case, in bulk
            t_prev = np.concatenate([[self._t_ref[0]], t[:-1]])
            q_prev = np.concatenate([[self._t_ref[1]], q[:-1]])
            if np.all(_follows(t_prev, q_prev, t, q, period)):
                self._t_ref = (int(t[-1]), int(q[-1]))
                return ok, released
        for i, ti, qi in zip(idx.tolist(), t.tolist(), q.tolist(), strict=True):
            sus = self._suspect
            if self._t_ref is None or _follows(*self._t_ref, ti, qi, period):
                if sus is not None:  # the one that jumped was wrong
                    self.stats["implausible_samples"] += 1
                self._suspect, self._t_ref = None, (ti, qi)
            elif sus is not None and _follows(sus[1], sus[2], ti, qi, period):
                released[i] = sus[0]  # it jumped, and this one follows on: both are real
                self._suspect, self._t_ref = None, (ti, qi)
            else:
                if sus is not None:
                    self.stats["implausible_samples"] += 1
                self._suspect = (payloads[i], ti, qi)
                ok[i] = False
        return ok, released

    def _count_gaps(self, seqs: list[int]) -> None:
        if not seqs:
            return
        s = np.asarray(seqs, dtype=np.int64)
        if self._last_seq is not None:
            s = np.concatenate([[self._last_seq], s])
        gaps = (np.diff(s) - 1) & 0xFFFF
        jumps = gaps >= 0x8000  # a repeat or a jump back: a restart, not lost frames
        self.stats["seq_gaps"] += int(gaps[~jumps].sum())
        self.stats["seq_restarts"] += int(jumps.sum())
        self._last_seq = seqs[-1]


def _follows(t0, q0, t1, q1, period_us: float):
    """Whether a sample at (t1 [µs], seq q1) can follow one at (t0, q0) on a running
    stream: forward in time (modulo the 2**32 wrap) by at most the slowest period per
    frame between them, +10 %."""
    dt = (t1 - t0) % (1 << 32)
    dq = (q1 - q0) % (1 << 16)
    return (dt > 0) & (dt <= dq * period_us * 1.1)


def frame_size(name: str) -> int:
    """Bytes one ``name`` frame takes on the wire, COBS overhead and delimiter included."""
    n = MESSAGES[name].payload_size
    return n + n // 254 + 2


# ---------------------------------------------------------------------------- C header


def c_header() -> str:
    """The firmware's ``protocol.h``, generated from :data:`MESSAGES`."""
    out = [
        "/* protocol.h -- GENERATED by `python -m origami_lab.rig --header`.",
        " * Do not edit: change origami_lab/rig/wire.py and regenerate.",
        " *",
        " * Frame: COBS(payload) then 0x00. Payload, little-endian, packed:",
        " *   uint8 version | uint8 type | uint16 seq | body | uint16 crc",
        f" * CRC: {CRC_NAME} (poly 0x1021, init 0x{CRC_INIT:04X}, no reflection,",
        ' *   no final xor; check 0x29B1 for "123456789") over version..body.',
        " *   avr-libc: crc = _crc_xmodem_update(crc, byte) starting from 0xFFFF.",
        " */",
        "#ifndef ORIGAMI_RIG_PROTOCOL_H",
        "#define ORIGAMI_RIG_PROTOCOL_H",
        "",
        "#include <stdint.h>",
        "",
        f"#define ORIGAMI_PROTOCOL_VERSION {PROTOCOL_VERSION}",
        f"#define ORIGAMI_CRC_INIT 0x{CRC_INIT:04X}u",
        f"#define ORIGAMI_DUTY_FULL_SCALE {DUTY_FULL_SCALE}",
        f"#define ORIGAMI_WATCHDOG_MS {WATCHDOG_MS}",
        f"#define ORIGAMI_MAX_PAYLOAD {MAX_PAYLOAD}",
        "",
        "/* message types */",
    ]
    for m in MESSAGES.values():
        out.append(f"#define MSG_{m.name} 0x{m.code:02X} /* {m.direction}: {m.doc} */")
    out += ["", "/* SAMPLE flags */"]
    for name, (bit, doc) in FLAGS.items():
        out.append(f"#define FLAG_{name} 0x{bit:02X} /* {doc} */")
    out += ["", "/* ERROR codes */"]
    for name, (code, doc) in ERRORS.items():
        out.append(f"#define ERR_{name} {code} /* {doc} */")
    out += [
        "",
        "typedef struct __attribute__((packed)) {",
        "  uint8_t version;",
        "  uint8_t type;",
        "  uint16_t seq;",
        "} origami_header_t;",
    ]
    for m in MESSAGES.values():
        if not m.fields:
            continue
        out += ["", f"/* {m.name}: {m.doc} */", "typedef struct __attribute__((packed)) {"]
        for f in m.fields:
            dim = f"[{f.count}]" if f.count > 1 or f.ctype == "char" else ""
            out.append(f"  {f.ctype} {f.name}{dim}; /* {f.doc} */")
        out.append(f"}} origami_{m.name.lower()}_t;")
    out += ["", "/* body sizes [bytes]; payload = 4 + body + 2 */"]
    for m in MESSAGES.values():
        out.append(f"#define ORIGAMI_{m.name}_BODY_SIZE {m.body.size}")
    out += ["", "#endif /* ORIGAMI_RIG_PROTOCOL_H */", ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    """``python -m origami_lab.rig --header [PATH]``: print or write protocol.h."""
    p = argparse.ArgumentParser(prog="python -m origami_lab.rig", description=__doc__)
    p.add_argument(
        "--header",
        nargs="?",
        const="-",
        metavar="PATH",
        help="write the C header to PATH (default: stdout)",
    )
    args = p.parse_args(argv)
    if args.header is None:
        p.print_help()
        return 2
    text = c_header()
    if args.header == "-":
        sys.stdout.write(text)
    else:
        with open(args.header, "w", encoding="ascii", newline="\n") as f:
            f.write(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
