"""Motion capture: Motive and Tracker files, time alignment, registration, path errors."""

from __future__ import annotations

import tempfile
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from conftest import traced_peak
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from origami_lab import mocap

matplotlib.use("Agg")

DATA = Path(__file__).parent / "data" / "mocap"
MOTIVE_MM = DATA / "motive_1.23_mm.csv"
MOTIVE_M = DATA / "motive_1.24_m_parent.csv"


# --------------------------------------------------------------------------- Motive: samples


def test_motive_mm_sample_values_in_metres():
    take = mocap.read_motive_csv(MOTIVE_MM)
    assert take.frame_rate == 120.0
    assert take.meta["Length Units"] == "Millimeters"
    assert take.meta["Take Name"] == "Take 2024-03-05 02.14.07 PM"
    np.testing.assert_array_equal(take.frame, [0, 1, 2, 3, 4])
    assert take.frame.dtype.kind == "i"
    np.testing.assert_allclose(take.time, [0, 0.008333, 0.016667, 0.025, 0.033333])

    tip = take.rigid_bodies["Tip"]
    np.testing.assert_allclose(tip.position[0], [0.0105, 0.17025, -0.003])
    np.testing.assert_allclose(tip.position[4], [0.0125, 0.168, -0.0015])
    # quaternion stays x, y, z, w: frame 1 is 45° about +y
    np.testing.assert_allclose(tip.rotation[1], [0, 0.382683, 0, 0.923880])
    angle = Rotation.from_quat(tip.rotation[1]).magnitude()
    assert angle == pytest.approx(np.pi / 4, abs=1e-5)
    np.testing.assert_allclose(tip.mean_marker_error, [0.12e-3, 0.15e-3, np.nan, 0.11e-3, 0.1e-3])
    # frame 2: the body was not tracked, every one of its cells blank
    assert np.isnan(tip.position[2]).all() and np.isnan(tip.rotation[2]).all()

    assert list(tip.markers) == ["Tip:Marker1", "Tip:Marker2"]
    np.testing.assert_allclose(tip.markers["Tip:Marker2"][3], [0.002, 0.1675, -0.002])
    np.testing.assert_allclose(tip.marker_quality["Tip:Marker1"], [1, 0.99, np.nan, 1, 1])

    base = take.markers["Base"]
    assert base.shape == (5, 3)
    np.testing.assert_allclose(base[:, 2], [0, 1e-4, 2e-4, np.nan, 4e-4])
    assert np.isnan(base[3]).all()
    assert take.ids[("Rigid Body", "Tip")] == "1"
    assert take.ids[("Marker", "Base")] == "2"
    assert take.extra == {}


def test_motive_metres_parent_row_no_blank_row_and_extras():
    take = mocap.read_motive_csv(MOTIVE_M)
    assert take.meta["Format Version"] == "1.24"
    assert take.frame_rate == 100.0  # the export rate, not the 200 Hz capture
    plate = take.rigid_bodies["Base Plate"]
    np.testing.assert_allclose(plate.position[:3, 0], [0.012, 0.0121, 0.0122])
    assert np.isnan(plate.position[3]).all()
    assert plate.mean_marker_error is None and plate.markers == {}
    # 90° about +x from frame 2 on
    assert Rotation.from_quat(plate.rotation[2]).magnitude() == pytest.approx(np.pi / 2, abs=1e-5)
    np.testing.assert_allclose(take.markers["Unlabeled 1000"][2], [0.1, 0.2, 0.31])
    assert np.isnan(take.markers["Unlabeled 1000"][1]).all()
    # an item type the take has no field for is kept, unconverted
    np.testing.assert_allclose(
        take.extra[("Bone", "Skel:Hip", "Position")][:, 0], [1, 1.1, 1.2, 1.3]
    )
    assert take.ids[("Rigid Body", "Base Plate")] == "A1B2C3D4E5F60718"


def test_rewriting_the_sample_reproduces_it_byte_for_byte(tmp_path):
    out = tmp_path / "again.csv"
    mocap.write_motive_csv(out, mocap.read_motive_csv(MOTIVE_MM))
    assert out.read_text() == MOTIVE_MM.read_text()


def test_rewriting_a_1_24_take_keeps_parent_row_and_values(tmp_path):
    take = mocap.read_motive_csv(MOTIVE_M)
    out = tmp_path / "again.csv"
    mocap.write_motive_csv(out, take, length_units="Millimeters")
    lines = out.read_text().splitlines()
    assert lines[5].startswith(",Parent")
    again = mocap.read_motive_csv(out)
    assert again.meta["Length Units"] == "Millimeters"
    np.testing.assert_allclose(
        again.rigid_bodies["Base Plate"].position, take.rigid_bodies["Base Plate"].position
    )
    np.testing.assert_allclose(again.markers["Unlabeled 1000"], take.markers["Unlabeled 1000"])


