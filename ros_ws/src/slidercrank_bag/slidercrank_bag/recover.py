"""Recover a bag whose recorder died: ``slidercrank-bag-recover <bag_dir_or_mcap>``.

What survives a SIGKILL is what the recorder had handed to the OS: the header, the run record
and every *closed* chunk (the bag writer passes each closed chunk to the OS at once, and closes a
chunk at least every ``chunk_interval_s``). The open chunk, the summary, the ``rosbag2`` record
and metadata.yaml are lost. After a power loss, what reached the disk survives; a torn chunk is
caught by its CRC.

Recovery reads each MCAP file linearly, record by record, and stops at the first record that is
cut short or whose chunk does not decompress or fails its CRC. Everything before that point is
written to a new, complete MCAP file (same schemas, channels, messages with their log/publish
times and sequence numbers, run records and attachments, plus a fresh summary and ``rosbag2``
record), which replaces the original; the original is kept beside it as ``<file>.truncated``
unless ``--no-backup``. Complete files are left as they are. Finally metadata.yaml is rebuilt
from all files of the bag; its ``custom_data`` keeps the run description and says what was
recovered (``slidercrank.recovered``).
"""

from __future__ import annotations

import os
import re
import struct
import sys
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO

import yaml
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from slidercrank_bag.bag_lock import BagLock, read_marker
from slidercrank_bag.errors import BagError
from slidercrank_bag.mcap_file import McapFileWriter
from slidercrank_bag.metadata import (
    ROSBAG2_RECORD_NAME,
    RUN_RECORD_NAME,
    FileInfo,
    TopicInfo,
    build_metadata,
    write_metadata_yaml,
)
from slidercrank_bag.qos_profiles import parse_qos_profiles
from slidercrank_interface.cli_args import ArgumentParser

MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEADER = struct.Struct("<BQ")
_FOOTER_LENGTH = 1 + 8 + 20  # opcode, length, summary_start, summary_offset_start, summary_crc
BACKUP_SUFFIX = ".truncated"
RECOVERED_KEY = "slidercrank.recovered"


@dataclass(slots=True)
class FileContent:
    """What one MCAP file of a bag holds (from its summary, or from a recovery scan)."""

    info: FileInfo
    topics: dict[str, TopicInfo] = field(default_factory=dict)
    custom_data: dict[str, str] = field(default_factory=dict)
    recovered: bool = False
    kept_bytes: int = 0
    file_bytes: int = 0
    stop_reason: str = ""


def is_complete(path: Path) -> bool:
    """True when the file ends with a footer and the closing magic (a finished writer)."""
    size = path.stat().st_size
    if size < len(MAGIC) * 2 + _FOOTER_LENGTH:
        return False
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        f.seek(size - len(MAGIC) - _FOOTER_LENGTH)
        tail = f.read(_FOOTER_LENGTH + len(MAGIC))
    return head == MAGIC and tail[-len(MAGIC) :] == MAGIC and tail[0] == Opcode.FOOTER


def _topic_from_channel(channel: Channel, schema: Schema | None) -> TopicInfo:
    try:
        qos = parse_qos_profiles(channel.metadata.get("offered_qos_profiles", ""))
    except (ValueError, yaml.YAMLError):
        qos = []
    return TopicInfo(
        name=channel.topic,
        type=schema.name if schema is not None else "",
        offered_qos_profiles=qos,
        type_description_hash=channel.metadata.get("topic_type_hash", ""),
        serialization_format=channel.message_encoding,
    )


def _custom_data_from_records(records: Mapping[str, Mapping[str, str]]) -> dict[str, str]:
    """custom_data: the ``rosbag2`` record's (final) when present, else the run record's."""
    out = dict(records.get(RUN_RECORD_NAME, {}))
    text = records.get(ROSBAG2_RECORD_NAME, {}).get("serialized_metadata", "")
    if text:
        try:
            meta = yaml.safe_load(text) or {}
            out.update({str(k): str(v) for k, v in (meta.get("custom_data") or {}).items()})
        except yaml.YAMLError:
            pass
    return out


