"""The bring-up self-test (issue 15): every injected fault gets exactly its verdict.

Each fault of :mod:`origami_lab.rig.faults` is given to ``mock://`` and to ``sim://``
(the compiled firmware on simavr, the fault at the pins) and must fail exactly the
checks listed in :data:`FAULTS`, with those codes; a healthy rig passes every check.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import serial
from conftest import require, require_tool

from origami_lab import cli, rig
from origami_lab.rig import faults, selftest, wire

SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")
MOCK = "mock://?speed=max&seed=3"
SIM = "sim://?speed=max&seed=3"

FAULTS = {
    "open:2": {("resistance", "channel 2"): "open"},
    "short:1-2": {("motors", "motor 1"): "crosstalk", ("motors", "motor 2"): "crosstalk"},
    "r4:1:470": {("resistance", "channel 1"): "wrong_r4"},
    "reversed:1": {("motors", "motor 1"): "reversed"},
    "swapped:1-2": {("motors", "motor 1"): "swapped", ("motors", "motor 2"): "swapped"},
    "stuck:2": {("switches", "switch 2"): "stuck_closed"},
    "stuck:3:open": {("switches", "switch 3"): "never_closes"},
    "dead-supply": {("motors", f"motor {k}"): "no_supply" for k in (1, 2, 3)},
}
"""Fault → the failed checks it must give, {(step, item): code}, and no others."""


@pytest.fixture(scope="module")
def sim_built():
    require_tool("make", "avr-gcc", "avr-size", "cc")
    require(SIMAVR_HEADER.exists(), f"needs libsimavr-dev ({SIMAVR_HEADER})")
    from origami_lab.rig import sim

    return sim.build(115200)


def _check_healthy(report: selftest.SelfTestReport) -> None:
    assert report.ok, report.table()
    assert all(c.ok is True for c in report.checks), report.table()
    assert [c.step for c in report.checks] == ["handshake"] + [
        s for s in selftest.STEPS[1:] for _ in range(3)
    ]


def test_a_healthy_mock_rig_passes_clean():
    _check_healthy(rig.self_test(MOCK, progress=False))


def test_a_healthy_simulated_chip_passes_clean(sim_built):
    _check_healthy(rig.self_test(SIM, progress=False))


@pytest.mark.parametrize("fault", FAULTS)
def test_each_fault_on_the_mock_gets_exactly_its_verdict(fault):
    report = rig.self_test(f"{MOCK}&fault={fault}", progress=False)
    assert report.failed() == FAULTS[fault], report.table()


@pytest.mark.parametrize("fault", FAULTS)
def test_each_fault_on_the_simulated_chip_gets_exactly_its_verdict(sim_built, fault):
    report = rig.self_test(f"{SIM}&fault={fault}", progress=False)
    assert report.failed() == FAULTS[fault], report.table()


def test_the_verdicts_say_what_to_do():
    words = {
        "open:2": "thread 2 is not connected",
        "r4:1:470": "470 Ω instead of 10 Ω",
        "reversed:1": "swap motor 1's two leads",
        "swapped:1-2": "motors 1 and 2 are swapped",
        "short:1-2": "threads 1 and 2 touch",
        "dead-supply": "motor supply",
        "stuck:2": "stuck closed",
    }
    for fault, text in words.items():
        report = rig.self_test(f"{MOCK}&fault={fault}", progress=False)
        assert text in report.failures[0].verdict, (fault, report.failures[0].verdict)


def test_firmware_older_than_the_kit_gets_the_flash_advice():
    report = rig.self_test(f"{MOCK}&fault=old-firmware", progress=False)
    assert report.failed() == {("handshake", "firmware"): "old_firmware"}
    verdict = report.failures[0].verdict
    assert "0.0.1 is older than this kit's 0.1.0" in verdict and "origami-lab flash" in verdict


def test_a_board_that_never_says_hello_gets_the_flash_advice():
    report = rig.self_test("mock://?reset_on_open=60", progress=False, timeout=0.3)
    assert report.failed() == {("handshake", "firmware"): "no_hello"}
    assert "flash" in report.failures[0].verdict and report.hello is None
    assert len(report.checks) == 1


def test_without_anyone_to_press_the_switches_those_checks_say_so():
    report = rig.self_test(MOCK, progress=False, ask=None)
    assert report.ok
    sw = [c for c in report.checks if c.step == "switches"]
    assert all("not checked" in c.verdict for c in sw)


def test_a_switch_nobody_presses_fails_with_the_far_end_verdict():
    report = rig.self_test(MOCK, progress=False, ask=lambda prompt: None, press_timeout=0.2)
    assert report.failed() == {("switches", f"switch {k}"): "far_end_open" for k in (1, 2, 3)}


def test_the_student_is_asked_to_press_and_let_go_each_switch():
    with rig.open_rig(MOCK) as r:
        asked = []
        student = selftest.simulated_student(r.serial.bench)

        def ask(prompt):
            asked.append((prompt.action, prompt.switch))
            student(prompt)

        assert rig.self_test(r, progress=False, ask=ask).ok
    assert asked == [(a, k) for k in (1, 2, 3) for a in ("press", "release")]


def test_every_tendon_is_home_after_a_healthy_test():
    with rig.open_rig(MOCK) as r:
        rest = r.truth().lengths.copy()
        assert rig.self_test(r, progress=False).ok
        assert np.allclose(r.truth().lengths, rest, atol=0.5e-3)  # within the switch margin
        r.start_stream(100)  # the test left the stream off and every motor stopped
        assert not r.read_for(0.2)["motors"].any()


def test_an_interrupted_test_leaves_every_motor_stopped():
    """KeyboardInterrupt in the middle of a pulse (the kernel's stop button)."""
    with rig.open_rig(MOCK) as r:
        read = r.read
        seen = []

        def interrupting_read(timeout=0.0):
            s = read(timeout)
            if len(s) and s["motors"].any():
                seen.append(s["t"][-1])
                raise KeyboardInterrupt
            return s

        r.read = interrupting_read
        with pytest.raises(KeyboardInterrupt):
            rig.self_test(r, progress=False)
        del r.read
        assert seen, "the test never ran a motor"
        r.start_stream(100)
        s = r.read_for(0.3)
        assert not s["motors"].any()
        l0 = r.truth().lengths
        r.read_for(0.3)
        assert np.allclose(r.truth().lengths, l0, rtol=0, atol=1e-6)  # coasting has ended


def test_a_pulse_stops_at_once_when_a_limit_switch_closes():
    with rig.open_rig(MOCK) as r:
        t = selftest._Tester(r, selftest._Progress(False, None, None), None, 1.0)
        r.start_stream(selftest.RATE_HZ)
        t.rest()
        l0 = r.truth().lengths
        read, pressed = r.read, []

        def press_when_running(timeout=0.0):
            s = read(timeout)
            left_home = len(s) and not s["flags"][-1] & wire.FLAG_LIMITS[0]
            if left_home and s["motors"][-1, 0] and not pressed:
                pressed.append(float(s["t"][-1]))
                r.serial.bench.press_switch(1)  # as the pulled-in end would
            return s

        r.read = press_when_running
        out = t.pulse(0, +1, selftest.PULSE_S)
        del r.read
        assert pressed and out["stopped"] == "limit"
        travel = l0[0] - r.truth().lengths[0]
        assert 0 < travel < 1.5e-3  # a full pulse pulls about 7 mm


def test_a_pulse_stops_at_once_on_a_movement_larger_than_a_pulse_gives(monkeypatch):
    monkeypatch.setattr(selftest, "MAX_PULSE_OHM", 0.03)  # a pull moves tendon 1 ~0.15 Ω
    report = rig.self_test(MOCK, progress=False)
    m1 = next(c for c in report.checks if c.item == "motor 1")
    assert m1.figures["stopped"] == "too far"
    assert abs(m1.figures["delta_ohm"][0]) < 0.06


def test_the_report_saves_beside_the_calibration(tmp_path):
    report = rig.self_test(f"{MOCK}&fault=open:2", progress=False)
    path = report.save(tmp_path)
    assert path.parent == tmp_path and path.name == f"selftest-{report.hello['board_id']:08x}.json"
    data = json.loads(path.read_text())
    assert data["ok"] is False and data["hello"]["fw_version"] == [0, 1, 0]
    back = selftest.SelfTestReport.load(path)
    assert back.failed() == report.failed() and back.table() == report.table()
    (tmp_path / "other.json").write_text("{}")
    with pytest.raises(ValueError, match=r"other\.json: not a self-test report"):
        selftest.SelfTestReport.load(tmp_path / "other.json")


def test_the_table_lists_what_to_fix():
    table = rig.self_test(f"{MOCK}&fault=swapped:1-2", progress=False).table()
    assert "2 of 13 checks failed" in table
    assert "1. motor 1: pulls tendon 2" in table


@pytest.mark.parametrize(
    ("text", "parsed"),
    [
        ("open:2", (faults.Fault("open", (1,)),)),
        ("short:1-3,reversed:2", (faults.Fault("short", (0, 2)), faults.Fault("reversed", (1,)))),
        ("r4:1:470", (faults.Fault("r4", (0,), 470.0),)),
        ("stuck:2", (faults.Fault("stuck", (1,), 1.0),)),
        ("stuck:2:open", (faults.Fault("stuck", (1,), 0.0),)),
        ("dead-supply", (faults.Fault("dead-supply"),)),
    ],
)
def test_fault_syntax(text, parsed):
    assert faults.parse_faults(text) == parsed
    assert ",".join(map(str, parsed)) == text.replace("stuck:2:closed", "stuck:2")


@pytest.mark.parametrize(
    "bad",
    ["open", "open:0", "short:1-1", "r4:1:-5", "r4:1", "melted:1", "stuck:2:sideways", "swapped:1"],
)
def test_a_fault_not_understood_is_refused_by_name(bad):
    with pytest.raises(serial.SerialException, match=f"fault must be .*got {bad}"):
        serial.serial_for_url(f"mock://?fault={bad}")


def test_sim_urls_refuse_a_hello_the_compiled_firmware_cannot_send():
    with pytest.raises(serial.SerialException, match="old-firmware is mock:// only"):
        serial.serial_for_url("sim://?fault=old-firmware")


def test_a_fault_on_a_channel_the_rig_lacks_is_refused():
    with pytest.raises(rig.RigError, match="names channel 4, the rig has 1 to 3"):
        rig.open_rig("mock://?fault=open:4")


def test_a_healthy_coupling_is_the_plant():
    from origami_lab.rig.plant import Plant

    a, b = Plant(seed=1), Plant(seed=1)
    c = faults.Coupling(b)
    for _ in range(5):
        a.step(0.01, (0.5, 0, -0.2))
        c.step(0.01, (0.5, 0, -0.2))
        assert np.array_equal(a.counts(), c.counts()) and a.limit_list() == c.limit_list()


def test_touching_threads_both_read_their_parallel_pair():
    from origami_lab.rig.plant import Plant

    p = Plant(seed=1, params=None)
    c = faults.Coupling(p, faults.parse_faults("short:1-2"))
    r = p.resistance()
    both = 2 / (1 / r[0] + 1 / r[1])
    clean = p.params.sensor.chain.adc_input(np.array([both, both, r[2]]))
    v = np.array(c.adc_volts())
    assert np.allclose(v, clean, atol=6 * p.params.sensor.noise_v)


def test_cli_selftest(tmp_path, capsys):
    assert cli.main(["selftest", MOCK, "--save", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "all 13 checks passed" in out
    assert len(list(tmp_path.glob("selftest-*.json"))) == 1
    assert cli.main(["selftest", f"{MOCK}&fault=reversed:1"]) == 1
    assert "swap motor 1's two leads" in capsys.readouterr().out


def test_cli_selftest_checks_the_save_folder_first_and_no_press_leaves_out_the_presses(
    tmp_path, capsys
):
    """A --save folder that does not exist is refused before the test runs; --no-press
    leaves out the checks that need a hand, also on a simulated rig (review r1)."""
    missing = tmp_path / "nowhere" / "report.json"
    assert cli.main(["selftest", MOCK, "--save", str(missing)]) == 2
    err = capsys.readouterr().err
    assert "does not exist" in err and "nowhere" in err
    assert cli.main(["selftest", MOCK, "--no-press"]) == 0
    out = capsys.readouterr().out
    assert out.count("the pulled-in end was not checked") == 3, out
    assert "without --no-press" in out


def test_the_notebook_widget_turns_a_row_green_or_red_per_check():
    ok = selftest.SelfTestPanel(MOCK)
    assert ok.run().ok
    assert len(ok.rows) == 13 and set(ok.status.values()) == {"PASS"}
    assert "#c8e6c9" in ok.rows[("motors", "motor 1")].value
    assert "all 13 checks passed" in ok.summary.value and ok.prompt.value == ""
    bad = selftest.SelfTestPanel(f"{MOCK}&fault=reversed:1")
    bad.run()
    assert bad.status[("motors", "motor 1")] == "FAIL"
    assert "#ffcdd2" in bad.rows[("motors", "motor 1")].value
    assert [k for k, v in bad.status.items() if v == "FAIL"] == [("motors", "motor 1")]
    assert "1 of 13 checks failed" in bad.summary.value


def test_the_widget_shows_each_prompt_while_it_waits():
    shown = []
    with rig.open_rig(MOCK) as r:
        panel = selftest.SelfTestPanel(r)
        student = selftest.simulated_student(r.serial.bench)

        def ask(prompt):
            shown.append(panel.prompt.value)
            student(prompt)

        panel.run(ask=ask)
    assert len(shown) == 6 and "Press and hold the pulled-in end switch of tendon 1" in shown[0]
    assert panel.prompt.value == ""


def test_a_rig_that_goes_away_midway_ends_with_a_failed_link_check():
    report = rig.self_test("mock://?speed=max&disconnect_after=2", progress=False)
    last = report.checks[-1]
    assert (last.item, last.code, last.ok) == ("link", "lost", False)
    assert "stopped answering during the motors step" in last.verdict
    assert report.checks[1].code == "ok"  # what was found before stays


@pytest.mark.parametrize("modules", [2, 3])
def test_a_healthy_stack_passes_clean(modules):
    """A stack's upper tendons span the modules below and read more than 10.5 Ω: their
    channels are held to the stack's range, and pass (review r1 found them failed)."""
    report = rig.self_test(f"{MOCK}&modules={modules}", progress=False)
    assert report.ok, report.table()
    assert all(c.ok is True for c in report.checks), report.table()
    assert len(report.checks) == 1 + 4 * 3 * modules


def test_a_short_across_modules_is_told_on_a_stack():
    """Threads 2 (module 1) and 5 (module 2, 50 % longer) touching: channel 2 reads the
    two in parallel, out of its range, and motor 2's pull moves channel 5 too, which
    names the pair. (Channel 5, also off its range, is left out of the motor checks.)"""
    report = rig.self_test(f"{MOCK}&modules=2&fault=short:2-5", progress=False)
    failed = report.failed()
    assert failed[("motors", "motor 2")] == "crosstalk", report.table()
    assert set(failed) <= {("motors", "motor 2"), ("resistance", "channel 2")}, report.table()
    words = next(c.verdict for c in report.checks if c.item == "motor 2")
    assert "threads 2 and 5 touch" in words


def test_a_healthy_two_module_stack_on_the_mega_firmware_passes_clean(sim_built):
    """The Mega build and its two-module plant: six channels, each in its own range."""
    from origami_lab.rig import sim

    sim.build(115200, board="mega")
    report = rig.self_test("sim://?board=mega&speed=max&seed=3", progress=False)
    assert report.ok, report.table()


@pytest.mark.parametrize(
    ("query", "words"),
    [
        ("fault=bogus", "fault"),
        ("fault=open:9", "9"),
        ("seed=1&bogus=1", "unknown option 'bogus'"),
    ],
)
def test_a_mistyped_url_is_a_usage_error_not_a_cable_or_firmware_one(query, words, capsys):
    """The URL's own mistake, named, without the cable-and-flash advice (review r1)."""
    report = rig.self_test(f"mock://?{query}", progress=False)
    (check,) = report.checks
    assert (check.item, check.code) == ("url", "bad_url")
    assert words in check.verdict and "flash" not in check.verdict and "cable" not in check.verdict
    assert cli.main(["selftest", f"mock://?{query}"]) == 2
    assert "Fix the URL" in capsys.readouterr().err
