"""The paper's experiments, run on any rig (mock, simulated chip, or the Arduino).

* :class:`TendonController` — drives the motors until the *proprioceptive estimate* of
  each tendon length reaches its target (the closed loop the paper's conclusion asks for).
* :func:`follow` — runs a :mod:`~origami_lab.schedules` protocol through that loop and
  reconstructs the path as it goes (Sec. III-C, Fig. 5B).
* :func:`follow_tip` — the same loop for a tip path (issue 14): inverse kinematics
  feed-forward, the tendon controller on the estimate underneath; :func:`fit_tip_correction`
  learns the tube's departure from PCC from a motion-capture take.
* :func:`sweep_tendon` and :func:`fit_tendon_maps` — the calibration of Sec. III-B: pull
  each tendon through its range while a video tracker follows markers along its edge,
  then fit resistance against tracked length (Fig. 4C).

Whatever drives the motors renews their command while it runs (a command lapses after
:data:`~origami_lab.rig.driver.HOLD_S` otherwise) and stops them when it ends or raises.
The long runs show a progress bar (``tqdm.auto``: a widget in a notebook, text in a
terminal); ``progress=False`` silences it, a callable receives the fraction instead.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from tqdm.auto import tqdm

from origami_lab import filters, mocap
from origami_lab.bridge import ReadoutChain
from origami_lab.calibration import LengthMap, TendonMaps, fit_length_map
from origami_lab.reconstruction import Estimator, StreamingReconstructor, Trajectory
from origami_lab.rig import wire
from origami_lab.schedules import Schedule, TipPath

Progress = Callable[[float], None]
"""Called with the fraction done, 0 … 1 (e.g. to draw a progress bar)."""


class _Bar:
    """``progress=`` made callable: True draws a tqdm bar, a callable is called, else nothing.

    Call it with the fraction done (0 … 1); :meth:`close` it when the run ends or raises.
    """

    def __init__(self, progress, desc: str) -> None:
        self._bar = None
        self._call = None
        if progress is True:
            self._bar = tqdm(total=1.0, desc=desc, bar_format="{l_bar}{bar}| {elapsed}<{remaining}")
        elif callable(progress):
            self._call = progress
        elif progress not in (False, None):
            raise TypeError(f"progress must be True, False or a callable, got {progress!r}")

    def __call__(self, fraction: float) -> None:
        if self._bar is not None:
            self._bar.update(fraction - self._bar.n)
        if self._call is not None:
            self._call(fraction)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()


@dataclass(frozen=True)
class TendonController:
    """Proportional control of tendon lengths on their estimate, with a feed-forward.

    ``drive_i = kp · (l_i − target_i) − v_i/feedforward · (1 − deadband)`` and
    ``duty_i = clip(drive_i ± deadband, −max_duty, max_duty)`` (the deadband added on the
    side the drive is): a tendon longer than its target is pulled in (positive duty
    pulls). Inside ``tolerance`` the feedback term is 0. With ``feedforward`` set and the
    targets' speeds v_i [m/s] given, the second term is the drive that runs the motor at
    the target's speed, so that the feedback only corrects; without, it is 0 and
    ``duty_i = kp · (l_i − target_i) ± deadband``.

    Parameters
    ----------
    kp : float
        Gain [1/m]. Assumption: 40 /m, full duty for 25 mm of error. With the mock's
        motors (about 60 mm/s at full duty) that is a loop of about 0.4 Hz: fast enough
        for the paper's 0.0625 Hz protocol, slow enough for the 2 Hz filter's lag
        (150 /m oscillates, measured on ``mock://``).
    deadband : float
        Duty that the motor needs before it turns (see ``MotorParams.deadband``).
    tolerance : float
        Error [m] below which the feedback leaves a motor alone. Assumption: 0.5 mm.
    max_duty : float
        Largest duty commanded, in (0, 1].
    feedforward : float or None
        Tendon speed at full duty [m/s] the feed-forward assumes (the motors' no-load
        speed times the pulley radius: 62.8 mm/s for ``MotorParams``); None (default):
        no feed-forward.
    play : float
        Width of the sensed length's play band [m] (thread slip at its contacts: the
        sensed length trails the true one by half of it in the direction of motion;
        :func:`fit_play` measures it from the calibration sweeps). With the targets'
        speeds given, the estimate is taken as ``l_i + sign(v_i)·play/2``. Default 0.
    """

    kp: float = 40.0
    deadband: float = 0.08
    tolerance: float = 0.5e-3
    max_duty: float = 1.0
    feedforward: float | None = None
    play: float = 0.0

    def __post_init__(self) -> None:
        if not self.kp > 0:
            raise ValueError(f"kp must be positive, got {self.kp!r} 1/m")
        if not 0 < self.max_duty <= 1:
            raise ValueError(f"max_duty must be in (0, 1], got {self.max_duty!r}")
        if not 0 <= self.deadband < self.max_duty:
            raise ValueError(f"deadband must be in [0, max_duty), got {self.deadband!r}")
        if not 0 <= self.play < np.inf:
            raise ValueError(f"play must be ≥ 0 and finite, got {self.play!r} m")
        if self.feedforward is not None and not 0 < self.feedforward < np.inf:
            raise ValueError(
                f"feedforward must be a positive tendon speed [m/s] or None, "
                f"got {self.feedforward!r}"
            )

    def __call__(self, estimate, target, velocity=None) -> np.ndarray:
        """Duties (n,) in [−1, 1] from estimated and target lengths [m], each (n,), and
        optionally the targets' speeds [m/s] (n,) for the feed-forward."""
        error = np.asarray(estimate, dtype=float) - np.asarray(target, dtype=float)
        if self.play and velocity is not None:
            error = error + np.sign(velocity) * (0.5 * self.play)
        drive = np.where(np.abs(error) < self.tolerance, 0.0, self.kp * error)
        if self.feedforward is not None and velocity is not None:
            v = np.asarray(velocity, dtype=float)
            drive = drive - v / self.feedforward * (1.0 - self.deadband)
        duty = drive + np.sign(drive) * self.deadband
        return np.clip(duty, -self.max_duty, self.max_duty)


