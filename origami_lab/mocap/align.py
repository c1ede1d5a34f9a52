"""Clock and frame: :func:`align_time` (cross-correlation delay) and :func:`register` (Kabsch).

Also :data:`Y_UP_TO_Z_UP` and :func:`y_up_to_z_up`, from Motive's Y-up frame to a Z-up one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Rotation taking Motive's Y-up frame (x, y up, z) to a Z-up frame: p_zup = M @ p_yup,
#: a +90° turn about x, so (x, y, z) → (x, −z, y). Which horizontal direction is which
#: depends on how the ground plane was set; :func:`register` finds that yaw.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
Y_UP_TO_Z_UP.setflags(write=False)


# --------------------------------------------------------------------------- time alignment


def _resample(t, x, grid):
    """x(t) linearly interpolated on ``grid``; NaN outside t and across NaN gaps."""
    out = np.full((grid.size, x.shape[1]), np.nan)
    idx = np.clip(np.searchsorted(t, grid), 1, t.size - 1)
    inside = (grid >= t[0]) & (grid <= t[-1])
    for k in range(x.shape[1]):
        ok = np.isfinite(x[:, k])
        if ok.sum() < 2:
            continue
        good = inside & ok[idx - 1] & ok[idx]
        good |= inside & np.isin(grid, t[ok])  # a sample exactly on a valid point
        out[good, k] = np.interp(grid[good], t[ok], x[ok, k])
    return out


def _as_signal(t, x, name):
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if t.ndim != 1 or t.size < 3:
        raise ValueError(f"t_{name} must be 1-D with at least 3 samples, got shape {t.shape}")
    if not np.all(np.diff(t) > 0):
        raise ValueError(f"t_{name} must be strictly increasing")
    x2 = x.reshape(t.size, -1) if x.shape[:1] == t.shape else None
    if x2 is None or x.ndim > 2:
        raise ValueError(
            f"x_{name} must have shape (N,) or (N, k) with N = {t.size}, got {x.shape}"
        )
    return t, x2


def _safe_div(num, den):
    return np.divide(num, den, out=np.zeros_like(num), where=den > 0)


def align_time(t_a, x_a, t_b, x_b, max_lag: float, *, dt: float | None = None) -> float:
    r"""Delay of recording b behind recording a [s], by cross-correlation.

    Finds ``lag`` with :math:`x_b(t) \approx x_a(t - \text{lag})`, so ``t_b - lag`` puts b
    on a's clock. Both signals are resampled on one grid of step ``dt``, their means
    removed, and the correlation at each lag is normalized over the samples both have
    (NaN gaps count as missing, not as zero); the peak is refined below one step by a
    parabola through it and its two neighbours.

    Parameters
    ----------
    t_a, t_b : array_like
        Sample times [s], strictly increasing, shapes (N_a,), (N_b,).
    x_a, x_b : array_like
        The same quantity seen by both (a coordinate, a speed …), shape (N,) or (N, k);
        with k > 1 the correlations of the columns are summed. NaN where missing.
    max_lag : float
        Largest delay searched, either sign [s].
    dt : float, optional
        Grid step [s]; default the smaller median sample step.

    Returns
    -------
    float
        The delay [s].

    Raises
    ------
    ValueError
        Bad shapes, no overlap, or a peak at ±max_lag (the true delay may lie beyond).
    """
    t_a, x_a = _as_signal(t_a, x_a, "a")
    t_b, x_b = _as_signal(t_b, x_b, "b")
    if x_a.shape[1] != x_b.shape[1]:
        raise ValueError(
            f"x_a and x_b need the same columns, got {x_a.shape[1]} and {x_b.shape[1]}"
        )
    if not max_lag > 0:
        raise ValueError(f"max_lag must be positive, got {max_lag} s")
    step = dt or min(np.median(np.diff(t_a)), np.median(np.diff(t_b)))
    grid = np.arange(min(t_a[0], t_b[0]), max(t_a[-1], t_b[-1]) + step / 2, step)
    a, b = _resample(t_a, x_a, grid), _resample(t_b, x_b, grid)

    from scipy import signal  # here: a live kernel need not import scipy.signal

    lags = signal.correlation_lags(grid.size, grid.size)
    # Pearson correlation over the valid pairs at each lag: every sum Σ_i f(b[i]) g(a[i − lag])
    # over the pairs both have is one masked cross-correlation (gaps are left out, not zeros).
    sums = {key: np.zeros(lags.size) for key in ("n", "a", "b", "ab", "aa", "bb")}
    for k in range(a.shape[1]):
        ma, mb = np.isfinite(a[:, k]), np.isfinite(b[:, k])
        a0 = np.where(ma, a[:, k] - np.nanmean(a[:, k]), 0.0)
        b0 = np.where(mb, b[:, k] - np.nanmean(b[:, k]), 0.0)
        ma, mb = ma.astype(float), mb.astype(float)
        n = np.rint(signal.correlate(mb, ma))
        sa, sb = signal.correlate(mb, a0), signal.correlate(b0, ma)
        sums["n"] += n
        sums["ab"] += signal.correlate(b0, a0) - _safe_div(sa * sb, n)
        sums["aa"] += signal.correlate(mb, a0**2) - _safe_div(sa**2, n)
        sums["bb"] += signal.correlate(b0**2, ma) - _safe_div(sb**2, n)
    with np.errstate(invalid="ignore", divide="ignore"):
        rho = sums["ab"] / np.sqrt(sums["aa"] * sums["bb"])
    n_min = 0.5 * min(np.isfinite(a).sum(), np.isfinite(b).sum())
    window = np.abs(lags) <= np.ceil(max_lag / step)
    rho[~window | (sums["n"] < max(n_min, 3)) | ~np.isfinite(rho)] = -np.inf
    i = int(np.argmax(rho))
    if not np.isfinite(rho[i]):
        raise ValueError("the two recordings do not overlap enough to be aligned")
    if i == 0 or i == rho.size - 1 or not np.isfinite(rho[i - 1]) or not np.isfinite(rho[i + 1]):
        raise ValueError(
            f"correlation peak at the edge of ±max_lag = {max_lag} s; the delay may be larger"
        )
    y0, y1, y2 = rho[i - 1 : i + 2]
    delta = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
    return float((lags[i] + delta) * step)


# --------------------------------------------------------------------------- registration


@dataclass(frozen=True, eq=False)
class Registration:
    """A similarity transform ``q ≈ scale · R p + t`` from a source to a target frame.

    Attributes
    ----------
    rotation : ndarray
        R, shape (3, 3), a proper rotation (det +1).
    translation : ndarray
        t [m], shape (3,).
    scale : float
        s, 1 unless estimated.
    rms : float
        Root-mean-square residual over the points used [m].
    n_used : int
        Point pairs used (rows without NaN).
    """

    rotation: np.ndarray
    translation: np.ndarray
    scale: float = 1.0
    rms: float = 0.0
    n_used: int = 0

    def apply(self, points) -> np.ndarray:
        """Map source points (..., 3) [m] into the target frame."""
        return self.scale * np.asarray(points) @ self.rotation.T + self.translation


def register(points_src, points_dst, scale: bool = False) -> Registration:
    """Least-squares rotation, translation (and scale) mapping src onto dst.

    Kabsch's rotation (via :meth:`scipy.spatial.transform.Rotation.align_vectors`) of the
    centred point sets, Umeyama's scale ``s = Σ q'·R p' / Σ |p'|²`` when asked, then the
    translation of the centroids. Rows with a NaN in either set are left out.

    Parameters
    ----------
    points_src, points_dst : array_like
        Corresponding points [m], shape (N, 3).
    scale : bool
        Estimate a scale factor too (Umeyama); default a rigid motion (Kabsch).

    Returns
    -------
    Registration

    Raises
    ------
    ValueError
        Shapes differ or are not (N, 3); fewer than 3 valid pairs; collinear points.
    """
    p = np.asarray(points_src, dtype=float)
    q = np.asarray(points_dst, dtype=float)
    if p.shape != q.shape or p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"points must both be (N, 3), got {p.shape} and {q.shape}")
    ok = np.isfinite(p).all(1) & np.isfinite(q).all(1)
    p, q = p[ok], q[ok]
    if len(p) < 3:
        raise ValueError(f"need at least 3 point pairs without NaN, got {len(p)}")
    pc, qc = p - p.mean(0), q - q.mean(0)
    spread = np.linalg.svd(pc, compute_uv=False)
    if spread[1] <= 1e-9 * spread[0]:
        raise ValueError(
            "the source points are collinear; the rotation about their line is unknown"
        )
    from scipy.spatial.transform import Rotation  # here: a live kernel need not import it

    rot = Rotation.align_vectors(qc, pc)[0].as_matrix()
    s = float(np.sum(qc * (pc @ rot.T)) / np.sum(pc**2)) if scale else 1.0
    t = q.mean(0) - s * rot @ p.mean(0)
    residual = s * p @ rot.T + t - q
    rms = float(np.sqrt(np.mean(np.sum(residual**2, axis=1))))
    return Registration(rotation=rot, translation=t, scale=s, rms=rms, n_used=int(ok.sum()))


def y_up_to_z_up(points) -> np.ndarray:
    """Points (..., 3) from Motive's Y-up frame to a Z-up frame with :data:`Y_UP_TO_Z_UP`."""
    return np.asarray(points, dtype=float) @ Y_UP_TO_Z_UP.T
