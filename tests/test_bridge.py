"""Tests of the Wheatstone-bridge sensing chain (origami_lab.bridge)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from origami_lab import bridge
from origami_lab.bridge import (
    ADC,
    PAPER_BRIDGE,
    Amplifier,
    ReadoutChain,
    WheatstoneBridge,
    design_search,
    paper_chain,
    recommended_design,
    series_values,
)

OHM_PER_M = 3.7281 / 0.18  # paper: 18 cm of thread read 3.7281 Ω
resistors = st.floats(1e-1, 1e6)
supplies = st.floats(0.1, 50.0)


def eq1(bridge_, v_out):
    """The paper's eq. (1), transcribed literally (its R4 is the partner of R_x)."""
    r1, r2, r4, v_in = bridge_.r1, bridge_.r2, bridge_.r4, bridge_.v_in
    m = r2 / (r1 + r2) - v_out / v_in
    return r4 * (1 - m) / m


# --------------------------------------------------------------------------- closed forms


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies)
def test_balanced_bridge_gives_zero(r1, r2, r4, v_in):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    assert br.v_out(br.r_balance) == pytest.approx(0.0, abs=1e-12 * v_in)


def test_known_values_by_hand():
    br = WheatstoneBridge(r1=1000.0, r2=1000.0, r4=1000.0, v_in=5.0)
    assert br.v_a == pytest.approx(2.5)
    assert br.v_b(3000.0) == pytest.approx(1.25)  # 5 V × 1k / 4k
    assert br.v_out(3000.0) == pytest.approx(1.25)
    assert br.v_out(1000.0 / 3.0) == pytest.approx(2.5 - 3.75)  # 5 × 1k / (4k/3)
    br = WheatstoneBridge(r1=100.0, r2=300.0, r4=50.0, v_in=12.0)
    assert br.v_a == pytest.approx(9.0)
    assert br.v_out(150.0) == pytest.approx(9.0 - 3.0)
    assert br.sensitivity(150.0) == pytest.approx(12.0 * 50.0 / 200.0**2)
    i = br.currents(150.0)
    assert (i.r1, i.r2, i.rx, i.r4) == pytest.approx((0.03, 0.03, 0.06, 0.06))


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies, q=st.floats(1e-3, 1e3))
def test_r_x_is_the_papers_eq1(r1, r2, r4, v_in, q):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    v = br.v_out(q * r4)
    assert br.r_x(v) == pytest.approx(eq1(br, v), rel=1e-9)


def test_vectorized_shapes():
    r = np.full((7, 3), 10.0)
    br = PAPER_BRIDGE
    for f in (br.v_b, br.v_out, br.sensitivity, br.total_power):
        assert f(r).shape == (7, 3)
    assert br.r_x(br.v_out(r)).shape == (7, 3)
    assert all(a.shape == (7, 3) for a in br.currents(r))
    assert all(a.shape == (7, 3) for a in br.powers(r))


# --------------------------------------------------------------------------- round trips


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies, q=st.floats(1e-6, 1e6))
def test_v_out_r_x_round_trip(r1, r2, r4, v_in, q):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    r_x = q * r4
    assert br.r_x(br.v_out(r_x)) == pytest.approx(r_x, rel=1e-6)


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies, f=st.floats(0.001, 0.999))
def test_r_x_v_out_round_trip(r1, r2, r4, v_in, f):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    v = br.v_a - f * v_in  # every possible output: V_B = f V_in
    assert br.v_out(br.r_x(v)) == pytest.approx(v, abs=1e-9 * v_in)


ADCS = [
    ADC.uno(),
    ADC(bits=1, v_ref=1.0),
    ADC(bits=12, v_ref=3.3),
    ADC.ads1115(0.256),
    ADC.ads1115(6.144),
    ADC.hx711(128),
    ADC.hx711(64, v_supply=3.3),
]


@pytest.mark.parametrize("adc", ADCS, ids=lambda a: a.name + str(a.bits))
@given(u=st.floats(0.0, 1.0, exclude_max=True))
def test_adc_counts_volts_round_trip(adc, u):
    v = adc.v_min + u * (adc.v_max - adc.v_min)
    k = adc.counts(v)
    assert adc.code_min <= k <= adc.code_max
    assert abs(adc.volts(k) - v) <= 0.5 * adc.lsb * (1 + 1e-9)
    assert adc.counts(adc.volts(k)) == k


