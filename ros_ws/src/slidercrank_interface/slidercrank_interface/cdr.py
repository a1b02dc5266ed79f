"""Pre-serialized CDR of the hot-path messages: the bytes rclpy's serializer writes.

At 1 kHz, building a message object and letting rclpy serialize it costs more than the rest of a
sample (docs/realtime.md); publishing ``bytes`` and reading the fields of a taken ``bytes`` skips
both. Each layout is one :class:`struct.Struct` of constants (encapsulation header, frame id,
joint names, sequence lengths), values and alignment padding. The output equals
:func:`rclpy.serialization.serialize_message` byte for byte except in the padding, which rclpy
leaves uninitialised (it varies from call to call: whatever its buffer held) and which is zero
here, as rclpy writes it into a fresh buffer (tests/core/test_cdr.py, for every message and for
NaN, ±inf, extreme stamps).

Decoding has a fast path only for the layout this project writes; anything else (another joint
order, extra joints, a frame id, big-endian CDR) returns ``None`` from the fast decoders and the
caller uses :func:`rclpy.serialization.deserialize_message`.

CDR (XCDR1, little endian, as Fast DDS writes it for ROS 2): a 4-byte encapsulation header, then
the fields, each aligned to its own size counted from the end of that header.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable

from slidercrank_interface.contract_qos import JOINT_NAMES, ROD_LOAD_FRAME

NS_PER_S = 1_000_000_000
_ENCAPSULATION = 4  # bytes before the CDR body; alignment counts from there
_CDR_LE = b"\x00\x01"  # encapsulation kind: plain CDR, little endian
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_VEC6 = struct.Struct("<6d")


def _align(offset: int, size: int) -> int:
    return offset + (-(offset - _ENCAPSULATION)) % size


def _stamp(ns: int) -> tuple[int, int]:
    sec, nanosec = divmod(ns, NS_PER_S)
    return sec, nanosec


def _string(text: str) -> bytes:
    raw = text.encode() + b"\0"
    return _U32.pack(len(raw)) + raw


class _Layout:
    """One message layout: constant spans, variable fields and alignment padding, in order.

    Built as one :class:`struct.Struct`: packing writes the constants and zero padding around
    the values, unpacking returns constants and values (padding is skipped, so a writer's
    padding bytes, whatever they hold, never matter).
    """

    def __init__(self) -> None:
        self._fmt = "<"
        self.size = 0
        self.constants: list[bytes] = []
        self.padding: list[int] = []  # byte offsets of the alignment padding
        self._field_index: list[int] = []
        self._constant_index: list[int] = []
        self._items = 0
        self.pack: Callable[..., bytes]  # pack(*values): the bytes of the fields in order

    def const(self, data: bytes) -> _Layout:
        self._fmt += f"{len(data)}s"
        self.constants.append(data)
        self._constant_index.append(self._items)
        self._items += 1
        self.size += len(data)
        return self

    def align(self, size: int) -> _Layout:
        pad = _align(self.size, size) - self.size
        if pad:
            self._fmt += f"{pad}x"
            self.padding.extend(range(self.size, self.size + pad))
            self.size += pad
        return self

    def field(self, code: str) -> _Layout:
        n = len(struct.unpack("<" + code, bytes(struct.calcsize("<" + code))))
        self.align(struct.calcsize("<" + code[-1]))
        self._fmt += code
        self._field_index.extend(range(self._items, self._items + n))
        self._items += n
        self.size += struct.calcsize("<" + code)
        return self

    def done(self) -> _Layout:
        self.struct = struct.Struct(self._fmt)
        assert self.struct.size == self.size
        self._constant_pairs = list(zip(self._constant_index, self.constants, strict=True))
        self._fields = operator.itemgetter(*self._field_index)
        # pack(v0, v1, ...) as one call of the struct with the constants in place (a loop
        # merging them per call cost as much as the packing).
        slots = sorted(
            [(i, f"c[{k}]") for k, i in enumerate(self._constant_index)]
            + [(i, f"v{k}") for k, i in enumerate(self._field_index)]
        )
        names = ", ".join(f"v{k}" for k in range(len(self._field_index)))
        source = f"def pack({names}):\n    return s({', '.join(arg for _, arg in slots)})\n"
        namespace: dict[str, object] = {"s": self.struct.pack, "c": tuple(self.constants)}
        exec(source, namespace)  # generated from the layout above, no outside input
        self.pack = namespace["pack"]  # type: ignore[assignment]
        return self

    def unpack(self, data: bytes) -> tuple[object, ...] | None:
        """The field values, or ``None`` when any constant part differs from the layout's."""
        if len(data) != self.size:
            return None
        values = self.struct.unpack(data)
        for i, constant in self._constant_pairs:
            if values[i] != constant:
                return None
        return self._fields(values)


_HEADER_LE = _CDR_LE + b"\x00\x00"


