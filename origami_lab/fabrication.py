"""The Yoshimura crease pattern of the manipulator: flat pattern, laser files, folded shape.

Sec. II-A of Parvaresh et al. gives the unit cell only by five lengths, ``a1 = 50``,
``a2 = 78``, ``a3 = 28``, ``h0 = 3.5``, ``h1 = 19.5`` mm (Fig. 1B, whose drawing is not
available), and says: Yoshimura pattern, flat prismatic rings between axial units, tendon
holes at the corners, triangular patches on the corners, a rolled seam closed with
double-sided tape, cut on a VLS 2.30 in 0.1 mm PET.

Interpretation (assumption, the drawing being unavailable)
----------------------------------------------------------
The numbers satisfy ``a2 = a1 + a3`` exactly, which reads as a *truncated* Yoshimura:

* the **flat prismatic ring** (height ``h0``) is a prism over a 2n-gon whose sides alternate
  between a long face ``a1`` and a short corner facet ``a3`` (a triangle with its corners
  cut off for the default ``n_sides = 3``); all its vertices lie on one circle;
* above a ring, one **row** of height ``h1`` holds, over every long face, a triangle with
  base ``a1`` and apex on the mid-level crease, and over every corner a trapezoid with
  bottom ``a3`` and top ``a2`` -- the triangle's half base plus the corner plus the next
  triangle's half base, hence ``a2 = a1 + a3``, the condition for the strip to be straight;
* the **mid-level** (valley) crease is a regular n-gon of side ``a2`` rotated by π/n from
  the ring's corners, as in a classic Yoshimura; the row above it is the mirror image, and
  the next ring follows. One **axial unit** = ring + two rows; a tube of ``n_units`` units
  has ``n_units + 1`` rings.
* With ``a3 → 0`` this is the classic Yoshimura (n-gon rings, triangles only).

The **corners** are the ``a3`` facets; the three tendons sit at corners 120° apart (every
corner for ``n_sides = 3``, alternate corners for 6), their holes in the corner trapezoids
just beside each ring, where the triangular patches reinforce them.

Folding (a geometric fact the model has to live with)
-----------------------------------------------------
With flat rings and rigid panels a Yoshimura unit does **not** fold continuously: under the
tube's n-fold mirror symmetry the ring and the mid-level polygon have fixed sizes, so one
crease length (the leg from ring to mid-level) fixes the height. The rigid folded state is
unique: the **rest state**, exactly isometric to the flat sheet, with the triangles tilted
by ``β_rest``, ``cos β_rest = (r_mid - p1) / h1``. The real tube contracts by panel
bending (Yoshimura tubes are bistable, which is why the paper adds rings) until the rings
touch. This module models that contraction with one parameter, the tilt ``β`` of the
``a1`` triangles from the ring plane: the triangles stay rigid and hinge on their ring
edges, so every crease keeps its length **except the mid-level valley**, which stretches
(:meth:`YoshimuraPattern.mid_crease_strain`, 0 at rest) along with the corner trapezoids.
Unit height: ``h(β) = h0 + 2 h1 sin β`` from ``β_rest`` (rest) to 0 (rings in contact).

Units: SI (m, rad) in the API; the laser files are in millimetres.
"""

from __future__ import annotations

import math
import numbers
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import numpy as np

MM = 1e-3  # metres per millimetre

_EPS = 1e-9  # [m] coordinate tolerance for merging pattern segments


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


#: The largest laser bed a sheet may fill, (long side, short side) [m]: 3210 × 2210 mm,
#: the working area of the largest flatbed CO2 laser cutters sold (large-format machines
#: such as Trotec's SP3000). Assumption: no teaching lab has a bigger bed, so a bigger
#: sheet is a slip (metres typed for millimetres), and refusing it also bounds the work
#: of laying parts out on it.
LARGEST_BED = (3.21, 2.21)


@dataclass(frozen=True)
class Sheet:
    """A sheet of PET on the laser bed: ``width`` × ``height`` [m], either way round no
    larger than :data:`LARGEST_BED`."""

    width: float
    height: float
    name: str = "custom"

    def __post_init__(self) -> None:
        w, h = self.width, self.height
        positive = w > 0 and h > 0  # NaN fails too
        if not (positive and max(w, h) <= LARGEST_BED[0] and min(w, h) <= LARGEST_BED[1]):
            raise ValueError(
                f"sheet size must be positive and fit the largest laser bed, "
                f"{LARGEST_BED[0] / MM:g} × {LARGEST_BED[1] / MM:g} mm, got {w!r} m × {h!r} m"
            )

    def __str__(self) -> str:
        return f"{self.name} ({self.width / MM:g} × {self.height / MM:g} mm)"


