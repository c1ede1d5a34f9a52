"""The crease pattern: paper does not stretch, the tube closes, files are laser-ready."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import ezdxf
import numpy as np
import pytest
from conftest import traced_peak
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import fabrication as fab
from origami_lab.geometry import ManipulatorGeometry

P = fab.YoshimuraPattern()
SVG = "{http://www.w3.org/2000/svg}"
CREASES = ("ring_corner", "ring_a1", "ring_a3", "leg", "mid")


def patterns():
    """Valid patterns around the paper's cell (a2 = a1 + a3 keeps the strip straight).

    The rows must be taller than the gap between the ring and the mid-level corners
    (``r_mid − p1``, fixed by a1, a3 and the sides) for a rest state to exist, so h1 is
    drawn as 1.05–1.6 times that gap.
    """

    def build(a1, a3, n, units, slack):
        def make(h1, sheet):
            return fab.YoshimuraPattern(
                a1=a1, a3=a3, a2=a1 + a3, h1=h1, n_sides=n, n_units=units, sheet=sheet
            )

        tall = make(0.2, fab.Sheet(*fab.LARGEST_BED))  # rows this tall always fold: the gap
        return make(slack * (tall.r_mid - tall.p1), fab.Sheet(2.0, 2.0))

    return st.builds(
        build,
        a1=st.floats(0.03, 0.07),
        a3=st.floats(0.02, 0.04),
        n=st.sampled_from([3, 6]),
        units=st.integers(1, 3),
        slack=st.floats(1.05, 1.6),
    )


# ---------------------------------------------------------------- folding


def test_rest_state_is_an_isometry_of_the_flat_sheet():
    # every edge of the folded unit, creases and panel diagonals, has its flat length
    for role, lengths in P.unit_edges().items():
        np.testing.assert_allclose(lengths[:, 1], lengths[:, 0], atol=1e-12, err_msg=role)


@settings(max_examples=40, deadline=None)
@given(p=patterns(), s=st.floats(0.0, 1.0))
def test_folding_keeps_every_crease_but_the_mid_valley(p, s):
    beta = s * p.rest_fold_angle
    edges = p.unit_edges(beta)
    for role in ("ring_corner", "ring_a1", "ring_a3", "leg", "boundary"):
        np.testing.assert_allclose(edges[role][:, 1], edges[role][:, 0], atol=1e-12, err_msg=role)
    # the one crease that cannot keep its length stretches by the closed-form strain
    mid = edges["mid"]
    np.testing.assert_allclose(mid[:, 1] / mid[:, 0] - 1, p.mid_crease_strain(beta), atol=1e-12)


def test_mid_crease_strain_vanishes_only_at_rest():
    beta = np.linspace(0, P.rest_fold_angle, 50)
    strain = P.mid_crease_strain(beta)
    assert strain[-1] == pytest.approx(0, abs=1e-12)
    assert np.all(strain[:-1] > 0)
    # fully folded the mid-level vertex sits h1 beyond the long face: r = p1 + h1
    assert P.mid_crease_strain(0.0) == pytest.approx((P.p1 + P.h1) / P.r_mid - 1, rel=1e-12)


def test_ring_closes_around_the_axis():
    half1, half3 = P._half_angles
    assert 2 * P.n_sides * (half1 + half3) == pytest.approx(2 * math.pi)
    # chords of the circumcircle give back the two face widths
    assert 2 * P.ring_radius * math.sin(half1) == pytest.approx(P.a1)
    assert 2 * P.ring_radius * math.sin(half3) == pytest.approx(P.a3)


@pytest.mark.parametrize("n_sides", [3, 6])
def test_rolled_tube_closes(n_sides):
    # the strip's two ends (x = 0 and x = n a2, tab excluded) land on the same points
    p = fab.YoshimuraPattern(n_sides=n_sides, n_units=2, sheet=fab.Sheet(1.0, 1.0))
    levels = p._levels()
    for level in range(len(levels)):
        for tag in ("C-", "C+", "A"):
            if (tag == "A") != (levels[level][0] == "M"):
                continue
            first, last = (
                p._xyz([(level, tag, k)], levels, np.full(2, 0.5))[0] for k in (0, n_sides)
            )
            np.testing.assert_allclose(first, last, atol=1e-12)
    _, f = p.tube_mesh()
    # a closed tube: every interior edge is shared by exactly two triangles
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    ring_edges = 2 * 2 * n_sides  # bottom and top boundary of the tube
    assert np.sum(counts == 1) == ring_edges and set(counts) <= {1, 2}


def test_classic_yoshimura_limit():
    # a3 -> 0: an n-gon Yoshimura, row height h = sqrt(h1² - (w/2)² tan²(π/2n))
    w, h1, n = 0.05, 0.0195, 6
    p = fab.YoshimuraPattern(
        a1=w,
        a3=1e-7,
        a2=w + 1e-7,
        h1=h1,
        n_sides=n,
        hole_diameter=1e-8,
        hole_offset=1e-8,
        tab_width=1e-3,
        sheet=fab.Sheet(1, 1),
    )
    expected = math.sqrt(h1**2 - (w / 2) ** 2 * math.tan(math.pi / (2 * n)) ** 2)
    assert h1 * math.sin(p.rest_fold_angle) == pytest.approx(expected, rel=1e-5)


def test_unit_height_from_rest_to_rings_in_contact():
    beta = np.linspace(0, P.rest_fold_angle, 20)
    h = P.unit_height(beta)
    assert np.all(np.diff(h) > 0)
    assert h[0] == pytest.approx(P.h0)  # rings in contact
    v, _ = P.unit_mesh()  # the mesh agrees: unit pitch + one ring on top
    assert np.ptp(v[:, 2]) == pytest.approx(P.unit_height() + P.h0)
    v0, _ = P.unit_mesh(0.0)
    assert np.ptp(v0[:, 2]) == pytest.approx(2 * P.h0)
    assert P.stroke == pytest.approx(P.n_units * (P.unit_height() - P.h0))
    assert P.rest_height == pytest.approx(np.ptp(P.tube_mesh()[0][:, 2]))
    assert 0 < P.contraction_ratio < 1


def test_tube_height_per_unit_fold():
    beta = np.linspace(0.1, P.rest_fold_angle, P.n_units)
    assert P.tube_height(beta) == pytest.approx(np.ptp(P.tube_mesh(beta)[0][:, 2]))


def test_mesh_shapes_and_orientation():
    v, f = P.unit_mesh()
    assert v.ndim == 2 and v.shape[1] == 3 and f.shape[1] == 3 and f.dtype.kind == "i"
    assert f.min() == 0 and f.max() == len(v) - 1
    # counter-clockwise seen from outside: normals point away from the axis
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    centroid = (a + b + c) / 3
    assert np.all(np.einsum("ij,ij->i", normal[:, :2], centroid[:, :2]) > 0)


def test_fold_kinds_follow_the_geometry():
    # rings are convex prisms; corners fold in above the ring, long faces fold out;
    # the mid-level is the Yoshimura valley and the legs its mountains
    assert P.fold_kinds() == {
        "ring_corner": "mountain",
        "ring_a3": "mountain",
        "ring_a1": "valley",
        "leg": "mountain",
        "mid": "valley",
    }


def test_maekawa_at_interior_vertices():
    # mountains - valleys = ±2 at every interior vertex of the strip
    segs = [
        s
        for s in P.creases()
        if s.p0[0] < P.n_sides * P.a2 - 1e-9 or s.p1[0] < P.n_sides * P.a2 - 1e-9
    ]
    tally: dict = {}
    for s in segs:
        for pt in (s.p0, s.p1):
            key = (round(pt[0] * 1e7), round(pt[1] * 1e7))
            tally.setdefault(key, []).append(s.kind)
    _, h = P.strip_size
    interior = [
        k
        for k, kinds in tally.items()
        if 1e-4 < k[0] / 1e7 < P.n_sides * P.a2 - 1e-4
        and 1e-4 < k[1] / 1e7 < h - 1e-4
        and len(kinds) >= 4
    ]
    assert interior
    for k in interior:
        kinds = tally[k]
        assert abs(kinds.count("mountain") - kinds.count("valley")) == 2, k


# ---------------------------------------------------------------- tendon holes


def test_geometry_default_d_is_the_pattern_hole_radius():
    g = ManipulatorGeometry()
    assert g.d == pytest.approx(P.tendon_hole_radius, abs=1e-5)
    assert g.rest_length == pytest.approx(P.rest_height, abs=1e-5)
    assert g.n_links == P.n_units
    from_p = ManipulatorGeometry.from_pattern(P)
    assert from_p.d == P.tendon_hole_radius and from_p.rest_length == P.rest_height


def test_hole_positions_match_the_kinematics():
    g = ManipulatorGeometry.from_pattern(P)
    np.testing.assert_allclose(P.tendon_hole_positions, g.tendon_holes, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(P.tendon_hole_positions, axis=1), g.d)


@pytest.mark.parametrize("n_sides", [3, 6])
def test_holes_sit_on_the_folded_corner_trapezoids(n_sides):
    # a hole centre, taken on the sheet and carried onto the folded surface, is at d
    p = fab.YoshimuraPattern(n_sides=n_sides, n_units=1, sheet=fab.Sheet(1, 1))
    levels = p._unit_levels()
    v = p._xyz(
        [(1, "C-", 0), (1, "C+", 0), (2, "A", -1), (2, "A", 0)],
        levels,
        np.full(1, p.rest_fold_angle),
    )
    bottom, top = (v[0] + v[1]) / 2, (v[2] + v[3]) / 2  # trapezoid centre line
    hole = bottom + p.hole_offset * (top - bottom) / np.linalg.norm(top - bottom)
    assert np.hypot(*hole[:2]) == pytest.approx(p.tendon_hole_radius, rel=1e-12)
    assert math.atan2(hole[1], hole[0]) == pytest.approx(math.pi / 2)  # tendon 1 on +y
    assert len(p.hole_centres()) == p.n_holes == 6


# ---------------------------------------------------------------- files


def test_svg_is_millimetres_with_three_operations(tmp_path):
    path = P.to_svg(tmp_path / "p.svg")
    root = ET.parse(path).getroot()
    w, h = P.sheet.width * 1e3, P.sheet.height * 1e3
    assert root.get("width") == f"{w:g}mm" and root.get("height") == f"{h:g}mm"
    assert [float(x) for x in root.get("viewBox").split()] == pytest.approx([0, 0, w, h])
    groups = {g.get("id"): g for g in root.iter(f"{SVG}g")}
    assert set(groups) == {"cut", "mountain", "valley"}
    assert groups["cut"].get("stroke") == "#ff0000"
    assert groups["mountain"].get("stroke") == "#000000"
    assert groups["mountain"].get("stroke-dasharray") is None
    assert groups["valley"].get("stroke") == "#000000" and groups["valley"].get("stroke-dasharray")
    expected = P.expected_counts()
    for op, g in groups.items():
        for tag, count in expected[op].items():
            assert len(g.findall(f"{SVG}{tag}")) == count, (op, tag)
    assert (
        groups["cut"].get("data-laser-speed-pct"),
        groups["cut"].get("data-laser-power-pct"),
    ) == ("22", "9")
    assert (
        groups["valley"].get("data-laser-speed-pct"),
        groups["valley"].get("data-laser-power-pct"),
    ) == ("80", "9")
    text = path.read_text()
    assert "VLS 2.30" in text and "80% speed 9% power" in text and "22% speed" in text


def test_svg_geometry_stays_on_the_sheet(tmp_path):
    root = ET.parse(P.to_svg(tmp_path / "p.svg")).getroot()
    w, h = P.sheet.width * 1e3, P.sheet.height * 1e3
    xs, ys = [], []
    for el in root.iter(f"{SVG}line"):
        xs += [float(el.get("x1")), float(el.get("x2"))]
        ys += [float(el.get("y1")), float(el.get("y2"))]
    for el in root.iter(f"{SVG}polygon"):
        pts = np.array([p.split(",") for p in el.get("points").split()], dtype=float)
        xs += list(pts[:, 0])
        ys += list(pts[:, 1])
    assert 0 < min(xs) and max(xs) < w and 0 < min(ys) and max(ys) < h


def test_crease_lengths_on_the_sheet_add_up():
    # each family's total length on the strip follows from the cell (tab pieces aside)
    n, u = P.n_sides, P.n_units
    period = n * P.a2
    total: dict = {}
    for s in P.creases():
        if min(s.p0[0], s.p1[0]) >= period - 1e-9:
            continue  # the tab's copies
        total[s.role] = total.get(s.role, 0.0) + s.length
    leg = math.hypot(P.a1 / 2, P.h1)
    assert total["ring_corner"] == pytest.approx(2 * n * (u + 1) * P.h0)
    assert total["ring_a1"] == pytest.approx(2 * u * n * P.a1)
    assert total["ring_a3"] == pytest.approx(2 * u * n * P.a3)
    assert total["leg"] == pytest.approx(2 * u * 2 * n * leg)
    assert total["mid"] == pytest.approx(u * n * P.a2)


def test_dxf_reads_back_with_layers_and_counts(tmp_path):
    path = P.to_dxf(tmp_path / "p.dxf")
    doc = ezdxf.readfile(path)
    assert {"CUT", "MOUNTAIN", "VALLEY"} <= {layer.dxf.name for layer in doc.layers}
    assert doc.units == ezdxf.units.MM
    assert doc.layers.get("VALLEY").dxf.linetype == "DASHED"
    msp = doc.modelspace()
    expected = P.expected_counts()
    dxf_type = {"line": "LINE", "polygon": "LWPOLYLINE", "circle": "CIRCLE"}
    for op in ("cut", "mountain", "valley"):
        for tag, count in expected[op].items():
            found = msp.query(f'{dxf_type[tag]}[layer=="{op.upper()}"]')
            assert len(found) == count, (op, tag)
    assert len(msp) == sum(sum(c.values()) for c in expected.values())
    custom = dict(doc.header.custom_vars)
    assert custom["fold_speed_pct"] == "80" and custom["cut_speed_pct"] == "22"
    assert "VLS 2.30" in custom["laser"]
    # holes come back at the hole diameter, in mm
    radii = {round(c.dxf.radius, 6) for c in msp.query("CIRCLE")}
    assert radii == {round(P.hole_diameter / 2 * 1e3, 6)}


@pytest.mark.parametrize("units", [1, 4])
def test_counts_scale_with_units(units, tmp_path):
    p = fab.YoshimuraPattern(n_units=units)
    doc = ezdxf.readfile(p.to_dxf(tmp_path / "p.dxf"))
    assert len(doc.modelspace().query("CIRCLE")) == 2 * 3 * 2 * units


# ---------------------------------------------------------------- bad parameters


@pytest.mark.parametrize(
    "field", ["a1", "a2", "a3", "h0", "h1", "hole_diameter", "tab_width", "patch_height"]
)
@pytest.mark.parametrize("value", [0.0, -0.01, float("nan")])
def test_non_positive_lengths_are_refused(field, value):
    with pytest.raises(ValueError, match=f"{field} must be a positive length"):
        fab.YoshimuraPattern(**{field: value})


def test_a2_must_be_a1_plus_a3():
    with pytest.raises(ValueError, match="a2 must equal a1 \\+ a3 = 78 mm"):
        fab.YoshimuraPattern(a2=0.080)


def test_rows_too_short_to_fold_are_refused():
    with pytest.raises(ValueError, match="no folded rest state"):
        fab.YoshimuraPattern(h1=0.010)


@pytest.mark.parametrize("n_sides", [2, 4, 5])
def test_sides_must_put_tendons_120_degrees_apart(n_sides):
    with pytest.raises(ValueError, match="n_sides must be a multiple of 3"):
        fab.YoshimuraPattern(n_sides=n_sides)


@pytest.mark.parametrize("field", ["n_units", "n_sides"])
@pytest.mark.parametrize("value", [0, -1, 2.5, None, float("nan"), float("inf"), True])
def test_counts_must_be_whole_numbers(field, value):
    with pytest.raises(ValueError, match=f"{field} must be a whole number >= 1"):
        fab.YoshimuraPattern(**{field: value})


def test_whole_floats_numpy_lengths_and_sheet_names_are_taken(tmp_path):
    p = fab.YoshimuraPattern(n_units=2.0, n_sides=3.0, a1=np.float32(0.05), sheet="A3")
    assert (p.n_units, p.n_sides, p.sheet.name) == (2, 3, "A3")
    assert isinstance(p.n_units, int) and p.a1 == pytest.approx(0.05)
    p.to_svg(tmp_path / "p.svg")  # the counts work as range() bounds
    p.to_dxf(tmp_path / "p.dxf")


def test_lengths_in_millimetres_are_caught():
    with pytest.raises(ValueError, match=r"a1 = 50 m is over a metre: lengths are in metres"):
        fab.YoshimuraPattern(a1=50, a2=78, a3=28)
    with pytest.raises(ValueError, match="sheet must be one of"):
        fab.YoshimuraPattern(sheet="B0 please")


@pytest.mark.parametrize("beta", [-0.1, 1.2, np.nan])
def test_fold_angle_outside_its_range_is_refused(beta):
    with pytest.raises(ValueError, match="fold_angle must be in"):
        P.unit_height(beta)
    with pytest.raises(ValueError, match="fold_angle must be in"):
        P.unit_mesh(beta)


def test_pattern_too_big_for_its_sheet():
    with pytest.raises(ValueError, match=r"does not fit.*A4 \(297 × 210 mm\)"):
        fab.YoshimuraPattern(sheet=fab.SHEETS["a4"])
    with pytest.raises(ValueError, match="does not fit"):
        fab.YoshimuraPattern(n_units=7)


def test_patches_that_do_not_fit_are_reported():
    # the strip fits a sheet just wider than itself, its 30 patches do not
    w, h = P.strip_size
    sheet = fab.Sheet(w + 2 * P.margin + 0.001, h + 2 * P.margin + 0.001)
    with pytest.raises(ValueError, match="reinforcement patches"):
        fab.YoshimuraPattern(sheet=sheet)


def test_tab_must_stay_on_the_long_face():
    with pytest.raises(ValueError, match="tab_width"):
        fab.YoshimuraPattern(tab_width=0.026)


@pytest.mark.parametrize(
    ("text", "size"),
    [("A4", (0.297, 0.210)), ("vls230", (0.4064, 0.3048)), ("300x200", (0.3, 0.2))],
)
def test_parse_sheet(text, size):
    sheet = fab.parse_sheet(text)
    assert (sheet.width, sheet.height) == pytest.approx(size)


def test_parse_sheet_refuses_nonsense():
    with pytest.raises(ValueError, match="sheet must be one of"):
        fab.parse_sheet("huge")
    with pytest.raises(ValueError, match="sheet size must be positive"):
        fab.parse_sheet("0x100")


def test_laser_settings_are_the_papers():
    laser = fab.LaserSettings()
    assert laser.for_operation("cut") == (22, 9)
    assert laser.for_operation("mountain") == laser.for_operation("valley") == (80, 9)
    with pytest.raises(ValueError, match="operation"):
        laser.for_operation("engrave")


def test_committed_laser_file_is_what_the_code_generates(tmp_path):
    committed = Path(__file__).parent.parent / "hardware/laser/yoshimura_5units_3sides.svg"
    fresh = tmp_path / "fresh.svg"
    fab.YoshimuraPattern().to_svg(fresh)
    assert committed.read_text() == fresh.read_text(), (
        "hardware/laser/ is stale: regenerate it with "
        "origami-lab pattern --out hardware/laser (then keep only the SVG)"
    )


@pytest.mark.parametrize("text", ["1e6x1e6", "3300x1000", "2300x2300", "infx100", "nanx100"])
def test_sheets_no_laser_bed_has_are_refused(text):
    with pytest.raises(ValueError, match=r"largest laser bed.*3210 × 2210 mm"):
        fab.parse_sheet(text)


def test_the_largest_bed_is_taken_either_way_round():
    assert fab.parse_sheet("3210x2210").width == pytest.approx(3.21)
    assert fab.parse_sheet("2210x3210").height == pytest.approx(3.21)


def test_placing_patches_costs_what_the_pattern_needs_not_the_sheet():
    # Small patches, no margins, the largest bed: about 7e5 free patch places on the sheet,
    # of which the pattern needs 30. Placing them must not list every place.
    small = {"a3": 0.003, "a2": 0.053, "patch_height": 0.003, "hole_offset": 0.0002}
    sheet = fab.Sheet(3.2, 2.2)
    p, peak = traced_peak(
        lambda: fab.YoshimuraPattern(**small, hole_diameter=1e-4, margin=0.0, sheet=sheet)
    )
    assert len(p.layout()["patches"]) == p.n_holes == 30
    assert peak < 5e6, f"{peak / 1e6:.0f} MB to place {p.n_holes} patches"
