"""Flash the rig's firmware onto an Arduino Uno without the desktop IDE.

::

    origami-lab flash --port /dev/ttyACM0          # builds it first if needed (avrdude)
    origami-lab flash --port COM3 --hex origami_rig.hex
    origami-lab flash --port /dev/ttyACM0 --via builtin   # no avrdude: origami_lab.stk500

From a notebook, with the board plugged into the laptop that runs the browser::

    from origami_lab import flash
    flash.flash_firmware("webserial://", via="builtin")

The Uno's bootloader (Optiboot) listens for 115,200-baud STK500 right after the
auto-reset that opening the port triggers, so avrdude needs no button press:
``avrdude -p atmega328p -c arduino -P PORT -b 115200 -D -U flash:w:FILE:i``. The
``builtin`` route speaks the same protocol from Python (:mod:`origami_lab.stk500`)
through any pyserial URL.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
from pathlib import Path

import serial.tools.list_ports

from origami_lab.stk500 import FlashError  # the flasher's errors derive from it

BOOTLOADER_BAUD = 115200
"""Optiboot on the Uno R3 [bit/s] (the older ATmegaBOOT of the Duemilanove uses 57,600)."""


VIAS = ("avrdude", "builtin")
"""The two routes of :func:`flash_firmware`."""


def _known_ports() -> list[str]:
    return sorted(p.device for p in serial.tools.list_ports.comports())


def avrdude_command(port: str, hex_path, avrdude: str = "avrdude") -> list[str]:
    """The avrdude command line that writes ``hex_path`` to the Uno on ``port``."""
    return [
        avrdude, "-p", "atmega328p", "-c", "arduino", "-P", str(port),
        "-b", str(BOOTLOADER_BAUD), "-D", "-U", f"flash:w:{hex_path}:i",
    ]  # fmt: skip


def _firmware_hex(hex_path, firmware_baud: int) -> Path:
    """``hex_path``, or the firmware built for ``firmware_baud``; it must exist."""
    if hex_path is None:
        from origami_lab.rig import sim

        try:
            hex_path = sim.build_firmware(firmware_baud).with_suffix(".hex")
        except sim.SimUnavailable as e:
            raise FlashError(f"cannot build the firmware: {e} (or pass --hex FILE)") from e
    hex_path = Path(hex_path)
    if not hex_path.is_file():
        raise FlashError(f"firmware file {hex_path} does not exist")
    return hex_path


def flash_firmware(
    port,
    *,
    hex_path: str | os.PathLike | None = None,
    firmware_baud: int = 115200,
    avrdude: str = "avrdude",
    via: str = "avrdude",
    progress: bool = True,
):
    """Write the firmware to the Uno on ``port``, with avrdude or the built-in client.

    Parameters
    ----------
    port : str or port object
        The board's serial port (``/dev/ttyACM0``, ``COM3``); with ``via="builtin"`` any
        pyserial URL (``webserial://`` for the board on the browser's laptop,
        ``sim://?bootloader=1`` for Optiboot on the simulated chip) or an open
        pyserial-like port.
    hex_path : path, optional
        An Intel-hex file to write; default the firmware built from
        ``hardware/firmware`` for ``firmware_baud`` (built now if missing).
    firmware_baud : int
        The serial speed the firmware will talk at (115,200 or 1,000,000 bit/s); the
        bootloader always talks at 115,200.
    avrdude : str
        The avrdude executable (``via="avrdude"``).
    via : {"avrdude", "builtin"}
        ``avrdude`` runs the avrdude program on a local port; ``builtin`` opens ``port``
        with ``serial.serial_for_url(port, baudrate=115200)`` and programs it with
        :func:`origami_lab.stk500.program` (reset through DTR, sync, signature, page
        writes, verify), with nothing installed but this package. In a notebook on a hub
        or Binder: ``flash_firmware("webserial://", via="builtin")``.
    progress : bool
        Show a progress bar (``via="builtin"``).

    Returns
    -------
    Path or FlashReport
        avrdude: the hex file written. builtin: a
        :class:`~origami_lab.stk500.FlashReport` (bytes, pages, seconds, ``hex_path``).

    Raises
    ------
    FlashError
        avrdude or the port is missing, the hex file does not exist, avrdude failed, or
        (builtin) the bootloader did not answer, is another chip, or verify failed.
    """
    if via not in VIAS:
        raise ValueError(f"via must be one of {VIAS}, got {via!r}")
    if via == "builtin":
        return _flash_builtin(port, _firmware_hex(hex_path, firmware_baud), progress)
    exe = shutil.which(avrdude)
    if exe is None:
        raise FlashError(
            f"{avrdude!r} not found: install avrdude (Debian/Ubuntu: apt-get install avrdude; "
            "macOS: brew install avrdude; Windows: it ships with the Arduino IDE), "
            "or flash with via='builtin' (--via builtin)"
        )
    ports = _known_ports()
    if port not in ports and not Path(port).exists():
        listed = ", ".join(ports) if ports else "none"
        raise FlashError(f"no serial port {port!r}: is the Uno plugged in? Ports found: {listed}")
    hex_path = _firmware_hex(hex_path, firmware_baud)
    proc = subprocess.run(
        avrdude_command(port, hex_path, exe), capture_output=True, text=True, check=False
    )
    if proc.returncode != 0:
        tail = "\n".join((proc.stdout + proc.stderr).strip().splitlines()[-12:])
        raise FlashError(
            f"avrdude could not write {hex_path.name} to {port} (exit {proc.returncode}); "
            f"is another program (a notebook, the serial monitor) holding the port?\n{tail}"
        )
    return hex_path


def _flash_builtin(port, hex_path: Path, progress: bool):
    """Open ``port`` (a URL) at the bootloader's speed, or use it (a port), and program it."""
    from origami_lab import stk500

    stk500.read_hex(hex_path)  # a bad or oversized file fails before the board resets
    if not isinstance(port, str):
        return stk500.program(port, hex_path, progress=progress)
    import serial

    import origami_lab.rig  # noqa: F401  (registers sim://, mock:// and the other URLs)

    try:
        ser = serial.serial_for_url(port, baudrate=BOOTLOADER_BAUD, timeout=0.05,
                                    write_timeout=2.0)  # fmt: skip
    except (serial.SerialException, OSError, ValueError) as e:
        hint = ""
        if "://" not in port:
            listed = ", ".join(_known_ports()) or "none"
            hint = f"; is the Uno plugged in? Ports found: {listed}"
        raise FlashError(f"cannot open {port}: {e}{hint}") from e
    try:
        return stk500.program(ser, hex_path, progress=progress, name=port)
    finally:
        ser.close()


def add_parser(subparsers) -> argparse.ArgumentParser:
    """Register ``flash`` on the ``origami-lab`` command's subparsers."""
    p = subparsers.add_parser("flash", help="write the rig firmware to an Arduino Uno")
    p.add_argument("--port", required=True, help="serial port of the Uno, e.g. /dev/ttyACM0")
    p.add_argument("--hex", dest="hex_path", help="Intel-hex file (default: build it)")
    p.add_argument("--baud", type=int, default=115200, choices=(115200, 1000000),
                   help="serial speed the firmware talks at (default 115200)")  # fmt: skip
    p.add_argument("--via", choices=VIAS, default="avrdude",
                   help="avrdude (default) or builtin: the kit's own STK500 client, "
                   "for any pyserial URL (sim://?bootloader=1, webserial://)")  # fmt: skip
    p.set_defaults(func=cmd_flash)
    return p


def cmd_flash(args: argparse.Namespace) -> int:
    """``origami-lab flash``: 0 on success, 1 with the reason on stderr."""
    import sys

    via = getattr(args, "via", "avrdude")
    try:
        done = flash_firmware(args.port, hex_path=args.hex_path, firmware_baud=args.baud,
                              via=via)  # fmt: skip
    except FlashError as e:
        print(f"origami-lab flash: {e}", file=sys.stderr)
        return 1
    if via == "builtin":
        print(f"flashed {done.hex_path} to {args.port}: {done}")
    else:
        print(f"flashed {done} to {args.port}")
    return 0
