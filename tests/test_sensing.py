"""Payload and contact: the plant's physics (closed forms) and the detector (closed forms
on the plant's own lengths, then end to end on ``mock://``)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import rig, sensing
from origami_lab.rig.plant import BodyParams, MotorParams, Obstacle, Plant, PlantParams

G = 9.81
MOTOR = MotorParams()
K = MOTOR.no_load_speed / (1 - MOTOR.deadband)  # [rad/s per unit duty] past the deadband
PER_NEWTON = MOTOR.pulley_radius / MOTOR.stall_torque  # duty lost per newton of tension


def pcc_plant(**kw) -> Plant:
    """A plant whose body is exactly PCC and whose sensors are noise-free."""
    p = PlantParams(body=BodyParams(stiffness_spread=0.0))
    return Plant(p, **kw)


# --------------------------------------------------------------------------- the plant


@pytest.mark.parametrize("mass", [0.02, 0.1, 0.5])
def test_a_straight_tube_shares_the_weight_evenly(mass):
    """Hanging straight, each of n tendons holds m g / n (∂z_tip/∂l_i = 1/n)."""
    p = Plant()
    p.set_payload(mass, gravity=(0, 0, G))
    np.testing.assert_allclose(p.tensions(), mass * G / 3, rtol=1e-4)
    np.testing.assert_allclose(p.payload_force, [0, 0, mass * G])


@pytest.mark.parametrize("mass", [0.0, 0.2, 1.0])
def test_a_payload_slows_the_pull_by_its_duty(mass):
    """All three pulling alike keep the tube straight: the steady speed is
    K (u − m g r / (3 τ_stall) − deadband), the DC motor's speed-torque line."""
    p = Plant()
    p.set_payload(mass)
    u = 0.5
    for _ in range(100):  # 0.5 s: past the 30 ms transient
        p.step(0.005, [u] * 3)
    expected = K * (u - mass * G / 3 * PER_NEWTON - MOTOR.deadband)
    np.testing.assert_allclose(p.speed, expected, rtol=1e-3)


def test_a_heavy_payload_sags_at_zero_duty():
    """Past the deadband static friction holds, the load turns the motor back:
    speed K (−T r / τ_stall + deadband) < 0 (the tendon pays out)."""
    mass = 2.5  # T r / τ_stall = 0.1 > deadband 0.08
    p = Plant()
    for _ in range(100):
        p.step(0.005, [0.6] * 3)  # pull in first (away from the home stop)
    p.set_payload(mass)
    p.step(0.5, [0.0] * 3)  # the coast inward dies away
    l0 = p.lengths
    for _ in range(100):
        p.step(0.005, [0.0] * 3)
    expected = K * (-mass * G / 3 * PER_NEWTON + MOTOR.deadband)
    np.testing.assert_allclose(p.speed, expected, rtol=1e-3)
    assert np.all(p.lengths > l0)
    light = Plant()
    light.set_payload(0.5)  # below the deadband: held
    light.step(0.5, [0.0] * 3)
    assert not light.speed.any()


def test_an_upright_tube_holds_no_share_and_the_threads_do_not_feel_it():
    """Gravity toward the base compresses the tube: the tendons go slack, nothing slows.
    And the threads' resistance is the same at the same lengths with or without a
    payload (the paper's force-independent 3.7281 ± 0.0039 Ω): only motion tells."""
    up, free, hanging = Plant(seed=4), Plant(seed=4), Plant(seed=4)
    up.set_payload(1.0, gravity=(0, 0, -G))
    hanging.set_payload(1.0)
    assert not up.tensions().any()
    for p in (up, free, hanging):
        for _ in range(50):
            p.step(0.005, [0.5, 0.2, 0.0])
    np.testing.assert_array_equal(up.lengths, free.lengths)
    assert np.all(hanging.lengths[:2] > free.lengths[:2])  # pulled less far
    same = Plant(seed=4)
    same._l, same._s = list(hanging._l), list(hanging._s)
    np.testing.assert_array_equal(same.resistance(), hanging.resistance())


def test_removing_the_payload_restores_the_free_motion():
    p, q = Plant(), Plant()
    p.set_payload(0.3)
    p.set_payload(0.0)
    for x in (p, q):
        x.step(0.2, [0.4, 0.0, 0.3])
    np.testing.assert_array_equal(p.lengths, q.lengths)
    assert p._world is None


