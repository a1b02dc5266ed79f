"""One MCAP file of the ``ros2`` profile: schemas, channels, chunked messages, metadata records.

Every chunk, once closed, is handed to the operating system at once (no user-space buffering),
and a chunk is closed when it reaches ``chunk_size`` bytes or is ``chunk_interval_s`` old: after a
SIGKILL (the OS still holds what was written) or a power loss (what reached the disk),
:mod:`slidercrank_bag.recover` restores everything up to the last complete chunk.
"""

from __future__ import annotations

import os
import struct
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

from slidercrank_bag.definitions import MessageDefinition
from slidercrank_bag.metadata import (
    ROSBAG2_RECORD_NAME,
    FileInfo,
    TopicInfo,
    package_version,
    serialized_metadata,
)
from slidercrank_bag.qos_profiles import dump_qos_profiles

PROFILE = "ros2"
DEFAULT_CHUNK_SIZE = 256 * 1024
"""Uncompressed chunk size [bytes] (rosbag2: 768 KiB); smaller bounds what a kill loses."""
DEFAULT_CHUNK_INTERVAL_S = 0.5
"""Longest time a chunk stays open [s]: at 1 kHz a SIGKILL loses at most about this much."""


def default_library() -> str:
    """The MCAP header's library string: this package and the MCAP writer underneath."""
    own = package_version("slidercrank_bag")
    return f"slidercrank_bag {own}; mcap-python {package_version('mcap')}"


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
