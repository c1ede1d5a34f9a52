"""The live lab's logic without widgets: targets, reachability, the control step, start/stop.

Every test runs :class:`LiveLab` on ``mock://?speed=max`` and calls its step itself (one
step reads 50 ms of the board's time); nothing here needs ipywidgets.
"""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import record_mock_take

from origami_lab import bridge, kinematics
from origami_lab.calibration import TendonMaps
from origami_lab.geometry import ManipulatorGeometry, StackGeometry, even_tendon_angles
from origami_lab.live_lab import (
    HISTORY_ROW_S,
    LiveLab,
    mock_calibration,
    out_of_reach,
    reach_interval,
)
from origami_lab.reconstruction import StreamingReconstructor
from origami_lab.rig import wire
from origami_lab.rig.recording import read_header, read_recording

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


def test_a_lab_stepping_in_real_time_reads_the_port_itself_and_its_command_lapses_after(
    make_lab,
):
    """Issue 12: at speed=1 the step's read reads the port in the stepping thread, so a
    panel's 20 steps a second wake no reader thread (it read the port ~22 times a second
    besides); once the steps stop, the reader stops the last command within its hold."""
    import threading

    lab = make_lab(url="mock://?seed=2&speed=1")
    rig = lab.rig
    lab.set_target([G.rest_length, 0.125, G.rest_length])
    lab.step()
    reader_reads = []
    read = rig.serial.read
    rig.serial.read = lambda size=1: (
        reader_reads.append(threading.current_thread() is rig._thread) or read(size)
    )
    ticks = []
    for _ in range(30):
        ticks.append(lab.step())
        time.sleep(0.05)
    assert sum(reader_reads) <= 12, reader_reads  # about 32 before
    assert sum(t is not None for t in ticks) >= 25 and rig.stats["lapsed_commands"] == 0
    assert any(t.duties is not None and t.duties.any() for t in ticks if t is not None)
    held = rig._hold is not None  # (not when the target is reached: duties all 0)
    time.sleep(1.0)  # the cell that stepped has ended: nobody reads
    s = rig.read()
    assert rig.stats["lapsed_commands"] == held and not s["motors"][-5:].any()
    assert not (s["flags"] & wire.FLAG_WATCHDOG).any()


def test_a_rig_lost_mid_stream_is_a_message(make_lab):
    lab = make_lab(url="mock://?seed=1&speed=max&disconnect_after=1")
    lab.set_target([0.14, 0.14, 0.14])
    run(lab, 2.0)
    assert lab.rig is None and not lab.streaming
    assert lab.message.startswith("Lost the rig") and lab.level == "error"


def play_to_the_end(lab, steps=200):
    """Step ``lab`` until its recording ends; the ticks that read samples."""
    ticks = []
    for _ in range(steps):
        tick = lab.step()
        if tick is not None:
            ticks.append(tick)
        if lab.rig is None:
            return ticks
    raise AssertionError(f"the recording did not end in {steps} steps: {lab.message}")


def played_before_start(make_lab, path):
    """A lab connected to ``replay://path?speed=1`` whose port has played the take to its
    end (the driver read it all meanwhile), not started."""
    lab = make_lab(url=f"replay://{path}?speed=1", start=False)
    end = time.monotonic() + 30.0
    while lab.rig.stats["connected"] and time.monotonic() < end:
        time.sleep(0.05)
    assert not lab.rig.stats["connected"]
    return lab