@settings(max_examples=15)
@given(
    duties=st.lists(st.lists(st.floats(-1, 1), min_size=3, max_size=3), min_size=1, max_size=4),
    axis=st.sampled_from(["x", "y", "-x", "-y"]),
    offset=st.floats(0.002, 0.02),
)
def test_the_tip_never_passes_an_obstacle(duties, axis, offset):
    """Whatever the motors do, the tip stays on its side of the plane (within 0.2 mm,
    the step's own overshoot), and a tendon pushing into it stalls."""
    p = Plant()
    wall = Obstacle.parse(f"{axis}:{offset}")
    p.set_obstacle(wall)
    for duty in duties:
        for _ in range(60):
            p.step(0.005, duty)
            assert wall.penetration(p._tip_now()) < 2e-4


def test_a_wall_stops_the_pull_that_bends_into_it():
    """Tendon 1 (+y) bends the tube toward +y: a wall at y = 10 mm stops it there and
    its motor stalls while the duty stays on; removed, it pulls on."""
    p = Plant()
    p.set_obstacle(Obstacle.parse("y:0.01"))
    for _ in range(400):
        p.step(0.005, [0.6, 0.0, 0.0])
    assert p.in_contact() and p.speed[0] == 0.0
    assert abs(p._tip_now()[1] - 0.01) < 2e-4
    l_stuck = p.lengths[0]
    p.set_obstacle(None)
    p.step(0.1, [0.6, 0.0, 0.0])
    assert p.lengths[0] < l_stuck - 1e-3 and not p.in_contact()


def test_url_options_put_them_on_the_mock():
    with rig.open_rig("mock://?speed=max&load=0.02&obstacle=-x:0.015") as r:
        plant = r.serial.plant
        np.testing.assert_allclose(plant.payload_force, [0, 0, 0.02 * 9.81])
        assert plant.obstacle == Obstacle((-1.0, 0.0, 0.0), 0.015)
        r.serial.set_payload(0)
        r.serial.set_obstacle(None)
        assert plant.obstacle is None and not plant.payload_force.any()
    for bad, word in (("load=-1", "load"), ("obstacle=w:1", "obstacle"), ("load=x", "load")):
        with pytest.raises(rig.RigError, match=word):
            rig.open_rig(f"mock://?{bad}")


# --------------------------------------------------------------------------- the detector


def drive(plant: Plant, detector, seconds: float, dt: float = 0.005, block: int = 20):
    """Each tendon in turn pulls at 0.4 and releases at −0.4 (3 s cycle, phases 1/3
    apart); the detector gets the plant's own lengths in blocks. Returns the events."""
    events, buf = [], ([], [], [])
    for k in range(round(seconds / dt)):
        t = k * dt
        phase = (t / 3.0 + np.arange(3) / 3) % 1
        u = np.where(phase < 0.5, 0.4, -0.4)
        lim = plant.limits()
        u = np.where(((lim == 1) & (u > 0)) | ((lim == -1) & (u < 0)), 0.0, u)  # the end-stops
        for b, x in zip(buf, (t, plant.lengths, u), strict=True):
            b.append(x)
        plant.step(dt, u)
        if len(buf[0]) == block:
            events += detector.update_lengths(*(np.array(b) for b in buf))
            buf = ([], [], [])
    return events


def test_no_payload_no_estimate_on_exact_lengths():
    """The detector's motor model is the plant's: with no load the shortfall is 0."""
    det = sensing.PayloadContactDetector()
    events = drive(pcc_plant(), det, 30.0)
    assert events == []
    assert abs(det.payload) < 1e-9


@settings(max_examples=4)
@given(mass=st.floats(0.02, 0.4))
def test_a_payload_is_estimated_within_10_percent_on_exact_lengths(mass):
    """On the plant's true lengths (PCC body, no noise) the fit recovers the mass to
    the n-link model's departure from the arc and the duty's one-sample lag: within 10 %
    (or 2 g). Measured over 20–400 g: −8 % at 20 g (1.6 g), within ±5.4 % above 25 g."""
    plant = pcc_plant()
    plant.set_payload(mass)
    det = sensing.PayloadContactDetector(params=sensing.SensingParams(memory=1e6))
    events = drive(plant, det, 30.0)
    assert abs(det.payload - mass) <= max(0.10 * mass, 0.002), det.payload
    assert [e.kind for e in events] == ["payload"]


