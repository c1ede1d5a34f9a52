"""Stacks of modules: the geometry's routing, forward kinematics, tendons ↔ configurations."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import kinematics as k
from origami_lab.geometry import ManipulatorGeometry, StackGeometry

G = ManipulatorGeometry()


def _stack_cfg(draw_cfg):
    return k.Config(*(np.asarray(x, dtype=float) for x in zip(*draw_cfg, strict=True)))


module_cfg = st.tuples(st.floats(0.12, 0.16), st.floats(-np.pi, np.pi), st.floats(0.0, 0.6))


def test_stack_geometry_checks_its_inputs():
    with pytest.raises(ValueError, match="1 to 3 modules, got 0"):
        StackGeometry(())
    with pytest.raises(ValueError, match="1 to 3 modules, got 4"):
        StackGeometry((G,) * 4)
    with pytest.raises(ValueError, match="module 2 must be a ManipulatorGeometry, got float"):
        StackGeometry((G, 0.1))
    with pytest.raises(ValueError, match=r"tendons 1 \(module 1\) and 4 \(module 2\).*90.000°"):
        StackGeometry((G, G))
    with pytest.raises(ValueError, match="plate_thickness must be ≥ 0"):
        StackGeometry.uniform(2, plate_thickness=-0.001)
    with pytest.raises(ValueError, match="1 to 3 modules, got 5"):
        StackGeometry.uniform(5)
    assert StackGeometry(G).modules == (G,)  # one module given bare


def test_uniform_stack_interleaves_the_holes_and_spans_the_modules():
    s = StackGeometry.uniform(2, plate_thickness=0.003)
    assert s.n_modules == 2 and s.n_tendons == 6 and s.n_links == 10
    assert s.tendon_module == (0, 0, 0, 1, 1, 1)
    np.testing.assert_allclose(np.degrees(s.tendon_angles), [90, 210, 330, 150, 270, 390])
    np.testing.assert_allclose(
        s.rest_lengths, [G.rest_length] * 3 + [2 * G.rest_length + 0.003] * 3
    )
    np.testing.assert_allclose(s.min_tendon_lengths, s.rest_lengths - G.stroke)
    assert s.rest_height == pytest.approx(2 * G.rest_length + 0.003)
    assert s.module_tendons(1) == slice(3, 6)
    with pytest.raises(ValueError, match=r"module index must be in \[0, 2\), got 2"):
        s.module_tendons(2)


def test_one_module_stack_equals_the_single_module_exactly():
    s = StackGeometry()
    cfg, tip = k.sample_workspace(G, 200, rng=7)
    cfgs, tips = k.sample_stack_workspace(s, 200, rng=7)
    assert np.array_equal(tips, tip)
    one = k.Config(cfg.L[:, None], cfg.phi[:, None], cfg.theta[:, None])
    assert all(np.array_equal(a, b) for a, b in zip(cfgs, one, strict=True))
    assert np.array_equal(k.stack_tip_position(one, s), k.tip_position(cfg, G.n_links))
    assert np.array_equal(k.stack_tip_position(one, G, arc=True), k.arc_tip_position(cfg))
    assert np.array_equal(k.stack_backbone(one, s), k.backbone(cfg, G.n_links))
    assert np.array_equal(k.stack_tendon_paths(one, s), k.tendon_paths(cfg, G))
    lengths = k.config_to_tendons(cfg, G)
    assert np.array_equal(k.stack_config_to_tendons(one, s), lengths)
    back = k.stack_tendons_to_configs(lengths, s)
    ref = k.tendons_to_config(lengths, G)
    assert all(np.array_equal(a[:, 0], b) for a, b in zip(back, ref, strict=True))


@settings(max_examples=60, deadline=None)
@given(st.lists(module_cfg, min_size=1, max_size=3), st.floats(0.0, 0.005))
def test_stack_tendons_configs_round_trip(mods, plate):
    s = StackGeometry.uniform(len(mods), plate_thickness=plate)
    cfgs = _stack_cfg(mods)
    lengths = k.stack_config_to_tendons(cfgs, s)
    back = k.stack_tendons_to_configs(lengths, s)
    np.testing.assert_allclose(back.L, cfgs.L, atol=1e-12)
    np.testing.assert_allclose(
        back.theta * np.exp(1j * back.phi), cfgs.theta * np.exp(1j * cfgs.phi), atol=1e-9
    )
    np.testing.assert_allclose(k.stack_config_to_tendons(back, s), lengths, atol=1e-12)
    A, c = k.stack_tendon_matrix(s)
    np.testing.assert_allclose(A @ k.bend_coordinates(cfgs) + c, lengths, atol=1e-15)


def test_two_equal_arcs_compose_into_one_arc_of_twice_the_length_and_bend():
    s = StackGeometry.uniform(2)
    cfgs = k.Config(np.array([0.14, 0.14]), np.array([0.7, 0.7]), np.array([0.5, 0.5]))
    tip = k.stack_tip_position(cfgs, s, arc=True)
    np.testing.assert_allclose(tip, k.arc_tip_position(k.Config(0.28, 0.7, 1.0)), atol=1e-15)
    frames = k.stack_frames(cfgs, s, arc=True)
    whole = k.segment_transform(k.Config(0.28, 0.7, 1.0))
    np.testing.assert_allclose(frames[-1], whole, atol=1e-15)


def test_a_straight_base_module_lifts_the_upper_one_by_its_length_and_the_plate():
    s = StackGeometry.uniform(2, plate_thickness=0.004)
    cfgs = k.Config(np.array([0.13, 0.145]), np.array([0.0, 2.0]), np.array([0.0, 0.4]))
    upper = k.tip_position(k.Config(0.145, 2.0, 0.4), G.n_links)
    np.testing.assert_allclose(
        k.stack_tip_position(cfgs, s), upper + np.array([0, 0, 0.134]), atol=1e-15
    )


@pytest.mark.parametrize("plate", [0.0, 0.004])
def test_stack_tendon_lengths_are_the_paths_the_tendons_take(plate):
    """Independent of the formula: the tendon polylines through many link frames."""
    fine = replace(G, n_links=2000)
    s = StackGeometry.uniform(3, fine, plate_thickness=plate)
    cfgs = k.Config(np.array([0.14, 0.13, 0.15]), np.array([0.3, 2.5, -1.9]),
                    np.array([0.4, 0.25, 0.5]))  # fmt: skip
    paths = k.stack_tendon_paths(cfgs, s)
    steps = np.linalg.norm(np.diff(paths, axis=0), axis=-1)
    polyline = np.nansum(steps, axis=0)
    np.testing.assert_allclose(polyline, k.stack_config_to_tendons(cfgs, s), atol=2e-7)
    # Above its end a tendon has no path; the backbone's last frame is the stack's top.
    assert np.isnan(paths[-1, :3]).all() and np.isfinite(paths[-1, 6:]).all()
    np.testing.assert_allclose(
        k.stack_backbone(cfgs, s)[-1], k.stack_frames(cfgs, s)[-1], atol=1e-12
    )


def test_stack_workspace_stays_within_the_travel():
    s = StackGeometry.uniform(2)
    cfgs, tips = k.sample_stack_workspace(s, 2000, rng=1)
    assert tips.shape == (2000, 3) and cfgs.L.shape == (2000, 2)
    lengths = k.stack_config_to_tendons(cfgs, s)
    assert np.all(lengths >= s.min_tendon_lengths - 1e-9)
    assert np.all(lengths <= s.rest_lengths + 1e-9)
    np.testing.assert_allclose(tips, k.stack_tip_position(cfgs, s))
    # It reaches further sideways than one module does.
    assert np.max(np.hypot(*tips[:, :2].T)) > 1.5 * np.max(
        np.hypot(*k.sample_workspace(G, 2000, rng=1)[1][:, :2].T)
    )


def test_stack_functions_say_what_shape_they_need():
    s = StackGeometry.uniform(2)
    with pytest.raises(ValueError, match=r"last axis of 2 .one per module., got shape \(3,\)"):
        k.stack_tip_position(k.Config(np.ones(3) * 0.1, np.zeros(3), np.zeros(3)), s)
    with pytest.raises(ValueError, match=r"last axis of 6 .the stack's tendons"):
        k.stack_tendons_to_configs(np.full(3, 0.15), s)
    with pytest.raises(ValueError, match=r"tendon 4 .module 2. is 100.00 mm long"):
        k.stack_tendons_to_configs([0.15, 0.15, 0.15, 0.1, 0.3, 0.3], s)
    with pytest.raises(ValueError, match="expected a StackGeometry"):
        k.as_stack("two")
    with pytest.raises(ValueError, match="3 per module"):
        k.config_from_coordinates(np.zeros(4))


def test_stack_functions_broadcast_over_leading_axes():
    s = StackGeometry.uniform(2)
    cfgs, _ = k.sample_stack_workspace(s, 12, rng=3)
    grid = k.Config(*(x.reshape(3, 4, 2) for x in cfgs))
    np.testing.assert_array_equal(
        k.stack_tip_position(grid, s).reshape(12, 3), k.stack_tip_position(cfgs, s)
    )
    assert k.stack_backbone(grid, s).shape == (3, 4, 11, 4, 4)
    assert k.stack_jacobian(grid, s).shape == (3, 4, 3, 6)
    lengths = k.stack_config_to_tendons(grid, s)
    assert lengths.shape == (3, 4, 6)
    back = k.stack_tendons_to_configs(lengths, s)
    np.testing.assert_allclose(back.L, grid.L, atol=1e-12)
