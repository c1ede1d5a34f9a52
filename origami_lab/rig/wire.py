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
import functools
import struct
import sys
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np
from cobs import cobs

PROTOCOL_VERSION = 2
"""Bumped whenever a layout in :data:`MESSAGES` changes. 2: the channel count is the
board's (HELLO ``n_channels`` sizes SAMPLE and SET_MOTORS), HELLO declares the readout
(``adc_ref_mv``, ``chain``), ``flags`` is 16 bits with a limit bit per channel."""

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
    per_channel: bool = False
    """One value per channel: ``count`` is the table's channel count."""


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


N_CHANNELS = 3
"""The default channel count: the paper's three tendons. A board declares its own in
HELLO (``n_channels``); SAMPLE and SET_MOTORS carry one value per channel."""
MAX_CHANNELS = 9
"""Most channels a board may declare (the flags word has a limit bit for each): three
stacked modules of three tendons (issue 14)."""

CHAINS = {"unknown": 0, "paper": 1, "amplified": 2}
"""Readout circuit ids a HELLO may declare (``chain``): 0 says nothing (a board that does
not know), ``paper`` the paper's bridge straight into the ADC, ``amplified`` the kit's
3.3 V bridge and AD623 per tendon (hardware/bridge.md). The host builds its
counts → ohms chain from it: :func:`origami_lab.rig.readout.chain_for_hello`."""
CHAIN_NAMES = {code: name for name, code in CHAINS.items()}

_F = Field


def _hello_fields(version: int) -> tuple[Field, ...]:
    head = (
        _F("firmware", "char", 12, "firmware name, NUL-padded ASCII"),
        _F("fw_version", "uint8_t", 3, "major, minor, patch"),
        _F("protocol", "uint8_t", 1, "PROTOCOL_VERSION the firmware speaks"),
        _F("board_id", "uint32_t", 1, "serial number of the board"),
        _F("adc_bits", "uint8_t", 1, "ADC resolution [bits]"),
    )
    readout = (
        _F("adc_ref_mv", "uint16_t", 1, "ADC reference voltage [mV]"),
        _F("chain", "uint8_t", 1, "readout circuit behind the ADC: CHAIN_* id"),
    )
    tail = (
        _F("n_channels", "uint8_t", 1, "number of tendon channels, ORIGAMI_N_CHANNELS"),
        _F("rate_min_hz", "uint16_t", 1, "slowest stream rate [Hz]"),
        _F("rate_max_hz", "uint16_t", 1, "fastest stream rate [Hz]"),
    )
    return head + (readout if version >= 2 else ()) + tail


