"""Wire format: round trips, the generated C header, and a fuzzed decoder."""

from __future__ import annotations

import binascii
import pathlib
import subprocess

import numpy as np
import pytest
from cobs import cobs
from conftest import require_tool
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from origami_lab.rig import wire

ROOT = pathlib.Path(__file__).resolve().parents[1]
HEADER_PATH = ROOT / "hardware" / "firmware" / "origami_rig" / "protocol.h"

_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
}


def _field_strategy(f: wire.Field):
    if f.ctype == "char":
        alphabet = st.characters(min_codepoint=1, max_codepoint=127)
        return st.text(alphabet, max_size=f.count)
    lo, hi = _INT_RANGES[f.ctype]
    one = st.integers(lo, hi)
    return one if f.count == 1 else st.tuples(*[one] * f.count)


@st.composite
def messages(draw):
    spec = draw(st.sampled_from(list(wire.MESSAGES.values())))
    fields = {f.name: draw(_field_strategy(f)) for f in spec.fields}
    return spec.name, draw(st.integers(0, 2**16 - 1)), fields


def _decode_all(data: bytes):
    """Every valid frame as (name, seq, fields), SAMPLEs included, in arrival order."""
    d = wire.Decoder(check=False)  # the framing alone: random fields are not plausible
    out = d.feed(data)
    found = [(m.name, m.seq, m.fields) for m in out.messages]
    for s in out.samples:
        found.append(("SAMPLE", int(s["seq"]), _sample_fields(s)))
    return found, d


def _sample_fields(s) -> dict:
    return {
        "t_us": int(s["t_us"]),
        "counts": tuple(int(c) for c in s["counts"]),
        "motors": tuple(int(m) for m in s["motors"]),
        "flags": int(s["flags"]),
    }


def test_crc_variant_is_ccitt_false():
    # The catalogue's check value of CRC-16/CCITT-FALSE (a.k.a. CRC-16/IBM-3740).
    assert binascii.crc_hqx(b"123456789", wire.CRC_INIT) == 0x29B1


@settings(max_examples=400, deadline=None)
@given(messages())
def test_round_trip_every_message(msg):
    name, seq, fields = msg
    frame = wire.encode(name, seq, **fields)
    assert frame.endswith(b"\x00") and b"\x00" not in frame[:-1]
    assert len(frame) == wire.frame_size(name)
    found, d = _decode_all(frame)
    assert len(found) == 1 and d.stats["frames"] == 1
    got_name, got_seq, got = found[0]
    assert (got_name, got_seq) == (name, seq)
    for f in wire.MESSAGES[name].fields:
        want = fields[f.name]
        assert got[f.name] == (tuple(want) if f.count > 1 and f.ctype != "char" else want)


@given(
    st.integers(0, 2**16 - 1),
    st.integers(0, 2**32 - 1),
    st.tuples(*[st.integers(0, 2**16 - 1)] * 3),
    st.tuples(*[st.integers(-1000, 1000)] * 3),
    st.integers(0, 255),
)
def test_fast_sample_encoder_matches_the_table(seq, t_us, counts, motors, flags):
    assert wire.encode_sample(seq, t_us, counts, motors, flags) == wire.encode(
        "SAMPLE", seq, t_us=t_us, counts=counts, motors=motors, flags=flags
    )


def test_sample_payload_layout_is_little_endian():
    frame = wire.encode(
        "SAMPLE", 0x0102, t_us=0x0A0B0C0D, counts=(1, 2, 0x3FF), motors=(-1, 0, 1000), flags=5
    )
    p = cobs.decode(frame[:-1])
    assert p[:4] == bytes([wire.PROTOCOL_VERSION, 0x02, 0x02, 0x01])
    assert p[4:8] == bytes([0x0D, 0x0C, 0x0B, 0x0A])
    assert p[8:14] == bytes([1, 0, 2, 0, 0xFF, 0x03])
    assert p[14:16] == b"\xff\xff"  # -1 as int16
    assert int.from_bytes(p[-2:], "little") == binascii.crc_hqx(p[:-2], 0xFFFF)


def test_encode_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown message"):
        wire.encode("NOPE")
    with pytest.raises(ValueError, match="needs fields"):
        wire.encode("SET_MOTORS", 0)
    with pytest.raises(ValueError, match="does not fit"):
        wire.encode("SET_MOTORS", 0, duties=(40000, 0, 0))
    with pytest.raises(ValueError, match="needs 3 values"):
        wire.encode("SET_MOTORS", 0, channels=3, duties=(1, 2))


