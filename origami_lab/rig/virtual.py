"""What every serial line of the kit without a local port shares (``mock://``, ``replay://``,
``webserial://``, whose baud rate the browser sets).

A pyserial URL handler must answer the line controls and modem lines of a real port;
a line with nothing physical behind it has no baud rate to set, no DTR/RTS/break to
drive, nothing waiting to go out, and its modem lines always say "ready".
"""

from __future__ import annotations

from serial.serialutil import SerialBase


class VirtualLine(SerialBase):
    """A :class:`serial.SerialBase` whose line controls do nothing and are always ready."""

    def _reconfigure_port(self) -> None:
        """Baud rate and framing do not matter to a simulated line."""

    def _update_dtr_state(self) -> None:
        pass

    def _update_rts_state(self) -> None:
        pass

    def _update_break_state(self) -> None:
        pass

    @property
    def out_waiting(self) -> int:
        return 0

    @property
    def cts(self) -> bool:
        return True

    @property
    def dsr(self) -> bool:
        return True

    @property
    def ri(self) -> bool:
        return False

    @property
    def cd(self) -> bool:
        return True
