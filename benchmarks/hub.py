"""What a class of streaming students costs a JupyterHub: CPU, memory and updates/s per user.

A real JupyterHub on 127.0.0.1 (``jupyterhub`` from PyPI, ``configurable-http-proxy`` from
npm, ``SimpleLocalProcessSpawner``: every user's server runs as this unix user, with
``--allow-root`` when that is root; ``DummyAuthenticator``). Each of N students

1. logs in through the hub's login form and starts a server, as a browser does;
2. starts a kernel through the hub's proxy (the Jupyter REST API and its websocket) and
   runs notebook 06 as **Run All** does, up to ``panel.start_updates()``: the panel then
   streams ``mock://?seed=1&speed=1`` from its background updater;
3. loads every page the panel's frames show, through jupyter-server-proxy
   (``/user/<name>/proxy/<port>/…``: the pages are read off the panel's widgets in the
   kernel, as the browser gets them), and opens each page's websocket, as its IFrame does.

Every websocket stays connected and is read for the whole run, as a browser tab reads
them, so the server pays for forwarding the widgets' and the pages' messages.

Reported per student: CPU of the kernel plus its single-user server [% of one core],
their resident memory [MB], the panel's updates per second (its ``n_steps`` counter, read
in the kernel), and per page socket the messages, bytes, plot rows and scene frames per
second the browser side received. The hub and the proxy are reported separately.

Run: python benchmarks/hub.py [--users 1 5 10] [--seconds 60] [--every S]

``--users 1 --seconds 3600 --every 60`` gives a streaming student's memory over an hour.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import socket
import struct
import subprocess
import sys
import tempfile
import textwrap
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urljoin

import psutil
import requests
import websocket

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "notebooks" / "06_live_rig.ipynb"
RIG_URL = "mock://?seed=1&speed=1"
NAVIGATE = {"Sec-Fetch-Mode": "navigate", "Sec-Fetch-Site": "same-origin"}  # a page load

# Run in the kernel before the notebook: an exception in any thread (the panel's updater)
# is kept, not only printed to the kernel's stderr where nobody looks.
WATCH_THREADS = """
import threading as _th, traceback as _tb
_thread_errors = []
def _keep(args, _old=_th.excepthook):
    _thread_errors.append("".join(_tb.format_exception(args.exc_type, args.exc_value,
                                                      args.exc_traceback)))
    _old(args)
_th.excepthook = _keep
"""

# The panel's state, read in the kernel; one JSON line. "frames": what the panel's frames
# load, read off its widgets as the browser gets them (frame_html's parameters: the port,
# the page's path, the URL the kernel knows).
PROBE = """
import html as _html, json as _json, os as _os, re as _re, time as _time
def _frames(widget):
    found, value = [], getattr(widget, "value", None)
    if isinstance(value, str) and "<iframe" in value:
        for doc in _re.findall(r'srcdoc="([^"]*)"', value):
            params = _re.search(r"const P = (.*?);\\n", _html.unescape(doc))
            if params:
                found.append(_json.loads(params.group(1)))
    for child in getattr(widget, "children", ()):
        found += _frames(child)
    return found
print(_json.dumps({"n_steps": panel.n_steps, "t": _time.monotonic(), "pid": _os.getpid(),
                   "ppid": _os.getppid(), "updating": panel.updating, "message": panel.message,
                   "frames": _frames(panel.widget), "thread_errors": _thread_errors}))
"""


def free_port() -> int:
    """A free TCP port on 127.0.0.1 (racy, as every such helper; good enough here)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def notebook_cells(url: str = RIG_URL) -> list[str]:
    """Notebook 06's code cells as Run All executes them, up to ``panel.start_updates()``.

    ``RIG_URL`` is set to ``url``; no cell is skipped, so the student's path is the one run.
    """
    nb = json.loads(NOTEBOOK.read_text(encoding="utf-8"))
    cells = []
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        src = "".join(cell["source"])
        src = re.sub(r'^RIG_URL = "[^"]*"', f'RIG_URL = "{url}"', src, flags=re.M)
        cells.append(src)
        if "panel.start_updates()" in src:
            return cells
    raise RuntimeError(f"{NOTEBOOK} has no cell that calls panel.start_updates()")


