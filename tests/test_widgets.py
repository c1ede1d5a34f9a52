"""The live lab panel driven from Python: commands to the mock, transforms to the viewer.

Every test runs the panel's loop itself with :meth:`LabPanel.step` on ``mock://?speed=max``
(one step is 50 ms of the board's time), except the updater's own tests.
"""

from __future__ import annotations

import asyncio
import contextvars
import dataclasses
import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import tornado.websocket
from conftest import record_mock_take
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import kinematics
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry
from origami_lab.rig.recording import read_recording
from origami_lab.viewer import ManipulatorViewer
from origami_lab.viewer.plot import unpack_rows
from origami_lab.widgets import (
    LabPanel,
    RateLimiter,
    _plot_rows,
    mock_calibration,
    reach_interval,
)

G = ManipulatorGeometry()
STEP_S = 0.05  # board time one step() runs a speed=max mock
FAST = "mock://?seed={seed}&speed=max"


@pytest.fixture(scope="module")
def maps():
    return mock_calibration()


@pytest.fixture(scope="module")
def viewer():
    with ManipulatorViewer(G) as v:
        yield v


@pytest.fixture
def make_panel(maps, viewer):
    """A factory of panels on a fast mock, each closed after the test."""
    panels = []

    def make(seed=1, url=None, stream=True, **kw):
        kw.setdefault("viewer", viewer)
        kw.setdefault("maps", maps)
        kw.setdefault("readout_interval", 0.0)  # every step, however fast the mock runs
        p = LabPanel(url=url or FAST.format(seed=seed), **kw)
        panels.append(p)
        if stream:
            assert p.connect(), p.message
            p.start_streaming(background=False)
        return p

    yield make
    for p in panels:
        p.close()


def run(panel, seconds):
    """Tick the panel through ``seconds`` of board time."""
    for _ in range(round(seconds / STEP_S)):
        panel.step()


def true_lengths(panel):
    return panel.rig.serial.plant.lengths


class Spy:
    """Wraps a rig's set_motors and remembers (board time, duties) of each call."""

    def __init__(self, rig):
        self.calls = []
        self._rig, self._orig = rig, rig.set_motors
        rig.set_motors = self

    def __call__(self, duties, **kw):
        latest = self._rig.latest()
        self.calls.append((None if latest is None else float(latest["t"]), np.array(duties)))
        self._orig(duties, **kw)


# ------------------------------------------------------------------- sliders → rig


def test_the_panel_renews_its_command_while_it_runs_and_it_lapses_after(make_panel):
    """Issue 11: a panel whose loop stops (the updater died, the kernel is busy) must not
    leave the motors running on the driver's keepalive."""
    panel = make_panel(seed=2)
    panel.tendon_sliders[1].value = 125.0  # mm: seconds of travel away
    run(panel, 2.0)  # four times the default hold: renewed all along
    rig = panel.rig
    assert rig.latest()["motors"][1] > 0 and rig.stats["lapsed_commands"] == 0
    t_last = rig.latest()["t"]  # the panel's last command came before this sample
    s = rig.read_for(1.0)  # nobody steps the panel any more
    on = np.any(s["motors"] != 0, axis=1)
    assert on[0] and not on[-1]
    assert s["t"][~on][0] - t_last <= 0.5 + 0.02 + 1e-9  # hold + one 50 Hz sample
    assert rig.stats["lapsed_commands"] == 1


def test_tendon_slider_2_shortens_tendon_2_only(make_panel):
    panel = make_panel(seed=2)
    panel.tendon_sliders[1].value = 135.0  # mm
    np.testing.assert_allclose(panel.target, [G.rest_length, 0.135, G.rest_length])
    run(panel, 0.5)
    assert true_lengths(panel)[1] < G.rest_length - 3e-3  # on its way
    run(panel, 4.0)
    l = true_lengths(panel)
    assert abs(l[1] - 0.135) < 2.5e-3, l
    np.testing.assert_allclose(l[[0, 2]], G.rest_length, atol=1e-3)
    # the loop closed on the estimate: it is what reached the target
    np.testing.assert_allclose(panel.estimate.lengths[-1], panel.target, atol=1.5e-3)


def test_the_loop_closes_on_the_estimate_not_the_truth(make_panel, maps):
    # A calibration that reads every tendon 4 mm long: the controller must believe it.
    offset = 4e-3
    biased = TendonMaps(
        tuple(dataclasses.replace(m, coef=(m.coef[0] + offset, *m.coef[1:])) for m in maps.maps)
    )
    panel = make_panel(seed=13, maps=biased)
    panel.set_target([0.140, 0.140, 0.140])
    run(panel, 5.0)
    np.testing.assert_allclose(true_lengths(panel), 0.140 - offset, atol=1.5e-3)


