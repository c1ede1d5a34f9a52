"""The physics twin: closed forms for each stage, and the mocap tracker's take."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import kinematics, mocap, thread
from origami_lab.rig.plant import (
    BodyParams,
    MocapParams,
    MocapTracker,
    MotorParams,
    Plant,
    PlantParams,
    SensorParams,
    ThreadParams,
    uneven_tip,
)


def _plant(seed=0, **parts) -> Plant:
    return Plant(dataclasses.replace(PlantParams(), **parts), seed=seed)


def test_motor_first_order_response_closed_form():
    m = MotorParams()
    p = _plant(thread=ThreadParams(hysteresis=0.0))
    p.step(m.time_constant, [1.0, 0.0, 0.0])
    assert p.speed[0] == pytest.approx(m.no_load_speed * (1 - np.exp(-1)))
    # ∫ω dt = ω_max (T − τ(1 − e^{−T/τ})), wound on the pulley
    angle = m.no_load_speed * m.time_constant * np.exp(-1)
    assert p.l_max - p.lengths[0] == pytest.approx(m.pulley_radius * angle)
    assert p.lengths[1] == p.lengths[2] == p.l_max


@settings(max_examples=30, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1), st.integers(2, 50))
def test_step_size_does_not_matter(u1, u2, u3, n):
    a, b = _plant(), _plant()
    a.step(0.6, [1.0, 1.0, 1.0])  # start somewhere inside the travel
    b.step(0.6, [1.0, 1.0, 1.0])
    a.step(0.05, [u1, u2, u3])
    for _ in range(n):
        b.step(0.05 / n, [u1, u2, u3])
    np.testing.assert_allclose(a.lengths, b.lengths, atol=1e-12)
    np.testing.assert_allclose(a.speed, b.speed, atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.lists(st.floats(-1, 1), min_size=3, max_size=3),
    st.floats(0.0, 2.0),
)
def test_time_to_limits_bounds_when_a_new_switch_closes(start, duty, t_start):
    """Over the time it returns, no tendon closes a switch it was not on (checked finely)."""
    p = _plant(thread=ThreadParams(hysteresis=0.0))
    p.step(t_start, start)  # somewhere in the travel, the motors at some speed
    before = p.limit_list()
    t = p.time_to_limits(duty=duty)
    span = min(t, 5.0) * (1 - 1e-9)  # (at t itself a switch may close: it is then looked at)
    for _ in range(200):
        p.step(span / 200, duty)
        now = p.limit_list()
        assert all(a == b or b == 0 for a, b in zip(before, now, strict=True)), (before, now)
    if t == np.inf:  # nothing can reach a switch: not even long after
        p.step(10.0, duty)
        assert all(a == b or b == 0 for a, b in zip(before, p.limit_list(), strict=True))


def test_a_coasting_tendon_is_not_looked_after():
    """A motor in its deadband whose speed has nearly died out can never reach a switch:
    the firmware model may take long steps (one per sample or read, not one per 2 ms)."""
    p = _plant(thread=ThreadParams(hysteresis=0.0))
    p.step(0.5, [1.0, 0.0, 0.0])  # tendon 1 pulled in from home, the others home
    p.step(1.0, [0.0, 0.0, 0.0])  # coasting for 33 time constants: ω ~ 1e-14 of its top
    assert p.speed[0] != 0
    assert p.time_to_limits(duty=[0.0, 0.0, 0.0]) == np.inf
    assert p.time_to_limits(duty=[0.3, 0.0, 0.0]) < 1.0  # driven again: looked after


def test_deadband_and_speed_limit():
    m = MotorParams()
    assert np.all(m.target_speed(np.array([0.05, -0.05, 0.0])) == 0)
    assert m.target_speed(np.array([1.0, -1.0, 3.0])) == pytest.approx(
        [m.no_load_speed, -m.no_load_speed, m.no_load_speed]
    )


def test_hard_stops_and_limit_switches():
    p = _plant()
    assert list(p.limits()) == [-1, -1, -1]  # all home at rest
    p.step(0.3, [-1.0, 0.0, 0.0])
    assert p.lengths[0] == p.l_max  # cannot let out past home
    p.step(3.0, [1.0, 0.5, 0.0])
    assert p.lengths[0] == p.l_min and p.lengths[1] == p.l_min
    assert list(p.limits()) == [1, 1, -1]
    assert p.speed[0] == 0  # stalled at the stop


def test_exactly_pcc_body_matches_the_arc():
    p = _plant(body=BodyParams(stiffness_spread=0.0))
    p.step(0.4, [1.0, 0.3, 0.0])
    tr = p.truth()
    np.testing.assert_allclose(tr.tip, kinematics.arc_tip_position(tr.config), atol=1e-12)
    # the tip plate's normal is the arc's end tangent
    _, phi, th = tr.config
    tangent = np.stack([np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)], -1)
    np.testing.assert_allclose(tr.tip_rotation.apply([0, 0, 1]), tangent, atol=1e-12)


def test_uneven_units_depart_from_pcc_but_keep_eq3():
    p = _plant()  # default spread
    p.step(0.5, [1.0, 0.0, 0.0])
    tr = p.truth()
    g = p.params.body.geometry
    np.testing.assert_allclose(kinematics.config_to_tendons(tr.config, g.d), tr.lengths, atol=1e-12)
    err = np.linalg.norm(tr.tip - kinematics.arc_tip_position(tr.config), axis=-1)
    assert err[0] == pytest.approx(0, abs=1e-12)  # straight: no difference
    assert 0.5e-3 < err[-1] < 10e-3  # bent: millimetres off the PCC prediction


def test_uneven_tip_with_one_unit_is_the_arc():
    cfg = kinematics.Config(np.array([0.15, 0.16]), np.array([0.3, -2.0]), np.array([0.0, 0.7]))
    tip, _ = uneven_tip(cfg, [1.0])
    np.testing.assert_allclose(tip, kinematics.arc_tip_position(cfg), atol=1e-14)


def test_thread_reads_the_papers_ranges_at_rest_and_has_play():
    p = _plant()
    tendons = p.tendons
    rest = [t.resistance(p.l_max) for t in tendons]
    np.testing.assert_allclose(p.resistance(), rest)
    np.testing.assert_allclose(p.resistance(), [r[1] for r in thread.PAPER_TENDON_RANGES])
    h = p.params.thread.hysteresis
    p.step(0.3, [1.0, 0.0, 0.0])  # pull in, stop, then let out by less than the play
    p.step(0.3, [0.0, 0.0, 0.0])
    r_in = p.resistance()[0]
    l_in = p.lengths[0]
    target = l_in + 0.5 * h
    while p.lengths[0] < target:
        p.step(0.001, [-0.2, 0, 0])
    assert p.resistance()[0] == r_in  # inside the band: no change
    assert p.lengths[0] - l_in < h
    while p.lengths[0] < l_in + 2 * h:
        p.step(0.001, [-0.2, 0, 0])
    expected = tendons[0].ohm_per_m * (p.lengths[0] - h / 2) + tendons[0].lead_ohm
    assert p.resistance()[0] == pytest.approx(expected)  # lags the length by half the band


def test_thermal_drift_is_seeded_and_optional():
    still = _plant(seed=1)
    still.step(10.0, [0, 0, 0])
    assert np.all(still.resistance() == _plant().resistance())
    drift = ThreadParams(drift_k_per_sqrt_s=0.05)
    a, b = _plant(seed=1, thread=drift), _plant(seed=1, thread=drift)
    for p in (a, b):
        for _ in range(100):
            p.step(0.1, [0, 0, 0])
    assert np.all(a.resistance() == b.resistance())
    assert np.all(a.resistance() != still.resistance())


def test_counts_are_the_bridge_chain_of_the_resistance():
    quiet = _plant(sensor=SensorParams(noise_v=0.0))
    chain = quiet.params.sensor.chain
    for duty in ([1.0, 0.0, -1.0], [-0.5, 0.7, 0.2], [0.3, -1.0, 0.9]) * 5:
        quiet.step(0.07, duty)
        np.testing.assert_array_equal(quiet.counts(), chain.counts(quiet.resistance()))
    # Noise is Gaussian at the ADC input, before quantization: over many reads of one
    # state the codes average to the input (dither) and spread by √(σ² + lsb²/12).
    noisy_plant = _plant(seed=5)
    sigma, adc = noisy_plant.params.sensor.noise_v, chain.adc
    v = chain.adc_input(noisy_plant.resistance())
    codes = np.array([noisy_plant.counts() for _ in range(4000)])
    np.testing.assert_allclose(codes.mean(0) + 0.5, (v - adc.v_min) / adc.lsb, atol=0.1)
    np.testing.assert_allclose(
        codes.std(0), np.sqrt(sigma**2 + adc.lsb**2 / 12) / adc.lsb, rtol=0.1
    )


def test_mocap_take_in_a_y_up_frame_with_offset_noise_and_gaps(tmp_path):
    p = _plant(body=BodyParams(stiffness_spread=0.0))
    for _ in range(400):
        p.step(0.005, [0, 0, 0])  # 2 s at rest
    params = MocapParams(occlusion_rate=2.0)
    take = MocapTracker(params, seed=3).observe(p)
    assert take.frame_rate == 120.0
    assert len(take.time) == pytest.approx((2.0 + params.time_offset) * 120, abs=1.01)
    body = take.rigid_bodies["tip"]
    seen = ~np.isnan(body.position[:, 0])
    assert 0.05 < 1 - seen.mean() < 0.8  # 2 gaps/s of 0.15 s: about a quarter hidden
    pos = body.position[seen]
    # the straight tube's tip, l_max above the base, is "up" = +Y in the tracker frame
    np.testing.assert_allclose(pos.mean(0), np.add(params.offset, [0, p.l_max, 0]), atol=1e-4)
    assert pos.std(0) == pytest.approx([params.noise] * 3, rel=0.2)
    q = body.rotation[seen][0]  # x, y, z, w
    assert np.linalg.norm(q) == pytest.approx(1)

    # Written as a Motive CSV and read back by the kit's reader: the same take.
    path = tmp_path / "take.csv"
    mocap.write_motive_csv(path, take)
    back = mocap.read_motive_csv(path)
    assert back.meta["Format Version"] == "1.23" and back.meta["Length Units"] == "Meters"
    np.testing.assert_allclose(back.rigid_bodies["tip"].position, body.position, atol=1e-6)
    np.testing.assert_array_equal(np.isnan(back.rigid_bodies["tip"].position[:, 0]), ~seen)


def test_the_amplified_chain_resolves_the_whole_working_range():
    from origami_lab.rig.plant import PlantParams, amplified_sensor, tendon_resistance_range

    params = PlantParams()
    lo, hi = tendon_resistance_range(params.body, params.thread)
    chain = amplified_sensor(params).chain
    assert not chain.saturated(np.array([lo, hi])).any()
    assert chain.counts_over(lo, hi) > 10 * params.sensor.chain.counts_over(lo, hi)


def test_mocap_sees_a_bent_tube_through_its_own_pose_and_the_base_body():
    from scipy.spatial.transform import Rotation

    p = _plant()
    for _ in range(300):
        p.step(0.005, [0.8, 0.0, 0.0])  # tendon 1 pulls: bends toward +y
    params = MocapParams(noise=0.0, occlusion_rate=0.0, time_offset=0.0)
    take = MocapTracker(params, seed=0).observe(p)
    truth = p.truth()
    last = take.rigid_bodies["tip"]
    to_m = params.to_mocap()
    expected = to_m.apply(truth.tip[-1]) + np.asarray(params.offset)
    np.testing.assert_allclose(last.position[-1], expected, atol=1e-9)
    turn = Rotation.from_quat(last.rotation[-1]) * (to_m * truth.tip_rotation[-1]).inv()
    assert turn.magnitude() < 1e-9
    # Through the base body back into the rig frame: the truth again, bent toward +y.
    back = mocap.frame_from_body(take.rigid_bodies["base"]).apply(last.position[-1])
    np.testing.assert_allclose(back, truth.tip[-1], atol=1e-9)
    assert back[1] > 0.01 and abs(back[0]) < 1e-3


# ---------------------------------------------------------------- bounded history


def _wander(p: Plant, n_steps: int, seed: int = 0):
    """Step ``p`` through random duties (runs to the stops, reversals, rests) with random
    step sizes; return every step's (t, lengths) as the plant went through them."""
    rng = np.random.default_rng(seed)
    t, lengths = [p.t], [p.lengths]
    duty = np.zeros(3)
    for k in range(n_steps):
        if k % 200 == 0:
            duty = rng.choice([-1.0, -0.4, 0.0, 0.3, 1.0], 3)
        p.step(rng.choice([1e-4, 5e-4, 2e-3, 1e-2]), duty)
        t.append(p.t)
        lengths.append(p.lengths)
    return np.array(t), np.array(lengths)