def test_writer_rejects_bad_shapes_and_units(tmp_path):
    n = 4
    rb = mocap.RigidBody(position=np.zeros((n, 3)), rotation=np.zeros((n, 3)))
    take = mocap.MotiveTake(np.arange(n) / 100, np.arange(n), 100.0, rigid_bodies={"b": rb})
    with pytest.raises(ValueError, match=r"rotation must have shape \(4, 4\)"):
        mocap.write_motive_csv(tmp_path / "x.csv", take)
    good = mocap.MotiveTake(
        np.arange(n) / 100, np.arange(n), 100.0, markers={"m": np.zeros((n, 3))}
    )
    with pytest.raises(ValueError, match="Inches"):
        mocap.write_motive_csv(tmp_path / "x.csv", good, length_units="Inches")
    with pytest.raises(ValueError, match="nothing to write"):
        mocap.write_motive_csv(tmp_path / "x.csv", mocap.MotiveTake(np.zeros(1), np.zeros(1), 1.0))


# --------------------------------------------------------------------------- Motive: round trip

NAMES = st.text(alphabet="abcXYZ019 _-,", min_size=1, max_size=8).map(str.strip).filter(bool)


def _arrays(draw, n, shape, nan_rows, scale):
    values = draw(
        st.lists(
            st.floats(-scale, scale, allow_nan=False, width=64),
            min_size=n * shape,
            max_size=n * shape,
        )
    )
    out = np.array(values).reshape(n, shape)
    out[nan_rows] = np.nan
    return out


@st.composite
def takes(draw):
    n = draw(st.integers(1, 12))
    rate = draw(st.sampled_from([60.0, 100.0, 120.0, 240.0, 360.0]))
    names = draw(st.lists(NAMES, min_size=1, max_size=4, unique=True))
    n_bodies = draw(st.integers(0, len(names)))
    rows = st.lists(st.integers(0, n - 1), max_size=n)
    bodies = {}
    for name in names[:n_bodies]:
        quat = Rotation.random(n, rng=draw(st.integers(0, 2**32 - 1))).as_quat().reshape(n, 4)
        gone = draw(rows)
        quat[gone] = np.nan
        error = None
        if draw(st.booleans()):
            error = np.abs(_arrays(draw, n, 1, gone, 1e-3)[:, 0])
        markers = {f"{name}:Marker{k + 1}": _arrays(draw, n, 3, draw(rows), 2.0) for k in range(2)}
        quality = {m: np.abs(_arrays(draw, n, 1, [], 1.0)[:, 0]) for m in list(markers)[:1]}
        bodies[name] = mocap.RigidBody(
            position=_arrays(draw, n, 3, gone, 2.0),
            rotation=quat,
            mean_marker_error=error,
            markers=markers,
            marker_quality=quality,
        )
    markers = {name: _arrays(draw, n, 3, draw(rows), 2.0) for name in names[n_bodies:]}
    start = draw(st.integers(0, 10_000))
    frame = start + np.arange(n)
    return mocap.MotiveTake(frame / rate, frame, rate, rigid_bodies=bodies, markers=markers)


def _same(a, b, **tol):
    np.testing.assert_allclose(a, b, equal_nan=True, **tol)


def _assert_takes_match(got, want, **tol):
    np.testing.assert_array_equal(got.frame, want.frame)
    _same(got.time, want.time, **tol)
    assert got.frame_rate == want.frame_rate
    assert list(got.rigid_bodies) == list(want.rigid_bodies)
    assert list(got.markers) == list(want.markers)
    for name, rb in want.rigid_bodies.items():
        g = got.rigid_bodies[name]
        _same(g.position, rb.position, **tol)
        _same(g.rotation, rb.rotation, **tol)
        assert (g.mean_marker_error is None) == (rb.mean_marker_error is None)
        if rb.mean_marker_error is not None:
            _same(g.mean_marker_error, rb.mean_marker_error, **tol)
        assert list(g.markers) == list(rb.markers)
        for m in rb.markers:
            _same(g.markers[m], rb.markers[m], **tol)
        assert list(g.marker_quality) == list(rb.marker_quality)
        for m in rb.marker_quality:
            _same(g.marker_quality[m], rb.marker_quality[m], **tol)
    for name, xyz in want.markers.items():
        _same(got.markers[name], xyz, **tol)


