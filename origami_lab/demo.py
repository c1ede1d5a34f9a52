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


# ------------------------------------------------------------------- tip tracking (issue 14)

#: Tracking goal [m RMS] against the truth: below Santoso et al.'s 0.681 mm (IROS 2017),
#: the reference a tendon-driven origami module set for closed-loop tip paths.
TRACKING_GOAL = 0.6e-3
SANTOSO_RMSE = 0.681e-3
#: The tip paths a tracking run can take, by the name the command uses.
TRACK_PATHS = {
    "circle": schedules.circle,
    "square": schedules.square,
    "figure-eight": schedules.figure_eight,
}
#: The chains scored: the kit's recommended amplified readout first, then the paper's.
TRACK_CHAINS = ("amplified", "paper")


def fit_path(geometry=None) -> schedules.TipPath:
    """The path the PCC correction is fitted on: a five-pointed star 15 mm out (beyond
    the circle's 10 mm and the square's corners' 14 mm), its points at heights ±6 mm
    about the centre, from and back to the centre. None of the scored paths."""
    c = schedules.path_centre(geometry)
    ang = np.radians(90 + 144 * np.arange(6))
    star = np.column_stack([c[0] + 0.015 * np.cos(ang), c[1] + 0.015 * np.sin(ang),
                            c[2] + 0.006 * np.sin(1.7 * np.arange(6))])  # fmt: skip
    return schedules.polyline(np.vstack([c, star, c]), geometry=geometry, name="star 15 mm")


def _tracking_errors(tr: experiments.TipRun, truth, take, estimator) -> dict:
    """Tip against target on the path proper [mm]: the plant's truth at each sample, and
    the motion capture (base frame, its clock aligned) at each of its frames.

    The take's clock is aligned on the offline (zero-phase) reconstruction: the live one
    lags by the causal filter's delay, which the alignment would take for clock offset.
    """
    t = tr.run.samples["t"]
    on = tr.on_path
    err = truth.at(t).tip[on] - tr.tip_targets[on]
    traj = reconstruct(tr.run.samples, estimator, zero_phase=True)
    cmp = mocap.compare_with_take(traj.t, traj.tip, take)
    rel = cmp.t - tr.run.t0
    seen = (rel >= tr.path.lead_in) & (rel <= tr.path.duration) & np.isfinite(cmp.path).all(-1)
    seen &= cmp.t <= t[-1]
    err_mc = cmp.path[seen] - tr.path.targets(rel[seen])
    return {
        "vs_truth": _rms(np.linalg.norm(err, axis=-1)) * 1e3,
        "vs_mocap": _rms(np.linalg.norm(err_mc, axis=-1)) * 1e3,
        "max_vs_truth": float(np.max(np.linalg.norm(err, axis=-1))) * 1e3,
        "mocap_frames": int(seen.sum()),
    }


