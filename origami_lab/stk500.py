"""Program the Uno's flash through its bootloader (Optiboot, STK500v1) without avrdude.

::

    import serial
    from origami_lab import stk500

    with serial.serial_for_url("/dev/ttyACM0", baudrate=115200, timeout=0.05) as port:
        report = stk500.program(port, "origami_rig.hex")
    print(report)          # 5,164 bytes in 41 pages, written and verified in 1.9 s

The port is anything pyserial-like: ``read``, ``write``, ``timeout``, ``reset_input_buffer``
and the ``dtr`` / ``rts`` setters; a local port, ``sim://?bootloader=1`` (the real Optiboot
on the simulated chip) or the browser's ``webserial://`` all do.
:func:`origami_lab.flash.flash_firmware` with ``via="builtin"`` opens the port and calls
:func:`program`.

A session, as avrdude's ``-c arduino`` programmer runs it:

1. **reset**: DTR and RTS released for 250 ms, then asserted; the Uno's auto-reset
   capacitor turns the edge into a reset pulse, and after an external reset Optiboot
   listens for 1 s (:meth:`Optiboot.reset`);
2. **sync**: ``STK_GET_SYNC`` until ``STK_INSYNC STK_OK`` comes back, retried, and the
   reset repeated if the bootloader stays silent;
3. **signature**: ``STK_READ_SIGN`` must give the ATmega328P's 1E 95 0F;
4. **write**: for each 128-byte page holding data, ``STK_LOAD_ADDRESS`` (a *word*
   address) then ``STK_PROG_PAGE`` (Optiboot erases the page and writes it whole, so a
   partial page is padded with 0xFF, the erased value);
5. **verify**: every page read back with ``STK_READ_PAGE`` and compared;
6. ``STK_LEAVE_PROGMODE``: Optiboot's watchdog resets the chip into the new firmware.

Each command is ``command bytes, CRC_EOP (0x20)``; each answer is ``STK_INSYNC (0x14),
data, STK_OK (0x10)``. Optiboot answers a missing ``CRC_EOP`` with a watchdog reset into
the application, so the client never sends anything it has not framed.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from pathlib import Path


class FlashError(RuntimeError):
    """Flashing cannot start, avrdude failed, or the bootloader session failed.

    The message says what to do; the errors below derive from it, and
    :mod:`origami_lab.flash` (avrdude's route) raises it too.
    """


STK_OK = 0x10
STK_FAILED = 0x11
STK_NOSYNC = 0x15
STK_INSYNC = 0x14
CRC_EOP = 0x20
STK_GET_SYNC = 0x30
STK_ENTER_PROGMODE = 0x50
STK_LEAVE_PROGMODE = 0x51
STK_LOAD_ADDRESS = 0x55
STK_PROG_PAGE = 0x64
STK_READ_PAGE = 0x74
STK_READ_SIGN = 0x75
MEMTYPE_FLASH = ord("F")

RESET_RELEASE_S = 0.25
"""DTR/RTS released before the reset edge [s] (avrdude's ``arduino`` programmer)."""
RESET_SETTLE_S = 0.05
"""Wait after the edge for the bootloader to start [s] (avrdude: 50 ms)."""
SYNC_FIRST_WAIT_S = 0.6
"""How long the first ``STK_GET_SYNC`` after a reset waits [s]: Optiboot flashes the L LED
three times (6 × 62.5 ms) before it reads the UART, and a second request sent meanwhile
would overrun the chip's 3-byte receive buffer."""
SYNC_WAIT_S = 0.2
"""How long a later ``STK_GET_SYNC`` waits for its answer [s]."""
REPLY_WAIT_S = 1.0
"""How long any other command waits for its answer [s] (a page takes ~20 ms at 115,200 baud)."""


@dataclasses.dataclass(frozen=True)
class Target:
    """A chip and its bootloader's layout.

    Attributes
    ----------
    name : str
    signature : bytes
        What ``STK_READ_SIGN`` returns (the datasheet's device signature bytes).
    page_size : int
        Flash page [bytes].
    boot_start : int
        First byte address of the bootloader; the application must end below it [byte].
    """

    name: str
    signature: bytes
    page_size: int
    boot_start: int


ATMEGA328P = Target("ATmega328P", bytes.fromhex("1e950f"), 128, 0x7E00)
"""The Uno R3's chip: signature and page size (64 words) from the ATmega328P datasheet's
memory-programming chapter; Optiboot's 512-byte boot section (the Uno's fuses) starts
at 0x7E00, which leaves 32,256 bytes to the application."""


class NoSyncError(FlashError):
    """The bootloader did not answer ``STK_GET_SYNC``."""


class WrongChipError(FlashError):
    """The bootloader reports another chip's signature.

    Attributes
    ----------
    found, expected : bytes
    """

    def __init__(self, message: str, found: bytes, expected: bytes) -> None:
        super().__init__(message)
        self.found = found
        self.expected = expected


class VerifyError(FlashError):
    """Flash read back differs from what was written.

    Attributes
    ----------
    address : int
        Byte address of the first difference.
    wrote, read : bytes
        Up to 8 bytes from there, as written and as read back.
    """

    def __init__(self, message: str, address: int, wrote: bytes, read: bytes) -> None:
        super().__init__(message)
        self.address = address
        self.wrote = wrote
        self.read = read


@dataclasses.dataclass(frozen=True)
class FlashReport:
    """What :func:`program` did.

    Attributes
    ----------
    bytes_written : int
        Data bytes of the hex file written (pages are padded with 0xFF beyond them).
    pages : int
        Flash pages written and verified.
    seconds : float
        Wall time from the reset to leaving the bootloader [s].
    hex_path : Path or None
        The file written, when :func:`program` was given one.
    """

    bytes_written: int
    pages: int
    seconds: float
    hex_path: Path | None = None

    def __str__(self) -> str:
        return (
            f"{self.bytes_written:,} bytes in {self.pages} pages, written and verified "
            f"in {self.seconds:.1f} s"
        )


# ----------------------------------------------------------------------------- hex


def read_hex(path: str | os.PathLike, target: Target = ATMEGA328P) -> tuple[dict[int, bytes], int]:
    """The pages an Intel-hex file fills, for ``target``.

    Returns
    -------
    pages : dict
        Page byte address → ``target.page_size`` bytes (0xFF where the file has none),
        in address order.
    n_bytes : int
        Data bytes in the file.

    Raises
    ------
    FlashError
        The file is missing, not Intel hex (the parser's line is named), empty, or does
        not fit below the bootloader.
    """
    from intelhex import IntelHex, IntelHexError

    path = Path(path)
    if path.is_dir():
        raise FlashError(f"firmware file {path} is a folder, not an Intel-hex file")
    if not path.is_file():
        raise FlashError(f"firmware file {path} does not exist")
    try:
        ih = IntelHex(str(path))
    except IntelHexError as e:
        raise FlashError(f"{path} is not a valid Intel-hex file: {e}") from e
    except UnicodeDecodeError as e:
        raise FlashError(f"{path} is not a valid Intel-hex file (binary data: {e})") from e
    try:
        lines = path.read_bytes().split()
    except OSError as e:
        raise FlashError(f"cannot read {path}: {e}") from e
    if not lines or lines[-1].upper() != b":00000001FF":
        raise FlashError(
            f"{path} does not end with Intel hex's end-of-file record (:00000001FF): "
            "a download or build cut short? Flashing half a firmware is refused"
        )
    n = len(ih)
    if n == 0:
        raise FlashError(f"{path} holds no data to write")
    if ih.maxaddr() >= target.boot_start:
        raise FlashError(
            f"{path.name} reaches byte 0x{ih.maxaddr():04X}, but the {target.name}'s "
            f"application must end below the bootloader at 0x{target.boot_start:04X} "
            f"({target.boot_start:,} bytes); is it built for this board?"
        )
    ps = target.page_size
    starts = sorted({a - a % ps for a in ih.addresses()})
    pages = {a: bytes(ih.tobinarray(start=a, size=ps)) for a in starts}  # padding 0xFF
    return pages, n


# ----------------------------------------------------------------------------- client


def _hex(b: bytes) -> str:
    return " ".join(f"{x:02X}" for x in b)


class Optiboot:
    """An STK500v1 session with the Uno's bootloader on an open port.

    Parameters
    ----------
    port
        A pyserial-like port, open, at the bootloader's baud rate (115,200 on the Uno).
    target : Target
        The chip expected (default :data:`ATMEGA328P`).
    name : str, optional
        How errors name the port (default its ``port`` attribute).
    """

    def __init__(self, port, target: Target = ATMEGA328P, *, name: str | None = None) -> None:
        self.port = port
        self.target = target
        self.name = name or str(getattr(port, "port", None) or getattr(port, "name", "the port"))

    # ------------------------------------------------------------------ bytes

    def _read(self, n: int, wait: float) -> bytes:
        """Up to ``n`` bytes, waiting at most ``wait`` [s] for all of them."""
        buf = b""
        deadline = time.monotonic() + wait
        while len(buf) < n:
            chunk = self.port.read(n - len(buf))
            if chunk:
                buf += chunk
            elif time.monotonic() >= deadline:
                break
        return buf

    def command(self, payload: bytes, n_reply: int = 0, *, what: str,
                wait: float = REPLY_WAIT_S) -> bytes:  # fmt: skip
        """Send ``payload`` + CRC_EOP; return the ``n_reply`` data bytes between INSYNC and OK.

        Raises
        ------
        FlashError
            No answer, or an answer out of sync (the message names the command).
        """
        self.port.write(bytes(payload) + bytes([CRC_EOP]))
        reply = self._read(n_reply + 2, wait)
        if len(reply) == n_reply + 2 and reply[0] == STK_INSYNC and reply[-1] == STK_OK:
            return reply[1:-1]
        if not reply:
            raise FlashError(
                f"the bootloader on {self.name} stopped answering during {what} "
                "(board reset or unplugged? another program on the port?)"
            )
        raise FlashError(
            f"the bootloader on {self.name} answered {what} with {_hex(reply)}, expected "
            f"{STK_INSYNC:02X} ... {STK_OK:02X} ({n_reply} data bytes)"
            + (": it lost sync" if reply[0] == STK_NOSYNC else "")
        )

    # ------------------------------------------------------------------ session

    def reset(self) -> None:
        """The Uno's auto-reset, as avrdude's ``arduino`` programmer does it.

        DTR and RTS released for :data:`RESET_RELEASE_S`, then asserted (the falling edge
        on RESET through the board's 100 nF capacitor), :data:`RESET_SETTLE_S` for
        Optiboot to start, and what the old firmware sent is discarded.
        """
        self.port.dtr = False
        self.port.rts = False
        time.sleep(RESET_RELEASE_S)
        self.port.dtr = True
        self.port.rts = True
        time.sleep(RESET_SETTLE_S)
        self.port.reset_input_buffer()

    def sync(self, attempts: int = 4) -> bool:
        """``STK_GET_SYNC`` up to ``attempts`` times; True once INSYNC OK comes back.

        A stale answer to an earlier attempt is flushed before the next, and a success is
        confirmed by one more clean exchange, so nothing stray is left for the next command.
        """
        for attempt in range(attempts):
            self.port.write(bytes([STK_GET_SYNC, CRC_EOP]))
            reply = self._read(2, SYNC_WAIT_S if attempt else SYNC_FIRST_WAIT_S)
            if reply == bytes([STK_INSYNC, STK_OK]):
                time.sleep(0.01)
                self.port.reset_input_buffer()
                self.port.write(bytes([STK_GET_SYNC, CRC_EOP]))
                if self._read(2, SYNC_WAIT_S) == bytes([STK_INSYNC, STK_OK]):
                    return True
            self.port.reset_input_buffer()
        return False

    def connect(self, resets: int = 3) -> None:
        """Reset into the bootloader and sync, up to ``resets`` times.

        Raises
        ------
        NoSyncError
            The bootloader never answered (the message lists the usual causes).
        """
        for _ in range(resets):
            self.reset()
            if self.sync():
                return
        raise NoSyncError(
            f"no answer from a bootloader on {self.name} after {resets} resets: wrong port? "
            "is the board an Uno (Optiboot at 115,200 baud)? does another program (a notebook, "
            "the serial monitor) hold the port? Press the board's reset button and try again "
            "right after releasing it"
        )

    def read_signature(self) -> bytes:
        """The 3 signature bytes the bootloader reports."""
        return self.command(bytes([STK_READ_SIGN]), 3, what="the signature read (STK_READ_SIGN)")

    def check_signature(self) -> None:
        """Raise :class:`WrongChipError` unless the chip is :attr:`target`."""
        found = self.read_signature()
        expected = self.target.signature
        if found != expected:
            raise WrongChipError(
                f"the chip on {self.name} has signature {_hex(found)}, expected {_hex(expected)} "
                f"({self.target.name}, the Uno's): is the board an Uno? (1E 95 14 is an "
                "ATmega328, 1E 98 01 an ATmega2560)",
                found,
                expected,
            )

    def load_address(self, address: int) -> None:
        """Point the bootloader at byte ``address`` (sent as a word address, low byte first)."""
        if address % 2:
            raise ValueError(f"flash addresses are word aligned, got byte 0x{address:04X}")
        word = address // 2
        self.command(bytes([STK_LOAD_ADDRESS, word & 0xFF, word >> 8]),
                     what=f"LOAD_ADDRESS 0x{address:04X}")  # fmt: skip

    def write_page(self, address: int, data: bytes) -> None:
        """Erase and write the page at byte ``address`` with ``data`` (one whole page)."""
        if len(data) != self.target.page_size or address % self.target.page_size:
            raise ValueError(
                f"a page is {self.target.page_size} bytes at a multiple of it, "
                f"got {len(data)} bytes at 0x{address:04X}"
            )
        self.load_address(address)
        n = len(data)
        self.command(bytes([STK_PROG_PAGE, n >> 8, n & 0xFF, MEMTYPE_FLASH]) + bytes(data),
                     what=f"PROG_PAGE 0x{address:04X}")  # fmt: skip

    def read_page(self, address: int, n: int | None = None) -> bytes:
        """``n`` bytes of flash from byte ``address`` (default one page)."""
        n = self.target.page_size if n is None else int(n)
        self.load_address(address)
        return self.command(bytes([STK_READ_PAGE, n >> 8, n & 0xFF, MEMTYPE_FLASH]), n,
                            what=f"READ_PAGE 0x{address:04X}")  # fmt: skip

    def leave(self) -> None:
        """``STK_LEAVE_PROGMODE``: the bootloader resets the chip into the application."""
        self.command(bytes([STK_LEAVE_PROGMODE]), what="LEAVE_PROGMODE")

    def write_and_verify(self, pages: dict[int, bytes], progress: bool = True) -> None:
        """Write ``pages`` (byte address → page), then read each back and compare.

        Raises
        ------
        VerifyError
            A page read back differs (the message has the address and the bytes).
        """
        from tqdm.auto import tqdm

        ps = self.target.page_size
        with tqdm(total=2 * len(pages) * ps, unit="B", unit_scale=True, desc="writing",
                  disable=not progress, leave=False) as bar:  # fmt: skip
            for address, data in pages.items():
                self.write_page(address, data)
                bar.update(ps)
            bar.set_description("verifying")
            for address, data in pages.items():
                got = self.read_page(address)
                if got != data:
                    i = next(k for k in range(ps) if got[k] != data[k])
                    a, wrote, back = address + i, data[i : i + 8], got[i : i + 8]
                    raise VerifyError(
                        f"verify failed on {self.name} at 0x{a:04X}: wrote {_hex(wrote)}, "
                        f"read back {_hex(back)} (a worn or locked flash page, or another "
                        "program writing to the port); flash again",
                        a,
                        wrote,
                        back,
                    )
                bar.update(ps)


def program(port, hex_path: str | os.PathLike, *, target: Target = ATMEGA328P,
            progress: bool = True, name: str | None = None) -> FlashReport:  # fmt: skip
    """Write an Intel-hex file to the chip behind ``port`` through its bootloader.

    Parameters
    ----------
    port
        An open pyserial-like port at 115,200 baud (see the module docstring).
    hex_path : path
        The firmware (``sim.build_firmware(baud).with_suffix(".hex")``, or any .hex).
    target : Target
        The chip expected.
    progress : bool
        Show a progress bar (``tqdm``; a widget in a notebook).
    name : str, optional
        How errors name the port.

    Returns
    -------
    FlashReport
        Bytes, pages and wall time.

    Raises
    ------
    FlashError
        A bad hex file or one that does not fit below the bootloader (before the port is
        touched); :class:`NoSyncError`, :class:`WrongChipError`, :class:`VerifyError` and
        a lost session as they happen.
    """
    pages, n_bytes = read_hex(hex_path, target)
    client = Optiboot(port, target, name=name)
    t0 = time.monotonic()
    with _short_timeout(port):
        client.connect()
        client.command(bytes([STK_ENTER_PROGMODE]), what="ENTER_PROGMODE")
        try:
            client.check_signature()
            client.write_and_verify(pages, progress)
        finally:
            with contextlib.suppress(FlashError, OSError):
                client.leave()  # also after a failure: Optiboot would time out into the app
    return FlashReport(n_bytes, len(pages), time.monotonic() - t0, Path(hex_path))


@contextlib.contextmanager
def _short_timeout(port, timeout: float = 0.02):
    """Reads that return within ``timeout`` [s] (the client keeps its own deadlines)."""
    old = getattr(port, "timeout", None)
    port.timeout = timeout
    try:
        yield
    finally:
        port.timeout = old


__all__ = [
    "ATMEGA328P",
    "FlashError",
    "FlashReport",
    "NoSyncError",
    "Optiboot",
    "Target",
    "VerifyError",
    "WrongChipError",
    "program",
    "read_hex",
]
