"""The link between a PC and a rig, byte for byte as ``docs/protocol.md`` specifies it.

A frame is ``kind (u8) | seq (u16) | payload | crc (u16)``, little-endian, the CRC-16/CCITT-FALSE (polynomial
0x1021, initial 0xFFFF, no reflection, no final XOR) of everything before it, COBS-encoded and ended by one zero
byte: a zero never occurs inside a frame, so a receiver that starts mid-stream finds the next frame's start at the
next zero. Over UDP one datagram carries one frame, encoded the same way.

The PC paces the loop: at each period's deadline it asks for a reading (:data:`SAMPLE`), the rig latches its encoders
and answers (:data:`READING`, the same ``seq``), and the PC answers that with the command (:data:`COMMAND`, the same
``seq``), which the rig applies at once and holds until the next. The PC's clock alone keeps time; the rig needs no
timer in this mode, only a watchdog.
"""

from __future__ import annotations

import math
import struct
from binascii import crc_hqx
from dataclasses import dataclass
from typing import ClassVar

from cobs import cobs

from invpend.errors import InvalidValue

__all__ = ["COMMAND", "COMMAND_UNITS", "FLAGS", "HEARTBEAT", "HELLO", "HELLO_REQUEST", "MODES", "PROTOCOL_VERSION",
           "READING", "SAMPLE", "Command", "Frame", "FrameError", "Heartbeat", "Hello", "HelloRequest", "Reading",
           "Sample", "StreamDecoder", "decode", "encode"]

PROTOCOL_VERSION = 1
"""The version a rig's hello states; a PC refuses a rig of another."""

HELLO_REQUEST, HELLO, SAMPLE, READING, COMMAND, HEARTBEAT = 0x01, 0x81, 0x02, 0x82, 0x03, 0x04
"""The frames' kinds: PC to rig below 0x80, rig to PC from 0x80 (a heartbeat goes either way and is echoed)."""

COMMAND_UNITS = ("N", "V", "duty")
"""The units a rig is commanded in, by their code in the hello (0, 1, 2)."""
MODES = ("PC", "on-board")
"""Who runs the controller, by its code in the hello (0, 1)."""

FLAGS = {"end_low": 0x01, "end_high": 0x02, "fault": 0x04, "enabled": 0x08, "watchdog": 0x10}
"""A reading's flags: the end switch at the rail's negative and positive ends, a fault of the rig's (its driver's
over-current, an emergency stop), the motor enabled, and the rig's watchdog having fired (no command within two
periods: the rig zeroed the motor and disabled itself)."""

MAX_FRAME = 64
"""No frame is longer, COBS and delimiter included: a receiver drops anything longer as noise."""


class FrameError(InvalidValue):
    """A frame that cannot be read: bad COBS, a CRC that does not match, an unknown kind or a wrong length."""


@dataclass(frozen=True)
class Frame:
    """A frame's fields; each subclass is one kind with its payload's layout (``struct``, little-endian)."""

    seq: int
    kind: ClassVar[int] = -1
    layout: ClassVar[str] = ""

    def payload(self) -> tuple:
        return ()


@dataclass(frozen=True)
class HelloRequest(Frame):
    """PC to rig: who are you? ``version``: the protocol the PC speaks. The rig answers :class:`Hello` and disables
    its motor (a new session starts disabled)."""

    version: int = PROTOCOL_VERSION
    kind: ClassVar[int] = HELLO_REQUEST
    layout: ClassVar[str] = "<B"

    def payload(self) -> tuple:
        return (self.version,)


@dataclass(frozen=True)
class Hello(Frame):
    """Rig to PC: what the rig is."""

    version: int = PROTOCOL_VERSION
    """The protocol the rig speaks."""
    period: float = 0.02
    """Its control period in s (sent in whole microseconds)."""
    x_counts_per_m: float = 1e6
    """The cart's encoder in counts per metre, its sign the direction of +x (a rig that measures x otherwise sends
    it in counts of its choice: 1e6 a metre, say)."""
    theta_counts_per_rev: float = 4096.0
    """The pole's encoder in counts per revolution, its sign the direction of +theta."""
    theta_at_zero: float = math.pi
    """The angle (rad, 0 upright) at which the pole's encoder reads 0: pi for a rig zeroed hanging at power-up."""
    command_unit: str = "N"
    """What a command's value is in (:data:`COMMAND_UNITS`)."""
    command_limit: float = 1.0
    """The largest command the rig takes, in its unit; it clips beyond."""
    mode: int = 0
    """:data:`MODES`: 0, the PC runs the controller; 1, the rig runs its own (on-board) and the PC arms it."""
    kind: ClassVar[int] = HELLO
    layout: ClassVar[str] = "<BIfffBfB"

    def payload(self) -> tuple:
        return (self.version, int(round(self.period * 1e6)), self.x_counts_per_m, self.theta_counts_per_rev,
                self.theta_at_zero, COMMAND_UNITS.index(self.command_unit), self.command_limit, self.mode)

    @classmethod
    def unpack(cls, seq: int, fields: tuple) -> Hello:
        version, period_us, xc, tc, zero, unit, limit, mode = fields
        if unit >= len(COMMAND_UNITS):
            raise FrameError(f"hello: unknown command unit {unit}")
        return cls(seq, version, period_us * 1e-6, xc, tc, zero, COMMAND_UNITS[unit], limit, mode)

    def position(self, reading: Reading) -> tuple[float, float]:
        """(x in m, theta in rad, 0 upright) of a reading from this rig."""
        return (reading.x / self.x_counts_per_m,
                self.theta_at_zero + 2 * math.pi * reading.theta / self.theta_counts_per_rev)


