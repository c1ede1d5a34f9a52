"""Driver ↔ mock end to end: every test goes through the bytes of serial_for_url."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import rig
from origami_lab.rig import protocol_mock, wire
from origami_lab.rig.driver import HOLD_S, KEEPALIVE_S, LOOK_S, TimeUnwrapper

MAX = "mock://?seed={seed}&speed=max"


def _flag(samples, bit) -> np.ndarray:
    return (samples["flags"] & bit) != 0


def test_handshake_reads_hello():
    with rig.open_rig(MAX.format(seed=3)) as r:
        h = r.hello
        assert h["firmware"] == "origami_rig"
        assert h["protocol"] == wire.PROTOCOL_VERSION
        assert (h["adc_bits"], h["n_channels"]) == (10, 3)
        assert h["rate_min_hz"] <= 100 <= h["rate_max_hz"]
        first_id = h["board_id"]
        assert "origami_rig" in repr(r)
    with rig.open_rig(MAX.format(seed=3)) as r:
        assert r.hello["board_id"] == first_id  # the seed fixes the board
    with rig.open_rig(MAX.format(seed=4)) as r:
        assert r.hello["board_id"] != first_id


def test_no_answer_is_a_timeout_naming_the_port():
    with pytest.raises(rig.RigTimeout, match="loop://"):
        rig.open_rig("loop://", timeout=0.4)


def test_unknown_url_is_a_rig_error():
    with pytest.raises(rig.RigError, match="nope://"):
        rig.open_rig("nope://x")
    with pytest.raises(rig.RigError, match="unknown option"):
        rig.open_rig("mock://?sped=max")


@pytest.mark.parametrize(
    ("url", "message"),
    [
        ("mock://speed=max", "options go after '\\?'"),
        ("mock://?speed=inf", "speed must be > 0 and finite"),
        ("mock://?seed=-1", "seed must be a whole number >= 0, got -1"),
        ("mock://?noise=-1", "noise must be a noise level >= 0"),
        ("mock://?noise=nan", "noise must be"),
        ("mock://?reset_on_open=-1", "reset_on_open must be a time >= 0"),
        ("mock://?disconnect_after=nan", "disconnect_after must be"),
        ("mock://?drop=2", "drop is a probability"),
    ],
)
def test_bad_mock_options_are_named(url, message):
    with pytest.raises(rig.RigError, match=message):
        rig.open_rig(url)


def test_wrong_protocol_version_is_refused(monkeypatch):
    monkeypatch.setattr(wire, "PROTOCOL_VERSION", wire.PROTOCOL_VERSION + 1)
    ser = serial.serial_for_url(MAX.format(seed=1), timeout=0.05)  # boots speaking v + 1
    monkeypatch.undo()
    try:
        v = wire.PROTOCOL_VERSION
        with pytest.raises(rig.RigProtocolError, match=rf"mock://.*version {v + 1}.*speaks {v}"):
            rig.Rig(ser, "mock://v2", timeout=1.0)
    finally:
        ser.close()


def test_auto_reset_is_waited_out():
    with rig.open_rig("mock://?seed=1&speed=max&reset_on_open=1.6") as r:
        assert r.serial.boot_time == 1.6
        r.start_stream(50)
        s = r.read_for(0.2)
        assert s["t"][0] < 0.1  # board time starts at its boot, not at the port's opening


def test_stream_rate_in_real_time():
    """Board time stamps give the rate; the wall clock only has to be roughly right."""
    import time

    with rig.open_rig("mock://?seed=2") as r:
        r.start_stream(100)
        t0 = time.monotonic()
        s = r.read_for(1.5)
        wall = time.monotonic() - t0
    rate = (len(s) - 1) / (s["t"][-1] - s["t"][0])
    assert rate == pytest.approx(100, rel=0.05)
    assert np.all(np.diff(s["seq"].astype(int)) % 65536 == 1)
    # real time, not as fast as possible: 1.5 s of board time took at least 1.2 s (the
    # upper bound is read_for's own timeout: a loaded machine may be slow, not fast)
    assert 1.2 < wall < 2 * 1.5 + 2


def test_a_streaming_reader_decodes_several_frames_per_look():
    """While a stream runs the reader gathers frames (GATHER_S) rather than waking for
    each frame's first byte and then its rest: fewer looks than frames."""
    with rig.open_rig("mock://?seed=2") as r:
        feeds = []
        feed = r._decoder.feed
        r._decoder.feed = lambda data: feeds.append(len(data)) or feed(data)
        r.start_stream(100)
        s = r.read_for(1.0)
        r.ping()  # answered while the reader gathers
    assert len(s) >= 90
    assert len(feeds) < 0.75 * len(s), (len(feeds), len(s))