#: The controller :func:`follow_tip` uses by default: the feed-forward on the mock's
#: motors (62.8 mm/s at full duty) and a 0.1 mm tolerance, since the feedback now only
#: corrects (the feed-forward carries the motion, so the gain need not).
TIP_CONTROLLER = TendonController(kp=40.0, tolerance=0.1e-3, feedforward=0.0628)


@dataclass(frozen=True)
class Run:
    """One protocol run: what the rig sent, what was reconstructed, what was asked."""

    samples: np.ndarray
    """The rig's samples (``Rig.read()`` rows), board time ``t`` [s]."""
    trajectory: Trajectory
    """The live reconstruction, sample by sample."""
    targets: np.ndarray
    """Target tendon lengths [m] at each sample, (N, 3)."""
    t0: float
    """Board time [s] at which the schedule started."""


def follow(
    rig,
    schedule: Schedule,
    estimator: Estimator,
    controller: TendonController | None = None,
    *,
    rate_hz: float | None = None,
    progress: bool | Progress | None = True,
    estimate_lag: float = 0.0,
) -> Run:
    """Run ``schedule`` on ``rig`` in closed loop on the proprioceptive estimate.

    Every batch of samples is reconstructed as it arrives (the streaming form of
    :mod:`~origami_lab.reconstruction`); the controller compares the newest estimate with
    the schedule's targets and sets the motors, which renews their command at every
    batch. The motors stop at the end, or on error.

    Parameters
    ----------
    rig : origami_lab.rig.Rig
        An open rig.
    schedule : Schedule
        Target tendon lengths over time.
    estimator : Estimator
        Chain, length maps and geometry; its ``fs_hz`` is the stream rate by default.
    controller : TendonController, optional
        Default :class:`TendonController`.
    rate_hz : float, optional
        Sample rate to ask of the rig [Hz]; default ``estimator.fs_hz``.
    progress : bool or callable
        True (default): a progress bar over the schedule's board time; False: none; a
        callable: called with the fraction of the schedule done.
    estimate_lag : float
        How late the estimate is [s] (the causal filter's delay, :func:`estimate_delay`):
        the feedback compares it with the target of that long ago, while the
        feed-forward (a controller with ``feedforward``) drives at today's target speed.
        Default 0: the estimate against today's target.
    """
    if not 0 <= estimate_lag < np.inf:
        raise ValueError(f"estimate_lag must be ≥ 0 and finite, got {estimate_lag!r} s")
    controller = TendonController() if controller is None else controller
    rate_hz = estimator.fs_hz if rate_hz is None else rate_hz
    live = StreamingReconstructor(estimator)
    samples, parts, targets = [], [], []
    t0 = None
    bar = _Bar(progress, "protocol run")
    rig.start_stream(rate_hz)
    try:
        while True:
            block = rig.read(timeout=0.05)
            if len(block) == 0:
                continue
            t0 = block["t"][0] if t0 is None else t0
            part = live.process(block)
            elapsed = block["t"] - t0
            samples.append(block)
            parts.append(part)
            targets.append(schedule.targets(elapsed))
            now = elapsed[-1]
            target = schedule.targets(now - estimate_lag)
            if controller.feedforward is None and not controller.play:
                rig.set_motors(controller(part.lengths[-1], target))
            else:
                rig.set_motors(controller(part.lengths[-1], target, schedule.velocities(now)))
            bar(min(elapsed[-1] / schedule.duration, 1.0))
            if elapsed[-1] >= schedule.duration:
                break
    finally:
        bar.close()
        rig.stop()
    return Run(
        np.concatenate(samples), Trajectory.concatenate(parts), np.concatenate(targets), float(t0)
    )