def _interp(truth, t):
    return np.stack([np.interp(t, truth.t, truth.lengths[:, i]) for i in range(3)], -1)


def test_history_interpolates_every_step_within_its_tolerance():
    p = _plant()
    t, lengths = _wander(p, 20_000)
    truth = p.truth()
    # Every step, dropped or kept, is within the tolerance of the kept points' lines.
    err = np.abs(_interp(truth, t) - lengths).max()
    assert err <= p.history_tolerance * (1 + 1e-6) + 1e-15
    assert len(truth.t) < len(t) / 2  # …with fewer points than steps, though it wanders
    # The tip is not linear in the lengths; a point every history_max_travel keeps its
    # interpolation close too (consumers such as the demo interpolate truth.tip).
    _, tip, _ = p.tip_of(lengths)
    tip_err = max(
        np.abs(np.interp(t, truth.t, truth.tip[:, i]) - tip[:, i]).max() for i in range(3)
    )
    assert tip_err < 3e-6
    assert np.diff(truth.t).max() > 1.0  # but the rests between the moves cost nothing
    assert truth.t[0] == 0.0 and truth.t[-1] == p.t  # from the start to now, exactly
    np.testing.assert_array_equal(truth.lengths[-1], p.lengths)
    assert np.all(np.diff(truth.t) > 0)


