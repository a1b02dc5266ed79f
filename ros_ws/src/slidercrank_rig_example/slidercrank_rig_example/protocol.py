"""The device protocol: small binary frames over UDP, pure Python (no rclpy, no sockets).

One frame per datagram, little-endian::

    magic u16 | version u8 | type u8 | seq u32 | length u16 | payload (length bytes) | crc32 u32

``seq`` counts the sender's frames (mod 2**32), so the receiver sees lost and reordered frames
(:class:`SequenceCounter`); the CRC-32 (IEEE 802.3, :func:`zlib.crc32`) covers header and
payload, so a corrupted frame is refused (:class:`FrameError`), never decoded. The payload of
each type is one :class:`typing.NamedTuple` below (fields in SI units); the frame table is in
docs/rig-example.md.
"""

from __future__ import annotations

import struct
import zlib
from enum import IntEnum
from typing import NamedTuple

MAGIC = 0x5243  # "CR" on the wire (little-endian 0x43 0x52)
VERSION = 1
_HEADER = struct.Struct("<HBBIH")
_CRC = struct.Struct("<I")
HEADER_SIZE = _HEADER.size
CRC_SIZE = _CRC.size
MAX_FRAME = 512  # largest frame of this protocol [bytes]; a receive buffer of this size holds any
SEQ_MOD = 1 << 32


class FrameType(IntEnum):
    """Frame types; "host" is the driver, "device" the drive + encoders + load cell."""

    CONNECT = 1  # host -> device: take me as the peer; answered by HELLO
    HELLO = 2  # device -> host: the device's clock and watchdog
    CONTROLWORD = 3  # host -> device: CiA 402 controlword; answered by STATUSWORD
    STATUSWORD = 4  # device -> host: CiA 402 statusword and error code
    FORCE = 5  # host -> device: actuator force set-point (lockstep: one step per frame)
    SAMPLE = 6  # device -> host: one sample of the encoders and the load cell
    READ = 7  # host -> device: send the current sample (lockstep: without stepping)
    RESET = 8  # host -> device: put the mechanism at an angle; answered by ACK
    INJECT = 9  # test -> device: inject a fault; answered by ACK (before it takes effect)
    ACK = 10  # device -> host: a RESET or INJECT done (ok) or refused
    CLOSE = 11  # either way: the sender closes the connection
    QUERY = 12  # host -> device: the drive's state and fault; answered by STATUSWORD


class Connect(NamedTuple):
    """CONNECT: no fields."""


class Hello(NamedTuple):
    """HELLO: the device's sample period [ns], watchdog [ns] (0: off), clock (1: lockstep),
    CiA 402 statusword and error code."""

    period_ns: int
    watchdog_ns: int
    lockstep: int
    statusword: int
    error_code: int


class ControlWord(NamedTuple):
    """CONTROLWORD: the CiA 402 controlword (object 0x6040)."""

    controlword: int


class StatusWord(NamedTuple):
    """STATUSWORD: the CiA 402 statusword (0x6041) and error code (0x603F, 0: none)."""

    statusword: int
    error_code: int


class Force(NamedTuple):
    """FORCE: the force to apply on the slider [N]."""

    force: float


class SampleFrame(NamedTuple):
    """SAMPLE: sample ``k`` of the device's clock (from 0 at its start), SI units, and its state.

    ``force`` is the force applied over the step that ended at this sample [N].
    """

    k: int
    theta: float
    theta_dot: float
    x_p: float
    v_p: float
    rod_load_x: float
    rod_load_y: float
    force: float
    statusword: int
    error_code: int


class Read(NamedTuple):
    """READ: no fields."""


class Reset(NamedTuple):
    """RESET: the crank angle [rad] and speed [rad/s] to put the mechanism at."""

    theta0: float
    theta_dot0: float


class InjectKind(IntEnum):
    """What an INJECT frame asks the device to do (tests of the driver's fault paths)."""

    FAULT = 1  # enter FAULT with ``code`` as the error code
    SILENT = 2  # send nothing and read nothing for ``duration_ms`` (0: for ever)
    CLOSE = 3  # send CLOSE, close the socket and end the process


class Inject(NamedTuple):
    """INJECT: the fault to inject, its error code (FAULT) and duration [ms] (SILENT)."""

    kind: int
    code: int
    duration_ms: int


class Ack(NamedTuple):
    """ACK: the type and ``seq`` of the request answered, 1 done / 0 refused, and the reason."""

    request: int
    request_seq: int
    ok: int
    reason: int


class Close(NamedTuple):
    """CLOSE: no fields."""


class Query(NamedTuple):
    """QUERY: no fields."""


