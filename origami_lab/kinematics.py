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

Beyond the paper (issue 14, its next steps):

* **Stacks** of 1–3 modules (:class:`~origami_lab.geometry.StackGeometry`, whose docstring
  gives the tendon routing): a stack's configuration is one ``Config`` with a trailing
  module axis. :func:`stack_frames` composes each module's :func:`segment_transform`;
  :func:`stack_config_to_tendons` and :func:`stack_tendons_to_configs` (solved base up)
  map tendons and configurations; :func:`stack_backbone`, :func:`stack_tendon_paths` and
  :func:`sample_stack_workspace` cover the whole stack. A one-module stack gives the
  single-module functions' results exactly.
* **Tip-space inverse kinematics.** One module in closed form (:func:`tip_to_config`,
  :func:`tip_to_tendons`: the tip lies on the chord at θ/2, for the arc and for eq. (2)'s
  links alike). A stack by damped least squares on the analytic :func:`stack_jacobian`
  under the tendons' travel (:func:`inverse_kinematics`, which says in words why a
  target is out of reach). In the bend coordinates ``(L, θ cos φ, θ sin φ)``
  (:func:`bend_coordinates`) the tip is smooth through the straight tube and the
  tendon lengths are linear (:func:`stack_tendon_matrix`).
* :class:`TipCorrection`: a low-order model of the real tube's departure from PCC,
  fitted to measured tips.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from origami_lab.geometry import (
    ManipulatorGeometry,
    StackGeometry,
    check_tendon_angles,
    even_tendon_angles,
)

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
    if bad.any():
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
    if L.ndim == phi.ndim == theta.ndim == 0:  # one configuration (a live frame): floats
        l, p, t = float(L), float(phi), float(theta)
        if 0 < l < math.inf and -math.inf < p < math.inf and 0 <= t < math.inf:
            return L, phi, theta
    elif (
        ((L > 0) & (L < np.inf)).all()
        and np.isfinite(phi).all()
        and ((theta >= 0) & (theta < np.inf)).all()
    ):  # the same conditions in fewer passes; the loop below says which value is wrong
        return L, phi, theta
    checks = (
        ("L", L, L > 0, "positive and finite [m]"),
        ("phi", phi, np.isfinite(phi), "finite [rad]"),
        ("theta", theta, theta >= 0, "≥ 0 and finite [rad]"),
    )
    for name, x, ok, expected in checks:
        bad = ~(ok & np.isfinite(x))
        if bad.any():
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
    # (the sum over n is np.mean's own arithmetic, without its wrapper)
    mean = lengths.sum(axis=-1, keepdims=True) / lengths.shape[-1]
    fit = (lengths - mean) @ _fit_matrix(tuple(beta.tolist())).T
    L, a, b = fit[..., 0] + mean[..., 0], fit[..., 1], fit[..., 2]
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
    if ((lengths > 0) & (lengths < np.inf)).all():  # the usual case: one pass, no message
        return lengths
    _check_positive_tendons(lengths, "tendon lengths")
    if not np.isfinite(lengths).all():
        raise ValueError(
            f"tendon lengths must be finite, got {lengths[~np.isfinite(lengths)][0]} m"
        )
    return lengths


def _check_turn(theta: np.ndarray, d: float) -> None:
    if (theta > 2 * np.pi).any():  # more than a full turn: a unit slip, not a bend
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
    return _xyz(s * np.cos(phi), s * np.sin(phi), chord * np.cos(half))


def _xyz(x, y, z) -> np.ndarray:
    """``np.stack([x, y, z], axis=-1)`` without its per-call set-up (the same error for
    arrays of different shapes)."""
    shape = np.shape(x)
    if np.shape(y) != shape or np.shape(z) != shape:
        return np.stack([x, y, z], axis=-1)
    out = np.empty((*shape, 3))
    out[..., 0], out[..., 1], out[..., 2] = x, y, z
    return out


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
    return _xyz(s * np.cos(phi), s * np.sin(phi), chord * np.cos(half))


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
    if x.ndim == 0:  # one value (a live frame): no masks
        return 1.0 - x * x / 6.0 if abs(float(x)) < _SINC_SERIES_BELOW else np.sin(x) / x
    small = np.abs(x) < _SINC_SERIES_BELOW
    if not small.any():  # (a bent tube's usual case: no series, no masks)
        return np.sin(x) / x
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
    ja = j * a
    s = reach * np.sin(ja)
    origin = np.stack([s * cp, s * sp, reach * np.cos(ja)], axis=-1)
    frames = np.zeros((*origin.shape[:-1], 4, 4))
    _tilt_into(frames, sp, cp, alpha)
    frames[..., :3, 3] = origin
    frames[..., 3, 3] = 1.0
    return frames


def _tilt_into(frames: np.ndarray, sp, cp, alpha) -> None:
    """Write into ``frames[..., :3, :3]`` the rotation by ``alpha`` about
    k = (−sin φ, cos φ, 0) (Rodrigues), = Rz(φ)·Ry(alpha)·Rz(−φ); ``sp, cp`` = sin φ, cos φ."""
    ca, sa = np.cos(alpha), np.sin(alpha)
    one = 1.0 - ca
    cross = -sp * cp * one  # the matrix is symmetric but for its sin(alpha) terms
    frames[..., 0, 0] = ca + sp * sp * one
    frames[..., 0, 1] = cross
    frames[..., 1, 0] = cross
    frames[..., 1, 1] = ca + cp * cp * one
    frames[..., 2, 2] = ca
    frames[..., 0, 2] = cp * sa
    frames[..., 1, 2] = sp * sa
    frames[..., 2, 0] = -frames[..., 0, 2]
    frames[..., 2, 1] = -frames[..., 1, 2]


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


# ---------------------------------------------------------------------------------------
# Stacks of modules (issue 14). A stack's configuration is one Config whose fields have a
# trailing module axis: ``cfgs.L[..., k]`` is module k's (0-based, base first).
# ---------------------------------------------------------------------------------------


