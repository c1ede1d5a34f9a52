"""Accuracy of the proprioceptive estimate against the plant's truth, and its floors.

For (a) the paper's chain (10 Ω bridge straight into the Uno's 10-bit ADC) and (b) the
kit's recommended amplified readout (hardware/bridge.md: 3.3 V bridges, an AD623 per
tendon into the Uno; bridge.recommended_design), on mock://: calibrate each
tendon against the simulated video, run two cycles of the cyclic protocol in closed
loop, reconstruct offline, and compare with the truth. Beside each figure, the floor
that the chain's quantization and noise set (reconstruction.length_floor, tip_floor),
unfiltered and after the zero-phase filter, and the PCC model error the tube itself adds.

Run: python benchmarks/accuracy.py [SEED]
"""

from __future__ import annotations

import io
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from origami_lab import demo, experiments, kinematics, reconstruction, rig, schedules
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.reconstruction import Estimator, reconstruct


def rms(x, axis=None):
    return float(np.sqrt(np.mean(np.square(x), axis=axis)))


def measure(chain_name: str, seed: int, out: Path) -> dict:
    g = ManipulatorGeometry()
    url = f"mock://?seed={seed}&speed=max&chain={chain_name}"
    quiet = io.StringIO()  # the progress bars' text
    with rig.open_rig(url) as r:
        plant = r.serial.plant
        chain, noise_v = plant.params.sensor.chain, plant.params.sensor.noise_v
        maps, _, _ = demo.calibrate(r, out, chain, seed, quiet)
        est = Estimator(chain, maps, g, fs_hz=demo.RATE_HZ)
        run = experiments.follow(r, schedules.cyclic(cycles=2, geometry=g), est)
        truth, boot = plant.truth(), r.serial.boot_time
        tendons = plant.tendons
    t_plant = run.samples["t"] + boot
    true_l, true_tip = demo._sample_truth(truth, t_plant)
    ohm_per_m = np.array([t.ohm_per_m for t in tendons])
    r_true = np.stack([t.resistance(true_l[:, i]) for i, t in enumerate(tendons)], -1)
    floor_l = reconstruction.length_floor(chain, r_true, ohm_per_m, noise_v)
    shrink = np.sqrt(2 * reconstruction.noise_bandwidth(est) / est.fs_hz)
    pcc_tip = kinematics.tip_position(kinematics.tendons_to_config(true_l, g.d), g.n_links)
    row = {
        "chain": chain_name,
        "counts": chain.counts_over(float(r_true.min()), float(r_true.max())),
    }
    for name, traj in (
        ("raw", reconstruct(run.samples, replace(est, cutoff_hz=None))),
        ("filtered", reconstruct(run.samples, est, zero_phase=True)),
    ):
        k = 1.0 if name == "raw" else shrink
        row[name] = {
            "length_mm": rms(traj.lengths - true_l) * 1e3,
            "length_floor_mm": rms(floor_l * k) * 1e3,
            "tip_mm": rms(np.linalg.norm(traj.tip - true_tip, axis=-1)) * 1e3,
            "tip_floor_mm": rms(reconstruction.tip_floor(true_l, floor_l * k, g)) * 1e3,
        }
    row["pcc_model_error_mm"] = rms(np.linalg.norm(pcc_tip - true_tip, axis=-1)) * 1e3
    row["calibration_rmse_mm"] = max(maps.rmse) * 1e3
    return row


def main(seed: int = 1) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        rows = [measure(c, seed, Path(tmp)) for c in ("paper", "amplified")]
    print(f"accuracy on mock://?seed={seed}, cyclic protocol, 2 cycles, 50 Hz, vs the truth")
    print("  (floor: quantization + ADC noise only; the tip also carries the tube's")
    print("   departure from PCC, shown on its own; counts: ADC codes the run's range spans)")
    head = (
        f"{'chain':10} {'counts':>6} {'stage':9} {'length':>8} {'floor':>7} "
        f"{'tip':>8} {'floor':>7}   [mm rms]"
    )
    print(head)
    for row in rows:
        for stage in ("raw", "filtered"):
            s = row[stage]
            print(
                f"{row['chain']:10} {row['counts']:6d} {stage:9} {s['length_mm']:8.3f} "
                f"{s['length_floor_mm']:7.3f} {s['tip_mm']:8.3f} {s['tip_floor_mm']:7.3f}"
            )
        print(
            f"{'':17} PCC model error of the tip {row['pcc_model_error_mm']:.3f} mm; "
            f"calibration RMSE (worst tendon) {row['calibration_rmse_mm']:.3f} mm"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 1)
