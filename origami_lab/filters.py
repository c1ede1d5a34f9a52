"""Low-pass filters for the resistance signals: offline zero-phase and live streaming.

The paper filtered the bridge signal in MATLAB before the length map (Sec. II-C) but gives
no filter; the kit uses a Butterworth low-pass (:func:`scipy.signal.butter`, second-order
sections) in two forms with **the same magnitude response**:

* :func:`zero_phase_lowpass` runs the design forwards and backwards
  (:func:`scipy.signal.sosfiltfilt`): no delay, but its gain is the design's **squared**,
  ``|H(f)|²``, and it needs the whole recording.
* :class:`StreamingLowpass` runs the design **cascaded with itself** (its sections twice),
  block by block with state (:func:`scipy.signal.sosfilt`): the same ``|H(f)|²``, usable
  live, at the price of the phase lag of a causal filter.

So ``cutoff_hz`` is the design's −3 dB frequency and both filters pass half the amplitude
there (−6 dB); the magnitude falls as ``2·order`` poles.

The design and both filters are a few lines of Python (the same sections as
``scipy.signal.butter(..., output="sos")``, the same recursion as ``sosfilt`` and
``sosfiltfilt``), so a live kernel does not import ``scipy.signal`` (about 40 MB, with
``scipy.stats``) for them; signals of more than ``_PYTHON_MAX_VALUES`` values go to scipy.
"""

from __future__ import annotations

import numpy as np

_PYTHON_MAX_VALUES = 50_000
"""Signals of up to this many values (samples × channels) are filtered by a loop in Python
(a live block, a calibration sweep: well under 50 ms); longer ones by scipy."""


def design_lowpass(cutoff_hz: float, fs_hz: float, order: int = 2) -> np.ndarray:
    """Butterworth low-pass in second-order sections, shape (n_sections, 6).

    Parameters
    ----------
    cutoff_hz : float
        −3 dB frequency of the design [Hz], 0 < cutoff < fs/2.
    fs_hz : float
        Sampling rate [Hz].
    order : int
        Order of the design (each filter below applies it twice).
    """
    if not (np.isfinite(fs_hz) and fs_hz > 0):
        raise ValueError(f"fs_hz must be positive, got {fs_hz!r} Hz")
    if not 0 < cutoff_hz < fs_hz / 2:
        raise ValueError(f"cutoff_hz must be in (0, fs/2 = {fs_hz / 2:g}) Hz, got {cutoff_hz!r} Hz")
    if isinstance(order, bool) or int(order) != order or order < 1:
        raise ValueError(f"order must be an integer >= 1, got {order!r}")
    return _butter_lowpass_sos(int(order), float(cutoff_hz), float(fs_hz))


def _butter_lowpass_sos(order: int, cutoff_hz: float, fs_hz: float) -> np.ndarray:
    """``scipy.signal.butter(order, cutoff_hz, fs=fs_hz, output="sos")``, in numpy.

    The analog prototype's poles on the left half circle, pre-warped to ``cutoff_hz``, mapped
    by the bilinear transform; the zeros all at z = −1; conjugate poles paired into
    sections, poles nearest the unit circle last, the gain on the first section (the order
    of ``scipy.signal.zpk2sos``).
    """
    warped = 2 * fs_hz * np.tan(np.pi * cutoff_hz / fs_hz)
    k = np.arange(order)
    p = warped * np.exp(1j * np.pi * (2 * k + order + 1) / (2 * order))
    gain = np.real(warped**order / np.prod(2 * fs_hz - p))
    z = (2 * fs_hz + p) / (2 * fs_hz - p)
    pairs = sorted(z[z.imag > 1e-12], key=lambda q: -abs(abs(q) - 1))  # farthest first
    sections = [[1.0, 2.0, 1.0, 1.0, -2 * q.real, abs(q) ** 2] for q in pairs]
    if order % 2:  # the real pole comes first, and the last section keeps one zero (scipy's)
        sections.insert(0, [1.0, 2.0, 1.0, 1.0, -z[np.abs(z.imag) <= 1e-12][0].real, 0.0])
        sections[-1][:3] = [1.0, 1.0, 0.0]
    sos = np.array(sections)
    sos[0, :3] *= gain
    return sos


def _sosfilt_zi(sos: np.ndarray) -> np.ndarray:
    """``scipy.signal.sosfilt_zi``: the state (n_sections, 2) settled for a unit step."""
    zi = np.empty((len(sos), 2))
    scale = 1.0
    for i, (b0, b1, b2, _, a1, a2) in enumerate(sos):
        g = (b0 + b1 + b2) / (1 + a1 + a2)  # the section's DC gain
        zi[i] = scale * np.array([b1 + b2 - (a1 + a2) * g, b2 - a2 * g])
        scale *= g
    return zi


