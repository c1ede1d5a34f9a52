"""Flashing through the Uno's bootloader with the kit's own STK500v1 client.

The main tests run the REAL Optiboot (Debian's ``optiboot_atmega328.hex``) on the
simulated ATmega328P behind ``sim://?bootloader=1``: the client programs the compiled
firmware through the pty, the harness reads the flash back, Optiboot's watchdog boots
what was written, and the driver handshakes with it and streams the plant. Small fake
ports stand in for a board only where a real bootloader cannot be made to fail on cue
(no answer, another chip, a flash that reads back wrong).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import serial
from conftest import require, require_tool
from intelhex import IntelHex

from origami_lab import flash, stk500

pytestmark = pytest.mark.tool

WAIT = 30.0  # wall seconds before giving up on the simulator
ERASED = "sim://?bootloader=1&app=erased"


@pytest.fixture(scope="module")
def firmware_hex():
    """The kit's firmware (115,200 baud) as Intel hex, with the simavr harness built."""
    require_tool("make", "avr-gcc", "avr-size", "cc")
    from origami_lab.rig import sim

    require(sim.OPTIBOOT_HEX.is_file(), f"needs arduino-core-avr ({sim.OPTIBOOT_HEX})")
    elf, _ = sim.build(115200)
    return elf.with_suffix(".hex")


def open_port(url: str) -> serial.Serial:
    import origami_lab.rig  # noqa: F401  (registers sim://)

    return serial.serial_for_url(url, baudrate=115200, timeout=0.05)


def hex_image(path) -> bytes:
    ih = IntelHex(str(path))
    assert ih.minaddr() == 0
    return bytes(ih.tobinarray(start=0, size=ih.maxaddr() + 1))


def wait_for_reset(harness, cause: str, after: float = -1.0) -> float:
    """Board time [s] of the first reset of ``cause`` later than ``after``."""

    def found():
        return [t for t, c in harness.resets if c == cause and t > after]

    assert harness.wait_for(lambda: bool(found()), WAIT), list(harness.resets)
    return found()[0]


# --------------------------------------------------------------------------- real Optiboot


