"""Actuation protocols of the paper, as functions of time that any rig can run.

A schedule gives the *target tendon lengths* [m] at times t [s]; a controller (open loop
on the motors, or closed on the proprioceptive estimate) makes the rig follow them.
Tendons can only pull, so every target is at most the rest length.

* :func:`cyclic` — Sec. III-C / Fig. 5B: the three motors driven by the same periodic
  signal at f = 0.0625 Hz (a 16 s period), each 2π/3 behind the previous one, so the tip
  runs round a closed path.
* :func:`increasing_amplitude` — Sec. III-B / Fig. 5A: one tendon bends the tube to
  0° → 20° → 0° → 25° → 0° → 30° → 0° → 35°, 5° more each cycle.

Tip paths (issue 14) give *target tip positions* [m] instead, a :class:`TipPath`:
:func:`circle`, :func:`square`, :func:`figure_eight` and :func:`polyline`, each led in
smoothly from the tube at rest. :func:`tendon_schedule` turns one into the tendon
:class:`Schedule` that puts the tip there (inverse kinematics), so any tendon controller
can run it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from origami_lab.geometry import ManipulatorGeometry

#: Frequency of the paper's cyclic protocol [Hz] (Sec. III-C).
PAPER_FREQUENCY = 0.0625
#: Phase between consecutive motors [rad] (Sec. III-C).
PAPER_PHASE = 2 * np.pi / 3
#: Peak bending angles of the increasing-amplitude test [rad] (Sec. III-B).
PAPER_AMPLITUDES = tuple(np.radians([20.0, 25.0, 30.0, 35.0]))


@dataclass(frozen=True)
class Schedule:
    """Target tendon lengths over time.

    Attributes
    ----------
    name : str
        What the protocol is, for plots and recordings.
    duration : float
        Length of the protocol [s].
    rest_length : float
        Tendon length with nothing pulled [m].
    times : ndarray
        Knots [s] of a piecewise-linear profile, shape (K,).
    pulls : ndarray
        How far each tendon is pulled in at the knots [m], shape (K, n_tendons), ≥ 0
        (three for the paper's protocols; a stack's from :func:`tendon_schedule`).
    """

    name: str
    duration: float
    rest_length: float
    times: np.ndarray
    pulls: np.ndarray

    def targets(self, t) -> np.ndarray:
        """Target tendon lengths [m] at times ``t`` [s], shape ``t.shape + (n_tendons,)``.

        Before 0 and after ``duration`` the targets hold their end values.
        """
        return self.rest_length - _interp(t, self.times, self.pulls)

    def velocities(self, t) -> np.ndarray:
        """Target tendon speeds [m/s] at times ``t`` [s] (the slope of the segment each
        time falls in; 0 outside the schedule), shape ``t.shape + (n_tendons,)``: the
        feed-forward a controller may add."""
        t = np.asarray(t, dtype=float)
        slope = -np.diff(self.pulls, axis=0) / np.diff(self.times)[:, None]
        i = np.searchsorted(self.times, t, side="right") - 1
        inside = (i >= 0) & (i < len(self.times) - 1)
        return np.where(inside[..., None], slope[np.clip(i, 0, len(slope) - 1)], 0.0)

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] at ``rate_hz`` over the whole schedule, and the targets there [m]."""
        return _sample(self, rate_hz)

    def to_dict(self) -> dict:
        """A JSON-ready description, for recording metadata."""
        return _describe(self, rest_length_m=self.rest_length, pulls_m=self.pulls.tolist())


def _interp(t, times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Piecewise-linear ``values`` (K, m) at knots ``times`` (K,), at ``t``: t.shape + (m,);
    the end values outside the knots."""
    t = np.asarray(t, dtype=float)
    return np.stack([np.interp(t, times, values[:, i]) for i in range(values.shape[1])], -1)


def _sample(profile, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Times [s] at ``rate_hz`` over ``profile.duration``, and its targets there."""
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz!r}")
    t = np.arange(0.0, profile.duration + 0.5 / rate_hz, 1.0 / rate_hz)
    return t, profile.targets(t)


