"""Calibration: linear law, force independence, length maps, CV, files, repeatability."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from origami_lab import calibration as cal
from origami_lab.calibration import CalibrationFileError, LengthMap, TendonMaps

seeds = st.integers(0, 2**32 - 1)


# --- linear law ------------------------------------------------------------------------


def test_linear_fit_is_exact_on_noiseless_data():
    length = np.linspace(0.02, 0.18, 9)
    fit = cal.fit_linear(length, 20.7 * length + 0.05)
    assert fit.slope == pytest.approx(20.7, rel=1e-12)
    assert fit.intercept == pytest.approx(0.05, abs=1e-12)
    assert fit.r2 == pytest.approx(1.0)
    assert fit.rmse < 1e-12
    assert fit.thread().ohm_per_m == pytest.approx(20.7)


# Statistical bounds (5 standard errors) fail for a few draws in 10,000 (measured: 1.5e-4
# per draw for the line fit), and hypothesis hunts for exactly such draws. These tests
# therefore run a fixed set of examples (derandomize): reproducible, never flaky.
@settings(max_examples=30, derandomize=True)
@given(seed=seeds, slope=st.floats(5, 50), intercept=st.floats(0, 10))
def test_linear_fit_recovers_coefficients_within_uncertainty(seed, slope, intercept):
    rng = np.random.default_rng(seed)
    length = np.repeat(np.linspace(0.02, 0.18, 9), 3)  # Fig. 4A: points repeated 3 times
    sigma = 0.01
    r = slope * length + intercept + rng.normal(0, sigma, length.size)
    fit = cal.fit_linear(length, r)
    assert abs(fit.slope - slope) < 5 * fit.slope_stderr
    assert abs(fit.intercept - intercept) < 5 * fit.intercept_stderr
    # standard error of the slope in closed form: s / sqrt(Σ (x − x̄)²)
    s = np.sqrt(np.sum((r - fit(length)) ** 2) / (length.size - 2))
    assert fit.slope_stderr == pytest.approx(s / np.sqrt(np.sum((length - length.mean()) ** 2)))
    assert fit.r2 == pytest.approx(np.corrcoef(length, r)[0, 1] ** 2)


@pytest.mark.parametrize(
    ("length", "r", "match"),
    [
        ([0.1, 0.2], [1.0, 2.0], "at least 3"),
        ([0.1, 0.2, 0.3], [1.0, 2.0], "same shape"),
        ([0.1, np.nan, 0.3], [1.0, 2.0, 3.0], "finite"),
        ([0.1, 0.1, 0.1], [1.0, 2.0, 3.0], "all equal"),
        ([[0.1, 0.2, 0.3]], [[1.0, 2.0, 3.0]], "1-D"),
    ],
)
def test_linear_fit_bad_input(length, r, match):
    with pytest.raises(ValueError, match=match):
        cal.fit_linear(length, r)


# --- force independence ----------------------------------------------------------------


def test_force_summary_is_mean_and_sample_std():
    r = np.random.default_rng(0).normal(3.7281, 0.0039, 500)
    s = cal.force_independence(r)
    assert s.mean == pytest.approx(np.mean(r))
    assert s.std == pytest.approx(np.std(r, ddof=1))
    assert s.n == 500
    assert np.isnan(s.slope)
    assert "±" in str(s)


def test_force_trend_is_detected_when_present_and_not_when_absent():
    rng = np.random.default_rng(1)
    force = np.tile(np.linspace(0, 10, 50), 10)
    flat = cal.force_independence(3.7281 + rng.normal(0, 0.0039, force.size), force)
    assert abs(flat.slope) < 5 * flat.slope_stderr
    trend = cal.force_independence(3.7281 + 1e-3 * force + rng.normal(0, 0.0039, force.size), force)
    assert trend.slope == pytest.approx(1e-3, abs=5 * trend.slope_stderr)
    assert trend.p_value < 1e-6


# --- length maps -----------------------------------------------------------------------


def _x(r, normalization):
    """The docstring's x for each normalization, written out (not the library's)."""
    return {
        "drop": (r.max() - r) / r.max(),
        "minmax": (r - r.min()) / (r.max() - r.min()),
        "none": r,
    }[normalization]


def _synthetic(coef, normalization, n, sigma, seed, r_range=(9.5, 10.5)):
    rng = np.random.default_rng(seed)
    r = rng.uniform(*r_range, n)
    l_true = np.polynomial.polynomial.polyval(_x(r, normalization), coef)
    return r, l_true + rng.normal(0, sigma, n) if sigma else l_true


coefs = st.lists(st.floats(-1, 1), min_size=4, max_size=4)


@settings(max_examples=40)
@given(coef=coefs, normalization=st.sampled_from(["drop", "minmax"]), seed=seeds)
def test_fit_recovers_polynomial_from_noiseless_data(coef, normalization, seed):
    r, l = _synthetic(coef, normalization, 40, 0.0, seed)
    m = cal.fit_length_map(r, l, 3, normalization=normalization, require_monotonic=False)
    # x spans ~[0, 0.1] for "drop": the x³ coefficient is the least well conditioned
    np.testing.assert_allclose(m.coef, coef, atol=1e-7)
    np.testing.assert_allclose(m(r), l, atol=1e-10)


@settings(max_examples=30, derandomize=True)  # statistical: see the note above
@given(coef=coefs, seed=seeds)
def test_fit_recovers_polynomial_from_noisy_data_within_uncertainty(coef, seed):
    sigma = 1.25e-3  # the paper's RMSE
    r, l = _synthetic(coef, "minmax", 300, sigma, seed)
    m = cal.fit_length_map(r, l, 3, normalization="minmax", require_monotonic=False)
    err = np.abs(np.array(m.coef) - coef)
    assert np.all(err < 5 * np.array(m.coef_stderr)), (m.coef, m.coef_stderr)
    assert m.rmse == pytest.approx(sigma, rel=0.2)


def test_fit_recovers_the_paper_cubic():
    paper = cal.paper_length_map((9.5, 10.5))
    r = np.linspace(9.5, 10.5, 50)
    m = cal.fit_length_map(r, paper(r))  # default: "drop", R0 = max(r) = 10.5 Ω
    np.testing.assert_allclose(m.coef, cal.PAPER_CUBIC, atol=1e-9)
    assert m.r2 == pytest.approx(1.0)


def test_paper_map_reading():
    m = cal.paper_length_map((9.5, 10.5))
    x = (10.5 - np.array([9.5, 10.5])) / 10.5
    a, b, c, d = cal.PAPER_CUBIC
    np.testing.assert_allclose(m([9.5, 10.5]), a + b * x + c * x**2 + d * x**3)
    assert m.is_monotonic()
    # physical sign: a tendon gets shorter as its resistance drops
    assert np.all(m.slope(np.linspace(9.5, 10.5, 11)) > 0)
    assert m(10.5) == pytest.approx(0.102)


def test_length_map_is_vectorized_and_its_slope_is_the_derivative():
    m = cal.paper_length_map()
    r = np.random.default_rng(2).uniform(9.5, 10.5, size=(6, 3))
    assert m(r).shape == (6, 3)
    h = 1e-6
    np.testing.assert_allclose(m.slope(r), (m(r + h) - m(r - h)) / (2 * h), rtol=1e-6)
    assert m.in_range([9.4, 10.0, 10.6]).tolist() == [False, True, False]


def test_r2_and_rmse_follow_their_definitions():
    r, l = _synthetic([0.1, 0.02, 0.0, 0.0], "minmax", 100, 1e-3, 4)
    m = cal.fit_length_map(r, l, 1, normalization="minmax")
    res = l - m(r)
    assert m.rmse == pytest.approx(np.sqrt(np.mean(res**2)))
    assert m.r2 == pytest.approx(1 - np.sum(res**2) / np.sum((l - l.mean()) ** 2))
    assert m.n_points == 100


@pytest.mark.parametrize(
    ("r", "l", "degree", "match"),
    [
        ([9.5, 9.8, 10.1, 10.4], [0.1, 0.11, 0.12, 0.13], 3, "at least 5"),
        ([9.5, 9.8, np.nan, 10.4, 10.5], [0.1] * 5, 3, "finite"),
        ([9.5, 9.8, 10.1, 10.4, 10.5], [0.1, 0.11, 0.12, np.inf, 0.13], 3, "finite"),
        ([9.5, 9.8, 10.1, 10.4, 10.5], [0.1] * 4, 3, "same shape"),
        ([9.5, 9.8, 10.1, 10.4, 10.5], [0.1] * 5, 0, "degree"),
        ([9.5, 9.8, 10.1, 10.4, 10.5], [0.1] * 5, 1.5, "degree"),
        ([9.5, 9.5, 10.5, 10.5, 10.5], [0.1] * 5, 3, "distinct"),
    ],
)
def test_fit_length_map_bad_input(r, l, degree, match):
    with pytest.raises(ValueError, match=match):
        cal.fit_length_map(r, l, degree)


def test_unknown_normalization_is_refused():
    with pytest.raises(ValueError, match="normalization"):
        cal.fit_length_map(np.linspace(9, 10, 10), np.linspace(0.1, 0.2, 10), normalization="z")


def test_non_monotonic_fit_is_refused():
    r = np.linspace(9.5, 10.5, 50)
    l = 0.1 + 0.01 * np.sin(6 * (r - 9.5))  # goes up and down
    with pytest.raises(ValueError, match="not monotonic"):
        cal.fit_length_map(r, l, 3)


# --- cross-validation ------------------------------------------------------------------


def test_cv_prefers_the_right_degree():
    coef = [0.1, 0.02, -0.03, 0.025]  # strongly cubic over x in [0, 1]
    r, l = _synthetic(coef, "minmax", 200, 2e-4, 5)
    cv1 = cal.cross_validate(r, l, k=5, degree=1, rng=0, normalization="minmax")
    cv3 = cal.cross_validate(r, l, k=5, degree=3, rng=0, normalization="minmax")
    assert cv1.mean_rmse > 3 * cv3.mean_rmse
    assert cv3.mean_rmse == pytest.approx(2e-4, rel=0.25)  # held-out error ≈ the noise
    assert cv3.k == 5 and cv3.rmse.shape == (5,) and cv3.r2.shape == (5,)


def test_cv_is_reproducible_with_a_seed():
    r, l = _synthetic([0.1, 0.02, 0, 0], "minmax", 60, 1e-3, 6)
    a = cal.cross_validate(r, l, k=4, degree=1, rng=7, normalization="minmax")
    b = cal.cross_validate(r, l, k=4, degree=1, rng=7, normalization="minmax")
    np.testing.assert_array_equal(a.rmse, b.rmse)


@pytest.mark.parametrize(("n", "k"), [(20, 1), (20, 21), (6, 3)])
def test_cv_bad_folds(n, k):
    r = np.linspace(9.5, 10.5, n)
    with pytest.raises(ValueError, match=r"k must|training points"):
        cal.cross_validate(r, 0.01 * r, k=k, degree=3)


# --- files -----------------------------------------------------------------------------


monotonic_coefs = st.tuples(
    st.floats(0.05, 0.2), st.floats(-0.3, -0.05), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)
)


@settings(max_examples=30)
@given(coef=monotonic_coefs, seed=seeds)
def test_length_map_save_load_round_trip(coef, seed):
    m = LengthMap(
        coef,
        r_center=10.5,
        r_scale=-10.5,
        r_range=(9.5, 10.5),
        r2=0.97,
        rmse=1.2e-3,
        n_points=12,
        coef_stderr=(1e-4, 2e-4, 3e-4, 4e-4),
    )
    assume(m.is_monotonic())
    with tempfile.TemporaryDirectory() as d:
        m.save(Path(d) / "map.json")
        back = LengthMap.load(Path(d) / "map.json")
    assert back == m
    r = np.random.default_rng(seed).uniform(9.0, 11.0, 20)
    np.testing.assert_array_equal(back(r), m(r))


def _saved_map(tmp_path) -> tuple[Path, dict]:
    path = tmp_path / "tendon2.json"
    cal.paper_length_map().save(path)
    return path, json.loads(path.read_text())


@pytest.mark.parametrize(
    "field", ["coef", "r_center", "r_scale", "r_range", "normalization", "version", "format"]
)
def test_missing_field_names_the_file_and_field(tmp_path, field):
    path, doc = _saved_map(tmp_path)
    del doc[field]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=rf"tendon2\.json.*{field}.*missing") as e:
        LengthMap.load(path)
    assert e.value.path == str(path)


def test_wrong_version_names_the_file(tmp_path):
    path, doc = _saved_map(tmp_path)
    doc["version"] = 2
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*version 2"):
        LengthMap.load(path)


def test_wrong_format_names_the_file(tmp_path):
    path, doc = _saved_map(tmp_path)
    doc["format"] = "origami_lab.TendonMaps"
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*expected 'origami_lab.Length"):
        LengthMap.load(path)


def test_truncated_json_names_the_file(tmp_path):
    path, _ = _saved_map(tmp_path)
    path.write_text(path.read_text()[:60])
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*not valid JSON.*line"):
        LengthMap.load(path)


def test_non_monotonic_file_is_refused(tmp_path):
    path, doc = _saved_map(tmp_path)
    doc["coef"] = [0.1, 0.0, 1.0, 0.0]  # x² on x ∈ [-0.05, 0.05]... around R0: has a minimum
    doc["r_center"], doc["r_scale"] = 10.0, 1.0
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*coef.*not monotonic"):
        LengthMap.load(path)


def test_a_map_in_other_units_is_refused(tmp_path):
    path, doc = _saved_map(tmp_path)
    doc["units"] = {"r": "ohm", "l": "mm"}  # read as metres it would be 1000× off
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*units\.l.*'mm'.*'m'"):
        LengthMap.load(path)
    del doc["units"]  # a file without the field is in the kit's units
    path.write_text(json.dumps(doc))
    assert LengthMap.load(path).to_dict()["units"] == {"r": "ohm", "l": "m"}


def test_bad_number_names_the_field(tmp_path):
    path, doc = _saved_map(tmp_path)
    doc["coef"] = [0.1, "abc"]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"tendon2\.json.*'coef'.*numbers"):
        LengthMap.load(path)


def test_saving_a_non_monotonic_map_is_refused(tmp_path):
    m = LengthMap((0.1, 0.0, 1.0), r_center=10.0, r_scale=1.0, r_range=(9.5, 10.5))
    with pytest.raises(ValueError, match="not monotonic"):
        m.save(tmp_path / "x.json")


# --- three tendons ---------------------------------------------------------------------


def _three_tendons(sigma=0.0, n=80, seed=0):
    rng = np.random.default_rng(seed)
    ranges = np.array([(9.65, 10.2), (9.5, 10.5), (9.65, 10.35)])
    r = rng.uniform(ranges[:, 0], ranges[:, 1], size=(n, 3))
    truth = [cal.paper_length_map(tuple(rr)) for rr in ranges]
    l = np.stack([m(r[:, i]) for i, m in enumerate(truth)], axis=1)
    return r, l + rng.normal(0, sigma, l.shape), truth


R0 = (10.2, 10.5, 10.35)  # rest readings: the top of each tendon's range


def test_tendon_maps_apply_each_map_along_the_last_axis():
    r, l, truth = _three_tendons()
    maps = TendonMaps(truth)
    np.testing.assert_allclose(maps(r), l)
    assert maps(r.reshape(8, 10, 3)).shape == (8, 10, 3)
    np.testing.assert_allclose(maps(r[0]), l[0])
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        maps(r[:, :2])


@pytest.mark.parametrize("degrees", [(3, 3, 3), (3, 1, 2)])
def test_tendon_maps_give_each_maps_own_numbers_whether_their_degrees_agree_or_not(degrees):
    """All tendons at once (maps of one degree) or map by map: the numbers of each map
    called alone, bit for bit, and of numpy's polyval to rounding."""
    r, _, _ = _three_tendons()
    maps = TendonMaps(
        tuple(
            LengthMap(
                coef=tuple(0.1 / (k + 1) ** 2 for k in range(deg + 1)),
                r_center=10.0 + i,
                r_scale=0.5 + i,
                r_range=(9.0, 12.0),
            )
            for i, deg in enumerate(degrees)
        )
    )
    for rows in (r, r[0], r.reshape(8, 10, 3)):
        own = np.stack([m(rows[..., i]) for i, m in enumerate(maps.maps)], axis=-1)
        assert maps(rows).tobytes() == own.tobytes()
        for i, m in enumerate(maps.maps):
            x = (rows[..., i] - m.r_center) / m.r_scale
            np.testing.assert_allclose(m(rows[..., i]), np.polynomial.polynomial.polyval(x, m.coef),
                                       rtol=1e-15)  # fmt: skip