def test_configuration_sliders_give_the_inverse_kinematics(make_panel):
    panel = make_panel(seed=3)
    s = panel.config_sliders
    s["delta_L"].value = -15.0  # first shorten: a bend needs it
    s["phi"].value = 30.0
    s["theta"].value = 20.0
    want = kinematics.Config(G.rest_length - 0.015, np.radians(30), np.radians(20))
    np.testing.assert_allclose(panel.target, kinematics.config_to_tendons(want, G.d), atol=1e-12)
    back = kinematics.tendons_to_config(panel.target, G.d)
    np.testing.assert_allclose(back, want, atol=1e-9)
    np.testing.assert_allclose([x.value for x in panel.tendon_sliders], panel.target * 1e3)
    run(panel, 5.0)
    truth = kinematics.tendons_to_config(true_lengths(panel), G.d)
    assert abs(np.degrees(truth.theta) - 20) < 3, np.degrees(truth.theta)
    assert abs(np.degrees(truth.phi) - 30) < 10, np.degrees(truth.phi)


def test_tendon_sliders_move_the_configuration_sliders(make_panel):
    panel = make_panel(stream=False)
    panel.tendon_sliders[0].value = 130.0
    cfg = kinematics.tendons_to_config(panel.target, G.d)
    s = panel.config_sliders
    assert s["theta"].value == pytest.approx(np.degrees(cfg.theta))
    assert s["phi"].value == pytest.approx(90.0)  # toward tendon 1, on +y
    assert s["delta_L"].value == pytest.approx((cfg.L - G.rest_length) * 1e3)
    assert "start streaming" in panel.message.lower() or "connect" in panel.message.lower()


def test_unreachable_configuration_says_so_and_sends_nothing(make_panel):
    panel = make_panel(seed=4)
    spy = Spy(panel.rig)
    panel.config_sliders["theta"].value = 30.0  # at ΔL = 0 the outer tendons would lengthen
    assert "out of reach" in panel.message.lower()
    lo, hi = reach_interval(np.radians(30), np.radians(90), G)
    assert f"{lo * 1e3:.1f}" in panel.message and f"{hi * 1e3:.1f}" in panel.message
    assert panel.target is None
    run(panel, 1.0)
    assert spy.calls == []
    assert panel.rig.serial.firmware.commanded == (0, 0, 0)
    np.testing.assert_allclose(true_lengths(panel), G.rest_length)


def test_unreachable_configuration_keeps_the_previous_target(make_panel):
    panel = make_panel(seed=5, stream=False)
    assert panel.set_config(np.radians(15), np.radians(-30), -0.012)
    before = panel.target.copy()
    assert not panel.set_config(np.radians(44), np.radians(-30), 0.0)
    np.testing.assert_array_equal(panel.target, before)


def test_disconnect_stops_the_motors(make_panel):
    panel = make_panel(seed=6)
    panel.tendon_sliders[2].value = 120.0
    run(panel, 0.3)
    ser = panel.rig.serial
    assert ser.firmware.commanded[2] > 0  # pulling tendon 3
    panel.disconnect()
    assert ser.firmware.commanded == (0, 0, 0)
    assert panel.rig is None and not panel.streaming
    assert "motors stopped" in panel.message
    assert panel.step() is None


def test_stop_motors_forgets_the_target(make_panel):
    panel = make_panel(seed=7)
    panel.tendon_sliders[0].value = 125.0
    run(panel, 0.3)
    panel.stop_motors()
    assert panel.target is None
    assert panel.rig.serial.firmware.commanded == (0, 0, 0)
    spy = Spy(panel.rig)
    run(panel, 0.5)
    assert spy.calls == []


def test_set_target_rejects_lengths_out_of_travel(make_panel):
    panel = make_panel(stream=False)
    before = panel.target
    for bad in ([0.16, 0.15, 0.15], [G.min_tendon_length - 1e-3, 0.14, 0.14]):
        with pytest.raises(ValueError, match="target needs 3 tendon lengths"):
            panel.set_target(bad)
        assert panel.target is before or np.array_equal(panel.target, before)


# ------------------------------------------------------------------- rate limiting