def tracking_session(
    chain: str,
    *,
    seed: int = 1,
    paths=("circle",),
    cycles: float = 1.0,
    out: Path | None = None,
    stream=None,
) -> tuple[dict, dict]:
    """Calibrate one chain on the mock, fit the PCC correction, track each path.

    1. Calibrate (video → maps, as the default demo) and measure the threads' play from
       the same sweeps (:func:`experiments.fit_play`).
    2. Run :func:`fit_path` in closed loop; a motion-capture take of it (through a Motive
       CSV file when ``out`` is given) fits the correction
       (:func:`experiments.fit_tip_correction`).
    3. Run each path of ``paths`` (names of :data:`TRACK_PATHS`) twice, on PCC and on the
       corrected model, and score the tip against the target with the plant's truth and
       with a final take.

    Returns
    -------
    (metrics, runs)
        JSON-ready figures [mm], and the runs by path and model, for plots.
    """
    url = f"mock://?seed={seed}&speed=max&chain={chain}"
    geometry = ManipulatorGeometry()
    with rig.open_rig(url) as r:
        readout = r.chain
        maps, sweeps, refs = experiments.calibrate_on_mock(
            r, readout, seed=seed,
            progress=lambda i: progress_stage(f"{chain}: calibrate {i}", stream),
        )  # fmt: skip
        play = experiments.fit_play(sweeps, refs, maps, readout)
        estimator = Estimator(readout, maps, geometry, fs_hz=RATE_HZ)
        controller = replace(experiments.TIP_CONTROLLER, play=play)
        step = progress_stage(f"{chain}: fit path", stream)
        fit_run = experiments.follow_tip(r, fit_path(geometry), estimator, controller,
                                         progress=step)  # fmt: skip
        take = _through_file(MocapTracker(seed=seed).observe(r.truth_source), out, chain, "fit")
        correction = experiments.fit_tip_correction(fit_run.run, take, estimator, play=play)
        runs: dict = {}
        for name in paths:
            path = TRACK_PATHS[name](cycles=cycles, geometry=geometry)
            for model, corr in (("pcc", None), ("corrected", correction)):
                step = progress_stage(f"{chain}: {name} ({model})", stream)
                runs[name, model] = experiments.follow_tip(
                    r, path, estimator, controller, correction=corr, progress=step
                )
        truth = r.truth_source
        take = _through_file(MocapTracker(seed=seed).observe(truth), out, chain, "track")
        if out is not None:
            maps.save(out / f"calibration_{chain}.json")
        scores = {
            name: {model: _tracking_errors(runs[name, model], truth, take, estimator)
                   for model in ("pcc", "corrected")}
            for name in paths
        }  # fmt: skip
        history = truth.history()
    metrics = {
        "url": url,
        "calibration_rmse_mm": [m * 1e3 for m in maps.rmse],
        "play_mm": play * 1e3,
        "correction": {
            "fitted_on": fit_run.path.name,
            "radial": list(correction.radial),
            "axial": list(correction.axial),
            "fit_rms_mm": correction.rms * 1e3,
        },
        "paths": scores,
    }
    return metrics, {"runs": runs, "history": history}


def _through_file(take, out: Path | None, chain: str, what: str):
    """The take as a Motive CSV and read back (the path a real take takes), or as is."""
    if out is None:
        return take
    path = out / f"mocap_{what}_{chain}.csv"
    mocap.write_motive_csv(path, take)
    return mocap.read_motive_csv(path)


def run_track_demo(
    out="origami_lab_track",
    *,
    path: str = "circle",
    seed: int = 1,
    cycles: float = 1.0,
    stream=None,
) -> DemoResult:
    """``origami-lab demo --task track-<path>``: closed-loop tip tracking on the mock.

    A 10 mm tip path (circle by default) at the paper's 0.0625 Hz, in closed loop on the
    proprioceptive estimate (:func:`experiments.follow_tip`), on the recommended amplified
    chain and on the paper's, each calibrated as in the default demo and with the PCC
    correction fitted on another path (:func:`fit_path`). ``metrics.json`` gives
    ``tracking_rmse_mm`` (the amplified chain, corrected) against the plant's truth
    (``Rig.truth()``) and against simulated motion capture, and every chain and model
    beside it.
    """
    if path not in TRACK_PATHS:
        raise ValueError(f"path must be one of {tuple(TRACK_PATHS)}, got {path!r}")
    if not str(out).strip():
        raise ValueError(f"out must name the report folder, got {str(out)!r}")
    if isinstance(cycles, bool) or not MIN_CYCLES <= cycles <= MAX_CYCLES:
        raise ValueError(
            f"cycles must be in [{MIN_CYCLES}, {MAX_CYCLES:g}] (16 s each), got {cycles!r}"
        )
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    wall0 = time.perf_counter()
    chains, data = {}, {}
    for chain in TRACK_CHAINS:
        chains[chain], data[chain] = tracking_session(
            chain, seed=seed, paths=(path,), cycles=cycles, out=out, stream=stream
        )
    best = chains["amplified"]["paths"][path]["corrected"]
    shape = TRACK_PATHS[path](cycles=cycles)
    metrics = {
        "task": f"track-{path}",
        "path": {
            "name": shape.name,
            "cycles": cycles,
            "centre_mm": [v * 1e3 for v in schedules.path_centre()],
            "duration_s": shape.duration,
            "lead_in_s": shape.lead_in,
        },
        "tracking_rmse_mm": {"vs_truth": best["vs_truth"], "vs_mocap": best["vs_mocap"]},
        "goal_mm": TRACKING_GOAL * 1e3,
        "meets_goal": bool(best["vs_truth"] <= TRACKING_GOAL * 1e3),
        "santoso_2017_mm": SANTOSO_RMSE * 1e3,
        "chains": chains,
        "wall_time_s": None,
    }
    files = [_track_plot(out, path, data)]
    metrics["wall_time_s"] = round(time.perf_counter() - wall0, 2)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    files += [out / "metrics.json"]
    files += sorted(out.glob("mocap_*.csv")) + sorted(out.glob("calibration_*.json"))
    return DemoResult(out, metrics, files)


