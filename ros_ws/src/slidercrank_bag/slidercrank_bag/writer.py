"""rosbag2-compatible MCAP bags, written without rclpy: :class:`BagWriter`.

What a bag is here is what ``ros2 bag record -s mcap`` (rosbag2 Jazzy) writes, so that rosbag2,
Foxglove, PlotJuggler, rosbags and mcap-ros2-support open it:

- a bag *directory* holding ``<name>_<i>.mcap`` files (more than one when split by size or
  duration) and a ``metadata.yaml`` of rosbag2 metadata version 9 listing all of them
  (:mod:`slidercrank_bag.metadata`);
- each MCAP file (:mod:`slidercrank_bag.mcap_file`) has the ``ros2`` profile; one schema per
  message type named ``pkg/msg/Type``, encoding ``ros2msg`` (:mod:`slidercrank_bag.definitions`);
  one channel per topic with message encoding ``cdr`` and the metadata ``offered_qos_profiles``
  (:mod:`slidercrank_bag.qos_profiles`) and ``topic_type_hash`` (``RIHS01_...``);
- message ``log_time`` = receive time, ``publish_time`` = send time, ``data`` = the CDR bytes
  including the 4-byte encapsulation header; ``sequence`` = the publisher's sequence number
  (modulo 2**32, 0 when unknown);
- chunks (zstd by default) with message indexes, and a summary with schemas, channels, a
  Statistics record, chunk/metadata/attachment indexes and summary offsets;
- a ``rosbag2`` metadata record (key ``serialized_metadata``) at the end of every file.

How a bag says how it was made: ``custom_data`` (a string map in ``metadata.yaml`` and in the
``rosbag2`` record) and a ``slidercrank_run`` metadata record written at the *start* of every
file, so the run description survives a recorder that was killed before it closed the bag; files
given to :meth:`BagWriter.add_attachment` become MCAP attachments of the first file.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from slidercrank_bag.definitions import MessageDefinition, MessageDefinitionSource
from slidercrank_bag.errors import BagError
from slidercrank_bag.mcap_file import (
    DEFAULT_CHUNK_INTERVAL_S,
    DEFAULT_CHUNK_SIZE,
    McapFileWriter,
)
from slidercrank_bag.metadata import (
    ROS_DISTRO,
    RUN_RECORD_NAME,
    SERIALIZATION_FORMAT,
    FileInfo,
    TopicInfo,
    build_metadata,
    write_metadata_yaml,
)
from slidercrank_bag.qos_profiles import QosProfile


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
        current = self._current
        assert current is not None
        self._guard(lambda: current.add_channel(info, definition))
        return info

    def add_attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Attach a file (e.g. the run's YAML configuration) to the first MCAP file."""
        self._attachments.append((name, media_type, bytes(data)))
        current = self._current
        if current is not None and len(self._files) == 1:
            self._guard(lambda: current.add_attachment(name, media_type, bytes(data)))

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