def as_stack(geometry) -> StackGeometry:
    """``geometry`` as a :class:`~origami_lab.geometry.StackGeometry`: a stack is returned
    as it is, one :class:`ManipulatorGeometry` becomes a one-module stack, None the paper's."""
    if geometry is None:
        return StackGeometry()
    if isinstance(geometry, StackGeometry):
        return geometry
    if isinstance(geometry, ManipulatorGeometry):
        return StackGeometry((geometry,))
    raise ValueError(
        f"expected a StackGeometry or ManipulatorGeometry, got {type(geometry).__name__}"
    )


def _stack_configs(cfgs, stack: StackGeometry) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``cfgs`` checked as a stack's: fields with a last axis of ``n_modules``."""
    L, phi, theta = _config_arrays(cfgs)
    L, phi, theta = np.broadcast_arrays(L, phi, theta)
    if L.ndim == 0 or L.shape[-1] != stack.n_modules:
        raise ValueError(
            f"a stack of {stack.n_modules} module(s) needs Config fields with a last axis of "
            f"{stack.n_modules} (one per module), got shape {L.shape}"
        )
    return L, phi, theta


def segment_transform(cfg: Config, n_links: int | None = None) -> np.ndarray:
    """Homogeneous transform (..., 4, 4) from a module's base to its top plate.

    The rotation tilts by θ toward φ with no torsion (as :func:`backbone`'s last frame);
    the translation is the tip of eq. (2)'s ``n_links`` links (:func:`tip_position`), or,
    with ``n_links=None``, of the exact arc (:func:`arc_tip_position`).
    """
    L, phi, theta = np.broadcast_arrays(*_config_arrays(cfg))
    cfg = Config(L, phi, theta)
    origin = arc_tip_position(cfg) if n_links is None else tip_position(cfg, n_links)
    out = np.zeros((*L.shape, 4, 4))
    _tilt_into(out, np.sin(phi), np.cos(phi), theta)
    out[..., :3, 3] = origin
    out[..., 3, 3] = 1.0
    return out


def _plate(stack: StackGeometry) -> np.ndarray:
    p = np.eye(4)
    p[2, 3] = stack.plate_thickness
    return p


def stack_frames(cfgs: Config, geometry, *, arc: bool = False) -> np.ndarray:
    """Frames (..., n_modules + 1, 4, 4) of the stack's base and of each module's top.

    Frame 0 is the base (identity); frame k is module k's top plate: the composition
    ``T_1 · P · T_2 · P ⋯ T_k`` of the modules' :func:`segment_transform` (eq. (2)'s links,
    each module's own ``n_links``; the exact arcs with ``arc=True``) and the plates ``P``
    between them (a translation by ``plate_thickness`` along the local z).
    With one module, frame 1 is :func:`segment_transform` of that module exactly.
    """
    stack = as_stack(geometry)
    L, phi, theta = _stack_configs(cfgs, stack)
    out = np.zeros((*L.shape[:-1], stack.n_modules + 1, 4, 4))
    out[...] = np.eye(4)
    plate = _plate(stack)
    for k, m in enumerate(stack.modules):
        t = segment_transform(
            Config(L[..., k], phi[..., k], theta[..., k]), None if arc else m.n_links
        )
        out[..., k + 1, :, :] = t if k == 0 else out[..., k, :, :] @ plate @ t
    return out


def stack_tip_position(cfgs: Config, geometry, *, arc: bool = False) -> np.ndarray:
    """Tip of the stack [m], shape (..., 3): the origin of :func:`stack_frames`' last frame.

    With one module it equals :func:`tip_position` (or :func:`arc_tip_position`) exactly.
    """
    return stack_frames(cfgs, geometry, arc=arc)[..., -1, :3, 3]


def stack_backbone(cfgs: Config, geometry) -> np.ndarray:
    """Link frames over the whole stack, shape (..., 1 + Σ n_links, 4, 4).

    Frame 0 is the base; then module 1's :func:`backbone` frames 1 … n_1, module 2's
    frames 1 … n_2 carried by module 1's top (and the plate: with a plate, module k's
    first link starts ``plate_thickness`` above module k − 1's top), and so on. With one
    module it equals :func:`backbone` exactly.
    """
    stack = as_stack(geometry)
    L, phi, theta = _stack_configs(cfgs, stack)
    tops = stack_frames(cfgs, stack)
    plate = _plate(stack)
    parts = []
    for k, m in enumerate(stack.modules):
        local = backbone(Config(L[..., k], phi[..., k], theta[..., k]), m.n_links)
        if k == 0:
            parts.append(local)
        else:
            base = tops[..., k, :, :] @ plate
            parts.append(base[..., None, :, :] @ local[..., 1:, :, :])
    return np.concatenate(parts, axis=-3)


def stack_tendon_paths(cfgs: Config, geometry) -> np.ndarray:
    """Where each tendon of the stack passes through each frame of :func:`stack_backbone`
    [m], shape (..., 1 + Σ n_links, n_tendons, 3); NaN in the frames above a tendon's end.

    A tendon sits at its own angle β and radius (its module's ``d``) in every frame it
    passes (the routing of :class:`~origami_lab.geometry.StackGeometry`). With one module
    this is :func:`tendon_paths`.
    """
    stack = as_stack(geometry)
    frames = stack_backbone(cfgs, stack)
    beta = np.asarray(stack.tendon_angles)
    r = np.asarray(stack.tendon_radii)
    holes = np.zeros((stack.n_tendons, 4))
    holes[:, 0], holes[:, 1], holes[:, 3] = r * np.cos(beta), r * np.sin(beta), 1.0
    out = np.einsum("...ij,tj->...ti", frames, holes)[..., :3]
    ends = np.cumsum([m.n_links for m in stack.modules])  # last frame of each module
    last = ends[np.asarray(stack.tendon_module)]
    above = np.arange(frames.shape[-3])[:, None] > last[None, :]
    return np.where(above[..., None], np.nan, out)


