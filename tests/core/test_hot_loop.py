"""Core tier: the hot-loop helpers (slidercrank_interface.hot_loop) and the controller's
waiting message, without ROS."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import threading
import weakref

import pytest

from slidercrank_controller.controller_node import waiting_message
from slidercrank_interface.hot_loop import (
    NO_CPU,
    DeadlineClock,
    IdleCollector,
    memory_lock_warning,
    set_cpu_affinity,
)


class _Cycle:
    def __init__(self) -> None:
        self.me = self


@pytest.fixture
def collector():
    was = gc.isenabled()
    c = IdleCollector()
    yield c
    gc.unfreeze()
    if was:
        gc.enable()


def test_the_idle_collector_collects_cycles_only_when_called_and_due(collector):
    collector.start()
    assert not gc.isenabled() and gc.get_freeze_count() > 0
    assert collector.collect_due() == -1  # nothing allocated since the start: nothing due
    cycle = _Cycle()
    ref = weakref.ref(cycle)
    del cycle
    for _ in range(2 * collector.thresholds[0]):  # far past the young generation's threshold
        _Cycle()
    assert ref() is not None  # automatic collection is off: the cycle waits for the loop
    assert collector.collect_due() == 0
    assert ref() is None and collector.collections[0] == 1
    collector.stop()
    assert gc.isenabled()


def test_the_idle_collector_runs_older_generations_by_pythons_thresholds(collector):
    collector.start()
    t0, t1, _t2 = collector.thresholds
    generations = []
    keep = []
    for _ in range(t1 + 1):
        keep.extend(_Cycle() for _ in range(t0))  # survivors: counts grow as Python's would
        generations.append(collector.collect_due())
    assert generations[:t1] == [0] * t1 and generations[t1] == 1


def test_deadlines_and_misses_count_as_the_floor_counts():
    clock = DeadlineClock(t0=100.0, period=0.001)
    assert clock.deadline(0) == pytest.approx(100.001)
    assert clock.lateness(0, 100.0005) < 0 and clock.misses == 0  # early
    assert clock.lateness(1, 100.0025) == pytest.approx(0.0005) and clock.misses == 0
    assert clock.lateness(2, 100.0045) == pytest.approx(0.0015) and clock.misses == 1  # > 1 period
    # A 10 ms stall: the passes run back to back, each its own lateness, until on time again.
    late = [clock.lateness(k, 100.0145) for k in range(3, 14)]
    assert late[0] == pytest.approx(0.0105) and late[-1] == pytest.approx(0.0005)
    assert clock.misses == 1 + 10  # all but the last pass more than a period late


def test_cpu_affinity_pins_the_calling_thread_or_says_why_not():
    allowed = sorted(os.sched_getaffinity(0))
    assert set_cpu_affinity([]) is None and set_cpu_affinity([NO_CPU]) is None
    refusal = set_cpu_affinity([max(allowed) + 1000])
    assert refusal is not None and "not among this process's" in refusal
    seen: list[set[int]] = []

    def pinned() -> None:
        assert set_cpu_affinity([allowed[0]]) is None
        seen.append(os.sched_getaffinity(0))

    t = threading.Thread(target=pinned)
    t.start()
    t.join()
    assert seen == [{allowed[0]}]
    assert sorted(os.sched_getaffinity(0)) == allowed  # the other threads keep theirs


def test_lock_memory_locks_or_names_the_limit_it_needs():
    # In a child process: mlockall(MCL_FUTURE) would lock every later page of the test run.
    code = (
        "from slidercrank_interface.hot_loop import lock_memory\n"
        "r = lock_memory()\n"
        "print('LOCKED' if r is None else r)\n"
        "if r is None:\n"
        "    print([l for l in open('/proc/self/status') if l.startswith('VmLck')][0])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    if out.startswith("LOCKED"):
        locked_kib = int(out.split("VmLck:")[1].split()[0])
        assert locked_kib > 1000  # the interpreter's pages are locked
    else:
        assert "RLIMIT_MEMLOCK" in out and "ulimit -l" in out
    assert memory_lock_warning("x").startswith("lock_memory refused: x;")


def test_the_waiting_message_names_the_topics_and_what_is_missing():
    topics = ["/ns/joint_states", "/ns/rod_load"]
    none = waiting_message(topics, [], 3.2, 0)
    assert none.startswith("waiting 3 s for a sample on /ns/joint_states and /ns/rod_load: ")
    assert "no publisher of them on the graph yet" in none
    silent = waiting_message(topics, ["/ns/plant"], 12.0, 500)
    assert "the next sample (after 500)" in silent
    assert silent.endswith("published by /ns/plant, but no sample arrives")
