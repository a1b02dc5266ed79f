"""``colcon test`` entry of slidercrank_interface: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/core/test_hardware.py",
    "tests/core/test_architecture.py",
    "tests/core/test_qos_adapter.py",
    "tests/nodes/test_isolation.py",
)


def test_interface_suite() -> None:
    run_package_suite(SUITE)
