"""The live lab (notebook 06) without widgets: a rig, targets, reachability, the control step.

::

    from origami_lab.live_lab import LiveLab

    with LiveLab() as lab:                         # the mock's calibration, the paper's geometry
        lab.connect("mock://?seed=1&speed=max")
        lab.start()                                # stream; nothing moves until a target
        lab.why_not(np.radians(30), np.radians(90), 0.0)   # "Out of reach: … needs tendon 2 …"
        lab.set_config(np.radians(20), np.radians(90), -15e-3)  # or lab.set_target(lengths)
        for _ in range(100):
            lab.step()                             # read → reconstruct → control
        lab.stop()                                 # motors off, stream off

The loop closes on the *proprioceptive estimate*, as the paper's conclusion asks: a target
is tendon lengths [m] (or a bend, through inverse kinematics, when every tendon stays in
its travel), and each :meth:`LiveLab.step` reconstructs what the rig sent
(:mod:`origami_lab.reconstruction`) and lets the
:class:`~origami_lab.experiments.TendonController` set the motors, at most once per
``command_interval`` of the board's clock (:class:`RateLimiter`). Each command lapses a
few intervals later unless a later step renews it, so a loop that stops leaves no motor
running. The plant's truth (:meth:`Rig.truth <origami_lab.rig.Rig.truth>`, simulated rigs
only) is read for the history and the ghost, never to control.

:class:`~origami_lab.widgets.LabPanel` is a widget layout over one ``LiveLab``: its
sliders call :meth:`~LiveLab.set_target` and :meth:`~LiveLab.set_config`, its buttons
:meth:`~LiveLab.connect`, :meth:`~LiveLab.start`, :meth:`~LiveLab.stop`; it draws what
:meth:`~LiveLab.step` returns. Everything here runs and is tested without ipywidgets.

A stack (issue 14): with ``geometry=StackGeometry.uniform(2)`` on ``mock://?modules=2``
the lab takes one θ, φ, ΔL per module (:meth:`LiveLab.set_config`; what is out of reach
is told by :func:`stack_out_of_reach`, module by module and tendon by tendon through the
modules below) or a tip target, solved by the stack's damped-least-squares inverse
kinematics (:meth:`LiveLab.set_tip`), and the loop runs on all of its tendons at once.

A recording (``replay://PATH``) plays through the same loop: :meth:`LiveLab.start` keeps
what it has already sent (the take itself), a fast replay's long blocks still give a
history row per :data:`HISTORY_ROW_S`, and its end is said as the recording's end
(:func:`plays_a_recording`), not as a lost cable. It is filtered at the rate it was
recorded at, and read with the calibration its header keeps (:func:`recorded_maps`) unless
maps were passed; the message on connecting says which maps it uses.

Also here: :func:`reach_interval` (the ΔL that keeps a bend within the tendons' travel),
:func:`out_of_reach` (why a configuration cannot be reached, in words),
:func:`mock_calibration` (the mock's length maps, the paper's way) and
:func:`plot_history` (a run of the lab after the fact, as a matplotlib Figure).
"""

from __future__ import annotations

import dataclasses
import threading
from collections import deque
from pathlib import Path
from typing import NamedTuple

import numpy as np

from origami_lab import experiments, kinematics
from origami_lab.calibration import LengthMap, TendonMaps
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.reconstruction import Estimator, StreamingReconstructor, Trajectory
from origami_lab.rig import RigDisconnected, RigError, RigTimeout, open_rig, protocol_replay
from origami_lab.rig.driver import HOLD_S

_SLACK = 1e-12  # [m] a ΔL this close to the reach interval's edge still counts as inside

HISTORY_ROW_S = 0.1
"""Board time [s] one row of :meth:`LiveLab.history` stands for at most: a step that reads
a longer block (a ``replay://?speed=max`` hands out a few seconds of a recording at
once, a loop that fell behind reads what piled up) adds a row per this much of it, so a
fast replay draws its curves instead of a point per step."""


class RateLimiter:
    """Lets an action through at most once per ``interval`` [s] of a clock.

    ``ready(now)`` is True, and remembers ``now``, when ``interval`` has passed since the
    last time it was True (or never was). A clock that goes back (a board that reset)
    starts the count again.
    """

    def __init__(self, interval: float) -> None:
        if not interval >= 0:
            raise ValueError(f"interval must be >= 0 s, got {interval!r}")
        self.interval = float(interval)
        self._last: float | None = None

    def ready(self, now: float) -> bool:
        """True if an action may happen at time ``now`` [s] (and it then counts as done)."""
        if self._last is None or now < self._last or now - self._last >= self.interval:
            self._last = float(now)
            return True
        return False

    def reset(self) -> None:
        """Forget the last action: the next :meth:`ready` is True."""
        self._last = None


# ------------------------------------------------------------------------ reachability