def test_tendon_maps_fit_recovers_each_tendon():
    r, l, truth = _three_tendons()
    maps = TendonMaps.fit(r, l, r0=R0)
    for fitted, m in zip(maps.maps, truth, strict=True):
        np.testing.assert_allclose(fitted.coef, m.coef, atol=1e-8)
        assert fitted.r_center == m.r_center


def test_unified_fit_shares_one_cubic_over_per_tendon_normalization():
    r, l, _ = _three_tendons()
    maps = TendonMaps.fit_unified(r, l, r0=R0)
    for m in maps.maps:
        np.testing.assert_allclose(m.coef, cal.PAPER_CUBIC, atol=1e-8)
    np.testing.assert_allclose(maps(r), l, atol=1e-12)


def test_tendon_maps_save_load_round_trip(tmp_path):
    r, l, _ = _three_tendons(sigma=1e-3)
    maps = TendonMaps.fit(r, l)
    back = TendonMaps.load(maps.save(tmp_path / "maps.json"))
    assert back == maps
    np.testing.assert_array_equal(back(r), maps(r))


def test_tendon_maps_bad_file_names_the_map_field(tmp_path):
    *_, truth = _three_tendons()
    path = TendonMaps(truth).save(tmp_path / "maps.json")
    doc = json.loads(path.read_text())
    del doc["maps"][1]["coef"]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"maps\.json.*maps\[1\]\.coef.*missing"):
        TendonMaps.load(path)
    doc["maps"] = doc["maps"][:2]
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"maps\.json.*3 maps"):
        TendonMaps.load(path)