def test_sliders_write_nothing_to_the_rig(make_panel):
    panel = make_panel(seed=8)
    spy = Spy(panel.rig)
    written = []
    orig_write = panel.rig.serial.write
    panel.rig.serial.write = lambda data: written.append(bytes(data)) or orig_write(data)
    for x in np.linspace(150, 130, 50):
        panel.tendon_sliders[1].value = float(x)
    assert spy.calls == [] and written == []
    panel.step()
    assert len(spy.calls) == 1


def test_motor_commands_are_rate_limited_in_rig_time(make_panel):
    interval = 0.2
    panel = make_panel(seed=9, command_interval=interval)
    spy = Spy(panel.rig)
    panel.tendon_sliders[1].value = 130.0
    seconds = 3.0
    for k, x in enumerate(np.linspace(130, 140, round(seconds / STEP_S))):
        panel.tendon_sliders[1].value = float(x)  # a drag: a new target every tick
        panel.step()
        assert k < 2 or spy.calls  # it does send
    t = np.array([c[0] for c in spy.calls])
    assert np.all(np.diff(t) >= interval - 1e-9), np.diff(t)
    assert seconds / interval - 2 <= len(t) <= seconds / interval + 1


@settings(max_examples=50, deadline=None)
@given(
    st.floats(0.01, 1.0),
    st.lists(st.floats(0.0, 0.5), min_size=1, max_size=60),
)
def test_rate_limiter_spacing(interval, gaps):
    lim = RateLimiter(interval)
    times = np.cumsum(gaps)
    passed = [t for t in times if lim.ready(t)]
    assert passed[0] == times[0]
    assert np.all(np.diff(passed) >= interval)
    # a refused time came too soon after the last one let through
    for t in times:
        last = max(p for p in passed if p <= t)
        assert t in passed or t - last < interval


def test_rate_limiter_restarts_when_the_clock_goes_back():
    lim = RateLimiter(1.0)
    assert lim.ready(10.0) and not lim.ready(10.5)
    assert lim.ready(0.2)  # the board reset: its clock restarted


# --------------------------------------------------------------------- reachability


@settings(max_examples=100, deadline=None)
@given(st.floats(0.0, np.radians(44)), st.floats(-np.pi, np.pi))
def test_reach_interval_bounds_the_tendon_travel(theta, phi):
    lo, hi = reach_interval(theta, phi, G)

    def lengths(dl):
        return kinematics.config_to_tendons(kinematics.Config(G.rest_length + dl, phi, theta), G.d)

    eps = 1e-6
    if lo <= hi:
        for dl in np.linspace(lo, hi, 5):
            l = lengths(dl)
            assert np.all(l >= G.min_tendon_length - 1e-12) and np.all(l <= G.rest_length + 1e-12)
        assert lengths(hi + eps).max() > G.rest_length
        assert lengths(lo - eps).min() < G.min_tendon_length
    else:  # out of reach at any ΔL: too long on the outside or too short on the inside
        assert lengths(hi).min() < G.min_tendon_length
        assert lengths(lo).max() > G.rest_length


def test_bent_tube_needs_shortening():
    lo, hi = reach_interval(np.radians(30), np.radians(90), G)
    # toward tendon 1: the other two sit at cos(120°) = −1/2
    assert hi == pytest.approx(-0.5 * G.d * np.radians(30))
    assert lo == pytest.approx(-G.stroke + G.d * np.radians(30))


# --------------------------------------------------------------------------- viewer


def test_viewer_shows_the_estimate_and_the_truth_as_ghost(make_panel, viewer):
    panel = make_panel(seed=10)
    rest_tip = viewer.transform("/origami/tip")[:3, 3].copy()
    n0 = viewer.n_updates
    assert panel.set_config(np.radians(25), np.radians(-150), -0.015)
    run(panel, 3.0)
    assert viewer.n_updates > n0
    est = kinematics.Config(*(x[-1] for x in panel.estimate.config))
    tip = viewer.transform("/origami/tip")[:3, 3]
    np.testing.assert_allclose(tip, kinematics.tip_position(est, G.n_links), atol=1e-12)
    assert np.linalg.norm(tip - rest_tip) > 0.01
    # bent toward φ = −150° (between tendons 2 and 3): −x, −y
    assert tip[0] < 0 and tip[1] < 0
    truth = kinematics.tendons_to_config(true_lengths(panel), G.d)
    ghost = viewer.transform("/origami/ghost/tip")[:3, 3]
    np.testing.assert_allclose(ghost, kinematics.tip_position(truth, G.n_links), atol=1e-12)
    assert np.linalg.norm(ghost - tip) < 5e-3  # the estimate is close to the truth


