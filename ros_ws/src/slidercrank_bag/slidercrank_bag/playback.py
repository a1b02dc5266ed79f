"""The replay's core without rclpy: a bag's topics and messages in recorded order, and timing.

``ros2 bag play`` semantics: messages come out in log-time (receive-time) order across all files
of the bag; message *i* is due at ``t0 + (log_time_i - start) / rate`` on the monotonic clock,
where ``start`` = the bag's first log time + ``start_offset``. With ``rate`` = 2 the bag plays
twice as fast; the intervals between messages shrink by 2, the order never changes.
"""

from __future__ import annotations

import heapq
import queue
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from mcap.reader import make_reader

from slidercrank_bag.bag_lock import recording_holder
from slidercrank_bag.errors import BagError
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.recording import TopicSelection
from slidercrank_bag.recover import bag_files, is_complete, summarize_complete_file
from slidercrank_interface.cli_args import topic_name_problem
from slidercrank_interface.stats import percentiles


@dataclass(frozen=True, slots=True)
class BagTopic:
    """A topic of a bag with what replaying it needs."""

    name: str
    type: str
    offered_qos_profiles: tuple[QosProfile, ...]
    message_count: int


@dataclass(frozen=True, slots=True)
class BagMessage:
    topic: str
    data: bytes
    log_time: int
    publish_time: int
    sequence: int


