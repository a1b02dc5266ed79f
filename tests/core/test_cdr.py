"""Core tier: the hot-path CDR codec writes exactly rclpy's bytes and reads them back."""

from __future__ import annotations

import math
import struct

import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_interface import cdr
from slidercrank_interface.contract_qos import JOINT_NAMES, ROD_LOAD_FRAME
from slidercrank_interface.sample import Sample
from slidercrank_interface.sample_msgs import ns_from_time, sample_to_msgs, time_from_ns
from slidercrank_msgs.msg import ActuatorCommand

ODD = [0.0, -0.0, 1.0, -1.5e-300, 5e-324, 1.7976931348623157e308, math.nan, math.inf, -math.inf]
# int32 seconds: the extremes a builtin_interfaces/Time can hold, negative ones included.
STAMPS_NS = [
    0,
    1,
    999_999_999,
    1_000_000_000,
    1_765_000_000_123_456_789,
    (2**31 - 1) * cdr.NS_PER_S + 999_999_999,
    -1,
    -(2**31) * cdr.NS_PER_S,
]


def _same_bytes(layout: cdr._Layout, ours: bytes, rclpy_bytes: bytes) -> bool:
    """Equal except in the alignment padding (rclpy leaves it uninitialised; ours is zero)."""
    assert len(ours) == len(rclpy_bytes) == layout.size
    assert all(ours[i] == 0 for i in layout.padding)
    pad = set(layout.padding)
    return all(
        a == b for i, (a, b) in enumerate(zip(ours, rclpy_bytes, strict=True)) if i not in pad
    )


def test_padding_is_only_where_cdr_aligns() -> None:
    # The 3 bytes after the empty frame id and after the last joint name, and 4 before each
    # array of doubles; 3 after the command's empty frame id, 1 after the wrench's.
    assert cdr.JOINT_STATE.padding == [
        *(17, 18, 19, 57, 58, 59),
        *(64, 65, 66, 67, 88, 89, 90, 91, 112, 113, 114, 115),
    ]
    assert cdr.COMMAND.padding == [17, 18, 19]
    assert cdr.WRENCH.padding == [27] and cdr.CLOCK.padding == []


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or (
        a == b and math.copysign(1, a) == math.copysign(1, b)
    )


def _values(i: int) -> list[float]:
    return [ODD[(i + j) % len(ODD)] for j in range(6)]


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
@pytest.mark.parametrize("i", range(len(ODD)))
def test_joint_state_bytes_equal_rclpy(stamp_ns: int, i: int) -> None:
    p0, p1, v0, v1, e0, e1 = _values(i)
    js = JointState(name=list(JOINT_NAMES), position=[p0, p1], velocity=[v0, v1], effort=[e0, e1])
    js.header.stamp = time_from_ns(stamp_ns)
    data = cdr.encode_joint_state(stamp_ns, (p0, p1), (v0, v1), (e0, e1))
    assert _same_bytes(cdr.JOINT_STATE, data, serialize_message(js))
    assert_joint_state_equal(deserialize_message(data, JointState), js)
    stamp, values = cdr.decode_joint_state(data)
    assert stamp == stamp_ns
    assert all(_same(a, b) for a, b in zip(values, (p0, p1, v0, v1, e0, e1), strict=True))


def test_the_plant_sample_layout_is_sample_to_msgs() -> None:
    s = Sample(0.1, 0.2, -0.3, 0.004, -0.05, 1.25, -2.5, 3.75)
    js, wrench = sample_to_msgs(s, 123_456_789_000)
    data = cdr.encode_joint_state(
        123_456_789_000, (s.theta, s.x_p), (s.theta_dot, s.v_p), (0.0, s.force)
    )
    assert _same_bytes(cdr.JOINT_STATE, data, serialize_message(js))
    data = cdr.encode_wrench(123_456_789_000, (s.rod_load_x, s.rod_load_y, 0.0))
    assert _same_bytes(cdr.WRENCH, data, serialize_message(wrench))


@pytest.mark.parametrize(
    "change",
    [
        dict(name=["piston_joint", "crank_joint"]),  # other order
        dict(name=["crank_joint", "piston_joint", "other"], position=[1.0] * 3, velocity=[1.0] * 3),
        dict(name=["crank_joint", "piston_jointX"]),  # another name of the same length + 1
        dict(name=["crank_joint", "piston_joinT"]),  # another name of the same length
        dict(effort=[]),  # effort is optional in a JointState
        dict(position=[1.0, 2.0, 3.0], velocity=[1.0], effort=[1.0, 2.0]),  # same total length
        dict(frame_id="base"),
    ],
)
def test_any_other_joint_state_layout_is_left_to_the_full_decode(change: dict) -> None:
    frame = change.pop("frame_id", "")
    fields = dict(
        name=list(JOINT_NAMES), position=[1.0, 2.0], velocity=[3.0, 4.0], effort=[5.0, 6.0]
    )
    fields.update(change)
    js = JointState(**fields)
    js.header.frame_id = frame
    js.header.stamp = Time(sec=3, nanosec=4)
    assert cdr.decode_joint_state(serialize_message(js)) is None


