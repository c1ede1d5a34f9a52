"""The paper's experiments on the mock rig: sweeps, video calibration, the closed loop."""

from __future__ import annotations

import numpy as np
import pytest

from origami_lab import bridge, experiments, mocap, rig, schedules
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.reconstruction import Estimator
from origami_lab.rig.plant import VideoParams, VideoTracker

G = ManipulatorGeometry()
CHAIN = bridge.paper_chain()


def test_controller_pulls_a_tendon_that_is_too_long():
    c = experiments.TendonController(kp=40.0, deadband=0.08, tolerance=0.5e-3)
    duty = c([0.150, 0.140, 0.1401], [0.140, 0.150, 0.140])
    assert duty[0] == pytest.approx(min(40 * 0.010 + 0.08, 1.0))  # pull in
    assert duty[1] == pytest.approx(-(40 * 0.010 + 0.08))  # let out
    assert duty[2] == 0.0  # within tolerance
    assert np.all(np.abs(c([0.2] * 3, [0.1] * 3)) <= 1.0)
    with pytest.raises(ValueError, match="kp must be positive"):
        experiments.TendonController(kp=0)
    with pytest.raises(ValueError, match="max_duty"):
        experiments.TendonController(max_duty=1.5)


def test_tracked_lengths_sum_the_segments():
    t = np.arange(4.0)
    tracks = {f"m{k}": {"t": t, "x": np.zeros(4), "y": k * (0.03 + 0.001 * t)} for k in range(6)}
    t_out, length = experiments.tracked_lengths(tracks)
    np.testing.assert_array_equal(t_out, t)
    np.testing.assert_allclose(length, 5 * (0.03 + 0.001 * t))
    with pytest.raises(ValueError, match="at least 2 marker tracks"):
        experiments.tracked_lengths({"m0": tracks["m0"]})
    renamed = dict(tracks, m3={"time": t, "x": np.zeros(4), "y": 3 * (0.03 + 0.001 * t)})
    with pytest.raises(ValueError, match=r"track 'm3' has no t column \(its columns: time, x, y\)"):
        experiments.tracked_lengths(renamed)
    shorter = dict(tracks, m2={c: v[:3] for c, v in tracks["m2"].items()})
    with pytest.raises(ValueError, match="'m0' and 'm2' are not on the same frames"):
        experiments.tracked_lengths(shorter)


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    """Sweep each tendon on the mock with the video tracker watching; fit the maps."""
    folder = tmp_path_factory.mktemp("video")
    with rig.open_rig("mock://?seed=4&speed=max") as r:
        sweeps, refs = [], []
        for i in (1, 2, 3):
            # a stroke takes seconds, far longer than a command's hold: the sweep renews it
            sweeps.append(experiments.sweep_tendon(r, i, cycles=1, progress=False))
            t_v, tracks = VideoTracker(seed=i).observe(r.serial.plant, i, r.serial.boot_time)
            path = folder / f"tendon{i}.txt"
            mocap.write_tracker(path, tracks, t_v)  # through a Tracker file, as on a real rig
            refs.append(experiments.tracked_lengths(mocap.read_tracker(path)))
        truth = r.serial.plant.truth()
        boot = r.serial.boot_time
    return sweeps, refs, truth, boot


def test_a_sweep_moves_one_tendon_through_the_working_range(calibrated):
    sweeps, _, truth, boot = calibrated
    for i, s in enumerate(sweeps):
        t = s["t"] + boot
        lengths = np.stack([np.interp(t, truth.t, truth.lengths[:, k]) for k in range(3)], -1)
        moved = np.ptp(lengths, axis=0)
        assert moved[i] > 0.9 * G.stroke  # limit to limit
        assert np.all(np.delete(moved, i) < 0.1e-3)  # the others stay home


def test_video_calibration_fits_the_papers_cubic(calibrated):
    sweeps, refs, truth, boot = calibrated
    maps = experiments.fit_tendon_maps(sweeps, refs, CHAIN)
    assert min(maps.r2) > 0.97
    assert max(maps.rmse) < 1.25e-3  # the paper's figure, at the simulated noise
    assert all(m.degree == 3 and m.is_monotonic() for m in maps.maps)
    # Scored against the plant's true lengths, not the video the maps were fitted to: a
    # clock or scale error shared by the sweep and the reference would show here.
    for i, s in enumerate(sweeps):
        estimate = maps.maps[i](CHAIN.ohms(s["counts"][:, i]))
        true = np.interp(s["t"] + boot, truth.t, truth.lengths[:, i])
        assert np.sqrt(np.mean((estimate - true) ** 2)) < 1.5e-3