def reach_interval(theta: float, phi: float, geometry: ManipulatorGeometry) -> tuple[float, float]:
    """The range of ΔL [m] that keeps every tendon within its travel at bend (θ, φ).

    A tendon only pulls: its length stays in [rest − stroke, rest]. With
    ``l_i = L_rest + ΔL − d·θ·cos(β_i − φ)`` that needs
    ``−stroke + d·θ·max_i cos(β_i − φ) ≤ ΔL ≤ d·θ·min_i cos(β_i − φ)``: any bend needs the
    tube shortened (the tendon on the outside of the bend would otherwise be longer than
    at rest). Empty (lo > hi) when the bend is out of reach at any ΔL.

    Parameters
    ----------
    theta, phi : float
        Bending angle and direction [rad].
    geometry : ManipulatorGeometry
        d, tendon angles, rest length and stroke.

    Returns
    -------
    (lo, hi) : floats [m]
    """
    c = np.cos(np.asarray(geometry.tendon_angles) - phi)
    dt = geometry.d * theta
    return float(-geometry.stroke + dt * c.max()), float(dt * c.min())


def out_of_reach(
    theta: float, phi: float, delta_L: float, geometry: ManipulatorGeometry, *, first: int = 1
):
    """Why the configuration (θ, φ [rad], ΔL [m]) cannot be reached, in words; None if it can.

    The reason names the tendon that would leave its travel, the length it would need
    and what would be reachable instead (the ΔL range of :func:`reach_interval`, or
    "bend less" when no ΔL reaches the bend). ``first`` is the number the reason gives
    the module's first tendon (a stack's upper module counts on from the modules below).
    """
    g = geometry
    lo, hi = reach_interval(theta, phi, g)
    if lo - _SLACK <= delta_L <= hi + _SLACK:
        return None
    cfg = kinematics.Config(g.rest_length + delta_L, phi, theta)
    where = f"θ = {np.degrees(theta):.1f}°, φ = {np.degrees(phi):.0f}°"
    lengths = kinematics.config_to_tendons(cfg, g)
    i = int(np.argmax(np.maximum(lengths - g.rest_length, g.min_tendon_length - lengths)))
    if lengths[i] > g.rest_length:
        side = f"longer than its rest length {g.rest_length * 1e3:.1f} mm: tendons only pull"
    else:
        side = f"shorter than its travel allows, {g.min_tendon_length * 1e3:.1f} mm"
    if lo > hi:
        fix = "no ΔL reaches this bend: bend less"
    else:
        fix = f"ΔL must be between {lo * 1e3:.1f} and {hi * 1e3:.1f} mm"
    return (
        f"Out of reach: {where} at ΔL = {delta_L * 1e3:.1f} mm needs tendon {i + first} at "
        f"{lengths[i] * 1e3:.1f} mm, {side}; {fix}. Nothing sent."
    )


def module_configs(theta, phi, delta_L, stack: StackGeometry) -> kinematics.Config:
    """Per-module (θ, φ [rad], ΔL [m]) as the stack's ``Config`` (fields (n_modules,)):
    ``L_k = rest_length_k + ΔL_k``. Scalars apply to every module."""
    n = stack.n_modules
    try:
        theta, phi, delta_L = (
            np.broadcast_to(np.asarray(x, dtype=float), (n,)).copy() for x in (theta, phi, delta_L)
        )
    except ValueError:
        raise ValueError(
            f"a stack of {n} modules needs one θ, φ and ΔL per module (or one for all), got "
            f"θ {np.shape(theta)}, φ {np.shape(phi)}, ΔL {np.shape(delta_L)}"
        ) from None
    rest = np.array([m.rest_length for m in stack.modules])
    return kinematics.Config(rest + delta_L, phi, theta)


def stack_out_of_reach(theta, phi, delta_L, stack: StackGeometry):
    """Why the stack's per-module (θ, φ [rad], ΔL [m]) cannot be reached, in words; None
    if it can.

    Two kinds of limit (the routing of :class:`~origami_lab.geometry.StackGeometry`):
    each module's own tendons must stay within that module's travel inside it (the
    module neither stretches past its rest length nor folds past its stroke:
    :func:`out_of_reach` of the module, its tendons numbered as the stack's); and each
    tendon's whole length, through every module below its own, within its motor's
    travel ``[rest − stroke, rest]``. An upper module's tendon passes the lower modules
    at its own angle, so a bend below lengthens it on the outside of that bend.
    """
    cfgs = module_configs(theta, phi, delta_L, stack)
    first = 1
    for k, m in enumerate(stack.modules):
        reason = out_of_reach(
            float(cfgs.theta[k]), float(cfgs.phi[k]), float(cfgs.L[k] - m.rest_length), m,
            first=first,
        )  # fmt: skip
        if reason is not None:
            return f"Module {k + 1}, its own tendons' segments in it: {reason}"
        first += m.n_tendons
    lengths = kinematics.stack_config_to_tendons(cfgs, stack)
    lo, hi = stack.min_tendon_lengths, stack.rest_lengths
    over = np.maximum(lengths - hi, lo - lengths)
    if not (over > _SLACK).any():
        return None
    t = int(np.argmax(over))
    k = stack.tendon_module[t]
    below = ", ".join(str(j + 1) for j in range(k))
    if lengths[t] > hi[t]:
        side = (
            f"longer than its rest length {hi[t] * 1e3:.1f} mm: tendons only pull. It passes "
            f"module(s) {below} at {np.degrees(stack.tendon_angles[t]) % 360:.0f}°, on the "
            f"outside of their bend; bend them less, or shorten module {k + 1} (ΔL)"
        )
    else:
        side = (
            f"shorter than its travel allows, {lo[t] * 1e3:.1f} mm: the bends of module(s) "
            f"{below} already shorten it where it passes them; bend them less, or lengthen "
            f"module {k + 1} (ΔL)"
        )
    return (
        f"Out of reach: tendon {t + 1} (module {k + 1}'s, through module(s) {below}) would be "
        f"{lengths[t] * 1e3:.1f} mm, {side}. Nothing sent."
    )


