"""Matplotlib drawings shared by the notebooks (mm and degrees on the axes), and the kit's
one plotting convention.

**Every plot returns the matplotlib Figure it drew on.** A drawing of one panel takes
``ax=`` (draw into a student's own layout; the figure of that axes is returned), a drawing
of several panels takes ``fig=`` (a Figure or SubFigure to fill, returned); without them it
makes a new figure. A Figure is what every result can return, whether it has one panel
(:meth:`YoshimuraPattern.plot <origami_lab.fabrication.YoshimuraPattern.plot>`,
:func:`~origami_lab.mocap.plot_paths`) or four (:meth:`Trajectory.plot
<origami_lab.reconstruction.Trajectory.plot>`, Fig. 5B's
:func:`~origami_lab.mocap.plot_path_vs_take`); it is what a notebook shows and what a
report saves (``plot(...).savefig(path)``); its panels are ``fig.axes``. In a notebook,
end the cell with ``plt.show()`` (a Figure as the cell's last value is shown twice).
Only :func:`tendon_legend`, which annotates a drawing rather than drawing a result,
returns its Legend (as matplotlib's ``legend``). ``tests/test_plots.py`` checks every
public plot of the library against this.

The tendons are drawn in :data:`TENDON_COLOURS` (:func:`tendon_colour` for tendon i of
any count).
"""

from __future__ import annotations

import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.kinematics import tendon_paths

TENDON_COLOURS = (
    "tab:red", "tab:green", "tab:blue",  # module 1 (the paper's three)
    "tab:orange", "tab:purple", "tab:cyan",  # module 2 of a stack
    "tab:brown", "tab:pink", "tab:olive",  # module 3
)  # fmt: skip
"""The tendons' colours in every figure, in the live plot and in the 3D view
(:data:`origami_lab.viewer.stack.STACK_TENDON_COLORS` holds the same as hex), tendon 1
first."""


def tendon_colour(i: int) -> str:
    """The colour of tendon ``i + 1`` (0-based ``i``), for any number of tendons."""
    return TENDON_COLOURS[i % len(TENDON_COLOURS)]


def draw_manipulator(
    ax,
    cfg: kinematics.Config,
    geometry: ManipulatorGeometry | None = None,
    *,
    alpha: float = 1.0,
    label: str | None = None,
):
    """Draw the backbone, its link discs and the tendons on a 3D axis, in mm.

    Returns the axis's matplotlib Figure (the kit's convention, see the module).
    """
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
        ax.plot(*paths[:, t].T, color=tendon_colour(t), lw=1.5, alpha=alpha)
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
    return ax.figure


def tendon_legend(where, geometry: ManipulatorGeometry | None = None, **kwargs):
    """Add a legend of the tendon colours to an axis or a figure; returns the legend.

    Each entry names the tendon and its angle from +x (``geometry.tendon_angles``), in
    the colours :func:`draw_manipulator` draws them in. ``kwargs`` go to ``legend``
    (``loc``, ``ncol``, ``fontsize`` …).
    """
    import matplotlib.lines as mlines

    g = ManipulatorGeometry() if geometry is None else geometry
    handles = [mlines.Line2D([], [], color=tendon_colour(i), lw=2) for i in range(g.n_tendons)]
    labels = [
        f"tendon {i + 1} ({np.degrees(beta) % 360:.0f}°)" for i, beta in enumerate(g.tendon_angles)
    ]
    return where.legend(handles, labels, **kwargs)
