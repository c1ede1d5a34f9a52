"""The readout chain a board declares: HELLO → the host's counts → ohms.

A board's HELLO says its ADC (``adc_bits``, ``adc_ref_mv``) and which circuit sits
between the threads and the ADC (``chain``, a :data:`~origami_lab.rig.wire.CHAINS` id).
:func:`chain_for_hello` builds the host's :class:`~origami_lab.bridge.ReadoutChain` from
it, and :func:`check_chain` refuses a chain given by hand that does not match what the
board says, so that counts are never turned into ohms with the wrong circuit.
"""

from __future__ import annotations

import dataclasses
import functools

from origami_lab import bridge
from origami_lab.rig import wire


@functools.lru_cache(maxsize=1)
def _amplified() -> bridge.ReadoutChain:
    from origami_lab.rig.plant import amplified_sensor

    return amplified_sensor().chain


def declared_chain(hello: dict) -> str:
    """The circuit name a HELLO declares: ``paper``, ``amplified`` or ``unknown``."""
    return wire.CHAIN_NAMES.get(hello.get("chain", 0), "unknown")


def chain_for_hello(hello: dict) -> bridge.ReadoutChain | None:
    """The host's chain for the circuit and ADC a HELLO declares, or None if it says none.

    ``paper``: :func:`origami_lab.bridge.paper_chain`; ``amplified``: the kit's
    recommended circuit for the default threads (hardware/bridge.md,
    :func:`origami_lab.rig.plant.amplified_sensor`). The ADC's bits and reference are
    the HELLO's.
    """
    name = declared_chain(hello)
    if name == "unknown":
        return None
    chain = bridge.paper_chain() if name == "paper" else _amplified()
    adc = dataclasses.replace(
        chain.adc, bits=int(hello["adc_bits"]), v_ref=hello.get("adc_ref_mv", 5000) / 1000
    )
    return chain if adc == chain.adc else dataclasses.replace(chain, adc=adc)


def check_chain(chain: bridge.ReadoutChain, hello: dict) -> str | None:
    """Why ``chain`` cannot decode this board's counts, or None if it can."""
    bits, ref = int(hello["adc_bits"]), hello.get("adc_ref_mv", 5000) / 1000
    if chain.adc.bits != bits or abs(chain.adc.v_ref - ref) > 1e-9:
        return (
            f"the board's ADC is {bits} bits on {ref:g} V, the chain given has "
            f"{chain.adc.bits} bits on {chain.adc.v_ref:g} V"
        )
    declared = chain_for_hello(hello)
    if declared is not None and declared != chain:
        return (
            f"the board declares the {declared_chain(hello)!r} readout circuit and the "
            "chain given is another: leave chain= out to use the board's"
        )
    return None
