"""From the rig's samples to the end-effector path (Fig. 1C, Fig. 5 of the paper).

The chain, one function on arrays per arrow::

    counts ─► ohms (bridge, eq. 1) ─► low-pass ─► lengths (LengthMap per tendon)
           ─► Config (eq. 3) ─► tip (eq. 2)

:func:`reconstruct` runs it on a whole recording; :class:`StreamingReconstructor` runs it
block by block as samples arrive. Both use the same causal filter with its state carried
across blocks, so they give the same numbers (tested). ``zero_phase=True`` in the batch
form swaps in the forward-backward filter for offline analysis: no lag, not causal.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from origami_lab import filters, kinematics
from origami_lab.bridge import ReadoutChain
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry, StackGeometry


@dataclass(frozen=True)
class Estimator:
    """What turns counts into shape: the readout chain, the length maps, the geometry.

    Parameters
    ----------
    chain : ReadoutChain
        Bridge, amplifier and ADC of every tendon (the rig's three are alike).
    maps : TendonMaps
        Resistance → length map of each tendon.
    geometry : ManipulatorGeometry or StackGeometry
        Gives d and the number of links. A stack's lengths (its tendons module by
        module) are solved base up (:func:`~origami_lab.kinematics.stack_tendons_to_configs`):
        the trajectory's ``config`` then has fields (N, n_modules) and its ``tip`` is the
        stack's (:func:`~origami_lab.kinematics.stack_tip_position`).
    fs_hz : float
        Sample rate of the stream [Hz], for the filter.
    cutoff_hz : float or None
        −3 dB frequency of the low-pass design [Hz]; ``None`` filters nothing.
        Assumption: 2 Hz, well above the paper's 0.0625 Hz motion.
    order : int
        Butterworth order of the design (see :mod:`origami_lab.filters`).
    """

    chain: ReadoutChain
    maps: TendonMaps
    geometry: ManipulatorGeometry | StackGeometry = field(default_factory=ManipulatorGeometry)
    fs_hz: float = 50.0
    cutoff_hz: float | None = 2.0
    order: int = 2

    def __post_init__(self) -> None:
        if len(self.maps.maps) != self.geometry.n_tendons:
            raise ValueError(
                f"the geometry has {self.geometry.n_tendons} tendons but there are "
                f"{len(self.maps.maps)} length maps: one map per tendon"
            )
        if not self.fs_hz > 0:
            raise ValueError(f"fs_hz must be positive, got {self.fs_hz!r} Hz")
        if self.cutoff_hz is not None:
            filters.design_lowpass(self.cutoff_hz, self.fs_hz, self.order)  # validates

    def streaming_filter(self) -> filters.StreamingLowpass | None:
        """A fresh causal filter for this estimator's rate, or None."""
        if self.cutoff_hz is None:
            return None
        return filters.StreamingLowpass(
            self.cutoff_hz, self.fs_hz, self.order, n_channels=self.geometry.n_tendons
        )


