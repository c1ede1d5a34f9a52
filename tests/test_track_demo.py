"""`origami-lab demo --task track-circle`: a tip circle in closed loop on proprioception."""

from __future__ import annotations

import io
import json

import pytest

from origami_lab import cli, demo
from origami_lab.calibration import TendonMaps
from origami_lab.rig.plant import ThreadParams


@pytest.fixture(scope="module")
def track(tmp_path_factory):
    out = tmp_path_factory.mktemp("track")
    return demo.run_track_demo(out, seed=1, cycles=1, stream=io.StringIO())


def test_the_report_has_the_tracking_figures_of_both_chains(track):
    m = json.loads((track.out / "metrics.json").read_text())
    assert m == json.loads(json.dumps(track.metrics))
    assert m["task"] == "track-circle" and m["path"]["name"] == "circle r = 10 mm at 0.0625 Hz"
    assert set(m["chains"]) == {"amplified", "paper"}
    for chain in m["chains"].values():
        for model in ("pcc", "corrected"):
            e = chain["paths"]["circle"][model]
            assert e["vs_truth"] > 0 and e["vs_mocap"] > 0 and e["mocap_frames"] > 1500
    best = m["chains"]["amplified"]["paths"]["circle"]["corrected"]
    assert m["tracking_rmse_mm"] == {"vs_truth": best["vs_truth"], "vs_mocap": best["vs_mocap"]}
    names = {p.name for p in track.out.iterdir()}
    assert {"metrics.json", "track_circle.png", "calibration_amplified.json",
            "mocap_fit_paper.csv", "mocap_track_amplified.csv"} <= names  # fmt: skip
    TendonMaps.load(track.out / "calibration_paper.json")


def test_the_amplified_chain_beats_the_goal_and_santoso(track):
    m = track.metrics
    assert m["tracking_rmse_mm"]["vs_truth"] <= 0.6 and m["meets_goal"]
    assert m["tracking_rmse_mm"]["vs_truth"] < m["santoso_2017_mm"]
    amp, paper = (m["chains"][c]["paths"]["circle"] for c in ("amplified", "paper"))
    # The correction, fitted on the star, helps on the circle it never saw …
    assert amp["corrected"]["vs_truth"] < amp["pcc"]["vs_truth"]
    # … and the amplified chain tracks better than the paper's.
    assert amp["corrected"]["vs_truth"] < paper["corrected"]["vs_truth"]
    # Motion capture sees the same error plus its own noise (0.2 mm per axis).
    assert amp["corrected"]["vs_truth"] < amp["corrected"]["vs_mocap"]
    assert amp["corrected"]["vs_mocap"] < amp["corrected"]["vs_truth"] + 0.4


def test_the_threads_play_is_measured_from_the_sweeps(track):
    plant_play = ThreadParams().hysteresis * 1e3
    for chain in track.metrics["chains"].values():
        assert chain["play_mm"] == pytest.approx(plant_play, abs=0.1)
        assert chain["correction"]["fitted_on"] == "star 15 mm"


def test_the_command_runs_the_task_and_keeps_the_default(monkeypatch, tmp_path, capsys):
    calls = []
    monkeypatch.setattr(demo, "run_track_demo", lambda out, **kw: calls.append((out, kw)) or "r")
    monkeypatch.setattr(demo, "track_summary", lambda r: f"summary of {r}")
    assert cli.main(["demo", "--task", "track-circle", "--out", str(tmp_path)]) == 0
    assert calls == [(str(tmp_path), {"path": "circle", "seed": 1, "cycles": 1.0})]
    assert "summary of r" in capsys.readouterr().out
    monkeypatch.setattr(demo, "run_demo", lambda out, **kw: calls.append((out, kw)) or "d")
    monkeypatch.setattr(demo, "summary", lambda r: "default")
    assert cli.main(["demo"]) == 0
    assert calls[-1] == ("origami_lab_demo", {"seed": 1, "cycles": 2.0})


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"path": "spiral"}, "path must be one of"),
        ({"cycles": 0.1}, "cycles must be in"),
        ({"out": " "}, "out must name"),
    ],
)
def test_run_track_demo_refuses_bad_arguments(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        demo.run_track_demo(**{"out": tmp_path / "x", **kwargs})
    assert not (tmp_path / "x").exists()
