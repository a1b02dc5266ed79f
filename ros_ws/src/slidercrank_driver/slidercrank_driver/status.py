"""The driver's status: the timing window, ``plant_status`` and ``/diagnostics`` (10 Hz).

Built on the loop thread every ``rate_hz / status_rate_hz`` samples, from plain values (the
messages are the only objects the driver builds at the status rate, none per sample).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from lifecycle_msgs.msg import State as LifecycleStateMsg

from slidercrank_interface.hardware import ActuatorGuard, Fault
from slidercrank_interface.sample import Sample
from slidercrank_interface.sample_msgs import time_from_ns
from slidercrank_interface.stats import percentiles
from slidercrank_msgs.msg import PlantStatus


class TimingWindow:
    """Publish-time statistics of the current status window (wall clock)."""

    __slots__ = ("intervals", "last_publish", "samples", "window_start")

    def __init__(self) -> None:
        self.intervals: list[float] = []
        self.last_publish: float | None = None
        self.window_start = time.monotonic()
        self.samples = 0

    def published(self, now: float) -> None:
        """A sample went out at ``now`` [s]."""
        if self.last_publish is not None:
            self.intervals.append(now - self.last_publish)
        self.last_publish = now
        self.samples += 1

    def close(self, now: float, period: float, latencies: list[float]) -> dict[str, float]:
        """The window's figures (rate, period jitter, sample-to-command latency); a new window
        starts at ``now``; ``latencies`` [s] is emptied."""
        span = now - self.window_start
        jitter = sorted([abs(x - period) for x in self.intervals]) or [0.0]
        lat = sorted(latencies) or [0.0]
        j50, j99 = percentiles(jitter, (50, 99))
        l50, l99 = percentiles(lat, (50, 99))
        stats = {
            "achieved_rate": self.samples / span if span > 0 else 0.0,
            "period_jitter_p50": j50,
            "period_jitter_p99": j99,
            "period_jitter_max": jitter[-1],
            "command_latency_p50": l50,
            "command_latency_p99": l99,
            "command_latency_max": lat[-1],
        }
        self.intervals.clear()
        latencies.clear()
        self.window_start = now
        self.samples = 0
        return stats


@dataclass(slots=True)
class LoopCounters:
    """Totals since start that the status reports beside the guard's [-]."""

    samples_published: int = 0
    deadline_misses: int = 0
    stalls: int = 0
    device_stalls: int = 0
    command_publishers: int = 0


def status_messages(
    *,
    name: str,
    hardware_id: str,
    stamp_ns: int,
    lifecycle_id: int,
    clock_mode: str,
    nominal_rate: float,
    sample: Sample,
    guard: ActuatorGuard,
    stats: dict[str, float],
    counters: LoopCounters,
) -> tuple[PlantStatus, DiagnosticArray]:
    """The ``plant_status`` and ``/diagnostics`` messages of one status period.

    :param name: the node's fully qualified name (the diagnostic status's name).
    :param hardware_id: the device's :attr:`~slidercrank_driver.device.Device.hardware_id`.
    :param stamp_ns: the stamp of the last sample [ns].
    """
    c = guard.counters
    st = PlantStatus()
    st.header.stamp = time_from_ns(stamp_ns)
    st.lifecycle_state = lifecycle_id
    st.clock_mode = clock_mode
    st.fault = int(guard.fault)
    st.fault_message = guard.fault_message
    st.applied_force = sample.force
    st.commanded_force = guard.commanded_force
    st.force_limit = guard.limits.force_limit
    st.nominal_rate = nominal_rate
    for key, value in stats.items():
        setattr(st, key, value)
    st.samples_published = counters.samples_published
    st.deadline_misses = counters.deadline_misses
    st.commands_received = c.received
    st.commands_rejected = c.rejected
    st.commands_clamped = c.clamped
    st.command_timeouts = c.timeouts
    st.stalls = counters.stalls
    st.device_stalls = counters.device_stalls
    st.command_publishers = counters.command_publishers

    diag = DiagnosticStatus()
    diag.name = f"{name}: slider-crank actuator"
    diag.hardware_id = hardware_id
    if guard.fault is not Fault.NONE:
        diag.level, diag.message = DiagnosticStatus.ERROR, guard.fault_message
    elif lifecycle_id != LifecycleStateMsg.PRIMARY_STATE_ACTIVE:
        diag.level, diag.message = DiagnosticStatus.WARN, "inactive: commands ignored"
    else:
        diag.level, diag.message = DiagnosticStatus.OK, "active"
    values = {
        "fault": guard.fault.name,
        "clock_mode": clock_mode,
        "applied_force [N]": sample.force,
        "force_limit [N]": guard.limits.force_limit,
        "command_timeout [s]": guard.limits.command_timeout,
        "nominal_rate [Hz]": nominal_rate,
        "achieved_rate [Hz]": stats["achieved_rate"],
        "period_jitter_p50 [s]": stats["period_jitter_p50"],
        "period_jitter_p99 [s]": stats["period_jitter_p99"],
        "period_jitter_max [s]": stats["period_jitter_max"],
        "deadline_misses": counters.deadline_misses,
        "stalls": counters.stalls,
        "device_stalls": counters.device_stalls,
        "samples_published": counters.samples_published,
        "commands_received": c.received,
        "commands_rejected": c.rejected,
        "commands_clamped": c.clamped,
        "command_timeouts": c.timeouts,
        "command_publishers": counters.command_publishers,
    }
    diag.values = [
        KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
        for k, v in values.items()
    ]
    arr = DiagnosticArray()
    arr.header.stamp = st.header.stamp
    arr.status = [diag]
    return st, arr


def waiting_diagnostics(name: str, hardware_id: str, stamp_ns: int, whom: str) -> DiagnosticArray:
    """The ``/diagnostics`` of a driver that waits for its readers before sample 0 (WARN).

    :param whom: what it waits for (:func:`slidercrank_driver.loop.SampleLoop.missing`).
    """
    diag = DiagnosticStatus()
    diag.name = f"{name}: slider-crank actuator"
    diag.hardware_id = hardware_id
    diag.level = DiagnosticStatus.WARN
    diag.message = f"waiting before sample 0 for {whom}"
    arr = DiagnosticArray()
    arr.header.stamp = time_from_ns(stamp_ns)
    arr.status = [diag]
    return arr