def test_calibration_finds_a_video_clock_offset(calibrated):
    sweeps, refs, _, _ = calibrated
    t_ref, l_ref = refs[1]
    fit = {"chain": CHAIN, "degree": 1}  # a line: a late reference makes a cubic non-monotonic
    aligned = experiments.fit_tendon_map(sweeps[1], 2, t_ref, l_ref, **fit)
    late = experiments.fit_tendon_map(sweeps[1], 2, t_ref + 0.4, l_ref, **fit)
    found = experiments.fit_tendon_map(sweeps[1], 2, t_ref + 0.4, l_ref, max_lag=1.0, **fit)
    assert late.rmse > 2 * aligned.rmse  # a 0.4 s offset spoils the fit …
    assert found.rmse < 1.1 * aligned.rmse  # … unless it is found


def test_video_params_offset_shifts_the_clock():
    with rig.open_rig("mock://?seed=2&speed=max") as r:
        r.start_stream(50)
        r.read_for(0.5)
        t0, _ = VideoTracker(seed=0).observe(r.serial.plant, 1, r.serial.boot_time)
        t1, _ = VideoTracker(VideoParams(time_offset=0.25), 0).observe(
            r.serial.plant, 1, r.serial.boot_time
        )
    np.testing.assert_allclose(t1 - t0, 0.25)


def test_closed_loop_follows_the_cyclic_protocol(calibrated):
    sweeps, refs, _, _ = calibrated
    maps = experiments.fit_tendon_maps(sweeps, refs, CHAIN)
    est = Estimator(CHAIN, maps, G, fs_hz=50.0)
    sched = schedules.cyclic(cycles=1)
    fractions = []
    with rig.open_rig("mock://?seed=5&speed=max") as r:
        run = experiments.follow(r, sched, est, progress=fractions.append)
        truth, boot = r.serial.plant.truth(), r.serial.boot_time
    t = run.samples["t"] + boot
    lengths = np.stack([np.interp(t, truth.t, truth.lengths[:, k]) for k in range(3)], -1)
    after_ramp = run.samples["t"] - run.t0 > 4.0
    err = lengths[after_ramp] - run.targets[after_ramp]
    assert np.sqrt(np.mean(err**2)) < 1.5e-3  # the tube follows the targets …
    assert np.ptp(lengths[:, 0]) > 0.8 * 0.012  # … through the whole cycle
    assert fractions[-1] == 1.0 and np.all(np.diff(fractions) >= 0)
    assert np.all(truth.lengths[-1] <= G.rest_length)


def test_sweep_rejects_bad_arguments():
    with rig.open_rig("mock://?seed=2&speed=max") as r:
        with pytest.raises(ValueError, match="tendon must be 1, 2 or 3"):
            experiments.sweep_tendon(r, 0)
        with pytest.raises(ValueError, match="duty must be in"):
            experiments.sweep_tendon(r, 1, duty=0)


def test_calibrate_on_mock_with_and_without_tracker_files(tmp_path):
    fits = []
    for folder in (None, tmp_path):
        with rig.open_rig("mock://?seed=6&speed=max") as r:
            maps, _, _ = experiments.calibrate_on_mock(
                r, CHAIN, folder=folder, cycles=1, progress=False
            )
        fits.append(maps)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"video_tendon{i}.txt" for i in (1, 2, 3)]
    # The files carry 9 significant digits: the same fit either way.
    for a, b in zip(fits[0].maps, fits[1].maps, strict=True):
        np.testing.assert_allclose(a.coef, b.coef, rtol=1e-5)


def test_long_runs_show_a_progress_bar_unless_told_not_to(capsys):
    with rig.open_rig("mock://?seed=2&speed=max") as r:
        experiments.sweep_tendon(r, 2, cycles=1)
        err = capsys.readouterr().err
        assert "sweep tendon 2" in err and "100%" in err
        experiments.sweep_tendon(r, 2, cycles=1, progress=False)
        assert capsys.readouterr().err == ""
        with pytest.raises(TypeError, match="progress must be True, False or a callable"):
            experiments.sweep_tendon(r, 2, progress="yes")


def test_calibration_draws_one_bar_over_the_three_sweeps(capsys):
    with rig.open_rig("mock://?seed=6&speed=max") as r:
        experiments.calibrate_on_mock(r, CHAIN, cycles=1)
    err = capsys.readouterr().err
    assert "calibration" in err and "100%" in err and "sweep tendon" not in err


def test_a_run_that_raises_stops_the_motors_at_once():
    from origami_lab.widgets import mock_calibration

    est = Estimator(CHAIN, mock_calibration(), G, fs_hz=50.0)

    def fails(fraction):
        if fraction > 0.1:
            raise KeyboardInterrupt  # the student's Stop button

    with rig.open_rig("mock://?seed=5&speed=max") as r:
        with pytest.raises(KeyboardInterrupt):
            experiments.follow(r, schedules.cyclic(cycles=1), est, progress=fails)
        s = r.read_for(0.1)
    assert not s["motors"][2:].any()  # stopped in `finally`, not by the hold's lapse
    assert r.stats["lapsed_commands"] == 0