def estimate_delay(estimator: Estimator) -> float:
    """Low-frequency delay [s] of the estimator's causal filter: its group delay at 0 Hz
    (the streaming filter applies the design twice: 2·√2/ω_c for the default
    2nd-order Butterworth, 0.22 s at 2 Hz); 0 without a filter."""
    live = estimator.streaming_filter()
    if live is None:
        return 0.0
    sos = live.sos
    w = 1e-4  # rad/sample, far below the cutoff
    z = np.exp(-1j * w)
    h = np.prod((sos[:, 0] + sos[:, 1] * z + sos[:, 2] * z * z)
                / (sos[:, 3] + sos[:, 4] * z + sos[:, 5] * z * z))  # fmt: skip
    return float(-np.angle(h) / w / estimator.fs_hz)


@dataclass(frozen=True)
class TipRun:
    """A tip path run in closed loop: the tendon run, and the tip targets it served."""

    run: Run
    """The tendon-level run (samples, live reconstruction, tendon targets)."""
    path: TipPath
    """The tip path asked for."""
    tip_targets: np.ndarray
    """Target tip [m] at each sample, (N, 3)."""

    @property
    def on_path(self) -> np.ndarray:
        """(N,) True for the samples of the path proper (after its lead-in)."""
        return self.run.samples["t"] - self.run.t0 >= self.path.lead_in


def follow_tip(
    rig,
    path: TipPath,
    estimator: Estimator,
    controller: TendonController | None = None,
    *,
    correction=None,
    rate_hz: float | None = None,
    progress: bool | Progress | None = True,
) -> TipRun:
    """Run a tip path on ``rig`` in closed loop on the proprioceptive estimate.

    The inverse kinematics turns the path into tendon targets and speeds (the
    feed-forward, :func:`origami_lab.schedules.tendon_schedule`); the tendon controller
    underneath closes the loop on the estimated lengths (:func:`follow`), comparing them
    with the targets of one filter delay ago (:func:`estimate_delay`).

    Parameters
    ----------
    rig, estimator, rate_hz, progress
        As :func:`follow`; the estimator's geometry is the tube's.
    path : TipPath
        Target tip positions (:mod:`origami_lab.schedules`).
    controller : TendonController, optional
        Default :data:`TIP_CONTROLLER` (with the feed-forward).
    correction : kinematics.TipCorrection, optional
        A fitted departure of the real tube from PCC (:func:`fit_tip_correction`): the IK
        then aims the corrected model's tip at the path.
    """
    from origami_lab.schedules import tendon_schedule

    controller = TIP_CONTROLLER if controller is None else controller
    schedule = tendon_schedule(path, estimator.geometry, correction=correction)
    run = follow(rig, schedule, estimator, controller, rate_hz=rate_hz, progress=progress,
                 estimate_lag=estimate_delay(estimator))  # fmt: skip
    return TipRun(run, path, path.targets(run.samples["t"] - run.t0))