@settings(max_examples=60, deadline=None)
@given(take=takes(), units=st.sampled_from(list(mocap.LENGTH_UNITS)))
def test_write_read_round_trip_full_precision(take, units):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "take.csv"
        mocap.write_motive_csv(path, take, length_units=units, float_format="%.17g")
        got = mocap.read_motive_csv(path)
    assert got.meta["Length Units"] == units
    assert got.meta["Total Exported Frames"] == str(len(take))
    # the unit conversion and back costs at most a few ulp
    _assert_takes_match(got, take, rtol=1e-14, atol=1e-300)


@settings(max_examples=30, deadline=None)
@given(take=takes(), units=st.sampled_from(list(mocap.LENGTH_UNITS)))
def test_write_read_round_trip_motive_precision(take, units):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "take.csv"
        mocap.write_motive_csv(path, take, length_units=units)  # "%.6f" like Motive
        got = mocap.read_motive_csv(path)
    # six decimals in the file's unit: half a unit of the last place, in metres for lengths
    metres = mocap.LENGTH_UNITS[units]
    np.testing.assert_array_equal(got.frame, take.frame)
    for name, rb in take.rigid_bodies.items():
        _same(got.rigid_bodies[name].rotation, rb.rotation, atol=5.01e-7, rtol=0)
        _same(got.rigid_bodies[name].position, rb.position, atol=5.01e-7 * metres, rtol=0)
    for name, xyz in take.markers.items():
        _same(got.markers[name], xyz, atol=5.01e-7 * metres, rtol=0)


# --------------------------------------------------------------------------- Tracker


def test_tracker_tab_single_track_with_blank_velocities():
    data = mocap.read_tracker(DATA / "tracker_tab.txt")
    assert list(data) == ["mass A"]
    mass = data["mass A"]
    assert list(mass) == ["t", "x", "y", "v_{x}"]
    np.testing.assert_allclose(mass["t"], [0, 0.033, 0.066])
    np.testing.assert_allclose(mass["x"], [0.01245986911, 0.013, 0.014])
    np.testing.assert_allclose(mass["v_{x}"], [np.nan, 0.01666666667, np.nan])


def test_tracker_semicolon_decimal_comma_two_tracks_share_time():
    data = mocap.read_tracker(DATA / "tracker_semicolon_decimal_comma.txt")
    assert list(data) == ["marker 1", "marker 2"]
    for track in data.values():
        assert list(track) == ["t", "x", "y"]
        np.testing.assert_allclose(track["t"], [0, 0.033, 0.067])
    np.testing.assert_allclose(data["marker 1"]["y"], [0.17, 0.1695, 0.169])
    np.testing.assert_allclose(data["marker 2"]["x"], [0.03, np.nan, 0.031])


def test_tracker_tab_decimal_comma_multi_track():
    data = mocap.read_tracker(DATA / "tracker_tab_decimal_comma_multi.txt")
    np.testing.assert_allclose(data["cm A"]["y"], [-2.25, -2.5])
    np.testing.assert_allclose(data["cm B"]["x"], [3.0, 3.1])
    np.testing.assert_allclose(data["cm B"]["t"], [0.1, 0.2])


@pytest.mark.parametrize(
    ("name", "track", "x"),
    [
        ("tracker_comma.csv", "tip", [0.010, 0.011, 0.012, np.nan]),
        ("tracker_space.txt", "mass A", [0.1, 0.11]),
    ],
)
def test_tracker_comma_and_space_delimited(name, track, x):
    data = mocap.read_tracker(DATA / name)
    assert list(data) == [track]
    np.testing.assert_allclose(data[track]["x"], x)


def test_tracker_without_track_name_row_is_named_after_the_file(tmp_path):
    path = tmp_path / "bob.txt"
    path.write_text("t\tx\n0\t1,5\n1\t2,5\n")
    assert list(mocap.read_tracker(path)) == ["bob"]
    np.testing.assert_allclose(mocap.read_tracker(path)["bob"]["x"], [1.5, 2.5])


# --------------------------------------------------------------------------- damaged files

SAMPLE = MOTIVE_MM.read_text().splitlines()


def _edit(lines, row, new):
    """Replace (str), delete (None) or edit (callable) the 1-based ``row``."""
    lines = list(lines)
    if new is None:
        del lines[row - 1]
    else:
        lines[row - 1] = new(lines[row - 1]) if callable(new) else new
    return lines


