"""The ``origami-lab`` command: one subcommand per lab job.

Each subcommand is a small function ``_cmd_<name>(args) -> int`` registered in
:func:`build_parser`; the heavy imports happen inside it so ``origami-lab --help`` is quick.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from origami_lab import __version__


def _folder(text: str) -> str:
    """An argparse ``type`` for ``--out``: a folder's name; blank would mean the current one."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name a folder, got {text!r}")
    return text


def _number(kind, lo, hi=None):
    """An argparse ``type``: ``kind`` (int or float) in [lo, hi]."""

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
        if not value >= lo or (hi is not None and value > hi):  # NaN fails too
            hi_txt = f" and <= {hi}" if hi is not None else ""
            raise argparse.ArgumentTypeError(f"must be >= {lo}{hi_txt}, got {text}")
        return value

    return parse


#: ``origami-lab demo --task``: the default protocol, and the tip paths of
#: ``demo.TRACK_PATHS`` (written out: importing the demo here is slow).
DEMO_TASKS = ("cyclic", "track-circle", "track-square", "track-figure-eight")


def _cmd_info(args: argparse.Namespace) -> int:
    """Print the kit's version and the paper's default geometry."""
    from origami_lab.geometry import ManipulatorGeometry

    g = ManipulatorGeometry()
    print(f"origami_lab {__version__}")
    print(
        f"geometry: d = {g.d * 1e3:.1f} mm, rest length = {g.rest_length * 1e3:.0f} mm, "
        f"{g.n_links} links, stroke = {g.stroke * 1e3:.0f} mm"
    )
    return 0


def _cmd_pattern(args: argparse.Namespace) -> int:
    """Write the crease pattern as SVG and DXF into ``args.out``."""
    from pathlib import Path

    from origami_lab.fabrication import YoshimuraPattern, parse_sheet

    try:
        pattern = YoshimuraPattern(
            n_units=args.units, n_sides=args.sides, sheet=parse_sheet(args.sheet)
        )
    except ValueError as err:
        print(f"origami-lab pattern: error: {err}", file=sys.stderr)
        return 2
    if args.modules > 1:
        return _write_stack_parts(pattern, args.modules, Path(args.out))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"yoshimura_{pattern.n_units}units_{pattern.n_sides}sides"
    svg = pattern.to_svg(out / f"{stem}.svg")
    dxf = pattern.to_dxf(out / f"{stem}.dxf")
    w, h = pattern.strip_size
    print(f"wrote {svg} and {dxf}")
    print(
        f"strip {w * 1e3:.1f} × {h * 1e3:.1f} mm on {pattern.sheet}; "
        f"{pattern.n_holes} tendon holes and patches"
    )
    print(
        f"folded: rest height {pattern.rest_height * 1e3:.1f} mm, stroke "
        f"{pattern.stroke * 1e3:.1f} mm, d = {pattern.tendon_hole_radius * 1e3:.2f} mm"
    )
    print(f"laser: {pattern.laser.describe()}")
    return 0


def _write_stack_parts(pattern, modules: int, out) -> int:
    """``pattern --modules N``: one tube per module and the plates between them."""
    from origami_lab.fabrication.stack import stack_fabrication
    from origami_lab.geometry import ManipulatorGeometry, StackGeometry

    try:
        stack = StackGeometry.uniform(modules, ManipulatorGeometry.from_pattern(pattern))
        parts = stack_fabrication(stack, pattern)
        for part in parts.modules:
            part.pattern.layout()  # fits the sheet, before anything is written
    except ValueError as err:
        print(f"origami-lab pattern: error: {err}", file=sys.stderr)
        return 2
    files = parts.write(out)
    print(f"wrote {len(files)} files into {out}: " + ", ".join(f.name for f in files))
    for part in parts.modules:
        print(
            f"module {part.module}: turned {math.degrees(part.turn):.0f}°, "
            f"{part.pattern.n_holes} tendon holes, {len(part.pattern.through_holes)} through "
            f"holes for tendons {', '.join(map(str, part.through_tendons)) or 'none'}"
        )
    for plate in parts.plates:
        print(
            f"plate {plate.module}: Ø {2 * plate.radius * 1e3:.1f} mm, holes for tendons "
            f"{', '.join(map(str, plate.tendons))} (tendons {', '.join(map(str, plate.anchored))} "
            f"tied there); {plate.laser.material}"
        )
    print(f"laser: {pattern.laser.describe()}")
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    """Calibrate, run the cyclic protocol (or track a tip path), compare, write the report."""
    if args.task == "cyclic":
        from origami_lab.demo import run_demo, summary

        out = "origami_lab_demo" if args.out is None else args.out
        cycles = 2.0 if args.cycles is None else args.cycles
        result = run_demo(out, seed=args.seed, cycles=cycles)
        print(summary(result))
        return 0
    from origami_lab.demo import run_track_demo, track_summary

    cycles = 1.0 if args.cycles is None else args.cycles
    out = "origami_lab_track" if args.out is None else args.out
    result = run_track_demo(out, path=args.task.removeprefix("track-"), seed=args.seed,
                            cycles=cycles)  # fmt: skip
    print(track_summary(result))
    return 0


