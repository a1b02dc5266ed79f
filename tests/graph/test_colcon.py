"""Graph tier: the workspace builds and tests with colcon as a ROS user runs it, over the wheels.

``colcon build`` builds every package of ``ros_ws/src`` (the rosidl interfaces with CMake, the
Python packages with setup.py) into a workspace of the test's own; ``colcon test`` then runs a
package's own ``test/`` against the *installed* package, and the installed executables start from
``install/setup.bash`` alone. The ament resource index is the venv's prefix (``AMENT_PREFIX_PATH``),
as ``scripts/setup.sh`` builds the interfaces.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import REPO, VENV_BIN, run_to_end

pytestmark = pytest.mark.graph

COLCON = VENV_BIN / "colcon"
#: Packages with tests of their own (``test/``): ``colcon test`` runs every one of them from the
#: installed package, and each needs no ROS graph (the graph tiers stay in the repository's tests/).
TESTED = tuple(sorted(p.parent.name for p in (REPO / "ros_ws" / "src").glob("*/test")))
#: A build of the whole workspace is minutes on a loaded 2-core machine; a hang is still caught.
COLCON_GIVE_UP_S = 1200.0


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env["AMENT_PREFIX_PATH"] = str(Path(sys.prefix))
    return env


def _run(ws: Path, argv: list[str], what: str) -> subprocess.CompletedProcess:
    """``argv`` in the workspace ``ws`` with the venv's tools, its output kept; must succeed."""
    res = run_to_end(
        argv,
        what=what,
        give_up=COLCON_GIVE_UP_S,
        cwd=ws,
        env=_env(),
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stdout[-4000:] + res.stderr[-2000:]
    return res


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of the sources, built with ``colcon build`` (the packages' sources, nothing built)."""
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(
        REPO / "ros_ws" / "src",
        ws / "src",
        ignore=shutil.ignore_patterns("build", "install", "log", "__pycache__", "*.egg-info"),
    )
    _run(ws, [str(COLCON), "build", "--event-handlers", "console_direct-"], "colcon build")
    return ws


def test_colcon_build_installs_every_package(workspace: Path) -> None:
    sources = sorted(p.parent.name for p in (workspace / "src").glob("*/package.xml"))
    installed = sorted(p.name for p in (workspace / "install").iterdir() if p.is_dir())
    assert installed == sources
    assert (workspace / "install" / "slidercrank_plant" / "lib" / "slidercrank_plant").is_dir()


def test_installed_workspace_runs_from_its_setup_script(workspace: Path) -> None:
    # The installed packages, not the venv's editable ones: the module must lie in install/.
    probe = (
        "import slidercrank_msgs.msg as m, slidercrank_plant; "
        "print(m.ActuatorCommand.__name__, slidercrank_plant.__file__)"
    )
    res = _run(
        workspace,
        ["bash", "-c", f'source install/setup.bash && "{sys.executable}" -c "{probe}"'],
        "the installed workspace's import",
    )
    name, path = res.stdout.split()
    assert name == "ActuatorCommand"
    assert Path(path).is_relative_to(workspace / "install")


def test_colcon_test_runs_every_packages_own_tests(workspace: Path) -> None:
    assert len(TESTED) >= 8, TESTED  # every Python package but the rig example
    _run(workspace, [str(COLCON), "test", "--event-handlers", "console_direct-"], "colcon test")
    result = subprocess.run(
        [str(COLCON), "test-result", "--all"],
        cwd=workspace,
        env=_env(),
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )
    match = re.search(r"Summary: (\d+) tests, (\d+) errors, (\d+) failures", result.stdout)
    assert match, result.stdout[-2000:]
    tests, errors, failures = (int(g) for g in match.groups())
    assert errors == failures == 0, result.stdout[-4000:]
    # Every test of every package's test/ ran, as the repository's pytest collects them.
    collected = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "--collect-only",
            "-q",
            "-p",
            "no:cacheprovider",
            *(str(REPO / "ros_ws/src" / p / "test") for p in TESTED),
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=False,
        timeout=120,
    )
    n = re.search(r"(\d+) tests? collected", collected.stdout)
    assert n, collected.stdout[-2000:]
    assert tests == int(n.group(1)) > 0