MOTIVE_DAMAGE = {
    "short row": (_edit(SAMPLE, 10, lambda s: s.rsplit(",", 2)[0]), 10, "short row"),
    "long row": (_edit(SAMPLE, 9, lambda s: s + ",1.0"), 9, "long row"),
    "not a number": (_edit(SAMPLE, 9, lambda s: s.replace("11.000000", "11.0mm")), 9, "'11.0mm'"),
    "unknown units": (
        _edit(SAMPLE, 1, lambda s: s.replace("Millimeters", "Inches")),
        1,
        "Length Units",
    ),
    "euler angles": (
        _edit(SAMPLE, 1, lambda s: s.replace("Quaternion", "XYZ")),
        1,
        "Rotation Type",
    ),
    "no key/value row": (_edit(SAMPLE, 1, None), 2, "Format Version"),
    "bad frame rate": (
        _edit(SAMPLE, 1, lambda s: s.replace(",120.000000,Capture", ",fast,Capture")),
        1,
        "Export Frame Rate",
    ),
    "no Type row": (_edit(SAMPLE, 3, None), 6, "Type"),
    "no quantity row": (_edit(SAMPLE, 6, None), 6, "Rotation/Position"),
    "no Frame row": (_edit(SAMPLE, 7, None), 7, "unexpected header row"),
    "two Name rows": (_edit(SAMPLE, 5, lambda s: s.replace(",ID,", ",Name,")), 5, "second"),
    "bad Time header": (
        _edit(SAMPLE, 7, lambda s: s.replace("Time (Seconds)", "Clock")),
        7,
        "Time",
    ),
    "missing W": (_edit(SAMPLE, 7, lambda s: s.replace(",W,", ",Q,")), 7, "axis W"),
    "blank time": (_edit(SAMPLE, 11, lambda s: s.replace("0.025000", "")), 11, "time is blank"),
    "fractional frame": (_edit(SAMPLE, 8, lambda s: "0.5" + s[1:]), 8, "not an integer"),
    "headers only": (SAMPLE[:1], 1, "no 'Frame"),
    "time in ms": (
        _edit(SAMPLE, 7, lambda s: s.replace("Time (Seconds)", "Time (ms)")),
        7,
        "'Time (ms)'",
    ),
    "zero frame rate": (
        _edit(SAMPLE, 1, lambda s: s.replace(",120.000000,Capture", ",0,Capture")),
        1,
        "must be > 0 Hz",
    ),
    "time going back": (
        _edit(SAMPLE, 11, lambda s: s.replace("0.025000", "0.010000")),
        11,
        "time 0.01 s is not after row 10's 0.016667 s",
    ),
    "no data rows": (SAMPLE[:7], 7, "no data rows"),
    "inf cell": (
        _edit(SAMPLE, 9, lambda s: s.replace("11.000000", "inf")),
        9,
        "'inf' in column 7 (Tip Position X) is not a finite number",
    ),
}


@pytest.mark.parametrize("case", list(MOTIVE_DAMAGE))
def test_damaged_motive_file_names_file_and_row(tmp_path, case):
    lines, row, what = MOTIVE_DAMAGE[case]
    path = tmp_path / "damaged take.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=f"damaged take.csv: row {row}: .*") as err:
        mocap.read_motive_csv(path)
    assert what in str(err.value)
    assert isinstance(err.value, mocap.MocapFileError) and err.value.row == row


def test_each_reader_points_at_the_other_for_the_other_format(tmp_path):
    with pytest.raises(mocap.MocapFileError, match="row 1: this is an OptiTrack Motive export"):
        mocap.read_tracker(MOTIVE_MM)
    tracker = tmp_path / "tracker.txt"
    mocap.write_tracker(tracker, {"A": {"x": np.zeros(3), "y": np.ones(3)}}, np.arange(3.0))
    with pytest.raises(mocap.MocapFileError, match="a Tracker data file is read by read_tracker"):
        mocap.read_motive_csv(tracker)


def test_a_utf16_export_reads_as_the_utf8_one(tmp_path):
    path = tmp_path / "unicode text.csv"  # what Excel's "Unicode text" saves: UTF-16 + BOM
    path.write_bytes("\n".join(SAMPLE).encode("utf-16"))
    a, b = mocap.read_motive_csv(path), mocap.read_motive_csv(MOTIVE_MM)
    np.testing.assert_array_equal(a.time, b.time)
    np.testing.assert_array_equal(a.rigid_bodies["Tip"].position, b.rigid_bodies["Tip"].position)