def test_a_truncated_or_big_endian_joint_state_is_not_decoded_fast() -> None:
    data = cdr.encode_joint_state(5, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0))
    assert cdr.decode_joint_state(data[:-8]) is None
    assert cdr.decode_joint_state(b"\x00\x00" + data[2:]) is None  # big-endian header


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
@pytest.mark.parametrize("i", range(len(ODD)))
def test_wrench_bytes_equal_rclpy(stamp_ns: int, i: int) -> None:
    v = _values(i)
    w = WrenchStamped()
    w.header.stamp = time_from_ns(stamp_ns)
    w.header.frame_id = ROD_LOAD_FRAME
    w.wrench.force.x, w.wrench.force.y, w.wrench.force.z = v[:3]
    w.wrench.torque.x, w.wrench.torque.y, w.wrench.torque.z = v[3:]
    data = cdr.encode_wrench(stamp_ns, tuple(v[:3]), tuple(v[3:]))
    assert _same_bytes(cdr.WRENCH, data, serialize_message(w))
    stamp, values = cdr.decode_wrench(data)
    assert stamp == stamp_ns and all(_same(a, b) for a, b in zip(values, v, strict=True))


@pytest.mark.parametrize("frame", ["", "a", "ab", "abc", "rig/piston_pin_frame"])
def test_wrench_of_any_frame_id_decodes(frame: str) -> None:
    w = WrenchStamped()
    w.header.stamp = Time(sec=-7, nanosec=11)
    w.header.frame_id = frame
    w.wrench.force.x, w.wrench.force.y, w.wrench.torque.z = 1.5, -2.5, 9.0
    stamp, values = cdr.decode_wrench(serialize_message(w))
    assert stamp == ns_from_time(w.header.stamp)
    assert values == (1.5, -2.5, 0.0, 0.0, 0.0, 9.0)


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
@pytest.mark.parametrize("force", ODD)
@pytest.mark.parametrize("sequence", [0, 1, 2**32 + 5, 2**64 - 1])
def test_command_bytes_equal_rclpy(stamp_ns: int, force: float, sequence: int) -> None:
    sample_ns = STAMPS_NS[(STAMPS_NS.index(stamp_ns) + 3) % len(STAMPS_NS)]
    msg = ActuatorCommand(force=force, sequence=sequence)
    msg.header.stamp = time_from_ns(stamp_ns)
    msg.sample_stamp = time_from_ns(sample_ns)
    data = cdr.encode_command(stamp_ns, sample_ns, sequence, force)
    assert _same_bytes(cdr.COMMAND, data, serialize_message(msg))
    stamp, answered, seq, f = cdr.decode_command(data)
    assert (stamp, answered, seq) == (stamp_ns, sample_ns, sequence) and _same(f, force)
    back = deserialize_message(data, ActuatorCommand)
    assert back.sequence == sequence and ns_from_time(back.sample_stamp) == sample_ns


@pytest.mark.parametrize("frame", ["x", "abcd", "some/long/frame"])
def test_command_of_any_frame_id_decodes(frame: str) -> None:
    msg = ActuatorCommand(force=-1.25, sequence=42)
    msg.header.frame_id = frame
    msg.header.stamp = Time(sec=1, nanosec=2)
    msg.sample_stamp = Time(sec=3, nanosec=4)
    assert cdr.decode_command(serialize_message(msg)) == (1_000_000_002, 3_000_000_004, 42, -1.25)


def test_malformed_commands_are_not_decoded() -> None:
    data = cdr.encode_command(1, 2, 3, 4.0)
    assert cdr.decode_command(data[:20]) is None
    assert cdr.decode_command(b"\x00\x00" + data[2:]) is None
    huge_frame = data[:8] + b"\x00\x00" + data[10:]  # stamp bytes changed only: still valid
    assert cdr.decode_command(huge_frame) is not None
    bad_length = data[:12] + struct.pack("<I", 10_000) + data[16:]
    assert cdr.decode_command(bad_length) is None


def assert_joint_state_equal(a: JointState, b: JointState) -> None:
    assert a.header.stamp == b.header.stamp and a.header.frame_id == b.header.frame_id
    assert list(a.name) == list(b.name)
    for x, y in ((a.position, b.position), (a.velocity, b.velocity), (a.effort, b.effort)):
        assert all(_same(u, v) for u, v in zip(x, y, strict=True))


def test_a_joint_state_with_garbage_padding_still_decodes_fast() -> None:
    data = bytearray(cdr.encode_joint_state(5, (1.0, 2.0), (3.0, 4.0), (5.0, 6.0)))
    for i in cdr.JOINT_STATE.padding:
        data[i] = 0xA5
    assert cdr.decode_joint_state(bytes(data)) == (5, (1.0, 2.0, 3.0, 4.0, 5.0, 6.0))


@pytest.mark.parametrize("stamp_ns", STAMPS_NS)
def test_clock_bytes_equal_rclpy(stamp_ns: int) -> None:
    assert cdr.encode_clock(stamp_ns) == serialize_message(Clock(clock=time_from_ns(stamp_ns)))
