"""The viewer in a real headless browser: Debian's chromium driven by Playwright.

Three settings: the page served on loopback (a local Jupyter's inline IFrame loads it),
the same page through a real jupyter-server with jupyter-server-proxy at
``/proxy/<port>/``, and the self-contained HTML export opened from ``file://``.
Each test checks that meshcat's scene tree in the page holds the manipulator, that the
canvas is not blank, and that the view follows the configuration.
"""

from __future__ import annotations

import io
import socket
import time
from dataclasses import replace

import numpy as np
import pytest
from conftest import jupyter_server_process, record_mock_take, require, require_tool

from origami_lab import kinematics, loopback
from origami_lab.geometry import ManipulatorGeometry, StackGeometry
from origami_lab.viewer import ManipulatorViewer, ViewerServer, export_html
from origami_lab.viewer.headless import CHROMIUM_ARGS
from origami_lab.viewer.live import frame_html
from origami_lab.viewer.page import pack_config
from origami_lab.widgets import LabPanel

pytestmark = pytest.mark.tool

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None

BENT = kinematics.Config(0.155, 0.6, 0.8)
HUB_PREFIX = "/user/student/"
G = ManipulatorGeometry()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    chromium = require_tool("chromium")["chromium"]
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    with sync_playwright() as p:
        context = p.chromium.launch_persistent_context(
            str(tmp_path_factory.mktemp("chromium-profile")),
            executable_path=chromium,
            args=list(CHROMIUM_ARGS),
            headless=True,
            viewport={"width": 640, "height": 480},
        )
        yield context
        context.close()


@pytest.fixture
def page(browser):
    page = browser.new_page()
    errors = []
    page.on("pageerror", lambda err: errors.append(str(err)))
    yield page
    page.close()
    assert not errors, f"JavaScript errors in the page: {errors}"


def node_matrix(page, path: str) -> np.ndarray:
    """The 4x4 world-local matrix of a scene-tree node, read from meshcat in the page."""
    parts = [p for p in path.split("/") if p]
    flat = page.evaluate(
        """(parts) => {
            let node = viewer.scene_tree;
            for (const p of parts) { node = node.children[p]; if (!node) return null; }
            node.object.updateMatrix();
            return Array.from(node.object.matrix.elements);
        }""",
        parts,
    )
    assert flat is not None, f"no node {path} in the page's scene tree"
    return np.array(flat).reshape(4, 4).T  # three.js stores column-major


def scene_summary(page) -> dict:
    return page.evaluate(
        """() => {
            const o = viewer.scene_tree.children["origami"];
            const count = (n) => Object.keys(n.children).length;
            const mesh = o.children["units"].children["1"].children["<object>"].object;
            return {units: count(o.children["units"]), rings: count(o.children["rings"]),
                    tendons: count(o.children["tendons"]), base: count(o.children["base"]),
                    tip: "tip" in o.children, trail: count(o.children["trail"]),
                    unit_vertices: mesh.geometry.attributes.position.count};
        }"""
    )


def pixels(page) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(int)