def _cmd_monitor(args: argparse.Namespace) -> int:
    """Handshake with a rig and print what it streams, once a second (a first check)."""
    from origami_lab import rig
    from origami_lab.rig import readout

    if args.url is None:
        ports = rig.list_ports()
        for p in ports:
            print(f"{p.device}\t{p.description}")
        if not ports:
            hint = "is the board plugged in? On Linux, is your user in 'dialout'?"
            print(f"no Arduino-like serial port found: {hint} (environment.md)", file=sys.stderr)
            return 1
        print(f"then: origami-lab monitor {ports[0].device}")
        return 0
    try:
        with rig.open_rig(args.url, baudrate=args.baud) as r:
            chain = r.chain  # the readout the board declares in its HELLO
            h = r.hello
            print(f"{args.url}: {h['firmware']} {'.'.join(map(str, h['fw_version']))}, "
                  f"protocol {h['protocol']}, board {h['board_id']:08x}, "
                  f"{h['adc_bits']}-bit ADC on {h['adc_ref_mv'] / 1000:g} V, "
                  f"{h['n_channels']} channels, readout {readout.declared_chain(h)}, "
                  f"{h['rate_min_hz']}–{h['rate_max_hz']} Hz")  # fmt: skip
            r.start_stream(args.rate)
            print("  t [s]   counts (mean)          R [Ω] (paper's bridge)   frames  crc_errors")
            for _ in range(max(1, round(args.seconds))):
                s = r.read_for(1.0)
                counts = s["counts"].mean(axis=0)
                ohms = chain.ohms(counts)
                st = r.stats
                print(f"{s['t'][-1]:7.2f}   " + " ".join(f"{c:6.1f}" for c in counts)
                      + "   " + " ".join(f"{o:7.3f}" for o in ohms)
                      + f"   {st['frames']:6d}  {st['crc_errors']:6d}")  # fmt: skip
    except rig.RigError as e:
        print(f"origami-lab monitor: {e}", file=sys.stderr)
        return 1
    return 0


