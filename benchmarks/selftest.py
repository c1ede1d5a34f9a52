"""How long the bring-up self-test takes, and what it says for each injected fault.

On ``mock://?speed=max`` (the Python model, as fast as it is read) and on ``sim://`` (the
compiled firmware on simavr, at 1x and as fast as the machine allows): the healthy rig,
then each fault of :mod:`origami_lab.rig.faults`, with the wall time of the whole test,
the board time it covers, and the checks that failed. ``--tables`` prints every
report's summary table.

Run: python benchmarks/selftest.py [--mock-only] [--tables]
"""

from __future__ import annotations

import sys
import time

from origami_lab import rig

FAULTS = ("", "open:2", "short:1-2", "r4:1:470", "reversed:1", "swapped:1-2", "stuck:2",
          "stuck:3:open", "dead-supply", "old-firmware")  # fmt: skip


def run(base: str, fault: str, tables: bool) -> None:
    url = base + (f"&fault={fault}" if fault else "")
    t0 = time.perf_counter()
    report = rig.self_test(url, progress=False)
    wall = time.perf_counter() - t0
    failed = ", ".join(f"{item}: {code}" for (_, item), code in report.failed().items())
    board = report.board_time_s or 0.0
    verdict = failed or f"all {len(report.checks)} pass"
    print(f"{url:<44} {wall:6.2f} s wall {board:5.1f} s board  {verdict}")
    if tables:
        print(report.table(), end="\n\n")


def main(argv: list[str]) -> None:
    tables = "--tables" in argv
    bases = ["mock://?speed=max&seed=3"]
    if "--mock-only" not in argv:
        bases += ["sim://?seed=3", "sim://?speed=max&seed=3"]
    for base in bases:
        for fault in FAULTS:
            if base.startswith("sim") and fault == "old-firmware":
                continue  # a HELLO the compiled firmware does not send
            if "speed=max" in base and base.startswith("sim") and fault:
                continue  # the faults once, at 1x
            run(base, fault, tables)


if __name__ == "__main__":
    main(sys.argv[1:])