def test_seq_gaps_and_restarts_are_counted():
    seqs = [65533, 65534, 65535, 0, 3, 4]  # wraps cleanly, then loses 1 and 2
    data = b"".join(wire.encode("PING", s, token=s) for s in seqs)
    d = wire.Decoder()
    d.feed(data[:7])  # split mid-frame: the decoder keeps the rest for later
    d.feed(data[7:])
    assert d.stats["frames"] == 6
    assert d.stats["seq_gaps"] == 2
    hello = dict(
        firmware="x",
        fw_version=(1, 0, 0),
        protocol=1,
        board_id=1,
        adc_bits=10,
        n_channels=3,
        rate_min_hz=1,
        rate_max_hz=1000,
    )
    d.feed(wire.encode("HELLO", 0, **hello) + wire.encode("PING", 1, token=0))
    assert d.stats["seq_gaps"] == 2  # a HELLO restarts the count
    d.feed(wire.encode("PING", 1, token=1))  # the same number again, another frame
    assert d.stats["seq_restarts"] == 1


def test_foreign_protocol_version_is_reported_not_parsed():
    payload = bytes([wire.PROTOCOL_VERSION + 1, 0x12, 0, 0]) + b"\x01\x02\x03\x04"
    frame = cobs.encode(payload + binascii.crc_hqx(payload, 0xFFFF).to_bytes(2, "little"))
    d = wire.Decoder()
    out = d.feed(frame + b"\x00")
    assert not out.messages and d.stats["version_errors"] == 1
    assert d.foreign_version == wire.PROTOCOL_VERSION + 1


# ------------------------------------------------------------------- generated header


def test_committed_header_matches_the_table():
    assert HEADER_PATH.read_text(encoding="ascii") == wire.c_header(), (
        "protocol.h is stale: run `python -m origami_lab.rig --header "
        "hardware/firmware/origami_rig/protocol.h`"
    )


_C_CHECK = r"""
#include <stdio.h>
#include <stddef.h>
#include "protocol.h"
static uint16_t crc16(const uint8_t *p, size_t n) {  /* CCITT-FALSE, bit by bit */
  uint16_t crc = ORIGAMI_CRC_INIT;
  while (n--) { crc ^= (uint16_t)(*p++) << 8;
    for (int i = 0; i < 8; i++) crc = crc & 0x8000 ? (crc << 1) ^ 0x1021 : crc << 1; }
  return crc;
}
int main(void) {
  struct __attribute__((packed)) { origami_header_t h; origami_sample_t s; uint16_t crc; } f;
  f.h.version = ORIGAMI_PROTOCOL_VERSION; f.h.type = MSG_SAMPLE; f.h.seq = 0xBEEF;
  f.s.t_us = 123456789u; f.s.counts[0] = 1; f.s.counts[1] = 512; f.s.counts[2] = 1023;
  f.s.motors[0] = -ORIGAMI_DUTY_FULL_SCALE; f.s.motors[1] = 0; f.s.motors[2] = 333;
  f.s.flags = FLAG_WATCHDOG | FLAG_LIMIT_3;
  f.crc = crc16((const uint8_t *)&f, sizeof f - 2);
  for (size_t i = 0; i < sizeof f; i++) printf("%02x", ((const uint8_t *)&f)[i]);
  printf(" %zu %zu %zu %zu\n", sizeof(origami_hello_t), sizeof(origami_set_motors_t),
         sizeof(origami_stream_t), offsetof(origami_sample_t, flags));
  return 0;
}
"""


def test_header_compiles_and_lays_out_the_bytes_python_sends(tmp_path):
    tools = require_tool("gcc")
    src = tmp_path / "check.c"
    src.write_text(_C_CHECK)
    exe = tmp_path / "check"
    subprocess.run(
        [
            tools["gcc"],
            "-std=c99",
            "-Wall",
            "-Werror",
            "-I",
            str(HEADER_PATH.parent),
            str(src),
            "-o",
            str(exe),
        ],
        check=True,
    )
    hexbytes, *sizes = subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True
    ).stdout.split()
    frame = wire.encode(
        "SAMPLE",
        0xBEEF,
        t_us=123456789,
        counts=(1, 512, 1023),
        motors=(-1000, 0, 333),
        flags=wire.FLAG_WATCHDOG | wire.FLAG_LIMITS[2],
    )
    assert bytes.fromhex(hexbytes) == cobs.decode(frame[:-1])
    m = wire.MESSAGES
    assert [int(x) for x in sizes] == [
        m["HELLO"].body.size,
        m["SET_MOTORS"].body.size,
        m["STREAM"].body.size,
        16,
    ]