def _track_plot(out: Path, path: str, data: dict) -> Path:
    """Top view of each chain's run against the target: truth, PCC and corrected."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(data), figsize=(5.2 * len(data), 5), layout="constrained")
    for ax, (chain, d) in zip(np.atleast_1d(axes), data.items(), strict=True):
        hist = d["history"]
        for model, colour in (("pcc", "tab:orange"), ("corrected", "tab:blue")):
            tr = d["runs"][path, model]
            t = tr.run.samples["t"][tr.on_path]
            tip = np.stack([np.interp(t, hist.t, hist.tip[:, k]) for k in range(3)], -1)
            err = _rms(np.linalg.norm(tip - tr.tip_targets[tr.on_path], axis=-1)) * 1e3
            ax.plot(tip[:, 0] * 1e3, tip[:, 1] * 1e3, color=colour, lw=1,
                    label=f"tip, {model} IK: {err:.2f} mm RMS")  # fmt: skip
        target = tr.tip_targets[tr.on_path]
        ax.plot(target[:, 0] * 1e3, target[:, 1] * 1e3, "k--", lw=0.8, label="target")
        ax.set(xlabel="x [mm]", ylabel="y [mm]", aspect="equal", title=f"{chain} chain")
        ax.legend(fontsize=8, loc="lower left")
    fig.suptitle(f"Closed-loop {path} on proprioception, the plant's true tip")
    file = out / f"track_{path}.png"
    fig.savefig(file, dpi=110)
    plt.close(fig)
    return file


def track_summary(result: DemoResult) -> str:
    """The lines ``origami-lab demo --task track-…`` prints."""
    m = result.metrics
    lines = [f"origami-lab demo --task {m['task']}: {m['path']['name']}, "
             f"{m['wall_time_s']:.1f} s"]  # fmt: skip
    for chain, c in m["chains"].items():
        for name, models in c["paths"].items():
            for model, e in models.items():
                lines.append(
                    f"  {chain:9s} {name} {model:9s} tracking RMSE {e['vs_truth']:.3f} mm vs "
                    f"truth, {e['vs_mocap']:.3f} mm vs motion capture"
                )
    verdict = "meets" if m["meets_goal"] else "misses"
    lines.append(
        f"amplified chain, corrected: {m['tracking_rmse_mm']['vs_truth']:.3f} mm vs truth "
        f"{verdict} the {m['goal_mm']:.1f} mm goal (Santoso et al. 2017: "
        f"{m['santoso_2017_mm']:.3f} mm)"
    )
    lines.append(f"report: {result.out}/ (" + ", ".join(p.name for p in result.files) + ")")
    return "\n".join(lines)
