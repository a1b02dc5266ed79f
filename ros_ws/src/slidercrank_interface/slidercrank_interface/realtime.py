"""Real-time scheduling of a hot loop, as ros2_control does it for its control thread.

ros2_control's controller manager runs its update loop under ``SCHED_FIFO`` at the
``thread_priority`` parameter (default 50) and, when the system refuses, warns and goes on at
normal priority. The plant's sample thread and the controller's hot loop do the same: on a busy
core a ``SCHED_FIFO`` thread runs as soon as it is woken instead of waiting for its share behind
other processes. It needs root, ``CAP_SYS_NICE`` or an ``rtprio`` limit at least the priority
(``ulimit -r``; e.g. ``@realtime - rtprio 99`` in /etc/security/limits.conf), see the README.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass

PRIORITY_MAX = 99  # SCHED_FIFO priorities on Linux: 1 (lowest) .. 99
DEFAULT_THREAD_PRIORITY = 50  # ros2_control's default for its control thread


def set_thread_priority(priority: int, tid: int = 0) -> str | None:
    """Run a thread under ``SCHED_FIFO`` at ``priority`` (0: leave it as it is).

    :param tid: the thread's native id (``threading.Thread.native_id``); 0: the calling thread.
    :returns: ``None`` when done (or when ``priority`` is 0), else why it was refused; the
        thread then keeps its normal scheduling.
    """
    if priority == 0:
        return None
    if not 1 <= priority <= PRIORITY_MAX:
        return f"thread_priority {priority} is outside 1..{PRIORITY_MAX}"
    try:
        # Linux schedules threads, not processes: a thread id names one thread.
        os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(priority))
    except OSError as exc:
        return (
            f"{exc.strerror or exc} (rtprio limit {_rtprio_limit()}; needs root, CAP_SYS_NICE "
            f"or ulimit -r >= {priority})"
        )
    return None


DDS_BELOW_LOOP = 0
"""How far below the hot loop's priority this process's Fast DDS threads run: 0, beside it.
1 was tried (session 7, docs/realtime.md): one run on the busy machine, sample -> command p99
94 ms against 3.3-3.6 ms before; kept at 0 until the quiet machine's figures decide."""


ASYNC_SENDER_BELOW_LOOP = 2
"""How far below the hot loop's priority Fast DDS's asynchronous senders (``dds.asyn.*``) run:
below the executor thread too (the hot loop's less one, :func:`slidercrank_driver.main.serve`).
A sender finding a writer's mutex taken retries at once without sleeping (Fast DDS 2.14,
``FlowControllerImpl::run``, ``try_lock`` then loop): at or above the holder's priority it
preempted the holder and spun until the holder ran again, which on two cores with a second such
process (two plants, or a plant beside the controller and the recorder under ``SCHED_FIFO``)
never happened: the whole process stood still, its loop and receive threads included (CI,
tests/graph/test_second_plant.py, issue 24's stalled suites). Below every thread that may hold
that mutex, a holder always preempts it. Under 1: normal scheduling."""


def raise_dds_threads(priority: int) -> list[str]:
    """Put this process's Fast DDS threads (named ``dds.*``) under ``SCHED_FIFO`` too, at the
    hot loop's priority less :data:`DDS_BELOW_LOOP` (at least 1); its asynchronous senders
    (``dds.asyn.*``) at the hot loop's less :data:`ASYNC_SENDER_BELOW_LOOP`, or at normal
    scheduling when that is under 1.

    A sample or a command reaches the hot loop through Fast DDS's receive threads (``dds.shm.*``,
    ``dds.udp.*``), which wake its wait set; at normal priority on a busy machine they waited
    behind every other process (0.5 s once, a command timeout), so a real-time hot loop alone
    did not help. Call it after the node exists and again once the graph is matched (Fast DDS
    may add threads). Silently leaves a thread alone when refused (the caller has warned).

    :param priority: the hot loop's priority (0: nothing is changed).
    :returns: the names of the threads now under ``SCHED_FIFO``.
    """
    if priority == 0:
        return []
    receive = os.sched_param(max(1, priority - DDS_BELOW_LOOP))
    sender_priority = priority - ASYNC_SENDER_BELOW_LOOP
    sender = os.sched_param(max(0, sender_priority))
    sender_policy = os.SCHED_FIFO if sender_priority >= 1 else os.SCHED_OTHER
    raised = []
    for tid in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{tid}/comm", encoding="utf-8") as f:
                name = f.read().strip()
            if name.startswith("dds.asyn"):
                os.sched_setscheduler(int(tid), sender_policy, sender)
                if sender_policy == os.SCHED_FIFO:
                    raised.append(name)
            elif name.startswith("dds."):
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, receive)
                raised.append(name)
        except OSError:  # gone meanwhile, or refused
            continue
    return raised


def refusal_warning(priority: int, reason: str) -> str:
    """The one-line warning a node logs when its real-time priority was refused."""
    return f"SCHED_FIFO priority {priority} refused: {reason}; running at normal priority"


MCL_CURRENT, MCL_FUTURE = 1, 2  # <sys/mman.h>


