"""The live panel as a student runs it, ``start_updates()`` included, in a real kernel.

The notebooks' test mode (``ORIGAMI_LAB_UNDER_TEST``) never starts the background
updater, so these tests run notebook 06 as **Run All** does, up to
``panel.start_updates()``, in a real ipykernel (jupyter_client), then leave the panel
streaming ``mock://?seed=1&speed=1`` for 12 s: 6 s with the kernel idle (the student
watching) and 6 s with a cell sleeping in the kernel's main thread. Every exception in
any of the kernel's threads is kept (``threading.excepthook``), and the panel's step
counter must keep rising.

Three sets of versions:

* the newest, this environment's;
* the ones repo2docker 2026.4.0's own conda lock file pins for this Python (Binder's
  base environment before ``binder/requirements.txt``), from its wheel on PyPI:
  ipykernel 7.0.1 there, whose thread-unsafe ``shell_parent`` lookup (ipython/ipykernel
  #1450) kills the updater;
* those, with the lowest ipykernel that ``binder/requirements.txt`` allows, as Binder
  builds the image now.

The pinned versions go in a throw-away folder under pytest's tmp dir that the kernel puts
before its site-packages (``pip install --target``, from PyPI); what the lock does not
pin (numpy, scipy, …) is this environment's, as ``binder/postBuild``'s ``pip install``
would take the newest.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from conftest import require
from test_hub import bench_module

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parent.parent
REPO2DOCKER = "jupyter-repo2docker==2026.4.0"  # the version Binder's issue was seen with
# What the kernel imports, pinned to the lock's versions (with their dependencies).
KERNEL_SIDE = ("ipykernel", "ipywidgets")


def binder_ipykernel_floor() -> str:
    """The lowest ipykernel ``binder/requirements.txt`` allows (its ``ipykernel>=X`` line)."""
    text = (ROOT / "binder" / "requirements.txt").read_text()
    m = re.search(r"^ipykernel\s*>=\s*([0-9][0-9.]*)", text, flags=re.M)
    assert m, "binder/requirements.txt pins no ipykernel>=…: Binder's lock brings 7.0.1"
    return m.group(1)


def pip_run(*args: str, timeout: float = 300) -> None:
    out = subprocess.run(
        [sys.executable, "-m", "pip", "--disable-pip-version-check", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    require(out.returncode == 0, f"pip {' '.join(args[:3])} … failed:\n{out.stderr[-3000:]}")


@pytest.fixture(scope="module")
def lock_constraints(tmp_path_factory) -> Path:
    """repo2docker's conda lock for this Python, as pip constraints (name==version)."""
    folder = tmp_path_factory.mktemp("repo2docker")
    pip_run("download", "--no-deps", "--no-cache-dir", "-d", str(folder), REPO2DOCKER)
    wheel = next(folder.glob("jupyter_repo2docker-*.whl"))
    py = f"{sys.version_info.major}.{sys.version_info.minor}"
    member = f"repo2docker/buildpacks/conda/environment.py-{py}-linux-64.lock"
    with zipfile.ZipFile(wheel) as z:
        require(member in z.namelist(), f"{REPO2DOCKER} has no lock for Python {py}")
        lock = z.read(member).decode()
    from packaging.version import InvalidVersion, Version

    pins = []
    for line in lock.splitlines():
        if not line.startswith("http"):
            continue
        stem = re.sub(r"\.(conda|tar\.bz2)$", "", line.split("#")[0].rsplit("/", 1)[1])
        name, version, _build = stem.rsplit("-", 2)
        if name in ("python", "pip", "setuptools", "wheel") or not re.match(r"^[a-z0-9]", name):
            continue  # the interpreter and conda's own packages are not pip's
        try:
            Version(version)
        except InvalidVersion:  # conda-only spellings (tzdata 2025b): not a pip version
            continue
        pins.append(f"{name}=={version}")
    assert any(p.startswith("ipykernel==") for p in pins), "the lock names no ipykernel"
    path = folder / "constraints.txt"
    path.write_text("\n".join(pins) + "\n")
    return path