def _describe(profile, **fields) -> dict:
    """A profile's name, duration and knots, with its own ``fields``, ready for JSON."""
    return {"name": profile.name, "duration_s": profile.duration,
            "times_s": profile.times.tolist(), **fields}  # fmt: skip


def _check_positive(name: str, value: float, unit: str) -> None:
    if not 0 < value < np.inf:
        what = "finite" if value == np.inf else "positive"
        raise ValueError(f"{name} must be {what}, got {value!r} {unit}")


def cyclic(
    amplitude: float = 0.012,
    frequency: float = PAPER_FREQUENCY,
    phase: float = PAPER_PHASE,
    cycles: float = 1.0,
    geometry: ManipulatorGeometry | None = None,
    points_per_cycle: int = 400,
) -> Schedule:
    """The paper's cyclic protocol: motor i pulls ``A (1 − cos(2πft − iΔ))/2``.

    Parameters
    ----------
    amplitude : float
        Peak pull of each tendon [m]. Assumption: 12 mm; the paper gives the frequency
        and phase but not the stroke of the cycle.
    frequency : float
        Cycle frequency f [Hz]; the paper's 0.0625 Hz is a 16 s period.
    phase : float
        Phase Δ between consecutive motors [rad]; the paper's 2π/3 gives a closed path.
    cycles : float
        How many periods to run.
    geometry : ManipulatorGeometry, optional
        Gives the rest length and the stroke the pull must stay within.
    points_per_cycle : int
        Knots per period of the piecewise-linear profile.
    """
    g = ManipulatorGeometry() if geometry is None else geometry
    _check_positive("amplitude", amplitude, "m")
    _check_positive("frequency", frequency, "Hz")
    _check_positive("cycles", cycles, "")
    if amplitude > g.stroke:
        raise ValueError(
            f"amplitude {amplitude * 1e3:.1f} mm exceeds the stroke {g.stroke * 1e3:.1f} mm"
        )
    duration = cycles / frequency
    t = np.linspace(0.0, duration, max(int(np.ceil(cycles * points_per_cycle)), 2) + 1)
    lag = phase * np.arange(3)
    pulls = 0.5 * amplitude * (1.0 - np.cos(2 * np.pi * frequency * t[:, None] - lag))
    # Start from rest: before the first motor's pull, ramp the others in smoothly.
    pulls *= _ramp(t, 1.0 / frequency / 4)[:, None]
    return Schedule(f"cyclic {frequency:g} Hz", duration, g.rest_length, t, pulls)