def test_an_idle_reader_looks_rarely_and_a_command_wakes_it():
    """No stream, no motor command: the reader waits IDLE_LOOK_S between empty looks
    (not one look per 50 ms read timeout); a command sent wakes it for the answer."""
    import time

    with rig.open_rig("mock://?seed=2") as r:
        reads = []
        read = r.serial.read
        r.serial.read = lambda size=1: reads.append(size) or read(size)
        time.sleep(1.0)
        idle_looks = len(reads)
        r.ping()  # answered (its PING wakes the reader)
        r.start_stream(50)
        assert len(r.read_for(0.2)) >= 10
    assert idle_looks <= 8, idle_looks  # 20 at one look per read timeout


@pytest.mark.parametrize(("baud", "limit"), [(115200, 400), (1_000_000, 1500)])
def test_the_advertised_limit_is_a_rate_the_line_carries(baud, limit):
    with rig.open_rig(MAX.format(seed=1), baudrate=baud) as r:
        assert r.hello["rate_max_hz"] == limit
        r.start_stream(limit)
        s = r.read_for(1.0)
    rate = (len(s) - 1) / (s["t"][-1] - s["t"][0])
    assert limit * 10 * wire.frame_size("SAMPLE") < baud  # below the wire's limit
    assert rate == pytest.approx(limit, rel=0.01)
    assert not _flag(s, wire.FLAG_OVERRUN).any()


def test_a_rate_beyond_the_wire_overruns():
    with rig.open_rig(MAX.format(seed=1)) as r:
        r.serial.firmware.rate_max_hz = 1000  # a firmware that promises too much
        r.serial.write(wire.encode("STREAM", 50, enable=1, rate_hz=1000))
        s = r.read_for(1.0)
    rate = (len(s) - 1) / (s["t"][-1] - s["t"][0])
    # 25-byte frames at 115,200 baud: at most 460.8 per second get through
    assert rate == pytest.approx(115200 / 10 / wire.frame_size("SAMPLE"), rel=0.02)
    assert _flag(s, wire.FLAG_OVERRUN)[1:].all()


@pytest.mark.parametrize("motor", [0, 1, 2])
def test_each_motor_pulls_its_own_tendon(motor):
    with rig.open_rig(MAX.format(seed=5)) as r:
        plant = r.serial.plant
        r.start_stream(100)
        before = r.read_for(0.2)
        l0 = plant.lengths.copy()
        duty = np.zeros(3)
        duty[motor] = 0.6
        r.set_motors(duty, hold=1.0)
        after = r.read_for(0.5)
        l1 = plant.lengths.copy()
        r.set_motors(-duty, hold=1.0)
        back = r.read_for(0.5)
        l2 = plant.lengths.copy()
    others = [i for i in range(3) if i != motor]
    assert l1[motor] < l0[motor] - 5e-3  # pulled in by millimetres
    np.testing.assert_array_equal(l1[others], l0[others])
    assert l2[motor] > l1[motor] + 5e-3  # and let out again
    # the board saw it: the channel moves the way the bridge says a shorter thread reads
    chain = plant.params.sensor.chain
    sign = np.sign(chain.counts(9.0) - chain.counts(10.0))
    c0, c1 = before["counts"].mean(0), after["counts"][-10:].mean(0)
    assert sign * (c1[motor] - c0[motor]) > 4
    assert np.all(np.abs(c1[others] - c0[others]) < 2)
    assert np.all(after["motors"][-10:, motor] == pytest.approx(0.6))
    assert np.all(back["motors"][5:, motor] <= 0)


def test_watchdog_stops_the_motors_after_500_ms():
    with rig.open_rig(MAX.format(seed=1), keepalive=False) as r:
        r.start_stream(200)
        r.read_for(0.1)
        r.set_motors([0.3, 0.3, 0.3])
        s = r.read_for(1.0)
    running = s["motors"][:, 0] > 0
    tripped = _flag(s, wire.FLAG_WATCHDOG)
    assert running.any() and tripped.any()
    t_on, t_off = s["t"][running][0], s["t"][tripped][0]
    # the command lands within one 5 ms sample before t_on, the trip within one before t_off
    assert t_off - t_on == pytest.approx(wire.WATCHDOG_MS * 1e-3, abs=1 / 200 + 1e-9)
    assert np.all(s["motors"][tripped] == 0)
    assert not tripped[s["t"] < t_off].any() and tripped[s["t"] >= t_off].all()


