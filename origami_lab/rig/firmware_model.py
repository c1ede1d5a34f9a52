"""What the rig's firmware does, in Python: the behaviour ``origami_rig.ino`` must match.

The mock (:mod:`origami_lab.rig.protocol_mock`) runs this model against the plant; the
Arduino sketch implements the same rules in C on :file:`protocol.h`:

- at boot, send a delimiter byte (it ends a frame the reset cut short) and HELLO
  (firmware name and version, protocol version, board id, ADC bits and reference, the
  readout chain, the channel count, rate limits);
- on STREAM(enable, rate), sample every channel (A0–A2 on the Uno) every 1/rate s on a
  timer and send SAMPLE;
  a rate outside [RATE_MIN_HZ, rate_max_hz(baud)] is refused with ERROR(BAD_RATE);
- on SET_MOTORS, drive the motors; a duty beyond ±DUTY_FULL_SCALE is refused with
  ERROR(BAD_DUTY); any valid frame feeds the watchdog;
- the watchdog: no valid frame for WATCHDOG_MS stops every motor and raises
  FLAG_WATCHDOG until the next SET_MOTORS;
- travel limits: a motor driving into the end-stop its tendon has reached is held at
  zero (the command is kept, the applied duty is 0); FLAG_LIMIT_i is up while tendon i
  sits on either end-stop;
- the serial line is the bottleneck: a SAMPLE that does not fit in the 64-byte transmit
  buffer (bytes still waiting to go out at the baud rate) is skipped and the next one
  carries FLAG_OVERRUN;
- frames that fail COBS or CRC are dropped silently; well-formed frames it cannot use
  get ERROR(code, type).
"""

from __future__ import annotations

import functools
import math

from origami_lab.rig import wire
from origami_lab.rig.plant import Plant

FIRMWARE_NAME = "origami_rig"
FIRMWARE_VERSION = (0, 1, 0)
ADC_BITS = 10
ADC_REF_MV = 5000
RATE_MIN_HZ = 1


def rate_max_hz(baudrate: int, n_channels: int = wire.N_CHANNELS) -> int:
    """Highest stream rate [Hz] the firmware accepts at ``baudrate``, as the sketch does.

    With 3 channels, 400 Hz at 115,200 baud (the line carries 443 SAMPLE frames/s) and
    1,500 Hz at 1,000,000 baud (the processor, not the line, is then the limit; measured
    on the simulated ATmega328P by benchmarks/firmware.py). A frame of n channels is
    14 + 4n bytes, so both scale by 26 / (14 + 4n), rounded down to 10 Hz: 270 Hz and
    1,020 Hz for the Mega's 6 channels.
    """
    base = 1500 if baudrate >= 1_000_000 else 400
    return base * wire.frame_size("SAMPLE", 3) // wire.frame_size("SAMPLE", n_channels) // 10 * 10


SAMPLE_BYTES = wire.frame_size("SAMPLE")
"""Bytes of a 3-channel SAMPLE frame; :attr:`FirmwareModel.sample_bytes` is the board's."""
TX_BUFFER = 64
"""Bytes the Uno's core buffers for sending (HardwareSerial's SERIAL_TX_BUFFER_SIZE)."""