def test_tendon_maps_need_three_maps():
    with pytest.raises(ValueError, match="3 LengthMap"):
        TendonMaps([cal.paper_length_map()] * 2)


# --- repeatability ---------------------------------------------------------------------


def test_repeatability_of_aligned_cycles():
    rng = np.random.default_rng(8)
    wave = 10 - 0.5 * (1 - np.cos(np.linspace(0, 2 * np.pi, 64)))
    cycles = wave + rng.normal(0, 0.01, (20, 64))
    rep = cal.repeatability(cycles)
    np.testing.assert_allclose(rep.std, cycles.std(axis=0, ddof=1))
    assert rep.rms_std == pytest.approx(0.01, rel=0.1)
    np.testing.assert_allclose(rep.mean, wave, atol=0.01)
    assert rep.n_cycles == 20


def test_repeatability_from_a_recording_aligns_cycles_and_finds_drift():
    period, fs = 16.0, 50.0  # the paper's 0.0625 Hz cycle
    t = np.arange(0, 20 * period, 1 / fs)
    drift = 2e-3  # Ω per cycle
    r = 10 - 0.5 * (1 - np.cos(2 * np.pi * t / period)) + drift * t / period
    rep = cal.repeatability(r, t=t, period=period, n_phase=50)
    assert rep.cycles.shape == (19, 50)  # complete cycles only
    assert rep.drift == pytest.approx(drift, rel=1e-3)
    # same waveform every cycle: the spread over cycles is the drift alone
    assert np.max(rep.spread) == pytest.approx(drift * 18, rel=1e-2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"r": np.ones(10)}, "n_cycles"),
        ({"r": np.ones(10), "t": np.arange(10.0), "period": 0}, "period"),
        ({"r": np.ones(10), "t": np.arange(10.0), "period": 6.0}, "need >= 2"),
        ({"r": np.ones(10), "t": np.arange(10.0)[::-1], "period": 2.0}, "increasing"),
    ],
)
def test_repeatability_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        cal.repeatability(**kwargs)