def fit_tip_correction(run: Run, take, estimator: Estimator, *, play: float = 0.0,
                       radial: int = 2, axial: int = 2):  # fmt: skip
    """Fit the tube's departure from PCC (:class:`~origami_lab.kinematics.TipCorrection`)
    from a run and a motion-capture take of it.

    The run's samples are reconstructed offline (zero-phase); the lengths are taken
    ``play/2`` further along the direction the targets moved (see
    :attr:`TendonController.play`); the take is put into the base frame by its base
    rigid body and its clock aligned (:func:`origami_lab.mocap.compare_with_take`); the
    correction is then the least-squares fit of the measured tips against the estimated
    configurations at the take's frames.

    Parameters
    ----------
    run : Run
        A closed-loop run (``follow`` or ``follow_tip(...).run``) of a path that covers
        the bends to be corrected.
    take : MotiveTake
        The motion-capture take that watched it.
    estimator : Estimator
        The estimator of the run.
    play : float
        The threads' play band [m] (:func:`fit_play`).
    radial, axial : int
        Number of coefficients (see :meth:`TipCorrection.fit`).
    """
    from origami_lab import kinematics
    from origami_lab.reconstruction import reconstruct

    g = estimator.geometry
    off = reconstruct(run.samples, estimator, zero_phase=True)
    lengths = off.lengths
    if play:
        moving = np.sign(np.gradient(run.targets, off.t, axis=0))
        lengths = lengths + moving * (0.5 * play)
    cfg = kinematics.tendons_to_config(lengths, g)
    tip = kinematics.tip_position(cfg, g.n_links)
    cmp = mocap.compare_with_take(off.t, tip, take)
    seen = (cmp.t >= off.t[0]) & (cmp.t <= off.t[-1]) & np.isfinite(cmp.path).all(-1)
    q = kinematics.bend_coordinates(kinematics.Config(*(x[:, None] for x in cfg)))
    at = np.stack([np.interp(cmp.t[seen], off.t, q[:, j]) for j in range(3)], -1)
    cfg_at = kinematics.Config(*(x[:, 0] for x in kinematics.config_from_coordinates(at)))
    return kinematics.TipCorrection.fit(
        cfg_at, cmp.path[seen], n_links=g.n_links, radial=radial, axial=axial
    )


def sweep_tendon(
    rig,
    tendon: int,
    *,
    duty: float = 0.35,
    cycles: int = 2,
    rate_hz: float = 50.0,
    max_stroke_s: float = 20.0,
    progress: bool | Progress | None = True,
) -> np.ndarray:
    """Pull one tendon in to its travel limit and let it out to home, ``cycles`` times.

    The other motors stay off. Each stroke ends when the tendon's limit switch closes
    (``wire.FLAG_LIMITS``), so the sweep covers the rig's whole working range. The motor
    command is renewed at every batch of samples, and stopped when the sweep ends or
    raises. ``progress``: True (default) draws a bar, False none, a callable gets the
    fraction of strokes done.

    Returns
    -------
    ndarray
        The samples streamed during the sweep (``Rig.read()`` rows).

    Raises
    ------
    ValueError
        Bad tendon, duty or cycles.
    TimeoutError
        A stroke took longer than ``max_stroke_s`` of board time (a motor that does not
        turn, a tendon that slipped off its pulley).
    """
    n = getattr(rig, "n_channels", 3)
    if tendon not in range(1, n + 1):
        which = ", ".join(map(str, range(1, n))) + f" or {n}"
        raise ValueError(f"tendon must be {which} (the rig's channels), got {tendon!r}")
    if not 0 < duty <= 1:
        raise ValueError(f"duty must be in (0, 1], got {duty!r}")
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be an integer >= 1, got {cycles!r}")
    flag = wire.FLAG_LIMITS[tendon - 1]
    parts = []
    strokes = [(+duty if k % 2 == 0 else -duty) for k in range(2 * int(cycles))]
    bar = _Bar(progress, f"sweep tendon {tendon}")
    rig.start_stream(rate_hz)
    try:
        for k, d in enumerate(strokes):
            duties = np.zeros(n)
            duties[tendon - 1] = d
            rig.set_motors(duties)
            left, t_start = False, None
            while True:
                block = rig.read(timeout=0.05)
                rig.set_motors(duties)  # renewed while the stroke runs
                if len(block) == 0:
                    continue
                parts.append(block)
                t_start = block["t"][0] if t_start is None else t_start
                at_limit = (block["flags"] & flag) != 0
                left = left or not at_limit.all()
                if left and at_limit[-1]:
                    break
                if block["t"][-1] - t_start > max_stroke_s:
                    raise TimeoutError(
                        f"tendon {tendon}: stroke {k + 1} did not reach its limit switch "
                        f"within {max_stroke_s:g} s at duty {d:+.2f}"
                    )
            bar((k + 1) / len(strokes))
    finally:
        bar.close()
        rig.stop()
    return np.concatenate(parts)


