"""The laser files: SVG and DXF writers, their metadata, and the laser settings."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from origami_lab.fabrication._units import MM

if TYPE_CHECKING:
    from origami_lab.fabrication.pattern import YoshimuraPattern


@dataclass(frozen=True)
class LaserSettings:
    """Laser settings of Sec. II-A (VLS/ULS 2.30 on 0.1 mm PET), written into every file.

    Speeds and powers are the driver's percentages (hence the ``_pct`` names).
    """

    machine: str = "Universal Laser Systems VLS 2.30"
    material: str = "PET sheet, 0.1 mm"
    fold_speed_pct: float = 80.0
    fold_power_pct: float = 9.0
    cut_speed_pct: float = 22.0
    cut_power_pct: float = 9.0

    def describe(self) -> str:
        """One line for file metadata and the docs."""
        return (
            f"{self.machine} on {self.material}: folds (mountain and valley) "
            f"{self.fold_speed_pct:g}% speed {self.fold_power_pct:g}% power; "
            f"cuts {self.cut_speed_pct:g}% speed {self.cut_power_pct:g}% power"
        )

    def for_operation(self, op: str) -> tuple[float, float]:
        """(speed_pct, power_pct) for ``"cut"``, ``"mountain"`` or ``"valley"``."""
        if op == "cut":
            return self.cut_speed_pct, self.cut_power_pct
        if op in ("mountain", "valley"):
            return self.fold_speed_pct, self.fold_power_pct
        raise ValueError(f"operation must be 'cut', 'mountain' or 'valley', got {op!r}")


def expected_counts(pat: YoshimuraPattern) -> dict[str, dict[str, int]]:
    """Implements :meth:`YoshimuraPattern.expected_counts` (documented there)."""
    n, u = pat.n_sides, pat.n_units
    ring_edges, rows = 2 * u, 2 * u
    per_role = {
        "ring_corner": 2 * n * (u + 1),
        "ring_a3": n * ring_edges,
        "ring_a1": (n + 1) * ring_edges + ring_edges,
        "leg": 2 * n * rows + rows,
        "mid": n * u + u,
    }
    kinds = pat.fold_kinds()
    counts = {op: {"line": 0, "polygon": 0, "circle": 0} for op in ("cut", "mountain", "valley")}
    for role, count in per_role.items():
        counts[kinds[role]]["line"] += count
    counts["cut"]["polygon"] = 1 + pat.n_holes  # outline + one patch per hole
    counts["cut"]["circle"] = 2 * pat.n_holes  # holes in the strip and the patches
    return counts


def metadata(pat: YoshimuraPattern) -> dict[str, str]:
    """Implements :meth:`YoshimuraPattern.metadata` (documented there)."""
    w, h = pat.strip_size
    return {
        "title": f"origami_lab Yoshimura tube, {pat.n_units} units, {pat.n_sides} corners",
        "laser": pat.laser.describe(),
        "laser_machine": pat.laser.machine,
        "material": pat.laser.material,
        "fold_speed_pct": f"{pat.laser.fold_speed_pct:g}",
        "fold_power_pct": f"{pat.laser.fold_power_pct:g}",
        "cut_speed_pct": f"{pat.laser.cut_speed_pct:g}",
        "cut_power_pct": f"{pat.laser.cut_power_pct:g}",
        "unit_cell_mm": (
            f"a1={pat.a1 / MM:g} a2={pat.a2 / MM:g} a3={pat.a3 / MM:g} "
            f"h0={pat.h0 / MM:g} h1={pat.h1 / MM:g}"
        ),
        "strip_mm": f"{w / MM:.2f} x {h / MM:.2f}",
        "sheet": str(pat.sheet),
        "convention": "red = cut, black dashed = valley, black solid = mountain "
        "(seen from the outside of the tube)",
        "tendon_hole_radius_mm": f"{pat.tendon_hole_radius / MM:.3f}",
    }


def to_svg(pat: YoshimuraPattern, path, stroke_width: float = 0.0000254) -> Path:
    """Implements :meth:`YoshimuraPattern.to_svg` (documented there)."""
    path = Path(path)
    path.write_text(pat.svg_string(stroke_width), encoding="utf-8")
    return path


def svg_string(pat: YoshimuraPattern, stroke_width: float = 0.0000254) -> str:
    """Implements :meth:`YoshimuraPattern.svg_string` (documented there)."""
    sw, sh = pat.sheet.width / MM, pat.sheet.height / MM
    ns = "http://www.w3.org/2000/svg"
    ET.register_namespace("", ns)
    root = ET.Element(
        f"{{{ns}}}svg",
        {
            "width": f"{sw:g}mm",
            "height": f"{sh:g}mm",
            "viewBox": f"0 0 {sw:g} {sh:g}",
            "version": "1.1",
        },
    )
    meta = pat.metadata()
    ET.SubElement(root, f"{{{ns}}}title").text = meta["title"]
    ET.SubElement(
        root, f"{{{ns}}}desc"
    ).text = f"Laser settings: {meta['laser']}. {meta['convention']}. Units: mm."
    md = ET.SubElement(root, f"{{{ns}}}metadata")
    ET.SubElement(
        md, "{urn:origami-lab:laser}settings", {k: v for k, v in meta.items() if k != "title"}
    )
    styles = {
        "cut": {"stroke": "#ff0000"},
        "mountain": {"stroke": "#000000"},
        "valley": {"stroke": "#000000", "stroke-dasharray": "1.5 1"},
    }
    width = f"{stroke_width / MM:g}"
    for op, items in pat._operations().items():
        speed, power = pat.laser.for_operation(op)
        g = ET.SubElement(
            root,
            f"{{{ns}}}g",
            {
                "id": op,
                "fill": "none",
                "stroke-width": width,
                "data-laser-speed-pct": f"{speed:g}",
                "data-laser-power-pct": f"{power:g}",
                **styles[op],
            },
        )
        for item in items:
            if item[0] == "line":
                (x0, y0), (x1, y1) = item[1], item[2]
                ET.SubElement(
                    g,
                    f"{{{ns}}}line",
                    {
                        "x1": _mm(x0),
                        "y1": _mm(pat.sheet.height - y0),
                        "x2": _mm(x1),
                        "y2": _mm(pat.sheet.height - y1),
                    },
                )
            elif item[0] == "polygon":
                pts = " ".join(f"{_mm(x)},{_mm(pat.sheet.height - y)}" for x, y in item[1])
                ET.SubElement(g, f"{{{ns}}}polygon", {"points": pts})
            else:
                (x, y), r = item[1], item[2]
                ET.SubElement(
                    g,
                    f"{{{ns}}}circle",
                    {"cx": _mm(x), "cy": _mm(pat.sheet.height - y), "r": _mm(r)},
                )
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"


def to_dxf(pat: YoshimuraPattern, path) -> Path:
    """Implements :meth:`YoshimuraPattern.to_dxf` (documented there)."""
    import ezdxf
    from ezdxf import units

    path = Path(path)
    doc = ezdxf.new("R2010", setup=True)
    doc.units = units.MM
    for key, value in pat.metadata().items():
        doc.header.custom_vars.append(key, value)
    layer_style = {
        "CUT": (1, "CONTINUOUS"),
        "MOUNTAIN": (7, "CONTINUOUS"),
        "VALLEY": (7, "DASHED"),
    }
    for name, (color, linetype) in layer_style.items():
        layer = doc.layers.add(name, color=color, linetype=linetype)
        speed, power = pat.laser.for_operation(name.lower())
        layer.description = f"{speed:g}% speed {power:g}% power ({pat.laser.machine})"
    msp = doc.modelspace()
    for op, items in pat._operations().items():
        attrs = {"layer": op.upper()}
        for item in items:
            if item[0] == "line":
                msp.add_line(_pt(item[1]), _pt(item[2]), dxfattribs=attrs)
            elif item[0] == "polygon":
                msp.add_lwpolyline([_pt(p) for p in item[1]], close=True, dxfattribs=attrs)
            else:
                msp.add_circle(_pt(item[1]), item[2] / MM, dxfattribs=attrs)
    doc.saveas(path)
    return path


def _mm(value: float) -> str:
    return f"{value / MM:.4f}"


def _pt(p) -> tuple[float, float]:
    return (p[0] / MM, p[1] / MM)