# ------------------------------------------------------------------------- calibration


def mock_calibration(path=None, *, seed: int = 1, tendons: int = 3, modules: int = 1) -> TendonMaps:
    """Resistance → length maps of the mock's tendons, made the paper's way.

    Pulls each tendon of ``mock://?seed=SEED&tendons=N&speed=max`` through its range while
    the simulated video tracker follows markers along its edge, then fits the maps
    (:func:`~origami_lab.experiments.calibrate_on_mock`); a fraction of a second per tendon.

    Parameters
    ----------
    path : path-like, optional
        A JSON file of maps (:meth:`TendonMaps.save`): loaded if it exists, else written
        after the fit.
    seed : int
        The mock's seed (the threads are the same for every seed; noise differs).
    tendons : int
        Tendons of the mock (``mock://?tendons=``), evenly spaced from +y.
    modules : int
        Modules of the mock (``mock://?modules=``, three tendons each): one map per
        tendon of the stack, module by module.
    """
    if path is not None and Path(path).exists():
        return TendonMaps.load(path)
    url = f"mock://?seed={int(seed)}&speed=max"
    if tendons != 3:
        url += f"&tendons={int(tendons)}"
    if modules != 1:
        url += f"&modules={int(modules)}"
    with open_rig(url) as r:
        maps, _, _ = experiments.calibrate_on_mock(r, r.chain, seed=seed)
    if path is not None:
        maps.save(path)
    return maps


def recorded_maps(header: dict, n_tendons: int) -> tuple[TendonMaps | None, str]:
    """The length maps a recording's header keeps (``{"maps": [...]}``, as
    :meth:`LiveLab.start_recording` writes them), or None and why not, in words."""
    cal = header.get("calibration")
    if cal is None:
        return None, "the recording holds none"
    maps = cal.get("maps") if isinstance(cal, dict) else None
    if not isinstance(maps, list):
        return None, "the recording's calibration has no list of maps"
    try:
        maps = TendonMaps(tuple(LengthMap.from_dict(m, f"maps[{i}].") for i, m in enumerate(maps)))
    except ValueError as e:
        where = f"{e.field}: " if hasattr(e, "field") else ""
        return None, f"the recording's calibration cannot be read ({where}{e})"
    if len(maps.maps) != n_tendons:
        return None, (
            f"the recording's calibration has {len(maps.maps)} maps, the geometry "
            f"{n_tendons} tendons"
        )
    return maps, ""


# ------------------------------------------------------------------------------ figure


def plot_history(history: dict, geometry: ManipulatorGeometry | None = None, *, fig=None):
    """A run of the lab after the fact: lengths (estimate, truth, target) and the bend.

    Parameters
    ----------
    history : dict
        :meth:`LiveLab.history` (or ``LabPanel.history()``).
    geometry : ManipulatorGeometry or StackGeometry, optional
        For the bend of the lengths (eq. (3); a stack's solved base up, one line per
        module); default ``ManipulatorGeometry()``.
    fig : matplotlib Figure or SubFigure, optional
        Where to draw two panels; a new 11 × 3.8 in figure by default.

    Returns
    -------
    matplotlib Figure
        Left: each tendon's estimate (solid), truth (dotted, simulated rigs only) and
        target (dashed) [mm]; right: θ of the estimate, the truth and the target [deg].
    """
    import matplotlib.pyplot as plt

    from origami_lab.plots import tendon_colour

    g = ManipulatorGeometry() if geometry is None else geometry
    fig = fig or plt.figure(figsize=(11, 3.8), layout="constrained")
    ax_l, ax_c = fig.subplots(1, 2)
    t = history["t"] - (history["t"][0] if len(history["t"]) else 0.0)
    for i in range(history["lengths"].shape[-1]):
        c = tendon_colour(i)
        ax_l.plot(t, history["lengths"][:, i] * 1e3, color=c, label=f"tendon {i + 1}: estimate")
        ax_l.plot(t, history["true_lengths"][:, i] * 1e3, ":", color=c)
        ax_l.plot(t, history["target"][:, i] * 1e3, "--", color=c, lw=1)
    ax_l.set(
        xlabel="time [s]",
        ylabel="length [mm]",
        title="estimate (solid), truth (dotted), target (dashed)",
    )
    ax_l.legend(fontsize=8)
    styles = {
        "lengths": ("k", "-", "θ estimate"),
        "true_lengths": ("tab:orange", ":", "θ truth"),
        "target": ("gray", "--", "θ target"),
    }
    stack = isinstance(g, StackGeometry)
    widths = (2.0, 1.0, 1.4)  # a stack: module 1 thick, module 2 thin, …
    for key, (colour, ls, label) in styles.items():
        seen = np.isfinite(history[key]).all(axis=-1)  # no truth off a simulated rig
        if not seen.any():
            continue
        if stack:
            thetas = kinematics.stack_tendons_to_configs(history[key][seen], g).theta
        else:
            thetas = kinematics.tendons_to_config(history[key][seen], g).theta[:, None]
        for k in range(thetas.shape[-1]):
            theta = np.full(len(t), np.nan)
            theta[seen] = thetas[:, k]
            name = f"{label}, module {k + 1}" if stack else label
            ax_c.plot(t, np.degrees(theta), ls, color=colour, label=name, lw=widths[k % 3])
    ax_c.set(xlabel="time [s]", ylabel="θ [deg]", title="bending angle")
    ax_c.legend(fontsize=8)
    return fig


