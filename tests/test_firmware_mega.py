"""The firmware built for the Arduino Mega 2560 (two modules, six channels) on simavr's
ATmega2560, driven through ``sim://?board=mega``.

As in test_firmware.py: the real sketch built by avr-gcc for the Mega, the host driver
over the harness's pty, the chip's pins read back from the harness, times the board's own.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import require, require_tool
from test_firmware import SIMAVR_HEADER, WAIT, read_after

from origami_lab import bridge, rig
from origami_lab.rig import firmware_model, wire

N = 6


@pytest.fixture(scope="module")
def built():
    """The Mega builds (both baud rates) and the harness."""
    require_tool("make", "avr-gcc", "avr-size", "cc")
    require(SIMAVR_HEADER.exists(), f"needs libsimavr-dev ({SIMAVR_HEADER})")
    from origami_lab.rig import sim

    return {baud: sim.build(baud, board="mega") for baud in sim.BAUDRATES}


def open_mega(query: str = "plant=0&speed=max", **kw) -> rig.Rig:
    return rig.open_rig(f"sim://?board=mega&{query}", timeout=WAIT, **kw)


def test_the_mega_build_is_an_atmega2560_elf(built):
    """The build is for the ATmega2560 (ELF e_flags: avr6), in its own folder."""
    for elf, _ in built.values():
        assert elf.parent.name.startswith("mega-")
        head = elf.read_bytes()[:52]
        assert head[:4] == b"\x7fELF" and int.from_bytes(head[18:20], "little") == 83  # EM_AVR
        assert int.from_bytes(head[36:40], "little") & 0x7F == 6  # E_AVR_MACH_AVR6


@pytest.mark.parametrize("baud", [115200, 1000000])
def test_hello_declares_six_channels_as_the_mock_does(built, baud):
    """HELLO says 6 channels and the rate limits for 6-channel frames; mock:// with six
    tendons introduces itself the same (but the board id)."""
    hellos = []
    for r in (open_mega(baudrate=baud), rig.open_rig("mock://?tendons=6&speed=max", baudrate=baud)):
        with r:
            assert r.ping(timeout=WAIT) > 0
            hellos.append({k: v for k, v in r.hello.items() if k != "board_id"})
    assert hellos[0] == hellos[1]
    assert hellos[0]["n_channels"] == N
    assert hellos[0]["rate_max_hz"] == firmware_model.rate_max_hz(baud, N)


def test_the_uno_stays_the_default(built):
    """``sim://`` without board= is the Uno: three channels."""
    from origami_lab.rig import sim

    sim.build()
    with rig.open_rig("sim://?plant=0&speed=max", timeout=WAIT) as r:
        assert r.hello["n_channels"] == 3 and r.serial.harness.n_channels == 3


@pytest.mark.parametrize("baud", [115200, 1000000])
def test_six_channels_stream_each_its_own_input(built, baud):
    """Millivolts on A0..A5 come back as the datasheet's counts, each on its channel,
    at the highest rate the Mega build allows (270 Hz, 1,020 Hz), without an overrun."""
    adc = bridge.ADC.uno()  # the same 10-bit ADC on AVcc = 5 V
    rng = np.random.default_rng(6)
    cases = [np.arange(1, N + 1) * 700.0, [5000, 0, 4.9, 2500, 17.3, 6000]]
    cases += list(rng.uniform(0, 5000, (3, N)))
    with open_mega(baudrate=baud) as r:
        h = r.serial.harness
        assert h.n_channels == N
        rate = r.hello["rate_max_hz"]
        r.start_stream(rate)
        for mv in cases:
            h.set_adc(mv)
            t_set, _, _ = h.state()
            got = read_after(r, t_set + 0.002, n=20)
            assert got["counts"].shape == (20, N)
            expected = adc.counts(np.asarray(mv, dtype=float) * 1e-3)
            assert np.all(got["counts"] == expected), (mv, got["counts"][0], expected)
        s = r.read_for(0.5, timeout=WAIT)
        dt = np.diff(s["t"])
        np.testing.assert_allclose(dt, 1.0 / rate, atol=20e-6)
        assert not np.any(s["flags"] & wire.FLAG_OVERRUN)
        assert r.stats["crc_errors"] == 0


@pytest.mark.parametrize(
    "duties",
    [(0.5, -0.25, 1.0, -1.0, 0.75, 0.004), (-0.6, 0.9, 0.0, 0.3, -0.45, 1.0), (0.0,) * N],
)
def test_motor_commands_reach_all_six_drivers(built, duties):
    """SET_MOTORS → PWM duty on D2, D3, D5, D6, D7, D8 and IN1/IN2 of all three TB6612FNG."""
    d = np.asarray(duties)
    with open_mega() as r:
        h = r.serial.harness
        r.set_motors(d, hold=10.0)

        def settled():
            m = h.motors
            return h.stby == 1 and all(
                abs(m[k].duty - abs(d[k])) <= 1.5 / 256
                and (m[k].in1, m[k].in2) == (int(d[k] > 0), int(d[k] < 0))
                for k in range(N)
            )

        r.ping(timeout=WAIT)
        assert h.wait_for(settled, WAIT), h.motors
        np.testing.assert_allclose(h.applied(), d, atol=1.5 / 256)
        r.start_stream(100)
        np.testing.assert_array_equal(r.read_for(0.05, timeout=WAIT)["motors"][-1], d)


