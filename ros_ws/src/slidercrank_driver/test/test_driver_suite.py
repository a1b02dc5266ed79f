"""``colcon test`` entry of slidercrank_driver: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/core/test_driver_kit.py",
    "tests/core/test_contract_docs.py",
    "tests/nodes/test_driver_node.py",
)


def test_driver_suite() -> None:
    run_package_suite(SUITE)