def test_a_resting_plant_adds_no_history():
    p = _plant()
    for _ in range(50_000):
        p.step(1e-3, [0.0, 0.0, 0.0])
    assert len(p.truth().t) == 2  # the start and now: a flat line holds it all
    p.step(0.2, [1.0, 0.0, 0.0])
    for _ in range(50_000):
        p.step(1e-3, [0.0, 0.0, 0.0])  # the motor coasts to a stop, then rests
    n = p.history_size
    assert n < 60  # the coast to a stop: some tens of points, none for the rest after it
    for _ in range(50_000):
        p.step(1e-3, [0.0, 0.0, 0.0])
    assert p.history_size == n and p.truth().t[-1] == p.t


def test_history_keeps_the_newest_points_up_to_its_cap():
    p = _plant(seed=2)
    p.history_points = 500
    t, lengths = _wander(p, 40_000, seed=2)
    truth = p.truth()
    assert 375 <= len(truth.t) <= 500
    assert truth.t[-1] == p.t and truth.t[0] > 0  # the oldest went first
    recent = t >= truth.t[0]
    err = np.abs(_interp(truth, t[recent]) - lengths[recent]).max()
    assert err <= p.history_tolerance * (1 + 1e-6) + 1e-15


def test_mock_history_stays_bounded_over_a_long_run_at_speed_max(monkeypatch):
    from origami_lab import rig
    from origami_lab.rig import plant as plant_module

    monkeypatch.setattr(plant_module, "HISTORY_POINTS", 500)  # the mock's plant, opened below
    with rig.open_rig("mock://?seed=1&speed=max") as r:
        r.start_stream(50)
        p = r.serial.plant
        sizes = []
        for k in range(30):  # 30 × 10 s of simulated time: move, then rest
            r.set_motors([0.6, -0.3, 0.0] if k % 2 else [-0.6, 0.3, 0.5])
            r.read_for(5.0)
            r.set_motors([0.0, 0.0, 0.0])
            r.read_for(5.0)
            sizes.append(p.history_size)
        truth = p.truth()
    assert p.t > 299
    # 5 s of motion cost a point per history_max_travel of travel and the transients,
    # 5 s of rest nothing: not the thousands of steps of the samples and end-stop looks.
    stroke = p.l_max - p.l_min
    assert sizes[0] < 3 * stroke / p.history_max_travel + 100
    assert max(sizes) <= 500 and len(truth.t) <= 500  # the cap holds…
    assert truth.t[0] > 100 and len(truth.t) >= 375  # …by dropping the oldest quarter
    assert truth.t[-1] == p.t


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"history_tolerance": 0.0}, "history_tolerance must be a length > 0"),
        ({"history_tolerance": float("nan")}, "history_tolerance"),
        ({"history_points": 3}, "history_points must be an integer >= 4"),
        ({"history_points": 10.5}, "history_points"),
        ({"history_max_travel": -1.0}, "history_max_travel must be a length > history_tol"),
        ({"history_max_travel": 1e-7}, "history_max_travel"),
    ],
)
def test_bad_history_settings_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        Plant(**kwargs)


