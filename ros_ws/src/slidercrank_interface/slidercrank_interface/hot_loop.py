"""What a 1 kHz hot loop needs besides its priority: locked memory, a CPU, no GC pause, deadlines.

ros2_control's controller manager takes ``thread_priority`` (:mod:`.realtime`), ``lock_memory``
(``mlockall``: no page fault on the hot path) and ``cpu_affinity`` for its control thread; the
plant's loop thread and the controller's hot loop take the same three, through these functions.
Two more belong to a Python hot loop: the cyclic garbage collector, which otherwise runs a
collection at whichever allocation crosses its threshold, inside a step or a publish
(:class:`IdleCollector` runs it in the loop's slack instead), and the deadline bookkeeping of a
loop that sleeps to absolute deadlines (:class:`DeadlineClock`: the next deadline, the lateness
of a pass, deadline misses counted as the floor counts them). Measured figures are in
docs/realtime.md.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import os
import resource
from collections.abc import Iterable

MCL_CURRENT = 1  # <sys/mman.h>: lock every page mapped now ...
MCL_FUTURE = 2  # ... and every page mapped from now on
NO_CPU = -1  # cpu_affinity: run on any CPU (the scheduler's choice)


def lock_memory() -> str | None:
    """Lock the process's pages into RAM (``mlockall(MCL_CURRENT | MCL_FUTURE)``).

    A page fault on the hot path (first touch of a heap page, a page reclaimed under memory
    pressure) costs from microseconds to a disk read; locked, none happens after start-up.

    :returns: ``None`` when done, else why it was refused, naming the limit it needs
        (``RLIMIT_MEMLOCK``, ``ulimit -l``, against the process's current size); the process
        then runs on unlocked.
    """
    libc = ctypes.CDLL(ctypes.util.find_library("c"), use_errno=True)
    if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
        return None
    err = ctypes.get_errno()
    soft, _hard = resource.getrlimit(resource.RLIMIT_MEMLOCK)
    limit = "unlimited" if soft == resource.RLIM_INFINITY else f"{soft // 1024} KiB"
    return (
        f"mlockall refused: {os.strerror(err)} (RLIMIT_MEMLOCK {limit}, the process maps "
        f"{_vm_kib('VmSize')} KiB; needs root, CAP_IPC_LOCK or ulimit -l unlimited, e.g. "
        "'@realtime - memlock unlimited' in /etc/security/limits.conf)"
    )


def memory_lock_warning(reason: str) -> str:
    """The one-line warning a node logs when ``lock_memory`` was refused."""
    return f"lock_memory refused: {reason}; running with unlocked memory"


def set_cpu_affinity(cpus: Iterable[int]) -> str | None:
    """Pin the calling thread to ``cpus`` (empty, or only :data:`NO_CPU`: leave it as it is).

    Threads it creates afterwards inherit the mask; ones that exist keep theirs.

    :returns: ``None`` when done (or nothing to do), else why it was refused.
    """
    wanted = {c for c in cpus if c != NO_CPU}
    if not wanted:
        return None
    allowed = os.sched_getaffinity(0)
    if not wanted <= allowed:
        return f"CPUs {sorted(wanted - allowed)} are not among this process's {sorted(allowed)}"
    try:
        os.sched_setaffinity(0, wanted)  # pid 0: the calling thread
    except OSError as exc:
        return f"sched_setaffinity({sorted(wanted)}) refused: {exc.strerror or exc}"
    return None


def _vm_kib(key: str) -> int:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


class IdleCollector:
    """The cyclic garbage collector run by the loop, in its slack, instead of by allocations.

    :meth:`start` (once the process is set up) moves every object that exists into the
    permanent generation (``gc.freeze``: the modules, the node, the messages' classes, never
    scanned again) and turns automatic collection off. The loop then calls :meth:`collect_due`
    where it would otherwise wait (just after a publish, the next deadline ~1 ms away): it runs
    the collection that Python's own thresholds say is due, young generations only most of the
    time, and nothing when none is due. Reference counting frees everything else at once, as
    always; only cycles wait for the next call. :meth:`stop` gives Python its collector back.
    """

    def __init__(self) -> None:
        self.thresholds = gc.get_threshold()
        self.collections = [0, 0, 0]  # by generation, run by collect_due
        self._was_enabled = gc.isenabled()

    def start(self) -> None:
        """Freeze what exists and take collection over from the allocator."""
        gc.collect()
        gc.freeze()
        gc.disable()

    def collect_due(self) -> int:
        """Run the collection that is due (Python's thresholds), if any.

        :returns: the generation collected, or -1 when none was due.
        """
        count0, count1, count2 = gc.get_count()
        t0, t1, t2 = self.thresholds
        if t0 <= 0 or count0 < t0:
            return -1
        generation = 0
        if count1 >= t1:
            generation = 2 if count2 >= t2 else 1
        gc.collect(generation)
        self.collections[generation] += 1
        return generation

    def stop(self) -> None:
        """Automatic collection as before :meth:`start` (frozen objects stay frozen)."""
        if self._was_enabled:
            gc.enable()


class DeadlineClock:
    """Absolute deadlines ``t0 + (k + 1) * period`` of a sampling loop, and its misses.

    A pass that starts more than one period after its deadline is a deadline miss, as the
    floor (``rclpy_floor.py``) counts them. After a stall the loop runs the missed passes back
    to back (every sample is published, its stamp on the grid) until it is on time again.
    """

    __slots__ = ("misses", "period", "t0")

    def __init__(self, t0: float, period: float) -> None:
        """:param t0: time of sample 0 (a monotonic clock) [s]; :param period: [s]."""
        self.t0 = t0
        self.period = period
        self.misses = 0

    def deadline(self, k: int) -> float:
        """Time sample ``k + 1`` is due [s] (``k``: the index of the last one published)."""
        return self.t0 + (k + 1) * self.period

    def lateness(self, k: int, now: float) -> float:
        """How late the pass for sample ``k + 1`` starts at ``now`` [s] (<= 0: on time); a
        lateness beyond one period counts as a miss."""
        late = now - self.deadline(k)
        if late > self.period:
            self.misses += 1
        return late
