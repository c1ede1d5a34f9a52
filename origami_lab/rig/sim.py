"""``sim://`` -- the real firmware on a simulated ATmega328P or ATmega2560, the plant on its pins.

::

    from origami_lab import rig

    with rig.open_rig("sim://?seed=1") as r:      # the same Rig as for mock:// or a port
        r.start_stream(100)
        r.set_motors([0.5, 0.0, 0.0])
        samples = r.read_for(1.0)

Opening a ``sim://`` URL

1. builds what is missing: the firmware (``make -C hardware/firmware BAUD=... BOARD=...``,
   with arduino-mk and avr-gcc) and the simavr harness (``make -C hardware/sim``);
2. starts the harness (``hardware/sim/origami_sim.c``), which runs the firmware's ELF at
   16 MHz and exposes its UART as a pseudo-terminal;
3. couples a :class:`~origami_lab.rig.plant.Plant` to the chip in lock step: every
   ``step_us`` of board time the harness reports the TB6612FNG inputs (PWM duty measured
   on the pins, IN1, IN2, STBY), the plant advances with the duties they apply, and its
   bridge voltages go back into the ADC inputs (A0 ..) and its end-stops into the limit
   inputs (the board's pin map: ``hardware/firmware/origami_rig/boards.h``);
4. opens the pseudo-terminal as an ordinary serial port.

The driver then talks to the compiled firmware byte for byte as it would to the board.

URL options (all optional):

``seed=INT``
    Seeds the plant (default 0).
``board=uno | mega``
    The Arduino Uno (ATmega328P, 3 channels: one module; the default) or the Arduino
    Mega 2560 (ATmega2560, 6 channels: two stacked modules, hardware/wiring.md). The
    firmware is built for it (``make BOARD=mega``) and its HELLO declares the channels.
    The plant gets one tendon per channel (:func:`board_plant`).
``speed=1 | N | max``
    Board time at 1× (default) or N× the wall clock; ``max`` runs the chip as fast as
    the host allows (several times real time when unloaded). Judge rates by the board's
    time stamps, never by the wall clock.
``load=KG``, ``obstacle=AXIS:OFFSET``
    A payload and an obstacle on the plant, as on ``mock://`` (also
    ``ser.set_payload``, ``ser.set_obstacle`` during a run).
``plant=0``
    No plant: the ADC inputs stay at 0 V (set them with ``ser.harness.set_adc``).
``step_us=US``
    Lock-step period of the plant [µs of board time] (default 1000).
``noise=V``
    ADC input noise [V rms], replacing the plant's default.
``chain=paper | amplified``
    The readout circuit: the plant's, and the one the firmware is built to declare in
    HELLO (``make CHAIN=AMPLIFIED``).
``fault=KIND:ARGS,…``
    Wiring faults at the pins, between the plant and the chip
    (:mod:`origami_lab.rig.faults`: ``open:2``, ``short:1-2``, ``r4:1:470``,
    ``reversed:1``, ``swapped:1-2``, ``stuck:2``, ``dead-supply``): the firmware reads
    and drives what it would on faulty hardware. A student's hand on the switches is
    ``ser.bench`` (:class:`~origami_lab.rig.faults.Bench`).
``firmware=PATH``
    Run this ELF instead of building the repository's firmware. The source that is built
    otherwise is ``$ORIGAMI_LAB_FIRMWARE_DIR`` (default ``hardware/firmware`` of the
    repository), the harness ``$ORIGAMI_LAB_SIM_DIR`` (default ``hardware/sim``).
``bootloader=1``
    (Uno only) The Uno's real bootloader, Optiboot (:data:`OPTIBOOT_HEX`, from arduino-core-avr), at
    0x7E00 with the chip starting there as the Uno's BOOTRST fuse makes it. It listens
    for STK500v1 at 115,200 baud for 1 s after an external reset (the chip starts as
    after one: the auto-reset of the host opening the port), then starts the
    application; after programming, its watchdog reset boots what it wrote. Program it
    with :mod:`origami_lab.stk500` or avrdude on ``ser.harness.pty``.
``app=firmware | erased``
    With ``bootloader=1``: the application flash holds the kit's firmware (default) or
    is erased (0xFF, a new board: the chip stays in the bootloader's reach until
    something is flashed).

The baud rate the port is opened with picks the firmware build (115,200 or 1,000,000).
Behind the port: ``ser.harness`` (:class:`Harness`); the truth, for scoring only, is
declared as ``ser.truth_source`` (None with ``plant=0``), which the driver hands out as
:meth:`Rig.truth`.

As on the Uno, asserting DTR (``ser.dtr = True`` after ``False``) resets the chip: the
auto-reset capacitor from the USB chip's DTR to RESET turns the edge into a short pulse.
Opening the port does not: the chip boots once the port is open. RTS is not wired.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import subprocess
import threading
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from serial import serialposix
from serial.serialutil import SerialException

from origami_lab.rig import urls

REPO = Path(__file__).resolve().parents[2]
FIRMWARE_DIR = Path(os.environ.get("ORIGAMI_LAB_FIRMWARE_DIR") or REPO / "hardware" / "firmware")
"""The firmware's source (its Makefile and ``origami_rig/``): ``$ORIGAMI_LAB_FIRMWARE_DIR``
if set, else the repository's ``hardware/firmware``. ``sim://?firmware=PATH.elf`` runs a
firmware built elsewhere instead of building this one."""
SIM_DIR = Path(os.environ.get("ORIGAMI_LAB_SIM_DIR") or REPO / "hardware" / "sim")
"""The simavr harness's source: ``$ORIGAMI_LAB_SIM_DIR``, else ``hardware/sim``."""
APT_PACKAGES = (
    "gcc-avr", "avr-libc", "arduino-core-avr", "arduino-mk", "libsimavr-dev",
    "libsimavrparts1", "make", "gcc", "libc6-dev",
)  # fmt: skip
"""Debian packages the simulated chip needs (avrdude only for flashing a real board)."""
TOOLS = ("make", "avr-gcc", "avr-size", "cc")
"""Executables :func:`build` runs (:func:`build_firmware` needs all but ``cc``)."""
BAUDRATES = (115200, 1000000)
"""The firmware builds :func:`build` knows (HELLO's rate limits depend on it)."""
BOARDS = {"uno": 3, "mega": 6}
"""The boards the firmware is built for and the channels each has pins for
(``hardware/firmware/origami_rig/boards.h``, which the harness reports on its ``ready``
line and the firmware's HELLO declares)."""
OPTIBOOT_HEX = Path(
    "/usr/share/arduino/hardware/arduino/avr/bootloaders/optiboot/optiboot_atmega328.hex"
)
"""The Uno's bootloader as Debian's arduino-core-avr ships it (Optiboot 4.4, 0x7E00).

Debian rebuilt it with gcc-avr 5.4: 532 bytes, so 20 run past the 32 KB flash (the
harness runs them in place), and its version word at 0x7FFE overwrites one instruction.
On the simulated chip the session still behaves as on an Uno (3 LED flashes, a 1 s
timeout, a watchdog reset into the new firmware after programming); ``load_bootloader``
in hardware/sim/origami_sim.c says what differs. A real ATmega328P would wrap at
0x8000: burn the Arduino IDE's own ``optiboot_atmega328.hex`` (500 bytes) onto a board,
never this one."""


