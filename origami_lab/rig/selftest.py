"""Bring-up: a guided self-test that says, in words, what is wrong with a new rig.

::

    from origami_lab import rig

    report = rig.self_test("mock://?speed=max")       # or an open Rig, or "/dev/ttyACM0"
    print(report.table())
    report.save("calibration/")                       # selftest-<board id>.json beside it

or ``origami-lab selftest [URL]`` on a terminal. Five steps, each with a progress bar
and a verdict per item:

1. **handshake** -- the board answers with HELLO; its firmware is the kit's (else: flash it);
2. **resistance** -- each channel at rest against the threads' range through the readout
   chain the HELLO declares: open circuit, short, a wrong bridge resistor R4, or a thread
   out of its range;
3. **motors** -- each motor in turn pulls briefly and releases, at low duty: which
   tendon's resistance moves and whose switch opens tells a reversed motor, swapped
   motors, no motor supply (or the drivers in standby) and threads that touch (crosstalk);
4. **switches** -- each tendon's limit input is closed at home, opens when the tendon
   leaves, and closes at the pulled-in end (the student is asked to press that switch;
   on a simulated rig :func:`simulated_student` answers, through ``ser.bench``);
5. **noise** -- each channel's noise floor at rest against the chain's budget.

Safe by construction: duties of :data:`PULSE_DUTY`, pulses of :data:`PULSE_S` given
with the driver's hold (:meth:`Rig.set_motors`), so they lapse on their own; a pulse is
stopped at once when a limit switch closes, when a channel moves further than a pulse can
move it, or when the tendon is back home; every motor is stopped when the test ends,
fails or is interrupted (KeyboardInterrupt).

The faults a simulated rig can be given to see each verdict are in
:mod:`origami_lab.rig.faults` (``mock://?fault=open:2`` …).
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from origami_lab import bridge, thread
from origami_lab.rig import readout, wire
from origami_lab.rig.driver import (
    Rig,
    RigError,
    RigProtocolError,
    RigTimeout,
    RigURLError,
    open_rig,
)
from origami_lab.rig.faults import OPEN_OHM
from origami_lab.rig.firmware_model import FIRMWARE_NAME, FIRMWARE_VERSION

__all__ = [
    "PULSE_DUTY",
    "PULSE_S",
    "STEPS",
    "Check",
    "Prompt",
    "SelfTestReport",
    "self_test",
    "simulated_student",
    "terminal_student",
]

STEPS = ("handshake", "resistance", "motors", "switches", "noise")
"""The steps, in the order they run."""

RATE_HZ = 200
"""Stream rate of the test [Hz]: 50 samples in a 0.25 s window."""
REST_S = 0.5
"""Samples at rest for the resistance and the noise steps [s] (board time)."""
WINDOW_S = 0.25
"""Averaging window before and after a pulse [s]."""
QUICK_S = 0.05
"""The windows of the switch step's pulls [s]: the flags, not the means, matter there."""
SETTLE_S = 0.1
"""Wait after a pulse before averaging [s]: the gear motor coasts for ~3 time constants."""
PULSE_DUTY = 0.3
"""Duty of every pulse [-]: 15 mm/s on the kit's motors, a third of full speed."""
PULSE_S = 0.5
"""Longest pull [s]: about 7 mm of tendon at :data:`PULSE_DUTY` (stroke 40 mm)."""
RELEASE_S = 1.5 * PULSE_S + 0.2
"""Longest release [s]: it stops sooner, once the tendon is home."""
OFF_HOME_S = 0.15
"""In the switch step, how long the pull goes on after the home switch opened [s]."""
MAX_PULSE_OHM = 0.5
"""A pulse that moves any channel further than this [Ω] is stopped at once: about 14 mm
on the kit's threads, twice what a pulse can move it."""
THREAD_RANGE_OHM = (
    min(r[0] for r in thread.PAPER_TENDON_RANGES),
    max(r[1] for r in thread.PAPER_TENDON_RANGES),
)
"""The kit's threads over their working range [Ω] (the paper's 9.5–10.5 Ω, Sec. III-B)."""


