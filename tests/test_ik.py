"""Tip-space inverse kinematics: the closed form, the Jacobian, damped least squares."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares

from origami_lab import kinematics as k
from origami_lab.geometry import ManipulatorGeometry, StackGeometry

G = ManipulatorGeometry()
config_strategy = st.tuples(st.floats(0.05, 0.3), st.floats(-np.pi, np.pi), st.floats(0.0, 3.0))


def _numeric_jacobian(cfgs, stack, arc, h=1e-7):
    q = k.bend_coordinates(cfgs)
    cols = []
    for i in range(q.shape[-1]):
        dq = np.zeros(q.shape[-1])
        dq[i] = h
        plus = k.stack_tip_position(k.config_from_coordinates(q + dq), stack, arc=arc)
        minus = k.stack_tip_position(k.config_from_coordinates(q - dq), stack, arc=arc)
        cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("arc", [False, True])
@pytest.mark.parametrize("n_modules", [1, 2, 3])
def test_jacobian_matches_finite_differences(n_modules, arc):
    s = StackGeometry.uniform(n_modules, plate_thickness=0.003)
    cfgs, _ = k.sample_stack_workspace(s, 20, rng=n_modules)
    J = k.stack_jacobian(cfgs, s, arc=arc)
    assert J.shape == (20, 3, 3 * n_modules)
    np.testing.assert_allclose(J, _numeric_jacobian(cfgs, s, arc), atol=2e-9)


@pytest.mark.parametrize("theta", [0.0, 1e-9, 1e-4, 0.05, 0.15, 2.5])
def test_jacobian_is_smooth_through_the_straight_tube(theta):
    """The series branches (small θ) and the direct forms meet: FD agrees on both sides."""
    s = StackGeometry.uniform(2)
    cfgs = k.Config(np.array([0.14, 0.15]), np.array([0.3, -1.0]), np.array([theta, theta / 2]))
    np.testing.assert_allclose(
        k.stack_jacobian(cfgs, s), _numeric_jacobian(cfgs, s, False, 1e-6), atol=5e-10
    )


def test_base_up_solve_is_the_inverse_of_the_tendon_matrix():
    s = StackGeometry.uniform(3, plate_thickness=0.002)
    A, c = k.stack_tendon_matrix(s)
    P, p = k.stack_coordinates_from_tendons(s)
    np.testing.assert_allclose(P @ A, np.eye(9), atol=1e-12)
    np.testing.assert_allclose(P @ c + p, 0.0, atol=1e-15)


@settings(max_examples=200)
@given(config_strategy, st.sampled_from([None, 1, 5, 40]))
def test_tip_to_config_inverts_the_tip_in_closed_form(c, n_links):
    cfg = k.Config(*c)
    tip = k.arc_tip_position(cfg) if n_links is None else k.tip_position(cfg, n_links)
    back = k.tip_to_config(tip, n_links)
    again = k.arc_tip_position(back) if n_links is None else k.tip_position(back, n_links)
    np.testing.assert_allclose(again, tip, atol=1e-14)
    assert float(back.L) == pytest.approx(cfg.L, rel=1e-12)
    assert float(back.theta) == pytest.approx(cfg.theta, abs=1e-12)
    if cfg.theta > 1e-6:
        assert np.cos(float(back.phi) - cfg.phi) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("n_links", [1, 3, 5, 12])
def test_closed_form_agrees_with_a_numerical_solve_of_the_papers_sum(n_links):
    """Independent of the closed forms: scipy solves eq. (2) written as the paper's sum."""
    rng = np.random.default_rng(n_links)
    for _ in range(5):
        cfg = k.Config(rng.uniform(0.12, 0.15), rng.uniform(-3, 3), rng.uniform(0.05, 0.9))
        tip = k.tip_position_sum(cfg, n_links)

        def residual(x, tip=tip):
            return k.tip_position_sum(k.Config(x[0], x[1], x[2]), n_links) - tip

        sol = least_squares(residual, [0.15, 0.0, 0.3], xtol=1e-15, ftol=1e-15, gtol=1e-15)
        closed = k.tip_to_config(tip, n_links)
        assert closed.L == pytest.approx(sol.x[0], abs=1e-10)
        # (θ, φ) and (−θ, φ + π) are one bend: compare the bend vectors θ·e^{iφ}.
        bend = closed.theta * np.exp(1j * closed.phi)
        assert abs(bend - sol.x[2] * np.exp(1j * sol.x[1])) < 1e-9


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 3), st.integers(0, 2**32 - 1), st.booleans())
def test_ik_fk_round_trip_over_the_workspace(n_modules, seed, arc):
    s = StackGeometry.uniform(n_modules)
    cfgs, _ = k.sample_stack_workspace(s, 1, rng=seed)
    cfgs = k.Config(*(x[0] for x in cfgs))
    target = k.stack_tip_position(cfgs, s, arc=arc)
    res = k.inverse_kinematics(target, s, arc=arc)
    assert res.reachable, res.reason
    assert res.error < 1e-8
    np.testing.assert_allclose(k.stack_tip_position(res.config, s, arc=arc), target, atol=1e-8)
    np.testing.assert_allclose(k.stack_config_to_tendons(res.config, s), res.lengths, atol=1e-12)
    assert np.all(res.lengths >= s.min_tendon_lengths - 1e-9)
    assert np.all(res.lengths <= s.rest_lengths + 1e-9)
    if n_modules == 1:  # the closed form: no iteration, the configuration itself
        assert res.iterations == 0
        assert res.config.L[0] == pytest.approx(cfgs.L[0], rel=1e-10)