def _cmd_selftest(args: argparse.Namespace) -> int:
    """Run the guided self-test on a rig; print each verdict, the table; 0 if all pass."""
    from origami_lab import rig
    from origami_lab.rig import selftest

    url = args.url
    if url is None:
        ports = rig.list_ports()
        if not ports:
            why = "is the board plugged in? (or give a URL: origami-lab selftest mock://)"
            print(f"origami-lab selftest: no Arduino-like serial port found: {why}",
                  file=sys.stderr)  # fmt: skip
            return 1
        url = ports[0].device
    if args.save is not None:  # say so now, not after a minute of pulses
        folder = Path(args.save) if Path(args.save).is_dir() else Path(args.save).parent
        if not folder.is_dir():
            print(f"origami-lab selftest: --save {args.save}: the folder {folder} does not "
                  "exist (give an existing folder, or a file in one)", file=sys.stderr)  # fmt: skip
            return 2
    simulated = url.startswith(("mock:", "sim:"))
    if args.no_press:
        ask = None  # the switch checks that need a hand are left out, and say so
    else:
        ask = "auto" if simulated else selftest.terminal_student()

    from tqdm.auto import tqdm

    def show(c: selftest.Check) -> None:  # above the step's progress bar
        tqdm.write(f"  {c.status:<4} {c.item}: {c.verdict}", file=sys.stderr)

    try:
        report = selftest.self_test(url, ask=ask, progress=sys.stderr, on_check=show,
                                    baudrate=args.baud)  # fmt: skip
    except KeyboardInterrupt:
        print("origami-lab selftest: interrupted; every motor was stopped", file=sys.stderr)
        return 130
    if any(c.code == "bad_url" for c in report.checks):  # a usage error, as argparse's
        print(f"origami-lab selftest: {report.checks[0].verdict}", file=sys.stderr)
        return 2
    print(report.table())
    if args.save is not None:
        print(f"saved {report.save(args.save)}")
    return 0 if report.ok else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="origami-lab",
        description="Teaching lab kit for the proprioceptive origami manipulator.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "demo", help="the paper's Fig. 5B on the mock rig: calibrate, run, compare, report"
    )
    p.add_argument("--task", choices=DEMO_TASKS, default="cyclic",
                   help="cyclic: the paper's Fig. 5B (default); track-…: a 10 mm tip path "
                   "in closed loop on both chains, scored against the truth and mocap")  # fmt: skip
    p.add_argument("--out", type=_folder, default=None,
                   help="report folder (default origami_lab_demo, or origami_lab_track "
                   "for a track task)")  # fmt: skip
    p.add_argument(
        "--seed", type=_number(int, 0), default=1, help="seed of the mock rig (default 1)"
    )
    # demo.MIN_CYCLES and MAX_CYCLES, written out: importing the demo here is slow
    p.add_argument("--cycles", type=_number(float, 0.25, 50), default=None,
                   help="16 s cycles, 0.25 to 50 (default 2; 1 for a track task)")  # fmt: skip
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("monitor", help="handshake with a rig and print its samples once a second")
    p.add_argument("url", nargs="?", help="mock://…, sim://…, a serial port; omit to list ports")
    p.add_argument("--rate", type=_number(int, 1), default=50, help="stream rate [Hz] (default 50)")
    p.add_argument("--seconds", type=_number(float, 1, 3600), default=5,
                   help="how long, 1 s to 1 h (default 5 s)")  # fmt: skip
    p.add_argument("--baud", type=_number(int, 300), default=115200,
                   help="serial speed (default 115200)")  # fmt: skip
    p.set_defaults(func=_cmd_monitor)

    p = sub.add_parser("selftest", help="check a newly built rig step by step and say what to fix")
    p.add_argument("url", nargs="?",
                   help="mock://…, sim://…, webserial://, a serial port (default: the "
                   "first Arduino found); mock://?fault=open:2 … shows a verdict")  # fmt: skip
    p.add_argument(
        "--save",
        metavar="PATH",
        help="write the JSON report there (a folder: selftest-<board id>.json)",
    )
    p.add_argument("--baud", type=_number(int, 300), default=115200,
                   help="serial speed (default 115200)")  # fmt: skip
    p.add_argument(
        "--no-press",
        action="store_true",
        help="do not ask to press the limit switches (checks left out)",
    )
    p.set_defaults(func=_cmd_selftest)

    p = sub.add_parser("info", help="print the version and the default geometry")
    p.set_defaults(func=_cmd_info)

    p = sub.add_parser("pattern", help="write the Yoshimura crease pattern (SVG + DXF)")
    p.add_argument("--out", type=_folder, required=True, help="folder to write the files into")
    p.add_argument("--units", type=_number(int, 1), default=5, help="axial units (default 5)")
    p.add_argument(
        "--sides",
        type=int,
        default=3,
        help="corners of the cross-section, a multiple of 3 (default 3)",
    )
    p.add_argument(
        "--sheet",
        default="vls230",
        help="vls230 (default, 406×305 mm bed), A3, A4, letter, or WxH in mm "
        "(at most 3210×2210, the largest laser bed)",
    )
    p.add_argument(
        "--modules",
        type=_number(int, 1, 3),
        default=1,
        help="a stack of 1-3 modules: one tube per module and the plates between (default 1)",
    )
    p.set_defaults(func=_cmd_pattern)

    from origami_lab import flash  # stdlib and pyserial only: cheap to import

    flash.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (FileExistsError, NotADirectoryError) as err:
        print(f"origami-lab {args.command}: error: {err.filename} is a file: --out "
              "needs a folder (it is made if missing)", file=sys.stderr)  # fmt: skip
        return 2
    except (ValueError, OSError) as err:  # bad values or paths the parser could not see
        print(f"origami-lab {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
