"""Real-time scheduling of a hot loop, as ros2_control does it for its control thread.

ros2_control's controller manager runs its update loop under ``SCHED_FIFO`` at the
``thread_priority`` parameter (default 50) and, when the system refuses, warns and goes on at
normal priority. The plant's sample thread and the controller's hot loop do the same: on a busy
core a ``SCHED_FIFO`` thread runs as soon as it is woken instead of waiting for its share behind
other processes. It needs root, ``CAP_SYS_NICE`` or an ``rtprio`` limit at least the priority
(``ulimit -r``; e.g. ``@realtime - rtprio 99`` in /etc/security/limits.conf), see the README.
"""

from __future__ import annotations

import os

PRIORITY_MAX = 99  # SCHED_FIFO priorities on Linux: 1 (lowest) .. 99
DEFAULT_THREAD_PRIORITY = 50  # ros2_control's default for its control thread


def set_thread_priority(priority: int) -> str | None:
    """Run the calling thread under ``SCHED_FIFO`` at ``priority`` (0: leave it as it is).

    :returns: ``None`` when done (or when ``priority`` is 0), else why it was refused; the
        thread then keeps its normal scheduling.
    """
    if priority == 0:
        return None
    if not 1 <= priority <= PRIORITY_MAX:
        return f"thread_priority {priority} is outside 1..{PRIORITY_MAX}"
    try:
        # pid 0 is the calling thread (Linux schedules threads, not processes).
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return (
            f"{exc.strerror or exc} (rtprio limit {_rtprio_limit()}; needs root, CAP_SYS_NICE "
            f"or ulimit -r >= {priority})"
        )
    return None


def raise_dds_threads(priority: int) -> list[str]:
    """Put this process's Fast DDS threads (named ``dds.*``) under ``SCHED_FIFO`` too.

    A sample or a command reaches the hot loop through Fast DDS's receive threads (``dds.shm.*``,
    ``dds.udp.*``), which wake its wait set; at normal priority on a busy machine they waited
    behind every other process (0.5 s once, a command timeout), so a real-time hot loop alone
    did not help. Call it after the node exists and again once the graph is matched (Fast DDS
    may add threads). Silently leaves a thread alone when refused (the caller has warned).

    :returns: the names of the threads now at ``priority``.
    """
    if priority == 0:
        return []
    param = os.sched_param(priority)
    raised = []
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as f:
                name = f.read().strip()
            if name.startswith("dds."):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, param)
                raised.append(name)
        except OSError:  # gone meanwhile, or refused
            continue
    return raised


def refusal_warning(priority: int, reason: str) -> str:
    """The one-line warning a node logs when its real-time priority was refused."""
    return f"SCHED_FIFO priority {priority} refused: {reason}; running at normal priority"


def _rtprio_limit() -> str:
    import resource

    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return "unlimited" if soft == resource.RLIM_INFINITY else str(soft)
