"""Where a streaming LabPanel's CPU goes, thread by thread, per update.

Run: ``python benchmarks/panel_threads.py [SECONDS] [--no-client]``

A ``LabPanel`` on ``mock://?seed=1&speed=1`` (a tendon target set, so the motors move),
with and without its 3D view, streams for SECONDS (default 15). Each thread's own CPU
clock (``pthread_getcpuclockid``) is read before and after, and the lab's step
(:meth:`LiveLab.step`: read → reconstruct → control) is timed inside the updater, so the
panel's own share shows apart from it: **panel = updater − lab step + server thread**
(the viewer's frame, the plot's row, the readouts, and the tornado loop that sends them).
The rig's reader thread's looks per second (:attr:`Rig.reader_looks`) show how often it
woke: behind ``mock://`` in real time the lab's step reads the port itself, and the reader
only wakes for a duty the step would leave undone (``driver.PULLED_LOOK_S``).

By default a reader stands in for the browser (or the proxy in front of it): a websocket
client on the socket the panel's frame opens (the panel's page, plot and 3D view; the
plot's page without a 3D view), in a process of its own, so the server writes every
message as it would to a page; it counts what it receives.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time


def _cpu(thread: threading.Thread) -> float:
    """CPU time [s] a live thread has used so far."""
    return time.clock_gettime(time.pthread_getcpuclockid(thread.ident))


_READER = """
import sys, threading, websocket
counts = {}
def read(url):
    ws = websocket.create_connection(url, timeout=5)
    ws.settimeout(None)
    print("open", flush=True)
    while True:
        data = ws.recv()
        n, b = counts.get(url, (0, 0))
        counts[url] = (n + 1, b + len(data))
for url in sys.argv[1:]:
    threading.Thread(target=read, args=(url,), daemon=True).start()
for line in sys.stdin:  # a line: print the counts so far
    print(" ".join(f"{counts.get(u, (0, 0))[0]},{counts.get(u, (0, 0))[1]}" for u in sys.argv[1:]),
          flush=True)
"""


class _Readers:
    """Websocket readers in a process of their own (as the proxy in front of a browser
    is): their CPU is not the kernel's. :meth:`counts` gives (messages, bytes) per URL."""

    def __init__(self, urls: list[str]) -> None:
        self.urls = urls
        self._proc = subprocess.Popen(
            [sys.executable, "-c", _READER, *urls],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in urls:
            if self._proc.stdout.readline().strip() != "open":
                raise RuntimeError("a websocket reader did not connect")

    def counts(self) -> list[tuple[int, int]]:
        self._proc.stdin.write("\n")
        self._proc.stdin.flush()
        pairs = self._proc.stdout.readline().split()
        return [tuple(int(x) for x in p.split(",")) for p in pairs]

    def close(self) -> None:
        self._proc.kill()
        self._proc.wait()


def measure(viewer, seconds: float, client: bool) -> None:
    from origami_lab.widgets import LabPanel

    panel = LabPanel(url="mock://?seed=1&speed=1", viewer=viewer)
    readers = None
    try:
        panel.connect()
        server = panel._plot_server
        if client:
            # what the panel's one frame opens: the panel's page, or the plot's alone
            urls = [server.plot_socket_url if panel.viewer is None else server.panel_socket_url]
            readers = _Readers(urls)
        lab_cpu = [0.0]
        step = panel.lab.step

        def timed_step():
            t0 = time.thread_time()
            try:
                return step()
            finally:
                lab_cpu[0] += time.thread_time() - t0

        panel.lab.step = timed_step
        panel.start_streaming()
        panel.tendon_sliders[1].value = 135.0
        time.sleep(1.0)
        named = {
            "updater": panel._thread,
            "server": server._thread,
            "rig reader": panel.rig._thread,
        }
        c0 = {k: _cpu(t) for k, t in named.items()}
        p0, n0, lab0 = time.process_time(), panel.n_steps, lab_cpu[0]
        w0, looks0 = time.monotonic(), panel.rig.reader_looks
        m0 = readers.counts() if readers else []
        time.sleep(seconds)
        c1 = {k: _cpu(t) for k, t in named.items()}
        p1, n1, lab1 = time.process_time(), panel.n_steps, lab_cpu[0]
        looks_per_s = (panel.rig.reader_looks - looks0) / (time.monotonic() - w0)
        m1 = readers.counts() if readers else []
        panel.stop_streaming()
    finally:
        if readers:
            readers.close()
        panel.close()
    n = n1 - n0
    ms = {k: 1e3 * (c1[k] - c0[k]) / n for k in named}
    lab = 1e3 * (lab1 - lab0) / n
    own = ms["updater"] - lab + ms["server"]
    label = "with the 3D view" if viewer is None else "without the 3D view"
    print(f"{label}: {n} updates, ms CPU per update")
    print(
        f"  process {1e3 * (p1 - p0) / n:5.2f} | lab step {lab:5.2f} | "
        f"updater − lab step {ms['updater'] - lab:5.2f} | server thread {ms['server']:5.2f} | "
        f"rig reader {ms['rig reader']:5.2f}"
    )
    print(f"  the panel's own share (updater − lab step + server thread): {own:5.2f} ms")
    print(f"  rig reader: {looks_per_s:4.1f} looks per second ({n / seconds:4.1f} updates)")
    for url, a, b in zip(readers.urls if readers else [], m0, m1, strict=True):
        what = "plot" if "/plot/" in url else "panel (plot and 3D view)"
        msgs, size = b[0] - a[0], b[1] - a[1]
        print(f"  {what} socket: {msgs / n:4.2f} messages, {size / n:6.0f} bytes per update")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seconds", nargs="?", type=float, default=15.0, help="duration [s]")
    ap.add_argument("--no-client", action="store_true", help="no websocket reader")
    args = ap.parse_args()
    for viewer in (None, False):
        measure(viewer, args.seconds, not args.no_client)


if __name__ == "__main__":
    main()