def test_a_short_recording_at_speed_max_plays_whole_into_the_history(make_lab, tmp_path):
    """start() used to drop what the driver had read, and at speed=max that read played
    a 1 s take whole: the history stayed empty and the end read "Lost the rig"."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 1.0, duties=[0.4, 0.0, 0.2])
    samples = read_recording(path, progress=False).samples
    lab = make_lab(url=f"replay://{path}?speed=max")
    started = lab.message, lab.level
    ticks = play_to_the_end(lab)
    assert sum(len(t.block) for t in ticks) == len(samples)  # every sample, none dropped
    h = lab.history()
    assert len(h["t"]) == sum(t.rows for t in ticks)
    assert h["t"][0] - samples["t"][0] < HISTORY_ROW_S and h["t"][-1] == samples["t"][-1]
    assert np.diff(h["t"]).max() <= HISTORY_ROW_S + 0.011  # curves, not a point per step
    whole = StreamingReconstructor(lab.estimator).process(samples)  # the take read at once
    np.testing.assert_allclose(h["lengths"][-1], whole.lengths[-1], atol=1e-9)
    assert np.isnan(h["true_lengths"]).all()  # a recording carries no truth
    # what it said: a recording plays, and its end is the recording's, not a lost cable
    assert started[0].startswith("Playing the recording") and started[1] == "ok", started
    assert lab.level == "info" and not lab.streaming, lab.message
    assert re.fullmatch(
        rf"End of the recording replay://.*: played {len(samples)} samples, 1\.0 s of "
        r"board time; history\(\) and the plot keep them\. Connect again to play it again\.",
        lab.message,
    ), lab.message


def test_the_end_of_a_recording_with_a_reboot_counts_both_boots_board_time(make_lab, tmp_path):
    """A board that rebooted mid-take starts its clock again: the end said the first
    sample's time to the last one's (takes of 1.0 and 0.3 s read "0.3 s")."""
    first, second = tmp_path / "first.rec", tmp_path / "second.rec"
    hello, _ = record_mock_take(first, 1.0)
    record_mock_take(second, 0.3)
    fields = {f.name: hello[f.name] for f in wire.MESSAGES["HELLO"].fields if f.name in hello}
    both = tmp_path / "rebooted.rec"
    reboot = wire.encode("HELLO", 0, **fields)
    both.write_bytes(first.read_bytes() + reboot + read_header(second)[1])
    samples = read_recording(both, progress=False).samples
    boots = [read_recording(p, progress=False).samples["t"] for p in (first, second)]
    seconds = sum(t[-1] - t[0] for t in boots)  # each boot's first sample to its last
    assert 1.2 < seconds < 1.5 and boots[1][-1] - boots[0][0] < 0.5  # (what it said)
    lab = make_lab(url=f"replay://{both}?speed=max")
    ticks = play_to_the_end(lab)
    assert sum(len(t.block) for t in ticks) == len(samples)
    said = f"played {len(samples)} samples, {seconds:.1f} s of board time;"
    assert said in lab.message, lab.message


def test_a_recording_that_ended_before_start_still_plays(make_lab, tmp_path):
    """At speed=1 the driver reads a replay from the moment it opens: a take shorter
    than the wait before Start is wholly buffered, and its port already closed."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 0.5)
    lab = played_before_start(make_lab, path)
    assert lab.start(), lab.message
    ticks = play_to_the_end(lab)
    assert sum(len(t.block) for t in ticks) == len(read_recording(path, progress=False).samples)
    assert len(lab.history()["t"]) >= 0.4 / HISTORY_ROW_S
    assert lab.message.startswith("End of the recording") and "played" in lab.message


def biased_maps(maps, offset=4e-3):
    """``maps`` reading every tendon ``offset`` [m] longer: a calibration told apart."""
    return TendonMaps(
        tuple(dataclasses.replace(m, coef=(m.coef[0] + offset, *m.coef[1:])) for m in maps.maps)
    )


def coefs(maps):
    return [m.coef for m in maps.maps]


def record_with_the_lab(path, maps, rate_hz=50, seconds=0.5):
    """A take recorded by ``LiveLab.start_recording`` (its header keeps ``maps``)."""
    with LiveLab(maps=maps, rate_hz=rate_hz) as lab:
        assert lab.connect("mock://?seed=4&speed=max") and lab.start(), lab.message
        assert lab.start_recording(path) == path, lab.message
        run(lab, seconds)
    return path


def test_a_replay_reconstructs_with_the_calibration_its_header_keeps(maps, tmp_path):
    """It used to use the mock's maps and say so, with the take's own in its header."""
    theirs = biased_maps(maps)
    path = record_with_the_lab(tmp_path / "take.rec", theirs)
    with LiveLab() as lab:  # no maps given: the recording's are the ones to use
        assert lab.connect(f"replay://{path}?speed=max"), lab.message
        assert coefs(lab.estimator.maps) == coefs(theirs) != coefs(maps)
        assert "uses the recording's calibration" in lab.message, lab.message
        assert "mock's calibration" not in lab.message and lab.level == "ok"
        assert lab.start()
        ticks = play_to_the_end(lab)
    # the estimate is the take read with its own maps
    want = StreamingReconstructor(dataclasses.replace(lab.estimator, maps=theirs))
    whole = want.process(np.concatenate([t.block for t in ticks]))
    np.testing.assert_allclose(ticks[-1].part.lengths[-1], whole.lengths[-1], atol=1e-12)