# ---------------------------------------------------------------------------- fuzzing

FUZZ_VOLUME = {"bytes": 0, "frames": 0}
"""What the fuzz tests fed the decoder; printed when the module ends (run with -s)."""


@pytest.fixture(scope="module", autouse=True)
def _report_fuzz_volume():
    yield
    print(f"\nfuzz volume: {FUZZ_VOLUME['bytes']:,} bytes, {FUZZ_VOLUME['frames']:,} frames")


def _damage(frame: bytes, kind: int, rng: np.random.Generator) -> bytes:
    """Break one encoded frame (delimiter included) in one of four ways."""
    b = bytearray(frame)
    if kind == 0:  # flip one bit anywhere, delimiter included
        i = int(rng.integers(len(b)))
        b[i] ^= 1 << int(rng.integers(8))
    elif kind == 1:  # truncate: lose the tail, delimiter included
        b = b[: int(rng.integers(1, len(b)))]
    elif kind == 2:  # garbage in the middle
        i = int(rng.integers(len(b)))
        b[i:i] = rng.integers(0, 256, int(rng.integers(1, 40)), dtype=np.uint8).tobytes()
    else:  # a burst of random bytes replaces part of it
        i = int(rng.integers(len(b) - 1))
        n = int(rng.integers(1, len(b) - i))
        b[i : i + n] = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
    return bytes(b)


@settings(
    max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    st.lists(messages(), min_size=1, max_size=30),
    st.integers(0, 2**32 - 1),
    st.lists(st.integers(1, 4096), max_size=5),
)
def test_decoder_drops_only_damaged_frames_and_resyncs(msgs, seed, cuts):
    """Damage some frames; every frame after an intact delimiter must come through."""
    rng = np.random.default_rng(seed)
    chunks, intact = [], []
    prev_ok = True  # the stream starts at a frame boundary
    for i, (name, seq, fields) in enumerate(msgs):
        frame = wire.encode(name, seq, **fields)
        if rng.random() < 0.3:
            damaged = _damage(frame, int(rng.integers(4)), rng)
            chunks.append(damaged)
            # a damaged frame whose delimiter survived still leaves the next one readable
            prev_ok = damaged.endswith(b"\x00")
            continue
        if prev_ok:
            intact.append(i)
        chunks.append(frame)
        prev_ok = True
    data = b"".join(chunks)
    d = wire.Decoder(check=False)  # random messages: the framing, not what they say
    found = []
    splits = sorted({c % (len(data) + 1) for c in cuts})
    for part in np.split(np.frombuffer(data, np.uint8), splits):
        out = d.feed(part.tobytes())
        found += [(m.name, m.seq) for m in out.messages]
        found += [("SAMPLE", int(s)) for s in out.samples["seq"]]
    FUZZ_VOLUME["bytes"] += len(data)
    FUZZ_VOLUME["frames"] += len(msgs)
    want = [(msgs[i][0], msgs[i][1]) for i in intact]
    # Every intact frame comes through, in order ...
    it = iter(found_in_order := _in_arrival_order(data))
    assert all(w in it for w in want), (want, found_in_order)
    # ... and nothing else but frames that were sent (garbage ending in 0x00 may leave a
    # "damaged" frame whole); CRC-16 lets no damaged frame through.
    sent = {(name, seq) for name, seq, _ in msgs}
    assert set(found) <= sent
    assert len(found) >= len(want)


def _in_arrival_order(data: bytes) -> list:
    d = wire.Decoder(check=False)
    out = []
    for piece in data.split(b"\x00")[:-1]:
        o = d.feed(piece + b"\x00")
        out += [(m.name, m.seq) for m in o.messages]
        out += [("SAMPLE", int(s)) for s in o.samples["seq"]]
    return out


