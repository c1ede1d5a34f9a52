"""Drawings in mm, and the kit's one plotting convention: every plot returns its Figure."""

import ast
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pytest

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry, even_tendon_angles
from origami_lab.kinematics import tendon_paths
from origami_lab.plots import draw_manipulator, tendon_colour


def test_tendon_paths_start_at_the_holes_and_match_the_tendon_lengths():
    g = ManipulatorGeometry(n_links=60)
    cfg = kinematics.Config(0.16, 0.4, 0.6)
    paths = tendon_paths(cfg, g)
    np.testing.assert_allclose(paths[0, :, :2], g.tendon_holes, atol=1e-15)
    # A fine polyline through the holes is as long as the PCC tendon length l_i.
    polyline = np.linalg.norm(np.diff(paths, axis=0), axis=-1).sum(axis=0)
    np.testing.assert_allclose(polyline, kinematics.config_to_tendons(cfg, g.d), rtol=1e-3)


def test_draw_manipulator_draws_in_mm():
    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    draw_manipulator(ax, kinematics.Config(0.17, 0.0, 0.0))
    spine = ax.lines[0].get_data_3d()
    assert max(spine[2]) == 170.0
    plt.close(fig)


def test_tendon_legend_names_each_tendon_in_its_drawn_colour():
    from origami_lab.plots import TENDON_COLOURS, tendon_legend

    fig = plt.figure()
    ax = fig.add_subplot(projection="3d")
    draw_manipulator(ax, kinematics.Config(0.15, 1.0, 0.3))
    legend = tendon_legend(ax)
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels == ["tendon 1 (90°)", "tendon 2 (210°)", "tendon 3 (330°)"]
    drawn = [line.get_color() for line in ax.lines if line.get_color() in TENDON_COLOURS]
    assert [h.get_color() for h in legend.legend_handles] == drawn[:3]
    plt.close(fig)


# ------------------------------------------------- one convention: every plot returns a Figure

ROOT = Path(__file__).resolve().parents[1]
G = ManipulatorGeometry()


def _is_plot(fn: ast.FunctionDef) -> bool:
    """A public function or method that draws: named plot/plot_*/draw_*, or using matplotlib."""
    if fn.name.startswith("_"):
        return False
    if fn.name == "plot" or fn.name.startswith(("plot_", "draw_")):
        return True
    for node in ast.walk(fn):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        if any(n.startswith("matplotlib") for n in names):
            return True
    return False


def _library_plots() -> set[str]:
    """``module:function`` and ``module:Class.method`` of every public drawing in the library."""
    found = set()
    for path in sorted((ROOT / "origami_lab").rglob("*.py")):
        mod = ".".join(path.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
        if any(part.startswith("_") for part in mod.split(".")[1:]):
            continue  # private modules
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.FunctionDef) and _is_plot(node):
                found.add(f"{mod}:{node.name}")
            elif isinstance(node, ast.ClassDef) and not node.name.startswith("_"):
                found |= {
                    f"{mod}:{node.name}.{sub.name}"
                    for sub in node.body
                    if isinstance(sub, ast.FunctionDef) and _is_plot(sub)
                }
    return found


NOT_MATPLOTLIB = {
    "origami_lab.viewer.plot:plot_layout": "the browser's live plot: a layout of columns",
    "origami_lab.viewer.server:ViewerServer.plot_rows": "the browser's live plot: rows sent",
    "origami_lab.plots:tendon_legend": "annotates a drawing; returns its Legend, as matplotlib",
}


def _trajectory(n: int = 3):
    from origami_lab.reconstruction import Trajectory

    t = np.linspace(0.0, 4.0, 60)
    beta = np.asarray(even_tendon_angles(n))
    g = ManipulatorGeometry(tendon_angles=tuple(beta))
    lengths = g.rest_length - 4e-3 * (1 - np.cos(t[:, None] - beta))
    cfg = kinematics.tendons_to_config(lengths, g)
    ohms = 10.0 + 5.0 * lengths
    counts = np.round(ohms * 10).astype(int)
    return Trajectory(t, counts, ohms, ohms, lengths, cfg, kinematics.tip_position(cfg, g.n_links))


def _comparison(traj):
    from origami_lab import mocap
    from origami_lab.mocap.align import Registration

    fit = Registration(np.eye(3), np.zeros(3), n_used=len(traj.t))
    errors = mocap.path_errors(traj.tip, traj.tip + 1e-4)
    return mocap.Comparison(0.0, fit, errors, traj.t, traj.tip + 1e-4)


