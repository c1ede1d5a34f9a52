"""One parser for the simulated rigs' URLs: ``mock://?…``, ``sim://?…``, ``replay://PATH?…``.

Every option means the same wherever it is accepted:

``seed=INT``
    Seeds the plant (and the mock's faults and board id); a whole number ≥ 0, default 0.
``speed=1 | N | max``
    Board time at 1× (default) or N× the wall clock; ``max``: as fast as the host reads
    (parsed as None). ``mock://`` and ``replay://`` then move only as the host reads;
    ``sim://`` runs its chip as fast as the machine allows.
``noise=V``
    ADC input noise [V rms], replacing the plant's default.
``chain=paper | amplified``
    The readout circuit behind the threads (:data:`origami_lab.rig.wire.CHAINS`); the
    board declares it in HELLO and the host decodes with it.
``tendons=N``
    Number of tendons (channels), N ≥ 3, evenly spaced from +y
    (:func:`origami_lab.geometry.even_tendon_angles`); default 3, the paper's.
``modules=N``
    (``mock://``) A stack of N = 1 … 3 modules of ``tendons`` each
    (:meth:`origami_lab.geometry.StackGeometry.uniform`): N·tendons channels, module by
    module, at most :data:`~origami_lab.rig.wire.MAX_CHANNELS`; default 1. A stack reads
    on the paper's chain only (the amplified design is made for one module's threads).
``fault=KIND:ARGS,…``
    Wiring faults between the plant and the board (:mod:`origami_lab.rig.faults`):
    ``open:2``, ``short:1-2``, ``r4:1:470``, ``reversed:1``, ``swapped:1-2``,
    ``stuck:2`` (``stuck:2:open``), ``dead-supply``; ``old-firmware`` on ``mock://``.

Each backend adds its own (see its module docstring) and lists which it takes.
"""

from __future__ import annotations

import math
import urllib.parse
from collections.abc import Callable
from typing import Any, NamedTuple

from serial.serialutil import SerialException

from origami_lab.rig import faults, wire


class Option(NamedTuple):
    """One URL option: its default, a parser from the text, and what it must be."""

    default: Any
    parse: Callable[[str], Any]
    expected: str


def _whole(lo: int, hi: float = math.inf) -> Callable[[str], int]:
    def parse(v: str) -> int:
        x = int(v)
        if not lo <= x <= hi:
            raise ValueError
        return x

    return parse


def _number(lo: float, *, above: bool = False, inf: bool = False) -> Callable[[str], float]:
    def parse(v: str) -> float:
        x = float(v)
        if not (x > lo if above else x >= lo) or (not inf and not math.isfinite(x)):
            raise ValueError
        return x

    return parse


def _speed(v: str) -> float | None:
    return None if v == "max" else _number(0.0, above=True)(v)


def choice(*names: str) -> Callable[[str], str]:
    def parse(v: str) -> str:
        if v not in names:
            raise ValueError
        return v

    return parse


def _probability(v: str) -> float:
    x = _number(0.0)(v)
    if x > 1:
        raise ValueError
    return x


SEED = Option(0, _whole(0), "must be a whole number >= 0")
SPEED = Option(1.0, _speed, "must be > 0 and finite, or 'max'")
NOISE = Option(None, _number(0.0), "must be a noise level >= 0 [V rms]")
CHAIN = Option("paper", choice("paper", "amplified"), "must be one of ('paper', 'amplified')")
TENDONS = Option(wire.N_CHANNELS, _whole(3),
                 f"must be a whole number of tendons in [3, {wire.MAX_CHANNELS}]")  # fmt: skip
MODULES = Option(1, _whole(1, 3), "must be a whole number of modules in [1, 3]")
PROBABILITY = Option(0.0, _probability, "is a probability in [0, 1]")
TIME = Option(None, _number(0.0), "must be a time >= 0 [s]")
LOAD = Option(0.0, _number(0.0), "must be a payload mass >= 0 [kg]")
OBSTACLE = Option(None, str, "is AXIS:OFFSET, e.g. x:0.02 (AXIS: x, y, z, -x, -y, -z; OFFSET [m])")
"""``load=KG`` and ``obstacle=AXIS:OFFSET``: a payload on the tip and a plane the tip
cannot pass (:meth:`origami_lab.rig.plant.Plant.set_payload`,
:class:`origami_lab.rig.plant.Obstacle`), for the simulated rigs that have a plant."""
FAULT = Option((), faults.parse_faults, faults.EXPECTED)
COMMON = {"seed": SEED, "speed": SPEED, "noise": NOISE, "chain": CHAIN, "tendons": TENDONS}
"""The options that mean the same on every simulated rig (module docstring)."""


class URLOptionError(SerialException):
    """A simulated rig's URL asks for an option or a value it does not take: a mistake in
    the URL, not in the cable or the board."""


def parse_url(url: str, scheme: str, options: dict[str, Option], *,
              path: bool = False) -> tuple[str, dict[str, Any]]:  # fmt: skip
    """``scheme://[PATH]?key=value&…`` → (PATH unquoted, {key: value}) with every default.

    Raises :class:`URLOptionError` (a :class:`serial.SerialException`) naming the URL
    and the option for an unknown option, a value that is not what it must be, or a PATH
    where none belongs (or none where one does, with ``path``).
    """
    prefix = f"{scheme}://"
    if not url.lower().startswith(prefix):
        raise URLOptionError(f"expected a {prefix}{'PATH' if path else ''}?... URL, got {url!r}")
    where, _, query = url[len(prefix) :].partition("?")
    if path and not where:
        raise URLOptionError(f"{url}: no recording path after {prefix}")
    if not path and where:
        raise URLOptionError(f"{url}: options go after '?', as in {prefix}?seed=1&speed=max")
    out = {key: opt.default for key, opt in options.items()}
    for key, values in urllib.parse.parse_qs(query, keep_blank_values=True).items():
        if key not in options:
            raise URLOptionError(f"{url}: unknown option {key!r}, expected one of {tuple(options)}")
        v = values[-1]
        try:
            out[key] = options[key].parse(v)
        except (ValueError, OverflowError):
            raise URLOptionError(f"{url}: {key} {options[key].expected}, got {v}") from None
    if "tendons" in out and out["tendons"] > wire.MAX_CHANNELS:
        raise URLOptionError(f"{url}: tendons {TENDONS.expected}, got {out['tendons']}")
    if "modules" in out:
        _check_stack(url, out)
    return urllib.parse.unquote(where), out


def _check_stack(url: str, out: dict[str, Any]) -> None:
    """A stack's options together: its channels fit a board, its readout reads it."""
    n, tendons = out["modules"], out.get("tendons", wire.N_CHANNELS)
    if n * tendons > wire.MAX_CHANNELS:
        raise URLOptionError(
            f"{url}: {n} modules of {tendons} tendons need {n * tendons} channels, more than "
            f"the {wire.MAX_CHANNELS} a board may declare"
        )
    if n > 1 and out.get("chain") == "amplified":
        raise URLOptionError(
            f"{url}: chain=amplified is designed for one module's threads (about 9.4–10.7 Ω); "
            "a stack's upper tendons read more (origami_lab.rig.plant.default_tendons): "
            "use chain=paper"
        )