def test_a_take_cut_short_is_read_with_a_warning(tmp_path):
    path = tmp_path / "cut.csv"
    path.write_text("\n".join(SAMPLE[:-2]) + "\n")  # a copy interrupted at a row boundary
    with pytest.warns(UserWarning, match=r"cut\.csv: .* data rows, but .*Total Exported Frames"):
        take = mocap.read_motive_csv(path)
    assert len(take.time) == len(SAMPLE) - 2 - 7


def test_empty_motive_file(tmp_path):
    path = tmp_path / "empty.csv"
    path.write_text("\n\n")
    with pytest.raises(ValueError, match=r"empty\.csv: the file is empty"):
        mocap.read_motive_csv(path)


TRACKER_DAMAGE = {
    "short row": ("mass A\nt\tx\ty\n0\t1\t2\n1\t2\n", 4, "short row"),
    "not a number": ("mass A\nt;x;y\n0;1;2\n1;two;3\n", 4, "'two'"),
    "no column names": ("0\t1\t2\n1\t2\t3\n", 1, "column-name row"),
    "unnamed column": ("mass A\nt,,y\n0,1,2\n", 2, "no name"),
    "repeated track": ("\ta\ta\nt\tx\ty\n0\t1\t2\n", 1, "repeated track"),
    "track beyond columns": ("\t\t\ta\nt\tx\ty\n0\t1\t2\n", 1, "beyond"),
    "shared column twice": ("\ta\t\nt\tt\tx\n0\t1\t2\n", 2, "twice"),
    "space multi-track": ("cm A   cm B\nt x y\n0 1 2\n", 1, "space-delimited"),
}


@pytest.mark.parametrize("case", list(TRACKER_DAMAGE))
def test_damaged_tracker_file_names_file_and_row(tmp_path, case):
    text, row, what = TRACKER_DAMAGE[case]
    path = tmp_path / "track.txt"
    path.write_text(text)
    with pytest.raises(ValueError, match=f"track.txt: row {row}: ") as err:
        mocap.read_tracker(path)
    assert what in str(err.value)


def test_tracker_file_without_numbers(tmp_path):
    path = tmp_path / "words.txt"
    path.write_text("mass A\nt\tx\n")
    with pytest.raises(ValueError, match=r"words\.txt: no numeric data rows"):
        mocap.read_tracker(path)


# --------------------------------------------------------------------------- time alignment


def _signal(t):
    return np.sin(2 * np.pi * 0.31 * t) + 0.6 * np.sin(2 * np.pi * 0.73 * t + 1.0) + 0.2 * t


@pytest.mark.parametrize("lag", [0.2371, -0.4444, 0.0])
def test_align_time_recovers_a_sub_sample_lag_across_gaps(lag):
    rng = np.random.default_rng(3)
    t_a = np.arange(0, 30, 1 / 100)
    t_b = np.arange(2.003, 25, 1 / 120)  # another rate, another start
    x_a = _signal(t_a) + 1e-3 * rng.standard_normal(t_a.size)
    x_b = 3.0 + _signal(t_b - lag) + 1e-3 * rng.standard_normal(t_b.size)  # an offset too
    x_a[500:700] = np.nan  # occlusions
    x_b[rng.choice(t_b.size, 300, replace=False)] = np.nan
    x_b[1000:1200] = np.nan
    got = mocap.align_time(t_a, x_a, t_b, x_b, max_lag=1.0)
    step = 1 / 120
    assert abs(got - lag) < 0.02 * step  # well below one sample
    assert mocap.align_time(t_b, x_b, t_a, x_a, max_lag=1.0) == pytest.approx(-got, abs=0.05 * step)


def test_align_time_sums_columns_and_flags_a_peak_at_the_edge():
    t = np.arange(0, 20, 0.01)
    xyz = np.stack([_signal(t), _signal(1.7 * t), np.cos(t)], -1)
    xyz_late = np.stack([_signal(t - 0.3), _signal(1.7 * (t - 0.3)), np.cos(t - 0.3)], -1)
    assert mocap.align_time(t, xyz, t, xyz_late, max_lag=1.0) == pytest.approx(0.3, abs=5e-4)
    with pytest.raises(ValueError, match="edge"):
        mocap.align_time(t, xyz, t, xyz_late, max_lag=0.1)
    with pytest.raises(ValueError, match="same columns"):
        mocap.align_time(t, xyz, t, xyz_late[:, :2], max_lag=1.0)