@dataclass(frozen=True)
class Trajectory:
    """A reconstructed run: every stage of the chain, sample by sample.

    Attributes
    ----------
    t : (N,) board time [s]
    counts : (N, 3) ADC counts
    ohms : (N, 3) thread resistance from the bridge [Ω], unfiltered
    ohms_filtered : (N, 3) after the low-pass [Ω]
    lengths : (N, 3) tendon lengths from the maps [m]
    config : Config of (N,) arrays
    tip : (N, 3) tip position in the base frame [m]
    """

    t: np.ndarray
    counts: np.ndarray
    ohms: np.ndarray
    ohms_filtered: np.ndarray
    lengths: np.ndarray
    config: kinematics.Config
    tip: np.ndarray

    def __len__(self) -> int:
        return len(self.t)

    @staticmethod
    def concatenate(parts: list[Trajectory]) -> Trajectory:
        """Join trajectories end to end (e.g. the blocks of a stream)."""
        if not parts:
            raise ValueError("nothing to concatenate: got no trajectories")
        cat = np.concatenate
        return Trajectory(
            cat([p.t for p in parts]),
            cat([p.counts for p in parts]),
            cat([p.ohms for p in parts]),
            cat([p.ohms_filtered for p in parts]),
            cat([p.lengths for p in parts]),
            kinematics.Config(*(cat([p.config[i] for p in parts]) for i in range(3))),
            cat([p.tip for p in parts]),
        )

    def plot(self, truth=None, fig=None, t0: float = 0.0):
        """Resistances, lengths, bend and tip path in one figure (mm, degrees).

        Parameters
        ----------
        truth : dict, optional
            ``{"t": (M,), "lengths": (M, n) m, "tip": (M, 3) m}`` drawn dashed beside
            the estimate (the plant's truth or registered motion capture).
        fig : matplotlib Figure or SubFigure, optional
            Where to draw; a new 10 × 7 in figure by default.
        t0 : float
            Board time [s] shown as 0 on the time axes (e.g. the start of a protocol).

        Returns
        -------
        matplotlib Figure
            ``fig``, its four panels in ``fig.axes`` (see :mod:`origami_lab.plots`).
        """
        import matplotlib.pyplot as plt

        from origami_lab.plots import tendon_colour

        fig = fig or plt.figure(figsize=(10, 7), layout="constrained")
        axes = fig.subplots(2, 2)
        ax_r, ax_l, ax_c, ax_p = axes.flat
        t = self.t - t0
        for i in range(self.lengths.shape[-1]):
            colour = tendon_colour(i)
            ax_r.plot(t, self.ohms[:, i], color=colour, alpha=0.3, lw=0.6)
            ax_r.plot(t, self.ohms_filtered[:, i], color=colour, label=f"tendon {i + 1}")
            ax_l.plot(t, self.lengths[:, i] * 1e3, color=colour, label=f"tendon {i + 1}")
            if truth is not None:
                ax_l.plot(truth["t"] - t0, truth["lengths"][:, i] * 1e3, "--", color=colour, lw=1)
        ax_r.set(xlabel="time [s]", ylabel="R [Ω]", title="thread resistance (raw, filtered)")
        ax_r.legend(fontsize=8)
        ax_l.set(xlabel="time [s]", ylabel="length [mm]", title="tendon length")
        ax_c.plot(t, np.degrees(self.config.theta), "k", label="θ")
        ax_c.set(xlabel="time [s]", ylabel="θ [deg]", title="bend")
        ax_p.plot(self.tip[:, 0] * 1e3, self.tip[:, 1] * 1e3, "k", lw=1, label="reconstructed")
        if truth is not None:
            ax_p.plot(
                truth["tip"][:, 0] * 1e3,
                truth["tip"][:, 1] * 1e3,
                "--",
                color="tab:orange",
                lw=1,
                label="reference",
            )
            ax_l.set_title("tendon length (dashed: reference)")
        ax_p.set(xlabel="x [mm]", ylabel="y [mm]", title="tip path, top view", aspect="equal")
        ax_p.legend(fontsize=8)
        return fig


def _stages(estimator: Estimator, t, counts, ohms_filtered_from) -> Trajectory:
    counts = np.asarray(counts)
    ohms = estimator.chain.ohms(counts)
    ohms_f = ohms_filtered_from(ohms)
    lengths = estimator.maps(ohms_f)
    g = estimator.geometry
    if isinstance(g, StackGeometry):
        cfg = kinematics.stack_tendons_to_configs(lengths, g)
        tip = kinematics.stack_tip_position(cfg, g)
    else:
        cfg = kinematics.tendons_to_config(lengths, g)
        tip = kinematics.tip_position(cfg, g.n_links)
    return Trajectory(np.asarray(t, dtype=float), counts, ohms, ohms_f, lengths, cfg, tip)


