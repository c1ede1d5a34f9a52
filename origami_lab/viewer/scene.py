"""The manipulator as a meshcat scene: static geometry once, then transforms only.

Everything here is pure computation, with no network: :class:`ManipulatorScene` lists the
meshcat commands that build the scene (meshes, materials, colours, the camera) and turns a
configuration into one ``(N, 4, 4)`` array of transforms for its N moving nodes, in the
fixed order of :attr:`ManipulatorScene.paths`. The HTML export
(:mod:`origami_lab.viewer.export`) records exactly these. The live viewer sends only the
configuration (a config frame): the page computes the same transforms in ``scene.js``, from
the fixed parameters of :meth:`ManipulatorScene.page_layout`, and
``tests/test_viewer_browser.py`` holds the two to float32 rounding.

What moves, and how (n links, see :func:`origami_lab.kinematics.backbone`):

* **units** — the folds of one Yoshimura unit (``fabrication.YoshimuraPattern.unit_mesh``)
  per link, a rigid body from frame j−1 along the link's direction ((2j−1)θ/(2n) from z,
  eq. (2)), stretched along its axis to the link length L/n. The real unit folds into a
  wedge when the tube bends; a transform cannot make a wedge, so the rigid-link model of
  eq. (2) is drawn as it is.
* **rings** — the flat prismatic rings, centred on the backbone frames 1…n (ring 0 sits
  on the base plate).
* **tendons** — 3·n thin straight segments between the tendon holes of consecutive rings
  (:func:`origami_lab.plots.tendon_paths`); a segment is a unit-length prism whose
  transform carries its direction and length.
* **tip** and a **trail** of the last tip positions, smaller and fainter with age.
* **ghost** — optional, a second shape to compare with (the plant's truth, a ``Config``)
  or a point (a motion-capture tip): thin backbone, halo rings and a tip sphere.

A 4×4 sent to meshcat must be a rotation times a diagonal scale (meshcat decomposes it
into position, quaternion and scale); all transforms built here have orthogonal columns.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.viewer._meshcat import Path, SetObject, SetProperty, SetTransform
from origami_lab.viewer._meshcat import geometry as mg

ROOT = "/origami"
_XYZ = np.arange(3)


@dataclass(frozen=True)
class ViewerStyle:
    """Colours and sizes of the drawing (display only; none enters the physics).

    Parameters
    ----------
    unit_color, unit_opacity
        The folded PET units (Sec. II-A: 0.1 mm PET sheet, nearly clear): pale blue-white,
        slightly see-through so the tendons inside show.
    ring_color
        The flat rings between units (Sec. II-A), dark grey.
    tendon_colors
        Tendons 1, 2, 3 in the colours of :data:`origami_lab.plots.TENDON_COLOURS`.
    tendon_radius
        Drawn radius of a tendon [m]. Assumption: 0.6 mm, thicker than the 0.5 mm
        diameter thread (Sec. II-B) so that it shows at the default zoom.
    tip_color, tip_radius
        Tip marker [m].
    trail_length, trail_step
        Number of past tip positions drawn, and the distance [m] the tip must move before
        a new one is kept (so a still tube keeps its trail).
    ghost_color, ghost_opacity
        The comparison shape (truth or motion capture), orange and translucent.
    background
        (top, bottom) RGB in 0…1 of the background gradient: light, for reports.
    motor_box
        (x, y, z) size [m] of the motor box under the base. Assumption: the paper
        (Fig. 1A) shows a box housing three gear motors with pulleys but gives no size;
        120 × 120 × 60 mm fits three Pololu micro metal gearmotors.
    """

    unit_color: int = 0xD8E6F2
    unit_opacity: float = 0.6
    ring_color: int = 0x4A4F57
    tendon_colors: tuple[int, int, int] = (0xD62728, 0x2CA02C, 0x1F77B4)
    tendon_radius: float = 0.6e-3
    tip_color: int = 0x222222
    tip_radius: float = 3.5e-3
    trail_length: int = 40
    trail_step: float = 1e-3
    ghost_color: int = 0xFF8C00
    ghost_opacity: float = 0.5
    background: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.97, 0.97, 0.98),
        (0.78, 0.81, 0.86),
    )
    motor_box: tuple[float, float, float] = (0.12, 0.12, 0.06)

    def __post_init__(self) -> None:
        if int(self.trail_length) != self.trail_length or self.trail_length < 1:
            raise ValueError(f"trail_length must be an integer >= 1, got {self.trail_length!r}")
        if not self.trail_step >= 0:
            raise ValueError(f"trail_step must be >= 0 m, got {self.trail_step!r}")
        for name in ("unit_opacity", "ghost_opacity"):
            value = getattr(self, name)
            if not 0 < value <= 1:
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")


# ---------------------------------------------------------------------------- meshes


def prism_mesh(n_sides: int, radius: float, height: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A closed regular prism along +z from 0 to ``height``: (vertices (V,3), faces (F,3))."""
    a = 2 * np.pi * np.arange(n_sides) / n_sides
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], axis=-1)
    bottom = np.column_stack([ring, np.zeros(n_sides)])
    top = np.column_stack([ring, np.full(n_sides, height)])
    vertices = np.vstack([bottom, top, [[0, 0, 0], [0, 0, height]]])
    i = np.arange(n_sides)
    k = (i + 1) % n_sides
    cb, ct = 2 * n_sides, 2 * n_sides + 1
    faces = np.vstack(
        [
            np.column_stack([i, k, k + n_sides]),
            np.column_stack([i, k + n_sides, i + n_sides]),
            np.column_stack([np.full(n_sides, cb), k, i]),
            np.column_stack([np.full(n_sides, ct), i + n_sides, k + n_sides]),
        ]
    )
    return vertices, faces


