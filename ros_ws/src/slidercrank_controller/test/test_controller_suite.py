"""``colcon test`` entry of slidercrank_controller: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/core/test_controller_laws.py",
    "tests/core/test_controller_profile.py",
    "tests/core/test_controller_turning_points.py",
    "tests/core/test_startup_strategy.py",
    "tests/nodes/test_controller_node.py",
)


def test_controller_suite() -> None:
    run_package_suite(SUITE)