def test_maps_passed_win_over_a_recordings_and_none_falls_back_to_the_mocks(maps, tmp_path):
    path = record_with_the_lab(tmp_path / "take.rec", biased_maps(maps))
    with LiveLab(maps=maps) as lab:
        assert lab.connect(f"replay://{path}?speed=max"), lab.message
        assert coefs(lab.estimator.maps) == coefs(maps)
        assert "uses the maps passed, not the recording's calibration" in lab.message
    bare = tmp_path / "bare.rec"
    record_mock_take(bare, 0.3)  # no calibration in its header
    with LiveLab() as lab:
        assert lab.connect(f"replay://{bare}?speed=max"), lab.message
        assert coefs(lab.estimator.maps) == coefs(maps)  # the mock's, as LiveLab() makes them
        assert re.search(r"uses the mock's calibration: the recording holds none; pass "
                         r"maps=TendonMaps\.load", lab.message), lab.message  # fmt: skip
        assert lab.level == "warn"


def test_a_replay_is_filtered_at_the_rate_it_was_recorded_at(maps, tmp_path):
    """A 100 Hz take used to be filtered as if at the lab's 50 Hz: its 2 Hz low-pass
    then let 4 Hz through."""
    path = record_with_the_lab(tmp_path / "take.rec", maps, rate_hz=100)
    samples = read_recording(path, progress=False).samples
    assert np.median(np.diff(samples["t"])) == pytest.approx(0.01)
    with LiveLab(maps=maps) as lab:  # rate_hz=50
        assert lab.connect(f"replay://{path}?speed=max"), lab.message
        assert lab.estimator.fs_hz == 100.0 and lab.rig.serial.rate_hz == 100
        assert "filtered at the recording's 100 Hz" in lab.message, lab.message
        assert lab.start()
        ticks = play_to_the_end(lab)
        whole = StreamingReconstructor(lab.estimator).process(samples)
        np.testing.assert_allclose(ticks[-1].part.lengths[-1], whole.lengths[-1], atol=1e-12)
        # a live board after it streams at the rate asked, and is filtered at it again
        assert lab.connect("mock://?seed=1&speed=max") and lab.start(), lab.message
        assert lab.estimator.fs_hz == lab.rate_hz == 50
        run(lab, 0.5)
        assert np.median(np.diff(lab.estimate.t)) == pytest.approx(1 / 50)
        # a take too slow for the 2 Hz low-pass: filtered at the lab's rate, and said
        record_mock_take(tmp_path / "slow.rec", 2.0, rate_hz=4)
        assert lab.connect(f"replay://{tmp_path / 'slow.rec'}?speed=max"), lab.message
        assert lab.estimator.fs_hz == 50 and lab.level == "warn"
        assert "It streamed at 4 Hz but is filtered as if at 50 Hz: cutoff_hz" in lab.message


