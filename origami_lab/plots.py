"""Matplotlib drawings shared by the notebooks (mm and degrees on the axes)."""

from __future__ import annotations

import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.kinematics import tendon_paths

TENDON_COLOURS = ("tab:red", "tab:green", "tab:blue")


def draw_manipulator(
    ax,
    cfg: kinematics.Config,
    geometry: ManipulatorGeometry | None = None,
    *,
    alpha: float = 1.0,
    label: str | None = None,
) -> None:
    """Draw the backbone, its link discs and the three tendons on a 3D axis, in mm."""
    g = ManipulatorGeometry() if geometry is None else geometry
    frames = kinematics.backbone(cfg, g.n_links)
    mm = 1e3
    spine = frames[:, :3, 3] * mm
    ax.plot(*spine.T, "k-o", ms=3, alpha=alpha, label=label)
    ring = np.linspace(0, 2 * np.pi, 49)
    circle = np.stack([g.d * np.cos(ring), g.d * np.sin(ring), 0 * ring, 1 + 0 * ring])
    for f in frames:
        ax.plot(*((f @ circle)[:3] * mm), color="0.6", lw=0.8, alpha=alpha)
    paths = tendon_paths(cfg, g) * mm
    for t in range(g.n_tendons):
        ax.plot(*paths[:, t].T, color=TENDON_COLOURS[t % len(TENDON_COLOURS)], lw=1.5, alpha=alpha)
    ax.scatter(*spine[-1], color="k", s=20, alpha=alpha)
    reach = (g.rest_length + g.d) * mm
    ax.set(
        xlim=(-reach / 2, reach / 2),
        ylim=(-reach / 2, reach / 2),
        zlim=(0, reach),
        xlabel="x [mm]",
        ylabel="y [mm]",
        zlabel="z [mm]",
    )
    ax.set_box_aspect((1, 1, 2))


def tendon_legend(where, geometry: ManipulatorGeometry | None = None, **kwargs):
    """Add a legend of the tendon colours to an axis or a figure; returns the legend.

    Each entry names the tendon and its angle from +x (``geometry.tendon_angles``), in
    the colours :func:`draw_manipulator` draws them in. ``kwargs`` go to ``legend``
    (``loc``, ``ncol``, ``fontsize`` …).
    """
    import matplotlib.lines as mlines

    g = ManipulatorGeometry() if geometry is None else geometry
    handles = [mlines.Line2D([], [], color=c, lw=2) for c in TENDON_COLOURS]
    labels = [
        f"tendon {i + 1} ({np.degrees(beta) % 360:.0f}°)" for i, beta in enumerate(g.tendon_angles)
    ]
    return where.legend(handles, labels, **kwargs)
