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

The code is split by job: :mod:`.pattern` (the parameters, derived geometry and creases),
:mod:`.mesh` (the folded surface), :mod:`.nesting` (sheets and placing parts on them),
:mod:`.export` (SVG, DXF and the laser settings), :mod:`.plot` (the sheet and a folded
unit as figures: :meth:`YoshimuraPattern.plot`, :meth:`YoshimuraPattern.plot_unit`), and
:mod:`.stack` (a stack of modules: a tube per module with through holes for the tendons
above, and the plates between them, :func:`stack_fabrication`); the main names are
re-exported here.
"""

from origami_lab.fabrication._units import MM
from origami_lab.fabrication.export import LaserSettings
from origami_lab.fabrication.nesting import LARGEST_BED, SHEETS, Sheet, parse_sheet
from origami_lab.fabrication.pattern import Segment, YoshimuraPattern
from origami_lab.fabrication.stack import StackFabrication, StackPlate, stack_fabrication

__all__ = [
    "LARGEST_BED",
    "MM",
    "SHEETS",
    "LaserSettings",
    "Segment",
    "Sheet",
    "StackFabrication",
    "StackPlate",
    "YoshimuraPattern",
    "parse_sheet",
    "stack_fabrication",
]
