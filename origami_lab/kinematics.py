"""Piecewise-constant-curvature (PCC) kinematics of the origami manipulator.

Three maps, each a function on arrays that broadcast over leading axes:

* joint space → configuration space, eq. (3): n ≥ 3 tendon lengths ``l`` (..., n) [m]
  give ``Config(L, phi, theta)``: arc length L [m], bending direction φ [rad] from +x,
  bending angle θ [rad];
* the inverse, ``l_i = L − d·θ·cos(β_i − φ)`` for tendons at angles β_i;
* configuration space → task space, eq. (2): the tip of ``n`` rigid links approximating
  the arc, and the backbone frames of those links.

The tendons' number and angles β_i come from the geometry
(:attr:`ManipulatorGeometry.tendon_angles`); pass it, or ``d`` alone for the paper's
layout of as many tendons as the lengths have (:func:`~origami_lab.geometry.even_tendon_angles`).
Eq. (3) is solved in its general form: the inverse map is linear in
``(L, d·θ·cos φ, d·θ·sin φ)``, so the configuration is their least-squares fit to the n
lengths. At three tendons 120° apart the fit is exact and equals the paper's closed form
(:func:`tendons_to_config_paper`, kept for teaching and for the test that the two agree).

Departures from the paper's text, all exact rewrites:

* φ uses ``atan2``. The paper's ``tan⁻¹(√3/3 · (l3 + l2 − 2 l1)/(l2 − l3))`` loses the
  quadrant and divides by zero when l2 = l3.
* Eq. (2)'s sums have closed forms, ``Σ_{j=1}^{n} sin((2j−1)a) = sin²(na)/sin a`` and
  ``Σ_{j=1}^{n} cos((2j−1)a) = sin(2na)/(2 sin a)`` with ``a = θ/(2n)``, so the tip is
  ``(L/n)·(sin(θ/2)/sin(θ/2n))·(cos φ sin(θ/2), sin φ sin(θ/2), cos(θ/2))``: the chord
  direction of the arc. :func:`tip_position_sum` keeps the literal sum for teaching and
  testing. As θ → 0 the ratio tends to n and the tube is straight, never NaN. The ratio is
  evaluated as ``n·sinc(θ/2)/sinc(θ/2n)``, to a few ulp for any n (10⁶ links included).

The paper writes the link length as (L + ΔL)/n with L the rest length and ΔL its change;
here ``Config.L`` is the current length (the mean of the tendons), i.e. the paper's L + ΔL.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from origami_lab.geometry import ManipulatorGeometry, check_tendon_angles, even_tendon_angles

_SQRT3 = np.sqrt(3.0)


class Config(NamedTuple):
    """A PCC configuration; fields are arrays that broadcast together.

    Attributes
    ----------
    L : array
        Arc length of the backbone [m] (the paper's L + ΔL).
    phi : array
        Bending direction [rad] from +x toward +y; 0 when straight.
    theta : array
        Bending angle [rad], ≥ 0: the angle between the base and tip normals.
    """

    L: np.ndarray
    phi: np.ndarray
    theta: np.ndarray


def _check_d(d) -> float:
    d = float(d)
    if not d > 0:
        raise ValueError(f"d (distance from backbone to tendon) must be positive, got {d!r} m")
    return d


def _check_n_links(n_links) -> int:
    if isinstance(n_links, bool) or int(n_links) != n_links or n_links < 1:
        raise ValueError(f"n_links must be an integer >= 1, got {n_links!r}")
    return int(n_links)


def _check_positive_tendons(lengths: np.ndarray, what: str) -> None:
    bad = ~(lengths > 0)  # also catches NaN
    if np.any(bad):
        idx = np.argwhere(bad)[0]
        value = lengths[tuple(idx)]
        where = f" at index {tuple(int(i) for i in idx[:-1])}" if lengths.ndim > 1 else ""
        raise ValueError(
            f"{what} must be positive, got {value:.6g} m for tendon {idx[-1] + 1}{where}"
        )


def _config_arrays(cfg) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cfg`` as three float arrays, checked: L > 0, θ ≥ 0, all finite."""
    if isinstance(cfg, np.ndarray) or len(cfg) != 3:
        raise ValueError(
            "cfg must be a Config(L, phi, theta); for tendon lengths, call "
            f"tendons_to_config(lengths, d) first (got {type(cfg).__name__} {np.shape(cfg)})"
        )
    L, phi, theta = (np.asarray(x, dtype=float) for x in cfg)
    checks = (
        ("L", L, L > 0, "positive and finite [m]"),
        ("phi", phi, np.isfinite(phi), "finite [rad]"),
        ("theta", theta, theta >= 0, "≥ 0 and finite [rad]"),
    )
    for name, x, ok, expected in checks:
        bad = ~(ok & np.isfinite(x))
        if np.any(bad):
            value = x[bad].flat[0] if x.ndim else x
            raise ValueError(f"Config.{name} must be {expected}, got {float(value):.6g}")
    return L, phi, theta


def _layout(d, n: int | None, angles=None) -> tuple[float, np.ndarray]:
    """``(d [m], β (n,) [rad])`` from a geometry, or a distance and optional angles.

    ``n`` is the number of tendons the caller has (None: take it from the angles).
    """
    if isinstance(d, ManipulatorGeometry):
        if angles is not None:
            raise ValueError("give the tendon angles in the geometry or as angles=, not both")
        beta = np.asarray(d.tendon_angles)
        d = d.d
    elif angles is None:
        beta = np.asarray(even_tendon_angles(3 if n is None else n))
    else:
        beta = check_tendon_angles(angles)
    if n is not None and len(beta) != n:
        raise ValueError(
            f"tendon lengths need a last axis of {len(beta)} (one per tendon of the "
            f"geometry), got {n}"
        )
    return _check_d(d), beta


@functools.lru_cache(maxsize=32)
def _fit_matrix(beta: tuple[float, ...]) -> np.ndarray:
    """(3, n) least-squares solution of ``l_i = L − a cos β_i − b sin β_i`` for (L, a, b)."""
    b = np.asarray(beta)
    design = np.stack([np.ones_like(b), -np.cos(b), -np.sin(b)], axis=-1)
    return np.linalg.pinv(design)


def tendons_to_config(lengths, d, *, angles=None) -> Config:
    """Tendon lengths → configuration, eq. (3) in its least-squares form, φ by ``atan2``.

    Parameters
    ----------
    lengths : array_like, shape (..., n)
        Lengths of tendons 1 … n [m], all positive, n ≥ 3.
    d : float or ManipulatorGeometry
        Distance from the backbone to each tendon [m], or a geometry, whose ``d`` and
        ``tendon_angles`` are then used.
    angles : array_like (n,), optional
        Tendon angles β_i [rad] from +x when ``d`` is a distance; default
        :func:`~origami_lab.geometry.even_tendon_angles` of n (the paper's layout at n = 3).

    Returns
    -------
    Config
        With ``l_i = L − a cos β_i − b sin β_i``, ``a = d θ cos φ``, ``b = d θ sin φ``,
        (L, a, b) is the least-squares fit to the lengths; ``φ = atan2(b, a)``,
        ``θ = hypot(a, b)/d``. For n evenly spaced tendons this is ``L = mean(l)``,
        ``a = −(2/n) Σ l_i cos β_i``, ``b = −(2/n) Σ l_i sin β_i``; at n = 3 it is the
        paper's ``L = (l1 + l2 + l3)/3``, ``φ = atan2(l2 + l3 − 2 l1, √3 (l2 − l3))``,
        ``θ = 2 √(l1² + l2² + l3² − l1 l2 − l2 l3 − l1 l3) / (3d)``
        (:func:`tendons_to_config_paper`). Arrays of shape ``lengths.shape[:-1]``;
        straight (θ = 0, φ = 0) when all lengths are equal, never NaN.
    """
    lengths = _checked_lengths(lengths)
    d, beta = _layout(d, lengths.shape[-1], angles)
    # Fitted to the deviations from the mean, so that equal lengths give a = b = 0 exactly
    # (the fit's rows for a and b sum to zero only up to rounding): straight, never NaN.
    mean = lengths.mean(axis=-1, keepdims=True)
    L, a, b = np.moveaxis((lengths - mean) @ _fit_matrix(tuple(beta.tolist())).T, -1, 0)
    L = L + mean[..., 0]
    theta = np.hypot(a, b) / d
    _check_turn(theta, d)
    return Config(L, np.arctan2(b, a), theta)


def _checked_lengths(lengths) -> np.ndarray:
    lengths = np.asarray(lengths, dtype=float)
    if lengths.ndim == 0 or lengths.shape[-1] < 3:
        raise ValueError(
            f"tendon lengths need a last axis of 3 or more (one per tendon), "
            f"got shape {lengths.shape}"
        )
    _check_positive_tendons(lengths, "tendon lengths")
    if not np.all(np.isfinite(lengths)):
        raise ValueError(
            f"tendon lengths must be finite, got {lengths[~np.isfinite(lengths)][0]} m"
        )
    return lengths


def _check_turn(theta: np.ndarray, d: float) -> None:
    if np.any(theta > 2 * np.pi):  # more than a full turn: a unit slip, not a bend
        raise ValueError(
            f"these tendon lengths bend the tube by θ = {float(np.max(theta)):.4g} rad, more "
            f"than a full turn, with d = {d:g} m: lengths and d must both be in metres"
        )


def tendons_to_config_paper(lengths, d: float) -> Config:
    """The paper's closed form of eq. (3), for three tendons at 90°, 210°, 330° only.

    ``L = (l1 + l2 + l3)/3``; ``φ = atan2(l2 + l3 − 2 l1, √3 (l2 − l3))``;
    ``θ = 2 √(l1² + l2² + l3² − l1 l2 − l2 l3 − l1 l3) / (3d)``. For teaching and for the
    test that :func:`tendons_to_config` reduces to it.
    """
    d = _check_d(d)
    lengths = _checked_lengths(lengths)
    if lengths.shape[-1] != 3:
        raise ValueError(f"the paper's eq. (3) takes 3 tendon lengths, got shape {lengths.shape}")
    l1, l2, l3 = lengths[..., 0], lengths[..., 1], lengths[..., 2]
    L = (l1 + l2 + l3) / 3.0
    phi = np.arctan2(l2 + l3 - 2.0 * l1, _SQRT3 * (l2 - l3))
    # The radicand is ½Σ(l_i − l_j)² ≥ 0; written that way it cannot go negative by rounding.
    q = 0.5 * ((l1 - l2) ** 2 + (l2 - l3) ** 2 + (l3 - l1) ** 2)
    theta = 2.0 * np.sqrt(q) / (3.0 * d)
    _check_turn(theta, d)
    return Config(L, phi, theta)


def config_to_tendons(cfg: Config, d, *, angles=None) -> np.ndarray:
    """Configuration → tendon lengths, ``l_i = L − d·θ·cos(β_i − φ)``.

    Parameters
    ----------
    cfg : Config
        Arc length [m], bending direction [rad], bending angle [rad].
    d : float or ManipulatorGeometry
        Distance from the backbone to each tendon [m], or a geometry (its ``d`` and
        ``tendon_angles``).
    angles : array_like (n,), optional
        Tendon angles β_i [rad] when ``d`` is a distance; default the paper's three.

    Returns
    -------
    ndarray, shape (..., n)
        Tendon lengths [m].

    Raises
    ------
    ValueError
        If the configuration would need a tendon of non-positive length.
    """
    d, beta = _layout(d, None, angles)
    L, phi, theta = (np.asarray(x, dtype=float) for x in cfg)
    lengths = L[..., None] - d * theta[..., None] * np.cos(beta - phi[..., None])
    _check_positive_tendons(lengths, "this configuration needs tendon lengths that")
    return lengths


def _sin_ratio(k, a):
    """``sin(k·a)/sin(a)`` [1], accurate to a few ulp, and k (its limit) at a = 0.

    Written as ``k·sinc(k·a)/sinc(a)``, an exact identity, so that the only series is the
    one inside :func:`_sinc`, chosen on the size of each sinc's own argument (k·a and a
    separately). A series chosen on ``a`` alone, as before, is wrong when k is large:
    with a = θ/(2n) small but k·a = θ/2 of order one, ``k(1 − (k² − 1)a²/6)`` misses the
    O((ka)⁴) terms, 6.6e-4 m at n = 10⁴ links and θ = 1.9 (issue 11, item 11).
    Valid for |a| < π (the ratio's poles are at a = ±π); callers pass a = θ/(2n).
    """
    a = np.asarray(a, dtype=float)
    return k * _sinc(k * a) / _sinc(a)


def tip_position(cfg: Config, n_links: int) -> np.ndarray:
    """Tip position of the n-link model, eq. (2), in closed form.

    Parameters
    ----------
    cfg : Config
        Arc length L [m], direction φ [rad], bending angle θ [rad].
    n_links : int
        Number of rigid links n ≥ 1. As n grows the tip tends to the exact arc's,
        ``(L/θ)·((1 − cos θ) cos φ, (1 − cos θ) sin φ, sin θ)``.

    Returns
    -------
    ndarray, shape (..., 3)
        Tip position [m] in the base frame (z along the straight tube).
    """
    n = _check_n_links(n_links)
    L, phi, theta = _config_arrays(cfg)
    half = 0.5 * theta
    chord = (L / n) * _sin_ratio(n, half / n)
    s = chord * np.sin(half)
    return np.stack([s * np.cos(phi), s * np.sin(phi), chord * np.cos(half)], axis=-1)


def tip_position_sum(cfg: Config, n_links: int) -> np.ndarray:
    """Eq. (2) written as the paper's sum over links (slow; for teaching and tests)."""
    n = _check_n_links(n_links)
    L, phi, theta = (np.asarray(x, dtype=float)[..., None] for x in cfg)
    j = np.arange(1, n + 1)
    angle = (2 * j - 1) * theta / (2 * n)
    sum_sin = np.sin(angle).sum(axis=-1)
    sum_cos = np.cos(angle).sum(axis=-1)
    link = L[..., 0] / n
    return np.stack(
        [
            link * np.cos(phi[..., 0]) * sum_sin,
            link * np.sin(phi[..., 0]) * sum_sin,
            link * sum_cos,
        ],
        axis=-1,
    )


def arc_tip_position(cfg: Config) -> np.ndarray:
    """Tip of the exact constant-curvature arc [m], shape (..., 3); eq. (2) as n → ∞.

    ``(L/θ)·((1 − cos θ) cos φ, (1 − cos θ) sin φ, sin θ)``, written through the chord
    ``2 L sin(θ/2)/θ`` so that it is finite at θ = 0.
    """
    L, phi, theta = _config_arrays(cfg)
    half = 0.5 * theta
    chord = L * _sinc(half)
    s = chord * np.sin(half)
    return np.stack([s * np.cos(phi), s * np.sin(phi), chord * np.cos(half)], axis=-1)


#: Below this |x|, sinc uses its series 1 − x²/6. The first omitted term bounds the
#: truncation error: |sinc(x) − (1 − x²/6)| ≤ x⁴/120 < 1.2e-18, under a tenth of an ulp of
#: sinc(x) ≈ 1 (ulp 2.2e-16). Above it, sin(x)/x has no cancellation and is within
#: about 1 ulp (sin is correctly rounded to within an ulp, and so is the division).
_SINC_SERIES_BELOW = 1e-4


def _sinc(x):
    """sin(x)/x [1] with its limit 1 at 0 (numpy's sinc is normalized by π).

    The series is chosen on the size of x itself; see ``_SINC_SERIES_BELOW`` for the
    truncation error's bound.
    """
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SINC_SERIES_BELOW
    safe = np.where(small, 1.0, x)
    return np.where(small, 1.0 - x * x / 6.0, np.sin(safe) / safe)


def backbone(cfg: Config, n_links: int) -> np.ndarray:
    """Homogeneous frames of the n-link backbone.

    Frame 0 is the base (identity); frame j sits at the end of link j and is turned by
    j·θ/n about the axis ``(−sin φ, cos φ, 0)``, i.e. tilted toward φ with no torsion.
    Link j points at angle (2j − 1)θ/(2n) from z, as in eq. (2), so the last origin is
    :func:`tip_position`.

    Parameters
    ----------
    cfg : Config
        Arc length L [m], direction φ [rad], bending angle θ [rad].
    n_links : int
        Number of rigid links n ≥ 1.

    Returns
    -------
    ndarray, shape (..., n_links + 1, 4, 4)
        Frames; translations in metres.
    """
    n = _check_n_links(n_links)
    L, phi, theta = (x[..., None] for x in _config_arrays(cfg))
    j = np.arange(n + 1)
    a = theta / (2 * n)  # half the joint angle
    alpha = 2 * a * j  # tilt of frame j
    # Origin j: (L/n)·(sin(ja)/sin a)·(cos φ sin(ja), sin φ sin(ja), cos(ja)).
    reach = (L / n) * _sin_ratio(j, a)
    sp, cp = np.sin(phi), np.cos(phi)
    s = reach * np.sin(j * a)
    origin = np.stack([s * cp, s * sp, reach * np.cos(j * a)], axis=-1)
    # Rotation by alpha about k = (−sin φ, cos φ, 0) (Rodrigues), = Rz(φ)·Ry(alpha)·Rz(−φ).
    ca, sa = np.cos(alpha), np.sin(alpha)
    one = 1.0 - ca
    shape = np.broadcast_shapes(origin.shape[:-1])
    frames = np.zeros((*shape, 4, 4))
    frames[..., 0, 0] = ca + sp * sp * one
    frames[..., 0, 1] = -sp * cp * one
    frames[..., 0, 2] = cp * sa
    frames[..., 1, 0] = -sp * cp * one
    frames[..., 1, 1] = ca + cp * cp * one
    frames[..., 1, 2] = sp * sa
    frames[..., 2, 0] = -cp * sa
    frames[..., 2, 1] = -sp * sa
    frames[..., 2, 2] = ca
    frames[..., :3, 3] = origin
    frames[..., 3, 3] = 1.0
    return frames


def tendon_paths(cfg: Config, geometry: ManipulatorGeometry) -> np.ndarray:
    """Where each tendon passes through each link's frame [m], shape (..., n+1, n_tendons, 3).

    Axis -2 is the tendon, axis -1 is x, y, z: the holes at distance d, carried by the
    :func:`backbone` frames. Summed over the links, the segments between these points
    approach the tendon lengths ``l_i`` of :func:`config_to_tendons` as n grows.
    """
    frames = backbone(cfg, geometry.n_links)
    holes = np.zeros((geometry.n_tendons, 4))
    holes[:, :2] = geometry.tendon_holes
    holes[:, 3] = 1.0
    return np.einsum("...ij,tj->...ti", frames, holes)[..., :3]


def sample_workspace(
    geometry: ManipulatorGeometry | None = None,
    n: int = 10_000,
    rng: np.random.Generator | int | None = None,
) -> tuple[Config, np.ndarray]:
    """Sample the reachable workspace by drawing tendon lengths uniformly.

    Each tendon length is drawn from ``[rest_length − stroke, rest_length]``, the range
    the tube can reach between rest and rings in contact.

    Parameters
    ----------
    geometry : ManipulatorGeometry, optional
        Dimensions; the paper's defaults when omitted.
    n : int
        Number of samples.
    rng : numpy Generator or seed, optional
        Source of randomness, for repeatable samples.

    Returns
    -------
    (Config, ndarray of shape (n, 3))
        The configurations and their tip positions [m] (``geometry.n_tendons`` lengths
        are drawn per sample).
    """
    g = ManipulatorGeometry() if geometry is None else geometry
    if int(n) != n or n < 1:
        raise ValueError(f"n (number of samples) must be an integer >= 1, got {n!r}")
    rng = np.random.default_rng(rng)
    lengths = rng.uniform(g.min_tendon_length, g.rest_length, size=(int(n), g.n_tendons))
    cfg = tendons_to_config(lengths, g)
    return cfg, tip_position(cfg, g.n_links)
