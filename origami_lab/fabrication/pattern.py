"""The :class:`YoshimuraPattern` dataclass: parameters, derived geometry, topology, creases.

The folded mesh, the nesting on the sheet, the laser files and the plot live in
:mod:`.mesh`, :mod:`.nesting`, :mod:`.export` and :mod:`.plot`; the methods here delegate.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from origami_lab.fabrication import export, mesh, nesting
from origami_lab.fabrication import plot as plotting
from origami_lab.fabrication._units import _EPS, MM
from origami_lab.fabrication.export import LaserSettings
from origami_lab.fabrication.nesting import SHEETS, Sheet, parse_sheet


@dataclass(frozen=True)
class Segment:
    """One straight line of the flat pattern, in pattern coordinates [m] (x along the
    circumference from the seam, y along the tube axis).

    ``role`` says which crease family it belongs to: ``ring_corner`` (vertical creases of
    the rings), ``ring_a1``/``ring_a3`` (ring edges under the triangles / the corners),
    ``leg`` (the triangles' slanted sides), ``mid`` (the mid-level valley).
    """

    p0: tuple[float, float]
    p1: tuple[float, float]
    kind: str  # "mountain" or "valley"
    role: str

    @property
    def length(self) -> float:
        return math.dist(self.p0, self.p1)


# Vertex keys of the folded surface: (level, tag, k), tag "C-"/"C+" (ends of corner k's
# facet on a ring level) or "A" (mid-level vertex above long face k); k may run past n on
# the flat sheet (unwrapped), it is taken modulo n on the tube.
_Key = tuple[int, str, int]


@dataclass(frozen=True)
class YoshimuraPattern:
    """The manipulator's truncated-Yoshimura tube, flat and folded (see the package notes).

    Parameters
    ----------
    a1 : float
        Base of the triangles = width of the ring's long faces [m]. Sec. II-A: 50 mm.
    a2 : float
        Side of the mid-level polygon = circumferential period (``a1 + a3``) [m].
        Sec. II-A: 78 mm.
    a3 : float
        Width of the flat corner facet (ring corner, trapezoid bottom) [m]. Sec. II-A: 28 mm.
    h0 : float
        Height of a flat prismatic ring [m]. Sec. II-A: 3.5 mm.
    h1 : float
        Height of one row of triangles on the flat sheet (two rows per unit) [m].
        Sec. II-A: 19.5 mm.
    n_units : int
        Axial units. Assumption: 5, one per kinematic link (``ManipulatorGeometry.n_links``).
    n_sides : int
        Corners of the cross-section, a multiple of 3 so the three tendons sit 120° apart.
        Assumption: 3 (one tendon per corner; the paper's tube has three tendons at corners).
    hole_diameter : float
        Tendon hole diameter [m]. Assumption: 1.5 mm for the 0.5 mm thread.
    hole_offset : float
        Distance on the sheet from the ring edge to the hole centre, on the corner
        trapezoid's centre line [m]. Assumption: 3 mm (off the fold, under the patch).
    patch_height : float
        Height of the triangular reinforcement patch (base ``a3``, glued on the corner
        over the hole) [m]. Assumption: 10 mm.
    tab_width : float
        Width of the glue tab on the seam (under the 3M 200MP tape) [m]. Assumption: 10 mm.
    sheet : Sheet
        The sheet the pattern is cut from. Assumption: the VLS 2.30 bed, 406 × 305 mm.
    margin : float
        Clear border on the sheet and gap between parts [m]. Assumption: 5 mm.
    laser : LaserSettings
        Sec. II-A's settings, written into the files.
    """

    a1: float = 0.050
    a2: float = 0.078
    a3: float = 0.028
    h0: float = 0.0035
    h1: float = 0.0195
    n_units: int = 5
    n_sides: int = 3
    hole_diameter: float = 0.0015
    hole_offset: float = 0.003
    patch_height: float = 0.010
    tab_width: float = 0.010
    sheet: Sheet = field(default_factory=lambda: SHEETS["vls230"])
    margin: float = 0.005
    laser: LaserSettings = field(default_factory=LaserSettings)

    # ------------------------------------------------------------------ validation
    def __post_init__(self) -> None:
        for name in (
            "a1",
            "a2",
            "a3",
            "h0",
            "h1",
            "hole_diameter",
            "hole_offset",
            "patch_height",
            "tab_width",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"{name} must be a length in m, got {value!r}")
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a positive length in m, got {float(value)!r}")
            if value > 1.0:  # a metre-sized crease: surely millimetres
                raise ValueError(f"{name} = {float(value):g} m is over a metre: lengths are in "
                                 f"metres ({float(value):g} mm = {value / 1000:g})")  # fmt: skip
            object.__setattr__(self, name, float(value))
        if not self.margin >= 0:
            raise ValueError(f"margin must be >= 0 m, got {self.margin!r}")
        for name in ("n_units", "n_sides"):  # 5.0 is 5; None, 2.5, nan and inf are refused
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, numbers.Real)
                or not (math.isfinite(value) and value == int(value) and value >= 1)
            ):
                raise ValueError(f"{name} must be a whole number >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        if isinstance(self.sheet, str):
            object.__setattr__(self, "sheet", parse_sheet(self.sheet))
        if not isinstance(self.sheet, Sheet):
            raise ValueError(f"sheet must be a Sheet or a name such as 'A4', got {self.sheet!r}")
        if self.n_sides < 3 or self.n_sides % 3:
            raise ValueError(
                f"n_sides must be a multiple of 3 (three tendons 120° apart at corners), "
                f"got {self.n_sides!r}"
            )
        if abs(self.a2 - (self.a1 + self.a3)) > 1e-6:
            raise ValueError(
                f"a2 must equal a1 + a3 = {(self.a1 + self.a3) / MM:g} mm for the strip to "
                f"close straight, got a2 = {self.a2 / MM:g} mm"
            )
        c = (self.r_mid - self.p1) / self.h1
        if not 0 < c < 1:
            raise ValueError(
                f"no folded rest state: the triangles' tilt would need cos β = {c:.3f}, "
                f"expected in (0, 1); h1 = {self.h1 / MM:g} mm must exceed "
                f"{abs(self.r_mid - self.p1) / MM:.2f} mm for these a1, a3, n_sides"
            )
        if self.tab_width >= self.a1 / 2:
            raise ValueError(
                f"tab_width must stay inside half a long face (< a1/2 = {self.a1 / 2 / MM:g}"
                f" mm), got {self.tab_width / MM:g} mm"
            )
        half_w = self.a3 / 2 * (1 - self.hole_offset / self.patch_height)
        if not (self.hole_offset > self.hole_diameter / 2 and half_w > self.hole_diameter):
            raise ValueError(
                f"the tendon hole (d = {self.hole_diameter / MM:g} mm at "
                f"{self.hole_offset / MM:g} mm from the ring) must sit off the fold and "
                f"inside the {self.patch_height / MM:g} mm patch"
            )
        self._check_fits()

    # ------------------------------------------------------------------ cross-section
    @property
    def _half_angles(self) -> tuple[float, float]:
        """Half central angles [rad] of a long face and of a corner facet of the ring."""
        n, a1, a3 = self.n_sides, self.a1, self.a3
        x = math.atan2(a1 * math.sin(math.pi / n), a3 + a1 * math.cos(math.pi / n))
        return x, math.pi / n - x

    @property
    def ring_radius(self) -> float:
        """Circumradius [m] of the ring's 2n-gon (all its vertices lie on one circle)."""
        return self.a1 / (2 * math.sin(self._half_angles[0]))

    @property
    def p1(self) -> float:
        """Apothem [m] of the ring's long faces (distance axis → face)."""
        return self.ring_radius * math.cos(self._half_angles[0])

    @property
    def p3(self) -> float:
        """Apothem [m] of the ring's corner facets."""
        return self.ring_radius * math.cos(self._half_angles[1])

    @property
    def r_mid(self) -> float:
        """Circumradius [m] of the mid-level polygon at rest (side ``a2``)."""
        return self.a2 / (2 * math.sin(math.pi / self.n_sides))

    @property
    def corner_angles(self) -> np.ndarray:
        """(n_sides,) directions [rad] of the corners from +x; corner 0 on +y (tendon 1)."""
        return np.pi / 2 + 2 * np.pi * np.arange(self.n_sides) / self.n_sides

    @property
    def tendon_corners(self) -> tuple[int, int, int]:
        """Corner indices of tendons 1, 2, 3 (at 90°, 210°, 330°, as in ``geometry``)."""
        step = self.n_sides // 3
        return (0, step, 2 * step)

    # ------------------------------------------------------------------ folding
    @property
    def rest_fold_angle(self) -> float:
        """Tilt β_rest [rad] of the triangles from the ring plane in the rigid rest state."""
        return math.acos((self.r_mid - self.p1) / self.h1)

    def _fold(self, fold_angle) -> np.ndarray:
        beta = np.asarray(fold_angle, dtype=float)
        lo, hi = 0.0, self.rest_fold_angle
        if np.any(~np.isfinite(beta)) or np.any(beta < lo - 1e-12) or np.any(beta > hi + 1e-12):
            raise ValueError(
                f"fold_angle must be in [0, {hi:.4f}] rad (0 = rings in contact, "
                f"{np.degrees(hi):.1f}° = rest), got {fold_angle!r}"
            )
        return np.clip(beta, lo, hi)

    def unit_height(self, fold_angle=None) -> np.ndarray:
        """Pitch of one axial unit [m] (ring to ring): ``h0 + 2 h1 sin β``.

        ``fold_angle`` β [rad] broadcasts; ``None`` is the rest state.
        """
        beta = self._fold(self.rest_fold_angle if fold_angle is None else fold_angle)
        return self.h0 + 2 * self.h1 * np.sin(beta)

    def tube_height(self, fold_angle=None) -> np.ndarray:
        """Height [m] of the whole tube, base of the first ring to top of the last one.

        ``fold_angle`` is one β for every unit, or an ``(..., n_units)`` array.
        """
        beta = self._fold(self.rest_fold_angle if fold_angle is None else fold_angle)
        rows = 2 * self.h1 * np.sin(beta)
        if beta.ndim and beta.shape[-1] == self.n_units:
            rows = rows.sum(axis=-1)
        else:
            rows = self.n_units * rows
        return (self.n_units + 1) * self.h0 + rows

    @property
    def rest_height(self) -> float:
        """Tube height [m] at rest: the kinematics' ``rest_length``."""
        return float(self.tube_height())

    @property
    def compressed_height(self) -> float:
        """Tube height [m] fully compressed, rings in contact (sheet thickness neglected)."""
        return (self.n_units + 1) * self.h0

    @property
    def stroke(self) -> float:
        """Contraction [m] from rest to rings in contact: ``2 n_units h1 sin β_rest``."""
        return self.rest_height - self.compressed_height

    @property
    def contraction_ratio(self) -> float:
        """Fraction of the rest height the tube can contract, ``stroke / rest_height``."""
        return self.stroke / self.rest_height

    def mid_radius(self, fold_angle) -> np.ndarray:
        """Radius [m] of the mid-level vertices: ``p1 + h1 cos β`` (``r_mid`` at rest)."""
        return self.p1 + self.h1 * np.cos(self._fold(fold_angle))

    def mid_crease_strain(self, fold_angle) -> np.ndarray:
        """Strain of the mid-level valley at fold ``β`` [-]: 0 at rest, > 0 when compressed.

        The only crease that cannot keep its length (see the package notes).
        """
        side = 2 * self.mid_radius(fold_angle) * math.sin(math.pi / self.n_sides)
        return side / self.a2 - 1

    # ------------------------------------------------------------------ tendon holes
    def _hole_point(self, fold_angle) -> tuple[float, float]:
        """(radius, height above the ring edge) [m] of a hole centre at fold β."""
        beta = float(self._fold(fold_angle))
        top_r = self.mid_radius(beta) * math.cos(math.pi / self.n_sides)
        dr, dz = top_r - self.p3, self.h1 * math.sin(beta)
        s = self.hole_offset / math.hypot(dr, dz)
        return self.p3 + s * dr, s * dz

    @property
    def tendon_hole_radius(self) -> float:
        """Distance [m] from the axis to the tendon holes at rest: the kinematics' ``d``.

        Holes sit on the corner trapezoids' centre line, ``hole_offset`` from the ring;
        the corner facet's apothem ``p3`` minus the inward lean of that offset. (It drifts
        by under 1.5 mm towards full compression; the kinematics uses the rest value.)
        """
        return self._hole_point(self.rest_fold_angle)[0]

    @property
    def tendon_hole_positions(self) -> np.ndarray:
        """(3, 2) positions [m] of tendons 1, 2, 3's holes in the cross-section (x, y)."""
        ang = self.corner_angles[list(self.tendon_corners)]
        return self.tendon_hole_radius * np.stack([np.cos(ang), np.sin(ang)], axis=-1)

    @property
    def n_holes(self) -> int:
        """Tendon holes in the sheet: 3 tendons × 2 trapezoids per unit (one by each ring)."""
        return 3 * 2 * self.n_units

    # ------------------------------------------------------------------ topology
    def _levels(self) -> list[tuple[str, float]]:
        """(kind, flat y [m]) from bottom to top: ring edges "R" and mid-levels "M"."""
        levels, y = [("R", 0.0), ("R", self.h0)], self.h0
        for _ in range(self.n_units):
            levels += [("M", y + self.h1), ("R", y + 2 * self.h1), ("R", y + 2 * self.h1 + self.h0)]
            y += 2 * self.h1 + self.h0
        return levels

    def _panels(self, levels) -> list[list[_Key]]:
        """Panels of the surface as vertex-key polygons, counter-clockwise on the sheet."""
        n, panels = self.n_sides, []
        for i in range(len(levels) - 1):
            lo, hi = levels[i][0], levels[i + 1][0]
            for k in range(n):
                if lo == "R" and hi == "R":  # ring band: corner facet, long face
                    panels.append([(i, "C-", k), (i, "C+", k), (i + 1, "C+", k), (i + 1, "C-", k)])
                    panels.append(
                        [(i, "C+", k), (i, "C-", k + 1), (i + 1, "C-", k + 1), (i + 1, "C+", k)]
                    )
                elif lo == "R":  # lower row: triangle, corner trapezoid
                    panels.append([(i, "C+", k), (i, "C-", k + 1), (i + 1, "A", k)])
                    panels.append(
                        [(i, "C-", k), (i, "C+", k), (i + 1, "A", k), (i + 1, "A", k - 1)]
                    )
                else:  # upper row, the mirror image
                    panels.append([(i, "A", k), (i + 1, "C-", k + 1), (i + 1, "C+", k)])
                    panels.append(
                        [(i, "A", k - 1), (i, "A", k), (i + 1, "C+", k), (i + 1, "C-", k)]
                    )
        return panels

    def _flat_xy(self, key: _Key, levels) -> tuple[float, float]:
        """Unwrapped position [m] on the sheet, x from the centre of corner 0."""
        level, tag, k = key
        x = {
            "C-": k * self.a2 - self.a3 / 2,
            "C+": k * self.a2 + self.a3 / 2,
            "A": k * self.a2 + self.a2 / 2,
        }[tag]
        return x, levels[level][1]

    @staticmethod
    def _role(a: _Key, b: _Key, n_levels: int) -> str:
        (la, ta, ka), (lb, tb, kb) = a, b
        if ta == "A" and tb == "A":
            return "mid"
        if "A" in (ta, tb):
            return "leg"
        if la != lb:
            return "ring_corner"
        if la in (0, n_levels - 1):
            return "boundary"
        return "ring_a3" if ka == kb else "ring_a1"

    # ------------------------------------------------------------------ folded mesh
    def _xyz(self, keys: list[_Key], levels, beta_per_unit: np.ndarray) -> np.ndarray:
        """3D positions [m] of vertex keys, unit j folded to ``beta_per_unit[j]``."""
        return mesh._xyz(self, keys, levels, beta_per_unit)

    def _mesh(self, levels, beta_per_unit):
        return mesh._mesh(self, levels, beta_per_unit)

    def unit_mesh(self, fold_angle=None) -> tuple[np.ndarray, np.ndarray]:
        """Folded surface of one axial unit with both its rings, for a viewer.

        Parameters
        ----------
        fold_angle : float, optional
            Tilt β [rad] of the triangles, from ``rest_fold_angle`` (default) to 0.

        Returns
        -------
        vertices : (V, 3) float array [m], z from 0 at the bottom ring's lower edge;
            corner 0 (tendon 1) on +y.
        faces : (F, 3) int array, counter-clockwise seen from outside.
        """
        return mesh.unit_mesh(self, fold_angle)

    def tube_mesh(self, fold_angle=None) -> tuple[np.ndarray, np.ndarray]:
        """Folded surface of the whole straight tube: ``(vertices (V, 3) m, faces (F, 3))``.

        ``fold_angle`` is one β [rad] for all units or an ``(n_units,)`` array.
        """
        return mesh.tube_mesh(self, fold_angle)

    def _unit_levels(self):
        return mesh._unit_levels(self)

    def unit_edges(self, fold_angle=None) -> dict[str, np.ndarray]:
        """Edges of :meth:`unit_mesh` by role, with their flat and folded lengths [m].

        Returns ``{role: (E, 2) array of (flat length, folded length)}``; roles are the
        crease families of :class:`Segment`, ``boundary`` (cut edges) and ``panel``
        (diagonals of the meshing, not creases). For checking that paper does not stretch.
        """
        return mesh.unit_edges(self, fold_angle)

    def fold_kinds(self) -> dict[str, str]:
        """Mountain or valley for each crease role, read off the folded rest state.

        A crease is a mountain (seen from outside, the printed side) where the surface is
        convex. Computed from the mesh, so the drawing follows the geometry.
        """
        return mesh.fold_kinds(self)

    # ------------------------------------------------------------------ flat pattern
    @property
    def strip_size(self) -> tuple[float, float]:
        """(width, height) [m] of the rolled strip with its glue tab."""
        levels = self._levels()
        return self.n_sides * self.a2 + self.tab_width, levels[-1][1]

    def creases(self) -> list[Segment]:
        """Every fold line of the strip (with the tab's copies), x from the seam [m].

        The seam runs up the middle of long face 0 (through mid-level vertices only, so no
        panel is split across a fold); the tab repeats the first ``tab_width`` of the strip.
        """
        levels, period = self._levels(), self.n_sides * self.a2
        kinds = self.fold_kinds()
        seen, out = set(), []

        def add(p0, p1, role):
            key = tuple(round(c / _EPS) for c in (*p0, *p1))
            rkey = tuple(round(c / _EPS) for c in (*p1, *p0))
            if key in seen or rkey in seen or math.dist(p0, p1) < _EPS:
                return
            seen.add(key)
            out.append(Segment(p0, p1, kinds[role], role))

        for p in self._panels(levels):
            for i in range(len(p)):
                a, b = p[i], p[(i + 1) % len(p)]
                role = self._role(a, b, len(levels))
                if role == "boundary":
                    continue
                (xa, ya), (xb, yb) = (self._flat_xy(key, levels) for key in (a, b))
                xa, xb = xa - self.a2 / 2, xb - self.a2 / 2  # seam at x = 0
                shift = math.floor(min(xa, xb) / period + 1e-12) * period
                xa, xb = xa - shift, xb - shift
                for piece in _split_at(((xa, ya), (xb, yb)), period):
                    if min(piece[0][0], piece[1][0]) >= period - _EPS:  # past the seam
                        piece = tuple((x - period, y) for x, y in piece)
                    add(piece[0], piece[1], role)
        for seg in list(out):  # the tab: the strip's first tab_width, repeated past the end
            clipped = _clip_x((seg.p0, seg.p1), 0.0, self.tab_width)
            if (
                clipped is not None
                and abs(clipped[0][0] - clipped[1][0]) + abs(clipped[0][1] - clipped[1][1]) > _EPS
            ):
                (x0, y0), (x1, y1) = clipped
                out.append(Segment((x0 + period, y0), (x1 + period, y1), seg.kind, seg.role))
        return out

    def hole_centres(self) -> np.ndarray:
        """(n_holes, 2) tendon-hole centres on the strip [m] (x from the seam)."""
        levels, period = self._levels(), self.n_sides * self.a2
        xs = [(k * self.a2 - self.a2 / 2) % period for k in self.tendon_corners]
        ys = []
        for i in range(1, len(levels) - 1):
            kind, y = levels[i]
            if kind == "R" and levels[i + 1][0] == "M":
                ys.append(y + self.hole_offset)
            elif kind == "R" and levels[i - 1][0] == "M":
                ys.append(y - self.hole_offset)
        return np.array([(x, y) for y in ys for x in xs])

    def _patch_outline(self) -> np.ndarray:
        return nesting._patch_outline(self)

    def _patch_grid(self, width: float, height: float) -> tuple[int, int]:
        """(columns, rows) of patches that fit a free rectangle [m]."""
        return nesting._patch_grid(self, width, height)

    def layout(self) -> dict:
        """Where the parts go on the sheet [m, y up]: ``{"strip": (x, y), "patches": [...]}``.

        Patches fill columns to the right of the strip, then rows above it.
        Raises ``ValueError`` if the pattern does not fit :attr:`sheet`.
        """
        return nesting.layout(self)

    def _check_fits(self) -> dict:
        return nesting._check_fits(self)

    def _operations(self) -> dict[str, list]:
        """Sheet-placed geometry [m, y up] by operation: lines, polygons and circles."""
        return nesting._operations(self)

    def expected_counts(self) -> dict[str, dict[str, int]]:
        """Entities per operation, counted from the parameters alone (not from the drawing).

        Per operation ``{"line"|"polygon"|"circle": count}``; the tests compare the files
        with these. Crease families on the strip: 2n ring-corner lines per ring; per ring
        edge n corner pieces and n + 1 long-face pieces (the seam halves one); 2n legs per
        row; n mid pieces per unit. The tab repeats the seam's long-face pieces (one per
        ring edge), one leg per row and one mid piece per unit.
        """
        return export.expected_counts(self)

    def metadata(self) -> dict[str, str]:
        """Key facts written into both files."""
        return export.metadata(self)

    # ------------------------------------------------------------------ export
    def to_svg(self, path, stroke_width: float = 0.0000254) -> Path:
        """Write the pattern as SVG in real millimetres; returns the path.

        One ``<g>`` per operation (ids ``cut``, ``mountain``, ``valley``) with the laser
        speed and power as ``data-`` attributes; the settings also in ``<metadata>``.
        ``stroke_width`` [m] defaults to the ULS vector hairline, 0.001 in.
        """
        return export.to_svg(self, path, stroke_width)

    def svg_string(self, stroke_width: float = 0.0000254) -> str:
        """The SVG document as text (see :meth:`to_svg`)."""
        return export.svg_string(self, stroke_width)

    def to_dxf(self, path) -> Path:
        """Write the pattern as DXF (ezdxf, R2010, millimetres) with layers CUT, MOUNTAIN,
        VALLEY; the laser settings go into the header's custom properties and the layers'
        descriptions. Returns the path.
        """
        return export.to_dxf(self, path)

    def plot(self, ax=None):
        """Draw the sheet as the laser sees it (mm) on ``ax`` (a new figure by default).

        Returns the matplotlib Figure (the kit's convention, :mod:`origami_lab.plots`).
        """
        return plotting.plot(self, ax)

    def plot_unit(self, fold_angle=None, ax=None):
        """Draw one folded unit (mm), see-through, its tendons red through their holes.

        Parameters
        ----------
        fold_angle : float, optional
            Tilt β of the triangles [rad] (:meth:`unit_mesh`); default the rest state.
        ax : 3D matplotlib Axes, optional
            A new figure by default.

        Returns the matplotlib Figure (the kit's convention, :mod:`origami_lab.plots`).
        """
        return plotting.plot_unit(self, fold_angle, ax)


def _split_at(seg, x_cut):
    """Split a segment ((x0, y0), (x1, y1)) where it crosses x = x_cut."""
    (x0, y0), (x1, y1) = seg
    if (x0 - x_cut) * (x1 - x_cut) >= 0 or abs(x1 - x0) < _EPS:
        return [seg]
    t = (x_cut - x0) / (x1 - x0)
    mid = (x_cut, y0 + t * (y1 - y0))
    return [((x0, y0), mid), (mid, (x1, y1))]


def _clip_x(seg, lo, hi):
    """The part of a segment with lo <= x <= hi, or None."""
    (x0, y0), (x1, y1) = seg
    if abs(x1 - x0) < _EPS:
        return seg if lo - _EPS <= x0 <= hi + _EPS else None
    t0, t1 = sorted(((lo - x0) / (x1 - x0), (hi - x0) / (x1 - x0)))
    t0, t1 = max(t0, 0.0), min(t1, 1.0)
    if t1 <= t0 + 1e-12:
        return None
    return ((x0 + t0 * (x1 - x0), y0 + t0 * (y1 - y0)), (x0 + t1 * (x1 - x0), y0 + t1 * (y1 - y0)))
