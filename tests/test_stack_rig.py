"""Stacked modules on the rig (issue 14): the stacked plant, ``mock://?modules=N`` end to
end (geometry → plant → wire → driver → reconstruction), and the truth it declares."""

from __future__ import annotations

import numpy as np
import pytest

from origami_lab import kinematics as k
from origami_lab import rig
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.reconstruction import Estimator, reconstruct
from origami_lab.rig import wire
from origami_lab.rig.plant import (
    BodyParams,
    Plant,
    PlantParams,
    StackPlant,
    ThreadParams,
    stack_uneven_tip,
    tendon_resistance_range,
)

G = ManipulatorGeometry()
S2 = StackGeometry.uniform(2)


def _stack_params(stack, **body) -> PlantParams:
    return PlantParams(body=BodyParams(geometry=stack, **body))


def test_a_straight_stack_rests_with_its_tip_at_the_sum_of_the_rest_lengths():
    for n in (2, 3):
        stack = StackGeometry.uniform(n, plate_thickness=0.003)
        plant = StackPlant(_stack_params(stack))
        lengths, cfg, tip = plant.snapshot()
        np.testing.assert_array_equal(lengths, stack.rest_lengths)
        np.testing.assert_allclose(cfg.L, [G.rest_length] * n, atol=1e-15)
        np.testing.assert_allclose(cfg.theta, 0.0, atol=1e-15)
        np.testing.assert_allclose(tip, [0, 0, n * G.rest_length + (n - 1) * 0.003], atol=1e-15)
        assert plant.limit_list() == [-1] * (3 * n)  # every tendon at home


def test_module_two_at_rest_is_module_one_alone_plus_a_straight_segment():
    plant = StackPlant(_stack_params(S2))
    one = Plant()
    cfg1 = k.Config(0.138, 2.1, 0.5)
    cfgs = k.Config(np.array([cfg1.L, G.rest_length]), np.array([cfg1.phi, 0.0]),
                    np.array([cfg1.theta, 0.0]))  # fmt: skip
    lengths = k.stack_config_to_tendons(cfgs, S2)
    _, tip, rot = plant.tip_of(lengths[None])
    _, tip1, rot1 = one.tip_of(k.config_to_tendons(cfg1, G)[None])  # the single plant's
    np.testing.assert_allclose(tip[0], tip1[0] + rot1.apply([0, 0, G.rest_length])[0], atol=1e-12)
    np.testing.assert_allclose(rot.as_matrix(), rot1.as_matrix(), atol=1e-12)


def test_an_even_stack_is_the_pcc_stack_and_its_tops_are_the_frames():
    plant = StackPlant(_stack_params(StackGeometry.uniform(3, plate_thickness=0.002),
                                     stiffness_spread=0.0))  # fmt: skip
    cfgs = k.Config(np.array([[0.14, 0.13, 0.15]]), np.array([[0.3, 2.5, -1.9]]),
                    np.array([[0.4, 0.25, 0.5]]))  # fmt: skip
    lengths = k.stack_config_to_tendons(cfgs, plant.stack)
    got, tip, _ = plant.tip_of(lengths)
    np.testing.assert_allclose(got.L, cfgs.L, atol=1e-12)
    np.testing.assert_allclose(tip, k.stack_tip_position(cfgs, plant.stack, arc=True), atol=1e-12)
    tops = plant.module_tops(lengths)
    frames = k.stack_frames(cfgs, plant.stack, arc=True)
    np.testing.assert_allclose(tops, frames[:, 1:, :3, 3], atol=1e-12)
    with pytest.raises(ValueError, match="last axis of 2"):
        stack_uneven_tip(cfgs, plant.params.body.module_link_weights[:2])