def summarize_complete_file(path: Path) -> FileContent:
    """Topics, counts and times of a finished MCAP file, from its summary.

    :raises BagError: when the summary cannot be read or has no Statistics record.
    """
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            records = {m.name: m.metadata for m in reader.iter_metadata()}
    except Exception as exc:  # mcap raises a zoo of types on a damaged summary
        raise BagError(f"cannot read the summary of '{path}': {exc}") from exc
    if summary is None or summary.statistics is None:
        raise BagError(f"'{path}' has no summary with a Statistics record")
    stats = summary.statistics
    info = FileInfo(path.name)
    info.message_count = stats.message_count
    if stats.message_count:
        info.starting_time_ns = stats.message_start_time
        info.end_time_ns = stats.message_end_time
    content = FileContent(info=info, file_bytes=path.stat().st_size)
    content.kept_bytes = content.file_bytes
    for cid, channel in summary.channels.items():
        topic = _topic_from_channel(channel, summary.schemas.get(channel.schema_id))
        topic.message_count = stats.channel_message_counts.get(cid, 0)
        content.topics[topic.name] = topic
    content.custom_data = _custom_data_from_records(records)
    return content


def _records(f: BinaryIO, size: int) -> Iterator[tuple[int, int, bytes]]:
    """(opcode, offset, body) of each complete top-level record; stops at a cut record."""
    pos = len(MAGIC)
    while pos + _RECORD_HEADER.size <= size:
        f.seek(pos)
        opcode, length = _RECORD_HEADER.unpack(f.read(_RECORD_HEADER.size))
        end = pos + _RECORD_HEADER.size + length
        if end > size:
            return
        body = f.read(length)
        if len(body) != length:
            return
        yield opcode, pos, body
        pos = end


def recover_file(src: Path, dst: Path) -> FileContent:
    """Copy everything before the first damaged record of ``src`` into a complete ``dst``.

    :raises BagError: when ``src`` is not an MCAP file at all.
    """
    size = src.stat().st_size
    if size == 0:
        raise BagError(f"'{src}' is empty (0 bytes): nothing was ever written into it")
    with open(src, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f"'{src}' does not start with the MCAP magic: not an MCAP file")
        out: McapFileWriter | None = None
        schema_map: dict[int, int] = {}
        schemas: dict[int, Schema] = {}
        channel_map: dict[int, int] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        records: dict[str, dict[str, str]] = {}
        info = FileInfo(dst.name)
        kept = len(MAGIC)
        reason = "end of file"
        library = ""

        def writer() -> McapFileWriter:
            nonlocal out
            if out is None:
                out = McapFileWriter(dst, library=library)
            return out

        def take(record: object) -> None:
            if isinstance(record, Schema):
                if record.id not in schema_map:
                    schemas[record.id] = record
                    schema_map[record.id] = writer().add_schema_raw(
                        record.name, record.encoding, record.data
                    )
            elif isinstance(record, Channel):
                if record.id not in channel_map:
                    channels[record.id] = record
                    channel_map[record.id] = writer().add_channel_raw(
                        record.topic,
                        record.message_encoding,
                        schema_map.get(record.schema_id, 0),
                        record.metadata,
                    )
            elif isinstance(record, Message):
                cid = channel_map.get(record.channel_id)
                if cid is None:
                    return  # a message without its channel cannot be decoded: drop it
                writer().write(
                    cid, record.data, record.log_time, record.publish_time, record.sequence
                )
                info.add(record.log_time)
                counts[record.channel_id] = counts.get(record.channel_id, 0) + 1

        for opcode, offset, body in _records(f, size):
            stream = ReadDataStream(BytesIO(body))
            try:
                if opcode == Opcode.HEADER:
                    stream.read_prefixed_string()  # profile
                    library = stream.read_prefixed_string()
                elif opcode == Opcode.CHUNK:
                    chunk = Chunk.read(stream)
                    for r in breakup_chunk(chunk, validate_crc=True):
                        take(r)
                elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                    take(Schema.read(stream) if opcode == Opcode.SCHEMA else Channel.read(stream))
                elif opcode == Opcode.MESSAGE:
                    take(Message.read(stream, len(body)))
                elif opcode == Opcode.METADATA:
                    m = Metadata.read(stream)
                    records[m.name] = dict(m.metadata)
                    if m.name != ROSBAG2_RECORD_NAME:  # rewritten for the new file below
                        writer().add_metadata(m.name, m.metadata)
                elif opcode == Opcode.ATTACHMENT:
                    a = Attachment.read(stream)
                    writer().add_attachment(a.name, a.media_type, a.data, a.log_time)
                elif opcode == Opcode.DATA_END:
                    kept = offset + _RECORD_HEADER.size + len(body)
                    reason = "data end"
                    break
                elif opcode == 0 or opcode > Opcode.DATA_END:
                    # Not an MCAP record: the rest is garbage (e.g. zeros after a power loss).
                    reason = f"invalid opcode 0x{opcode:02x} at byte {offset}"
                    break
                # Indexes and summary records are rebuilt by the writer.
            except OSError:
                raise  # writing the new file failed (a full disk ...): not damage of the old
            except Exception as exc:  # zstd/lz4/CRC/short-read errors all mean: damaged
                reason = f"damaged record (opcode 0x{opcode:02x}) at byte {offset}: {exc}"
                break
            kept = offset + _RECORD_HEADER.size + len(body)
        else:
            if kept < size:
                reason = f"cut record at byte {kept} of {size}"

        content = FileContent(info=info, recovered=True, kept_bytes=kept, file_bytes=size)
        content.stop_reason = reason
        content.custom_data = _custom_data_from_records(records)
        for cid, channel in channels.items():
            topic = _topic_from_channel(channel, schemas.get(channel.schema_id))
            topic.message_count = counts.get(cid, 0)
            content.topics[topic.name] = topic
        w = writer()
        w.close(
            build_metadata(
                [info], content.topics.values(), {**content.custom_data, RECOVERED_KEY: reason}
            )
        )
        return content


