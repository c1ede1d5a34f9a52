"""The exercises' checks: right and wrong answers of each, and every named mistake."""

from __future__ import annotations

import numpy as np
import pytest

from origami_lab import bridge, calibration, thread
from origami_lab.exercises import EXERCISES, check, compare
from origami_lab.experiments import TendonController
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.rig.plant import MotorParams

# -- compare: the generic comparison -----------------------------------------------------


def test_unanswered_is_neither_right_nor_an_error():
    r = compare(None, 1.0, what="x")
    assert r.status == "unanswered" and not r


def test_right_and_wrong_answers():
    assert compare(1.01, 1.0, what="x", rtol=0.02)
    wrong = compare(2.0, 1.0, what="the bridge power", unit="W", hint="P = V²/R")
    assert wrong.status == "wrong" and "P = V²/R" in wrong.message and "W" in wrong.message
    assert "1.0" not in wrong.message  # never gives the value away


def test_arrays_and_non_numbers():
    assert compare([1.0, 2.0], np.array([1.0, 2.0]), what="v")
    assert not compare([1.0, 2.5], np.array([1.0, 2.0]), what="v")
    assert compare("abc", 1.0, what="x").status == "wrong"


def test_the_message_states_the_band_that_is_accepted():
    """isclose accepts |a − e| <= atol + rtol·|e|: the message says that band, in the unit."""
    assert compare(1.039, 1.0, what="x", rtol=0.02, atol=0.02)  # band 0.04
    wrong = compare(140.0, 137.0, what="the length", unit="mm", rtol=0.0, atol=0.3)
    assert not wrong and "within ±0.3 mm" in wrong.message
    both = compare(1.5, 1.31487, what="the power", unit="W", rtol=0.02, atol=0.01)
    assert "within ±(0.02 × the value + 0.01 W)" in both.message
    assert "1.3" not in both.message and "0.026" not in both.message  # no way back to e


# -- the mistake classes, each on the generic comparison ----------------------------------


def test_radians_for_degrees_is_named():
    r = compare(np.radians(35.0), 35.0, what="θ", unit="deg")
    assert not r and r.mistake == "radians for degrees" and "degrees" in r.message


def test_m_for_mm_and_mm_for_m_are_named():
    r = compare(0.142, 142.0, what="height", unit="mm")
    assert not r and r.mistake == "m for mm"
    r = compare(142.0, 0.142, what="height", unit="m")
    assert not r and r.mistake == "mm for m"


def test_a_sign_is_named():
    r = compare(9.1, -9.1, what="ΔL", unit="mm", atol=0.2)
    assert not r and r.mistake == "a sign"


def test_an_angle_wrap_is_accepted_with_a_word():
    for answer in (270.0, -450.0, 630.0):
        r = compare(answer, -90.0, what="φ", unit="deg", atol=1.0, rtol=0)
        assert r and r.mistake == "angle wrap" and "360°" in r.message
    assert not compare(180.0, -90.0, what="φ", unit="deg", atol=1.0, rtol=0)


def test_a_mistake_that_changes_nothing_is_not_named():
    """The sign of zero is zero: a right answer near 0 is right, not 'a sign'."""
    r = compare(0.0, 0.0, what="x", atol=0.1)
    assert r and r.mistake is None


def test_n_units_against_n_plus_one_rings_is_named():
    for ex_id, one_ring_too_few in (("01.1", 3.5), ("01.2", 3.5)):
        right = EXERCISES[ex_id].expected()
        r = check(ex_id, right + one_ring_too_few)
        assert not r and r.mistake == "N units against N + 1 rings", (ex_id, r)


def test_a_power_per_arm_and_per_bridge_are_named():
    assert check("02.2", 1.25).mistake == "a power per arm"
    assert check("02.2", 2.5).mistake == "a power per bridge"
    assert check("02.2", 625.0).mistake == "mW for W"


# -- every exercise: a right answer, a wrong one, and the values that teach -------------