def annulus_mesh(
    n_sides: int, r_in: float, r_out: float, thickness: float, phase: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A flat polygonal ring centred on z = 0 (the ring's mid-plane): (vertices, faces)."""
    if not 0 <= r_in < r_out:
        raise ValueError(f"need 0 <= r_in < r_out, got r_in={r_in!r} m, r_out={r_out!r} m")
    a = phase + 2 * np.pi * np.arange(n_sides) / n_sides
    c, s = np.cos(a), np.sin(a)
    h = thickness / 2
    loops = [(r_out, -h), (r_out, h), (r_in, h), (r_in, -h)]  # outer wall, top, inner, bottom
    vertices = np.vstack([np.column_stack([r * c, r * s, np.full(n_sides, z)]) for r, z in loops])
    i = np.arange(n_sides)
    k = (i + 1) % n_sides
    faces = []
    for m in range(4):
        p, q = m * n_sides, ((m + 1) % 4) * n_sides
        faces += [np.column_stack([p + i, p + k, q + k]), np.column_stack([p + i, q + k, q + i])]
    return vertices, np.vstack(faces)


def split_unit_mesh(vertices, faces, ring_height: float):
    """Split a folded unit into its rows and one ring band, both centred for placing.

    Parameters
    ----------
    vertices, faces : arrays (V, 3) [m] and (F, 3) int
        One axial unit, axis z, with a ring band of ``ring_height`` at each end, as
        ``fabrication.YoshimuraPattern.unit_mesh`` returns it.
    ring_height : float
        Height h0 [m] of a ring band.

    Returns
    -------
    rows : (vertices, faces)
        The folds between the rings, z measured from the bottom ring's mid-plane.
    ring : (vertices, faces)
        The bottom ring band, centred on z = 0.
    pitch : float
        Ring-to-ring distance [m] of the unit (its height less one ring).
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) < 3:
        raise ValueError(f"unit mesh vertices must have shape (V >= 3, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3 or len(f) < 1:
        raise ValueError(f"unit mesh faces must have shape (F >= 1, 3), got {f.shape}")
    if not np.issubdtype(f.dtype, np.integer) or f.min() < 0 or f.max() >= len(v):
        raise ValueError(
            f"unit mesh faces must be integer indices in [0, {len(v) - 1}], "
            f"got {f.dtype} in [{f.min()}, {f.max()}]"
        )
    v = v - [0.0, 0.0, v[:, 2].min() + ring_height / 2]
    height = float(np.ptp(v[:, 2]))
    if not 0 < 2 * ring_height < height:
        raise ValueError(
            f"ring_height must be in (0, unit height / 2 = {height / 2:.4g} m), "
            f"got {ring_height!r} m"
        )
    z = v[f, 2]  # (F, 3)
    tol = 1e-9
    bottom = np.all(z <= ring_height / 2 + tol, axis=1)
    top = np.all(z >= height - 1.5 * ring_height - tol, axis=1)
    if not bottom.any() or not top.any() or (bottom | top).all():
        raise ValueError(
            f"the unit mesh has no ring band of {ring_height!r} m at both ends with folds "
            "between them"
        )
    return _submesh(v, f[~(bottom | top)]), _submesh(v, f[bottom]), height - ring_height


def _submesh(v, f):
    used, inverse = np.unique(f, return_inverse=True)
    return v[used], inverse.reshape(f.shape)


def grid_lines(size: float, step: float, color: int = 0xA9AEB6):
    """A square grid of ``size`` [m] in ``step`` squares on z = 0: (geometry, material)."""
    ticks = np.arange(-size / 2, size / 2 + step / 2, step)
    lo, hi = np.full_like(ticks, -size / 2), np.full_like(ticks, size / 2)
    zero = np.zeros_like(ticks)
    x_lines = np.stack([np.stack([ticks, lo, zero], -1), np.stack([ticks, hi, zero], -1)], 1)
    y_lines = np.stack([np.stack([lo, ticks, zero], -1), np.stack([hi, ticks, zero], -1)], 1)
    points = np.vstack([x_lines.reshape(-1, 3), y_lines.reshape(-1, 3)])
    geometry = mg.PointsGeometry(points.T.astype(np.float32))
    return geometry, mg.LineBasicMaterial(color=color)


# -------------------------------------------------------------------- transforms


def orthonormal_basis(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (..., 3) completing unit vectors ``u`` to a right-handed frame.

    Duff et al., "Building an orthonormal basis, revisited" (JCGT 2017): no branch and no
    cancellation for any direction, so ``b1 × b2 = u`` holds to rounding.
    """
    u = np.asarray(u, dtype=float)
    out = np.empty((*u.shape[:-1], 3, 2))
    _basis_into(u, out)
    return out[..., 0], out[..., 1]


def _basis_into(u: np.ndarray, out: np.ndarray) -> None:
    """:func:`orthonormal_basis` of ``u`` (..., 3) written into columns 0 and 1 of ``out``
    (..., ≥3, ≥2), rows 0–2 (a transform's rotation part, with no stacking)."""
    x, y, z = u[..., 0], u[..., 1], u[..., 2]
    sign = np.where(z >= 0, 1.0, -1.0)
    a = -1.0 / (sign + z)
    b = x * y * a
    out[..., 0, 0] = 1.0 + sign * x * x * a
    out[..., 1, 0] = sign * b
    out[..., 2, 0] = -sign * x
    out[..., 0, 1] = b
    out[..., 1, 1] = sign + y * y * a
    out[..., 2, 1] = -y


def segment_transforms(p0: np.ndarray, p1: np.ndarray) -> np.ndarray:
    """Transforms (..., 4, 4) that carry a unit prism along z from 0 to 1 onto p0 → p1."""
    axis = p1 - p0
    length = np.sqrt((axis * axis).sum(axis=-1))[..., None]
    u = axis / np.where(length > 0, length, 1.0)
    u = np.where(length > 0, u, [0.0, 0.0, 1.0])
    m = np.zeros((*p0.shape[:-1], 4, 4))
    _basis_into(u, m)
    m[..., :3, 2] = u * np.maximum(length, 1e-9)  # a zero scale breaks meshcat's decompose
    m[..., :3, 3] = p0
    m[..., 3, 3] = 1.0
    return m


def translations(points: np.ndarray, scale=1.0) -> np.ndarray:
    """Transforms (..., 4, 4): uniform ``scale`` then a move to ``points`` (..., 3)."""
    points = np.asarray(points, dtype=float)
    m = np.zeros((*points.shape[:-1], 4, 4))
    m[..., _XYZ, _XYZ] = np.asarray(scale, dtype=float)[..., None]  # the diagonal
    m[..., :3, 3] = points
    m[..., 3, 3] = 1.0
    return m


def link_transforms(cfg: kinematics.Config, n_links: int, pitch: float) -> np.ndarray:
    """Where the folds of each unit go, shape (n, 4, 4).

    Unit j starts at frame j−1's origin (the mid-plane of ring j−1), turned like link j
    of eq. (2) — by (2j−1)θ/(2n), which is frame 2j−1 of the 2n-link backbone — and
    stretched along its axis from ``pitch`` to the link length L/n, so that ring to ring
    it spans frame j−1 to frame j. (The stretch stands in for the folding, which changes
    the unit's height and, a little, its width.)
    """
    frames = kinematics.backbone(cfg, n_links)
    mid = kinematics.backbone(cfg, 2 * n_links)[1::2]
    m = mid.copy()
    m[:, :3, 2] *= (np.asarray(cfg.L, dtype=float) / n_links) / pitch
    m[:, :3, 3] = frames[:-1, :3, 3]
    return m


def ghost_kind(ghost) -> str:
    """``"none"``, ``"tip"`` (a point, e.g. motion capture) or ``"shape"`` (a Config)."""
    if ghost is None:
        return "none"
    if isinstance(ghost, kinematics.Config):
        return "shape"
    point = np.asarray(ghost, dtype=float)
    if point.shape != (3,):
        raise ValueError(
            f"ghost must be None, a Config or a tip position of shape (3,) [m], "
            f"got an array of shape {point.shape}"
        )
    return "tip"


# ------------------------------------------------------------------------ trail


class TipTrail:
    """The last ``length`` tip positions, newest first, kept ``step`` metres apart."""

    def __init__(self, length: int = 40, step: float = 1e-3) -> None:
        self.length = int(length)
        self.step = float(step)
        self._points = np.zeros((0, 3))
        #: How many tips the trail took since it was made or last cleared.
        self.n_pushed = 0

    def clear(self) -> None:
        """Forget every past position."""
        self._points = np.zeros((0, 3))
        self.n_pushed = 0

    def push(self, tip) -> np.ndarray:
        """Add ``tip`` (3,) [m] if it moved ``step`` from the newest; return all (k, 3)."""
        tip = np.asarray(tip, dtype=float).reshape(1, 3)
        if len(self._points):
            move = tip[0] - self._points[0]
            # the distance, as np.linalg.norm takes it; NaN (no distance) is no move either
            if not np.sqrt(move @ move) >= self.step:
                return self._points
        self._points = np.concatenate([tip, self._points])[: self.length]
        self.n_pushed += 1
        return self._points

    @property
    def points(self) -> np.ndarray:
        """The kept positions (k, 3) [m], newest first, k ≤ length."""
        return self._points


# ------------------------------------------------------------------------ scene


CAMERA_FOV = 40.0
"""The camera's vertical field of view [deg] (meshcat's own is 75°): a longer lens, seen
from further away, draws the tube with less perspective."""
CAMERA_DISTANCE = 2.3
"""The camera sits this many rest lengths from the middle of the tube: the tube, its base
and a bend fill the height of the 3D view."""
CAMERA_AZIMUTH = np.radians(-20.0)
"""Where the camera stands around the tube [rad] from +x: nearly along +x, so that a bend
toward tendon 1 (φ = 90°, the first slider's) is seen side-on, turned enough to show depth."""
CAMERA_ELEVATION = np.radians(12.0)
"""How far above the middle of the tube the camera looks from [rad]."""


def camera_position(distance: float) -> list[float]:
    """The camera's place [m] at ``distance`` from the point it orbits, in meshcat's
    y-up camera frame (its x, y, z are the rig's x, z, −y)."""
    c, s = np.cos(CAMERA_ELEVATION), np.sin(CAMERA_ELEVATION)
    x, y, z = c * np.cos(CAMERA_AZIMUTH), c * np.sin(CAMERA_AZIMUTH), s
    return [float(distance * x), float(distance * z), float(-distance * y)]


class ManipulatorScene:
    """Static meshcat commands and per-frame transforms of the manipulator.

    Parameters
    ----------
    pattern : fabrication.YoshimuraPattern, optional
        The tube whose folded unit is drawn (``unit_mesh()`` at rest, rings of ``h0``).
        Default: ``YoshimuraPattern()``. One unit is drawn per link of ``geometry``.
    geometry : ManipulatorGeometry, optional
        Dimensions for the kinematics (d, n_links, rest length); the paper's defaults.
    style : ViewerStyle, optional
        Colours and sizes.
    unit_mesh : (vertices (V, 3) [m], faces (F, 3) int), optional
        Instead of ``pattern``: any unit with a ring band of ``ring_height`` [m] at each
        end, axis along z (see :func:`split_unit_mesh`).
    ring_height : float, optional
        With ``unit_mesh``: the height of its ring bands [m].

    Attributes
    ----------
    paths : tuple of str
        The moving nodes, in the order of the rows of :meth:`transforms`.
    rows, ring : (vertices, faces)
        The unit's folds and one ring band, as drawn.
    pitch : float
        Ring-to-ring height of the unit mesh [m]; each unit is stretched from it to L/n.
    """

    def __init__(
        self,
        pattern=None,
        geometry: ManipulatorGeometry | None = None,
        style: ViewerStyle | None = None,
        *,
        unit_mesh=None,
        ring_height: float | None = None,
    ) -> None:
        self.geometry = ManipulatorGeometry() if geometry is None else geometry
        self.style = ViewerStyle() if style is None else style
        if unit_mesh is None:
            if pattern is None:
                from origami_lab.fabrication import YoshimuraPattern  # late: heavy, optional

                pattern = YoshimuraPattern()  # one unit is drawn per link, whatever n_units
            unit_mesh, ring_height = pattern.unit_mesh(), pattern.h0
        elif pattern is not None or ring_height is None:
            raise ValueError("give either pattern, or unit_mesh with its ring_height [m]")
        self.rows, self.ring, self.pitch = split_unit_mesh(*unit_mesh, ring_height)
        self.ring_height = float(ring_height)
        #: Largest distance [m] of the tube's surface from its axis.
        self.outer_radius = float(np.hypot(*self.rows[0][:, :2].T).max())
        n = self.geometry.n_links
        k = self.style.trail_length
        groups = {
            "units": [f"{ROOT}/units/{j}" for j in range(1, n + 1)],
            "rings": [f"{ROOT}/rings/{j}" for j in range(1, n + 1)],  # ring 0 is fixed
            "tendons": [
                f"{ROOT}/tendons/{t + 1}/{j}"
                for t in range(self.geometry.n_tendons)
                for j in range(1, n + 1)
            ],
            "tip": [f"{ROOT}/tip"],
            "trail": [f"{ROOT}/trail/{i}" for i in range(k)],
            "ghost_links": [f"{ROOT}/ghost/shape/links/{j}" for j in range(1, n + 1)],
            "ghost_rings": [f"{ROOT}/ghost/shape/rings/{j}" for j in range(1, n + 1)],
            "ghost_tip": [f"{ROOT}/ghost/tip"],
        }
        self.paths: tuple[str, ...] = tuple(p for g in groups.values() for p in g)
        self._last_trail: tuple[np.ndarray, np.ndarray] | None = None  # (points, rows)
        # the tendon holes in a ring's frame, homogeneous (n_tendons, 4)
        self._holes = np.column_stack(
            [
                self._base_holes(),
                np.zeros(self.geometry.n_tendons),
                np.ones(self.geometry.n_tendons),
            ]
        )
        self._slices = {}
        start = 0
        for name, g in groups.items():
            self._slices[name] = slice(start, start + len(g))
            start += len(g)

    # -- static part ---------------------------------------------------------------

    def static_commands(self) -> list[dict]:
        """Every meshcat command (lowered dicts) that builds the scene, in order.

        Sent once to each new browser; after them only transforms change (and the
        ghost's visibility, see :meth:`ghost_commands`).
        """
        s, g = self.style, self.geometry
        cmds = [*self._view_commands()]
        cmds += self._base_commands()
        unit = mg.TriangularMeshGeometry(*self.rows)
        unit_mat = _material(s.unit_color, s.unit_opacity)
        ring = mg.TriangularMeshGeometry(*self.ring)
        ring_mat = _material(s.ring_color)
        cmds.append(_set_object(f"{ROOT}/rings/0", ring, ring_mat))
        segment = mg.TriangularMeshGeometry(*prism_mesh(8, s.tendon_radius))
        ghost_mat = _material(s.ghost_color, s.ghost_opacity)
        ghost_link = mg.TriangularMeshGeometry(*prism_mesh(8, 1.5e-3))
        r = self.outer_radius
        ghost_ring = mg.TriangularMeshGeometry(*annulus_mesh(48, r + 2e-3, r + 3.5e-3, 1e-3))
        for path in self._group("units"):
            cmds.append(_set_object(path, unit, unit_mat))
        for path in self._group("rings"):
            cmds.append(_set_object(path, ring, ring_mat))
        tendon_mats = [_material(c) for c in s.tendon_colors]
        for i, path in enumerate(self._group("tendons")):
            cmds.append(
                _set_object(path, segment, tendon_mats[(i // g.n_links) % len(tendon_mats)])
            )
        sphere = mg.Sphere(1.0)
        cmds.append(_set_object(f"{ROOT}/tip", sphere, _material(s.tip_color)))
        for i, path in enumerate(self._group("trail")):
            fade = 1.0 - i / s.trail_length
            cmds.append(_set_object(path, sphere, _material(0x7B2FBE, 0.15 + 0.75 * fade)))
        for path in self._group("ghost_links"):
            cmds.append(_set_object(path, ghost_link, ghost_mat))
        for path in self._group("ghost_rings"):
            cmds.append(_set_object(path, ghost_ring, ghost_mat))
        cmds.append(_set_object(f"{ROOT}/ghost/tip", sphere, ghost_mat))
        cmds += self.ghost_commands("none")
        return cmds

    def ghost_commands(self, kind: str) -> list[dict]:
        """Visibility commands for a ghost of ``kind`` (see :func:`ghost_kind`)."""
        return [
            SetProperty("visible", kind != "none", _path(f"{ROOT}/ghost")).lower(),
            SetProperty("visible", kind == "shape", _path(f"{ROOT}/ghost/shape")).lower(),
        ]

    def _group(self, name: str) -> tuple[str, ...]:
        return self.paths[self._slices[name]]

    def _view_commands(self) -> list[dict]:
        s = self.style
        reach = self._reach()
        box_h = s.motor_box[2]
        cmds = [
            SetProperty("top_color", list(s.background[0]), _path("/Background")).lower(),
            SetProperty("bottom_color", list(s.background[1]), _path("/Background")).lower(),
            # meshcat's own grid is 20 m in 0.5 m squares, too coarse for a 0.17 m tube:
            # hide it, draw a 0.3 m table in 20 mm squares under the motor box instead.
            SetProperty("visible", False, _path("/Grid")).lower(),
            SetProperty("visible", False, _path("/Axes")).lower(),
            _set_object(
                f"{ROOT}/table",
                *grid_lines(0.3, 0.02),
                transform=_scaled(1.0, [0, 0, -box_h - 0.004]),
                kind="LineSegments",
            ),
            # meshcat's orbit controls look at the world's origin, whatever moves the
            # camera: lower the whole drawing so that the middle of the tube is there.
            # (Its nodes keep their own transforms, in the rig's base frame.)
            SetTransform(_scaled(1.0, [0, 0, -0.5 * reach]), _path(ROOT)).lower(),
            SetProperty("fov", CAMERA_FOV, _path("/Cameras/default/rotated/<object>")).lower(),
            SetProperty(
                "position",
                camera_position(CAMERA_DISTANCE * reach),
                _path("/Cameras/default/rotated/<object>"),
            ).lower(),
        ]
        return cmds

    def _base_commands(self) -> list[dict]:
        s, g = self.style, self.geometry
        bx, by, bz = s.motor_box
        plate_t = 4e-3
        plate_z = -self.ring_height / 2 - plate_t  # under ring 0
        cmds = [
            _set_object(
                f"{ROOT}/base/plate",
                mg.TriangularMeshGeometry(*prism_mesh(48, self.outer_radius + 8e-3, plate_t)),
                _material(0x6B7078),
                transform=_scaled(1.0, [0, 0, plate_z]),
            ),
            _set_object(
                f"{ROOT}/base/motor_box",
                mg.Box([bx, by, bz]),
                _material(0x55606E),
                transform=_scaled(1.0, [0, 0, plate_z - bz / 2]),
            ),
        ]
        # The tendons leave the base holes for the pulleys in the box.
        holes = np.column_stack([self._base_holes(), np.zeros(g.n_tendons)])
        below = holes * [1, 1, 0] + [0, 0, plate_z - 1e-3]
        lead = mg.TriangularMeshGeometry(*prism_mesh(8, s.tendon_radius))
        ends = segment_transforms(below, holes)
        for t in range(g.n_tendons):
            cmds.append(
                _set_object(
                    f"{ROOT}/base/leads/{t + 1}",
                    lead,
                    _material(s.tendon_colors[t % len(s.tendon_colors)]),
                    transform=ends[t],
                )
            )
        return cmds

    def _reach(self) -> float:
        """Height [m] the camera frames: the tube at rest."""
        return self.geometry.rest_length

    def _base_holes(self) -> np.ndarray:
        """(n_tendons, 2) tendon holes [m] in the base plate."""
        return self.geometry.tendon_holes

    # -- moving part ---------------------------------------------------------------

    def check_config(self, cfg, what: str = "cfg") -> kinematics.Config:
        """``cfg`` as this scene draws it, checked: one module's Config of floats."""
        return _scalar_config(cfg, what)

    def tip(self, cfg: kinematics.Config) -> np.ndarray:
        """Tip position (3,) [m] of the n-link model, eq. (2)."""
        return kinematics.tip_position(_scalar_config(cfg, "cfg"), self.geometry.n_links)

    def transforms(self, cfg: kinematics.Config, ghost=None, trail=None) -> np.ndarray:
        """Transforms of every moving node, shape (len(paths), 4, 4), for one frame.

        Parameters
        ----------
        cfg : Config
            The shape to draw (scalars): arc length L [m], direction φ, angle θ [rad].
        ghost : Config, array (3,), or None
            A second shape, a tip position [m], or nothing (its nodes keep any pose).
        trail : array (k, 3), optional
            Past tip positions [m], newest first (:class:`TipTrail`); k ≤ trail_length.
            Default: all at the tip.
        """
        m, tip = self.frame(cfg, ghost)
        self.put_trail(m, tip, trail)
        return m

    def put_trail(self, m: np.ndarray, tip, trail=None) -> None:
        """Fill the trail's rows of a :meth:`frame` ``m`` (trail as in :meth:`transforms`)."""
        m[self._slices["trail"]] = self._trail_transforms(tip, trail)

    def frame(self, cfg: kinematics.Config, ghost=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`transforms` without the trail (its rows left at zero), and the tip (3,) [m].

        One frame costs one :func:`~origami_lab.kinematics.backbone` of 2n links (for the
        estimate and a ghost shape together): its even frames, with their origins pushed
        out by 1/cos(θ/4n), are the n-link backbone's (frame j of either turns by jθ/n,
        and the n-link origins lie that much further out along the same rays, eq. (2));
        its odd frames turn the units. ``tests/test_viewer.py`` holds this to the
        function-by-function composition.
        """
        cfg = _scalar_config(cfg, "cfg")
        kind = ghost_kind(ghost)
        n = self.geometry.n_links
        shapes = [cfg, _scalar_config(ghost, "ghost")] if kind == "shape" else [cfg]
        both = kinematics.Config(*(np.array(x) for x in zip(*shapes, strict=True)))
        fine = kinematics.backbone(both, 2 * n)  # (1 or 2, 2n + 1, 4, 4)
        frames = fine[:, ::2].copy()
        frames[..., :3, 3] /= np.cos(both.theta / (4 * n))[:, None, None]
        m = self._still_rows.copy()
        est = frames[0]
        tip = est[-1, :3, 3].copy()
        units = fine[0, 1::2].copy()  # turned like link j, (2j − 1)θ/(2n)
        units[:, :3, 2] *= (cfg.L / n) / self.pitch
        units[:, :3, 3] = est[:-1, :3, 3]
        m[self._slices["units"]] = units
        m[self._slices["rings"]] = est[1:]
        # the tendons' segments (tendon-major, as the paths), and the ghost's links after them
        holes = (est @ self._holes.T)[:, :3, :].transpose(2, 0, 1)  # (tendon, n+1, 3)
        starts, ends = [holes[:, :-1].reshape(-1, 3)], [holes[:, 1:].reshape(-1, 3)]
        if kind == "shape":
            origins = frames[1, :, :3, 3]
            starts.append(origins[:-1])
            ends.append(origins[1:])
        seg = segment_transforms(np.concatenate(starts), np.concatenate(ends))
        n_seg = self.geometry.n_tendons * n
        m[self._slices["tendons"]] = seg[:n_seg]
        m[self._slices["tip"], :3, 3] = tip
        ghost_tip = tip
        if kind == "shape":
            m[self._slices["ghost_links"]] = seg[n_seg:]
            m[self._slices["ghost_rings"]] = frames[1, 1:]
            ghost_tip = origins[-1]
        elif kind == "tip":
            ghost_tip = np.asarray(ghost, dtype=float)
        m[self._slices["ghost_tip"], :3, 3] = ghost_tip
        return m, tip

    @cached_property
    def _still_rows(self) -> np.ndarray:
        """What every :meth:`frame` starts from: the rows a frame does not move (a hidden
        ghost's identities), the tip's and the ghost tip's scale (their :func:`translations`
        but for the place), the trail's rows at zero."""
        m = np.zeros((len(self.paths), 4, 4))
        m[self._slices["ghost_links"]] = np.eye(4)
        m[self._slices["ghost_rings"]] = np.eye(4)
        m[self._slices["tip"]] = translations(np.zeros(3), self.style.tip_radius)
        m[self._slices["ghost_tip"]] = translations(np.zeros(3), 1.4 * self.style.tip_radius)
        return m

    def page_layout(self) -> dict | None:
        """What the page needs to compute a frame from a configuration itself, or None.

        The fixed parameters of :meth:`frame` and :meth:`put_trail`, sent once with the
        layout (:func:`~origami_lab.viewer.page.layout_message`) so that each update is a
        config frame (:func:`~origami_lab.viewer.page.pack_config`) from which the page's
        ``scene.js`` computes every transform: the links of each module (``modules``;
        one here), ``pitch`` [m], the plate between modules and where it is drawn
        (``plate_thickness``, ``plate_lift`` [m]; none here), the tendon ``holes`` in a
        ring's frame [m] and the module each ends on (``tendon_module``), the tip's and the
        ghost tip's radii [m] (the still rows' scales), the trail's radii [m] (newest
        first), and the ``slices`` of :attr:`paths` that each group of nodes takes,
        ``[first, end)``.
        """
        still = self._still_rows
        return {
            "modules": [self.geometry.n_links],
            "pitch": self.pitch,
            "plate_thickness": 0.0,
            "plate_lift": 0.0,
            "holes": self._holes[:, :2].tolist(),
            "tendon_module": [0] * self.geometry.n_tendons,
            "tip_radius": float(still[self._slices["tip"]][0, 0, 0]),
            "ghost_tip_radius": float(still[self._slices["ghost_tip"]][0, 0, 0]),
            "trail_radii": self._trail_radii().tolist(),
            "slices": {name: [sl.start, sl.stop] for name, sl in self._slices.items()},
        }

    def _trail_radii(self) -> np.ndarray:
        """Radii [m] of the trail's spheres, newest first: older is smaller."""
        k = self.style.trail_length
        return self.style.tip_radius * (0.8 - 0.5 * np.arange(k) / k)

    def _trail_transforms(self, tip, trail) -> np.ndarray:
        k = self.style.trail_length
        pts = np.asarray(tip, dtype=float)[None] if trail is None else np.asarray(trail, float)
        last = self._last_trail
        if last is not None and last[0].shape == pts.shape and (last[0] == pts).all():
            return last[1]  # the tip moved less than trail_step: the trail stands still
        if pts.ndim != 2 or pts.shape[1] != 3 or not 0 < len(pts) <= k:
            raise ValueError(f"trail must have shape (1…{k}, 3) [m], got {pts.shape}")
        # Slots past the kept points wait, hidden inside the oldest one.
        filled = np.vstack([pts, np.repeat(pts[-1:], k - len(pts), axis=0)])
        out = translations(filled, self._trail_radii())
        self._last_trail = (pts.copy(), out)
        return out


# ------------------------------------------------------------------------ helpers


def _scalar_config(cfg, what: str) -> kinematics.Config:
    """``cfg`` as a Config of three floats, checked as the kinematics check it: L > 0 m,
    φ finite, θ ≥ 0 rad, all finite."""
    try:
        values = [float(np.asarray(x)) for x in cfg]
    except (TypeError, ValueError) as err:
        raise ValueError(f"{what} must be a Config of scalars (one shape), got {cfg!r}") from err
    if len(values) != 3 or not 0 < values[0] < np.inf:
        raise ValueError(f"{what} must be a Config with L > 0 m, got {cfg!r}")
    if not np.isfinite(values[1]):
        raise ValueError(f"{what} must be a Config with a finite φ [rad], got {cfg!r}")
    if not 0 <= values[2] < np.inf:
        raise ValueError(f"{what} must be a Config with θ ≥ 0 rad, finite, got {cfg!r}")
    return kinematics.Config(*values)


def _path(p: str) -> Path:
    return Path(tuple(x for x in p.split("/") if x))


def _material(color: int, opacity: float = 1.0) -> mg.MeshPhongMaterial:
    return mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=opacity < 1)


def _set_object(path: str, geometry, material, transform=None, kind: str = "Mesh") -> dict:
    obj = mg.LineSegments(geometry, material) if kind == "LineSegments" else None
    cmd = SetObject(obj, path=_path(path)) if obj else SetObject(geometry, material, _path(path))
    cmd = cmd.lower()
    if transform is not None:
        # A static pose goes into the object's own matrix: no separate command to replay.
        cmd["object"]["object"]["matrix"] = list(np.asarray(transform, float).T.flatten())
    return cmd


def _scaled(scale: float, translation) -> np.ndarray:
    return translations(np.asarray(translation, dtype=float), scale)
