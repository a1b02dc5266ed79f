"""Nodes tier: the recorder's bag writer thread takes ``writer_thread_priority`` in realtime
(and only the writer thread), and a refusal is a warning with normal scheduling."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

from helpers import run_to_end

# A child process: the priorities must not touch the test runner's threads.
_CHILD = """
import json, os, resource, sys
import rclpy
from rclpy.parameter import Parameter
from slidercrank_bag.recorder_node import RecorderNode
out, writer, drop = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "drop"
rclpy.init()
warnings = []
node = RecorderNode([Parameter("output", value=out), Parameter("topics", value=["/nothing"]),
                     Parameter("thread_priority", value=0),
                     Parameter("writer_thread_priority", value=writer)])
node.get_logger().warn = warnings.append  # (what the node says, caught)
if drop:  # from here no real-time priority for this process, as for an ordinary user
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    if os.geteuid() == 0:
        os.setgid(65534)
        os.setuid(65534)  # (glibc applies it to every thread)
node._take_priority()
tid = node.sink.writer_tid
print(json.dumps({"writer": [os.sched_getscheduler(tid), os.sched_getparam(tid).sched_priority],
                  "main": os.sched_getscheduler(0), "got": node.writer_priority,
                  "warnings": warnings}), flush=True)
node.sink.close()
node.destroy_node()
rclpy.shutdown()
"""


def _child(tmp_path: Path, writer: int, drop: bool) -> dict:
    out = tmp_path / "bag"
    result = run_to_end(
        [sys.executable, "-c", _CHILD, str(out), str(writer), "drop" if drop else "keep"],
        capture_output=True,
        text=True,
        what="the recorder child to end",
        check=True,
    )
    line = [ln for ln in result.stdout.splitlines() if ln.startswith("{")][-1]
    return json.loads(line)


def test_the_writer_thread_runs_fifo_below_the_spinning_thread(tmp_path: Path) -> None:
    result = _child(tmp_path, 23, drop=False)
    assert result["main"] == os.SCHED_OTHER  # thread_priority 0: the spinning thread as it was
    if not result["warnings"]:  # root, CAP_SYS_NICE or an rtprio limit >= 23
        assert result["writer"] == [os.SCHED_FIFO, 23] and result["got"] == 23
    else:
        assert result["writer"] == [os.SCHED_OTHER, 0] and result["got"] == 0


def test_a_refused_writer_priority_is_a_warning_and_normal_scheduling(tmp_path: Path) -> None:
    result = _child(tmp_path, 23, drop=True)
    assert result["writer"] == [os.SCHED_OTHER, 0] and result["got"] == 0
    assert len(result["warnings"]) == 1, result["warnings"]
    assert result["warnings"][0].startswith("bag writer thread: SCHED_FIFO priority 23 refused: ")
    assert result["warnings"][0].endswith("running at normal priority")


def test_zero_leaves_the_writer_thread_alone(tmp_path: Path) -> None:
    result = _child(tmp_path, 0, drop=False)
    assert result["writer"] == [os.SCHED_OTHER, 0] and result["got"] == 0
    assert result["warnings"] == []