def test_readouts_show_the_estimate(make_panel):
    panel = make_panel(seed=11)
    panel.tendon_sliders[0].value = 140.0
    run(panel, 1.0)
    text = panel.readouts.value
    for x in panel.estimate.lengths[-1]:
        assert f"<td>{x * 1e3:.1f}</td>" in text
    for r in panel.estimate.ohms_filtered[-1]:
        assert f"<td>{r:.3f}</td>" in text
    theta = np.degrees(panel.estimate.config.theta[-1])
    assert f"θ = {theta:.1f}°" in text


def test_readouts_are_refreshed_at_most_once_per_interval(make_panel):
    panel = make_panel(seed=11, readout_interval=3600.0)
    run(panel, 0.5)
    first = panel.readouts.value
    assert "board time" in first  # the first tick shows them
    run(panel, 0.5)
    assert panel.readouts.value == first  # then not again within the interval


# -------------------------------------------------------------------- the live plot


async def _plot_messages(url, until, timeout=10.0):
    """The plot's layout and its rows, read until ``until(rows)`` holds."""
    ws = await tornado.websocket.websocket_connect(url)
    layout, rows = None, np.zeros((0, 0), dtype="<f4")
    try:
        while layout is None or not until(rows):
            msg = await asyncio.wait_for(ws.read_message(), timeout)
            assert msg is not None, "the server closed the plot's websocket"
            if isinstance(msg, str):
                layout = json.loads(msg)
                continue
            new, reset = unpack_rows(msg)
            rows = new if reset or rows.size == 0 else np.vstack([rows, new])
    finally:
        ws.close()
        while await asyncio.wait_for(ws.read_message(), timeout) is not None:
            pass
    return layout, rows


def plot_socket(panel):
    return panel._plot_server.plot_socket_url


def test_the_live_plot_is_rows_of_numbers_the_browser_draws(make_panel):
    panel = make_panel(seed=12)
    panel.tendon_sliders[1].value = 135.0
    run(panel, 2.0)
    h = panel.history()
    layout, rows = asyncio.run(_plot_messages(plot_socket(panel), lambda r: len(r) >= len(h["t"])))
    n = panel.n_tendons
    assert layout["columns"][0] == "t" and len(layout["columns"]) == 1 + 3 * n + 4
    series = layout["lengths"]["series"]
    assert [s["name"] for s in series] == [f"tendon {i + 1}" for i in range(n)]
    assert [s["colour"] for s in series] == ["#d62728", "#2ca02c", "#1f77b4"]  # tab: colours
    # a new page gets the whole window: one row per tick, in mm
    np.testing.assert_allclose(rows[:, 0], h["t"], rtol=1e-6)
    for i, s in enumerate(series):
        np.testing.assert_allclose(rows[:, s["estimate"]], h["lengths"][:, i] * 1e3, rtol=1e-6)
        np.testing.assert_allclose(rows[:, s["truth"]], h["true_lengths"][:, i] * 1e3, rtol=1e-6)
        np.testing.assert_allclose(rows[:, s["target"]], h["target"][:, i] * 1e3, rtol=1e-6)
    x, y = layout["tip"]["estimate"]
    np.testing.assert_allclose(rows[:, [x, y]], h["tip"][:, :2] * 1e3, rtol=1e-5, atol=1e-4)


def test_a_tick_sends_the_history_row_it_added_with_its_frame_in_one_wake_up(
    make_panel, monkeypatch
):
    panel = make_panel(seed=15)
    panel.tendon_sliders[1].value = 135.0
    server = panel._plot_server  # the shared viewer's: patched for this test only
    sent, wakes = [], []
    send_rows, call = server.plot_rows, server._call
    monkeypatch.setattr(
        server, "plot_rows", lambda rows, **kw: (sent.append(np.array(rows)), send_rows(rows, **kw))
    )
    monkeypatch.setattr(server, "_call", lambda fn, *args: (wakes.append(fn), call(fn, *args)))
    for _ in range(20):
        before = len(wakes)
        if panel.step() is None:
            continue
        # the row built from the tick is the history's newest, to the bit
        np.testing.assert_array_equal(sent[-1], _plot_rows(**panel.lab.history(last=1))[0])
        # the frame and the row: one wake-up of the server's loop, to flush them (no timer
        # to wait on first); none when a flush is still due. (Scene commands go apart.)
        flushes = [f for f in wakes[before:] if f != server._store_and_send]
        assert flushes in ([], [server._flush])
    assert len(sent) >= 10 and server._flush in wakes
    assert np.isfinite(sent[-1]).all()  # a target and a truth: no NaN left in the row