def test_repeatability_plots_every_cycle_and_the_mean():
    from matplotlib.figure import Figure

    cycles = 10 + np.random.default_rng(9).normal(0, 0.01, (5, 30))
    rep = cal.repeatability(cycles)
    ax = Figure().add_subplot()
    rep.plot(ax, deviation=True)
    assert len(ax.lines) == 5 + 1
    assert ax.get_ylabel() == "R − mean [mΩ]"
    np.testing.assert_allclose(ax.lines[0].get_ydata(), (cycles[0] - rep.mean) * 1e3)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("n_points", "many", "n_points.*expected a count"),
        ("normalization", 5, "normalization must be one of"),
        ("normalization", "zscore", "normalization must be one of"),
        # values of the wrong JSON type are refused, not coerced (issue 11, item 7)
        ("coef", "12", r"'coef'.*a list of 2 to 21 numbers, got a string"),
        ("r_range", "19", r"'r_range'.*a list of 2 numbers, got a string"),
        ("coef", {"0.1": 1, "0.2": 2}, r"'coef'.*a list of 2 to 21 numbers, got an object"),
        ("r_range", [9.5, True], r"'r_range'.*2 numbers, but item 1 is true"),
        ("coef", [0.1] * 22, r"'coef'.*a list of 2 to 21 numbers, got 22"),
        ("coef_stderr", "12", r"'coef_stderr'.*got a string"),
        ("r_center", "10", r"'r_center'.*a number, got a string"),
        ("r_center", True, r"'r_center'.*a number, got true"),
        ("r2", [0.9], r"'r2'.*a number or null, got a list"),
        ("n_points", 3.0, r"'n_points'.*expected a count"),
        ("units", "SI", r"'units'.*an object"),
        ("coeff", [0.1, 0.2], r"unknown field 'coeff'"),
        ("version", True, r"'version'.*version true is not supported"),
        ("version", 1.0, r"'version'.*version 1.0 is not supported"),
        ("format", ["origami_lab.LengthMap"], r"'format'"),
        # values a schema's bounds would refuse: no unit the kit does not know, no
        # negative error, no fit better than perfect
        ("units", {"r": "ohm", "l": "m", "t": "s"}, r"'units\.t'.*unknown field 't'"),
        ("rmse", -1e-3, r"'rmse'.*must be >= 0, got -0\.001"),
        ("r2", 1.5, r"'r2'.*must be at most 1, got 1\.5"),
        ("coef_stderr", [1e-4, -1e-4, 0, 0], r"'coef_stderr\[1\]'.*must be >= 0"),
        # a normalization no fit gives, whose polynomial would overflow (review of #11)
        ("r_center", -1e300, r"r_center = -1e\+300 Ω and r_scale = .* put r_range .* at x = "),
    ],
)
def test_bad_field_values_name_the_file(tmp_path, field, value, message):
    path, doc = _saved_map(tmp_path)
    doc[field] = value
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=rf"tendon2\.json.*{message}"):
        LengthMap.load(path)


