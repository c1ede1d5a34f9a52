"""``origami-lab demo``: the paper's Fig. 5B on a rig, from calibration to the report.

1. **Calibrate** (Sec. III-B): sweep each tendon limit to limit while a video tracker
   follows markers along its edge; the tracks go through Tracker export files, as a real
   video would; fit each tendon's cubic resistance → length map.
2. **Run** the cyclic protocol (0.0625 Hz, 2π/3 between motors) in closed loop on the
   proprioceptive estimate, reconstructing the path as it streams.
3. **Compare** with motion capture (a Motive CSV take): align the clocks by
   cross-correlation, register the frames (Kabsch), and score the path.
4. **Report**: PNG plots, the calibration JSON, a metrics JSON, a printed summary.

On ``mock://`` the plant's truth is scored too. Everything the estimator uses comes
through the rig's bytes and the files; the truth is read only to score it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from origami_lab import experiments, mocap, rig, schedules
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.reconstruction import Estimator, reconstruct
from origami_lab.rig.trackers import MocapTracker

RATE_HZ = 50
#: Fewest protocol periods the demo runs: a quarter cycle, 4 s. Shorter runs leave the
#: zero-phase filter too few samples and the clock alignment too little motion (at 0.05
#: cycles it found a 0.67 s lag for the true 0.35 s).
MIN_CYCLES = 0.25
#: Most periods the demo runs (50 cycles, 13 min of simulated time).
MAX_CYCLES = 50.0


def progress_stage(label: str, stream=None):
    """A :mod:`tqdm` bar for one stage (a widget in a notebook, text on a terminal or in a
    log); returns the callback that takes the fraction done, 0 … 1, and closes the bar
    at 1. ``stream`` is where text bars go (default stderr)."""
    bar = tqdm(total=100, desc=label, unit="%", file=stream, leave=True,
               bar_format="{desc:<24} {percentage:3.0f}%|{bar}| {elapsed}")  # fmt: skip

    def update(fraction: float) -> None:
        done = int(100 * min(max(fraction, 0.0), 1.0))
        if bar.disable or done <= bar.n:
            return
        bar.update(done - bar.n)
        if done == 100:
            bar.close()

    return update


@dataclass(frozen=True)
class DemoResult:
    """What the demo measured; ``metrics`` is also written as metrics.json."""

    out: Path
    metrics: dict
    files: list[Path]


def _rms(x, axis=None) -> float:
    return float(np.sqrt(np.nanmean(np.square(x), axis=axis)))


def calibrate(r, out: Path, chain, seed: int, stream=None):
    """Sweep each tendon with the video tracker watching; fit and save the maps."""
    maps, sweeps, refs = experiments.calibrate_on_mock(
        r, chain, folder=out, seed=seed,
        progress=lambda i: progress_stage(f"calibrate tendon {i}", stream),
    )  # fmt: skip
    maps.save(out / "calibration.json")
    return maps, sweeps, refs


def _plots(out: Path, run, truth_lengths, truth_tip, cmp, maps, sweeps, refs, chain) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from origami_lab.plots import TENDON_COLOURS

    files = []
    traj = run.trajectory
    fig = traj.plot(truth={"t": traj.t, "lengths": truth_lengths, "tip": truth_tip}, t0=run.t0)
    fig.suptitle(
        "Cyclic protocol on the rig: reconstruction (solid) and the plant's truth (dashed)"
    )
    files.append(out / "reconstruction.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6), layout="constrained")
    during = (cmp.t >= traj.t[0]) & (cmp.t <= traj.t[-1])  # not the calibration
    seen = cmp.path[during]
    ax = axes[0]
    ax.plot(traj.tip[:, 0] * 1e3, traj.tip[:, 1] * 1e3, "k", lw=1.2, label="proprioception")
    ax.plot(
        seen[:, 0] * 1e3,
        seen[:, 1] * 1e3,
        color="tab:orange",
        lw=0.8,
        alpha=0.8,
        label="motion capture (registered)",
    )
    ax.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal", title="tip path, top view (Fig. 5B)")
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.plot(traj.t - run.t0, traj.tip[:, 2] * 1e3, "k", lw=1.2, label="proprioception")
    ax.plot(
        cmp.t[during] - run.t0,
        seen[:, 2] * 1e3,
        color="tab:orange",
        lw=0.8,
        label="motion capture",
    )
    ax.set(
        xlabel="time [s]",
        ylabel="tip height z [mm]",
        xlim=(0, traj.t[-1] - run.t0),
        title=f"clocks aligned: mocap lag {cmp.lag:.3f} s",
    )
    ax.legend(fontsize=8)
    files.append(out / "path_vs_mocap.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.8), layout="constrained", sharey=True)
    for i, (ax, s, (t_ref, l_ref)) in enumerate(zip(axes, sweeps, refs, strict=True)):
        r = chain.ohms(s["counts"][:, i])
        l_at = np.interp(s["t"], t_ref, l_ref)
        grid = np.linspace(r.min(), r.max(), 200)
        ax.plot(r, l_at * 1e3, ".", ms=2, color=TENDON_COLOURS[i], alpha=0.4, label="sweep")
        ax.plot(grid, maps[i](grid) * 1e3, "k", label="cubic fit")
        ax.set(
            xlabel="R [Ω]",
            title=f"tendon {i + 1}: R² = {maps[i].r2:.3f}, RMSE = {maps[i].rmse * 1e3:.2f} mm",
        )
    axes[0].set_ylabel("tracked length [mm]")
    axes[0].legend(fontsize=8)
    files.append(out / "calibration.png")
    fig.savefig(files[-1], dpi=110)
    plt.close(fig)
    return files


def run_demo(
    out="origami_lab_demo",
    *,
    url: str | None = None,
    seed: int = 1,
    cycles: float = 2.0,
    stream=None,
) -> DemoResult:
    """Run the whole demo and write the report folder ``out``.

    Parameters
    ----------
    out : path
        Report folder (created).
    url : str, optional
        The rig; default ``mock://?seed=<seed>&speed=max``. The demo needs the mock's
        simulated trackers, so a real rig is refused here (see notebook 05 for the
        analysis of your own files).
    seed : int
        Seed of the mock and of its trackers.
    cycles : float
        Periods of the cyclic protocol (16 s each).
    stream : file, optional
        Where the text progress bars go (default stderr; a notebook shows widgets).
    """
    if not str(out).strip():
        raise ValueError(f"out must name the report folder, got {str(out)!r}")
    if isinstance(cycles, bool) or not MIN_CYCLES <= cycles <= MAX_CYCLES:  # NaN fails
        raise ValueError(
            f"cycles must be in [{MIN_CYCLES}, {MAX_CYCLES:g}] (16 s each), got {cycles!r}"
        )
    url = url or f"mock://?seed={seed}&speed=max"
    if not url.startswith("mock://"):
        raise ValueError(f"the demo runs on the mock (its trackers are simulated), got {url!r}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    geometry = ManipulatorGeometry()
    with rig.open_rig(url) as r:
        chain = r.chain  # the readout the board declares (the paper's on the default mock)
        maps, sweeps, refs = calibrate(r, out, chain, seed, stream)
        estimator = Estimator(chain, maps, geometry, fs_hz=RATE_HZ)
        schedule = schedules.cyclic(cycles=cycles, geometry=geometry)
        step = progress_stage("cyclic protocol", stream)
        run = experiments.follow(r, schedule, estimator, progress=step)
        # The analysis, as the paper's, is offline: the recorded samples again, through a
        # zero-phase filter (the live estimate lags by the causal filter's delay).
        offline = reconstruct(run.samples, estimator, zero_phase=True)
        run = replace(run, trajectory=offline)
        truth = r.truth_source
        take = MocapTracker(seed=seed).observe(truth)
        hello = r.hello
    take_path = out / "mocap_take.csv"
    mocap.write_motive_csv(take_path, take)

    report = progress_stage("compare and report", stream)
    cmp = mocap.compare_with_take(
        run.trajectory.t, run.trajectory.tip, mocap.read_motive_csv(take_path)
    )
    at = truth.at(run.trajectory.t)
    truth_lengths, truth_tip = at.lengths, at.tip
    report(0.5)
    traj = run.trajectory
    metrics = {
        "rig": {"url": url, "firmware": hello.get("firmware"), "samples": len(traj)},
        "protocol": {"name": schedule.name, "duration_s": schedule.duration},
        "calibration": {
            "r2": list(maps.r2),
            "rmse_mm": [m * 1e3 for m in maps.rmse],
            "paper": {"r2": 0.97, "rmse_mm": 1.25},
        },
        "tendon_length_rmse_mm_vs_truth": [
            _rms(traj.lengths[:, i] - truth_lengths[:, i]) * 1e3 for i in range(3)
        ],
        "tip_rmse_mm_vs_truth": _rms(np.linalg.norm(traj.tip - truth_tip, axis=-1)) * 1e3,
        "tip_vs_mocap": {
            "rmse_mm": cmp.errors.rmse * 1e3,
            "max_mm": cmp.errors.max * 1e3,
            "rmse_axis_mm": [v * 1e3 for v in cmp.errors.rmse_axis],
            "frames": cmp.errors.n_valid,
            "clock_lag_s": cmp.lag,
        },
        "tip_range_mm": (np.ptp(truth_tip, axis=0) * 1e3).tolist(),
        "wall_time_s": None,
    }
    files = _plots(out, run, truth_lengths, truth_tip, cmp, maps, sweeps, refs, chain)
    metrics["wall_time_s"] = round(time.perf_counter() - wall0, 2)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    report(1.0)
    files += [out / "metrics.json", out / "calibration.json", take_path]
    return DemoResult(out, metrics, files)


def summary(result: DemoResult) -> str:
    """The lines the command prints."""
    m = result.metrics
    cal, mc = m["calibration"], m["tip_vs_mocap"]
    lines = [
        f"origami-lab demo: {m['rig']['samples']} samples from {m['rig']['url']} "
        f"in {m['wall_time_s']:.1f} s",
        "calibration  R²   " + "  ".join(f"{v:.3f}" for v in cal["r2"]) + "   (paper 0.97)",
        "             RMSE "
        + "  ".join(f"{v:.2f}" for v in cal["rmse_mm"])
        + " mm (paper 1.25 mm)",
        "tendon length RMSE vs truth "
        + "  ".join(f"{v:.2f}" for v in m["tendon_length_rmse_mm_vs_truth"])
        + " mm",
        f"tip RMSE vs truth {m['tip_rmse_mm_vs_truth']:.2f} mm over a path spanning "
        + " × ".join(f"{v:.0f}" for v in m["tip_range_mm"])
        + " mm",
        f"tip vs motion capture: RMSE {mc['rmse_mm']:.2f} mm, max {mc['max_mm']:.2f} mm "
        f"(clock lag {mc['clock_lag_s']:.3f} s found)",
        f"report: {result.out}/ (" + ", ".join(p.name for p in result.files) + ")",
    ]
    return "\n".join(lines)
