"""Core tier: the SCHED_FIFO request of the hot loops and its fallback when it is refused."""

from __future__ import annotations

import json
import os
import sys

from helpers import run_to_end
from slidercrank_interface.realtime import (
    ASYNC_SENDER_BELOW_LOOP,
    DDS_BELOW_LOOP,
    FLOOR_QUIET_WINDOW_MS,
    PRIORITY_MAX,
    enter_realtime,
    raise_dds_threads,
    refusal_warning,
    set_thread_priority,
    window_target,
)

# Run in a child process: a test must not change the scheduling of the test runner itself.
_CHILD = """
import json, os, resource, sys
from slidercrank_interface.realtime import set_thread_priority
priority, drop = int(sys.argv[1]), sys.argv[2] == "drop"
if drop:
    # No real-time priority for this process, as for an ordinary user: a zero rtprio limit
    # and, when started as root (which the limit does not bind), an unprivileged user.
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    if os.geteuid() == 0:
        os.setgid(65534)
        os.setuid(65534)
refused = set_thread_priority(priority)
print(json.dumps({"refused": refused, "policy": os.sched_getscheduler(0),
                  "priority": os.sched_getparam(0).sched_priority}))
"""


def _json_of(script: str, *args: str) -> dict:
    """What a child process running ``script`` printed, as JSON."""
    out = run_to_end(
        [sys.executable, "-c", script, *args],
        capture_output=True,
        text=True,
        what="the child to end",
        check=True,
    )
    return json.loads(out.stdout)


def _child(priority: int, drop: bool, script: str = _CHILD) -> dict:
    return _json_of(script, str(priority), "drop" if drop else "keep")


def test_zero_leaves_the_scheduling_alone() -> None:
    before = os.sched_getscheduler(0)
    assert set_thread_priority(0) is None
    assert os.sched_getscheduler(0) == before


def test_a_priority_outside_the_fifo_range_is_refused_with_the_reason() -> None:
    for bad in (-1, PRIORITY_MAX + 1):
        reason = set_thread_priority(bad)
        assert reason is not None and "outside 1..99" in reason
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


def test_refused_without_privileges_the_thread_keeps_normal_priority() -> None:
    result = _child(50, drop=True)
    assert result["refused"] is not None
    assert "rtprio limit 0" in result["refused"] and "ulimit -r" in result["refused"]
    assert result["policy"] == os.SCHED_OTHER and result["priority"] == 0
    warning = refusal_warning(50, result["refused"])
    assert warning.startswith("SCHED_FIFO priority 50 refused: ")
    assert warning.endswith("running at normal priority") and "\n" not in warning


def test_granted_the_thread_runs_fifo_at_that_priority() -> None:
    result = _child(37, drop=False)
    if result["refused"] is None:  # root, CAP_SYS_NICE or an rtprio limit >= 37
        assert (result["policy"], result["priority"]) == (os.SCHED_FIFO, 37)
    else:  # an unprivileged runner: then it must be the documented fallback
        assert (result["policy"], result["priority"]) == (os.SCHED_OTHER, 0)


_DDS_CHILD = """
import json, os, sys, threading
from slidercrank_interface.realtime import raise_dds_threads
names = ("dds.shm.7411", "dds.asyn.0.3", "worker")
ready, done, tids = threading.Event(), threading.Event(), []
def worker(name):
    tid = threading.get_native_id()
    with open(f"/proc/self/task/{tid}/comm", "w") as f:
        f.write(name)  # as Fast DDS names its threads
    tids.append((name, tid))
    if len(tids) == len(names):
        ready.set()
    done.wait()
for name in names:
    threading.Thread(target=worker, args=(name,), daemon=True).start()
ready.wait(30)
raised = raise_dds_threads(int(sys.argv[1]))
policy = {name: [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority]
          for name, tid in tids}
done.set()
print(json.dumps({"raised": raised, "policy": policy, "main": os.sched_getscheduler(0)}))
"""


def test_fast_dds_threads_follow_the_hot_loop_and_only_they() -> None:
    assert raise_dds_threads(0) == []
    result = _json_of(_DDS_CHILD, "23")
    assert result["policy"]["worker"] == [os.SCHED_OTHER, 0] and result["main"] == os.SCHED_OTHER
    if result["raised"]:  # granted (root, CAP_SYS_NICE or rtprio >= 23)
        assert sorted(result["raised"]) == ["dds.asyn.0.3", "dds.shm.7411"]
        # at the hot loop's 23 less DDS_BELOW_LOOP
        assert result["policy"]["dds.shm.7411"] == [os.SCHED_FIFO, 23 - DDS_BELOW_LOOP]
        # the asynchronous sender below the executor thread (23 - 1): a holder of a writer's
        # mutex always preempts it (ASYNC_SENDER_BELOW_LOOP)
        assert result["policy"]["dds.asyn.0.3"] == [os.SCHED_FIFO, 23 - ASYNC_SENDER_BELOW_LOOP]
        assert 23 - ASYNC_SENDER_BELOW_LOOP < 23 - 1
    else:
        assert result["policy"]["dds.shm.7411"] == [os.SCHED_OTHER, 0]


