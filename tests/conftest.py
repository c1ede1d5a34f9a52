"""Shared test helpers.

Tests that need an outside tool (a browser, the AVR toolchain, simavr, ngspice) call
:func:`require_tool`: locally they skip with the reason; under CI, where
``ORIGAMI_LAB_FULL_TESTS=1``, a missing tool is a failure, never a silent skip.
"""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def jupyter_server_process(folder, app: str, base_url: str, *args: str, env=None,
                           start_timeout: float = 90.0):  # fmt: skip
    """A real Jupyter server (``python -m APP``) on a free loopback port, as root too.

    Yields ``(base, token)``: the server's URL with ``base_url`` and its login token.
    Its log is ``folder / "jupyter.log"``, shown when it does not start.
    """
    import secrets
    import socket
    import subprocess
    import sys
    import time
    import urllib.request

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token = secrets.token_hex(16)
    cmd = [
        sys.executable, "-m", app, "--ServerApp.ip=127.0.0.1", f"--ServerApp.port={port}",
        "--ServerApp.port_retries=0", f"--IdentityProvider.token={token}",
        "--ServerApp.open_browser=False", "--allow-root",  # CI runs as root
        f"--ServerApp.base_url={base_url}", f"--ServerApp.root_dir={folder}", *args,
    ]  # fmt: skip
    full_env = {
        **os.environ,
        "JUPYTER_CONFIG_DIR": str(folder / "config"),
        "JUPYTER_RUNTIME_DIR": str(folder / "runtime"),
        "JUPYTER_NO_CONFIG": "1",
        **(env or {}),
    }
    log_path = folder / "jupyter.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=full_env)
        base = f"http://127.0.0.1:{port}{base_url}"
        try:
            deadline = time.monotonic() + start_timeout
            while True:
                try:
                    with urllib.request.urlopen(f"{base}api/status?token={token}", timeout=2):
                        break
                except OSError:
                    if proc.poll() is not None or time.monotonic() > deadline:
                        log.flush()
                        pytest.fail(f"{app} did not start:\n{log_path.read_text()}")
                    time.sleep(0.25)
            yield base, token
        finally:
            proc.terminate()
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def record_mock_take(path, seconds=1.0, *, url="mock://?seed=4&speed=max", rate_hz=100,
                     duties=None, **record):  # fmt: skip
    """Record ``seconds`` of a fast mock's stream to ``path`` (``duties`` on its motors
    from the start of the take); return (the board's HELLO, the samples read meanwhile)."""
    from origami_lab import rig

    with rig.open_rig(url) as r:
        r.start_stream(rate_hz)
        r.read_for(0.1)
        r.record(path, **record)
        if duties is not None:
            r.set_motors(duties)
        live = r.read_for(seconds)
        r.stop_recording()
        return r.hello, live
