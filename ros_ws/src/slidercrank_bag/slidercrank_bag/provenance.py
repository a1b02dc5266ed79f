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
from collections.abc import Iterable, Mapping
from pathlib import Path

from slidercrank_bag.errors import BagError
from slidercrank_bag.metadata import package_version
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


#: custom_data keys under which the runner stores where the graph file put the nodes.
PLACE_KEYS = ("plant_namespace", "plant_node", "controller_namespace")


def run_places(custom_data: Mapping[str, str], topics: Iterable[str]) -> dict[str, str]:
    """Where a recorded run's plant and controller were: ``{plant_namespace, plant_node,
    controller_namespace}``.

    From the runner's ``custom_data`` entries when the bag has them; else from the topics: the
    namespace holding ``joint_states`` and ``rod_load``, the one holding ``controller_status``
    (the plant's when absent), and the node name ``plant``.

    :raises BagError: no namespace of the bag holds both sensor topics, or several do.
    """
    found = {k: custom_data[k] for k in PLACE_KEYS if custom_data.get(k)}
    names = set(topics)

    def parents(leaf: str) -> set[str]:
        return {t[: -len(leaf) - 1] or "/" for t in names if t.endswith("/" + leaf)}

    if "plant_namespace" not in found:
        both = sorted(parents("joint_states") & parents("rod_load"))
        if len(both) != 1:
            what = (
                f"several namespaces of the bag hold joint_states and rod_load ({', '.join(both)})"
                if both
                else "no namespace of the bag holds both joint_states and rod_load"
            )
            raise BagError(f"where is the plant? {what}; give --namespace")
        found["plant_namespace"] = both[0]
    if "controller_namespace" not in found:
        ctrl = sorted(parents("controller_status"))
        plant_ns = found["plant_namespace"]
        found["controller_namespace"] = ctrl[0] if len(ctrl) == 1 else plant_ns
    found.setdefault("plant_node", "plant")
    return found


def bag_places(path: Path | str, given: Mapping[str, str] | None = None) -> dict[str, str]:
    """:func:`run_places` of a finished bag (directory, its metadata.yaml, or one .mcap file);
    ``given`` places (the user's) win over the bag's.

    :raises BagError: a bag that cannot be read, or whose plant cannot be found.
    """
    from slidercrank_bag.metadata import read_metadata_yaml
    from slidercrank_bag.playback import bag_mcap_files, bag_topics

    files = bag_mcap_files(Path(path))
    bag_dir = files[0].parent
    custom: dict[str, str] = {}
    if (bag_dir / "metadata.yaml").is_file():
        meta = read_metadata_yaml(bag_dir)
        custom = {str(k): str(v) for k, v in (meta.get("custom_data") or {}).items()}
    return run_places({**custom, **(given or {})}, bag_topics(files))