def test_the_live_plot_keeps_a_fixed_window(make_panel):
    panel = make_panel(seed=13, plot_window=1.0)
    run(panel, 3.0)
    _, rows = asyncio.run(_plot_messages(plot_socket(panel), lambda r: len(r) > 0))
    assert rows[-1, 0] - rows[0, 0] <= 1.0 + 1e-6
    assert len(rows) == len(panel.history()["t"])


def test_a_panel_without_3d_view_still_streams_its_plot(maps):
    panel = LabPanel(url=FAST.format(seed=14), viewer=False, maps=maps, readout_interval=0)
    try:
        assert panel.connect(), panel.message
        panel.start_streaming(background=False)
        run(panel, 1.0)
        assert not panel._plot_server.scene  # a plot server only: no meshcat page
        n = len(panel.history()["t"])  # the updater ticks by hand here: no new rows
        _, rows = asyncio.run(_plot_messages(plot_socket(panel), lambda r: len(r) >= n))
        assert len(rows) == n > 0
    finally:
        panel.close()
    with pytest.raises(RuntimeError, match="closed"):
        panel._plot_server.plot_rows(np.zeros((1, 14)))


# --------------------------------------------------------------- widgets and threads

# What ipykernel keeps per message (ipykernel 7.0.x reads it with ContextVar.get() when a
# widget sends its state, and raises LookupError in a thread that does not have it).
_SHELL_PARENT = contextvars.ContextVar("shell_parent")


def _widgets(widget):
    yield widget
    for child in getattr(widget, "children", ()):
        yield from _widgets(child)


def test_the_updater_changes_widgets_only_on_the_kernel_loop(maps):
    """As in a kernel: the panel is built inside a running event loop that holds the
    cell's context; every widget change must happen on that loop's thread, in a context
    where ipykernel 7.0.x's ``shell_parent`` lookup succeeds (ipython/ipykernel#1450)."""
    changes, failures = [], []

    def spy(change):
        try:
            _SHELL_PARENT.get()  # what ipykernel 7.0.x does to send the widget's message
        except LookupError as e:
            failures.append((threading.current_thread().name, change["name"], e))
        changes.append((threading.current_thread(), change["owner"], change["name"]))

    async def cell():
        _SHELL_PARENT.set({"msg_id": "cell-1"})
        url = "mock://?seed=15&speed=4&disconnect_after=16"  # lost after 4 s of wall time
        panel = LabPanel(url=url, viewer=False, maps=maps)
        for w in _widgets(panel.widget):
            w.observe(spy, names=["value", "disabled"])
        try:
            assert panel.connect(), panel.message
            panel.start_streaming()  # the updater thread
            panel.tendon_sliders[1].value = 140.0
            for _ in range(30):  # the kernel is free: it runs the updater's changes
                await asyncio.sleep(0.05)
            n_free = panel.n_steps
            time.sleep(1.0)  # a cell that blocks the kernel: the rig keeps streaming
            n_blocked = panel.n_steps - n_free
            await asyncio.sleep(0.3)
            readouts = panel.readouts.value
            for _ in range(600):  # lost mid-stream (within 30 s on a loaded machine)
                await asyncio.sleep(0.05)
                if "Lost the rig" in panel.status.value:
                    break
            return panel, n_blocked, readouts
        finally:
            panel.close()

    panel, n_blocked, readouts = asyncio.run(cell())
    assert not failures, failures[:3]
    assert "board time" in readouts  # the updater's readouts arrived
    assert "Lost the rig" in panel.status.value and panel.start_button.disabled
    main = threading.main_thread()
    assert {t.name for t, _, _ in changes} == {main.name}
    assert n_blocked > 5, "the updater stopped while a cell blocked the kernel"


# ------------------------------------------------------------------ connect, record


def test_connect_failures_are_messages(make_panel):
    panel = make_panel(stream=False, connect_timeout=0.3)
    assert not panel.connect("mock://?bogus=1")
    assert "unknown option" in panel.message and panel.rig is None
    # a board that never boots does not answer
    assert not panel.connect("mock://?reset_on_open=100")
    assert panel.message.startswith("No answer from") and "no HELLO" in panel.message
    assert not panel.connect("/dev/does-not-exist")
    assert "Could not connect" in panel.message
    panel.start_streaming()
    assert "Connect a rig first" in panel.message and not panel.updating


