"""The parts of a stack of modules (issue 14): one tube per module and the plates between.

Routing (:class:`~origami_lab.geometry.StackGeometry`): module k's tendons run from the
base through every module below k, at their own angle β and radius d, to module k's top.
The parts follow it:

* **Module k's tube** is the single module's pattern (its own tendons in the holes at its
  corners, :class:`~origami_lab.fabrication.YoshimuraPattern`), mounted turned about the
  axis by ``turn`` so that its corner 0 sits at its tendon 1 (``StackGeometry.uniform``
  turns module k by k·(2π/3)/n_modules: 60° for two modules). The tube also carries a
  **through hole** for every tendon of the modules above, in each row beside each ring,
  where the tendon's straight line at radius d crosses the folded wall at rest
  (:func:`through_holes`): for two modules that is on each long-face triangle's centre
  line, ``(d − p1)/cos β_rest`` ≈ 5.6 mm from the ring edge (:attr:`ModulePart`).
* **Plate k** joins module k's top ring to module k + 1's bottom ring: a disc
  ``plate_margin`` wider than the ring, with a hole for every tendon that reaches it --
  module k's own, which end (are tied) there, and the upper modules', which pass.
  Assumption: laser-cut 2 mm acrylic (:data:`PLATE_LASER`), rigid against the PET tube; the
  kinematics takes it as thin unless ``StackGeometry.plate_thickness`` says otherwise.

Coordinates: the strips' as :meth:`YoshimuraPattern.hole_centres` (x from the seam, y up
the tube, [m]); the plates' in the stack's frame (x, y, tendon 1 of module 1 on +y), seen
from above, [m]. Files in millimetres, as the single pattern's.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from origami_lab.fabrication._units import _EPS, MM
from origami_lab.fabrication.export import LaserSettings
from origami_lab.fabrication.pattern import YoshimuraPattern
from origami_lab.geometry import ManipulatorGeometry, StackGeometry

PLATE_LASER = LaserSettings(
    material="cast acrylic (PMMA) sheet, 2 mm", cut_speed_pct=8.0, cut_power_pct=100.0
)
"""Laser settings of a plate. Assumption: the paper has no plates; 2 mm cast acrylic on
the VLS 2.30 at 8 % speed and full power is a common setting for a clean through cut."""


@dataclass(frozen=True)
class StackPlate:
    """The rigid plate on top of module ``module`` (1-based), under module ``module + 1``.

    Attributes
    ----------
    module : int
        The module below it (1-based).
    radius : float
        Radius of the disc [m].
    holes : ndarray (n, 2)
        Hole centres [m] in the stack's frame seen from above, one per tendon of
        :attr:`tendons`.
    tendons : tuple of int
        The stack's tendon (1-based, module by module) through each hole.
    anchored : tuple of int
        The tendons that end (are tied) at this plate: module ``module``'s own.
    hole_diameter : float
        [m], the tube's (:attr:`YoshimuraPattern.hole_diameter`).
    laser : LaserSettings
    """

    module: int
    radius: float
    holes: np.ndarray
    tendons: tuple[int, ...]
    anchored: tuple[int, ...]
    hole_diameter: float
    laser: LaserSettings = PLATE_LASER

    @property
    def size(self) -> tuple[float, float]:
        """(width, height) [m] of the drawing (the disc's square)."""
        return 2 * self.radius, 2 * self.radius

    def _cuts(self) -> list:
        """Cut geometry [m] in drawing coordinates (origin at the square's lower left)."""
        c = (self.radius, self.radius)
        cuts = [("circle", c, self.radius)]
        cuts += [("circle", (c[0] + x, c[1] + y), self.hole_diameter / 2) for x, y in self.holes]
        return cuts

    def metadata(self) -> dict[str, str]:
        """Key facts written into both files."""
        return {
            "title": f"origami_lab stack plate on module {self.module}",
            "laser": self.laser.describe(),
            "material": self.laser.material,
            "cut_speed_pct": f"{self.laser.cut_speed_pct:g}",
            "cut_power_pct": f"{self.laser.cut_power_pct:g}",
            "diameter_mm": f"{2 * self.radius / MM:.2f}",
            "tendons": " ".join(map(str, self.tendons)),
            "anchored": " ".join(map(str, self.anchored)),
            "convention": "seen from above; tendon 1 of module 1 on +y; red = cut",
        }

    def svg_string(self, stroke_width: float = 0.0000254) -> str:
        """The plate as SVG text in real millimetres (one ``<g id="cut">``)."""
        w, h = self.size
        ns = "http://www.w3.org/2000/svg"
        ET.register_namespace("", ns)
        root = ET.Element(f"{{{ns}}}svg", {"width": f"{w / MM:g}mm", "height": f"{h / MM:g}mm",
                                           "viewBox": f"0 0 {w / MM:g} {h / MM:g}",
                                           "version": "1.1"})  # fmt: skip
        meta = self.metadata()
        ET.SubElement(root, f"{{{ns}}}title").text = meta["title"]
        ET.SubElement(
            root, f"{{{ns}}}desc"
        ).text = f"Laser settings: {meta['laser']}. {meta['convention']}. Units: mm."
        md = ET.SubElement(root, f"{{{ns}}}metadata")
        ET.SubElement(md, "{urn:origami-lab:laser}settings",
                      {k: v for k, v in meta.items() if k != "title"})  # fmt: skip
        g = ET.SubElement(root, f"{{{ns}}}g", {
            "id": "cut", "fill": "none", "stroke": "#ff0000",
            "stroke-width": f"{stroke_width / MM:g}",
            "data-laser-speed-pct": f"{self.laser.cut_speed_pct:g}",
            "data-laser-power-pct": f"{self.laser.cut_power_pct:g}",
        })  # fmt: skip
        for _, (x, y), r in self._cuts():
            ET.SubElement(g, f"{{{ns}}}circle",
                          {"cx": f"{x / MM:.4f}", "cy": f"{(h - y) / MM:.4f}",
                           "r": f"{r / MM:.4f}"})  # fmt: skip
        ET.indent(root)
        return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"

    def to_svg(self, path, stroke_width: float = 0.0000254) -> Path:
        """Write :meth:`svg_string` to ``path``; returns the path."""
        path = Path(path)
        path.write_text(self.svg_string(stroke_width), encoding="utf-8")
        return path

    def to_dxf(self, path) -> Path:
        """Write the plate as DXF (R2010, millimetres, layer CUT); returns the path."""
        import ezdxf
        from ezdxf import units

        path = Path(path)
        doc = ezdxf.new("R2010", setup=True)
        doc.units = units.MM
        for key, value in self.metadata().items():
            doc.header.custom_vars.append(key, value)
        layer = doc.layers.add("CUT", color=1, linetype="CONTINUOUS")
        layer.description = (
            f"{self.laser.cut_speed_pct:g}% speed {self.laser.cut_power_pct:g}% power "
            f"({self.laser.machine})"
        )
        msp = doc.modelspace()
        for _, (x, y), r in self._cuts():
            msp.add_circle((x / MM, y / MM), r / MM, dxfattribs={"layer": "CUT"})
        doc.saveas(path)
        return path


@dataclass(frozen=True)
class ModulePattern(YoshimuraPattern):
    """A module's tube with through holes for the tendons of the modules above it.

    :class:`YoshimuraPattern` (its own tendons' holes and patches) plus ``through_holes``
    cut in the strip, one circle of ``hole_diameter`` each (copied onto the glue tab when
    they fall in the seam's overlap).

    Parameters
    ----------
    through_holes : tuple of (x, y)
        Centres on the strip [m], as :meth:`YoshimuraPattern.hole_centres`.
    """

    through_holes: tuple[tuple[float, float], ...] = field(default=())

    def _through_cuts(self) -> list[tuple[float, float]]:
        period = self.n_sides * self.a2
        pts = [tuple(map(float, p)) for p in self.through_holes]
        return pts + [(x + period, y) for x, y in pts if x < self.tab_width - _EPS]

    def _operations(self) -> dict[str, list]:
        ops = super()._operations()
        sx, sy = self.layout()["strip"]
        r = self.hole_diameter / 2
        ops["cut"] += [("circle", (sx + x, sy + y), r) for x, y in self._through_cuts()]
        return ops

    def expected_counts(self) -> dict[str, dict[str, int]]:
        """:meth:`YoshimuraPattern.expected_counts` with the through holes."""
        counts = super().expected_counts()
        counts["cut"]["circle"] += len(self._through_cuts())
        return counts

    def metadata(self) -> dict[str, str]:
        meta = super().metadata()
        meta["through_holes"] = str(len(self.through_holes))
        return meta


@dataclass(frozen=True)
class ModulePart:
    """One module of the stack as it is made.

    Attributes
    ----------
    module : int
        1-based, from the base.
    pattern : ModulePattern
        Its tube, with the through holes of the tendons above.
    turn : float
        [rad] How far the tube is turned about the axis from the single module's mounting
        (corner 0 on +y): its corner 0 sits at ``π/2 + turn``, at its own tendon 1.
    through_tendons : tuple of int
        The stack's tendons (1-based) passing through it, 2·n_units holes each.
    """

    module: int
    pattern: ModulePattern
    turn: float
    through_tendons: tuple[int, ...]


@dataclass(frozen=True)
class StackFabrication:
    """Every part of a stack (:func:`stack_fabrication`)."""

    stack: StackGeometry
    modules: tuple[ModulePart, ...]
    plates: tuple[StackPlate, ...]

    def write(self, folder) -> list[Path]:
        """Write every part as SVG and DXF into ``folder`` (created); returns the files.

        ``module_K_yoshimura_….svg/.dxf`` per module, ``plate_K.svg/.dxf`` per plate.
        """
        out = Path(folder)
        out.mkdir(parents=True, exist_ok=True)
        files = []
        for part in self.modules:
            p = part.pattern
            stem = f"module_{part.module}_yoshimura_{p.n_units}units_{p.n_sides}sides"
            files += [p.to_svg(out / f"{stem}.svg"), p.to_dxf(out / f"{stem}.dxf")]
        for plate in self.plates:
            stem = f"plate_{plate.module}"
            files += [plate.to_svg(out / f"{stem}.svg"), plate.to_dxf(out / f"{stem}.dxf")]
        return files


def through_holes(pattern: YoshimuraPattern, angle: float, radius: float) -> np.ndarray:
    """Where a straight tendon at ``angle`` [rad] (from +x, corner 0 on +y) and ``radius``
    [m] crosses the folded tube's wall at rest, as points on the strip [m], shape
    (2·n_units, 2): one in each row, beside each ring.

    Each row's panels (triangles and corner trapezoids, rigid at rest) are intersected
    with the vertical line; the crossing's barycentric coordinates in its panel carry it
    onto the flat sheet, which the rest state maps isometrically.

    Raises
    ------
    ValueError
        If the line misses a row (a radius outside the wall's range), or crosses it closer
        to a fold than the hole's radius.
    """
    levels = pattern._levels()
    beta = np.full(pattern.n_units, pattern.rest_fold_angle)
    period = pattern.n_sides * pattern.a2
    point = radius * np.array([math.cos(angle), math.sin(angle)])
    hits: dict[int, tuple[float, float, float]] = {}
    for panel in pattern._panels(levels):
        row = min(level for level, _, _ in panel)
        if levels[row][0] == "R" and levels[row + 1][0] == "R":
            continue  # a ring band is vertical: the tendon runs along it, not through it
        xyz = pattern._xyz(panel, levels, beta)[:, :2]
        flat = np.array([pattern._flat_xy(key, levels) for key in panel])
        for j in range(1, len(panel) - 1):  # fan triangles (panels are convex)
            tri = [0, j, j + 1]
            w = _barycentric(xyz[tri], point)
            if w is None or row in hits:
                continue
            x, y = w @ flat[tri]
            clearance = _edge_clearance(flat, np.array([x, y]))
            x = (x - pattern.a2 / 2) % period  # from the seam
            hits[row] = (0.0 if x > period - _EPS else x, y, clearance)
    rows = [r for r in range(len(levels) - 1) if (levels[r][0], levels[r + 1][0]) != ("R", "R")]
    missing = [r for r in rows if r not in hits]
    if missing:
        raise ValueError(
            f"a tendon at {math.degrees(angle):.1f}° and radius {radius * 1e3:.2f} mm misses "
            f"the folded wall in {len(missing)} of its {len(rows)} rows: it runs outside the "
            "tube there"
        )
    worst = min(hits[r][2] for r in rows)
    if worst < pattern.hole_diameter / 2 + 0.5e-3:
        raise ValueError(
            f"a tendon at {math.degrees(angle):.1f}° crosses the wall {worst * 1e3:.2f} mm from a "
            f"fold, too close for a {pattern.hole_diameter * 1e3:g} mm hole: turn the modules "
            "(StackGeometry's tendon angles) so it crosses a panel away from its creases"
        )
    return np.array([hits[r][:2] for r in rows])


def _barycentric(tri: np.ndarray, p: np.ndarray) -> np.ndarray | None:
    """Barycentric weights of ``p`` in 2D triangle ``tri`` (3, 2), or None outside."""
    a, b, c = tri
    m = np.column_stack([b - a, c - a])
    det = np.linalg.det(m)
    if abs(det) < 1e-18:
        return None
    u, v = np.linalg.solve(m, p - a)
    w = np.array([1 - u - v, u, v])
    return w if np.all(w >= -1e-12) else None


def _edge_clearance(poly: np.ndarray, p: np.ndarray) -> float:
    """Distance [m] from ``p`` to the nearest edge of polygon ``poly`` (flat, (V, 2))."""
    d = math.inf
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        d = min(d, float(np.linalg.norm(p - (a + t * (b - a)))))
    return d


def stack_fabrication(
    stack: StackGeometry | None = None,
    pattern: YoshimuraPattern | None = None,
    *,
    plate_margin: float = 6e-3,
) -> StackFabrication:
    """The parts of ``stack``: one :class:`ModulePart` per module, one plate between each two.

    Parameters
    ----------
    stack : StackGeometry, optional
        Default two of the paper's modules (``StackGeometry.uniform(2)``).
    pattern : YoshimuraPattern, optional
        Every module's tube (default the paper's). Each module must be the pattern's:
        its ``d`` the pattern's hole radius, three tendons 120° apart.
    plate_margin : float
        How far the plates reach beyond the rings' circumradius [m] (for the glue).
        Assumption: 6 mm.

    Raises
    ------
    ValueError
        If a module's tendons are not the pattern's (radius, spacing), or a through hole
        would fall on a fold (see :func:`through_holes`).
    """
    stack = StackGeometry.uniform(2) if stack is None else stack
    pattern = YoshimuraPattern() if pattern is None else pattern
    if not plate_margin >= 0:
        raise ValueError(f"plate_margin must be >= 0 m, got {plate_margin!r}")
    d = pattern.tendon_hole_radius
    parts = []
    owner = np.asarray(stack.tendon_module)
    angles = np.asarray(stack.tendon_angles)
    for k, module in enumerate(stack.modules):
        _check_module(k, module, d)
        turn = float(module.tendon_angles[0] - np.pi / 2)
        above = np.flatnonzero(owner > k)
        holes = [
            xy
            for t in above
            for xy in through_holes(pattern, angles[t] - turn, stack.tendon_radii[t])
        ]
        mp = ModulePattern(**_fields(pattern), through_holes=tuple(map(tuple, holes)))
        parts.append(ModulePart(k + 1, mp, turn, tuple(int(t) + 1 for t in above)))
    plates = []
    radius = pattern.ring_radius + plate_margin
    for k in range(stack.n_modules - 1):
        reach = np.flatnonzero(owner >= k)
        r = np.asarray(stack.tendon_radii)[reach]
        holes = np.stack([r * np.cos(angles[reach]), r * np.sin(angles[reach])], axis=-1)
        ends = tuple(int(t) + 1 for t in np.flatnonzero(owner == k))
        tendons = tuple(int(t) + 1 for t in reach)
        plates.append(StackPlate(k + 1, radius, holes, tendons, ends, pattern.hole_diameter))
    return StackFabrication(stack, tuple(parts), tuple(plates))


def _fields(pattern: YoshimuraPattern) -> dict:
    return {f: getattr(pattern, f) for f in YoshimuraPattern.__dataclass_fields__}


def _check_module(k: int, module: ManipulatorGeometry, d: float) -> None:
    beta = np.asarray(module.tendon_angles)
    gaps = np.angle(np.exp(1j * (beta - beta[0] - 2 * np.pi * np.arange(len(beta)) / 3)))
    if len(beta) != 3 or np.max(np.abs(gaps)) > 1e-9 or abs(module.d - d) > 1e-6:
        raise ValueError(
            f"module {k + 1} must be the pattern's: three tendons 120° apart at d = "
            f"{d * 1e3:.2f} mm, got {len(beta)} at "
            f"{', '.join(f'{np.degrees(b):.1f}°' for b in beta)}, d = {module.d * 1e3:.2f} mm"
        )


__all__ = [
    "PLATE_LASER",
    "ModulePart",
    "ModulePattern",
    "StackFabrication",
    "StackPlate",
    "stack_fabrication",
    "through_holes",
]
