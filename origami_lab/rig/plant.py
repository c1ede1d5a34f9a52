"""The physics twin of the rig: motors, pulleys, tendons, threads, bridges and a tracker.

Signal path, one stage per parameter class::

    duty (n) ─► MotorParams: first-order speed, deadband, speed limit ─► pulley angle
      ─► tendon length l_i (taut tendons, hard stops at the ends of travel)
      ─► BodyParams: configuration by eq. (3); the tip departs from PCC (uneven units)
      ─► ThreadParams: R_i = ohm/m·l + lead (per tendon), play hysteresis, thermal drift
      ─► SensorParams: the bridge + ADC chain of :mod:`origami_lab.bridge` ─► counts (n)

A payload on the tip (:meth:`Plant.set_payload`) loads the motors through the tendons'
tensions; an :class:`Obstacle` stops the tendons that would push the tip through it.
Neither changes a thread's resistance at a given length.

The trackers that watch the tip and the tendons (motion capture, video) are in
:mod:`origami_lab.rig.trackers`; they watch the truth a simulated port declares
(:class:`origami_lab.rig.truth.TruthSource`).

n, the number of tendons, is the geometry's (``BodyParams.geometry.n_tendons``).

Positive duty *pulls*: motor i winds tendon i onto its pulley and shortens it. The plant
keeps its truth (tendon lengths over time, configuration, tip) for scoring; the estimator
must never read it. That history is bounded (see :class:`Plant`): it keeps the points
that linear interpolation needs to give every step's lengths within
``history_tolerance`` (a resting or steadily moving tube adds none), and at most
``history_points`` of them, the newest. Everything random comes from one
``numpy.random.Generator`` seeded at construction, so a seed and a command sequence give
the same numbers.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from origami_lab import bridge, kinematics, thread
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.rig.truth import Truth

if TYPE_CHECKING:  # scipy.spatial costs a kernel ~38 MB: imported where a rotation is asked
    from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class MotorParams:
    """Three Pololu 298:1 micro metal gearmotors with pulleys (Sec. II-B).

    Parameters
    ----------
    no_load_speed : float
        Output-shaft speed at full duty [rad/s]. Pololu's 298:1 HP 6 V gearmotor:
        100 rpm free-run (datasheet); assumption: the HP 6 V version on a 6 V supply.
    time_constant : float
        First-order response of speed to duty [s]. Assumption: 30 ms (the motor's
        mechanical time constant seen through the 298:1 gearbox and a light load).
    deadband : float
        Duty magnitude below which static friction holds the shaft [-]. Assumption: 0.08.
    pulley_radius : float
        Radius the tendon winds on [m]. Assumption: 6 mm (the paper's pulleys are
        "custom-designed" without dimensions), giving about 63 mm/s at full duty.
    stall_torque : float
        Output torque that stalls the motor at full duty [N·m]. Pololu's 298:1 HP 6 V:
        about 70 oz·in ≈ 0.49 N·m (datasheet), 82 N of tendon tension on the 6 mm pulley.
        The speed falls linearly with the load torque τ (the DC motor's speed-torque
        line, scaled by the duty): the motor turns as if driven by the duty
        ``u − τ/stall_torque`` (:meth:`Plant.set_payload`). The plant loads it only with
        a payload or a contact; the tube's own spring (the paper's ≤ 5 N per tendon,
        ≤ 6 % of the stall force) is not modelled.
    """

    no_load_speed: float = 100.0 * 2 * np.pi / 60
    time_constant: float = 0.030
    deadband: float = 0.08
    pulley_radius: float = 0.006
    stall_torque: float = 0.49

    def __post_init__(self) -> None:
        for name in ("no_load_speed", "time_constant", "pulley_radius", "stall_torque"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0 <= self.deadband < 1:
            raise ValueError(f"deadband must be in [0, 1), got {self.deadband!r}")

    def target_speed(self, duty: np.ndarray) -> np.ndarray:
        """Steady output speed [rad/s] for ``duty`` in [-1, 1]; zero inside the deadband."""
        duty = np.asarray(duty, dtype=float)
        mag = np.minimum(np.abs(duty), 1.0) - self.deadband
        return np.sign(duty) * np.maximum(mag, 0.0) * (self.no_load_speed / (1.0 - self.deadband))


@dataclass(frozen=True)
class BodyParams:
    """The origami tube as the tendons see it.

    Parameters
    ----------
    geometry : ManipulatorGeometry or StackGeometry
        d, rest length, number of units, stroke (see :mod:`origami_lab.geometry`); a
        :class:`~origami_lab.geometry.StackGeometry` of 1 … 3 modules for a
        :class:`StackPlant` (each module's units are uneven in the same way).
    stiffness_spread : float
        Relative bending stiffness of the units varies linearly from ``1 + spread`` at the
        base to ``1 - spread`` at the tip, so the bend concentrates toward the tip.
        Tendon lengths still follow eq. (3) exactly (they only see the total bend), but
        the tip departs from the PCC arc by a few millimetres: the model error the
        estimator cannot see. Assumption: 0.15 (hand-folded units differ; the paper's
        Fig. 2 shows uneven folding). 0 makes the body exactly PCC.
    switch_margin : float
        A travel-limit switch closes this far before the hard stop [m].
        Assumption: one end-stop per tendon at the rest length (home) and at full
        stroke; the paper does not describe limits.
    """

    geometry: ManipulatorGeometry = field(default_factory=ManipulatorGeometry)
    stiffness_spread: float = 0.15
    switch_margin: float = 0.2e-3

    def __post_init__(self) -> None:
        if not 0 <= self.stiffness_spread < 1:
            raise ValueError(f"stiffness_spread must be in [0, 1), got {self.stiffness_spread!r}")

    @cached_property
    def link_weights(self) -> np.ndarray:
        """Share of the total bend θ that each unit takes, shape (n_links,), sum 1
        (worked out once, read-only: every truth of the tip reads it)."""
        return _link_weights(self.geometry.n_links, self.stiffness_spread)

    @cached_property
    def module_link_weights(self) -> tuple[np.ndarray, ...]:
        """:attr:`link_weights` of each module of a stack (one entry for one module)."""
        modules = getattr(self.geometry, "modules", (self.geometry,))
        return tuple(_link_weights(m.n_links, self.stiffness_spread) for m in modules)


def _link_weights(n: int, spread: float) -> np.ndarray:
    k = 1.0 + spread * np.linspace(1.0, -1.0, n)
    w = 1.0 / k
    w = w / w.sum()
    w.flags.writeable = False
    return w


@dataclass(frozen=True)
class ThreadParams:
    """The conductive-thread tendons as resistors.

    Parameters
    ----------
    tendons : ConductiveThread per tendon, or None
        Per-tendon law ``R = ohm_per_m l + lead_ohm``. Default (None):
        :func:`origami_lab.thread.rig_tendons` for the body's geometry: each tendon reads
        the paper's own range (9.65–10.2, 9.5–10.5, 9.65–10.35 Ω, Sec. III-B) between
        the rest length and the pull of a 30° bend -- the fabrication offsets.
    hysteresis : float
        Width of a play (backlash) band on the sensed length [m]: reversing the motion
        changes nothing until the tendon has moved this far. Assumption: 0.3 mm
        (thread slip at the contacts; Fig. 4D shows small cycle-to-cycle differences).
    tempco : float
        Relative resistance change per kelvin [1/K]. Stainless steel: about 1e-3 /K
        (handbook value).
    drift_k_per_sqrt_s : float
        Random-walk strength of each thread's temperature [K/√s]; 0 (default) turns the
        thermal drift off. Assumption: 0.02 K/√s is a draughty lab bench.
    """

    tendons: tuple[thread.ConductiveThread, ...] | None = None
    hysteresis: float = 0.3e-3
    tempco: float = 1.0e-3
    drift_k_per_sqrt_s: float = 0.0

    def __post_init__(self) -> None:
        if self.tendons is not None and len(self.tendons) < 1:
            raise ValueError(f"tendons needs one thread per tendon, got {len(self.tendons)}")
        if self.hysteresis < 0 or self.drift_k_per_sqrt_s < 0:
            raise ValueError("hysteresis and drift_k_per_sqrt_s must be >= 0")


@dataclass(frozen=True)
class SensorParams:
    """Bridge and ADC of each channel.

    Parameters
    ----------
    chain : bridge.ReadoutChain
        Default :func:`origami_lab.bridge.paper_chain` (the paper's setup as assumed by
        the kit: ~10 Ω arms on 5 V, node B straight into the Uno's 10-bit ADC).
    noise_v : float
        Gaussian voltage noise at the ADC pin [V rms]. Assumption: 3 mV (≈ 0.6 LSB of the
        Uno; PWM pickup from the motor leads).
    """

    chain: bridge.ReadoutChain = field(default_factory=bridge.paper_chain)
    noise_v: float = 3.0e-3


def default_tendons(geometry) -> tuple[thread.ConductiveThread, ...]:
    """One thread per tendon of ``geometry``: :func:`origami_lab.thread.rig_tendons`, the
    paper's three ranges (cycled for a rig with more tendons).

    A :class:`~origami_lab.geometry.StackGeometry`'s tendons are module by module the
    threads of that module alone (so a one-module stack's are the module's): an upper
    module's tendon is the same thread, ``R = ohm_per_m·l + lead``, over its longer length
    (12.5–16.1 Ω over their travel for the second module's, 15.5–21.7 Ω for the third's,
    which the paper's chain still reads well inside its ADC range).
    """
    if isinstance(geometry, StackGeometry):
        return tuple(t for m in geometry.modules for t in default_tendons(m))
    ranges = thread.PAPER_TENDON_RANGES
    return thread.rig_tendons(
        geometry.rest_length,
        contraction=1.5 * geometry.d * np.radians(30),
        ranges=tuple(ranges[i % len(ranges)] for i in range(geometry.n_tendons)),
    )


def tendon_resistance_range(body: BodyParams, threads: ThreadParams) -> tuple[float, float]:
    """Lowest and highest thread resistance [Ω] over the working range, all tendons."""
    th = threads.tendons or default_tendons(body.geometry)
    lo, hi = _travel(body.geometry)  # each tendon's travel (a stack's differ)
    r = np.array([t.resistance(np.array([a, b])) for t, a, b in zip(th, lo, hi, strict=True)])
    return float(r.min()), float(r.max())


def amplified_sensor(params: PlantParams | None = None, margin: float = 0.02) -> SensorParams:
    """The kit's amplified readout (:func:`origami_lab.bridge.recommended_design`, the
    circuit of hardware/bridge.md) designed for these threads.

    The design covers the tendons' whole working range plus ``margin`` (relative) on each
    side; the noise at the ADC pin stays that of :class:`SensorParams`.
    """
    p = PlantParams() if params is None else params
    lo, hi = tendon_resistance_range(p.body, p.thread)
    best = bridge.recommended_design(r_range=(lo * (1 - margin), hi * (1 + margin)))
    return replace(p.sensor, chain=best.chain())


@dataclass(frozen=True)
class PlantParams:
    """Everything the rig's physics twin needs; each part documents its sources."""

    motor: MotorParams = field(default_factory=MotorParams)
    body: BodyParams = field(default_factory=BodyParams)
    thread: ThreadParams = field(default_factory=ThreadParams)
    sensor: SensorParams = field(default_factory=SensorParams)


HISTORY_TOLERANCE = 1e-6
"""Default :attr:`Plant.history_tolerance` [m]: 1 µm, far below anything the kit
measures (one ADC count is about 1.9 mm of tendon on the paper's chain and 0.13 mm on the
amplified one; the trackers' noise is 0.2–0.3 mm)."""

HISTORY_MAX_TRAVEL = 0.5e-3
"""Default :attr:`Plant.history_max_travel` [m]: a point at least every 0.5 mm that a
tendon travels. The tip is not linear in the lengths, and consumers interpolate it too:
along a segment whose lengths move by Δl, the tip leaves its chord by at most
‖∇²tip‖·Δl²/8, about 1 µm for Δl = 0.5 mm on this tube (2.4 mm with no such bound)."""

HISTORY_POINTS = 2**18
"""Default :attr:`Plant.history_points`: 262,144 points of 32 bytes, 8 MiB at most.
A tendon at the motors' top speed (63 mm/s) needs 126 points per simulated second, so
this holds at least 35 minutes of unbroken full-speed motion, far more of the paper's
slow cycles; a tube at rest needs none."""


class Plant:
    """The rig's physics, stepped by the (simulated) firmware.

    Parameters
    ----------
    params : PlantParams
    seed : int
        Seeds every random draw (ADC noise, thermal drift).
    history_tolerance : float, optional
        [m] How far linear interpolation of the kept history may be from the lengths of
        any step (default :data:`HISTORY_TOLERANCE`).
    history_points : int, optional
        Most history points kept (default :data:`HISTORY_POINTS`); past it the oldest
        quarter is dropped.
    history_max_travel : float, optional
        [m] Most any tendon moves between kept points (default
        :data:`HISTORY_MAX_TRAVEL`), which bounds the error of an interpolated tip.

    Notes
    -----
    State advances only through :meth:`step`; :meth:`counts` reads the sensors at the
    current state. :meth:`truth` gives the recorded history.

    The history is what the scorers read: :meth:`truth`, the trackers
    (:class:`MocapTracker`, :class:`VideoTracker`, which interpolate it at their frame
    rates) and lookups at board sample times. All of them interpolate linearly, so the
    plant keeps only the steps that linear interpolation cannot do without, by the
    swinging-door test: a step is dropped while one straight line from the last kept
    point to the newest step passes within ``history_tolerance`` of every tendon length
    of every step in between, and while no tendon has moved more than
    ``history_max_travel`` from that point. Rest adds nothing, motion a point per
    ``history_max_travel`` of travel (some tens more per start or stop: the motor's
    30 ms transient). ``mock://`` steps its plant on every read of the driver's reader
    thread, about 330 times a second at speed=1, and each step used to be kept.
    """

    def __init__(
        self,
        params: PlantParams | None = None,
        seed: int = 0,
        *,
        history_tolerance: float | None = None,
        history_points: int | None = None,
        history_max_travel: float | None = None,
    ) -> None:
        self.params = PlantParams() if params is None else params
        self.rng = np.random.default_rng(seed)
        g = self.params.body.geometry
        if isinstance(g, StackGeometry) and not isinstance(self, StackPlant):
            raise ValueError(
                f"a body of {g.n_modules} stacked module(s) needs a StackPlant, got Plant"
            )
        lo, hi = _travel(g)
        self.l_max = float(hi.max())
        self.l_min = float(lo.min())
        self._lo, self._hi = lo.tolist(), hi.tolist()  # each tendon's own hard stops
        margin = self.params.body.switch_margin  # and the lengths its two switches close at
        self._switches = [(a + margin, b - margin) for a, b in zip(self._lo, self._hi, strict=True)]
        self.t = 0.0
        n = self.n_tendons = g.n_tendons
        """Tendons (and motors, channels): ``geometry.n_tendons``."""
        # State as Python floats: three motors are too few for numpy to pay off per step.
        self._w = [0.0] * n  # output-shaft speeds [rad/s], + winds in
        self._l = hi.tolist()  # tendon lengths [m], at home
        self._s = list(self._l)  # play-operator state: the length the thread "reads"
        self._temp = np.zeros(n)  # thread temperature offsets [K]
        self._driven = [0.0] * n  # target speeds of the last step [rad/s]
        self._duty = (0.0,) * n  # the duties they follow from
        th = self.params.thread.tendons
        if th is None:
            th = default_tendons(g)
        if len(th) != n:
            raise ValueError(
                f"the geometry has {n} tendons but ThreadParams.tendons {len(th)} threads"
            )
        self.tendons = th
        """The threads in use, one per tendon."""
        self._ohm_per_m = np.array([t.ohm_per_m for t in th])
        self._lead = np.array([t.lead_ohm for t in th])
        self._ohm_list, self._lead_list = self._ohm_per_m.tolist(), self._lead.tolist()
        r_grid, v_grid = self._adc_table()
        self._r_range = float(r_grid[0]), float(r_grid[-1])
        self._v_step = float(r_grid[1] - r_grid[0])  # a uniform grid: index by arithmetic
        self._v_list = v_grid.tolist()
        self._normals: list[float] = []
        tol = HISTORY_TOLERANCE if history_tolerance is None else float(history_tolerance)
        cap = HISTORY_POINTS if history_points is None else history_points
        if not 0 < tol < math.inf:
            raise ValueError(f"history_tolerance must be a length > 0 [m], got {tol!r}")
        if isinstance(cap, bool) or int(cap) != cap or cap < 4:
            raise ValueError(f"history_points must be an integer >= 4, got {cap!r}")
        travel = HISTORY_MAX_TRAVEL if history_max_travel is None else float(history_max_travel)
        if not tol < travel <= math.inf:
            raise ValueError(
                f"history_max_travel must be a length > history_tolerance ({tol} m) [m] "
                f"(inf: no bound), got {travel!r}"
            )
        self.history_tolerance = tol
        """[m] Bound on |interpolated − true| tendon length at every step."""
        self.history_points = int(cap)
        """Most points the history keeps (the newest)."""
        self.history_max_travel = travel
        """[m] Most any tendon moves between kept points."""
        # The kept points as flat arrays of doubles, not lists of tuples: millions of
        # small objects would be rescanned by the garbage collector. The last kept point
        # is the "door"'s hinge; the newest step waits as the candidate end of its line.
        self._hist_t = array("d", [0.0])
        self._hist_l = array("d", self._l)
        self._hinge = list(self._l)
        self._door = [-math.inf, math.inf] * n
        self._pending_t: float | None = None
        self._pending_l: list[float] = []
        self._world: _World | None = None  # a payload or an obstacle, when set

    def _adc_table(self) -> tuple[np.ndarray, np.ndarray]:
        """ADC input [V] of the chain on a fine grid of resistance, for fast lookups."""
        r_lo = float(self._lead.min()) + 0.5 * float(self._ohm_per_m.min()) * self.l_min
        r_hi = 2.0 * float((self._ohm_per_m * self.l_max + self._lead).max())
        r = np.linspace(r_lo, r_hi, 20001)  # ~0.1 mΩ steps: far below one count
        return r, self.params.sensor.chain.adc_input(r)

    @property
    def lengths(self) -> np.ndarray:
        """Tendon lengths now [m], shape (n_tendons,)."""
        return np.array(self._l)

    @property
    def speed(self) -> np.ndarray:
        """Motor output speeds now [rad/s], shape (n_tendons,); positive winds the tendon in."""
        return np.array(self._w)

    def step(self, dt: float, duty) -> None:
        """Advance by ``dt`` [s] with constant motor ``duty`` (n_tendons,) in [-1, 1].

        Speed follows ω̇ = (ω_target − ω)/τ, integrated exactly over the step; lengths
        stop at the hard stops (and the motor stalls there).
        """
        if dt <= 0:
            return
        targets = self._targets(duty)
        world = self._world  # payload and contact (the section at the end of the class)
        if world is not None or any(targets) or any(self._w):  # else at rest: nothing moves
            m = self.params.motor
            tau, radius = m.time_constant, m.pulley_radius
            decay = math.exp(-dt / tau)
            h = 0.5 * self.params.thread.hysteresis
            if world is not None:
                targets, before = world.targets(self, self._duty), (self._l[:], self._s[:])
            for i, (target, lo, hi) in enumerate(zip(targets, self._lo, self._hi, strict=True)):
                w = self._w[i]
                angle = target * dt + (w - target) * tau * (1.0 - decay)
                new = self._l[i] - radius * angle
                length = lo if new < lo else hi if new > hi else new  # the hard stops
                self._w[i] = 0.0 if length != new else target + (w - target) * decay
                self._l[i] = length
                s_lo, s_hi, s = length - h, length + h, self._s[i]  # the play band
                self._s[i] = s_lo if s < s_lo else s_hi if s > s_hi else s
            if world is not None:
                world.stop_at_obstacle(self, *before)
        drift = self.params.thread.drift_k_per_sqrt_s
        if drift > 0:
            self._temp += drift * math.sqrt(dt) * self.rng.standard_normal(self.n_tendons)
        self.t += dt
        self._record(self.t, self._l)

    def _record(self, t: float, lengths: list[float]) -> None:
        """Add step (t, lengths) to the history, dropping the previous step if a line
        from the hinge to this one passes within the tolerance of all it would replace.

        Called on every step: three tendons unrolled, plain floats.
        """
        if self.n_tendons != 3:
            self._record_any(t, lengths)
            return
        tp, lp = self._pending_t, self._pending_l
        self._pending_t, self._pending_l = t, lengths[:]
        if tp is None:
            return
        tol, t0 = self.history_tolerance, self._hist_t[-1]
        h0, h1, h2 = self._hinge
        x0, x1, x2 = lengths
        dn = t - t0
        # A point every max_travel at least: the tip is not linear in the lengths, and
        # consumers interpolate the tip too.
        travel = self.history_max_travel
        if abs(x0 - h0) <= travel and abs(x1 - h1) <= travel and abs(x2 - h2) <= travel:
            dp = tp - t0
            p0, p1, p2 = lp
            door = self._door  # per tendon, the slopes from the hinge that keep every
            lo0, hi0, lo1, hi1, lo2, hi2 = door  # dropped step within the tolerance
            a = (p0 - tol - h0) / dp
            lo0 = a if a > lo0 else lo0
            a = (p0 + tol - h0) / dp
            hi0 = a if a < hi0 else hi0
            a = (p1 - tol - h1) / dp
            lo1 = a if a > lo1 else lo1
            a = (p1 + tol - h1) / dp
            hi1 = a if a < hi1 else hi1
            a = (p2 - tol - h2) / dp
            lo2 = a if a > lo2 else lo2
            a = (p2 + tol - h2) / dp
            hi2 = a if a < hi2 else hi2
            if (
                lo0 <= (x0 - h0) / dn <= hi0
                and lo1 <= (x1 - h1) / dn <= hi1
                and lo2 <= (x2 - h2) / dn <= hi2
            ):  # the pending step lies on the line from the hinge to this one: drop it
                door[:] = (lo0, hi0, lo1, hi1, lo2, hi2)
                return
        self._keep(tp, lp)

    def _keep(self, tp: float, lp: list[float]) -> None:
        """Keep the pending step: it becomes the hinge of the next line."""
        n = self.n_tendons
        self._hist_t.append(tp)
        self._hist_l.extend(lp)
        self._hinge = lp
        self._door = [-math.inf, math.inf] * n
        if len(self._hist_t) >= self.history_points:  # room for the pending one as well
            drop = len(self._hist_t) // 4
            del self._hist_t[:drop]
            del self._hist_l[: n * drop]

    def _record_any(self, t: float, lengths: list[float]) -> None:
        """:meth:`_record` for any number of tendons (the same test, as a loop)."""
        tp, lp = self._pending_t, self._pending_l
        self._pending_t, self._pending_l = t, lengths[:]
        if tp is None:
            return
        tol, t0 = self.history_tolerance, self._hist_t[-1]
        dn, dp = t - t0, tp - t0
        travel = self.history_max_travel
        if all(abs(x - h) <= travel for x, h in zip(lengths, self._hinge, strict=True)):
            door = list(self._door)
            ok = True
            for i, (h, p, x) in enumerate(zip(self._hinge, lp, lengths, strict=True)):
                door[2 * i] = max(door[2 * i], (p - tol - h) / dp)
                door[2 * i + 1] = min(door[2 * i + 1], (p + tol - h) / dp)
                ok = ok and door[2 * i] <= (x - h) / dn <= door[2 * i + 1]
            if ok:
                self._door = door
                return
        self._keep(tp, lp)

    @property
    def history_size(self) -> int:
        """Points the history holds now (at most :attr:`history_points`)."""
        return len(self._hist_t) + (self._pending_t is not None)

    def _targets(self, duty) -> list[float]:
        """Target speeds [rad/s] of the motors at ``duty``; they become the driven ones
        (duties change only with a command: the last ones' targets are reused)."""
        duty = tuple(duty)
        if duty != self._duty:
            m = self.params.motor
            db, scale = m.deadband, m.no_load_speed / (1.0 - m.deadband)
            self._duty = duty
            self._driven = [math.copysign(max(min(abs(u), 1.0) - db, 0.0) * scale, u) for u in duty]
        return self._driven

    def time_to_limits(self, resolution: float = 0.5e-3, duty=None) -> float:
        """Time [s] in which no tendon can reach a limit switch it is not on yet.

        At least ``resolution`` [s]; the firmware model steps no further between two
        looks at its end-stops (inf when nothing moves, or nothing can reach one).
        ``duty`` is the next step's (default: the last step's). The bound follows from
        the motor's first-order response: a driven tendon's speed stays between its speed
        now and its target speed, and a coasting one (duty in the deadband, or held at an
        end-stop) travels at most ``|ω|·τ·r`` more in all. A tendon on a switch can only
        reach the other one (leaving a switch changes no duty on the pins).
        """
        m = self.params.motor
        radius, tau = m.pulley_radius, m.time_constant
        targets = self._driven if duty is None else self._targets(duty)
        # A payload may turn a motor with no duty, or faster than its duty: bound every
        # tendon by the top speed then.
        loaded = self._world is not None and self._world.payload is not None
        top = m.no_load_speed if loaded else 0.0
        soonest = math.inf
        for x, (s_in, s_home), w, target in zip(
            self._l, self._switches, self._w, targets, strict=True
        ):
            if not (w or target or loaded):
                continue
            to_lo, to_hi = x - s_in, s_home - x  # to where the switches close
            gap = min(to_lo, to_hi) if to_lo > 0 and to_hi > 0 else max(to_lo, to_hi)
            speed = max(abs(w), abs(target), top) * radius
            if target or loaded or abs(w) * tau * radius >= gap:  # coasting: may get there
                soonest = min(soonest, gap / speed)
        return soonest if soonest == math.inf else max(resolution, soonest)

    def limit_list(self) -> list[int]:
        """:meth:`limits` as a list of ints (the firmware model's fast path)."""
        return [
            1 if x <= s_in else -1 if x >= s_home else 0
            for x, (s_in, s_home) in zip(self._l, self._switches, strict=True)
        ]

    def limits(self) -> np.ndarray:
        """Travel-limit switches, shape (n_tendons,): +1 fully pulled in, −1 at home, 0 free."""
        return np.array(self.limit_list(), dtype=np.int8)

    def resistance(self) -> np.ndarray:
        """Thread resistances [Ω] now, shape (n_tendons,) (hysteresis and drift included)."""
        return np.array(self._resistance_list())

    def _resistance_list(self) -> list[float]:
        """:meth:`resistance` as plain floats: ``R = ohm_per_m·s + lead`` per thread at the
        length ``s`` it reads, times ``1 + tempco·ΔT`` with the drift on."""
        threads = zip(self._ohm_list, self._s, self._lead_list, strict=True)
        r = [k * s + lead for k, s, lead in threads]
        if self.params.thread.drift_k_per_sqrt_s > 0:  # else the temperatures stay 0
            tempco = self.params.thread.tempco
            r = [x * (1.0 + tempco * warm) for x, warm in zip(r, self._temp.tolist(), strict=True)]
        return r

    def adc_volts(self) -> list[float]:
        """Every channel's voltage at the ADC input now [V], noise included.

        The chain's noise-free input comes from a table of
        :meth:`bridge.ReadoutChain.adc_input` (interpolated, error below 1 µV), or from the
        chain itself outside the table; the noise is :class:`SensorParams`'s.
        """
        s = self.params.sensor
        r = self._resistance_list()
        lo, hi = self._r_range
        if lo <= min(r) and max(r) <= hi:
            # Called for every sample: plain floats on the uniform grid beat numpy here.
            step, v_grid = self._v_step, self._v_list
            v = []
            for ri in r:
                x = (ri - lo) / step
                k = min(int(x), len(v_grid) - 2)
                v.append(v_grid[k] + (x - k) * (v_grid[k + 1] - v_grid[k]))
        else:
            v = s.chain.adc_input(np.array(r)).tolist()
        if s.noise_v > 0:
            v = [x + s.noise_v * self._next_normal() for x in v]
        return v

    def counts(self) -> np.ndarray:
        """ADC counts of every channel now (noisy, quantized), int64 (n_tendons,): the
        chain's ADC applied to :meth:`adc_volts`."""
        return np.array(self.count_list(), dtype=np.int64)

    def count_list(self) -> list[int]:
        """:meth:`counts` as a list of ints (the firmware model's fast path)."""
        adc = self.params.sensor.chain.adc
        return [adc.code(v) for v in self.adc_volts()]

    def _next_normal(self) -> float:
        """The next standard normal of :attr:`rng`, drawn 3072 at a time."""
        if not self._normals:
            self._normals = self.rng.standard_normal(3072).tolist()[::-1]
        return self._normals.pop()

    def tip_of(self, lengths) -> tuple[kinematics.Config, np.ndarray, Rotation]:
        """The body's true shape for tendon lengths (..., n_tendons) [m]: (Config, tip, rotation).

        The tendons obey eq. (3); the tip follows the uneven units
        (:func:`uneven_tip`), not the PCC arc.
        """
        body = self.params.body
        cfg = kinematics.tendons_to_config(lengths, body.geometry)
        tip, rot = uneven_tip(cfg, body.link_weights)
        return cfg, tip, rot

    def shape_of(self, lengths) -> tuple[kinematics.Config, np.ndarray]:
        """(Config, tip) of :meth:`tip_of`, without the rotation: what a live ghost and a
        tip error need, several times a second."""
        body = self.params.body
        cfg = kinematics.tendons_to_config(lengths, body.geometry)
        return cfg, uneven_tip_position(cfg, body.link_weights)

    def snapshot(self) -> tuple[np.ndarray, kinematics.Config, np.ndarray]:
        """(lengths (n_tendons,), Config, tip (3,)) now: the truth a ghost or a score needs."""
        lengths = self.lengths
        cfg, tip = self.shape_of(lengths[None])
        return lengths, type(cfg)(*(x[0] for x in cfg)), tip[0]

    def truth(self) -> Truth:
        """The plant's history with its configuration and tip, up to now (see :class:`Plant`).

        It starts at the plant's t = 0, or later once more than :attr:`history_points`
        points were needed; it ends with the current state exactly.
        """
        t = np.array(self._hist_t)
        lengths = np.array(self._hist_l).reshape(-1, self.n_tendons)
        if self._pending_t is not None:
            t = np.append(t, self._pending_t)
            lengths = np.vstack([lengths, self._pending_l])
        cfg, tip = self.shape_of(lengths)
        return Truth(t, lengths, cfg, tip, lambda: self.tip_of(lengths)[2])

    # ------------------------------------------------------------ payload and contact

    def set_payload(self, mass: float, gravity=None) -> None:
        """Hang a payload of ``mass`` [kg] on the tip (0 removes it), from now on.

        Its weight ``F = mass · gravity`` [N] acts on the tip. By virtual work, tendon i
        carries the tension ``T_i = max(0, F · ∂tip/∂l_i)`` [N] (∂tip/∂l_i of the body's
        true, uneven tip): the share of the weight that would
        lengthen it; a tendon the weight would shorten goes slack (central differences
        of 10 µm, the Jacobian kept while no tendon moves 0.5 mm). Its motor then sees
        the torque ``T_i · r`` [N·m] (``r``: the pulley radius) and turns as if driven by
        the duty ``u_i − T_i r / stall_torque`` (:class:`MotorParams`): it needs more
        duty to pull at the same speed, pulls slower and releases faster under the same
        duty, and sags (the load turns it back) once ``T_i r / stall_torque`` exceeds
        the deadband that static friction holds. The threads' resistance does not change
        with tension (the paper: 3.7281 ± 0.0039 Ω under 0–10 N), so the sensors see a
        payload only through the motion it changes.

        Parameters
        ----------
        mass : float
            Payload [kg], ≥ 0.
        gravity : array_like (3,), optional
            Gravity in the base frame [m/s²]. Default (0, 0, 9.81): assumption, the tube
            hangs from its base (z, from the base toward the tip, points down), so the
            weight stretches the tube and every tendon holds a share of it. An upright
            tube, (0, 0, −9.81), is compressed by its payload, which the tendons do not
            hold.
        """
        mass = float(mass)
        if not (math.isfinite(mass) and mass >= 0):
            raise ValueError(f"payload mass must be >= 0 [kg], got {mass!r}")
        g = np.array((0.0, 0.0, 9.81) if gravity is None else gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be a finite vector (3,) [m/s²], got {gravity!r}")
        self._set_world(payload=mass * g)

    def set_obstacle(self, obstacle: Obstacle | None) -> None:
        """Put an :class:`Obstacle` in the tip's way (None removes it), from now on.

        A tendon whose motion in a step would push the tip further into the obstacle
        stops where it is and its motor stalls (speed 0, whatever the duty); the others
        move on. The duty stays on the stalled motor: that, with a length that no longer
        follows it, is what a contact looks like from the rig.
        """
        if obstacle is not None and not isinstance(obstacle, Obstacle):
            raise TypeError(f"obstacle must be an Obstacle or None, got {obstacle!r}")
        self._set_world(obstacle=obstacle)

    def _set_world(self, **change) -> None:
        new = replace(self._world or _World(), **change, _cache={})
        if new.payload is not None and not np.any(new.payload):
            new = replace(new, payload=None)  # no weight: no payload
        self._world = None if new.payload is None and new.obstacle is None else new
        self._duty = ()  # the targets change: recompute them at the next step

    @property
    def payload_force(self) -> np.ndarray:
        """The payload's weight on the tip now [N], (3,) in the base frame (zeros: none)."""
        w = self._world
        return np.zeros(3) if w is None or w.payload is None else w.payload.copy()

    @property
    def obstacle(self) -> Obstacle | None:
        """The obstacle in place, or None."""
        return None if self._world is None else self._world.obstacle

    def tensions(self) -> np.ndarray:
        """Tension each tendon holds against the payload now [N], (n_tendons,)."""
        w = self._world
        if w is None or w.payload is None:
            return np.zeros(self.n_tendons)
        return np.array(w.tensions(self))

    def in_contact(self) -> bool:
        """True while the tip touches the obstacle (within 0.1 mm)."""
        w = self._world
        if w is None or w.obstacle is None:
            return False
        return bool(w.obstacle.penetration(self._tip_now()) > -1e-4)

    def _tip_now(self, lengths=None) -> np.ndarray:
        """Tip [m] for ``lengths`` (..., n) (default: now)."""
        lengths = np.asarray(self._l if lengths is None else lengths, dtype=float)
        body = self.params.body
        cfg = kinematics.tendons_to_config(lengths, body.geometry)
        return uneven_tip_position(cfg, body.link_weights)


@dataclass(frozen=True)
class Obstacle:
    """A plane the tip cannot pass: it stays where ``normal · tip ≤ offset``.

    Parameters
    ----------
    normal : array_like (3,)
        Direction into the obstacle, in the base frame (normalized here).
    offset : float
        Distance of the plane from the base's origin along ``normal`` [m].

    Only the tip is checked, not the rest of the backbone (assumption: the tip is the
    part that meets things first as the tube bends toward them).
    """

    normal: tuple[float, float, float]
    offset: float

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not np.all(np.isfinite(n)) or not np.linalg.norm(n) > 0:
            raise ValueError(f"normal must be a non-zero vector (3,), got {self.normal!r}")
        if not math.isfinite(self.offset):
            raise ValueError(f"offset must be finite [m], got {self.offset!r}")
        object.__setattr__(self, "normal", tuple(float(x) for x in n / np.linalg.norm(n)))
        object.__setattr__(self, "offset", float(self.offset))

    @classmethod
    def parse(cls, text) -> Obstacle | None:
        """``AXIS:OFFSET`` with AXIS one of x, y, z, -x, -y, -z and OFFSET [m]: ``x:0.02``
        is the wall x = 20 mm, the tip kept at x ≤ 20 mm (``mock://?obstacle=x:0.02``).
        An Obstacle or None passes through."""
        if text is None or isinstance(text, Obstacle):
            return text
        axis, sep, value = str(text).partition(":")
        axes = {"x": (1, 0, 0), "y": (0, 1, 0), "z": (0, 0, 1)}
        sign = -1.0 if axis.startswith("-") else 1.0
        try:
            if not sep or axis.lstrip("+-") not in axes:
                raise ValueError
            return cls(tuple(sign * c for c in axes[axis.lstrip("+-")]), float(value))
        except ValueError:
            raise ValueError(
                f"an obstacle is AXIS:OFFSET (AXIS in x, y, z, -x, -y, -z; OFFSET in m), "
                f"got {text!r}"
            ) from None

    def penetration(self, tip) -> np.ndarray:
        """How far ``tip`` (..., 3) [m] is inside the obstacle [m] (negative: outside)."""
        return np.asarray(tip, dtype=float) @ np.asarray(self.normal) - self.offset


@dataclass(frozen=True)
class _World:
    """What the world does to the plant: a payload's weight [N] and an obstacle."""

    payload: np.ndarray | None = None
    obstacle: Obstacle | None = None
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def tensions(self, plant: Plant) -> list[float]:
        """T_i = max(0, F · ∂tip/∂l_i) [N], the Jacobian kept while no tendon moved
        more than 0.5 mm (the weight's share changes slowly with the pose)."""
        c = self._cache
        now = plant._l
        if "at" not in c or max(abs(a - b) for a, b in zip(now, c["at"], strict=True)) > 5e-4:
            h, eye = 1e-5, np.eye(plant.n_tendons)
            tips = plant._tip_now(np.vstack([np.array(now) + h * eye, np.array(now) - h * eye]))
            jac = (tips[: plant.n_tendons] - tips[plant.n_tendons :]) / (2 * h)  # ∂tip/∂l_i
            c["at"], c["t"] = list(now), np.maximum(jac @ self.payload, 0.0).tolist()
        return c["t"]

    def targets(self, plant: Plant, duty) -> list[float]:
        """Target speeds [rad/s] with each motor's load torque taken off its duty."""
        m = plant.params.motor
        db, scale = m.deadband, m.no_load_speed / (1.0 - m.deadband)
        if self.payload is None:
            return list(plant._driven)
        per_duty = m.pulley_radius / m.stall_torque  # duty lost per newton of tension
        out = []
        for u, tension in zip(duty, self.tensions(plant), strict=True):
            u = max(min(u, 1.0), -1.0) - tension * per_duty
            out.append(math.copysign(max(abs(u) - db, 0.0) * scale, u))
        return out

    def stop_at_obstacle(self, plant: Plant, before_l: list[float], before_s: list[float]) -> None:
        """Undo this step's motion of every tendon that pushes the tip into the obstacle."""
        if self.obstacle is None:
            return
        after = list(plant._l)
        n = plant.n_tendons
        # Far from the plane, skip the check: the tip moves at most `gain` times as far
        # as the tendons (3 L/d bounds the PCC tip's Jacobian, with room to spare).
        c, g = self._cache, plant.params.body.geometry
        if isinstance(g, StackGeometry):  # the whole stack's height over its least radius
            gain = 3.0 * g.rest_height / min(g.tendon_radii)
        else:
            gain = 3.0 * g.rest_length / g.d
        c["travel"] = c.get("travel", 0.0) + max(
            abs(a - b) for a, b in zip(after, before_l, strict=True)
        )
        if "pen" in c and c["pen"] + gain * c["travel"] < 0:
            return
        c["travel"] = 0.0
        # the step as a whole, then each tendon's own share of it
        alone = [[*before_l[:i], after[i], *before_l[i + 1 :]] for i in range(n)]
        probe = np.array([before_l, after, *alone])
        pen = self.obstacle.penetration(plant._tip_now(probe))
        c["pen"] = float(pen[1])
        if pen[1] <= 0 or pen[1] <= pen[0]:
            return  # outside, or moving out
        for i in range(n):
            if pen[2 + i] > pen[0] and after[i] != before_l[i]:
                plant._l[i], plant._s[i], plant._w[i] = before_l[i], before_s[i], 0.0
        c["pen"] = float(pen[0])  # about where the tip stays


def uneven_tip(cfg: kinematics.Config, weights) -> tuple[np.ndarray, Rotation]:
    """Tip of a tube whose units share the bend θ unevenly: arcs of θ·w_k, length L/n each.

    Each unit is a constant-curvature arc in the bending plane φ, so with equal weights
    this is the PCC arc (:func:`origami_lab.kinematics.arc_tip_position`).

    Parameters
    ----------
    cfg : Config
        L [m], φ [rad], θ [rad], each shape (N,).
    weights : array_like, shape (n,)
        Share of θ per unit, summing to 1.

    Returns
    -------
    tip : ndarray, shape (N, 3)
        Tip position [m] in the base frame.
    rotation : Rotation
        Tip orientation: a turn by θ about (−sin φ, cos φ, 0).
    """
    from scipy.spatial.transform import Rotation

    tip = uneven_tip_position(cfg, weights)
    phi, theta = (np.asarray(x, dtype=float) for x in cfg[1:])
    axis = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], axis=-1)
    rot = Rotation.from_rotvec(axis.reshape(-1, 3) * theta.reshape(-1, 1))
    return tip, rot


def uneven_tip_position(cfg: kinematics.Config, weights) -> np.ndarray:
    """The tip (..., 3) [m] of :func:`uneven_tip`, without its orientation (cheaper)."""
    L, phi, theta = (np.asarray(x, dtype=float) for x in cfg)
    w = np.asarray(weights, dtype=float)
    seg = L[..., None] / w.size
    th_k = theta[..., None] * w
    start = np.concatenate([np.zeros_like(th_k[..., :1]), np.cumsum(th_k, -1)[..., :-1]], -1)
    mid = start + 0.5 * th_k
    chord = seg * np.sinc(0.5 * th_k / np.pi)  # 2 (s/θ) sin(θ/2), finite at θ = 0
    radial = (chord * np.sin(mid)).sum(-1)
    z = (chord * np.cos(mid)).sum(-1)
    return np.stack([radial * np.cos(phi), radial * np.sin(phi), z], axis=-1)


def _travel(geometry) -> tuple[np.ndarray, np.ndarray]:
    """Each tendon's (shortest, rest) length [m], arrays of shape (n_tendons,)."""
    if isinstance(geometry, StackGeometry):
        return geometry.min_tendon_lengths, geometry.rest_lengths
    n = geometry.n_tendons
    return np.full(n, geometry.min_tendon_length), np.full(n, geometry.rest_length)


class StackPlant(Plant):
    """The physics twin of a stack of modules (issue 14): one motor and thread per tendon.

    ``params.body.geometry`` is a :class:`~origami_lab.geometry.StackGeometry`; its
    tendons, module by module, are the rig's channels and follow its routing: a tendon
    ending at module k's top spans every module below, so its home is
    ``StackGeometry.rest_lengths`` and its travel its own module's ``stroke`` below that
    (:attr:`~origami_lab.geometry.StackGeometry.min_tendon_lengths`), with a limit switch
    at both ends as on one module. Motors, threads (:func:`default_tendons`: each
    module's threads, over their longer lengths), bridges, ADC and the history are
    :class:`Plant`'s.

    The shape: the tendons are taut, so the modules' configurations are
    :func:`~origami_lab.kinematics.stack_tendons_to_configs` of the lengths (base up);
    each module's units share its bend unevenly as one module's do
    (:attr:`BodyParams.module_link_weights`, :func:`stack_uneven_tip`), the tip departs
    from the PCC stack by a few millimetres per module. The truth's ``config`` has fields
    (N, n_modules); its ``tip`` and ``tip_rotation`` are the top plate's.

    Holding the lower modules' tendons and pulling an upper module's bends that module
    alone; pulling a lower module's tendon with the upper tendons held bends the upper
    module back the other way (its tendons keep their lengths over a changed path), as a
    real stack routed this way does.
    """

    def __init__(self, params: PlantParams | None = None, seed: int = 0, **history) -> None:
        if params is None:
            params = PlantParams(body=BodyParams(geometry=StackGeometry.uniform(2)))
        g = params.body.geometry
        if not isinstance(g, StackGeometry):
            raise ValueError(
                "StackPlant needs params.body.geometry to be a StackGeometry, got "
                f"{type(g).__name__} (use Plant for one module)"
            )
        super().__init__(params, seed, **history)
        self.stack = g
        """The stack's geometry."""

    def tip_of(self, lengths) -> tuple[kinematics.Config, np.ndarray, Rotation]:
        """The stack's true shape for tendon lengths (..., n_tendons) [m]:
        (Config with fields (..., n_modules), tip (..., 3), top-plate rotation)."""
        body = self.params.body
        cfgs = kinematics.stack_tendons_to_configs(lengths, self.stack)
        tip, rot = stack_uneven_tip(cfgs, body.module_link_weights, self.stack.plate_thickness)
        return cfgs, tip, rot

    def shape_of(self, lengths) -> tuple[kinematics.Config, np.ndarray]:
        """(Config, tip) of :meth:`tip_of` (a stack's tip needs its rotations anyway)."""
        return self.tip_of(lengths)[:2]

    def _tip_now(self, lengths=None) -> np.ndarray:
        """The top plate [m] for ``lengths`` (..., n) (default: now): where a payload
        hangs and what an obstacle stops."""
        return self.tip_of(np.asarray(self._l if lengths is None else lengths, dtype=float))[1]

    def module_tops(self, lengths) -> np.ndarray:
        """Where each module's top plate is [m], shape (..., n_modules, 3), for lengths
        (..., n_tendons) [m] (the last is the tip of :meth:`tip_of`)."""
        cfgs = kinematics.stack_tendons_to_configs(lengths, self.stack)
        weights = self.params.body.module_link_weights
        return stack_uneven_tip(cfgs, weights, self.stack.plate_thickness, every=True)[0]


def stack_uneven_tip(
    cfgs: kinematics.Config, weights, plate_thickness: float = 0.0, *, every: bool = False
) -> tuple[np.ndarray, Rotation]:
    """Tip of a stack of uneven modules: :func:`uneven_tip` per module, composed.

    Module k's top is ``p_k = p_{k−1} + R_{k−1}(plate·e_z + tip_k)``, ``R_k = R_{k−1} rot_k``
    (the plates between modules are ``plate_thickness`` [m] thick). With equal weights
    this is :func:`origami_lab.kinematics.stack_tip_position` with ``arc=True``.

    Parameters
    ----------
    cfgs : Config
        Fields of shape (..., n_modules).
    weights : sequence of arrays
        Each module's share of its bend per unit (:attr:`BodyParams.module_link_weights`).
    every : bool
        Return every module's top, (..., n_modules, 3), instead of the last.

    Returns
    -------
    tip : ndarray, shape (..., 3) (or (..., n_modules, 3) with ``every``)
    rotation : Rotation
        The top plate's orientation, one per leading index (flattened).
    """
    L, phi, theta = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in cfgs))
    if L.ndim == 0 or L.shape[-1] != len(weights):
        raise ValueError(
            f"cfgs need a last axis of {len(weights)} (one per module), got shape {L.shape}"
        )
    from scipy.spatial.transform import Rotation

    lead = L.shape[:-1]
    flat = [x.reshape(-1, L.shape[-1]) for x in (L, phi, theta)]
    p = np.zeros((flat[0].shape[0], 3))
    rot = Rotation.identity(len(p))
    tops = []
    for k, w in enumerate(weights):
        tip_k, rot_k = uneven_tip(kinematics.Config(*(x[:, k] for x in flat)), w)
        if k:
            tip_k = tip_k + np.array([0.0, 0.0, plate_thickness])
        p = p + rot.apply(tip_k)
        rot = rot * rot_k
        tops.append(p)
    out = np.stack(tops, axis=-2) if every else p
    return out.reshape(*lead, *out.shape[1:]), rot


# The trackers moved to origami_lab.rig.trackers (they watch a TruthSource, not a plant);
# their names stay importable from here.
from origami_lab.rig.trackers import (  # noqa: E402
    MocapParams,
    MocapTracker,
    VideoParams,
    VideoTracker,
)

__all__ = [
    "BodyParams", "MocapParams", "MocapTracker", "MotorParams", "Obstacle", "Plant",
    "PlantParams", "SensorParams", "StackPlant", "ThreadParams", "Truth", "VideoParams",
    "VideoTracker", "amplified_sensor", "stack_uneven_tip", "tendon_resistance_range",
    "uneven_tip",
]  # fmt: skip
