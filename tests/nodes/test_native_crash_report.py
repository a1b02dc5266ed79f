"""Nodes tier: a native crash inside a node's process leaves the Python stacks in its log."""

from __future__ import annotations

import signal
import sys

from helpers import run_to_end

_CRASHER = """
import ctypes, sys
from slidercrank_interface.ros_main import run_node

def make_the_node_that_crashes():
    ctypes.string_at(0)  # a read of address 0, as a native library's bug would do

sys.exit(run_node(make_the_node_that_crashes, "crasher", ["crasher"]))
"""


def test_a_segfault_in_a_node_prints_the_stack_of_every_thread() -> None:
    out = run_to_end(
        [sys.executable, "-c", _CRASHER],
        capture_output=True,
        text=True,
        what="the crashing node to end",
    )
    assert out.returncode == -signal.SIGSEGV
    assert "Fatal Python error: Segmentation fault" in out.stderr
    assert "make_the_node_that_crashes" in out.stderr