class SimUnavailable(SerialException):
    """The toolchain, simavr or the source tree that ``sim://`` needs is missing."""


class MotorState(NamedTuple):
    """One TB6612FNG channel as the harness measures it on the chip's pins."""

    t: float
    """Board time of the change [s]."""
    motor: int
    """1 .. n (0 marks STBY in :attr:`Harness.events`)."""
    duty: float
    """PWM duty on the pin, 0..1."""
    in1: int
    in2: int


def applied_duty(duty, in1, in2, stby) -> np.ndarray:
    """Signed duty a TB6612FNG puts on its motor, from its input pins (arrays broadcast).

    Truth table (Toshiba TB6612FNG datasheet): STBY low → off; IN1 high, IN2 low → CW
    (+, pulls the tendon in); IN1 low, IN2 high → CCW (−); both low (stop) or both high
    (short brake) → 0.
    """
    duty, in1, in2, stby = (np.asarray(a, dtype=float) for a in (duty, in1, in2, stby))
    direction = np.where((in1 > 0) & (in2 == 0), 1.0, np.where((in1 == 0) & (in2 > 0), -1.0, 0))
    return np.where(stby > 0, direction * duty, 0.0)


# ----------------------------------------------------------------------------- building


def _stale(target: Path, sources: list[Path]) -> bool:
    if not target.exists():
        return True
    t = target.stat().st_mtime
    return any(s.stat().st_mtime > t for s in sources)