def bag_mcap_files(path: Path) -> list[Path]:
    """The MCAP files of a bag: the given file, or a directory's files (metadata.yaml order).

    :raises BagError: when there is none, the bag is still being recorded (naming the
        recorder), a file is empty, or a file is unfinished (``slidercrank-bag-recover``).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"bag '{path}': no such file or directory")
    if path.is_file() and path.name == "metadata.yaml":
        path = path.parent
    if path.is_file() and path.suffix != ".mcap":
        raise BagError(f"bag '{path}': neither a bag directory nor an .mcap file")
    bag_dir = path if path.is_dir() else path.parent
    who = recording_holder(bag_dir)
    if who is not None:
        raise BagError(
            f"bag '{path}' is still being recorded ({who}): its files are finished when the "
            "recorder stops (SIGINT / Ctrl-C)"
        )
    if path.is_file():
        files = [path]
    elif (path / "metadata.yaml").is_file():
        meta = read_metadata_yaml(path)
        files = [path / p for p in meta["relative_file_paths"]]
    else:
        files = bag_files(path) if path.is_dir() else []
    if not files:
        raise BagError(f"bag '{path}': no .mcap file in this directory")
    for f in files:
        if not f.is_file():
            raise BagError(f"bag file '{f}' is missing")
        if f.stat().st_size == 0:
            raise BagError(f"bag file '{f}' is empty (0 bytes): nothing was recorded into it")
        if not is_complete(f):
            raise BagError(
                f"'{f}' is unfinished (its recorder died?): run slidercrank-bag-recover {path}"
            )
    return files


def bag_topics(files: Sequence[Path]) -> dict[str, BagTopic]:
    """Topics over all files (type and offered QoS of the first file that has them)."""
    out: dict[str, BagTopic] = {}
    counts: dict[str, int] = {}
    for f in files:
        content = summarize_complete_file(f)
        for name, t in content.topics.items():
            counts[name] = counts.get(name, 0) + t.message_count
            if name not in out:
                out[name] = BagTopic(name, t.type, tuple(t.offered_qos_profiles), 0)
    return {n: BagTopic(t.name, t.type, t.offered_qos_profiles, counts[n]) for n, t in out.items()}


def bag_time_range(files: Sequence[Path]) -> tuple[int, int]:
    """The first and the last log time of the bag [ns since the epoch]."""
    infos = [c.info for c in (summarize_complete_file(f) for f in files) if c.info.message_count]
    if not infos:
        raise BagError("the bag has no messages")
    return min(i.starting_time_ns for i in infos), max(i.end_time_ns for i in infos)


def bag_start_time(files: Sequence[Path]) -> int:
    """The first log time of the bag [ns since the epoch]."""
    return bag_time_range(files)[0]


def iter_bag_messages(
    files: Sequence[Path], topics: set[str] | None = None, start_time: int = 0
) -> Iterator[BagMessage]:
    """Messages of the chosen topics with ``log_time >= start_time``, in log-time order.

    Files are merged by log time, so overlapping files (not written by this project's
    recorder) still come out in order. Ties keep the order within a file.
    """
    with ExitStack() as stack:
        streams = []
        for f in files:
            fh = stack.enter_context(open(f, "rb"))
            reader = make_reader(fh)
            streams.append(
                BagMessage(ch.topic, m.data, m.log_time, m.publish_time, m.sequence)
                for _, ch, m in reader.iter_messages(
                    topics=list(topics) if topics is not None else None,
                    starting_at=start_time,
                    log_time_order=True,
                )
            )
        yield from heapq.merge(*streams, key=lambda m: m.log_time)


_END = object()


def prefetch(items: Iterable[BagMessage], maxsize: int = 50_000) -> Iterator[BagMessage]:
    """Iterate ``items`` on a helper thread, ``maxsize`` ahead of the consumer.

    Reading a bag decompresses and parses one chunk at a time (about 2000 messages of 256 KiB
    here, 10-20 ms of Python): inline, every chunk made the replay late by that much. The helper
    thread does it while the player sleeps. An exception of the reader is raised here.
    """
    q: queue.Queue[object] = queue.Queue(maxsize)
    stop = threading.Event()
    failure: list[BaseException] = []

    def fill() -> None:
        try:
            for item in items:
                while not stop.is_set():
                    try:
                        q.put(item, timeout=0.1)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
        except BaseException as exc:  # handed to the consumer
            failure.append(exc)
        finally:
            while not stop.is_set():
                try:
                    q.put(_END, timeout=0.1)
                    break
                except queue.Full:
                    continue

    thread = threading.Thread(target=fill, name="bag-prefetch", daemon=True)
    thread.start()
    try:
        while True:
            item = q.get()
            if item is _END:
                if failure:
                    raise failure[0]
                return
            yield item  # type: ignore[misc]
    finally:
        stop.set()
        thread.join(timeout=5)


def parse_remaps(entries: Sequence[str]) -> dict[str, str]:
    """``["/a:=/b", ...]`` -> ``{"/a": "/b"}``.

    :raises ValueError: for an entry without ``:=`` or with an empty side.
    """
    out: dict[str, str] = {}
    for entry in entries:
        src, sep, dst = entry.partition(":=")
        if not sep or not src or not dst:
            raise ValueError(f"remap {entry!r} is not FROM:=TO")
        for name in (src, dst):
            if (problem := topic_name_problem(name)) is not None:
                raise ValueError(f"remap {entry!r}: {problem}")
        out[_absolute(src)] = _absolute(dst)
    return out


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


@dataclass(frozen=True)
class PlaybackSchedule:
    """Bag time <-> monotonic time for a rate and a start point.

    :param start_time: the bag time that plays at ``t0`` [ns].
    :param t0: monotonic time at which ``start_time`` plays [s].
    :param rate: playback speed factor (> 0).
    """

    start_time: int
    t0: float
    rate: float = 1.0

    def __post_init__(self) -> None:
        if not self.rate > 0.0:
            raise ValueError(f"rate = {self.rate} must be > 0")

    def due(self, log_time: int) -> float:
        """Monotonic time at which a message of ``log_time`` is due [s]."""
        return self.t0 + (log_time - self.start_time) * 1e-9 / self.rate

    def bag_time(self, monotonic_now: float) -> int:
        """Bag time playing at ``monotonic_now`` (the replayed /clock) [ns]."""
        return self.start_time + int((monotonic_now - self.t0) * self.rate * 1e9)


@dataclass(slots=True)
class PlaybackStats:
    """What a replay did, per topic, and how late it published."""

    published: dict[str, int] = field(default_factory=dict)
    lateness_s: list[float] = field(default_factory=list)
    clock_messages: int = 0

    def summary(self) -> dict[str, object]:
        late = sorted(self.lateness_s)
        # The project's one percentile (numpy's linear method), as the plant's status states it.
        p50, p99 = percentiles(late, (50, 99)) if late else (0.0, 0.0)
        return {
            "published": dict(self.published),
            "total": sum(self.published.values()),
            "clock_messages": self.clock_messages,
            "lateness_ms": {
                "p50": 1e3 * p50,
                "p99": 1e3 * p99,
                "max": 1e3 * (late[-1] if late else 0.0),
            },
        }


def select_topics(
    topics: Mapping[str, BagTopic], selection: TopicSelection | None
) -> dict[str, BagTopic]:
    """The bag's topics that ``selection`` takes (all of them when ``None``)."""
    if selection is None:
        return dict(topics)
    return {n: t for n, t in topics.items() if selection.matches(n)}
