"""The viewer's scene of a stack of modules (issue 14): what it draws, where, and in a
real headless browser (a screenshot of two modules bent two ways)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import require, require_tool

from origami_lab import kinematics as k
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.viewer.headless import CHROMIUM_ARGS
from origami_lab.viewer.scene import ManipulatorScene
from origami_lab.viewer.stack import STACK_TENDON_COLORS, StackScene, StackViewer

G = ManipulatorGeometry()
S2 = StackGeometry.uniform(2)
TWO_WAYS = k.Config(np.array([0.14, 0.145]), np.array([np.pi / 4, -3 * np.pi / 4]),
                    np.array([0.7, 1.3]))  # fmt: skip
"""Module 1 bent one way, module 2 back the other: across the default camera's view."""


@pytest.fixture(scope="module")
def scene2():
    return StackScene(S2)


def _rows(scene, group):
    return scene._slices[group]


def test_stack_scene_has_every_modules_units_rings_tendons_and_the_plates(scene2):
    n = S2.n_links
    paths = scene2.paths
    assert sum(p.startswith("/origami/units/") for p in paths) == n == 10
    assert sum(p.startswith("/origami/rings/") for p in paths) == n
    assert sum(p.startswith("/origami/tendons/") for p in paths) == 6 * n
    assert [p for p in paths if p.startswith("/origami/plates/")] == ["/origami/plates/1"]
    assert len(set(paths)) == len(paths)
    assert scene2.style.tendon_colors == STACK_TENDON_COLORS
    m = scene2.transforms(TWO_WAYS)
    assert m.shape == (len(paths), 4, 4) and np.all(np.isfinite(m))
    # every transform a rotation times a diagonal scale (what meshcat can decompose)
    cols = m[:, :3, :3]
    gram = np.einsum("nij,nik->njk", cols, cols)
    off = gram - np.einsum("nii->ni", gram)[:, :, None] * np.eye(3)
    np.testing.assert_allclose(off, 0.0, atol=1e-12)


def test_a_one_module_stack_scene_draws_what_the_module_scene_draws():
    cfg = k.Config(0.15, 0.7, 0.6)
    one = ManipulatorScene(geometry=G).transforms(cfg)
    stack = StackScene(StackGeometry((G,)))
    assert stack.paths == ManipulatorScene(geometry=G).paths  # no plate
    got = stack.transforms(k.Config(*(np.array([x]) for x in cfg)))
    np.testing.assert_allclose(got, one, atol=1e-15)
    np.testing.assert_allclose(stack.tip(k.Config(*(np.array([x]) for x in cfg))),
                               ManipulatorScene(geometry=G).tip(cfg), atol=1e-15)  # fmt: skip


def test_the_upper_module_starts_on_the_plate_and_the_tendons_end_at_their_module(scene2):
    stack = StackGeometry.uniform(2, plate_thickness=0.004)
    scene = StackScene(stack)
    m = scene.transforms(TWO_WAYS)
    tops = k.stack_frames(TWO_WAYS, stack)
    frames = k.stack_backbone(TWO_WAYS, stack)
    units = m[_rows(scene, "units")]
    np.testing.assert_allclose(units[5, :3, 3], (tops[1] @ [0, 0, 0.004, 1])[:3], atol=1e-15)
    np.testing.assert_allclose(m[_rows(scene, "plates")][0], tops[1], atol=1e-15)
    np.testing.assert_allclose(m[_rows(scene, "rings")], frames[1:], atol=1e-15)
    np.testing.assert_allclose(m[_rows(scene, "tip")][0, :3, 3], tops[-1, :3, 3], atol=1e-15)
    seg = m[_rows(scene, "tendons")].reshape(6, 10, 4, 4)
    lengths = np.linalg.norm(seg[:, :, :3, 2], axis=-1)  # each segment's drawn length
    # module 1's tendons stop at its top; above it their segments are folded to nothing
    assert np.all(lengths[:3, 5:] < 1e-8) and np.all(lengths[:3, :5] > 1e-3)
    assert np.all(lengths[3:] > 1e-3)
    # and the lengths they draw are the routing's (chords of the arcs: a bit shorter)
    want = k.stack_config_to_tendons(TWO_WAYS, stack)
    np.testing.assert_allclose(lengths.sum(axis=1), want, rtol=2e-3)
    # the ghost of a stack follows its own backbone
    ghost = k.Config(np.array([0.15, 0.15]), np.array([0.0, 0.0]), np.array([0.3, 0.3]))
    g = scene.transforms(TWO_WAYS, ghost=ghost)
    np.testing.assert_allclose(g[_rows(scene, "ghost_rings")],
                               k.stack_backbone(ghost, stack)[1:], atol=1e-15)  # fmt: skip


def test_stack_scene_says_what_shape_it_needs(scene2):
    with pytest.raises(ValueError, match=r"fields of shape \(2,\) \(one per module\)"):
        scene2.transforms(k.Config(0.15, 0.0, 0.0))
    with pytest.raises(ValueError, match="L > 0"):
        scene2.transforms(k.Config(np.array([0.15, 0.0]), np.zeros(2), np.zeros(2)))