# --------------------------------------------------------------------------- registration


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("with_scale", [False, True])
def test_register_recovers_random_motion_from_noisy_points(seed, with_scale):
    rng = np.random.default_rng(seed)
    rot = Rotation.random(rng=rng)
    t = rng.uniform(-1, 1, 3)
    s = rng.uniform(0.5, 2.0) if with_scale else 1.0
    src = rng.uniform(-0.1, 0.1, (200, 3))
    dst = s * rot.apply(src) + t + 1e-4 * rng.standard_normal(src.shape)
    src[rng.choice(200, 20, replace=False)] = np.nan
    dst[rng.choice(200, 20, replace=False), 1] = np.nan
    fit = mocap.register(src, dst, scale=with_scale)
    ok = np.isfinite(src).all(1) & np.isfinite(dst).all(1)
    assert fit.n_used == ok.sum()
    err = Rotation.from_matrix(fit.rotation) * rot.inv()
    assert err.magnitude() < 2e-3  # rad; noise 0.1 mm over a 0.2 m cloud
    np.testing.assert_allclose(fit.translation, t, atol=2e-3)
    assert fit.scale == pytest.approx(s, rel=2e-3)
    assert fit.rms == pytest.approx(1e-4 * np.sqrt(3), rel=0.25)
    np.testing.assert_allclose(fit.apply(src[ok]), dst[ok], atol=1e-3)


def test_register_is_exact_without_noise_and_never_reflects():
    rng = np.random.default_rng(7)
    src = rng.normal(size=(10, 3))
    rot = Rotation.random(rng=rng)
    fit = mocap.register(src, rot.apply(src) + np.array([1, 2, 3]))
    np.testing.assert_allclose(fit.rotation, rot.as_matrix(), atol=1e-12)
    mirrored = src * [1, 1, -1]
    fit = mocap.register(src, mirrored)
    assert np.linalg.det(fit.rotation) == pytest.approx(1.0)


def test_register_rejects_too_few_or_collinear_points():
    line = np.outer(np.arange(5.0), [1, 2, 3])
    with pytest.raises(ValueError, match="collinear"):
        mocap.register(line, line)
    pts = np.eye(3)
    pts[0] = np.nan
    with pytest.raises(ValueError, match="at least 3"):
        mocap.register(pts, pts)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        mocap.register(np.zeros((4, 2)), np.zeros((4, 2)))


def test_y_up_to_z_up_is_the_rotation_taking_up_to_up():
    m = mocap.Y_UP_TO_Z_UP
    np.testing.assert_allclose(m @ m.T, np.eye(3))
    assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_allclose(mocap.y_up_to_z_up([0, 1, 0]), [0, 0, 1])  # up stays up
    np.testing.assert_allclose(mocap.y_up_to_z_up([1, 0, 0]), [1, 0, 0])
    with pytest.raises(ValueError):
        m[0, 0] = 2.0  # a shared constant is read-only


# --------------------------------------------------------------------------- path errors, plots


def test_path_errors_of_a_constant_offset():
    rng = np.random.default_rng(0)
    truth = rng.normal(size=(50, 3))
    truth[[3, 7]] = np.nan
    est = truth + np.array([0.003, 0.004, 0.0])
    est[10] = np.nan
    e = mocap.path_errors(est, truth)
    assert e.n_valid == 47
    assert e.rmse == pytest.approx(0.005) and e.max == pytest.approx(0.005)
    np.testing.assert_allclose(e.rmse_axis, [0.003, 0.004, 0.0], atol=1e-15)
    assert "RMSE 5.00 mm" in str(e)
    assert e.as_dict()["rmse_m"] == pytest.approx(0.005)


def test_path_errors_rms_is_not_the_mean():
    # errors of 1 and 3 mm on x: RMSE √5 mm, max 3 mm, mean would be 2 mm
    truth = np.zeros((4, 3))
    est = np.array([[1, 0, 0], [-3, 0, 0], [1, 0, 0], [3, 0, 0]]) * 1e-3
    e = mocap.path_errors(est, truth)
    assert e.rmse == pytest.approx(np.sqrt(5) * 1e-3)
    assert e.max == pytest.approx(3e-3)
    np.testing.assert_allclose(e.rmse_axis, [np.sqrt(5) * 1e-3, 0, 0])
    with pytest.raises(ValueError, match="no sample is valid"):
        mocap.path_errors(np.full((2, 3), np.nan), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="both be"):
        mocap.path_errors(np.zeros((2, 3)), np.zeros((3, 3)))


