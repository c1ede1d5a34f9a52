"""``mock://`` -- a pyserial URL handler that is the rig: firmware model + physics twin.

::

    import origami_lab.rig  # registers mock:// and replay:// with pyserial
    ser = serial.serial_for_url("mock://?seed=1&speed=max")

URL options (all optional; ``seed``, ``speed``, ``noise``, ``chain`` and ``tendons``
mean the same on every simulated rig, :mod:`origami_lab.rig.urls`):

``seed=INT``
    Seeds the plant, the faults and the board id (default 0).
``speed=1 | N | max``
    ``1`` real time (default); ``N`` N× faster than the wall clock; ``max``: simulated
    time advances only as the host reads -- each read that finds nothing waiting runs the
    simulation to the next frame the board sends (or by the read timeout when the board
    is silent). Deterministic for a seed and a command sequence.
``tendons=N``
    N tendons evenly spaced from +y (default 3, the paper's): the plant, the firmware
    model and HELLO's ``n_channels`` follow.
``modules=N``
    A stack of N = 1 … 3 modules (:meth:`~origami_lab.geometry.StackGeometry.uniform`
    of the ``tendons=`` module), its tendons routed as
    :class:`~origami_lab.geometry.StackGeometry` says, one motor and channel each
    (HELLO declares N·tendons channels): the plant is a
    :class:`~origami_lab.rig.plant.StackPlant` and the truth carries every module's
    configuration. Default 1, the single module (:class:`~origami_lab.rig.plant.Plant`).
``drop=P``, ``corrupt=P``
    Probability per byte, in each direction, that a byte is lost or replaced by a random
    one (the decoders must cope).
``disconnect_after=S``
    After S simulated seconds the device vanishes: reads and writes raise
    :class:`serial.SerialException`, as pyserial does when a USB cable is pulled.
``reset_on_open=S``
    The Uno's auto-reset: opening the port holds the board in its bootloader for S
    simulated seconds (bytes sent meanwhile are lost) before it boots and says HELLO.
    Default 0: the board boots the instant the port opens.
``noise=V``
    ADC input noise [V rms], replacing :class:`~origami_lab.rig.plant.SensorParams`'s.
``fault=KIND:ARGS,…``
    Wiring faults between the plant and the firmware model (:mod:`origami_lab.rig.faults`:
    ``open:2``, ``short:1-2``, ``r4:1:470``, ``reversed:1``, ``swapped:1-2``,
    ``stuck:2``, ``dead-supply``, ``old-firmware``). The plant's truth stays healthy; a
    student's hand on the switches is ``ser.bench`` (:class:`~origami_lab.rig.faults.Bench`).
``chain=paper|amplified``
    The readout behind the threads: ``paper`` (default), the paper's bridge straight
    into the Uno; ``amplified``, the kit's recommended circuit of hardware/bridge.md
    (3.3 V bridges, an AD623 per tendon; :func:`~origami_lab.rig.plant.amplified_sensor`).
    HELLO declares it, and ``open_rig`` decodes with it.
``load=KG``
    A payload of KG kilograms on the tip (default 0), hanging from the tube
    (:meth:`~origami_lab.rig.plant.Plant.set_payload`): the motors feel it, the
    threads' resistance does not.
``obstacle=AXIS:OFFSET``
    A plane the tip cannot pass, e.g. ``x:0.02`` keeps the tip at x ≤ 20 mm
    (:class:`~origami_lab.rig.plant.Obstacle`).

Both can be put and removed during a run: ``ser.set_payload(kg)``,
``ser.set_obstacle(Obstacle | None)`` (``rig.serial`` through the driver).

The truth, for scoring only, is declared as ``ser.truth_source`` (a
:class:`~origami_lab.rig.truth.TruthSource` on the board's clock). Through the driver::

    with rig.open_rig("mock://?seed=1&speed=max") as r:
        ...
        now = r.truth()                                      # t, lengths, config, tip
        take = MocapTracker(seed=1).observe(r.truth_source)  # simulated OptiTrack take
        mocap.write_motive_csv("take.csv", take)             # origami_lab.mocap

(:class:`~origami_lab.rig.trackers.MocapTracker` has its own Y-up frame, pose, clock
offset, noise and occlusions; the estimator must never read the truth.)
"""

from __future__ import annotations

import dataclasses
import threading
import time

import numpy as np
from serial.serialutil import PortNotOpenError, SerialException

from origami_lab.geometry import StackGeometry, even_tendon_angles
from origami_lab.rig import urls
from origami_lab.rig.faults import OLD_FIRMWARE, Bench, Coupling
from origami_lab.rig.firmware_model import FIRMWARE_VERSION, FirmwareModel
from origami_lab.rig.plant import Obstacle, Plant, PlantParams, StackPlant, amplified_sensor
from origami_lab.rig.truth import TruthSource
from origami_lab.rig.virtual import VirtualLine

