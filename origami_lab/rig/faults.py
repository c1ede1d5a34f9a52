"""Wiring faults a simulated rig can be given, applied where the plant meets the board.

A freshly built rig fails in a few ordinary ways (issue 15). ``mock://`` and ``sim://``
take them as one URL option, ``fault=``, a comma-separated list::

    mock://?speed=max&fault=open:2            thread 2 not connected (open circuit)
    mock://?fault=short:1-2                   threads 1 and 2 touch
    mock://?fault=r4:1:470                    channel 1's bridge resistor R4 is 470 Ω
    mock://?fault=reversed:1                  motor 1 wired backwards
    mock://?fault=swapped:1-2                 motors 1 and 2 on each other's outputs
    mock://?fault=stuck:2                     limit input 2 stuck closed
    mock://?fault=stuck:2:open                limit input 2 never closes
    mock://?fault=dead-supply                 the motor supply is off (or the drivers in standby)
    mock://?fault=old-firmware                HELLO reports an older firmware (mock:// only)

Channels, motors and switches are numbered from 1, as on the board and in the wiring.

The faults sit in :class:`Coupling`, which stands between the plant and what reads its
pins -- :class:`~origami_lab.rig.firmware_model.FirmwareModel` on ``mock://``, the
simavr harness's :class:`~origami_lab.rig.sim.PlantLink` on ``sim://`` -- so the firmware
sees exactly what it would on faulty hardware: the plant itself (and the truth it
declares) stays healthy. The coupling also carries the student's hand on a simulated
rig, :class:`Bench` (``ser.bench``): pressing a limit switch, which the self-test asks
for (:mod:`origami_lab.rig.selftest`).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np

from origami_lab import bridge

__all__ = ["FAULT_KINDS", "OPEN_OHM", "Bench", "Coupling", "Fault", "parse_faults"]

OPEN_OHM = 1e9
"""What an open thread is to the bridge [Ω]: the pin then reads R4's pull to ground."""

FAULT_KINDS = {
    "open": "open:N (thread N not connected)",
    "short": "short:N-M (threads N and M touch)",
    "r4": "r4:N:OHMS (channel N's R4 has another value)",
    "reversed": "reversed:N (motor N wired backwards)",
    "swapped": "swapped:N-M (motors N and M swapped)",
    "stuck": "stuck:N or stuck:N:open (limit input N stuck closed, or never closing)",
    "dead-supply": "dead-supply (no motor supply)",
    "old-firmware": "old-firmware (HELLO reports firmware 0.0.1)",
}
"""The faults ``fault=`` takes and their syntax."""

OLD_FIRMWARE = (0, 0, 1)
"""The version an ``old-firmware`` HELLO reports: older than any kit."""


@dataclasses.dataclass(frozen=True)
class Fault:
    """One injected fault.

    Attributes
    ----------
    kind : str
        A key of :data:`FAULT_KINDS`.
    channels : tuple of int
        Channels (motors, switches) it concerns, from 0 (the URL's numbers less one).
    value : float or None
        ``r4``: the resistor's value [Ω]; ``stuck``: 1.0 stuck closed, 0.0 stuck open.
    """

    kind: str
    channels: tuple[int, ...] = ()
    value: float | None = None

    def __str__(self) -> str:
        parts = [self.kind]
        if self.channels:
            parts.append("-".join(str(c + 1) for c in self.channels))
        if self.kind == "r4":
            parts.append(f"{self.value:g}")
        elif self.kind == "stuck" and self.value == 0.0:
            parts.append("open")
        return ":".join(parts)


_ONE = re.compile(r"^[1-9][0-9]*$")
_PAIR = re.compile(r"^([1-9][0-9]*)-([1-9][0-9]*)$")