def overlay(folder: Path, constraints: Path, *requirements: str) -> Path:
    """``requirements`` and their dependencies, at the constrained versions, in ``folder``."""
    pip_run(
        "install", "--no-cache-dir", "--quiet", "--target", str(folder),
        "-c", str(constraints), *requirements,
    )  # fmt: skip
    return folder


@pytest.fixture(scope="module")
def lock_overlay(lock_constraints, tmp_path_factory) -> Path:
    return overlay(tmp_path_factory.mktemp("lock"), lock_constraints, *KERNEL_SIDE)


@pytest.fixture(scope="module")
def binder_overlay(lock_constraints, tmp_path_factory) -> Path:
    floor = binder_ipykernel_floor()
    free = tmp_path_factory.mktemp("binder-constraints") / "constraints.txt"
    free.write_text(
        "".join(
            line + "\n"
            for line in lock_constraints.read_text().splitlines()
            if not line.startswith("ipykernel==")
        )
    )
    return overlay(tmp_path_factory.mktemp("binder"), free, f"ipykernel=={floor}", "ipywidgets")


def run_live_panel(cwd: Path, pythonpath: list[Path]) -> dict:
    """Notebook 06 up to ``start_updates()`` in a kernel; 12 s later, what its panel did."""
    from jupyter_client.manager import start_new_kernel

    rig = bench_module()
    env = {k: v for k, v in os.environ.items() if k != "ORIGAMI_LAB_UNDER_TEST"}
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in [*pythonpath, ROOT])
    env.pop("JUPYTERHUB_SERVICE_PREFIX", None)
    km, kc = start_new_kernel(kernel_name="python3", cwd=str(cwd), env=env)

    def run(code: str, timeout: float = 120) -> str:
        out: list[str] = []

        def keep(msg):
            if msg["msg_type"] == "stream" and msg["content"]["name"] == "stdout":
                out.append(msg["content"]["text"])

        reply = kc.execute_interactive(code, timeout=timeout, output_hook=keep)
        assert reply["content"]["status"] == "ok", "\n".join(reply["content"].get("traceback", []))
        return "".join(out)

    def probe() -> dict:
        return json.loads(run(rig.PROBE).strip().splitlines()[-1])

    try:
        run(rig.WATCH_THREADS)
        for cell in rig.notebook_cells():
            run(cell)
        versions = json.loads(
            run(
                "import importlib.metadata as _m, json as _j\n"
                "print(_j.dumps({d: _m.version(d) for d in "
                "('ipykernel', 'ipywidgets', 'comm', 'ipython', 'tornado')}))"
            )
        )
        start = probe()
        time.sleep(6.0)  # the kernel idle: the student watches the panel
        idle = probe()
        run("import time; time.sleep(6.0)", timeout=60)  # a cell busy in the main thread
        end = probe()
        run("panel.close()")
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    return {"versions": versions, "start": start, "idle": idle, "end": end}


def check_streamed(result: dict) -> None:
    start, idle, end = result["start"], result["idle"], result["end"]
    errors = end["thread_errors"]
    assert not errors, f"{result['versions']}: the panel's thread raised:\n{errors[0]}"
    assert end["updating"], f"{result['versions']}: the updater stopped: {end['message']}"
    assert "update loop stopped" not in end["message"], end["message"]
    assert idle["n_steps"] >= start["n_steps"] + 5, (start, idle)  # kernel idle
    assert end["n_steps"] >= idle["n_steps"] + 5, (idle, end)  # a cell sleeping


def test_the_live_panel_streams_on_the_newest_versions(tmp_path):
    check_streamed(run_live_panel(tmp_path, []))


def test_the_live_panel_streams_on_repo2dockers_locked_versions(tmp_path, lock_overlay):
    result = run_live_panel(tmp_path, [lock_overlay])
    assert result["versions"]["ipykernel"] == "7.0.1", result["versions"]
    check_streamed(result)


def test_the_live_panel_streams_on_binders_image_with_our_pin(tmp_path, binder_overlay):
    result = run_live_panel(tmp_path, [binder_overlay])
    from packaging.version import Version

    assert Version(result["versions"]["ipykernel"]) == Version(binder_ipykernel_floor())
    check_streamed(result)
