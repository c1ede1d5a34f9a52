"""The notebooks' exercises: expected values, tolerances, hints and common mistakes.

Each exercise has an id, ``"02.1"`` for notebook 02's first exercise. Its expected value
is computed here, from the kit's own models (never typed in as a number), so that a
student's cell holds only the student's work::

    answer = 0.6           # the student's value, in the unit the question asks for
    check("02.1", answer)  # ✓, or what is wrong with it

Some exercises are about the notebook's own data (a fit, a recorded run): their check
takes those objects as keywords, ``check("03.2", answer, length_map=m2)``.

An unanswered exercise (``answer = None``) is reported as such, never as an error, so
that a notebook runs top to bottom before anyone has answered. A wrong answer gets the
tolerance that is accepted and a hint, never the value itself; an answer that matches a
known mistake (radians for degrees, mm for m, a sign, N units against N + 1 rings, a
power per arm against a power per bridge …) is told which mistake it is. An angle that
is right modulo 360° (270° for −90°) is accepted, with a word.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

__all__ = ["EXERCISES", "Exercise", "Mistake", "Result", "check", "compare"]


@dataclass(frozen=True)
class Result:
    """Outcome of one check.

    ``status`` is "correct", "wrong" or "unanswered"; ``mistake`` names the common
    mistake the answer matched (also for an accepted one, such as an angle wrap), or is
    ``None``. A Result is true only when correct.
    """

    status: str
    message: str
    mistake: str | None = None

    def __bool__(self) -> bool:
        return self.status == "correct"

    def _repr_html_(self) -> str:
        colour = {"correct": "#1a7f37", "wrong": "#cf222e"}.get(self.status, "#9a6700")
        return f'<p style="color:{colour}"><b>{self.message}</b></p>'

    def __repr__(self) -> str:
        return self.message


@dataclass(frozen=True)
class Mistake:
    """A common mistake: the answer it leads to, and what to say about it.

    Parameters
    ----------
    name : str
        The mistake's name, shown to the student ("radians for degrees").
    value : callable
        ``value(expected, context) -> float``: the answer the mistake gives.
    message : str
        What to do about it (never the expected value).
    accept : bool
        The "mistake" is the right answer in another form (an angle wrap): accepted.
    """

    name: str
    value: Callable[[float, Mapping[str, Any]], float]
    message: str
    accept: bool = False


def _squared(e, _ctx):
    return e**2  # a square where its root was asked (power for amplitude, MSE for RMSE)


def _scaled(factor: float) -> Callable[[float, Mapping[str, Any]], float]:
    return lambda e, _ctx: e * factor


RADIANS_FOR_DEGREES = Mistake(
    "radians for degrees", _scaled(np.pi / 180), "the answer is asked in degrees (× 180/π)."
)
M_FOR_MM = Mistake(
    "m for mm", _scaled(1e-3), "this looks like metres; the answer is asked in mm (× 1000)."
)
MM_FOR_M = Mistake(
    "mm for m", _scaled(1e3), "this looks like millimetres; the answer is asked in m (÷ 1000)."
)
MW_FOR_W = Mistake(
    "mW for W", _scaled(1e3), "this looks like milliwatts; the answer is asked in W (÷ 1000)."
)
SIGN = Mistake("a sign", _scaled(-1.0), "the size is right but the sign is wrong.")
_GENERIC = {"deg": (RADIANS_FOR_DEGREES,), "mm": (M_FOR_MM,), "m": (MM_FOR_M,), "W": (MW_FOR_W,)}


def _turned_to(a: np.ndarray, ref) -> np.ndarray:
    """Angles ``a`` moved by whole turns of 360° to be nearest ``ref`` [deg]."""
    return a - 360.0 * np.round((a - ref) / 360.0)


def _angle_wrap_close(a: np.ndarray, e: np.ndarray, rtol: float, atol: float) -> bool:
    """True if ``a`` equals ``e`` modulo 360° (but not plainly equal) [deg]."""
    return bool(np.all(np.round((a - e) / 360.0) != 0)) and bool(
        np.all(np.isclose(_turned_to(a, e), e, rtol=rtol, atol=atol))
    )


def _tolerance_text(rtol: float, atol: float, unit: str) -> str:
    # isclose accepts |a − e| <= atol + rtol·|e|: say so, without the value of e
    parts = ([f"{rtol:.3g} × the value"] if rtol else []) + (
        [f"{atol:g}" + (f" {unit}" if unit else "")] if atol else []
    )
    return "within ±(" + " + ".join(parts) + ")" if len(parts) > 1 else f"within ±{parts[0]}"


def compare(
    answer,
    expected,
    *,
    what: str,
    unit: str = "",
    rtol: float = 0.02,
    atol: float = 0.0,
    hint: str = "",
    mistakes: tuple[Mistake, ...] = (),
    context: Mapping[str, Any] | None = None,
    wrap: bool = True,
) -> Result:
    """Compare a student's ``answer`` with ``expected`` (numbers or arrays).

    Parameters
    ----------
    answer : number, array or None
        The student's value, in ``unit``. ``None`` (or ``...``) means not answered yet.
    expected : number or array
        The value the library computes.
    what : str
        What the exercise asks for, used in the message ("the bridge power").
    unit : str
        The unit the answer is expected in, shown in the messages. "deg" also accepts
        an angle that is right modulo 360° and recognises radians; "mm", "m" and "W"
        recognise an answer in the neighbouring unit.
    rtol, atol : float
        Relative and absolute tolerances, as in :func:`numpy.isclose`; a mistake is
        recognised with the same tolerances around the value it leads to (``atol``
        scaled as the mistake scales the value: an answer in metres is held to the
        millimetres' tolerance ÷ 1000, so that 0 is not taken for metres).
    hint : str
        Shown when the answer is wrong and matches no known mistake.
    mistakes : tuple of Mistake
        The exercise's own common mistakes, tried after the unit's and before a plain
        sign (the exercise's own word is the more telling one).
    context : mapping, optional
        Passed to each mistake's ``value``.
    wrap : bool
        With ``unit`` "deg": accept an angle right modulo 360° (a direction, such as φ),
        and name a mistake's angle modulo 360° too.
        False for an angle that is not a direction (a bend θ: 365° is not 5°).
    """
    suffix = f" [{unit}]" if unit else ""
    if answer is None or answer is Ellipsis:
        return Result("unanswered", f"Exercise not answered yet: {what}{suffix}.")
    try:
        a = np.asarray(answer, dtype=float)
        e = np.asarray(expected, dtype=float)
        shapes_ok = a.shape == e.shape or a.size == 1 or e.size == 1
        ok = shapes_ok and bool(np.all(np.isclose(a, e, rtol=rtol, atol=atol)))
    except (TypeError, ValueError):
        return Result("wrong", f"✗ {what}: expected a number{suffix}, got {answer!r}.")
    if ok:
        return Result("correct", f"✓ Correct: {what}{suffix}.")
    if not shapes_ok:
        return Result("wrong", f"✗ {what}: expected {e.size} value(s){suffix}, got {a.size}.")
    if unit == "deg" and wrap and _angle_wrap_close(a, e, rtol, atol):
        return Result(
            "correct",
            f"✓ Correct: {what}{suffix}. Your angle differs by whole turns of 360° from the "
            "one the library reports (it gives angles between −180° and 180°): "
            "the same direction.",
            mistake="angle wrap",
        )
    ctx = {} if context is None else context
    for m in (*_GENERIC.get(unit, ()), *mistakes, SIGN):
        wrong_value = np.asarray(m.value(float(e) if e.size == 1 else e, ctx), dtype=float)
        if np.all(np.isclose(wrong_value, e, rtol=rtol, atol=atol)):
            continue  # this mistake changes nothing here: it cannot be told apart
        # atol scaled as the mistake scales the value (1 where the value is 0)
        scale = np.divide(np.abs(wrong_value), np.abs(e), out=np.ones(np.shape(wrong_value)),
                          where=e != 0)  # fmt: skip
        # a direction's mistake is the same whole turns of 360° off
        near = _turned_to(a, wrong_value) if unit == "deg" and wrap else a
        if np.all(np.isclose(near, wrong_value, rtol=rtol, atol=atol * scale)):
            if m.accept:
                return Result("correct", f"✓ Correct: {what}{suffix}; {m.message}", m.name)
            return Result("wrong", f"✗ Not yet: {what}{suffix} — {m.name}: {m.message}", m.name)
    band = _tolerance_text(rtol, atol, unit)
    msg = f"✗ Not yet: {what}{suffix} should agree with the model {band}."
    return Result("wrong", f"{msg} {hint}".strip())


@dataclass(frozen=True)
class Exercise:
    """One exercise of a notebook: what it asks, how its value is computed, how checked.

    ``expected(**context)`` computes the value from the kit's models; ``needs`` names
    the keywords the notebook must pass (its own data), ``check`` refuses a call
    without them.
    """

    id: str
    what: str
    unit: str
    expected: Callable[..., float]
    rtol: float = 0.02
    atol: float = 0.0
    hint: str = ""
    mistakes: tuple[Mistake, ...] = ()
    needs: tuple[str, ...] = ()
    accepts: Callable[..., None] | None = field(default=None, repr=False)
    wrap: bool = True
    """For an angle: right modulo 360° is right (a direction); False for a bend θ."""


# -- the exercises, notebook by notebook -------------------------------------------------
# Imports stay inside the functions: checking one notebook's answers does not load the
# whole kit.


def _pattern():
    from origami_lab.fabrication import YoshimuraPattern

    return YoshimuraPattern()  # the paper's unit cell, 5 units


def _unit_rest_height(**_):
    return _pattern().unit_height() * 1e3


def _fold_stroke(**_):
    return _pattern().stroke * 1e3


_EX3_A1, _EX3_A3 = 0.040, 0.020  # notebook 01, exercise 3: a pattern of the student's own


def _a2_required(**_):
    # the mid-level crease above a corner: half a long face, the corner facet, half a face
    return (_EX3_A1 / 2 + _EX3_A3 + _EX3_A1 / 2) * 1e3


def _a2_builds(answer, **_):
    from origami_lab.fabrication import YoshimuraPattern

    YoshimuraPattern(a1=_EX3_A1, a3=_EX3_A3, a2=float(answer) * 1e-3)  # raises if refused


def _one_ring_off(e, _ctx):
    """A unit counted with both its rings, or a compressed tube with N rings, not N + 1."""
    return e + _pattern().h0 * 1e3


def _thread_power(**_):
    from origami_lab import bridge

    return float(bridge.PAPER_BRIDGE.powers(10.0).rx)


def _arm_power(_e, _ctx):
    from origami_lab import bridge

    arm = bridge.PAPER_BRIDGE.powers(10.0)
    return float(arm.rx + arm.r4)  # the thread and its partner R4, in series


def _bridge_power(_e, _ctx):
    from origami_lab import bridge

    return float(bridge.PAPER_BRIDGE.total_power(10.0))


def _uno_counts(**_):
    from origami_lab import bridge

    return float(bridge.paper_chain().counts_over(9.5, 10.5))


def _the_uno_alone(_e, _ctx):
    return _uno_counts()  # the counts of the paper's 1 Ω range, unamplified


def _volts_not_counts(scale):
    def value(_e, _ctx):
        from origami_lab import bridge

        v_b = bridge.PAPER_BRIDGE.v_b(np.array([9.5, 10.5]))  # node B, the pin the Uno reads
        return abs(float(v_b[0] - v_b[1])) * scale

    return value


def _best_r4(**_):
    from origami_lab import bridge

    grid = bridge.series_values("E96", 1.0, 1e3)
    sens = [bridge.WheatstoneBridge(10.0, 10.0, r4).sensitivity(10.0) for r4 in grid]
    return float(grid[int(np.argmax(sens))])


def _amplified_counts(**_):
    from origami_lab import bridge

    chain = bridge.ReadoutChain(
        bridge.PAPER_BRIDGE, bridge.ADC.uno(), bridge.Amplifier(20, v_ref=2.5)
    )
    return float(chain.counts_over(9.5, 10.5))


def _free_thread_12cm(**_):
    from origami_lab import thread

    return float(thread.PAPER_THREAD.resistance(0.12))


def _shortening(*, length_map, **_):
    r0 = length_map.r_center
    return float(length_map(r0) - length_map(r0 - 0.1)) * 1e3


def _gain_at_cutoff(*, fc, fs, **_):
    from scipy import signal

    from origami_lab import filters

    sos = filters.StreamingLowpass(fc, fs, n_channels=1).sos
    return float(abs(signal.sosfreqz(sos, worN=[fc], fs=fs)[1][0]))


def _one_pass(_e, ctx):
    return float(np.sqrt(_gain_at_cutoff(**ctx)))


def _geometry(ctx):
    from origami_lab.geometry import ManipulatorGeometry

    return ctx.get("geometry") or ManipulatorGeometry()


_EX41_PULL = np.array([0.0, 0.006, 0.002])
"""Exercise 04.1: how far each tendon is pulled in [m]."""


def _theta_two_tendons(**ctx):
    from origami_lab import kinematics

    g = _geometry(ctx)
    return float(np.degrees(kinematics.tendons_to_config(g.rest_length - _EX41_PULL, g.d).theta))


def _cross_terms_left_out(_e, ctx):
    return float(np.degrees(2 * np.linalg.norm(_EX41_PULL) / (3 * _geometry(ctx).d)))


def _phi_two_tendons(**ctx):
    from origami_lab import kinematics

    g = _geometry(ctx)
    lengths = g.rest_length - np.array([0.0, 0.010, 0.010])
    return float(np.degrees(kinematics.tendons_to_config(lengths, g.d).phi))


def _tip_height(**ctx):
    from origami_lab import kinematics

    g = _geometry(ctx)
    cfg = kinematics.tendons_to_config(np.full(3, g.rest_length - 0.010), g.d)
    return float(kinematics.tip_position(cfg, g.n_links)[2]) * 1e3


def _rmse(*, tracked, reconstructed, **_):
    diff = np.asarray(reconstructed, dtype=float) - np.asarray(tracked, dtype=float)
    return float(np.sqrt(np.mean(diff**2))) * 1e3


def _lag_frames(*, lag, frame_rate, **_):
    return float(lag) * float(frame_rate)


def _counts_over_range(*, chain, tendon, geometry, **_):
    return float(
        chain.counts_over(
            float(tendon.resistance(geometry.min_tendon_length)),
            float(tendon.resistance(geometry.rest_length)),
        )
    )


def _reach(ctx):
    from origami_lab.live_lab import reach_interval

    return reach_interval(np.radians(30), np.radians(90), _geometry(ctx))


def _largest_delta_l(**ctx):
    return _reach(ctx)[1] * 1e3


def _degrees_in_d_theta(e, _ctx):
    return e * 180 / np.pi  # θ in degrees where d·θ needs radians


def _controller(ctx):
    from origami_lab.experiments import TendonController

    return ctx.get("controller") or TendonController()


def _duty(**ctx):
    return float(_controller(ctx)([0.15, 0.140, 0.15], [0.15, 0.130, 0.15])[1])


def _duty_in_mm(_e, ctx):
    c = _controller(ctx)
    return float(c.kp * 10.0 + c.deadband)  # the error in mm with kp per metre


_EX63_TARGET, _EX63_BIAS = 0.140, 0.003  # notebook 06, exercise 3 [m]


def _settled_true_length(**ctx):
    """Where the kit's controller leaves a tendon whose estimate reads 3 mm long [mm].

    The loop rests where the controller commands nothing: the middle of that band of true
    lengths (its half-width is the controller's tolerance).
    """
    c = _controller(ctx)
    true = np.linspace(0.100, 0.150, 50_001)  # candidate true lengths [m], 1 µm apart
    duty = c(np.stack([true + _EX63_BIAS] * 3, -1), np.full(3, _EX63_TARGET))[:, 0]
    resting = true[duty == 0]
    return float(resting.min() + resting.max()) / 2 * 1e3


def _target_itself(_e, _ctx):
    return _EX63_TARGET * 1e3


_EX71_TIP = (0.015, 0.0, 0.135)  # notebook 07, exercise 1: a tip target [m], one module
_EX72 = {"theta": (20.0, 0.0), "phi": (90.0, 0.0), "delta_L": (-0.008, -0.010), "tendon": 5}
_EX73_MASS = 0.050  # notebook 07, exercise 3: the payload [kg]


def _ik_theta(**_):
    from origami_lab import kinematics

    return float(np.degrees(kinematics.tip_to_config(np.array(_EX71_TIP)).theta))


def _ex72_degrees_in_d_theta(e, _ctx):
    """Module 1's d·θ·cos(β − φ) with θ in degrees (no tendon could be that long or short:
    the library refuses the configuration, so the value is computed here)."""
    from origami_lab.geometry import StackGeometry

    stack = StackGeometry.uniform(2)
    t = _EX72["tendon"] - 1
    c = np.cos(stack.tendon_angles[t] - np.radians(_EX72["phi"][0]))
    theta = _EX72["theta"][0]
    return e - stack.modules[0].d * (theta - np.radians(theta)) * c * 1e3


def _ex72_lengths(theta_deg, phi_deg, delta_l):
    """The two-module stack's tendon lengths [mm] for θ, φ [deg] and ΔL [m] per module."""
    from origami_lab import kinematics
    from origami_lab.geometry import StackGeometry

    stack = StackGeometry.uniform(2)
    rest = np.array([m.rest_length for m in stack.modules])
    cfgs = kinematics.Config(rest + np.asarray(delta_l), np.radians(phi_deg), np.radians(theta_deg))
    return kinematics.stack_config_to_tendons(cfgs, stack) * 1e3


def _stack_tendon(**_):
    e = _EX72
    return float(_ex72_lengths(e["theta"], e["phi"], e["delta_L"])[e["tendon"] - 1])


def _own_module_only(_e, _ctx):
    from origami_lab.geometry import StackGeometry

    m2 = StackGeometry.uniform(2).modules[1]
    return (m2.rest_length + _EX72["delta_L"][1]) * 1e3  # module 2's segment alone


def _module_1_straight(_e, _ctx):
    e = _EX72
    return float(_ex72_lengths((0.0, 0.0), e["phi"], e["delta_L"])[e["tendon"] - 1])


def _bent_the_other_way(_e, _ctx):
    e = _EX72
    phi = (e["phi"][0] + 180.0, e["phi"][1])
    return float(_ex72_lengths(e["theta"], phi, e["delta_L"])[e["tendon"] - 1])


def _payload_duty(**_):
    from origami_lab import sensing
    from origami_lab.geometry import ManipulatorGeometry
    from origami_lab.rig.plant import MotorParams

    g, motor = ManipulatorGeometry(), MotorParams()
    per_kg = sensing.load_sensitivity(np.full(3, g.rest_length), g, (0.0, 0.0, 9.81))
    return float(_EX73_MASS * per_kg[0] * motor.pulley_radius / motor.stall_torque)


def _mistake(name: str, value, message: str) -> Mistake:
    return Mistake(name, value, message)


_N_RINGS = "N units against N + 1 rings"

EXERCISES: dict[str, Exercise] = {
    e.id: e
    for e in (
        Exercise(
            "01.1",
            "the rest height of one unit",
            "mm",
            _unit_rest_height,
            rtol=0.01,
            hint="Count the rows and the rings that belong to one unit.",
            mistakes=(
                _mistake(
                    _N_RINGS,
                    _one_ring_off,
                    "a unit owns one ring; the other is its neighbour's (N units stack "
                    "N + 1 rings).",
                ),
            ),
        ),
        Exercise(
            "01.2",
            "the fold stroke of the 5-unit tube",
            "mm",
            _fold_stroke,
            rtol=0.01,
            hint="Rest height minus the height once the rings touch.",
            mistakes=(
                _mistake(
                    _N_RINGS,
                    _one_ring_off,
                    "the compressed tube is a stack of rings: count them, N units have "
                    "N + 1 rings.",
                ),
                _mistake(
                    "the rest height",
                    lambda _e, _c: _pattern().rest_height * 1e3,
                    "that is how tall the tube stands; the rings are still there once it "
                    "is compressed.",
                ),
                _mistake(
                    "the rig's travel",
                    lambda _e, c: _geometry(c).stroke * 1e3,
                    "its end-stops set it (geometry.stroke); the question asks how far the "
                    "origami itself folds.",
                ),
            ),
        ),
        Exercise(
            "01.3",
            "a2 for a1 = 40 mm, a3 = 20 mm",
            "mm",
            _a2_required,
            rtol=1e-3,
            hint="Walk along the mid-level crease above one corner.",
            mistakes=(
                _mistake(
                    "a difference for a sum",
                    lambda _e, _c: (_EX3_A1 - _EX3_A3) * 1e3,
                    "the mid-level crease is longer than a long face, not shorter.",
                ),
                _mistake(
                    "a whole face too many",
                    lambda _e, _c: (2 * _EX3_A1 + _EX3_A3) * 1e3,
                    "the crease above a corner spans half of each neighbouring face.",
                ),
            ),
            accepts=_a2_builds,
        ),
        Exercise(
            "02.2",
            "the power in the thread",
            "W",
            _thread_power,
            hint="The thread and R4 are in series across V_in.",
            mistakes=(
                _mistake(
                    "a power per arm",
                    _arm_power,
                    "that is the whole arm, the thread and R4 together; the question asks "
                    "for the thread alone (P = I²·Rx).",
                ),
                _mistake(
                    "a power per bridge",
                    _bridge_power,
                    "that is the whole bridge, both dividers; the question asks for the "
                    "thread alone.",
                ),
            ),
        ),
        Exercise(
            "02.3",
            "the Uno's counts over 9.5–10.5 Ω",
            "",
            _uno_counts,
            atol=1,
            rtol=0,
            hint="Compute V_B at both ends of the range; one count is 5 V / 1024.",
            mistakes=(
                _mistake(
                    "volts for counts",
                    _volts_not_counts(1.0),
                    "that is the change of V_B in volts; divide by the size of one count.",
                ),
                _mistake(
                    "millivolts for counts",
                    _volts_not_counts(1e3),
                    "that is the change of V_B in mV; divide by the size of one count.",
                ),
            ),
        ),
        Exercise(
            "02.1",
            "the most sensitive R4",
            "Ω",
            _best_r4,
            rtol=0.03,
            hint="Set the derivative of dV_out/dRx with respect to R4 to zero.",
        ),
        Exercise(
            "02.4",
            "the amplified counts over 9.5–10.5 Ω",
            "",
            _amplified_counts,
            rtol=0.05,
            hint="The amplifier multiplies V_out before the ADC reads it.",
            mistakes=(
                _mistake(
                    "the gain left out",
                    _the_uno_alone,
                    "that is the Uno alone; the amplifier multiplies V_out by its gain.",
                ),
            ),
        ),
        Exercise(
            "03.1",
            "the resistance of 12 cm of free thread",
            "Ω",
            _free_thread_12cm,
            rtol=0.01,
            hint="The free thread has no lead resistance: R grows in proportion to l.",
            mistakes=(
                _mistake(
                    "cm for m",
                    _scaled(100.0),
                    "ρ/A is in Ω per metre: give it the length in metres.",
                ),
                _mistake(
                    "mm for m",
                    _scaled(1000.0),
                    "ρ/A is in Ω per metre: give it the length in metres.",
                ),
            ),
        ),
        Exercise(
            "03.2",
            "the shortening for a 0.1 Ω drop",
            "mm",
            _shortening,
            rtol=0.03,
            hint="Evaluate the map at R0 and at R0 − 0.1 Ω.",
            needs=("length_map",),
        ),
        Exercise(
            "03.3",
            "the gain at the cutoff",
            "",
            _gain_at_cutoff,
            rtol=0.01,
            hint="Read the magnitude plot at f_c, then turn decibels into a fraction "
            "of the amplitude.",
            mistakes=(
                _mistake(
                    "one pass for two",
                    _one_pass,
                    "that is one pass of the Butterworth design; each filter applies it twice.",
                ),
                _mistake(
                    "decibels for a fraction",
                    lambda e, _c: 20 * np.log10(e),
                    "that is the gain in dB; the question asks for the fraction of the amplitude.",
                ),
                _mistake(
                    "power for amplitude",
                    _squared,
                    "that is the fraction of the power; the question asks for the amplitude.",
                ),
            ),
            needs=("fc", "fs"),
        ),
        Exercise(
            "04.1",
            "the bending angle θ",
            "deg",
            _theta_two_tendons,
            wrap=False,
            hint="Eq. (3) takes the lengths themselves, or only their differences from rest.",
            mistakes=(
                _mistake(
                    "the cross terms left out",
                    _cross_terms_left_out,
                    "under eq. (3)'s square root, the products −l1·l2 − l2·l3 − l1·l3 count "
                    "as much as the squares.",
                ),
            ),
        ),
        Exercise(
            "04.2",
            "the bending direction φ",
            "deg",
            _phi_two_tendons,
            atol=1.0,
            rtol=0,
            hint="The tube bends toward its shortened side; tendons 2 and 3 sit at 210° and 330°.",
            mistakes=(
                _mistake(
                    "the opposite direction",
                    lambda e, _c: e + 180.0 if e < 0 else e - 180.0,
                    "that is where the tube would bend if tendons 2 and 3 were let out: it "
                    "bends toward the side whose tendons were pulled in.",
                ),
            ),
        ),
        Exercise(
            "04.3",
            "the tip height",
            "mm",
            _tip_height,
            rtol=0.005,
            hint="Equal tendons: what is θ, and what is L?",
            mistakes=(
                _mistake(
                    "the rest length",
                    lambda _e, c: _geometry(c).rest_length * 1e3,
                    "that is the tube at rest; all three tendons were pulled in.",
                ),
            ),
        ),
        Exercise(
            "05.1",
            "the Fig. 5A length RMSE",
            "mm",
            _rmse,
            hint="Square the differences, take the mean, then the square root.",
            mistakes=(
                _mistake(
                    "no square root",
                    _squared,
                    "that is the mean of the squares (mm²); take its square root.",
                ),
            ),
            needs=("tracked", "reconstructed"),
        ),
        Exercise(
            "05.2",
            "the motion-capture clock offset in frames",
            "frames",
            _lag_frames,
            atol=2.5,
            rtol=0,
            hint="compare_with_take returns the offset in seconds.",
            mistakes=(
                _mistake(
                    "seconds for frames",
                    lambda _e, c: float(c["lag"]),
                    "that is the offset in seconds; the question asks for frames.",
                ),
            ),
            needs=("lag", "frame_rate"),
        ),
        Exercise(
            "05.3",
            "the Uno's counts over tendon 2's range",
            "",
            _counts_over_range,
            rtol=0.05,
            hint="bridge.ReadoutChain has a method for exactly this.",
            mistakes=(
                _mistake(
                    "the paper's 9.5–10.5 Ω",
                    _the_uno_alone,
                    "that is the paper's 1 Ω range of lab 2; this rig's tendon 2 spans "
                    "another range over its working lengths.",
                ),
            ),
            needs=("chain", "tendon", "geometry"),
        ),
        Exercise(
            "06.1",
            "the largest ΔL that reaches θ = 30° at φ = 90°",
            "mm",
            _largest_delta_l,
            atol=0.2,
            hint="The tendons on the outside of the bend may not get longer than at rest.",
            mistakes=(
                _mistake(
                    "degrees for radians",
                    _degrees_in_d_theta,
                    "θ goes into d·θ in radians.",
                ),
                _mistake(
                    "the smallest ΔL",
                    lambda _e, c: _reach(c)[0] * 1e3,
                    "that is the other end of the interval, set by the travel of the "
                    "tendon inside the bend; the question asks for the largest.",
                ),
            ),
        ),
        Exercise(
            "06.2",
            "the duty of motor 2",
            "",
            _duty,
            atol=0.005,
            hint="u = kp·(estimate − target) + u0·sign(estimate − target).",
            mistakes=(
                _mistake(
                    "mm for m",
                    _duty_in_mm,
                    "kp is per metre: give it the error in metres.",
                ),
                _mistake(
                    "mm for m",
                    lambda _e, _c: 1.0,
                    "a duty of 1 is the clip; kp is per metre: give it the error in metres.",
                ),
                _mistake(
                    "the deadband left out",
                    lambda e, c: e - _controller(c).deadband,
                    "the deadband duty u0 adds to the proportional term.",
                ),
            ),
        ),
        Exercise(
            "06.3",
            "the true length of tendon 1",
            "mm",
            _settled_true_length,
            rtol=0.0,
            atol=0.3,
            hint="What does the loop drive to the target: the true length or the estimate?",
            mistakes=(
                _mistake(
                    "the target",
                    _target_itself,
                    "the loop drives the estimate to the target, not the true length.",
                ),
                _mistake(
                    "a sign",
                    lambda _e, _c: (_EX63_TARGET + _EX63_BIAS) * 1e3,
                    "the estimate reads long, so the real tendon is shorter than the estimate.",
                ),
            ),
        ),
        Exercise(
            "07.1",
            "the bending angle θ that puts the tip at (15, 0, 135) mm",
            "deg",
            _ik_theta,
            wrap=False,
            rtol=0.005,
            hint="The tip lies on the chord of the arc; what angle does the chord make with z?",
            mistakes=(
                _mistake(
                    "the chord's angle for the bend",
                    lambda e, _c: e / 2,
                    "atan(r/z) is the angle of the chord, and the chord of an arc turns by "
                    "half the arc's angle: θ is twice it.",
                ),
                _mistake(
                    "the angle from the horizontal",
                    lambda e, _c: 2 * (90.0 - e / 2),
                    "θ is measured from the straight tube, the z axis: atan2(r, z), not "
                    "atan2(z, r).",
                ),
            ),
        ),
        Exercise(
            "07.2",
            "the length of tendon 5 in the bent stack",
            "mm",
            _stack_tendon,
            rtol=0.0,
            atol=0.1,
            hint="Tendon 5 runs from the base: add its segment in each module it passes, "
            "each at its own angle β = 270°.",
            mistakes=(
                _mistake(
                    "its own module only",
                    _own_module_only,
                    "tendon 5 ends at module 2's top but starts at the base: it runs "
                    "through module 1 too.",
                ),
                _mistake(
                    "module 1 taken straight",
                    _module_1_straight,
                    "module 1's bend changes the length of every tendon that passes it, "
                    "at that tendon's angle.",
                ),
                _mistake(
                    "the inside of the bend for the outside",
                    _bent_the_other_way,
                    "at β = 270° the tendon is on the far side from φ = 90°: cos(β − φ) "
                    "is negative there, so the bend lengthens it.",
                ),
                _mistake(
                    "degrees for radians",
                    _ex72_degrees_in_d_theta,
                    "θ goes into d·θ in radians.",
                ),
            ),
        ),
        Exercise(
            "07.3",
            "the duty a 50 g payload costs each motor",
            "",
            _payload_duty,
            rtol=0.03,
            hint="Split the weight among the tendons, turn the tension into a torque on "
            "the pulley, and compare it with the stall torque.",
            mistakes=(
                _mistake(
                    "the whole weight on one tendon",
                    lambda e, _c: 3 * e,
                    "the straight tube shares the weight among its three tendons.",
                ),
                _mistake(
                    "grams for kilograms",
                    lambda e, _c: 1e3 * e,
                    "give the mass in kg.",
                ),
                _mistake(
                    "the mass for the weight",
                    lambda e, _c: e / 9.81,
                    "a tension is a force: the weight is m·g.",
                ),
                _mistake(
                    "the diameter for the radius",
                    lambda e, _c: 2 * e,
                    "the torque is the tension times the pulley's radius.",
                ),
            ),
        ),
    )
}


def check(exercise_id: str, answer, **context) -> Result:
    """Check a student's ``answer`` to exercise ``exercise_id`` (e.g. ``"02.1"``).

    Parameters
    ----------
    exercise_id : str
        A key of :data:`EXERCISES`.
    answer : number, array or None
        The student's value in the unit the question asks for; ``None`` = not answered.
    **context
        The notebook's own objects the exercise needs (``Exercise.needs``), e.g.
        ``length_map=m2``.
    """
    try:
        ex = EXERCISES[exercise_id]
    except KeyError:
        raise KeyError(
            f"no exercise {exercise_id!r}; the exercises are {', '.join(sorted(EXERCISES))}"
        ) from None
    missing = [n for n in ex.needs if n not in context]
    if missing:
        raise TypeError(
            f"exercise {exercise_id} needs the notebook's {', '.join(missing)}: "
            f"check({exercise_id!r}, answer, {', '.join(f'{n}=...' for n in ex.needs)})"
        )
    result = compare(
        answer,
        ex.expected(**context),
        what=ex.what,
        unit=ex.unit,
        rtol=ex.rtol,
        atol=ex.atol,
        hint=ex.hint,
        mistakes=ex.mistakes,
        context=context,
        wrap=ex.wrap,
    )
    if result and ex.accepts is not None:
        try:
            ex.accepts(answer, **context)
        except ValueError as err:
            return Result("wrong", f"✗ Not yet: {ex.what} — the library refuses it: {err}")
    return result
