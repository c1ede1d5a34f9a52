import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from origami_lab import kinematics
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.kinematics import tendon_paths
from origami_lab.plots import draw_manipulator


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
