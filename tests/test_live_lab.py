"""The live lab's logic without widgets: targets, reachability, the control step, start/stop.

Every test runs :class:`LiveLab` on ``mock://?speed=max`` and calls its step itself (one
step reads 50 ms of the board's time); nothing here needs ipywidgets.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from origami_lab import bridge, kinematics
from origami_lab.geometry import ManipulatorGeometry, even_tendon_angles
from origami_lab.live_lab import LiveLab, mock_calibration, out_of_reach, reach_interval

G = ManipulatorGeometry()
STEP_S = 0.05  # board time one step() reads from a speed=max mock


@pytest.fixture(scope="module")
def maps():
    return mock_calibration()


@pytest.fixture
def make_lab(maps):
    labs = []

    def make(url="mock://?seed=1&speed=max", start=True, **kw):
        kw.setdefault("maps", maps)
        lab = LiveLab(**kw)
        labs.append(lab)
        assert lab.connect(url), lab.message
        if start:
            assert lab.start(), lab.message
        return lab

    yield make
    for lab in labs:
        lab.close()


def run(lab, seconds):
    return [lab.step() for _ in range(round(seconds / STEP_S))]


def test_the_logic_imports_without_ipywidgets():
    code = "import sys, origami_lab.live_lab; assert 'ipywidgets' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True)


# ---------------------------------------------------------------------- reachability


def test_a_target_out_of_reach_gives_its_reason_and_changes_nothing(make_lab):
    lab = make_lab(start=False)
    theta, phi = np.radians(30), np.radians(90)
    reason = lab.why_not(theta, phi, 0.0)  # at ΔL = 0 the two outer tendons would lengthen
    lo, hi = reach_interval(theta, phi, G)
    assert reason.startswith("Out of reach: θ = 30.0°, φ = 90°")
    assert ("tendon 2 at" in reason or "tendon 3 at" in reason) and "tendons only pull" in reason
    assert f"between {lo * 1e3:.1f} and {hi * 1e3:.1f} mm" in reason
    assert not lab.reachable(theta, phi, 0.0)
    assert not lab.set_config(theta, phi, 0.0)
    assert lab.message == reason and lab.level == "error" and lab.target is None
    # shortened enough, the same bend is reachable and its IK is the target
    assert lab.why_not(theta, phi, hi) is None and lab.set_config(theta, phi, hi)
    want = kinematics.config_to_tendons(kinematics.Config(G.rest_length + hi, phi, theta), G)
    np.testing.assert_allclose(lab.target, want, atol=1e-12)


def test_a_bend_no_shortening_can_reach_says_bend_less():
    reason = out_of_reach(np.radians(80), 0.3, -0.01, G)
    assert "no ΔL reaches this bend: bend less" in reason
    lo, hi = reach_interval(np.radians(80), 0.3, G)
    assert lo > hi


def test_a_tendon_pulled_past_its_travel_is_named():
    lo, _ = reach_interval(np.radians(10), np.radians(-30), G)
    reason = out_of_reach(np.radians(10), np.radians(-30), lo - 5e-3, G)
    assert f"shorter than its travel allows, {G.min_tendon_length * 1e3:.1f} mm" in reason


def test_set_target_refuses_lengths_out_of_travel_with_the_range(make_lab):
    lab = make_lab(start=False)
    with pytest.raises(ValueError, match=r"target needs 3 tendon lengths in \[0\.1"):
        lab.set_target([G.rest_length + 1e-3, 0.14, 0.14])
    with pytest.raises(ValueError, match="target needs 3 tendon lengths"):
        lab.set_target([0.14, 0.14])
    assert lab.target is None


# ------------------------------------------------------------------- the control step


def test_the_control_step_drives_the_mock_to_a_target(make_lab):
    lab = make_lab(url="mock://?seed=2&speed=max")
    target = np.array([G.rest_length, 0.135, G.rest_length])
    lab.set_target(target)
    ticks = run(lab, 5.0)
    assert ticks[0].duties[1] > 0.5 > abs(ticks[0].duties[[0, 2]]).max()  # tendon 2 pulls
    truth = lab.rig.truth()
    assert abs(truth.lengths[1] - 0.135) < 2.5e-3, truth.lengths
    np.testing.assert_allclose(truth.lengths[[0, 2]], G.rest_length, atol=1e-3)
    # the loop closed on the estimate: it is what reached the target
    np.testing.assert_allclose(lab.estimate.lengths[-1], target, atol=1.5e-3)
    x = lab.estimate.lengths[-1]
    np.testing.assert_array_equal(lab.duties_for(x), lab.controller(x, target))  # sends nothing
    h = lab.history()
    assert len(h["t"]) == lab.n_steps and np.all(np.isfinite(h["true_tip"]))


def test_the_step_sends_nothing_without_a_target_and_at_most_once_per_interval(make_lab):
    lab = make_lab(command_interval=0.2)
    assert all(t.duties is None for t in run(lab, 0.5))
    np.testing.assert_array_equal(lab.duties_for(np.full(3, 0.14)), 0.0)
    lab.set_target([0.14, 0.14, 0.14])
    sent = [t.block["t"][-1] for t in run(lab, 2.0) if t.duties is not None]
    assert np.all(np.diff(sent) >= 0.2 - 1e-9) and 8 <= len(sent) <= 11


def test_stop_stops_the_motors(make_lab):
    lab = make_lab(url="mock://?seed=6&speed=max")
    lab.set_target([G.rest_length, G.rest_length, 0.12])
    run(lab, 0.5)
    assert lab.duties[2] > 0 and lab.rig.latest()["motors"][2] > 0  # pulling tendon 3
    lab.stop()
    assert not lab.streaming and np.all(lab.duties == 0) and lab.step() is None
    lab.rig.start_stream(50)  # listen again, with nobody controlling
    s = lab.rig.read_for(2.0)
    assert np.all(s["motors"] == 0)
    truth = lab.rig.truth(s["t"][len(s) // 2 :])  # once the motor has run down
    assert np.abs(truth.lengths - truth.lengths[0]).max() < 1e-5  # nothing moves


def test_stop_motors_forgets_the_target_and_the_stream_goes_on(make_lab):
    lab = make_lab(url="mock://?seed=7&speed=max")
    lab.set_target([0.125, G.rest_length, G.rest_length])
    run(lab, 0.3)
    lab.stop_motors()
    assert lab.target is None and lab.streaming
    ticks = run(lab, 0.5)
    assert all(t.duties is None for t in ticks)
    assert np.all(ticks[-1].block["motors"] == 0)


def test_a_rig_lost_mid_stream_is_a_message(make_lab):
    lab = make_lab(url="mock://?seed=1&speed=max&disconnect_after=1")
    lab.set_target([0.14, 0.14, 0.14])
    run(lab, 2.0)
    assert lab.rig is None and not lab.streaming
    assert lab.message.startswith("Lost the rig") and lab.level == "error"


def test_messages_and_state_changes_reach_the_callbacks(maps):
    said, changed = [], []
    lab = LiveLab(
        maps=maps, on_message=lambda *m: said.append(m), on_state=lambda: changed.append(1)
    )
    with lab:
        assert not lab.start() and said[-1] == ("Connect a rig first.", "warn")
        assert lab.connect("mock://?seed=1&speed=max") and said[-1][1] == "ok"
        assert lab.start() and len(changed) == 2
    assert said[-1][0].startswith("Disconnected from mock://") and len(changed) == 3


# -------------------------------------------------------- channels and chain as data


def test_four_tendons_from_the_geometry_drive_a_four_tendon_mock():
    g = ManipulatorGeometry(tendon_angles=even_tendon_angles(4))
    with LiveLab(geometry=g, maps=mock_calibration(tendons=4)) as lab:
        assert lab.n_tendons == 4
        assert lab.connect("mock://?tendons=4&seed=3&speed=max"), lab.message
        assert lab.start()
        theta, phi = np.radians(15), np.radians(180)  # toward tendon 3 (on −x)
        assert lab.set_config(theta, phi, reach_interval(theta, phi, g)[1])
        run(lab, 6.0)
        np.testing.assert_allclose(lab.estimate.lengths[-1], lab.target, atol=1.5e-3)
        # The truth bends the right way. It bends ~5° more: at four tendons the simulated
        # video films the body's least-squares shape, whose edge is shorter than the thread
        # pulled alone during the calibration (a bias of the 4-tendon mock, not of the lab).
        truth = lab.rig.truth()
        assert abs(np.degrees(truth.config.theta) - 15) < 8, np.degrees(truth.config.theta)
        off = np.angle(np.exp(1j * (truth.config.phi - phi)))
        assert abs(np.degrees(off)) < 10, np.degrees(truth.config.phi)
        assert truth.lengths[1] == truth.lengths.min()  # tendon 2 pulled the most


def test_a_board_with_other_channels_than_the_geometry_is_refused(maps):
    with LiveLab(maps=maps) as lab:
        assert not lab.connect("mock://?tendons=4&seed=1&speed=max")
        assert "the board has 4 channels but the geometry 3 tendons" in lab.message
        assert lab.rig is None


def test_the_readout_chain_comes_from_the_boards_hello(make_lab):
    lab = make_lab(url="mock://?chain=amplified&seed=4&speed=max")
    assert lab.estimator.chain == lab.rig.chain != bridge.paper_chain()
    run(lab, 1.0)  # at rest: the estimate reads the rest length through the amplifier
    np.testing.assert_allclose(lab.estimate.lengths[-1], G.rest_length, atol=1.5e-3)