# ----------------------------------------------------------------------------- the lab


def plays_a_recording(rig) -> bool:
    """True when ``rig`` plays a recording back (``replay://``), not a rig that listens.

    A recording streams what it holds whether asked or not, ignores commands and ends:
    :meth:`LiveLab.start` keeps the samples it has sent (they are the take),
    no motor command goes to it (:meth:`LiveLab.step`, :meth:`LiveLab.stop`,
    :meth:`LiveLab.stop_motors`: one to a take that has ended would read as a lost rig and
    drop the samples still to play), and its end is an end, not a lost cable.
    """
    return isinstance(getattr(rig, "serial", None), protocol_replay.Serial)


class Tick(NamedTuple):
    """What one :meth:`LiveLab.step` read and did."""

    part: Trajectory
    """The block reconstructed; ``part.lengths[-1]`` is the newest estimate [m]."""
    block: np.ndarray
    """The samples read (``Rig.read()`` rows)."""
    truth: object
    """The plant's state now (:class:`~origami_lab.rig.truth.Truth`: ``lengths`` (n,),
    ``config``, ``tip`` (3,)), or None off a simulated rig. For scoring and ghosts only."""
    duties: np.ndarray | None
    """Duties sent this tick, (n,) in [−1, 1]; None when no command went out."""
    rows: int = 1
    """Rows this tick added to :meth:`LiveLab.history` (its newest ``rows``): one per
    :data:`HISTORY_ROW_S` of the block, at least one; 0 when the rig was lost."""


