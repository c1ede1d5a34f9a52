"""Tip paths (schedules), their tendon schedules by IK, and the tip-space closed loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from origami_lab import experiments, kinematics, schedules
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.reconstruction import Estimator
from origami_lab.rig.plant import BodyParams, uneven_tip

G = ManipulatorGeometry()


def _proper(path):
    t = np.linspace(path.lead_in, path.duration, 801)
    return t, path.targets(t)


def test_circle_is_a_circle_at_the_papers_frequency_led_in_from_rest():
    p = schedules.circle(cycles=2)
    assert p.duration == pytest.approx(schedules.LEAD_IN + 32.0)
    t, tip = _proper(p)
    c = schedules.path_centre(G)
    assert c[2] == pytest.approx(G.rest_length - G.stroke / 2)
    np.testing.assert_allclose(np.hypot(tip[:, 0] - c[0], tip[:, 1] - c[1]), 0.010, atol=1e-6)
    np.testing.assert_allclose(tip[:, 2], c[2])
    np.testing.assert_allclose(p.targets(t + 16.0)[t + 16 <= p.duration],
                               tip[t + 16 <= p.duration], atol=1e-6)  # fmt: skip
    # Counter-clockwise from +x, a quarter turn in 4 s.
    np.testing.assert_allclose(
        p.targets(p.lead_in + 4.0), c + np.array([0.0, 0.010, 0.0]), atol=1e-6
    )
    # The lead-in starts at rest and goes down the axis first.
    np.testing.assert_allclose(p.targets(0.0), [0, 0, G.rest_length])
    np.testing.assert_allclose(p.targets(p.lead_in / 2), [0, 0, c[2]], atol=1e-12)
    np.testing.assert_allclose(p.targets(p.lead_in), c + np.array([0.010, 0, 0]), atol=1e-12)


def test_square_runs_its_sides_at_constant_speed():
    p = schedules.square(side=0.02)
    t, tip = _proper(p)
    c = schedules.path_centre(G)
    off = tip[:, :2] - c[:2]
    assert np.max(np.abs(off)) == pytest.approx(0.010)
    on_a_side = np.isclose(np.max(np.abs(off), axis=1), 0.010, atol=1e-9)
    assert on_a_side.all()
    speed = np.linalg.norm(np.diff(tip, axis=0), axis=1) / np.diff(t)
    np.testing.assert_allclose(speed, 0.08 / 16.0, rtol=1e-6)  # perimeter / period


def test_figure_eight_crosses_its_centre_twice_a_cycle():
    p = schedules.figure_eight(radius=0.01)
    _, tip = _proper(p)
    off = tip[:, :2] - schedules.path_centre(G)[:2]
    assert np.max(np.abs(off[:, 0])) == pytest.approx(0.010, abs=1e-6)
    assert np.max(np.abs(off[:, 1])) == pytest.approx(0.005, abs=1e-6)
    np.testing.assert_allclose(p.targets(p.lead_in + 8.0), schedules.path_centre(G), atol=1e-9)


def test_polyline_goes_through_its_points_at_its_speed():
    pts = np.array([[0, 0, 0.13], [0.01, 0, 0.13], [0.01, 0.008, 0.125]])
    p = schedules.polyline(pts, speed=0.002, lead_in=2.0)
    first = np.linalg.norm(pts[1] - pts[0]) / 0.002
    np.testing.assert_allclose(p.targets(2.0 + first), pts[1], atol=1e-12)
    np.testing.assert_allclose(p.targets(p.duration), pts[2], atol=1e-12)
    assert p.duration == pytest.approx(
        2.0 + np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)) / 0.002
    )
    assert p.to_dict()["lead_in_s"] == 2.0


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (
            lambda: schedules.circle(radius=0.05),
            r"out of reach\. Out of reach: the arc there needs",
        ),
        (lambda: schedules.circle(centre=[0, 0, 0.15]), "above its rest length 152.12 mm"),
        (lambda: schedules.circle(radius=0), "radius must be positive"),
        (lambda: schedules.square(frequency=0), "frequency must be positive"),
        (lambda: schedules.circle(centre=[0, 0]), "centre must be a finite point"),
        (lambda: schedules.polyline([[0, 0, 0.13]]), r"points must be \(K ≥ 2, 3\)"),
        (lambda: schedules.polyline([[0, 0, 0.13]] * 2), "points 1 and 2 are the same"),
        (lambda: schedules.circle().sample(0), "rate_hz must be positive"),
        (lambda: schedules.circle(frequency=np.inf), "frequency must be finite, got inf Hz"),
        (lambda: schedules.cyclic(frequency=np.inf), "frequency must be finite, got inf Hz"),
        (lambda: schedules.circle(cycles=np.nan), "cycles must be positive, got nan"),
    ],
)
def test_tip_paths_refuse_what_cannot_be_run(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_tendon_schedule_puts_the_model_tip_on_the_path():
    p = schedules.circle()
    s = schedules.tendon_schedule(p, G)
    t = np.linspace(0, p.duration, 333)
    tip = kinematics.tip_position(kinematics.tendons_to_config(s.targets(t), G), G.n_links)
    np.testing.assert_allclose(tip, p.targets(t), atol=2e-6)  # between knots: a chord
    assert np.all(s.targets(t) <= G.rest_length + 1e-12)
    assert np.all(s.targets(t) >= G.min_tendon_length)
    # Velocities are the profile's slopes (the feed-forward).
    mid = 0.5 * (s.times[100] + s.times[101])
    slope = (s.targets(s.times[101]) - s.targets(s.times[100])) / (s.times[101] - s.times[100])
    np.testing.assert_allclose(s.velocities(mid), slope, rtol=1e-9)
    assert np.all(s.velocities(-1.0) == 0) and np.all(s.velocities(p.duration + 1) == 0)


def test_tendon_schedule_of_a_stack_reaches_the_path_within_the_travel():
    stack = StackGeometry.uniform(2)
    p = schedules.circle(geometry=stack, lead_in=2.0)
    s = schedules.tendon_schedule(p, stack, rate_hz=5.0)
    assert s.pulls.shape[1] == 6
    lengths = s.rest_length - s.pulls
    cfgs = kinematics.stack_tendons_to_configs(lengths, stack)
    np.testing.assert_allclose(kinematics.stack_tip_position(cfgs, stack), p.targets(s.times),
                               atol=1e-8)  # fmt: skip
    assert np.all(lengths <= stack.rest_lengths + 1e-9)
    assert np.all(lengths >= stack.min_tendon_lengths - 1e-9)
    # The redundant stack moves smoothly: each point starts from the previous one, so a
    # tendon moves about as far as the tip (0.8 mm a step at 5 Hz), with no jumps.
    on = s.times >= p.lead_in
    assert np.max(np.abs(np.diff(lengths[on], axis=0))) < 1.5e-3
    with pytest.raises(ValueError, match="TipCorrection is for one module"):
        schedules.tendon_schedule(p, stack, correction=kinematics.TipCorrection())


def test_tip_correction_learns_the_uneven_units_and_inverts_them():
    """Independent of the correction's form: the plant's own uneven-unit body."""
    body = BodyParams()
    cfg, _ = kinematics.sample_workspace(G, 3000, rng=2)
    true, _ = uneven_tip(cfg, body.link_weights)
    corr = kinematics.TipCorrection.fit(cfg, true)
    assert corr.rms < 5e-6  # a few µm, of a 1.5 mm departure
    target = schedules.circle().points[80:]
    cfg_c = corr.tip_to_config(target)
    reached, _ = uneven_tip(cfg_c, body.link_weights)
    plain, _ = uneven_tip(kinematics.tip_to_config(target, G.n_links), body.link_weights)
    assert np.max(np.linalg.norm(reached - target, axis=-1)) < 1e-5
    assert np.sqrt(np.mean(np.sum((plain - target) ** 2, -1))) > 0.4e-3  # PCC alone: 0.6 mm
    wild = kinematics.TipCorrection(axial=(0.3,))  # a tube 30 % taller than PCC's
    with pytest.raises(
        ValueError,
        match=r"with the correction, the tip target at t = 0.88 s "
        r"needs tendon lengths 110.85, 110.85, 110.85 mm, outside the travel",
    ):
        schedules.tendon_schedule(schedules.circle(), G, correction=wild)
    # A correction that moves the rest point a hair past the rest length is clipped.
    nudge = kinematics.TipCorrection(axial=(-1e-4,))
    s = schedules.tendon_schedule(schedules.circle(), G, correction=nudge)
    assert s.pulls.min() == 0.0 and np.all(s.targets(s.times) <= G.rest_length)
    zero = kinematics.TipCorrection()
    np.testing.assert_allclose(zero.tip_to_config(target).L, kinematics.tip_to_config(target, 5).L)
    with pytest.raises(ValueError, match="too few"):
        kinematics.TipCorrection.fit(kinematics.Config(*(x[:3] for x in cfg)), true[:3])


def test_controller_feedforward_and_play():
    c = experiments.TendonController(kp=40.0, deadband=0.08, tolerance=0.1e-3, feedforward=0.0628)
    # On target, the feed-forward alone runs the motor at the target's speed: shortening
    # by 3 mm/s pulls with deadband + 3/62.8 of the rest of the range.
    duty = c([0.14] * 3, [0.14] * 3, [-0.003, 0.003, 0.0])
    assert duty[0] == pytest.approx(0.08 + 0.003 / 0.0628 * 0.92)
    assert duty[1] == pytest.approx(-duty[0]) and duty[2] == 0.0
    # Without speeds it is the plain controller.
    plain = experiments.TendonController(kp=40.0, deadband=0.08, tolerance=0.1e-3)
    assert np.array_equal(c([0.15, 0.13, 0.14], [0.14] * 3), plain([0.15, 0.13, 0.14], [0.14] * 3))
    # Play: a lengthening tendon reads short by half the band, so it is taken as longer.
    p = experiments.TendonController(tolerance=0.0, deadband=0.0, play=0.4e-3)
    assert p([0.14], [0.14], [0.001])[0] == pytest.approx(40 * 0.2e-3)
    with pytest.raises(ValueError, match="feedforward must be a positive tendon speed"):
        experiments.TendonController(feedforward=0.0)
    with pytest.raises(ValueError, match="play must be ≥ 0"):
        experiments.TendonController(play=-1.0)


def test_estimate_delay_is_the_streaming_filters():
    from origami_lab.bridge import paper_chain
    from origami_lab.calibration import TendonMaps, fit_length_map

    r = np.linspace(9.5, 10.5, 20)
    line = fit_length_map(r, 0.1 + 0.01 * (r - 9.5), degree=1)
    est = Estimator(paper_chain(), TendonMaps((line,) * 3), G, fs_hz=50.0, cutoff_hz=2.0)
    delay = experiments.estimate_delay(est)
    assert delay == pytest.approx(2 * np.sqrt(2) / (2 * np.pi * 2.0), rel=0.02)  # 2·√2/ω_c
    # A ramp through the live filter comes out late by that much.
    t = np.arange(0, 20, 1 / 50)
    y = est.streaming_filter().process(np.stack([t] * 3, -1))[:, 0]
    assert t[-1] - y[-1] == pytest.approx(delay, rel=1e-3)
    assert experiments.estimate_delay(Estimator(paper_chain(), est.maps, G, cutoff_hz=None)) == 0


@pytest.mark.parametrize(
    "other", [dataclasses.replace(G, rest_length=0.12), StackGeometry.uniform(2)]
)
def test_a_path_made_for_another_geometry_says_so(other):
    """A student's slip: geometry= given to the schedule but not to the path."""
    with pytest.raises(ValueError, match=r"this geometry's is at .* make the path for the same"):
        schedules.tendon_schedule(schedules.circle(), other, rate_hz=2.0)
    schedules.tendon_schedule(schedules.circle(geometry=other), other, rate_hz=2.0)


def test_a_path_out_of_reach_of_its_own_geometry_gets_no_such_hint():
    with pytest.raises(ValueError, match="out of reach") as e:
        schedules.tendon_schedule(schedules.circle(radius=0.05), G)
    assert "same geometry" not in str(e.value)