def _context():
    """What the notebooks pass: their own fits, data and objects."""
    rng = np.random.default_rng(0)
    g = ManipulatorGeometry()
    l_true = g.rest_length - 0.02 * (1 - np.cos(np.linspace(0, 6 * np.pi, 600))) / 2
    t2 = thread.rig_tendons(g.rest_length, 0.027)[1]
    r = t2.resistance(l_true) + rng.normal(0, 0.0039, l_true.size)
    m2 = calibration.fit_length_map(r, l_true, degree=3)
    tracked = l_true + rng.normal(0, 1e-3, l_true.size)
    return {
        "03.2": {"length_map": m2},
        "03.3": {"fc": 1.0, "fs": 20.0},
        "05.1": {"tracked": tracked, "reconstructed": l_true},
        "05.2": {"lag": 0.329, "frame_rate": 120.0},
        "05.3": {"chain": bridge.paper_chain(), "tendon": t2, "geometry": g},
        "06.2": {"controller": TendonController()},
    }


# What a student works out by hand (or with the notebook's objects): independent of the
# functions in exercises.py, so that a wrong model there fails here.
def _by_hand(ex_id, ctx):
    g = ManipulatorGeometry()
    beta = 0.7384  # the pattern's rest tilt [rad] (42.3°), printed by notebook 01
    return {
        "01.1": 3.5 + 2 * 19.5 * np.sin(beta),
        "01.2": 2 * 5 * 19.5 * np.sin(beta),
        "01.3": 60.0,
        "02.1": 10.0,
        "02.2": (5 / 20) ** 2 * 10,
        "02.3": 5 * 10 * (1 / 19.5 - 1 / 20.5) / (5 / 1024),
        "02.4": 20 * 5 * 10 * (1 / 19.5 - 1 / 20.5) / (5 / 1024),
        "03.1": 3.7281 / 0.18 * 0.12,
        "03.2": lambda: (
            (
                ctx["length_map"](ctx["length_map"].r_center)
                - ctx["length_map"](ctx["length_map"].r_center - 0.1)
            )
            * 1e3
        ),
        "03.3": 0.5,
        "04.1": np.degrees(2 * np.sqrt(0.006**2 + 0.002**2 - 0.006 * 0.002) / (3 * g.d)),
        "04.2": -90.0,
        "04.3": (g.rest_length - 0.010) * 1e3,
        "05.1": lambda: np.sqrt(np.mean((ctx["tracked"] - ctx["reconstructed"]) ** 2)) * 1e3,
        "05.2": 0.329 * 120,
        "05.3": lambda: ctx["chain"].counts_over(
            float(ctx["tendon"].resistance(g.min_tendon_length)),
            float(ctx["tendon"].resistance(g.rest_length)),
        ),
        "06.1": g.d * np.radians(30) * np.cos(np.radians(120)) * 1e3,
        "06.2": 40 * 0.010 + 0.08,
        "06.3": 137.0,
        "07.1": np.degrees(2 * np.arctan2(15.0, 135.0)),
        # module 1's segment at β = 270°, on the outside of its bend toward 90°, and module 2's
        "07.2": (g.rest_length - 0.008 + g.d * np.radians(20)) * 1e3
        + (g.rest_length - 0.010) * 1e3,
        "07.3": 0.050 * 9.81 / 3 * MotorParams().pulley_radius / MotorParams().stall_torque,
    }[ex_id]


CONTEXT = _context()


@pytest.mark.parametrize("ex_id", list(EXERCISES))
def test_each_exercise_accepts_the_right_answer_and_refuses_a_wrong_one(ex_id):
    ctx = CONTEXT.get(ex_id, {})
    right = _by_hand(ex_id, ctx)
    right = float(right() if callable(right) else right)
    assert check(ex_id, right, **ctx), (ex_id, right, check(ex_id, right, **ctx))
    assert check(ex_id, None, **ctx).status == "unanswered"
    wrong = check(ex_id, right * 1.5 + 7.0, **ctx)
    assert wrong.status == "wrong", ex_id
    assert f"{right:.3g}" not in wrong.message and f"{right:.2f}" not in wrong.message


