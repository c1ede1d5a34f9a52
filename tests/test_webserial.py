"""``webserial://``: the kernel's bridge, the real page in headless Chromium, simavr's firmware.

The browser's ``navigator.serial`` is replaced by :mod:`origami_lab.rig.webserial_fake`,
whose one port is the kit's firmware on the simulated ATmega328P (``sim://``), so every
byte goes: firmware → pty → fake port → the bridge page's real code → websocket →
the kernel's :class:`~origami_lab.rig.webserial.Bridge` → the driver. What this cannot
show is Chrome's own USB stack and chooser, and a real Uno (environment.md says so).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import require, require_tool

from origami_lab import rig
from origami_lab.rig import webserial, wire
from origami_lab.viewer.headless import CHROMIUM_ARGS

try:
    from playwright.sync_api import sync_playwright
except ImportError:  # pragma: no cover - depends on the machine
    sync_playwright = None

SIM_TOOLS = ("make", "avr-gcc", "avr-size", "cc", "simavr")
WAIT = 30.0
"""Wall-time patience [s] for board time to pass: a loaded host runs the chip slower."""


# ------------------------------------------------------------------ without a browser


def test_url_options_are_checked():
    with pytest.raises(rig.RigError, match="unknown option 'speed'"):
        rig.open_rig("webserial://?speed=max")
    with pytest.raises(rig.RigError, match=r"baud='fast' is not valid"):
        rig.open_rig("webserial://?baud=fast")
    with pytest.raises(rig.RigError, match="options go after"):
        rig.open_rig("webserial://127.0.0.1:8000")


def test_without_a_bridge_the_error_says_what_to_do():
    for b in list(webserial._BRIDGES.values()):
        b.close()
    with pytest.raises(rig.RigError, match=r"rig\.webserial\.connect\(\).*Connect USB board"):
        rig.open_rig("webserial://")


def test_a_bridge_without_a_page_says_to_show_the_button():
    with webserial.Bridge() as b:
        with pytest.raises(rig.RigError, match=r"no browser page holds a USB board.*Chrome"):
            rig.open_rig(f"webserial://?bridge={b.port}")
        t0 = time.monotonic()
        with pytest.raises(rig.RigError, match="no browser page"):
            rig.open_rig(f"webserial://?bridge={b.port}&wait=0.3")
        assert time.monotonic() - t0 >= 0.3


def test_the_page_and_its_websocket_want_the_key_a_sane_host_and_the_pages_origin():
    import tornado.httpclient
    import tornado.ioloop
    import tornado.websocket

    async def dial(url, headers):
        req = tornado.httpclient.HTTPRequest(url, headers=headers)
        try:
            ws = await tornado.websocket.websocket_connect(req)
        except tornado.httpclient.HTTPClientError as e:
            return e.code
        ws.close()
        return 101

    with webserial.Bridge() as b:
        base, own = f"ws://127.0.0.1:{b.port}/ws", f"http://127.0.0.1:{b.port}"
        key = f"origami_key={b.token}"

        def code(url, origin=None, host=None):
            headers = {"Origin": origin} if origin else {}
            if host:
                headers["Host"] = host
            return tornado.ioloop.IOLoop(make_current=False).run_sync(lambda: dial(url, headers))

        assert code(base, own) == 403  # no key
        assert code(f"{base}?origami_key=wrong", own) == 403
        assert code(f"{base}?origami_key=%C3%A9", own) == 403  # not a 500 with a traceback
        assert code(f"{base}?{key}") == 403  # no Origin: not a browser page
        assert code(f"{base}?{key}", "https://evil.example") == 403
        assert code(f"{base}?{key}", f"http://localhost:{b.port + 1}") == 403  # another page
        rebound = f"evil.example:{b.port}"  # DNS rebinding: Host names our port, not loopback
        assert code(f"{base}?{key}", f"http://{rebound}", host=rebound) == 403
        assert code(f"{base}?{key}", own) == 101
        # the page itself opens only with the key of the notebook's IFrame URL
        import urllib.error
        import urllib.request

        with pytest.raises(urllib.error.HTTPError, match="403"):
            urllib.request.urlopen(f"http://127.0.0.1:{b.port}/")
        with urllib.request.urlopen(b.url) as r:
            assert b.token not in r.read().decode()


def test_a_second_open_is_refused_and_wait_is_bounded():
    with pytest.raises(rig.RigError, match=r"wait='inf' is not valid.*at most 600 s"):
        rig.open_rig("webserial://?wait=inf")
    with pytest.raises(rig.RigError, match=r"wait='nan' is not valid"):
        rig.open_rig("webserial://?wait=nan")
    with webserial.Bridge() as b, webserial.Bridge() as other:
        with pytest.raises(rig.RigError, match=rf"no Web Serial bridge on port 1 .*{b.port}"):
            rig.open_rig("webserial://?bridge=1")
        b._state = "open"  # as while a Rig or a flash holds the board
        b.port_info = {"usbVendorId": 0x2341}
        b._socket = object()
        with pytest.raises(webserial.WebSerialError, match="already open in this kernel"):
            b.open_port(115200)
        b._socket = None
        assert other.port != b.port


def test_page_html_has_the_uno_filters():
    text = webserial.page_html().decode()
    assert '"usbVendorId": 9025' in text and '"usbProductId": 29987' in text  # 0x2341, CH340 0x7523
    assert "__" not in text.replace("__fakeSerial", "")  # every placeholder filled


# ------------------------------------------------------------------ in Chromium


@pytest.fixture(scope="module")
def chromium():
    path = require_tool("chromium")["chromium"]
    require(sync_playwright is not None, "needs playwright (pip install playwright)")
    with sync_playwright() as p:
        browser = p.chromium.launch(
            executable_path=path,
            args=list(CHROMIUM_ARGS),
            headless=True,
        )
        yield browser
        browser.close()


@pytest.fixture
def bridge():
    b = webserial.Bridge()
    yield b
    b.close()


def make_board(baudrate=115200, url="sim://?seed=1", **kw):
    require_tool(*SIM_TOOLS)
    from origami_lab.rig.webserial_fake import FakeBoard

    return FakeBoard(url, baudrate=baudrate, **kw)


@pytest.fixture
def board():
    b = make_board()
    yield b
    b.close()


class Page:
    """The bridge page in a fresh browser context, its navigator.serial faked (or not)."""

    def __init__(self, browser, bridge, board=None, *, url=None, init_script=None):
        self.context = browser.new_context()
        if board is not None:
            self.context.add_init_script(board.init_script())
        if init_script:
            self.context.add_init_script(init_script)
        self.page = self.context.new_page()
        self.errors: list[str] = []
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.goto(url or bridge.url)
        self.page.wait_for_function("origamiSerial.ws && origamiSerial.ws.readyState === 1")

    def message(self) -> str:
        return self.page.evaluate("origamiSerial.message")

    def close(self):
        self.context.close()
        assert not self.errors, f"JavaScript errors in the bridge page: {self.errors}"


@pytest.fixture
def open_page(chromium):
    pages = []

    def make(*args, **kw):
        p = Page(chromium, *args, **kw)
        pages.append(p)
        return p

    yield make
    for p in pages:
        p.close()


def connected_rig(bridge, page, baud=115200):
    page.page.click("#connect")
    bridge.wait_for_board(10)
    return rig.open_rig(f"webserial://?bridge={bridge.port}&baud={baud}", timeout=10)


def stream_without_gaps(r, rate, seconds):
    r.start_stream(rate)
    r.read(timeout=2.0)  # the first samples, then the clean stretch
    st0 = r.stats  # counted over the stretch alone: the auto-reset may cut a boot frame
    s = r.read_for(seconds, timeout=seconds * 3 + 10)
    st = {k: v - st0[k] for k, v in r.stats.items()}
    dt = np.diff(s["t"])
    return s, st, dt


@pytest.mark.tool
@pytest.mark.slow
def test_handshake_and_400_hz_at_115200_baud_for_30_s(bridge, board, open_page):
    page = open_page(bridge, board)
    assert "Click Connect USB board" in page.message()
    with connected_rig(bridge, page) as r:
        assert r.hello["firmware"] == "origami_rig" and r.hello["rate_max_hz"] == 400
        assert bridge.port_info == {"usbVendorId": 0x2341, "usbProductId": 0x0043}
        assert board.resets >= 1  # the page pulsed DTR: the Uno's auto-reset
        s, st, dt = stream_without_gaps(r, 400, 30.0)
        assert s["t"][-1] - s["t"][0] >= 30.0
        assert st["seq_gaps"] == 0 and st["crc_errors"] == 0 and st["overruns"] == 0
        assert np.all(np.diff(s["seq"].astype(int)) % 65536 == 1)
        np.testing.assert_allclose(np.median(dt), 1 / 400, rtol=0.02)
        assert bridge.stats["rx_dropped"] == 0 and bridge.stats["page_dropped"] == 0
    # the filters the page asked the chooser for are the Uno's
    filters = page.page.evaluate("window.__fakeSerial.lastFilters")
    assert {"usbVendorId": 0x1A86, "usbProductId": 0x7523} in filters


@pytest.mark.tool
@pytest.mark.slow
def test_1500_hz_at_1_mbaud_for_30_s(bridge, open_page):
    board = make_board(baudrate=1_000_000)
    try:
        page = open_page(bridge, board)
        with connected_rig(bridge, page, baud=1_000_000) as r:
            assert r.hello["rate_max_hz"] == 1500
            s, st, _ = stream_without_gaps(r, 1500, 30.0)
            assert s["t"][-1] - s["t"][0] >= 30.0 and len(s) >= 30 * 1500
            assert st["seq_gaps"] == 0 and st["crc_errors"] == 0 and st["overruns"] == 0
    finally:
        board.close()


@pytest.mark.tool
def test_each_motor_moves_its_own_tendon(bridge, board, open_page):
    page = open_page(bridge, board)
    plant = board.ser.plant
    with connected_rig(bridge, page) as r:
        r.start_stream(100)
        for k in range(3):
            before = plant.snapshot()[0].copy()
            duties = np.zeros(3)
            duties[k] = 0.6
            r.set_motors(duties, hold=2.0)
            r.read_for(0.6, timeout=WAIT)
            r.stop()
            r.read_for(0.2, timeout=WAIT)
            moved = plant.snapshot()[0] - before
            assert moved[k] < -1e-3, f"motor {k + 1} did not pull tendon {k + 1} in: {moved}"
            others = np.delete(moved, k)
            assert np.all(np.abs(others) < 0.1 * abs(moved[k])), moved


def assert_watchdog_stops(board, timeout=5.0):
    h = board.ser.harness
    assert h.wait_for(lambda: not h.applied().any(), timeout), "the motors still run"


@pytest.mark.tool
def test_closing_the_tab_disconnects_and_the_watchdog_stops_the_motors(bridge, board, open_page):
    page = open_page(bridge, board)
    r = connected_rig(bridge, page)
    r.start_stream(100)
    r.set_motors([0.3, 0.0, 0.0])
    h = board.ser.harness
    assert h.wait_for(lambda: h.applied()[0] > 0.2, 5.0)
    t_cmd = h.first_event(lambda e: e.motor == 1 and e.in1 == 1).t
    page.page.close()  # the student closes the tab
    t0 = time.monotonic()
    with pytest.raises(rig.RigDisconnected, match="closed or reloaded"):
        while time.monotonic() - t0 < 5:
            r.read(timeout=0.05)
    assert time.monotonic() - t0 < 1.0
    assert_watchdog_stops(board)
    stop = h.first_event(lambda e: e.motor == 1 and e.in1 == 0, after=t_cmd)
    # no host renews the command: the board's own 500 ms watchdog (plus the keepalive's
    # last renewal, at most 0.2 s before the tab closed) is what stopped it
    assert stop.t - t_cmd >= 0.45
    r.close()


@pytest.mark.tool
def test_unplug_mid_stream_keeps_the_buffered_samples(bridge, open_page):
    board = make_board(track_seqs=True)  # it notes the seqs of what it hands the page
    try:
        page = open_page(bridge, board)
        r = connected_rig(bridge, page)
        r.start_stream(200)
        read = r.read_for(0.5, timeout=WAIT)
        time.sleep(0.3)  # samples pile up unread in the driver's buffer
        board.unplug()
        t0 = time.monotonic()
        kept = []
        with pytest.raises(rig.RigDisconnected, match=r"unplugged|went away"):
            while True:
                kept.append(r.read(timeout=0.05))
        assert time.monotonic() - t0 < 1.0
    finally:
        board.close()
    # Every sample the board had handed the page before the cable went, after the last one
    # read, is still read: however many a loaded machine's simulated chip made in those
    # 0.3 s (a driver that dropped its buffer would give none of them).
    kept_seqs = np.concatenate([k["seq"] for k in kept]).tolist() if kept else []
    chunks = [seqs for _, seqs in board.sent if seqs]
    sent = [q for seqs in chunks for q in seqs]
    last_read = len(sent) - 1 - sent[::-1].index(int(read["seq"][-1]))
    after = sent[last_read + 1 :]
    assert after, "the board sent nothing in the 0.3 s: the test saw no unread samples"
    # (a chunk the board's pump took just as the cable went may reach the page after the
    # unplug, and be dropped there: only that last one may be missing)
    assert kept_seqs == after[: len(kept_seqs)], (kept_seqs[:5], after[:5])
    assert len(after) - len(kept_seqs) <= len(chunks[-1]), (len(kept_seqs), len(after))


@pytest.mark.tool
def test_a_reloaded_tab_disconnects_then_takes_the_board_back_without_a_click(
    bridge, board, open_page
):
    page = open_page(bridge, board)
    r = connected_rig(bridge, page)
    r.start_stream(50)
    r.read_for(0.2, timeout=WAIT)
    page.page.reload()
    with pytest.raises(rig.RigDisconnected, match=r"closed or reloaded|opened again"):
        for _ in range(100):
            r.read(timeout=0.05)
    r.close()
    page.page.wait_for_function("origamiSerial.message.includes('remembered')")
    bridge.wait_for_board(5)
    with rig.open_rig(f"webserial://?bridge={bridge.port}", timeout=10) as again:
        again.start_stream(50)
        assert len(again.read_for(0.3, timeout=WAIT)) > 5


@pytest.mark.tool
def test_a_page_replaced_while_it_looks_for_remembered_ports_says_so(bridge, board, open_page):
    """The older of two views (notebook 06's connect cell, then the panel's page) is told it
    was replaced, even when the newer one took over while the older still waited for
    ``navigator.serial.getPorts()`` (slow in a busy JupyterLab): its answer must not put
    "Click Connect USB board" back on a page that has no link to the kernel any more."""
    hold = """(() => { const fake = navigator.serial, real = fake.getPorts.bind(fake);
        const gate = new Promise((ok) => { window.__releaseGetPorts = ok; });
        fake.getPorts = async () => { await gate; return real(); }; })();"""
    old = open_page(bridge, board, init_script=hold)
    open_page(bridge, board)  # the newer view takes the bridge
    old.page.wait_for_function("origamiSerial.kind === 'replaced'")
    # getPorts answers now; a timer runs only after every continuation it woke has run
    old.page.evaluate("() => { __releaseGetPorts(); return new Promise((r) => setTimeout(r, 0)); }")
    assert old.page.evaluate("origamiSerial.kind") == "replaced", old.message()
    assert "replaced by a newer one" in old.message()
    assert old.page.is_disabled("#connect")  # a click there would reach no kernel


@pytest.mark.tool
def test_a_cancelled_chooser_and_a_busy_port_each_say_so(bridge, board, open_page):
    page = open_page(bridge, board)
    page.page.evaluate("window.__fakeSerial.chooser = 'cancel'")
    page.page.click("#connect")
    page.page.wait_for_function("origamiSerial.kind === 'cancelled'")
    with pytest.raises(rig.RigError, match="No board chosen: the chooser closed"):
        rig.open_rig(f"webserial://?bridge={bridge.port}&wait=2")
    page.page.evaluate("window.__fakeSerial.chooser = 'pick'")
    board.busy = True  # another program holds the port
    page.page.click("#connect")
    bridge.wait_for_board(5)
    with pytest.raises(rig.RigError, match="held by another tab or program"):
        rig.open_rig(f"webserial://?bridge={bridge.port}")
    assert "held by another tab or program" in page.message()
    board.busy = False
    with rig.open_rig(f"webserial://?bridge={bridge.port}", timeout=10) as r:
        assert r.hello["firmware"] == "origami_rig"


@pytest.mark.tool
def test_a_browser_without_web_serial_names_the_browsers_that_work(bridge, open_page):
    page = open_page(bridge, init_script="delete Navigator.prototype.serial;")  # as Firefox
    assert "Chrome" in page.message() and "Edge" in page.message()
    assert page.page.is_disabled("#connect")
    with pytest.raises(rig.RigError, match=r"no Web Serial.*Google Chrome, Microsoft Edge"):
        rig.open_rig(f"webserial://?bridge={bridge.port}&wait=2")


@pytest.mark.tool
def test_buffers_are_bounded(open_page, board):
    b = webserial.Bridge(rx_limit=2048)
    try:
        page = open_page(b, board)
        page.page.click("#connect")
        b.wait_for_board(10)
        import serial

        ser = serial.serial_for_url(f"webserial://?bridge={b.port}", baudrate=115200, timeout=0.5)
        # Opening resets the board (DTR): a STREAM sent before its boot HELLO goes to
        # Optiboot, not to the firmware. So wait for the HELLO first, as the driver does.
        decoder, deadline = wire.Decoder(), time.monotonic() + 10
        while not any(m.name == "HELLO" for m in decoder.feed(ser.read(256)).messages):
            assert time.monotonic() < deadline, "no HELLO after the port opened"
        ser.write(b"\x00" + wire.encode("STREAM", 1, enable=1, rate_hz=400))
        time.sleep(1.5)  # nobody reads: about 10 kB arrive
        assert ser.in_waiting <= 2048
        assert b.stats["rx_dropped"] > 0
        ser.write(b"\x00" + wire.encode("STOP_ALL", 2))
        ser.close()
    finally:
        b.close()


@pytest.mark.tool
def test_flashing_through_the_page_into_the_simulated_optiboot(bridge, open_page):
    from intelhex import IntelHex

    from origami_lab import flash
    from origami_lab.rig import sim

    board = make_board(url="sim://?seed=1&bootloader=1&app=erased")
    try:
        page = open_page(bridge, board)
        page.page.click("#connect")
        bridge.wait_for_board(10)
        hex_path = sim.build_firmware(115200).with_suffix(".hex")
        report = flash.flash_firmware(
            f"webserial://?bridge={bridge.port}", via="builtin", hex_path=hex_path, progress=False
        )
        ih = IntelHex(str(hex_path))
        image = bytes(ih.tobinarray(start=0, size=ih.maxaddr() + 1))
        assert report.bytes_written == len(image) and report.pages == -(-len(image) // 128)
        assert board.ser.harness.read_flash(0, len(image)) == image  # read back from the chip
        # the new firmware boots (Optiboot's watchdog reset) and answers through the page
        with rig.open_rig(f"webserial://?bridge={bridge.port}", timeout=10) as r:
            assert r.hello["firmware"] == "origami_rig"
            r.start_stream(100)
            assert len(r.read_for(0.5, timeout=WAIT)) > 20
    finally:
        board.close()


@pytest.mark.tool
def test_the_panel_drives_the_board_through_the_page(bridge, board, open_page):
    from origami_lab import widgets

    panel = widgets.LabPanel(viewer=False, url=widgets.USB_BROWSER)
    try:
        assert widgets.USB_BROWSER in panel.url_box.options
        assert widgets.SIM_CHIP in panel.url_box.options
        assert panel.usb_box.children, "the Connect USB board page is shown for webserial://"
        assert 'allow="serial"' in panel.usb_box.children[0].value
        assert not panel.connect()  # no board chosen yet: the panel says what to do
        assert "Connect USB board" in panel.message
        page = open_page(bridge, board)
        page.page.click("#connect")
        bridge.wait_for_board(10)
        assert panel.connect(), panel.message
        assert panel.rig.port == "webserial://"
        assert panel.rig.truth() is None  # a real board (through the browser) has no truth
        assert panel.rig.hello["n_channels"] == 3 and panel.rig.chain is not None
        panel.start_streaming()
        panel.rig.read_for(0.3, timeout=WAIT)
        assert panel.streaming
    finally:
        panel.close()


@pytest.mark.tool
@pytest.mark.parametrize("fault", ["", "swapped:1-2"])
def test_the_self_test_runs_through_the_page(bridge, open_page, fault):
    """webserial:// is a rig like any other: the same verdicts, a hand on the fake's bench."""
    from origami_lab.rig import selftest

    board = make_board(url="sim://?seed=1" + (f"&fault={fault}" if fault else ""))
    try:
        page = open_page(bridge, board)
        with connected_rig(bridge, page) as r:
            ask = selftest.simulated_student(board.ser.bench)
            report = rig.self_test(r, progress=False, ask=ask)
        want = {} if not fault else {("motors", f"motor {k}"): "swapped" for k in (1, 2)}
        assert report.failed() == want, report.table()
        assert report.url.startswith("webserial://")
    finally:
        board.close()