def tracked_lengths(tracks: dict[str, dict[str, np.ndarray]]) -> tuple[np.ndarray, np.ndarray]:
    """Tendon-edge length from Tracker marker tracks, the paper's way (Sec. III-B).

    The markers, in order along the edge, each a track with ``t``, ``x``, ``y``
    columns; the length is the sum of the distances between consecutive markers.

    Returns
    -------
    (t, length) : ndarrays (N,)
        Frame times [s] and lengths [m] (NaN where a marker is missing).
    """
    if len(tracks) < 2:
        raise ValueError(f"need at least 2 marker tracks along the edge, got {len(tracks)}")
    names = list(tracks)
    for n in names:
        missing = [c for c in ("t", "x", "y") if c not in tracks[n]]
        if missing:
            raise ValueError(f"marker track {n!r} has no {', '.join(missing)} column "
                             f"(its columns: {', '.join(tracks[n])})")  # fmt: skip
    t = np.asarray(tracks[names[0]]["t"], dtype=float)
    for n in names[1:]:
        tn = np.asarray(tracks[n]["t"], dtype=float)
        if tn.shape != t.shape or not np.array_equal(tn, t, equal_nan=True):
            raise ValueError(
                f"marker tracks {names[0]!r} and {n!r} are not on the same frames "
                f"({t.size} and {tn.size} rows): export them from one video"
            )
    xy = np.stack([np.stack([tracks[n]["x"], tracks[n]["y"]], -1) for n in names], 1)
    return t, np.linalg.norm(np.diff(xy, axis=1), axis=-1).sum(axis=1)


def fit_tendon_map(
    samples: np.ndarray,
    tendon: int,
    t_ref,
    l_ref,
    chain: ReadoutChain,
    *,
    degree: int = 3,
    cutoff_hz: float = 2.0,
    max_lag: float = 0.0,
) -> LengthMap:
    """Fit tendon ``tendon``'s resistance → length map from a sweep and a reference.

    Parameters
    ----------
    samples : rig samples of a :func:`sweep_tendon` run
    tendon : 1, 2 or 3
    t_ref, l_ref : (M,) arrays
        Reference times on the board's clock [s] and lengths [m] (e.g. from
        :func:`tracked_lengths`); NaN rows are skipped.
    chain : ReadoutChain
        Turns counts into ohms.
    degree : int
        Polynomial degree (paper: 3).
    cutoff_hz : float
        Zero-phase low-pass of the resistance before the fit [Hz] (the paper filtered
        the signal before correlating it, Sec. II-C).
    max_lag : float
        If positive, the reference's clock offset is first found by cross-correlation
        (:func:`origami_lab.mocap.align_time`) within ±max_lag [s].
    """
    t = samples["t"]
    fs = (len(t) - 1) / (t[-1] - t[0])
    r = chain.ohms(samples["counts"][:, tendon - 1])
    r = filters.zero_phase_lowpass(r, cutoff_hz, fs)
    t_ref, l_ref = np.asarray(t_ref, float), np.asarray(l_ref, float)
    if max_lag > 0:
        lag = mocap.align_time(t, r, t_ref, l_ref, max_lag)
        t_ref = t_ref - lag
    ok = np.isfinite(l_ref)
    if ok.sum() < degree + 2:
        raise ValueError(f"tendon {tendon}: only {ok.sum()} reference lengths, need {degree + 2}")
    l_at = np.interp(t, t_ref[ok], l_ref[ok], left=np.nan, right=np.nan)
    keep = np.isfinite(l_at)
    return fit_length_map(r[keep], l_at[keep], degree)


