"""Memory of a kernel-like process streaming the mock rig: does it stay flat?

Run: ``python benchmarks/memory.py [SECONDS] [--every S] [--speed 1|N|max] [--bare]``

By default it does what notebook 06 does in a student's kernel for SECONDS (default 60;
give 3600 for the hour of issue 12): a ``LabPanel`` with its 3D view streams
``mock://?speed=1``, and a tendon slider moves every 5 s of plant time so that the plant
keeps moving.
``--bare`` streams through the driver only (no widgets, no viewer). Every ``--every``
seconds (default 10) it prints the process's resident memory (RSS) and how many points
the plant's history holds, then the growth from the first line to the last.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path


def rss_mb() -> float:
    """Resident set size of this process now [MB] (Linux /proc; else the peak so far)."""
    status = Path("/proc/self/status")
    if status.exists():
        for line in status.read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024  # kB
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024 * 1024 if sys.platform == "darwin" else 1024)


def _panel(url: str):
    """A streaming LabPanel, as in notebook 06: (plant, move(k), close); move(k) sets
    the k-th of two slider positions (a no-op until k changes) and waits 0.2 s."""
    from origami_lab.widgets import LabPanel

    panel = LabPanel(url=url)
    panel.connect()
    panel.start_streaming()
    slider = panel.tendon_sliders[1]

    def move(k: int) -> None:
        slider.value = 135.0 if k % 2 else 150.0  # [mm]
        time.sleep(0.2)

    return panel.rig.serial.plant, move, panel.close


def _bare(url: str):
    """The driver alone streaming at 50 Hz: (plant, move(k), close); move(k) sends the
    k-th of two sets of duties (renewing the command) and reads for 0.2 s."""
    from origami_lab import rig

    r = rig.open_rig(url)
    r.start_stream(50)

    def move(k: int) -> None:
        r.set_motors([0.5, -0.3, 0.2] if k % 2 else [-0.5, 0.3, -0.2])  # renewed each call
        r.read_for(0.2)  # 0.2 s of board time: wall time at speed=1, less at speed=max

    return r.serial.plant, move, r.close


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seconds", nargs="?", type=float, default=60.0, help="duration [s]")
    ap.add_argument("--every", type=float, default=10.0, help="print interval [s]")
    ap.add_argument("--speed", default="1", help="mock speed: 1, N or max (default 1)")
    ap.add_argument("--bare", action="store_true", help="the driver only, no LabPanel")
    args = ap.parse_args(argv)
    url = f"mock://?seed=1&speed={args.speed}"
    label = "driver only" if args.bare else "LabPanel with its 3D view"
    print(f"{label} streaming {url} for {args.seconds:g} s")
    print(f"{'wall s':>7} {'plant s':>9} {'RSS MB':>8} {'history points':>15}")
    plant, move, close = (_bare if args.bare else _panel)(url)
    try:
        w0 = time.monotonic()
        rows, next_print = [], w0
        while True:
            now = time.monotonic()
            move(int(plant.t // 5.0))  # a new position every 5 s of plant time
            if now >= next_print:
                rows.append((now - w0, plant.t, rss_mb(), plant.history_size))
                wall, sim, mb, points = rows[-1]
                print(f"{wall:7.0f} {sim:9.1f} {mb:8.1f} {points:15,d}", flush=True)
                next_print += args.every
            if now - w0 >= args.seconds:
                break
    finally:
        close()
    (w_a, _, m_a, _), (w_b, _, m_b, _) = rows[0], rows[-1]
    print(f"RSS {m_a:.1f} → {m_b:.1f} MB over {w_b - w_a:.0f} s ({m_b - m_a:+.1f} MB)")


if __name__ == "__main__":
    main()