def test_rig_lost_mid_stream_is_reported(make_panel):
    panel = make_panel(url="mock://?seed=1&speed=max&disconnect_after=1")
    panel.tendon_sliders[1].value = 140.0
    run(panel, 2.0)
    assert panel.rig is None and not panel.streaming
    assert panel.message.startswith("Lost the rig")


def test_record_to_file(make_panel, tmp_path):
    panel = make_panel(seed=12)
    path = tmp_path / "live.rec"
    panel.record_box.value = str(path)
    panel.record_button.value = True  # the toggle, as a student clicks it
    assert panel.message == f"Recording to {path}."
    run(panel, 1.0)
    panel.record_button.value = False
    rec = read_recording(path)
    assert len(rec.samples) >= 0.9 * 50  # 1 s at 50 Hz
    assert len(rec.header["calibration"]["maps"]) == 3


# ------------------------------------------------------------------------- updater


def updater_threads():
    return [t for t in threading.enumerate() if t.name == "LabPanel updater"]


def wait_for(condition, timeout=20.0):
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def test_background_updater_starts_and_stops_cleanly(make_panel):
    panel = make_panel(stream=False, viewer=False, refresh_hz=50)
    assert panel.connect()
    panel.start_streaming()
    assert panel.updating and len(updater_threads()) == 1
    panel.start_updates()  # a second start keeps the one thread
    assert len(updater_threads()) == 1
    assert wait_for(lambda: panel.n_steps >= 5), "the updater never ticked"
    panel.stop_streaming()
    assert not panel.updating and updater_threads() == []
    n = panel.n_steps
    time.sleep(0.1)
    assert panel.n_steps == n
    panel.start_streaming()
    assert wait_for(lambda: panel.n_steps >= n + 3)
    panel.disconnect()
    assert not panel.updating and updater_threads() == []


def test_close_while_streaming_in_real_time_leaves_no_thread(maps):
    before = set(threading.enumerate())
    panel = LabPanel(url="mock://?seed=1&speed=1", maps=maps, refresh_hz=20)
    assert panel.connect()
    panel.start_streaming()
    panel.tendon_sliders[1].value = 140.0
    assert wait_for(lambda: panel.n_steps >= 3)
    panel.close()
    assert wait_for(lambda: set(threading.enumerate()) <= before, timeout=10)


def test_updater_stops_when_the_rig_is_lost(make_panel):
    panel = make_panel(url="mock://?seed=1&speed=max&disconnect_after=0.5", stream=False,
                       viewer=False)  # fmt: skip
    assert panel.connect()
    panel.start_streaming()
    assert wait_for(lambda: not panel.updating)
    assert panel.message.startswith("Lost the rig") and updater_threads() == []


def test_a_short_recording_at_speed_max_fills_the_plot_and_says_it_ended(make_panel, tmp_path):
    """A 1 s take played as fast as read: it used to leave an empty plot and "Lost the
    rig ... Check the cable"."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 1.0, duties=[0.4, 0.0, 0.2])
    panel = make_panel(url=f"replay://{path}?speed=max", stream=False, viewer=False)
    assert panel.connect(), panel.message
    panel.start_streaming()
    assert wait_for(lambda: not panel.updating)
    h = panel.history()
    assert len(h["t"]) >= 8 and h["t"][-1] - h["t"][0] >= 0.8  # the whole take, not a point
    _, rows = asyncio.run(_plot_messages(plot_socket(panel), lambda r: len(r) >= len(h["t"])))
    np.testing.assert_allclose(rows[:, 0], h["t"], rtol=1e-6)  # the browser has them all
    assert panel.message.startswith("End of the recording") and "1.0 s" in panel.message
    assert "Lost the rig" not in panel.status.value and panel.start_button.disabled


def test_a_replay_uses_the_calibration_and_rate_it_was_recorded_with(make_panel, maps,
                                                                    tmp_path):  # fmt: skip
    """A panel's take played in a panel with no maps of its own: it used to be read with
    the mock's maps ("This panel uses the mock's calibration") and filtered at 50 Hz."""
    theirs = TendonMaps(
        tuple(dataclasses.replace(m, coef=(m.coef[0] + 4e-3, *m.coef[1:])) for m in maps.maps)
    )
    recorder = make_panel(seed=5, maps=theirs, rate_hz=100, viewer=False)
    path = recorder.start_recording(tmp_path / "take.rec")
    run(recorder, 0.5)
    recorder.close()
    panel = make_panel(url=f"replay://{path}?speed=max", stream=False, viewer=False, maps=None)
    assert panel.connect(), panel.message
    assert [m.coef for m in panel.estimator.maps.maps] == [m.coef for m in theirs.maps]
    assert panel.estimator.fs_hz == 100.0 and panel.rate_hz == 50
    assert "uses the recording's calibration" in panel.message, panel.message
    assert "recording's 100 Hz" in panel.message and "mock's" not in panel.message


