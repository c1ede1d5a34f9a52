"""PCC kinematics: closed forms, round trips, the n-link model against the exact arc."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from origami_lab import kinematics as k
from origami_lab.geometry import ManipulatorGeometry

D = 0.028
lengths_strategy = arrays(float, (3,), elements=st.floats(0.05, 0.30))
config_strategy = st.tuples(
    st.floats(0.10, 0.25), st.floats(-np.pi + 1e-6, np.pi), st.floats(1e-3, 1.2)
)


@given(lengths_strategy)
def test_tendons_config_tendons_round_trip(lengths):
    cfg = k.tendons_to_config(lengths, D)
    np.testing.assert_allclose(k.config_to_tendons(cfg, D), lengths, rtol=0, atol=1e-12)


@given(config_strategy)
def test_config_tendons_config_round_trip(c):
    cfg = k.Config(*c)
    back = k.tendons_to_config(k.config_to_tendons(cfg, D), D)
    assert back.L == pytest.approx(cfg.L, abs=1e-12)
    assert back.theta == pytest.approx(cfg.theta, abs=1e-9)
    # φ is an angle: compare on the circle.
    assert np.cos(back.phi - cfg.phi) == pytest.approx(1.0, abs=1e-9)


@given(lengths_strategy)
def test_atan2_agrees_with_the_papers_formula_where_it_is_defined(lengths):
    l1, l2, l3 = lengths
    if abs(l2 - l3) < 1e-6:
        return
    paper_phi = np.arctan(np.sqrt(3) / 3 * (l3 + l2 - 2 * l1) / (l2 - l3))
    cfg = k.tendons_to_config(lengths, D)
    # Same line through the origin: equal modulo π (the paper loses the quadrant).
    assert np.sin(cfg.phi - paper_phi) == pytest.approx(0.0, abs=1e-9)


def test_pulling_one_tendon_bends_toward_it():
    rest = 0.17
    for i, beta in enumerate(ManipulatorGeometry().tendon_angles):
        lengths = np.full(3, rest)
        lengths[i] -= 0.01
        cfg = k.tendons_to_config(lengths, D)
        assert np.cos(cfg.phi - beta) == pytest.approx(1.0)
        # Shortening one tendon by Δ: L drops by Δ/3 and θ = 2Δ/(3d) (from eq. (3)).
        assert cfg.L == pytest.approx(rest - 0.01 / 3)
        assert cfg.theta == pytest.approx(2 * 0.01 / (3 * D))
        tip = k.tip_position(cfg, 5)
        assert tip[:2] @ np.array([np.cos(beta), np.sin(beta)]) > 0


def test_straight_limit_is_finite():
    cfg = k.tendons_to_config([0.17, 0.17, 0.17], D)
    assert cfg.theta == 0.0 and np.isfinite(cfg.phi)
    np.testing.assert_allclose(k.tip_position(cfg, 7), [0, 0, 0.17])
    frames = k.backbone(cfg, 4)
    assert np.all(np.isfinite(frames))
    np.testing.assert_allclose(frames[:, 2, 3], np.linspace(0, 0.17, 5))
    # Tiny bends approach the straight tube continuously.
    tiny = k.Config(0.17, 1.0, 1e-9)
    np.testing.assert_allclose(k.tip_position(tiny, 7), [0, 0, 0.17], atol=1e-10)


@settings(max_examples=200)
@given(config_strategy, st.integers(1, 40))
def test_closed_form_equals_the_papers_sum(c, n):
    cfg = k.Config(*c)
    np.testing.assert_allclose(k.tip_position(cfg, n), k.tip_position_sum(cfg, n), atol=1e-13)


@given(config_strategy, st.integers(1, 12))
def test_backbone_frames(c, n):
    cfg = k.Config(*c)
    frames = k.backbone(cfg, n)
    assert frames.shape == (n + 1, 4, 4)
    np.testing.assert_allclose(frames[0], np.eye(4), atol=1e-15)
    np.testing.assert_allclose(frames[-1, :3, 3], k.tip_position(cfg, n), atol=1e-13)
    rot = frames[:, :3, :3]
    np.testing.assert_allclose(
        rot @ rot.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12
    )
    np.testing.assert_allclose(np.linalg.det(rot), 1.0, atol=1e-12)
    # Links are rigid and equal: L/n each, and each lies along the mean of its end frames' z.
    links = np.diff(frames[:, :3, 3], axis=0)
    np.testing.assert_allclose(np.linalg.norm(links, axis=-1), cfg.L / n, rtol=1e-12)
    # The tip frame's z-axis is tilted by θ from the base's z toward φ.
    z_tip = frames[-1, :3, 2]
    expected = [
        np.sin(cfg.theta) * np.cos(cfg.phi),
        np.sin(cfg.theta) * np.sin(cfg.phi),
        np.cos(cfg.theta),
    ]
    np.testing.assert_allclose(z_tip, expected, atol=1e-12)


def test_n_links_converge_to_the_arc_quadratically():
    cfg = k.Config(0.17, 0.7, 1.0)
    arc = k.arc_tip_position(cfg)
    # The exact arc, independently: centre of curvature at radius L/θ.
    r = cfg.L / cfg.theta
    radial = r * (1 - np.cos(cfg.theta))
    np.testing.assert_allclose(
        arc, [radial * np.cos(0.7), radial * np.sin(0.7), r * np.sin(cfg.theta)], atol=1e-15
    )
    errors = [np.linalg.norm(k.tip_position(cfg, n) - arc) for n in (2, 4, 8, 16, 32)]
    assert all(b < a for a, b in itertools.pairwise(errors))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    np.testing.assert_allclose(ratios, 4.0, rtol=0.02)  # O(1/n²)


def test_broadcasting_over_leading_axes():
    rng = np.random.default_rng(0)
    lengths = rng.uniform(0.13, 0.17, size=(4, 5, 3))
    cfg = k.tendons_to_config(lengths, D)
    assert cfg.L.shape == cfg.phi.shape == cfg.theta.shape == (4, 5)
    assert k.tip_position(cfg, 5).shape == (4, 5, 3)
    frames = k.backbone(cfg, 5)
    assert frames.shape == (4, 5, 6, 4, 4)
    np.testing.assert_allclose(frames[2, 3], k.backbone(k.Config(*(x[2, 3] for x in cfg)), 5))
    np.testing.assert_allclose(k.config_to_tendons(cfg, D), lengths, atol=1e-12)


def test_sample_workspace_is_repeatable_and_reachable():
    g = ManipulatorGeometry()
    cfg, tips = k.sample_workspace(g, 500, rng=3)
    _cfg2, tips2 = k.sample_workspace(g, 500, rng=3)
    np.testing.assert_array_equal(tips, tips2)
    assert tips.shape == (500, 3)
    lengths = k.config_to_tendons(cfg, g.d)
    assert np.all((lengths >= g.min_tendon_length - 1e-12) & (lengths <= g.rest_length + 1e-12))
    assert np.all(np.linalg.norm(tips, axis=-1) <= g.rest_length + 1e-12)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: k.tendons_to_config([0.17, -0.002, 0.17], D), "-0.002 m for tendon 2"),
        (lambda: k.tendons_to_config([0.17, 0.0, 0.17], D), "tendon 2"),
        (lambda: k.tendons_to_config([0.17, np.nan, 0.17], D), "tendon 2"),
        (lambda: k.tendons_to_config([0.17, 0.17], D), "last axis of 3"),
        (lambda: k.tendons_to_config([0.17, 0.17, 0.17], 0.0), "d .* must be positive"),
        (lambda: k.tendons_to_config([[0.1] * 3, [0.1, 0.1, -1]], D), r"tendon 3 at index \(1,\)"),
        (lambda: k.config_to_tendons(k.Config(0.17, 0.0, 0.17), -1), "d .* must be positive"),
        (lambda: k.config_to_tendons(k.Config(0.03, np.pi / 2, 3.0), D), "tendon 1"),
        (lambda: k.tip_position(k.Config(0.17, 0, 0), 0), "n_links must be an integer >= 1"),
        (lambda: k.tip_position(k.Config(0.17, 0, 0), 2.5), "n_links"),
        (lambda: k.backbone(k.Config(0.17, 0, 0), 0), "n_links"),
        (lambda: k.sample_workspace(n=0), "number of samples"),
        (lambda: k.tendons_to_config([0.17, np.inf, 0.17], D), "must be finite"),
        (lambda: k.tendons_to_config([150.0, 140.0, 130.0], D), "must both be in metres"),
        # three lengths where a Config belongs would be read as L, φ, θ without this
        (lambda: k.tip_position(np.array([0.15, 0.14, 0.13]), 5), "tendons_to_config"),
        (lambda: k.backbone(np.array([0.15, 0.14, 0.13]), 5), "tendons_to_config"),
        (lambda: k.arc_tip_position(k.Config(0.17, np.nan, 0.1)), "phi must be finite"),
        (lambda: k.tip_position(k.Config(-0.17, 0.0, 0.1), 5), "L must be positive"),
        (lambda: k.tip_position(k.Config([0.17, 0.17], 0.0, [0.1, -0.1]), 5), "theta must be ≥ 0"),
        (lambda: ManipulatorGeometry(d=0), "d must be positive"),
        (lambda: ManipulatorGeometry(n_links=0), "n_links"),
        (lambda: ManipulatorGeometry(stroke=0.5), "stroke"),
        (lambda: ManipulatorGeometry(tendon_angles=(0.0, 2.0, 2.0)), "same angle"),
        (lambda: ManipulatorGeometry(tendon_angles=(0.0, 2.0)), "at least 3 angles"),
        (lambda: k.tendons_to_config([0.17] * 4, ManipulatorGeometry()), "last axis of 3"),
        (lambda: ManipulatorGeometry(tendon_angles=(90, 210, 330)), "angles are in radians"),
        (lambda: ManipulatorGeometry(rest_length=np.inf), "rest_length must be positive and"),
    ],
)
def test_bad_input_gives_a_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


@pytest.mark.parametrize("as_array", [False, True])
@pytest.mark.parametrize(
    ("cfg", "message"),
    [
        ((np.inf, 0.0, 0.1), "Config.L must be positive and finite"),
        ((0.0, 0.0, 0.1), "Config.L must be positive and finite"),
        ((0.17, np.inf, 0.1), "Config.phi must be finite"),
        ((0.17, 0.0, np.nan), "Config.theta must be ≥ 0 and finite"),
        ((0.17, 0.0, np.inf), "Config.theta must be ≥ 0 and finite"),
    ],
)
def test_a_bad_config_is_named_whether_one_or_many(cfg, message, as_array):
    """One configuration (checked on floats) and arrays of them say the same."""
    if as_array:
        cfg = tuple(np.array([0.17 if i == 0 else 0.1, v]) for i, v in enumerate(cfg))
    for call in (lambda c: k.tip_position(c, 5), lambda c: k.backbone(c, 5), k.arc_tip_position):
        with pytest.raises(ValueError, match=message):
            call(k.Config(*cfg))


def test_one_sample_gives_the_row_of_many():
    """A live frame's one sample goes through the scalar paths: the rows of a batch,
    straight and bent alike."""
    g = ManipulatorGeometry()
    lengths = np.array([[0.14] * 3, [0.14, 0.14, 0.14 + 1e-12], [0.13, 0.145, 0.15]])
    many = k.tendons_to_config(lengths, g)
    tips, frames = k.tip_position(many, g.n_links), k.backbone(many, g.n_links)
    for i, row in enumerate(lengths):
        one = k.tendons_to_config(row, g)
        np.testing.assert_allclose(tuple(one), [x[i] for x in many], rtol=1e-15, atol=1e-18)
        np.testing.assert_allclose(k.tip_position(one, g.n_links), tips[i], rtol=1e-15, atol=1e-18)
        np.testing.assert_allclose(k.backbone(one, g.n_links), frames[i], rtol=1e-15, atol=1e-18)


# Many links: the closed forms must hold however small θ/(2n) is (issue 11, item 11).
many_links_config = st.tuples(
    st.floats(0.05, 0.30), st.floats(-np.pi, np.pi), st.floats(0.0, np.pi)
)


@settings(max_examples=200)
@given(many_links_config, st.integers(1, 20_000))
def test_closed_form_equals_the_papers_sum_for_many_links(c, n):
    cfg = k.Config(*c)
    np.testing.assert_allclose(k.tip_position(cfg, n), k.tip_position_sum(cfg, n), atol=1e-13)


def _literal_backbone_origins(cfg, n):
    """Origins of the n-link backbone as a running sum of the links of eq. (2)."""
    j = np.arange(1, n + 1)
    angle = (2 * j - 1) * cfg.theta / (2 * n)
    links = (cfg.L / n) * np.stack(
        [np.cos(cfg.phi) * np.sin(angle), np.sin(cfg.phi) * np.sin(angle), np.cos(angle)], axis=-1
    )
    return np.concatenate([np.zeros((1, 3)), np.cumsum(links, axis=0)])


@pytest.mark.parametrize(("theta", "n"), [(1.9, 10_000), (0.8, 4000), (3.0, 30_000), (1e-3, 20)])
def test_backbone_origins_equal_the_running_sum_of_links(theta, n):
    cfg = k.Config(0.1, 0.3, theta)
    frames = k.backbone(cfg, n)
    np.testing.assert_allclose(frames[:, :3, 3], _literal_backbone_origins(cfg, n), atol=1e-13)
    np.testing.assert_allclose(frames[-1, :3, 3], k.tip_position(cfg, n), atol=1e-15)


@pytest.mark.parametrize(
    "cfg",
    [
        k.Config(0.1, 0.3, 1.9),
        k.Config(0.17, -2.0, 0.8),
        k.Config(0.2, 1.0, 3.1),
        k.Config(0.15, 0.5, 1e-3),
    ],
)
def test_n_link_tip_converges_to_the_arc_up_to_a_million_links(cfg):
    L, phi, theta = cfg
    # The constant-curvature arc in closed form: centre of curvature at radius L/θ, with
    # 1 − cos θ written 2 sin²(θ/2) so that a slight bend loses no digits to cancellation.
    r = L / theta
    radial = r * 2 * np.sin(theta / 2) ** 2
    arc = np.array([radial * np.cos(phi), radial * np.sin(phi), r * np.sin(theta)])
    # The n-link tip is the arc's chord scaled by x/sin x, x = θ/(2n) (see the module
    # docstring), so its distance to the arc is |arc|·(x/sin x − 1), which lies between
    # |arc|·x²/6 and |arc|·(x²/6 + x⁴/30) for 0 < x ≤ π/2; plus a few rounding errors of L.
    rounding = 8 * np.finfo(float).eps * L
    for n in [1, 2, 10, 100, 1000, 4000, 10_000, 100_000, 1_000_000]:
        x = theta / (2 * n)
        err = np.linalg.norm(k.tip_position(cfg, n) - arc)
        low = np.linalg.norm(arc) * x * x / 6
        high = np.linalg.norm(arc) * (x * x / 6 + x**4 / 30)
        assert low - rounding <= err <= high + rounding, (n, err, low, high)


# ------------------------------------------------------------------ n tendons (issue 13)


@given(lengths_strategy)
def test_least_squares_eq3_equals_the_papers_closed_form_at_three_tendons(lengths):
    general = k.tendons_to_config(lengths, D)
    paper = k.tendons_to_config_paper(lengths, D)
    assert general.L == pytest.approx(paper.L, abs=1e-14)
    assert general.theta == pytest.approx(paper.theta, abs=1e-11)
    if paper.theta > 1e-9:  # φ is defined only for a bent tube
        assert np.cos(general.phi - paper.phi) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("n", [3, 4, 5, 7])
@given(c=config_strategy)
@settings(max_examples=40)
def test_n_tendons_round_trip_for_even_and_uneven_layouts(n, c):
    from origami_lab.geometry import even_tendon_angles

    cfg = k.Config(*c)
    even = ManipulatorGeometry(tendon_angles=even_tendon_angles(n))
    # an uneven layout: the same holes, each moved by up to 20°
    shift = np.deg2rad(np.linspace(-20, 20, n)) * (np.arange(n) % 2)
    uneven = ManipulatorGeometry(tendon_angles=tuple(np.add(even.tendon_angles, shift)))
    for g in (even, uneven):
        lengths = k.config_to_tendons(cfg, g)
        assert lengths.shape == (n,)
        back = k.tendons_to_config(lengths, g)
        assert back.L == pytest.approx(cfg.L, abs=1e-12)
        assert back.theta == pytest.approx(cfg.theta, abs=1e-9)
        assert np.cos(back.phi - cfg.phi) == pytest.approx(1.0, abs=1e-9)


def test_four_equal_tendons_are_straight_never_nan():
    g = ManipulatorGeometry(tendon_angles=(0.0, np.pi / 2, np.pi, 1.5 * np.pi))
    cfg = k.tendons_to_config(np.full((5, 4), 0.15), g)
    assert np.all(cfg.theta == 0.0) and np.all(cfg.phi == 0.0)
    assert np.all(np.isfinite(k.tip_position(cfg, g.n_links)))
    assert k.tendon_paths(cfg, g).shape == (5, g.n_links + 1, 4, 3)
    _, tips = k.sample_workspace(g, n=50, rng=1)
    assert tips.shape == (50, 3) and np.all(np.isfinite(tips))
