"""Shared test helpers.

Tests that need an outside tool (a browser, the AVR toolchain, simavr, ngspice) call
:func:`require_tool`: locally they skip with the reason; under CI, where
``ORIGAMI_LAB_FULL_TESTS=1``, a missing tool is a failure, never a silent skip.
"""

from __future__ import annotations

import os
import shutil

import pytest
from hypothesis import settings

# No hypothesis deadlines: these machines are shared and noisy, and speed is measured
# in benchmarks/, never asserted in tests.
settings.register_profile("origami_lab", deadline=None, print_blob=True)
settings.load_profile("origami_lab")

FULL_TESTS = os.environ.get("ORIGAMI_LAB_FULL_TESTS") == "1"


def require(condition: bool, reason: str) -> None:
    """Skip (locally) or fail (under ORIGAMI_LAB_FULL_TESTS=1) unless ``condition``."""
    if condition:
        return
    if FULL_TESTS:
        pytest.fail(f"ORIGAMI_LAB_FULL_TESTS=1 but {reason}")
    pytest.skip(reason)


def require_tool(*names: str) -> dict[str, str]:
    """Return {name: path} for each executable, or skip/fail naming the missing ones."""
    found = {n: shutil.which(n) for n in names}
    missing = [n for n, p in found.items() if p is None]
    require(not missing, f"needs {', '.join(missing)} on PATH (installed by .ci/run)")
    return found  # type: ignore[return-value]


def traced_peak(call):
    """``(call(), peak)``: its result and the most memory Python allocated during it [bytes]."""
    import tracemalloc

    tracemalloc.start()
    try:
        result = call()
        return result, tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