#: Named sheets. ``vls230`` is the VLS 2.30's 16 × 12 in bed (assumption: the PET is cut to
#: the bed; A3 is wider than it).
SHEETS = MappingProxyType(
    {
        "vls230": Sheet(0.4064, 0.3048, "vls230"),
        "a3": Sheet(0.420, 0.297, "A3"),
        "a4": Sheet(0.297, 0.210, "A4"),
        "letter": Sheet(0.2794, 0.2159, "letter"),
    }
)


def parse_sheet(text: str) -> Sheet:
    """A sheet from a name in :data:`SHEETS` (any case) or ``"WxH"`` in millimetres."""
    key = text.strip().lower()
    if key in SHEETS:
        return SHEETS[key]
    parts = key.replace("×", "x").split("x")
    try:
        w, h = (float(p) for p in parts)
    except ValueError:
        raise ValueError(
            f"sheet must be one of {', '.join(SHEETS)} or WIDTHxHEIGHT in mm, got {text!r}"
        ) from None
    return Sheet(w * MM, h * MM, f"{w:g}x{h:g}mm")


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
    """The manipulator's truncated-Yoshimura tube, flat and folded (see the module notes).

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

        The only crease that cannot keep its length (see the module notes).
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
        n = self.n_sides
        # height of each level: rings keep h0, each row rises h1 sin β of its unit
        z, unit = [0.0], 0
        for i in range(1, len(levels)):
            if levels[i - 1][0] == "R" and levels[i][0] == "R":
                dz = self.h0
            else:
                dz = self.h1 * math.sin(beta_per_unit[unit])
            if levels[i][0] == "R" and levels[i - 1][0] == "M":
                unit += 1
            z.append(z[-1] + dz)
        half3 = self._half_angles[1]
        out = np.empty((len(keys), 3))
        for row, (level, tag, k) in enumerate(keys):
            phi = np.pi / 2 + 2 * np.pi * (k % n) / n
            if tag == "A":
                j = sum(1 for lv in levels[:level] if lv[0] == "M")
                r, phi = self.mid_radius(beta_per_unit[j]), phi + np.pi / n
            else:
                r, phi = self.ring_radius, phi + (half3 if tag == "C+" else -half3)
            out[row] = (r * math.cos(phi), r * math.sin(phi), z[level])
        return out

    def _mesh(self, levels, beta_per_unit):
        n = self.n_sides
        panels = self._panels(levels)
        keys = sorted({(lv, t, k % n) for p in panels for (lv, t, k) in p})
        index = {key: i for i, key in enumerate(keys)}
        faces = []
        for p in panels:  # fan-triangulate; panels are convex
            ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
            faces += [(ids[0], ids[j], ids[j + 1]) for j in range(1, len(ids) - 1)]
        return self._xyz(keys, levels, beta_per_unit), np.array(faces, dtype=int), keys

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
        beta = self.rest_fold_angle if fold_angle is None else fold_angle
        beta = np.full(1, float(self._fold(beta)))
        v, f, _ = self._mesh(self._unit_levels(), beta)
        return v, f

    def tube_mesh(self, fold_angle=None) -> tuple[np.ndarray, np.ndarray]:
        """Folded surface of the whole straight tube: ``(vertices (V, 3) m, faces (F, 3))``.

        ``fold_angle`` is one β [rad] for all units or an ``(n_units,)`` array.
        """
        beta = self.rest_fold_angle if fold_angle is None else fold_angle
        beta = np.broadcast_to(self._fold(beta), (self.n_units,))
        v, f, _ = self._mesh(self._levels(), beta)
        return v, f

    def _unit_levels(self):
        return [
            ("R", 0.0),
            ("R", self.h0),
            ("M", self.h0 + self.h1),
            ("R", self.h0 + 2 * self.h1),
            ("R", 2 * self.h0 + 2 * self.h1),
        ]

    def unit_edges(self, fold_angle=None) -> dict[str, np.ndarray]:
        """Edges of :meth:`unit_mesh` by role, with their flat and folded lengths [m].

        Returns ``{role: (E, 2) array of (flat length, folded length)}``; roles are the
        crease families of :class:`Segment`, ``boundary`` (cut edges) and ``panel``
        (diagonals of the meshing, not creases). For checking that paper does not stretch.
        """
        levels = self._unit_levels()
        beta = self.rest_fold_angle if fold_angle is None else fold_angle
        v, _, keys = self._mesh(levels, np.full(1, float(self._fold(beta))))
        n = self.n_sides
        index = {key: i for i, key in enumerate(keys)}
        out: dict[str, list] = {}
        for p in self._panels(levels):
            flat = [self._flat_xy(key, levels) for key in p]
            ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
            m = len(p)
            pairs = [(i, (i + 1) % m) for i in range(m)] + [(0, j) for j in range(2, m - 1)]
            for i, j in pairs:
                role = self._role(p[i], p[j], len(levels)) if (j - i) % m in (1, m - 1) else "panel"
                lengths = (
                    math.dist(flat[i], flat[j]),
                    float(np.linalg.norm(v[ids[i]] - v[ids[j]])),
                )
                out.setdefault(role, []).append(lengths)
        return {role: np.array(rows) for role, rows in out.items()}

    def fold_kinds(self) -> dict[str, str]:
        """Mountain or valley for each crease role, read off the folded rest state.

        A crease is a mountain (seen from outside, the printed side) where the surface is
        convex. Computed from the mesh, so the drawing follows the geometry.
        """
        levels = self._unit_levels()
        v, _, keys = self._mesh(levels, np.full(1, self.rest_fold_angle))
        n = self.n_sides
        index = {key: i for i, key in enumerate(keys)}
        edge_faces: dict[frozenset, list] = {}
        for p in self._panels(levels):
            ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
            pts = v[ids]
            normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
            for i in range(len(p)):
                a, b = p[i], p[(i + 1) % len(p)]
                e = frozenset({(a[0], a[1], a[2] % n), (b[0], b[1], b[2] % n)})
                edge_faces.setdefault(e, []).append((normal, pts, self._role(a, b, len(levels))))
        kinds: dict[str, set] = {}
        for faces in edge_faces.values():
            if len(faces) != 2:
                continue
            (n1, pts1, role), (_, pts2, _) = faces
            far = pts2.mean(axis=0)  # the neighbour's centroid: behind face 1 if convex
            convex = np.dot(far - pts1.mean(axis=0), n1) < 0
            kinds.setdefault(role, set()).add("mountain" if convex else "valley")
        for role, found in kinds.items():
            if len(found) != 1:  # pragma: no cover - a geometry bug, not a user error
                raise RuntimeError(f"crease role {role} folds both ways: {found}")
        return {role: found.pop() for role, found in kinds.items()}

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
        b, h = self.a3, self.patch_height
        return np.array([(0.0, 0.0), (b, 0.0), (b / 2, h)])

    def _patch_grid(self, width: float, height: float) -> tuple[int, int]:
        """(columns, rows) of patches that fit a free rectangle [m]."""
        g = self.margin
        cols = int((width + g + _EPS) // (self.a3 + g))
        rows = int((height + g + _EPS) // (self.patch_height + g))
        return max(cols, 0), max(rows, 0)

    def layout(self) -> dict:
        """Where the parts go on the sheet [m, y up]: ``{"strip": (x, y), "patches": [...]}``.

        Patches fill columns to the right of the strip, then rows above it.
        Raises ``ValueError`` if the pattern does not fit :attr:`sheet`.
        """
        return self._check_fits()

    def _check_fits(self) -> dict:
        m, (w, h) = self.margin, self.strip_size
        sw, sh = self.sheet.width, self.sheet.height
        need = self.n_holes
        if w + 2 * m > sw + _EPS or h + 2 * m > sh + _EPS:
            raise ValueError(
                f"pattern does not fit: the strip is {w / MM:.1f} × {h / MM:.1f} mm, the sheet "
                f"{self.sheet} leaves {(sw - 2 * m) / MM:.1f} × {(sh - 2 * m) / MM:.1f} mm "
                f"inside {m / MM:g} mm margins; use a larger sheet or fewer units "
                f"(n_units = {self.n_units})"
            )
        # Two blocks of free places: columns right of the strip, then rows above it. Only
        # the places the pattern needs are listed (a large sheet has millions).
        dx, dy = self.a3 + m, self.patch_height + m
        right = self._patch_grid(sw - w - 3 * m, sh - 2 * m)
        above = self._patch_grid(w, sh - h - 3 * m)
        n_right, n_above = right[0] * right[1], above[0] * above[1]
        if n_right + n_above < need:
            raise ValueError(
                f"pattern does not fit: the {w / MM:.1f} × {h / MM:.1f} mm strip fits the sheet "
                f"{self.sheet} but only {n_right + n_above} of its {need} reinforcement patches "
                f"({self.a3 / MM:g} × {self.patch_height / MM:g} mm) do; use a larger sheet"
            )
        patches = []
        for k in range(min(need, n_right)):  # column by column
            c, r = divmod(k, right[1])
            patches.append((2 * m + w + c * dx, m + r * dy))
        for k in range(need - len(patches)):  # then row by row
            r, c = divmod(k, above[0])
            patches.append((m + c * dx, 2 * m + h + r * dy))
        return {"strip": (m, m), "patches": patches}

    def _operations(self) -> dict[str, list]:
        """Sheet-placed geometry [m, y up] by operation: lines, polygons and circles."""
        lay = self.layout()
        sx, sy = lay["strip"]
        w, h = self.strip_size
        ops: dict[str, list] = {"cut": [], "mountain": [], "valley": []}
        ops["cut"].append(("polygon", np.add([(0, 0), (w, 0), (w, h), (0, h)], (sx, sy))))
        r = self.hole_diameter / 2
        for x, y in self.hole_centres():
            ops["cut"].append(("circle", (sx + x, sy + y), r))
        tri = self._patch_outline()
        for px, py in lay["patches"]:
            ops["cut"].append(("polygon", np.add(tri, (px, py))))
            ops["cut"].append(("circle", (px + self.a3 / 2, py + self.hole_offset), r))
        for seg in self.creases():
            ops[seg.kind].append(
                ("line", (sx + seg.p0[0], sy + seg.p0[1]), (sx + seg.p1[0], sy + seg.p1[1]))
            )
        return ops

    def expected_counts(self) -> dict[str, dict[str, int]]:
        """Entities per operation, counted from the parameters alone (not from the drawing).

        Per operation ``{"line"|"polygon"|"circle": count}``; the tests compare the files
        with these. Crease families on the strip: 2n ring-corner lines per ring; per ring
        edge n corner pieces and n + 1 long-face pieces (the seam halves one); 2n legs per
        row; n mid pieces per unit. The tab repeats the seam's long-face pieces (one per
        ring edge), one leg per row and one mid piece per unit.
        """
        n, u = self.n_sides, self.n_units
        ring_edges, rows = 2 * u, 2 * u
        per_role = {
            "ring_corner": 2 * n * (u + 1),
            "ring_a3": n * ring_edges,
            "ring_a1": (n + 1) * ring_edges + ring_edges,
            "leg": 2 * n * rows + rows,
            "mid": n * u + u,
        }
        kinds = self.fold_kinds()
        counts = {
            op: {"line": 0, "polygon": 0, "circle": 0} for op in ("cut", "mountain", "valley")
        }
        for role, count in per_role.items():
            counts[kinds[role]]["line"] += count
        counts["cut"]["polygon"] = 1 + self.n_holes  # outline + one patch per hole
        counts["cut"]["circle"] = 2 * self.n_holes  # holes in the strip and the patches
        return counts

    def metadata(self) -> dict[str, str]:
        """Key facts written into both files."""
        w, h = self.strip_size
        return {
            "title": f"origami_lab Yoshimura tube, {self.n_units} units, {self.n_sides} corners",
            "laser": self.laser.describe(),
            "laser_machine": self.laser.machine,
            "material": self.laser.material,
            "fold_speed_pct": f"{self.laser.fold_speed_pct:g}",
            "fold_power_pct": f"{self.laser.fold_power_pct:g}",
            "cut_speed_pct": f"{self.laser.cut_speed_pct:g}",
            "cut_power_pct": f"{self.laser.cut_power_pct:g}",
            "unit_cell_mm": (
                f"a1={self.a1 / MM:g} a2={self.a2 / MM:g} a3={self.a3 / MM:g} "
                f"h0={self.h0 / MM:g} h1={self.h1 / MM:g}"
            ),
            "strip_mm": f"{w / MM:.2f} x {h / MM:.2f}",
            "sheet": str(self.sheet),
            "convention": "red = cut, black dashed = valley, black solid = mountain "
            "(seen from the outside of the tube)",
            "tendon_hole_radius_mm": f"{self.tendon_hole_radius / MM:.3f}",
        }

    # ------------------------------------------------------------------ export
    def to_svg(self, path, stroke_width: float = 0.0000254) -> Path:
        """Write the pattern as SVG in real millimetres; returns the path.

        One ``<g>`` per operation (ids ``cut``, ``mountain``, ``valley``) with the laser
        speed and power as ``data-`` attributes; the settings also in ``<metadata>``.
        ``stroke_width`` [m] defaults to the ULS vector hairline, 0.001 in.
        """
        path = Path(path)
        path.write_text(self.svg_string(stroke_width), encoding="utf-8")
        return path

    def svg_string(self, stroke_width: float = 0.0000254) -> str:
        """The SVG document as text (see :meth:`to_svg`)."""
        sw, sh = self.sheet.width / MM, self.sheet.height / MM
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
        meta = self.metadata()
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
        for op, items in self._operations().items():
            speed, power = self.laser.for_operation(op)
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
                            "y1": _mm(self.sheet.height - y0),
                            "x2": _mm(x1),
                            "y2": _mm(self.sheet.height - y1),
                        },
                    )
                elif item[0] == "polygon":
                    pts = " ".join(f"{_mm(x)},{_mm(self.sheet.height - y)}" for x, y in item[1])
                    ET.SubElement(g, f"{{{ns}}}polygon", {"points": pts})
                else:
                    (x, y), r = item[1], item[2]
                    ET.SubElement(
                        g,
                        f"{{{ns}}}circle",
                        {"cx": _mm(x), "cy": _mm(self.sheet.height - y), "r": _mm(r)},
                    )
        ET.indent(root)
        return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"

    def to_dxf(self, path) -> Path:
        """Write the pattern as DXF (ezdxf, R2010, millimetres) with layers CUT, MOUNTAIN,
        VALLEY; the laser settings go into the header's custom properties and the layers'
        descriptions. Returns the path.
        """
        import ezdxf
        from ezdxf import units

        path = Path(path)
        doc = ezdxf.new("R2010", setup=True)
        doc.units = units.MM
        for key, value in self.metadata().items():
            doc.header.custom_vars.append(key, value)
        layer_style = {
            "CUT": (1, "CONTINUOUS"),
            "MOUNTAIN": (7, "CONTINUOUS"),
            "VALLEY": (7, "DASHED"),
        }
        for name, (color, linetype) in layer_style.items():
            layer = doc.layers.add(name, color=color, linetype=linetype)
            speed, power = self.laser.for_operation(name.lower())
            layer.description = f"{speed:g}% speed {power:g}% power ({self.laser.machine})"
        msp = doc.modelspace()
        for op, items in self._operations().items():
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

    def plot(self, ax=None):
        """Draw the sheet as the laser sees it (mm) on a matplotlib axes; returns the axes."""
        import matplotlib.pyplot as plt
        from matplotlib.patches import Circle, Polygon, Rectangle

        if ax is None:
            _, ax = plt.subplots(figsize=(9, 9 * self.sheet.height / self.sheet.width))
        ax.add_patch(
            Rectangle(
                (0, 0),
                self.sheet.width / MM,
                self.sheet.height / MM,
                fill=False,
                edgecolor="0.7",
                linestyle=":",
            )
        )
        style = {
            "mountain": {"color": "k", "lw": 0.8},
            "valley": {"color": "k", "lw": 0.8, "ls": (0, (3, 2))},
        }
        for op, items in self._operations().items():
            for item in items:
                if item[0] == "line":
                    (x0, y0), (x1, y1) = item[1], item[2]
                    ax.plot([x0 / MM, x1 / MM], [y0 / MM, y1 / MM], **style[op])
                elif item[0] == "polygon":
                    ax.add_patch(Polygon(item[1] / MM, fill=False, edgecolor="r", lw=0.8))
                else:
                    ax.add_patch(
                        Circle(
                            np.asarray(item[1]) / MM,
                            item[2] / MM,
                            fill=False,
                            edgecolor="r",
                            lw=0.8,
                        )
                    )
        ax.set_aspect("equal")
        ax.set_xlim(0, self.sheet.width / MM)
        ax.set_ylim(0, self.sheet.height / MM)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(
            f"{self.n_units} units on {self.sheet}: red cut, black mountain, dashed valley"
        )
        return ax


def _mm(value: float) -> str:
    return f"{value / MM:.4f}"


def _pt(p) -> tuple[float, float]:
    return (p[0] / MM, p[1] / MM)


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
