"""``colcon test`` entry of slidercrank_plant: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/nodes/test_plant_node.py",
    "tests/nodes/test_parameter_files.py",
)


def test_plant_suite() -> None:
    run_package_suite(SUITE)
