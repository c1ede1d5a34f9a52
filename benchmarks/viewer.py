"""Viewer updates per second of the whole scene (goal >= 60 /s).

Four figures:
  1. Python side: ``ManipulatorViewer.update`` calls per second (the checks, the tip and
     its trail, one config frame packed and handed to the server thread), no browser; the
     bytes of each update's message; and, for comparison, what computing every node's
     transforms in Python costs (``viewer.transforms``, now only when asked).
  2. End to end: a headless Chromium shows the page while Python updates 300 times a
     second for a few seconds; frames *applied* in the page per second (transforms set on
     meshcat's scene tree; newer frames replace ones not yet sent, so this is what the
     page really shows), and frames *rendered* (WebGL draws, software-rendered here).
  3. The same, paced at 60 updates/s: the share of updates the page applied.
  4. The page's own cost of a config frame: ``OrigamiScene`` computing every transform.

Run: python benchmarks/viewer.py [seconds]   (needs chromium and playwright for 2 and 3)
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time

import numpy as np

from origami_lab import kinematics
from origami_lab.viewer import ManipulatorViewer
from origami_lab.viewer.headless import CHROMIUM_ARGS
from origami_lab.viewer.page import pack_config


def circle(k: int) -> kinematics.Config:
    """A bent tube sweeping its direction: every moving node changes every update."""
    return kinematics.Config(0.16 + 0.005 * np.sin(k / 50), 0.05 * k, 0.6)


def python_side(viewer: ManipulatorViewer, n: int = 2000) -> tuple[float, float, float]:
    """(updates/s, bytes per update's message, ms per update to compute the transforms)."""
    sizes = []
    send = viewer.server.send_frame
    viewer.server.send_frame = lambda data: (sizes.append(len(data)), send(data))
    try:
        t0 = time.perf_counter()
        for k in range(n):
            viewer.update(circle(k), ghost=circle(k + 10))
        rate = n / (time.perf_counter() - t0)
    finally:
        viewer.server.send_frame = send
    t0 = time.perf_counter()
    for k in range(n // 4):
        viewer.update(circle(k), ghost=circle(k + 10))
        viewer.transforms  # noqa: B018 - computed when asked
    with_transforms = (time.perf_counter() - t0) / (n // 4)
    return rate, float(np.mean(sizes)), 1e3 * (with_transforms - 1 / rate)


def in_browser(viewer: ManipulatorViewer, seconds: float) -> None:
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        print("  (playwright not installed: no browser figures)")
        return
    chromium = shutil.which("chromium")
    if chromium is None:
        print("  (no chromium on PATH: no browser figures)")
        return
    with sync_playwright() as p, tempfile.TemporaryDirectory() as profile:
        ctx = p.chromium.launch_persistent_context(
            profile,
            executable_path=chromium,
            args=list(CHROMIUM_ARGS),
            viewport={"width": 800, "height": 600},
        )
        page = ctx.new_page()
        page.goto(viewer.url)
        page.wait_for_function("window.origami && origami.frames > 0", timeout=30_000)
        page.evaluate(
            "window.renders = 0; const r = viewer.render.bind(viewer);"
            "viewer.render = () => { window.renders++; r(); };"
        )

        def count():
            return page.evaluate("[origami.frames, window.renders]")

        def settle():
            """Wait until the page has applied every frame still on its way."""
            last = None
            while (now := count()[0]) != last:
                last = now
                time.sleep(0.5)

        def paced(rate: float, land: bool = False) -> tuple[int, int, float, int]:
            """Updates at ``rate`` per second for ``seconds``: (frames applied, renders,
            wall time [s], updates sent); ``land``: count the frames still on their way."""
            settle()
            f0, r0 = count()
            n = int(rate * seconds)
            t0 = time.perf_counter()
            for i in range(n):
                viewer.update(circle(i), ghost=circle(i + 10))
                time.sleep(max(0.0, t0 + (i + 1) / rate - time.perf_counter()))
            dt = time.perf_counter() - t0
            if land:
                settle()
            f1, r1 = count()
            return f1 - f0, r1 - r0, dt, n

        # Faster than the page can take them. (Not in bursts: the server keeps only the
        # newest frame not yet sent, so a burst of updates quicker than its thread turns
        # round reaches the page as one frame, and would measure the server, not the page.)
        applied, renders, dt, n = paced(300)
        print(f"  300 updates/s: page applied {applied / dt:7.1f} frames/s of the whole scene")
        print(f"                 page rendered {renders / dt:6.1f} frames/s (software WebGL)")
        applied_fast = applied / dt
        applied, _, _, n = paced(60, land=True)
        print(f"  paced at 60 updates/s: page applied {applied} of {n} ({applied / n:.0%})")
        verdict = "met" if applied_fast >= 60 else "NOT met"
        print(f"  goal >= 60 updates/s of the whole scene in the page: {verdict}")
        ms = page.evaluate(  # (the page's trail restarts: the benchmark is over)
            """(bytes) => {
                const msg = OrigamiScene.parse(new Uint8Array(bytes).buffer), n = 2000;
                const t0 = performance.now();
                for (let i = 0; i < n; i++) origami.scene.frame(msg);
                return (performance.now() - t0) / n;
            }""",
            list(pack_config(circle(0), "shape", circle(10))),
        )
        print(f"  the page computes a config frame's transforms in {ms:.3f} ms")
        ctx.close()


def main(seconds: float = 3.0) -> None:
    with ManipulatorViewer() as viewer:
        n_nodes = len(viewer.scene.paths)
        rate, size, transforms_ms = python_side(viewer)
        print(
            f"viewer: {n_nodes} moving nodes, one {size:.0f}-byte config frame per update "
            f"(their transforms: {8 + 64 * n_nodes} bytes)"
        )
        print(f"  Python side: {rate:7.0f} updates/s ({1e3 / rate:.3f} ms per update)")
        print(f"  computing the transforms in Python too: {transforms_ms:.3f} ms more per update")
        in_browser(viewer, seconds)


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 3.0)