_INDEX = re.compile(r"^(?P<stem>.+)_(?P<index>\d+)\.mcap$")


def _index_key(p: Path) -> tuple[int, str]:
    m = _INDEX.match(p.name)
    return (int(m.group("index")) if m else sys.maxsize, p.name)


def bag_files(bag_dir: Path, stem: str | None = None) -> list[Path]:
    """The .mcap files of ONE bag in a directory, in recording order.

    A bag's files are ``<stem>_<i>.mcap`` (the recorder names them after the bag directory).
    ``stem`` None: the directory's own name when such files exist, else the one stem present;
    a single file of another name is a bag of its own.

    :raises BagError: when the directory holds the files of several bags (which one is meant
        cannot be guessed: give one of its files).
    """
    mcaps = [p for p in bag_dir.glob("*.mcap") if p.is_file()]
    stems: dict[str, list[Path]] = {}
    for p in mcaps:
        m = _INDEX.match(p.name)
        stems.setdefault(m.group("stem") if m else p.name, []).append(p)
    if stem is None:
        if bag_dir.name in stems:
            stem = bag_dir.name
        elif len(stems) == 1:
            (stem,) = stems
        elif stems:
            raise BagError(
                f"'{bag_dir}' holds the files of {len(stems)} bags "
                f"({', '.join(sorted(stems))}): give one .mcap file of the bag meant"
            )
        else:
            return []
    return sorted(stems.get(stem, []), key=_index_key)


def files_of_bag(path: Path) -> tuple[Path, list[Path]]:
    """(bag directory, its files) of a bag directory or of one .mcap file of it."""
    if path.is_file():
        m = _INDEX.match(path.name)
        return path.parent, (bag_files(path.parent, m.group("stem")) if m else [path])
    return path, bag_files(path)


