"""Message ↔ dataclass conversion of the plant's sensor topics (the only place it happens).

One sample travels as a pair: ``sensor_msgs/JointState`` (crank_joint [rad, rad/s], piston_joint
[m, m/s], efforts: 0 for the passive crank, the applied actuator force [N] for the piston) and
``geometry_msgs/WrenchStamped`` (rod load in the piston-pin frame [N]), both with one stamp.
"""

from __future__ import annotations

from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState

from slidercrank_interface.contract_qos import (
    CRANK_JOINT,
    JOINT_NAMES,
    PISTON_JOINT,
    ROD_LOAD_FRAME,
)
from slidercrank_interface.sample import Sample

NS_PER_S = 1_000_000_000


def time_from_ns(ns: int) -> Time:
    """``builtin_interfaces/Time`` of an integer nanosecond count."""
    return Time(sec=ns // NS_PER_S, nanosec=ns % NS_PER_S)


def ns_from_time(stamp: Time) -> int:
    """Integer nanoseconds of a ``builtin_interfaces/Time``."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def sample_to_msgs(sample: Sample, stamp_ns: int) -> tuple[JointState, WrenchStamped]:
    """The JointState and WrenchStamped of one sample, both stamped ``stamp_ns``."""
    stamp = time_from_ns(stamp_ns)
    js = JointState()
    js.header.stamp = stamp
    js.name = list(JOINT_NAMES)
    js.position = [sample.theta, sample.x_p]
    js.velocity = [sample.theta_dot, sample.v_p]
    js.effort = [0.0, sample.force]
    wrench = WrenchStamped()
    wrench.header.stamp = stamp
    wrench.header.frame_id = ROD_LOAD_FRAME
    wrench.wrench.force.x = sample.rod_load_x
    wrench.wrench.force.y = sample.rod_load_y
    return js, wrench


class SampleFormatError(ValueError):
    """A JointState/WrenchStamped pair that does not carry a sample of the contract."""


def joint_values(js: JointState) -> tuple[float, float, float, float, float]:
    """``(theta, theta_dot, x_p, v_p, force)`` of a JointState of any joint order and extra joints.

    :raises SampleFormatError: joints missing or arrays too short.
    """
    names = list(js.name)
    try:
        ic, ip = names.index(CRANK_JOINT), names.index(PISTON_JOINT)
    except ValueError as exc:
        raise SampleFormatError(f"JointState lacks {CRANK_JOINT!r} or {PISTON_JOINT!r}") from exc
    n = len(names)
    if len(js.position) != n or len(js.velocity) != n:
        raise SampleFormatError("JointState position/velocity arrays do not match its names")
    force = js.effort[ip] if len(js.effort) == n else float("nan")
    return js.position[ic], js.velocity[ic], js.position[ip], js.velocity[ip], force


def msgs_to_sample(js: JointState, wrench: WrenchStamped) -> Sample:
    """Rebuild the sample from its two messages (time from the shared stamp).

    :raises SampleFormatError: joints missing, arrays too short or stamps different.
    """
    if js.header.stamp != wrench.header.stamp:
        raise SampleFormatError("JointState and WrenchStamped stamps differ")
    theta, theta_dot, x_p, v_p, force = joint_values(js)
    return Sample(
        t=ns_from_time(js.header.stamp) / NS_PER_S,
        theta=theta,
        theta_dot=theta_dot,
        x_p=x_p,
        v_p=v_p,
        rod_load_x=wrench.wrench.force.x,
        rod_load_y=wrench.wrench.force.y,
        force=force,
    )