def _sosfilt(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)`` for x (N, C), zi (n_sections, 2, C).

    Transposed direct form II, section after section, on Python floats: a loop over the
    samples, for the short blocks of a live stream and the sweeps of a calibration.
    """
    if x.size > _PYTHON_MAX_VALUES:
        from scipy import signal

        return signal.sosfilt(sos, x, axis=0, zi=zi)
    columns = np.asarray(x, dtype=float).T.tolist()
    sections = np.asarray(sos, dtype=float).tolist()
    # the state as [channel][section] = [z0, z1], Python floats like the samples
    state = np.asarray(zi, dtype=float).transpose(2, 0, 1).tolist()
    for col, zc in zip(columns, state, strict=True):
        for (b0, b1, b2, _, a1, a2), z in zip(sections, zc, strict=True):
            z0, z1 = z
            for n, xn in enumerate(col):
                yn = b0 * xn + z0
                z0 = b1 * xn - a1 * yn + z1
                z1 = b2 * xn - a2 * yn
                col[n] = yn
            z[:] = z0, z1
    y = np.array(columns, dtype=float).T.reshape(x.shape)
    zf = np.array(state, dtype=float).reshape(len(columns), len(sections), 2)
    return y, zf.transpose(1, 2, 0)


def _sosfiltfilt(sos: np.ndarray, x: np.ndarray, axis: int) -> np.ndarray:
    """``scipy.signal.sosfiltfilt(sos, x, axis)`` (odd padding of scipy's default length)."""
    n_taps = 2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum())
    edge = 3 * int(n_taps)
    x0 = np.moveaxis(x, axis, 0)
    if x0.shape[0] <= edge or x0.size > _PYTHON_MAX_VALUES:
        from scipy import signal

        return signal.sosfiltfilt(sos, x, axis=axis)
    x2 = x0.reshape(x0.shape[0], -1)
    ext = np.concatenate(
        [2 * x2[0] - x2[edge:0:-1], x2, 2 * x2[-1] - x2[-2 : -(edge + 2) : -1]], axis=0
    )
    zi = _sosfilt_zi(sos)[:, :, None]
    y, _ = _sosfilt(sos, ext, zi * ext[0])
    y, _ = _sosfilt(sos, y[::-1], zi * y[-1])
    y = y[::-1][edge:-edge]
    return np.moveaxis(y.reshape(x0.shape), 0, axis)


def zero_phase_lowpass(x, cutoff_hz: float, fs_hz: float, order: int = 2, axis: int = 0):
    """Zero-phase low-pass of a whole recording (forward-backward, gain ``|H|²``).

    Parameters
    ----------
    x : array
        Signal, samples along ``axis`` (e.g. (N, 3) resistances [Ω]).
    cutoff_hz, fs_hz, order
        See :func:`design_lowpass`.
    axis : int
        Time axis.

    Returns
    -------
    ndarray
        Filtered signal, same shape as ``x``.
    """
    x = np.asarray(x, dtype=float)
    sos = design_lowpass(cutoff_hz, fs_hz, order)
    return _sosfiltfilt(sos, x, axis)


class StreamingLowpass:
    """Causal low-pass with state, for (N, channels) blocks arriving one after another.

    Its sections are the design of :func:`design_lowpass` twice, so its magnitude
    response equals that of :func:`zero_phase_lowpass` with the same arguments.
    The state starts settled to the first sample it sees (no start-up transient on a DC
    level); feeding a signal in chunks gives the same output as one call.

    Parameters
    ----------
    cutoff_hz, fs_hz, order
        See :func:`design_lowpass`.
    n_channels : int
        Number of channels (columns) of each block; 3 for the tendons.

    Examples
    --------
    >>> f = StreamingLowpass(2.0, 100.0)
    >>> f.process(np.full((4, 3), 10.0))[-1]
    array([10., 10., 10.])
    """

    def __init__(self, cutoff_hz: float, fs_hz: float, order: int = 2, n_channels: int = 3):
        if isinstance(n_channels, bool) or int(n_channels) != n_channels or n_channels < 1:
            raise ValueError(f"n_channels must be an integer >= 1, got {n_channels!r}")
        design = design_lowpass(cutoff_hz, fs_hz, order)
        self.sos = np.vstack([design, design])
        self.cutoff_hz, self.fs_hz, self.order = float(cutoff_hz), float(fs_hz), int(order)
        self.n_channels = int(n_channels)
        self._zi_step = _sosfilt_zi(self.sos)  # (n_sections, 2): settled for a unit step
        self._zi: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the state; the next block settles it to its first sample again."""
        self._zi = None

    def process(self, block) -> np.ndarray:
        """Filter the next block of samples.

        Parameters
        ----------
        block : (N, n_channels) array, or (n_channels,) for one sample
            The next samples, oldest first.

        Returns
        -------
        ndarray
            Filtered samples, same shape as ``block``.
        """
        x = np.asarray(block, dtype=float)
        single = x.ndim == 1
        x2 = x[None, :] if single else x
        if x2.ndim != 2 or x2.shape[1] != self.n_channels:
            raise ValueError(
                f"block must have shape (N, {self.n_channels}) or ({self.n_channels},), "
                f"got {x.shape}"
            )
        if x2.shape[0] == 0:
            return x.copy()
        if self._zi is None:
            self._zi = self._zi_step[:, :, None] * x2[0][None, None, :]
        y, self._zi = _sosfilt(self.sos, x2, self._zi)
        return y[0] if single else y

    def __repr__(self) -> str:
        return (
            f"StreamingLowpass(cutoff_hz={self.cutoff_hz:g}, fs_hz={self.fs_hz:g}, "
            f"order={self.order}, n_channels={self.n_channels})"
        )
