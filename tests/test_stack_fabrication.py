"""The parts of a stack (issue 14): a tube per module with through holes for the tendons
above it, and the plates between modules, as SVG and DXF."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest

from origami_lab.cli import main
from origami_lab.fabrication import YoshimuraPattern, stack_fabrication
from origami_lab.fabrication.stack import ModulePattern, through_holes
from origami_lab.geometry import ManipulatorGeometry, StackGeometry, even_tendon_angles

P = YoshimuraPattern()
D = P.tendon_hole_radius


def _folded(pattern: YoshimuraPattern, xy) -> np.ndarray:
    """The 3D point at rest of strip point ``xy`` (x from the seam): the panel holding it
    on the flat sheet, and the same barycentric weights in its folded corners."""
    levels = pattern._levels()
    beta = np.full(pattern.n_units, pattern.rest_fold_angle)
    period = pattern.n_sides * pattern.a2
    p = np.asarray(xy, dtype=float)
    for panel in pattern._panels(levels):
        flat = np.array([pattern._flat_xy(key, levels) for key in panel])
        flat[:, 0] = flat[:, 0] - pattern.a2 / 2
        xyz = pattern._xyz(panel, levels, beta)
        for shift in (0.0, period, -period):
            for j in range(1, len(panel) - 1):
                a, b, c = flat[[0, j, j + 1]] + [shift, 0.0]
                u, v = np.linalg.solve(np.column_stack([b - a, c - a]), p - a)
                if min(u, v, 1 - u - v) >= -1e-9:
                    return (1 - u - v) * xyz[0] + u * xyz[j] + v * xyz[j + 1]
    raise AssertionError(f"{xy} is on no panel")


def test_two_modules_pass_through_each_triangles_centre_line_at_the_closed_form_height():
    parts = stack_fabrication(StackGeometry.uniform(2))
    lower, upper = parts.modules
    assert lower.through_tendons == (4, 5, 6) and upper.through_tendons == ()
    assert math.degrees(upper.turn) == pytest.approx(60.0) and lower.turn == 0.0
    holes = np.array(lower.pattern.through_holes).reshape(3, 2 * P.n_units, 2)
    # module 2's tendons at 150°, 270°, 30° are module 1's long-face centres: x = 0, a2, 2 a2
    want_x = np.broadcast_to([[0.0], [P.a2], [2 * P.a2]], holes.shape[:2])
    np.testing.assert_allclose(holes[:, :, 0], want_x, atol=1e-12)
    r = StackGeometry.uniform(2).tendon_radii[3]  # module 2's d (the pattern's, to 0.1 µm)
    s = (r - P.p1) / math.cos(P.rest_fold_angle)  # along the triangle's centre line
    assert s * 1e3 == pytest.approx(5.58, abs=0.01)
    # one above each ring's top edge and one below each ring's bottom edge (between rings)
    rings = [y for kind, y in P._levels() if kind == "R"]  # bottom, top edge of each ring
    want = sorted([y + s for y in rings[1:-1:2]] + [y - s for y in rings[2::2]])
    np.testing.assert_allclose(np.sort(holes[0, :, 1]), want, atol=1e-12)
    # the upper module's own holes are the single module's, turned to its tendons
    own = upper.pattern.tendon_hole_positions
    turned = np.angle((own[:, 0] + 1j * own[:, 1]) * np.exp(1j * upper.turn))
    np.testing.assert_allclose(np.exp(1j * turned), np.exp(1j * np.array(
        StackGeometry.uniform(2).tendon_angles[3:])), atol=1e-12)  # fmt: skip


@pytest.mark.parametrize("n_modules", [2, 3])
def test_through_holes_fold_onto_the_tendons_straight_lines(n_modules):
    stack = StackGeometry.uniform(n_modules)
    parts = stack_fabrication(stack)
    for part in parts.modules:
        holes = np.array(part.pattern.through_holes).reshape(-1, 2 * P.n_units, 2)
        assert len(holes) == len(part.through_tendons)
        for t, row in zip(part.through_tendons, holes, strict=True):
            beta = stack.tendon_angles[t - 1] - part.turn  # in this tube's own frame
            pts = np.array([_folded(P, xy) for xy in row])
            r = stack.tendon_radii[t - 1]
            np.testing.assert_allclose(np.hypot(pts[:, 0], pts[:, 1]), r, atol=1e-9)
            np.testing.assert_allclose(
                np.exp(1j * np.arctan2(pts[:, 1], pts[:, 0])), np.exp(1j * beta), atol=1e-9
            )
            assert np.all(np.diff(pts[:, 2]) > 0)  # one per row, up the tube


def test_plates_have_a_hole_for_every_tendon_that_reaches_them():
    stack = StackGeometry.uniform(3)
    parts = stack_fabrication(stack)
    assert [p.module for p in parts.plates] == [1, 2]
    first, second = parts.plates
    assert first.tendons == tuple(range(1, 10)) and first.anchored == (1, 2, 3)
    assert second.tendons == tuple(range(4, 10)) and second.anchored == (4, 5, 6)
    beta = np.asarray(stack.tendon_angles)[3:]
    r = np.asarray(stack.tendon_radii)[3:, None]
    np.testing.assert_allclose(second.holes, r * np.stack([np.cos(beta), np.sin(beta)], -1),
                               atol=1e-15)  # fmt: skip
    assert first.radius == pytest.approx(P.ring_radius + 6e-3)
    gaps = np.abs(np.diff(np.sort(np.arctan2(first.holes[:, 1], first.holes[:, 0]))))
    assert np.min(gaps) * D > 3 * first.hole_diameter  # the holes stay apart


def test_the_parts_are_written_as_svg_and_dxf_with_every_hole(tmp_path):
    parts = stack_fabrication(StackGeometry.uniform(2))
    files = parts.write(tmp_path)
    assert sorted(f.name for f in files) == [
        "module_1_yoshimura_5units_3sides.dxf", "module_1_yoshimura_5units_3sides.svg",
        "module_2_yoshimura_5units_3sides.dxf", "module_2_yoshimura_5units_3sides.svg",
        "plate_1.dxf", "plate_1.svg",
    ]  # fmt: skip
    for part in parts.modules:
        pat = part.pattern
        dxf = ezdxf.readfile(tmp_path / f"module_{part.module}_yoshimura_5units_3sides.dxf")
        circles = dxf.modelspace().query('CIRCLE[layer=="CUT"]')
        assert len(circles) == pat.expected_counts()["cut"]["circle"]
        # own holes and patches (2 per hole), the through holes, their copies on the tab
        tab = sum(x < pat.tab_width for x, _ in pat.through_holes)
        assert len(circles) == 2 * P.n_holes + len(pat.through_holes) + tab
    plate = ezdxf.readfile(tmp_path / "plate_1.dxf").modelspace().query("CIRCLE")
    radii = sorted(round(c.dxf.radius, 4) for c in plate)
    assert radii == [0.75] * 6 + [round(parts.plates[0].radius * 1e3, 4)]
    svg = ET.parse(tmp_path / "plate_1.svg").getroot()
    assert svg.get("width") == f"{2 * parts.plates[0].radius * 1e3:g}mm"
    assert len(svg.findall(".//{http://www.w3.org/2000/svg}circle")) == 7
    assert "acrylic" in svg.find("{http://www.w3.org/2000/svg}desc").text


def test_a_one_module_stack_is_the_single_pattern():
    parts = stack_fabrication(StackGeometry())
    (only,) = parts.modules
    assert parts.plates == () and only.pattern.through_holes == () and only.turn == 0.0
    assert only.pattern._operations().keys() == P._operations().keys()
    for op, items in P._operations().items():
        assert len(only.pattern._operations()[op]) == len(items)
    assert isinstance(only.pattern, ModulePattern)


def test_stack_fabrication_says_what_it_cannot_make():
    four = ManipulatorGeometry(tendon_angles=even_tendon_angles(4))
    with pytest.raises(ValueError, match="module 1 must be the pattern's: three tendons 120°"):
        stack_fabrication(StackGeometry((four,)))
    too_close = r"124.0° crosses the wall 0.83 mm from a fold, too close for a 1.5 mm hole"
    with pytest.raises(ValueError, match=too_close):
        through_holes(P, math.radians(90 + 34), D)
    with pytest.raises(ValueError, match="misses the folded wall in 10 of its 10 rows"):
        through_holes(P, math.radians(90), 0.05)
    with pytest.raises(ValueError, match="plate_margin must be >= 0"):
        stack_fabrication(plate_margin=-1e-3)


def test_cli_pattern_writes_a_stacks_parts(tmp_path, capsys):
    assert main(["pattern", "--out", str(tmp_path), "--modules", "2", "--units", "3"]) == 0
    out = capsys.readouterr().out
    assert "module 1: turned 0°, 18 tendon holes, 18 through holes for tendons 4, 5, 6" in out
    assert "plate 1: Ø 91.0 mm, holes for tendons 1, 2, 3, 4, 5, 6 (tendons 1, 2, 3 tied" in out
    assert (tmp_path / "module_2_yoshimura_3units_3sides.dxf").exists()
    assert (tmp_path / "plate_1.svg").exists()
    with pytest.raises(SystemExit):
        main(["pattern", "--out", str(tmp_path / "x"), "--modules", "4"])
    assert "--modules: must be >= 1 and <= 3, got 4" in capsys.readouterr().err
