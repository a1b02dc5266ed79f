"""``colcon test`` entry of slidercrank_model: its part of the repository's suite (see
:func:`helpers.run_package_suite`)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[4] / "tests"))

from helpers import run_package_suite

SUITE = (
    "tests/core/test_plant_dynamics.py",
    "tests/core/test_plant_integration.py",
    "tests/core/test_plant_params.py",
)


def test_model_suite() -> None:
    run_package_suite(SUITE)