@functools.lru_cache(maxsize=32)
def message_table(n_channels: int = N_CHANNELS, version: int = PROTOCOL_VERSION
                  ) -> dict[str, MessageSpec]:  # fmt: skip
    """The message table of a board with ``n_channels`` channels, in protocol ``version``.

    Only SAMPLE and SET_MOTORS depend on the channel count (one value per channel).
    Version 1 (recordings made before 2, always 3 channels) had no ``adc_ref_mv`` and
    ``chain`` in HELLO and an 8-bit ``flags`` (:data:`FLAGS_V1`); :func:`upgrade_v1`
    rewrites its frames in the current layout.
    """
    n = int(n_channels)
    if not 1 <= n <= MAX_CHANNELS:
        raise ValueError(f"n_channels must be in [1, {MAX_CHANNELS}], got {n_channels!r}")
    if version not in (1, PROTOCOL_VERSION) or (version == 1 and n != 3):
        raise ValueError(f"no message table for protocol {version} with {n} channels")
    flags = "uint16_t" if version >= 2 else "uint8_t"
    specs = (
        MessageSpec(
            "HELLO", 0x01, "board", _hello_fields(version), "Sent once at boot and on GET_HELLO."
        ),
        MessageSpec(
            "SAMPLE",
            0x02,
            "board",
            (
                _F("t_us", "uint32_t", 1, "board time [us], wraps after 2^32"),
                _F("counts", "uint16_t", n, "ADC counts of tendons 1 .. N", True),
                _F("motors", "int16_t", n, "applied duties [1/DUTY_FULL_SCALE]", True),
                _F("flags", flags, 1, "FLAG_* bits"),
            ),
            "One reading of every channel, sent at the stream rate.",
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
            (
                _F(
                    "duties",
                    "int16_t",
                    n,
                    "signed duty per motor, +pulls [1/DUTY_FULL_SCALE]",
                    True,
                ),
            ),
            "Set every motor's duty; also feeds the watchdog.",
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
    return {m.name: m for m in specs}


MESSAGES: dict[str, MessageSpec] = message_table()
"""The table of a board with the default :data:`N_CHANNELS`."""
BY_CODE: dict[int, MessageSpec] = {m.code: m for m in MESSAGES.values()}

FLAGS = {
    "WATCHDOG": (0x0001, "the watchdog stopped the motors (cleared by SET_MOTORS)"),
    "OVERRUN": (0x0002, "the board could not keep the requested rate"),
    **{
        f"LIMIT_{k + 1}": (0x0004 << k, f"tendon {k + 1} is at a travel limit")
        for k in range(MAX_CHANNELS)
    },
}
FLAG_WATCHDOG = FLAGS["WATCHDOG"][0]
FLAG_OVERRUN = FLAGS["OVERRUN"][0]
FLAG_LIMITS = tuple(FLAGS[f"LIMIT_{k + 1}"][0] for k in range(MAX_CHANNELS))
"""``FLAG_LIMITS[i]``: tendon i + 1 sits on an end-stop."""


def flag_mask(n_channels: int = N_CHANNELS) -> int:
    """Every bit a SAMPLE's ``flags`` may carry on a board of ``n_channels``."""
    return FLAG_WATCHDOG | FLAG_OVERRUN | sum(FLAG_LIMITS[:n_channels])


FLAG_MASK = flag_mask()
"""Every bit a SAMPLE's ``flags`` may carry (3 channels)."""
FLAGS_V1 = {"WATCHDOG": 0x01, "LIMIT_1": 0x02, "LIMIT_2": 0x04, "LIMIT_3": 0x08,
            "OVERRUN": 0x10}  # fmt: skip
"""The 8-bit flags of protocol 1, for :func:`upgrade_v1`."""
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


def frame_dtype(n_channels: int = N_CHANNELS) -> np.dtype:
    """numpy dtype of a SAMPLE payload on the wire (header, body, crc) of ``n_channels``."""
    return message_table(n_channels)["SAMPLE"].dtype()


SAMPLE_FRAME_DTYPE = frame_dtype()
"""A SAMPLE payload as it travels (3 channels): what :class:`Decoder` hands out."""


@functools.lru_cache(maxsize=16)
def sample_dtype(n_channels: int = N_CHANNELS) -> np.dtype:
    """What the host reads (:meth:`Rig.read`): board time ``t`` [s], ``counts`` (n),
    applied ``motors`` (n) in [-1, 1] (+ pulls), the board's ``seq``, the ``FLAG_*`` bits."""
    n = int(n_channels)
    return np.dtype([("t", "f8"), ("counts", "u2", (n,)), ("motors", "f8", (n,)),
                     ("seq", "u2"), ("flags", "u2")])  # fmt: skip


SAMPLE_DTYPE = sample_dtype()
"""The host's sample rows for the default 3 channels (:func:`sample_dtype`)."""

MAX_FRAME = MAX_PAYLOAD + MAX_PAYLOAD // 254 + 2
"""Largest encoded frame, delimiter included [bytes]."""


class Message(NamedTuple):
    """A decoded frame that is not a SAMPLE (SAMPLEs come out as arrays)."""

    name: str
    seq: int
    fields: dict[str, Any]


_CHANNEL_FIELD = {"SAMPLE": "counts", "SET_MOTORS": "duties"}
"""The field whose length is the channel count, in the messages sized by it."""
_DEFAULTS = {"HELLO": {"adc_ref_mv": 5000, "chain": CHAINS["unknown"]}}
"""Fields a sender may leave out: a HELLO that declares no readout says 5 V, unknown."""


def encode(name: str, seq: int = 0, *, version: int = PROTOCOL_VERSION,
           channels: int | None = None, **fields: Any) -> bytes:  # fmt: skip
    """Encode one message as a frame ready for the wire (delimiter included).

    Parameters
    ----------
    name : str
        A key of :data:`MESSAGES`.
    seq : int
        Sender's frame number; taken modulo 2**16.
    version : int
        Protocol version to write (1 only to build recordings of the old layout).
    channels : int, optional
        The board's channel count; SAMPLE and SET_MOTORS then need exactly that many
        values. Default: as many as their ``counts`` or ``duties`` have.
    **fields
        One value per field of the body; arrays as sequences, ``char`` fields as str or
        bytes. SAMPLE and SET_MOTORS take as many channels as their ``counts`` or
        ``duties`` have (1 … :data:`MAX_CHANNELS`).

    Returns
    -------
    bytes
        ``COBS(payload) + b"\\x00"``.
    """
    if name not in MESSAGES:
        raise ValueError(f"unknown message {name!r}, expected one of {sorted(MESSAGES)}")
    n = N_CHANNELS if channels is None else int(channels)
    if channels is None and name in _CHANNEL_FIELD and _CHANNEL_FIELD[name] in fields:
        n = int(np.size(fields[_CHANNEL_FIELD[name]]))
        if not 1 <= n <= MAX_CHANNELS:
            raise ValueError(f"{name}.{_CHANNEL_FIELD[name]} needs 1 to {MAX_CHANNELS} "
                             f"values (one per channel), got {n}")  # fmt: skip
    spec = message_table(n, version)[name]
    if version >= 2:
        fields = {**_DEFAULTS.get(name, {}), **fields}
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
    head = HEADER.pack(version, spec.code, seq & 0xFFFF) + body
    return cobs.encode(head + CRC.pack(binascii.crc_hqx(head, CRC_INIT))) + b"\x00"


@functools.lru_cache(maxsize=16)
def _sample_pack(n: int) -> struct.Struct:
    return struct.Struct("<" + HEADER.format[1:] + message_table(n)["SAMPLE"].body.format[1:])


def encode_sample(seq: int, t_us: int, counts, motors, flags: int) -> bytes:
    """``encode("SAMPLE", ...)`` without the generic checks, for the mock's hot path;
    as many channels as ``counts`` has."""
    counts = [int(c) for c in counts]
    head = _sample_pack(len(counts)).pack(PROTOCOL_VERSION, SAMPLE.code, seq & 0xFFFF, t_us,
                                          *counts, *(int(m) for m in motors), flags)  # fmt: skip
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
    """SAMPLE payloads as a structured array of :func:`frame_dtype` (the decoder's
    channel count), in arrival order."""
    messages: list[Message]
    """Every other valid frame, in arrival order."""
    rejected: list[tuple[str, int]]
    """(ERRORS key, type byte) of frames with a good CRC that could not be used."""
    sample_pieces: np.ndarray | None = None
    """With ``Decoder(pieces=True)``: for each sample, the index of the piece of this
    call's ``data.split(b"\\x00")`` that carried it (None otherwise)."""
    message_pieces: np.ndarray | None = None
    """The same for :attr:`messages`."""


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
    decoder is a bare framing layer (the firmware model's view of host frames). With
    ``pieces`` as well, each :meth:`feed` also says which piece of its data (between
    delimiters) each sample and message came from, so that a recording can be timed
    frame by frame in one call (:func:`sample_times`).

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

    def __init__(self, check: bool = True, n_channels: int = N_CHANNELS, *,
                 pieces: bool = False) -> None:  # fmt: skip
        if pieces and check:
            raise ValueError("pieces=True needs check=False (checked samples can be held back)")
        self.check = check
        self._pieces = pieces
        self._set_channels(n_channels)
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

    def _set_channels(self, n: int) -> None:
        self.n_channels = int(n)
        """Channels of the SAMPLE and SET_MOTORS frames decoded now (the last HELLO's)."""
        self._table = message_table(self.n_channels)
        self._by_code = {m.code: m for m in self._table.values()}
        self._sample = self._table["SAMPLE"]
        self._foreign_flags = 0xFFFF ^ flag_mask(self.n_channels)  # bits no SAMPLE may carry
        self.dtype = self._sample.dtype()
        """The :func:`frame_dtype` of the SAMPLE payloads handed out now."""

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
        payloads, where = [], []
        bad = 0
        decode, crc = cobs.decode, binascii.crc_hqx
        for k, piece in enumerate(ended):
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
            where.append(k)
        st["resyncs"] += bad
        if not overlong:
            rest += tail
            if len(rest) > MAX_FRAME:  # garbage without a delimiter: do not hoard it
                st["length_errors"] += 1
                st["resyncs"] += 1
                rest, overlong = b"", True
        self._rest, self._overlong = rest, overlong
        return self._parse(payloads, where)

    def _parse(self, payloads: list[bytes], where: list[int]) -> Decoded:
        st = self.stats
        samples: list[bytes] = []
        messages: list[Message] = []
        rejected: list[tuple[str, int]] = []
        segment: list[bytes] = []  # SAMPLE payloads since the last HELLO (or this call)
        order: list[int] = []  # seq of a message, or -1 - i for segment[i]
        seqs: list[int] = []
        # pieces=True: the piece of each of segment, samples and messages (else unused)
        seg_where: list[int] = []
        sample_where: list[int] = []
        message_where: list[int] = []

        def flush() -> None:
            kept, released = self._check_samples(segment)
            if len(order) == len(segment) and not released and kept.all():  # samples only
                samples.extend(segment)
                sample_where.extend(seg_where)
                seqs.extend(p[2] | (p[3] << 8) for p in segment)
            else:
                for k in order:
                    if k >= 0:
                        seqs.append(k)
                        continue
                    i = -1 - k
                    if i in released:  # a held sample this one confirmed comes first
                        samples.append(released[i])
                    if kept[i]:
                        samples.append(segment[i])
                        sample_where.append(seg_where[i])
                        seqs.append(segment[i][2] | (segment[i][3] << 8))
            segment.clear()
            seg_where.clear()
            order.clear()

        for p, w in zip(payloads, where, strict=True):
            if p[0] != PROTOCOL_VERSION:
                st["version_errors"] += 1
                self.foreign_version = p[0]
                rejected.append(("BAD_VERSION", p[1]))
                continue
            spec = self._by_code.get(p[1])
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
            if spec is self._sample:
                order.append(-1 - len(segment))
                segment.append(p)
                seg_where.append(w)
                continue
            st["frames"] += 1
            m = _unpack_message(spec, p)
            if spec.name == "HELLO":  # a (re)booted sender starts counting again
                flush()
                self._count_gaps(seqs)
                seqs, self._last_seq = [], None
                self._new_board(m.fields)
            messages.append(m)
            message_where.append(w)
            order.append(m.seq)
        flush()
        self._count_gaps(seqs)
        size = self._sample.payload_size
        if any(len(p) != size for p in samples):  # a HELLO changed the channel count
            kept = [p for p in samples if len(p) == size]
            st["implausible_samples"] += len(samples) - len(kept)
            samples = kept  # (never with pieces=True: without checks the count stays)
        arr = np.frombuffer(b"".join(samples), dtype=self.dtype)
        st["frames"] += len(arr)
        if not self._pieces:
            return Decoded(arr, messages, rejected)
        return Decoded(arr, messages, rejected, np.array(sample_where, dtype=np.int64),
                       np.array(message_where, dtype=np.int64))  # fmt: skip

    def _new_board(self, hello: dict[str, Any]) -> None:
        """A HELLO: its limits from now on, and a clock that starts again."""
        if not self.check:
            return
        if self._suspect is not None:  # it jumped, and nothing came to vouch for it
            self.stats["implausible_samples"] += 1
        self._suspect, self._t_ref = None, None
        bits, n, rate_min = hello["adc_bits"], hello["n_channels"], hello["rate_min_hz"]
        if 1 <= bits <= 16 and 1 <= n <= MAX_CHANNELS and rate_min:
            self._limits = (bits, n, 1e6 / rate_min)  # (one that makes no sense changes none)
            self._set_channels(n)

    def _check_samples(self, payloads: list[bytes]) -> tuple[np.ndarray, dict[int, bytes]]:
        """Which of ``payloads`` (in order) to deliver, and held ones released before them."""
        n = len(payloads)
        if not n or not self.check:
            return np.ones(n, dtype=bool), {}
        s = np.frombuffer(b"".join(payloads), dtype=self.dtype)
        motors = s["motors"].astype(np.int32)
        ok = (np.abs(motors) <= DUTY_FULL_SCALE).all(axis=1)
        ok &= (s["flags"] & self._foreign_flags) == 0
        period = 1e6 / DEFAULT_RATE_MIN_HZ
        if self._limits is not None:
            bits, n_ch, period = self._limits
            ok &= (s["counts"] < (1 << bits)).all(axis=1)
            if n_ch < self.n_channels:  # (a HELLO sets both: the frames have no more)
                ok &= ~s["counts"][:, n_ch:].any(axis=1) & ~motors[:, n_ch:].any(axis=1)
        n_ok = int(ok.sum())
        self.stats["implausible_samples"] += n - n_ok
        released: dict[int, bytes] = {}
        if not n_ok:
            return ok, released
        idx = np.flatnonzero(ok) if n_ok < n else np.arange(n)
        t, q = s["t_us"][idx], s["seq"][idx]
        if n_ok > _BULK and self._suspect is None and self._t_ref is not None:
            # the usual case of a long chunk (a replay), in bulk
            t, q = t.astype(np.int64), q.astype(np.int64)
            t_prev = np.concatenate([[self._t_ref[0]], t[:-1]])
            q_prev = np.concatenate([[self._t_ref[1]], q[:-1]])
            if _follows(t_prev, q_prev, t, q, period).all():
                self._t_ref = (int(t[-1]), int(q[-1]))
                return ok, released
        # sample by sample on Python ints (a live chunk holds one or two)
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
        """Count the frames missing between the sender's numbers ``seqs`` (in order)."""
        if not seqs:
            return
        # on plain ints, like the frames' loop in feed (a live chunk holds one or two)
        prev = seqs[:-1] if self._last_seq is None else [self._last_seq, *seqs[:-1]]
        nexts = seqs[1:] if self._last_seq is None else seqs
        gaps = [(b - a - 1) & 0xFFFF for a, b in zip(prev, nexts, strict=True)]
        # a repeat or a jump back (a gap of 0x8000 or more) is a restart, not lost frames
        self.stats["seq_gaps"] += sum(g for g in gaps if g < 0x8000)
        self.stats["seq_restarts"] += sum(g >= 0x8000 for g in gaps)
        self._last_seq = seqs[-1]


_BULK = 16
"""A decoder checks the times of more accepted samples than this on arrays, else on ints."""


def _follows(t0, q0, t1, q1, period_us: float):
    """Whether a sample at (t1 [µs], seq q1) can follow one at (t0, q0) on a running
    stream: forward in time (modulo the 2**32 wrap) by at most the slowest period per
    frame between them, +10 %."""
    dt = (t1 - t0) % (1 << 32)
    dq = (q1 - q0) % (1 << 16)
    return (dt > 0) & (dt <= dq * period_us * 1.1)


def frame_size(name: str, n_channels: int = N_CHANNELS) -> int:
    """Bytes one ``name`` frame takes on the wire, COBS overhead and delimiter included."""
    n = message_table(n_channels)[name].payload_size
    return n + n // 254 + 2


# ----------------------------------------------------------------- host-side samples


class TimeUnwrapper:
    """Board microseconds (uint32, wrapping every 71.6 min) → seconds since boot."""

    def __init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        """A board that booted again: its clock starts from zero."""
        self._wraps = 0
        self._last: int | None = None
        self.last_t = 0.0

    def __call__(self, t_us: np.ndarray) -> np.ndarray:
        """Seconds since boot [s] of the board times ``t_us`` [µs], in arrival order."""
        t = np.asarray(t_us).astype(np.int64)
        if not t.size:
            return np.zeros(0)
        prev = np.empty_like(t)  # the time before each
        prev[0] = t[0] if self._last is None else self._last
        prev[1:] = t[:-1]
        wraps = self._wraps + np.cumsum(t < prev - (1 << 31))
        self._wraps = int(wraps[-1])
        self._last = int(t[-1])
        out = (t + (wraps << 32)) * 1e-6
        self.last_t = float(out[-1])
        return out


def samples_from_wire(s: np.ndarray, unwrap: TimeUnwrapper) -> np.ndarray:
    """Decoded SAMPLE payloads (:func:`frame_dtype`) → host rows (:func:`sample_dtype`)."""
    n = s.dtype["counts"].shape[0]
    rows = np.empty(len(s), dtype=sample_dtype(n))
    if len(s):
        rows["t"] = unwrap(s["t_us"])
    rows["counts"] = s["counts"]
    rows["motors"] = s["motors"] / DUTY_FULL_SCALE
    rows["seq"] = s["seq"]
    rows["flags"] = s["flags"]
    return rows


def sample_times(data: bytes, n_channels: int = N_CHANNELS) -> tuple[np.ndarray, np.ndarray, int]:
    """End offset (after its delimiter) and board time [s] since the first sample of every
    frame in ``data``, and how many are SAMPLE frames: for pacing a replay.

    Frames are read by the same :class:`Decoder` (without the plausibility checks, so
    that every frame keeps its place) and timed by the same :class:`TimeUnwrapper` as a
    live rig's; a frame that is not a SAMPLE takes the time of the sample before it.
    ``n_channels`` is the recording's (its HELLO's): a decoder without checks does not
    take it from the HELLO, and SAMPLE frames of another size are not read.
    """
    pieces = data.split(b"\x00")
    ends = np.minimum(np.cumsum([len(p) + 1 for p in pieces]), len(data))
    t = np.full(len(pieces), np.nan)
    # One call for the whole recording (the last piece ended as if by a delimiter);
    # the decoder says which piece each frame came from.
    got = Decoder(check=False, n_channels=n_channels, pieces=True).feed(data + b"\x00")
    hellos = [w for m, w in zip(got.messages, got.message_pieces, strict=True)
              if m.name == "HELLO"]  # fmt: skip
    # the clock starts again at each HELLO: unwrap the samples between two HELLOs apart
    run = np.searchsorted(hellos, got.sample_pieces)
    unwrap = TimeUnwrapper()
    for k in np.unique(run).tolist():
        mine = run == k
        unwrap.reset()
        t[got.sample_pieces[mine]] = unwrap(got.samples["t_us"][mine])
    valid = ~np.isnan(t)
    if valid.any():
        first = np.flatnonzero(valid)[0]
        t[:first] = t[first]
        idx = np.maximum.accumulate(np.where(valid, np.arange(len(t)), 0))
        t = t[idx]
    else:
        t[:] = 0.0
    return ends, t - t[0], int(valid.sum())


def upgrade_v1(data: bytes) -> bytes:
    """A protocol-1 recording's wire bytes rewritten in the current layout.

    Protocol 1 (before the channel count and the readout travelled in HELLO) had three
    channels, no ``adc_ref_mv``/``chain`` in HELLO and 8-bit flags (:data:`FLAGS_V1`).
    Each intact version-1 frame is re-encoded as the same message now (HELLO declares
    5 V and an unknown chain, the flags keep their meaning); every other piece, damaged
    or not, is kept byte for byte, so the decoder still counts what it counted.
    """
    old = message_table(3, 1)
    by_code = {m.code: m for m in old.values()}
    bits = [(FLAGS_V1["WATCHDOG"], FLAG_WATCHDOG), (FLAGS_V1["OVERRUN"], FLAG_OVERRUN)]
    bits += [(FLAGS_V1[f"LIMIT_{k + 1}"], FLAG_LIMITS[k]) for k in range(3)]
    out = []
    for piece in data.split(b"\x00"):
        try:
            p = cobs.decode(piece) if piece else b""
        except cobs.DecodeError:
            p = b""
        spec = by_code.get(p[1]) if len(p) >= HEADER.size + CRC.size else None
        intact = (
            spec is not None
            and p[0] == 1
            and len(p) == spec.payload_size
            and binascii.crc_hqx(p[:-2], CRC_INIT) == int.from_bytes(p[-2:], "little")
        )
        if not intact:
            out.append(piece)
            continue
        m = _unpack_message(spec, p)
        f = dict(m.fields)
        if m.name == "SAMPLE":
            f["flags"] = sum(new for v1, new in bits if f["flags"] & v1)
        elif m.name == "HELLO":
            f["protocol"] = PROTOCOL_VERSION
        out.append(encode(m.name, m.seq, **f)[:-1])
    return b"\x00".join(out)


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
        "/* The channel count (tendons): the one constant a board with more tendons",
        " * changes, here or with -DORIGAMI_N_CHANNELS=N. HELLO declares it to the host. */",
        "#ifndef ORIGAMI_N_CHANNELS",
        f"#define ORIGAMI_N_CHANNELS {N_CHANNELS}",
        "#endif",
        f"#if ORIGAMI_N_CHANNELS < 1 || ORIGAMI_N_CHANNELS > {MAX_CHANNELS}",
        f'#error "ORIGAMI_N_CHANNELS must be 1..{MAX_CHANNELS}"',
        "#endif",
        "",
        "/* readout circuits a HELLO declares (chain) */",
        *(f"#define CHAIN_{name.upper()} {code}" for name, code in CHAINS.items()),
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
            dim = "[ORIGAMI_N_CHANNELS]" if f.per_channel else dim
            out.append(f"  {f.ctype} {f.name}{dim}; /* {f.doc} */")
        out.append(f"}} origami_{m.name.lower()}_t;")
    out += ["", "/* body sizes [bytes]; payload = 4 + body + 2 */"]
    one, two = message_table(1), message_table(2)
    for m in MESSAGES.values():
        per = two[m.name].body.size - one[m.name].body.size
        size = (
            f"({one[m.name].body.size - per} + {per} * ORIGAMI_N_CHANNELS)" if per else m.body.size
        )
        out.append(f"#define ORIGAMI_{m.name}_BODY_SIZE {size}")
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