def test_a_one_module_stack_plant_steps_exactly_as_the_plant():
    a = Plant(seed=4)
    b = StackPlant(_stack_params(StackGeometry((G,))), seed=4)
    rng = np.random.default_rng(0)
    for _ in range(300):
        duty = rng.uniform(-1, 1, 3) * (rng.random() < 0.7)
        dt = float(rng.uniform(1e-3, 0.05))
        a.step(dt, duty)
        b.step(dt, duty)
        assert a.lengths.tolist() == b.lengths.tolist()
        assert a.limit_list() == b.limit_list()
        assert a.time_to_limits() == b.time_to_limits()
    np.testing.assert_array_equal(a.counts(), b.counts())
    ta, tb = a.truth(), b.truth()
    np.testing.assert_array_equal(ta.lengths, tb.lengths)
    np.testing.assert_allclose(tb.tip, ta.tip, atol=1e-15)
    np.testing.assert_allclose(tb.config.L[:, 0], ta.config.L, atol=1e-15)


def test_each_tendon_stops_at_its_own_home_and_stroke():
    plant = StackPlant(_stack_params(S2))
    plant.step(2.0, [1.0, 0, 0, 1.0, 0, 0])  # far past a full stroke
    lengths = plant.lengths
    np.testing.assert_allclose(lengths[[0, 3]], S2.min_tendon_lengths[[0, 3]], atol=1e-15)
    np.testing.assert_allclose(lengths[[1, 2, 4, 5]], S2.rest_lengths[[1, 2, 4, 5]])
    assert plant.limit_list() == [1, -1, -1, 1, -1, -1]
    assert plant.speed[0] == 0.0 and plant.speed[3] == 0.0  # stalled on the stop
    plant.step(2.0, [-1.0, 0, 0, -1.0, 0, 0])
    np.testing.assert_allclose(plant.lengths, S2.rest_lengths)


def test_a_plant_refuses_a_stack_and_a_stack_plant_a_module():
    with pytest.raises(ValueError, match=r"2 stacked module.s. needs a StackPlant"):
        Plant(_stack_params(S2))
    with pytest.raises(ValueError, match=r"StackPlant needs .* StackGeometry, got ManipulatorG"):
        StackPlant(PlantParams())


def test_the_stacks_threads_read_on_the_papers_chain_without_saturating():
    lo, hi = tendon_resistance_range(_stack_params(S2).body, ThreadParams())
    assert lo == pytest.approx(9.03, abs=0.01) and hi == pytest.approx(16.08, abs=0.01)
    assert tendon_resistance_range(BodyParams(), ThreadParams())[1] == pytest.approx(10.5)
    plant = StackPlant(_stack_params(StackGeometry.uniform(3)), seed=1)
    adc = plant.params.sensor.chain.adc
    for duty in (np.zeros(9), np.ones(9)):
        plant.step(2.0, duty)
        counts = plant.counts()
        assert np.all((counts > 0.05 * 2**adc.bits) & (counts < 0.95 * 2**adc.bits)), counts


@pytest.mark.parametrize(
    "url, message",
    [
        ("mock://?modules=4", r"modules must be a whole number of modules in \[1, 3\], got 4"),
        ("mock://?modules=0", r"modules must be .* got 0"),
        ("mock://?modules=3&tendons=4", "3 modules of 4 tendons need 12 channels, more than the 9"),
        ("mock://?modules=2&chain=amplified", "chain=amplified is designed for one module"),
    ],
)
def test_mock_says_which_stack_it_cannot_be(url, message):
    with pytest.raises(rig.RigError, match=message):
        rig.open_rig(url)


def test_three_modules_declare_nine_channels_and_a_truth_per_module():
    with rig.open_rig("mock://?modules=3&seed=2&speed=max") as r:
        assert r.hello["n_channels"] == 9 and r.sample_dtype == wire.sample_dtype(9)
        assert r.truth_source.geometry == StackGeometry.uniform(3)
        r.start_stream(50)
        r.set_motors(np.eye(9)[7] * 0.8)  # module 3's second tendon
        s = r.read_for(0.5)
        now = r.truth()
        assert now.config.L.shape == (3,) and now.tip.shape == (3,)
        at = r.truth(s["t"])
        assert at.config.theta.shape == (len(s), 3)
    # Only module 3 bent: its own tendon moved, and nothing below it.
    assert now.config.theta[2] > 0.2 and np.all(now.config.theta[:2] < 1e-12)