def test_binary_or_missing_files_name_the_file(tmp_path):
    binary = tmp_path / "map.json"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(CalibrationFileError, match=r"map\.json.*not a text"):
        LengthMap.load(binary)
    with pytest.raises(CalibrationFileError, match=r"nowhere\.json.*no such file"):
        LengthMap.load(tmp_path / "nowhere.json")


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda r, l: cal.fit_length_map(r[:, 0], l[:, 0], r0=np.inf),
            "r0 must be positive and finite",
        ),
        (
            lambda r, l: cal.fit_length_map(r[:, 0], l[:, 0], degree=None),
            "degree must be an integer",
        ),
        (
            lambda r, l: TendonMaps.fit(r, l, r0=10.5),
            r"r0 needs one rest resistance per tendon \(3",
        ),
        (
            lambda r, l: TendonMaps.fit(_nan_at(r, 7, 1), l),
            "r must be finite, got nan for tendon 2 at row 7",
        ),
        (lambda r, l: TendonMaps.fit_unified(_nan_at(r, 7, 1), l), "tendon 2 at row 7"),
        (
            lambda r, l: TendonMaps.fit(r, _nan_at(l, 3, 2)),
            "l must be finite, got nan for tendon 3 at row 3",
        ),
    ],
)
def test_bad_fit_input_names_the_value(call, message):
    rng = np.random.default_rng(0)
    l = rng.uniform(0.12, 0.15, (40, 3))
    r = 9.5 + 20.7 * (l - 0.12)
    with pytest.raises(ValueError, match=message):
        call(r, l)


