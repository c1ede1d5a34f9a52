"""Payload and contact sensing on mock://: detection delay, false alarms per hour, the
payload estimate.

The detector (origami_lab.sensing) watches the paper's cyclic protocol (0.0625 Hz,
12 mm pulls, closed loop on the 2 Hz-filtered estimate, 100 Hz stream) on each readout
chain: the paper's (10 Ω bridge into the Uno's ADC, 1.9 mm of tendon per count) and the
kit's amplified one (0.13 mm per count). The length maps invert the plant's own threads
(a perfect calibration: the figures are the detector's). It sees the payload and the
contact only through the lengths against the duties; the threads' resistance does not
change with tension.

- free run: MINUTES of the protocol with nothing on: false alarms per hour, and the
  spread of the payload estimate;
- payload: a mass hung on after 2 cycles (32 s), 6 cycles in all: delay to the first
  payload event, the estimate over the last cycle against the truth;
- contact: a wall put in the tip's path after 1 cycle, 3 cycles in all: for each
  stretch of time the true tip touches it, whether a contact event came during it (or
  within 1 s after), and the mean delay from the touch to that event.

Run: python benchmarks/sensing.py [MINUTES] [SEED]     (defaults 20 and 1)
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from origami_lab import sensing
from origami_lab.rig.plant import Obstacle

PAYLOADS = (0.02, 0.05, 0.1, 0.2)
"""[kg]"""
WALLS = ("x:0.01", "-x:0.01", "y:0.01")
"""Planes the tip's circle (radius ≈ 12 mm) runs into."""
PUT_PAYLOAD, PUT_WALL = 32.0, 16.0
"""[s] into the protocol."""


def url(chain: str, seed: int) -> str:
    return f"mock://?seed={seed}&speed=max&chain={chain}"


def free_run(chain: str, minutes: float, seed: int) -> dict:
    w, _ = sensing.watch_on_mock(url(chain, seed), minutes * 60 * 0.0625)
    hours = (w.samples["t"][-1] - w.t0) / 3600
    kinds = [e.kind for e in w.events]
    est = w.payload[w.payload[:, 0] > w.t0 + 32.0, 1]  # past the fit's warm-up
    return {
        "hours": hours,
        "contact_per_h": kinds.count("contact") / hours,
        "payload_per_h": kinds.count("payload") / hours,
        "estimate_mean": float(est.mean()),
        "estimate_std": float(est.std()),
    }


def payload_run(chain: str, mass: float, seed: int) -> dict:
    w, _ = sensing.watch_on_mock(url(chain, seed), 6,
                                 [(PUT_PAYLOAD, "payload",
                                   lambda r: r.serial.set_payload(mass))])  # fmt: skip
    put = w.actions[0][0]
    flagged = [e.t for e in w.events if e.kind == "payload" and e.t > put]
    early = [e for e in w.events if e.t <= put]
    late = w.payload[w.payload[:, 0] > w.payload[-1, 0] - 16.0, 1]
    return {
        "delay": flagged[0] - put if flagged else math.inf,
        "estimate": float(late.mean()),
        "false": len(early),
    }


def contact_run(chain: str, wall: str, seed: int) -> dict:
    plane = Obstacle.parse(wall)
    w, truth = sensing.watch_on_mock(url(chain, seed), 3,
                                     [(PUT_WALL, "wall",
                                       lambda r: r.serial.set_obstacle(plane))])  # fmt: skip
    episodes = sensing.touches(truth, plane, after=w.actions[0][0])
    starts = [e.t for e in w.events if e.kind == "contact"]
    delays = []
    for a, b in episodes:  # seen if a contact event comes during it (or 1 s after)
        seen = [t - a for t in starts if a <= t <= b + 1.0]
        delays += seen[:1]
    first = episodes[0][0] if episodes else math.inf
    return {
        "episodes": len(episodes),
        "seen": len(delays),
        "delay": float(np.mean(delays)) if delays else math.inf,
        "tendons": sorted({e.tendon for e in w.events if e.kind == "contact"}),
        "false": len([t for t in starts if t < first]),
    }


def main(minutes: float = 20.0, seed: int = 1) -> None:
    wall0 = time.perf_counter()
    p = sensing.SensingParams()
    print(f"detector: window {p.window} s, contact window {p.contact_window} s every "
          f"{p.hop} s, payload flagged above {p.load_threshold * 1e3:.0f} g and "
          f"{p.sigmas:g} σ, memory {p.memory} s")  # fmt: skip
    for chain in ("amplified", "paper"):
        print(f"\n== {chain} chain (seed {seed})")
        f = free_run(chain, minutes, seed)
        print(f"free run {f['hours'] * 60:.1f} min: false alarms {f['contact_per_h']:.1f}/h "
              f"contact, {f['payload_per_h']:.1f}/h payload; payload estimate "
              f"{f['estimate_mean'] * 1e3:+.1f} ± {f['estimate_std'] * 1e3:.1f} g")  # fmt: skip
        print("payload [g]   delay [s]   estimate [g]   error [g]   alarms before")
        for mass in PAYLOADS:
            r = payload_run(chain, mass, seed)
            print(f"{mass * 1e3:10.0f}   {r['delay']:9.1f}   {r['estimate'] * 1e3:12.1f}   "
                  f"{(r['estimate'] - mass) * 1e3:+9.1f}   {r['false']:13d}")  # fmt: skip
        print("wall        touches   seen   mean delay [s]   tendons   alarms before")
        for wall in WALLS:
            r = contact_run(chain, wall, seed)
            print(f"{wall:10s}  {r['episodes']:7d}   {r['seen']:4d}   {r['delay']:14.2f}   "
                  f"{','.join(map(str, r['tendons'])) or '-':7s}   {r['false']:13d}")  # fmt: skip
    print(f"\n(wall time {time.perf_counter() - wall0:.0f} s)")


if __name__ == "__main__":
    args = sys.argv[1:]
    main(float(args[0]) if args else 20.0, int(args[1]) if len(args) > 1 else 1)