class LiveLab:
    """A rig, a target and the closed loop on the estimate, with no widgets.

    Parameters
    ----------
    rig : origami_lab.rig.Rig, optional
        An open rig to use; else :meth:`connect` one.
    geometry : ManipulatorGeometry or StackGeometry, optional
        Default ``ManipulatorGeometry()``; the number of tendons follows from it. A
        :class:`~origami_lab.geometry.StackGeometry` makes the lab a stack's
        (``mock://?modules=N``): its tendons module by module, a bend per module
        (:meth:`set_config` with one θ, φ, ΔL per module) and tip targets by the stack's
        inverse kinematics (:meth:`set_tip`).
    maps : TendonMaps, optional
        The rig's calibration (notebook 03, :meth:`TendonMaps.load`). Default: the mock's,
        :func:`mock_calibration`, or while a recording plays the maps its header keeps
        (:func:`recorded_maps`). A real board needs its own.
    chain : ReadoutChain, optional
        Counts → ohms. Default: the rig's, built from its HELLO (:attr:`Rig.chain
        <origami_lab.rig.Rig.chain>`), taken at each :meth:`connect`.
    estimator : Estimator, optional
        Instead of ``maps``/``chain``/``geometry``: the whole estimator. Its ``fs_hz`` is
        the stream rate (a recording is filtered at the rate it streamed at).
    controller : TendonController, optional
        Default ``TendonController()``.
    rate_hz : int
        Sample rate asked of the rig [Hz] (when no ``estimator`` is given).
    command_interval : float
        Shortest time between two motor commands [s] of the rig's clock (board time, so
        a ``speed=max`` mock is limited in its own time).
    history_window : float
        Board time kept by :meth:`history` [s].
    connect_timeout : float
        How long :meth:`connect` waits for the board's HELLO [s].
    on_message : callable, optional
        Called as ``on_message(text, level)`` with each new :attr:`message` (level one of
        ``"info"``, ``"ok"``, ``"warn"``, ``"error"``), from whichever thread changed it.
    on_state : callable, optional
        Called with no argument when the rig or streaming changed (connected,
        disconnected, started, stopped, lost).

    Attributes
    ----------
    n_tendons : int
        Tendons (and motors), from the geometry.
    stack : StackGeometry
        The geometry as a stack (one module for a ``ManipulatorGeometry``).
    n_modules : int
    rig : Rig or None
    streaming : bool
    target : ndarray (n_tendons,) or None
        Target tendon lengths [m]; None leaves the motors off.
    estimate : Trajectory or None
        The last block reconstructed.
    duties : ndarray (n_tendons,)
        The last duties sent (zeros when stopped).
    message, level : str
        What the lab did last, or why it did not (``level`` as for ``on_message``).
    n_steps : int
        Steps that read samples.
    lock : threading.RLock
        Held by every method that touches the rig; hold it to act on a consistent state.
    """

    def __init__(
        self,
        rig=None,
        *,
        geometry: ManipulatorGeometry | None = None,
        maps: TendonMaps | None = None,
        chain=None,
        estimator: Estimator | None = None,
        controller: experiments.TendonController | None = None,
        rate_hz: int = 50,
        command_interval: float = 0.05,
        history_window: float = 20.0,
        connect_timeout: float = 3.0,
        on_message=None,
        on_state=None,
    ) -> None:
        self._on_message = on_message
        self._on_state = on_state
        self._chain_from_rig = estimator is None and chain is None
        if estimator is None:
            g = ManipulatorGeometry() if geometry is None else geometry
            self.default_maps = maps is None
            if maps is None:
                if isinstance(g, StackGeometry):
                    maps = mock_calibration(modules=g.n_modules)
                else:
                    maps = mock_calibration(tendons=g.n_tendons)
            if chain is None:
                from origami_lab.bridge import paper_chain

                chain = paper_chain()  # until a rig declares its own
            estimator = Estimator(chain, maps, g, fs_hz=float(rate_hz))
        else:
            self.default_maps = False
        if estimator.fs_hz != int(estimator.fs_hz):
            raise ValueError(
                f"the estimator's fs_hz must be a whole number of Hz (the rig streams at whole "
                f"rates), got {estimator.fs_hz!r}"
            )
        if not history_window > 0:
            raise ValueError(f"history_window must be positive, got {history_window!r} s")
        self.estimator = estimator
        self._own_estimator = estimator  # what each rig's HELLO or recording adapts
        self.geometry = estimator.geometry
        self.n_tendons = self.geometry.n_tendons
        self.stack = kinematics.as_stack(self.geometry)
        self.n_modules = self.stack.n_modules
        self.last_ik: kinematics.IKResult | None = None
        self.controller = experiments.TendonController() if controller is None else controller
        self.rate_hz = estimator.fs_hz
        self.connect_timeout = float(connect_timeout)
        self.history_window = float(history_window)

        self.lock = threading.RLock()
        self.rig = None
        self.streaming = False
        self.target: np.ndarray | None = None
        self.estimate: Trajectory | None = None
        self.duties = np.zeros(self.n_tendons)
        self.message = ""
        self.level = "info"
        self.n_steps = 0
        # samples read since start, board time they span [s] (each boot's), the last t [s]
        self._played: list = [0, 0.0, None]
        self._live = StreamingReconstructor(estimator)
        self._limiter = RateLimiter(command_interval)
        self._history: deque = deque(maxlen=20_000)
        if rig is not None:
            self.adopt(rig)

    # ---------------------------------------------------------------------- messages

    def say(self, text: str, level: str = "info") -> None:
        """Set :attr:`message` and :attr:`level`, and tell ``on_message``."""
        self.message, self.level = text, level
        if self._on_message is not None:
            self._on_message(text, level)

    def _changed(self) -> None:
        if self._on_state is not None:
            self._on_state()

    @property
    def command_interval(self) -> float:
        """Shortest time between two motor commands [s] of the rig's clock."""
        return self._limiter.interval

    # ---------------------------------------------------------------------- the rig

    def connect(self, url: str) -> bool:
        """Open the rig at ``url``; True on success.

        A board that does not answer, a port that cannot be opened, a firmware that
        speaks another protocol or a board with another number of tendons leaves the lab
        disconnected with the reason in :attr:`message`.
        """
        if self.rig is not None:
            self.disconnect()
        self.say(f"connecting to {url} …")
        try:
            rig = open_rig(url, timeout=self.connect_timeout)
        except RigTimeout as e:
            self.say(f"No answer from {url}: {e}", "error")
            return False
        except RigError as e:
            self.say(f"Could not connect to {url}: {e}", "error")
            return False
        return self.adopt(rig)

    def adopt(self, rig) -> bool:
        """Use an open rig (the lab closes it at :meth:`disconnect`); True if it fits.

        A rig whose HELLO declares another number of channels than the geometry's tendons
        is closed again, with the reason in :attr:`message`.
        """
        n = getattr(rig, "n_channels", self.n_tendons)
        if n != self.n_tendons:
            rig.close()
            fix = (
                f"geometry=StackGeometry.uniform({n // 3}) and maps for its {n} tendons"
                if n % 3 == 0 and n > 3
                else f"geometry=ManipulatorGeometry(tendon_angles=even_tendon_angles({n})) "
                f"and maps for {n} tendons"
            )
            self.say(
                f"Could not use {rig.port}: the board has {n} channels but the geometry "
                f"{self.n_tendons} tendons; pass {fix}",
                "error",
            )
            self._changed()
            return False
        with self.lock:
            self.rig = rig
            self.streaming = False
            self.target = None
            self.duties = np.zeros(self.n_tendons)
            self.estimator, told, level = self._estimator_for(rig)
            self._live = StreamingReconstructor(self.estimator)
            self._limiter.reset()
            self._history.clear()
        h = rig.hello
        text = (
            f"Connected to {rig.port}: {h['firmware']} "
            f"{'.'.join(map(str, h['fw_version']))}. Press Start streaming.{told}"
        )
        self.say(text, level)
        self._changed()
        return True

    def _estimator_for(self, rig) -> tuple[Estimator, str, str]:
        """The lab's estimator adapted to ``rig``, and what to say of it (and its level).

        The chain is the rig's (unless one was given). A recording's samples are filtered
        at the rate it streamed at, and read with the maps its header keeps unless maps
        (or an estimator) were given.
        """
        est, told, level = self._own_estimator, "", "ok"
        if self._chain_from_rig and getattr(rig, "chain", None) is not None:
            est = dataclasses.replace(est, chain=rig.chain)
        mock_maps = (
            " This panel uses the mock's calibration: {}pass maps=TendonMaps.load(…) with "
            "your rig's (notebook 03)."
        )
        if not plays_a_recording(rig):
            if self.default_maps and rig.truth_source is None:
                told, level = mock_maps.format(""), "warn"
            return est, told, level
        rate = rig.serial.rate_hz
        if rate is not None and rate != est.fs_hz:
            try:
                est = dataclasses.replace(est, fs_hz=float(rate))
                told += f" Its samples are filtered at the recording's {rate} Hz."
            except ValueError as e:  # too slow for the low-pass
                told += f" It streamed at {rate} Hz but is filtered as if at {est.fs_hz:g} Hz: {e}."
                level = "warn"
        maps, why_not = recorded_maps(rig.serial.header, self.n_tendons)
        if maps is not None and self.default_maps:
            est = dataclasses.replace(est, maps=maps)
            told += " This panel uses the recording's calibration (its header's maps)."
        elif maps is not None:
            told += " This panel uses the maps passed, not the recording's calibration."
        elif self.default_maps:
            told, level = told + mock_maps.format(f"{why_not}; "), "warn"
        return est, told, level

    def disconnect(self) -> None:
        """Stop the motors and the stream, close the rig (and its recording)."""
        with self.lock:
            rig, self.rig = self.rig, None
            self.streaming = False
            self.duties = np.zeros(self.n_tendons)
            if rig is not None:
                try:
                    rig.stop()
                except RigError:
                    pass
                rig.close()
        if rig is not None:
            self.say(f"Disconnected from {rig.port}: motors stopped.")
        self._changed()

    def _lost(self, err: Exception) -> None:
        """The rig went away mid-stream (called under the lock); a recording ended."""
        rig, self.rig = self.rig, None
        self.streaming = False
        if rig is not None:
            rig.close()
        if rig is not None and plays_a_recording(rig):
            n, seconds, _ = self._played
            played = (
                f"played {n} samples, {seconds:.1f} s of board time; history() and the plot "
                "keep them"
                if n
                else "no sample was played"
            )
            self.say(
                f"End of the recording {rig.port}: {played}. Connect again to play it again.",
                "info",
            )
        else:
            self.say(f"Lost the rig: {err}. Check the cable, then Connect again.", "error")
        self._changed()

    def start(self) -> bool:
        """Ask the rig for samples at ``rate_hz``; True if it streams.

        A new stream starts a new estimate and a new :meth:`history`; nothing moves
        until a target is set and :meth:`step` runs.
        """
        with self.lock:
            if self.rig is None:
                self.say("Connect a rig first.", "warn")
                return False
            self._live.reset()
            self._history.clear()
            self._played = [0, 0.0, None]
            recording = plays_a_recording(self.rig)
            try:
                if not recording:
                    # drop what is left of an earlier stream; a recording's samples are the
                    # take itself (at speed=max this read would play a short one whole), and
                    # it streams what it holds whether asked or not
                    self.rig.read()
                    self.rig.start_stream(int(self.rate_hz))
            except RigDisconnected as e:
                self._lost(e)
                return False
            except ValueError as e:
                self.say(f"Cannot stream: {e}", "error")
                return False
            self.streaming = True
        if recording:
            self.say(
                "Playing the recording: the estimate of what it holds. Motor commands go "
                "nowhere (a recording cannot be steered).",
                "ok",
            )
        else:
            self.say("Streaming: move a slider to set a target.", "ok")
        self._changed()
        return True

    def stop(self) -> None:
        """Stop the motors (no estimate, no control) and the stream; keep the rig."""
        with self.lock:
            if self.rig is not None and self.streaming:
                try:
                    if not plays_a_recording(self.rig):  # (it streams on, and steers nothing)
                        self.rig.stop()
                        self.rig.stop_stream()
                except RigDisconnected as e:
                    self._lost(e)
                    return
                self.say("Stream stopped; motors off.")
            self.streaming = False
            self.duties = np.zeros(self.n_tendons)
        self._changed()

    def stop_motors(self) -> None:
        """Forget the target and stop every motor now (the stream goes on)."""
        with self.lock:
            self.target = None
            self.duties = np.zeros(self.n_tendons)
            if self.rig is not None and not plays_a_recording(self.rig):
                try:
                    self.rig.stop()
                except RigDisconnected as e:
                    self._lost(e)
                    return
        self.say("Motors stopped; move a slider to set a new target.")

    # ---------------------------------------------------------------------- targets

    def set_target(self, lengths) -> None:
        """Target tendon lengths [m] (n_tendons,), each within [rest − stroke, rest].

        Raises
        ------
        ValueError
            Not ``n_tendons`` lengths, or one outside the travel; the target is unchanged.
        """
        lengths = np.asarray(lengths, dtype=float)
        lo, hi = self.stack.min_tendon_lengths, self.stack.rest_lengths
        if (
            lengths.shape != (self.n_tendons,)
            or ((lengths < lo - 1e-9) | (lengths > hi + 1e-9)).any()
        ):
            if self.n_modules == 1:
                where = f"in [{lo[0]:.5f}, {hi[0]:.5f}] m"
            else:
                where = (
                    "each in its travel "
                    + ", ".join(f"[{a:.5f}, {b:.5f}]" for a, b in zip(lo, hi, strict=True))
                    + " m"
                )
            raise ValueError(
                f"target needs {self.n_tendons} tendon lengths {where}, got {lengths!r}"
            )
        with self.lock:
            self.target = lengths
        if self.rig is None:
            self.say("Target set; connect a rig and start streaming to move it.", "warn")
        elif not self.streaming:
            self.say("Target set; start streaming: the loop closes on the estimate.", "warn")
        else:
            mm = ", ".join(f"{x * 1e3:.1f}" for x in lengths)
            self.say(f"Target l = ({mm}) mm.", "ok")

    def why_not(self, theta, phi, delta_L) -> str | None:
        """Why (θ, φ [rad], ΔL [m]) is out of reach, in words; None when it is reachable.

        For a stack, one of each per module (base first) or one for all
        (:func:`stack_out_of_reach`)."""
        if isinstance(self.geometry, ManipulatorGeometry):
            return out_of_reach(theta, phi, delta_L, self.geometry)
        return stack_out_of_reach(theta, phi, delta_L, self.stack)

    def reachable(self, theta: float, phi: float, delta_L: float) -> bool:
        """True when every tendon stays in its travel at (θ, φ [rad], ΔL [m])."""
        return self.why_not(theta, phi, delta_L) is None

    def lengths_for(self, theta: float, phi: float, delta_L: float) -> np.ndarray:
        """Tendon lengths [m] (n_tendons,) of (θ, φ [rad], ΔL [m]) by inverse kinematics,
        within the travel (a reachable configuration's rounding clipped)."""
        g = self.geometry
        if isinstance(g, ManipulatorGeometry):
            cfg = kinematics.Config(g.rest_length + delta_L, phi, theta)
            lengths = kinematics.config_to_tendons(cfg, g)
        else:
            cfgs = module_configs(theta, phi, delta_L, self.stack)
            lengths = kinematics.stack_config_to_tendons(cfgs, self.stack)
        return np.clip(lengths, self.stack.min_tendon_lengths, self.stack.rest_lengths)

    def set_config(self, theta, phi, delta_L) -> bool:
        """Target the configuration (θ [rad], φ [rad], ΔL [m]) through inverse kinematics.

        For a stack, one θ, φ, ΔL per module (base first), or one for all.
        Returns False, leaves the target as it was and says why in :attr:`message` when
        a tendon would leave its travel [rest − stroke, rest] (or, in a stack, a module
        its own).
        """
        reason = self.why_not(theta, phi, delta_L)
        if reason is not None:
            self.say(reason, "error")
            return False
        self.set_target(self.lengths_for(theta, phi, delta_L))
        return True

    def set_tip(self, tip) -> bool:
        """Target a tip position [m] (3,), base frame, by the stack's inverse kinematics.

        One module: the closed form; a stack: damped least squares under the tendons'
        travel, from the current target's configuration (so the stack moves the least)
        (:func:`~origami_lab.kinematics.inverse_kinematics`; its result is kept in
        :attr:`last_ik`). Returns False, leaves the target as it was and gives the
        reason in words (the nearest reachable tip, the limits in the way) in
        :attr:`message` when the tip is out of reach.
        """
        tip = np.asarray(tip, dtype=float)
        initial = None
        if self.target is not None and self.n_modules > 1:
            initial = kinematics.stack_tendons_to_configs(self.target, self.stack)
        try:
            result = kinematics.inverse_kinematics(tip, self.geometry, initial=initial)
        except ValueError as e:
            self.say(f"No tip target: {e}", "error")
            return False
        self.last_ik = result
        if not result.reachable:
            self.say(f"{result.reason}. Nothing sent.", "error")
            return False
        lengths = np.clip(result.lengths, self.stack.min_tendon_lengths, self.stack.rest_lengths)
        self.set_target(lengths)
        return True

    def target_configs(self) -> kinematics.Config | None:
        """The target's configuration per module (fields (n_modules,), solved base up), or
        None without a target."""
        if self.target is None:
            return None
        return kinematics.stack_tendons_to_configs(self.target, self.stack)

    # ----------------------------------------------------------------------- the loop

    def duties_for(self, estimate) -> np.ndarray:
        """The controller's duties (n_tendons,) for estimated lengths [m]; zeros without a
        target. Pure: sends nothing."""
        if self.target is None:
            return np.zeros(self.n_tendons)
        return self.controller(estimate, self.target)

    def step(self) -> Tick | None:
        """One tick: read → reconstruct → control (when a target is set and the limiter
        allows).

        Returns the :class:`Tick`, or None when not streaming or nothing was read. A rig
        lost on the way leaves the lab disconnected with the reason in :attr:`message`
        (the tick then has ``duties`` None). Safe to call from any thread.
        """
        with self.lock:
            if self.rig is None or not self.streaming:
                return None
            try:
                block = self.rig.read()
            except RigDisconnected as e:
                self._lost(e)
                return None
            if len(block) == 0:
                return None
            part = self._live.process(block)
            self.estimate = part
            self.n_steps += 1
            self._count_played(block["t"])
            truth = self.rig.truth()
            duties = None
            if (
                self.target is not None
                and not plays_a_recording(self.rig)  # (it cannot be steered, and it ends)
                and self._limiter.ready(float(block["t"][-1]))
            ):
                duties = self.duties_for(part.lengths[-1])
                try:
                    # each command lasts a few command intervals: renewed while the loop
                    # runs, it lapses soon after the loop stops (the kernel is busy)
                    self.rig.set_motors(duties, hold=max(HOLD_S, 4 * self._limiter.interval))
                except RigDisconnected as e:
                    self._lost(e)
                    return Tick(part, block, truth, None, 0)
                self.duties = duties
            rows = self._remember(part, truth)
        return Tick(part, block, truth, duties, rows)

    def _count_played(self, t: np.ndarray) -> None:
        """Count a block's samples (board times ``t`` [s]) as played, and the board time
        they cover: every step forward from the sample before, none back (a board that
        rebooted starts its clock again, and the time before is played all the same)."""
        played = self._played
        steps = np.diff(t if played[2] is None else np.append(played[2], t))
        played[0] += len(t)
        played[1] += float(steps[steps > 0].sum())
        played[2] = float(t[-1])

    def _remember(self, part: Trajectory, truth) -> int:
        """History rows of the block just read: its last sample, and one per
        :data:`HISTORY_ROW_S` before it in a longer block; returns how many."""
        t = np.asarray(part.t)
        bins = np.floor((t[-1] - t) / HISTORY_ROW_S)
        keep = np.flatnonzero(np.append(bins[:-1] != bins[1:], True))  # each bin's last
        target = np.full(self.n_tendons, np.nan) if self.target is None else self.target
        true_lengths = np.full((len(keep), self.n_tendons), np.nan)
        true_tip = np.full((len(keep), 3), np.nan)
        if truth is not None:
            true_lengths[-1], true_tip[-1] = truth.lengths, truth.tip
            if len(keep) > 1:  # the plant's state at the earlier rows' board times
                earlier = self.rig.truth(t[keep[:-1]])
                true_lengths[:-1], true_tip[:-1] = earlier.lengths, earlier.tip
        for j, i in enumerate(keep):
            row = (t[i], part.lengths[i], target, true_lengths[j], part.tip[i], true_tip[j])
            self._history.append(row)
        t_min = t[-1] - self.history_window
        while self._history and self._history[0][0] < t_min:
            self._history.popleft()
        return len(keep)

    def history(self, last: int | None = None) -> dict[str, np.ndarray]:
        """The last ``history_window`` seconds of steps, one row per step that read samples
        (and one per :data:`HISTORY_ROW_S` of board time in a longer block).

        Keys: ``t`` board time [s] (N,); ``lengths`` the estimate, ``target`` (NaN
        without one), ``true_lengths`` (NaN off a simulated rig) [m] (N, n_tendons);
        ``tip`` and ``true_tip`` [m] (N, 3). With ``last``, only the newest ``last`` rows.
        """
        keys = ("t", "lengths", "target", "true_lengths", "tip", "true_tip")
        with self.lock:
            if last is None:
                rows = list(self._history)
            else:
                rows = [self._history[i] for i in range(-min(int(last), len(self._history)), 0)]
        if not rows:
            n = self.n_tendons
            shapes = {"t": (0,), "tip": (0, 3), "true_tip": (0, 3)}
            return {k: np.zeros(shapes.get(k, (0, n))) for k in keys}
        return {k: np.array(col) for k, col in zip(keys, zip(*rows, strict=True), strict=True)}

    # ---------------------------------------------------------------------- recording

    def start_recording(self, path) -> Path | None:
        """Record everything the rig sends to ``path``; the path, or None (reason in
        :attr:`message`). The header keeps the calibration, so ``reconstruct`` can read it
        back."""
        path = Path(path)
        with self.lock:
            if self.rig is None:
                self.say("Connect a rig first.", "warn")
                return None
            cal = {"maps": [m.to_dict() for m in self.estimator.maps.maps]}
            try:
                self.rig.record(path, calibration=cal)
            except OSError as e:
                self.say(f"Cannot record to {path}: {e}", "error")
                return None
        self.say(f"Recording to {path}.", "ok")
        return path

    def stop_recording(self) -> None:
        """Close the recording, if any."""
        with self.lock:
            if self.rig is not None:
                self.rig.stop_recording()

    # ------------------------------------------------------------------------ closing

    def close(self) -> None:
        """Same as :meth:`disconnect`."""
        self.disconnect()

    def __enter__(self) -> LiveLab:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = self.rig.port if self.rig is not None else "no rig"
        return f"<LiveLab {where}{', streaming' if self.streaming else ''}>"