def _nan_at(a, row, k):
    a = a.copy()
    a[row, k] = np.nan
    return a


# --- hostile files (issue 11, items 6 and 7) --------------------------------------------

_DEEP = "[" * 100_000 + "]" * 100_000


def _with_raw(tmp_path, field: str, raw: str) -> tuple[Path, Path]:
    """The saved paper map, alone and as the second of three maps, with ``field``'s value
    replaced by the raw JSON text ``raw``."""
    path, doc = _saved_map(tmp_path)
    doc[field] = "@@"
    path.write_text(json.dumps(doc, indent=2).replace('"@@"', raw))
    maps = tmp_path / "maps.json"
    good = cal.paper_length_map().to_dict()
    del doc["format"], doc["version"]
    three = {"format": "origami_lab.TendonMaps", "version": 1, "maps": [good, doc, good]}
    maps.write_text(json.dumps(three, indent=2).replace('"@@"', raw))
    return path, maps


@pytest.mark.parametrize(
    ("field", "raw", "message"),
    [
        ("coef", _DEEP, r"nested deeper than \d+ levels"),
        ("r_center", "1" + "0" * 400, r"line \d+: an integer of 401 digits"),
        ("n_points", "7" * 5000, r"line \d+: an integer of 5000 digits"),
        ("r_scale", "1e400", r"r_scale.*finite"),
    ],
)
def test_hostile_json_gives_a_clear_error_naming_the_file(tmp_path, field, raw, message):
    path, maps = _with_raw(tmp_path, field, raw)
    with pytest.raises(CalibrationFileError, match=rf"tendon2\.json.*{message}"):
        LengthMap.load(path)
    with pytest.raises(CalibrationFileError, match=rf"maps\.json.*{message}"):
        TendonMaps.load(maps)