@pytest.mark.parametrize(
    "ex_id, answer, mistake",
    [
        ("01.2", 152.1, "the rest height"),
        ("01.2", 40.0, "the rig's travel"),
        ("01.2", 0.1311, "m for mm"),
        ("01.3", 20.0, "a difference for a sum"),
        ("02.3", 0.125, "volts for counts"),
        ("02.3", 125.1, "millivolts for counts"),
        ("02.4", 26.0, "the gain left out"),
        ("03.1", 248.5, "cm for m"),
        ("03.1", 2485.4, "mm for m"),
        ("03.3", 1 / np.sqrt(2), "one pass for two"),
        ("03.3", -6.02, "decibels for a fraction"),
        ("03.3", 0.25, "power for amplitude"),
        ("04.1", np.radians(5.82), "radians for degrees"),
        ("04.1", 6.95, "the cross terms left out"),  # 2·hypot(6, 2) mm / (3 d)
        ("04.2", 90.0, "the opposite direction"),
        ("04.2", -np.pi / 2, "radians for degrees"),
        ("04.3", 152.12, "the rest length"),
        ("05.2", 0.329, "seconds for frames"),
        ("06.1", 9.09, "a sign"),
        ("06.1", -9.09 * 180 / np.pi, "degrees for radians"),
        ("06.1", -21.8, "the smallest ΔL"),
        ("06.2", -0.48, "a sign"),
        ("06.2", 400.08, "mm for m"),
        ("06.2", 1.0, "mm for m"),
        ("06.2", 0.40, "the deadband left out"),
        ("06.3", 140.0, "the target"),
        ("06.3", 143.0, "a sign"),
        ("07.1", 6.34, "the chord's angle for the bend"),
        ("07.1", np.radians(12.68), "radians for degrees"),
        ("07.1", 167.32, "the angle from the horizontal"),
        ("07.2", 142.12, "its own module only"),
        ("07.2", 286.24, "module 1 taken straight"),
        ("07.2", 274.12, "the inside of the bend for the outside"),
        ("07.2", 980.9, "degrees for radians"),
        ("07.3", 0.006, "the whole weight on one tendon"),
        ("07.3", 2.0, "grams for kilograms"),
        ("07.3", 0.000204, "the mass for the weight"),
        ("07.3", 0.004, "the diameter for the radius"),
    ],
)
def test_each_exercise_names_its_common_mistakes(ex_id, answer, mistake):
    r = check(ex_id, answer, **CONTEXT.get(ex_id, {}))
    assert not r and r.mistake == mistake, r.message


def test_270_degrees_for_phi_is_right_with_a_word():
    r = check("04.2", 270.0)
    assert r and r.mistake == "angle wrap"


def test_a_bend_angle_is_not_a_direction_whole_turns_off_are_wrong():
    theta = EXERCISES["04.1"].expected()
    assert check("04.1", theta)
    assert not check("04.1", theta + 360.0)  # 365° of bend is not 5°
    assert not check("07.1", EXERCISES["07.1"].expected() - 360.0)
    assert check("04.2", -90.0 + 360.0)  # a direction is


@pytest.mark.parametrize("ex_id", ["06.1", "06.3", "04.3"])
def test_zero_is_not_taken_for_an_answer_in_metres(ex_id):
    """A mistake's tolerance scales with it: in metres, ±0.2 mm is ±0.0002, so 0 (the
    student's "nothing to do") is not "m for mm"."""
    r = check(ex_id, 0.0, **CONTEXT.get(ex_id, {}))
    assert not r and r.mistake != "m for mm", r.message
    right = EXERCISES[ex_id].expected(**CONTEXT.get(ex_id, {}))
    r = check(ex_id, right * 1e-3, **CONTEXT.get(ex_id, {}))
    assert not r and r.mistake == "m for mm", r.message  # real metres still are


def test_a2_is_checked_by_building_the_pattern():
    assert check("01.3", 60.0)
    assert not check("01.3", 60.05)  # within 0.1 %, but the library builds no such strip


def test_a_check_without_the_notebooks_data_says_what_to_pass():
    with pytest.raises(TypeError, match="length_map="):
        check("03.2", 1.0)
    with pytest.raises(KeyError, match=r"02\.1"):
        check("99.9", 1.0)


def test_every_expected_value_comes_from_a_model_not_a_literal():
    """Change the model, and the expected value follows (here: the geometry's d)."""
    short = ManipulatorGeometry(d=0.02)
    assert not np.isclose(EXERCISES["04.1"].expected(geometry=short), EXERCISES["04.1"].expected())
    fast = TendonController(kp=80.0)
    assert not np.isclose(EXERCISES["06.2"].expected(controller=fast), EXERCISES["06.2"].expected())


@pytest.mark.parametrize("answer", [-270.0, 450.0])
def test_a_directions_mistake_is_named_whole_turns_off_too(answer):
    """φ = −270° is +90°, the opposite direction, as 270° is −90° (right, with a word)."""
    r = check("04.2", answer)
    assert not r and r.mistake == "the opposite direction", r.message