def merge_topics(contents: list[FileContent]) -> list[TopicInfo]:
    """One TopicInfo per topic over all files, counts summed (first file's QoS and type)."""
    merged: dict[str, TopicInfo] = {}
    for c in contents:
        for name, t in c.topics.items():
            if name not in merged:
                merged[name] = TopicInfo(
                    t.name, t.type, list(t.offered_qos_profiles), t.type_description_hash,
                    t.serialization_format, 0,
                )  # fmt: skip
            merged[name].message_count += t.message_count
    return list(merged.values())


def recover_bag(path: Path, *, backup: bool = True, log: Any = print) -> dict[str, Any]:
    """Make the bag at ``path`` (a bag directory or one of its .mcap files) complete again.

    :returns: the metadata written to metadata.yaml.
    :raises BagError: when ``path`` holds no MCAP file or a file cannot be read or written.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"'{path}' does not exist")
    if not (path.is_dir() or path.suffix == ".mcap"):
        raise BagError(f"'{path}' is neither a bag directory nor an .mcap file")
    bag_dir, files = files_of_bag(path)
    if not files:
        raise BagError(f"no .mcap file in '{bag_dir}'")
    # A live recorder holds this lock until it exits: its files are not ours to touch.
    with BagLock.acquire(bag_dir, purpose="recover it") as lock:
        stale = read_marker(bag_dir)
        meta = _recover_files(bag_dir, files, backup=backup, log=log, stale=stale)
        if stale:
            lock.remove_marker()
    return meta


def _recover_files(
    bag_dir: Path, files: list[Path], *, backup: bool, log: Any, stale: str
) -> dict[str, Any]:
    contents: list[FileContent] = []
    notes: list[str] = []
    for f in files:
        if not is_complete(f):
            tmp = f.with_name(f.name + ".recovering")
            if tmp.exists():
                tmp.unlink()
            try:
                c = recover_file(f, tmp)
            except OSError as exc:
                tmp.unlink(missing_ok=True)  # nothing half-written is left behind
                raise BagError(f"cannot write '{tmp}': {exc.strerror or exc}") from exc
            except BagError:
                tmp.unlink(missing_ok=True)
                raise
            if backup:
                os.replace(f, f.with_name(f.name + BACKUP_SUFFIX))
            os.replace(tmp, f)
            c.info.path = f.name
            lost = c.file_bytes - c.kept_bytes
            note = (
                f"{f.name}: kept {c.info.message_count} messages ({c.kept_bytes} of "
                f"{c.file_bytes} bytes, {lost} lost); stopped at {c.stop_reason}"
            )
            notes.append(note)
            log(f"recovered {note}")
        else:
            c = summarize_complete_file(f)
            log(f"complete  {f.name}: {c.info.message_count} messages")
        contents.append(c)
    custom: dict[str, str] = {}
    for c in contents:
        custom.update(c.custom_data)
    if stale:
        log(f"the recorder that wrote it died: {stale}")
        notes.append(f"recorder died ({stale})")
    if notes:
        custom[RECOVERED_KEY] = "; ".join(notes)
    meta = build_metadata([c.info for c in contents], merge_topics(contents), custom)
    write_metadata_yaml(bag_dir, meta)
    count = meta["message_count"]
    log(f"wrote {bag_dir / 'metadata.yaml'}: {count} messages in {len(files)} file(s)")
    for t in meta["topics_with_message_count"]:
        log(f"  {t['topic_metadata']['name']}: {t['message_count']}")
    return meta


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-bag-recover``."""
    parser = ArgumentParser(
        prog="slidercrank-bag-recover",
        description="Recover a bag after its recorder was killed: keep everything up to the last "
        "complete chunk, write the summary and metadata.yaml.",
    )
    parser.add_argument("path", type=Path, help="bag directory or one .mcap file of it")
    parser.add_argument(
        "--no-backup",
        action="store_true",
        help=f"do not keep the damaged original as <file>{BACKUP_SUFFIX}",
    )
    args = parser.parse_args(argv)
    try:
        recover_bag(args.path, backup=not args.no_backup)
    except BagError as exc:
        print(f"slidercrank-bag-recover: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