def _ramp(t: np.ndarray, ramp_time: float) -> np.ndarray:
    """A smooth 0 → 1 ramp over ``ramp_time`` [s] (half a cosine)."""
    x = np.clip(t / ramp_time, 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def increasing_amplitude(
    tendon: int = 2,
    amplitudes=PAPER_AMPLITUDES,
    period: float = 1.0 / PAPER_FREQUENCY,
    geometry: ManipulatorGeometry | None = None,
) -> Schedule:
    """One tendon bends the tube 0 → θ_k → 0 for each peak angle θ_k in turn.

    Pulling one tendon alone by Δ bends the tube by θ = 2Δ/(3d) (eq. (3) with two
    tendons at rest), so the pull for a bend θ is Δ = 3dθ/2. Each bend ramps up and
    down linearly over one ``period``.

    Parameters
    ----------
    tendon : int
        Which tendon (1, 2 or 3) is pulled; the paper used tendon 2.
    amplitudes : sequence of float
        Peak bending angles [rad]; the paper's 20°, 25°, 30°, 35°.
    period : float
        Time for one bend and return [s]. Assumption: 16 s, as the cyclic protocol.
    geometry : ManipulatorGeometry, optional
        Gives d, the rest length and the stroke.
    """
    g = ManipulatorGeometry() if geometry is None else geometry
    if tendon not in (1, 2, 3):
        raise ValueError(f"tendon must be 1, 2 or 3, got {tendon!r}")
    _check_positive("period", period, "s")
    amplitudes = np.asarray(amplitudes, dtype=float)
    if amplitudes.ndim != 1 or amplitudes.size == 0 or np.any(amplitudes <= 0):
        raise ValueError(f"amplitudes must be positive angles [rad], got {amplitudes!r}")
    peaks = 1.5 * g.d * amplitudes
    if np.any(peaks > g.stroke):
        worst = np.degrees(amplitudes[np.argmax(peaks)])
        raise ValueError(
            f"a {worst:.0f}° bend needs a {peaks.max() * 1e3:.1f} mm pull, more than the "
            f"stroke {g.stroke * 1e3:.1f} mm"
        )
    n = peaks.size
    times = np.arange(2 * n + 1) * (period / 2)
    pull = np.zeros(2 * n + 1)
    pull[1::2] = peaks
    pulls = np.zeros((2 * n + 1, 3))
    pulls[:, tendon - 1] = pull
    degs = "–".join(f"{np.degrees(a):.0f}" for a in amplitudes)
    return Schedule(
        f"increasing amplitude {degs}° on tendon {tendon}", times[-1], g.rest_length, times, pulls
    )


# ----------------------------------------------------------------------------- tip paths

#: Radius of the tip circle of issue 14's tracking task [m] (Santoso et al., IROS 2017,
#: tracked tip paths of this size).
TIP_RADIUS = 0.010
#: Lead-in from the tube at rest to a path's first point [s]. Assumption: 4 s, a quarter
#: of the paper's period: the tendons move about 5 mm in it.
LEAD_IN = 4.0


@dataclass(frozen=True)
class TipPath:
    """Target tip positions over time, the tip-space sibling of :class:`Schedule`.

    Attributes
    ----------
    name : str
        What the path is, for plots and recordings.
    duration : float
        Length of the whole path, lead-in included [s].
    lead_in : float
        Time [s] the path takes to get from the tube at rest to its first point; the
        path proper (what a tracking score counts) runs from ``lead_in`` to ``duration``.
    times : ndarray
        Knots [s] of a piecewise-linear profile, shape (K,).
    points : ndarray
        Tip positions [m] at the knots, shape (K, 3), in the base frame (z up).
    """

    name: str
    duration: float
    lead_in: float
    times: np.ndarray
    points: np.ndarray

    def targets(self, t) -> np.ndarray:
        """Target tip positions [m] at times ``t`` [s], shape ``t.shape + (3,)``.

        Before 0 and after ``duration`` the targets hold their end values.
        """
        return _interp(t, self.times, self.points)

    def sample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        """Times [s] at ``rate_hz`` over the whole path, and the targets there [m]."""
        return _sample(self, rate_hz)

    def to_dict(self) -> dict:
        """A JSON-ready description, for recording metadata."""
        return _describe(self, lead_in_s=self.lead_in, points_m=self.points.tolist())


def path_centre(geometry=None) -> np.ndarray:
    """Default centre of a tip path [m]: on the axis, the tube shortened by half its
    stroke, where every tendon has room both ways (mid-travel)."""
    from origami_lab.kinematics import as_stack

    stack = as_stack(geometry)
    mid = stack.rest_height - 0.5 * min(m.stroke for m in stack.modules)
    return np.array([0.0, 0.0, mid])


def _tip_path(name, shape, period, cycles, centre, geometry, points_per_cycle, lead_in):
    """A closed ``shape(s)`` (s in [0, 1) per cycle, offsets (K, 2) [m] in the xy plane
    at ``centre``) run ``cycles`` times with period ``period``, led in from rest."""
    _check_positive("cycles", cycles, "")
    _check_positive("period", period, "s")
    if not lead_in >= 0:
        raise ValueError(f"lead_in must be ≥ 0, got {lead_in!r} s")
    if int(points_per_cycle) != points_per_cycle or points_per_cycle < 8:
        raise ValueError(f"points_per_cycle must be an integer >= 8, got {points_per_cycle!r}")
    c = path_centre(geometry) if centre is None else np.asarray(centre, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise ValueError(f"centre must be a finite point (x, y, z) [m], got {centre!r}")
    k = max(int(np.ceil(cycles * points_per_cycle)), 2) + 1
    s = np.linspace(0.0, cycles, k)
    xy = shape(s % 1.0 if cycles != int(cycles) else s - np.floor(s))
    pts = np.column_stack([c[0] + xy[:, 0], c[1] + xy[:, 1], np.full(k, c[2])])
    return _led_in(name, s * period, pts, lead_in, geometry)


def _led_in(name, t, pts, lead_in, geometry) -> TipPath:
    """Prepend a move from the tip at rest to ``pts[0]``, and check the tendons can reach
    every knot (inverse kinematics).

    The lead-in first lowers the straight tube along its axis to the first point's height
    (all tendons pulled alike), then moves across to it, each half of ``lead_in`` on a
    half-cosine ramp: a tube at rest cannot bend without first shortening (every tendon
    is at its longest), so a straight line from rest would leave the tendons' travel.
    """
    from origami_lab.kinematics import as_stack

    stack = as_stack(geometry)
    rest = np.array([0.0, 0.0, stack.rest_height])
    if lead_in > 0:
        below = np.array([0.0, 0.0, pts[0, 2]])
        u = np.linspace(0.0, 1.0, 33)[:-1]
        ramp = _ramp(u, 1.0)[:, None]
        lead = np.vstack([rest + ramp * (below - rest), below + ramp * (pts[0] - below)])
        t = np.concatenate([u * lead_in / 2, (1 + u) * lead_in / 2, lead_in + t])
        pts = np.vstack([lead, pts])
    path = TipPath(name, float(t[-1]), float(lead_in), t, pts)
    _check_reach(path, stack)
    return path


def _check_reach(path: TipPath, stack) -> None:
    """A clear error if the tendons cannot put one module's tip on every knot."""
    from origami_lab import kinematics

    if stack.n_modules != 1:
        return  # checked point by point when solved (tendon_schedule)
    m = stack.modules[0]
    bad = _outside_travel(kinematics.tip_to_tendons(path.points, m), m)
    if bad.any():
        i = int(np.argmax(bad))
        why = kinematics.inverse_kinematics(path.points[i], stack).reason
        raise ValueError(
            f"{path.name}: the tip target at t = {path.times[i]:.2f} s, "
            f"({', '.join(f'{x * 1e3:.1f}' for x in path.points[i])}) mm, is out of reach. {why}"
            + _other_geometry_hint(path, stack)
        )


def _other_geometry_hint(path: TipPath, stack) -> str:
    """A hint when ``path`` starts at rest but not at ``stack``'s rest tip: it was made
    for another geometry (a student gave ``geometry=`` to the schedule, not to the path)."""
    start, rest = path.points[0], np.array([0.0, 0.0, stack.rest_height])
    if path.lead_in <= 0 or np.allclose(start, rest, atol=1e-6) or np.any(start[:2]):
        return ""
    return (
        f"; the path starts from a rest tip at {start[2] * 1e3:.1f} mm, this geometry's is at "
        f"{rest[2] * 1e3:.1f} mm: make the path for the same geometry (geometry=…)."
    )


def _outside_travel(lengths: np.ndarray, m: ManipulatorGeometry) -> np.ndarray:
    """(...,) True where a tendon length (..., n) leaves ``[rest − stroke, rest]``."""
    tol = 1e-9  # [m]: rounding, not reach
    return np.any((lengths < m.min_tendon_length - tol) | (lengths > m.rest_length + tol), -1)


#: How far [m] a correction may move a path's tendons past their travel before a path is
#: refused: the fitted departures are a fraction of a millimetre, and a target at the
#: rest point (the lead-in's start) moves past the rest length by that much.
CORRECTION_SLACK = 1e-3


def _clip_to_travel(lengths: np.ndarray, m: ManipulatorGeometry, path, t) -> np.ndarray:
    """Corrected lengths clipped to the travel, or a clear error if a correction moves
    one further than :data:`CORRECTION_SLACK` past it."""
    lo, hi = m.min_tendon_length, m.rest_length
    excess = np.max(np.maximum(lo - lengths, lengths - hi), axis=-1)
    if np.any(excess > CORRECTION_SLACK):
        i = int(np.argmax(excess > CORRECTION_SLACK))
        raise ValueError(
            f"{path.name}: with the correction, the tip target at t = {t[i]:.2f} s needs "
            f"tendon lengths {', '.join(f'{x * 1e3:.2f}' for x in lengths[i])} mm, outside "
            f"the travel [{lo * 1e3:.2f}, {hi * 1e3:.2f}] mm"
        )
    return np.clip(lengths, lo, hi)


def circle(
    radius: float = TIP_RADIUS,
    frequency: float = PAPER_FREQUENCY,
    cycles: float = 1.0,
    centre=None,
    geometry=None,
    points_per_cycle: int = 400,
    lead_in: float = LEAD_IN,
) -> TipPath:
    """A horizontal tip circle, counter-clockwise seen from above, from its +x point.

    Parameters
    ----------
    radius : float
        Circle radius [m]; default 10 mm (issue 14's tracking task).
    frequency : float
        Turns per second [Hz]; the paper's 0.0625 Hz (16 s a turn) by default.
    cycles : float
        How many turns.
    centre : (3,) array_like, optional
        Centre [m]; default :func:`path_centre` (mid-travel on the axis).
    geometry : ManipulatorGeometry or StackGeometry, optional
        Whose tip; every point must be reachable (a ValueError says which is not, and why).
    points_per_cycle : int
        Knots per turn (400: the chords leave the circle by 0.3 µm at 10 mm).
    lead_in : float
        Time [s] to move from rest to the first point.
    """
    _check_positive("radius", radius, "m")
    _check_positive("frequency", frequency, "Hz")

    def shape(s):
        a = 2 * np.pi * s
        return radius * np.column_stack([np.cos(a), np.sin(a)])

    return _tip_path(
        f"circle r = {radius * 1e3:g} mm at {frequency:g} Hz",
        shape, 1.0 / frequency, cycles, centre, geometry, points_per_cycle, lead_in,
    )  # fmt: skip


def square(
    side: float = 2 * TIP_RADIUS,
    frequency: float = PAPER_FREQUENCY,
    cycles: float = 1.0,
    centre=None,
    geometry=None,
    points_per_cycle: int = 400,
    lead_in: float = LEAD_IN,
) -> TipPath:
    """A horizontal tip square of side ``side`` [m] (default 20 mm: the circle's box), run
    at constant speed counter-clockwise from the middle of its +x side, one lap per
    1/``frequency`` s. Other parameters as :func:`circle`."""
    _check_positive("side", side, "m")
    _check_positive("frequency", frequency, "Hz")
    h = 0.5 * side
    corners = np.array([[h, 0], [h, h], [-h, h], [-h, -h], [h, -h], [h, 0]])
    arc = np.array([0, 1, 3, 5, 7, 8]) / 8  # share of the perimeter at each corner

    def shape(s):
        return np.column_stack([np.interp(s, arc, corners[:, i]) for i in range(2)])

    return _tip_path(
        f"square {side * 1e3:g} mm at {frequency:g} Hz",
        shape, 1.0 / frequency, cycles, centre, geometry, points_per_cycle, lead_in,
    )  # fmt: skip


def figure_eight(
    radius: float = TIP_RADIUS,
    frequency: float = PAPER_FREQUENCY,
    cycles: float = 1.0,
    centre=None,
    geometry=None,
    points_per_cycle: int = 400,
    lead_in: float = LEAD_IN,
) -> TipPath:
    """A horizontal figure-eight (Gerono's lemniscate), ``(r sin 2πs, r sin 2πs cos 2πs)``:
    ``radius`` [m] along x, half of it along y, one figure per 1/``frequency`` s, from the
    centre. Other parameters as :func:`circle`."""
    _check_positive("radius", radius, "m")
    _check_positive("frequency", frequency, "Hz")

    def shape(s):
        a = 2 * np.pi * s
        return radius * np.column_stack([np.sin(a), np.sin(a) * np.cos(a)])

    return _tip_path(
        f"figure-eight r = {radius * 1e3:g} mm at {frequency:g} Hz",
        shape, 1.0 / frequency, cycles, centre, geometry, points_per_cycle, lead_in,
    )  # fmt: skip


def polyline(
    points,
    speed: float = 0.004,
    geometry=None,
    lead_in: float = LEAD_IN,
    name: str = "polyline",
) -> TipPath:
    """Through ``points`` (K, 3) [m] in turn, at constant ``speed`` [m/s] along each
    segment (default 4 mm/s, the circle's: 2π·10 mm in 16 s), led in from rest."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise ValueError(f"points must be (K ≥ 2, 3) tip positions [m], got shape {pts.shape}")
    if not np.all(np.isfinite(pts)):
        raise ValueError("points must be finite [m]")
    _check_positive("speed", speed, "m/s")
    if not lead_in >= 0:
        raise ValueError(f"lead_in must be ≥ 0, got {lead_in!r} s")
    step = np.linalg.norm(np.diff(pts, axis=0), axis=-1)
    if np.any(step == 0):
        i = int(np.argmax(step == 0))
        raise ValueError(f"points {i + 1} and {i + 2} are the same: a polyline needs moves")
    # Knots every ≤ 0.5 mm so that the IK of the knots follows the straight segments.
    ts, ps = [np.zeros(1)], [pts[:1]]
    t0 = 0.0
    for a, b, length in zip(pts[:-1], pts[1:], step, strict=True):
        k = max(int(np.ceil(length / 0.5e-3)), 1)
        u = np.linspace(0.0, 1.0, k + 1)[1:]
        ts.append(t0 + u * length / speed)
        ps.append(a + u[:, None] * (b - a))
        t0 += length / speed
    return _led_in(name, np.concatenate(ts), np.vstack(ps), lead_in, geometry)


def tendon_schedule(
    path: TipPath, geometry=None, *, rate_hz: float = 20.0, correction=None
) -> Schedule:
    """The tendon :class:`Schedule` that puts the tip on ``path`` (inverse kinematics).

    One module: the closed form of :func:`origami_lab.kinematics.tip_to_config` at the
    path's knots. A stack: :func:`origami_lab.kinematics.inverse_kinematics` at
    ``rate_hz`` along the path, each point started from the previous one (so a
    redundant stack moves smoothly). Raises ValueError, with the IK's reason, if a point
    is out of reach.

    ``correction``, a :class:`origami_lab.kinematics.TipCorrection` (one module only),
    aims the corrected tip at the path instead of the PCC one; lengths it moves past the
    travel by up to :data:`CORRECTION_SLACK` are clipped to it (the rest point itself, where
    the lead-in starts, sits on the travel's end), further is a ValueError.

    The schedule's ``rest_length`` is the first tendon's (all tendons of one module share
    it); a stack's tendons have different rests, so its pulls are ``rest_length − l``
    with ``rest_length`` the longest rest, and each tendon's are within its travel.
    """
    from origami_lab import kinematics

    stack = kinematics.as_stack(geometry)
    if correction is not None and stack.n_modules != 1:
        raise ValueError(f"a TipCorrection is for one module, got a stack of {stack.n_modules}")
    if stack.n_modules == 1:
        m = stack.modules[0]
        _check_reach(path, stack)
        if correction is None:
            lengths = kinematics.tip_to_tendons(path.points, m)
        else:
            lengths = kinematics.config_to_tendons(correction.tip_to_config(path.points), m)
        t = path.times
        if correction is not None:
            lengths = _clip_to_travel(lengths, m, path, t)
    else:
        _check_positive("rate_hz", rate_hz, "Hz")
        t = np.union1d(np.arange(0.0, path.duration, 1.0 / rate_hz), [path.duration])
        rows, cfg = [], None
        for ti, target in zip(t, path.targets(t), strict=True):
            res = kinematics.inverse_kinematics(target, stack, initial=cfg)
            if not res.reachable:
                raise ValueError(
                    f"{path.name}: the tip target at t = {ti:.2f} s: {res.reason}"
                    + _other_geometry_hint(path, stack)
                )
            rows.append(res.lengths)
            cfg = res.config
        lengths = np.array(rows)
    rest = float(np.max(stack.rest_lengths))
    return Schedule(f"{path.name} (tendons by IK)", path.duration, rest, t, rest - lengths)
