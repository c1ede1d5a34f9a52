r"""Calibration: from the thread's resistance to the tendon's length.

Three steps of Sec. III-B of Parvaresh et al.:

1. **Linear law** of the free thread, ``R = (ρ/A) l + R_lead`` (:func:`fit_linear`, Fig. 4A).
2. **Force independence** under cyclic load, 3.7281 ± 0.0039 Ω (:func:`force_independence`,
   Fig. 4B).
3. **Length map** of each rig tendon, a cubic in the normalized resistance
   (:func:`fit_length_map`, :class:`LengthMap`, :class:`TendonMaps`, Fig. 4C)::

       l = a + b x + c x² + d x³,    x = normalized resistance

   plus its k-fold cross-validation (:func:`cross_validate`) and the repeatability over
   cycles (:func:`repeatability`, Fig. 4D).

The paper's cubic and its normalization
---------------------------------------
The paper reports a = 0.102, b = −0.172, c = −0.205, d = −0.173 (R² = 0.97,
RMSE = 1.25 mm) but not which normalization of R it used. Checking the candidates
numerically (notebook 03 does it):

* The cubic is monotonic decreasing for every x: ``dl/dx = b + 2cx + 3dx²`` has no real
  root (0.41² < 4 · 0.519 · 0.172).
* Min-max normalization to [0, 1] gives l from 0.102 to −0.448: a negative length in any
  unit, so not that. [−1, 0], [−1, 1] and z-scores give ranges of 140 mm to 2 m, far
  beyond a 30° bend.
* With l in metres and the **fractional resistance drop** ``x = (R0 − R) / R0``
  (R0 = the rest reading, the largest), tendon 2's 9.5–10.5 Ω gives x in [0, 0.095] and
  l from 102 mm down to 83.6 mm: a tendon that shortens as its resistance drops (the
  physical sign), an 18 mm stroke near the 22 mm a 30° PCC bend asks for, and a length
  spread that makes R² = 0.97 and RMSE = 1.25 mm agree (for 18 mm of sinusoidal motion,
  std ≈ 6.5 mm and √(1 − 0.97) · 6.5 mm ≈ 1.1 mm). Over that range the cubic is almost a
  straight line: the c and d terms add under 2 mm.

So the kit's default normalization is ``"drop"`` and :func:`paper_length_map` builds the
paper's cubic that way. What stays inconsistent: 102 mm at rest is not the kit's 152 mm
tube (the paper's l is the tracked edge between markers, whose rest length the text does
not give), and 1 Ω per 18 mm (55 Ω/m) is 2.7 times the free thread's 20.7 Ω/m. The
paper does not explain either; treat its numbers as one rig's calibration, and fit your
own.

Files
-----
:meth:`LengthMap.save` and :meth:`TendonMaps.save` write versioned JSON
(``{"format": ..., "version": 1, ...}``). Loading is as strict as a schema: a missing or
unknown field, a value of the wrong type (a string where numbers belong, ``true`` for a
version), a polynomial of degree above :data:`MAX_DEGREE`, another version, JSON that
is truncated, nested too deep or holds absurd integers, a file over
:data:`MAX_FILE_BYTES`, or a map that is not monotonic over its range raises
:class:`CalibrationFileError` naming the file and the field.
"""

from __future__ import annotations

import json
import math
import numbers
import os
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np

from origami_lab import _json

#: Version of the JSON files this module writes and reads.
FORMAT_VERSION = 1
#: Highest polynomial degree fitted or read; a cubic is the paper's, and a least-squares
#: polynomial beyond about 20 is numerically meaningless.
MAX_DEGREE = 20
#: Largest calibration file read [bytes]; three cubic maps take about 2 kB.
MAX_FILE_BYTES = 1_000_000
_UNITS = {"r": "ohm", "l": "m"}  # what a saved map's "units" field must say
_MAX_X = 1e6
"""Largest |x| = |R − r_center| / |r_scale| a map may give over its r_range: fits give
about 1, and x**20 of a degree-20 map stays far from overflow."""
_MAP_FIELDS = {"normalization", "r_center", "r_scale", "r_range", "coef", "coef_stderr"}
_MAP_FIELDS |= {"r2", "rmse", "n_points", "units"}
_HEADER_FIELDS = {"format", "version"}

#: The paper's cubic a, b, c, d (Sec. III-B), ascending powers; see the module docstring
#: for the normalization ("drop") and units (l in m) that make it plausible.
PAPER_CUBIC = (0.102, -0.172, -0.205, -0.173)
#: The paper's fit quality for that cubic (Sec. III-B): R² and RMSE [m].
PAPER_CUBIC_R2 = 0.97
PAPER_CUBIC_RMSE = 1.25e-3

NORMALIZATIONS = ("drop", "minmax", "none")


class CalibrationFileError(ValueError):
    """A calibration file that cannot be read; the message names the file and field."""

    def __init__(self, path, message: str, field: str | None = None) -> None:
        self.path = str(path)
        self.field = field
        where = f" (field {field!r})" if field else ""
        super().__init__(f"{path}{where}: {message}")