def stack_tendon_matrix(geometry) -> tuple[np.ndarray, np.ndarray]:
    """The stack's tendon lengths as a linear map of its bend coordinates.

    Returns ``(A, c)``, A of shape (n_tendons, 3·n_modules) and c (n_tendons,), with
    ``lengths = A @ q + c`` for ``q = (L_1, u_1, v_1, L_2, u_2, v_2, …)``,
    ``u = θ cos φ``, ``v = θ sin φ`` (:func:`bend_coordinates`): a tendon ending at module
    k's top spans ``L_m − r (u_m cos β + v_m sin β)`` in each module m ≤ k, and
    ``c = (k − 1)·plate_thickness`` of plates.
    """
    stack = as_stack(geometry)
    A = np.zeros((stack.n_tendons, 3 * stack.n_modules))
    beta = np.asarray(stack.tendon_angles)
    r = np.asarray(stack.tendon_radii)
    for t, k in enumerate(stack.tendon_module):
        for m in range(k + 1):
            A[t, 3 * m : 3 * m + 3] = 1.0, -r[t] * np.cos(beta[t]), -r[t] * np.sin(beta[t])
    c = np.asarray(stack.tendon_module, dtype=float) * stack.plate_thickness
    return A, c


def bend_coordinates(cfgs: Config) -> np.ndarray:
    """Configuration(s) → ``q`` (..., 3·M): ``(L, θ cos φ, θ sin φ)`` per module, in order.

    Unlike (φ, θ), these are smooth through the straight tube, and the tendon lengths
    are linear in them (:func:`stack_tendon_matrix`). The fields' last axis is the module
    axis; a one-module Config of scalars gives (3,).
    """
    L, phi, theta = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in cfgs))
    if L.ndim == 0:
        L, phi, theta = L[None], phi[None], theta[None]
    q = np.stack([L, theta * np.cos(phi), theta * np.sin(phi)], axis=-1)
    return q.reshape(*q.shape[:-2], -1)