def assert_not_blank(img: np.ndarray) -> None:
    colours = np.unique(img.reshape(-1, 3), axis=0)
    assert len(colours) > 200, f"canvas looks blank: only {len(colours)} colours"
    # The tube (pale PET, dark rings) stands out from the light background in the middle.
    h, w, _ = img.shape
    middle = img[h // 4 : 3 * h // 4, w // 4 : 3 * w // 4]
    assert middle.std() > 20


def wait_frames(page, more_than: int, timeout: float = 20_000) -> int:
    page.wait_for_function(f"window.origami && origami.frames > {more_than}", timeout=timeout)
    return page.evaluate("origami.frames")


def wait_painted(page, frames: int = 3) -> None:
    """Wait for the page to paint ``frames`` more animation frames (meshcat renders in its
    requestAnimationFrame loop), rather than sleeping and hoping a loaded machine kept up."""
    page.evaluate(
        """n => new Promise(done => {
            const step = () => (n-- > 0 ? requestAnimationFrame(step) : done());
            step();
        })""",
        frames,
    )


def check_live_viewer(page, viewer: ManipulatorViewer) -> None:
    n = wait_frames(page, 0)
    summary = scene_summary(page)
    assert summary == {
        "units": G.n_links,
        "rings": G.n_links + 1,
        "tendons": 3,
        "base": 3,
        "tip": True,
        "trail": viewer.scene.style.trail_length,
        "unit_vertices": len(viewer.scene.rows[0]),
    }
    wait_painted(page)
    before = pixels(page)
    assert_not_blank(before)
    viewer.update(BENT, ghost=kinematics.Config(0.16, 1.0, 0.6))
    wait_frames(page, n)
    for path in ("/origami/tip", "/origami/units/3", "/origami/tendons/2/4"):
        np.testing.assert_allclose(node_matrix(page, path), viewer.transform(path), atol=1e-6)
    page.wait_for_function(
        "viewer.scene_tree.children.origami.children.ghost.object.visible === true"
    )
    wait_painted(page)
    after = pixels(page)
    changed = np.any(np.abs(after - before) > 30, axis=-1).mean()
    assert changed > 0.01, f"only {changed:.2%} of the pixels changed when the tube bent"


def test_local_page_shows_and_follows_the_manipulator(page):
    with ManipulatorViewer() as viewer:
        page.goto(viewer.url)
        check_live_viewer(page, viewer)
        assert viewer.n_clients == 1


def test_page_reconnects_and_gets_the_current_scene_replayed(browser):
    with ManipulatorViewer() as viewer:
        viewer.update(BENT)
        first = browser.new_page()
        first.goto(viewer.url)
        wait_frames(first, 0)
        first.close()
        second = browser.new_page()  # a second client, after the scene moved
        second.goto(viewer.url)
        wait_frames(second, 0)
        path = "/origami/units/5"
        np.testing.assert_allclose(node_matrix(second, path), viewer.transform(path), atol=1e-6)
        second.close()


# ------------------------------------------- config frames: the page computes the scene


def node_matrices(page, paths) -> np.ndarray:
    """The matrices (N, 4, 4) of the scene-tree nodes ``paths``, as meshcat holds them
    (``scene_tree.find(...).object.matrix``, recomposed from its position, quaternion and
    scale as three.js draws it)."""
    flat = page.evaluate(
        """(paths) => paths.map(p => {
            const node = viewer.scene_tree.find(p.split("/").filter(x => x.length));
            node.object.updateMatrix();
            return Array.from(node.object.matrix.elements);
        })""",
        list(paths),
    )
    return np.array(flat).reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major in three.js


def assert_float32_close(page_m: np.ndarray, python_m: np.ndarray, what: str) -> None:
    """Equal within float32 rounding: 2⁻²³ of each entry, at least of 1 (a rotation's)."""
    err = np.abs(page_m - python_m)
    tol = 2.0**-23 * np.maximum(1.0, np.abs(python_m))
    bad = ~(err <= tol) & ~(np.isnan(page_m) & np.isnan(python_m))
    if bad.any():
        node, i, j = np.argwhere(bad)[0]
        raise AssertionError(
            f"{what}: {bad.sum()} entries differ beyond float32 rounding; first, node "
            f"{node} [{i}, {j}]: page {page_m[node, i, j]!r}, Python {python_m[node, i, j]!r}"
        )


def spread_of_configs(seed: int = 12):
    """Shapes for the page to draw: θ = 0, θ around the series thresholds of sinc (its
    argument crosses 1e-4 at θ = 2e-4·n/j in the page's n-link frames and 4e-3 = 4e-4·n in
    Python's 2n-link ones), large θ, φ all around and beyond ±π, with every kind of ghost."""
    rng = np.random.default_rng(seed)
    n = G.n_links
    thresholds = [2e-4, 2e-3, 4e-3, 4e-4 * n]
    near = [t * (1 + e) for t in thresholds for e in (-1e-9, 0.0, 1e-9)]
    thetas = [0.0, 1e-300, 1e-12, 1e-8, 1e-5, 1e-4, *near, 0.01, 0.3, 1.2, 2.0, 2.9, 3.1]
    thetas += list(rng.uniform(0, 2.5, 10))
    phis = [*np.linspace(-np.pi, np.pi, 9), 7.0, -20.0, 1e3, *rng.uniform(-4, 4, 8)]
    kinds = ["none", "shape", "tip"]
    out = []
    for i, theta in enumerate(thetas):
        phi = phis[i % len(phis)]
        L = rng.uniform(0.11, 0.17)
        kind = kinds[i % 3]
        ghost = {
            "none": None,
            "shape": kinematics.Config(rng.uniform(0.11, 0.17), -phi, thetas[-i - 1]),
            "tip": rng.uniform(-0.05, 0.05, 3) + np.array([0, 0, 0.15]),
        }[kind]
        out.append((kinematics.Config(L, phi, theta), ghost))
    out.append((kinematics.Config(0.15, 1.0, 0.5), np.array([0.01, np.nan, 0.15])))  # occluded
    return out


def draw_and_compare(page, viewer, cfg, ghost, what: str) -> None:
    """Update the viewer, wait until the page applied that frame, and compare every node."""
    n = page.evaluate("origami.frames")
    viewer.update(cfg, ghost)
    wait_frames(page, n)
    assert_float32_close(node_matrices(page, viewer.scene.paths), viewer.transforms, what)


def clear_and_wait(page, viewer) -> None:
    """Clear the viewer's trail and wait until the page has applied that frame."""
    viewer.clear_trail()
    page.wait_for_function(f"origami.scene.epoch === {viewer._trail_epoch}")


def test_the_page_computes_the_transforms_python_computes(page):
    """For a spread of shapes and ghosts, and a trail that moves, stands still, creeps by
    less than its step and is cleared, the page's nodes are the Python scene's transforms
    to float32 rounding, although only the configuration went to the page."""
    sent = []
    with ManipulatorViewer() as viewer:
        send = viewer._server.send_frame
        viewer._server.send_frame = lambda data: (sent.append(data), send(data))
        page.goto(viewer.url)
        wait_frames(page, 0)
        for k, (cfg, ghost) in enumerate(spread_of_configs()):
            draw_and_compare(page, viewer, cfg, ghost, f"shape {k}: {cfg}, ghost {ghost}")
        # A trail: a move of several tips ≥ trail_step apart, ...
        clear_and_wait(page, viewer)
        for k in range(12):
            cfg = kinematics.Config(0.15, 0.4 * k, 0.05 * k)
            draw_and_compare(page, viewer, cfg, None, f"trail move {k}")
        assert len(viewer._trail.points) == 13  # and the tip of the clear
        # ... a tube creeping by less than the step (new frames, no new tip in the trail),
        for k in range(3):
            cfg = kinematics.Config(0.15 + 1e-5 * (k + 1), 0.4 * 11, 0.05 * 11)
            draw_and_compare(page, viewer, cfg, None, f"creep {k}")
        assert len(viewer._trail.points) == 13
        # ... a still tube (the same frame, not sent again: the page keeps its scene),
        n_sent = len(sent)
        viewer.update(cfg)
        assert len(sent) == n_sent + 1 and sent[-1] == sent[-2]  # the server drops it
        assert_float32_close(node_matrices(page, viewer.scene.paths), viewer.transforms, "still")
        # ... more than trail_length tips, and a clear.
        for k in range(viewer.scene.style.trail_length + 5):
            cfg = kinematics.Config(0.16, -0.2 * k, 1.0 + 0.01 * k)
            draw_and_compare(page, viewer, cfg, kinematics.Config(0.15, 0.1 * k, 0.9), "long")
        clear_and_wait(page, viewer)
        assert_float32_close(node_matrices(page, viewer.scene.paths), viewer.transforms, "clear")
    assert all(len(m) in (40, 64) for m in sent)


def test_a_page_that_connects_late_shows_the_kernels_trail(browser):
    """A page opened (or reloaded) after the tube moved: its trail held only the tips of
    the frames it got, so the one new tip, where Python's had 13 (the 77 matrices of
    before replayed them). The server greets a new page with the trail of the last frame."""
    with ManipulatorViewer() as viewer:
        for k in range(12):
            viewer.update(kinematics.Config(0.15, 0.4 * k, 0.05 * k))
        for late in range(2):  # a page that opens late, then one after a clear and a move
            page = browser.new_page()
            page.goto(viewer.url)
            wait_frames(page, 0)
            paths = viewer.scene.paths
            assert_float32_close(node_matrices(page, paths), viewer.transforms, f"late {late}")
            draw_and_compare(page, viewer, kinematics.Config(0.16, 1.0, 0.9), None, "moved")
            page.close()
            viewer.clear_trail()
            viewer.update(kinematics.Config(0.15, 2.0, 0.7))


@pytest.mark.parametrize(
    "stack",
    [
        StackGeometry.uniform(2),  # thin plates (0): drawn straddling the joint
        StackGeometry(  # modules of 4, 6 and 10 links, the middle one's tendons further out
            tuple(
                replace(mod, **kw)
                for mod, kw in zip(
                    StackGeometry.uniform(3).modules,
                    [{"n_links": 4}, {"n_links": 6, "d": 0.02}, {}],
                    strict=True,
                )
            ),
            plate_thickness=0.004,
        ),
    ],
    ids=["two modules, thin plate", "three modules, thick plates"],
)
def test_the_page_computes_a_stacks_transforms_as_python_does(page, stack):
    """A stack's config frame holds every module's L, φ, θ: the page composes the modules
    (and the plates) as StackScene does, tendons folded to nothing above their module."""
    from origami_lab.viewer.stack import StackViewer

    rng = np.random.default_rng(7)
    m = stack.n_modules
    with StackViewer(stack) as viewer:
        page.goto(viewer.url)
        wait_frames(page, 0)
        assert page.evaluate("origami.scene.nModules") == m
        for k in range(12):
            theta = rng.uniform(0, 2.0, m)
            theta[k % m] = [0.0, 1e-9, 2e-4, 3.0][k % 4]  # straight, nearly, at sinc's series
            cfg = kinematics.Config(rng.uniform(0.11, 0.17, m), rng.uniform(-7, 7, m), theta)
            ghost = [
                None,
                kinematics.Config(cfg.L[::-1], -cfg.phi, theta[::-1]),
                rng.uniform(-0.1, 0.1, 3) + np.array([0, 0, 0.3]),
            ][k % 3]
            draw_and_compare(page, viewer, cfg, ghost, f"stack shape {k}: {cfg}, ghost {ghost}")


def test_a_bad_config_frame_is_ignored_with_a_warning(browser):
    page = browser.new_page()
    errors, warnings = [], []
    page.on("pageerror", lambda err: errors.append(str(err)))
    page.on("console", lambda m: warnings.append(m.text) if m.type == "warning" else None)
    try:
        with ManipulatorViewer() as viewer:
            page.goto(viewer.url)
            wait_frames(page, 0)
            viewer.update(BENT, ghost=kinematics.Config(0.16, 1.0, 0.6))
            page.wait_for_function("origami.frames >= 2")  # the replayed frame, then this one
            good = node_matrices(page, viewer.scene.paths)
            cfg, shape = list(BENT), [0.16, 1.0, 0.6]
            bad = {
                "bytes, expected 40": pack_config(cfg)[:-8],
                "bytes, expected 64": pack_config(cfg, "shape", shape) + b"\0" * 8,
                "shorter than the header": b"OLC1\0\0",
                "ghost kind 7": pack_config(cfg)[:4] + b"\x07" + pack_config(cfg)[5:],
                "the estimate's L = NaN": pack_config([np.nan, 0.1, 0.2]),
                "the estimate's θ = -0.1": pack_config([0.16, 0.1, -0.1]),
                "the estimate's φ = Infinity": pack_config([0.16, np.inf, 0.1]),
                "the ghost's θ = NaN": pack_config(cfg, "shape", [0.16, 0.1, np.nan]),
            }
            for why, data in bad.items():
                n_warned = len(warnings)
                viewer._server.send_frame(data)
                deadline = time.monotonic() + 10
                while len(warnings) == n_warned and time.monotonic() < deadline:
                    page.wait_for_timeout(20)
                assert warnings[n_warned:] and why in warnings[-1], (why, warnings[n_warned:])
                assert "config frame ignored" in warnings[-1]
                np.testing.assert_array_equal(node_matrices(page, viewer.scene.paths), good)
            # the scene is not broken: the next good frame draws as before
            n = page.evaluate("origami.frames")
            viewer.update(kinematics.Config(0.15, -2.0, 0.9))
            wait_frames(page, n)
            assert_float32_close(
                node_matrices(page, viewer.scene.paths), viewer.transforms, "after"
            )
        assert not errors, f"JavaScript errors in the page: {errors}"
    finally:
        page.close()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def jupyter_server(tmp_path):
    """A real jupyter-server with jupyter-server-proxy on a free loopback port."""
    try:
        import jupyter_server  # noqa: F401
        import jupyter_server_proxy  # noqa: F401
    except ImportError:
        require(False, "needs jupyter_server and jupyter-server-proxy")
    with jupyter_server_process(
        tmp_path,
        "jupyter_server",
        HUB_PREFIX,  # as a JupyterHub single-user server
        "--ServerApp.jpserver_extensions={'jupyter_server_proxy': True}",
        start_timeout=60,
    ) as server:
        yield server


def test_a_page_of_another_origin_cannot_watch(page):
    """A page the student visits (here, another server's, on another port) can neither
    read the viewer's page, and so its key, nor open the websocket, key or no key."""
    with ManipulatorViewer() as viewer, ManipulatorViewer() as elsewhere:
        page.goto(elsewhere.url)
        wait_frames(page, 0)
        outcome = page.evaluate(
            """async (target) => {
                const tryOpen = (url) => new Promise(done => {
                    const ws = new WebSocket(url);
                    ws.onopen = () => { ws.close(); done("open"); };
                    ws.onerror = () => done("refused");
                });
                let read;
                try { await (await fetch(target.page)).text(); read = "read"; }
                catch (e) { read = "blocked"; }
                return {read, withKey: await tryOpen(target.socket),
                        withoutKey: await tryOpen(target.socket.split("?")[0])};
            }""",
            {"page": viewer.url, "socket": viewer._server.socket_url},
        )
        assert outcome == {"read": "blocked", "withKey": "refused", "withoutKey": "refused"}
        assert viewer.n_clients == 0


def test_page_through_jupyter_server_proxy(page, jupyter_server, monkeypatch):
    base, token = jupyter_server
    monkeypatch.setenv("JUPYTERHUB_SERVICE_PREFIX", HUB_PREFIX)  # what a hub's kernel sees
    # Record the headers the viewer's guard sees: jupyter-server-proxy forwards the
    # browser's own Host and Origin (the Jupyter server's, not the viewer's port).
    seen = []
    real_refusal = loopback.request_refusal

    def recording_refusal(host, origin, port):
        seen.append((host, origin))
        return real_refusal(host, origin, port)

    monkeypatch.setattr(loopback, "request_refusal", recording_refusal)
    with ManipulatorViewer() as viewer:
        assert viewer.display_url == f"{HUB_PREFIX}proxy/{viewer.port}/"
        origin = base[: -len(HUB_PREFIX)]
        page.goto(f"{origin}{viewer.display_url}?token={token}")
        check_live_viewer(page, viewer)
        # The websocket kept the prefix (meshcat's stock page would dial the host root).
        ws_url = page.evaluate("origamiSocketUrl()")
        assert ws_url.startswith(origin.replace("http", "ws") + f"{HUB_PREFIX}proxy/")
        # Jupyter's token and the viewer's key both travel in the query.
        assert f"token={token}" in ws_url and "origami_key=" in ws_url
        jupyter_host = origin.removeprefix("http://")
        assert (jupyter_host, origin) in seen  # the websocket's handshake, as forwarded


# ------------------------------------------------- the frame that finds its own way


def insert_frame(page, html_text: str) -> None:
    """Put a frame into the page as ipywidgets' HTML does (innerHTML: its scripts do not
    run, the frame's own page does)."""
    page.evaluate(
        """html => { const d = document.createElement("div"); d.innerHTML = html;
                     document.body.appendChild(d); }""",
        html_text,
    )


def wait_for_frame(page, url: str, timeout: float = 20.0):
    """The page's frame at ``url`` (a prefix), once it is there."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for frame in page.frames:
            if frame.url.startswith(url):
                return frame
        page.wait_for_timeout(100)
    texts = [f.evaluate("document.body && document.body.innerText") for f in page.frames[1:]]
    pytest.fail(f"no frame at {url}; frames: {[f.url for f in page.frames]}, saying {texts}")


def test_a_frame_finds_the_viewer_through_the_jupyter_servers_proxy(
    page, jupyter_server, monkeypatch
):
    """No hub prefix in the kernel, only the Jupyter server's port reachable: the frame
    reads the server's base URL from the notebook page and goes through its proxy."""
    base, token = jupyter_server
    monkeypatch.delenv("JUPYTERHUB_SERVICE_PREFIX", raising=False)
    origin = base[: -len(HUB_PREFIX)]
    with ManipulatorViewer() as viewer, ViewerServer(scene=False) as host:
        # A page of the Jupyter server's origin, with JupyterLab's page config (the token
        # logs the browser in: the server sets its cookie). Jupyter's own API pages forbid
        # scripts (CSP) and JupyterLab is not installed here: the page is a plot page of
        # ours, through the same proxy.
        page.goto(f"{base}proxy/{host.port}/plot/?token={token}")
        page.evaluate(
            """base => { const s = document.createElement("script");
                        s.id = "jupyter-config-data"; s.type = "application/json";
                        s.textContent = JSON.stringify({baseUrl: base});
                        document.head.appendChild(s); }""",
            HUB_PREFIX,
        )
        insert_frame(page, viewer.frame_html(300))
        frame = wait_for_frame(page, f"{origin}{HUB_PREFIX}proxy/{viewer.port}/")
        frame.wait_for_function("window.origami && origami.frames > 0", timeout=20_000)


def test_a_frame_outside_jupyter_loads_the_viewer_on_loopback(page):
    with ManipulatorViewer() as viewer, ViewerServer(scene=False) as elsewhere:
        page.goto(elsewhere.plot_url)  # any page, with no Jupyter config
        insert_frame(page, viewer.frame_html(300))
        frame = wait_for_frame(page, viewer.url)
        frame.wait_for_function("window.origami && origami.frames > 0", timeout=20_000)


def test_a_frame_that_reaches_nothing_says_what_to_do(page):
    with ViewerServer(scene=False) as elsewhere:
        page.goto(elsewhere.plot_url)
        page.evaluate(  # a Jupyter page whose server has no jupyter-server-proxy
            """() => { const s = document.createElement("script");
                       s.id = "jupyter-config-data"; s.type = "application/json";
                       s.textContent = '{"baseUrl": "/"}'; document.head.appendChild(s); }"""
        )
        insert_frame(page, frame_html(free_port(), height=200, what="the 3D view"))
        frame = page.frames[-1]
        frame.wait_for_function(
            "document.getElementById('msg').textContent.includes('cannot load')",
            timeout=30_000,
        )
        text = frame.evaluate("document.body.innerText")
        assert "The 3D view cannot load" in text
        assert "pip install jupyter-server-proxy" in text and "Try again" in text


def test_the_words_of_a_panels_frame_that_reaches_nothing_name_its_page(page):
    """A panel's frame (the plot alone, or the plot and the 3D view) that reaches nothing
    told the student to open http://127.0.0.1:PORT/: for a plot alone that is a 404 (its
    server serves no 3D page), and for the panel's page the 3D view alone."""
    with ViewerServer(scene=False) as elsewhere:
        page.goto(elsewhere.plot_url)
        for path, what in (("plot/", "the live plot"), ("panel/", "the live plot and 3D view")):
            port = free_port()
            insert_frame(page, frame_html(port, path, height=200, what=what))
            frame = page.frames[-1]
            frame.wait_for_function(
                "document.getElementById('msg').textContent.includes('cannot load')",
                timeout=30_000,
            )
            text = frame.evaluate("document.body.innerText")
            assert f"{what[0].upper()}{what[1:]} cannot load" in text
            assert f"where http://127.0.0.1:{port}/{path} works" in text, text


# ----------------------------------------------------------------- the live plot


def test_the_panels_live_plot_is_drawn_by_the_browser(page, tmp_path):
    panel = LabPanel(url="mock://?seed=3&speed=max", viewer=False)
    try:
        assert panel.connect(), panel.message
        panel.start_streaming(background=False)
        panel.set_config(np.radians(20), np.radians(90), -15e-3)
        for _ in range(40):
            panel.step()
        page.goto(panel._plot_server.plot_url)
        page.wait_for_function("plot.draws > 0 && plot.rows.length >= 40", timeout=20_000)
        legend = page.inner_text("#legend")
        for name in ("tendon 1", "tendon 2", "tendon 3", "estimate", "truth", "target"):
            assert name in legend
        drawn = page.evaluate(
            """() => Array.from(document.querySelectorAll("#lengths path")).map(p => ({
                kind: p.dataset.kind, series: p.dataset.series, colour: p.getAttribute("stroke"),
                points: (p.getAttribute("d").match(/[ML]/g) || []).length}))"""
        )
        assert len(drawn) == 9
        for line in drawn:  # every line drawn through every row (no NaN: truth and target)
            assert line["points"] == page.evaluate("plot.rows.length"), line
        assert {d["colour"] for d in drawn} == {"#d62728", "#2ca02c", "#1f77b4"}
        before = page.evaluate("plot.messages")
        for _ in range(10):
            panel.step()  # each new tick reaches the page as a row, not the whole window
        page.wait_for_function(f"plot.messages > {before}", timeout=20_000)
        assert page.evaluate("plot.rows.length") == len(panel.history()["t"])
        page.screenshot(path=str(tmp_path / "plot.png"))
        img = pixels(page)
        assert len(np.unique(img.reshape(-1, 3), axis=0)) > 20  # lines, not a blank page
    finally:
        panel.close()


def test_a_board_has_no_truth_in_the_legend_and_the_plot_fits_its_frame(page, tmp_path):
    """A board (here its recording) has no truth to draw: the legend does not name one.
    In a wide, short frame the plots shrink to its height: the time axis stays in view."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 3.0, rate_hz=50)
    panel = LabPanel(url=f"replay://{path}?speed=1", viewer=False)
    try:
        assert panel.connect(), panel.message
        panel.start_streaming(background=False)
        for _ in range(30):  # the replay plays in real time
            panel.step()
            time.sleep(0.05)
        page.set_viewport_size({"width": 1400, "height": 250})
        page.goto(panel._plot_server.plot_url)
        page.wait_for_function("plot.draws > 0 && plot.rows.length >= 10", timeout=20_000)
        legend = page.inner_text("#legend")
        assert "estimate" in legend and "target" in legend and "truth" not in legend, legend
        label = page.evaluate(
            """() => { const t = Array.from(document.querySelectorAll("#lengths text"))
                         .find(e => e.textContent === "time [s]").getBoundingClientRect();
                       return [t.top, t.bottom, window.innerHeight]; }"""
        )
        assert 0 < label[0] < label[1] <= label[2], label  # inside the frame, not cut off
    finally:
        panel.close()


def test_exported_html_plays_from_file(page, tmp_path):
    t = np.linspace(0.0, 4.0, 81)
    cfgs = kinematics.Config(np.full_like(t, 0.16), 2 * np.pi * t / 4.0, np.full_like(t, 0.6))
    truth = kinematics.tip_position(cfgs, G.n_links) + np.array([0.003, 0.0, 0.0])
    out = export_html(tmp_path / "path.html", cfgs, t, ghosts=truth, speed=2.0)
    page.goto(out.as_uri())
    wait_frames(page, 0)
    summary = scene_summary(page)
    assert summary["units"] == G.n_links and summary["tendons"] == 3
    wait_painted(page)
    first_index = page.evaluate("origami.player.index")
    first = pixels(page)
    assert_not_blank(first)
    page.wait_for_function(f"origami.player.index !== {first_index}", timeout=10_000)
    wait_painted(page)
    later = pixels(page)
    assert np.any(np.abs(later - first) > 30, axis=-1).mean() > 0.005
    # Scrubbing shows exactly the recorded sample.
    page.evaluate("origami.player.pause(); origami.player.seek(1.0)")
    index = page.evaluate("origami.player.index")
    assert t[index] == pytest.approx(1.0)
    tip = node_matrix(page, "/origami/tip")[:3, 3]
    cfg = kinematics.Config(*(x[index] for x in cfgs))
    np.testing.assert_allclose(tip, kinematics.tip_position(cfg, G.n_links), atol=1e-6)


# ------------------------------------------------- the panel's page: plot and 3D view


def streaming_panel(seed: int = 3, steps: int = 40) -> LabPanel:
    """A panel with its own 3D view, ticked by hand on a fast mock, bent toward φ = 90°."""
    panel = LabPanel(url=f"mock://?seed={seed}&speed=max")
    assert panel.connect(), panel.message
    panel.start_streaming(background=False)
    panel.set_config(np.radians(20), np.radians(90), -15e-3)
    for _ in range(steps):
        panel.step()
    return panel


def check_panel_page(page, panel: LabPanel, drawn: bool = True) -> None:
    """The page holds the plot's rows and drew its lines through every row (unless not
    ``drawn``: a frame out of view gets no animation frames), and the scene's nodes."""
    # polled on a timer: a frame out of view gets no animation frames to poll on
    page.wait_for_function(
        "window.plot && window.origami && plot.rows.length >= 40 && origami.frames > 0",
        polling=100,
        timeout=20_000,
    )
    assert "tendon 1" in page.inner_text("#legend") and "truth" in page.inner_text("#legend")
    assert page.evaluate("plot.rows.length") == len(panel.history()["t"])
    viewer = panel.viewer
    assert scene_summary(page)["units"] == G.n_links
    for path in ("/origami/tip", "/origami/units/3"):
        np.testing.assert_allclose(node_matrix(page, path), viewer.transform(path), atol=1e-6)
    if not drawn:
        return
    page.wait_for_function("plot.draws > 0", timeout=20_000)
    points = page.evaluate(
        """() => Array.from(document.querySelectorAll("#lengths path"))
                 .map(p => (p.getAttribute("d").match(/[ML]/g) || []).length)"""
    )
    assert points == [page.evaluate("plot.rows.length")] * 9, points