Payload = (
    Connect
    | Hello
    | ControlWord
    | StatusWord
    | Force
    | SampleFrame
    | Read
    | Reset
    | Inject
    | Ack
    | Close
    | Query
)

_LAYOUT: dict[FrameType, tuple[type[tuple[object, ...]], struct.Struct]] = {
    FrameType.CONNECT: (Connect, struct.Struct("<")),
    FrameType.HELLO: (Hello, struct.Struct("<IIBHH")),
    FrameType.CONTROLWORD: (ControlWord, struct.Struct("<H")),
    FrameType.STATUSWORD: (StatusWord, struct.Struct("<HH")),
    FrameType.FORCE: (Force, struct.Struct("<d")),
    FrameType.SAMPLE: (SampleFrame, struct.Struct("<Q7dHH")),
    FrameType.READ: (Read, struct.Struct("<")),
    FrameType.RESET: (Reset, struct.Struct("<dd")),
    FrameType.INJECT: (Inject, struct.Struct("<BHI")),
    FrameType.ACK: (Ack, struct.Struct("<BIBB")),
    FrameType.CLOSE: (Close, struct.Struct("<")),
    FrameType.QUERY: (Query, struct.Struct("<")),
}
_TYPE_OF: dict[type, FrameType] = {cls: t for t, (cls, _) in _LAYOUT.items()}


class FrameError(ValueError):
    """A datagram that is not a valid frame of this protocol (the message says what is wrong)."""


def encode(payload: Payload, seq: int) -> bytes:
    """The frame carrying ``payload`` as the sender's frame number ``seq``.

    :raises FrameError: a field does not fit its wire type (e.g. a negative counter).
    """
    ftype = _TYPE_OF[type(payload)]
    body_struct = _LAYOUT[ftype][1]
    try:
        body = body_struct.pack(*payload)
        head = _HEADER.pack(MAGIC, VERSION, ftype, seq % SEQ_MOD, body_struct.size)
    except struct.error as exc:
        raise FrameError(f"{ftype.name} {payload!r}: {exc}") from exc
    frame = head + body
    return frame + _CRC.pack(zlib.crc32(frame))


def decode(data: bytes) -> tuple[int, Payload]:
    """``(seq, payload)`` of one frame.

    :raises FrameError: too short, wrong magic or version, unknown type, wrong length or CRC.
    """
    if len(data) < HEADER_SIZE + CRC_SIZE:
        raise FrameError(f"{len(data)} bytes: shorter than a header and a CRC")
    magic, version, ftype, seq, length = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise FrameError(f"magic 0x{magic:04x}, expected 0x{MAGIC:04x}: not of this protocol")
    if len(data) != HEADER_SIZE + length + CRC_SIZE:
        raise FrameError(
            f"{len(data)} bytes, the header announces {HEADER_SIZE + length + CRC_SIZE}"
        )
    (crc,) = _CRC.unpack_from(data, HEADER_SIZE + length)
    if crc != zlib.crc32(memoryview(data)[: HEADER_SIZE + length]):
        raise FrameError(f"CRC mismatch in frame seq {seq} (corrupted on the way)")
    if version != VERSION:
        raise FrameError(f"protocol version {version}, this side speaks {VERSION}")
    try:
        cls, body = _LAYOUT[FrameType(ftype)]
    except ValueError:
        raise FrameError(f"unknown frame type {ftype}") from None
    if length != body.size:
        raise FrameError(f"{FrameType(ftype).name} payload of {length} bytes, expected {body.size}")
    return seq, cls._make(body.unpack_from(data, HEADER_SIZE))  # type: ignore[attr-defined]


class SequenceCounter:
    """The receiver's view of one sender's ``seq``: frames lost and frames out of order.

    A frame more than one ahead of the last counts the frames skipped as lost; a frame at or
    behind the last (a duplicate or a late one) counts as out of order and is reported so the
    caller can drop it. Arithmetic is mod 2**32 (a sequence wraps after 49 days at 1 kHz).
    """

    def __init__(self) -> None:
        self.last: int | None = None
        self.received = 0
        self.lost = 0
        self.out_of_order = 0

    def take(self, seq: int) -> bool:
        """Count frame ``seq``; True when it is new (after the last), False when it is stale."""
        self.received += 1
        if self.last is None:
            self.last = seq
            return True
        ahead = (seq - self.last) % SEQ_MOD
        if ahead == 0 or ahead >= SEQ_MOD // 2:
            self.out_of_order += 1
            return False
        self.lost += ahead - 1
        self.last = seq
        return True

    def restart(self) -> None:
        """Forget the sender (a new connection numbers its frames afresh)."""
        self.last = None