def test_history_holds_one_row_per_tick(make_panel):
    panel = make_panel(seed=14)
    assert len(panel.history()["t"]) == 0
    panel.tendon_sliders[2].value = 145.0
    parts = [panel.step() for _ in range(20)]
    h = panel.history()
    assert len(h["t"]) == 20 and np.all(np.diff(h["t"]) > 0)
    np.testing.assert_allclose(h["lengths"], [p.lengths[-1] for p in parts])
    np.testing.assert_allclose(h["tip"], [p.tip[-1] for p in parts])
    np.testing.assert_allclose(h["target"], np.tile(panel.target, (20, 1)))
    np.testing.assert_allclose(h["true_lengths"][-1], true_lengths(panel))
    panel.stop_streaming()
    panel.start_streaming(background=False)  # a new stream starts a new history
    assert len(panel.history()["t"]) == 0


def snap(slider):
    """What the browser does to a value it is sent: snap it to the slider's step."""
    return slider.min + round((slider.value - slider.min) / slider.step) * slider.step


def test_browser_echoes_of_snapped_values_leave_the_target_alone(make_panel):
    panel = make_panel(stream=False)
    assert panel.set_config(np.radians(17.3), np.radians(101.7), -0.0163)
    target = panel.target.copy()
    for s in (*panel.config_sliders.values(), *panel.tendon_sliders):
        s.value = snap(s)  # the browser sends the snapped value back
    np.testing.assert_array_equal(panel.target, target)
    panel.tendon_sliders[1].value = 137.0  # a real move, by the student
    assert panel.target[1] == pytest.approx(0.137)
    theta = panel.config_sliders["theta"]
    theta.value = snap(theta)  # echo of the FK update
    assert panel.target[1] == pytest.approx(0.137)
    theta.value = theta.value + 2 * theta.step  # a real move again goes through IK
    assert panel.target[1] != pytest.approx(0.137)


def test_a_late_echo_of_a_start_value_leaves_the_target_alone(make_panel):
    """A browser reports a slider's start value once the kernel is free: after the next
    cell moved the slider. Taken as a command, the tip slider's 0 set a new tip target."""
    panel = make_panel(stream=False)
    assert panel.set_config(np.radians(20), np.radians(90), -0.015)
    target = panel.target.copy()
    panel.tip_sliders["y"].value = 2.8e-14  # the start value 0, as the browser computes it
    panel.tendon_sliders[0].value = panel.tendon_sliders[0].max  # its start value, late
    np.testing.assert_array_equal(panel.target, target)
    panel.tip_sliders["y"].value = 20.0  # a real move, by the student
    assert panel.lab.last_ik is not None and panel.lab.last_ik.target[1] == pytest.approx(0.02)


def test_an_estimator_at_a_fractional_rate_is_refused(maps):
    from origami_lab import bridge
    from origami_lab.reconstruction import Estimator

    est = Estimator(bridge.paper_chain(), maps, fs_hz=50.5)
    with pytest.raises(ValueError, match=r"whole number of Hz .*, got 50\.5"):
        LabPanel(estimator=est, viewer=False)


def test_a_four_tendon_panel_has_a_slider_and_a_readout_per_tendon():
    from origami_lab.geometry import even_tendon_angles

    g = ManipulatorGeometry(tendon_angles=even_tendon_angles(4))
    maps4 = mock_calibration(tendons=4)
    url = "mock://?tendons=4&seed=1&speed=max"
    with LabPanel(url=url, geometry=g, maps=maps4, viewer=False, readout_interval=0) as panel:
        assert panel.connect(), panel.message
        panel.start_streaming(background=False)
        assert len(panel.tendon_sliders) == 4
        panel.tendon_sliders[3].value = 135.0
        np.testing.assert_allclose(panel.target, [G.rest_length] * 3 + [0.135])
        run(panel, 3.0)
        assert abs(panel.estimate.lengths[-1][3] - 0.135) < 1.5e-3  # the loop closed
        assert panel.readouts.value.count("<tr>") == 1 + 4
        assert panel.history()["lengths"].shape[1] == 4


