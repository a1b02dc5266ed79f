"""Graph tier: the setup command refuses bad invocations with a message, not a traceback."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from helpers import REPO, run_to_end


def _older_python() -> str | None:
    """An interpreter older than 3.11 that really runs (pyenv shims may not)."""
    candidates = [shutil.which(n) for n in ("python3.10", "python3.9")]
    for pattern in ("3.10*/bin/python3", "3.[89]*/bin/python3"):
        candidates += [str(p) for p in sorted(Path("/root/.pyenv/versions").glob(pattern))]
    for c in filter(None, candidates):
        res = subprocess.run(
            [c, "-c", "import sys; print(sys.version_info[:2] < (3, 11))"],
            capture_output=True,
            text=True,
            check=False,
        )
        if res.returncode == 0 and res.stdout.strip() == "True":
            return c
    return None


OLDER_PYTHON = _older_python()


@pytest.mark.skipif(OLDER_PYTHON is None, reason="needs an interpreter older than 3.11")
def test_setup_with_an_older_python_says_what_is_wrong():
    assert OLDER_PYTHON is not None
    res = run_to_end(
        ["bash", str(REPO / "scripts/setup.sh")],
        env={"PATH": "/usr/bin:/bin", "HOME": "/root", "SLIDERCRANK_PYTHON": OLDER_PYTHON},
        capture_output=True,
        text=True,
        what="setup.sh to refuse the older Python",
    )
    assert res.returncode == 1
    assert "Python 3.11 is required" in res.stderr
    assert f"found {OLDER_PYTHON} = 3." in res.stderr
    assert "Traceback" not in res.stderr + res.stdout


def test_setup_check_reports_complete():
    res = run_to_end(
        ["bash", str(REPO / "scripts/setup.sh"), "--check"],
        capture_output=True,
        what="setup.sh --check to end",
    )
    assert res.returncode == 0