def _calls():
    """Each public drawing on small inputs: key → (where it draws: "ax", "ax3d" or "fig";
    call(where) with None for "make your own", or no None call when ``where`` is required)."""
    from origami_lab import calibration, fabrication, mocap
    from origami_lab.fabrication import plot as fabrication_plot
    from origami_lab.live_lab import plot_history

    traj = _trajectory()
    pattern = fabrication.YoshimuraPattern()
    cycles = 10 + np.sin(np.linspace(0, 2 * np.pi, 50)) + 0.01 * np.arange(4)[:, None]
    rep = calibration.repeatability(cycles)
    truth = {"t": traj.t, "lengths": traj.lengths, "tip": traj.tip}
    history = {
        "t": traj.t,
        "lengths": traj.lengths,
        "target": np.where(traj.t[:, None] < 1.0, np.nan, traj.lengths[-1]),  # set at 1 s
        "true_lengths": traj.lengths + 1e-4,
        "tip": traj.tip,
        "true_tip": traj.tip,
    }
    return {
        "origami_lab.calibration:Repeatability.plot": ("ax", lambda w: rep.plot(w)),
        "origami_lab.fabrication.pattern:YoshimuraPattern.plot": ("ax", pattern.plot),
        "origami_lab.fabrication.plot:plot": ("ax", lambda w: fabrication_plot.plot(pattern, w)),
        "origami_lab.fabrication.pattern:YoshimuraPattern.plot_unit": (
            "ax3d",
            lambda w: pattern.plot_unit(ax=w),
        ),
        "origami_lab.fabrication.plot:plot_unit": (
            "ax3d",
            lambda w: fabrication_plot.plot_unit(pattern, 0.3, w),
        ),
        "origami_lab.mocap.compare:plot_paths": (
            "ax3d",
            lambda w: mocap.plot_paths({"estimate": traj.tip}, ax=w),
        ),
        "origami_lab.mocap.compare:plot_tracked_length": (
            "fig",
            lambda w: mocap.plot_tracked_length(traj, 2, traj.t, traj.lengths[:, 1], fig=w),
        ),
        "origami_lab.mocap.compare:plot_path_vs_take": (
            "fig",
            lambda w: mocap.plot_path_vs_take(
                traj, _comparison(traj), motors=0 * traj.lengths, targets=traj.lengths, fig=w
            ),
        ),
        "origami_lab.reconstruction:Trajectory.plot": (
            "fig",
            lambda w: traj.plot(truth=truth, fig=w),
        ),
        "origami_lab.live_lab:plot_history": (
            "fig",
            lambda w: plot_history(history, fig=w),
        ),
        "origami_lab.plots:draw_manipulator": (
            "ax3d!",
            lambda w: draw_manipulator(w, kinematics.Config(0.15, 1.0, 0.3)),
        ),
    }


def test_every_public_plot_of_the_library_is_checked_here():
    """A new drawing must join the table of :func:`_calls` (or say why it is not one)."""
    assert _library_plots() - set(NOT_MATPLOTLIB) == set(_calls())


@pytest.mark.parametrize("key", sorted(_calls()))
def test_every_plot_returns_the_figure_it_drew_on(key):
    from matplotlib.figure import Figure

    kind, call = _calls()[key]
    if not kind.endswith("!"):  # it makes a figure of its own
        fig = call(None)
        try:
            assert isinstance(fig, Figure), f"{key} returned {type(fig).__name__}, not a Figure"
            assert fig.axes and any(ax.has_data() for ax in fig.axes)
        finally:
            plt.close(fig)
    own = plt.figure()
    try:
        where = own
        if kind != "fig":
            where = own.add_subplot(projection="3d" if kind.startswith("ax3d") else None)
        assert call(where) is own, f"{key} must return the figure of the axes it drew on"
        assert any(ax.has_data() for ax in own.axes)
    finally:
        plt.close(own)


def test_a_trajectory_plots_each_of_its_tendons():
    fig = _trajectory(4).plot()
    try:
        lengths_panel = fig.axes[1]
        colours = [line.get_color() for line in lengths_panel.get_lines()]
        assert colours == [tendon_colour(i) for i in range(4)]
        assert len(set(colours)) == 4
    finally:
        plt.close(fig)
