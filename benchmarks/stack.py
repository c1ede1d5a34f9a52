"""Reconstruction of a stack of modules on mock://?modules=N against the plant's truth.

For 2 and 3 modules on the paper's chain: calibrate each thread against the truth over a
sweep (each tendon pulled through its stroke and let go), then run a different sequence
of random duties, reconstruct it offline (zero-phase 2 Hz low-pass, lengths →
configurations base up → tip) and compare with the truth: the tip, every module's top
plate, and each module's bend. Beside them, the PCC model error the uneven units alone
add (the PCC stack of the true configurations against the true tip).

Run: python benchmarks/stack.py [SEED]
"""

from __future__ import annotations

import sys

import numpy as np

from origami_lab import kinematics, rig
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import StackGeometry
from origami_lab.reconstruction import Estimator, reconstruct
from origami_lab.rig.plant import StackPlant
from origami_lab.rig.protocol_mock import plant_params


def sweep(r, n):
    parts = [r.read_for(0.5)]
    for i in range(n):
        duties = np.zeros(n)
        duties[i] = 0.8  # about 50 mm/s: through the whole 40 mm stroke and back
        r.set_motors(duties, hold=1.2)
        parts.append(r.read_for(1.2))
        r.set_motors(-duties, hold=1.2)
        parts.append(r.read_for(1.2))
    return np.concatenate(parts)


def random_run(r, n, rng, steps=30):
    parts = []
    for _ in range(steps):
        seconds = float(rng.uniform(0.2, 0.6))
        r.set_motors(rng.uniform(-0.8, 0.8, n) * (rng.random(n) < 0.5), hold=seconds)
        parts.append(r.read_for(seconds))
    return np.concatenate(parts)


def mm(x):
    x = np.asarray(x) * 1e3
    return f"median {np.median(x):5.2f}  p95 {np.percentile(x, 95):5.2f}  max {x.max():5.2f} mm"


def measure(n_modules: int, seed: int) -> None:
    stack = StackGeometry.uniform(n_modules)
    n = stack.n_tendons
    with rig.open_rig(f"mock://?modules={n_modules}&seed={seed}&speed=max") as r:
        r.start_stream(50)
        cal = sweep(r, n)
        truth = r.truth(cal["t"])
        maps = TendonMaps.fit(r.chain.ohms(cal["counts"]), truth.lengths, degree=2)
        run = random_run(r, n, np.random.default_rng(seed))
        truth = r.truth(run["t"])
        traj = reconstruct(run, Estimator(r.chain, maps, stack, fs_hz=50), zero_phase=True)
    twin = StackPlant(plant_params(modules=n_modules))  # the same body: its module tops
    true_tops = twin.module_tops(truth.lengths)
    est_tops = kinematics.stack_frames(traj.config, stack)[:, 1:, :3, 3]
    print(f"{n_modules} modules, {n} channels, {len(run)} samples (seed {seed}):")
    print(f"  tendon lengths   {mm(np.abs(traj.lengths - truth.lengths))}")
    for k in range(n_modules):
        top = np.linalg.norm(est_tops[:, k] - true_tops[:, k], axis=-1)
        print(f"  module {k + 1} top     {mm(top)}")
        bend = np.degrees(np.abs(traj.config.theta[:, k] - truth.config.theta[:, k]))
        print(f"  module {k + 1} bend    median {np.median(bend):5.2f}  p95 "
              f"{np.percentile(bend, 95):5.2f} deg")  # fmt: skip
    print(f"  tip              {mm(np.linalg.norm(traj.tip - truth.tip, axis=-1))}")
    pcc = kinematics.stack_tip_position(truth.config, stack)
    print(f"  PCC model alone  {mm(np.linalg.norm(pcc - truth.tip, axis=-1))}")


if __name__ == "__main__":
    seed = int(sys.argv[1]) if len(sys.argv) > 1 else 1
    for m in (2, 3):
        measure(m, seed)