@pytest.mark.parametrize("adc", ADCS, ids=lambda a: a.name + str(a.bits))
@given(u=st.floats(-0.5, 1.5))
def test_adc_code_of_one_voltage_is_counts(adc, u):
    """The scalar path the mock uses per sample agrees with the array path, clipping too."""
    v = adc.v_min + u * (adc.v_max - adc.v_min)
    assert adc.code(v) == int(adc.counts(v)) and isinstance(adc.code(v), int)


@pytest.mark.parametrize("adc", ADCS, ids=lambda a: a.name + str(a.bits))
def test_adc_transfer_by_hand(adc):
    assert adc.lsb == pytest.approx((adc.v_max - adc.v_min) / 2**adc.bits)
    assert adc.counts(adc.v_min - 1.0) == adc.code_min  # clipped
    assert adc.counts(adc.v_max + 1.0) == adc.code_max
    assert adc.counts(adc.v_min + 0.5 * adc.lsb) == adc.code_min
    assert adc.counts(adc.v_max - 0.5 * adc.lsb) == adc.code_max
    if adc.bits > 1:
        assert adc.counts(adc.v_min + 2.5 * adc.lsb) == adc.code_min + 2
    assert adc.counts(np.zeros((4, 3))).dtype == np.int64


def test_adc_presets_from_datasheets():
    uno = ADC.uno()
    assert (uno.code_min, uno.code_max, uno.lsb) == (0, 1023, 5.0 / 1024)
    ads = ADC.ads1115(4.096)
    assert (ads.code_min, ads.code_max) == (-32768, 32767)
    assert ads.lsb == pytest.approx(125e-6)  # datasheet table: 125 µV at ±4.096 V
    hx = ADC.hx711(128)  # ±0.5 AVDD / 128 = ±19.53 mV at 5 V
    assert hx.v_max == pytest.approx(0.5 * 5.0 / 128)
    assert (hx.code_min, hx.code_max) == (-(2**23), 2**23 - 1)


def chains():
    """Chains of every kind, each with the thread range it is designed for."""
    mid = 2.5
    yield "uno-node-b", paper_chain(), (9.5, 10.5)
    yield "uno-amp", ReadoutChain(PAPER_BRIDGE, ADC.uno(), Amplifier(20.0, v_ref=mid)), (9.5, 10.5)
    yield (
        "ads-diff",
        ReadoutChain(WheatstoneBridge(1000.0, 1000.0, 1000.0), ADC.ads1115(0.256)),
        (900.0, 1100.0),
    )
    yield "hx711", ReadoutChain(WheatstoneBridge(100.0, 100.0, 10.0), ADC.hx711()), (9.9, 10.1)


@pytest.mark.parametrize("name,chain,r_range", list(chains()), ids=lambda x: str(x)[:12])
@settings(max_examples=50)
@given(u=st.floats(0.0, 1.0))
def test_chain_counts_ohms_round_trip(name, chain, r_range, u):
    r_x = r_range[0] + u * (r_range[1] - r_range[0])
    assert not chain.saturated(r_x)
    k = chain.counts(r_x)
    # the reconstructed resistance lies in the same ADC step as the true one
    assert abs(chain.adc_input(chain.ohms(k)) - chain.adc_input(r_x)) <= 0.5 * chain.adc.lsb * (
        1 + 1e-6
    )
    assert chain.counts(chain.ohms(k)) == k
    assert chain.ohms(k) == pytest.approx(chain.bridge.r_x(chain.volts(k)))


@pytest.mark.parametrize("name,chain,r_range", list(chains()), ids=lambda x: str(x)[:12])
def test_chain_resolution_is_one_count(name, chain, r_range):
    r = np.linspace(*r_range, 5)
    res = chain.resolution_ohm(r)
    # one count's worth of resistance moves the ADC input by one LSB (to first order)
    dv = np.abs(chain.adc_input(r + 1e-2 * res) - chain.adc_input(r))
    assert dv == pytest.approx(1e-2 * chain.adc.lsb, rel=1e-3)
    assert chain.resolution_m(r, OHM_PER_M) == pytest.approx(res / OHM_PER_M)