def test_a_folder_given_as_a_calibration_file_is_named(tmp_path):
    with pytest.raises(CalibrationFileError, match=rf"{tmp_path.name}.*is a folder, not a file"):
        LengthMap.load(tmp_path)
    with pytest.raises(CalibrationFileError, match="is a folder"):
        TendonMaps.load(tmp_path)


def test_a_huge_calibration_file_is_refused_before_it_is_parsed(tmp_path):
    # 25 M coefficients took 147 s and 1.7 GB to load; the size is checked first.
    path = tmp_path / "huge.json"
    with open(path, "w") as f:
        f.write('{"format": "origami_lab.LengthMap", "version": 1, "coef": [')
        f.write("0.1, " * 300_000 + "0.1]}")
    with pytest.raises(CalibrationFileError, match=r"huge\.json.*1\.5 MB.*at most 1 MB"):
        LengthMap.load(path)


def test_fit_degree_is_bounded_as_the_files_are():
    r = np.linspace(9.5, 10.5, 50)
    with pytest.raises(ValueError, match=r"degree must be an integer in \[1, 20\], got 21"):
        cal.fit_length_map(r, 0.1 - 0.01 * (r - 9.5), degree=21)


def test_tendon_maps_refuse_an_unknown_root_field(tmp_path):
    path = tmp_path / "maps.json"
    TendonMaps([cal.paper_length_map()] * 3).save(path)
    doc = json.loads(path.read_text())
    doc["mapz"] = []
    path.write_text(json.dumps(doc))
    with pytest.raises(CalibrationFileError, match=r"maps\.json.*unknown field 'mapz'"):
        TendonMaps.load(path)