def _joint_state_layout() -> _Layout:
    n = len(JOINT_NAMES)
    layout = _Layout().const(_HEADER_LE).field("iI").const(_string("")).align(4)
    layout.const(_U32.pack(n))
    for name in JOINT_NAMES:
        layout.align(4).const(_string(name))
    for _ in range(3):  # position, velocity, effort: length, then the doubles
        layout.align(4).const(_U32.pack(n)).field(f"{n}d")
    return layout.done()


def _wrench_layout() -> _Layout:
    layout = _Layout().const(_HEADER_LE).field("iI").const(_string(ROD_LOAD_FRAME))
    return layout.field("6d").done()


def _command_layout() -> _Layout:
    layout = _Layout().const(_HEADER_LE).field("iI").const(_string(""))
    return layout.field("iI").field("Qd").done()


def _clock_layout() -> _Layout:
    return _Layout().const(_HEADER_LE).field("iI").done()


JOINT_STATE = _joint_state_layout()
WRENCH = _wrench_layout()
COMMAND = _command_layout()
CLOCK = _clock_layout()
# (module globals: the encoders below look them up once per call, not layout then attribute)
_pack_joint_state = JOINT_STATE.pack
_pack_wrench = WRENCH.pack
_pack_command = COMMAND.pack


# --- encoders -------------------------------------------------------------------------------------
def encode_joint_state(
    stamp_ns: int,
    position: tuple[float, float],
    velocity: tuple[float, float],
    effort: tuple[float, float],
) -> bytes:
    """``serialize_message`` of the plant's JointState (joints :data:`JOINT_NAMES`, frame "")."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _pack_joint_state(
        sec, nanosec, position[0], position[1], velocity[0], velocity[1], effort[0], effort[1]
    )


def encode_wrench(
    stamp_ns: int,
    force: tuple[float, float, float],
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0),
) -> bytes:
    """``serialize_message`` of the plant's WrenchStamped (frame :data:`ROD_LOAD_FRAME`)."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    return _pack_wrench(sec, nanosec, force[0], force[1], force[2], torque[0], torque[1], torque[2])


def encode_command(stamp_ns: int, sample_stamp_ns: int, sequence: int, force: float) -> bytes:
    """``serialize_message`` of an ActuatorCommand with an empty frame id."""
    sec, nanosec = divmod(stamp_ns, NS_PER_S)
    s_sec, s_nanosec = divmod(sample_stamp_ns, NS_PER_S)
    return _pack_command(sec, nanosec, s_sec, s_nanosec, sequence, force)


def encode_clock(ns: int) -> bytes:
    """``serialize_message`` of a ``rosgraph_msgs/Clock``."""
    return CLOCK.pack(*_stamp(ns))


# --- decoders -------------------------------------------------------------------------------------
def _little_endian(data: bytes) -> bool:
    return data[:2] == _CDR_LE


def decode_joint_state(data: bytes) -> tuple[int, tuple[float, ...]] | None:
    """Stamp [ns] and ``(pos0, pos1, vel0, vel1, eff0, eff1)`` of a JointState in this
    project's exact layout (joints in :data:`JOINT_NAMES` order, frame id "", two entries in
    every array); ``None`` for any other JointState (use the full decode)."""
    values = JOINT_STATE.unpack(data)
    if values is None:
        return None
    sec, nanosec = values[0], values[1]
    return sec * NS_PER_S + nanosec, values[2:]  # type: ignore[operator,return-value]


def _after_header(data: bytes) -> tuple[int, int]:
    """Stamp [ns] of a ``std_msgs/Header`` at the start of the body, and the offset after it."""
    sec, nanosec = _STAMP.unpack_from(data, _ENCAPSULATION)
    (length,) = _U32.unpack_from(data, _ENCAPSULATION + 8)
    return sec * NS_PER_S + nanosec, _ENCAPSULATION + 12 + length


def decode_wrench(data: bytes) -> tuple[int, tuple[float, ...]] | None:
    """Stamp [ns] and ``(fx, fy, fz, tx, ty, tz)`` of a little-endian WrenchStamped of any frame
    id; ``None`` when it is not little-endian CDR or too short."""
    if not _little_endian(data):
        return None
    try:
        stamp, off = _after_header(data)
        return stamp, _VEC6.unpack_from(data, _align(off, 8))
    except struct.error:
        return None


def decode_command(data: bytes) -> tuple[int, int, int, float] | None:
    """``(stamp_ns, sample_stamp_ns, sequence, force)`` of a little-endian ActuatorCommand of any
    frame id; ``None`` when it is not little-endian CDR or too short."""
    exact = COMMAND.unpack(data)  # the emulator's controller's layout (empty frame id): one call
    if exact is not None:
        sec, nanosec, s_sec, s_nanosec, sequence, force = exact
        return sec * NS_PER_S + nanosec, s_sec * NS_PER_S + s_nanosec, sequence, force  # type: ignore[operator,return-value]
    if not _little_endian(data):
        return None
    try:
        stamp, off = _after_header(data)
        off = _align(off, 4)
        sec, nanosec = _STAMP.unpack_from(data, off)
        (sequence, force) = struct.unpack_from("<Qd", data, _align(off + 8, 8))
    except struct.error:
        return None
    return stamp, sec * NS_PER_S + nanosec, sequence, force