def test_saturated_reading_has_no_resolution():
    chain = ReadoutChain(PAPER_BRIDGE, ADC.uno(), Amplifier(1000.0, v_ref=2.5))
    assert chain.saturated(12.0) and chain.saturated(8.0) and not chain.saturated(10.0)
    assert np.isinf(chain.resolution_ohm(12.0))
    assert chain.counts(12.0) == ADC.uno().code_max


def test_counts_shape_and_noise_at_the_adc_input():
    chain = paper_chain()
    r = np.full((20_000, 3), 10.0)
    k0 = chain.counts(r)
    assert k0.shape == (20_000, 3) and k0.dtype == np.int64
    sigma = 3 * chain.adc.lsb
    k = chain.counts(r, noise_v=sigma, rng=np.random.default_rng(7))
    v = chain.adc.volts(k)
    # dithered mean recovers the analog value; spread is noise plus quantization
    assert v.mean() == pytest.approx(chain.adc_input(10.0), abs=5 * sigma / math.sqrt(v.size))
    assert v.std() == pytest.approx(math.hypot(sigma, chain.adc.lsb / math.sqrt(12)), rel=0.03)
    again = chain.counts(r, noise_v=sigma, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(k, again)


def test_ohms_accepts_averaged_counts():
    chain = paper_chain()
    k = chain.counts(np.array([9.9, 10.1]))
    assert chain.ohms(k.mean()) == pytest.approx(chain.ohms(k).mean(), rel=1e-3)


# --------------------------------------------------------------------------- physics


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies, q=st.floats(1e-3, 1e3))
def test_sensitivity_is_the_derivative(r1, r2, r4, v_in, q):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    r_x = q * r4
    h = 1e-5 * r_x
    numeric = (br.v_out(r_x + h) - br.v_out(r_x - h)) / (2 * h)
    assert br.sensitivity(r_x) == pytest.approx(numeric, rel=1e-5)


@given(r4=resistors, q=st.floats(0.05, 20.0))
def test_sensitivity_peaks_when_r4_matches_the_thread(r4, q):
    br, matched = WheatstoneBridge(1.0, 1.0, r4), WheatstoneBridge(1.0, 1.0, q * r4)
    assert br.sensitivity(r4) >= matched.sensitivity(r4) * (1 - 1e-12)


@given(r1=resistors, r2=resistors, r4=resistors, v_in=supplies, r_x=st.floats(0.0, 1e6))
def test_power_conservation(r1, r2, r4, v_in, r_x):
    br = WheatstoneBridge(r1, r2, r4, v_in)
    p, i = br.powers(r_x), br.currents(r_x)
    assert p.total == pytest.approx(v_in * br.total_current(r_x), rel=1e-9)
    assert br.total_power(r_x) == pytest.approx(p.total, rel=1e-9)
    # Kirchhoff: series arms carry one current; voltages across each divider sum to V_in
    assert i.r1 == i.r2 and i.rx == i.r4
    assert i.rx * r_x + i.r4 * r4 == pytest.approx(v_in, rel=1e-9)


# --------------------------------------------------------------------------- student facts


def test_paper_bridge_burns_over_half_a_watt_in_each_thread():
    br = PAPER_BRIDGE
    r_x = 10.0
    i = br.v_in / (r_x + br.r4)  # the thread arm is a divider across V_in
    assert br.powers(r_x).rx == pytest.approx(i**2 * r_x)
    assert br.powers(r_x).rx > 0.5
    assert br.total_power(r_x) == pytest.approx(br.v_in**2 / (br.r1 + br.r2) + br.v_in * i)
    assert 3 * br.total_current(r_x) > 0.5  # three bridges exceed USB's 500 mA