def _split(samples, n: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Accept the rig's structured samples or a (t, counts) pair."""
    if isinstance(samples, np.ndarray) and samples.dtype.names:
        return samples["t"], samples["counts"]
    t, counts = samples
    t, counts = np.asarray(t, dtype=float), np.asarray(counts)
    if counts.shape != (*t.shape, n):
        raise ValueError(f"counts must have shape ({len(t)}, {n}) to match t, got {counts.shape}")
    return t, counts


def reconstruct(samples, estimator: Estimator, *, zero_phase: bool = False) -> Trajectory:
    """Reconstruct a whole recording.

    Parameters
    ----------
    samples : structured array with fields ``t`` and ``counts`` (as ``Rig.read()``
        returns), or a tuple ``(t (N,), counts (N, 3))``.
    estimator : Estimator
        The chain, maps and geometry.
    zero_phase : bool
        Filter forwards and backwards (no lag; offline only). The default causal
        filter gives the same numbers as :class:`StreamingReconstructor`.
    """
    t, counts = _split(samples, estimator.geometry.n_tendons)
    if estimator.cutoff_hz is None:
        return _stages(estimator, t, counts, lambda r: r)
    if zero_phase:
        e = estimator
        return _stages(
            e, t, counts, lambda r: filters.zero_phase_lowpass(r, e.cutoff_hz, e.fs_hz, e.order)
        )
    return _stages(estimator, t, counts, estimator.streaming_filter().process)


class StreamingReconstructor:
    """The chain of :func:`reconstruct`, fed block by block as the rig streams.

    >>> live = StreamingReconstructor(estimator)                  # doctest: +SKIP
    >>> part = live.process(rig.read())                           # doctest: +SKIP
    >>> part.tip[-1]                                              # doctest: +SKIP
    """

    def __init__(self, estimator: Estimator):
        self.estimator = estimator
        self._filter = estimator.streaming_filter()

    def reset(self) -> None:
        """Start again, as for a new recording."""
        self._filter = self.estimator.streaming_filter()

    def process(self, samples) -> Trajectory:
        """Reconstruct the next block (possibly empty) of samples."""
        t, counts = _split(samples, self.estimator.geometry.n_tendons)
        step = (lambda r: r) if self._filter is None else self._filter.process
        if len(t) == 0:
            n = self.estimator.geometry.n_tendons
            empty = np.zeros((0, n))
            cfg = kinematics.Config(np.zeros(0), np.zeros(0), np.zeros(0))
            return Trajectory(
                np.zeros(0),
                np.zeros((0, n), counts.dtype),
                empty,
                empty,
                empty,
                cfg,
                np.zeros((0, 3)),
            )
        return _stages(self.estimator, t, counts, step)


# ----------------------------------------------------------------------------- floors


def length_floor(chain: ReadoutChain, r, ohm_per_m, noise_v: float = 0.0) -> np.ndarray:
    """Per-sample tendon-length error [m rms] that quantization and noise alone set.

    One count spans ``chain.resolution_ohm(r) / ohm_per_m`` of tendon. Rounding adds a
    uniform error of that width (variance 1/12 count²) and the ADC input noise
    ``noise_v`` [V rms] adds ``(noise_v / lsb)²`` count²::

        σ_l = resolution_m · √(1/12 + (noise_v / lsb)²)

    Parameters
    ----------
    chain : ReadoutChain
    r : array
        Thread resistances [Ω] where the floor is wanted.
    ohm_per_m : float or array broadcasting with ``r``
        The thread's Ω per metre of tendon.
    noise_v : float
        Gaussian noise at the ADC input [V rms].
    """
    ohm_per_m = np.asarray(ohm_per_m, dtype=float)
    if np.any(~(ohm_per_m > 0)):
        raise ValueError(f"ohm_per_m must be positive, got {ohm_per_m!r} Ω/m")
    counts_var = 1.0 / 12.0 + (noise_v / chain.adc.lsb) ** 2
    step_m = chain.resolution_ohm(np.asarray(r, dtype=float)) / ohm_per_m
    return step_m * np.sqrt(counts_var)


def noise_bandwidth(estimator: Estimator, *, n: int = 8192) -> float:
    """Equivalent noise bandwidth [Hz] of the estimator's low-pass (fs/2 if none).

    The same for its streaming and its zero-phase form: both have the gain ``|H|²``.

    White noise of variance σ² leaves the filter with variance σ² · 2·ENBW/fs, so
    ``floor · √(2·ENBW/fs)`` is the floor after filtering, valid while the noise
    dithers the quantization (noise above about 0.3 LSB).
    """
    fs = estimator.fs_hz
    if estimator.cutoff_hz is None:
        return fs / 2
    from scipy import signal  # here: a live kernel need not import scipy.signal

    sos = filters.design_lowpass(estimator.cutoff_hz, fs, estimator.order)
    f, h = signal.sosfreqz(sos, worN=n, fs=fs)
    power = np.abs(h) ** 4  # both forms apply the design twice: |H|² in amplitude
    return float(np.trapezoid(power, f) / power[0])


def tip_floor(lengths, sigma_l, geometry: ManipulatorGeometry, step: float = 1e-6) -> np.ndarray:
    """Tip error [m rms] from independent tendon-length errors ``sigma_l``, per sample.

    The kinematics' sensitivity J = ∂tip/∂l (3 × 3, by central differences of
    eq. (2)–(3)) carries each tendon's error: ``σ_tip² = Σ_k σ_k² |J[:, k]|²``.

    Parameters
    ----------
    lengths : (..., 3) tendon lengths [m] where the floor is wanted
    sigma_l : (..., 3) or (3,) length errors [m rms]
    geometry : ManipulatorGeometry
    step : float
        Finite-difference step [m].
    """
    lengths = np.asarray(lengths, dtype=float)
    sigma = np.broadcast_to(np.asarray(sigma_l, dtype=float), lengths.shape)
    var = np.zeros(lengths.shape[:-1])
    n = lengths.shape[-1]
    for k in range(n):
        dl = np.zeros(n)
        dl[k] = step
        tips = [
            kinematics.tip_position(
                kinematics.tendons_to_config(lengths + s * dl, geometry), geometry.n_links
            )
            for s in (1, -1)
        ]
        column = (tips[0] - tips[1]) / (2 * step)
        var += sigma[..., k] ** 2 * np.sum(column**2, axis=-1)
    return np.sqrt(var)