class FirmwareModel:
    """The firmware's state machine over simulated time.

    Parameters
    ----------
    plant : Plant
        What the motor outputs drive and the ADC reads.
    board_id : int
        Reported in HELLO.
    baudrate : int
        Serial speed [bit/s]; with 10 bits per byte it bounds the frames per second.
    chain : str
        The readout circuit HELLO declares (a key of :data:`wire.CHAINS`).
    fw_version : (int, int, int)
        The version HELLO reports, default :data:`FIRMWARE_VERSION` (another one plays
        a board flashed with an older kit).

    The channel count is the plant's (``plant.n_tendons``).
    """

    def __init__(self, plant: Plant, board_id: int = 0x0A1B2C3D, baudrate: int = 115200,
                 chain: str = "paper",
                 fw_version: tuple[int, int, int] = FIRMWARE_VERSION) -> None:  # fmt: skip
        self.plant = plant
        self.fw_version = tuple(fw_version)
        self.n_channels = plant.n_tendons
        self.chain = wire.CHAINS[chain]
        self.sample_bytes = wire.frame_size("SAMPLE", self.n_channels)
        self._limit_flags = wire.FLAG_LIMITS[: self.n_channels]
        self.board_id = board_id & 0xFFFFFFFF
        self.byte_time = 10.0 / baudrate
        self.rate_max_hz = rate_max_hz(baudrate, self.n_channels)
        self._reset()

    def _reset(self) -> None:
        self.t = 0.0  # board time since boot [s]
        self.seq = 0
        # the board takes host frames as they come
        self.decoder = wire.Decoder(check=False, n_channels=self.n_channels)
        self.commanded: tuple[int, ...] = (0,) * self.n_channels
        self.streaming = False
        self.rate_hz = 0
        self._next_sample = math.inf
        self._k = 0
        self._t_stream0 = 0.0
        self._last_rx = 0.0
        self._watchdog = False
        self._overrun = False
        self._tx_free = 0.0
        self.samples_sent = 0
        """SAMPLE frames put on the wire since boot (those the TX buffer had room for)."""

    # ------------------------------------------------------------------ frames out

    def _send(self, name: str, **fields) -> bytes:
        frame = wire.encode(name, self.seq, **fields)
        self.seq = (self.seq + 1) & 0xFFFF
        self._tx_free = max(self._tx_free, self.t) + len(frame) * self.byte_time
        return frame

    def hello(self) -> bytes:
        """The HELLO frame."""
        return self._send(
            "HELLO",
            firmware=FIRMWARE_NAME,
            fw_version=self.fw_version,
            protocol=wire.PROTOCOL_VERSION,
            board_id=self.board_id,
            adc_bits=ADC_BITS,
            adc_ref_mv=ADC_REF_MV,
            chain=self.chain,
            n_channels=self.n_channels,
            rate_min_hz=RATE_MIN_HZ,
            rate_max_hz=self.rate_max_hz,
        )

    def boot(self) -> bytes:
        """Power-on: motors off, not streaming, one delimiter byte (it ends a frame that
        the reset cut short on the way out), then HELLO."""
        self._reset()
        self._tx_free = max(self._tx_free, self.t) + self.byte_time
        return b"\x00" + self.hello()

    # ------------------------------------------------------------------- frames in

    def receive(self, data: bytes) -> bytes:
        """Handle bytes from the host at the current time; return the board's answers."""
        out = self.decoder.feed(data)
        replies = [
            self._send("ERROR", code=wire.ERRORS[why][0], offending_type=typ)
            for why, typ in out.rejected
        ]
        for msg in out.messages:
            self._last_rx = self.t
            replies.append(self._handle(msg))
        for _ in out.samples:  # a board-to-host message sent to the board
            replies.append(self._error("UNKNOWN_TYPE", "SAMPLE"))
        return b"".join(replies)

    def _handle(self, msg: wire.Message) -> bytes:
        f = msg.fields
        if msg.name == "SET_MOTORS":
            duties = tuple(f["duties"])
            if max(map(abs, duties)) > wire.DUTY_FULL_SCALE:
                return self._error("BAD_DUTY", msg.name)
            self.commanded = duties
            self._watchdog = False
        elif msg.name == "STOP_ALL":
            self.commanded = (0,) * self.n_channels
        elif msg.name == "STREAM":
            if not f["enable"]:
                self.streaming, self._next_sample = False, math.inf
            elif not RATE_MIN_HZ <= f["rate_hz"] <= self.rate_max_hz:
                return self._error("BAD_RATE", msg.name)
            else:
                self.streaming, self.rate_hz = True, f["rate_hz"]
                self._t_stream0, self._k = self.t, 0
                self._next_sample = self.t
        elif msg.name == "PING":
            return self._send("PONG", token=f["token"], t_us=self._t_us())
        elif msg.name == "GET_HELLO":
            return self.hello()
        else:  # a board-to-host message sent to the board
            return self._error("UNKNOWN_TYPE", msg.name)
        return b""

    def _error(self, why: str, name: str) -> bytes:
        return self._send(
            "ERROR", code=wire.ERRORS[why][0], offending_type=wire.MESSAGES[name].code
        )

    # ------------------------------------------------------------------------ time

    def _t_us(self) -> int:
        return round(self.t * 1e6) & 0xFFFFFFFF

    def applied(self, lim: list[int] | None = None) -> tuple[int, ...]:
        """Duties [1/DUTY_FULL_SCALE] on the motor pins now: the command less the end-stops.

        ``lim`` is :meth:`Plant.limit_list` if the caller has it already.
        """
        cmd = self.commanded
        if not any(cmd):
            return cmd
        lim = self.plant.limit_list() if lim is None else lim
        if not any(lim):  # no tendon on an end-stop
            return cmd
        return tuple(0 if c * s > 0 else c for c, s in zip(cmd, lim, strict=True))

    def next_event(self, n: int = 1) -> float:
        """Board time of the ``n``-th next frame the firmware will send on its own [s].

        The same expression :meth:`_sample` uses, so advancing exactly to it lands on
        the sample rather than a rounding error short of it.
        """
        if n == 1 or not self.streaming:
            return self._next_sample
        return self._t_stream0 + (self._k + n - 1) / self.rate_hz

    def run_until(self, t_end: float) -> bytes:
        """Advance the plant and the firmware to board time ``t_end`` [s]; return frames sent."""
        out = []
        while True:
            while self.t >= self._next_sample:
                out.append(self._sample())
            if self.t >= t_end:
                return b"".join(out)
            duty = self._duty_fraction(self.applied())
            t_next = min(t_end, self._next_sample, self.t + self.plant.time_to_limits(duty=duty))
            bite = self._last_rx + wire.WATCHDOG_MS * 1e-3
            # (only a running motor has a watchdog to wait for; a bite that rounds onto
            # self.t is due now, not a step of zero that would never end)
            if any(self.commanded) and bite > self.t:
                t_next = min(t_next, bite)
            self.plant.step(t_next - self.t, duty)
            self.t = t_next
            self._check_watchdog()

    @staticmethod
    @functools.lru_cache(maxsize=64)
    def _duty_fraction(applied: tuple[int, ...]) -> tuple[float, ...]:
        """Duties on the pins as fractions of full scale (cached: they change rarely)."""
        return tuple(c / wire.DUTY_FULL_SCALE for c in applied)

    def _check_watchdog(self) -> None:
        if self.t - self._last_rx >= wire.WATCHDOG_MS * 1e-3 - 1e-12 and any(self.commanded):
            self.commanded = (0,) * self.n_channels
            self._watchdog = True

    def _sample(self) -> bytes:
        self._k += 1
        self._next_sample = self._t_stream0 + self._k / self.rate_hz
        queued = (self._tx_free - self.t) / self.byte_time  # bytes still in the TX buffer
        if queued + self.sample_bytes > TX_BUFFER:
            self._overrun = True
            return b""
        lim = self.plant.limit_list()
        flags = (wire.FLAG_WATCHDOG if self._watchdog else 0) | (
            wire.FLAG_OVERRUN if self._overrun else 0
        )
        for flag, on in zip(self._limit_flags, lim, strict=True):
            if on:
                flags |= flag
        self._overrun = False
        frame = wire.encode_sample(
            self.seq, self._t_us(), self.plant.count_list(), self.applied(lim), flags
        )
        self.samples_sent += 1
        self.seq = (self.seq + 1) & 0xFFFF
        self._tx_free = max(self._tx_free, self.t) + len(frame) * self.byte_time
        return frame