def test_keepalive_keeps_the_motors_running():
    with rig.open_rig(MAX.format(seed=1)) as r:
        r.start_stream(100)
        r.set_motors([0.2, 0.0, 0.0], hold=2.0)  # longer than the watchdog's 500 ms
        s = r.read_for(1.5)
    assert wire.WATCHDOG_MS * 1e-3 > 2 * KEEPALIVE_S
    assert not _flag(s, wire.FLAG_WATCHDOG).any()
    assert np.all(s["motors"][5:, 0] == pytest.approx(0.2))


def test_travel_limits_hold_the_motor():
    with rig.open_rig(MAX.format(seed=1)) as r:
        plant = r.serial.plant
        r.start_stream(100)
        r.set_motors([-1.0, 0, 0])  # already home: cannot let out further
        home = r.read_for(0.3)
        assert np.all(home["motors"][:, 0] == 0) and _flag(home, wire.FLAG_LIMITS[0]).all()
        assert plant.lengths[0] == plant.l_max
        r.set_motors([1.0, 0, 0], hold=2.0)
        pulled = r.read_for(1.5)
    lim = _flag(pulled, wire.FLAG_LIMITS[0])
    assert not lim[5:20].any()  # free while travelling
    assert lim[-10:].all() and np.all(pulled["motors"][-10:, 0] == 0)
    assert plant.lengths[0] == pytest.approx(plant.l_min)
    assert not _flag(pulled, wire.FLAG_WATCHDOG).any()


def test_bad_commands_are_refused_clearly():
    with rig.open_rig(MAX.format(seed=1)) as r:
        with pytest.raises(ValueError, match=r"motor 2 must be in \[-1, 1\], got 1.5"):
            r.set_motors([0, 1.5, 0])
        with pytest.raises(ValueError, match="motor 1"):
            r.set_motors([np.nan, 0, 0])
        with pytest.raises(ValueError, match="3 values"):
            r.set_motors([0, 0])
        for bad in (0, 10.5, 5000):
            with pytest.raises(ValueError, match="rate_hz"):
                r.start_stream(bad)
        # the board refuses too, when a host sends it nonsense anyway
        r.serial.write(wire.encode("SET_MOTORS", 99, duties=(2000, 0, 0)))
        r.serial.write(wire.encode("SAMPLE", 100, t_us=0, counts=(0, 0, 0), motors=(0, 0, 0),
                                   flags=0))  # fmt: skip
        r.ping()
        assert list(r.board_errors) == [("BAD_DUTY", "SET_MOTORS"), ("UNKNOWN_TYPE", "SAMPLE")]
        assert r.stats["board_errors"] == 2


def test_latest_and_read():
    with rig.open_rig(MAX.format(seed=1)) as r:
        assert r.latest() is None
        r.start_stream(100)
        s = r.read_for(0.5)
        newest = r.latest()
        assert newest["seq"] == s["seq"][-1] and newest["t"] == s["t"][-1]
        nxt = r.read()  # read() hands each sample out once (and, paced, runs the mock on)
        assert len(nxt) and nxt["seq"][0] == s["seq"][-1] + 1
        assert s.dtype == rig.SAMPLE_DTYPE
        assert r.ping() < 1.0


def test_same_seed_same_samples():
    def run(seed):
        with rig.open_rig(MAX.format(seed=seed)) as r:
            r.start_stream(100)
            a = r.read_for(0.2)
            r.set_motors([0.5, 0.0, 0.3])
            b = r.read_for(0.5)
            return np.concatenate([a, b])

    one, two, other = run(11), run(11), run(12)
    np.testing.assert_array_equal(one, two)
    assert not np.array_equal(one["counts"], other["counts"])


def test_buffer_overrun_drops_oldest_and_counts():
    import time

    with rig.open_rig("mock://?seed=1&speed=4", buffer_size=10) as r:
        r.start_stream(200)
        time.sleep(0.3)
        s = r.read()
        stats = r.stats
    assert len(s) == 10 and np.all(np.diff(s["seq"].astype(int)) == 1)
    assert stats["overruns"] > 20


def test_overruns_count_every_sample_dropped():
    """kept + overruns = SAMPLE frames the board sent, even when one read brings more
    rows than the buffer holds (20 per 50 ms read at 400 Hz, into a buffer of 10)."""
    with rig.open_rig("mock://?seed=1&speed=max", buffer_size=10) as r:
        r.start_stream(400)
        kept = sum(len(r.read()) for _ in range(12))
        sent = r.serial.firmware.samples_sent
        assert sent > 12 * 10 + 50  # the reads really overflowed
        assert kept + r.stats["overruns"] == sent


