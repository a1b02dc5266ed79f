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
from typing import TYPE_CHECKING

import pytest

from slidercrank_interface.ros_env import isolated_env

if TYPE_CHECKING:
    from helpers import LockstepRecording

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


@pytest.fixture(scope="session")
def lockstep_recording(tmp_path_factory: pytest.TempPathFactory) -> LockstepRecording:
    """The graph in lockstep, recorded once per session for the tests that only read the run
    (test_report.py, test_lockstep_identity.py): each recording costs half a minute here, and
    their claims (the report's numbers, bit-identity with the offline loop, lossless counts)
    hold for any such run. Tests whose subject is the run itself (kills, stalls, the main job's
    command, the live view) record their own.
    """
    from helpers import LOCKSTEP_DURATION_S, LOCKSTEP_PULSES, LockstepRecording
    from slidercrank_bringup.graph import load_graph
    from slidercrank_bringup.runner import record_run

    run_dir = tmp_path_factory.mktemp("lockstep_recording")
    specs = load_graph()
    specs["controller"].parameters.update(LOCKSTEP_PULSES)
    failure = record_run(
        specs,
        run_dir,
        lockstep=True,
        duration=LOCKSTEP_DURATION_S,
        env=dict(os.environ),
        quiet=True,
    )
    assert failure is None, failure
    return LockstepRecording(specs, run_dir, dict(LOCKSTEP_PULSES), LOCKSTEP_DURATION_S)