def test_the_panel_page_draws_plot_and_scene_from_one_websocket(page, tmp_path):
    panel = streaming_panel()
    sockets = []
    page.on("websocket", lambda ws: sockets.append(ws.url))
    try:
        page.set_viewport_size({"width": 900, "height": 690})
        page.goto(panel._plot_server.panel_url)
        check_panel_page(page, panel)
        rows, frames = page.evaluate("[plot.messages, origami.frames]")
        for _ in range(10):
            panel.step()  # each tick: its row and its frame, in one message
        page.wait_for_function(
            f"plot.messages > {rows} && origami.frames > {frames} && origami.bundles > 0",
            timeout=20_000,
        )
        viewer = panel.viewer
        page.wait_for_function(f"origami.frames >= {frames + 1}")
        np.testing.assert_allclose(
            node_matrix(page, "/origami/tip"), viewer.transform("/origami/tip"), atol=1e-6
        )
        assert page.inner_text("#status") == "live" and page.inner_text("#origami-status") == "live"
        # the plot fills its 270 px above the view, the view the 420 px under it
        boxes = page.evaluate(
            """() => ["plot-pane", "meshcat-pane"].map(id => {
                const r = document.getElementById(id).getBoundingClientRect();
                return [r.top, r.height]; })"""
        )
        assert boxes == [[0, 270], [270, 420]], boxes
        # meshcat sizes its canvas to the window and puts its controls at the page's top:
        # here both belong to the view
        canvas, controls = page.evaluate(
            """() => [viewer.renderer.domElement.getBoundingClientRect().height,
                      document.querySelector("body > .dg").getBoundingClientRect().top]"""
        )
        assert (canvas, controls) == (420, 270)
        wait_painted(page)
        page.screenshot(path=str(tmp_path / "panel.png"))
        assert_not_blank(pixels(page)[270:])  # the 3D view is drawn under the plot
        assert len(sockets) == 1 and sockets[0].split("?")[0].endswith("/panel/ws"), sockets
    finally:
        panel.close()


def test_a_reconnecting_panel_page_gets_both_layouts_replayed(browser):
    panel = streaming_panel(seed=4)
    try:
        first = browser.new_page()
        first.goto(panel._plot_server.panel_url)
        check_panel_page(first, panel)
        first.close()
        for _ in range(5):
            panel.step()
        second = browser.new_page()  # a new page, after both moved on
        second.goto(panel._plot_server.panel_url)
        check_panel_page(second, panel)
        assert second.evaluate("plot.layout.columns.length") == 1 + 3 * 3 + 4
        second.close()
    finally:
        panel.close()


def test_the_panels_frame_finds_its_page_on_loopback(page, monkeypatch):
    monkeypatch.delenv("JUPYTERHUB_SERVICE_PREFIX", raising=False)
    panel = streaming_panel(seed=5)
    try:
        with ViewerServer(scene=False) as elsewhere:
            page.goto(elsewhere.plot_url)  # any page, with no Jupyter config
            insert_frame(page, panel.frame.value)
            frame = wait_for_frame(page, panel._plot_server.panel_url)
            check_panel_page(frame, panel, drawn=False)  # the frame is below the page's view
    finally:
        panel.close()