def test_decoder_survives_random_bytes():
    rng = np.random.default_rng(7)
    d = wire.Decoder()
    n = 0
    for size in (1, 7, 255, 4096, 65536, 1 << 20):
        for _ in range(3):
            blob = rng.integers(0, 256, size, dtype=np.uint8)
            if size > 1000:  # zero-rich noise too: many short "frames"
                blob[rng.random(size) < 0.1] = 0
            d.feed(blob.tobytes())
            n += size
    good = wire.encode("PING", 9, token=42)
    out = d.feed(b"\x00" + good)  # one delimiter ends whatever garbage came before
    assert [m.fields["token"] for m in out.messages] == [42]
    assert d.stats["bytes"] == n + len(good) + 1
    FUZZ_VOLUME["bytes"] += n


def test_decoder_damage_at_volume():
    """200,000 SAMPLE frames, 3% damaged (flips, truncations, garbage, bursts)."""
    n = 200_000
    rng = np.random.default_rng(3)
    frames = [wire.encode_sample(i, i, (i % 1024, 0, 0), (0, 0, 0), 0) for i in range(n)]
    hit = rng.random(n) < 0.03
    chunks = [
        _damage(f, int(rng.integers(4)), rng) if h else f for f, h in zip(frames, hit, strict=True)
    ]
    # a damaged frame that lost its delimiter takes the next frame down with it
    merged = np.array([not c.endswith(b"\x00") for c in chunks])
    lost = hit | np.concatenate([[False], merged[:-1]])
    d = wire.Decoder()
    data = b"".join(chunks)
    got = np.concatenate(
        [d.feed(data[i : i + 4096]).samples["t_us"] for i in range(0, len(data), 4096)]
    )
    # every intact frame, in order, and nothing that was not sent (a frame hit only by
    # garbage *before* it, ending in 0x00, may come through whole)
    assert np.all(np.diff(got.astype(np.int64)) > 0) and got.max() < n
    assert np.isin(np.flatnonzero(~lost), got).all()
    assert len(got) - (~lost).sum() < 0.01 * hit.sum()
    assert d.stats["crc_errors"] + d.stats["cobs_errors"] + d.stats["length_errors"] > 0
    FUZZ_VOLUME["bytes"] += len(data)
    FUZZ_VOLUME["frames"] += n


# ------------------------------------------------------------- what frames may carry

HELLO = dict(firmware="origami_rig", fw_version=(0, 1, 0), protocol=wire.PROTOCOL_VERSION,
             board_id=1, adc_bits=10, n_channels=3, rate_min_hz=1, rate_max_hz=400)  # fmt: skip


def _samples(seq0: int, t0_us: int, n: int, period_us: int = 10_000) -> list[bytes]:
    t = [(t0_us + k * period_us) % 2**32 for k in range(n)]
    return [
        wire.encode_sample(seq0 + k, t[k], (500, 501, 502), (100, 0, -100), 0) for k in range(n)
    ]


@pytest.mark.parametrize(
    "bad",
    [
        {"motors": (13_600, 0, 0)},  # duty 13.6: beyond full scale
        {"counts": (65535, 500, 500)},  # not a 10-bit reading
        {"flags": 0x80},  # no such flag
        {"t_us": 10},  # mid-stream, far from 2**32: not a clock wrap
    ],
)
def test_a_frame_with_a_good_crc_and_impossible_values_is_refused(bad):
    """Such frames get past a 16-bit CRC about 7 times per million damaged ones."""
    t0 = 3_000_000_000  # mid-range: a small t_us would be taken as a wrap
    good = _samples(100, t0, 3)
    fields = dict(t_us=t0 + 30_000, counts=(500, 501, 502), motors=(100, 0, -100), flags=0)
    crafted = wire.encode("SAMPLE", 103, **{**fields, **bad})
    after = _samples(104, t0 + 40_000, 3)
    d = wire.Decoder()
    out = d.feed(wire.encode("HELLO", 0, **HELLO) + b"".join(good) + crafted + b"".join(after))
    assert list(out.samples["seq"]) == [100, 101, 102, 104, 105, 106]
    assert list(out.samples["t_us"]) == [t0 + k * 10_000 for k in (0, 1, 2, 4, 5, 6)]
    assert d.stats["implausible_samples"] == 1
    assert d.stats["crc_errors"] == 0  # it was a valid frame, refused for what it says