@pytest.mark.parametrize("plane", [None, "xz"])
def test_plot_paths_draws_in_millimetres(plane):
    import matplotlib.pyplot as plt

    t = np.linspace(0, 2 * np.pi, 50)
    path = np.stack([0.02 * np.cos(t), 0.02 * np.sin(t), 0.17 + 0 * t], -1)
    ax = mocap.plot_paths({"estimate": path, "mocap": path + 0.001}, plane=plane).axes[0]
    try:
        line = ax.get_lines()[0]
        np.testing.assert_allclose(line.get_xdata(), path[:, 0] * 1e3)
        want_y = path[:, 1 if plane is None else 2] * 1e3
        np.testing.assert_allclose(line.get_ydata(), want_y)
        assert ax.get_xlabel() == "x [mm]"
        assert [t.get_text() for t in ax.get_legend().get_texts()] == ["estimate", "mocap"]
    finally:
        plt.close(ax.figure)


def test_write_tracker_round_trips_through_read_tracker(tmp_path):
    t = np.arange(5) / 30.0
    tracks = {
        "tendon 1 marker 1": {"x": np.linspace(0, 1, 5), "y": np.array([0, 1, np.nan, 3, 4.0])},
        "tendon 1 marker 2": {"x": np.full(5, 0.25), "y": -t},
    }
    path = tmp_path / "video.txt"
    mocap.write_tracker(path, tracks, t)
    back = mocap.read_tracker(path)
    assert list(back) == list(tracks)
    for name, cols in tracks.items():
        np.testing.assert_allclose(back[name]["t"], t, rtol=1e-9)
        for col, values in cols.items():
            np.testing.assert_allclose(back[name][col], values, rtol=1e-9)
    with pytest.raises(ValueError, match="column 'x' has shape"):
        mocap.write_tracker(path, {"a": {"x": np.zeros(3)}}, t)


