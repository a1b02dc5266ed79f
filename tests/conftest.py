"""Fixtures shared by the three test tiers.

Isolation: the whole session runs on localhost-only discovery and a random ROS domain id, set in
``os.environ`` before any rclpy import so in-process nodes and every child process inherit them;
concurrent test runs on one machine therefore never see each other. At the end, Fast DDS
shared-memory segments left by killed processes are cleaned (``fastdds shm clean`` removes only
segments whose owner is gone).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from slidercrank_interface.ros_env import isolated_env

REPO = Path(__file__).resolve().parents[1]

os.environ.update(isolated_env())

sys.path.insert(0, str(Path(__file__).resolve().parent))


def pytest_report_header(config: pytest.Config) -> str:
    return (
        f"ROS_DOMAIN_ID={os.environ['ROS_DOMAIN_ID']} "
        f"ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE']}"
    )


def pytest_sessionfinish(session: pytest.Session, exitstatus: int) -> None:
    fastdds = shutil.which("fastdds") or str(Path(sys.executable).with_name("fastdds"))
    if Path(fastdds).exists():
        subprocess.run([fastdds, "shm", "clean"], capture_output=True, timeout=60, check=False)


@pytest.fixture
def rclpy_context() -> Iterator[object]:
    """A private rclpy context for an in-process node test, shut down afterwards."""
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context)
    try:
        yield context
    finally:
        context.try_shutdown()
