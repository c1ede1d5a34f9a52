"""The compiled firmware on a simulated ATmega328P (simavr), driven through ``sim://``.

Every test runs the real ``origami_rig.ino`` built by avr-gcc, talks to it through the
host driver over the harness's pty, and reads the chip's pins back from the harness.
Times are the board's own (its ``micros()`` stamps, the simulator's cycle count), never
the wall clock; wall-clock limits below only keep a broken build from hanging the run.
"""

from __future__ import annotations

import binascii
import ctypes
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import serial
from cobs import cobs
from conftest import require, require_tool

from origami_lab import bridge, rig
from origami_lab.rig import wire

SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")
WAIT = 20.0  # wall seconds before giving up on the simulator


@pytest.fixture(scope="module")
def built():
    """Both firmware builds and the harness (skips, or fails in CI, without the tools)."""
    require_tool("make", "avr-gcc", "avr-size", "cc")
    require(SIMAVR_HEADER.exists(), f"needs libsimavr-dev ({SIMAVR_HEADER})")
    from origami_lab.rig import sim

    return {baud: sim.build(baud) for baud in sim.BAUDRATES}


def open_sim(query: str = "plant=0&speed=max", **kw) -> rig.Rig:
    return rig.open_rig(f"sim://?{query}", timeout=WAIT, **kw)


def read_after(r: rig.Rig, t_board: float, n: int = 5) -> np.ndarray:
    """``n`` samples stamped after board time ``t_board`` [s]."""
    parts, got = [], 0
    while got < n:
        s = r.read_for(0.02, timeout=WAIT)
        s = s[s["t"] > t_board]
        parts.append(s)
        got += len(s)
    return np.concatenate(parts)[:n]


def reset_and_wait_for_hello(r: rig.Rig) -> None:
    """Reset the simulated chip and read until the driver has counted its new HELLO."""
    r.serial.harness.reset()
    deadline = time.monotonic() + WAIT
    while r.stats["board_resets"] == 0 and time.monotonic() < deadline:
        r.read(timeout=0.05)
    assert r.stats["board_resets"] == 1


# --------------------------------------------------------------------------- framing


@pytest.fixture(scope="module")
def framing_lib(tmp_path_factory):
    """framing.c compiled for the host, to compare with the Python side byte for byte."""
    require_tool("cc")
    from origami_lab.rig import sim

    out = tmp_path_factory.mktemp("framing") / "libframing.so"
    src = sim.FIRMWARE_DIR / "origami_rig" / "framing.c"
    subprocess.run(["cc", "-O2", "-shared", "-fPIC", str(src), "-o", str(out)], check=True)
    lib = ctypes.CDLL(str(out))
    lib.origami_crc16.restype = ctypes.c_uint16
    lib.cobs_encode.restype = lib.cobs_decode.restype = ctypes.c_uint8
    return lib