def test_all_impossible_values_at_once_leave_later_times_alone():
    from origami_lab.rig.driver import TimeUnwrapper, samples_from_wire

    t0 = 3_000_000_000
    crafted = wire.encode("SAMPLE", 103, t_us=5, counts=(65535, 0, 0),
                          motors=(13_600, 0, 0), flags=0xE0)  # fmt: skip
    d = wire.Decoder()
    data = wire.encode("HELLO", 0, **HELLO) + b"".join(_samples(100, t0, 3)) + crafted
    data += b"".join(_samples(104, t0 + 40_000, 3))
    rows = samples_from_wire(d.feed(data).samples, TimeUnwrapper())
    assert np.all(np.abs(rows["motors"]) <= 1) and np.all(rows["counts"] < 1024)
    np.testing.assert_allclose(rows["t"][-1], (t0 + 60_000) * 1e-6)  # no 4294.97 s gained
    assert d.stats["implausible_samples"] == 1


def test_a_real_clock_wrap_and_a_long_pause_are_kept():
    """t_us rolls over after 71.6 min; a stream resumed after a pause jumps ahead."""
    d = wire.Decoder()
    wrap = _samples(10, 2**32 - 25_000, 6)  # 2**32 - 25 ms … 25 ms
    paused = _samples(20, 2**32 - 25_000 + 5_000_000, 3)  # restarted 5 s later
    out = d.feed(wire.encode("HELLO", 0, **HELLO) + b"".join(wrap + paused))
    assert len(out.samples) == 9 and d.stats["implausible_samples"] == 0


def test_hello_n_channels_sizes_the_samples_and_refuses_other_sizes():
    # (protocol 1 padded a 2-channel board's samples to 3 channels and checked the third
    # was empty; since 2 the board's SAMPLE has its own size, and another one is refused)
    d = wire.Decoder()
    two = dict(HELLO, n_channels=2)
    ok = wire.encode_sample(1, 10_000, (500, 500), (100, 100), 0)
    bad = wire.encode_sample(2, 20_000, (500, 500, 7), (100, 100, 0), 0)
    out = d.feed(wire.encode("HELLO", 0, **two) + ok + bad)
    assert list(out.samples["seq"]) == [1] and out.samples["counts"].shape == (1, 2)
    assert d.stats["length_errors"] == 1 and out.rejected == [("BAD_LENGTH", wire.SAMPLE.code)]
    # a limit bit past the board's channels is implausible
    bad_flag = wire.encode_sample(3, 30_000, (500, 500), (0, 0), wire.FLAG_LIMITS[2])
    assert not len(d.feed(bad_flag).samples) and d.stats["implausible_samples"] == 1


def test_duplicated_frames_are_delivered_once():
    frames = _samples(7, 1_000_000, 3)
    pong = wire.encode("PONG", 10, token=5, t_us=1_030_000)
    d = wire.Decoder()
    data = frames[0] + frames[1] + frames[1] + frames[2] + frames[2] + pong + pong
    out = d.feed(wire.encode("HELLO", 6, **HELLO) + data)
    assert list(out.samples["seq"]) == [7, 8, 9]
    assert [m.name for m in out.messages] == ["HELLO", "PONG"]
    assert d.stats["duplicates"] == 3
    assert d.stats["seq_restarts"] == 0 and d.stats["seq_gaps"] == 0


def _damaged_stream(seed: int) -> bytes:
    """Samples, a 3 kB stretch without a delimiter, frames with flipped bits, garbage."""
    rng = np.random.default_rng(seed)
    parts = [wire.encode("HELLO", 0, **HELLO), *_samples(1, 1_000_000, 20)]
    parts.append(rng.integers(1, 256, 3000, dtype=np.uint8).tobytes())  # no 0x00 in it
    parts += _samples(21, 1_200_000, 10)
    for f in _samples(31, 1_300_000, 20):
        parts.append(_damage(f, int(rng.integers(4)), rng) if rng.random() < 0.3 else f)
    blob = rng.integers(0, 256, 2000, dtype=np.uint8)
    blob[rng.random(2000) < 0.05] = 0
    last = _samples(51, 1_600_000, 5)
    return b"".join([*parts, blob.tobytes(), b"\x00", *last, last[-1]])  # and a duplicate


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 5), st.lists(st.integers(1, 600), min_size=1, max_size=200))
def test_counts_depend_on_the_bytes_not_on_the_reads(seed, sizes):
    """The same bytes fed in any chunking give the same stats and the same samples."""
    data = _damaged_stream(seed)
    whole = wire.Decoder()
    want = whole.feed(data).samples
    d, got, i, k = wire.Decoder(), [], 0, 0
    while i < len(data):
        n = sizes[k % len(sizes)]
        got.append(d.feed(data[i : i + n]).samples)
        i, k = i + n, k + 1
    assert d.stats == whole.stats
    np.testing.assert_array_equal(np.concatenate(got), want)
    assert whole.stats["length_errors"] >= 1  # the 3 kB stretch is in there


