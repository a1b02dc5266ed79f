"""The controller node's own parameters (beyond the control law's :mod:`.control_params`)."""

from __future__ import annotations

from dataclasses import dataclass, field

from slidercrank_interface.realtime import DEFAULT_THREAD_PRIORITY, PRIORITY_MAX
from slidercrank_interface.table import check_fields, field_meta


@dataclass(frozen=True, slots=True)
class ControllerNodeParams:
    """Parameters of the controller node, SI units; validated once at construction."""

    status_rate_hz: float = field(
        default=10.0,
        metadata=field_meta("rate of controller_status", "Hz", 0.1, 100.0),
    )
    sample_timeout: float = field(
        default=0.5,
        metadata=field_meta(
            "wall time without a sample after which the plant counts as lost (status "
            "samples_stale; the next sample restarts the controller from its initial state)",
            "s",
            0.0,
            60.0,
            min_inclusive=False,
        ),
    )
    max_unpaired: int = field(
        # As deep as the sensor QoS history (1 s at 1 kHz): a controller that fell behind
        # must not evict halves of samples that are still on their way.
        default=1000,
        metadata=field_meta(
            "sensor messages kept while waiting for the other half of their sample", "", 1, 10000
        ),
    )

    thread_priority: int = field(
        default=DEFAULT_THREAD_PRIORITY,
        metadata=field_meta(
            "SCHED_FIFO priority of the hot loop (the process's main thread), as ros2_control's "
            "thread_priority (needs root or an rtprio limit; refused: a warning, normal "
            "priority); 0 = normal scheduling",
            "",
            0,
            PRIORITY_MAX,
        ),
    )

    lock_memory: bool = field(
        default=True,
        metadata=field_meta(
            "lock the process's memory into RAM (mlockall), as ros2_control's lock_memory: no "
            "page fault on the hot loop (needs root, CAP_IPC_LOCK or ulimit -l unlimited; "
            "refused: a warning naming the limit, unlocked); realtime only",
            "",
        ),
    )
    cpu_affinity: int = field(
        default=-1,
        metadata=field_meta(
            "CPU the hot loop (the process's main thread) is pinned to, as ros2_control's "
            "cpu_affinity; -1 = any CPU; realtime only",
            "",
            -1,
            1023,
        ),
    )
    idle_gc: bool = field(
        default=True,
        metadata=field_meta(
            "run Python's cyclic garbage collector in the hot loop's slack (after an answer) "
            "instead of at whichever allocation crosses its threshold; start-up objects are "
            "frozen (never scanned again)",
            "",
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)
