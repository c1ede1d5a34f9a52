"""Offline zero-phase and streaming low-pass filters with the same magnitude response."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from origami_lab import filters

FS, FC = 100.0, 2.0


def test_streaming_magnitude_equals_zero_phase_magnitude():
    # sosfiltfilt applies |H|²; the streaming filter is the design cascaded with itself
    for order in (1, 2, 4):
        design = filters.design_lowpass(FC, FS, order)
        stream = filters.StreamingLowpass(FC, FS, order)
        f, h = signal.sosfreqz(design, worN=2048, fs=FS)
        _, h2 = signal.sosfreqz(stream.sos, worN=f, fs=FS)
        np.testing.assert_allclose(np.abs(h2), np.abs(h) ** 2, rtol=1e-9, atol=1e-14)
        # Butterworth: |H(fc)|² = 1/2 at the design's cutoff
        _, hc = signal.sosfreqz(stream.sos, worN=[FC], fs=FS)
        assert abs(hc[0]) == pytest.approx(0.5, rel=1e-9)


@pytest.mark.parametrize("f_sig", [0.5, 2.0, 4.0])
def test_zero_phase_gain_on_a_sine_matches_streaming_magnitude(f_sig):
    # measured amplitude of the offline filter on a long sine == |H_stream(f)|
    t = np.arange(0, 60, 1 / FS)
    y = filters.zero_phase_lowpass(np.sin(2 * np.pi * f_sig * t), FC, FS)
    mid = slice(t.size // 4, 3 * t.size // 4)
    basis = np.stack([np.sin(2 * np.pi * f_sig * t), np.cos(2 * np.pi * f_sig * t)], axis=1)
    (a, b), *_ = np.linalg.lstsq(basis[mid], y[mid], rcond=None)
    _, h = signal.sosfreqz(filters.StreamingLowpass(FC, FS).sos, worN=[f_sig], fs=FS)
    assert np.hypot(a, b) == pytest.approx(abs(h[0]), rel=1e-3)
    assert abs(b) < 1e-3 * max(abs(a), 1e-3)  # no phase shift: no cosine component


def test_symmetric_pulse_stays_centred():
    n = 1001
    t = np.arange(n)
    pulse = np.exp(-0.5 * ((t - 500) / 20.0) ** 2)
    y = filters.zero_phase_lowpass(pulse, FC, FS)
    assert np.argmax(y) == 500
    np.testing.assert_allclose(y, y[::-1], atol=1e-12)
    # the causal filter does delay it: the two filters differ in phase only
    ys = filters.StreamingLowpass(FC, FS, n_channels=1).process(pulse[:, None])[:, 0]
    assert np.argmax(ys) > 500


def test_dc_passes_unchanged():
    x = np.full((500, 3), [9.5, 10.0, 10.5])
    np.testing.assert_allclose(filters.zero_phase_lowpass(x, FC, FS), x, rtol=1e-12)
    # streaming: settled to the first sample, no start-up transient at all
    np.testing.assert_allclose(filters.StreamingLowpass(FC, FS).process(x), x, rtol=1e-12)


def test_high_frequencies_are_attenuated():
    t = np.arange(0, 20, 1 / FS)
    x = 10 + 0.1 * np.sin(2 * np.pi * 30 * t)
    y = filters.StreamingLowpass(FC, FS, n_channels=1).process(x[:, None])[:, 0]
    # |H(30 Hz)|² for a 2nd-order Butterworth at 2 Hz is about (2/30)^4 ≈ 2e-5
    assert np.max(np.abs(y[200:] - 10)) < 1e-4


@settings(max_examples=30, deadline=None)
@given(cuts=st.lists(st.integers(0, 400), min_size=1, max_size=8), seed=st.integers(0, 99))
def test_chunked_streaming_equals_one_call(cuts, seed):
    x = 10 + np.random.default_rng(seed).normal(0, 0.05, size=(400, 3))
    whole = filters.StreamingLowpass(FC, FS).process(x)
    f = filters.StreamingLowpass(FC, FS)
    edges = [0, *sorted(cuts), 400]
    parts = [f.process(x[a:b]) for a, b in itertools.pairwise(edges)]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-12)


def test_sample_by_sample_equals_block():
    x = np.random.default_rng(3).normal(size=(50, 2))
    whole = filters.StreamingLowpass(FC, FS, n_channels=2).process(x)
    f = filters.StreamingLowpass(FC, FS, n_channels=2)
    singles = np.array([f.process(row) for row in x])
    np.testing.assert_allclose(singles, whole, atol=1e-12)


def test_reset_resettles_to_the_next_first_sample():
    f = filters.StreamingLowpass(FC, FS)
    f.process(np.zeros((100, 3)))
    f.reset()
    np.testing.assert_allclose(f.process(np.full((10, 3), 5.0)), 5.0, rtol=1e-12)


def test_state_is_kept_across_blocks():
    f = filters.StreamingLowpass(FC, FS, n_channels=1)
    f.process(np.zeros((100, 1)))
    step = f.process(np.ones((5, 1)))
    assert np.all(step < 0.5)  # a step after a settled zero rises slowly, no resettling


@pytest.mark.parametrize(
    "kwargs",
    [
        {"cutoff_hz": 0.0, "fs_hz": FS},
        {"cutoff_hz": 50.0, "fs_hz": FS},
        {"cutoff_hz": FC, "fs_hz": -1.0},
        {"cutoff_hz": FC, "fs_hz": FS, "order": 0},
        {"cutoff_hz": FC, "fs_hz": FS, "n_channels": 0},
    ],
)
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(ValueError):
        filters.StreamingLowpass(**kwargs)


def test_wrong_block_shape_is_refused():
    f = filters.StreamingLowpass(FC, FS, n_channels=3)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        f.process(np.zeros((10, 2)))


@pytest.mark.parametrize("order", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("cutoff", [0.3, 2.0, 11.0, 24.0])
def test_the_numpy_design_and_filter_are_scipys(order, cutoff):
    """The live filter runs without scipy.signal: the same sections, state and output."""
    sos = filters.design_lowpass(cutoff, FS, order)
    np.testing.assert_allclose(
        sos, signal.butter(order, cutoff, fs=FS, output="sos"), rtol=1e-10, atol=1e-13
    )
    stream = filters.StreamingLowpass(cutoff, FS, order, n_channels=2)
    np.testing.assert_allclose(
        stream._zi_step, signal.sosfilt_zi(stream.sos), rtol=1e-9, atol=1e-12
    )
    x = np.random.default_rng(order).normal(size=(500, 2))
    zi = stream._zi_step[:, :, None] * x[0][None, None, :]
    y, zf = filters._sosfilt(stream.sos, x, zi)  # the loop in Python
    y_ref, zf_ref = signal.sosfilt(stream.sos, x, axis=0, zi=zi)
    np.testing.assert_allclose(y, y_ref, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(zf, zf_ref, rtol=1e-9, atol=1e-12)
    for axis in (0, 1):
        xa = x if axis == 0 else x.T
        np.testing.assert_allclose(
            filters._sosfiltfilt(sos, xa, axis),
            signal.sosfiltfilt(sos, xa, axis=axis),
            rtol=1e-9,
            atol=1e-12,
        )