def test_a_small_ring_hands_out_the_rows_of_a_large_one_across_its_wrap():
    """Reads that straddle the ring's end (7 rows, 2 or 3 new per read at 50 Hz) give
    the very rows a buffer that never wraps gives, in order."""

    def take(buffer_size):
        with rig.open_rig("mock://?seed=3&speed=max", buffer_size=buffer_size) as r:
            r.start_stream(50)
            r.set_motors([0.4, -0.2, 0.1])
            reads = [r.read() for _ in range(40)]
        assert max(map(len, reads)) < 7
        return np.concatenate(reads)

    small, large = take(7), take(1 << 16)
    assert len(small) > 3 * 7
    assert small.tobytes() == large.tobytes()


def test_faults_show_in_stats_not_as_crashes():
    url = "mock://?seed=9&speed=max&drop=0.002&corrupt=0.002"
    with rig.open_rig(url) as r:
        r.start_stream(200)
        r.set_motors([0.3, 0.2, 0.1])
        s = r.read_for(5.0)
        st = r.stats
    assert len(s) > 0.9 * 5 * 200
    assert st["crc_errors"] + st["cobs_errors"] + st["length_errors"] > 0
    assert st["seq_gaps"] > 0 and st["resyncs"] > 0
    assert st["frames"] > len(s) * 0.99
    assert np.all(np.diff(s["t"]) > 0)  # nothing garbled slipped through


def test_disconnect_keeps_buffered_samples_readable():
    with rig.open_rig("mock://?seed=1&speed=max&disconnect_after=1.0") as r:
        r.start_stream(100)
        got = []
        with pytest.raises(rig.RigDisconnected, match=r"mock://\?seed=1"):
            while True:
                got.append(r.read(timeout=0.1))
        s = np.concatenate(got)
        assert 95 <= len(s) <= 101 and s["t"][-1] <= 1.0
        assert not r.stats["connected"]
        with pytest.raises(rig.RigDisconnected):
            r.set_motors([0, 0, 0])
        with pytest.raises(rig.RigDisconnected):
            r.read()


def test_list_ports_finds_arduinos(monkeypatch):
    from serial.tools.list_ports_common import ListPortInfo

    uno = ListPortInfo("/dev/ttyACM0")
    uno.vid, uno.pid, uno.description = 0x2341, 0x0043, "Arduino Uno"
    clone = ListPortInfo("/dev/ttyUSB0")
    clone.vid, clone.description = 0x1A86, "USB2.0-Serial"
    mouse = ListPortInfo("/dev/ttyS0")
    mouse.description = "n/a"
    monkeypatch.setattr(serial.tools.list_ports, "comports", lambda: [mouse, clone, uno])
    assert [p.device for p in rig.list_ports()] == ["/dev/ttyACM0", "/dev/ttyUSB0"]


def test_mock_url_options_are_checked():
    for url, what in (("mock://?speed=0", "speed"), ("mock://?drop=2", "drop"),
                      ("mock://?seed=x", "seed")):  # fmt: skip
        with pytest.raises(serial.SerialException, match=what):
            serial.serial_for_url(url)
    assert "origami_lab.rig" in serial.protocol_handler_packages
    assert protocol_mock.Serial.__module__.endswith("protocol_mock")


def test_truth_now_is_the_plants_last_state():
    with rig.open_rig(MAX.format(seed=3)) as r:
        r.start_stream(50)
        r.set_motors([0.5, 0.0, 0.2])
        r.read_for(0.5)
        lengths, cfg, tip = r.serial.truth_now()
        truth = r.serial.plant.truth()
    np.testing.assert_array_equal(lengths, truth.lengths[-1])
    np.testing.assert_allclose(tip, truth.tip[-1], atol=1e-15)
    assert cfg.theta == pytest.approx(truth.config.theta[-1])


@given(
    start=st.integers(0, 2**32 - 1),
    steps=st.lists(st.integers(0, 2**31 - 1), min_size=1, max_size=60),
    cuts=st.lists(st.integers(1, 59), max_size=5),
)
def test_board_clock_unwraps_across_rollovers(start, steps, cuts):
    """micros() is a uint32 that rolls over every 71.6 min, shorter than a lab session:
    split into reads anywhere, the unwrapped times are the true ones (steps < 2**31 µs)."""
    true_us = start + np.cumsum([0, *steps])
    unwrap = TimeUnwrapper()
    chunks = np.split((true_us % 2**32).astype(np.uint32), sorted(set(cuts)))
    t = np.concatenate([unwrap(c) for c in chunks if len(c)])
    np.testing.assert_array_equal(t, true_us * 1e-6)


