"""The viewer's scene, frames, server and HTML export, without a browser.

The browser tests (a real headless Chromium) are in test_viewer_browser.py.
"""

from __future__ import annotations

import asyncio
import base64
import html
import json
import re

import numpy as np
import pytest
import tornado.httpclient
import tornado.websocket
import umsgpack
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from origami_lab import kinematics
from origami_lab.fabrication import YoshimuraPattern
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.loopback import KEY_PARAMETER
from origami_lab.plots import tendon_paths
from origami_lab.viewer import (
    ManipulatorScene,
    ManipulatorViewer,
    TipTrail,
    ViewerServer,
    display_url,
    export_html,
)
from origami_lab.viewer.export import recorded_frames
from origami_lab.viewer.live import frame_html
from origami_lab.viewer.page import (
    CONFIG_MAGIC,
    FRAME_MAGIC,
    pack_config,
    pack_frame,
    unpack_config,
    unpack_frame,
)
from origami_lab.viewer.plot import plot_layout, unpack_rows
from origami_lab.viewer.scene import (
    annulus_mesh,
    ghost_kind,
    link_transforms,
    orthonormal_basis,
    prism_mesh,
    segment_transforms,
    split_unit_mesh,
)

G = ManipulatorGeometry()
BENT = kinematics.Config(0.155, 0.7, 0.8)


@pytest.fixture(scope="module")
def scene():
    return ManipulatorScene()


def apply(m, p):
    """Apply transforms (..., 4, 4) to points (..., 3)."""
    return np.einsum("...ij,...j->...i", m[..., :3, :3], p) + m[..., :3, 3]


def rows(scene, prefix):
    return np.array([i for i, p in enumerate(scene.paths) if p.startswith(prefix)])


# ----------------------------------------------------------------------- geometry


def test_units_span_consecutive_backbone_frames(scene):
    frames = kinematics.backbone(BENT, G.n_links)
    m = link_transforms(BENT, G.n_links, scene.pitch)
    base = apply(m, np.zeros(3))
    top = apply(m, np.array([0.0, 0.0, scene.pitch]))
    np.testing.assert_allclose(base, frames[:-1, :3, 3], atol=1e-12)
    np.testing.assert_allclose(top, frames[1:, :3, 3], atol=1e-12)
    # Each unit's axis points along link j of eq. (2): (2j − 1)θ/(2n) from z.
    axis = m[:, :3, 2] / np.linalg.norm(m[:, :3, 2], axis=1, keepdims=True)
    j = np.arange(1, G.n_links + 1)
    np.testing.assert_allclose(axis[:, 2], np.cos((2 * j - 1) * BENT.theta / (2 * G.n_links)))


def test_straight_rest_tube_stacks_units_without_scaling(scene):
    rest = kinematics.Config(G.rest_length, 0.0, 0.0)
    m = link_transforms(rest, G.n_links, G.rest_length / G.n_links)
    np.testing.assert_allclose(m[:, :3, :3], np.broadcast_to(np.eye(3), (G.n_links, 3, 3)))
    np.testing.assert_allclose(m[:, 2, 3], np.arange(G.n_links) * G.rest_length / G.n_links)