def config_from_coordinates(q) -> Config:
    """Inverse of :func:`bend_coordinates`: ``q`` (..., 3·M) → Config with fields (..., M).

    φ = 0 where the module is straight, never NaN.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] % 3:
        raise ValueError(
            f"bend coordinates need a last axis of 3 per module (L, u, v), got shape {q.shape}"
        )
    q = q.reshape(*q.shape[:-1], -1, 3)
    L, u, v = q[..., 0], q[..., 1], q[..., 2]
    return Config(L, np.arctan2(v, u), np.hypot(u, v))


def stack_config_to_tendons(cfgs: Config, geometry) -> np.ndarray:
    """The stack's configurations → its tendon lengths [m], shape (..., n_tendons).

    Tendon t, ending at module k's top at angle β and radius r:
    ``l = Σ_{m ≤ k} (L_m − r θ_m cos(β − φ_m)) + (k − 1)·plate_thickness``
    (the routing of :class:`~origami_lab.geometry.StackGeometry`). With one module this
    is :func:`config_to_tendons`.

    Raises
    ------
    ValueError
        If a tendon would need a non-positive length.
    """
    stack = as_stack(geometry)
    L, phi, theta = _stack_configs(cfgs, stack)
    beta = np.asarray(stack.tendon_angles)
    r = np.asarray(stack.tendon_radii)
    owner = np.asarray(stack.tendon_module)
    # Segment of every tendon in every module (..., M, n_tendons), kept where m ≤ owner.
    seg = L[..., :, None] - r * theta[..., :, None] * np.cos(beta - phi[..., :, None])
    spans = np.arange(stack.n_modules)[:, None] <= owner[None, :]
    lengths = np.where(spans, seg, 0.0).sum(axis=-2) + owner * stack.plate_thickness
    _check_positive_tendons(lengths, "this configuration needs tendon lengths that")
    return lengths


def stack_tendons_to_configs(lengths, geometry) -> Config:
    """The stack's tendon lengths [m] (..., n_tendons) → its configurations, base up.

    Module 1 comes from its own tendons by eq. (3) (:func:`tendons_to_config`). For each
    module above, the lower modules' share of its tendons (their arcs at each tendon's
    angle and radius, and the plates) is subtracted, and eq. (3) is applied to what is
    left, the tendons' segments in that module.

    Assumption: the tendons passing through a module are taut and follow its arc at
    their hole's radius (PCC in every module, no slack, no stretch), so each module's
    configuration, once known, fixes the passing tendons' share exactly.

    Returns
    -------
    Config
        Fields of shape (..., n_modules). With one module, :func:`tendons_to_config`'s
        values with a trailing axis of 1.
    """
    stack = as_stack(geometry)
    lengths = _checked_lengths(lengths)
    if lengths.shape[-1] != stack.n_tendons:
        raise ValueError(
            f"tendon lengths need a last axis of {stack.n_tendons} (the stack's tendons, "
            f"module by module), got {lengths.shape[-1]}"
        )
    below = np.zeros(lengths.shape)  # lower modules' share of each tendon
    owner = np.asarray(stack.tendon_module)
    beta = np.asarray(stack.tendon_angles)
    r = np.asarray(stack.tendon_radii)
    Ls, phis, thetas = [], [], []
    for k, m in enumerate(stack.modules):
        own = stack.module_tendons(k)
        seg = lengths[..., own] - below[..., own] - k * stack.plate_thickness
        if np.any(~(seg > 0)):
            bad = tuple(np.argwhere(~(seg > 0))[0])
            have = float(lengths[..., own][bad]) * 1e3
            taken = float(below[..., own][bad] + k * stack.plate_thickness) * 1e3
            raise ValueError(
                f"tendon {own.start + bad[-1] + 1} (module {k + 1}) is {have:.2f} mm long, "
                f"shorter than the {taken:.2f} mm the modules below take of it: lengths "
                "inconsistent with this stack's routing"
            )
        cfg = tendons_to_config(seg, m)
        Ls.append(cfg.L)
        phis.append(cfg.phi)
        thetas.append(cfg.theta)
        upper = owner > k
        share = cfg.L[..., None] - r * cfg.theta[..., None] * np.cos(beta - cfg.phi[..., None])
        below = below + np.where(upper, share, 0.0)
    return Config(np.stack(Ls, -1), np.stack(phis, -1), np.stack(thetas, -1))


def sample_stack_workspace(
    geometry=None,
    n: int = 10_000,
    rng: np.random.Generator | int | None = None,
) -> tuple[Config, np.ndarray]:
    """Sample the stack's reachable workspace.

    Each module's own segment lengths are drawn uniformly in
    ``[rest_length − stroke, rest_length]`` (module by module from ``rng``); draws whose
    tendons (spanning the modules below) leave their travel
    ``[rest − stroke, rest]`` (:attr:`StackGeometry.min_tendon_lengths`,
    :attr:`~StackGeometry.rest_lengths`) are rejected, so the samples are uniform over the
    reachable set. With one module no draw is rejected and the result equals
    :func:`sample_workspace`'s for the same ``rng``.

    Returns
    -------
    (Config, ndarray of shape (n, 3))
        Configurations with fields (n, n_modules), and the tips [m] (eq. (2) per module).
    """
    stack = as_stack(geometry)
    if int(n) != n or n < 1:
        raise ValueError(f"n (number of samples) must be an integer >= 1, got {n!r}")
    rng = np.random.default_rng(rng)
    A, c = stack_tendon_matrix(stack)
    lo, hi = stack.min_tendon_lengths, stack.rest_lengths
    kept, need, drawn, accepted = [], int(n), 0, 0
    while need > 0:
        # Batches sized on the acceptance so far (all of it with one module; about 12 %
        # with two, 0.5 % with three modules of the paper's: the upper tendons' travel).
        rate = 1.0 if drawn == 0 else max(accepted / drawn, 1e-4)
        batch = need if drawn == 0 else int(min(2**18, max(1024, 1.2 * need / rate)))
        if drawn > 10**8:  # pragma: no cover - a stack whose travel admits almost no bend
            raise ValueError(
                f"the stack's travel admits almost no configuration ({accepted} of {drawn} "
                "draws): check the modules' strokes"
            )
        cfg = [
            tendons_to_config(
                rng.uniform(m.min_tendon_length, m.rest_length, size=(batch, m.n_tendons)), m
            )
            for m in stack.modules
        ]
        cfgs = Config(*(np.stack([x[i] for x in cfg], -1) for i in range(3)))
        lengths = bend_coordinates(cfgs) @ A.T + c
        ok = np.all((lengths >= lo - 1e-12) & (lengths <= hi + 1e-12), axis=-1)
        kept.append(Config(*(x[ok] for x in cfgs)))
        drawn += batch
        accepted += int(ok.sum())
        need -= int(ok.sum())
    cfgs = Config(*(np.concatenate([x[i] for x in kept])[: int(n)] for i in range(3)))
    return cfgs, stack_tip_position(cfgs, stack)


# ---------------------------------------------------------------------------------------
# Jacobian and tip-space inverse kinematics (issue 14).
# ---------------------------------------------------------------------------------------

#: Below this |x| the even functions of :func:`_tau` and :func:`_one_minus_sinc_over_sq`
#: use their series; the first omitted term is under 1e-15 relative there, and above it
#: the direct forms lose at most about 1e-13 to cancellation.
_SERIES_BELOW = 0.1


def _tau(x):
    """``sinc'(x)/x = (cos x − sinc x)/x²`` [1], even, −1/3 at 0."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SERIES_BELOW
    safe = np.where(small, 1.0, x)
    x2 = x * x
    series = -1 / 3 + x2 / 30 - x2 * x2 / 840 + x2**3 / 45360
    return np.where(small, series, (np.cos(safe) - np.sin(safe) / safe) / (safe * safe))


def _one_minus_sinc_over_sq(x):
    """``(1 − sinc x)/x² = (x − sin x)/x³`` [1], even, 1/6 at 0."""
    x = np.asarray(x, dtype=float)
    small = np.abs(x) < _SERIES_BELOW
    safe = np.where(small, 1.0, x)
    x2 = x * x
    series = 1 / 6 - x2 / 120 + x2 * x2 / 5040 - x2**3 / 362880
    return np.where(small, series, (1.0 - np.sin(safe) / safe) / (safe * safe))


def _skew(w: np.ndarray) -> np.ndarray:
    """(..., 3, 3) cross-product matrices of (..., 3) vectors."""
    out = np.zeros((*w.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def _segment_jacobian(L, u, v, n_links: int | None):
    """∂p/∂(L, u, v) (..., 3, 3) of a module's tip p in its base frame, and the right
    Jacobian J_r (..., 3, 3) of its rotation exp([ω]×), ω = (−v, u, 0).

    ``p = L·(g u, g v, h)`` with ``g = ½ sinc²(θ/2)/sinc(θ/2n)``, ``h = sinc θ/sinc(θ/2n)``
    (eq. (2) in closed form; sinc(θ/2n) → 1 for the arc, ``n_links=None``).
    """
    theta = np.hypot(u, v)
    half = 0.5 * theta
    if n_links is None:
        s_n, t_n, inv4n2 = 1.0, 0.0, 0.0
    else:
        a = theta / (2 * n_links)
        s_n, t_n, inv4n2 = _sinc(a), _tau(a), 1.0 / (4 * n_links**2)
    s_h, s_1 = _sinc(half), _sinc(theta)
    g = 0.5 * s_h * s_h / s_n
    h = s_1 / s_n
    # g'(θ)/θ and h'(θ)/θ, from sinc'(x) = x·τ(x).
    G = 0.5 * (s_h * _tau(half) / (2 * s_n) - s_h * s_h * t_n * inv4n2 / (s_n * s_n))
    H = _tau(theta) / s_n - s_1 * t_n * inv4n2 / (s_n * s_n)
    dp = np.zeros((*np.shape(theta), 3, 3))
    dp[..., 0, 0], dp[..., 1, 0], dp[..., 2, 0] = g * u, g * v, h
    dp[..., 0, 1] = L * (g + u * u * G)
    dp[..., 1, 1] = L * u * v * G
    dp[..., 2, 1] = L * u * H
    dp[..., 0, 2] = L * u * v * G
    dp[..., 1, 2] = L * (g + v * v * G)
    dp[..., 2, 2] = L * v * H
    w = np.stack([-v, u, np.zeros_like(u)], axis=-1)
    K = _skew(w)
    a_coef = 0.5 * s_h * s_h  # (1 − cos θ)/θ²
    b_coef = _one_minus_sinc_over_sq(theta)  # (θ − sin θ)/θ³
    jr = np.eye(3) - a_coef[..., None, None] * K + b_coef[..., None, None] * (K @ K)
    return dp, jr


#: ∂ω/∂(L, u, v) for ω = (−v, u, 0).
_DOMEGA = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])