def calibrate_on_mock(
    rig,
    chain: ReadoutChain,
    *,
    folder=None,
    seed: int = 0,
    cycles: int = 2,
    progress: bool | Callable[[int], Progress | None] | None = True,
) -> tuple[TendonMaps, list, list]:
    """The paper's calibration on ``mock://``, its simulated video standing in for Tracker.

    Each tendon is swept (:func:`sweep_tendon`) while the plant's
    :class:`~origami_lab.rig.plant.VideoTracker` films the markers along its edge. With
    ``folder``, each video's tracks go through a Tracker export file
    (``video_tendon<i>.txt``, read back with :func:`origami_lab.mocap.read_tracker`),
    exactly the path a real video takes; then the maps are fitted.

    Parameters
    ----------
    rig : an open ``mock://`` Rig (its truth, :attr:`Rig.truth_source`, is read for the
        video only)
    chain : ReadoutChain
    folder : path, optional
        Where to write the Tracker files.
    seed : int
        Seeds the video noise.
    cycles : int
        Sweeps per tendon.
    progress : bool or callable
        True (default): one progress bar over the three sweeps; False: none; a callable:
        ``progress(tendon)`` returns the progress callback of that tendon's sweep.

    Returns
    -------
    (maps, sweeps, references)
    """
    sweeps, refs = [], []
    bar = _Bar(progress is True, "calibration")
    try:
        n = rig.n_channels
        for i in range(1, n + 1):
            if callable(progress):
                step = progress(i)
            else:
                step = (lambda f, i=i, n=n: bar((i - 1 + f) / n)) if progress is True else False
            sweeps.append(sweep_tendon(rig, i, cycles=cycles, progress=step))
            refs.append(_video_reference(rig, i, seed, folder))
    finally:
        bar.close()
    return fit_tendon_maps(sweeps, refs, chain), sweeps, refs


def _video_reference(rig, i: int, seed: int, folder):
    """Tendon ``i``'s tracked lengths from the plant's simulated video (via Tracker files)."""
    from pathlib import Path

    from origami_lab.rig.trackers import VideoTracker

    if rig.truth_source is None:
        raise ValueError(
            f"calibrate_on_mock needs a simulated rig (its video films the plant's truth); "
            f"{rig.port} declares no truth"
        )
    video = VideoTracker(seed=seed * 10 + i)
    t_v, tracks = video.observe(rig.truth_source, i)
    if folder is not None:
        path = Path(folder) / f"video_tendon{i}.txt"
        mocap.write_tracker(path, tracks, t_v)
        tracks = mocap.read_tracker(path)
    else:
        tracks = {name: {"t": t_v, **cols} for name, cols in tracks.items()}
    return tracked_lengths(tracks)


def fit_play(sweeps, references, maps: TendonMaps, chain: ReadoutChain, *,
             cutoff_hz: float = 2.0, min_speed: float = 2e-3) -> float:  # fmt: skip
    """Width of the threads' play band [m], from the calibration sweeps.

    A thread that slips at its contacts reads short while its tendon lengthens and long
    while it shortens, by half the band each way. The maps are fitted through both
    strokes, so their residual against the reference (the video's lengths) is about
    ``+w/2`` on the pulling strokes and ``−w/2`` on the releasing ones: ``w`` is the
    difference of the two means, taken where the reference moves faster than
    ``min_speed`` [m/s], averaged over the tendons (each tendon's sweep and reference as
    for :func:`fit_tendon_maps`). For :attr:`TendonController.play`.
    """
    widths = []
    for i, (s, (t_ref, l_ref)) in enumerate(zip(sweeps, references, strict=True)):
        t = s["t"]
        fs = (len(t) - 1) / (t[-1] - t[0])
        r = filters.zero_phase_lowpass(chain.ohms(s["counts"][:, i]), cutoff_hz, fs)
        t_ref, l_ref = np.asarray(t_ref, float), np.asarray(l_ref, float)
        ok = np.isfinite(l_ref)
        ref = np.interp(t, t_ref[ok], l_ref[ok], left=np.nan, right=np.nan)
        smooth = filters.zero_phase_lowpass(np.nan_to_num(ref, nan=np.nanmean(ref)), 1.0, fs)
        speed = np.gradient(smooth, t)
        res = maps.maps[i](r) - ref
        pulling, releasing = speed < -min_speed, speed > min_speed
        keep = np.isfinite(res)
        if (pulling & keep).sum() < 10 or (releasing & keep).sum() < 10:
            raise ValueError(f"tendon {i + 1}: its sweep has too few moving samples to see play")
        widths.append(np.mean(res[pulling & keep]) - np.mean(res[releasing & keep]))
    return float(max(np.mean(widths), 0.0))


def fit_tendon_maps(sweeps, references, chain: ReadoutChain, **kw) -> TendonMaps:
    """One :func:`fit_tendon_map` per tendon: ``sweeps[i]`` with ``references[i] = (t, l)``."""
    if not len(sweeps) or len(sweeps) != len(references):
        raise ValueError(
            f"need one sweep and one reference per tendon, got {len(sweeps)} and {len(references)}"
        )
    return TendonMaps(
        tuple(
            fit_tendon_map(s, i + 1, *ref, chain, **kw)
            for i, (s, ref) in enumerate(zip(sweeps, references, strict=True))
        )
    )