class _FieldError(ValueError):
    """Raised while decoding a dict; re-raised as CalibrationFileError with the file name."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        super().__init__(message)


# ---------------------------------------------------------------------------------------
# input checks


def _as_1d(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    bad = ~np.isfinite(a)
    if np.any(bad):
        raise ValueError(
            f"{name} must be finite, got {a[bad][0]!r} at index {int(np.flatnonzero(bad)[0])}"
        )
    return a


def _pair(x, y, xname: str, yname: str, min_points: int) -> tuple[np.ndarray, np.ndarray]:
    x, y = _as_1d(x, xname), _as_1d(y, yname)
    if x.shape != y.shape:
        raise ValueError(
            f"{xname} and {yname} must have the same shape, got {x.shape} and {y.shape}"
        )
    if x.size < min_points:
        raise ValueError(f"need at least {min_points} points, got {x.size}")
    return x, y


def _check_degree(degree) -> int:
    if (
        isinstance(degree, bool)
        or not isinstance(degree, numbers.Real)
        or not (math.isfinite(degree) and int(degree) == degree and 1 <= degree <= MAX_DEGREE)
    ):
        raise ValueError(f"degree must be an integer in [1, {MAX_DEGREE}], got {degree!r}")
    return int(degree)


def _r2(y, y_fit) -> float:
    ss_tot = np.sum((y - np.mean(y)) ** 2)
    return float(1.0 - np.sum((y - y_fit) ** 2) / ss_tot) if ss_tot > 0 else float("nan")


def _rmse(y, y_fit) -> float:
    return float(np.sqrt(np.mean((y - y_fit) ** 2)))


# ---------------------------------------------------------------------------------------
# 1. linear law of the free thread


@dataclass(frozen=True)
class LinearFit:
    """Least-squares line ``R = slope · l + intercept`` with its uncertainty.

    Attributes
    ----------
    slope, slope_stderr : float
        Resistance per metre ρ/A and its standard error [Ω/m].
    intercept, intercept_stderr : float
        Resistance at zero length (leads and contacts) and its standard error [Ω].
    r2 : float
        Coefficient of determination.
    rmse : float
        Root-mean-square residual [Ω].
    n : int
        Number of points.
    """

    slope: float
    intercept: float
    slope_stderr: float
    intercept_stderr: float
    r2: float
    rmse: float
    n: int

    def __call__(self, length_m) -> np.ndarray:
        """Fitted resistance [Ω] at ``length_m`` [m]."""
        return self.slope * np.asarray(length_m, dtype=float) + self.intercept

    def thread(self, diameter: float = 0.5e-3):
        """The :class:`~origami_lab.thread.ConductiveThread` of this fit.

        Raises ``ValueError`` if the intercept is negative (no physical lead resistance).
        """
        from origami_lab.thread import ConductiveThread

        return ConductiveThread(ohm_per_m=self.slope, lead_ohm=self.intercept, diameter=diameter)


def fit_linear(length, resistance) -> LinearFit:
    """Fit ``R = slope · l + intercept`` to a free-thread measurement (Fig. 4A).

    Parameters
    ----------
    length : (N,) array
        Thread lengths [m], N >= 3.
    resistance : (N,) array
        Measured resistances [Ω].

    Returns
    -------
    LinearFit
        Slope [Ω/m], intercept [Ω], their standard errors, R² and RMSE [Ω]
        (:func:`scipy.stats.linregress`).
    """
    length, resistance = _pair(length, resistance, "length", "resistance", 3)
    if np.ptp(length) == 0:
        raise ValueError(f"lengths are all equal ({length[0]!r} m): the slope is undefined")
    from scipy import stats  # here: a live kernel need not import scipy.stats

    res = stats.linregress(length, resistance)
    fitted = res.slope * length + res.intercept
    return LinearFit(
        slope=float(res.slope),
        intercept=float(res.intercept),
        slope_stderr=float(res.stderr),
        intercept_stderr=float(res.intercept_stderr),
        r2=float(res.rvalue**2),
        rmse=_rmse(resistance, fitted),
        n=int(length.size),
    )


# ---------------------------------------------------------------------------------------
# 2. force independence


@dataclass(frozen=True)
class ForceSummary:
    """Resistance under load: ``mean ± std`` and, if forces were given, the trend.

    Attributes
    ----------
    mean, std : float
        Mean and sample standard deviation [Ω] (paper: 3.7281 ± 0.0039 Ω).
    n : int
        Number of readings.
    slope, slope_stderr : float
        Linear trend dR/dF [Ω/N] and its standard error; NaN without forces.
    p_value : float
        Two-sided p-value of "no trend"; NaN without forces.
    """

    mean: float
    std: float
    n: int
    slope: float = float("nan")
    slope_stderr: float = float("nan")
    p_value: float = float("nan")

    @property
    def relative_std(self) -> float:
        """``std / mean``: the fractional scatter."""
        return self.std / self.mean

    def __str__(self) -> str:
        text = f"R = {self.mean:.4f} ± {self.std:.4f} Ω (n = {self.n})"
        if np.isfinite(self.slope):
            text += f", dR/dF = {self.slope:.2e} ± {self.slope_stderr:.1e} Ω/N"
        return text


def force_independence(r, force=None) -> ForceSummary:
    """Summarize resistance readings taken under a varying load (Fig. 4B).

    Parameters
    ----------
    r : (N,) array
        Resistances [Ω], N >= 3.
    force : (N,) array, optional
        Applied tension [N] at each reading; then the summary also gives the slope
        dR/dF from :func:`scipy.stats.linregress` and its p-value.
    """
    if force is None:
        r = _as_1d(r, "r")
        if r.size < 3:
            raise ValueError(f"need at least 3 points, got {r.size}")
        return ForceSummary(float(r.mean()), float(r.std(ddof=1)), int(r.size))
    force, r = _pair(force, r, "force", "r", 3)
    from scipy import stats

    res = stats.linregress(force, r)
    return ForceSummary(
        float(r.mean()),
        float(r.std(ddof=1)),
        int(r.size),
        float(res.slope),
        float(res.stderr),
        float(res.pvalue),
    )


# ---------------------------------------------------------------------------------------
# 3. the length map


def normalization_params(r, normalization: str = "drop", r0: float | None = None):
    """``(center, scale)`` so that ``x = (R − center) / scale`` for a normalization.

    Parameters
    ----------
    r : array
        Calibration resistances [Ω].
    normalization : {"drop", "minmax", "none"}
        ``"drop"``: fractional drop from the rest reading, ``x = (R0 − R) / R0`` (the
        paper's, see the module docstring); ``"minmax"``: ``x`` in [0, 1] over the
        calibration range; ``"none"``: ``x = R`` in ohms.
    r0 : float, optional
        Rest resistance R0 [Ω] for ``"drop"``; default the largest of ``r``.
    """
    r = np.asarray(r, dtype=float)
    if normalization == "drop":
        r0 = float(np.max(r)) if r0 is None else float(r0)
        if not 0 < r0 < np.inf:
            raise ValueError(f"r0 must be positive and finite, got {r0!r} Ω")
        return r0, -r0
    if r0 is not None:
        raise ValueError(f"r0 is only used by normalization 'drop', not {normalization!r}")
    if normalization == "minmax":
        return float(np.min(r)), float(np.ptp(r))
    if normalization == "none":
        return 0.0, 1.0
    raise ValueError(f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}")


_JSON_TYPES = ((bool, "true"), (str, "a string"), (dict, "an object"), (list, "a list"))


def _json_type(v) -> str:
    """How a JSON value reads in a message: ``true``, ``a string``, ``an object`` …"""
    if v is False:
        return "false"
    if v is None:
        return "null"
    return next((name for kind, name in _JSON_TYPES if isinstance(v, kind)), type(v).__name__)


def _is_number(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _number(v, name: str) -> float:
    """A JSON number as a finite float; anything else (a string, true, null) is refused."""
    if not _is_number(v):
        raise _FieldError(name, f"must be a number, got {_json_type(v)}")
    try:
        out = float(v)
    except OverflowError:
        out = math.inf
    if not math.isfinite(out):
        raise _FieldError(name, f"must be a finite number, got {v!r}")
    return out


def _floats(values, name: str, lo: int, hi: int) -> tuple[float, ...]:
    """A JSON list of ``lo`` to ``hi`` finite numbers, as floats."""
    want = f"a list of {lo} numbers" if lo == hi else f"a list of {lo} to {hi} numbers"
    if not isinstance(values, list):
        raise _FieldError(name, f"must be {want}, got {_json_type(values)}")
    if not lo <= len(values) <= hi:
        raise _FieldError(name, f"must be {want}, got {len(values)}")
    for i, v in enumerate(values):
        if not _is_number(v):
            raise _FieldError(name, f"must be {want}, but item {i} is {_json_type(v)}")
    return tuple(_number(v, f"{name}[{i}]") for i, v in enumerate(values))


def _horner(x, coef):
    """``Σ coef[k] x^k`` by Horner's rule, the arithmetic of numpy's ``polyval`` (same
    numbers), without its per-call set-up; a coefficient may be an array broadcasting
    with ``x`` (one per tendon: :class:`TendonMaps`)."""
    y = coef[-1] + x * 0
    for c in coef[-2::-1]:
        y = c + y * x
    return y


@dataclass(frozen=True)
class LengthMap:
    """Resistance → length: ``l = Σ coef[k] x^k`` with ``x = (R − r_center) / r_scale``.

    Call it on an array of resistances [Ω] of any shape to get lengths [m]. It evaluates
    outside ``r_range`` too (extrapolation); :meth:`in_range` tells which inputs were
    inside the calibration.

    Parameters
    ----------
    coef : sequence of float
        Polynomial coefficients in ascending powers of x [m] (the paper's a, b, c, d).
    r_center, r_scale : float
        Normalization ``x = (R − r_center) / r_scale`` [Ω]; see
        :func:`normalization_params`.
    r_range : (float, float)
        Smallest and largest calibration resistance [Ω].
    normalization : str
        Name of the normalization, for people reading a saved file.
    r2, rmse : float
        Fit quality on the calibration data (RMSE in m); NaN if unknown.
    n_points : int
        Number of calibration points (0 if unknown).
    coef_stderr : sequence of float, optional
        Standard errors of ``coef`` [m].
    """

    coef: tuple[float, ...]
    r_center: float
    r_scale: float
    r_range: tuple[float, float]
    normalization: str = "drop"
    r2: float = float("nan")
    rmse: float = float("nan")
    n_points: int = 0
    coef_stderr: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        coef = tuple(float(c) for c in self.coef)
        if len(coef) < 2 or not all(np.isfinite(coef)):
            raise ValueError(f"coef needs >= 2 finite coefficients (degree >= 1), got {coef!r}")
        if not (np.isfinite(self.r_scale) and self.r_scale != 0):
            raise ValueError(f"r_scale must be finite and non-zero, got {self.r_scale!r} Ω")
        lo, hi = (float(v) for v in self.r_range)
        if not lo < hi:
            raise ValueError(f"r_range must be (low, high) with low < high, got {self.r_range!r}")
        rc, rs = float(self.r_center), float(self.r_scale)
        if not np.isfinite(rc):
            raise ValueError(f"r_center must be finite, got {self.r_center!r} Ω")
        x = (np.array([lo, hi]) - rc) / rs
        if not np.all(np.abs(x) <= _MAX_X):  # (far beyond it the polynomial overflows)
            raise ValueError(
                f"r_center = {rc:.6g} Ω and r_scale = {rs:.6g} Ω put r_range "
                f"({lo:.6g}, {hi:.6g}) Ω at x = ({x[0]:.3g}, {x[1]:.3g}): a normalization "
                f"keeps the fitted range within about ±1 (at most ±{_MAX_X:g})"
            )
        if self.normalization not in NORMALIZATIONS:
            raise ValueError(
                f"normalization must be one of {NORMALIZATIONS}, got {self.normalization!r}"
            )
        object.__setattr__(self, "coef", coef)
        object.__setattr__(self, "r_range", (lo, hi))
        object.__setattr__(self, "r_center", float(self.r_center))
        object.__setattr__(self, "r_scale", float(self.r_scale))
        if self.coef_stderr is not None:
            se = tuple(float(s) for s in self.coef_stderr)
            if len(se) != len(coef):
                raise ValueError(f"coef_stderr needs {len(coef)} values, got {len(se)}")
            object.__setattr__(self, "coef_stderr", se)

    @property
    def degree(self) -> int:
        """Degree of the polynomial."""
        return len(self.coef) - 1

    def normalize(self, r) -> np.ndarray:
        """Normalized resistance ``x`` for resistances ``r`` [Ω]."""
        return (np.asarray(r, dtype=float) - self.r_center) / self.r_scale

    def __call__(self, r) -> np.ndarray:
        """Length [m] for resistance ``r`` [Ω], any shape."""
        return _horner(self.normalize(r), self.coef)

    def slope(self, r) -> np.ndarray:
        """Sensitivity ``dl/dR`` [m/Ω] at ``r`` [Ω]."""
        deriv = np.polynomial.polynomial.polyder(self.coef)
        return _horner(self.normalize(r), tuple(deriv)) / self.r_scale

    def in_range(self, r) -> np.ndarray:
        """True where ``r`` lies inside the calibration range ``r_range``."""
        r = np.asarray(r, dtype=float)
        return (r >= self.r_range[0]) & (r <= self.r_range[1])

    @property
    def l_range(self) -> tuple[float, float]:
        """Lengths [m] at the ends of ``r_range`` (low R, high R)."""
        lo, hi = self(np.asarray(self.r_range))
        return float(lo), float(hi)

    def is_monotonic(self, n: int = 2001) -> bool:
        """Whether l(R) is strictly monotonic over ``r_range`` (checked on ``n`` points)."""
        steps = np.diff(self(np.linspace(*self.r_range, n)))
        return bool(np.all(steps > 0) or np.all(steps < 0))

    # -- files ------------------------------------------------------------------------

    def to_dict(self) -> dict:
        """JSON-ready dict of this map (no format header)."""
        return {
            "normalization": self.normalization,
            "r_center": self.r_center,
            "r_scale": self.r_scale,
            "r_range": list(self.r_range),
            "coef": list(self.coef),
            "coef_stderr": None if self.coef_stderr is None else list(self.coef_stderr),
            "r2": None if np.isnan(self.r2) else self.r2,
            "rmse": None if np.isnan(self.rmse) else self.rmse,
            "n_points": self.n_points,
            "units": dict(_UNITS),
        }

    @classmethod
    def from_dict(cls, d: dict, prefix: str = "") -> LengthMap:
        """Build a map from :meth:`to_dict` output; errors name the field (``prefix`` +)."""
        if not isinstance(d, dict):
            raise _FieldError(prefix.rstrip(".") or "<root>", f"must be an object, got {d!r}")

        unknown = sorted(set(d) - _MAP_FIELDS - (_HEADER_FIELDS if not prefix else set()))
        if unknown:
            raise _FieldError(prefix + unknown[0], f"unknown field {unknown[0]!r}")

        def get(name):
            if name not in d:
                raise _FieldError(prefix + name, "missing field")
            return d[name]

        def optional(name, lo=-math.inf, hi=math.inf):
            v = d.get(name)
            if v is None:
                return float("nan")
            if not _is_number(v):
                raise _FieldError(prefix + name, f"must be a number or null, got {_json_type(v)}")
            out = _number(v, prefix + name)
            if out < lo:
                raise _FieldError(prefix + name, f"must be >= {lo:g}, got {v!r}")
            if out > hi:
                raise _FieldError(prefix + name, f"must be at most {hi:g}, got {v!r}")
            return out

        def n_points():
            v = d.get("n_points")
            v = 0 if v is None else v
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise _FieldError(prefix + "n_points", f"expected a count >= 0, got {v!r}")
            return v

        units = d.get("units", _UNITS)  # files without the field are in the kit's units
        if not isinstance(units, dict):
            raise _FieldError(prefix + "units", f"must be an object, got {_json_type(units)}")
        extra = sorted(set(units) - set(_UNITS))
        if extra:
            raise _FieldError(f"{prefix}units.{extra[0]}", f"unknown field {extra[0]!r}")
        for key, unit in _UNITS.items():
            if units.get(key) != unit:
                raise _FieldError(
                    f"{prefix}units.{key}", f"{units.get(key)!r} not supported, expected {unit!r}"
                )
        coef = _floats(get("coef"), prefix + "coef", 2, MAX_DEGREE + 1)
        stderr = d.get("coef_stderr")
        normalization = get("normalization")
        if normalization not in NORMALIZATIONS:  # a list or an object is not hashable
            raise _FieldError(
                prefix + "normalization",
                f"normalization must be one of {NORMALIZATIONS}, got {normalization!r}",
            )
        fields = {
            "coef": coef,
            "r_center": _number(get("r_center"), prefix + "r_center"),
            "r_scale": _number(get("r_scale"), prefix + "r_scale"),
            "r_range": _floats(get("r_range"), prefix + "r_range", 2, 2),
            "normalization": normalization,
            "r2": optional("r2", hi=1.0),  # negative for a fit worse than the mean
            "rmse": optional("rmse", lo=0.0),
            "n_points": n_points(),
            "coef_stderr": None
            if stderr is None
            else _floats(stderr, prefix + "coef_stderr", len(coef), len(coef)),
        }
        for i, se in enumerate(fields["coef_stderr"] or ()):
            if se < 0:
                raise _FieldError(f"{prefix}coef_stderr[{i}]", f"must be >= 0, got {se!r}")
        try:
            m = cls(**fields)
        except ValueError as e:
            raise _FieldError(prefix.rstrip(".") or "<root>", str(e)) from None
        if not m.is_monotonic():
            lo, hi = m.r_range
            raise _FieldError(
                prefix + "coef",
                f"the map is not monotonic over its range {lo:g}–{hi:g} Ω: "
                "two resistances would give the same length",
            )
        return m

    def save(self, path) -> Path:
        """Write this map as versioned JSON to ``path``; returns the path."""
        _require_monotonic(self, "cannot save")
        return _write(path, "origami_lab.LengthMap", self.to_dict())

    @classmethod
    def load(cls, path) -> LengthMap:
        """Read a map written by :meth:`save`; bad files raise :class:`CalibrationFileError`."""
        d = _read(path, "origami_lab.LengthMap")
        try:
            return cls.from_dict(d)
        except _FieldError as e:
            raise CalibrationFileError(path, str(e), e.field) from None


def _require_monotonic(m: LengthMap, what: str) -> None:
    if not m.is_monotonic():
        lo, hi = m.r_range
        raise ValueError(
            f"{what}: the length map is not monotonic over {lo:g}–{hi:g} Ω "
            f"(coefficients {m.coef}); try a lower degree or more data"
        )


def _write(path, kind: str, body: dict) -> Path:
    path = Path(path)
    doc = {"format": kind, "version": FORMAT_VERSION, **body}
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return path


def _read(path, kind: str) -> dict:
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_FILE_BYTES + 1)
            size = os.fstat(f.fileno()).st_size
    except FileNotFoundError:
        raise CalibrationFileError(path, "no such file") from None
    except IsADirectoryError:
        raise CalibrationFileError(path, "is a folder, not a file") from None
    except OSError as e:
        raise CalibrationFileError(path, f"cannot read it ({e.strerror or e})") from None
    if len(raw) > MAX_FILE_BYTES:
        raise CalibrationFileError(
            path,
            f"{max(size, len(raw)) / 1e6:.1f} MB is not a calibration (at most "
            f"{MAX_FILE_BYTES / 1e6:g} MB; three cubic maps take about 2 kB)",
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise CalibrationFileError(
            path, f"not a text (JSON) file: byte {e.start} is not UTF-8"
        ) from None
    try:
        doc = _json.loads(text)
    except _json.JSONTextError as e:
        raise CalibrationFileError(path, str(e)) from None
    if not isinstance(doc, dict):
        raise CalibrationFileError(path, f"expected a JSON object, got {_json_type(doc)}")
    for name in ("format", "version"):
        if name not in doc:
            raise CalibrationFileError(path, "missing field", name)
    if doc["format"] != kind:
        raise CalibrationFileError(
            path, f"is a {doc['format']!r} file, expected {kind!r}", "format"
        )
    version = doc["version"]
    if isinstance(version, bool) or not isinstance(version, int) or version != FORMAT_VERSION:
        raise CalibrationFileError(
            path,
            f"version {json.dumps(version)} is not supported (this kit reads {FORMAT_VERSION})",
            "version",
        )
    return doc


def fit_length_map(
    r,
    l,
    degree: int = 3,
    *,
    normalization: str = "drop",
    r0: float | None = None,
    require_monotonic: bool = True,
) -> LengthMap:
    """Fit the paper's polynomial ``l = a + b x + c x² + d x³`` (Sec. III-B).

    Parameters
    ----------
    r : (N,) array
        Measured resistances [Ω].
    l : (N,) array
        Tracked tendon lengths [m] at the same instants.
    degree : int
        Polynomial degree (paper: 3). Needs N >= degree + 2 points, so that the
        residual gives the coefficients' uncertainty.
    normalization : {"drop", "minmax", "none"}
        How R becomes x (:func:`normalization_params`); the paper's is ``"drop"``,
        ``x = (R0 − R) / R0``.
    r0 : float, optional
        Rest resistance R0 [Ω] for ``"drop"``; default ``max(r)``.
    require_monotonic : bool
        Raise ``ValueError`` if the fitted map is not monotonic over the data's range
        (a length map must be invertible).

    Returns
    -------
    LengthMap
        With ``r2``, ``rmse`` [m] and ``coef_stderr`` (from :func:`numpy.polyfit`'s
        covariance, scaled by the residual).
    """
    degree = _check_degree(degree)
    r, l = _pair(r, l, "r", "l", degree + 2)
    if np.unique(r).size < degree + 1:
        raise ValueError(
            f"a degree-{degree} fit needs >= {degree + 1} distinct resistances, "
            f"got {np.unique(r).size}"
        )
    center, scale = normalization_params(r, normalization, r0)
    x = (r - center) / scale
    coef_desc, cov = np.polyfit(x, l, degree, cov=True)
    coef = coef_desc[::-1]
    stderr = np.sqrt(np.clip(np.diag(cov), 0.0, None))[::-1]
    fitted = np.polynomial.polynomial.polyval(x, coef)
    m = LengthMap(
        coef=tuple(coef),
        r_center=center,
        r_scale=scale,
        r_range=(float(r.min()), float(r.max())),
        normalization=normalization,
        r2=_r2(l, fitted),
        rmse=_rmse(l, fitted),
        n_points=int(r.size),
        coef_stderr=tuple(stderr),
    )
    if require_monotonic:
        _require_monotonic(m, "fit_length_map")
    return m


def thread_maps(threads, l_range: tuple[float, float], points: int = 50) -> TendonMaps:
    """Length maps that invert each thread's own law ``R = ohm_per_m · l + lead_ohm``
    over ``l_range`` [m]: the best a calibration can do, for simulations that need maps
    without running one (:func:`origami_lab.experiments.calibrate_on_mock` runs one).

    ``threads``: one :class:`~origami_lab.thread.ConductiveThread` per tendon (a plant's
    ``tendons``).
    """
    lo, hi = (float(x) for x in l_range)
    if not 0 < lo < hi:
        raise ValueError(f"l_range must be 0 < low < high [m], got {l_range!r}")
    l = np.linspace(lo, hi, points)
    return TendonMaps(tuple(fit_length_map(t.resistance(l), l, degree=1) for t in threads))


def paper_length_map(r_range: tuple[float, float] = (9.5, 10.5)) -> LengthMap:
    """The paper's cubic (a, b, c, d of Sec. III-B) read as ``x = (R0 − R)/R0``, l in m.

    Parameters
    ----------
    r_range : (float, float)
        The tendon's resistance range [Ω]; R0 is its upper end (the rest reading).
        Default: tendon 2, 9.5–10.5 Ω.

    Notes
    -----
    The normalization is this kit's reading of the paper (see the module docstring):
    it is the only one that gives positive lengths, the physical sign and an
    RMSE/R² consistent with the reported 1.25 mm / 0.97.
    """
    lo, hi = (float(v) for v in r_range)
    return LengthMap(
        coef=PAPER_CUBIC,
        r_center=hi,
        r_scale=-hi,
        r_range=(lo, hi),
        normalization="drop",
        r2=PAPER_CUBIC_R2,
        rmse=PAPER_CUBIC_RMSE,
    )


# ---------------------------------------------------------------------------------------
# cross-validation


@dataclass(frozen=True)
class CrossValidation:
    """Per-fold scores of :func:`cross_validate`.

    Attributes
    ----------
    rmse : (k,) array
        RMSE [m] on each held-out fold.
    r2 : (k,) array
        R² on each held-out fold.
    degree : int
        Polynomial degree that was fitted.
    """

    rmse: np.ndarray
    r2: np.ndarray
    degree: int

    @property
    def k(self) -> int:
        """Number of folds."""
        return int(self.rmse.size)

    @property
    def mean_rmse(self) -> float:
        """RMSE [m] over all held-out points (folds weighted equally)."""
        return float(np.mean(self.rmse))

    def __str__(self) -> str:
        return (
            f"degree {self.degree}, {self.k}-fold CV: RMSE = {self.mean_rmse * 1e3:.3f} ± "
            f"{np.std(self.rmse) * 1e3:.3f} mm, R² = {np.mean(self.r2):.4f}"
        )


def cross_validate(
    r, l, k: int = 5, degree: int = 3, rng=None, *, normalization: str = "drop"
) -> CrossValidation:
    """k-fold cross-validation of :func:`fit_length_map`.

    The points are shuffled with ``rng`` (a seed or :class:`numpy.random.Generator`),
    split into ``k`` folds; each fold is predicted by a map fitted on the others
    (normalized from the training points only).

    Parameters
    ----------
    r, l : (N,) arrays
        Resistances [Ω] and lengths [m].
    k : int
        Number of folds, 2 <= k <= N; each training set needs >= degree + 2 points.
    degree : int
        Polynomial degree.
    rng : int or Generator, optional
        Shuffling seed.
    """
    degree = _check_degree(degree)
    r, l = _pair(r, l, "r", "l", 2)
    if isinstance(k, bool) or int(k) != k or not 2 <= k <= r.size:
        raise ValueError(f"k must be an integer in [2, {r.size}] (the number of points), got {k!r}")
    folds = np.array_split(np.random.default_rng(rng).permutation(r.size), int(k))
    if r.size - max(f.size for f in folds) < degree + 2:
        raise ValueError(
            f"{k} folds of {r.size} points leave fewer than {degree + 2} training points "
            f"for a degree-{degree} fit"
        )
    rmse, r2 = [], []
    for test in folds:
        train = np.setdiff1d(np.arange(r.size), test)
        m = fit_length_map(
            r[train], l[train], degree, normalization=normalization, require_monotonic=False
        )
        pred = m(r[test])
        rmse.append(_rmse(l[test], pred))
        r2.append(_r2(l[test], pred))
    return CrossValidation(np.array(rmse), np.array(r2), degree)


# ---------------------------------------------------------------------------------------
# every tendon of the rig (three by default; the geometry says how many)


def _tendon_arrays(r, l, r0):
    r, l = np.asarray(r, dtype=float), np.asarray(l, dtype=float)
    if r.ndim != 2 or r.shape[1] < 1 or r.shape != l.shape:
        raise ValueError(
            f"r and l must both have shape (N, n_tendons), got {r.shape} and {l.shape}"
        )
    n = r.shape[1]
    if np.ndim(r0) != 1 and r0 is not None:
        raise ValueError(f"r0 needs one rest resistance per tendon ({n} values), got {r0!r}")
    r0 = (None,) * n if r0 is None else tuple(r0)
    if len(r0) != n:
        raise ValueError(f"r0 needs one rest resistance per tendon, got {len(r0)}")
    for what, a in (("r", r), ("l", l)):
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            row, k = bad[0]
            raise ValueError(
                f"{what} must be finite, got {a[row, k]} for tendon {k + 1} at row {row}"
            )
    return r, l, r0


@dataclass(frozen=True)
class TendonMaps:
    """One :class:`LengthMap` per tendon, applied along the last axis.

    ``TendonMaps([m1, m2, m3])(r)`` maps resistances ``r`` of shape (..., n) [Ω] to
    lengths (..., n) [m], tendon i with map i; n, the number of maps, is the rig's
    number of tendons (three by default).
    """

    maps: tuple[LengthMap, ...]

    def __post_init__(self) -> None:
        maps = tuple(self.maps)
        if len(maps) < 3 or not all(isinstance(m, LengthMap) for m in maps):
            raise ValueError(
                f"TendonMaps needs 3 LengthMap objects or more, one per tendon (3 on the paper's "
                f"rig), got {self.maps!r}"
            )
        object.__setattr__(self, "maps", maps)

    def __getitem__(self, i: int) -> LengthMap:
        return self.maps[i]

    def __call__(self, r) -> np.ndarray:
        """Lengths (..., n) [m] for resistances (..., n) [Ω]."""
        r = np.asarray(r, dtype=float)
        if r.ndim == 0 or r.shape[-1] != len(self.maps):
            raise ValueError(f"resistances must have shape (..., {len(self.maps)}), got {r.shape}")
        if self._columns is None:
            return np.stack([m(r[..., i]) for i, m in enumerate(self.maps)], axis=-1)
        center, scale, coef = self._columns
        return _horner((r - center) / scale, coef)

    @cached_property
    def _columns(self) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]] | None:
        """Every map's ``r_center``, ``r_scale`` (n,) and coefficients (one (n,) array per
        power), so that all tendons are evaluated at once, each by its own map with the
        same arithmetic; None when the maps' degrees differ."""
        if len({m.degree for m in self.maps}) != 1:
            return None
        center = np.array([m.r_center for m in self.maps])
        scale = np.array([m.r_scale for m in self.maps])
        return center, scale, tuple(np.array([m.coef for m in self.maps]).T)

    @property
    def r2(self) -> tuple[float, ...]:
        """R² of each tendon's map."""
        return tuple(m.r2 for m in self.maps)  # type: ignore[return-value]

    @property
    def rmse(self) -> tuple[float, ...]:
        """RMSE [m] of each tendon's map."""
        return tuple(m.rmse for m in self.maps)  # type: ignore[return-value]

    @classmethod
    def fit(cls, r, l, degree: int = 3, *, normalization: str = "drop", r0=None) -> TendonMaps:
        """Fit one map per tendon to (N, n) resistances [Ω] and (N, n) lengths [m].

        ``r0`` (n values [Ω]) are the tendons' rest readings for ``"drop"``; default
        each tendon's largest reading.
        """
        r, l, r0 = _tendon_arrays(r, l, r0)
        return cls(
            tuple(
                fit_length_map(r[:, i], l[:, i], degree, normalization=normalization, r0=r0[i])
                for i in range(r.shape[1])
            )
        )

    @classmethod
    def fit_unified(cls, r, l, degree: int = 3, *, r0=None) -> TendonMaps:
        """One polynomial for all tendons, each normalized by its own R0 (Sec. III-B).

        Each tendon's x = (R0_i − R)/R0_i, with R0_i from ``r0`` or its largest reading;
        the pooled (x, l) points get one fit, as the paper's "unified model for all
        tendons". The three maps share the coefficients, R², RMSE.
        """
        r, l, r0 = _tendon_arrays(r, l, r0)
        r0 = [r[:, i].max() if v is None else float(v) for i, v in enumerate(r0)]
        r0 = np.array(r0)
        x = (r0 - r) / r0
        pooled = fit_length_map(
            x.ravel(), l.ravel(), degree, normalization="none", require_monotonic=False
        )
        if not pooled.is_monotonic():
            raise ValueError(
                f"fit_unified: the pooled degree-{degree} fit is not monotonic over x = "
                f"{pooled.r_range[0]:.3g}–{pooled.r_range[1]:.3g}; the tendons' normalized "
                "responses differ, use per-tendon maps (TendonMaps.fit) or a lower degree"
            )
        return cls(
            tuple(
                LengthMap(
                    pooled.coef,
                    r_center=r0[i],
                    r_scale=-r0[i],
                    r_range=(float(r[:, i].min()), float(r[:, i].max())),
                    normalization="drop",
                    r2=pooled.r2,
                    rmse=pooled.rmse,
                    n_points=pooled.n_points,
                    coef_stderr=pooled.coef_stderr,
                )
                for i in range(r.shape[1])
            )
        )

    def save(self, path) -> Path:
        """Write the maps (one per tendon) as versioned JSON; returns the path."""
        for i, m in enumerate(self.maps):
            _require_monotonic(m, f"cannot save tendon {i + 1}")
        return _write(path, "origami_lab.TendonMaps", {"maps": [m.to_dict() for m in self.maps]})

    @classmethod
    def load(cls, path) -> TendonMaps:
        """Read maps written by :meth:`save`; bad files raise :class:`CalibrationFileError`."""
        d = _read(path, "origami_lab.TendonMaps")
        if "maps" not in d:
            raise CalibrationFileError(path, "missing field", "maps")
        unknown = sorted(set(d) - _HEADER_FIELDS - {"maps"})
        if unknown:
            raise CalibrationFileError(path, f"unknown field {unknown[0]!r}", unknown[0])
        if not isinstance(d["maps"], list) or len(d["maps"]) < 3:
            raise CalibrationFileError(path, "needs a list of 3 maps or more, one per tendon",
                                       "maps")  # fmt: skip
        try:
            return cls(
                tuple(LengthMap.from_dict(m, f"maps[{i}].") for i, m in enumerate(d["maps"]))
            )
        except _FieldError as e:
            raise CalibrationFileError(path, str(e), e.field) from None


# ---------------------------------------------------------------------------------------
# repeatability


@dataclass(frozen=True)
class Repeatability:
    """Resistance over repeated cycles, aligned by phase (Fig. 4D).

    Attributes
    ----------
    phase : (M,) array
        Phase in the cycle, in [0, 1).
    cycles : (n_cycles, M) array
        Resistance [Ω] of each cycle at each phase.
    """

    phase: np.ndarray
    cycles: np.ndarray

    @property
    def n_cycles(self) -> int:
        return int(self.cycles.shape[0])

    @property
    def mean(self) -> np.ndarray:
        """Mean over cycles at each phase [Ω]."""
        return self.cycles.mean(axis=0)

    @property
    def std(self) -> np.ndarray:
        """Sample standard deviation over cycles at each phase [Ω]."""
        return self.cycles.std(axis=0, ddof=1)

    @property
    def spread(self) -> np.ndarray:
        """Max − min over cycles at each phase [Ω]."""
        return np.ptp(self.cycles, axis=0)

    @property
    def rms_std(self) -> float:
        """Root-mean-square over phases of :attr:`std` [Ω]: one repeatability figure."""
        return float(np.sqrt(np.mean(self.std**2)))

    @property
    def drift(self) -> float:
        """Trend of each cycle's mean resistance [Ω per cycle] (wear, loosening)."""
        if self.n_cycles < 3:
            return float("nan")
        from scipy import stats

        return float(stats.linregress(np.arange(self.n_cycles), self.cycles.mean(axis=1)).slope)

    def plot(self, ax=None, *, length_map: LengthMap | None = None, deviation: bool = False):
        """Overlay the cycles and the mean ± std band against phase [%].

        Parameters
        ----------
        ax : matplotlib Axes, optional
        length_map : LengthMap, optional
            Draw lengths [mm] through this map instead of resistances [Ω].
        deviation : bool
            Draw each cycle minus the mean cycle (in mΩ, or mm with a map), which shows
            the spread at the same phase.

        Returns
        -------
        matplotlib Figure
            The figure of ``ax``, or a new one (the kit's convention, :mod:`origami_lab.plots`).
        """
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots()
        if length_map is None:
            y, scale, label = self.cycles, 1.0, "R [Ω]"
        else:
            y, scale, label = length_map(self.cycles), 1e3, "l [mm]"
        mean, std = y.mean(axis=0), y.std(axis=0, ddof=1)
        if deviation:
            y, mean = y - mean, np.zeros_like(mean)
            scale, label = 1e3, "R − mean [mΩ]" if length_map is None else "l − mean [mm]"
        pct = self.phase * 100
        ax.plot(pct, scale * y.T, color="0.7", lw=0.6)
        ax.fill_between(
            pct,
            scale * (mean - std),
            scale * (mean + std),
            color="tab:orange",
            alpha=0.4,
            label="mean ± std",
        )
        ax.plot(pct, scale * mean, color="tab:red", lw=1.5, label=f"mean of {self.n_cycles} cycles")
        ax.set(xlabel="phase in cycle [%]", ylabel=label)
        lo, hi = ax.get_ylim()  # room above the cycles for the legend, clear of them
        ax.set_ylim(lo, hi + 0.3 * (hi - lo))
        ax.legend(loc="upper center", ncol=2)
        return ax.figure


def repeatability(r, t=None, period: float | None = None, n_phase: int = 100) -> Repeatability:
    """Align repeated cycles of a resistance recording to compare them (Fig. 4D).

    Parameters
    ----------
    r : array
        Either (n_cycles, M) resistances [Ω] already aligned by phase, or a (N,)
        recording together with ``t`` and ``period``.
    t : (N,) array, optional
        Sample times [s], increasing.
    period : float, optional
        Cycle period [s] (the paper's cyclic protocol: 1 / 0.0625 Hz = 16 s). Every
        complete cycle from ``t[0]`` is resampled at ``n_phase`` phases by linear
        interpolation.
    n_phase : int
        Phases per cycle when resampling.
    """
    r = np.asarray(r, dtype=float)
    if t is None:
        if r.ndim != 2 or r.shape[0] < 2 or r.shape[1] < 1:
            raise ValueError(f"aligned cycles need shape (n_cycles >= 2, M), got {r.shape}")
        return Repeatability((np.arange(r.shape[1]) + 0.5) / r.shape[1], r)
    if period is None or not period > 0:
        raise ValueError(f"period must be a positive number of seconds, got {period!r}")
    t, r = _pair(t, r, "t", "r", 2)
    if np.any(np.diff(t) <= 0):
        raise ValueError("t must be strictly increasing")
    n_cycles = int(np.floor((t[-1] - t[0]) / period + 1e-9))
    if n_cycles < 2:
        raise ValueError(
            f"the recording holds {(t[-1] - t[0]) / period:.2f} cycles of {period} s, need >= 2"
        )
    phase = (np.arange(n_phase) + 0.5) / n_phase
    times = t[0] + (np.arange(n_cycles)[:, None] + phase) * period
    return Repeatability(phase, np.interp(times, t, r))


__all__ = [
    "FORMAT_VERSION",
    "PAPER_CUBIC",
    "CalibrationFileError",
    "CrossValidation",
    "ForceSummary",
    "LengthMap",
    "LinearFit",
    "Repeatability",
    "TendonMaps",
    "cross_validate",
    "fit_length_map",
    "fit_linear",
    "force_independence",
    "normalization_params",
    "paper_length_map",
    "repeatability",
]