def stack_jacobian(cfgs: Config, geometry, *, arc: bool = False) -> np.ndarray:
    """Analytic Jacobian of the stack's tip, ∂tip/∂q, shape (..., 3, 3·n_modules).

    ``q`` are the bend coordinates of :func:`bend_coordinates`, ``(L_m, θ_m cos φ_m,
    θ_m sin φ_m)`` per module, smooth through the straight tube. Module m contributes
    ``R_{B_m}·∂p_m/∂q_m − R_{F_m}·[r_m]×·J_r(ω_m)·∂ω_m/∂q_m``: its tip p_m moving in its
    base frame B_m, and its rotation exp([ω_m]×), ω_m = (−v_m, u_m, 0), swinging the part
    of the stack above it, r_m, the tip seen from its top frame F_m. The tendon-space
    Jacobian is this times :func:`stack_coordinates_from_tendons`' matrix (tendon lengths
    are linear in q).
    """
    stack = as_stack(geometry)
    frames = stack_frames(cfgs, stack, arc=arc)
    q = bend_coordinates(Config(*_stack_configs(cfgs, stack)))
    tip = frames[..., -1, :3, 3]
    plate = _plate(stack)
    cols = []
    for k, m in enumerate(stack.modules):
        L, u, v = q[..., 3 * k], q[..., 3 * k + 1], q[..., 3 * k + 2]
        dp, jr = _segment_jacobian(L, u, v, None if arc else m.n_links)
        base = frames[..., k, :, :] @ plate if k else frames[..., k, :, :]
        top = frames[..., k + 1, :, :]
        r = np.einsum("...ji,...j->...i", top[..., :3, :3], tip - top[..., :3, 3])
        turn = -top[..., :3, :3] @ _skew(r) @ jr @ _DOMEGA
        cols.append(base[..., :3, :3] @ dp + turn)
    return np.concatenate(cols, axis=-1)


def stack_coordinates_from_tendons(geometry) -> tuple[np.ndarray, np.ndarray]:
    """The base-up solve of :func:`stack_tendons_to_configs` as a linear map.

    Returns ``(P, p)``, P of shape (3·n_modules, n_tendons), with
    ``bend_coordinates(stack_tendons_to_configs(l)) = P @ l + p``. For modules of three
    tendons, P is the inverse of :func:`stack_tendon_matrix`'s A.
    """
    stack = as_stack(geometry)
    A, c = stack_tendon_matrix(stack)
    P = np.zeros((3 * stack.n_modules, stack.n_tendons))
    p = np.zeros(3 * stack.n_modules)
    for k, m in enumerate(stack.modules):
        own = stack.module_tendons(k)
        fit = _fit_matrix(tuple(m.tendon_angles))  # (L, a, b) from own segments
        fit = fit * np.array([1.0, 1.0 / m.d, 1.0 / m.d])[:, None]  # (L, u, v)
        # segments = l_own − A[own, :3k] q_lower − c_own
        below = A[own, : 3 * k]
        rows = slice(3 * k, 3 * k + 3)
        sel = np.zeros((len(range(*own.indices(stack.n_tendons))), stack.n_tendons))
        sel[:, own] = np.eye(sel.shape[0])
        P[rows] = fit @ (sel - below @ P[: 3 * k])
        p[rows] = fit @ (-below @ p[: 3 * k] - c[own])
    return P, p


def tip_to_config(tip, n_links: int | None = None) -> Config:
    """One module's configuration that puts its tip at ``tip`` [m], in closed form.

    The tip of the arc, and of eq. (2)'s n links, lies along the chord at θ/2 from z in
    the plane φ (:func:`tip_position`), so ``φ = atan2(y, x)``,
    ``θ = 2·atan2(√(x² + y²), z)``, and the chord's length ``c = |tip|`` gives
    ``L = c / sinc(θ/2)`` for the arc (``n_links=None``) or
    ``L = c·sinc(θ/2n) / sinc(θ/2)`` for n links. Exact; θ ∈ [0, 2π), φ = 0 on the axis.

    Parameters
    ----------
    tip : array_like (..., 3)
        Target tip positions [m] in the base frame, not at the base itself.
    n_links : int, optional
        The n of eq. (2); None for the exact arc.

    Returns
    -------
    Config
        Fields of shape ``tip.shape[:-1]``. Whether the tendons can reach it is a
        separate question (:func:`inverse_kinematics`, :func:`config_to_tendons`).
    """
    tip = np.asarray(tip, dtype=float)
    if tip.ndim == 0 or tip.shape[-1] != 3:
        raise ValueError(f"tip positions need a last axis of 3 (x, y, z) [m], got {tip.shape}")
    if not np.all(np.isfinite(tip)):
        raise ValueError(f"tip positions must be finite, got {tip[~np.isfinite(tip)][0]} m")
    x, y, z = tip[..., 0], tip[..., 1], tip[..., 2]
    r = np.hypot(x, y)
    chord = np.linalg.norm(tip, axis=-1)
    if np.any(~(chord > 0)):
        raise ValueError("a tip target at the base (0, 0, 0) has no configuration")
    below = (r == 0) & (z < 0)
    if np.any(below):
        raise ValueError(
            f"a tip target straight below the base (0, 0, {z[below].flat[0]:g}) m has no "
            "constant-curvature configuration: an arc reaches it only as θ → 2π, with an "
            "endless length; a tube stands on its base, so aim above it"
        )
    theta = 2.0 * np.arctan2(r, z)
    L = chord / _sinc(0.5 * theta)
    if n_links is not None:
        L = L * _sinc(theta / (2 * _check_n_links(n_links)))
    return Config(L, np.where(r > 0, np.arctan2(y, x), 0.0), theta)