# ------------------------------------------------------------------ commands lapse


def _raising_loop(r, duties, **kw):
    """A student's loop: set the motors, then fail before renewing them."""
    try:
        for _ in range(3):
            r.set_motors(duties, **kw)
            r.read()
            raise RuntimeError("a bug in the student's loop")
    except RuntimeError:
        pass


def _stopped_at(s, t_cmd):
    """Board time of the first sample showing every motor off after the command ran."""
    on = np.any(s["motors"] != 0, axis=1)
    assert on.any(), "the command never ran"
    after = s["t"] > s["t"][on][0]
    off = after & ~on
    assert off.any(), "the motors never stopped"
    i = np.flatnonzero(off)[0]
    assert not on[i:].any(), "they started again"
    return s["t"][i]


@pytest.mark.parametrize(
    "url", ["mock://?seed=1&speed=max", "mock://?seed=1&speed=1", "mock://?seed=1&speed=8"]
)
def test_a_loop_that_raises_stops_the_motors_within_500_ms(url):
    """Issue 11: the keepalive kept the last command alive as long as the kernel lived.

    At speed=8 the board runs 8 × LOOK_S between two of the reader's looks: the stop
    used to land one look late (it failed sim://?speed=max's safety test now and then).
    """
    rate = 200
    with rig.open_rig(url) as r:
        r.start_stream(rate)
        r.read_for(0.1)
        t_cmd = r.latest()["t"]  # the command lands after this sample
        _raising_loop(r, [0.15, -0.15, 0.0])
        s = r.read_for(1.5)
        stats = r.stats
    t_off = _stopped_at(s, t_cmd)
    # the stop lands by 0.5 s of board time; the next sample reports it
    assert t_off - t_cmd <= HOLD_S + 1 / rate + 1e-9, t_off - t_cmd
    assert not _flag(s, wire.FLAG_WATCHDOG).any()  # the driver stopped them, not the board
    assert stats["lapsed_commands"] == 1


def test_a_command_renewed_keeps_running_and_hold_sets_its_length():
    with rig.open_rig(MAX.format(seed=1)) as r:
        r.start_stream(100)
        r.read_for(0.1)
        for _ in range(8):  # renewed every 0.2 s of board time: runs throughout
            r.set_motors([0.2, 0.0, 0.0])
            s = r.read_for(0.2)
            assert np.all(s["motors"][2:, 0] == pytest.approx(0.2))
        t_cmd = r.latest()["t"]
        r.set_motors([0.2, 0.0, 0.0], hold=1.2)  # a longer hold, given once
        s = r.read_for(2.0)
    t_off = _stopped_at(s, t_cmd)
    assert 1.1 < t_off - t_cmd <= 1.2 + 0.01 + 1e-9
    assert not _flag(s, wire.FLAG_WATCHDOG).any()


def test_hold_must_be_a_positive_time():
    with rig.open_rig(MAX.format(seed=1)) as r:
        for bad in (0, -1, np.inf, np.nan, True, "0.5"):
            with pytest.raises((ValueError, TypeError), match="hold"):
                r.set_motors([0.1, 0, 0], hold=bad)


def test_duties_must_be_numbers_not_bools_or_strings():
    """Issue 11: set_motors([True, False, True]) sent full duty; "0.1" was accepted."""
    with rig.open_rig(MAX.format(seed=1)) as r:
        for bad in ([True, False, True], np.array([True, False, False]), [0.1, False, 0]):
            with pytest.raises(TypeError, match=r"duties must be numbers.*bool"):
                r.set_motors(bad)
        for bad in (["0.1", "0", "0"], [0.1, "0", 0], "0.1 0 0"):
            with pytest.raises(TypeError, match=r"duties must be numbers.*str"):
                r.set_motors(bad)
        r.set_motors(np.array([1, 0, -1], dtype=np.int8))  # whole numbers are numbers
        r.set_motors([np.float32(0.5), 0, 0])