def test_a_recording_played_with_a_target_keeps_its_samples_in_the_history(make_lab, tmp_path):
    """A target set while a recording plays (a slider moved): the step sent its command
    to a port that had ended, took that for a lost rig and dropped the block it had read,
    so a take already played to its end (speed=1, Start pressed late) left no history
    while the end said "history() and the plot keep them"."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 0.5)
    n = len(read_recording(path, progress=False).samples)
    lab = played_before_start(make_lab, path)
    lab.set_target(np.full(3, G.rest_length - 0.01))
    assert lab.start(), lab.message
    ticks = play_to_the_end(lab)
    assert sum(len(t.block) for t in ticks) == n
    assert all(t.duties is None for t in ticks)  # a recording is not steered
    assert len(lab.history()["t"]) == sum(t.rows for t in ticks) >= 0.4 / HISTORY_ROW_S
    assert lab.message.startswith("End of the recording") and lab.level == "info", lab.message


@pytest.mark.parametrize("press", ["stop_motors", "stop"])
def test_stopping_a_recording_that_has_ended_still_plays_what_it_holds(make_lab, tmp_path, press):
    """Stop motors (or Stop, then Start) on a take already played to its end: the STOP_ALL
    to its ended port read as a lost rig, and the end said "no sample was played"."""
    path = tmp_path / "take.rec"
    record_mock_take(path, 0.5)
    n = len(read_recording(path, progress=False).samples)
    lab = played_before_start(make_lab, path)
    assert lab.start(), lab.message
    getattr(lab, press)()
    assert lab.rig is not None, lab.message
    if not lab.streaming:
        assert lab.start(), lab.message
    ticks = play_to_the_end(lab)
    assert sum(len(t.block) for t in ticks) == n
    assert f"played {n} samples" in lab.message, lab.message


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


# ------------------------------------------------------------------ a stack (issue 14)

S2 = StackGeometry.uniform(2)
STACK_URL = "mock://?modules=2&seed={seed}&speed=max"


@pytest.fixture(scope="module")
def maps2():
    return mock_calibration(modules=2)


@pytest.fixture
def make_stack_lab(maps2):
    labs = []

    def make(seed=1):
        lab = LiveLab(geometry=S2, maps=maps2)
        labs.append(lab)
        assert lab.connect(STACK_URL.format(seed=seed)), lab.message
        assert lab.start(), lab.message
        return lab

    yield make
    for lab in labs:
        lab.close()


def test_the_control_step_drives_a_two_module_mock_to_a_bend_per_module(make_stack_lab):
    lab = make_stack_lab(seed=2)
    assert (lab.n_modules, lab.n_tendons) == (2, 6)
    theta, phi = np.radians([15.0, 20.0]), np.radians([90.0, -90.0])  # an S: two ways
    delta_L = np.array([-8e-3, -10e-3])
    assert lab.set_config(theta, phi, delta_L), lab.message
    # the target is the stack's routing: module 2's tendons span module 1 too
    cfgs = kinematics.Config(np.array([m.rest_length for m in S2.modules]) + delta_L, phi, theta)
    np.testing.assert_allclose(lab.target, kinematics.stack_config_to_tendons(cfgs, S2))
    run(lab, 8.0)
    np.testing.assert_allclose(lab.estimate.lengths[-1], lab.target, atol=1.5e-3)
    truth = lab.rig.truth().config  # per module, never read by the loop
    np.testing.assert_allclose(np.degrees(truth.theta), [15, 20], atol=2.5)
    off = np.degrees(np.angle(np.exp(1j * (truth.phi - phi))))
    np.testing.assert_allclose(off, 0, atol=6)
    np.testing.assert_allclose(lab.target_configs().theta, theta, atol=1e-9)


def test_a_stack_target_out_of_reach_names_the_tendon_and_the_module_below(make_stack_lab):
    lab = make_stack_lab()
    assert lab.set_config(0.0, 0.0, -5e-3)
    before = lab.target.copy()
    # module 1 bent as far as its own tendons allow, module 2 straight: module 2's tendon
    # at 270° passes module 1 on the outside of its bend and would have to lengthen
    theta = np.radians(20)
    dl1 = reach_interval(theta, np.radians(90), S2.modules[0])[1]
    reason = lab.why_not([theta, 0.0], [np.radians(90), 0.0], [dl1, 0.0])
    assert reason.startswith("Out of reach: tendon 5 (module 2's, through module(s) 1)")
    assert "longer than its rest length 304.2 mm" in reason and "at 270°" in reason
    assert "shorten module 2 (ΔL)" in reason
    assert not lab.set_config([theta, 0.0], [np.radians(90), 0.0], [dl1, 0.0])
    assert lab.message == reason and lab.level == "error"
    np.testing.assert_array_equal(lab.target, before)
    # a module's own limit is told as that module's, its tendons numbered as the stack's
    reason = lab.why_not([0.0, np.radians(30)], [0.0, np.radians(90)], [-5e-3, 0.0])
    assert reason.startswith("Module 2, its own tendons' segments in it: Out of reach: θ = 30.0°")
    assert "needs tendon 5 at" in reason or "needs tendon 6 at" in reason
    with pytest.raises(ValueError, match="one θ, φ and ΔL per module"):
        lab.why_not([0.1, 0.1, 0.1], 0.0, 0.0)


def test_a_tip_target_through_the_stack_ik_moves_the_tip_or_says_why_not(make_stack_lab):
    lab = make_stack_lab(seed=3)
    target = np.array([0.02, 0.01, 0.27])
    assert lab.set_tip(target), lab.message
    assert lab.last_ik.reachable
    run(lab, 8.0)
    assert np.linalg.norm(lab.rig.truth().tip - target) < 8e-3  # sensing + PCC error
    before = lab.target.copy()
    assert not lab.set_tip([0.0, 0.0, 0.35])  # above the straight stack
    assert lab.message.startswith("Out of reach: the nearest reachable tip is")
    assert "a tendon only pulls" in lab.message and lab.message.endswith("Nothing sent.")
    np.testing.assert_array_equal(lab.target, before)


def test_a_stacked_board_on_a_one_module_geometry_names_the_stack_to_pass(maps):
    with LiveLab(maps=maps) as lab:
        assert not lab.connect(STACK_URL.format(seed=1))
        assert "geometry=StackGeometry.uniform(2)" in lab.message


def test_the_history_plot_draws_each_modules_bend(make_stack_lab):
    import matplotlib

    matplotlib.use("Agg")
    from origami_lab.live_lab import plot_history

    lab = make_stack_lab()
    assert lab.set_config(np.radians([15.0, 20.0]), np.radians([90.0, -90.0]), [-8e-3, -10e-3])
    run(lab, 1.0)
    fig = plot_history(lab.history(), S2)
    labels = [line.get_label() for line in fig.axes[1].lines]
    assert "θ estimate, module 2" in labels and "θ target, module 1" in labels
    matplotlib.pyplot.close(fig)
