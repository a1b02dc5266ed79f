"""rosbag2-compatible MCAP bags, written without rclpy.

What a bag is here is what ``ros2 bag record -s mcap`` (rosbag2 Jazzy) writes, so that rosbag2,
Foxglove, PlotJuggler, rosbags and mcap-ros2-support open it:

- a bag *directory* holding ``<name>_<i>.mcap`` files (more than one when split by size or
  duration) and a ``metadata.yaml`` of rosbag2 metadata version 9 listing all of them;
- each MCAP file has the ``ros2`` profile; one schema per message type named ``pkg/msg/Type``,
  encoding ``ros2msg``, data = the type's ``.msg`` text followed by every dependency (a line of 80
  ``=``, ``MSG: pkg/Type`` and its text, recursively, each once; exactly rosbag2's
  ``LocalMessageDefinitionSource``); one channel per topic with message encoding ``cdr`` and the
  metadata ``offered_qos_profiles`` (YAML list, every key, enum names as strings: version 9) and
  ``topic_type_hash`` (``RIHS01_...``);
- message ``log_time`` = receive time, ``publish_time`` = send time, ``data`` = the CDR bytes
  including the 4-byte encapsulation header; ``sequence`` = the publisher's sequence number
  (modulo 2**32, 0 when unknown);
- chunks (zstd by default) with message indexes, and a summary with schemas, channels, a
  Statistics record, chunk/metadata/attachment indexes and summary offsets;
- a ``rosbag2`` metadata record (key ``serialized_metadata``: the bag's metadata as YAML, as
  rosbag2's ``update_metadata`` writes it) at the end of every file.

How a bag says how it was made: ``custom_data`` (a string map in ``metadata.yaml`` and in the
``rosbag2`` record) and a ``slidercrank_run`` metadata record written at the *start* of every
file, so the run description survives a recorder that was killed before it closed the bag; files
given to :meth:`BagWriter.add_attachment` become MCAP attachments of the first file.

Durability: every chunk, once closed, is handed to the operating system at once (no user-space
buffering), and a chunk is closed when it reaches ``chunk_size`` bytes or is ``chunk_interval_s``
old. After a SIGKILL (the OS still holds what was written) or a power loss (what reached the disk),
:mod:`slidercrank_bag.recover` restores everything up to the last complete chunk.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import struct
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

ROS_DISTRO = "jazzy"
METADATA_VERSION = 9
STORAGE_IDENTIFIER = "mcap"
PROFILE = "ros2"
SERIALIZATION_FORMAT = "cdr"
RUN_RECORD_NAME = "slidercrank_run"
"""Name of the MCAP metadata record that describes the run (written first in every file)."""
ROSBAG2_RECORD_NAME = "rosbag2"

DEFAULT_CHUNK_SIZE = 256 * 1024
"""Uncompressed chunk size [bytes] (rosbag2: 768 KiB); smaller bounds what a kill loses."""
DEFAULT_CHUNK_INTERVAL_S = 0.5
"""Longest time a chunk stays open [s]: at 1 kHz a SIGKILL loses at most about this much."""

DURATION_INFINITE_NS = 2**63 - 1
"""rmw's RMW_DURATION_INFINITE, {9223372036 s, 854775807 ns}."""
EMPTY_BAG_STARTING_TIME_NS = 2**63 - 1
"""rosbag2 leaves ``starting_time`` at time_point::max() in a bag without messages."""

_SEPARATOR = "=" * 80
_PRIMITIVE_TYPES = frozenset(
    {
        "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
        "int32", "uint32", "int64", "uint64", "string", "wstring",
    }
)  # fmt: skip
# rosbag2's dependency pattern for .msg text: the type at the start of a field line.
_MSG_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_IDL_INCLUDE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_ROS_NAME = r"[a-zA-Z][a-zA-Z0-9_]*"
_TYPE_NAME = re.compile(rf"^({_ROS_NAME})/(?:({_ROS_NAME})/)?({_ROS_NAME})$")


