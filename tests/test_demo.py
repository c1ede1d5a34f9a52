"""`origami-lab demo`: the whole chain on the mock, from calibration to the report."""

from __future__ import annotations

import io
import json
import re

import pytest

from origami_lab import mocap
from origami_lab.calibration import TendonMaps
from origami_lab.cli import main
from origami_lab.demo import progress_stage, run_demo
from origami_lab.rig.plant import MocapParams


@pytest.fixture(scope="module")
def demo_and_log(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    log = io.StringIO()
    return run_demo(out, seed=3, cycles=1, stream=log), log.getvalue()


@pytest.fixture(scope="module")
def demo(demo_and_log):
    return demo_and_log[0]


def test_the_report_folder_has_plots_calibration_take_and_metrics(demo):
    names = {p.name for p in demo.out.iterdir()}
    assert {"reconstruction.png", "path_vs_mocap.png", "calibration.png", "metrics.json",
            "calibration.json", "mocap_take.csv"} <= names  # fmt: skip
    assert {f"video_tendon{i}.txt" for i in (1, 2, 3)} <= names
    for png in demo.out.glob("*.png"):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    metrics = json.loads((demo.out / "metrics.json").read_text())
    assert metrics == json.loads(json.dumps(demo.metrics))
    maps = TendonMaps.load(demo.out / "calibration.json")  # a file the kit can load again
    assert maps.r2 == pytest.approx(metrics["calibration"]["r2"])
    assert mocap.read_motive_csv(demo.out / "mocap_take.csv").frame_rate == 120.0


def test_the_numbers_are_those_of_a_working_chain(demo):
    m = demo.metrics
    assert min(m["calibration"]["r2"]) > 0.97
    assert max(m["calibration"]["rmse_mm"]) < 1.25
    assert max(m["tendon_length_rmse_mm_vs_truth"]) < 1.0
    assert m["tip_rmse_mm_vs_truth"] < 2.0
    assert m["tip_vs_mocap"]["rmse_mm"] < 2.0
    assert min(m["tip_range_mm"][:2]) > 15.0  # the tip really went round
    # The mock's tracker started its take 0.35 s before the board's clock.
    assert m["tip_vs_mocap"]["clock_lag_s"] == pytest.approx(MocapParams().time_offset, abs=0.08)


def test_the_command_prints_a_summary(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "r"), "--cycles", "0.5", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    assert "calibration" in out and "tip vs motion capture" in out and str(tmp_path) in out


def test_the_demo_refuses_a_real_rig(tmp_path):
    with pytest.raises(ValueError, match="runs on the mock"):
        run_demo(tmp_path, url="/dev/ttyACM0")


def test_every_stage_shows_a_tqdm_bar(demo_and_log):
    # tqdm.auto: a widget bar in a notebook, text (here) elsewhere; it was hand-written
    log = demo_and_log[1]
    for stage in ("calibrate tendon 1", "calibrate tendon 3", "cyclic protocol",
                  "compare and report"):  # fmt: skip
        assert re.search(rf"{stage} +100%\|[#█]+\| \d\d:\d\d", log), (stage, log[-500:])


def test_a_stage_callback_drives_its_bar_to_the_end():
    log = io.StringIO()
    step = progress_stage("calibrate tendon 1", log)
    for f in (0.1, 0.5, 0.4, 1.0, 1.0):  # repeats and steps back are harmless
        step(f)
    assert re.search(r"calibrate tendon 1 +100%\|[#█]{10,}\|", log.getvalue())
    assert log.getvalue().endswith("\n")  # closed, so the next stage starts a new line
