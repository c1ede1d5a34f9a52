"""Commands lapse on the real firmware: a loop that raises stops the motors (sim://).

The same as ``test_rig_driver``'s mock test, against the compiled firmware on simavr:
the pins are read back from the harness and timed by the board's clock.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from conftest import require, require_tool

from origami_lab import rig
from origami_lab.rig import wire

WAIT = 20.0  # wall seconds before giving up on the simulator


@pytest.fixture(scope="module")
def built():
    require_tool("make", "avr-gcc", "avr-size", "cc")
    require(Path("/usr/include/simavr/sim_avr.h").exists(), "needs libsimavr-dev")
    from origami_lab.rig import sim

    return sim.build(115200)


def _event(h, match, after=-1.0) -> bool:
    try:
        h.first_event(match, after)
    except LookupError:
        return False
    return True


def _samples_after(r, t_board: float, span: float):
    """Samples stamped after board time ``t_board`` [s], until they cover ``span`` [s]
    (the buffer may still hold older ones: a chip at speed=max runs ahead of the host)."""
    parts, deadline = [], time.monotonic() + WAIT
    while not parts or parts[-1]["t"][-1] - parts[0]["t"][0] < span:
        chunk = r.read(timeout=0.05)
        chunk = chunk[chunk["t"] > t_board]
        if len(chunk):
            parts.append(chunk)
        assert time.monotonic() < deadline, f"no {span} s of samples after t = {t_board} s"
    return np.concatenate(parts)


@pytest.mark.parametrize("speed", ["1", "max"])
def test_a_loop_that_raises_stops_the_motors_within_500_ms_on_the_firmware(built, speed):
    with rig.open_rig(f"sim://?plant=0&speed={speed}", timeout=WAIT) as r:
        h = r.serial.harness
        r.start_stream(100)
        r.read_for(0.05, timeout=WAIT)
        try:
            r.set_motors([0.5, 0.0, -0.25])
            raise RuntimeError("a bug in the student's loop")
        except RuntimeError:
            pass
        assert h.wait_for(lambda: _event(h, lambda e: e.motor == 1 and e.duty > 0), WAIT)
        t_on = h.first_event(lambda e: e.motor == 1 and e.in1 == 1).t  # the command handled
        t_pwm = h.first_event(lambda e: e.motor == 1 and e.duty > 0).t
        assert h.wait_for(lambda: _event(h, lambda e: e.motor == 1 and e.duty == 0, t_pwm), WAIT)
        t_off = h.first_event(lambda e: e.motor == 1 and e.duty == 0, after=t_pwm).t
        s = _samples_after(r, t_off + 0.01, 0.1)  # stamped after the stop, 0.1 s of them
        stats = r.stats
    # The driver's own stop lands at 0.4-0.5 s; on a loaded host its STOP_ALL may come
    # late, and then the board's watchdog (500 ms plus its loop's latency) is the stop.
    assert t_off - t_on <= wire.WATCHDOG_MS * 1e-3 + 0.002, t_off - t_on
    assert h.stby == 1  # stopped by the host's STOP_ALL, not by the board's watchdog
    assert not np.any(s["flags"] & wire.FLAG_WATCHDOG) and not s["motors"].any()
    assert stats["lapsed_commands"] == 1
