"""The plain records the conformance suite keeps of a driver (no rclpy): what one received
message holds, what one command the suite sent was, the verdict of a clause, and the window's
watch of the suite's own wakefulness."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

NS = 1_000_000_000


@dataclass(frozen=True)
class Verdict:
    """Judgement of one clause: passed or not, why, and the figures behind it."""

    ok: bool
    detail: str
    values: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Geometry:
    """Crank radius ``r`` and rod length ``l`` [m] (what :mod:`kinematics` needs)."""

    r: float
    l: float


@dataclass(frozen=True)
class JointRecord:
    """One received ``sensor_msgs/JointState``."""

    stamp_ns: int
    source_ns: int
    """DDS source timestamp: when the publisher sent it (wall clock) [ns]."""
    received_ns: int
    """When the suite took it (its monotonic clock) [ns]."""
    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    effort: tuple[float, ...]


@dataclass(frozen=True)
class RodRecord:
    """One received ``geometry_msgs/WrenchStamped``."""

    stamp_ns: int
    source_ns: int
    received_ns: int
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


@dataclass(frozen=True)
class JointArrays:
    """The contract's joint values of a run of JointState records, as arrays (SI units)."""

    stamp_ns: np.ndarray
    theta: np.ndarray
    theta_dot: np.ndarray
    x_p: np.ndarray
    v_p: np.ndarray
    crank_effort: np.ndarray
    piston_effort: np.ndarray


@dataclass(frozen=True)
class Answer:
    """One command the suite sent in answer to a sample."""

    sample_stamp_ns: int
    """Stamp of the sample it answered [ns]."""
    force: float
    sent_ns: int
    """When it was sent (just before the publish: the earliest the driver can have it), the
    suite's monotonic clock [ns]."""
    sent_wall_ns: int
    """The same instant, wall clock (comparable with DDS source timestamps) [ns]."""


def joint_arrays(js: Sequence[JointRecord], joints: tuple[str, str]) -> JointArrays:
    """Arrays of the crank and piston values (records must have passed :func:`layout`)."""
    crank, piston = joints
    ic = [m.names.index(crank) for m in js]
    ip = [m.names.index(piston) for m in js]

    def col(attr: str, idx: list[int]) -> np.ndarray:
        return np.array([getattr(m, attr)[i] for m, i in zip(js, idx, strict=True)], dtype=float)

    return JointArrays(
        stamp_ns=np.array([m.stamp_ns for m in js], dtype=np.int64),
        theta=col("position", ic),
        theta_dot=col("velocity", ic),
        x_p=col("position", ip),
        v_p=col("velocity", ip),
        crank_effort=col("effort", ic),
        piston_effort=col("effort", ip),
    )


AWAKE_GAP_S = 0.25
"""A wake-up of the suite later than this after the one before means it was not running (the
machine starved it): that interval is counted as the suite's stall, not as the driver's silence."""


@dataclass
class WindowWatch:
    """How long the driver has been silent, counted only in time the suite was awake to see it.

    The suite's polling loop calls :meth:`update` with the monotonic time, the samples received so
    far and when its receiving thread last ran. An interval in which either the loop itself or the
    receiving thread did not run for :data:`AWAKE_GAP_S` is the suite's stall: it neither counts
    as the driver's silence nor uses up the give-up time (``awake_s``).
    """

    now_s: float
    count: int = 0
    silent_s: float = 0.0
    """Awake time since the last new sample."""
    awake_s: float = 0.0
    """Awake time since the start."""
    stalled_s: float = 0.0
    """Total time the suite was not running."""
    max_stall_s: float = 0.0

    def update(self, now_s: float, count: int, receiver_s: float) -> None:
        """One poll: ``count`` samples so far, the receiving thread last ran at ``receiver_s``."""
        dt = max(0.0, now_s - self.now_s)
        receiver_lag = max(0.0, now_s - receiver_s)
        self.now_s = now_s
        stalled = dt > AWAKE_GAP_S or receiver_lag > AWAKE_GAP_S
        if stalled:
            self.stalled_s += dt
            self.max_stall_s = max(self.max_stall_s, dt, receiver_lag)
        else:
            self.awake_s += dt
        if count != self.count:
            self.count = count
            self.silent_s = 0.0
        elif not stalled:
            self.silent_s += dt
