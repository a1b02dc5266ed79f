"""rosbag2 bag metadata: ``metadata.yaml`` (version 9), its topics and files, and the YAML
style yaml-cpp writes it in; the ``serialized_metadata`` of the ``rosbag2`` MCAP record."""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from slidercrank_bag.errors import BagError

if TYPE_CHECKING:
    from slidercrank_bag.qos_profiles import QosProfile

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
SERIALIZATION_FORMAT = "cdr"
RUN_RECORD_NAME = "slidercrank_run"
"""Name of the MCAP metadata record that describes the run (written first in every file)."""
ROSBAG2_RECORD_NAME = "rosbag2"

EMPTY_BAG_STARTING_TIME_NS = 2**63 - 1
"""rosbag2 leaves ``starting_time`` at time_point::max() in a bag without messages."""


class _Rosbag2Dumper(yaml.SafeDumper):
    """Block style with sequences indented under their key, as yaml-cpp writes metadata.yaml."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        return super().increase_indent(flow, False)


def dump_yaml(data: object) -> str:
    """``data`` as YAML in the style rosbag2 (yaml-cpp) writes: block style, keys in order."""
    return yaml.dump(
        data, Dumper=_Rosbag2Dumper, sort_keys=False, default_flow_style=False, width=1 << 16
    )


@dataclass(slots=True)
class TopicInfo:
    """One topic of a bag, as metadata.yaml lists it."""

    name: str
    type: str
    offered_qos_profiles: list[QosProfile] = field(default_factory=list)
    type_description_hash: str = ""
    serialization_format: str = SERIALIZATION_FORMAT
    message_count: int = 0


@dataclass(slots=True)
class FileInfo:
    """One .mcap file of a bag: its entry in ``files`` of metadata.yaml."""

    path: str
    """Relative to the bag directory."""
    starting_time_ns: int = EMPTY_BAG_STARTING_TIME_NS
    end_time_ns: int = 0
    message_count: int = 0

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_time_ns - self.starting_time_ns) if self.message_count else 0

    def add(self, log_time: int) -> None:
        self.message_count += 1
        self.starting_time_ns = min(self.starting_time_ns, log_time)
        self.end_time_ns = max(self.end_time_ns, log_time)


def build_metadata(
    files: Sequence[FileInfo],
    topics: Iterable[TopicInfo],
    custom_data: Mapping[str, str] | None = None,
    ros_distro: str = ROS_DISTRO,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a version-9 metadata.yaml (rosbag2's order).

    ``compression_format``/``compression_mode`` stay empty: rosbag2's compression modes are file
    and message compression; MCAP chunk compression is the storage's own business (as with
    ``ros2 bag record -s mcap --storage-config-file`` setting ``compression: Zstd``).
    """
    with_messages = [f for f in files if f.message_count]
    start = min((f.starting_time_ns for f in with_messages), default=EMPTY_BAG_STARTING_TIME_NS)
    end = max((f.end_time_ns for f in with_messages), default=0)
    total = sum(f.message_count for f in files)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": max(0, end - start) if with_messages else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": t.serialization_format,
                    "offered_qos_profiles": [q.to_dict() for q in t.offered_qos_profiles],
                    "type_description_hash": t.type_description_hash,
                },
                "message_count": t.message_count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.starting_time_ns},
                "duration": {"nanoseconds": f.duration_ns},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro,
    }


def write_metadata_yaml(bag_dir: Path, metadata: Mapping[str, Any]) -> Path:
    """Write ``metadata.yaml`` atomically (temporary file, fsync, rename)."""
    path = Path(bag_dir) / "metadata.yaml"
    tmp = path.with_name("metadata.yaml.tmp")
    text = dump_yaml({"rosbag2_bagfile_information": dict(metadata)})
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
    except OSError:
        tmp.unlink(missing_ok=True)  # a full disk leaves no half-written file behind
        raise
    os.replace(tmp, path)
    return path


def read_metadata_yaml(bag_dir: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory, checked for the keys
    the readers use (``relative_file_paths``, ``message_count``, ``topics_with_message_count``).

    :raises BagError: unreadable or damaged (a truncated file), saying how to rebuild it.
    """
    path = Path(bag_dir) / "metadata.yaml"
    rebuild = f"slidercrank-bag-recover {Path(bag_dir)} rebuilds it from the .mcap files"
    try:
        with open(path, encoding="utf-8") as f:
            doc = yaml.safe_load(f)
    except OSError as exc:
        raise BagError(f"cannot read '{path}': {exc.strerror or exc}") from exc
    except yaml.YAMLError as exc:
        where = getattr(exc, "problem_mark", None)
        at = f" at line {where.line + 1}" if where is not None else ""
        raise BagError(f"'{path}' is damaged (not YAML{at}, truncated?): {rebuild}") from exc
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"'{path}' has no rosbag2_bagfile_information (damaged?): {rebuild}")
    problem = _metadata_problem(info)
    if problem:
        raise BagError(f"'{path}' is damaged ({problem}; truncated?): {rebuild}")
    return info


def _metadata_problem(info: Mapping[str, Any]) -> str:
    version = info.get("version")
    if not isinstance(version, int):
        return "no version"
    # rosbag2 Jazzy (version 9) writes ros_distro last: a file cut anywhere before lacks it.
    if version >= METADATA_VERSION and "ros_distro" not in info:
        return "no ros_distro, the last key"
    paths = info.get("relative_file_paths")
    if not isinstance(paths, list) or not paths or not all(isinstance(p, str) for p in paths):
        return "no list of relative_file_paths"
    if not isinstance(info.get("message_count"), int):
        return "no message_count"
    topics = info.get("topics_with_message_count")
    if not isinstance(topics, list):
        return "no topics_with_message_count"
    for entry in topics:
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not isinstance(meta, dict) or "name" not in meta or "message_count" not in entry:
            return "a topic entry without name or message_count"
    return ""


def serialized_metadata(metadata: Mapping[str, Any]) -> str:
    """The value of ``serialized_metadata`` in the ``rosbag2`` MCAP record."""
    return dump_yaml(dict(metadata)).strip()


def package_version(dist: str) -> str:
    """Installed version of a distribution, "unknown" when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def default_bag_name(now: datetime.datetime | None = None) -> str:
    """rosbag2's default bag directory name, ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return (now or datetime.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