def test_limit_inputs_of_all_six_channels(built):
    """A closed limit input (A8..A13) raises its own FLAG_LIMIT and blocks its own pull."""
    with open_mega(keepalive=True) as r:
        h = r.serial.harness
        r.start_stream(100)
        r.set_motors(np.full(N, 0.5), hold=10.0)  # no lapse during the six checks
        assert h.wait_for(lambda: all(m.in1 == 1 for m in h.motors), WAIT)
        for k in range(N):
            h.set_limit(k + 1, True)
            t, _, _ = h.state()
            s = read_after(r, t + 0.002)
            flags = [bool(s["flags"][-1] & f) for f in wire.FLAG_LIMITS[:N]]
            assert flags == [i == k for i in range(N)], (k, flags)
            expected = np.full(N, 0.5)
            expected[k] = 0.0
            np.testing.assert_array_equal(s["motors"][-1], expected)
            h.set_limit(k + 1, False)  # free again: the pull goes on


def test_watchdog_stops_all_six_motors(built):
    """With the host silent, all six motors stop ORIGAMI_WATCHDOG_MS after the last frame."""
    with open_mega(keepalive=False) as r:
        h = r.serial.harness
        r.start_stream(50)
        r.set_motors([0.5, -0.5, 0.25, -0.25, 1.0, -1.0])
        assert h.wait_for(lambda: h.motors[5].in2 == 1, WAIT)
        t_on = h.first_event(lambda e: e.motor == 1 and e.in1 == 1).t
        assert h.wait_for(lambda: h.stby == 0, WAIT), "the watchdog never tripped"
        latency = h.first_event(lambda e: e.motor == 0 and e.duty == 0, after=t_on).t - t_on
        assert wire.WATCHDOG_MS * 1e-3 - 200e-6 <= latency <= wire.WATCHDOG_MS * 1e-3 + 0.005
        assert h.wait_for(lambda: not h.applied().any(), WAIT)
        t, _, _ = h.state()
        s = read_after(r, t)
        assert np.all(s["flags"] & wire.FLAG_WATCHDOG) and not s["motors"].any()


def test_the_plant_follows_each_of_six_motors(built):
    """``sim://?board=mega`` with its 6-tendon plant: motor k pulls tendon k only."""
    with open_mega("seed=3&speed=max") as r:
        plant = r.serial.plant
        assert plant.n_tendons == N
        r.start_stream(100)
        for k in range(N):
            l0 = plant.lengths.copy()
            duty = np.zeros(N)
            duty[k] = 1.0
            r.set_motors(duty)
            r.read_for(0.2, timeout=WAIT)
            r.set_motors(np.zeros(N))
            r.read_for(0.3, timeout=WAIT)  # the gearmotor coasts to rest
            moved = plant.lengths - l0
            assert moved[k] < -1e-3 and np.all(np.abs(np.delete(moved, k)) < 1e-6), (k, moved)
        after = read_after(r, r.latest()["t"] - 0.05)["counts"].mean(axis=0)
        expected = plant.params.sensor.chain.counts(plant.resistance())
        assert np.all(np.abs(after - expected) <= 3)


def test_a_plant_of_the_wrong_size_is_refused(built):
    """PlantLink couples one tendon per channel and says so otherwise."""
    from origami_lab.rig import sim
    from origami_lab.rig.plant import Plant

    elf, exe = built[115200]
    with sim.Harness(elf, exe, board="mega") as h:
        with pytest.raises(ValueError, match="3 tendons but the board 6 channels"):
            sim.PlantLink(h, Plant())


def test_the_mega_has_no_simulated_bootloader():
    """bootloader=1 is the Uno's Optiboot: refused on the Mega, with the reason."""
    with pytest.raises(rig.RigError, match="Optiboot"):
        rig.open_rig("sim://?board=mega&bootloader=1")


def test_the_mega_plant_takes_a_payload_and_an_obstacle(built):
    """``load=`` and ``obstacle=`` reach the coupled plant: six tendons share the weight."""
    with open_mega("speed=max&load=0.1&obstacle=x:0.02") as r:
        plant = r.serial.plant
        np.testing.assert_allclose(plant.tensions(), 0.1 * 9.81 / N, rtol=1e-4)
        assert plant.obstacle is not None and plant.obstacle.offset == 0.02
        r.serial.set_payload(0.0)
        r.serial.set_obstacle(None)
        assert not plant.tensions().any() and plant.obstacle is None