def _drive(r, duties, seconds):
    r.set_motors(duties)
    return r.read_for(seconds)


def _bend_each_module(r):
    """Rest, each tendon pulled and let go, then the two modules bent two ways at once."""
    parts = [r.read_for(0.5)]
    for i in range(6):
        duties = np.zeros(6)
        duties[i] = 0.8
        parts += [_drive(r, duties, 0.6), _drive(r, -duties, 0.6)]
    parts += [_drive(r, [0.8, 0, 0, 0, 0.8, 0], 0.5), _drive(r, np.zeros(6), 0.4)]
    return np.concatenate(parts)


TIP_TOLERANCE_MEDIAN = 3e-3
"""[m] Median tip error of the two-module reconstruction against the truth (measured
1.9 mm with seed 3: the paper's chain quantizes a tendon to ~2 mm per count, and the
plant's uneven units put the true tip a few mm off the PCC stack)."""


def test_mock_two_modules_end_to_end_bends_each_module_and_reconstructs_its_tip():
    with rig.open_rig("mock://?modules=2&seed=3&speed=max") as r:
        assert r.hello["n_channels"] == 6 and r.n_channels == 6
        assert r.truth_source.geometry == S2
        r.start_stream(50)
        s = _bend_each_module(r)
        truth = r.truth(s["t"])
        # calibrate each thread against the truth, then reconstruct, base up
        maps = TendonMaps.fit(r.chain.ohms(s["counts"]), truth.lengths, degree=2)
        est = Estimator(r.chain, maps, S2, fs_hz=50, cutoff_hz=2.0)
        traj = reconstruct(s, est, zero_phase=True)
    assert s["counts"].shape == (len(s), 6) and truth.lengths.shape == (len(s), 6)
    # every motor moved its own tendon through its module's travel
    assert np.all(truth.lengths.min(axis=0) < S2.rest_lengths - 20e-3)
    # the truth's configurations are the routing's, both ways
    np.testing.assert_allclose(
        k.stack_config_to_tendons(truth.config, S2), truth.lengths, atol=1e-12
    )
    # each module bent in turn, the upper one by its own tendons too
    assert np.all(truth.config.theta.max(axis=0) > 0.4)
    assert traj.config.L.shape == (len(s), 2) and traj.tip.shape == (len(s), 3)
    err = np.linalg.norm(traj.tip - truth.tip, axis=-1)
    assert np.median(err) < TIP_TOLERANCE_MEDIAN, np.median(err)
    # the estimate's own round trip: lengths → configurations → lengths
    np.testing.assert_allclose(k.stack_config_to_tendons(traj.config, S2), traj.lengths, atol=1e-12)
    # bend per module within 2° (median) of the truth
    bend = np.abs(traj.config.theta - truth.config.theta)
    assert np.all(np.median(bend, axis=0) < np.radians(2.0)), np.degrees(np.median(bend, 0))


def test_the_video_tracker_follows_a_stacks_tendon_up_to_its_own_module():
    from origami_lab.rig.trackers import VideoTracker

    with rig.open_rig("mock://?modules=2&seed=5&speed=max") as r:
        r.start_stream(50)
        _drive(r, [0.8, 0, 0, 0, 0.8, 0], 0.5)
        _, low = VideoTracker(seed=1).observe(r.truth_source, 1)
        _, high = VideoTracker(seed=1).observe(r.truth_source, 5)
        now = r.truth()
    assert len(low) == G.n_links + 1 and len(high) == S2.n_links + 1  # ring by ring
    top = high[f"marker {S2.n_links + 1}"]
    cfgs = now.config
    paths = k.stack_tendon_paths(k.Config(*(np.asarray(x)[None] for x in cfgs)), S2)[0]
    end = paths[-1, 4]  # tendon 5 at the stack's top, in the image plane (u along 270°)
    beta = S2.tendon_angles[4]
    u = end[0] * np.cos(beta) + end[1] * np.sin(beta)
    assert top["x"][-1] == pytest.approx(u, abs=2e-3) and top["y"][-1] == pytest.approx(
        end[2], abs=2e-3
    )