def test_a_hold_has_an_upper_bound_so_no_number_switches_the_lapse_off():
    from origami_lab.rig.driver import MAX_HOLD_S

    with rig.open_rig("mock://?seed=1&speed=max") as r:
        for hold in (MAX_HOLD_S * 1.01, 1e9, 1e300):
            with pytest.raises(ValueError, match=r"at most 10 s \(MAX_HOLD_S\)"):
                r.set_motors([0.1, 0.0, 0.0], hold=hold)
        r.set_motors([0.1, 0.0, 0.0], hold=MAX_HOLD_S)  # the bound itself is allowed


# ------------------------------------------------------- a caller that reads regularly
# Behind mock:// in real time the caller's read() reads the port itself (PULLED_LOOK_S):
# the reader thread sleeps until a duty the reads would leave undone falls due.

REAL = "mock://?seed={seed}&speed=1"


def _reader_port_calls(r) -> list[str]:
    """Record each read and in_waiting the reader thread makes on ``r``'s port."""
    calls: list[str] = []
    ser, cls = r.serial, type(r.serial)
    read = ser.read

    def counted_read(size=1):
        if threading.current_thread() is r._thread:
            calls.append("read")
        return read(size)

    class Counted(cls):
        @property
        def in_waiting(self):
            if threading.current_thread() is r._thread:
                calls.append("in_waiting")
            return cls.in_waiting.fget(self)

    ser.read = counted_read
    ser.__class__ = Counted
    return calls


def _consecutive(s) -> bool:
    return bool(np.all(np.diff(s["seq"].astype(int)) % 65536 == 1))


def test_a_caller_reading_20_times_a_second_leaves_the_reader_asleep():
    """Issue 12: a panel's step (read, then a command, 20 times a second) woke the reader
    as well, about 22 times a second. Now the step reads the port itself and the reader
    sleeps through 1.5 s of it (it would look at the port 30 times)."""
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(50)
        r.read(timeout=1.0)
        calls = _reader_port_calls(r)
        looks0 = r.reader_looks
        got = []
        for _ in range(30):
            got.append(r.read())
            r.set_motors([0.2, 0.0, 0.0], hold=0.5)
            time.sleep(0.05)
        looks = r.reader_looks - looks0
        s = np.concatenate(got)
        stats = r.stats
    assert len(calls) <= 12, calls  # ~32 reads and as many in_waiting before
    assert looks <= 20, looks  # ~10: it wakes for the keepalive due after each command
    assert len(s) >= 50 and _consecutive(s)
    assert not _flag(s, wire.FLAG_WATCHDOG).any() and stats["lapsed_commands"] == 0


@pytest.mark.parametrize("hold", [0.4, 1.2])
def test_a_hold_slept_through_runs_for_its_hold_then_stops(hold):
    """A student's ``set_motors(d, hold=H); time.sleep(H)`` after reads: nobody reads,
    so the reader keeps the command alive (no watchdog trip, though H may exceed its
    500 ms) and stops it within its hold, whether it is still backed off (0.4 s, under
    PULLED_LOOK_S) or has taken the reading over (1.2 s)."""
    rate = 100
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(rate)
        r.read(timeout=1.0)
        for _ in range(4):  # a caller that reads: the reader backs off
            r.read()
            time.sleep(0.05)
        before = r.read()
        t_cmd = r.latest()["t"]
        r.set_motors([0.2, 0.0, 0.0], hold=hold)
        time.sleep(hold + 0.3)
        s = np.concatenate([before, r.read()])
        stats = r.stats
    assert _consecutive(s)
    t_off = _stopped_at(s, t_cmd)
    assert hold - LOOK_S - 2 / rate <= t_off - t_cmd <= hold + 1 / rate + 1e-9, t_off - t_cmd
    assert not _flag(s, wire.FLAG_WATCHDOG).any()  # kept alive, then stopped by the driver
    assert stats["lapsed_commands"] == 1


def test_keepalives_go_out_from_the_callers_reads():
    """A command held 2 s, given once, while a caller reads 20 times a second: its reads
    send the keepalives (the reader sleeps), and the board's watchdog never trips."""
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(100)
        r.read(timeout=1.0)
        r.read()
        sent = []
        send = r._send

        def recorded(name, **fields):
            sent.append((name, threading.current_thread()))
            send(name, **fields)

        r._send = recorded
        r.set_motors([0.2, 0.0, 0.0], hold=2.0)
        got = []
        for _ in range(30):
            got.append(r.read())
            time.sleep(0.05)
        s = np.concatenate(got)
    keepalives = [th is threading.main_thread() for name, th in sent[1:] if name == "SET_MOTORS"]
    assert len(keepalives) >= 5 and sum(keepalives) > 0.7 * len(keepalives), keepalives
    assert not _flag(s, wire.FLAG_WATCHDOG).any()
    assert np.all(s["motors"][5:, 0] == pytest.approx(0.2))