def test_a_contact_is_flagged_within_the_window():
    """Tendon 1 pulled into a wall: the contact event comes within one contact window
    plus one hop of the moment the tip met it."""
    plant = pcc_plant()
    plant.set_obstacle(Obstacle.parse("y:0.006"))
    det = sensing.PayloadContactDetector()
    touched = []
    events = []
    dt = 0.005
    for k in range(400):
        u = np.array([0.6, 0.0, 0.0])
        det_events = det.update_lengths([k * dt], plant.lengths[None], u[None])
        events += det_events
        plant.step(dt, u)
        if plant.in_contact() and not touched:
            touched.append((k + 1) * dt)
    contacts = [e for e in events if e.kind == "contact"]
    assert touched and contacts and contacts[0].tendon == 1
    p = det.params
    assert 0 < contacts[0].t - touched[0] <= p.contact_window + p.hop + 1e-9


def test_bad_params_are_refused():
    with pytest.raises(ValueError, match="edge"):
        sensing.SensingParams(edge=0.2, contact_window=0.25)
    with pytest.raises(ValueError, match="contact_ratio"):
        sensing.SensingParams(contact_ratio=0.8, release_ratio=0.7)
    with pytest.raises(ValueError, match="estimator"):
        sensing.PayloadContactDetector().update(np.zeros(3))


# --------------------------------------------------------------------------- on mock://


def test_a_payload_on_the_mock_is_detected_and_estimated():
    """50 g hung on after two cycles of the paper's protocol (amplified chain): flagged
    within two cycles, estimated within 20 g by the end."""
    mass = 0.05
    w, _ = sensing.watch_on_mock("mock://?seed=1&speed=max&chain=amplified", 6,
                    [(32.0, "payload", lambda r: r.serial.set_payload(mass))])  # fmt: skip
    put = w.actions[0][0]
    flagged = [e for e in w.events if e.kind == "payload"]
    assert flagged and put < flagged[0].t <= put + 32.0, w.events
    assert not [e for e in w.events if e.t < put]
    late = w.payload[w.payload[:, 0] > w.payload[-1, 0] - 16.0, 1]
    assert abs(late.mean() - mass) <= 0.02, late.mean()


def test_a_contact_on_the_mock_is_detected():
    """A wall at x = 10 mm put in the tip's circle: flagged within 2 s of the touch."""
    wall = Obstacle.parse("x:0.01")
    w, truth = sensing.watch_on_mock("mock://?seed=1&speed=max&chain=amplified", 2,
                        [(16.0, "wall", lambda r: r.serial.set_obstacle(wall))])  # fmt: skip
    touch = sensing.first_touch(truth, wall, after=w.actions[0][0])
    contacts = [e for e in w.events if e.kind == "contact"]
    assert math.isfinite(touch) and contacts, w.events
    assert touch < contacts[0].t <= touch + 2.0


@pytest.mark.parametrize("chain", ["amplified", "paper"])
def test_a_free_run_of_five_minutes_raises_no_alarm(chain):
    """Five minutes of the paper's protocol at speed=max with nothing in the way."""
    w, _ = sensing.watch_on_mock(f"mock://?seed=7&speed=max&chain={chain}", 5 * 60 * 0.0625)
    assert w.samples["t"][-1] - w.t0 >= 299.0
    assert w.events == []


def test_stall_torque_is_a_motor_parameter():
    with pytest.raises(ValueError, match="stall_torque"):
        MotorParams(stall_torque=0.0)
    assert dataclasses.replace(MOTOR, stall_torque=0.2).stall_torque == 0.2


def test_watch_on_mock_says_it_takes_one_module():
    """A stack URL gets the reason, not an AttributeError from deep inside (review r1)."""
    with pytest.raises(ValueError, match=r"one-module protocol.*stack of 2 modules"):
        sensing.watch_on_mock("mock://?seed=1&speed=max&modules=2", cycles=0.1)
