"""How a run was made: software versions, source revision, machine, command line (no rclpy).

The recorder stores this in the bag's ``custom_data`` (keys ``slidercrank.*``), so that a bag
found later says which code and configuration produced it.
"""

from __future__ import annotations

import datetime
import os
import platform
import shlex
import subprocess
import sys
from pathlib import Path

from slidercrank_bag.bag_format import package_version
from slidercrank_interface.ros_env import discovery_range

DISTRIBUTIONS = (
    "slidercrank_bringup", "slidercrank_plant", "slidercrank_controller", "ros-rclpy",
    "ros-rmw-fastrtps-cpp", "ros-fastrtps", "mcap", "mcap-ros2-support", "rosbags", "numpy",
)  # fmt: skip


def git_revision(path: Path) -> str:
    """``<commit>`` or ``<commit>-dirty`` of the git work tree holding ``path``, "" if none."""
    try:
        rev = subprocess.run(
            ["git", "-C", str(path), "rev-parse", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(path), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
    except (OSError, subprocess.SubprocessError):
        return ""
    return f"{rev}-dirty" if dirty else rev


def run_info(argv: list[str] | None = None) -> dict[str, str]:
    """The ``slidercrank.*`` custom_data entries describing this process and its software."""
    info = {
        "slidercrank.created": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "slidercrank.command": shlex.join(sys.argv if argv is None else argv),
        "slidercrank.host": platform.node(),
        "slidercrank.python": platform.python_version(),
        "slidercrank.platform": platform.platform(),
        "slidercrank.ros_domain_id": os.environ.get("ROS_DOMAIN_ID", ""),
        "slidercrank.ros_discovery_range": discovery_range(),
        "slidercrank.rmw_implementation": os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
        "slidercrank.git_revision": git_revision(Path(__file__).resolve().parent),
    }
    for dist in DISTRIBUTIONS:
        info[f"slidercrank.version.{dist}"] = package_version(dist)
    return info