def test_two_callers_and_the_reader_lose_duplicate_and_reorder_no_sample():
    """Two threads read() as fast as they can while a third waits with a timeout (so the
    reader reads too): every sample the board sent comes out once, each thread's in order."""
    with rig.open_rig(REAL.format(seed=4)) as r:
        r.start_stream(200)
        stop = threading.Event()
        blocks: dict[str, list] = {"a": [], "b": [], "waiter": []}

        def caller(name):
            while not stop.is_set():
                blocks[name].append(r.read())
                time.sleep(0.001)

        threads = [threading.Thread(target=caller, args=(k,)) for k in ("a", "b")]
        for th in threads:
            th.start()
        for _ in range(10):
            blocks["waiter"].append(r.read(timeout=0.05))
            time.sleep(0.05)
        stop.set()
        for th in threads:
            th.join()
        r.stop_stream()
        r.ping()  # its PONG comes after every sample the board sent
        blocks["waiter"].append(r.read())
        sent, overruns = r.serial.firmware.samples_sent, r.stats["overruns"]
    for parts in blocks.values():
        mine = np.concatenate(parts)
        assert np.all(np.diff(mine["t"]) > 0)
    every = np.concatenate([b for parts in blocks.values() for b in parts])
    seq = np.sort(every["seq"].astype(int))
    assert overruns == 0 and len(every) == sent > 100
    np.testing.assert_array_equal(seq, np.arange(seq[0], seq[0] + sent))
    assert len(blocks["a"]) > 50 and len(blocks["b"]) > 50


@settings(max_examples=25, deadline=None)
@given(
    ops=st.lists(
        st.one_of(st.floats(0.0, 0.08), st.sampled_from(["read", "pull", "look", "backed"])),
        min_size=1,
        max_size=40,
    )
)
def test_any_interleaving_of_reads_and_looks_hands_every_sample_out_once_in_order(ops):
    """On a simulated clock: advances (a float, [s]), the caller's read(), a pull, a look
    of the active reader and one of the backed-off reader, in any order (the reader thread
    runs too): the samples read are every one the board sent, in order."""
    with rig.open_rig(REAL.format(seed=2)) as r:
        ser = r.serial
        clock = [ser._now()]
        ser._now = lambda: clock[0]
        r.start_stream(400)
        got = []
        for op in ops:
            if isinstance(op, float):
                clock[0] += op
            elif op == "read":
                got.append(r.read())
            elif op == "pull":
                r._pull_now()
            else:
                with r._pump_lock:
                    r._read_once(pull=op == "backed")
        clock[0] += 0.01
        with r._pump_lock:
            r._read_once(pull=True)
        got.append(r.read())
        sent = ser.firmware.samples_sent
    s = np.concatenate(got)
    assert len(s) == sent and (sent == 0 or _consecutive(s))
    assert np.all(np.diff(s["t"]) > 0)


def test_a_callers_read_that_brings_more_than_the_buffer_counts_the_overruns():
    with rig.open_rig(REAL.format(seed=1), buffer_size=10) as r:
        r.start_stream(200)
        for _ in range(4):
            r.read()
            time.sleep(0.02)
        calls = _reader_port_calls(r)
        time.sleep(0.3)  # under PULLED_LOOK_S: the reader leaves the reading to the caller
        s = r.read()
        assert calls == []
        assert len(s) == 10 and _consecutive(s) and r.stats["overruns"] > 20


def test_a_lost_port_raises_after_the_buffered_samples_while_a_caller_reads():
    with rig.open_rig("mock://?seed=1&speed=1&disconnect_after=0.6") as r:
        r.start_stream(100)
        got = []
        with pytest.raises(rig.RigDisconnected, match="disconnected"):
            while True:
                got.append(r.read())
                time.sleep(0.05)
        s = np.concatenate(got)
        assert _consecutive(s) and s["t"][-1] <= 0.6 and len(s) >= 50
        assert not r.stats["connected"]