@pytest.mark.parametrize("span", [1.0, 2.0])
def test_uno_sees_only_tens_of_counts(span):
    chain, br = paper_chain(), PAPER_BRIDGE
    r_lo, r_hi = 10.0 - span / 2, 10.0 + span / 2
    dv = br.v_in * (br.r4 / (r_lo + br.r4) - br.r4 / (r_hi + br.r4))
    expected = dv / (chain.adc.v_ref / 2**chain.adc.bits)
    n = chain.counts_over(r_lo, r_hi)
    assert abs(n - expected) <= 1
    assert 10 <= n < 100


def test_paper_resolution_is_millimetres_of_tendon():
    chain, br = paper_chain(), PAPER_BRIDGE
    lsb = 5.0 / 1024
    res_ohm = lsb * (10.5 + br.r4) ** 2 / (br.v_in * br.r4)
    assert chain.resolution_ohm(10.5) == pytest.approx(res_ohm)
    assert 1e-3 < chain.resolution_m(10.5, OHM_PER_M) < 1e-2  # mm, not µm


@pytest.mark.parametrize("gain", [5.0, 10.0, 30.0])
def test_amplifier_multiplies_the_counts(gain):
    plain = paper_chain()
    amp = ReadoutChain(PAPER_BRIDGE, ADC.uno(), Amplifier(gain, v_ref=2.5))
    dv = PAPER_BRIDGE.v_out(10.5) - PAPER_BRIDGE.v_out(9.5)
    assert abs(amp.counts_over(9.5, 10.5) - gain * dv / amp.adc.lsb) <= 1
    assert amp.counts_over(9.5, 10.5) >= (gain - 1) * plain.counts_over(9.5, 10.5)
    assert amp.resolution_ohm(10.0) == pytest.approx(plain.resolution_ohm(10.0) / gain)


def test_single_ended_reading_ignores_r1_r2():
    a = ReadoutChain(WheatstoneBridge(10.0, 10.0, 10.0))
    b = ReadoutChain(WheatstoneBridge(1e5, 3.3e4, 10.0))
    r = np.linspace(9.5, 10.5, 11)
    np.testing.assert_array_equal(a.counts(r), b.counts(r))
    np.testing.assert_allclose(a.ohms(a.counts(r)), b.ohms(b.counts(r)), rtol=1e-12)


def test_docstring_explains_r3_r4():
    doc = bridge.__doc__
    assert "R3" in doc and "R_4" in doc and "eq. (1)" in doc
    assert "assumption" in bridge.paper_chain.__doc__


# --------------------------------------------------------------------------- E series


def test_e96_and_e48_are_the_rounded_geometric_series():
    for name, n in (("E96", 96), ("E48", 48)):
        expected = tuple(round(100 * 10 ** (i / n)) for i in range(n))
        assert bridge.E_SERIES[name] == expected