OPTIONS = {
    **urls.COMMON,
    "modules": urls.MODULES,
    "drop": urls.PROBABILITY,
    "corrupt": urls.PROBABILITY,
    "disconnect_after": urls.TIME,
    "reset_on_open": urls.Option(0.0, urls.TIME.parse, urls.TIME.expected),
    "load": urls.LOAD,
    "obstacle": urls.OBSTACLE,
    "fault": urls.FAULT,
}
"""The options ``mock://`` takes (:mod:`origami_lab.rig.urls` says what each means)."""
_MAX_IDLE_STEP = 0.05
"""At speed=max, how far one empty read advances a silent board [s] when no timeout is set."""


def _parse(url: str) -> dict:
    opts = urls.parse_url(url, "mock", OPTIONS)[1]
    world_options(url, opts)
    return opts


def world_options(url: str, opts: dict) -> None:
    """``obstacle=`` text → :class:`Obstacle` in ``opts``, or the URL's error."""
    if opts.get("obstacle") is not None:
        try:
            opts["obstacle"] = Obstacle.parse(opts["obstacle"])
        except ValueError as e:
            raise urls.URLOptionError(f"{url}: obstacle: {e}") from None


def apply_world(plant: Plant, opts: dict) -> None:
    """Put the URL's payload (``load=``) and obstacle (``obstacle=``) on ``plant``."""
    if opts.get("load"):
        plant.set_payload(opts["load"])
    if opts.get("obstacle") is not None:
        plant.set_obstacle(opts["obstacle"])


def plant_params(tendons: int = 3, chain: str = "paper", noise: float | None = None,
                 modules: int = 1) -> PlantParams:  # fmt: skip
    """The plant behind a simulated rig's URL options: ``tendons`` evenly spaced
    (the paper's three by default), the ``chain`` readout, the ADC ``noise`` [V rms], and
    with ``modules`` > 1 a stack of that many such modules
    (:meth:`StackGeometry.uniform <origami_lab.geometry.StackGeometry.uniform>`)."""
    params = PlantParams()
    if tendons != len(params.body.geometry.tendon_angles):
        g = dataclasses.replace(params.body.geometry, tendon_angles=even_tendon_angles(tendons))
        params = dataclasses.replace(params, body=dataclasses.replace(params.body, geometry=g))
    if modules > 1:
        g = StackGeometry.uniform(modules, params.body.geometry)
        params = dataclasses.replace(params, body=dataclasses.replace(params.body, geometry=g))
    if chain == "amplified":
        params = dataclasses.replace(params, sensor=amplified_sensor(params))
    if noise is not None:
        params = dataclasses.replace(
            params, sensor=dataclasses.replace(params.sensor, noise_v=noise)
        )
    return params


