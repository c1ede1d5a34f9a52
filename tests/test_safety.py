"""Commands lapse on the real firmware: a loop that raises stops the motors (sim://).

The same as ``test_rig_driver``'s mock test, against the compiled firmware on simavr:
the pins are read back from the harness and timed by the board's clock.
"""

from __future__ import annotations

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
        s = r.read_for(0.1, timeout=WAIT)
        while s["t"][-1] < t_off + 0.2:  # what was buffered before the stop, and more
            s = np.concatenate([s, r.read_for(0.1, timeout=WAIT)])
        s = s[s["t"] > t_off + 0.1]  # stamped well after the stop
        stats = r.stats
    # The driver's own stop lands at 0.4-0.5 s; on a loaded host its STOP_ALL may come
    # late, and then the board's watchdog (500 ms plus its loop's latency) is the stop.
    assert t_off - t_on <= wire.WATCHDOG_MS * 1e-3 + 0.002, t_off - t_on
    assert h.stby == 1  # stopped by the host's STOP_ALL, not by the board's watchdog
    assert len(s) >= 5
    assert not np.any(s["flags"] & wire.FLAG_WATCHDOG) and not s["motors"].any()
    assert stats["lapsed_commands"] == 1