class KernelError(RuntimeError):
    """A cell raised in the kernel, or the kernel did not answer."""


class KernelSocket:
    """A kernel's channels websocket through the hub, read all the time as a browser does.

    ``execute(code)`` runs a cell and returns its stdout; every other message (the widgets'
    comm traffic) is read and counted, never left to pile up in the server.
    """

    def __init__(self, ws_url: str, headers: dict[str, str]) -> None:
        self.ws = websocket.create_connection(ws_url, header=headers, timeout=30)
        self.session = uuid.uuid4().hex
        self.n_messages = 0
        self.n_bytes = 0
        self._pending: dict[str, dict] = {}
        self._cond = threading.Condition()
        self._closed = False
        self._reader = threading.Thread(target=self._read, name="kernel socket", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._closed:
            try:
                raw = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            except (websocket.WebSocketException, OSError):
                break
            if not raw:  # the server closed the socket
                break
            self.n_messages += 1
            self.n_bytes += len(raw)
            if isinstance(raw, bytes):  # binary frames: widget buffers (the plot's PNG)
                continue
            msg = json.loads(raw)
            parent = msg.get("parent_header", {}).get("msg_id")
            with self._cond:
                state = self._pending.get(parent)
                if state is None:
                    continue
                kind = msg["msg_type"]
                if kind == "stream" and msg["content"]["name"] == "stdout":
                    state["stdout"].append(msg["content"]["text"])
                elif kind == "error":
                    state["error"] = "\n".join(msg["content"]["traceback"])
                elif kind == "execute_reply":
                    state["reply"] = msg["content"]
                elif kind == "status" and msg["content"]["execution_state"] == "idle":
                    state["idle"] = True
                self._cond.notify_all()
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def execute(self, code: str, timeout: float = 120.0) -> str:
        """Run ``code``; its stdout, or :class:`KernelError` with the traceback."""
        msg_id = uuid.uuid4().hex
        state = {"stdout": [], "error": None, "reply": None, "idle": False}
        with self._cond:
            self._pending[msg_id] = state
        self.ws.send(
            json.dumps(
                {
                    "header": {
                        "msg_id": msg_id,
                        "msg_type": "execute_request",
                        "session": self.session,
                        "username": "student",
                        "version": "5.3",
                        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                    },
                    "parent_header": {},
                    "metadata": {},
                    "channel": "shell",
                    "buffers": [],
                    "content": {
                        "code": code,
                        "silent": False,
                        "store_history": True,
                        "user_expressions": {},
                        "allow_stdin": False,
                        "stop_on_error": True,
                    },
                }
            )
        )
        deadline = time.monotonic() + timeout
        with self._cond:
            while not (state["reply"] is not None and state["idle"]):
                left = deadline - time.monotonic()
                if self._closed or left <= 0:
                    why = "closed its websocket" if self._closed else f"no reply in {timeout:g} s"
                    raise KernelError(f"the kernel {why}, running:\n{code[:300]}")
                self._cond.wait(left)
            del self._pending[msg_id]
        if state["reply"]["status"] != "ok":
            raise KernelError(f"{state['error'] or state['reply']}\nin the cell:\n{code[:300]}")
        return "".join(state["stdout"])

    def close(self) -> None:
        self._closed = True
        try:
            self.ws.close()
        except (websocket.WebSocketException, OSError):
            pass
        self._reader.join(timeout=5)


def message_kind(data: bytes | str) -> str:
    """What a page's websocket message is: "text" (a layout), "rows" (the plot's),
    "bundle" (a panel's tick: parts in one message), "frame" (the scene's moving parts:
    any other message of ours, b"OL…"), or "command" (meshcat's msgpack)."""
    if isinstance(data, str):
        return "text"
    magic = bytes(data[:4])
    if magic == b"OLP1":
        return "rows"
    if magic == b"OLB1":
        return "bundle"
    return "frame" if magic[:2] == b"OL" else "command"


def bundle_parts(data: bytes) -> list[bytes]:
    """The messages inside a bundle: b"OLB1", uint32 count, then (uint32 length, bytes)."""
    (n,) = struct.unpack_from("<I", data, 4)
    parts, at = [], 8
    for _ in range(n):
        (size,) = struct.unpack_from("<I", data, at)
        parts.append(data[at + 4 : at + 4 + size])
        at += 4 + size
    return parts


class PageSocket:
    """A page's websocket through the hub's proxy, read as its IFrame does, with counts:
    messages and bytes, and what they carried (plot rows, scene frames, …)."""

    def __init__(self, page: str, ws_url: str, cookies: str) -> None:
        self.page = page
        self.ws = websocket.create_connection(ws_url, cookie=cookies, timeout=30)
        self.n_messages = 0
        self.n_bytes = 0
        self.carried = {"text": 0, "rows": 0, "frame": 0, "command": 0, "bundle": 0}
        self._closed = False
        self._reader = threading.Thread(target=self._read, name="page socket", daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while not self._closed:
            try:
                data = self.ws.recv()
            except websocket.WebSocketTimeoutException:
                continue
            except (websocket.WebSocketException, OSError):
                break
            self.n_messages += 1
            self.n_bytes += len(data)
            kind = message_kind(data)
            self.carried[kind] += 1
            if kind == "bundle":
                for part in bundle_parts(data):
                    self.carried[message_kind(part)] += 1

    def counts(self) -> dict[str, int]:
        """Messages, bytes and each kind carried, so far."""
        return {"messages": self.n_messages, "bytes": self.n_bytes, **self.carried}

    def close(self) -> None:
        self._closed = True
        try:
            self.ws.close()
        except (websocket.WebSocketException, OSError):
            pass
        self._reader.join(timeout=5)


@dataclass
class Student:
    """One user of the hub: a browser session, a kernel, the panel's pages and sockets."""

    hub: Hub
    name: str
    http: requests.Session = field(default_factory=requests.Session)
    token: str = ""
    kernel_id: str = ""
    kernel: KernelSocket | None = None
    sockets: list[PageSocket] = field(default_factory=list)
    probe: dict = field(default_factory=dict)

    @property
    def prefix(self) -> str:
        return f"/user/{self.name}/"

    def log_in(self) -> None:
        """The login form, then the server: what a browser does on the hub's front page."""
        h = self.hub
        page = self.http.get(f"{h.url}hub/login", timeout=30)
        page.raise_for_status()
        xsrf = re.search(r'name="_xsrf"\s+value="([^"]+)"', page.text)
        form = {"username": self.name, "password": "anything"}
        if xsrf:
            form["_xsrf"] = xsrf.group(1)
        r = self.http.post(f"{h.url}hub/login", data=form, timeout=60, allow_redirects=False)
        if r.status_code != 302:
            raise RuntimeError(f"{self.name}: the login form answered {r.status_code}: {r.text}")
        # The hub's xsrf cookie guards its API against other sites; send it as a browser does.
        hub_xsrf = self.http.cookies.get("_xsrf", path="/hub/")
        headers = {"X-XSRFToken": hub_xsrf} if hub_xsrf else {}
        r = self.http.post(f"{h.url}hub/api/users/{self.name}/server", headers=headers, timeout=60)
        if r.status_code not in (201, 202, 400):  # 400: already running
            raise RuntimeError(f"{self.name}: starting the server answered {r.status_code}")
        # A token, as the student would make on /hub/token, for the kernel's REST API.
        r = self.http.post(
            f"{h.url}hub/api/users/{self.name}/tokens",
            headers=headers,
            json={"note": "benchmarks/hub.py", "expires_in": 3600},
            timeout=30,
        )
        r.raise_for_status()
        self.token = r.json()["token"]
        deadline = time.monotonic() + h.start_timeout
        while True:  # JupyterLab's page, through the OAuth dance: the server's own cookie
            r = self.http.get(f"{h.url}{self.prefix[1:]}lab", headers=NAVIGATE, timeout=30)
            if r.status_code == 200 and r.url.endswith(f"{self.prefix}lab"):
                return
            if r.status_code >= 400 or time.monotonic() > deadline:
                raise RuntimeError(f"{self.name}'s server did not start: {r.status_code} {r.url}")
            time.sleep(1.0)  # the hub's spawn-pending page, meanwhile

    def run_notebook(self, cells: list[str]) -> None:
        """A kernel through the hub, and notebook 06 in it up to ``start_updates()``."""
        h = self.hub
        auth = {"Authorization": f"token {self.token}"}
        r = self.http.post(
            f"{h.url}{self.prefix[1:]}api/kernels", json={"name": "python3"}, headers=auth
        )
        r.raise_for_status()
        self.kernel_id = r.json()["id"]
        ws_url = f"ws://127.0.0.1:{h.port}{self.prefix}api/kernels/{self.kernel_id}/channels"
        self.kernel = KernelSocket(ws_url, auth)
        self.kernel.execute(WATCH_THREADS)
        for cell in cells:
            self.kernel.execute(cell, timeout=h.start_timeout)
        self.read_probe()

    def read_probe(self) -> dict:
        """The panel's counters, read in the kernel."""
        self.probe = json.loads(self.kernel.execute(PROBE).strip().splitlines()[-1])
        return self.probe

    def open_pages(self) -> None:
        """Every page the panel's frames show, through jupyter-server-proxy (with the
        browser's cookies), then each page's websocket with the key the page holds, at
        ``ws`` next to the page (as its script's ``origamiSocketUrl`` dials it)."""
        h = self.hub
        frames = self.probe["frames"]
        if not frames:
            raise RuntimeError(f"{self.name}'s panel shows no frame")
        cookies = "; ".join(f"{c.name}={c.value}" for c in self.http.cookies)
        for frame in frames:
            known = frame["known"]
            if not known or not known.startswith(f"{self.prefix}proxy/"):
                what = frame["what"]
                raise RuntimeError(f"{self.name}'s {what} is not behind the hub: {known!r}")
            url = known + frame["path"]
            r = self.http.get(f"{h.url}{url.lstrip('/')}", headers=NAVIGATE, timeout=30)
            if r.status_code != 200 or "ORIGAMI_KEY" not in r.text:
                raise RuntimeError(f"{self.name}'s page {url} answered {r.status_code}")
            key = re.search(r'const ORIGAMI_KEY = "([^"]+)"', r.text).group(1)
            ws_url = urljoin(f"ws://127.0.0.1:{h.port}{url.split('?')[0]}", "ws")
            self.sockets.append(PageSocket(url, f"{ws_url}?origami_key={key}", cookies))

    def processes(self) -> list[psutil.Process]:
        """The single-user server and everything under it (its kernel)."""
        server = psutil.Process(self.probe["ppid"])
        return [server, *server.children(recursive=True)]

    def close(self) -> None:
        for s in (*self.sockets, self.kernel):
            if s is not None:
                s.close()


class Hub:
    """A JupyterHub on 127.0.0.1 with configurable-http-proxy and local servers."""

    def __init__(self, workdir: Path, start_timeout: float = 180.0) -> None:
        self.workdir = Path(workdir)
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}/"
        self.start_timeout = float(start_timeout)
        self.proc: subprocess.Popen | None = None
        self._log = None

    def config(self, chp: str) -> str:
        home = self.workdir / "home"
        args = ["--allow-root"] if os.geteuid() == 0 else []
        return textwrap.dedent(
            f"""
            c.JupyterHub.bind_url = {self.url!r}
            c.JupyterHub.hub_bind_url = "http://127.0.0.1:{free_port()}"
            c.JupyterHub.db_url = "sqlite:///{self.workdir / "jupyterhub.sqlite"}"
            c.JupyterHub.cookie_secret_file = {str(self.workdir / "cookie_secret")!r}
            c.ConfigurableHTTPProxy.command = [{chp!r}]
            c.ConfigurableHTTPProxy.api_url = "http://127.0.0.1:{free_port()}"
            c.ConfigurableHTTPProxy.pid_file = {str(self.workdir / "proxy.pid")!r}
            c.JupyterHub.authenticator_class = "dummy"
            c.JupyterHub.spawner_class = "simple"
            c.SimpleLocalProcessSpawner.home_dir_template = "{home}/{{username}}"
            c.Spawner.cmd = [{sys.executable!r}, "-m", "jupyterhub.singleuser"]
            c.Spawner.args = {args!r}   # every server runs as this unix user
            c.Spawner.ip = "127.0.0.1"
            c.Spawner.start_timeout = {int(self.start_timeout)}
            c.Spawner.http_timeout = {int(self.start_timeout)}
            c.Spawner.default_url = "/lab"
            c.JupyterHub.concurrent_spawn_limit = 0
            c.JupyterHub.cleanup_servers = True
            """
        )

    def __enter__(self) -> Hub:
        chp = shutil.which("configurable-http-proxy")
        if chp is None:
            raise RuntimeError(
                "configurable-http-proxy is not on PATH: npm install -g configurable-http-proxy"
            )
        (self.workdir / "jupyterhub_config.py").write_text(self.config(chp))
        self._log = open(self.workdir / "hub.log", "w")
        env = {**os.environ, "JUPYTER_CONFIG_DIR": str(self.workdir / "jupyter-config")}
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "jupyterhub", "-f", "jupyterhub_config.py"],
            cwd=self.workdir,
            stdout=self._log,
            stderr=subprocess.STDOUT,
            env=env,
        )
        deadline = time.monotonic() + 60
        while True:
            try:
                if requests.get(f"{self.url}hub/api/", timeout=2).status_code == 200:
                    return self
            except requests.RequestException:
                pass
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.__exit__(None, None, None)
                raise RuntimeError(f"jupyterhub did not start:\n{self.log()}")
            time.sleep(0.25)

    def log(self) -> str:
        if self._log is not None:
            self._log.flush()
        return (self.workdir / "hub.log").read_text(errors="replace")[-6000:]

    def processes(self) -> list[psutil.Process]:
        """The hub and the proxy (its child), without the users' servers."""
        hub = psutil.Process(self.proc.pid)
        chp = [p for p in hub.children() if "http-proxy" in " ".join(p.cmdline())]
        return [hub, *chp]

    def __exit__(self, *exc) -> None:
        if self.proc is None:
            return
        left = []
        try:
            left = psutil.Process(self.proc.pid).children(recursive=True)
        except psutil.Error:
            pass
        self.proc.terminate()  # cleanup_servers: the hub stops the servers and the proxy
        try:
            self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        for p in left:  # whatever the hub left running (it never should)
            try:
                p.kill()
            except psutil.Error:
                pass
        self._log.close()
        self.proc = None


