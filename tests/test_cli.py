import argparse
import re
import subprocess
import sys

import numpy as np
import pytest

from origami_lab import __version__, bridge, thread
from origami_lab.cli import build_parser, main


def test_info_prints_version(capsys):
    assert main(["info"]) == 0
    assert __version__ in capsys.readouterr().out


def test_no_command_prints_help_and_fails(capsys):
    assert main([]) == 2
    assert "usage" in capsys.readouterr().out


def test_console_script_module_runs():
    out = subprocess.run(
        [sys.executable, "-m", "origami_lab.cli", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert __version__ in out.stdout


def test_pattern_writes_svg_and_dxf(tmp_path, capsys):
    import ezdxf

    from origami_lab.fabrication import YoshimuraPattern

    assert main(["pattern", "--out", str(tmp_path / "laser"), "--units", "2"]) == 0
    svg = tmp_path / "laser" / "yoshimura_2units_3sides.svg"
    dxf = tmp_path / "laser" / "yoshimura_2units_3sides.dxf"
    assert svg.exists() and dxf.exists()
    assert "80% speed 9% power" in capsys.readouterr().out
    holes = ezdxf.readfile(dxf).modelspace().query("CIRCLE")
    assert len(holes) == 2 * YoshimuraPattern(n_units=2).n_holes


def test_pattern_reports_a_sheet_too_small(tmp_path, capsys):
    assert main(["pattern", "--out", str(tmp_path), "--sheet", "A4"]) == 2
    err = capsys.readouterr().err
    assert "does not fit" in err and "A4" in err
    assert not list(tmp_path.iterdir())


def test_pattern_custom_sheet_and_bad_sheet(tmp_path, capsys):
    assert main(["pattern", "--out", str(tmp_path), "--units", "1", "--sheet", "300x200"]) == 0
    assert main(["pattern", "--out", str(tmp_path), "--sheet", "huge"]) == 2
    assert "sheet must be one of" in capsys.readouterr().err


def test_pattern_refuses_a_sheet_no_laser_bed_has(tmp_path, capsys):
    # 1 km square: it ran away (9 GB in 20 s) listing every patch place on the sheet.
    assert main(["pattern", "--out", str(tmp_path / "x"), "--sheet", "1e6x1e6"]) == 2
    assert "largest laser bed, 3210 × 2210 mm" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_monitor_prints_the_handshake_and_the_samples(capsys):
    assert main(["monitor", "mock://?seed=1&speed=max", "--seconds", "2"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert "origami_rig 0.1.0" in out[0] and "10-bit ADC" in out[0]
    rows = np.array([line.split() for line in out[2:]], dtype=float)
    assert rows.shape == (2, 9)
    t, counts, ohms = rows[:, 0], rows[:, 1:4], rows[:, 4:7]
    assert np.diff(t) == pytest.approx(1.0, abs=0.05)  # one line a second of board time
    assert np.all((0 < counts) & (counts < 1023))
    # the printed ohms are the paper's bridge read backwards from the printed counts...
    np.testing.assert_allclose(ohms, bridge.paper_chain().ohms(counts), atol=0.003)
    # ...and at rest each thread reads the top of its range in the paper (full length)
    top = [hi for _, hi in thread.PAPER_TENDON_RANGES]
    np.testing.assert_allclose(ohms, np.broadcast_to(top, ohms.shape), atol=0.03)


def test_monitor_reports_a_rig_that_does_not_answer(capsys):
    assert main(["monitor", "/dev/does-not-exist", "--seconds", "1"]) == 1
    assert "does-not-exist" in capsys.readouterr().err


def test_monitor_without_a_url_lists_ports(capsys, monkeypatch):
    from origami_lab import rig

    monkeypatch.setattr(rig, "list_ports", lambda: [])
    assert main(["monitor"]) == 1
    assert "dialout" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["monitor", "mock://?speed=max", "--rate", "0"], "--rate: must be >= 1, got 0"),
        (["monitor", "mock://?speed=max", "--baud", "0"], "--baud: must be >= 300"),
        (["monitor", "mock://?speed=max", "--seconds", "nan"], "--seconds: must be >= 1"),
        (["monitor", "mock://?speed=max", "--rate", "100000"], r"rate_hz .* \[1, 400\] Hz"),
        (["demo", "--cycles", "0"], "--cycles: must be >= 0.25 and <= 50"),
        (["demo", "--cycles", "1e9"], "--cycles: must be >= 0.25 and <= 50"),
        (["demo", "--cycles", "1e-300"], "--cycles: must be >= 0.25 and <= 50"),  # was padlen
        (["demo", "--out", ""], "--out: must name a folder, got ''"),  # was the current one
        (["demo", "--out", "  "], "--out: must name a folder"),
        (["pattern", "--out", ""], "--out: must name a folder"),
        (["demo", "--seed", "-1"], "--seed: must be >= 0"),
        (["pattern", "--out", "{file}"], "is a file: --out needs a folder"),
        (["demo", "--out", "{file}"], "is a file: --out needs a folder"),
    ],
)
def test_bad_arguments_get_one_clear_line_not_a_traceback(argv, message, tmp_path, capsys):
    (tmp_path / "notes.csv").write_text("x")
    argv = [a.replace("{file}", str(tmp_path / "notes.csv")) for a in argv]
    try:
        code = main(argv)
    except SystemExit as e:  # argparse's own exit for a value its type refused
        code = e.code
    assert code == 2
    err = capsys.readouterr().err
    assert re.search(message, err), err
    assert "Traceback" not in err


def test_the_demo_bounds_are_the_commands():
    from origami_lab import demo

    parser = build_parser()
    cycles = next(a for a in parser._subparsers._group_actions[0].choices["demo"]._actions
                  if a.dest == "cycles")  # fmt: skip
    assert cycles.type(str(demo.MIN_CYCLES)) == demo.MIN_CYCLES
    assert cycles.type(str(demo.MAX_CYCLES)) == demo.MAX_CYCLES
    for bad in (demo.MIN_CYCLES * 0.99, demo.MAX_CYCLES * 1.01):
        with pytest.raises(argparse.ArgumentTypeError):
            cycles.type(str(bad))


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"cycles": 1e-300}, r"cycles must be in \[0.25, 50\]"), ({"out": ""}, "out must name")],
)
def test_run_demo_refuses_what_the_command_refuses(tmp_path, kwargs, message):
    from origami_lab.demo import run_demo

    with pytest.raises(ValueError, match=message):
        run_demo(**{"out": tmp_path, **kwargs})
    assert not list(tmp_path.iterdir())