def lock_memory() -> str | None:
    """Lock the process's pages in RAM, now and later (``mlockall``), as ros2_control's
    ``lock_memory``: the hot loop then takes no page fault (a major one costs milliseconds).

    :returns: ``None`` when done, else why it was refused, naming the memlock limit and the
        memory the process maps now (what the limit must allow).
    """
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return None
    err = ctypes.get_errno()
    soft, _hard = _memlock_limit()
    mapped = _mapped_mib()
    return (
        f"mlockall: {os.strerror(err)} (memlock limit {soft}; this process maps {mapped:.0f} MiB "
        f"now and grows: needs ulimit -l unlimited, or well above {mapped:.0f} MiB, or "
        "CAP_IPC_LOCK)"
    )


def set_cpu_affinity(cpu: int) -> str | None:
    """Run the calling thread on CPU ``cpu`` only (-1: leave it), as ros2_control's
    ``cpu_affinity``.

    :returns: ``None`` when done (or ``cpu`` is -1), else why it was refused (the CPUs allowed).
    """
    if cpu < 0:
        return None
    try:
        os.sched_setaffinity(0, {cpu})  # pid 0: the calling thread
    except OSError as exc:
        allowed = sorted(os.sched_getaffinity(0))
        return f"CPU {cpu}: {exc.strerror or exc} (this process may use CPUs {allowed})"
    return None


def affinity_warning(cpu: int, reason: str) -> str:
    """The one-line warning of a refused ``cpu_affinity``."""
    return f"cpu_affinity {cpu} refused: {reason}; running on any CPU"


def memory_warning(reason: str) -> str:
    """The one-line warning of a refused ``lock_memory``."""
    return f"lock_memory refused: {reason}; memory not locked (page faults possible)"


WINDOW_LIMIT_MS = 5.0
"""Issue 28 item 6: no 0.1 s window of the graph with sample -> command p99 above this [ms] ..."""
FLOOR_QUIET_WINDOW_MS = 2.0
"""... while the floor's windows, in the same run, stay below this [ms]."""


def window_target(graph_windows_over_limit: int, floor_window_max_ms: float) -> bool | None:
    """The verdict on issue 28 item 6's window target: "no 0.1 s window with sample -> command
    p99 above :data:`WINDOW_LIMIT_MS` while the floor's stay below
    :data:`FLOOR_QUIET_WINDOW_MS`".

    The condition on the floor excuses a graph window only on a machine too noisy to tell: a
    graph without any window above the limit meets the target whatever the floor did.

    :param graph_windows_over_limit: the graph's windows above :data:`WINDOW_LIMIT_MS`.
    :param floor_window_max_ms: the worst window of the floor runs beside it [ms] (NaN: no
        floor figure).
    :returns: true (met) when the graph had no such window; false (missed) when it had one and
        the floor's stayed below :data:`FLOOR_QUIET_WINDOW_MS`; ``None`` (not judged) when it
        had one and the floor's did not.
    """
    if graph_windows_over_limit == 0:
        return True
    if floor_window_max_ms < FLOOR_QUIET_WINDOW_MS:  # (False for NaN)
        return False
    return None


@dataclass(frozen=True, slots=True)
class Realtime:
    """What :func:`enter_realtime` got for the calling thread."""

    priority: int
    """The SCHED_FIFO priority it runs at (0: normal scheduling, asked for or refused)."""
    warnings: tuple[str, ...]
    """One line per refused request, to log as warnings."""


def enter_realtime(priority: int, cpu: int = -1, memory: bool = False) -> Realtime:
    """Make the calling thread a realtime hot loop, as ros2_control sets up its control thread.

    In this order: ``lock_memory`` (``mlockall``, before the priority: locking a large process
    takes a while and must not run ahead of everything else), ``cpu_affinity``,
    ``thread_priority`` (``SCHED_FIFO``), then this process's Fast DDS threads at the same
    priority (:func:`raise_dds_threads`; call it again once the graph is matched). Each refusal
    leaves that part as it was and adds its warning; nothing raises.

    :param priority: SCHED_FIFO priority (0: normal scheduling, and nothing else is changed
        for the Fast DDS threads).
    :param cpu: the CPU to pin the thread to (-1: any).
    :param memory: lock the process's memory.
    """
    warnings = []
    if memory and (refused := lock_memory()) is not None:
        warnings.append(memory_warning(refused))
    if (refused := set_cpu_affinity(cpu)) is not None:
        warnings.append(affinity_warning(cpu, refused))
    if (refused := set_thread_priority(priority)) is not None:
        warnings.append(refusal_warning(priority, refused))
        priority = 0
    raise_dds_threads(priority)
    return Realtime(priority, tuple(warnings))


def _memlock_limit() -> tuple[str, str]:
    import resource

    def text(value: int) -> str:
        return "unlimited" if value == resource.RLIM_INFINITY else f"{value // 1024} KiB"

    soft, hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    return text(soft), text(hard)


def _mapped_mib() -> float:
    try:
        with open("/proc/self/status", encoding="utf-8") as f:
            for line in f:
                if line.startswith("VmSize:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return float("nan")


def _rtprio_limit() -> str:
    import resource

    soft, _hard = resource.getrlimit(resource.RLIMIT_RTPRIO)
    return "unlimited" if soft == resource.RLIM_INFINITY else str(soft)