def test_e24_is_the_iec_table():
    geometric = [round(10 * 10 ** (i / 24)) for i in range(24)]  # two significant figures
    table = [v // 10 for v in bridge.E_SERIES["E24"]]
    # IEC 60063 keeps eight historical values that differ from the rounded series by 1
    differ = {a: b for a, b in zip(geometric, table, strict=True) if a != b}
    assert differ == {26: 27, 29: 30, 32: 33, 35: 36, 38: 39, 42: 43, 46: 47, 83: 82}
    assert bridge.E_SERIES["E12"] == bridge.E_SERIES["E24"][::2]
    assert bridge.E_SERIES["E6"] == (100, 150, 220, 330, 470, 680)


def test_series_values_span_decades():
    v = series_values("E12", 10.0, 1000.0)
    assert len(v) == 2 * 12 + 1 and v[0] == 10.0 and v[-1] == 1000.0
    assert 4700.0 in series_values("e24", 1.0, 1e4)  # exact floats, any case
    assert 0.47 in series_values("E6", 0.1, 1.0)
    assert np.all(np.diff(series_values("E96", 1.0, 1e6)) > 0)


# --------------------------------------------------------------------------- design search


def test_design_search_respects_budget_and_range():
    budget, r_range = 0.05, (9.5, 10.5)
    designs = design_search(r_range, OHM_PER_M, power_budget_w=budget, series="E24")
    assert designs
    res = [d.resolution_m for d in designs]
    assert res == sorted(res)
    for d in designs:
        chain = d.chain()
        assert d.bridge.total_power(r_range[0]) <= budget
        assert d.power == pytest.approx(d.bridge.total_power(r_range[0]))
        assert d.thread_power <= d.power
        assert not np.any(chain.saturated(np.linspace(*r_range, 21)))
        assert d.resolution_m == pytest.approx(chain.resolution_m(r_range[1], OHM_PER_M))
        assert d.counts == chain.counts_over(*r_range)
        assert {d.r1, d.r2, d.r4} <= set(series_values("E24", 1.0, 1e5))


def test_design_search_beats_the_paper_chain_at_a_fraction_of_the_power():
    paper = paper_chain()
    budget = PAPER_BRIDGE.total_power(9.5) / 20
    best = design_search(power_budget_w=budget)[0]
    assert best.resolution_m < paper.resolution_m(10.5, 20.7) / 10
    assert best.counts > 10 * paper.counts_over(9.5, 10.5)
    assert best.gain is not None  # the amplifier is what makes it possible


def test_design_search_without_amplifier_needs_power():
    low, high = (design_search(power_budget_w=p, gains=(None,))[0] for p in (0.05, 2.0))
    assert low.resolution_m > high.resolution_m
    assert high.r4 == pytest.approx(10.0, rel=0.15)  # R4 ≈ R_x: the paper's ~10 Ω arms


def test_design_search_is_optimal_by_brute_force():
    r_range, budget, gains, r_bounds = (9.5, 10.5), 0.6, (None, 10.0, 100.0), (10.0, 100.0)
    adc = ADC.uno()
    values = series_values("E12", *r_bounds)
    best = None
    for r1 in values:
        for r2 in values:
            for r4 in values:
                br = WheatstoneBridge(r1, r2, r4)
                if br.total_power(r_range[0]) > budget:
                    continue
                nodes = [5.0 * r2 / (r1 + r2)] + [5.0 * r4 / (rx + r4) for rx in r_range]
                for g in gains:
                    amp = None if g is None else Amplifier(g, v_ref=2.5)
                    chain = ReadoutChain(br, adc, amp)
                    v = chain.adc_input(np.array(r_range))
                    if v.min() < adc.lsb or v.max() > adc.v_max - adc.lsb:
                        continue
                    if g is not None and not all(-0.15 <= x <= 5.0 - 1.5 for x in nodes):
                        continue  # outside an AD623's common-mode range on 5 V
                    res = chain.resolution_ohm(np.array(r_range)).max()
                    key = (res, br.total_power(r_range[0]))
                    best = key if best is None or key < best else best
    found = design_search(r_range, 20.7, budget, "E12", gains, adc, v_in=5.0, r_bounds=r_bounds)
    assert (found[0].resolution_ohm, found[0].power) == pytest.approx(best, rel=1e-9)


def test_an_amplified_bridge_on_5_v_is_outside_the_amplifiers_common_mode_range():
    """A bridge on the 5 V rail puts both nodes near 5 V: an AD623 on 5 V accepts inputs
    up to 3.5 V only, so every amplified design is refused; on 3.3 V they fit."""
    assert design_search(v_in=5.0, gains=(100, 1000)) == []
    assert design_search(v_in=5.0, gains=(100, 1000), amp_cm_range=(-0.3, 5.3))  # a wider part
    on_3v3 = design_search(v_in=3.3, gains=(100, 1000))
    assert on_3v3 and all(max(d.bridge.v_a, d.bridge.v_b(9.5)) <= 3.5 for d in on_3v3)


def test_the_recommended_design_keeps_its_headroom_at_the_worst_usb_supply():
    d = recommended_design((9.5, 10.5))
    window = (0.0, 4.75)  # the amplifier's output at a 4.75 V USB supply
    v = d.chain().adc_input(np.array([9.5, 10.5]))
    margin = 0.1 * (window[1] - window[0])
    assert window[0] + margin - 1e-9 <= v.min() and v.max() <= window[1] - margin + 1e-9
    assert d.gain is not None and d.counts > 500


@pytest.mark.parametrize("adc", [ADC.ads1115(0.256), ADC.hx711(128)], ids=["ads1115", "hx711"])
def test_design_search_with_differential_adcs(adc):
    designs = design_search(adc=adc, power_budget_w=0.02)
    assert designs and all(d.gain is None for d in designs)
    d = designs[0]
    assert d.chain().reads == "differential"
    assert not np.any(d.chain().saturated(np.linspace(9.5, 10.5, 11)))
    assert d.resolution_m < paper_chain().resolution_m(10.5, 20.7)


def test_design_search_impossible_budget_gives_nothing():
    assert design_search(power_budget_w=1e-9) == []


# --------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: WheatstoneBridge(0.0, 10.0, 10.0), "r1"),
        (lambda: WheatstoneBridge(10.0, -1.0, 10.0), "r2"),
        (lambda: WheatstoneBridge(10.0, 10.0, 0.0), "r4"),
        (lambda: WheatstoneBridge(10.0, 10.0, float("nan")), "r4"),
        (lambda: WheatstoneBridge(10.0, 10.0, 10.0, v_in=0.0), "v_in"),
        (lambda: WheatstoneBridge(10.0, 10.0, 10.0, v_in=-5.0), "v_in"),
        (lambda: PAPER_BRIDGE.v_out(-1.0), "r_x"),
        (lambda: PAPER_BRIDGE.v_out([10.0, float("nan")]), "r_x must be >= 0 Ω, got nan"),
        (lambda: PAPER_BRIDGE.powers(np.array([10.0, -0.1])), "r_x"),
        (lambda: PAPER_BRIDGE.r_x(2.5), "impossible"),  # V_B = 0: R_x infinite
        (lambda: PAPER_BRIDGE.r_x(-3.0), "impossible"),
        (lambda: ADC(bits=0), "bits"),
        (lambda: ADC(bits=33), "bits"),
        (lambda: ADC(bits=10.5), "bits"),
        (lambda: ADC(v_ref=0.0), "v_ref"),
        (lambda: ADC(gain=-1.0), "gain"),
        (lambda: ADC.ads1115(fsr=3.0), "fsr"),
        (lambda: ADC.hx711(gain=100), "gain"),
        (lambda: ADC.uno().volts(1024), r"\[0, 1023\]"),
        (lambda: ADC.uno().volts(-1), r"\[0, 1023\]"),
        (lambda: Amplifier(0.0), "gain"),
        (lambda: Amplifier(-10.0), "gain"),
        (lambda: Amplifier(10.0, v_min=5.0, v_max=0.0), "rails"),
        (lambda: Amplifier(10.0, v_ref=6.0), "v_ref"),
        (lambda: ReadoutChain(PAPER_BRIDGE, reads="node_a"), "reads"),
        (lambda: ReadoutChain(PAPER_BRIDGE, amplifier=Amplifier(10.0), reads="node_b"), "amp"),
        (lambda: paper_chain().counts(10.0, noise_v=-1e-3), "noise_v"),
        (lambda: paper_chain().resolution_m(10.0, 0.0), "ohm_per_m"),
        (lambda: series_values("E13"), "E13"),
        (lambda: series_values("E24", 100.0, 10.0), "r_min"),
        (lambda: design_search(series="E5"), "E5"),
        (lambda: design_search(power_budget_w=0.0), "power_budget_w"),
        (lambda: design_search(gains=(None, 0.0)), "gain"),
        (lambda: design_search(ohm_per_m=-1.0), "ohm_per_m"),
        (lambda: design_search(r_range=(0.0, 10.0)), "r_range"),
    ],
)
def test_bad_input_raises_clear_value_error(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_design_search_shows_its_progress_over_the_gains(monkeypatch):
    seen = []

    def bar(items, **kw):  # stands in for tqdm.auto.tqdm
        seen.append(kw)
        for item in items:
            seen.append(item)
            yield item

    monkeypatch.setattr(bridge, "tqdm", bar)
    gains = (None, 1, 10)
    quiet = bridge.design_search(gains=gains, progress=False)
    assert seen[1:] == list(gains) and seen[0]["disable"] is True
    seen.clear()
    assert bridge.design_search(gains=gains) == quiet
    assert seen[1:] == list(gains) and seen[0]["disable"] is False
    assert seen[0]["delay"] > 0  # a search of a few milliseconds draws nothing
