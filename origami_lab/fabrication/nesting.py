"""Sheets, the laser bed, and where the strip and the reinforcement patches go on a sheet."""

from __future__ import annotations

from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np

from origami_lab.fabrication._units import _EPS, MM

if TYPE_CHECKING:
    from origami_lab.fabrication.pattern import YoshimuraPattern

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


def _patch_outline(pat: YoshimuraPattern) -> np.ndarray:
    b, h = pat.a3, pat.patch_height
    return np.array([(0.0, 0.0), (b, 0.0), (b / 2, h)])


def _patch_grid(pat: YoshimuraPattern, width: float, height: float) -> tuple[int, int]:
    """Implements :meth:`YoshimuraPattern._patch_grid` (documented there)."""
    g = pat.margin
    cols = int((width + g + _EPS) // (pat.a3 + g))
    rows = int((height + g + _EPS) // (pat.patch_height + g))
    return max(cols, 0), max(rows, 0)


def layout(pat: YoshimuraPattern) -> dict:
    """Implements :meth:`YoshimuraPattern.layout` (documented there)."""
    return pat._check_fits()


def _check_fits(pat: YoshimuraPattern) -> dict:
    m, (w, h) = pat.margin, pat.strip_size
    sw, sh = pat.sheet.width, pat.sheet.height
    need = pat.n_holes
    if w + 2 * m > sw + _EPS or h + 2 * m > sh + _EPS:
        raise ValueError(
            f"pattern does not fit: the strip is {w / MM:.1f} × {h / MM:.1f} mm, the sheet "
            f"{pat.sheet} leaves {(sw - 2 * m) / MM:.1f} × {(sh - 2 * m) / MM:.1f} mm "
            f"inside {m / MM:g} mm margins; use a larger sheet or fewer units "
            f"(n_units = {pat.n_units})"
        )
    # Two blocks of free places: columns right of the strip, then rows above it. Only
    # the places the pattern needs are listed (a large sheet has millions).
    dx, dy = pat.a3 + m, pat.patch_height + m
    right = pat._patch_grid(sw - w - 3 * m, sh - 2 * m)
    above = pat._patch_grid(w, sh - h - 3 * m)
    n_right, n_above = right[0] * right[1], above[0] * above[1]
    if n_right + n_above < need:
        raise ValueError(
            f"pattern does not fit: the {w / MM:.1f} × {h / MM:.1f} mm strip fits the sheet "
            f"{pat.sheet} but only {n_right + n_above} of its {need} reinforcement patches "
            f"({pat.a3 / MM:g} × {pat.patch_height / MM:g} mm) do; use a larger sheet"
        )
    patches = []
    for k in range(min(need, n_right)):  # column by column
        c, r = divmod(k, right[1])
        patches.append((2 * m + w + c * dx, m + r * dy))
    for k in range(need - len(patches)):  # then row by row
        r, c = divmod(k, above[0])
        patches.append((m + c * dx, 2 * m + h + r * dy))
    return {"strip": (m, m), "patches": patches}


def _operations(pat: YoshimuraPattern) -> dict[str, list]:
    """Implements :meth:`YoshimuraPattern._operations` (documented there)."""
    lay = pat.layout()
    sx, sy = lay["strip"]
    w, h = pat.strip_size
    ops: dict[str, list] = {"cut": [], "mountain": [], "valley": []}
    ops["cut"].append(("polygon", np.add([(0, 0), (w, 0), (w, h), (0, h)], (sx, sy))))
    r = pat.hole_diameter / 2
    for x, y in pat.hole_centres():
        ops["cut"].append(("circle", (sx + x, sy + y), r))
    tri = pat._patch_outline()
    for px, py in lay["patches"]:
        ops["cut"].append(("polygon", np.add(tri, (px, py))))
        ops["cut"].append(("circle", (px + pat.a3 / 2, py + pat.hole_offset), r))
    for seg in pat.creases():
        ops[seg.kind].append(
            ("line", (sx + seg.p0[0], sy + seg.p0[1]), (sx + seg.p1[0], sy + seg.p1[1]))
        )
    return ops