def test_the_truth_now_follows_the_plant_and_is_the_callers_own():
    """TruthSource.at() keeps the shape of the lengths it last saw (a tube at rest is
    worked out once): it must still follow every step, and a caller writing into the
    arrays it got must not change the next truth."""
    from origami_lab.rig.truth import TruthSource

    p = _plant()
    source = TruthSource(p)
    first = source.at()
    first.tip[:] = 0.0
    first.config.theta[...] = 9.0
    again = source.at()
    cfg, tip = p.shape_of(p.lengths[None])
    np.testing.assert_array_equal(again.tip, tip[0])
    assert again.config.theta == cfg.theta[0]
    p.step(0.2, [1.0, 0.0, 0.0])
    moved = source.at()
    cfg, tip = p.shape_of(p.lengths[None])
    assert moved.t == pytest.approx(0.2)
    np.testing.assert_array_equal(moved.lengths, p.lengths)
    np.testing.assert_array_equal(moved.tip, tip[0])
    assert moved.config.theta == cfg.theta[0] > 0


def test_a_truth_pickles_with_its_rotation():
    """A Truth works its rotation out lazily, through a closure over the plant; pickled
    (saved for grading, sent to a worker process) it carries the rotation itself."""
    import pickle

    from origami_lab.rig.truth import TruthSource

    p = _plant()
    p.step(0.4, [1.0, 0.3, 0.0])
    source = TruthSource(p)
    for tr in (p.truth(), source.history(), source.at(), source.at([0.1, 0.2])):
        back = pickle.loads(pickle.dumps(tr))
        np.testing.assert_array_equal(back.lengths, tr.lengths)
        np.testing.assert_array_equal(back.tip, tr.tip)
        np.testing.assert_allclose(back.tip_rotation.as_quat(), tr.tip_rotation.as_quat())
