"""``colcon test`` entry of slidercrank_analysis: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/core/test_analysis.py",
    "tests/core/test_controller_closed_loop.py",
)


def test_analysis_suite() -> None:
    run_package_suite(SUITE)