def thread_range_ohm(channel: int, n_channels: int) -> tuple[float, float]:
    """The resistance range [Ω] a healthy thread on ``channel`` (0-based) reads.

    The paper's 9.5–10.5 Ω (:data:`THREAD_RANGE_OHM`) on one module. A board of 6 or 9
    channels may carry a stack of 3-tendon modules (the Mega build carries two,
    :class:`~origami_lab.geometry.StackGeometry`), whose upper tendons span the modules
    below them and read more (the kit's thread over its longer travel): HELLO does not
    say which, so those channels accept either the single module's range or the
    stack's.
    """
    lo, hi = THREAD_RANGE_OHM
    if n_channels <= 3 or n_channels % 3:
        return lo, hi
    from origami_lab.geometry import StackGeometry
    from origami_lab.rig.plant import _travel, default_tendons

    stack = StackGeometry.uniform(n_channels // 3)
    tendon = default_tendons(stack)[channel]
    short, rest = (x[channel] for x in _travel(stack))
    r = tendon.resistance(np.array([short, rest]))
    return min(lo, float(r.min())), max(hi, float(r.max()))


THREAD_TOLERANCE = 0.05
"""Relative margin on :data:`THREAD_RANGE_OHM` before a thread is out of range."""
NOISE_BUDGET_V = 5e-3
"""Noise a healthy channel may have at the ADC pin [V rms]. Assumption: the bench's
3 mV of PWM pickup (:class:`~origami_lab.rig.plant.SensorParams`) with margin."""
PRESS_TIMEOUT_S = 30.0
"""How long the test waits for a switch to be pressed or let go [s] (wall time)."""


# ------------------------------------------------------------------------ results


@dataclasses.dataclass(frozen=True)
class Check:
    """One item's verdict.

    Attributes
    ----------
    step : str
        One of :data:`STEPS`.
    item : str
        What was checked: ``firmware``, ``channel 2``, ``motor 1``, ``switch 3``.
    ok : bool or None
        Passed, failed, or None: not checked (the reason is in ``verdict``).
    code : str
        The verdict as a word, for programs and tests: ``ok``, ``open``, ``short``,
        ``wrong_r4``, ``out_of_range``, ``saturated``, ``old_firmware``, ``no_hello``,
        ``wrong_protocol``, ``lost`` (the rig stopped answering),
        ``reversed``, ``swapped``, ``no_supply``, ``crosstalk``, ``one_way``,
        ``stuck_closed``, ``never_closes``, ``far_end_open``, ``noisy``, ``skipped``.
    verdict : str
        What was found and what to do, in words.
    figures : dict
        The numbers behind it, SI units (``ohm``, ``delta_ohm``, ``noise_ohm`` …).
    """

    step: str
    item: str
    ok: bool | None
    code: str
    verdict: str
    figures: dict = dataclasses.field(default_factory=dict)

    @property
    def status(self) -> str:
        """``PASS``, ``FAIL`` or ``--`` (not checked)."""
        return "--" if self.ok is None else "PASS" if self.ok else "FAIL"


@dataclasses.dataclass(frozen=True)
class SelfTestReport:
    """What :func:`self_test` found; saves as JSON beside the calibration.

    Attributes
    ----------
    url : str
    hello : dict or None
        The board's HELLO (None when it gave none).
    checks : tuple of Check
    duration_s : float
        Wall time the test took [s].
    started : str
        ISO 8601 time it started (UTC).
    board_time_s : float or None
        Board time the streamed steps took [s] (the rig's own clock: on a simulated rig
        the test's length whatever the machine's load).
    """

    url: str
    hello: dict | None
    checks: tuple[Check, ...]
    duration_s: float
    started: str
    board_time_s: float | None = None

    @property
    def ok(self) -> bool:
        """No check failed."""
        return not self.failures

    @property
    def failures(self) -> list[Check]:
        """The checks that failed, in order."""
        return [c for c in self.checks if c.ok is False]

    def failed(self) -> dict[tuple[str, str], str]:
        """``{(step, item): code}`` of the failures: what a test of a fault compares."""
        return {(c.step, c.item): c.code for c in self.failures}

    def table(self) -> str:
        """The summary table, one row per check, then what to fix."""
        rows = [("step", "item", "result", "verdict")]
        rows += [(c.step, c.item, c.status, c.verdict) for c in self.checks]
        w = [max(len(r[k]) for r in rows) for k in range(3)]
        lines = [f"{a:<{w[0]}}  {b:<{w[1]}}  {s:<{w[2]}}  {v}" for a, b, s, v in rows]
        lines.insert(1, "  ".join("-" * x for x in w) + "  " + "-" * 7)
        n_fail = len(self.failures)
        lines.append("")
        lines.append(
            f"{self.url}: all {len(self.checks)} checks passed in {self._took()}"
            if not n_fail
            else f"{self.url}: {n_fail} of {len(self.checks)} checks failed "
            f"({self._took()}); fix them in this order:"
        )
        lines += [f"  {i}. {c.item}: {c.verdict}" for i, c in enumerate(self.failures, 1)]
        return "\n".join(lines)

    def _took(self) -> str:
        board = "" if self.board_time_s is None else f", {self.board_time_s:.1f} s of board time"
        return f"{self.duration_s:.1f} s{board}"

    def __str__(self) -> str:
        return self.table()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: every field, the checks as dicts."""
        hello = None if self.hello is None else {k: _plain(v) for k, v in self.hello.items()}
        return {
            "kind": "origami_lab.selftest",
            "version": 1,
            "url": self.url,
            "started": self.started,
            "duration_s": self.duration_s,
            "board_time_s": self.board_time_s,
            "ok": self.ok,
            "hello": hello,
            "checks": [_plain(dataclasses.asdict(c)) for c in self.checks],
        }

    def save(self, path) -> Path:
        """Write the report as JSON; a folder gets ``selftest-<board id>.json`` (the
        calibration's folder, say). Returns the path written."""
        p = Path(path)
        if p.is_dir():
            board = (self.hello or {}).get("board_id")
            p = p / (f"selftest-{board:08x}.json" if board is not None else "selftest.json")
        p.write_text(json.dumps(self.to_dict(), indent=1, ensure_ascii=False) + "\n")
        return p

    @classmethod
    def load(cls, path) -> SelfTestReport:
        """Read a report :meth:`save` wrote (``ValueError`` naming the file if it is not one)."""
        p = Path(path)
        try:
            d = json.loads(p.read_text())
            if d.get("kind") != "origami_lab.selftest":
                raise KeyError("kind")
            checks = tuple(Check(**c) for c in d["checks"])
            return cls(
                d["url"], d["hello"], checks, float(d["duration_s"]), d["started"],
                d.get("board_time_s"),
            )  # fmt: skip
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise ValueError(f"{p}: not a self-test report ({e})") from None


def _plain(x):
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


# ------------------------------------------------------------------------ the student


class Prompt(NamedTuple):
    """What the test asks of the student: ``press`` or ``release`` switch ``switch`` (1..n)."""

    action: str
    switch: int
    text: str


def simulated_student(bench) -> Callable[[Prompt], None]:
    """An ``ask`` that does what it asks on a simulated rig's bench
    (:class:`~origami_lab.rig.faults.Bench`, ``ser.bench``)."""

    def ask(p: Prompt) -> None:
        bench.press_switch(p.switch, p.action == "press")

    return ask


def terminal_student(stream=None) -> Callable[[Prompt], None]:
    """An ``ask`` that prints the request (the test then waits for the switch)."""

    def ask(p: Prompt) -> None:
        print(f"  >>> {p.text}", file=stream or sys.stderr, flush=True)

    return ask


# ------------------------------------------------------------------------ the test


class _Progress:
    """One step's progress bar (tqdm) and the caller's callbacks."""

    def __init__(self, progress, on_check, on_step) -> None:
        self.progress, self.on_check, self.on_step = progress, on_check, on_step
        self.checks: list[Check] = []
        self.hello: dict | None = None
        self.on_prompt: Callable[[Prompt | None], None] | None = None
        self.current = STEPS[0]
        self.board_time: float | None = None
        self._bar = None

    def step(self, name: str, total: int) -> None:
        self.close()
        self.current = name
        if self.on_step is not None:
            self.on_step(name, total)
        if self.progress:
            from tqdm.auto import tqdm

            file = self.progress if hasattr(self.progress, "write") else sys.stderr
            self._bar = tqdm(
                total=total,
                desc=f"{name:<10}",
                unit="check",
                leave=True,
                file=file,
                bar_format="{desc} {bar} {n_fmt}/{total_fmt}",
            )

    def add(self, check: Check) -> None:
        self.checks.append(check)
        if self._bar is not None:
            self._bar.update(1)
        if self.on_check is not None:
            self.on_check(check)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def self_test(
    rig,
    *,
    ask: Callable[[Prompt], None] | str | None = "auto",
    progress=True,
    on_check: Callable[[Check], None] | None = None,
    on_step: Callable[[str, int], None] | None = None,
    on_prompt: Callable[[Prompt | None], None] | None = None,
    press_timeout: float = PRESS_TIMEOUT_S,
    **open_kw,
) -> SelfTestReport:
    """Run the guided self-test on a rig (see the module docstring).

    Parameters
    ----------
    rig : Rig or str
        An open :class:`Rig`, or a URL (``mock://…``, ``sim://…``, ``webserial://``, a
        port) that is opened and closed here; a URL that gives no HELLO fails the
        handshake step with what to do.
    ask : callable, None or "auto"
        Called with a :class:`Prompt` when the student must press or let go a switch;
        the test then waits up to ``press_timeout`` for the switch. ``"auto"``:
        :func:`simulated_student` on a simulated rig, else None. None: those checks are
        left out (said so in the verdict).
    progress : bool or file
        Show a progress bar per step (tqdm: a widget in a notebook), on stderr or the file.
    on_check : callable, optional
        Called with each :class:`Check` as soon as it is decided.
    on_step : callable, optional
        Called with (step name, number of checks it will give) as each step starts.
    on_prompt : callable, optional
        Called with each :class:`Prompt` before ``ask`` (to show it), and with None once
        the switch did what was asked or the wait timed out.
    press_timeout : float
        [s] of wall time.
    **open_kw
        Passed to :func:`open_rig` when ``rig`` is a URL.

    A :class:`Rig` passed in is left open, with its motors stopped and its stream off.
    A rig that stops answering midway ends the test with a failed ``link`` check.

    Returns
    -------
    SelfTestReport
    """
    t0 = time.monotonic()
    started = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    prog = _Progress(progress, on_check, on_step)
    prog.on_prompt = on_prompt
    url = rig if isinstance(rig, str) else rig.port
    try:
        prog.step("handshake", 1)
        if isinstance(rig, str):
            try:
                r = open_rig(rig, **open_kw)
            except RigError as e:
                prog.add(_no_hello(url, e))
            else:
                with r:
                    _run(r, prog, ask, press_timeout)
        else:
            _run(rig, prog, ask, press_timeout)
    finally:
        prog.close()
    wall = time.monotonic() - t0
    return SelfTestReport(url, prog.hello, tuple(prog.checks), wall, started, prog.board_time)


def _no_hello(url: str, e: Exception) -> Check:
    if isinstance(e, RigURLError):  # a typo in the URL: nothing to do with cable or firmware
        return Check("handshake", "url", False, "bad_url", f"{e}. Fix the URL and run again.")
    how = _flash_advice(url)
    return Check(
        "handshake",
        "firmware",
        False,
        "wrong_protocol" if isinstance(e, RigProtocolError) else "no_hello",
        f"no answer the kit understands: {e}. Check the cable and the port; then "
        f"flash the kit's firmware ({how}).",
    )


def _flash_advice(url: str) -> str:
    if str(url).startswith("webserial:"):
        return "flash.flash_firmware('webserial://', via='builtin') in a cell"
    if "://" in str(url):
        return "origami-lab flash --port PORT"
    return f"origami-lab flash --port {url}"


def _run(r: Rig, prog: _Progress, ask, press_timeout: float) -> None:
    prog.hello = dict(r.hello)
    if ask == "auto":
        bench = getattr(r.serial, "bench", None)
        ask = simulated_student(bench) if bench is not None else None
    t = _Tester(r, prog, ask, press_timeout)
    try:
        prog.add(t.handshake())
        r.stop()
        r.start_stream(min(RATE_HZ, r.hello["rate_max_hz"]))
        t.rest()
        t.motors()
        t.switches()
        t.noise()
    except RigError as e:  # the board went away or fell silent: say so, keep what was found
        prog.add(Check(prog.current, "link", False, "lost",
                       f"the rig stopped answering during the {prog.current} step ({e}): "
                       "check the USB cable and the supplies (a motor supply that sags can "
                       "reset the board), then run the self-test again."))  # fmt: skip
    finally:
        t.stop_everything()


class _Tester:
    """The steps, sharing what each found (rest readings, which motor moves what)."""

    def __init__(self, r: Rig, prog: _Progress, ask, press_timeout: float) -> None:
        self.r, self.prog, self.ask, self.press_timeout = r, prog, ask, press_timeout
        self.n = r.n_channels
        self.chain = r.chain
        c = self.chain
        self.sign = float(np.sign(c.counts(10.1) - c.counts(9.9))) or 1.0  # counts per +Ω
        self.usable = [True] * self.n  # channel reads a thread (rest step)
        self.sigma = np.full(self.n, 0.5)  # rest noise [counts]
        self.at_home = np.zeros(self.n, dtype=bool)  # limit input closed at rest
        self.mover: dict[int, int] = {}  # tendon → the motor that pulls it
        self.opened: dict[int, bool] = {}  # tendon → its switch opened when it left home
        self.moved_any = False
        self.t_first: float | None = None  # board time of the first sample [s]

    # ------------------------------------------------------------ reading

    def samples(self, duration: float) -> np.ndarray:
        # generous: a simulated chip on a loaded machine runs slower than its board clock
        s = self.r.read_for(duration, timeout=10 * duration + 5.0)
        if self.t_first is None:
            self.t_first = float(s["t"][0])
        self.prog.board_time = float(s["t"][-1]) - self.t_first
        return s

    def flags(self, s) -> np.ndarray:
        """(N, n) bool: limit input closed, per sample."""
        bits = np.array(wire.FLAG_LIMITS[: self.n], dtype=np.uint16)
        return (s["flags"][:, None] & bits) != 0

    def ohms(self, counts) -> np.ndarray:
        with np.errstate(all="ignore"):
            try:
                return np.asarray(self.chain.ohms(counts), dtype=float)
            except ValueError:
                return np.full(np.shape(counts), np.nan)

    def threshold(self, k: int) -> float:
        """Smallest change of channel k's mean over a window that is a move [counts]."""
        n = max(1, round(WINDOW_S * RATE_HZ))
        return max(0.5, 5.0 * float(self.sigma[k]) * math.sqrt(2.0 / n))

    def max_counts(self) -> np.ndarray:
        res = np.asarray(self.chain.resolution_ohm(10.0), dtype=float)
        return np.full(self.n, MAX_PULSE_OHM / res if np.isfinite(res) and res > 0 else 20.0)

    # ------------------------------------------------------------ steps

    def handshake(self) -> Check:
        h = self.r.hello
        ver = tuple(int(x) for x in h["fw_version"])
        shown = ".".join(map(str, ver))
        kit = ".".join(map(str, FIRMWARE_VERSION))
        figs = {
            "firmware": h["firmware"],
            "fw_version": list(ver),
            "kit_version": list(FIRMWARE_VERSION),
            "protocol": h["protocol"],
            "n_channels": self.n,
            "chain": readout.declared_chain(h),
        }
        try:
            figs["ping_s"] = self.r.ping()
        except RigError as e:
            return Check(
                "handshake",
                "firmware",
                False,
                "no_hello",
                f"HELLO came, but no PONG ({e}): the link drops frames; check the "
                "cable and the baud rate.",
                figs,
            )
        how = _flash_advice(self.r.port)
        if h["firmware"] != FIRMWARE_NAME:
            return Check(
                "handshake",
                "firmware",
                False,
                "old_firmware",
                f"the board runs {h['firmware']!r} {shown}, not the kit's "
                f"{FIRMWARE_NAME} {kit}: flash it ({how}).",
                figs,
            )
        if ver < FIRMWARE_VERSION:
            return Check(
                "handshake",
                "firmware",
                False,
                "old_firmware",
                f"version {shown} is older than this kit's {kit}: flash the kit's "
                f"firmware ({how}), then run the self-test again.",
                figs,
            )
        extra = (
            f" (newer than this kit's {kit}: update origami_lab)" if ver > FIRMWARE_VERSION else ""
        )
        return Check(
            "handshake",
            "firmware",
            True,
            "ok",
            f"{FIRMWARE_NAME} {shown}, protocol {h['protocol']}, {self.n} channels, "
            f"{figs['chain']} readout; answers in {figs['ping_s'] * 1e3:.0f} ms{extra}.",
            figs,
        )

    def rest(self) -> None:
        self.prog.step("resistance", self.n)
        s = self.samples(REST_S)
        counts = s["counts"].astype(float)
        mean, self.sigma = counts.mean(0), np.maximum(counts.std(0), 0.29)
        self.at_home = self.flags(s).mean(0) > 0.5
        self.rest_mean = mean
        for k in range(self.n):
            check = self._classify_rest(k, float(mean[k]))
            self.usable[k] = check.ok is True
            self.prog.add(check)

    def _classify_rest(self, k: int, c: float) -> Check:
        ch, item = self.chain, f"channel {k + 1}"
        lo, hi = thread_range_ohm(k, self.n)
        lo_ok, hi_ok = lo * (1 - THREAD_TOLERANCE), hi * (1 + THREAD_TOLERANCE)
        c_open, c_short = (float(x) for x in ch.counts(np.array([OPEN_OHM, 1e-3])))
        r = float(self.ohms(c))
        figs = {"counts": c, "ohm": r, "expected_ohm": [lo, hi]}
        pin = f"A{k}"
        also = ""
        if ch.amplifier is not None:  # its rails hide how far beyond the range it is
            also = (
                f" On the amplified readout a wrong R4 (not {_ohm(ch.bridge.r4)}) reads "
                "the same: check it too."
            )
        if abs(c - c_open) <= 1.5:
            return Check(
                "resistance",
                item,
                False,
                "open",
                f"reads an open circuit ({c:.0f} counts on {pin}): thread {k + 1} is "
                "not connected -- check its two leads, the crimps at both ends and "
                f"that the bridge's node B goes to {pin}.{also}",
                figs,
            )
        if abs(c - c_short) <= 1.5:
            return Check(
                "resistance",
                item,
                False,
                "short",
                f"reads a short circuit ({c:.0f} counts on {pin}): thread {k + 1} is "
                f"bypassed -- its two leads touch, or a wire links 5 V to node B.{also}",
                figs,
            )
        if not math.isfinite(r) or bool(ch.saturated(r)):
            return Check(
                "resistance",
                item,
                False,
                "saturated",
                f"reads {c:.0f} counts, beyond what the {self._chain_name()} readout "
                "measures: check the thread, R4 and the amplifier's wiring.",
                figs,
            )
        if lo_ok <= r <= hi_ok:
            return Check(
                "resistance",
                item,
                True,
                "ok",
                f"{r:.2f} Ω at rest, within the threads' {lo:g}–{hi:g} Ω.",
                figs,
            )
        r4 = ch.bridge.r4
        nominal = 0.5 * (lo + hi)
        ratio = r / nominal
        if ratio < 1 / 3 or ratio > 3:
            implied = r4 * nominal / r  # the bridge reads R_x / R4
            e12 = bridge.series_values("E12", 0.1, 1e7)
            nearest = float(e12[np.argmin(np.abs(np.log(e12 / implied)))])
            figs.update(implied_r4_ohm=implied, nearest_e12_ohm=nearest, design_r4_ohm=r4)
            return Check(
                "resistance",
                item,
                False,
                "wrong_r4",
                f"reads {r:.3g} Ω, far from the threads' {lo:g}–{hi:g} Ω, as a "
                f"bridge whose R4 is about {_ohm(nearest)} instead of {_ohm(r4)} "
                f"would: check R4 of channel {k + 1} (its colour bands) and swap in "
                f"a {_ohm(r4)} resistor.",
                figs,
            )
        return Check(
            "resistance",
            item,
            False,
            "out_of_range",
            f"reads {r:.2f} Ω, outside the threads' {lo:.3g}–{hi:.3g} Ω: check thread "
            f"{k + 1}'s length between its contacts, the contacts themselves, and "
            "that it is the kit's thread.",
            figs,
        )

    def _chain_name(self) -> str:
        return readout.declared_chain(self.r.hello)

    # ------------------------------------------------------------ pulses

    def pulse(
        self,
        motor: int,
        direction: int,
        duration: float,
        *,
        watch: int | None = None,
        home_counts: float | None = None,
        after_open: float | None = None,
        before: np.ndarray | None = None,
        window: float = WINDOW_S,
        settle: bool = True,
    ) -> dict:
        """Drive ``motor`` at ±PULSE_DUTY for up to ``duration`` [s] and measure.

        Stops at once when a limit input closes (any: an end-stop is reached), when any
        channel moves more than :data:`MAX_PULSE_OHM`, when channel ``watch`` is back
        within its threshold of ``home_counts``, or ``after_open`` [s] after input
        ``watch`` opened. Returns means before/after (over ``window`` [s], after
        :data:`SETTLE_S` with ``settle``; ``before`` given: those samples), the flags
        before/after, and why it stopped.
        """
        r = self.r
        before = self.samples(window) if before is None else before
        m0 = before["counts"].astype(float).mean(0)
        f0 = self.flags(before)[-1]
        limit = self.max_counts()
        duties = np.zeros(self.n)
        duties[motor] = direction * PULSE_DUTY
        why = "time"
        t_start = None
        t_opened = None
        # the switch of ``watch`` tells its arrival home unless it is closed already or
        # never closes; then its reading does
        by_counts = (
            watch is not None
            and home_counts is not None
            and self.usable[watch]
            and (f0[watch] or not self.at_home[watch])
        )
        usable = np.array(self.usable)
        open_seen = ~f0
        wall_end = time.monotonic() + 10 * duration + 5.0
        r.set_motors(duties, hold=duration)  # lapses on its own: the driver stops it
        try:
            while why == "time":
                s = r.read(timeout=0.05)
                if not len(s):
                    if time.monotonic() > wall_end:
                        raise RigTimeout(f"{r.port}: no samples during a motor pulse")
                    continue
                t_start = float(s["t"][0]) if t_start is None else t_start
                fl = self.flags(s)
                dev = np.abs(s["counts"].astype(float) - m0)
                # an input closing after it was open, in this chunk or before: an end-stop
                was_open = np.logical_or.accumulate(np.vstack([open_seen, ~fl[:-1]]), axis=0)
                open_seen = was_open[-1] | ~fl[-1]
                if (fl & was_open).any():
                    why = "limit"
                elif (dev[:, usable] > limit[usable]).any():
                    why = "too far"
                elif by_counts and abs(float(s["counts"][:, watch].mean()) - home_counts) <= (
                    self.threshold(watch)
                ):
                    why = "home"
                elif watch is not None and after_open is not None:
                    if t_opened is None and (~fl[:, watch]).any():
                        t_opened = float(s["t"][np.argmax(~fl[:, watch])])
                    if t_opened is not None and float(s["t"][-1]) - t_opened >= after_open:
                        why = "off home"
                if why == "time" and float(s["t"][-1]) - t_start >= duration + 0.02:
                    break  # the hold has lapsed: the driver stopped the motor
        finally:
            r.stop()  # at once, and whatever happened (KeyboardInterrupt too)
        if settle:
            self.samples(SETTLE_S)
        after = self.samples(window)
        m1 = after["counts"].astype(float).mean(0)
        f1 = self.flags(after)[-1]
        return {
            "delta_counts": m1 - m0,
            "before": m0,
            "after": m1,
            "flags_before": f0,
            "flags_after": f1,
            "stopped": why,
            "after_samples": after,
        }

    def moved(self, res: dict) -> tuple[list[int], list[int], list[int]]:
        """(channels whose resistance fell, channels whose resistance rose, inputs that opened)."""
        d = res["delta_counts"] * self.sign  # counts as +Ω
        fell = [k for k in range(self.n) if self.usable[k] and d[k] < -self.threshold(k)]
        rose = [k for k in range(self.n) if self.usable[k] and d[k] > self.threshold(k)]
        opened = [k for k in range(self.n) if res["flags_before"][k] and not res["flags_after"][k]]
        return fell, rose, opened

    # ------------------------------------------------------------ motors

    def motors(self) -> None:
        self.prog.step("motors", self.n)
        results = []
        for m in range(self.n):
            pull = self.pulse(m, +1, PULSE_S)
            fell, rose, opened = self.moved(pull)
            tendon = opened[0] if len(opened) == 1 else (fell[0] if len(fell) == 1 else None)
            if tendon is None and fell:
                d = pull["delta_counts"] * self.sign
                tendon = min(fell, key=lambda k: d[k] / max(self.threshold(k), 1e-9))
            release = None
            if tendon is not None or rose or fell:
                self.moved_any = True
                w = tendon if tendon is not None else None
                home = None if w is None else float(pull["before"][w])
                release = self.pulse(m, -1, RELEASE_S, watch=w, home_counts=home,
                                     before=pull["after_samples"])  # fmt: skip
            results.append((m, pull, release, fell, rose, opened, tendon))
            if tendon is not None and tendon not in self.mover:
                self.mover[tendon] = m
                self.opened[tendon] = tendon in opened
        for m, pull, release, fell, rose, opened, tendon in results:
            self.prog.add(self._motor_verdict(m, pull, release, fell, rose, opened, tendon))

    def _motor_verdict(self, m, pull, release, fell, rose, opened, tendon) -> Check:
        item = f"motor {m + 1}"
        dohm = self._delta_ohm(pull)
        figs = {
            "delta_ohm": dohm,
            "switch_opened": [k + 1 for k in opened],
            "stopped": pull["stopped"],
            "release_stopped": None if release is None else release["stopped"],
            "duty": PULSE_DUTY,
        }
        if tendon is None and not rose:
            if not self.moved_any:
                return Check(
                    "motors",
                    item,
                    False,
                    "no_supply",
                    "does not turn, and no motor does: the motor supply (VM of the "
                    "TB6612FNG drivers) is off, too weak or not wired, or the drivers "
                    "sit in standby (STBY on pin 12): check the supply and STBY.",
                    figs,
                )
            return Check(
                "motors",
                item,
                False,
                "reversed",
                f"told to pull, it moved no tendon (switch {m + 1} stayed closed, "
                "channels unchanged) while the other motors pull theirs: it is most "
                "likely wired backwards, paying its tendon out instead of winding it "
                f"in -- swap motor {m + 1}'s two leads at {_driver_out(m, self.n)}. If its "
                "shaft does not turn at all, check those leads.",
                figs,
            )
        if tendon is None:
            return Check(
                "motors",
                item,
                False,
                "reversed",
                f"told to pull, it lengthened tendon {rose[0] + 1}: motor {m + 1} is "
                f"wired backwards -- swap its two leads at {_driver_out(m, self.n)}.",
                figs,
            )
        figs["tendon"] = tendon + 1
        if tendon != m:
            return Check(
                "motors",
                item,
                False,
                "swapped",
                f"pulls tendon {tendon + 1}, not tendon {m + 1}: motors "
                f"{min(m, tendon) + 1} and {max(m, tendon) + 1} are swapped -- exchange "
                "their plugs (or their driver "
                f"outputs) so that motor {m + 1} pulls tendon {m + 1}.",
                figs,
            )
        others = [k for k in fell + rose if k != tendon]
        if others:
            ks = ", ".join(str(k + 1) for k in others)
            return Check(
                "motors",
                item,
                False,
                "crosstalk",
                f"pulls tendon {m + 1}, and channel {ks} moves with it although "
                f"its tendon stays home: threads {_and(sorted([m, *others]))} touch (crosstalk) "
                "-- separate them, and sleeve the leads where they cross.",
                figs,
            )
        mm = ""
        if self.usable[tendon]:
            mm = f" ({dohm[tendon] * 1e3:+.0f} mΩ)"
        back = ""
        if release is not None:
            _, rr, _ = self.moved(release)
            returned = tendon in rr or (
                release["flags_after"][tendon] and not release["flags_before"][tendon]
            )
            if returned:
                back = ", and releases it home"
            elif not self.opened.get(tendon, True):
                back = f"; it could not release it (switch {tendon + 1} held, see switches)"
            else:
                return Check(
                    "motors",
                    item,
                    False,
                    "one_way",
                    f"pulls tendon {m + 1} but does not release it: the driver "
                    f"turns it one way only -- check its IN2 wire (pin table in "
                    "hardware/wiring.md).",
                    figs,
                )
        return Check(
            "motors",
            item,
            True,
            "ok",
            f"pulls tendon {m + 1}{mm}{back}; no other channel moves.",
            figs,
        )

    def _delta_ohm(self, res: dict) -> list[float]:
        return [float(x) for x in self.ohms(res["after"]) - self.ohms(res["before"])]

    # ------------------------------------------------------------ switches

    def switches(self) -> None:
        self.prog.step("switches", self.n)
        for k in range(self.n):
            self.prog.add(self._switch(k))

    def _switch(self, k: int) -> Check:
        item = f"switch {k + 1}"
        pin = f"A{3 + k}"
        if not self.at_home[k]:
            return Check(
                "switches",
                item,
                False,
                "never_closes",
                f"input {pin} is open with tendon {k + 1} at home: its home switch "
                f"never closes -- check that it is wired from {pin} to GND and that "
                "the tendon's stop presses it.",
            )
        if k not in self.mover:
            return Check(
                "switches",
                item,
                None,
                "skipped",
                f"closed at home; not checked further: no motor moves tendon {k + 1} (see motors).",
            )
        if not self.opened[k]:
            return Check(
                "switches",
                item,
                False,
                "stuck_closed",
                f"input {pin} stays closed after tendon {k + 1} left home: the switch "
                f"is stuck closed, or {pin} is shorted to GND -- free it or fix the "
                "wiring (the firmware then holds the motor at 'home').",
            )
        if self.ask is None:
            return Check(
                "switches",
                item,
                True,
                "ok",
                "closed at home, opens when the tendon leaves; the pulled-in end "
                "was not checked (nobody to press it: pass ask= in Python, or run the CLI "
                "without --no-press).",
            )
        m = self.mover[k]
        home = float(self.rest_mean[k])
        quick = {"window": QUICK_S, "settle": False}  # only the switch matters here
        out = self.pulse(m, +1, PULSE_S, watch=k, after_open=OFF_HOME_S, **quick)
        if out["flags_after"][k]:  # once more, measured as in the motor step: did it move?
            out = self.pulse(m, +1, PULSE_S, watch=k, after_open=OFF_HOME_S)
            fell = k in self.moved(out)[0] or not self.usable[k]
            if out["flags_after"][k]:
                self.pulse(m, -1, 2 * RELEASE_S, watch=k, home_counts=home, **quick)
                if not fell:
                    return Check(
                        "switches",
                        item,
                        None,
                        "skipped",
                        f"closed at home and opened in the motor step, but tendon {k + 1} "
                        "did not move this time (a command lost?): run the self-test again.",
                    )
                return Check(
                    "switches",
                    item,
                    False,
                    "stuck_closed",
                    f"input {pin} did not open when tendon {k + 1} left home this time: "
                    "the switch sticks.",
                )
        pressed = self._wait_switch(
            k,
            True,
            Prompt(
                "press",
                k + 1,
                f"Press and hold the pulled-in end switch of tendon {k + 1} "
                f"(the one at full pull, on input {pin}).",
            ),
        )
        released = pressed and self._wait_switch(
            k, False, Prompt("release", k + 1, f"Let go of the switch of tendon {k + 1}.")
        )
        self.pulse(m, -1, RELEASE_S, watch=k, home_counts=home, **quick)
        if not pressed:
            return Check(
                "switches",
                item,
                False,
                "far_end_open",
                f"closed at home and opens when the tendon leaves, but pressing the "
                f"pulled-in end switch did not close {pin} within "
                f"{self.press_timeout:g} s: check that switch and its wire (it is "
                "in parallel with the home switch).",
            )
        if not released:
            return Check(
                "switches",
                item,
                False,
                "stuck_closed",
                f"the pulled-in end switch closes {pin} but does not open again when "
                "let go: it sticks.",
            )
        return Check(
            "switches",
            item,
            True,
            "ok",
            "closed at home, opens when the tendon leaves, closes and opens at the pulled-in end.",
        )

    def _wait_switch(self, k: int, closed: bool, prompt: Prompt) -> bool:
        show = self.prog.on_prompt
        if show is not None:
            show(prompt)
        self.ask(prompt)
        end = time.monotonic() + self.press_timeout
        try:
            while time.monotonic() < end:
                s = self.r.read(timeout=0.05)
                if len(s) and bool(self.flags(s)[-1, k]) == closed:
                    return True
            return False
        finally:
            if show is not None:
                show(None)

    # ------------------------------------------------------------ noise

    def noise(self) -> None:
        self.prog.step("noise", self.n)
        s = self.samples(REST_S)
        std = s["counts"].astype(float).std(0)
        lsb = self.chain.adc.lsb
        budget = math.sqrt(1 / 12 + (NOISE_BUDGET_V / lsb) ** 2)
        for k in range(self.n):
            item = f"channel {k + 1}"
            if not self.usable[k]:
                self.prog.add(
                    Check(
                        "noise",
                        item,
                        None,
                        "skipped",
                        "not measured: the channel reads no thread (see resistance).",
                    )
                )
                continue
            r = float(self.ohms(self.rest_mean[k]))
            per = float(self.chain.resolution_ohm(r))
            figs = {
                "noise_counts": float(std[k]),
                "noise_ohm": float(std[k]) * per,
                "budget_counts": budget,
                "noise_v": float(std[k]) * lsb,
            }
            mm = float(std[k]) * per / thread.PAPER_OHM_PER_M * 1e3
            if std[k] <= budget:
                self.prog.add(
                    Check(
                        "noise",
                        item,
                        True,
                        "ok",
                        f"{std[k]:.2f} counts rms ({std[k] * per * 1e3:.1f} mΩ, "
                        f"about {mm:.1f} mm of tendon), within the chain's "
                        f"{budget:.2f}.",
                        figs,
                    )
                )
            else:
                self.prog.add(
                    Check(
                        "noise",
                        item,
                        False,
                        "noisy",
                        f"{std[k]:.2f} counts rms, above the {budget:.2f} the "
                        f"{self._chain_name()} readout should give: check the "
                        "bridge's ground and 5 V wires, keep the motor leads away "
                        "from the sensing leads, twist each thread's leads.",
                        figs,
                    )
                )

    # ------------------------------------------------------------ the end

    def stop_everything(self) -> None:
        """Motors off and stream off, whatever happened (errors here are swallowed)."""
        for act in (self.r.stop, self.r.stop_stream):
            try:
                act()
            except RigError:
                pass


def _and(ks) -> str:
    """``[0, 1, 2]`` → ``"1, 2 and 3"`` (numbered from 1)."""
    names = [str(k + 1) for k in ks]
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]


def _driver_out(m: int, n: int) -> str:
    """Where motor ``m`` (from 0) plugs in on the Uno rig (hardware/wiring.md)."""
    if n == 3:
        return ("U1's AO1/AO2", "U1's BO1/BO2", "U2's AO1/AO2")[m]
    return "its driver output"


def _ohm(x: float) -> str:
    if x >= 1e6:
        return f"{x / 1e6:g} MΩ"
    if x >= 1e3:
        return f"{x / 1e3:g} kΩ"
    return f"{x:g} Ω"


# ------------------------------------------------------------------------ the widget

_COLOURS = {"PASS": "#c8e6c9", "FAIL": "#ffcdd2", "--": "#eeeeee", "...": "#fff9c4"}


class SelfTestPanel:
    """The self-test as a notebook widget: a row per check that turns green or red.

    ::

        test = SelfTestPanel(RIG_URL)
        display(test)           # or leave it as the cell's last line
        report = test.run()     # SelfTestReport

    Each step shows a progress bar and its rows (grey while waiting, green PASS, red
    FAIL with what to fix); a line above them says what to do when a switch must be
    pressed. ``run`` takes :func:`self_test`'s keywords.

    Attributes
    ----------
    rows : dict
        ``{(step, item): ipywidgets.HTML}``, one per check decided so far.
    status : dict
        ``{(step, item): "PASS" | "FAIL" | "--"}``, as the rows show them.
    report : SelfTestReport or None
        After :meth:`run`.
    """

    def __init__(self, rig) -> None:
        import ipywidgets as w

        self._w = w
        self.rig = rig
        self.rows: dict[tuple[str, str], Any] = {}
        self.status: dict[tuple[str, str], str] = {}
        self.report: SelfTestReport | None = None
        self._bars: dict[str, Any] = {}
        name = rig if isinstance(rig, str) else rig.port
        self.title = w.HTML(f"<b>Self-test of <code>{name}</code></b>")
        self.prompt = w.HTML("")
        self.body = w.VBox([])
        self.summary = w.HTML("")
        self.widget = w.VBox([self.title, self.prompt, self.body, self.summary])

    def _ipython_display_(self) -> None:
        from IPython.display import display

        display(self.widget)

    def _on_step(self, name: str, total: int) -> None:
        w = self._w
        bar = w.IntProgress(value=0, min=0, max=max(total, 1), description=name,
                            layout=w.Layout(width="60%"))  # fmt: skip
        self._bars[name] = bar
        self.body.children = (*self.body.children, bar)

    def _on_check(self, c: Check) -> None:
        html = (
            f'<div style="background:{_COLOURS[c.status]};padding:2px 6px;margin:1px 0">'
            f"<b>{c.status}</b> {c.item}: {_escape(c.verdict)}</div>"
        )
        row = self._w.HTML(html, layout=self._w.Layout(width="100%"))
        self.rows[(c.step, c.item)] = row
        self.status[(c.step, c.item)] = c.status
        bar = self._bars.get(c.step)
        if bar is not None:
            bar.value += 1
            bar.bar_style = "danger" if c.ok is False or bar.bar_style == "danger" else "success"
        self.body.children = (*self.body.children, row)

    def _on_prompt(self, p: Prompt | None) -> None:
        self.prompt.value = "" if p is None else f'<b style="color:#e65100">{_escape(p.text)}</b>'

    def run(self, **kw) -> SelfTestReport:
        """Run :func:`self_test` on the rig, filling the rows; returns the report."""
        self.body.children, self.rows, self.status, self._bars = (), {}, {}, {}
        self.summary.value = "running…"
        report = self_test(self.rig, progress=False, on_check=self._on_check,
                           on_step=self._on_step, on_prompt=self._on_prompt, **kw)  # fmt: skip
        self.report = report
        n_fail = len(report.failures)
        self.summary.value = (
            f"<b>all {len(report.checks)} checks passed</b> in {report.duration_s:.1f} s"
            if not n_fail
            else f'<b style="color:#b71c1c">{n_fail} of {len(report.checks)} checks failed'
            "</b>: fix the red rows, top first, and run the self-test again."
        )
        return report


def _escape(text: str) -> str:
    import html

    return html.escape(text)
