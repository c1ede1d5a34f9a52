"""Drawings of the pattern on matplotlib axes: the sheet as the laser sees it
(:func:`plot`) and one folded unit with its tendons (:func:`plot_unit`). Each returns its
matplotlib Figure (the kit's convention, :mod:`origami_lab.plots`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from origami_lab.fabrication._units import MM

if TYPE_CHECKING:
    from origami_lab.fabrication.pattern import YoshimuraPattern


def plot(pat: YoshimuraPattern, ax=None):
    """Implements :meth:`YoshimuraPattern.plot` (documented there)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Polygon, Rectangle

    if ax is None:
        _, ax = plt.subplots(figsize=(9, 9 * pat.sheet.height / pat.sheet.width))
    ax.add_patch(
        Rectangle(
            (0, 0),
            pat.sheet.width / MM,
            pat.sheet.height / MM,
            fill=False,
            edgecolor="0.7",
            linestyle=":",
        )
    )
    style = {
        "mountain": {"color": "k", "lw": 0.8},
        "valley": {"color": "k", "lw": 0.8, "ls": (0, (3, 2))},
    }
    for op, items in pat._operations().items():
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
    ax.set_xlim(0, pat.sheet.width / MM)
    ax.set_ylim(0, pat.sheet.height / MM)
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{pat.n_units} units on {pat.sheet}: red cut, black mountain, dashed valley")
    return ax.figure


def plot_unit(pat: YoshimuraPattern, fold_angle=None, ax=None):
    """Implements :meth:`YoshimuraPattern.plot_unit` (documented there)."""
    import matplotlib.pyplot as plt

    if ax is None:
        ax = plt.figure(figsize=(5, 4)).add_subplot(projection="3d")
    beta = pat.rest_fold_angle if fold_angle is None else fold_angle
    v, f = pat.unit_mesh(beta)
    v = v / MM
    ax.plot_trisurf(
        v[:, 0], v[:, 1], v[:, 2], triangles=f, color="w", edgecolor="k", linewidth=0.4, alpha=0.55
    )  # see-through, so that the tendons inside show
    for x, y in pat.tendon_hole_positions[:, :2] / MM:  # straight up through the holes
        ax.plot([x, x], [y, y], [0, v[:, 2].max()], color="r", lw=2.5, zorder=10)
    ax.set_box_aspect(np.ptp(v, axis=0))
    ax.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]", title=f"β = {np.degrees(beta):.0f}°")
    return ax.figure