def test_builtin_client_programs_real_optiboot_and_the_firmware_runs(firmware_hex):
    """Erased chip → program → flash read back equals the hex → boots → HELLO → samples."""
    from origami_lab.rig import driver, sim, wire

    url = ERASED + "&seed=3"
    ser = open_port(url)
    try:
        h, plant = ser.harness, ser.plant
        report = stk500.program(ser, firmware_hex, progress=False)
        image = hex_image(firmware_hex)
        assert report.bytes_written == len(image)
        assert report.pages == -(-len(image) // 128) and report.seconds > 0
        assert report.hex_path == firmware_hex
        t_reset = [t for t, c in h.resets if c == "external"][-1]  # the client's DTR edge

        # Optiboot's watchdog boots the new firmware; the flash is what the hex says,
        # the rest of the application section still erased, the bootloader untouched.
        wait_for_reset(h, "watchdog", after=t_reset)
        flash_now = h.read_flash()
        assert len(flash_now) == 32768
        assert flash_now[: len(image)] == image
        assert set(flash_now[len(image) : 0x7E00]) == {0xFF}
        first = sim.OPTIBOOT_HEX.read_text().split()[0]  # ":10 7E00 00 <16 bytes> cc"
        assert first[3:7] == "7E00" and flash_now[0x7E00:0x7E10] == bytes.fromhex(first[9:41])
        assert flash_now[0x7FFE:] == bytes.fromhex("0404")  # Optiboot's version word, 4.4

        # the driver handshakes with the firmware just written, which reads the plant
        r = driver.Rig(ser, url, timeout=WAIT)
        with r:
            assert r.hello["firmware"] == "origami_rig"
            assert r.hello["protocol"] == wire.PROTOCOL_VERSION
            r.start_stream(100)
            s = r.read_for(0.3, timeout=WAIT)
            assert len(s) >= 10 and np.all(np.diff(s["seq"].astype(np.int64)) % 65536 == 1)
            with ser.link.lock:
                expected = plant.params.sensor.chain.counts(plant.resistance())
            assert np.all(np.abs(s["counts"][-5:].mean(axis=0) - expected) <= 3)
            l0 = plant.lengths.copy()
            r.set_motors([0.6, 0.0, 0.0])  # the motors drive the plant's tendons
            r.read_for(0.3, timeout=WAIT)
            r.set_motors(np.zeros(3))
            assert plant.lengths[0] < l0[0] - 1e-4
    finally:
        ser.close()


def test_optiboot_waits_about_a_second_then_starts_the_application(firmware_hex):
    """The chip starts as after an external reset (EXTRF): Optiboot flashes the LED 3 times
    (6 × 62.5 ms), waits 1 s (WATCHDOG_1S, 1.024 s) for a programmer, then its watchdog
    resets the chip. Without EXTRF it would jump to the (erased) application at once.
    """
    with open_port(ERASED + "&plant=0") as ser:
        t = wait_for_reset(ser.harness, "watchdog")
        assert 1.2 < t < 1.6  # board time: 6 × 62.5 ms of LED, then WATCHDOG_1S (1.024 s)


def test_preloaded_firmware_boots_through_the_bootloader_and_dtr_resets(firmware_hex):
    """``bootloader=1`` with the firmware: HELLO after Optiboot's wait; DTR resets as on an Uno."""
    from origami_lab import rig

    with rig.open_rig("sim://?bootloader=1&plant=0", timeout=WAIT) as r:
        h = r.serial.harness
        assert [c for _, c in h.resets] == ["watchdog"]  # opening the port is no reset
        assert r.hello["firmware"] == "origami_rig"
        r.serial.dtr = False
        r.serial.dtr = False  # no edge
        assert not h.wait_for(lambda: len(h.resets) > 1, 0.3)
        r.serial.dtr = True  # the edge: an external reset, back through Optiboot
        t_ext = wait_for_reset(h, "external")
        wait_for_reset(h, "watchdog", after=t_ext)
        deadline = time.monotonic() + WAIT
        while r.stats["board_resets"] == 0 and time.monotonic() < deadline:
            r.read(timeout=0.05)
        assert r.stats["board_resets"] == 1  # the driver saw the new HELLO
        r.serial.rts = False  # RTS is not wired: no error on a pty, no reset
        r.serial.rts = True
        assert [c for _, c in h.resets] == ["watchdog", "external", "watchdog"]


def test_cli_flash_via_builtin(firmware_hex, capsys):
    """``origami-lab flash --via builtin --port sim://...``: built hex, written, reported."""
    from origami_lab.cli import main

    assert main(["flash", "--via", "builtin", "--port", ERASED + "&plant=0"]) == 0
    out = capsys.readouterr().out
    n = len(hex_image(firmware_hex))
    assert f"flashed {firmware_hex} to {ERASED}&plant=0: {n:,} bytes in" in out
    assert "written and verified" in out
    assert main(["flash", "--via", "builtin", "--port", "/dev/ttyNOSUCH"]) == 1
    err = capsys.readouterr().err
    assert "cannot open /dev/ttyNOSUCH" in err and "Ports found" in err


def test_flash_firmware_builtin_opens_any_url(firmware_hex, monkeypatch):
    """The builtin route goes through serial_for_url at the bootloader's 115,200 baud."""
    opened = []
    real = serial.serial_for_url

    def spy(url, *args, **kw):
        opened.append((url, kw.get("baudrate")))
        return real(url, *args, **kw)

    monkeypatch.setattr(serial, "serial_for_url", spy)
    done = flash.flash_firmware(ERASED + "&plant=0", via="builtin", firmware_baud=1000000,
                                progress=False)  # fmt: skip
    assert opened == [(ERASED + "&plant=0", 115200)]
    assert isinstance(done, stk500.FlashReport)
    assert done.hex_path.parent.name == "uno-1000000"  # the fast build, same bootloader
    with pytest.raises(ValueError, match="via must be one of"):
        flash.flash_firmware(ERASED, via="esptool")


# --------------------------------------------------------------------------- fake ports


class FakeOptiboot:
    """A pyserial-like port with a minimal STK500v1 bootloader behind it (error paths only).

    ``signature`` is what READ_SIGN returns; ``corrupt`` is a byte address whose value
    reads back inverted; ``silent`` answers nothing.
    """

    def __init__(self, signature=b"\x1e\x95\x0f", corrupt=None, silent=False) -> None:
        self.timeout = 0.05
        self.signature = signature
        self.corrupt = corrupt
        self.silent = silent
        self.flash = bytearray(b"\xff" * 32768)
        self.address = 0
        self.rx = bytearray()  # host → board, not yet parsed
        self.tx = bytearray()  # board → host
        self.lines: list[tuple[str, bool]] = []
        self.commands: list[int] = []
        self.port = "fake"

    @property
    def dtr(self):
        return None

    @dtr.setter
    def dtr(self, v):
        self.lines.append(("dtr", v))

    @property
    def rts(self):
        return None

    @rts.setter
    def rts(self, v):
        self.lines.append(("rts", v))

    def reset_input_buffer(self):
        self.tx.clear()

    def read(self, n=1):
        out = bytes(self.tx[:n])
        del self.tx[:n]
        return out

    def write(self, data):
        self.rx += data
        while not self.silent and self._step():
            pass
        return len(data)

    def _step(self) -> bool:
        """Answer one complete command from ``rx``; False when none is complete yet."""
        if not self.rx:
            return False
        sizes = {0x30: 0, 0x50: 0, 0x51: 0, 0x75: 0, 0x55: 2, 0x74: 3}
        cmd = self.rx[0]
        if cmd == 0x64:
            if len(self.rx) < 4:
                return False
            n_args = 3 + (self.rx[1] << 8 | self.rx[2])
        else:
            n_args = sizes[cmd]
        if len(self.rx) < 2 + n_args:
            return False
        args, eop = bytes(self.rx[1 : 1 + n_args]), self.rx[1 + n_args]
        del self.rx[: 2 + n_args]
        assert eop == 0x20, "the client sent a command without CRC_EOP"
        self.commands.append(cmd)
        data = b""
        if cmd == 0x75:
            data = self.signature
        elif cmd == 0x55:
            self.address = 2 * (args[0] | args[1] << 8)
        elif cmd == 0x64:
            n = args[0] << 8 | args[1]
            self.flash[self.address : self.address + n] = args[3:]
        elif cmd == 0x74:
            n = args[0] << 8 | args[1]
            data = bytearray(self.flash[self.address : self.address + n])
            if self.corrupt is not None and 0 <= self.corrupt - self.address < n:
                data[self.corrupt - self.address] ^= 0xFF
            data = bytes(data)
        self.tx += bytes([0x14]) + data + bytes([0x10])
        return True


@pytest.fixture
def quick(monkeypatch):
    """Short waits: the fakes answer at once or never."""
    for name, v in (("RESET_RELEASE_S", 0.0), ("RESET_SETTLE_S", 0.0),
                    ("SYNC_FIRST_WAIT_S", 0.02), ("SYNC_WAIT_S", 0.01)):  # fmt: skip
        monkeypatch.setattr(stk500, name, v)


def small_hex(tmp_path, chunks: dict[int, bytes], name="fw.hex"):
    ih = IntelHex()
    for a, data in chunks.items():
        ih.puts(a, data)
    path = tmp_path / name
    ih.write_hex_file(str(path))
    return path


def test_fake_bootloader_round_trip(tmp_path, quick):
    """The fake itself works: a clean session writes the pages it is given."""
    port = FakeOptiboot()
    hexfile = small_hex(tmp_path, {0x0000: bytes(range(200)), 0x0300: b"\x01\x02"})
    report = stk500.program(port, hexfile, progress=False)
    assert (report.bytes_written, report.pages) == (202, 3)
    assert port.flash[:200] == bytes(range(200)) and port.flash[0x300:0x302] == b"\x01\x02"
    assert port.commands[-1] == 0x51  # LEAVE_PROGMODE: Optiboot starts the new firmware
    assert port.lines[:4] == [("dtr", False), ("rts", False), ("dtr", True), ("rts", True)]


def test_no_sync_says_what_to_check(tmp_path, quick):
    """Silence: three DTR resets, then an error naming the usual causes."""
    port = FakeOptiboot(silent=True)
    with pytest.raises(stk500.NoSyncError) as e:
        stk500.program(port, small_hex(tmp_path, {0: b"\x00\x01"}), progress=False)
    msg = str(e.value)
    for words in ("wrong port", "Uno", "another program", "reset button", "fake"):
        assert words in msg, msg
    assert isinstance(e.value, flash.FlashError)
    assert port.lines.count(("dtr", True)) == 3


def test_wrong_chip_names_both_signatures(tmp_path, quick):
    """An ATmega328 (not P) answers 1E 95 14: refused before a page is written."""
    port = FakeOptiboot(signature=bytes.fromhex("1e9514"))
    with pytest.raises(stk500.WrongChipError, match="1E 95 14, expected 1E 95 0F") as e:
        stk500.program(port, small_hex(tmp_path, {0: b"\x00\x01"}), progress=False)
    assert (e.value.found, e.value.expected) == (bytes.fromhex("1e9514"), bytes.fromhex("1e950f"))
    assert 0x64 not in port.commands


def test_verify_mismatch_names_address_and_bytes(tmp_path, quick):
    """A byte that reads back wrong: its address, what was written and what came back."""
    port = FakeOptiboot(corrupt=0x0105)
    hexfile = small_hex(tmp_path, {0x0100: bytes(range(16))})
    with pytest.raises(stk500.VerifyError, match=r"at 0x0105: wrote 05 06 07") as e:
        stk500.program(port, hexfile, progress=False)
    assert e.value.address == 0x0105
    assert e.value.wrote[:2] == b"\x05\x06" and e.value.read[:2] == b"\xfa\x06"


def test_hex_must_fit_below_the_bootloader(tmp_path, quick):
    """Data at 0x7E00 would overwrite Optiboot: refused before the port is touched."""
    port = FakeOptiboot()
    big = small_hex(tmp_path, {0x7DFF: b"\x01\x02"})
    with pytest.raises(
        stk500.FlashError, match=r"reaches byte 0x7E00.*below the bootloader at 0x7E00"
    ):
        stk500.program(port, big, progress=False)
    assert port.lines == [] and port.commands == []
    bad = tmp_path / "bad.hex"
    bad.write_text(":10000000ZZ\n")
    with pytest.raises(stk500.FlashError, match=r"bad\.hex is not a valid Intel-hex file.*line 1"):
        stk500.program(port, bad, progress=False)
    with pytest.raises(stk500.FlashError, match=r"missing\.hex does not exist"):
        stk500.program(port, tmp_path / "missing.hex", progress=False)


def test_read_hex_pads_partial_pages(tmp_path):
    """Pages hold the file's bytes and 0xFF (erased) elsewhere; only touched pages."""
    pages, n = stk500.read_hex(small_hex(tmp_path, {0x0101: b"\xaa", 0x0180: b"\xbb\xcc"}))
    assert n == 3 and list(pages) == [0x0100, 0x0180]
    assert pages[0x0100] == b"\xff" + b"\xaa" + b"\xff" * 126
    assert pages[0x0180] == b"\xbb\xcc" + b"\xff" * 126


def test_a_hex_cut_short_or_a_folder_is_refused_before_the_port_is_touched(tmp_path, firmware_hex):
    cut = tmp_path / "cut.hex"
    cut.write_bytes(b"\n".join(Path(firmware_hex).read_bytes().split()[:3]) + b"\n")
    with pytest.raises(flash.FlashError, match="end-of-file record"):
        stk500.read_hex(cut)
    with pytest.raises(flash.FlashError, match="is a folder"):
        stk500.read_hex(tmp_path)