def cpu_seconds(procs: list[psutil.Process]) -> float:
    """User + system CPU time of the processes [s] (0 for one that has ended)."""
    total = 0.0
    for p in procs:
        try:
            t = p.cpu_times()
            total += t.user + t.system
        except psutil.Error:
            pass
    return total


def rss_mb(procs: list[psutil.Process]) -> float:
    """Resident memory of the processes [MB]."""
    total = 0
    for p in procs:
        try:
            total += p.memory_info().rss
        except psutil.Error:
            pass
    return total / 1e6


@dataclass(frozen=True)
class SocketFigures:
    """One page's websocket, as the browser side received it over the measured window."""

    page: str  # the page's address, /user/<name>/proxy/<port>/…
    messages_per_s: float  # websocket messages [1/s]
    kb_per_s: float  # their bytes [kB/s]
    rows_per_s: float  # messages of plot rows (alone or in a bundle) [1/s]
    frames_per_s: float  # scene frames (alone or in a bundle) [1/s]


@dataclass(frozen=True)
class UserFigures:
    """One student's figures over the measured window."""

    name: str
    cpu_pct: float  # kernel + single-user server [% of one core]
    kernel_cpu_pct: float  # the kernel's share of it
    kernel_mb: float  # the kernel's resident memory [MB]
    server_mb: float  # the single-user server's [MB]
    updates_per_s: float  # panel.n_steps per second, read in the kernel
    sockets: tuple[SocketFigures, ...]  # every websocket of the panel's pages
    kernel_kb_per_s: float  # websocket traffic kernel → browser [kB/s]
    updating: bool  # the panel's updater still running at the end
    message: str  # the panel's status line at the end
    thread_errors: tuple[str, ...]  # exceptions raised in the kernel's threads