def test_the_asynchronous_sender_keeps_normal_scheduling_under_a_low_hot_loop() -> None:
    # Hot loop at 2, executor at 1: no FIFO priority is left below the executor.
    result = _json_of(_DDS_CHILD, "2")
    assert result["policy"]["dds.asyn.0.3"] == [os.SCHED_OTHER, 0]
    assert "dds.asyn.0.3" not in result["raised"]
    if result["raised"]:
        assert result["policy"]["dds.shm.7411"] == [os.SCHED_FIFO, 2 - DDS_BELOW_LOOP]


_ENTER_CHILD = """
import json, os, resource, sys
from slidercrank_interface.realtime import enter_realtime
priority, drop = int(sys.argv[1]), sys.argv[2] == "drop"
if drop:  # as in _CHILD: no real-time priority and no locked memory for this process
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (0, 0))
    if os.geteuid() == 0:
        os.setgid(65534)
        os.setuid(65534)
cpu = min(os.sched_getaffinity(0))
rt = enter_realtime(priority, cpu=cpu, memory=True)
print(json.dumps({"priority": rt.priority, "warnings": list(rt.warnings), "cpu": cpu,
                  "affinity": sorted(os.sched_getaffinity(0)),
                  "policy": os.sched_getscheduler(0),
                  "param": os.sched_getparam(0).sched_priority}))
"""


def test_enter_realtime_refused_names_each_refusal_and_keeps_normal_scheduling() -> None:
    result = _child(50, drop=True, script=_ENTER_CHILD)
    assert result["priority"] == 0
    assert (result["policy"], result["param"]) == (os.SCHED_OTHER, 0)
    warnings = result["warnings"]
    assert any(w.startswith("SCHED_FIFO priority 50 refused: ") for w in warnings), warnings
    assert any(
        w.startswith("lock_memory refused: ") and "memlock limit 0 KiB" in w for w in warnings
    )
    assert all("\n" not in w for w in warnings)
    assert result["affinity"] == [result["cpu"]]  # (one's own CPU needs no privilege)


def test_enter_realtime_granted_runs_fifo_pinned_without_warnings() -> None:
    result = _child(37, drop=False, script=_ENTER_CHILD)
    assert result["affinity"] == [result["cpu"]]
    if not result["warnings"]:  # root, CAP_SYS_NICE + CAP_IPC_LOCK or generous limits
        assert result["priority"] == 37
        assert (result["policy"], result["param"]) == (os.SCHED_FIFO, 37)
    else:  # an unprivileged runner: the documented fallback for what was refused
        assert result["priority"] in (0, 37)


def test_enter_realtime_zero_changes_nothing() -> None:
    before = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
    rt = enter_realtime(0)
    assert (rt.priority, rt.warnings) == (0, ())
    assert (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0))) == before


_OTHER_THREAD_CHILD = """
import json, os, threading
from slidercrank_interface.realtime import set_thread_priority
started, done = threading.Event(), threading.Event()
worker = threading.Thread(target=lambda: (started.set(), done.wait()), daemon=True)
worker.start()
started.wait(30)
refused = set_thread_priority(23, worker.native_id)
out = {"refused": refused, "worker": [os.sched_getscheduler(worker.native_id),
                                      os.sched_getparam(worker.native_id).sched_priority],
       "main": os.sched_getscheduler(0)}
done.set()
print(json.dumps(out))
"""


def test_a_priority_for_another_thread_changes_that_thread_only() -> None:
    result = _json_of(_OTHER_THREAD_CHILD)
    assert result["main"] == os.SCHED_OTHER
    if result["refused"] is None:
        assert result["worker"] == [os.SCHED_FIFO, 23]
    else:
        assert result["worker"] == [os.SCHED_OTHER, 0]


def test_the_window_target_is_met_by_a_graph_without_a_window_above_the_limit() -> None:
    # Issue 28 item 6: the floor's noise excuses a graph window above 5 ms, it is not needed
    # for a pass (the lead's quiet run: graph max 2.83 ms, floor 3.11 ms, printed NOT JUDGED).
    assert window_target(0, 3.11) is True
    assert window_target(0, 1.0) is True
    assert window_target(0, float("nan")) is True
    # A window above the limit beside a quiet floor: missed.
    assert window_target(1, FLOOR_QUIET_WINDOW_MS - 0.01) is False
    # ... beside a floor that reached 2 ms itself (or gave no figure): not judged.
    assert window_target(3, FLOOR_QUIET_WINDOW_MS) is None
    assert window_target(1, 44.2) is None
    assert window_target(1, float("nan")) is None
