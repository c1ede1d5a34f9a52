"""The rig: one wire format, the host driver, and the backends behind a URL.

``open_rig(url)`` returns a :class:`Rig` for any of

- ``mock://?seed=1&speed=max`` -- the firmware's behaviour and the physics twin in Python
  (:mod:`origami_lab.rig.protocol_mock`);
- ``sim://?seed=1`` -- the real firmware, compiled by avr-gcc, on a simulated ATmega328P
  (simavr), its ADC fed by the same plant (:mod:`origami_lab.rig.sim`);
- ``webserial://?baud=115200`` -- the Uno on the student's laptop, reached through the
  notebook page's Web Serial port (:mod:`origami_lab.rig.webserial`; show its button with
  ``rig.webserial.connect()``);
- ``replay://PATH`` -- a recording played back (:mod:`origami_lab.rig.recording`);
- a serial port such as ``/dev/ttyACM0`` or ``COM3`` -- the Arduino.

The board's HELLO declares what the host needs: the channel count (which sizes the
samples, :attr:`Rig.sample_dtype`) and the readout circuit (:attr:`Rig.chain`). A
simulated rig also declares its plant's truth, :meth:`Rig.truth`, for scoring only.

``self_test(r)`` (:mod:`origami_lab.rig.selftest`) checks a newly built rig step by step
and says in words what to fix; ``mock://?fault=…`` and ``sim://?fault=…`` give the
simulated rigs the faults it finds (:mod:`origami_lab.rig.faults`).

Importing this package registers those URL schemes with pyserial by appending the
package to ``serial.protocol_handler_packages`` (the one piece of module-level state).
"""

from __future__ import annotations

import serial

if __name__ not in serial.protocol_handler_packages:
    serial.protocol_handler_packages.append(__name__)

from origami_lab.rig.driver import (
    SAMPLE_DTYPE,
    Rig,
    RigDisconnected,
    RigError,
    RigProtocolError,
    RigTimeout,
    RigURLError,
    list_ports,
    open_rig,
)
from origami_lab.rig.selftest import SelfTestReport, self_test


def __getattr__(name: str):
    # rig.webserial on first use: the bridge's web server is not loaded with the rig.
    if name == "webserial":
        import importlib

        return importlib.import_module("origami_lab.rig.webserial")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "SAMPLE_DTYPE",
    "Rig",
    "RigDisconnected",
    "RigError",
    "RigProtocolError",
    "RigTimeout",
    "RigURLError",
    "SelfTestReport",
    "list_ports",
    "open_rig",
    "self_test",
]