@dataclass(frozen=True)
class ClassFigures:
    """A class of N students streaming at once."""

    users: tuple[UserFigures, ...]
    seconds: float  # the measured window [s]
    hub_cpu_pct: float  # hub + proxy [% of one core]
    machine_cpu_pct: float  # the whole machine [% of one core]
    setup_s: float  # log-ins, spawns and Run All for everybody [s]


def run_class(
    n_users: int, seconds: float, workdir: Path, settle: float = 5.0, every: float | None = None
) -> ClassFigures:
    """N students log in, run notebook 06's panel and watch its pages; measure ``seconds``.

    With ``every`` [s], also print each student's kernel and server memory that often
    during the window (the hour's memory curve of issue 12).
    """
    cells = notebook_cells()
    with Hub(workdir) as hub:
        students = [Student(hub, f"student{i + 1}") for i in range(n_users)]
        try:
            t0 = time.monotonic()

            def start(s: Student) -> None:
                s.log_in()
                s.run_notebook(cells)
                s.open_pages()

            with ThreadPoolExecutor(max_workers=n_users) as pool:
                futures = [pool.submit(start, s) for s in students]
            errors = [f.exception() for f in futures if f.exception() is not None]
            if errors:
                raise RuntimeError(f"{errors[0]}\n--- the hub's log:\n{hub.log()}") from errors[0]
            setup_s = time.monotonic() - t0
            time.sleep(settle)

            procs = {s.name: s.processes() for s in students}
            hub_procs = hub.processes()
            before = {s.name: s.read_probe() for s in students}
            counts0 = {s.name: _counts(s) for s in students}
            cpu0 = {k: cpu_seconds(v) for k, v in procs.items()}
            kcpu0 = {k: cpu_seconds(v[1:]) for k, v in procs.items()}
            hub0, m0, w0 = cpu_seconds(hub_procs), psutil.cpu_times(), time.monotonic()
            _watch_memory(procs, w0 + seconds, every)
            w1, m1, hub1 = time.monotonic(), psutil.cpu_times(), cpu_seconds(hub_procs)
            cpu1 = {k: cpu_seconds(v) for k, v in procs.items()}
            kcpu1 = {k: cpu_seconds(v[1:]) for k, v in procs.items()}
            counts1 = {s.name: _counts(s) for s in students}
            after = {s.name: s.read_probe() for s in students}
            wall = w1 - w0

            users = []
            for s in students:
                server, *kernel = procs[s.name]
                b, a = before[s.name], after[s.name]
                c0, c1 = counts0[s.name], counts1[s.name]
                users.append(
                    UserFigures(
                        name=s.name,
                        cpu_pct=100 * (cpu1[s.name] - cpu0[s.name]) / wall,
                        kernel_cpu_pct=100 * (kcpu1[s.name] - kcpu0[s.name]) / wall,
                        kernel_mb=rss_mb(kernel),
                        server_mb=rss_mb([server]),
                        updates_per_s=(a["n_steps"] - b["n_steps"]) / (a["t"] - b["t"]),
                        sockets=tuple(
                            SocketFigures(
                                page=sock.page,
                                messages_per_s=(n1["messages"] - n0["messages"]) / wall,
                                kb_per_s=(n1["bytes"] - n0["bytes"]) / wall / 1e3,
                                rows_per_s=(n1["rows"] - n0["rows"]) / wall,
                                frames_per_s=(n1["frame"] - n0["frame"]) / wall,
                            )
                            for sock, n0, n1 in zip(s.sockets, c0[1], c1[1], strict=True)
                        ),
                        kernel_kb_per_s=(c1[0] - c0[0]) / wall / 1e3,
                        updating=bool(a["updating"]),
                        message=a["message"],
                        thread_errors=tuple(a["thread_errors"]),
                    )
                )
            busy = sum(
                getattr(m1, k) - getattr(m0, k)
                for k in ("user", "nice", "system", "irq", "softirq", "steal")
            )
            return ClassFigures(
                users=tuple(users),
                seconds=wall,
                hub_cpu_pct=100 * (hub1 - hub0) / wall,
                machine_cpu_pct=100 * busy / wall,
                setup_s=setup_s,
            )
        finally:
            for s in students:
                s.close()


