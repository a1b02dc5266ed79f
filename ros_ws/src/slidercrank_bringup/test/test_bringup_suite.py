"""``colcon test`` entry of slidercrank_bringup: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = ("tests/core/test_conformance_checks.py", "tests/core/test_conformance_registry.py")


def test_bringup_suite() -> None:
    run_package_suite(SUITE)
