"""Wheatstone-bridge sensing chain: bridge, instrumentation amplifier, ADC, design search.

Each tendon is a conductive thread whose resistance :math:`R_x` tells its active length
(paper, section "Embodied Proprioception"). It is read through a Wheatstone bridge::

            V_in
          ┌──┴──┐
          R1    R_x (thread)
          │     │
     A ───┤     ├─── B          V_out = V_A − V_B
          R2    R4
          └──┬──┘
            GND

so that :math:`V_A = V_{in} R_2/(R_1+R_2)`, :math:`V_B = V_{in} R_4/(R_x+R_4)` and the
paper's eq. (1) is the exact inverse of :math:`V_{out} = V_A - V_B`:

.. math::

    R_x = R_4\\,\\frac{1 - \\left(\\frac{R_2}{R_1+R_2} - \\frac{V_{out}}{V_{in}}\\right)}
                   {\\frac{R_2}{R_1+R_2} - \\frac{V_{out}}{V_{in}}}             \\qquad (1)

**R3 or R4?** The paper's text calls the known partner of :math:`R_x` "R3", while its
eq. (1) names the same resistor :math:`R_4`. There is only one such resistor; this module
follows the equation and calls it ``r4``.

**Readout.** The chain behind the bridge is one of

* ``reads="node_b"`` (single-ended, the default without an amplifier on a unipolar ADC):
  the Uno's analog pin reads node B against ground. :math:`V_A` is *not* read on a second
  pin: it is the fixed divider :math:`V_{in} R_2/(R_1+R_2)`, computed from the nominal
  values. In eq. (1) :math:`V_A` then cancels (:math:`R_x = R_4 (V_{in} - V_B)/V_B`), so in
  this mode R1 and R2 do not affect the reading at all and only cost power. Reading
  :math:`V_A` on a second pin would add its own quantization and no information.
* ``reads="differential"``: :math:`V_{out} = V_A - V_B` itself, either straight into a
  differential ADC (ADS1115 differential input, HX711) or through an instrumentation
  amplifier (:class:`Amplifier`: gain, reference voltage, output clipped to its rails)
  whose single-ended output the ADC reads.

The ADC input is ideal (no loading of the bridge); noise, when asked for, is Gaussian
voltage noise at the ADC input before quantization.

The paper gives no resistor values, supply or ADC details beyond "the analog pin of an
Arduino board"; :data:`PAPER_BRIDGE` and :func:`paper_chain` are the assumption used
throughout the kit: ~10 Ω arms (matched to the tendons, which read 9.5–10.5 Ω), the Uno's
5 V supply and its 10-bit ADC straight on node B.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
from tqdm.auto import tqdm

from origami_lab.thread import PAPER_OHM_PER_M

__all__ = [
    "ADC",
    "E_SERIES",
    "PAPER_BRIDGE",
    "RECOMMENDED",
    "Amplifier",
    "Arms",
    "Design",
    "ReadoutChain",
    "WheatstoneBridge",
    "design_search",
    "paper_chain",
    "recommended_design",
    "series_values",
]


# --------------------------------------------------------------------------- helpers


def _positive(name: str, value: float, unit: str) -> float:
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r} {unit}")
    return value


def _resistance(r_x) -> np.ndarray:
    r = np.asarray(r_x, dtype=float)
    bad = ~(r >= 0)  # NaN too
    if bad.any():
        raise ValueError(f"thread resistance r_x must be >= 0 Ω, got {float(r[bad].flat[0])} Ω")
    return r


# --------------------------------------------------------------------------- bridge


class Arms(NamedTuple):
    """One value per bridge arm (currents [A] or powers [W]); arrays shaped like ``r_x``."""

    r1: np.ndarray
    r2: np.ndarray
    rx: np.ndarray
    r4: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """Sum over the four arms."""
        return self.r1 + self.r2 + self.rx + self.r4


@dataclass(frozen=True)
class WheatstoneBridge:
    """Wheatstone bridge of eq. (1): R1–R2 divider to node A, R_x–R4 divider to node B.

    Parameters
    ----------
    r1, r2 : float
        Reference divider, R1 from V_in to node A, R2 from A to ground [Ω].
    r4 : float
        Partner of the thread, from node B to ground [Ω] (the paper's text calls it R3,
        its eq. (1) R4).
    v_in : float
        Bridge supply [V]; default 5.0, the Uno's 5 V pin (assumption: the paper does not
        name the supply).
    """

    r1: float
    r2: float
    r4: float
    v_in: float = 5.0

    def __post_init__(self) -> None:
        for name, unit in (("r1", "Ω"), ("r2", "Ω"), ("r4", "Ω"), ("v_in", "V")):
            object.__setattr__(self, name, _positive(name, getattr(self, name), unit))

    @property
    def v_a(self) -> float:
        """Node A voltage [V], :math:`V_{in} R_2/(R_1+R_2)`."""
        return self.v_in * self.r2 / (self.r1 + self.r2)

    @property
    def r_balance(self) -> float:
        """Thread resistance at which the bridge is balanced (V_out = 0) [Ω]: R1 R4 / R2."""
        return self.r1 * self.r4 / self.r2

    def v_b(self, r_x) -> np.ndarray:
        """Node B voltage [V], :math:`V_{in} R_4/(R_x+R_4)`, for thread resistance ``r_x`` [Ω]."""
        return self.v_in * self.r4 / (_resistance(r_x) + self.r4)

    def v_out(self, r_x) -> np.ndarray:
        """Bridge output :math:`V_{out} = V_A - V_B` [V]; rises with ``r_x`` [Ω]."""
        return self.v_a - self.v_b(r_x)

    def r_x(self, v_out) -> np.ndarray:
        """Thread resistance [Ω] from the bridge output ``v_out`` [V]: eq. (1), exact inverse.

        Raises ``ValueError`` for an output no positive resistance can produce, i.e. outside
        the open interval (V_A − V_in, V_A).
        """
        m = (self.v_a - np.asarray(v_out, dtype=float)) / self.v_in  # = V_B / V_in
        bad = ~((m > 0) & (m <= 1))
        if bad.any():
            v = np.broadcast_to(np.asarray(v_out, dtype=float), m.shape)[bad].flat[0]
            raise ValueError(
                f"bridge output {v!r} V is impossible for this bridge: expected "
                f"{self.v_a - self.v_in:.6g} V < v_out < {self.v_a:.6g} V"
            )
        return self.r4 * (1.0 - m) / m

    def sensitivity(self, r_x) -> np.ndarray:
        """:math:`dV_{out}/dR_x = V_{in} R_4/(R_x+R_4)^2` [V/Ω] (largest when R4 = R_x)."""
        return self.v_in * self.r4 / (_resistance(r_x) + self.r4) ** 2

    def currents(self, r_x) -> Arms:
        """Current in each arm [A]: V_in/(R1+R2) left, V_in/(R_x+R4) right."""
        r = _resistance(r_x)
        left = np.broadcast_to(self.v_in / (self.r1 + self.r2), r.shape).copy()
        right = self.v_in / (r + self.r4)
        return Arms(r1=left, r2=left.copy(), rx=right, r4=right.copy())

    def powers(self, r_x) -> Arms:
        """Power dissipated in each arm [W], :math:`I^2 R`."""
        r = _resistance(r_x)
        i = self.currents(r)
        return Arms(
            r1=i.r1**2 * self.r1, r2=i.r2**2 * self.r2, rx=i.rx**2 * r, r4=i.r4**2 * self.r4
        )

    def total_current(self, r_x) -> np.ndarray:
        """Current drawn from the supply [A]."""
        i = self.currents(r_x)
        return i.r1 + i.rx

    def total_power(self, r_x) -> np.ndarray:
        """Power drawn from the supply [W], V_in × total current (= sum of the arm powers)."""
        return self.v_in * self.total_current(r_x)


# --------------------------------------------------------------------------- amplifier


@dataclass(frozen=True)
class Amplifier:
    """Instrumentation amplifier: :math:`v = v_{ref} + G (V_A - V_B)`, clipped to its rails.

    Parameters
    ----------
    gain : float
        Differential gain G (> 0) [V/V].
    v_ref : float
        Voltage on the REF pin, the output at zero input [V]; must lie within the rails.
    v_min, v_max : float
        Output rails [V]; default 0–5 V, a rail-to-rail part on the Uno's 5 V supply
        (assumption).
    """

    gain: float
    v_ref: float = 0.0
    v_min: float = 0.0
    v_max: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gain", _positive("amplifier gain", self.gain, "V/V"))
        if not self.v_min < self.v_max:
            raise ValueError(
                f"amplifier rails must satisfy v_min < v_max, got {self.v_min!r} V, "
                f"{self.v_max!r} V"
            )
        if not self.v_min <= self.v_ref <= self.v_max:
            raise ValueError(
                f"amplifier v_ref must lie within its rails [{self.v_min}, {self.v_max}] V, "
                f"got {self.v_ref!r} V"
            )

    def apply(self, v_diff) -> np.ndarray:
        """Output [V] for differential input ``v_diff`` [V], clipped to the rails."""
        ideal = self.v_ref + self.gain * np.asarray(v_diff, dtype=float)
        return np.clip(ideal, self.v_min, self.v_max)

    def invert(self, v_out) -> np.ndarray:
        """Differential input [V] for output ``v_out`` [V] (exact where not clipped)."""
        return (np.asarray(v_out, dtype=float) - self.v_ref) / self.gain


# --------------------------------------------------------------------------- ADC

_ADS1115_FSR = (6.144, 4.096, 2.048, 1.024, 0.512, 0.256)
_HX711_GAINS = (128, 64, 32)


@dataclass(frozen=True)
class ADC:
    """Ideal quantizer: ``bits`` over an input range set by ``v_ref`` and ``gain``.

    Input range (input-referred, at the pins): ``[0, v_ref/gain)`` for a unipolar ADC,
    ``[-v_ref/gain, v_ref/gain)`` for a bipolar (differential, two's complement) one.
    A code ``k`` covers ``[v_min + (k - code_min) lsb, ... + lsb)``; :meth:`volts` returns
    the middle of the step.

    Parameters
    ----------
    bits : int
        Resolution (1–32).
    v_ref : float
        Reference voltage [V]: full scale before the programmable gain.
    bipolar : bool
        Signed codes over a symmetric range (differential input).
    gain : float
        Programmable gain in front of the converter (HX711: 128 or 64).
    name : str
        Label for plots and reports.
    """

    bits: int = 10
    v_ref: float = 5.0
    bipolar: bool = False
    gain: float = 1.0
    name: str = "ADC"

    def __post_init__(self) -> None:
        if isinstance(self.bits, bool) or int(self.bits) != self.bits or not 1 <= self.bits <= 32:
            raise ValueError(f"ADC bits must be an integer from 1 to 32, got {self.bits!r}")
        object.__setattr__(self, "bits", int(self.bits))
        object.__setattr__(self, "v_ref", _positive("ADC v_ref", self.v_ref, "V"))
        object.__setattr__(self, "gain", _positive("ADC gain", self.gain, "V/V"))

    @classmethod
    def uno(cls, v_ref: float = 5.0) -> ADC:
        """Arduino Uno (ATmega328P): 10-bit, unipolar, AREF = AVcc = 5 V (datasheet §24)."""
        return cls(bits=10, v_ref=v_ref, name="Uno 10-bit")

    @classmethod
    def ads1115(cls, fsr: float = 2.048) -> ADC:
        """TI ADS1115: 16-bit, differential, PGA full scale ±``fsr`` V.

        ``fsr`` is one of 6.144, 4.096, 2.048 (power-on default), 1.024, 0.512, 0.256 V.
        The inputs must still stay within GND − 0.3 V … VDD + 0.3 V whatever the range.
        """
        if not any(math.isclose(fsr, f) for f in _ADS1115_FSR):
            raise ValueError(f"ADS1115 fsr must be one of {_ADS1115_FSR} V, got {fsr!r} V")
        return cls(bits=16, v_ref=float(fsr), bipolar=True, name=f"ADS1115 ±{fsr:g} V")

    @classmethod
    def hx711(cls, gain: int = 128, v_supply: float = 5.0) -> ADC:
        """Avia HX711-style: 24-bit, differential, ratiometric, full scale ±0.5 AVDD / gain.

        ``gain`` is 128 or 64 (channel A) or 32 (channel B). Ratiometric: the reference is
        the analog supply AVDD, which also excites the bridge (``v_supply`` = the bridge's
        V_in). Its effective resolution is far below 24 bits; pass ``noise_v`` to
        :meth:`ReadoutChain.counts` to see that.
        """
        if gain not in _HX711_GAINS:
            raise ValueError(f"HX711 gain must be one of {_HX711_GAINS}, got {gain!r}")
        v_supply = _positive("HX711 v_supply", v_supply, "V")
        return cls(bits=24, v_ref=0.5 * v_supply, bipolar=True, gain=gain, name=f"HX711 ×{gain}")

    @property
    def v_max(self) -> float:
        """Top of the input range [V] (exclusive)."""
        return self.v_ref / self.gain

    @property
    def v_min(self) -> float:
        """Bottom of the input range [V]."""
        return -self.v_max if self.bipolar else 0.0

    @property
    def lsb(self) -> float:
        """Input-referred step of one count [V]."""
        return (self.v_max - self.v_min) / 2**self.bits

    @property
    def code_min(self) -> int:
        """Smallest code."""
        return -(2 ** (self.bits - 1)) if self.bipolar else 0

    @property
    def code_max(self) -> int:
        """Largest code."""
        return self.code_min + 2**self.bits - 1

    @cached_property
    def _steps(self) -> tuple[float, float, int, int]:
        # (v_min, lsb, code_min, code_max), computed once: the mock quantizes every sample
        return self.v_min, self.lsb, self.code_min, self.code_max

    def counts(self, v) -> np.ndarray:
        """Codes for input voltage ``v`` [V]: floor to the step, clipped to the code range."""
        v_min, lsb, lo, hi = self._steps
        k = np.floor((np.asarray(v, dtype=float) - v_min) / lsb) + lo
        # minimum(maximum()) is np.clip without its per-call overhead on 3-element arrays
        return np.minimum(np.maximum(k, lo), hi).astype(np.int64)

    def code(self, v: float) -> int:
        """:meth:`counts` of one voltage [V], as a Python int (the mock's per-sample path)."""
        v_min, lsb, lo, hi = self._steps
        return min(max(math.floor((v - v_min) / lsb) + lo, lo), hi)

    def volts(self, counts) -> np.ndarray:
        """Input voltage [V] at the middle of the step of ``counts`` (may be averaged)."""
        v_min, lsb, lo, hi = self._steps
        c = np.asarray(counts, dtype=float)
        out = (c < lo) | (c > hi)
        if out.any():
            raise ValueError(f"{self.name} counts must lie in [{lo}, {hi}], got {c[out].flat[0]!r}")
        return v_min + (c - lo + 0.5) * lsb


# --------------------------------------------------------------------------- chain

_READS = ("node_b", "differential")


@dataclass(frozen=True)
class ReadoutChain:
    """Thread resistance → counts and back: bridge, optional amplifier, ADC.

    Parameters
    ----------
    bridge : WheatstoneBridge
        The bridge of this thread.
    adc : ADC
        The converter; default the Uno's 10-bit at 5 V.
    amplifier : Amplifier or None
        Instrumentation amplifier on V_out = V_A − V_B; its output goes to the ADC.
    reads : {"node_b", "differential"} or None
        What the ADC sees (see the module docstring). ``None`` chooses "differential" with
        an amplifier or a bipolar ADC, else "node_b".
    """

    bridge: WheatstoneBridge
    adc: ADC = field(default_factory=ADC.uno)
    amplifier: Amplifier | None = None
    reads: str | None = None

    def __post_init__(self) -> None:
        if self.reads is None:
            auto = "differential" if self.amplifier is not None or self.adc.bipolar else "node_b"
            object.__setattr__(self, "reads", auto)
        if self.reads not in _READS:
            raise ValueError(f"reads must be one of {_READS} or None, got {self.reads!r}")
        if self.reads == "node_b" and self.amplifier is not None:
            raise ValueError(
                "an instrumentation amplifier amplifies V_out = V_A − V_B: "
                "use reads='differential' (or None) with an amplifier"
            )

    @property
    def gain(self) -> float:
        """Voltage gain from the bridge to the ADC pin [V/V]."""
        return 1.0 if self.amplifier is None else self.amplifier.gain

    def _ideal_input(self, r_x) -> np.ndarray:
        """ADC input before any clipping [V]."""
        if self.reads == "node_b":
            return self.bridge.v_b(r_x)
        v = self.bridge.v_out(r_x)
        if self.amplifier is None:
            return v
        return self.amplifier.v_ref + self.amplifier.gain * v

    def adc_input(self, r_x) -> np.ndarray:
        """Noise-free voltage at the ADC pin [V] (amplifier output clipped to its rails)."""
        v = self._ideal_input(r_x)
        if self.amplifier is not None:
            v = np.clip(v, self.amplifier.v_min, self.amplifier.v_max)
        return v

    def saturated(self, r_x) -> np.ndarray:
        """True where the amplifier or the ADC clips the reading of ``r_x`` [Ω]."""
        v = self._ideal_input(r_x)
        lo, hi = self.adc.v_min, self.adc.v_max
        if self.amplifier is not None:
            lo, hi = max(lo, self.amplifier.v_min), min(hi, self.amplifier.v_max)
        return (v < lo) | (v >= hi)

    def counts(self, r_x, noise_v: float = 0.0, rng: np.random.Generator | None = None):
        """ADC codes (int64, shape of ``r_x``) for thread resistance ``r_x`` [Ω].

        ``noise_v`` [V] is the standard deviation of Gaussian noise added at the ADC input
        before quantizing; ``rng`` is a :class:`numpy.random.Generator` (a fresh one if None).
        """
        v = self.adc_input(r_x)
        if noise_v < 0:
            raise ValueError(f"noise_v must be >= 0 V, got {noise_v!r} V")
        if noise_v > 0:
            rng = np.random.default_rng() if rng is None else rng
            v = v + rng.normal(0.0, noise_v, size=v.shape)
        return self.adc.counts(v)

    def volts(self, counts) -> np.ndarray:
        """Bridge output V_out = V_A − V_B [V] reconstructed from ``counts`` (mid-step)."""
        v = self.adc.volts(counts)
        if self.reads == "node_b":
            return self.bridge.v_a - v
        return v if self.amplifier is None else self.amplifier.invert(v)

    def ohms(self, counts) -> np.ndarray:
        """Thread resistance [Ω] from ``counts``: eq. (1) on :meth:`volts`."""
        return self.bridge.r_x(self.volts(counts))

    def resolution_ohm(self, r_x) -> np.ndarray:
        """Ω per count at ``r_x`` [Ω]: lsb / (gain × dV_out/dR_x); inf where saturated."""
        res = self.adc.lsb / (self.gain * self.bridge.sensitivity(r_x))
        return np.where(self.saturated(r_x), np.inf, res)

    def resolution_m(self, r_x, ohm_per_m: float) -> np.ndarray:
        """Tendon length per count [m] at ``r_x`` [Ω], for a thread of ``ohm_per_m`` [Ω/m]."""
        return self.resolution_ohm(r_x) / _positive("ohm_per_m", ohm_per_m, "Ω/m")

    def counts_over(self, r_lo: float, r_hi: float) -> int:
        """Number of counts spanned between ``r_lo`` and ``r_hi`` [Ω] (noise-free)."""
        c = self.counts(np.array([r_lo, r_hi], dtype=float))
        return int(abs(c[1] - c[0]))


PAPER_BRIDGE = WheatstoneBridge(r1=10.0, r2=10.0, r4=10.0, v_in=5.0)
"""The paper's bridge as assumed by the kit: the paper gives no resistor values;
assumption: ~10 Ω arms, matched to the tendons (which read 9.5–10.5 Ω, paper section
"Results"), on the Uno's 5 V."""


def paper_chain() -> ReadoutChain:
    """The paper's readout (assumption): :data:`PAPER_BRIDGE` node B straight on the Uno's pin."""
    return ReadoutChain(PAPER_BRIDGE, ADC.uno())


# --------------------------------------------------------------------------- E series

# IEC 60063 tables, significant figures ×100. E24 is not the rounded geometric series
# (2.7, 3.0, 3.3, 3.6, 3.9, 4.3, 4.7 and 8.2 are historical values); E96 is.
_E24 = (100, 110, 120, 130, 150, 160, 180, 200, 220, 240, 270, 300,
        330, 360, 390, 430, 470, 510, 560, 620, 680, 750, 820, 910)  # fmt: skip
_E96 = (100, 102, 105, 107, 110, 113, 115, 118, 121, 124, 127, 130, 133, 137, 140, 143,
        147, 150, 154, 158, 162, 165, 169, 174, 178, 182, 187, 191, 196, 200, 205, 210,
        215, 221, 226, 232, 237, 243, 249, 255, 261, 267, 274, 280, 287, 294, 301, 309,
        316, 324, 332, 340, 348, 357, 365, 374, 383, 392, 402, 412, 422, 432, 442, 453,
        464, 475, 487, 499, 511, 523, 536, 549, 562, 576, 590, 604, 619, 634, 649, 665,
        681, 698, 715, 732, 750, 768, 787, 806, 825, 845, 866, 887, 909, 931, 953, 976)  # fmt: skip

E_SERIES: dict[str, tuple[int, ...]] = {
    "E6": _E24[::4],
    "E12": _E24[::2],
    "E24": _E24,
    "E48": _E96[::2],
    "E96": _E96,
}
"""Significant figures (×100) of each IEC 60063 series in one decade, e.g. 470 = 4.7."""


def series_values(series: str = "E24", r_min: float = 1.0, r_max: float = 1e6) -> np.ndarray:
    """Standard resistor values of ``series`` ("E6" … "E96") in ``[r_min, r_max]`` [Ω], sorted."""
    key = str(series).upper()
    if key not in E_SERIES:
        raise ValueError(f"unknown resistor series {series!r}: expected one of {list(E_SERIES)}")
    r_min, r_max = _positive("r_min", r_min, "Ω"), _positive("r_max", r_max, "Ω")
    if r_min > r_max:
        raise ValueError(f"r_min must be <= r_max, got {r_min!r} Ω > {r_max!r} Ω")
    mant = np.array(E_SERIES[key], dtype=float)
    values = []
    for d in range(math.floor(math.log10(r_min)) - 1, math.ceil(math.log10(r_max)) + 1):
        # exact integers divided once, so 4.7 kΩ is the float nearest 4700, not 4700.000001
        values.append(mant / 10.0 ** (2 - d) if d < 2 else mant * 10.0 ** (d - 2))
    v = np.concatenate(values)
    return v[(v >= r_min * (1 - 1e-12)) & (v <= r_max * (1 + 1e-12))]


# --------------------------------------------------------------------------- design search


@dataclass(frozen=True)
class Design:
    """One feasible bridge + amplifier design (worst case over the thread's range).

    ``power`` [W] is the most the bridge draws from the supply over ``r_range`` (at its low
    end); ``thread_power`` [W] the most the thread itself dissipates; ``resolution_ohm`` [Ω]
    and ``resolution_m`` [m] the coarsest step per count; ``counts`` the counts spanned.
    ``gain`` None means no amplifier.
    """

    r1: float
    r2: float
    r4: float
    gain: float | None
    amp_v_ref: float | None
    v_in: float
    power: float
    thread_power: float
    resolution_ohm: float
    resolution_m: float
    counts: int
    adc: ADC
    amp_supply: float = 5.0

    @property
    def resolution_mm(self) -> float:
        """Tendon length per count [mm] (display unit)."""
        return self.resolution_m * 1e3

    @property
    def bridge(self) -> WheatstoneBridge:
        """The designed bridge."""
        return WheatstoneBridge(self.r1, self.r2, self.r4, self.v_in)

    @property
    def amplifier(self) -> Amplifier | None:
        """The designed amplifier (output rails 0 … its own supply), or None."""
        if self.gain is None:
            return None
        return Amplifier(self.gain, v_ref=self.amp_v_ref, v_min=0.0, v_max=self.amp_supply)

    def chain(self) -> ReadoutChain:
        """The readout chain of this design."""
        return ReadoutChain(self.bridge, self.adc, self.amplifier)


#: How the kit's amplified readout (hardware/bridge.md, option B) is designed: bridges on
#: the Uno's 3.3 V pin, so their nodes (≈ 3.2 V) sit inside an AD623's common-mode range;
#: one AD623 per tendon on the Uno's 5 V, taken at the worst USB supply, 4.75 V; 10 % of
#: the window kept free at each end for the amplifier's offset and the threads' spread.
RECOMMENDED = MappingProxyType({"v_in": 3.3, "amp_supply": 4.75, "headroom": 0.1, "series": "E24"})


def recommended_design(r_range=(9.5, 10.5), ohm_per_m: float = PAPER_OHM_PER_M) -> Design:
    """The best :func:`design_search` design under :data:`RECOMMENDED` for ``r_range`` [Ω].

    Measure each tendon's resistance at both end-stops first and pass that range (with a
    small margin): the design is only as good as the range it was made for.
    """
    designs = design_search(r_range, ohm_per_m, **RECOMMENDED)
    if not designs:
        raise ValueError(f"no amplified design reads {r_range} Ω within the kit's limits")
    return designs[0]


def _best_divider(values, k_lo, k_hi):
    """Largest R1 + R2 from ``values`` with R2/(R1+R2) in [k_lo, k_hi], per row (NaN if none)."""
    k_lo, k_hi = np.maximum(k_lo, 0.0), np.minimum(k_hi, 1.0)
    r2 = values[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio_hi = np.where(k_lo > 0, (1 - k_lo) / np.maximum(k_lo, 1e-300), np.inf)[:, None]
        ratio_lo = np.where(k_hi < 1, (1 - k_hi) / np.maximum(k_hi, 1e-300), 0.0)[:, None]
    idx = np.searchsorted(values, r2 * ratio_hi * (1 + 1e-12), side="right") - 1
    r1 = values[np.clip(idx, 0, None)]
    ok = (idx >= 0) & (r1 >= r2 * ratio_lo * (1 - 1e-12)) & (k_lo < k_hi)[:, None]
    total = np.where(ok, r1 + r2, -np.inf)
    j = np.argmax(total, axis=1)
    rows = np.arange(len(j))
    found = np.isfinite(total[rows, j])
    return np.where(found, r1[rows, j], np.nan), np.where(found, values[j], np.nan)


def design_search(
    r_range: tuple[float, float] = (9.5, 10.5),
    ohm_per_m: float = PAPER_OHM_PER_M,
    power_budget_w: float = 0.05,
    series: str = "E24",
    gains: tuple[float | None, ...] = (None, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000),
    adc: ADC | None = None,
    v_in: float = 3.3,
    r_bounds: tuple[float, float] = (1.0, 1e5),
    headroom: float = 0.0,
    top: int = 10,
    amp_supply: float = 5.0,
    amp_cm_range: tuple[float, float] | None = None,
    progress: bool = True,
) -> list[Design]:
    """Bridges (standard resistors) and amplifier gains that resolve the tendon best.

    Every combination of R4 from ``series`` within ``r_bounds`` and gain from ``gains`` is
    scored by its worst-case resolution over ``r_range``; R1 and R2 (which do not change
    the resolution) are the standard pair with the largest sum — least power — that keeps
    the ADC input at least one LSB (or ``headroom``) inside its range, and off the amplifier
    rails, over ``r_range``. With an
    amplifier its reference sits mid-window and the R1:R2 ratio balances the bridge.
    Amplifier gains apply to a unipolar ADC only: a differential ADC (ADS1115, HX711)
    reads V_out on its own inputs, its PGA being the gain (choose it through ``adc``).
    The resolution is the quantization step alone; noise (which dominates an HX711
    long before its 24th bit) is not scored.

    Parameters
    ----------
    r_range : (float, float)
        The thread's resistance range [Ω]; default 9.5–10.5 Ω (paper, tendon 2).
    ohm_per_m : float
        The thread's resistance per length [Ω/m]; default the paper's 3.7281 Ω / 0.18 m
        (``thread.PAPER_OHM_PER_M``, about 20.7).
    power_budget_w : float
        Most the bridge may draw from its supply, per thread [W]. Default 0.05 W
        (assumption: 10 mA per bridge from the Uno's 5 V, three bridges well inside USB's
        500 mA).
    series : str
        "E6", "E12", "E24", "E48" or "E96".
    gains : tuple
        Amplifier gains to try; ``None`` means no amplifier.
    adc : ADC
        The converter; default :meth:`ADC.uno`.
    v_in : float
        Bridge supply [V]. Default 3.3 V, the Uno's 3.3 V pin: the bridge's nodes then sit
        near 3.2 V, inside an in-amp's common-mode range on 5 V; from the 5 V rail they sit
        near 5 V and no amplified design fits (see ``amp_cm_range``).
    r_bounds : (float, float)
        Smallest and largest resistor to use [Ω].
    headroom : float
        Fraction of the ADC window to keep free at each end (for fabrication offsets and
        the amplifier's offset: an AD623A's ±200 µV input offset is ±0.2 V at gain 1000).
    top : int
        How many designs to return.
    amp_supply : float
        The amplifier's single supply [V]; its output swings 0 … ``amp_supply`` (a
        rail-to-rail output, as the AD623's), further limited by the ADC's window.
        Default 5 V, the Uno's.
    amp_cm_range : (float, float), optional
        Input common-mode range of the amplifier [V]: both bridge nodes must stay inside
        it. Default the AD623's on a single supply, −0.15 V … ``amp_supply`` − 1.5 V
        (Analog Devices AD623 datasheet); a bridge excited at 5 V has its nodes near 5 V
        and is refused, one at 3.3 V fits.
    progress : bool
        Show a :mod:`tqdm` bar over the gains (a widget in a notebook) when the search
        takes over 2 s, as a long list of gains and a wide ``r_bounds`` in E96 do.

    Returns
    -------
    list of Design
        Feasible designs, finest resolution first (then least power); empty if none fits.
    """
    adc = ADC.uno() if adc is None else adc
    r_lo, r_hi = sorted(float(r) for r in r_range)
    _positive("r_range low end", r_lo, "Ω")
    _positive("power_budget_w", power_budget_w, "W")
    ohm_per_m = _positive("ohm_per_m", ohm_per_m, "Ω/m")
    v_in = _positive("v_in", v_in, "V")
    if not 0 <= headroom < 0.5:
        raise ValueError(f"headroom must be in [0, 0.5), got {headroom!r}")
    amp_supply = _positive("amp_supply", amp_supply, "V")
    cm_lo, cm_hi = (-0.15, amp_supply - 1.5) if amp_cm_range is None else amp_cm_range
    values = series_values(series, *r_bounds)
    r4 = values
    vb_lo, vb_hi = v_in * r4 / (r_lo + r4), v_in * r4 / (r_hi + r4)  # V_B falls as R_x rises
    sens = v_in * r4 / (r_hi + r4) ** 2  # the smallest over the range

    rows = []
    bar = tqdm(gains, desc="design search", unit="gain", delay=2.0, leave=False,
               disable=not progress)  # fmt: skip
    for g in bar:
        if g is not None:
            _positive("amplifier gain", g, "V/V")
            if adc.bipolar:  # a differential ADC has its own PGA: no external amplifier
                continue
        gain = 1.0 if g is None else float(g)
        lo, hi = adc.v_min, adc.v_max
        if g is not None:  # amplifier output rails 0 … its supply, read single-ended
            lo, hi = max(lo, 0.0), min(hi, amp_supply)
        margin = max(headroom * (hi - lo), adc.lsb)
        w_lo, w_hi = lo + margin, hi - margin
        v_ref = 0.5 * (lo + hi) if g is not None else 0.0
        if g is None and not adc.bipolar:  # node B read directly: R1, R2 only cost power
            ok = (vb_hi >= w_lo) & (vb_lo <= w_hi)
            r1 = np.where(ok, values[-1], np.nan)
            r2 = r1.copy()
        else:  # ADC input v_ref + G (k V_in − V_B) within [w_lo, w_hi] at both ends
            k_lo = ((w_lo - v_ref) / gain + vb_lo) / v_in
            k_hi = ((w_hi - v_ref) / gain + vb_hi) / v_in
            r1, r2 = _best_divider(values, k_lo, k_hi)
        power = v_in**2 / (r1 + r2) + v_in**2 / (r_lo + r4)
        ok = np.isfinite(r1) & (power <= power_budget_w)
        if g is not None:  # both inputs inside the amplifier's common-mode range
            with np.errstate(invalid="ignore"):
                v_a = v_in * r2 / (r1 + r2)
                ok &= (np.maximum(v_a, vb_lo) <= cm_hi) & (np.minimum(v_a, vb_hi) >= cm_lo)
        res_ohm = adc.lsb / (gain * sens)
        for i in np.flatnonzero(ok):
            rows.append((res_ohm[i], power[i], r1[i], r2[i], r4[i], g, v_ref))

    rows.sort(key=lambda row: (row[0], row[1]))
    designs = []
    for res, power, r1, r2, r4_, g, v_ref in rows[:top]:
        r_worst = np.clip(r4_, r_lo, r_hi)  # I²R_x peaks at R_x = R4
        thread_power = (v_in / (r_worst + r4_)) ** 2 * r_worst
        d = Design(
            r1=float(r1), r2=float(r2), r4=float(r4_),
            gain=None if g is None else float(g), amp_v_ref=None if g is None else v_ref,
            v_in=v_in, power=float(power), thread_power=float(thread_power),
            resolution_ohm=float(res), resolution_m=float(res) / ohm_per_m, counts=0, adc=adc,
            amp_supply=amp_supply,
        )  # fmt: skip
        counts = d.chain().counts_over(r_lo, r_hi)
        designs.append(replace(d, counts=counts))
    return designs