def _parse_one(text: str) -> Fault:
    kind, _, rest = text.strip().partition(":")
    args = rest.split(":") if rest else []
    if kind in ("dead-supply", "old-firmware") and not args:
        return Fault(kind)
    if kind in ("open", "reversed") and len(args) == 1 and _ONE.match(args[0]):
        return Fault(kind, (int(args[0]) - 1,))
    if kind == "stuck" and len(args) in (1, 2) and _ONE.match(args[0]):
        if len(args) == 1 or args[1] in ("closed", "open"):
            closed = len(args) == 1 or args[1] == "closed"
            return Fault(kind, (int(args[0]) - 1,), 1.0 if closed else 0.0)
    if kind in ("short", "swapped") and len(args) == 1 and (m := _PAIR.match(args[0])):
        a, b = int(m[1]) - 1, int(m[2]) - 1
        if a != b:
            return Fault(kind, (a, b))
    if kind == "r4" and len(args) == 2 and _ONE.match(args[0]):
        ohms = float(args[1])
        if math.isfinite(ohms) and ohms > 0:
            return Fault(kind, (int(args[0]) - 1,), ohms)
    raise ValueError(text)


def parse_faults(text: str) -> tuple[Fault, ...]:
    """``"open:2,reversed:1"`` → the faults; ``ValueError`` naming the one not understood."""
    if not text.strip():
        return ()
    out = []
    for part in text.split(","):
        try:
            out.append(_parse_one(part))
        except ValueError:
            raise ValueError(part) from None
    return tuple(out)


EXPECTED = "must be a comma-separated list of " + ", ".join(FAULT_KINDS.values())
"""What ``fault=`` must be (the URL parser's message)."""


def check_channels(faults: tuple[Fault, ...], n_channels: int) -> None:
    """Refuse a fault on a channel the rig does not have (``ValueError`` naming it)."""
    for f in faults:
        for c in f.channels:
            if c >= n_channels:
                raise ValueError(f"fault {f} names channel {c + 1}, the rig has 1 to {n_channels}")