# ------------------------------------------------------------------ a stack (issue 14)


def test_a_stack_panel_has_sliders_per_module_and_draws_the_stack():
    from origami_lab.geometry import StackGeometry
    from origami_lab.viewer.stack import StackViewer

    s2 = StackGeometry.uniform(2)
    maps2 = mock_calibration(modules=2)
    url = "mock://?modules=2&seed=5&speed=max"
    with LabPanel(url=url, geometry=s2, maps=maps2, readout_interval=0) as panel:
        assert isinstance(panel.viewer, StackViewer)
        assert panel.connect(), panel.message
        panel.start_streaming(background=False)
        assert len(panel.tendon_sliders) == 6 and len(panel.module_sliders) == 2
        assert panel.tendon_sliders[4].max == pytest.approx(s2.rest_lengths[4] * 1e3)
        assert [panel.tabs.get_title(i) for i in range(3)] == [
            "tendons",
            "modules (IK)",
            "tip (IK)",
        ]
        # bend each module its own way, one slider at a time: an S
        m1, m2 = panel.module_sliders
        m1["delta_L"].value, m2["delta_L"].value = -8.0, -10.0
        m1["phi"].value, m2["phi"].value = 90.0, -90.0
        m1["theta"].value, m2["theta"].value = 15.0, 20.0
        theta, phi = np.radians([15.0, 20.0]), np.radians([90.0, -90.0])
        np.testing.assert_allclose(panel.target, panel.lab.lengths_for(theta, phi, [-8e-3, -0.01]))
        np.testing.assert_allclose(  # the tendon and tip sliders follow
            [s.value for s in panel.tendon_sliders], panel.target * 1e3, atol=0.05
        )
        cfgs = panel.lab.target_configs()
        tip = kinematics.stack_tip_position(cfgs, s2) * 1e3
        assert panel.tip_sliders["x"].value == pytest.approx(tip[0], abs=0.25)
        run(panel, 8.0)
        np.testing.assert_allclose(panel.estimate.lengths[-1], panel.target, atol=1.5e-3)
        # the view draws the estimate's two modules; the truth bends the same two ways
        assert panel.viewer.config.theta.shape == (2,)
        top = panel.viewer.transform("/origami/tip")[:3, 3]
        est = kinematics.Config(*(x[-1] for x in panel.estimate.config))
        np.testing.assert_allclose(top, kinematics.stack_tip_position(est, s2), atol=1e-9)
        truth = panel.rig.truth().config
        assert np.all(np.abs(np.degrees(truth.theta) - [15, 20]) < 2.5)
        assert "module 2: θ = " in panel.readouts.value
        # a bend module 1 cannot take with module 2 straight is refused, in words
        m2["theta"].value = 0.0  # module 2 straight, still shortened: reachable
        before = panel.target.copy()
        m2["delta_L"].value = 0.0
        assert "Out of reach" in panel.message and "module 2" in panel.message
        np.testing.assert_array_equal(panel.target, before)
        # a tip target, and one out of reach
        assert panel.set_tip([0.02, 0.01, 0.27]), panel.message
        assert panel.tip_sliders["z"].value == pytest.approx(270.0)
        panel.tip_sliders["z"].value = panel.tip_sliders["z"].max  # straight up, but bent
        assert panel.message.startswith("Out of reach: the nearest reachable tip")


def test_a_streaming_panel_leaves_scipy_spatial_unimported():
    """scipy.spatial (with the scipy.sparse and scipy.linalg it pulls in) costs a kernel
    about 38 MB: the panel's loop, its truth readouts and its viewer never need it."""
    code = """if True:
        import sys
        from origami_lab.widgets import LabPanel
        panel = LabPanel(url="mock://?seed=1&speed=max", readout_interval=0.0)
        panel.connect()
        panel.start_streaming(background=False)
        panel.tendon_sliders[1].value = 135.0
        steps = [panel.step() for _ in range(20)]
        assert sum(s is not None for s in steps) > 10, steps
        assert "tip error vs the plant's truth" in panel.readouts.value, panel.readouts.value
        panel.close()
        loaded = sorted(m for m in sys.modules if m.startswith("scipy.spatial"))
        assert not loaded, loaded
    """
    subprocess.run([sys.executable, "-c", code], check=True)