def test_tendon_segments_join_the_holes_and_add_up_to_the_tendon_lengths():
    g = ManipulatorGeometry(n_links=40)
    s = ManipulatorScene(geometry=g)
    m = s.transforms(BENT)[rows(s, "/origami/tendons/")].reshape(3, g.n_links, 4, 4)
    holes = tendon_paths(BENT, g)  # (n+1, tendon, xyz)
    np.testing.assert_allclose(apply(m, np.zeros(3)), holes[:-1].transpose(1, 0, 2), atol=1e-12)
    ends = apply(m, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(ends, holes[1:].transpose(1, 0, 2), atol=1e-12)
    drawn = np.linalg.norm(m[..., :3, 2], axis=-1).sum(axis=1)
    np.testing.assert_allclose(drawn, kinematics.config_to_tendons(BENT, g.d), rtol=1e-3)


def test_every_transform_is_a_rotation_times_a_positive_scale(scene):
    # meshcat decomposes each matrix into position, quaternion and scale.
    m = scene.transforms(BENT, ghost=kinematics.Config(0.16, -2.0, 0.3))
    a = m[:, :3, :3]
    gram = np.einsum("nki,nkj->nij", a, a)
    off = gram - np.einsum("nii->ni", gram)[:, :, None] * np.eye(3)
    assert np.abs(off).max() < 1e-12
    assert np.all(np.linalg.det(a) > 0)
    np.testing.assert_array_equal(m[:, 3], np.broadcast_to([0, 0, 0, 1], (len(m), 4)))


def test_rings_ride_the_backbone_and_the_tip_marker_sits_on_the_tip(scene):
    m = scene.transforms(BENT)
    frames = kinematics.backbone(BENT, G.n_links)
    np.testing.assert_allclose(m[rows(scene, "/origami/rings/")], frames[1:])
    tip = m[scene.paths.index("/origami/tip"), :3, 3]
    np.testing.assert_allclose(tip, kinematics.tip_position(BENT, G.n_links))


def test_ghost_shape_and_ghost_tip(scene):
    truth = kinematics.Config(0.165, -1.0, 0.4)
    m = scene.transforms(BENT, ghost=truth)
    gtip = m[scene.paths.index("/origami/ghost/tip"), :3, 3]
    np.testing.assert_allclose(gtip, kinematics.tip_position(truth, G.n_links))
    links = m[rows(scene, "/origami/ghost/shape/links/")]
    origins = kinematics.backbone(truth, G.n_links)[:, :3, 3]
    np.testing.assert_allclose(apply(links, np.array([0, 0, 1.0])), origins[1:], atol=1e-12)
    mocap = np.array([0.01, -0.02, 0.15])
    m = scene.transforms(BENT, ghost=mocap)
    np.testing.assert_allclose(m[scene.paths.index("/origami/ghost/tip"), :3, 3], mocap)
    assert ghost_kind(None) == "none" and ghost_kind(truth) == "shape"
    assert ghost_kind(mocap) == "tip"
    with pytest.raises(ValueError, match=r"shape \(2,\)"):
        scene.transforms(BENT, ghost=[0.1, 0.2])


@settings(max_examples=60, deadline=None)
@given(
    st.floats(0.11, 0.17),
    st.floats(-np.pi, np.pi),
    st.floats(0.0, 2.5),
    st.sampled_from(["none", "shape", "tip"]),
)
def test_one_backbone_per_frame_is_the_composition_of_the_kinematics(scene, L, phi, theta, kind):
    """The frame's single 2n-link backbone gives what the kinematics functions give one
    by one: units (link_transforms), rings (backbone), tendons (tendon_paths), tips."""
    cfg = kinematics.Config(L, phi, theta)
    ghost = {"none": None, "shape": kinematics.Config(0.16, -phi, 0.5 * theta + 0.1)}.get(
        kind, np.array([0.01, -0.02, 0.15])
    )
    m = scene.transforms(cfg, ghost=ghost)
    n = G.n_links
    np.testing.assert_allclose(m[rows(scene, "/origami/units/")],
                               link_transforms(cfg, n, scene.pitch), atol=1e-14)  # fmt: skip
    np.testing.assert_allclose(m[rows(scene, "/origami/rings/")],
                               kinematics.backbone(cfg, n)[1:], atol=1e-14)  # fmt: skip
    holes = tendon_paths(cfg, G)
    t = m[rows(scene, "/origami/tendons/")].reshape(G.n_tendons, n, 4, 4)
    np.testing.assert_allclose(apply(t, np.zeros(3)), holes[:-1].transpose(1, 0, 2), atol=1e-14)
    tip = kinematics.tip_position(cfg, n)
    np.testing.assert_allclose(m[scene.paths.index("/origami/tip"), :3, 3], tip, atol=1e-14)
    if kind == "shape":
        np.testing.assert_allclose(m[rows(scene, "/origami/ghost/shape/rings/")],
                                   kinematics.backbone(ghost, n)[1:], atol=1e-14)  # fmt: skip


@settings(max_examples=200, deadline=None)
@given(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1))
def test_orthonormal_basis_completes_any_direction(x, y, z):
    u = np.array([x, y, z])
    assume(np.linalg.norm(u) > 1e-6)
    u /= np.linalg.norm(u)
    b1, b2 = orthonormal_basis(u)
    basis = np.stack([b1, b2, u])
    np.testing.assert_allclose(basis @ basis.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(np.cross(b1, b2), u, atol=1e-12)


def test_segment_of_zero_length_stays_finite():
    m = segment_transforms(np.zeros(3), np.zeros(3))
    assert np.all(np.isfinite(m)) and np.linalg.det(m[:3, :3]) > 0


def test_meshes_are_closed_and_indexed_in_range():
    for v, f in (prism_mesh(8, 1e-3), annulus_mesh(6, 0.01, 0.03, 0.001)):
        assert f.min() == 0 and f.max() == len(v) - 1
        # Closed: every edge is shared by exactly two faces, in opposite directions.
        edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
        forward = {tuple(e) for e in edges}
        assert len(forward) == len(edges)
        assert all((b, a) in forward for a, b in forward)


def test_unit_mesh_splits_into_rows_and_a_ring_a_pitch_apart():
    pattern = YoshimuraPattern()
    (rows_v, _), (ring_v, ring_f), pitch = split_unit_mesh(*pattern.unit_mesh(), pattern.h0)
    assert pitch == pytest.approx(pattern.unit_height())  # h0 + 2 h1 sin β, ring to ring
    assert ring_v[:, 2].min() == pytest.approx(-pattern.h0 / 2)
    assert ring_v[:, 2].max() == pytest.approx(pattern.h0 / 2)
    assert rows_v[:, 2].min() == pytest.approx(pattern.h0 / 2)
    assert rows_v[:, 2].max() == pytest.approx(pitch - pattern.h0 / 2)
    assert len(ring_f) == 4 * pattern.n_sides  # 2n rectangles (faces a1, a3) in triangles
    np.testing.assert_allclose(np.hypot(*ring_v[:, :2].T), pattern.ring_radius)


def test_bad_unit_meshes_are_refused():
    v, f = YoshimuraPattern().unit_mesh()
    with pytest.raises(ValueError, match="ring_height must be in"):
        split_unit_mesh(v, f, 0.02)
    with pytest.raises(ValueError, match="indices"):
        split_unit_mesh(v, f + 1, 0.0035)
    with pytest.raises(ValueError, match="no ring band"):
        split_unit_mesh(v, f, 0.001)
    with pytest.raises(ValueError, match="either pattern"):
        ManipulatorScene(unit_mesh=(v, f))


def test_trail_keeps_newest_first_and_spaced(scene):
    trail = TipTrail(length=3, step=1e-3)
    for z in (0.0, 0.0005, 0.002, 0.004, 0.006):
        trail.push([0, 0, z])
    np.testing.assert_allclose(trail.points[:, 2], [0.006, 0.004, 0.002])
    m = scene.transforms(BENT, trail=trail.points)
    trail_rows = rows(scene, "/origami/trail/")
    np.testing.assert_allclose(m[trail_rows[:3], 2, 3], [0.006, 0.004, 0.002])
    np.testing.assert_allclose(m[trail_rows[3:], 2, 3], 0.002)  # unused slots wait in the oldest
    scales = m[trail_rows, 0, 0]
    assert np.all(np.diff(scales) < 0)  # older is smaller


def test_trail_takes_a_tip_only_when_it_moved_step_as_before():
    """A tip whose distance cannot be told (NaN) is not a move: the trail keeps its
    points, as np.linalg.norm(...) >= step kept them (the faster check took it)."""
    trail = TipTrail(length=3, step=1e-3)
    trail.push([0, 0, 0.15])
    for bad in ([0, 0, np.nan], [np.nan] * 3):
        assert trail.push(bad).tolist() == [[0, 0, 0.15]]
    assert trail.push([0, 0, 0.152]).tolist() == [[0, 0, 0.152], [0, 0, 0.15]]


def test_bad_configs_name_the_problem(scene):
    with pytest.raises(ValueError, match="Config of scalars"):
        scene.transforms(kinematics.Config(np.array([0.1, 0.2]), 0.0, 0.0))
    with pytest.raises(ValueError, match="L > 0"):
        scene.transforms(kinematics.Config(0.0, 0.0, 0.0))


# ----------------------------------------------------------------------- messages


def test_static_commands_are_meshcat_commands_under_known_paths(scene):
    cmds = scene.static_commands()
    kinds = {c["type"] for c in cmds}
    assert kinds <= {"set_object", "set_property", "set_transform"}
    objects = {c["path"] for c in cmds if c["type"] == "set_object"}
    moving = set(scene.paths)
    assert moving <= objects  # every moving node has its geometry, sent once
    for c in cmds:
        assert umsgpack.unpackb(umsgpack.packb(c))["type"] == c["type"]


def test_frame_round_trip(scene):
    m = scene.transforms(BENT)
    data = pack_frame(m)
    assert data.startswith(FRAME_MAGIC) and len(data) == 8 + 64 * len(m)
    np.testing.assert_allclose(unpack_frame(data), m, atol=1e-7)
    with pytest.raises(ValueError, match="not a frame"):
        unpack_frame(b"xxxx" + data[4:])


def test_display_url_local_hub_and_explicit():
    assert display_url(8123, environ={}) == "http://127.0.0.1:8123/"
    hub = {"JUPYTERHUB_SERVICE_PREFIX": "/user/ada/"}
    assert display_url(8123, environ=hub) == "/user/ada/proxy/8123/"
    assert display_url(8123, "https://h.org/x/proxy/{port}", environ=hub) == (
        "https://h.org/x/proxy/8123/"
    )


# ------------------------------------------------------------------------- server


async def _close(ws, timeout=5.0):
    """Close a client websocket and wait until its socket is really closed.

    ``close()`` only starts the closing handshake; leaving the event loop before it ends
    leaves the socket to the garbage collector (a ResourceWarning, an error under -W error).
    """
    ws.close()
    while await asyncio.wait_for(ws.read_message(), timeout) is not None:
        pass


async def _receive(url, n_messages, timeout=10.0):
    ws = await tornado.websocket.websocket_connect(url)
    out = []
    try:
        for _ in range(n_messages):
            msg = await asyncio.wait_for(ws.read_message(), timeout)
            assert msg is not None, "server closed the websocket"
            out.append(msg)
    finally:
        await _close(ws)
    return out


def receive(viewer, n_messages):
    return asyncio.run(_receive(viewer._server.socket_url, n_messages))


def decode(messages):
    """Split websocket messages into meshcat commands, layouts and frames (transforms, or
    the contents of a config frame)."""
    cmds, layouts, frames = [], [], []
    for m in messages:
        if isinstance(m, str):
            layouts.append(json.loads(m))
        elif m.startswith(FRAME_MAGIC):
            frames.append(unpack_frame(m))
        elif m.startswith(CONFIG_MAGIC):
            frames.append(unpack_config(m))
        else:
            cmds.append(umsgpack.unpackb(m))
    return cmds, layouts, frames


@pytest.fixture
def viewer():
    with ManipulatorViewer() as v:
        yield v


def test_server_is_on_loopback_and_serves_page_and_meshcat_js(viewer):
    import urllib.request

    assert viewer._server.address == "127.0.0.1"
    assert viewer.url == f"http://127.0.0.1:{viewer.port}/"
    with urllib.request.urlopen(viewer.url, timeout=5) as response:
        page = response.read().decode()
    assert '<script src="main.min.js">' in page and 'new URL("ws", window.location.href)' in page
    with urllib.request.urlopen(viewer.url + "main.min.js", timeout=5) as response:
        js = response.read()
    assert b"MeshCat" in js and len(js) > 100_000


def test_new_client_gets_the_scene_then_only_transforms(viewer):
    n_static = len(viewer.scene.static_commands())
    truth = kinematics.Config(0.16, 0.1, 0.3)
    viewer.update(BENT, ghost=truth)
    # Replay: every command (the ghost's visibility replaced in place), the layout, the
    # trail so far, a frame.
    first = receive(viewer, n_static + 3)
    cmds, layouts, frames = decode(first)
    assert len(cmds) == n_static and layouts[0]["paths"] == list(viewer.scene.paths)
    assert layouts[0]["scene"] == json.loads(json.dumps(viewer.scene.page_layout()))
    trail = layouts[1]  # the trail the frame goes on from (a page that connects late)
    assert trail["type"] == "origami_trail" and trail["points"] == viewer._trail.points.tolist()
    f = frames[0]
    assert (trail["epoch"], trail["pushes"]) == (f["trail_epoch"], f["trail_pushes"])
    # the frame is the configuration, to the last bit, from which the page computes
    assert frames[0]["cfg"].tolist() == list(BENT) and frames[0]["kind"] == "shape"
    assert frames[0]["ghost"].tolist() == list(truth)
    ghost_on = [c["value"] for c in cmds if c["path"] == "/origami/ghost" and "value" in c]
    assert ghost_on == [True]


def test_updates_send_one_frame_each_and_no_geometry(viewer):
    async def run():
        ws = await tornado.websocket.websocket_connect(viewer._server.socket_url)
        n_static = len(viewer.scene.static_commands())
        for _ in range(n_static + 3):  # the replay
            await asyncio.wait_for(ws.read_message(), 10)
        got = []
        for k in range(5):
            cfg = kinematics.Config(0.16, 0.3 * k, 0.2 + 0.1 * k)
            viewer.update(cfg)
            got.append(await asyncio.wait_for(ws.read_message(), 10))
            frame = unpack_config(got[-1])
            assert frame["cfg"].tolist() == list(cfg) and frame["ghost"] is None
            assert frame["trail_pushes"] == viewer._trail.n_pushed
        await _close(ws)
        return got

    got = asyncio.run(run())
    assert all(isinstance(m, bytes) and m.startswith(CONFIG_MAGIC) for m in got)
    assert {len(m) for m in got} == {40}  # not 77 matrices (4936 bytes)


def test_a_frame_that_did_not_move_is_not_sent_again(viewer):
    async def run():
        ws = await tornado.websocket.websocket_connect(viewer._server.socket_url)
        for _ in range(len(viewer.scene.static_commands()) + 3):  # the replay
            await asyncio.wait_for(ws.read_message(), 10)
        a, b = kinematics.Config(0.16, 0.3, 0.2), kinematics.Config(0.16, 0.6, 0.4)
        viewer.update(a)
        first = await asyncio.wait_for(ws.read_message(), 10)
        viewer.update(a)  # the same scene: nothing to send
        await asyncio.sleep(0.2)  # time to send it, were it sent
        viewer.update(b)
        second = await asyncio.wait_for(ws.read_message(), 10)
        await _close(ws)
        return first, second

    first, second = asyncio.run(run())
    assert first != second  # the frame after a repeated one is b's, not a's again
    assert unpack_config(second)["cfg"].tolist() == [0.16, 0.6, 0.4]


def test_frames_and_rows_sent_together_go_in_one_wake_up_and_a_page_gets_what_it_lacks():
    with ViewerServer(scene=False) as server:
        server.set_plot(plot_layout(1, ["tab:red"], ylim_mm=(0, 1), tip_half_width_mm=1))
        n_cols = 1 + 3 + 4
        wakes = []
        call = server._call
        server._call = lambda fn, *args: (wakes.append(fn), call(fn, *args))
        url = server.socket_url.replace("/ws?", "/plot/ws?")

        async def run():
            ws = await tornado.websocket.websocket_connect(url)
            got = [await asyncio.wait_for(ws.read_message(), 10)]  # the layout
            got.append(await asyncio.wait_for(ws.read_message(), 10))  # the (empty) window
            for k in range(3):
                with server.together():
                    server.plot_rows(np.full(n_cols, float(k)))
                    server.plot_rows(np.full(n_cols, k + 0.5))
                    assert wakes == [server._flush] * k  # held until the block ends
                got.append(await asyncio.wait_for(ws.read_message(), 10))
            await _close(ws)
            return got

        got = asyncio.run(run())
        assert json.loads(got[0])["columns"][0] == "t"
        assert unpack_rows(got[1])[0].shape == (0, n_cols)
        for k, msg in enumerate(got[2:]):  # each block's two rows, and no older one
            rows, reset = unpack_rows(msg)
            assert not reset and rows[:, 0].tolist() == [k, k + 0.5]
        whole = asyncio.run(_receive(url, 2))  # a new page: the whole window at once
        rows, reset = unpack_rows(whole[1])
        assert reset and rows[:, 0].tolist() == [0, 0.5, 1, 1.5, 2, 2.5]


async def _handshake(url, headers):
    """Open a websocket with these request headers: "open", or the HTTP status refused."""
    request = tornado.httpclient.HTTPRequest(url, headers=headers)
    try:
        ws = await tornado.websocket.websocket_connect(request)
    except tornado.httpclient.HTTPClientError as err:
        return err.code
    await asyncio.wait_for(ws.read_message(), 10)  # the replay starts: it is really open
    await _close(ws)
    return "open"


def handshake(viewer, headers, key=...):
    url = viewer._server.socket_url if key is ... else viewer._server.socket_url.split("?")[0]
    if key is not ... and key is not None:
        url += f"?{KEY_PARAMETER}={key}"
    return asyncio.run(_handshake(url, headers))


def test_page_carries_a_per_server_key_that_the_websocket_needs(viewer):
    import urllib.request

    with urllib.request.urlopen(viewer.url, timeout=5) as response:
        page = response.read().decode()
    key = re.search(r'const ORIGAMI_KEY = "([A-Za-z0-9_-]+)";', page).group(1)
    assert len(key) >= 40 and viewer._server.socket_url.endswith(f"?{KEY_PARAMETER}={key}")
    with ManipulatorViewer() as other:
        assert other._server.socket_url.split("=")[-1] != key  # drawn per server
    own = {"Origin": f"http://127.0.0.1:{viewer.port}"}
    assert handshake(viewer, own, key) == "open"
    assert handshake(viewer, own, key=None) == 403  # missing
    assert handshake(viewer, own, key=key[:-1] + ("A" if key[-1] != "A" else "B")) == 403
    assert handshake(viewer, own, key="") == 403
    assert viewer.n_clients == 0


@pytest.mark.parametrize(
    "origin",
    ["https://evil.example", "http://127.0.0.1:1", "null", "http://localhost.evil.example"],
)
def test_websocket_refuses_a_foreign_origin_even_with_the_key(viewer, origin, caplog):
    assert handshake(viewer, {"Origin": origin}) == 403
    assert viewer.n_clients == 0
    # Answered, not raised: a probing page writes no warnings into the notebook.
    assert not [r for r in caplog.records if r.name.startswith("tornado")]


def test_websocket_and_page_refuse_a_rebound_host(viewer):
    # DNS rebinding: evil.example resolves to 127.0.0.1, so the browser thinks the page
    # and the socket are evil.example's own (Origin equals Host) and could read the key.
    rebound = f"evil.example:{viewer.port}"
    assert handshake(viewer, {"Host": rebound, "Origin": f"http://{rebound}"}) == 403

    async def fetch_page():
        request = tornado.httpclient.HTTPRequest(viewer.url, headers={"Host": rebound})
        try:
            await tornado.httpclient.AsyncHTTPClient().fetch(request)
        except tornado.httpclient.HTTPClientError as err:
            return err.code, err.response.body.decode()
        return 200, ""

    code, why = asyncio.run(fetch_page())
    assert code == 403 and "DNS rebinding" in why and f"{rebound!r}" in why


@pytest.mark.parametrize(
    ("host", "origin"),
    [
        ("{loopback}", None),  # a script, not a page: the key is enough
        ("{loopback}", "http://{loopback}"),  # the page itself, or a local Jupyter's IFrame
        ("localhost:{port}", "http://localhost:{port}"),
        # through jupyter-server-proxy: the browser's own Host and Origin, forwarded
        ("127.0.0.1:8888", "http://127.0.0.1:8888"),
        ("hub.example.org", "https://hub.example.org"),
        ("hub.example.org:8000", "http://hub.example.org:8000"),
    ],
)
def test_websocket_accepts_its_page_directly_and_through_a_proxy(viewer, host, origin):
    fill = {"loopback": f"127.0.0.1:{viewer.port}", "port": viewer.port}
    headers = {"Host": host.format(**fill)}
    if origin is not None:
        headers["Origin"] = origin.format(**fill)
    assert handshake(viewer, headers) == "open"


def frame_params(html_text):
    """The parameters a frame_html's first page holds (port, path, known URL, what)."""
    doc = html.unescape(re.search(r'srcdoc="([^"]*)"', html_text).group(1))
    return json.loads(re.search(r"const P = (\{.*?\});", doc).group(1).replace("<\\/", "</"))


def test_viewer_shows_inline_iframe_at_the_proxy_url(viewer, monkeypatch):
    monkeypatch.setenv("JUPYTERHUB_SERVICE_PREFIX", "/user/ada/")
    assert frame_params(viewer._repr_html_())["known"] == f"/user/ada/proxy/{viewer.port}/"
    viewer.base_url = "/proxy/{port}/"
    assert frame_params(viewer.show(300).data)["known"] == f"/proxy/{viewer.port}/"


def test_without_a_hub_the_frame_leaves_the_way_to_the_browser(viewer, monkeypatch):
    monkeypatch.delenv("JUPYTERHUB_SERVICE_PREFIX", raising=False)
    params = frame_params(viewer._repr_html_())
    assert params == {"port": viewer.port, "path": "", "known": None, "what": "the 3D view"}
    text = frame_html(8123, "?key=a</script>b", allow="serial", height=90, what="the board")
    assert 'allow="serial"' in text and 'height="90"' in text
    assert frame_params(text)["path"] == "?key=a</script>b"  # cannot end the page's script
    assert "</script>b" not in html.unescape(text)


def test_update_tendons_matches_eq3(viewer):
    lengths = kinematics.config_to_tendons(BENT, G.d)
    viewer.update_tendons(lengths)
    np.testing.assert_allclose(viewer.config, BENT)
    np.testing.assert_allclose(viewer.transform("/origami/tip")[:3, 3], viewer.tip)
    with pytest.raises(ValueError, match="not a moving node"):
        viewer.transform("/origami/base/plate")


def test_closed_viewer_refuses_updates():
    v = ManipulatorViewer()
    v.close()
    v.close()  # idempotent
    with pytest.raises(RuntimeError, match="closed"):
        v.update(BENT)


# ------------------------------------------------------------------------- export


def _export_data(path):
    html = path.read_text()
    blob = re.search(r"const ORIGAMI_DATA = (\{.*?\});\n", html, re.S).group(1)
    return html, json.loads(blob)


def test_export_is_self_contained_and_holds_the_live_frames(tmp_path):
    t = np.linspace(0, 2, 21)
    cfgs = kinematics.Config(np.full(21, 0.16), 2 * np.pi * t / 2, 0.3 + 0.1 * t)
    tips = kinematics.tip_position(cfgs, G.n_links) + 0.002
    out = export_html(tmp_path / "path.html", cfgs, t, ghosts=tips)
    html, data = _export_data(out)
    assert (
        not re.search(r"<script[^>]*\ssrc=", html) and "MeshCat" in html
    )  # meshcat's JS is inlined
    assert data["times"] == pytest.approx(list(t))
    frames = np.frombuffer(base64.b64decode(data["frames"]), "<f4").reshape(21, -1, 4, 4)
    frames = frames.transpose(0, 1, 3, 2)  # column-major for three.js
    # Every frame is the scene a live viewer shows for the same configuration, trail included
    # (the live viewer, not the export's own helper, is the reference).
    with ManipulatorViewer() as v:
        v._trail.clear()  # the live viewer starts at rest; the recording does not
        for i in range(21):
            cfg = kinematics.Config(*(x[i] for x in cfgs))
            v.update(cfg, ghost=tips[i])
            np.testing.assert_allclose(frames[i], v.transforms, atol=1e-6)
            # ... and its tip node sits where the kinematics put the tip
            tip = frames[i][v.scene.paths.index("/origami/tip")][:3, 3]
            np.testing.assert_allclose(tip, kinematics.tip_position(cfg, G.n_links), atol=1e-6)
    np.testing.assert_allclose(
        frames, recorded_frames(ManipulatorScene(), cfgs, list(tips)), atol=1e-6
    )


def test_export_from_tendon_lengths_and_bad_input(tmp_path):
    lengths = kinematics.config_to_tendons(
        kinematics.Config(np.full(5, 0.16), np.zeros(5), np.linspace(0, 0.5, 5)), G.d
    )
    out = export_html(tmp_path / "t.html", lengths, np.arange(5.0))
    cfgs = kinematics.tendons_to_config(lengths, G.d)
    same = export_html(tmp_path / "c.html", cfgs, np.arange(5.0))
    assert _export_data(out)[1]["frames"] == _export_data(same)[1]["frames"]
    assert out.stat().st_size > 800_000  # meshcat's JavaScript is inside
    with pytest.raises(ValueError, match="non-decreasing"):
        export_html(tmp_path / "x.html", lengths, [0, 1, 3, 2, 4.0])
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        export_html(tmp_path / "x.html", lengths[:, :2], np.arange(5.0))
    with pytest.raises(ValueError, match=r"shape \(5, 3\)"):
        export_html(
            tmp_path / "x.html",
            lengths,
            np.arange(5.0),
            ghosts=np.zeros((4, 3)),
        )


# ------------------------------------------------------------------ config frames


def test_config_frame_round_trip_holds_every_bit_and_says_what_it_needs():
    cfg = [0.155, -2.5, 1e-300]
    data = pack_config(cfg, trail_epoch=2**32 + 3, trail_pushes=7)
    assert data.startswith(CONFIG_MAGIC) and len(data) == 40
    got = unpack_config(data)
    assert got["cfg"].tolist() == cfg and got["kind"] == "none" and got["ghost"] is None
    assert (got["trail_epoch"], got["trail_pushes"]) == (3, 7)  # modulo 2³²
    tip = [0.01, np.nan, 0.15]  # a marker out of sight travels as it is
    got = unpack_config(pack_config(cfg, "tip", tip))
    assert got["kind"] == "tip" and np.array_equal(got["ghost"], tip, equal_nan=True)
    assert len(pack_config(cfg, "shape", cfg)) == 64
    with pytest.raises(ValueError, match=r"6 numbers with a ghost of kind shape, .*got 3 \+ 0"):
        pack_config(cfg, "shape")
    with pytest.raises(ValueError, match="kind 'ghost'"):
        pack_config(cfg, "ghost", cfg)
    with pytest.raises(ValueError, match="not a config frame"):
        unpack_config(pack_frame(np.eye(4)[None]))
    with pytest.raises(ValueError, match=r"1 module\(s\) and ghost kind 0 holds 4 numbers"):
        unpack_config(pack_config(cfg) + bytes(8))


def test_an_update_sends_the_configuration_and_python_computes_transforms_only_when_asked(
    viewer, monkeypatch
):
    calls = []
    real, real_frame = viewer.scene.transforms, viewer.scene.frame
    monkeypatch.setattr(viewer.scene, "frame", lambda *a: (calls.append(a), real_frame(*a))[1])
    sent = []
    monkeypatch.setattr(viewer._server, "send_frame", sent.append)
    truth = kinematics.Config(0.165, -1.0, 0.4)
    for k in range(5):
        viewer.update(kinematics.Config(0.16, 0.5 * k, 0.1 * k), ghost=truth)
    assert calls == [] and len(sent) == 5 and viewer.n_updates >= 5
    assert viewer.config == kinematics.Config(0.16, 2.0, 0.4)
    np.testing.assert_allclose(viewer.tip, kinematics.tip_position(viewer.config, G.n_links))
    m = viewer.transforms
    np.testing.assert_allclose(viewer.transform("/origami/tip")[:3, 3], viewer.tip, atol=1e-15)
    assert len(calls) == 1 and viewer.transforms is m  # once per update, then kept
    trail = viewer._trail.points
    np.testing.assert_array_equal(m, real(viewer.config, truth, trail))
    viewer.update(BENT)
    assert viewer.transforms is not m and len(calls) == 3
    # the message holds what the page needs: the shape, no ghost, the trail's counts
    last = unpack_config(sent[-1])
    assert last["cfg"].tolist() == list(BENT) and last["kind"] == "none"
    assert last["trail_pushes"] == viewer._trail.n_pushed == len(trail) + 1
    viewer.clear_trail()
    after = unpack_config(sent[-1])
    assert after["trail_epoch"] == last["trail_epoch"] + 1 and after["trail_pushes"] == 1
    np.testing.assert_array_equal(viewer._trail.points, [viewer.tip])


def test_a_tip_ghost_is_copied_and_bad_shapes_are_refused_at_the_update(viewer):
    mocap = np.array([0.01, -0.02, 0.15])
    viewer.update(BENT, ghost=mocap)
    mocap[:] = 0  # the caller's buffer, reused: the lazy transforms still show the old tip
    np.testing.assert_allclose(viewer.transform("/origami/ghost/tip")[:3, 3], [0.01, -0.02, 0.15])
    for bad, match in [
        (kinematics.Config(np.nan, 0.0, 0.1), "L > 0"),
        (kinematics.Config(0.16, np.inf, 0.1), "a finite φ"),
        (kinematics.Config(0.16, 0.0, -0.1), "θ ≥ 0"),
    ]:
        with pytest.raises(ValueError, match=match):
            viewer.update(bad)
        with pytest.raises(ValueError, match=f"ghost must be a Config with {match}"):
            viewer.update(BENT, ghost=bad)


def test_the_layout_gives_the_page_the_scenes_fixed_parameters(scene):
    layout = scene.page_layout()
    assert layout["modules"] == [G.n_links] and layout["pitch"] == scene.pitch
    assert layout["tendon_module"] == [0, 0, 0] and layout["plate_thickness"] == 0
    np.testing.assert_array_equal(layout["holes"], G.tendon_holes)
    m = scene.transforms(BENT)
    assert layout["tip_radius"] == m[scene.paths.index("/origami/tip"), 0, 0]
    assert layout["ghost_tip_radius"] == m[scene.paths.index("/origami/ghost/tip"), 0, 0]
    trail = rows(scene, "/origami/trail/")
    assert layout["trail_radii"] == m[trail, 0, 0].tolist()
    for group, (first, end) in layout["slices"].items():
        prefix = {"units": "units/", "rings": "rings/", "tendons": "tendons/", "tip": "tip",
                  "trail": "trail/", "ghost_links": "ghost/shape/links/",
                  "ghost_rings": "ghost/shape/rings/", "ghost_tip": "ghost/tip"}[group]  # fmt: skip
        assert all(p.startswith(f"/origami/{prefix}") for p in scene.paths[first:end]), group
    assert sum(end - first for first, end in layout["slices"].values()) == len(scene.paths)
    assert json.loads(json.dumps(layout)) == layout  # JSON keeps every float


def test_a_stack_viewer_sends_config_frames_of_every_module():
    from origami_lab.geometry import StackGeometry
    from origami_lab.viewer.stack import StackViewer

    with StackViewer(StackGeometry.uniform(2)) as v:
        sent = []
        v._server.send_frame = sent.append
        cfg = kinematics.Config(np.array([0.15, 0.16]), np.array([0.3, -1.0]), np.array([0.4, 0.2]))
        v.update(cfg, ghost=cfg._replace(theta=np.array([0.1, 0.5])))
        layout = v.scene.page_layout()
        assert layout["modules"] == [5, 5] and layout["tendon_module"] == [0, 0, 0, 1, 1, 1]
        assert layout["slices"]["plates"] == [len(v.scene.paths) - 1, len(v.scene.paths)]
        got = unpack_config(sent[-1], n_modules=2)
        assert got["cfg"].tolist() == [0.15, 0.3, 0.4, 0.16, -1.0, 0.2]  # module after module
        assert got["kind"] == "shape" and got["ghost"].tolist() == [0.15, 0.3, 0.1, 0.16, -1.0, 0.5]
        assert len(sent[-1]) == 16 + 8 * 12 and v.config.L.shape == (2,)
        with pytest.raises(ValueError, match=r"of 1 module\(s\) and ghost kind 1 holds 12"):
            unpack_config(sent[-1])
        with pytest.raises(ValueError, match="needs 6 numbers of the shape"):
            pack_config([0.15, 0.3, 0.4], n_modules=2)


def test_a_trail_message_is_strict_json_whatever_the_tips():
    """A page's JSON.parse refuses Infinity and NaN (a tube of L = 1e308 has its tip at
    infinity): the greeting leaves such tips out, and keeps the counts modulo 2³²."""
    from origami_lab.viewer.page import trail_message

    def refuse(constant):
        raise ValueError(f"not JSON: {constant}")

    tips = np.array([[0.0, 0.0, np.inf], [0.0, 0.0, 0.1], [np.nan, 0.0, 0.0]])
    msg = json.loads(
        trail_message(tips, trail_epoch=1, trail_pushes=2**32 + 3), parse_constant=refuse
    )
    assert msg == {"type": "origami_trail", "points": [[0.0, 0.0, 0.1]], "epoch": 1, "pushes": 3}