def test_a_board_reset_is_handled_by_the_callers_reads():
    """A HELLO (the board reset) that a caller's read finds: counted, the command
    dropped (the board booted with its motors off), the stream asked for again."""
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(50)
        r.read(timeout=1.0)
        r.set_motors([0.2, 0.0, 0.0], hold=2.0)
        for _ in range(3):
            r.read()
            time.sleep(0.05)
        with r.serial._lock:
            r.serial._emit(r.serial.firmware.boot())
        got = []
        for _ in range(10):
            got.append(r.read())
            time.sleep(0.05)
        after = np.concatenate(got)
        assert r.stats["board_resets"] == 1 and r._hold is None
        assert 5 <= after["seq"][-1] <= len(after)  # streaming again, counted from the boot
        assert not after["motors"][-3:].any()


def test_a_recording_is_flushed_while_nobody_reads(tmp_path):
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(50)
        r.read(timeout=1.0)
        r.read()
        rec = r.record(tmp_path / "take.bin", flush_s=0.1)
        size = rec.flushed_bytes
        time.sleep(0.4)  # under PULLED_LOOK_S: the reader is still backed off
        assert rec.flushed_bytes > size + 10 * wire.frame_size("SAMPLE")


@pytest.mark.parametrize("end", ["stop_recording", "close"])
def test_a_take_keeps_what_arrived_while_the_reader_was_backed_off(tmp_path, end):
    """A take of 0.2 s started right after a read(): the reader, backed off for the
    caller, had not looked at the port yet, and the take came out empty (the old reader
    kept ~18 of its ~20 samples). stop_recording (close's too) first reads the port."""
    from origami_lab.rig import recording

    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(100)
        r.read(timeout=1.0)
        r.read()
        r.record(tmp_path / "take.bin")
        t0 = r.latest()["t"]
        time.sleep(0.2)
        t_stop = r.serial._now()
        getattr(r, end)()
    s = recording.read_recording(tmp_path / "take.bin", progress=False).samples
    assert len(s) >= 15 and _consecutive(s), len(s)
    assert s["t"][0] - t0 <= 0.02 and t_stop - s["t"][-1] <= 0.02


def test_latest_and_stats_are_fresh_while_the_reader_is_backed_off():
    """A loop that polls latest() (or stats) after a read(): the reader, backed off for
    read()s that no longer come, left both 0.3 s old (the old reader: under 0.05 s).
    They read the port first, as read() does."""
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(100)
        r.read(timeout=1.0)
        r.read()
        time.sleep(0.3)
        frames = r.stats["frames"]
        assert r.serial._now() - r.latest()["t"] <= 0.03
        time.sleep(0.2)
        assert r.stats["frames"] >= frames + 15


@pytest.mark.parametrize("url", [REAL.format(seed=1), "mock://?seed=1&speed=4", MAX.format(seed=1)])
def test_a_read_waiting_when_another_thread_closes_the_rig_returns(url):
    """A cell in read(timeout=30) while the panel's Disconnect closes the rig (no stream:
    nothing will come): the wait sat out its 30 s; it ends with the close."""
    r = rig.open_rig(url)
    got = []
    th = threading.Thread(target=lambda: got.append(r.read(timeout=30.0)))
    th.start()
    time.sleep(0.2)
    r.close()
    th.join(timeout=10.0)
    assert not th.is_alive() and len(got) == 1 and len(got[0]) == 0


def test_a_wait_after_a_read_is_served_at_once():
    """read(timeout) and ping() right after a read() wake the backed-off reader (else
    it would sleep until PULLED_LOOK_S after the read)."""
    with rig.open_rig(REAL.format(seed=1)) as r:
        r.start_stream(50)
        r.read(timeout=1.0)
        r.read()
        assert len(r.read(timeout=0.45))
        r.read()
        assert r.ping(timeout=0.45) < 0.45


def test_only_a_real_time_or_slower_mock_is_read_by_its_caller():
    for url, pulled in (("mock://?speed=1", True), ("mock://?speed=0.5", True),
                        ("mock://?speed=4", False), ("mock://?speed=max", False)):  # fmt: skip
        with rig.open_rig(url) as r:
            assert r._pull is pulled, url


def test_closing_while_another_thread_reads_leaves_it_an_empty_read_not_an_error():
    """A caller's read in flight when close() runs finishes before the port closes;
    later reads find the rig closed and return nothing, as before there were pulls."""
    r = rig.open_rig(REAL.format(seed=1))
    r.start_stream(200)
    errors, stop = [], threading.Event()

    def caller():
        while not stop.is_set():
            try:
                r.read()
            except rig.RigError as e:
                errors.append(e)
                return

    th = threading.Thread(target=caller)
    th.start()
    time.sleep(0.2)
    r.close()
    time.sleep(0.05)
    stop.set()
    th.join()
    assert errors == [] and len(r.read()) == 0