def test_one_long_stretch_is_one_length_error_whatever_the_reads():
    stretch = bytes(np.random.default_rng(1).integers(1, 256, 3000, dtype=np.uint8))
    data = stretch + b"\x00" + wire.encode("PING", 1, token=1)
    for size in (1, 7, 64, 100, 3001, len(data)):
        d = wire.Decoder()
        for i in range(0, len(data), size):
            d.feed(data[i : i + size])
        assert (d.stats["length_errors"], d.stats["resyncs"]) == (1, 1), size
        assert d.stats["frames"] == 1


def test_a_rebooted_board_saying_the_same_hello_again_is_not_a_duplicate():
    hello = wire.encode("HELLO", 0, **HELLO)
    out = wire.Decoder().feed(hello + hello)
    assert [m.name for m in out.messages] == ["HELLO", "HELLO"]


# ------------------------------------------------------------------- timing a replay


def _sample_times_frame_by_frame(data: bytes):
    """sample_times as it was: one Decoder.feed per piece (the reference, ~100x slower)."""
    pieces = data.split(b"\x00")
    ends = np.minimum(np.cumsum([len(p) + 1 for p in pieces]), len(data))
    t = np.full(len(pieces), np.nan)
    dec, unwrap = wire.Decoder(check=False), wire.TimeUnwrapper()
    for i, p in enumerate(pieces):
        if not p:
            continue
        got = dec.feed(p + b"\x00")
        if len(got.samples):
            t[i] = unwrap(got.samples["t_us"])[-1]
        elif any(m.name == "HELLO" for m in got.messages):
            unwrap.reset()
    valid = ~np.isnan(t)
    if valid.any():
        first = np.flatnonzero(valid)[0]
        t[:first] = t[first]
        t = t[np.maximum.accumulate(np.where(valid, np.arange(len(t)), 0))]
    else:
        t[:] = 0.0
    return ends, t - t[0], int(valid.sum())


def _rebooting_stream(seed: int) -> bytes:
    """A damaged stream, a clock wrap, a reboot (HELLO) and a stream cut mid-frame."""
    wrap = _samples(60, 2**32 - 25_000, 6)  # crosses 2**32
    reboot = [wire.encode("HELLO", 0, **HELLO), *_samples(1, 5_000, 8)]
    cut = _samples(9, 90_000, 1)[0][:7]
    return _damaged_stream(seed) + b"".join([*wrap, *reboot]) + cut


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 5), st.lists(st.integers(0, 400), max_size=6))
def test_a_replay_is_timed_in_one_decoder_call_as_frame_by_frame(seed, cuts):
    data = _rebooting_stream(seed)
    for c in sorted(cuts):  # and the same with bytes dropped here and there
        data = data[: c * 7] + data[c * 7 + 3 :]
    want, got = _sample_times_frame_by_frame(data), wire.sample_times(data)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[2] == want[2]


def test_sample_times_sees_the_wrap_and_the_reboot():
    data = _rebooting_stream(0)
    _, t, n = wire.sample_times(data)
    assert n == len(wire.Decoder(check=False).feed(data + b"\x00").samples)
    at_sample = t[np.flatnonzero(np.diff(np.concatenate([[-1.0], t])) != 0)]
    # relative to the first sample (1.0 s): six across 2**32 µs 10 ms apart, then a
    # rebooted clock from 5 ms
    wrap = (2**32 - 25_000 + 10_000 * np.arange(6)) * 1e-6 - 1.0
    reboot = (5_000 + 10_000 * np.arange(8)) * 1e-6 - 1.0
    np.testing.assert_allclose(at_sample[-14:], np.concatenate([wrap, reboot]), atol=1e-9)


def test_decoder_pieces_need_the_checks_off():
    with pytest.raises(ValueError, match="check=False"):
        wire.Decoder(pieces=True)
