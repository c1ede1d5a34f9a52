"""Payload and contact sensing from the same signals: the lengths against the duties.

The paper's last step ("incorporating exteroceptive effects using the same sensing
mechanism ... handling payloads and interacting with contacts") without a new sensor.

**Which signal carries it.** Not the threads' resistance: it does not change with the
tendon's tension (the paper measured 3.7281 ± 0.0039 Ω under 0–10 N, Sec. III-B;
:func:`origami_lab.calibration.force_independence` checks a measurement of it), so a
thread reads the same length whatever it holds. A force shows in the *motion* instead:
the gear motor's speed falls linearly with its load torque (its speed-torque line), so a
tendon holding an extra tension T moves as if its duty were ``u − T r / τ_stall``
(``r`` the pulley radius, ``τ_stall`` the stall torque at full duty,
:class:`~origami_lab.rig.plant.MotorParams`). The detector runs the motors' model on the
duties the board reports, predicts how far each tendon should have moved, and compares
it with how far the lengths (from the resistances, through the length maps) did move:

- **contact**: a tendon driven well outside the deadband whose length moves less than
  ``contact_ratio`` of the predicted travel (an obstacle stops it and its motor stalls);
- **payload**: the shortfall ``y = Δl_measured − Δl_predicted`` [m] of every tendon
  outside the deadband, over windows of ``window`` s, is the duty lost to the load times
  the travel per unit duty X [m]: ``y = X · (r/τ_stall) · T``, and a payload of mass m
  under gravity g loads tendon i with ``T_i = m · max(0, g · ∂tip/∂l_i)`` (virtual work,
  the PCC tip of :mod:`origami_lab.kinematics`). m is the least-squares fit of y over
  windows and tendons, with a forgetting memory of ``memory`` s, and its standard error
  comes from the residuals: a payload is flagged once m exceeds both ``load_threshold``
  and ``sigmas`` standard errors.

**How small a payload.** The gearmotor is strong for this tube: 0.49 N·m stalls it, 82 N
of tension on the 6 mm pulley, so 10 g hanging from a straight tube (33 mN per tendon)
costs each motor 4·10⁻⁴ of duty, and a 0.5 s window of motion shifts the travel by
14 µm. The fit averages that over many windows: with the amplified readout (0.13 mm per
count) the mock gives a free-run spread of about 5 g and flags 50 g in about 14 s; the
paper's chain (1.9 mm per count) spreads by about 80 g and flags none of 20–200 g in the
64 s after it is hung on (``benchmarks/sensing.py``).

Online: feed samples as they arrive, :meth:`PayloadContactDetector.update` returns the
events they complete::

    det = PayloadContactDetector(estimator)
    for block in blocks:                       # rig.read() rows
        for event in det.update(block):
            print(event)                       # Event(t=…, kind='payload', value=0.021 …)
    det.payload                                # the running estimate [kg]

:func:`watch` runs a schedule in closed loop with a detector on the stream, with actions
(put a payload, an obstacle) at given times: ``benchmarks/sensing.py`` measures the
detection delay, the false alarms per hour and the payload estimate with it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import lfilter

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.reconstruction import Estimator, StreamingReconstructor
from origami_lab.rig import wire
from origami_lab.rig.plant import MotorParams

STANDARD_GRAVITY = 9.80665
"""[m/s²]"""


@dataclass(frozen=True)
class SensingParams:
    """What the detector assumes and how it decides.

    Parameters
    ----------
    motor : MotorParams
        The motors' model (no-load speed, time constant, deadband, pulley, stall torque);
        default the kit's (:class:`~origami_lab.rig.plant.MotorParams`).
    gravity : tuple of 3 floats
        Gravity in the base frame [m/s²]. Default (0, 0, g): the tube hangs from its base,
        as :meth:`~origami_lab.rig.plant.Plant.set_payload` assumes.
    window : float
        Length of each comparison window [s]. Assumption: 0.5 s, ten motor time
        constants, long enough for a travel well above the length noise.
    contact_window : float
        Window of the contact test [s], evaluated every ``hop``. Assumption: 0.25 s.
    contact_window_max : float
        A tendon too slow to travel ``min_travel`` (or 3 ADC counts) in
        ``contact_window`` is tested on windows twice, four times … as long, up to this
        [s]. Assumption: 1 s (the paper's chain at the cyclic protocol's speeds).
    hop : float
        Time between two contact tests [s]. Assumption: 0.05 s.
    edge : float
        Each window's ends are the mean of this much of the stream [s] (averages the
        ADC noise). Assumption: 0.05 s.
    duty_margin : float
        A window counts for a tendon only if its duty stays this far outside the
        deadband, with one sign, all through (the motor's linear range).
        Assumption: 0.02.
    min_travel : float
        Least predicted travel [m] over a contact window for the contact test.
        Assumption: 1 mm (about 8 counts of the amplified chain, half a count of the
        paper's: on that chain, contacts below ~2 mm of travel go unseen).
    contact_ratio, release_ratio : float
        A contact starts when a tendon moves less than ``contact_ratio`` of its
        predicted travel, and ends when it moves more than ``release_ratio`` of it.
        Assumptions: 0.3 and 0.7.
    load_threshold : float
        Least payload flagged [kg]. Assumption: 10 g.
    sigmas : float
        And the estimate must exceed this many of its standard errors. Assumption: 5.
    memory : float
        Forgetting time of the payload fit [s]: it follows a change within about this.
        Assumption: 8 s.
    min_windows : int
        Windows the fit needs before it flags anything. Assumption: 8.
    """

    motor: MotorParams = field(default_factory=MotorParams)
    gravity: tuple[float, float, float] = (0.0, 0.0, STANDARD_GRAVITY)
    window: float = 0.5
    contact_window: float = 0.25
    contact_window_max: float = 1.0
    hop: float = 0.05
    edge: float = 0.05
    duty_margin: float = 0.02
    min_travel: float = 1.0e-3
    contact_ratio: float = 0.3
    release_ratio: float = 0.7
    load_threshold: float = 0.010
    sigmas: float = 5.0
    memory: float = 8.0
    min_windows: int = 8

    def __post_init__(self) -> None:
        for name in ("window", "contact_window", "contact_window_max", "hop", "edge",
                     "min_travel", "memory"):  # fmt: skip
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 2 * self.edge < min(self.window, self.contact_window):
            raise ValueError(
                f"edge ({self.edge} s) must be under half of window ({self.window} s) and "
                f"contact_window ({self.contact_window} s)"
            )
        if not 0 < self.contact_ratio < self.release_ratio < 1:
            raise ValueError(
                "need 0 < contact_ratio < release_ratio < 1, got "
                f"{self.contact_ratio!r} and {self.release_ratio!r}"
            )
        if self.load_threshold < 0 or self.sigmas < 0 or self.duty_margin < 0:
            raise ValueError("load_threshold, sigmas and duty_margin must be >= 0")


@dataclass(frozen=True)
class Event:
    """One thing the detector saw.

    Attributes
    ----------
    t : float
        Board time [s] of the newest sample of the window that decided it.
    kind : str
        ``contact`` / ``contact_end`` (per tendon) or ``payload`` / ``payload_end``.
    tendon : int or None
        1-based tendon of a contact event; None for payload events.
    value : float
        Contact: the tendon's measured / predicted travel. Payload: the estimate [kg].
    """

    t: float
    kind: str
    tendon: int | None
    value: float


def free_speed(duty, motor: MotorParams) -> np.ndarray:
    """Steady motor speed [rad/s] for ``duty`` with no load: zero inside the deadband,
    then linear to the no-load speed at full duty (+ winds the tendon in)."""
    return motor.target_speed(duty)


def load_sensitivity(lengths, geometry: ManipulatorGeometry, gravity, h: float = 1e-5):
    """``max(0, g · ∂tip/∂l_i)``: tendon i's tension per kilogram of payload [N/kg], (..., n).

    Virtual work: a payload m at the tip under gravity g loads tendon i with
    ``m · g · ∂tip/∂l_i`` when that is positive (the weight would lengthen it), none
    when the weight would shorten it (it goes slack). ``lengths`` (..., n) [m]; the tip
    is the PCC n-link model of eq. (2).
    """
    lengths = np.asarray(lengths, dtype=float)
    n = lengths.shape[-1]
    probe = lengths[..., None, :] + h * np.concatenate([np.eye(n), -np.eye(n)])
    cfg = kinematics.tendons_to_config(probe, geometry)
    tip = kinematics.tip_position(cfg, geometry.n_links)
    jac = (tip[..., :n, :] - tip[..., n:, :]) / (2 * h)  # (..., n, 3): ∂tip/∂l_i
    return np.maximum(jac @ np.asarray(gravity, dtype=float), 0.0)


def length_per_count(estimator: Estimator) -> float:
    """The largest tendon-length step of one ADC count [m] over the maps' ranges."""
    steps = []
    for m in estimator.maps.maps:
        c = np.unique(estimator.chain.counts(np.linspace(*m.r_range, 200)))
        lengths = m(estimator.chain.ohms(c))
        if len(c) > 1:
            steps.append(np.max(np.abs(np.diff(lengths)) / np.diff(c)))
    return float(max(steps, default=0.0))


class PayloadContactDetector:
    """Online payload and contact detector (module docstring).

    Parameters
    ----------
    estimator : Estimator or None
        Turns the samples' counts into lengths (its filter is not used: the detector
        averages over its own windows). None: feed lengths with :meth:`update_lengths`.
    params : SensingParams
    geometry : ManipulatorGeometry, optional
        Default the estimator's (or the paper's).
    """

    def __init__(self, estimator: Estimator | None = None, params: SensingParams | None = None,
                 geometry: ManipulatorGeometry | None = None) -> None:  # fmt: skip
        self.params = SensingParams() if params is None else params
        if geometry is None:
            geometry = estimator.geometry if estimator is not None else ManipulatorGeometry()
        self.geometry = geometry
        self.n = geometry.n_tendons
        self._live = None
        self.resolution = 0.0
        """Largest change of length one ADC count makes [m] (0 without an estimator):
        travels below 3 counts are too coarse for the contact test."""
        if estimator is not None:
            self._live = StreamingReconstructor(dataclasses.replace(estimator, cutoff_hz=None))
            self.resolution = length_per_count(estimator)
        self.events: list[Event] = []
        """Every event so far, oldest first."""
        self.in_contact = np.zeros(self.n, dtype=bool)
        """Tendons in contact now."""
        self.loaded = False
        """A payload is flagged now."""
        self.payload = 0.0
        """The running payload estimate [kg] (0 until the fit has ``min_windows``)."""
        self.payload_sigma = math.inf
        """Its standard error [kg]."""
        self._buf: dict[str, np.ndarray] = {}
        self._pending = None  # the newest sample: its duty's interval is not over yet
        self._omega = np.zeros(self.n)  # the model's motor speeds [rad/s]
        self._cum = np.zeros(2 * self.n)  # cumulative predicted travel and X [m]
        self._next_contact = -math.inf
        self._next_load = -math.inf
        self._fit = np.zeros(4)  # Σφφ, Σφy, Σyy, Σ1 with forgetting

    # ------------------------------------------------------------------ feeding

    def update(self, samples) -> list[Event]:
        """Feed the rig's next samples (``Rig.read()`` rows); return the events they complete."""
        if self._live is None:
            raise ValueError("this detector has no estimator: feed it with update_lengths()")
        if len(samples) == 0:
            return []
        lengths = self._live.process(samples).lengths
        limits = np.stack([(samples["flags"] & f) != 0 for f in wire.FLAG_LIMITS[: self.n]], -1)
        return self.update_lengths(samples["t"], lengths, samples["motors"], limits)

    def update_lengths(self, t, lengths, duties, limits=None) -> list[Event]:
        """Feed times (N,) [s], estimated lengths (N, n) [m], applied duties (N, n) in
        [−1, 1] and optionally end-stop flags (N, n) bool; return the events completed.

        Sample k's duty is taken to hold from t_k to t_(k+1).
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        lengths = np.asarray(lengths, dtype=float).reshape(len(t), self.n)
        duties = np.asarray(duties, dtype=float).reshape(len(t), self.n)
        limits = (np.zeros((len(t), self.n), bool) if limits is None
                  else np.asarray(limits, bool).reshape(len(t), self.n))  # fmt: skip
        if len(t) == 0:
            return []
        if self._pending is not None:
            t, lengths, duties, limits = (np.concatenate([p[None], x]) for p, x in
                                          zip(self._pending, (t, lengths, duties, limits),
                                              strict=True))  # fmt: skip
        self._pending = (t[-1], lengths[-1], duties[-1], limits[-1])
        if len(t) < 2:
            return []
        cum = self._predict(t, duties)
        self._append(t[:-1], lengths[:-1], duties[:-1], limits[:-1], cum[:-1])
        return self._evaluate()

    def _predict(self, t: np.ndarray, duties: np.ndarray) -> np.ndarray:
        """Cumulative predicted travel and X at each sample time, (N, 2n) [m], from the
        motors' first-order model on duties held over each interval."""
        m = self.params.motor
        dt = np.diff(t)
        step = float(np.median(dt))
        if not step > 0:
            raise ValueError(f"sample times must increase, got steps of {step!r} s")
        target = free_speed(duties[:-1], m)  # (N-1, n)
        a = math.exp(-step / m.time_constant)
        # ω_(k+1) = a ω_k + (1 − a) target_k: a first-order filter along the samples
        after = lfilter([1.0 - a], [1.0, -a], target, axis=0, zi=(a * self._omega)[None])[0]
        omega = np.vstack([self._omega[None], after[:-1]])  # the speed each interval starts at
        self._omega = after[-1]
        decay = np.exp(-dt / m.time_constant)[:, None]
        angle = target * dt[:, None] + (omega - target) * m.time_constant * (1.0 - decay)
        travel = -m.pulley_radius * angle  # Δl of each interval [m], + lengthens
        scale = m.pulley_radius * m.no_load_speed / (1.0 - m.deadband)  # travel per duty [m/s]
        x = np.broadcast_to(scale * dt[:, None], travel.shape)
        steps = np.hstack([travel, x])
        cum = self._cum + np.vstack([np.zeros((1, 2 * self.n)), np.cumsum(steps, axis=0)])
        self._cum = cum[-1]
        return cum

    def _append(self, t, lengths, duties, limits, cum) -> None:
        p = self.params
        keep_s = max(p.window, p.contact_window, p.contact_window_max) + 1.0
        new = {"t": t, "l": lengths, "u": duties, "lim": limits, "cum": cum}
        if not self._buf:
            self._buf = {k: v.copy() for k, v in new.items()}
        else:
            self._buf = {k: np.concatenate([self._buf[k], v]) for k, v in new.items()}
        start = np.searchsorted(self._buf["t"], self._buf["t"][-1] - keep_s)
        if start > 0:
            self._buf = {k: v[start:] for k, v in self._buf.items()}

    # ------------------------------------------------------------------ deciding

    def _window(self, t_end: float, length: float):
        """Means over the first and last ``edge`` of [t_end − length, t_end] and the
        validity of each tendon there; None if the buffer does not cover it."""
        p, b = self.params, self._buf
        t = b["t"]
        if t[0] > t_end - length + 1e-9:
            return None
        i0, i1 = np.searchsorted(t, [t_end - length, t_end], side="left")
        i1 = min(i1 + 1, len(t))
        seg = slice(i0, i1)
        e0 = slice(i0, max(np.searchsorted(t, t[i0] + p.edge), i0 + 1))
        e1 = slice(min(np.searchsorted(t, t[i1 - 1] - p.edge), i1 - 1), i1)
        u = b["u"][seg]
        low = p.motor.deadband + p.duty_margin
        valid = (np.all(u >= low, axis=0) | np.all(u <= -low, axis=0)) & ~np.any(b["lim"][seg], 0)
        dl = b["l"][e1].mean(0) - b["l"][e0].mean(0)
        dc = b["cum"][e1].mean(0) - b["cum"][e0].mean(0)
        mid = b["l"][seg].mean(0)
        return valid, dl, dc[: self.n], dc[self.n :], mid

    def _evaluate(self) -> list[Event]:
        p, t = self.params, self._buf["t"]
        out: list[Event] = []
        if self._next_contact == -math.inf:
            self._next_contact = t[0] + p.contact_window
            self._next_load = t[0] + p.window
        while self._next_contact <= t[-1]:
            out += self._contact(self._next_contact)
            self._next_contact += p.hop
        while self._next_load <= t[-1]:
            out += self._load(self._next_load)
            self._next_load += p.window
        self.events += out
        return out

    def _contact(self, t_end: float) -> list[Event]:
        p = self.params
        least = max(p.min_travel, 3 * self.resolution)
        ratios = np.full(self.n, np.nan)  # from the shortest window that can tell
        length = p.contact_window
        while length <= p.contact_window_max * (1 + 1e-9) and np.isnan(ratios).any():
            w = self._window(t_end, length)
            if w is None:
                break
            valid, dl, predicted, _, _ = w
            fresh = np.isnan(ratios) & valid & (np.abs(predicted) >= least)
            ratios[fresh] = dl[fresh] / predicted[fresh]
            length *= 2
        out = []
        for i in np.flatnonzero(~np.isnan(ratios)):
            ratio = float(ratios[i])
            if not self.in_contact[i] and ratio < p.contact_ratio:
                self.in_contact[i] = True
                out.append(Event(float(t_end), "contact", int(i) + 1, ratio))
            elif self.in_contact[i] and ratio > p.release_ratio:
                self.in_contact[i] = False
                out.append(Event(float(t_end), "contact_end", int(i) + 1, ratio))
        return out

    def _load(self, t_end: float) -> list[Event]:
        p, m = self.params, self.params.motor
        w = self._window(t_end, p.window)
        fit = self._fit
        fit *= math.exp(-p.window / p.memory)
        if w is not None:
            valid, dl, predicted, x, mid = w
            # a tendon in contact or far off its model tells of the contact, not the load
            ok = valid & ~self.in_contact
            slack = max(p.min_travel, 2 * self.resolution)
            ok &= np.abs(dl - predicted) <= (1 - p.release_ratio) * np.abs(predicted) + slack
            if ok.any():
                per_kg = load_sensitivity(mid, self.geometry, p.gravity)  # [N/kg]
                phi = x * (m.pulley_radius / m.stall_torque) * per_kg  # [m/kg]
                y = dl - predicted
                fit += [np.sum(phi[ok] ** 2), np.sum(phi[ok] * y[ok]), np.sum(y[ok] ** 2), ok.sum()]
        s_pp, s_py, s_yy, s_n = fit
        out = []
        if s_n < p.min_windows or s_pp <= 0:
            return out
        est = s_py / s_pp
        resid = max(s_yy - s_py * est, 0.0) / max(s_n - 1.0, 1.0)
        self.payload, self.payload_sigma = float(est), float(math.sqrt(resid / s_pp))
        if not self.loaded and est >= p.load_threshold and est >= p.sigmas * self.payload_sigma:
            self.loaded = True
            out.append(Event(float(t_end), "payload", None, self.payload))
        elif self.loaded and est < 0.5 * p.load_threshold:
            self.loaded = False
            out.append(Event(float(t_end), "payload_end", None, self.payload))
        return out


# ----------------------------------------------------------------------------- running


@dataclass(frozen=True)
class Watch:
    """A closed-loop run with a detector on its stream."""

    samples: np.ndarray
    """The rig's samples, board time ``t`` [s]."""
    events: list[Event]
    """What the detector flagged, oldest first."""
    actions: list[tuple[float, str]]
    """Board time [s] at which each action ran, and its name."""
    t0: float
    """Board time [s] at which the schedule started."""
    payload: np.ndarray
    """The detector's running payload estimate [kg] after each block, (B, 2): t, kg."""


def watch(rig, schedule, estimator: Estimator, *, detector: PayloadContactDetector | None = None,
          controller=None, actions: Sequence[tuple[float, str, Callable]] = (),
          rate_hz: float | None = None) -> Watch:  # fmt: skip
    """Run ``schedule`` in closed loop (:class:`~origami_lab.experiments.TendonController`
    on ``estimator``'s filtered lengths, as :func:`~origami_lab.experiments.follow`) with
    ``detector`` (default: one on ``estimator``) fed every block.

    ``actions`` are ``(t, name, fn)``: ``fn(rig)`` runs once the schedule's time passes
    ``t`` [s] (e.g. ``lambda r: r.serial.set_payload(0.05)`` on ``mock://``); the board
    time it ran at is recorded. The motors stop at the end, or on error.
    """
    from origami_lab.experiments import TendonController

    controller = TendonController() if controller is None else controller
    detector = PayloadContactDetector(estimator) if detector is None else detector
    live = StreamingReconstructor(estimator)
    todo = sorted(actions, key=lambda a: a[0])
    done, blocks, estimates, t0 = [], [], [], None
    rig.start_stream(estimator.fs_hz if rate_hz is None else rate_hz)
    try:
        while True:
            block = rig.read(timeout=0.05)
            if len(block) == 0:
                continue
            t0 = block["t"][0] if t0 is None else t0
            elapsed = block["t"][-1] - t0
            blocks.append(block)
            detector.update(block)
            estimates.append((block["t"][-1], detector.payload))
            lengths = live.process(block).lengths[-1]
            rig.set_motors(controller(lengths, schedule.targets(elapsed)))
            while todo and elapsed >= todo[0][0]:
                _, name, fn = todo.pop(0)
                fn(rig)
                done.append((float(block["t"][-1]), name))
            if elapsed >= schedule.duration:
                break
    finally:
        rig.stop()
    return Watch(np.concatenate(blocks), list(detector.events), done, float(t0),
                 np.array(estimates))  # fmt: skip


def watch_on_mock(url: str = "mock://?seed=1&speed=max&chain=amplified", cycles: float = 2.0,
                  actions: Sequence[tuple[float, str, Callable]] = (), *,
                  params: SensingParams | None = None, rate_hz: float = 100.0):  # fmt: skip
    """:func:`watch` the paper's cyclic protocol (``cycles`` periods of 16 s) on a
    simulated rig, and return ``(Watch, truth)`` with the truth at every sample.

    The length maps invert the plant's own threads (:func:`~origami_lab.calibration.
    thread_maps`: a perfect calibration, so that the figures are the detector's, not a
    calibration's); the estimator filters at 2 Hz for the controller. For benchmarks,
    tests and the notebook; a real rig needs its own calibration and :func:`watch`.
    """
    from origami_lab import calibration, rig, schedules

    with rig.open_rig(url) as r:
        plant = r.serial.plant
        g = plant.params.body.geometry
        if not isinstance(g, ManipulatorGeometry):
            raise ValueError(
                f"watch_on_mock runs the paper's one-module protocol; {url} is a stack of "
                f"{g.n_modules} modules: drop modules= (or use watch() with the stack's "
                "own schedule and estimator)"
            )
        maps = calibration.thread_maps(plant.tendons, (g.min_tendon_length, g.rest_length))
        est = Estimator(r.chain, maps, g, fs_hz=rate_hz)
        detector = PayloadContactDetector(est, params)
        w = watch(r, schedules.cyclic(cycles=cycles, geometry=g), est, detector=detector,
                  actions=actions)  # fmt: skip
        return w, r.truth(w.samples["t"])


def touches(truth, obstacle, after: float = -math.inf, tolerance: float = 1e-4) -> list:
    """The stretches ``(start, end)`` of board time [s] during which the true tip touched
    ``obstacle`` (within ``tolerance`` [m]) after ``after``, from a
    :class:`~origami_lab.rig.truth.Truth` sampled over the run (``rig.truth(samples["t"])``).
    For scoring a detector only."""
    t = np.asarray(truth.t, dtype=float)
    hit = (t > after) & (obstacle.penetration(truth.tip) > -tolerance)
    edges = np.diff(np.concatenate([[0], hit.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def first_touch(truth, obstacle, after: float = -math.inf, tolerance: float = 1e-4) -> float:
    """Board time [s] of the first of :func:`touches`; inf if the tip never touched."""
    found = touches(truth, obstacle, after, tolerance)
    return found[0][0] if found else math.inf


__all__ = [
    "Event",
    "PayloadContactDetector",
    "SensingParams",
    "Watch",
    "first_touch",
    "free_speed",
    "length_per_count",
    "load_sensitivity",
    "touches",
    "watch",
    "watch_on_mock",
]
