"""The folded surface of the tube: 3D mesh of a unit or the whole tube, edge lengths and
the mountain/valley assignment read off it."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from origami_lab.fabrication.pattern import YoshimuraPattern, _Key


def _xyz(pat: YoshimuraPattern, keys: list[_Key], levels, beta_per_unit: np.ndarray) -> np.ndarray:
    """Implements :meth:`YoshimuraPattern._xyz` (documented there)."""
    n = pat.n_sides
    # height of each level: rings keep h0, each row rises h1 sin β of its unit
    z, unit = [0.0], 0
    for i in range(1, len(levels)):
        if levels[i - 1][0] == "R" and levels[i][0] == "R":
            dz = pat.h0
        else:
            dz = pat.h1 * math.sin(beta_per_unit[unit])
        if levels[i][0] == "R" and levels[i - 1][0] == "M":
            unit += 1
        z.append(z[-1] + dz)
    half3 = pat._half_angles[1]
    out = np.empty((len(keys), 3))
    for row, (level, tag, k) in enumerate(keys):
        phi = np.pi / 2 + 2 * np.pi * (k % n) / n
        if tag == "A":
            j = sum(1 for lv in levels[:level] if lv[0] == "M")
            r, phi = pat.mid_radius(beta_per_unit[j]), phi + np.pi / n
        else:
            r, phi = pat.ring_radius, phi + (half3 if tag == "C+" else -half3)
        out[row] = (r * math.cos(phi), r * math.sin(phi), z[level])
    return out


def _mesh(pat: YoshimuraPattern, levels, beta_per_unit):
    n = pat.n_sides
    panels = pat._panels(levels)
    keys = sorted({(lv, t, k % n) for p in panels for (lv, t, k) in p})
    index = {key: i for i, key in enumerate(keys)}
    faces = []
    for p in panels:  # fan-triangulate; panels are convex
        ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
        faces += [(ids[0], ids[j], ids[j + 1]) for j in range(1, len(ids) - 1)]
    return pat._xyz(keys, levels, beta_per_unit), np.array(faces, dtype=int), keys


def unit_mesh(pat: YoshimuraPattern, fold_angle=None) -> tuple[np.ndarray, np.ndarray]:
    """Implements :meth:`YoshimuraPattern.unit_mesh` (documented there)."""
    beta = pat.rest_fold_angle if fold_angle is None else fold_angle
    beta = np.full(1, float(pat._fold(beta)))
    v, f, _ = pat._mesh(pat._unit_levels(), beta)
    return v, f


def tube_mesh(pat: YoshimuraPattern, fold_angle=None) -> tuple[np.ndarray, np.ndarray]:
    """Implements :meth:`YoshimuraPattern.tube_mesh` (documented there)."""
    beta = pat.rest_fold_angle if fold_angle is None else fold_angle
    beta = np.broadcast_to(pat._fold(beta), (pat.n_units,))
    v, f, _ = pat._mesh(pat._levels(), beta)
    return v, f


def _unit_levels(pat: YoshimuraPattern):
    return [
        ("R", 0.0),
        ("R", pat.h0),
        ("M", pat.h0 + pat.h1),
        ("R", pat.h0 + 2 * pat.h1),
        ("R", 2 * pat.h0 + 2 * pat.h1),
    ]


def unit_edges(pat: YoshimuraPattern, fold_angle=None) -> dict[str, np.ndarray]:
    """Implements :meth:`YoshimuraPattern.unit_edges` (documented there)."""
    levels = pat._unit_levels()
    beta = pat.rest_fold_angle if fold_angle is None else fold_angle
    v, _, keys = pat._mesh(levels, np.full(1, float(pat._fold(beta))))
    n = pat.n_sides
    index = {key: i for i, key in enumerate(keys)}
    out: dict[str, list] = {}
    for p in pat._panels(levels):
        flat = [pat._flat_xy(key, levels) for key in p]
        ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
        m = len(p)
        pairs = [(i, (i + 1) % m) for i in range(m)] + [(0, j) for j in range(2, m - 1)]
        for i, j in pairs:
            role = pat._role(p[i], p[j], len(levels)) if (j - i) % m in (1, m - 1) else "panel"
            lengths = (
                math.dist(flat[i], flat[j]),
                float(np.linalg.norm(v[ids[i]] - v[ids[j]])),
            )
            out.setdefault(role, []).append(lengths)
    return {role: np.array(rows) for role, rows in out.items()}


def fold_kinds(pat: YoshimuraPattern) -> dict[str, str]:
    """Implements :meth:`YoshimuraPattern.fold_kinds` (documented there)."""
    levels = pat._unit_levels()
    v, _, keys = pat._mesh(levels, np.full(1, pat.rest_fold_angle))
    n = pat.n_sides
    index = {key: i for i, key in enumerate(keys)}
    edge_faces: dict[frozenset, list] = {}
    for p in pat._panels(levels):
        ids = [index[(lv, t, k % n)] for (lv, t, k) in p]
        pts = v[ids]
        normal = np.cross(pts[1] - pts[0], pts[2] - pts[0])
        for i in range(len(p)):
            a, b = p[i], p[(i + 1) % len(p)]
            e = frozenset({(a[0], a[1], a[2] % n), (b[0], b[1], b[2] % n)})
            edge_faces.setdefault(e, []).append((normal, pts, pat._role(a, b, len(levels))))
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