def tip_to_tendons(tip, geometry=None, *, arc: bool = False) -> np.ndarray:
    """One module's tendon lengths [m] (..., n_tendons) that put its tip at ``tip`` [m]
    (..., 3): :func:`tip_to_config` (eq. (2)'s links, or the arc with ``arc=True``) then
    :func:`config_to_tendons`. Exact and vectorized; whether the lengths are within the
    travel is not checked here (:func:`inverse_kinematics` says why not)."""
    g = ManipulatorGeometry() if geometry is None else geometry
    if not isinstance(g, ManipulatorGeometry):
        raise ValueError(f"tip_to_tendons is for one module, got {type(g).__name__}")
    return config_to_tendons(tip_to_config(tip, None if arc else g.n_links), g)


@dataclass(frozen=True)
class IKResult:
    """What :func:`inverse_kinematics` found for one tip target.

    Attributes
    ----------
    config : Config
        Per-module configuration, fields of shape (n_modules,).
    lengths : ndarray (n_tendons,)
        Tendon lengths [m] of that configuration, within their travel.
    tip : ndarray (3,)
        The tip it reaches [m].
    target : ndarray (3,)
        The tip asked for [m].
    error : float
        Distance from tip to target [m].
    reachable : bool
        Whether the target was reached within the tolerance.
    reason : str
        Empty when reachable; else why not, in words, and what is nearest.
    iterations : int
        Damped-least-squares steps taken (0 for the closed form).
    """

    config: Config
    lengths: np.ndarray
    tip: np.ndarray
    target: np.ndarray
    error: float
    reachable: bool
    reason: str
    iterations: int


def _limit_rows(stack: StackGeometry):
    """Rows ``C``, offset ``c`` and bounds ``lo, hi`` of the linear limits ``lo ≤ C q + c ≤ hi``
    on the bend coordinates, and a label per row.

    The tendons' travel ``[rest − stroke, rest]``; and for each module above the base, the
    segments of its own tendons in it within the module's own ``[rest − stroke, rest]``
    (a module is never stretched past its rest length, nor pressed past its stroke; the
    base module's segments are its tendons). The same set as
    :func:`sample_stack_workspace`'s.
    """
    A, c = stack_tendon_matrix(stack)
    rows, offs, lo, hi, labels = [A], [c], [stack.min_tendon_lengths], [stack.rest_lengths], []
    for t, k in enumerate(stack.tendon_module):
        labels.append(("tendon", t, k))
    for k, m in enumerate(stack.modules[1:], start=1):
        own = stack.module_tendons(k)
        seg = np.zeros((m.n_tendons, A.shape[1]))
        seg[:, 3 * k : 3 * k + 3] = A[own, 3 * k : 3 * k + 3]
        rows.append(seg)
        offs.append(np.zeros(m.n_tendons))
        lo.append(np.full(m.n_tendons, m.min_tendon_length))
        hi.append(np.full(m.n_tendons, m.rest_length))
        labels += [("segment", t, k) for t in range(own.start, own.stop)]
    return np.vstack(rows), np.concatenate(offs), np.concatenate(lo), np.concatenate(hi), labels


def _qp(H, g, G, h, max_iter: int = 200) -> np.ndarray:
    """``min ½pᵀHp − gᵀp`` s.t. ``G p ≤ h``, from the feasible p = 0 (h ≥ 0), H > 0.

    A primal active-set method (Nocedal & Wright, Alg. 16.3) from an empty working set:
    a constraint joins it only when it blocks a step, so the set stays linearly
    independent even where many limits meet (the stack at rest has every tendon at it).
    """
    n = len(g)
    p = np.zeros(n)
    work: list[int] = []
    for _ in range(max_iter):
        Gw = G[work]
        kkt = np.block([[H, Gw.T], [Gw, np.zeros((len(work), len(work)))]])
        rhs = np.concatenate([g - H @ p, np.zeros(len(work))])
        sol = np.linalg.lstsq(kkt, rhs, rcond=None)[0]
        step, mu = sol[:n], sol[n:]
        if np.linalg.norm(step) <= 1e-15 * (1 + np.linalg.norm(p)):
            if len(work) == 0 or mu.min() >= -1e-14 * (1 + np.abs(mu).max()):
                return p
            work.pop(int(np.argmin(mu)))
            continue
        gs = G @ step
        alpha, block = 1.0, None
        for i in np.flatnonzero(gs > 1e-18):
            if i in work:
                continue
            a = (h[i] - G[i] @ p) / gs[i]
            if a < alpha:
                alpha, block = max(a, 0.0), int(i)
        p = p + alpha * step
        if block is not None:
            work.append(block)
    return p