def test_stack_viewer_draws_the_tendon_lengths_solved_base_up():
    with StackViewer(S2) as viewer:
        assert viewer.config.L.tolist() == [G.rest_length] * 2  # at rest to begin with
        viewer.update_tendons(k.stack_config_to_tendons(TWO_WAYS, S2))
        np.testing.assert_allclose(viewer.config.theta, TWO_WAYS.theta, atol=1e-12)
        tip = k.stack_tip_position(TWO_WAYS, S2)
        np.testing.assert_allclose(viewer.transform("/origami/tip")[:3, 3], tip, atol=1e-12)
        assert "StackViewer of 2 modules" in repr(viewer)


# ------------------------------------------------------------------ in a browser


SCREENSHOT_DIR = "ORIGAMI_LAB_SCREENSHOTS"
"""Environment variable: a folder where the browser test also saves its screenshot."""


@pytest.mark.tool
def test_a_two_module_stack_in_the_browser_bent_two_ways(tmp_path):
    chromium = require_tool("chromium")["chromium"]
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:  # pragma: no cover - depends on the machine
        sync_playwright = None
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    from test_viewer_browser import assert_not_blank, node_matrix, pixels, wait_painted

    errors = []
    with StackViewer(S2) as viewer, sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path / "profile"), executable_path=chromium, args=list(CHROMIUM_ARGS),
            headless=True, viewport={"width": 800, "height": 600},
        )  # fmt: skip
        try:
            page = context.new_page()
            page.on("pageerror", lambda err: errors.append(str(err)))
            page.goto(viewer.url)
            # polled, not per animation frame: software WebGL on a loaded machine paints slowly
            wait = "n => window.origami && origami.frames > n"
            page.wait_for_function(wait, arg=0, polling=200, timeout=90_000)
            tree = page.evaluate(
                """() => {
                    const o = viewer.scene_tree.children["origami"];
                    const count = (n) => Object.keys(n.children).length;
                    return {units: count(o.children["units"]), rings: count(o.children["rings"]),
                            tendons: count(o.children["tendons"]),
                            plates: count(o.children["plates"])};
                }"""
            )
            assert tree == {"units": 10, "rings": 11, "tendons": 6, "plates": 1}
            wait_painted(page)
            straight = pixels(page)
            assert_not_blank(straight)
            n = page.evaluate("origami.frames")
            viewer.update(TWO_WAYS)
            viewer.clear_trail()
            page.wait_for_function(wait, arg=n, polling=200, timeout=90_000)
            for path in ("/origami/tip", "/origami/units/8", "/origami/tendons/5/9",
                         "/origami/plates/1"):  # fmt: skip
                page.wait_for_function(
                    """([p, x]) => {
                        let node = viewer.scene_tree;
                        for (const s of p.split("/").filter(s => s)) node = node.children[s];
                        node.object.updateMatrix();
                        return Math.abs(node.object.matrix.elements[12] - x) < 1e-6;
                    }""",
                    arg=[path, float(viewer.transform(path)[0, 3])],
                    polling=200,
                    timeout=30_000,
                )
                np.testing.assert_allclose(
                    node_matrix(page, path), viewer.transform(path), atol=1e-6
                )
            wait_painted(page, 5)
            shot = tmp_path / "stack_viewer.png"
            page.screenshot(path=str(shot))
            bent = pixels(page)
        finally:
            context.close()
    assert not errors, f"JavaScript errors in the page: {errors}"
    assert_not_blank(bent)
    changed = np.any(np.abs(bent - straight) > 30, axis=-1).mean()
    assert changed > 0.01, f"only {changed:.2%} of the pixels changed when the stack bent"
    # module 2's tendons (orange, purple, cyan) show in the picture, through the
    # translucent tube or in front of it (purple is too close to the tube's greys to count)
    orange = np.all(np.abs(bent - [0xFF, 0x7F, 0x0E]) < 60, axis=-1).sum()
    cyan = np.all(np.abs(bent - [0x17, 0xBE, 0xCF]) < 60, axis=-1).sum()
    assert orange + cyan > 20, (orange, cyan)
    if os.environ.get(SCREENSHOT_DIR):
        out = Path(os.environ[SCREENSHOT_DIR])
        out.mkdir(parents=True, exist_ok=True)
        shutil.copy(shot, out / shot.name)


def test_the_3d_view_draws_each_tendon_in_its_colour_in_the_figures():
    """One palette: tendon k is the same colour in the viewer, the plots and the live plot."""
    from matplotlib.colors import to_hex

    from origami_lab.plots import TENDON_COLOURS
    from origami_lab.viewer.plot import css_colour
    from origami_lab.viewer.scene import ViewerStyle

    hexes = [f"#{c:06x}" for c in STACK_TENDON_COLORS]
    assert hexes == [to_hex(c) for c in TENDON_COLOURS]
    assert hexes == [css_colour(c) for c in TENDON_COLOURS]
    assert ViewerStyle().tendon_colors == STACK_TENDON_COLORS[:3]
