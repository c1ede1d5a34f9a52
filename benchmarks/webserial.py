"""``webserial://`` measured: the firmware on simavr, through the real page in headless Chromium.

    python benchmarks/webserial.py                 # 20 s of streaming per baud rate
    python benchmarks/webserial.py --seconds 60

The chain is the one a student's notebook uses, with the USB board replaced by the
kit's fake ``navigator.serial`` (:mod:`origami_lab.rig.webserial_fake`), whose port is the
firmware on the simulated ATmega328P: chip → pty → fake port → the bridge page → websocket
→ the kernel's bridge → the driver. Printed:

- the sustained sample rate (board time) and the loss (sequence numbers missing) at
  400 Hz / 115,200 baud and 1,500 Hz / 1 Mbaud;
- the added latency from bytes arriving in the browser (the fake port hands them to the
  page's reader) to the sample returned by ``Rig.read`` in the kernel, median and p99
  (goal: median ≤ 20 ms). Both clocks are this machine's wall clock;
- the time to flash the firmware through the page into the real Optiboot on the
  simulated chip (goal ≤ 10 s), beside avrdude on a local pty (``benchmarks/flash.py``
  has both local routes).

A real Uno adds its USB round trips and the flash's page writes; Chrome's own USB stack is
not measured (the fake port stands in for it).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from playwright.sync_api import sync_playwright

from origami_lab import flash, rig
from origami_lab.rig import sim, webserial
from origami_lab.rig.webserial_fake import FakeBoard
from origami_lab.viewer.headless import CHROMIUM_ARGS

sys.path.insert(0, str(Path(__file__).parent))
import flash as local_flash  # benchmarks/flash.py


def open_page(browser, bridge, board):
    context = browser.new_context()
    context.add_init_script(board.init_script())
    page = context.new_page()
    page.goto(bridge.url)
    page.wait_for_function("origamiSerial.ws && origamiSerial.ws.readyState === 1")
    page.click("#connect")
    bridge.wait_for_board(10)
    return context, page


def stream(browser, baud: int, rate: int, seconds: float) -> dict:
    with webserial.Bridge() as bridge, FakeBoard("sim://?seed=1", baudrate=baud,
                                                 track_seqs=True) as board:  # fmt: skip
        context, page = open_page(browser, bridge, board)
        arrived: dict[int, float] = {}
        with rig.open_rig(f"webserial://?bridge={bridge.port}&baud={baud}", timeout=10) as r:
            r.start_stream(rate)
            r.read(timeout=2.0)
            parts, t0 = [], None
            while True:
                s = r.read(timeout=0.05)
                now = time.time()
                if len(s):
                    parts.append(s)
                    for q in s["seq"]:
                        arrived.setdefault(int(q), now)
                    t0 = s["t"][0] if t0 is None else t0
                    if s["t"][-1] - t0 >= seconds:
                        break
            stats = r.stats
        browser_t = np.asarray(page.evaluate("window.__fakeSerial.log")) * 1e-3
        context.close()
        sent = list(board.sent)
    s = np.concatenate(parts)
    span = s["t"][-1] - s["t"][0]
    missing = int(np.sum((np.diff(s["seq"].astype(np.int64)) % 65536) - 1))
    lat = []
    for k, (_, seqs) in enumerate(sent[: len(browser_t)]):
        for q in seqs:
            if q in arrived:
                lat.append(arrived.pop(q) - browser_t[k])
    lat = np.asarray(lat)
    lat = lat[lat > -0.5]  # seqs reused after a 65,536 wrap would pair wrongly
    return {"rate": (len(s) - 1) / span, "span": span, "n": len(s), "missing": missing,
            "seq_gaps": stats["seq_gaps"], "lat_median": np.median(lat),
            "lat_p99": np.percentile(lat, 99), "n_lat": len(lat)}  # fmt: skip


def flash_through_page(browser, hex_path) -> float:
    with webserial.Bridge() as bridge, FakeBoard("sim://?bootloader=1&app=erased&plant=0") as board:
        context, _ = open_page(browser, bridge, board)
        t0 = time.perf_counter()
        flash.flash_firmware(f"webserial://?bridge={bridge.port}", via="builtin",
                             hex_path=hex_path, progress=False)  # fmt: skip
        wall = time.perf_counter() - t0
        context.close()
    return wall


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=20.0, help="board time streamed per rate")
    p.add_argument("--runs", type=int, default=3, help="flashes per route")
    args = p.parse_args(argv)
    chromium = shutil.which("chromium")
    if chromium is None:
        print("needs Debian's chromium (apt-get install chromium)")
        return 1
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=chromium, args=list(CHROMIUM_ARGS))
        print(f"streaming through the page, {args.seconds:g} s of board time each")
        print(f"{'baud':>9} {'asked':>6} {'sustained':>10} {'samples':>8} {'lost':>5} "
              f"{'latency median':>15} {'p99':>8}   goal median <= 20 ms")  # fmt: skip
        for baud, rate in ((115200, 400), (1_000_000, 1500)):
            f = stream(browser, baud, rate, args.seconds)
            ok = "ok" if f["lat_median"] <= 0.020 and f["missing"] == 0 else "MISSED"
            lat = f"{f['lat_median'] * 1e3:>12.1f} ms {f['lat_p99'] * 1e3:>5.1f} ms"
            print(f"{baud:>9} {rate:>4} Hz {f['rate']:>7.1f} Hz {f['n']:>8} {f['missing']:>5} "
                  f"{lat}   {ok}")  # fmt: skip
        hex_path = sim.build_firmware(115200).with_suffix(".hex")
        print(f"\nflashing {hex_path.name} into Optiboot on the simulated chip (goal <= 10 s)")
        page_runs = [flash_through_page(browser, hex_path) for _ in range(args.runs)]
        browser.close()
    print(f"  through the page (webserial://, builtin STK500): median "
          f"{np.median(page_runs):.2f} s, max {max(page_runs):.2f} s")  # fmt: skip
    exe = shutil.which("avrdude")
    if exe:
        local = [local_flash.avrdude(hex_path, exe)[0] for _ in range(args.runs)]
        print(f"  avrdude on a local pty:                          median "
              f"{np.median(local):.2f} s, max {max(local):.2f} s")  # fmt: skip
    else:
        print("  avrdude: not installed (apt-get install avrdude), row skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