def _describe_limits(stack, q, C, c, lo, hi, labels) -> list[str]:
    """The limits a configuration sits on, in words."""
    val = C @ q + c
    said = []
    for i, (kind, t, k) in enumerate(labels):
        m = stack.modules[k]
        at_lo, at_hi = val[i] <= lo[i] + 1e-9, val[i] >= hi[i] - 1e-9
        if not (at_lo or at_hi):
            continue
        who = f"tendon {t + 1} (module {k + 1})"
        if kind == "tendon" and at_lo:
            said.append(
                f"{who} at its shortest, {lo[i] * 1e3:.2f} mm (stroke {m.stroke * 1e3:g} mm)"
            )
        elif kind == "tendon":
            said.append(f"{who} at its rest length {hi[i] * 1e3:.2f} mm (a tendon only pulls)")
        elif at_lo:
            said.append(f"module {k + 1} pressed to its stroke along {who}")
        else:
            said.append(f"module {k + 1} at its rest length along {who} (it cannot stretch)")
    return said


def inverse_kinematics(
    target,
    geometry=None,
    *,
    initial: Config | None = None,
    arc: bool = False,
    limits: bool = True,
    tol: float = 1e-9,
    reach_tol: float = 1e-6,
    max_iter: int = 200,
) -> IKResult:
    """Tendon lengths that put the tip at ``target`` [m], within the tendons' travel.

    One module: the closed form of :func:`tip_to_config` (exact, unique); if its tendons
    leave their travel, the target is out of reach, and the nearest reachable tip is found
    as for a stack. A stack (or the fallback): damped least squares on the analytic
    :func:`stack_jacobian` in the bend coordinates, each step
    ``min ‖J Δq − e‖² + λ² ‖A Δq‖²`` (A: :func:`stack_tendon_matrix`, so the damping is on
    the tendons' motion) under the linear limits (each tendon in
    ``[rest − stroke, rest]``, each upper module's segments in its own range), solved by an
    active-set method; λ adapts (Levenberg–Marquardt). Redundant stacks converge to the
    solution nearest ``initial`` in that sense.

    Parameters
    ----------
    target : array_like (3,)
        Tip position asked for [m], base frame.
    geometry : ManipulatorGeometry or StackGeometry, optional
        Default the paper's one module.
    initial : Config, optional
        Starting configuration (fields (n_modules,)), e.g. the previous point of a path;
        default the stack at rest. Moved into the limits if outside them.
    arc : bool
        Exact arcs instead of eq. (2)'s links.
    limits : bool
        False: ignore the tendons' travel (to see what a target would need).
    tol : float
        Tip error [m] at which the iteration stops.
    reach_tol : float
        Tip error [m] above which the target is reported out of reach.
    max_iter : int
        Most damped-least-squares steps.
    """
    stack = as_stack(geometry)
    target = np.asarray(target, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise ValueError(f"target must be a finite tip position (x, y, z) [m], got {target!r}")
    C, c, lo, hi, labels = _limit_rows(stack)
    needed = ""
    if stack.n_modules == 1 and np.linalg.norm(target) > 0:
        m = stack.modules[0]
        cfg = tip_to_config(target, None if arc else m.n_links)
        q = bend_coordinates(cfg)
        lengths = C @ q + c
        over = (lengths < lo - 1e-12) | (lengths > hi + 1e-12)
        if not limits or not over.any():
            return _result(stack, q, target, arc, reach_tol, 0, "")
        i = int(np.argmax(np.maximum(lo - lengths, lengths - hi)))
        side = (
            f"below its shortest {lo[i] * 1e3:.2f} mm (stroke {m.stroke * 1e3:g} mm)"
            if lengths[i] < lo[i]
            else f"above its rest length {hi[i] * 1e3:.2f} mm (a tendon only pulls)"
        )
        needed = f"the arc there needs tendon {i + 1} at {lengths[i] * 1e3:.2f} mm, {side}; "
    q = _feasible_start(stack, initial, C, c, lo, hi)
    q, it = _dls(stack, q, target, arc, C, c, lo, hi, limits, tol, max_iter)
    reason = ""
    tip = stack_tip_position(config_from_coordinates(q), stack, arc=arc)
    err = float(np.linalg.norm(tip - target))
    if err > reach_tol:
        on = _describe_limits(stack, q, C, c, lo, hi, labels) if limits else []
        why = ("limited by " + "; ".join(on)) if on else "no limit is reached: beyond the tube"
        reason = (
            f"Out of reach: {needed}the nearest reachable tip is {err * 1e3:.2f} mm from the "
            f"target, at ({', '.join(f'{x * 1e3:.1f}' for x in tip)}) mm, {why}"
        )
    return _result(stack, q, target, arc, reach_tol, it, reason)


def _feasible_start(stack, initial, C, c, lo, hi) -> np.ndarray:
    rest = np.concatenate([[m.rest_length, 0.0, 0.0] for m in stack.modules])
    if initial is None:
        return rest
    q = bend_coordinates(Config(*_stack_configs(initial, stack)))
    val = C @ q + c
    if np.all((val >= lo - 1e-12) & (val <= hi + 1e-12)):
        return q
    # Toward rest (feasible, the limits are convex) until inside.
    for s in np.linspace(0.0, 1.0, 65)[1:]:
        qs = (1 - s) * q + s * rest
        val = C @ qs + c
        if np.all((val >= lo - 1e-12) & (val <= hi + 1e-12)):
            return qs
    return rest  # pragma: no cover - rest is feasible


def _dls(stack, q, target, arc, C, c, lo, hi, limits, tol, max_iter):
    """Levenberg–Marquardt damped least squares on the bend coordinates, under the limits."""
    A, _ = stack_tendon_matrix(stack)
    D = A.T @ A + 1e-12 * np.eye(len(q))
    G = np.vstack([C, -C])
    lam = 1e-2

    def tip_of(q):
        return stack_tip_position(config_from_coordinates(q), stack, arc=arc)

    e = target - tip_of(q)
    err = float(np.linalg.norm(e))
    it = 0
    for it in range(1, max_iter + 1):
        if err <= tol:
            return q, it - 1
        J = stack_jacobian(config_from_coordinates(q), stack, arc=arc)
        val = C @ q + c
        h = np.concatenate([hi - val, val - lo]).clip(min=0.0)
        improved = False
        while lam < 1e6:
            H = J.T @ J + lam**2 * D
            if limits:
                dq = _qp(H, J.T @ e, G, h)
            else:
                dq = np.linalg.solve(H, J.T @ e)
            q_new = q + dq
            e_new = target - tip_of(q_new)
            err_new = float(np.linalg.norm(e_new))
            if err_new < err:
                q, e, improved = q_new, e_new, err - err_new > 1e-15
                err = err_new
                lam = max(lam / 3, 1e-7)
                break
            lam *= 4
        if not improved:
            return q, it
    return q, it


def _result(stack, q, target, arc, reach_tol, iterations, reason) -> IKResult:
    cfg = config_from_coordinates(q)
    tip = stack_tip_position(cfg, stack, arc=arc)
    A, c = stack_tendon_matrix(stack)
    err = float(np.linalg.norm(tip - target))
    reachable = err <= reach_tol and not reason
    return IKResult(cfg, A @ q + c, tip, target, err, reachable, reason, iterations)


# ---------------------------------------------------------------------------------------
# A fitted correction of the PCC tip (issue 14: the real tube is not exactly PCC).
# ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TipCorrection:
    """A low-order model of how the real tube's tip departs from PCC's, for one module.

    ``tip ≈ tip_position(cfg, n_links) + δ(cfg)`` with, in the bending plane,
    ``δ = L·(Σ_j a_j θ^(2j+1))·(cos φ, sin φ, 0) + L·(Σ_j b_j θ^(2j))·ẑ``: a radial
    term odd in θ and an axial one even in θ, both scaling with the length, as a tube
    whose units share the bend unevenly departs (the same for every φ). ``a`` and ``b``
    are fitted to measured tips (:meth:`fit`, from a motion-capture take); ``b_0`` also
    takes up a bias of the estimated length.

    Parameters
    ----------
    radial : tuple of float
        a_0, a_1, … [1], coefficients of θ, θ³, …
    axial : tuple of float
        b_0, b_1, … [1], coefficients of 1, θ², …
    n_links : int or None
        The model corrected: eq. (2)'s links (default 5, the paper's geometry), None for
        the arc.
    rms : float
        RMS residual of the fit [m] (0 when not fitted).
    """

    radial: tuple[float, ...] = ()
    axial: tuple[float, ...] = ()
    n_links: int | None = 5
    rms: float = 0.0

    def __post_init__(self) -> None:
        for name in ("radial", "axial"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.ndim != 1 or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be finite coefficients [1], got {v!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if self.n_links is not None:
            _check_n_links(self.n_links)

    def _model_tip(self, cfg) -> np.ndarray:
        return arc_tip_position(cfg) if self.n_links is None else tip_position(cfg, self.n_links)

    def offset(self, cfg: Config) -> np.ndarray:
        """δ(cfg) [m], shape (..., 3)."""
        L, phi, theta = _config_arrays(cfg)
        t2 = theta * theta
        rad = L * theta * np.polyval(self.radial[::-1], t2) if self.radial else 0 * L
        ax = L * np.polyval(self.axial[::-1], t2) if self.axial else 0 * L
        return np.stack(np.broadcast_arrays(rad * np.cos(phi), rad * np.sin(phi), ax), -1)

    def tip(self, cfg: Config) -> np.ndarray:
        """The corrected tip [m], shape (..., 3)."""
        return self._model_tip(cfg) + self.offset(cfg)

    def tip_to_config(self, tip, iterations: int = 6) -> Config:
        """The configuration whose corrected tip is ``tip`` [m] (..., 3).

        Fixed-point iteration on the closed form, ``cfg ← tip_to_config(tip − δ(cfg))``:
        δ changes little with cfg (its slope is of the order of δ/θ, a few percent), so
        each step gains more than a digit.
        """
        tip = np.asarray(tip, dtype=float)
        cfg = tip_to_config(tip, self.n_links)
        for _ in range(int(iterations)):
            cfg = tip_to_config(tip - self.offset(cfg), self.n_links)
        return cfg

    @classmethod
    def fit(
        cls, cfg: Config, tips, *, n_links: int | None = 5, radial: int = 2, axial: int = 2
    ) -> TipCorrection:
        """Least-squares fit of ``radial`` + ``axial`` coefficients to measured ``tips``.

        Parameters
        ----------
        cfg : Config
            Estimated configurations, fields (N,).
        tips : (N, 3) array
            Measured tips [m] in the base frame at the same instants (NaN rows skipped).
        n_links : int or None
            The model the correction is for.
        radial, axial : int
            Number of radial and axial coefficients (default 2 each: θ, θ³ and 1, θ²).
        """
        L, phi, theta = (np.ravel(x) for x in _config_arrays(cfg))
        tips = np.asarray(tips, dtype=float).reshape(-1, 3)
        if tips.shape[0] != L.shape[0]:
            raise ValueError(f"need one tip per configuration, got {tips.shape[0]} and {L.size}")
        ok = np.all(np.isfinite(tips), axis=-1)
        if ok.sum() < radial + axial + 2:
            raise ValueError(f"only {int(ok.sum())} measured tips: too few to fit a correction")
        base = cls((), (), n_links)
        L, phi, theta, tips = L[ok], phi[ok], theta[ok], tips[ok]
        res = tips - base._model_tip(Config(L, phi, theta))
        along = res[:, 0] * np.cos(phi) + res[:, 1] * np.sin(phi)
        t2 = theta * theta
        a = np.linalg.lstsq(
            np.stack([L * theta * t2**j for j in range(radial)], -1), along, rcond=None
        )[0]
        b = np.linalg.lstsq(np.stack([L * t2**j for j in range(axial)], -1), res[:, 2], rcond=None)[
            0
        ]
        fitted = cls(tuple(a), tuple(b), n_links)
        rms = float(np.sqrt(np.mean(np.sum((tips - fitted.tip(Config(L, phi, theta))) ** 2, -1))))
        return cls(tuple(a), tuple(b), n_links, rms)