def _counts(s: Student) -> tuple[int, list[dict[str, int]]]:
    """The kernel socket's bytes so far, and each page socket's counts."""
    return s.kernel.n_bytes, [sock.counts() for sock in s.sockets]


def _watch_memory(procs: dict[str, list[psutil.Process]], until: float, every: float | None):
    """Sleep until ``until`` (monotonic); every ``every`` s print each student's memory."""
    t0 = time.monotonic()
    while (left := until - time.monotonic()) > 0:
        time.sleep(min(every or left, left))
        if every:
            mem = "  ".join(
                f"{name} kernel {rss_mb(kernel):5.1f} MB, server {rss_mb([server]):5.1f} MB"
                for name, (server, *kernel) in procs.items()
            )
            print(f"  t = {time.monotonic() - t0:6.0f} s  {mem}", flush=True)


def report(fig: ClassFigures) -> str:
    """The figures as a few lines of text."""
    n = len(fig.users)

    def mean(attr):
        return sum(getattr(u, attr) for u in fig.users) / n

    def spread(attr):
        vals = [getattr(u, attr) for u in fig.users]
        return f"{min(vals):.1f}–{max(vals):.1f}"

    lines = [
        f"N = {n}: {fig.seconds:.0f} s measured after {fig.setup_s:.0f} s of log-ins and Run All",
        f"  per student  CPU {mean('cpu_pct'):5.1f} % of one core ({spread('cpu_pct')}; kernel "
        f"{mean('kernel_cpu_pct'):.1f} + server {mean('cpu_pct') - mean('kernel_cpu_pct'):.1f}), "
        f"memory {mean('kernel_mb') + mean('server_mb'):4.0f} MB "
        f"(kernel {mean('kernel_mb'):.0f} + server {mean('server_mb'):.0f})",
        f"               panel {mean('updates_per_s'):5.1f} updates/s ({spread('updates_per_s')}), "
        f"kernel → browser {mean('kernel_kb_per_s'):5.1f} kB/s",
        f"  hub + proxy  {fig.hub_cpu_pct:5.1f} % of one core; the machine "
        f"{fig.machine_cpu_pct:5.1f} % of one core ({os.cpu_count()} cores), of which "
        f"{fig.machine_cpu_pct - fig.hub_cpu_pct - n * mean('cpu_pct'):.0f} % not this class's",
    ]
    for k in range(min(len(u.sockets) for u in fig.users)):  # the same pages for everybody

        def per_socket(attr, k=k):
            return sum(getattr(u.sockets[k], attr) for u in fig.users) / n

        page = fig.users[0].sockets[k].page.split("/proxy/", 1)[-1].split("/", 1)[-1]
        lines.append(
            f"  socket of /{page.split('?')[0]:8s} {per_socket('messages_per_s'):5.1f} messages/s, "
            f"{per_socket('kb_per_s'):6.1f} kB/s: {per_socket('rows_per_s'):5.1f} plot rows/s, "
            f"{per_socket('frames_per_s'):5.1f} frames/s"
        )
    for u in fig.users:
        if not u.updating or u.thread_errors:
            lines.append(f"  {u.name}: updater stopped: {u.message} {' '.join(u.thread_errors)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--users", type=int, nargs="+", default=[1, 5, 10], help="class sizes N")
    p.add_argument("--seconds", type=float, default=60.0, help="measured window per N [s]")
    p.add_argument("--every", type=float, help="print each student's memory every S s")
    a = p.parse_args(argv)
    print(
        f"JupyterHub on 127.0.0.1, notebook 06's panel streaming {RIG_URL} per student, "
        f"{a.seconds:g} s each"
    )
    for n in a.users:
        with tempfile.TemporaryDirectory(prefix=f"hub{n}-") as tmp:
            print(report(run_class(n, a.seconds, Path(tmp), every=a.every)), flush=True)


if __name__ == "__main__":
    main()


__all__ = [
    "ClassFigures",
    "Hub",
    "PageSocket",
    "SocketFigures",
    "Student",
    "UserFigures",
    "notebook_cells",
    "run_class",
]
