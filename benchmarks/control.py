"""Tip-space control (issue 14): IK round-trip residuals and closed-loop tracking figures.

1. Inverse kinematics: targets drawn over each stack's workspace (1, 2, 3 modules), IK,
   then forward kinematics; the residual |FK(IK(target)) − target| and the time per
   solve (closed form for one module, damped least squares for stacks).
2. Tracking: on mock://, for the recommended amplified chain and the paper's, calibrate,
   fit the PCC correction on the star path (demo.fit_path), then run the circle, the
   square and the figure-eight (none of them fitted on) in closed loop on the
   proprioceptive estimate, on PCC and on the corrected model; the tip against its
   target, scored with the plant's truth and with simulated motion capture, against
   the 0.6 mm goal (Santoso et al. 2017: 0.681 mm).

Run: python benchmarks/control.py [SEED] [CYCLES]
"""

from __future__ import annotations

import io
import sys
import time

import numpy as np

from origami_lab import demo, kinematics
from origami_lab.geometry import StackGeometry


def ik_residuals(n: int = 300, seed: int = 0) -> None:
    print("IK → FK round trips over the workspace (eq. (2)'s links)")
    print("  modules  targets  reached  residual max [m]  median [m]  ms/solve")
    for modules in (1, 2, 3):
        stack = StackGeometry.uniform(modules)
        _, tips = kinematics.sample_stack_workspace(stack, n, rng=seed)
        t0 = time.perf_counter()
        results = [kinematics.inverse_kinematics(tip, stack) for tip in tips]
        ms = (time.perf_counter() - t0) / n * 1e3
        res = np.array([
            np.linalg.norm(kinematics.stack_tip_position(r.config, stack) - tip)
            for r, tip in zip(results, tips, strict=True)
        ])  # fmt: skip
        reached = sum(r.reachable for r in results)
        print(f"  {modules:7d}  {n:7d}  {reached:7d}  {res.max():16.2e}  "
              f"{np.median(res):10.2e}  {ms:8.2f}")  # fmt: skip


def tracking(seed: int, cycles: float) -> None:
    print(f"\nClosed-loop tip tracking on mock:// (seed {seed}, {cycles:g} cycle(s) of 16 s)")
    print("  chain      path          model      RMSE vs truth  vs mocap  max vs truth [mm]")
    worst = {}
    for chain in demo.TRACK_CHAINS:
        m, _ = demo.tracking_session(chain, seed=seed, paths=tuple(demo.TRACK_PATHS),
                                     cycles=cycles, stream=io.StringIO())  # fmt: skip
        for path, models in m["paths"].items():
            for model, e in models.items():
                print(f"  {chain:9s}  {path:12s}  {model:9s}  {e['vs_truth']:13.3f}  "
                      f"{e['vs_mocap']:8.3f}  {e['max_vs_truth']:17.3f}")  # fmt: skip
                if model == "corrected":
                    worst[chain] = max(worst.get(chain, 0.0), e["vs_truth"])
        c = m["correction"]
        print(
            f"  {chain}: play {m['play_mm']:.3f} mm; correction fitted on {c['fitted_on']}, "
            f"radial {c['radial']}, axial {c['axial']}, fit RMS {c['fit_rms_mm']:.3f} mm"
        )
    goal = demo.TRACKING_GOAL * 1e3
    for chain, w in worst.items():
        verdict = "meets" if w <= goal else "misses"
        print(f"  {chain}: worst corrected path {w:.3f} mm vs truth {verdict} the {goal:g} mm goal")


if __name__ == "__main__":
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    cycles = float(sys.argv[2]) if len(sys.argv) > 2 else 1.0
    ik_residuals(seed=seed)
    tracking(seed, cycles)