def _make(directory: Path, *args: str) -> None:
    proc = subprocess.run(
        ["make", "-C", str(directory), *args], capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-25:])
        raise SimUnavailable(f"`make -C {directory} {' '.join(args)}` failed:\n{tail}")


def _require_tools(what: str, tools: tuple[str, ...] = TOOLS) -> None:
    if not (FIRMWARE_DIR / "Makefile").exists() or not (SIM_DIR / "Makefile").exists():
        raise SimUnavailable(
            f"{what} needs the origami_lab source tree ({FIRMWARE_DIR} and {SIM_DIR}); "
            "install from a clone of the repository (pip install -e .)"
        )
    missing = [t for t in tools if shutil.which(t) is None]
    if missing:
        raise SimUnavailable(
            f"{what} needs {', '.join(missing)}: apt-get install {' '.join(APT_PACKAGES)}"
        )


def _check_board(board: str) -> None:
    if board not in BOARDS:
        raise ValueError(f"the firmware is built for the boards {tuple(BOARDS)}, got {board!r}")


def build_firmware(baudrate: int = 115200, chain: str = "paper", board: str = "uno") -> Path:
    """Build the firmware for ``baudrate``, readout ``chain`` (the one its HELLO
    declares) and ``board`` (a key of :data:`BOARDS`) if it is missing or stale; return
    its ELF.

    The Intel-hex file for flashing sits beside it (``origami_rig.hex``).

    Raises
    ------
    SimUnavailable
        No source tree, a missing tool (the message names the Debian packages), or a
        failed build (the message has the end of the compiler's output).
    """
    if baudrate not in BAUDRATES:
        raise ValueError(f"the firmware is built for {BAUDRATES} baud, got {baudrate!r}")
    _check_board(board)
    _require_tools("building the firmware", TOOLS[:3])
    extra = [] if chain == "paper" else [f"CHAIN={chain.upper()}"]
    extra += [] if board == "uno" else [f"BOARD={board}"]
    suffix = "" if chain == "paper" else f"-{chain.upper()}"
    elf = FIRMWARE_DIR / "build" / f"{board}-{baudrate}{suffix}" / "origami_rig.elf"
    sources = [FIRMWARE_DIR / "Makefile", *sorted((FIRMWARE_DIR / "origami_rig").iterdir())]
    with _build_lock():
        if _stale(elf, sources) or _stale(elf.with_suffix(".hex"), sources):
            _make(FIRMWARE_DIR, f"BAUD={baudrate}", *extra)
    return elf


def build(baudrate: int = 115200, chain: str = "paper", board: str = "uno") -> tuple[Path, Path]:
    """Build the firmware for ``baudrate``, ``chain`` and ``board`` and the harness (one
    for every board) if they are missing or stale.

    Returns
    -------
    (Path, Path)
        The firmware ELF and the harness executable.

    Raises
    ------
    SimUnavailable
        As :func:`build_firmware`.
    """
    elf = build_firmware(baudrate, chain, board)
    _require_tools("sim://")
    harness = SIM_DIR / "build" / "origami_sim"
    with _build_lock():
        sources = [SIM_DIR / "Makefile", SIM_DIR / "origami_sim.c",
                   FIRMWARE_DIR / "origami_rig" / "boards.h"]  # fmt: skip
        if _stale(harness, sources):
            _make(SIM_DIR)
    return elf, harness