class BagError(RuntimeError):
    """A bag cannot be written or read; the message says which file and why."""


# --------------------------------------------------------------------------------------------
# QoS as rosbag2 stores it
# --------------------------------------------------------------------------------------------

# rmw enum values (rmw/types.h, Jazzy) and the names rmw_qos_*_to_str() gives them.
_HISTORY = {0: "system_default", 1: "keep_last", 2: "keep_all", 3: "unknown"}
_RELIABILITY = {
    0: "system_default", 1: "reliable", 2: "best_effort", 3: "unknown", 4: "best_available",
}  # fmt: skip
_DURABILITY = {
    0: "system_default", 1: "transient_local", 2: "volatile", 3: "unknown", 4: "best_available",
}  # fmt: skip
_LIVELINESS = {
    0: "system_default", 1: "automatic", 3: "manual_by_topic", 4: "unknown", 5: "best_available",
}  # fmt: skip


def _policy_name(table: Mapping[int, str], value: int | str, what: str) -> str:
    if isinstance(value, str):
        name = value.lower()
        if name not in table.values():
            raise ValueError(
                f"unknown QoS {what} {value!r}; expected one of {sorted(table.values())}"
            )
        return name
    if int(value) not in table:
        raise ValueError(f"unknown QoS {what} value {value}; expected one of {sorted(table)}")
    return table[int(value)]


