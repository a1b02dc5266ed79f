"""``colcon test`` entry of slidercrank_interface: its part of the repository's suite.

colcon runs pytest in this package's directory; the suite lives at the repository root with its
shared fixtures (``tests/conftest.py``), so this runs those files there, in a child pytest.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[4]
SUITE = (
    "tests/core/test_hardware.py",
    "tests/core/test_architecture.py",
    "tests/core/test_qos_adapter.py",
    "tests/nodes/test_isolation.py",
)


def test_interface_suite() -> None:
    missing = [f for f in SUITE if not (REPO / f).is_file()]
    assert not missing, f"test files gone: {missing}"
    res = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *SUITE],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=1800,
        check=False,
    )
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