def test_framing_c_matches_python(framing_lib):
    """COBS and CRC-16/CCITT-FALSE in C agree with ``cobs`` and ``binascii.crc_hqx``."""
    lib = framing_lib
    rng = np.random.default_rng(7)
    assert lib.origami_crc16(b"123456789", 9) == 0x29B1  # the variant's check value
    # lengths are uint8_t: up to 253 bytes, far above ORIGAMI_MAX_PAYLOAD
    cases = [b"", b"\x00", b"\x00\x00", bytes(range(1, 254)), bytes(range(253))]
    cases += [rng.integers(0, 4, n, dtype=np.uint8).tobytes() for n in rng.integers(1, 254, 200)]
    for data in cases:
        n = len(data)
        buf = ctypes.create_string_buffer(n + n // 254 + 2)
        k = lib.cobs_encode(data, n, buf)
        assert buf.raw[:k] == cobs.encode(data)
        back = ctypes.create_string_buffer(max(k, 1))
        m = lib.cobs_decode(buf.raw[:k], k, back)
        assert back.raw[:m] == data
        assert lib.origami_crc16(data, n) == binascii.crc_hqx(data, 0xFFFF)
    for bad in (b"\x05\x01", b"\x02\x00\x01", b"\x00"):  # short block, zero inside
        assert lib.cobs_decode(bad, len(bad), ctypes.create_string_buffer(8)) == 0


# --------------------------------------------------------------------------- handshake


def test_handshake(built):
    """HELLO names the firmware and the protocol; PING comes back with board time."""
    with open_sim() as r:
        h = r.hello
        assert h["firmware"] == "origami_rig"
        assert h["protocol"] == wire.PROTOCOL_VERSION
        assert (h["adc_bits"], h["n_channels"]) == (10, 3)
        assert 1 <= h["rate_min_hz"] < h["rate_max_hz"]
        assert isinstance(r.serial, serial.Serial)  # a real pty, not a model
        assert r.ping(timeout=WAIT) > 0
        assert r.stats["board_errors"] == 0


def test_the_boot_hello_survives_a_frame_the_reset_cut_short(built):
    """A reset mid-frame leaves half a SAMPLE at the host with no delimiter: the chip's
    first byte after boot is one (0x00), as the mock's, so the HELLO decodes after it."""
    from origami_lab.rig.firmware_model import FirmwareModel
    from origami_lab.rig.plant import Plant

    ser = serial.serial_for_url("sim://?plant=0&speed=max", timeout=WAIT)
    try:
        boot = bytearray()
        deadline = time.monotonic() + WAIT
        while boot.count(0) < 2 and time.monotonic() < deadline:  # the delimiter, HELLO's end
            boot += ser.read(1)
    finally:
        ser.close()
    mock_boot = FirmwareModel(Plant()).boot()
    assert boot[0] == 0 and mock_boot[0] == 0
    half = wire.encode("SAMPLE", 9, t_us=1, counts=[1, 2, 3], motors=[0, 0, 0], flags=0)[:11]
    for b in (bytes(boot), mock_boot):
        out = wire.Decoder().feed(half + b)
        assert [m.name for m in out.messages] == ["HELLO"], b.hex()


def test_fast_build_says_hello_at_1_mbaud(built):
    """The 1,000,000-baud build handshakes at that rate and advertises a higher limit."""
    with open_sim(baudrate=115200) as slow, open_sim(baudrate=1000000) as fast:
        assert fast.hello["rate_max_hz"] > slow.hello["rate_max_hz"]


@pytest.mark.parametrize("baud", [115200, 1000000])
def test_the_mock_introduces_itself_as_the_firmware_does(built, baud):
    """mock:// is a model of this firmware: the same HELLO (but the board id) at each
    build's baud rate, and the same refusals of the same bad frames."""
    bad = [
        wire.encode("SET_MOTORS", 7, duties=[wire.DUTY_FULL_SCALE + 1, 0, 0]),
        wire.encode("STREAM", 8, enable=1, rate_hz=60000),
        bytes([0x02, wire.PROTOCOL_VERSION, 0x55, 0x01, 0x00]),  # framed junk
    ]
    answers = []
    for r in (open_sim(baudrate=baud), rig.open_rig("mock://?speed=max", baudrate=baud)):
        with r:
            for frame in bad:
                r.serial.write(frame)
            r.ping(timeout=WAIT)
            answers.append(({k: v for k, v in r.hello.items() if k != "board_id"},
                            sorted(r.board_errors)))  # fmt: skip
    assert answers[0] == answers[1]
    assert len(answers[0][1]) >= 2  # the bad duty and the bad rate were refused


def test_the_coupled_plant_tells_its_truth_as_the_mock_does(built):
    """sim:// gives the panel its ghost the way mock:// does: truth_now() of the plant."""
    with open_sim("speed=max") as r:
        r.start_stream(100)
        r.set_motors([0.5, 0.0, 0.0])
        r.read_for(0.3, timeout=WAIT)
        lengths, cfg, tip = r.serial.truth_now()
        assert lengths.shape == (3,) and tip.shape == (3,)
        assert lengths[0] < lengths[1] - 1e-3  # tendon 1 was pulled in
        np.testing.assert_allclose(cfg.L, lengths.mean())
    with open_sim() as r, pytest.raises(serial.SerialException, match="no plant"):
        r.serial.truth_now()


def test_a_board_reset_mid_stream_restarts_the_clock(built):
    """The Uno resets (DTR, brown-out): its HELLO is counted, time starts again at 0, and
    the driver asks the silent new boot for the stream it still wants."""
    with open_sim("plant=0&speed=1") as r:  # the chip in real time: board s = wall s
        r.start_stream(100)
        before = r.read_for(0.5, timeout=WAIT)
        t_reset = time.monotonic()
        reset_and_wait_for_hello(r)
        after = r.read_for(0.1, timeout=WAIT)  # no start_stream: the driver asked again
        since_reset = time.monotonic() - t_reset
    # board time restarted at the reset: no more of it has passed than of wall time
    assert after["t"][0] <= since_reset + 0.01
    assert after["t"][0] < before["t"][-1]
    assert np.all(np.diff(after["t"]) > 0)


# --------------------------------------------------------------------------- streaming


@pytest.mark.parametrize(
    ("rate", "baud"), [(10, 115200), (100, 115200), ("max", 115200), ("max", 1000000)]
)
def test_stream_rate_by_board_clock(built, rate, baud):
    """Board time stamps step by 1/rate within 1 %, with no frame lost or overrun."""
    with open_sim(baudrate=baud) as r:
        rate = r.hello["rate_max_hz"] if rate == "max" else rate
        r.start_stream(rate)
        s = r.read_for(max(0.5, 20 / rate), timeout=60.0)[1:]
        dt = np.diff(s["t"])
        assert abs(np.mean(dt) * rate - 1) < 0.01
        assert np.all(np.abs(dt * rate - 1) < 0.05)  # micros() jitters by a few µs
        assert not np.any(s["flags"] & wire.FLAG_OVERRUN)
        assert r.stats["seq_gaps"] == 0 and r.stats["crc_errors"] == 0


def test_stream_stop_and_bad_rate(built):
    """STREAM 0 stops the samples; a rate above the limit is refused with BAD_RATE."""
    with open_sim() as r:
        r.start_stream(200)
        r.read_for(0.1, timeout=WAIT)
        r.stop_stream()
        r.ping(timeout=WAIT)  # the stop has been handled once its PONG is back
        r.read()
        r.ping(timeout=WAIT)
        assert len(r.read()) == 0
        r.serial.write(wire.encode("STREAM", 9, enable=1, rate_hz=r.hello["rate_max_hz"] + 1))
        r.ping(timeout=WAIT)
        assert ("BAD_RATE", "STREAM") in r.board_errors


# --------------------------------------------------------------------------- ADC


def test_adc_millivolts_to_counts(built):
    """Millivolts on A0–A2 come back as the datasheet's counts, each on its own channel."""
    uno = bridge.ADC.uno()
    rng = np.random.default_rng(3)
    cases = [[0.0, 2500.0, 4999.0], [4.9, 4.88, 5.0], [1234.5, 17.3, 3333.3], [5000, 6000, 2.0]]
    cases += list(rng.uniform(0, 5000, (4, 3)))
    with open_sim() as r:
        h = r.serial.harness
        r.start_stream(200)
        for mv in cases:
            h.set_adc(mv)
            t_set, _, _ = h.state()  # the harness has applied it by now
            got = read_after(r, t_set + 0.002)["counts"]
            expected = uno.counts(np.asarray(mv, dtype=float) * 1e-3)
            assert np.all(got == expected), (mv, got[0], expected)


# --------------------------------------------------------------------------- motors


@pytest.mark.parametrize(
    "duties", [(0.5, -0.25, 1.0), (-1.0, 0.0, 0.75), (0.004, 0.9, -0.6), (0.0, 0.0, 0.0)]
)
def test_motor_commands_to_pins(built, duties):
    """SET_MOTORS → PWM duty and IN1/IN2 on each TB6612FNG channel, STBY high."""
    d = np.asarray(duties)
    with open_sim() as r:
        h = r.serial.harness
        r.set_motors(d, hold=10.0)  # a steady state to look at, not a lapse

        def settled():
            m = h.motors
            return h.stby == 1 and all(
                abs(m[k].duty - abs(d[k])) <= 1.5 / 256
                and (m[k].in1, m[k].in2) == (int(d[k] > 0), int(d[k] < 0))
                for k in range(3)
            )

        # The pins are reported on the harness's stdout, read by its own thread, so a
        # PONG on the UART may arrive first: wait for the reports, do not assume them.
        r.ping(timeout=WAIT)
        h.wait_for(settled, WAIT)
        for k, m in enumerate(h.motors):
            # analogWrite(round(|d|·255)) in fast PWM is high (OCR + 1)/256 of a period
            assert abs(m.duty - abs(d[k])) <= 1.5 / 256, (k, m)
            assert (m.in1, m.in2) == (int(d[k] > 0), int(d[k] < 0)), (k, m)
        assert h.stby == 1
        np.testing.assert_allclose(h.applied(), d, atol=1.5 / 256)
        r.start_stream(100)
        s = r.read_for(0.05, timeout=WAIT)
        np.testing.assert_array_equal(s["motors"][-1], d)  # SAMPLE reports the command


def test_bad_duty_refused(built):
    """A duty beyond ±DUTY_FULL_SCALE is refused (ERROR BAD_DUTY) and changes nothing."""
    with open_sim() as r:
        h = r.serial.harness
        r.serial.write(wire.encode("SET_MOTORS", 9, duties=[wire.DUTY_FULL_SCALE + 1, 500, 500]))
        r.ping(timeout=WAIT)
        assert ("BAD_DUTY", "SET_MOTORS") in r.board_errors
        _, duties, _ = h.state()
        assert not duties.any()


def test_travel_limits(built):
    """At a closed end-stop the motor may only move away from the end it ran into."""
    with open_sim(keepalive=True) as r:
        h = r.serial.harness
        r.start_stream(100)
        r.set_motors([0.5, 0.5, 0.0])
        assert h.wait_for(lambda: h.motors[0].in1 == 1 and h.motors[1].in1 == 1, WAIT)
        h.set_limit(1, True)  # tendon 1 reaches its pulled-in end
        t, _, _ = h.state()
        s = read_after(r, t + 0.002)
        assert np.all(s["flags"] & wire.FLAG_LIMITS[0])
        assert not np.any(s["flags"] & wire.FLAG_LIMITS[1])
        np.testing.assert_array_equal(s["motors"][-1], [0.0, 0.5, 0.0])
        assert h.wait_for(lambda: h.motors[0].duty == 0 and h.motors[1].duty > 0, WAIT)
        r.set_motors([-0.5, 0.5, 0.0])  # releasing tendon 1 is allowed
        assert h.wait_for(lambda: h.motors[0].in2 == 1 and h.motors[0].duty > 0.4, WAIT)
        h.set_limit(1, False)
        r.set_motors([0.0, 0.0, 0.0])
        h.set_limit(3, True)  # closed while idle, as at power-up: taken as home
        r.ping(timeout=WAIT)
        r.set_motors([0.0, 0.0, -0.5])
        t, _, _ = h.state()
        s = read_after(r, t + 0.002)
        assert np.all(s["flags"] & wire.FLAG_LIMITS[2]) and s["motors"][-1][2] == 0
        r.set_motors([0.0, 0.0, 0.5])
        assert h.wait_for(lambda: h.motors[2].in1 == 1 and h.motors[2].duty > 0.4, WAIT)


def test_a_reset_at_the_pulled_in_stop_does_not_pull_on(built):
    """The end a tendon reached is kept in EEPROM: reset with tendon 2 still on its
    pulled-in switch (the auto-reset of a port opening), the board refuses to pull it on
    into the stop, and lets it release. (Without a record, a closed switch is home.)"""
    with open_sim() as r:
        h = r.serial.harness
        r.set_motors([0.0, 0.5, 0.0])
        assert h.wait_for(lambda: h.motors[1].in1 == 1, WAIT)
        h.set_limit(2, True)  # tendon 2 reaches its pulled-in end
        assert h.wait_for(lambda: h.motors[1].duty == 0, WAIT)
        r.set_motors([0.0, 0.0, 0.0])
        r.ping(timeout=WAIT)
        reset_and_wait_for_hello(r)
        r.start_stream(100)
        r.set_motors([-0.5, 0.5, 0.5])
        t, _, _ = h.state()
        s = read_after(r, t + 0.002)
        assert np.all(s["flags"] & wire.FLAG_LIMITS[1]) and s["motors"][-1][1] == 0
        # the open switches of tendons 1 and 3 read open after the reset too
        assert not np.any(s["flags"] & (wire.FLAG_LIMITS[0] | wire.FLAG_LIMITS[2]))
        np.testing.assert_array_equal(s["motors"][-1], [-0.5, 0.0, 0.5])
        assert h.wait_for(lambda: h.applied()[1] == 0 and h.motors[0].in2 == 1, WAIT)
        r.set_motors([0.0, -0.5, 0.0])  # away from the stop: allowed
        assert h.wait_for(lambda: h.motors[1].in2 == 1 and h.motors[1].duty > 0.4, WAIT)


def test_a_switch_met_while_coasting_is_the_end_the_motor_moved_toward(built):
    """A stopped motor coasts for a moment: a switch that closes then belongs to the end it
    was moving toward, not to the end on record (which is the one it left)."""
    with open_sim() as r:
        h = r.serial.harness
        r.start_stream(100)
        r.set_motors([0.5, 0.0, 0.0])
        assert h.wait_for(lambda: h.motors[0].in1 == 1, WAIT)
        h.set_limit(1, True)  # the pulled-in end: recorded
        assert h.wait_for(lambda: h.motors[0].duty == 0, WAIT)
        r.set_motors([-0.5, 0.0, 0.0])  # release, off the switch ...
        assert h.wait_for(lambda: h.motors[0].in2 == 1, WAIT)
        h.set_limit(1, False)
        r.set_motors([0.0, 0.0, 0.0])  # ... stop short of home ...
        r.ping(timeout=WAIT)
        h.set_limit(1, True)  # ... and coast onto the home switch
        r.ping(timeout=WAIT)
        r.set_motors([-0.5, 0.0, 0.0])  # further out: refused
        t, _, _ = h.state()
        assert read_after(r, t + 0.002)["motors"][-1][0] == 0
        r.set_motors([0.5, 0.0, 0.0])  # back in, off the home switch: allowed
        assert h.wait_for(lambda: h.motors[0].in1 == 1 and h.motors[0].duty > 0.4, WAIT)


# --------------------------------------------------------------------------- watchdog


def test_watchdog_stops_motors_after_500_ms(built):
    """With the host silent, the motors stop ORIGAMI_WATCHDOG_MS after the last frame."""
    with open_sim(keepalive=False) as r:
        h = r.serial.harness
        r.start_stream(50)
        r.set_motors([0.5, -0.5, 0.25])
        assert h.wait_for(lambda: h.motors[0].in1 == 1, WAIT)
        # IN1 rose the moment SET_MOTORS was handled, a few µs after the frame fed the
        # watchdog; the PWM duty is reported ~2 ms later, so motors[0].t is not that moment.
        t_on = h.first_event(lambda e: e.motor == 1 and e.in1 == 1).t
        assert h.wait_for(lambda: h.stby == 0, WAIT), "the watchdog never tripped"
        latency = (
            h.first_event(lambda e: e.motor == 0 and e.duty == 0, after=t_on).t - t_on
        )  # STBY low
        handling = 200e-6  # frame accepted → IN pins written, generously
        assert wire.WATCHDOG_MS * 1e-3 - handling <= latency <= wire.WATCHDOG_MS * 1e-3 + 0.005, (
            latency
        )
        assert not h.applied().any()
        t, _, _ = h.state()
        s = read_after(r, t)
        assert np.all(s["flags"] & wire.FLAG_WATCHDOG) and not s["motors"].any()
        r.set_motors([0.2, 0.0, 0.0])  # a new command clears the flag and runs again
        assert h.wait_for(lambda: h.stby == 1 and h.motors[0].in1 == 1, WAIT)
        t, _, _ = h.state()
        assert not np.any(read_after(r, t)["flags"] & wire.FLAG_WATCHDOG)


def test_watchdog_quiet_while_host_talks(built):
    """Frames every 100 ms of board time keep the motors running.

    A host starved by a loaded machine can leave the simulated chip 500 ms without a
    frame, and then the watchdog is right to fire: such a run (a wall-clock gap between
    pings of 0.4 s or more) is done again, up to three times, never counted as a pass.
    """
    for _ in range(3):
        with open_sim(keepalive=False) as r:
            h = r.serial.harness
            r.start_stream(100)
            r.set_motors([0.5, 0.0, 0.0])
            t_end, last, worst = None, time.monotonic(), 0.0
            while True:
                s = r.read_for(0.1, timeout=WAIT)
                t_end = t_end or s["t"][0] + 1.5
                r.ping(timeout=WAIT)  # a well-formed frame feeds the watchdog
                now = time.monotonic()
                worst, last = max(worst, now - last), now
                if s["t"][-1] > t_end:
                    break
            if worst < 0.4:
                assert not np.any(s["flags"] & wire.FLAG_WATCHDOG)
                assert h.stby == 1 and h.motors[0].in1 == 1
                return
    pytest.fail(f"the host could not ping every 0.4 s in three runs (a gap of {worst:.2f} s)")


# --------------------------------------------------------------------------- garbage


def test_garbage_does_not_hang_the_firmware(built):
    """Random bytes, broken frames and wrong frames: refused or ignored, never a hang."""
    rng = np.random.default_rng(11)
    good = wire.encode("SET_MOTORS", 1, duties=[100, 200, 300])
    with open_sim() as r:
        r.start_stream(100)
        noise = [rng.integers(0, 256, n, dtype=np.uint8).tobytes() for n in (1, 7, 500, 3000)]
        broken = [
            good[:-3] + b"\x00",  # truncated
            good[:5] + bytes([good[5] ^ 0x40]) + good[6:],  # a flipped bit: CRC fails
            b"\x7f" * 400 + b"\x00",  # longer than any frame
            bytes(1000),  # delimiters only
        ]
        for chunk in noise + broken:
            r.serial.write(chunk)
        head = wire.HEADER.pack(wire.PROTOCOL_VERSION, 0x55, 9)  # unknown type
        wrong_type = cobs.encode(head + wire.CRC.pack(binascii.crc_hqx(head, 0xFFFF)))
        r.serial.write(b"\x00" + wrong_type + b"\x00")
        r.serial.write(wire.encode("HELLO", 2, firmware="x", fw_version=[0, 0, 0], protocol=1,
                                   board_id=0, adc_bits=10, n_channels=3, rate_min_hz=1,
                                   rate_max_hz=2))  # fmt: skip
        r.ping(timeout=WAIT)
        assert ("UNKNOWN_TYPE", "0x55") in r.board_errors
        assert ("UNKNOWN_TYPE", "HELLO") in r.board_errors
        # still itself: streaming, answering, obeying, and it never reset
        r.set_motors([0.1, 0.2, 0.3])
        r.ping(timeout=WAIT)
        t, _, _ = r.serial.harness.state()
        np.testing.assert_array_equal(read_after(r, t)["motors"][-1], [0.1, 0.2, 0.3])
        assert r.stats["board_resets"] == 0
        assert r.stats["crc_errors"] == 0  # the board's own frames stayed intact


# --------------------------------------------------------------------------- with the plant


def test_sim_url_with_plant_moves_each_tendon(built):
    """``sim://`` with the plant: motor k pulls tendon k in, and A0–A2 follow it."""
    with rig.open_rig("sim://?seed=2&speed=max", timeout=WAIT) as r:
        plant = r.serial.plant
        r.start_stream(100)
        before = read_after(r, 0.0)["counts"].mean(axis=0)
        for k in range(3):
            l0 = plant.lengths.copy()
            duty = np.zeros(3)
            duty[k] = 1.0
            r.set_motors(duty)
            r.read_for(0.3, timeout=WAIT)
            r.set_motors(np.zeros(3))
            r.read_for(0.3, timeout=WAIT)  # the gearmotor coasts to rest
            moved = plant.lengths - l0
            assert moved[k] < -1e-3 and np.all(np.abs(np.delete(moved, k)) < 1e-6), moved
        after = read_after(r, r.latest()["t"] - 0.05)["counts"].mean(axis=0)
        expected = plant.params.sensor.chain.counts(plant.resistance())
        assert np.all(np.abs(after - expected) <= 3)  # the plant's noise is ~0.6 LSB
        assert np.all(after != before)


# --------------------------------------------------------------------------- flashing


def test_flash_errors_are_clear(tmp_path, monkeypatch):
    """No avrdude, no port, no file: each says what is missing."""
    from origami_lab import flash

    monkeypatch.setenv("PATH", str(tmp_path))  # nothing on PATH
    with pytest.raises(flash.FlashError, match=r"avrdude.*not found.*apt-get install avrdude"):
        flash.flash_firmware("/dev/ttyACM0")
    fake = tmp_path / "avrdude"
    fake.write_text('#!/bin/sh\necho "$@" > "$(dirname "$0")/args"\n')
    fake.chmod(0o755)
    with pytest.raises(flash.FlashError, match="no serial port '/dev/nonexistent'"):
        flash.flash_firmware("/dev/nonexistent", hex_path=tmp_path / "x.hex")
    port = tmp_path / "ttyFAKE"
    port.touch()
    with pytest.raises(flash.FlashError, match=r"x\.hex does not exist"):
        flash.flash_firmware(str(port), hex_path=tmp_path / "x.hex")


def test_flash_runs_avrdude_for_the_uno(tmp_path, monkeypatch):
    """The avrdude call: ATmega328P, arduino (STK500) programmer, 115,200 baud, the file."""
    from origami_lab import flash

    fake = tmp_path / "avrdude"
    fake.write_text('#!/bin/sh\necho "$@" > "$(dirname "$0")/args"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    port, hexfile = tmp_path / "ttyFAKE", tmp_path / "fw.hex"
    port.touch()
    hexfile.write_text(":00000001FF\n")
    assert flash.flash_firmware(str(port), hex_path=hexfile) == hexfile
    args = (tmp_path / "args").read_text().split()
    assert args == ["-p", "atmega328p", "-c", "arduino", "-P", str(port), "-b", "115200",
                    "-D", "-U", f"flash:w:{hexfile}:i"]  # fmt: skip
    fake.write_text("#!/bin/sh\necho 'stk500_recv(): programmer is not responding' >&2\nexit 1\n")
    with pytest.raises(flash.FlashError, match="not responding"):
        flash.flash_firmware(str(port), hex_path=hexfile)


def test_flash_builds_the_hex(built, tmp_path, monkeypatch):
    """Without --hex the firmware is built and its hex handed to avrdude."""
    from origami_lab import flash

    fake = tmp_path / "avrdude"
    fake.write_text('#!/bin/sh\necho "$@" > "$(dirname "$0")/args"\n')
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{tmp_path}{os.pathsep}{os.environ['PATH']}")
    port = tmp_path / "ttyFAKE"
    port.touch()
    written = flash.flash_firmware(str(port))
    assert written == built[115200][0].with_suffix(".hex") and written.stat().st_size > 1000
    # through the CLI at 1 Mbaud: that build's hex, not the 115,200 one (same bootloader)
    from origami_lab.cli import main

    assert main(["flash", "--port", str(port), "--baud", "1000000"]) == 0
    fast = built[1000000][0].with_suffix(".hex")
    args = (tmp_path / "args").read_text()
    assert f"flash:w:{fast}:i" in args and "-b 115200" in args
    assert fast.read_bytes() != written.read_bytes()