def test_compare_with_take_finds_the_lag_and_the_frame():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 0.02)
    tip = np.stack([0.01 * np.cos(t), 0.01 * np.sin(t), 0.15 - 0.005 * np.sin(0.7 * t) ** 2], -1)
    to_take = Rotation.from_rotvec([0, 0.4, 0]) * Rotation.from_matrix(
        [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # z up → y up
    )
    t_take = np.arange(0, 21, 1 / 120)
    lag = 0.3
    base = np.stack([np.interp(t_take - lag, t, tip[:, k]) for k in range(3)], -1)
    pos = to_take.apply(base) + [0.4, 0.75, -0.2] + 1e-4 * rng.standard_normal(base.shape)
    pos[500:540] = np.nan  # an occlusion
    take = mocap.MotiveTake(
        time=t_take, frame=np.arange(len(t_take)), frame_rate=120.0,
        rigid_bodies={"tip": mocap.RigidBody(position=pos, rotation=np.zeros((len(pos), 4)))},
    )  # fmt: skip
    cmp = mocap.compare_with_take(t, tip, take)
    assert cmp.lag == pytest.approx(lag, abs=0.01)
    assert cmp.errors.rmse < 3e-4
    np.testing.assert_allclose(cmp.registration.rotation, to_take.inv().as_matrix(), atol=0.02)
    assert np.isnan(cmp.path[520]).all()
    with pytest.raises(ValueError, match="no rigid body 'wand'"):
        mocap.compare_with_take(t, tip, take, body="wand")


def test_a_base_rigid_body_puts_the_take_in_the_rig_frame_without_fitting():
    """With the base plate tracked, a turned estimate shows; fitted to it, it would hide."""
    t = np.arange(0, 20, 0.02)
    tip = np.stack([0.012 * np.cos(t), 0.012 * np.sin(t), 0.15 + 0.003 * np.sin(t) ** 2], -1)
    pose = Rotation.from_rotvec([0, 0.4, 0]) * Rotation.from_matrix(
        [[1, 0, 0], [0, 0, 1], [0, -1, 0]]  # z up → y up
    )
    origin = np.array([0.4, 0.75, -0.2])
    n = len(t)
    take = mocap.MotiveTake(
        time=t, frame=np.arange(n), frame_rate=50.0,
        rigid_bodies={
            "tip": mocap.RigidBody(position=pose.apply(tip) + origin, rotation=np.zeros((n, 4))),
            "base": mocap.RigidBody(position=np.tile(origin, (n, 1)),
                                    rotation=np.tile(pose.as_quat(), (n, 1))),
        },
    )  # fmt: skip
    right = mocap.compare_with_take(t, tip, take, max_lag=0.5)
    assert right.errors.rmse < 1e-9 and right.lag == pytest.approx(0.0, abs=1e-3)
    turned = Rotation.from_rotvec([0, 0, np.radians(20)]).apply(tip)  # φ off by 20°
    caught = mocap.compare_with_take(t, turned, take, max_lag=0.5)
    hidden = mocap.compare_with_take(t, turned, take, base=None, max_lag=0.5)
    assert caught.errors.rmse > 3e-3  # 2·12 mm·sin(10°) ≈ 4 mm
    assert hidden.errors.rmse < 1e-6  # Kabsch turns the take to match
    with pytest.raises(ValueError, match="never seen"):
        mocap.frame_from_body(mocap.RigidBody(np.full((3, 3), np.nan), np.full((3, 4), np.nan)))


def test_the_module_says_which_reader_gives_metres():
    # it said "every length comes out in metres", but read_tracker keeps Tracker's units
    doc = " ".join(mocap.__doc__.split())
    assert "Every length comes out in metres" not in doc
    assert "read_tracker` returns Tracker's own units" in doc
    assert "units set in Tracker" in " ".join(mocap.read_tracker.__doc__.split())


# --------------------------------------------------------------------------- Motive 1.21


def _as_1_21(lines):
    """The 1.23 sample in format 1.21's layout (OptiTrack's CSV export documentation and
    exports of the time): the Type, Name and ID rows carry no label, so rows 3 to 6 all
    start with two blank cells, and the time column is headed ``Time``."""
    out = [lines[0].replace("Format Version,1.23", "Format Version,1.21"), lines[1]]
    for label, row in zip(("Type", "Name", "ID"), lines[2:5], strict=True):
        assert row.startswith(f",{label},")
        out.append(",," + row[len(label) + 2 :])
    out += [lines[5], lines[6].replace("Time (Seconds)", "Time"), *lines[7:]]
    return out


def test_motive_1_21_reads_as_its_1_23_twin(tmp_path):
    path = tmp_path / "take_1.21.csv"
    path.write_text("\n".join(_as_1_21(SAMPLE)) + "\n")
    got, want = mocap.read_motive_csv(path), mocap.read_motive_csv(MOTIVE_MM)
    assert got.meta["Format Version"] == "1.21"
    _assert_takes_match(got, want, rtol=0, atol=0)
    assert got.ids == want.ids


def test_an_unknown_header_layout_names_its_version_and_the_known_ones(tmp_path):
    lines = _as_1_21(SAMPLE)
    del lines[4]  # three unlabelled rows: neither layout
    path = tmp_path / "odd.csv"
    path.write_text("\n".join(lines).replace("Version,1.21", "Version,1.19") + "\n")
    with pytest.raises(
        mocap.MocapFileError, match=r"odd\.csv: row 6: .*format 1\.19.*1\.21.*1\.23"
    ):
        mocap.read_motive_csv(path)


def test_a_folder_or_an_absurd_frame_count_is_named(tmp_path):
    with pytest.raises(mocap.MocapFileError, match=rf"{tmp_path.name}: is a folder"):
        mocap.read_motive_csv(tmp_path)
    with pytest.raises(mocap.MocapFileError, match=rf"{tmp_path.name}: is a folder"):
        mocap.read_tracker(tmp_path)
    path = tmp_path / "take.csv"
    path.write_text("\n".join(_edit(SAMPLE, 1, lambda s: s.replace(
        "Total Exported Frames,5", "Total Exported Frames," + "9" * 5000))) + "\n")  # fmt: skip
    with pytest.warns(UserWarning, match=r"take\.csv: 5 data rows, but the header says"):
        mocap.read_motive_csv(path)


def test_reading_a_long_take_holds_its_arrays_not_every_cell_as_a_string(tmp_path):
    n, rng = 8000, np.random.default_rng(0)
    body = mocap.RigidBody(position=rng.normal(size=(n, 3)), rotation=rng.normal(size=(n, 4)))
    markers = {f"M{k}": rng.normal(size=(n, 3)) for k in range(6)}
    take = mocap.MotiveTake(time=np.arange(n) / 120, frame=np.arange(n), frame_rate=120.0,
                            rigid_bodies={"tip": body}, markers=markers)  # fmt: skip
    path = tmp_path / "long.csv"
    mocap.write_motive_csv(path, take)
    back, peak = traced_peak(lambda: mocap.read_motive_csv(path))
    _assert_takes_match(back, take, atol=1e-6)
    size = path.stat().st_size
    assert peak < 8 * size, f"peak {peak / size:.1f}x the file's {size / 1e6:.1f} MB (was 21x)"