@contextlib.contextmanager
def _build_lock():
    """One builder at a time (tests and notebooks may open several rigs at once)."""
    (FIRMWARE_DIR / "build").mkdir(exist_ok=True)
    with open(FIRMWARE_DIR / "build" / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        yield


# ----------------------------------------------------------------------------- harness


class Harness:
    """The simavr harness process: a simulated board with its pins on a line protocol.

    Parameters
    ----------
    elf : path or None
        The firmware to run; None (with ``bootloader``) leaves the application flash
        erased (0xFF).
    executable : path
        ``hardware/sim/build/origami_sim``.
    pace : float
        Board time per wall time; 0 runs as fast as the host allows.
    paused : bool
        Wait for :meth:`start` (so a host can open the pty before the boot HELLO).
    bootloader : path, optional
        An Intel-hex bootloader (:data:`OPTIBOOT_HEX`) loaded where it says; the chip
        starts there and an external reset (:meth:`reset`) brings it back there.
    board : str
        ``uno`` (ATmega328P) or ``mega`` (ATmega2560): the chip and the pin map.

    Attributes
    ----------
    pty : str
        The chip's UART; open it like a serial port.
    n_channels : int
        Motor channels and ADC inputs the board has (the harness reports them).
    motors : list of MotorState
        The latest state of each TB6612FNG channel.
    stby : int
        The drivers' STBY pin.
    events : deque of MotorState
        Every change reported, oldest first (up to 100,000); ``motor == 0`` marks STBY
        (its level in ``duty``).
    resets : deque of (float, str)
        Board time [s] and cause (``external``, ``watchdog``, ``other``) of each reset of
        the chip, oldest first (up to 1,000).
    """

    def __init__(self, elf, executable, *, pace: float = 1.0, paused: bool = True,
                 bootloader=None, board: str = "uno") -> None:  # fmt: skip
        if elf is None and bootloader is None:
            raise ValueError("an erased application (elf=None) needs a bootloader")
        _check_board(board)
        args = [str(executable), "--board", board, "--pace", str(pace),
                *(["--paused"] if paused else [])]  # fmt: skip
        if bootloader is not None:
            args += ["--bootloader", str(bootloader)]
        args += ["--erased"] if elf is None else [str(elf)]
        self._proc = subprocess.Popen(
            args,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
            bufsize=1,
        )
        line = self._proc.stdout.readline().split()
        if len(line) != 3 or line[0] != "ready" or not line[2].isdigit():
            self.close()
            raise SimUnavailable(
                f"the simavr harness did not start ({' '.join(line)!r}; expected "
                "'ready PTY N': rebuild it with make -C hardware/sim)"
            )
        self.pty = line[1]
        self.n_channels = int(line[2])
        self.motors = [MotorState(0.0, k + 1, 0.0, 0, 0) for k in range(self.n_channels)]
        self.stby = 0
        self.t = 0.0
        self.events: deque[MotorState] = deque(maxlen=100_000)
        self.errors: list[str] = []
        self.resets: deque[tuple[float, str]] = deque(maxlen=1000)
        self._flash: deque[tuple[int, bytes]] = deque()
        self.on_sync: Callable[[float, np.ndarray], None] | None = None
        self._cond = threading.Condition()
        self._replies: deque[list[str]] = deque()
        self._write_lock = threading.Lock()
        self._thread = threading.Thread(target=self._reader, name="simavr harness", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ commands

    def send(self, *lines: str) -> None:
        """Write command lines (see hardware/sim/origami_sim.c)."""
        with self._write_lock:
            try:
                self._proc.stdin.write("".join(f"{x}\n" for x in lines))
                self._proc.stdin.flush()
            except (BrokenPipeError, ValueError, OSError) as e:
                raise SerialException(f"the simavr harness is gone ({e})") from e

    def start(self) -> None:
        """Let the chip run (after ``paused=True``)."""
        self.send("start")

    def set_adc(self, millivolts) -> None:
        """Voltages on A0 .. A(n-1) [mV], shape (n_channels,) or a scalar for all (the
        datasheet's conversion is applied)."""
        mv = np.broadcast_to(np.asarray(millivolts, dtype=float), (self.n_channels,))
        self.send("adc " + " ".join(f"{v:.3f}" for v in mv))

    def set_limit(self, motor: int, closed: bool) -> None:
        """Close (pin to GND) or open limit input ``motor`` (1..n_channels)."""
        self.send(f"limit {int(motor)} {int(bool(closed))}")

    def set_pace(self, pace: float) -> None:
        """Board time per wall time; 0 = as fast as possible."""
        self.send(f"pace {float(pace)}")

    def reset(self) -> None:
        """An external reset, as the Uno's auto-reset on DTR or its button: the chip boots again.

        MCUSR gets EXTRF, so with a bootloader the chip waits for STK500v1 for 1 s.
        """
        self.send("reset")

    def read_flash(self, address: int = 0, n: int | None = None, timeout: float = 5.0) -> bytes:
        """``n`` bytes of the chip's flash from byte ``address`` (default: all 32 KB).

        The harness copies them between two instructions, so a page being written by the
        bootloader right now is either all old or all new.
        """
        with self._cond:
            self._flash.clear()
            n_errors = len(self.errors)
        self.send(f"flash {int(address)}" + ("" if n is None else f" {int(n)}"))
        with self._cond:
            if not self._cond.wait_for(lambda: self._flash or len(self.errors) > n_errors, timeout):
                raise SerialException("the simavr harness did not answer `flash`")
            if not self._flash:
                raise SerialException(f"the simavr harness refused `flash`: {self.errors[-1]}")
            return self._flash.popleft()[1]

    def state(self, timeout: float = 5.0) -> tuple[float, np.ndarray, int]:
        """Board time [s], applied duties (n_channels,) and STBY now, asked of the harness."""
        with self._cond:
            self._replies.clear()
        self.send("state")
        with self._cond:
            if not self._cond.wait_for(lambda: self._replies, timeout):
                raise SerialException("the simavr harness did not answer `state`")
            f = self._replies.popleft()
        t, duties, stby = _parse_state(f)
        return t, duties, stby

    def applied(self) -> np.ndarray:
        """Signed duties the drivers apply now, from the last reported pin states."""
        m = self.motors
        return applied_duty([x.duty for x in m], [x.in1 for x in m], [x.in2 for x in m],
                            self.stby)  # fmt: skip

    def first_event(self, match: Callable[[MotorState], bool], after: float = -1.0) -> MotorState:
        """The earliest reported change later than board time ``after`` [s] that ``match``es.

        Use it to time a pin change: :attr:`motors` holds only the latest report, and the
        PWM duty of a new command is reported two PWM periods (about 2 ms) after its IN pins.
        """
        with self._cond:
            for e in self.events:
                if e.t > after and match(e):
                    return e
        raise LookupError(f"no reported pin change after t = {after:.6f} s matches")

    def wait_for(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Wait until ``predicate()`` (checked at each report) or ``timeout`` [s] of wall time."""
        with self._cond:
            return self._cond.wait_for(predicate, timeout)

    # ------------------------------------------------------------------ reports

    def _reader(self) -> None:
        for line in self._proc.stdout:
            f = line.split()
            if not f:
                continue
            with self._cond:
                if f[0] == "motor":
                    m = MotorState(int(f[1]) * 1e-6, int(f[2]), float(f[3]), int(f[4]), int(f[5]))
                    self.motors[m.motor - 1] = m
                    self.events.append(m)
                    self.t = m.t
                elif f[0] == "stby":
                    self.t, self.stby = int(f[1]) * 1e-6, int(f[2])
                    self.events.append(MotorState(self.t, 0, float(self.stby), 0, 0))
                elif f[0] == "state":
                    self._replies.append(f[1:])
                elif f[0] == "error":
                    self.errors.append(line.strip())
                elif f[0] == "reset":
                    self.t = int(f[1]) * 1e-6
                    self.resets.append((self.t, f[2]))
                elif f[0] == "flash":
                    self._flash.append((int(f[1]), bytes.fromhex(f[2] if len(f) > 2 else "")))
                self._cond.notify_all()
            if f[0] == "sync":
                t, duties, _ = _parse_state(f[1:])
                self.t = t
                try:
                    if self.on_sync is not None:
                        self.on_sync(t, duties)
                    self.send("go")
                except SerialException:  # closed under our feet: the harness is ending
                    break
        with self._cond:
            self._cond.notify_all()

    @property
    def alive(self) -> bool:
        """The harness process still runs."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the harness (the pty goes away with it)."""
        if self._proc.poll() is None:
            try:
                self._proc.stdin.write("quit\n")
                self._proc.stdin.close()
            except (BrokenPipeError, ValueError, OSError):
                pass
            try:
                self._proc.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        if self._proc.stdout:
            self._proc.stdout.close()

    def __enter__(self) -> Harness:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _parse_state(f: list[str]) -> tuple[float, np.ndarray, int]:
    """``T D1 A1 B1 .. Dn An Bn STBY`` → board time [s], applied duties (n,), STBY."""
    v = np.asarray(f[1:-1], dtype=float).reshape(-1, 3)
    stby = int(f[-1])
    return int(f[0]) * 1e-6, applied_duty(v[:, 0], v[:, 1], v[:, 2], stby), stby


# ----------------------------------------------------------------------------- plant


class PlantLink:
    """Runs a plant in lock step with the chip: pins out → plant → bridge voltages in.

    Parameters
    ----------
    harness : Harness
    plant : Plant
        Any plant with one tendon per channel of the board (``plant.n_tendons ==
        harness.n_channels``): a single module of n tendons, or a stack whose tendons
        are numbered module by module (the Mega's 1..3 lower, 4..6 upper).
    step_us : int
        Board time between two exchanges [µs].

    Raises
    ------
    ValueError
        The plant's tendons and the board's channels differ.
    """

    def __init__(self, harness: Harness, plant, step_us: int = 1000) -> None:
        if plant.n_tendons != harness.n_channels:
            raise ValueError(
                f"the plant has {plant.n_tendons} tendons but the board "
                f"{harness.n_channels} channels: couple one tendon per channel"
            )
        self.harness = harness
        self.plant = plant
        self.lock = threading.Lock()
        """Held while the plant steps (in the harness's reader thread)."""
        self._t = 0.0
        self._limits = np.zeros(plant.n_tendons, dtype=bool)
        self._push()
        harness.on_sync = self._sync
        harness.send(f"sync {int(step_us)}")

    def _sync(self, t: float, duties: np.ndarray) -> None:
        with self.lock:
            self.plant.step(t - self._t, duties)
            self._t = t
            self._push()

    def _push(self) -> None:
        p = self.plant
        lines = ["adc " + " ".join(f"{x * 1e3:.3f}" for x in p.adc_volts())]
        closed = p.limits() != 0  # either end-stop closes the tendon's limit input
        for k in np.flatnonzero(closed != self._limits):
            lines.append(f"limit {k + 1} {int(closed[k])}")
        self._limits = closed
        self.harness.send(*lines)


# ----------------------------------------------------------------------------- URL


OPTIONS = {
    "seed": urls.SEED,
    "board": urls.Option("uno", urls.choice(*BOARDS), f"must be one of {tuple(BOARDS)}"),
    "speed": urls.SPEED,
    "noise": urls.NOISE,
    "chain": urls.CHAIN,
    "plant": urls.Option(1, urls.SEED.parse, "must be 0 or 1"),
    "step_us": urls.Option(1000, urls.SEED.parse, "must be a whole number of µs >= 10"),
    "bootloader": urls.Option(0, urls.SEED.parse, "must be 0 or 1"),
    "app": urls.Option("firmware", urls.choice("firmware", "erased"), "must be firmware or erased"),
    "firmware": urls.Option(None, str, "a path to an ELF"),
    "load": urls.LOAD,
    "obstacle": urls.OBSTACLE,
    "fault": urls.FAULT,
}
"""The options ``sim://`` takes (:mod:`origami_lab.rig.urls`)."""


def _parse(url: str) -> dict:
    from origami_lab.rig.protocol_mock import world_options

    opts = urls.parse_url(url, "sim", OPTIONS)[1]
    world_options(url, opts)
    if opts["step_us"] < 10:
        raise urls.URLOptionError(f"{url}: step_us must be >= 10, got {opts['step_us']}")
    if opts["bootloader"] and opts["board"] != "uno":
        raise urls.URLOptionError(
            f"{url}: bootloader=1 is the Uno's Optiboot; the Mega 2560's STK500v2 "
            "bootloader is not simulated (flash a Mega with avrdude -c wiring)"
        )
    if opts["app"] == "erased" and not opts["bootloader"]:
        raise urls.URLOptionError(
            f"{url}: app=erased needs bootloader=1 (a chip with nothing in flash runs nothing)"
        )
    if any(f.kind == "old-firmware" for f in opts["fault"]):
        raise urls.URLOptionError(
            f"{url}: fault=old-firmware is mock:// only; run an older build with firmware=PATH"
        )
    if opts["fault"] and not opts["plant"]:
        raise urls.URLOptionError(f"{url}: fault= needs the plant (plant=1)")
    return opts


def board_plant(n_channels: int, options: dict):
    """The plant ``sim://`` couples to a board of ``n_channels`` channels.

    The Uno's 3 channels: the paper's module. The Mega's 6: the stack of two 3-tendon
    modules it is built for (:class:`~origami_lab.rig.plant.StackPlant`, tendons 1..3
    the lower module's, 4..6 the upper's, routed as
    :class:`~origami_lab.geometry.StackGeometry` says). Any plant with
    ``n_tendons == n_channels`` fits :class:`PlantLink`.
    """
    from origami_lab.rig.plant import Plant, StackPlant
    from origami_lab.rig.protocol_mock import apply_world, plant_params

    modules = n_channels // 3 if n_channels % 3 == 0 else 1
    params = plant_params(n_channels // modules, chain=options["chain"],
                          noise=options["noise"], modules=modules)  # fmt: skip
    plant = (StackPlant if modules > 1 else Plant)(params, seed=options["seed"])
    apply_world(plant, options)
    return plant


class Serial(serialposix.Serial):
    """A serial port whose other end is the firmware on a simulated chip (module docstring)."""

    def open(self) -> None:
        if self.is_open:
            raise SerialException("Port is already open.")
        o = _parse(self._port)
        self.options = o
        self.paced_by_reader = False
        elf, executable = build(self._baudrate if self._baudrate in BAUDRATES else 115200,
                                o["chain"], o["board"])  # fmt: skip
        if o["firmware"] is not None:
            elf = Path(o["firmware"])
            if not elf.is_file():
                raise SimUnavailable(f"{self._port}: no firmware ELF at {elf}")
        bootloader = None
        if o["bootloader"]:
            bootloader = OPTIBOOT_HEX
            if not bootloader.is_file():
                raise SimUnavailable(
                    f"bootloader=1 needs Optiboot ({bootloader}): apt-get install arduino-core-avr"
                )
            if o["app"] == "erased":
                elf = None
        pace = 0.0 if o["speed"] is None else o["speed"]  # max: as fast as the host allows
        self.harness = Harness(elf, executable, pace=pace, paused=True,
                               bootloader=bootloader, board=o["board"])  # fmt: skip
        self.plant = None
        self.truth_source = None
        self.bench = None
        try:
            if o["plant"]:
                from origami_lab.rig.faults import Bench, Coupling
                from origami_lab.rig.truth import TruthSource

                self.plant = board_plant(self.harness.n_channels, o)
                try:
                    coupling = Coupling(self.plant, o["fault"])
                except ValueError as e:
                    raise urls.URLOptionError(f"{self._port}: {e}") from None
                self.link = PlantLink(self.harness, coupling, o["step_us"])
                self.truth_source = TruthSource(self.plant, lock=self.link.lock)
                self.bench = Bench(coupling, self.link.lock)
            url, self.portstr = self._port, self.harness.pty
            self._dtr_line = self._dtr_state  # opening is no edge: the chip boots below
            try:
                super().open()
            finally:
                self.portstr = url
            self.harness.start()  # boots after the port is open: its HELLO is not flushed
        except BaseException:
            self.harness.close()
            raise

    def _update_dtr_state(self) -> None:
        """DTR asserted after being released resets the chip (the Uno's auto-reset).

        A pty has no modem lines (TIOCMBIS fails there), so the edge goes to the harness.
        """
        if self._dtr_state and not self._dtr_line:
            self.harness.reset()
        self._dtr_line = self._dtr_state

    def _update_rts_state(self) -> None:
        """RTS is not wired on the Uno (nor on a pty): nothing to do."""

    def set_payload(self, mass: float, gravity=None) -> None:
        """Hang ``mass`` [kg] on the coupled plant's tip (as ``mock://``'s)."""
        with self._plant_lock():
            self.plant.set_payload(mass, gravity)

    def set_obstacle(self, obstacle) -> None:
        """Put an obstacle (or its ``AXIS:OFFSET`` text; None removes it) in the coupled
        plant's way."""
        from origami_lab.rig.plant import Obstacle

        with self._plant_lock():
            self.plant.set_obstacle(Obstacle.parse(obstacle))

    def _plant_lock(self):
        if self.plant is None:
            raise SerialException(f"{self._port}: no plant is coupled (plant=0)")
        return self.link.lock

    def truth_now(self):
        """(lengths (n,), Config, tip (3,)) of the coupled plant now (as ``mock://``'s)."""
        with self._plant_lock():
            return self.plant.snapshot()

    def close(self) -> None:
        super().close()
        harness = getattr(self, "harness", None)
        if harness is not None:
            harness.close()


__all__ = [
    "APT_PACKAGES",
    "BOARDS",
    "OPTIBOOT_HEX",
    "Harness",
    "MotorState",
    "PlantLink",
    "Serial",
    "SimUnavailable",
    "applied_duty",
    "board_plant",
    "build",
    "build_firmware",
]