def _split_ns(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


@dataclass(frozen=True, slots=True)
class QosProfile:
    """One offered QoS profile, as rosbag2 records it (rmw's fields, durations in ns).

    The defaults are what a Fast DDS publisher with rclpy's default profile is seen to offer from
    another process: history is not sent by discovery (``unknown``, depth 0) and the durations are
    infinite.
    """

    history: str = "unknown"
    depth: int = 0
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline_ns: int = DURATION_INFINITE_NS
    lifespan_ns: int = DURATION_INFINITE_NS
    liveliness: str = "automatic"
    liveliness_lease_duration_ns: int = DURATION_INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "history", _policy_name(_HISTORY, self.history, "history"))
        object.__setattr__(
            self, "reliability", _policy_name(_RELIABILITY, self.reliability, "reliability")
        )
        object.__setattr__(
            self, "durability", _policy_name(_DURABILITY, self.durability, "durability")
        )
        object.__setattr__(
            self, "liveliness", _policy_name(_LIVELINESS, self.liveliness, "liveliness")
        )
        for name in ("deadline_ns", "lifespan_ns", "liveliness_lease_duration_ns", "depth"):
            if int(getattr(self, name)) < 0:
                raise ValueError(f"QoS {name} = {getattr(self, name)} must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        """The version-9 mapping, keys in rosbag2's order."""
        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": _split_ns(int(self.deadline_ns)),
            "lifespan": _split_ns(int(self.lifespan_ns)),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": _split_ns(int(self.liveliness_lease_duration_ns)),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> QosProfile:
        """Parse a version-9 (names) or version-8 (integers) mapping."""

        def ns(key: str) -> int:
            t = d.get(key, {"sec": 0, "nsec": 0})
            return int(t["sec"]) * 1_000_000_000 + int(t["nsec"])

        return cls(
            history=d.get("history", "unknown"),
            depth=int(d.get("depth", 0)),
            reliability=d.get("reliability", "reliable"),
            durability=d.get("durability", "volatile"),
            deadline_ns=ns("deadline"),
            lifespan_ns=ns("lifespan"),
            liveliness=d.get("liveliness", "automatic"),
            liveliness_lease_duration_ns=ns("liveliness_lease_duration"),
            avoid_ros_namespace_conventions=bool(d.get("avoid_ros_namespace_conventions", False)),
        )


def dump_qos_profiles(profiles: Sequence[QosProfile]) -> str:
    """The channel-metadata string: a YAML block list, as rosbag2's serialize_rclcpp_qos_vector."""
    if not profiles:
        return ""
    return _dump_yaml([p.to_dict() for p in profiles])


def parse_qos_profiles(text: str | Sequence[Mapping[str, Any]] | None) -> list[QosProfile]:
    """Parse ``offered_qos_profiles`` from channel metadata (a YAML string) or metadata.yaml."""
    if not text:
        return []
    items = yaml.safe_load(text) if isinstance(text, str) else text
    return [QosProfile.from_dict(item) for item in items or []]


# --------------------------------------------------------------------------------------------
# Message definitions from the installed interface packages
# --------------------------------------------------------------------------------------------


class DefinitionNotFoundError(LookupError):
    """No .msg/.idl file for a type under any share directory searched."""


def share_search_path() -> list[Path]:
    """Directories holding ``<pkg>/msg/*.msg``: ``AMENT_PREFIX_PATH`` entries, then the venv.

    The ROS wheels install every interface package under ``<venv>/share`` and do not set
    ``AMENT_PREFIX_PATH``; a colcon or apt install sets it.
    """
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in out:
            out.append(share)
    return out


def split_type_name(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, interface kind, Type).

    :raises ValueError: for a name of another shape.
    """
    m = _TYPE_NAME.match(type_name)
    if not m:
        raise ValueError(f"type name {type_name!r} is not of the form pkg/msg/Type or pkg/Type")
    return m.group(1), m.group(2) or "msg", m.group(3)


@dataclass(frozen=True, slots=True)
class MessageDefinition:
    """The schema of one type as rosbag2 writes it."""

    type_name: str
    encoding: str
    """``ros2msg``, ``ros2idl`` or ``unknown`` (no definition found: rosbag2 leaves it empty)."""
    text: str
    type_hash: str
    """``RIHS01_<sha256>`` from the package's type description, "" when there is none."""


class MessageDefinitionSource:
    """Finds .msg texts and type hashes in the installed share directories (cached)."""

    def __init__(self, search_path: Sequence[Path] | None = None) -> None:
        self._search = list(search_path) if search_path is not None else share_search_path()
        self._files: dict[tuple[str, str], str] = {}
        self._definitions: dict[str, MessageDefinition] = {}

    def _find(self, pkg: str, kind: str, name: str, ext: str) -> Path | None:
        for share in self._search:
            candidate = share / pkg / kind / f"{name}{ext}"
            if candidate.is_file():
                return candidate
        return None

    def _read(self, type_name: str, ext: str) -> str:
        key = (type_name, ext)
        if key not in self._files:
            pkg, kind, name = split_type_name(type_name)
            path = self._find(pkg, kind, name, ext)
            if path is None:
                searched = ", ".join(str(s) for s in self._search) or "(nothing)"
                raise DefinitionNotFoundError(
                    f"no {pkg}/{kind}/{name}{ext} under any share directory ({searched})"
                )
            self._files[key] = path.read_text(encoding="utf-8")
        return self._files[key]

    def type_hash(self, type_name: str) -> str:
        """The RIHS01 type hash from ``share/<pkg>/msg/<Type>.json`` ("" when absent)."""
        pkg, kind, name = split_type_name(type_name)
        path = self._find(pkg, kind, name, ".json")
        if path is None:
            return ""
        full = f"{pkg}/{kind}/{name}"
        try:
            hashes = json.loads(path.read_text(encoding="utf-8")).get("type_hashes", [])
        except (OSError, ValueError):
            return ""
        for entry in hashes:
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
        return ""

    def _full_text(self, root: str, ext: str, tag: str) -> str:
        seen: set[str] = set()

        def deps_of(type_name: str, text: str) -> list[str]:
            pkg = split_type_name(type_name)[0]
            if ext == ".idl":
                return sorted(set(_IDL_INCLUDE.findall(text)))
            found: set[str] = set()
            for t in _MSG_FIELD_TYPE.findall(text):
                if t in _PRIMITIVE_TYPES:
                    continue
                found.add(t if "/" in t else f"{pkg}/{t}")
            return sorted(found)  # rosbag2 keeps them in a std::set: sorted

        def append(type_name: str, depth: int) -> str:
            if depth <= 0:
                raise BagError(f"dependency recursion too deep resolving {root}")
            text = self._read(type_name, ext)
            out = text
            for dep in deps_of(type_name, text):
                if dep in seen:
                    continue
                seen.add(dep)
                out += f"\n{_SEPARATOR}\n{tag}: {dep}\n" + append(dep, depth - 1)
            return out

        return append(root, 50)

    def definition(self, type_name: str) -> MessageDefinition:
        """The full text of ``type_name`` with all dependencies (rosbag2's format).

        Falls back to the .idl files like rosbag2 when there is no .msg, and to an empty
        definition with encoding ``unknown`` when there is neither.
        """
        if type_name in self._definitions:
            return self._definitions[type_name]
        type_hash = self.type_hash(type_name)
        try:
            d = MessageDefinition(
                type_name, "ros2msg", self._full_text(type_name, ".msg", "MSG"), type_hash
            )
        except DefinitionNotFoundError:
            try:
                text = f"{_SEPARATOR}\nIDL: {type_name}\n" + self._full_text(
                    type_name, ".idl", "IDL"
                )
                d = MessageDefinition(type_name, "ros2idl", text, type_hash)
            except DefinitionNotFoundError:
                d = MessageDefinition(type_name, "unknown", "", type_hash)
        self._definitions[type_name] = d
        return d


# --------------------------------------------------------------------------------------------
# metadata.yaml
# --------------------------------------------------------------------------------------------


class _Rosbag2Dumper(yaml.SafeDumper):
    """Block style with sequences indented under their key, as yaml-cpp writes metadata.yaml."""

    def increase_indent(self, flow: bool = False, indentless: bool = False) -> None:
        return super().increase_indent(flow, False)


def _dump_yaml(data: object) -> str:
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
    text = _dump_yaml({"rosbag2_bagfile_information": dict(metadata)})
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    return path


def read_metadata_yaml(bag_dir: Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag directory."""
    path = Path(bag_dir) / "metadata.yaml"
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or "rosbag2_bagfile_information" not in doc:
        raise BagError(f"{path} has no rosbag2_bagfile_information")
    return doc["rosbag2_bagfile_information"]


def serialized_metadata(metadata: Mapping[str, Any]) -> str:
    """The value of ``serialized_metadata`` in the ``rosbag2`` MCAP record."""
    return _dump_yaml(dict(metadata)).strip()


def package_version(dist: str) -> str:
    """Installed version of a distribution, "unknown" when it is not installed."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "unknown"


def default_library() -> str:
    """The MCAP header's library string: this package and the MCAP writer underneath."""
    own = package_version("slidercrank_bag")
    return f"slidercrank_bag {own}; mcap-python {package_version('mcap')}"


def default_bag_name(now: datetime.datetime | None = None) -> str:
    """rosbag2's default bag directory name, ``rosbag2_YYYY_MM_DD-HH_MM_SS``."""
    return (now or datetime.datetime.now()).strftime("rosbag2_%Y_%m_%d-%H_%M_%S")


# --------------------------------------------------------------------------------------------
# Writing
# --------------------------------------------------------------------------------------------


class _UnbufferedFile:
    """A write-only file without user-space buffering that counts its position.

    mcap's Writer hands a whole record (a closed chunk, an index) to ``write`` at a time; passing
    it through at once means a closed chunk is in the OS even if this process is killed next.
    Not an ``io.RawIOBase`` on purpose: mcap wraps those in a BufferedWriter.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


_COMPRESSION = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}


# A Message record's opcode, length, channel id, sequence, log and publish time (then the data).
_MESSAGE_RECORD = struct.Struct("<BQHIQQ")
_MESSAGE_FIELDS = _MESSAGE_RECORD.size - 9  # the length counts the fields after opcode + length
_MESSAGE_OPCODE = int(Opcode.MESSAGE)


class McapFileWriter:
    """One MCAP file of the ``ros2`` profile (schemas, channels, messages, records).

    Messages take a lean path (:meth:`write`): what mcap's ``Writer.add_message`` does - the
    file's statistics, the chunk's times and message index, the Message record - written in
    place with one ``struct`` call instead of a ``Message`` object and six, about a third of its
    cost per message; the bytes are the same (tests/core/test_bag_format.py compares them with
    mcap's own writer). It reads the writer's private state, so mcap is pinned exactly.
    """

    def __init__(
        self,
        path: Path,
        *,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        chunk_interval_s: float = DEFAULT_CHUNK_INTERVAL_S,
        library: str = "",
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(
                f"chunk compression {compression!r}; expected one of {list(_COMPRESSION)}"
            )
        if chunk_size < 1024:
            raise ValueError(f"chunk_size = {chunk_size} B is below the minimum of 1024 B")
        if chunk_interval_s <= 0.0:
            raise ValueError(f"chunk_interval_s = {chunk_interval_s} s must be > 0")
        self.path = Path(path)
        self._file = _UnbufferedFile(self.path)
        self._writer = Writer(
            self._file,  # type: ignore[arg-type]
            chunk_size=chunk_size,
            compression=_COMPRESSION[compression],
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._chunk_interval_s = chunk_interval_s
        self._schemas: dict[str, int] = {}
        self.channels: dict[str, int] = {}
        self.info = FileInfo(self.path.name)
        self._last_pos = 0
        self._pending = 0
        self._chunk_opened: float | None = None
        self._closed = False
        self._writer.start(profile=PROFILE, library=library or default_library())
        # mcap 1.6.0's Writer internals the lean message path updates (see the class docstring).
        self._statistics = self._writer._Writer__statistics  # type: ignore[attr-defined]
        self._chunk = self._writer._Writer__chunk_builder  # type: ignore[attr-defined]
        self._finalize_chunk = self._writer._Writer__finalize_chunk  # type: ignore[attr-defined]
        self._chunk_size = chunk_size

    # -- setup -----------------------------------------------------------------------------
    def add_schema(self, definition: MessageDefinition) -> int:
        if definition.type_name not in self._schemas:
            self._schemas[definition.type_name] = self._writer.register_schema(
                name=definition.type_name,
                encoding=definition.encoding,
                data=definition.text.encode("utf-8"),
            )
        return self._schemas[definition.type_name]

    def add_channel(self, topic: TopicInfo, definition: MessageDefinition) -> int:
        if topic.name in self.channels:
            return self.channels[topic.name]
        schema_id = self.add_schema(definition)
        metadata = {"offered_qos_profiles": dump_qos_profiles(topic.offered_qos_profiles)}
        # rosbag2 stores the type hash on the channel too (read back as type_description_hash).
        metadata["topic_type_hash"] = topic.type_description_hash
        self.channels[topic.name] = self._writer.register_channel(
            topic=topic.name,
            message_encoding=topic.serialization_format,
            schema_id=schema_id,
            metadata=metadata,
        )
        return self.channels[topic.name]

    def add_schema_raw(self, name: str, encoding: str, data: bytes) -> int:
        """Register a schema record as found in another file (recovery keeps it verbatim)."""
        return self._writer.register_schema(name=name, encoding=encoding, data=data)

    def add_channel_raw(
        self, topic: str, message_encoding: str, schema_id: int, metadata: Mapping[str, str]
    ) -> int:
        """Register a channel record as found in another file (recovery keeps it verbatim)."""
        channel_id = self._writer.register_channel(
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata=dict(metadata),
        )
        self.channels[topic] = channel_id
        return channel_id

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def add_attachment(self, name: str, media_type: str, data: bytes, log_time: int = 0) -> None:
        now = time.time_ns()
        self._writer.add_attachment(
            create_time=now, log_time=log_time or now, name=name, media_type=media_type, data=data
        )

    # -- data ------------------------------------------------------------------------------
    def write(
        self, channel_id: int, data: bytes, log_time: int, publish_time: int, sequence: int = 0
    ) -> None:
        now = time.monotonic()
        if self._chunk_opened is None:
            self._chunk_opened = now
        log_time = int(log_time)
        # mcap's Writer.add_message, step by step (same order, same values).
        st = self._statistics
        if st.message_count == 0 or log_time < st.message_start_time:
            st.message_start_time = log_time
        if log_time > st.message_end_time:
            st.message_end_time = log_time
        st.channel_message_counts[channel_id] += 1
        st.message_count += 1
        chunk = self._chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if index is None:
            index = chunk.message_indices[channel_id] = MessageIndex(channel_id, [])
        buffer = chunk.record_writer._buffer  # (a new one after each chunk)
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(
            _MESSAGE_RECORD.pack(
                _MESSAGE_OPCODE,
                _MESSAGE_FIELDS + len(data),
                channel_id,
                int(sequence) & 0xFFFFFFFF,
                log_time,
                int(publish_time),
            )
        )
        buffer.write(data)
        info = self.info
        info.message_count += 1
        if log_time < info.starting_time_ns:
            info.starting_time_ns = log_time
        if log_time > info.end_time_ns:
            info.end_time_ns = log_time
        if buffer.tell() > self._chunk_size:  # the size reached: the chunk goes to the file
            self._finalize_chunk()
            self._last_pos = self._file.tell()
            self._pending = 0
            self._chunk_opened = None
        elif now - self._chunk_opened >= self._chunk_interval_s:
            self.flush()
        else:
            self._pending += len(data) + 31  # message record overhead

    def flush_if_due(self) -> None:
        """Close the open chunk when it is older than ``chunk_interval_s`` (call when idle)."""
        if (
            self._chunk_opened is not None
            and time.monotonic() - self._chunk_opened >= self._chunk_interval_s
        ):
            self.flush()

    def flush(self) -> None:
        """Close the open chunk now and hand it to the OS."""
        self._writer.flush()
        self._last_pos = self._file.tell()
        self._pending = 0
        self._chunk_opened = None

    @property
    def size(self) -> int:
        """Bytes in the file plus an estimate of the open chunk [bytes]."""
        return self._file.tell() + self._pending

    def close(self, rosbag2_metadata: Mapping[str, Any] | None = None, fsync: bool = True) -> None:
        """Write the ``rosbag2`` record and the summary, then close (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            if rosbag2_metadata is not None:
                self._writer.add_metadata(
                    ROSBAG2_RECORD_NAME,
                    {"serialized_metadata": serialized_metadata(rosbag2_metadata)},
                )
            self._writer.finish()
            if fsync:
                self._file.fsync()
        finally:
            self._file.close()

    def abort(self) -> None:
        """Close the file descriptor without a summary (the file stays recoverable)."""
        self._closed = True
        self._file.close()


@dataclass(slots=True)
class _TopicState:
    info: TopicInfo
    definition: MessageDefinition


class BagWriter:
    """A rosbag2 bag directory of MCAP files, split by size and/or duration.

    Usage::

        with BagWriter(path, custom_data={...}) as bag:
            bag.add_topic("/js", "sensor_msgs/msg/JointState", [QosProfile()])
            bag.write("/js", cdr_bytes, log_time=recv_ns, publish_time=send_ns)

    :param bag_dir: the bag directory; created, and it must not exist or be empty (as rosbag2).
    :param compression: chunk compression, ``zstd`` (default), ``lz4`` or ``none``.
    :param chunk_size: uncompressed chunk size [bytes].
    :param chunk_interval_s: longest time a chunk stays open [s].
    :param max_bagfile_size: split when a file reaches this size [bytes]; 0 = never.
    :param max_bagfile_duration_s: split when a file spans this much log time [s]; 0 = never.
    :param custom_data: string map stored in metadata.yaml and in every file.
    :param definitions: where message definitions come from (the installed share dirs).
    """

    def __init__(
        self,
        bag_dir: Path | str,
        *,
        compression: str = "zstd",
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        chunk_interval_s: float = DEFAULT_CHUNK_INTERVAL_S,
        max_bagfile_size: int = 0,
        max_bagfile_duration_s: float = 0.0,
        custom_data: Mapping[str, str] | None = None,
        definitions: MessageDefinitionSource | None = None,
        ros_distro: str = ROS_DISTRO,
    ) -> None:
        if max_bagfile_size < 0:
            raise ValueError(f"max_bagfile_size = {max_bagfile_size} B must be >= 0")
        if 0 < max_bagfile_size < 1024:
            # rosbag2_storage_mcap's get_minimum_split_file_size()
            raise ValueError(f"max_bagfile_size = {max_bagfile_size} B is below 1024 B")
        if max_bagfile_duration_s < 0:
            raise ValueError(f"max_bagfile_duration_s = {max_bagfile_duration_s} s must be >= 0")
        self.bag_dir = Path(bag_dir)
        self._file_kwargs = {
            "compression": compression,
            "chunk_size": chunk_size,
            "chunk_interval_s": chunk_interval_s,
        }
        self._max_size = int(max_bagfile_size)
        self._max_duration_ns = int(max_bagfile_duration_s * 1e9)
        self.custom_data: dict[str, str] = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self._definitions = definitions or MessageDefinitionSource()
        self._ros_distro = ros_distro
        self._topics: dict[str, _TopicState] = {}
        self._files: list[FileInfo] = []
        self._attachments: list[tuple[str, str, bytes]] = []
        self._current: McapFileWriter | None = None
        self._opened = False
        self._closed = False

    # -- lifecycle -------------------------------------------------------------------------
    def open(self) -> BagWriter:
        """Create the bag directory and the first file.

        :raises BagError: when the directory exists and is not empty, or cannot be created.
        """
        if self._opened:
            return self
        d = self.bag_dir
        if d.exists() and (not d.is_dir() or any(d.iterdir())):
            raise BagError(f"output '{d}' already exists and is not an empty directory")
        try:
            d.mkdir(parents=True, exist_ok=True)
            self._opened = True
            self._open_file()
        except OSError as exc:
            raise BagError(f"cannot create the bag in '{d}': {exc.strerror or exc}") from exc
        return self

    def __enter__(self) -> BagWriter:
        return self.open()

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    @property
    def file_paths(self) -> list[Path]:
        return [self.bag_dir / f.path for f in self._files]

    @property
    def topics(self) -> dict[str, TopicInfo]:
        return {name: s.info for name, s in self._topics.items()}

    def _open_file(self) -> None:
        name = f"{self.bag_dir.name}_{len(self._files)}.mcap"
        f = McapFileWriter(self.bag_dir / name, **self._file_kwargs)  # type: ignore[arg-type]
        self._current = f
        self._files.append(f.info)
        # First in the file, outside any chunk: survives a kill right after the start.
        f.add_metadata(RUN_RECORD_NAME, self.custom_data)
        if len(self._files) == 1:
            for att in self._attachments:
                f.add_attachment(*att)
        for state in self._topics.values():
            f.add_channel(state.info, state.definition)

    def _close_file(self) -> None:
        if self._current is not None:
            current, self._current = self._current, None
            current.close(self.metadata())

    # -- content ---------------------------------------------------------------------------
    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Sequence[QosProfile] = (),
        *,
        serialization_format: str = SERIALIZATION_FORMAT,
        type_description_hash: str | None = None,
    ) -> TopicInfo:
        """Declare a topic (idempotent for the same name and type).

        :raises BagError: when the name was declared with another type.
        """
        self._require_open()
        if name in self._topics:
            existing = self._topics[name].info
            if existing.type != type_name:
                raise BagError(f"topic {name} already recorded as {existing.type}, not {type_name}")
            return existing
        definition = self._definitions.definition(type_name)
        info = TopicInfo(
            name=name,
            type=type_name,
            offered_qos_profiles=list(offered_qos_profiles),
            type_description_hash=(
                definition.type_hash if type_description_hash is None else type_description_hash
            ),
            serialization_format=serialization_format,
        )
        self._topics[name] = _TopicState(info, definition)
        assert self._current is not None
        self._guard(lambda: self._current.add_channel(info, definition))  # type: ignore[union-attr]
        return info

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Attach a file (e.g. the run's YAML configuration) to the first MCAP file."""
        self._attachments.append((name, media_type, bytes(data)))
        if self._current is not None and len(self._files) == 1:
            self._guard(lambda: self._current.add_attachment(name, media_type, bytes(data)))  # type: ignore[union-attr]

    def set_custom_data(self, key: str, value: str) -> None:
        """Set one custom_data entry (lands in metadata.yaml and in the ``rosbag2`` records)."""
        self.custom_data[str(key)] = str(value)

    def write(
        self, topic: str, data: bytes, log_time: int, publish_time: int, sequence: int = 0
    ) -> None:
        """Write one serialized message.

        :raises BagError: on an undeclared topic or when the file cannot be written.
        """
        self._require_open()
        state = self._topics.get(topic)
        if state is None:
            raise BagError(f"topic {topic} was not added to the bag")
        if (self._max_size or self._max_duration_ns) and self._should_split(log_time):
            self._guard(self._split)
        cur = self._current
        assert cur is not None
        try:
            cur.write(cur.channels[topic], data, log_time, publish_time, sequence)
        except OSError as exc:
            raise BagError(f"cannot write '{cur.path}': {exc.strerror or exc}") from exc
        state.info.message_count += 1

    def _should_split(self, log_time: int) -> bool:
        cur = self._current
        if cur is None or cur.info.message_count == 0:
            return False
        if self._max_size and cur.size >= self._max_size:
            return True
        return bool(
            self._max_duration_ns and log_time - cur.info.starting_time_ns > self._max_duration_ns
        )

    def _split(self) -> None:
        self._close_file()
        self._open_file()

    def flush_if_due(self) -> None:
        """Close a chunk that has been open for ``chunk_interval_s`` (call while idle)."""
        if self._current is not None:
            self._guard(self._current.flush_if_due)

    def flush(self) -> None:
        if self._current is not None:
            self._guard(self._current.flush)

    def metadata(self) -> dict[str, Any]:
        """The bag's metadata so far (what metadata.yaml will say)."""
        return build_metadata(
            self._files,
            [s.info for s in self._topics.values()],
            self.custom_data,
            self._ros_distro,
        )

    def close(self) -> dict[str, Any]:
        """Finish the last file and write metadata.yaml; return the metadata (idempotent).

        :raises BagError: when the summary or metadata.yaml cannot be written.
        """
        if self._closed or not self._opened:
            return self.metadata()
        self._closed = True
        self._guard(self._close_file)
        meta = self.metadata()
        self._guard(lambda: write_metadata_yaml(self.bag_dir, meta))
        return meta

    def abort(self) -> None:
        """Stop without summary or metadata.yaml (what a crash leaves; recoverable)."""
        self._closed = True
        if self._current is not None:
            self._current.abort()
            self._current = None

    # -- helpers ---------------------------------------------------------------------------
    def _require_open(self) -> None:
        if not self._opened or self._closed:
            raise BagError(f"bag '{self.bag_dir}' is not open")

    def _guard(self, fn: Any) -> Any:
        try:
            return fn()
        except OSError as exc:
            where = self._current.path if self._current is not None else self.bag_dir
            raise BagError(f"cannot write '{where}': {exc.strerror or exc}") from exc
