"""Time to flash the firmware into the real Optiboot on the simulated ATmega328P.

    python benchmarks/flash.py            # 3 runs of each route
    python benchmarks/flash.py --runs 5

Both routes write the 115,200-baud firmware hex into an erased chip running Debian's
Optiboot (``sim://?bootloader=1&app=erased``, the chip paced at 1× the wall clock, no
plant) and verify it:

- **builtin**: :func:`origami_lab.stk500.program` through the ``sim://`` port (its DTR
  edge resets the chip);
- **avrdude**: ``avrdude -c arduino -p m328p -P <pty> -b 115200 -D -U flash:w:HEX:i`` on
  the harness's pty. It warns ``ioctl("TIOCMGET"): Inappropriate ioctl``: a pty has no
  modem lines, so its DTR reset does nothing there; harmless, since the chip starts in
  Optiboot's 1 s window.

Each figure is the wall time of the whole session (both include the 300 ms reset pulse
and wait of avrdude's ``arduino`` programmer), beside the board time from the reset to
Optiboot's watchdog reset into the new firmware. Goal: ≤ 10 s. A real Uno adds the USB
round trips (about 1 ms each, ~170 commands) and the page writes' erase and write (up to
4.5 ms each by the datasheet; simavr's SPM completes at once).

Needs the AVR toolchain, simavr and arduino-core-avr; avrdude for its column.
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time

import serial

import origami_lab.rig  # noqa: F401  (registers sim://)
from origami_lab import stk500
from origami_lab.rig import sim

URL = "sim://?bootloader=1&app=erased&plant=0"


def board_seconds(h: sim.Harness, t_start: float) -> float:
    """Board time [s] from ``t_start`` to Optiboot's watchdog reset into the firmware."""
    h.wait_for(lambda: any(c == "watchdog" and t > t_start for t, c in h.resets), 20.0)
    return next(t for t, c in h.resets if c == "watchdog" and t > t_start) - t_start


def builtin(hex_path) -> tuple[float, float]:
    with serial.serial_for_url(URL, baudrate=115200, timeout=0.05) as ser:
        t0 = time.perf_counter()
        stk500.program(ser, hex_path, progress=False)
        wall = time.perf_counter() - t0
        t_reset = [t for t, c in ser.harness.resets if c == "external"][-1]
        return wall, board_seconds(ser.harness, t_reset)


def avrdude(hex_path, exe: str) -> tuple[float, float]:
    _, harness = sim.build(115200)
    with sim.Harness(None, harness, pace=1.0, paused=False, bootloader=sim.OPTIBOOT_HEX) as h:
        cmd = [exe, "-c", "arduino", "-p", "m328p", "-P", h.pty, "-b", "115200", "-D",
               "-U", f"flash:w:{hex_path}:i"]  # fmt: skip
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
        wall = time.perf_counter() - t0
        if proc.returncode != 0 or "verified" not in proc.stderr:
            raise RuntimeError(f"avrdude failed:\n{proc.stderr[-800:]}")
        return wall, board_seconds(h, 0.0)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=3)
    args = p.parse_args(argv)
    hex_path = sim.build_firmware(115200).with_suffix(".hex")
    pages, n = stk500.read_hex(hex_path)
    print(f"flashing {hex_path.name}: {n:,} bytes, {len(pages)} pages of 128 B, "
          "into Optiboot on a simulated ATmega328P (1x wall clock)")  # fmt: skip
    routes = {"builtin (origami_lab.stk500)": lambda: builtin(hex_path)}
    exe = shutil.which("avrdude")
    if exe:
        routes["avrdude -c arduino"] = lambda: avrdude(hex_path, exe)
    print(f"\n{'route':<30}{'wall median':>12}{'wall max':>10}{'board':>8}   goal <= 10 s")
    for name, run in routes.items():
        runs = [run() for _ in range(args.runs)]
        wall = [w for w, _ in runs]
        board = statistics.median(b for _, b in runs)
        ok = "ok" if max(wall) <= 10 else "MISSED"
        print(f"{name:<30}{statistics.median(wall):>10.2f} s{max(wall):>8.2f} s"
              f"{board:>6.2f} s   {ok}")  # fmt: skip
    if not exe:
        print("avrdude: not installed (apt-get install avrdude), column skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