class Serial(VirtualLine):
    """A serial port whose other end is the simulated rig (see the module docstring)."""

    BAUDRATES = (9600, 19200, 38400, 57600, 115200, 230400, 250000, 500000, 1000000, 2000000)

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        if self._port is None:
            raise SerialException("Port must be configured before it can be used.")
        o = _parse(self._port)
        self.options = o
        params = plant_params(o["tendons"], o["chain"], o["noise"], o["modules"])
        plant = StackPlant if o["modules"] > 1 else Plant
        self.plant = plant(params, seed=o["seed"])
        apply_world(self.plant, o)
        seeds = np.random.SeedSequence([o["seed"], 0x6D6F636B]).spawn(3)
        self._rng_up, self._rng_down = (np.random.default_rng(s) for s in seeds[:2])
        board_id = int(np.random.default_rng(seeds[2]).integers(1, 2**32))
        try:
            coupling = Coupling(self.plant, o["fault"])
        except ValueError as e:
            raise urls.URLOptionError(f"{self._port}: {e}") from None
        old = any(f.kind == "old-firmware" for f in o["fault"])
        version = OLD_FIRMWARE if old else FIRMWARE_VERSION
        self.firmware = FirmwareModel(coupling, board_id=board_id, baudrate=self._baudrate,
                                      chain=o["chain"], fw_version=version)  # fmt: skip
        self.paced_by_reader = o["speed"] is None
        self.pull_by_caller = not self.paced_by_reader and o["speed"] <= 1
        """Whoever calls the driver's ``read()`` may read this port in its own thread
        (:data:`~origami_lab.rig.driver.PULLED_LOOK_S`): ``in_waiting`` runs the
        simulation to now, a read of what waits never blocks, and board time runs no
        faster than the wall clock the driver's reader plans its looks in."""
        self._lock = threading.Lock()
        self.bench = Bench(coupling, self._lock)
        """A student's hand on the rig's switches (:class:`~origami_lab.rig.faults.Bench`)."""
        self._out = bytearray()
        self._t_sim = 0.0  # plant time [s]
        self._wall0 = time.monotonic()
        self.boot_time = o["reset_on_open"]
        self.truth_source = TruthSource(self.plant, lock=self._lock, boot_time=self.boot_time)
        """The plant's truth, declared (the driver's :meth:`Rig.truth`)."""
        self._booted = False
        self._gone = False
        self.is_open = True
        with self._lock:
            self._advance(0.0)

    def close(self) -> None:
        self.is_open = False
        super().close()

    def truth_now(self):
        """(lengths (n,), Config, tip (3,)) of the plant now, for scoring and ghosts only
        (through the driver: :meth:`Rig.truth`).

        Read under the lock the simulation steps under, so a reader thread stepping the
        plant can never hand out half-updated lengths.
        """
        with self._lock:
            return self.plant.snapshot()

    def set_payload(self, mass: float, gravity=None) -> None:
        """Hang ``mass`` [kg] on the tip from now on (0 removes it): the world, not a
        truth; see :meth:`Plant.set_payload`. Taken under the simulation's lock."""
        with self._lock:
            self.plant.set_payload(mass, gravity)

    def set_obstacle(self, obstacle) -> None:
        """Put an :class:`Obstacle` (or its ``AXIS:OFFSET`` text) in the tip's way from
        now on; None removes it (:meth:`Plant.set_obstacle`)."""
        with self._lock:
            self.plant.set_obstacle(Obstacle.parse(obstacle))

    # --------------------------------------------------------------- simulated time

    def _now(self) -> float:
        """Plant time the host has reached [s]."""
        if self.paced_by_reader:
            return self._t_sim
        return (time.monotonic() - self._wall0) * self.options["speed"]

    def _advance(self, t: float, board_t: float | None = None) -> None:
        """Run bootloader, firmware and plant to plant time ``t`` (lock held).

        ``board_t``, when given, is the same instant in board time, passed exactly so
        that rounding in ``t - boot_time`` cannot stop the board just short of an event.
        """
        lost = self.options["disconnect_after"]
        if lost is not None and t >= lost:
            t, board_t = lost, None
            self._gone = True
        if not self._booted:
            boot = self.boot_time
            if t < boot:
                self.plant.step(t - self.plant.t, np.zeros(self.plant.n_tendons))
                self._t_sim = max(self._t_sim, t)
                return
            self.plant.step(boot - self.plant.t, np.zeros(self.plant.n_tendons))
            self._booted = True
            self._emit(self.firmware.boot())
        self._emit(self.firmware.run_until(t - self.boot_time if board_t is None else board_t))
        self._t_sim = max(self._t_sim, t)

    def _emit(self, data: bytes) -> None:
        if data:
            self._out += self._damage(data, self._rng_down)

    def _damage(self, data: bytes, rng: np.random.Generator) -> bytes:
        drop, corrupt = self.options["drop"], self.options["corrupt"]
        if not (drop or corrupt):
            return data
        b = np.frombuffer(data, dtype=np.uint8).copy()
        if corrupt:
            hit = rng.random(b.size) < corrupt
            b[hit] = rng.integers(0, 256, int(hit.sum()), dtype=np.uint8)
        if drop:
            b = b[rng.random(b.size) >= drop]
        return b.tobytes()

    def _check(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        if self._gone:
            raise SerialException(f"{self._port}: device disconnected (simulated)")

    # ------------------------------------------------------------------ serial API

    @property
    def in_waiting(self) -> int:
        with self._lock:
            self._check()
            self._advance(self._now())
            self._check()
            return len(self._out)

    def read(self, size: int = 1) -> bytes:
        """Up to ``size`` bytes from the board; waits up to ``timeout`` (see speed=)."""
        timeout = self._timeout
        wall_deadline = None if timeout is None else time.monotonic() + timeout
        sim_deadline = None
        while True:
            with self._lock:
                self._check()
                if self.paced_by_reader:
                    if sim_deadline is None:
                        sim_deadline = self._t_sim + (_MAX_IDLE_STEP if not timeout else timeout)
                    if len(self._out) < size:
                        # run to the last SAMPLE that still fits in ``size``, in one go
                        frames = max(1, (size - len(self._out)) // self.firmware.sample_bytes)
                        nxt = self.firmware.next_event(frames)
                        if self._booted and nxt + self.boot_time <= sim_deadline:
                            self._advance(max(nxt + self.boot_time, self._t_sim), nxt)
                        else:
                            self._advance(sim_deadline)
                elif len(self._out) < size:  # (bytes already waiting go out as they are)
                    self._advance(self._now())
                self._check()
                if len(self._out) >= size or (timeout == 0):
                    return self._take(size)
                if self.paced_by_reader:
                    if self._t_sim >= sim_deadline:
                        return self._take(size)
                    continue
                wait = self._wall_until(self.firmware.next_event() + self.boot_time)
            if wall_deadline is not None:
                left = wall_deadline - time.monotonic()
                if left <= 0:
                    with self._lock:
                        return self._take(size)
                wait = min(wait, left)
            time.sleep(min(max(wait, 2e-4), 0.05))

    def _wall_until(self, t_sim: float) -> float:
        return (t_sim - self._now()) / self.options["speed"]

    def _take(self, size: int) -> bytes:
        data = bytes(self._out[:size])
        del self._out[:size]
        return data

    def write(self, data) -> int:
        """Send bytes to the board; it answers at once (in simulated time)."""
        data = bytes(data)
        with self._lock:
            self._check()
            self._advance(self._now())
            self._check()
            if self._booted:
                self._emit(self.firmware.receive(self._damage(data, self._rng_up)))
        return len(data)

    def reset_input_buffer(self) -> None:
        with self._lock:
            self._check()
            self._out.clear()

    def reset_output_buffer(self) -> None:
        self._check()