class Coupling:
    """The plant as the board's pins see it, with :class:`Fault` s applied.

    It offers what the firmware (model or harness link) uses of a
    :class:`~origami_lab.rig.plant.Plant` -- :meth:`step`, :meth:`adc_volts`,
    :meth:`counts`, :meth:`count_list`, :meth:`limit_list`, :meth:`limits`,
    :meth:`time_to_limits`, ``n_tendons`` -- and passes everything else to the plant.
    Without faults and with no switch pressed, every call is the plant's own.

    Parameters
    ----------
    plant : Plant
    faults : tuple of Fault
    """

    def __init__(self, plant, faults: tuple[Fault, ...] = ()) -> None:
        self.plant = plant
        self.faults = tuple(faults)
        self.n_tendons = plant.n_tendons
        n = self.n_tendons
        check_channels(self.faults, n)
        self._open = [f.channels[0] for f in self.faults if f.kind == "open"]
        self._shorts = [f.channels for f in self.faults if f.kind == "short"]
        chain = plant.params.sensor.chain
        self._chain = chain
        self._r4 = {}
        for f in self.faults:
            if f.kind == "r4":
                self._r4[f.channels[0]] = chain_with_r4(chain, f.value)
        self._sensor = bool(self._open or self._shorts or self._r4)
        # motor faults: a permutation and signs applied to the duties on the pins
        perm, sign = list(range(n)), [1.0] * n
        for f in self.faults:
            if f.kind == "swapped":
                a, b = f.channels
                perm[a], perm[b] = perm[b], perm[a]
            elif f.kind == "reversed":
                sign[f.channels[0]] = -1.0
        self._perm, self._sign = perm, sign
        self._dead = any(f.kind == "dead-supply" for f in self.faults)
        self._motor = self._dead or perm != list(range(n)) or sign != [1.0] * n
        self._stuck = {f.channels[0]: f.value for f in self.faults if f.kind == "stuck"}
        self._pressed: set[int] = set()
        self._switch = bool(self._stuck)

    def __getattr__(self, name: str):
        return getattr(self.plant, name)

    # ---------------------------------------------------------------- motors

    def motor_duties(self, duty) -> tuple[float, ...]:
        """What the motors get of the duties on the driver's pins (n,): a motor wired
        backwards turns the other way, swapped motors each other's, none without supply."""
        if not self._motor:
            return tuple(duty)
        if self._dead:
            return (0.0,) * self.n_tendons
        d = [0.0] * self.n_tendons
        for out, u in enumerate(duty):  # driver output ``out`` is wired to motor perm[out]
            d[self._perm[out]] = self._sign[out] * u
        return tuple(d)

    def step(self, dt: float, duty) -> None:
        """Advance the plant by ``dt`` [s] with the driver outputs' ``duty`` (n,)."""
        self.plant.step(dt, self.motor_duties(duty) if self._motor else duty)

    # ---------------------------------------------------------------- sensors

    def adc_volts(self) -> list[float]:
        """Each ADC pin's voltage [V]: the plant's, through the faulty wiring (noise kept)."""
        v = self.plant.adc_volts()
        if not self._sensor:
            return v
        r = self.plant.resistance()
        clean = self._chain.adc_input(r)
        rf = r.copy()
        for c in self._open:
            rf[c] = OPEN_OHM
        for a, b in self._shorts:  # the two node Bs joined: both read the threads' parallel
            rf[a] = rf[b] = 2.0 / (1.0 / rf[a] + 1.0 / rf[b])  # pair against R4 ∥ R4
        out = []
        for i, x in enumerate(v):
            chain = self._r4.get(i, self._chain)
            out.append(float(chain.adc_input(rf[i])) + (x - float(clean[i])))
        return out

    def counts(self) -> np.ndarray:
        """ADC counts of every pin (int64, (n,)), as :meth:`Plant.counts`."""
        return np.array(self.count_list(), dtype=np.int64)

    def count_list(self) -> list[int]:
        """:meth:`counts` as a list of ints, as :meth:`Plant.count_list`."""
        if not self._sensor:
            return self.plant.count_list()
        adc = self._chain.adc
        return [adc.code(v) for v in self.adc_volts()]

    # ---------------------------------------------------------------- switches

    def limit_list(self) -> list[int]:
        """The limit inputs as :meth:`Plant.limit_list` (+1 pulled-in end, −1 home, 0
        open): stuck ones as stuck (closed reads as home, the end the firmware takes for
        a switch closed at boot), pressed ones closed at the pulled-in end."""
        lim = self.plant.limit_list()
        if not self._switch:
            return lim
        for c in self._pressed:
            lim[c] = lim[c] or 1
        for c, closed in self._stuck.items():
            lim[c] = (lim[c] or -1) if closed else 0
        return lim

    def limits(self) -> np.ndarray:
        """:meth:`limit_list` as int8 (n,)."""
        return np.array(self.limit_list(), dtype=np.int8)

    def time_to_limits(self, resolution: float = 0.5e-3, duty=None) -> float:
        """The plant's :meth:`~origami_lab.rig.plant.Plant.time_to_limits`, for the
        driver outputs' ``duty`` (n,) as the faulty wiring hands it to the motors."""
        if duty is not None and self._motor:
            duty = self.motor_duties(duty)
        return self.plant.time_to_limits(resolution, duty=duty)

    def press(self, channel: int, closed: bool = True) -> None:
        """Hold limit switch ``channel`` (from 0) closed, or let it go (:class:`Bench`)."""
        if not 0 <= channel < self.n_tendons:
            raise ValueError(
                f"switch {channel + 1} does not exist: the rig has 1 to {self.n_tendons}"
            )
        (self._pressed.add if closed else self._pressed.discard)(channel)
        self._switch = bool(self._stuck or self._pressed)


class Bench:
    """A student's hand on a simulated rig (``ser.bench`` of ``mock://`` and ``sim://``).

    Only what a hand does on the real rig: press a limit switch and let it go. The
    self-test's ``ask`` callback uses it to answer "press switch N" on a simulated rig
    (:func:`origami_lab.rig.selftest.simulated_student`).
    """

    def __init__(self, coupling: Coupling, lock) -> None:
        self._coupling = coupling
        self._lock = lock
        self.n_switches = coupling.n_tendons
        """Limit inputs (one per tendon)."""

    def press_switch(self, number: int, closed: bool = True) -> None:
        """Press limit switch ``number`` (1..n, its pulled-in end); ``closed=False``: let go."""
        with self._lock:
            self._coupling.press(int(number) - 1, closed)


def chain_with_r4(chain: bridge.ReadoutChain, r4: float) -> bridge.ReadoutChain:
    """``chain`` with its bridge's R4 replaced by ``r4`` [Ω]."""
    return dataclasses.replace(chain, bridge=dataclasses.replace(chain.bridge, r4=r4))