@dataclass(frozen=True)
class Sample(Frame):
    """PC to rig: latch the encoders now and send a :class:`Reading` with this ``seq``."""

    kind: ClassVar[int] = SAMPLE


@dataclass(frozen=True)
class Reading(Frame):
    """Rig to PC, answering :class:`Sample` ``seq``."""

    time_us: int = 0
    """The rig's clock at the latch, in microseconds (wrapping at 2**32)."""
    x: int = 0
    """The cart's encoder count (:attr:`Hello.x_counts_per_m`)."""
    theta: int = 0
    """The pole's encoder count (:attr:`Hello.theta_counts_per_rev`, from :attr:`Hello.theta_at_zero`)."""
    flags: int = 0
    """:data:`FLAGS`."""
    kind: ClassVar[int] = READING
    layout: ClassVar[str] = "<IiiB"

    def payload(self) -> tuple:
        return (self.time_us & 0xFFFFFFFF, self.x, self.theta, self.flags)

    def flag(self, name: str) -> bool:
        return bool(self.flags & FLAGS[name])


@dataclass(frozen=True)
class Command(Frame):
    """PC to rig: apply ``value`` (the rig's unit, clipped to its limit by the rig too) from now on, the motor
    enabled if ``enable``; ``seq`` is the reading it answers. A command with ``enable`` false zeroes the motor and
    disables it: the PC's every way out sends one."""

    value: float = 0.0
    enable: bool = False
    kind: ClassVar[int] = COMMAND
    layout: ClassVar[str] = "<fB"

    def payload(self) -> tuple:
        return (self.value, int(bool(self.enable)))


@dataclass(frozen=True)
class Heartbeat(Frame):
    """Either way: a keep-alive, echoed with the same ``seq`` (the link's round trip while the loop is idle)."""

    kind: ClassVar[int] = HEARTBEAT


KINDS: dict[int, type[Frame]] = {cls.kind: cls for cls in (HelloRequest, Hello, Sample, Reading, Command, Heartbeat)}


def encode(frame: Frame) -> bytes:
    """The bytes on the wire: COBS of kind, seq, payload and CRC, then a zero."""
    body = struct.pack("<BH", frame.kind, frame.seq & 0xFFFF) + struct.pack(frame.layout, *frame.payload())
    return cobs.encode(body + struct.pack("<H", crc_hqx(body, 0xFFFF))) + b"\x00"


def decode(data: bytes) -> Frame:
    """The frame of one wire chunk (with or without its closing zero); :class:`FrameError` for anything else."""
    data = data.rstrip(b"\x00") if data.endswith(b"\x00") else data
    try:
        raw = cobs.decode(data)
    except cobs.DecodeError as e:
        raise FrameError(f"not a COBS frame: {e}") from None
    if len(raw) < 5:
        raise FrameError(f"a frame of {len(raw)} bytes is too short")
    body, (crc,) = raw[:-2], struct.unpack("<H", raw[-2:])
    if crc_hqx(body, 0xFFFF) != crc:
        raise FrameError("CRC mismatch")
    kind, seq = struct.unpack("<BH", body[:3])
    if kind not in KINDS:
        raise FrameError(f"unknown frame kind 0x{kind:02x}")
    cls = KINDS[kind]
    if len(body) - 3 != struct.calcsize(cls.layout):
        raise FrameError(f"frame kind 0x{kind:02x}: {len(body) - 3} payload bytes, expected "
                         f"{struct.calcsize(cls.layout)}")
    fields = struct.unpack(cls.layout, body[3:])
    if cls is Hello:
        return Hello.unpack(seq, fields)
    if cls is Command:
        return Command(seq, fields[0], bool(fields[1]))
    return cls(seq, *fields)


class StreamDecoder:
    """Frames out of a byte stream (a serial port): bytes in, whole frames out, noise and broken frames counted and
    skipped up to the next zero."""

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.errors = 0

    def feed(self, data: bytes) -> list[Frame]:
        self._buffer.extend(data)
        frames: list[Frame] = []
        while True:
            end = self._buffer.find(b"\x00")
            if end < 0:
                if len(self._buffer) > MAX_FRAME:
                    self._buffer.clear()
                    self.errors += 1
                return frames
            chunk = bytes(self._buffer[:end])
            del self._buffer[:end + 1]
            if not chunk:
                continue
            try:
                frames.append(decode(chunk))
            except FrameError:
                self.errors += 1
