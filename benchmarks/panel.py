"""What one student's LabPanel costs a hub: CPU (streaming and idle), updates/s and memory.

Run: ``python benchmarks/panel.py [SECONDS] [--kernel-only | --process-only]``

Two measurements, each over SECONDS (default 10) of ``mock://?seed=1&speed=1``:

* **in this process**: a ``LabPanel`` with and without its 3D view, no kernel around it;
  process CPU / wall time while it streams (a tendon target set, so the motors move), then
  while it is idle (connected, stream stopped), and ticks per second;
* **in a real kernel running notebook 06** (``jupyter_client``, the notebook's code cells up
  to ``panel.start_updates()``, as a student's Run All leaves it): the kernel process's CPU
  while streaming and while idle (after ``panel.stop_streaming()``), updates/s, and its
  resident memory (RSS) while streaming. The widgets' messages go out on the kernel's
  iopub socket as they would to a browser (no browser draws them here).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "notebooks" / "06_live_rig.ipynb"


def _cpu_rate(seconds: float, cpu, ticks) -> tuple[float, float]:
    """(% of one core, ticks/s) over ``seconds`` of wall time, from two counters."""
    c0, w0, n0 = cpu(), time.monotonic(), ticks()
    time.sleep(seconds)
    c1, w1, n1 = cpu(), time.monotonic(), ticks()
    return 100 * (c1 - c0) / (w1 - w0), (n1 - n0) / (w1 - w0)


def _per_update(busy: float, rate: float) -> str:
    """CPU time per update [ms] from % of one core and updates/s: what a loaded machine
    changes least (it slows the updates, not the work each one does)."""
    return f"{10 * busy / rate:4.2f} ms CPU per update" if rate > 0 else "no updates"


def in_process(seconds: float) -> None:
    from origami_lab.widgets import LabPanel

    print(f"LabPanel in this process, mock://?speed=1, {seconds:g} s each (process CPU / wall)")
    for viewer in (None, False):
        panel = LabPanel(url="mock://?seed=1&speed=1", viewer=viewer)
        try:
            panel.connect()
            panel.start_streaming()
            panel.tendon_sliders[1].value = 135.0
            time.sleep(1.0)
            ticks = (lambda p: lambda: p.n_steps)(panel)
            busy, rate = _cpu_rate(seconds, time.process_time, ticks)
            panel.stop_streaming()
            time.sleep(0.5)
            idle, _ = _cpu_rate(seconds, time.process_time, ticks)
        finally:
            panel.close()
        label = "with the 3D view" if viewer is None else "without the 3D view"
        print(
            f"  {label:20} streaming {busy:5.1f} % of one core, {rate:5.1f} updates/s "
            f"({_per_update(busy, rate)}); idle {idle:4.2f} %"
        )


def _notebook_code() -> list[str]:
    """Notebook 06's code cells up to the one that starts the updater."""
    cells = json.loads(NOTEBOOK.read_text("utf-8"))["cells"]
    code = []
    for cell in cells:
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        code.append(source)
        if "start_updates()" in source:
            return code
    raise RuntimeError(f"{NOTEBOOK} has no cell calling panel.start_updates()")


def in_kernel(seconds: float) -> None:
    import psutil
    from jupyter_client.manager import start_new_kernel

    env = dict(os.environ)
    env.pop("ORIGAMI_LAB_UNDER_TEST", None)  # as a student runs it: real time, the updater on
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    km, kc = start_new_kernel(kernel_name="python3", env=env, cwd=str(ROOT / "notebooks"))

    def run(code: str) -> str:
        out = []

        def hook(msg):
            if msg["msg_type"] == "stream":
                out.append(msg["content"]["text"])
            elif msg["msg_type"] == "error":
                raise RuntimeError("\n".join(msg["content"]["traceback"]))

        reply = kc.execute_interactive(code, timeout=120, output_hook=hook)
        if reply["content"]["status"] != "ok":
            raise RuntimeError(f"{code!r} failed: {reply['content'].get('evalue')}")
        return "".join(out)

    try:
        proc = psutil.Process(int(run("import os; print(os.getpid())")))
        base_mb = proc.memory_info().rss / 2**20
        for code in _notebook_code():
            run(code)
        run("panel.tendon_sliders[1].value = 135.0")
        time.sleep(2.0)

        def cpu():
            t = proc.cpu_times()
            return t.user + t.system

        def ticks():
            return int(run("print(panel.n_steps)"))

        busy, rate = _cpu_rate(seconds, cpu, ticks)
        rss = proc.memory_info().rss / 2**20
        mods = run("import sys; print(' '.join(sorted({m.split('.')[0] for m in sys.modules})))")
        run("panel.stop_streaming()")
        time.sleep(0.5)
        idle, _ = _cpu_rate(seconds, cpu, lambda: 0)
        run("panel.close()")
    finally:
        kc.stop_channels()
        km.shutdown_kernel(now=True)
    heavy = [m for m in ("matplotlib", "scipy", "ezdxf", "pandas", "PIL") if m in mods.split()]
    print(f"A kernel running notebook 06 (mock://?speed=1, the updater on), {seconds:g} s each")
    print(
        f"  streaming {busy:5.1f} % of one core, {rate:5.1f} updates/s "
        f"({_per_update(busy, rate)}); idle {idle:4.2f} %; "
        f"RSS {rss:.0f} MB streaming (a bare kernel: {base_mb:.0f} MB)"
    )
    print(f"  heavy packages imported: {', '.join(heavy) or 'none'}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seconds", nargs="?", type=float, default=10.0, help="duration [s]")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--kernel-only", action="store_true")
    which.add_argument("--process-only", action="store_true")
    args = ap.parse_args()
    if not args.kernel_only:
        in_process(args.seconds)
    if not args.process_only:
        in_kernel(args.seconds)


if __name__ == "__main__":
    main()