def test_one_module_reasons_say_which_tendon_and_what_is_nearest():
    too_high = k.inverse_kinematics([0.0, 0.0, 0.2], G)
    assert not too_high.reachable
    assert "tendon 1 at 200.00 mm, above its rest length 152.12 mm" in too_high.reason
    assert too_high.tip[2] == pytest.approx(G.rest_length, abs=1e-6)  # nearest: at rest
    too_low = k.inverse_kinematics([0.0, 0.0, 0.05], G)
    assert "below its shortest 112.12 mm (stroke 40 mm)" in too_low.reason
    assert too_low.error == pytest.approx(0.11212 - 0.05, abs=1e-6)
    aside = k.inverse_kinematics([0.08, 0.0, 0.1], G)
    assert not aside.reachable and "the nearest reachable tip is" in aside.reason
    assert "at its shortest, 112.12 mm" in aside.reason
    # Ignoring the limits, the arc is there, with a tendon outside its travel.
    free = k.inverse_kinematics([0.08, 0.0, 0.1], G, limits=False)
    assert free.reachable and free.error < 1e-12 and free.lengths.max() > G.rest_length
    inside = k.inverse_kinematics(k.tip_position(k.Config(0.14, 1.0, 0.3), 5), G)
    assert inside.reachable and inside.reason == ""


def test_stack_reasons_name_the_limits_it_stops_on():
    s = StackGeometry.uniform(2)
    res = k.inverse_kinematics([0.3, 0.0, 0.2], s)
    assert not res.reachable and res.reason.startswith("Out of reach: the nearest reachable tip")
    assert "(module 1)" in res.reason and "(module 2)" in res.reason
    # What it reached still respects the travel.
    assert np.all(res.lengths >= s.min_tendon_lengths - 1e-9)
    assert np.all(res.lengths <= s.rest_lengths + 1e-9)


def test_ik_starts_from_a_given_configuration_and_checks_its_target():
    s = StackGeometry.uniform(2)
    cfgs, tips = k.sample_stack_workspace(s, 2, rng=4)
    start = k.Config(*(x[0] for x in cfgs))
    res = k.inverse_kinematics(tips[1], s, initial=start)
    assert res.reachable
    with pytest.raises(ValueError, match="target must be a finite tip position"):
        k.inverse_kinematics([0.1, 0.2], s)
    with pytest.raises(ValueError, match="at the base"):
        k.tip_to_config([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="last axis of 3"):
        k.tip_to_config([0.0, 0.1])


def test_tip_to_tendons_is_the_closed_form_then_the_tendons():
    cfg = k.Config(np.array([0.13, 0.14]), np.array([0.4, -2.0]), np.array([0.2, 0.35]))
    for arc in (False, True):
        tip = k.arc_tip_position(cfg) if arc else k.tip_position(cfg, G.n_links)
        np.testing.assert_allclose(
            k.tip_to_tendons(tip, G, arc=arc), k.config_to_tendons(cfg, G), atol=1e-14
        )
    with pytest.raises(ValueError, match="for one module, got StackGeometry"):
        k.tip_to_tendons(tip, StackGeometry.uniform(2))


def test_a_tip_straight_below_the_base_is_refused_in_words():
    """On the axis below the base no arc ends (θ → 2π, L → ∞): said so, not θ = 2π and
    a length of 10¹⁵ m (review r1)."""
    with pytest.raises(ValueError, match="straight below the base"):
        k.tip_to_config([0.0, 0.0, -0.05])
    cfg = k.tip_to_config([1e-3, 0.0, -0.05])  # beside the axis: an arc curled back
    assert np.pi < cfg.theta < 2 * np.pi and np.isfinite(cfg.L)
