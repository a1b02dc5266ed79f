"""The recorder's core without rclpy: which topics, per-topic counts and losses, the writer thread.

The recorder node takes serialized messages off the middleware and calls
:meth:`RecordingSink.push` (a deque append: nothing is decoded, encoded or written on that
thread). A writer thread moves them into the :class:`~slidercrank_bag.writer.BagWriter`,
so a slow disk never stalls the subscriptions (a stalled subscription with KEEP_LAST history
overwrites messages in the middleware, silently). What the queue cannot hold is dropped and
*counted*; what a write error leaves unwritten too.

Loss accounting per topic, all in messages:

- ``received``: taken from the middleware;
- ``written``: in the bag (``received = written + dropped`` once the bag is closed);
- ``dropped``: received but not written (queue full, or the bag failed);
- ``gaps``: holes in the publisher's sequence numbers while the topic had at most one publisher
  (lost between publisher and recorder; rclpy does not say which publisher sent a message, so
  with several publishers the numbers interleave and are not checked);
- ``missed_at_start``: messages the single publisher had sent before the recorder matched it
  (first sequence number - 1), which volatile QoS never delivers.

How far behind the recorder was, per topic (the margin in use, against the guarantee of
``interface.RECORDER_MARGIN_S``):

- ``max_lag_s``: the largest time between a message's send (its ``source_timestamp``) and its
  take by the recorder (wall clock);
- ``max_backlog``: the messages of the topic that were sent but not yet taken at that take
  (those sent from that message's send time up to the take time, that message included).
"""

from __future__ import annotations

import collections
import json
import re
import threading
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from slidercrank_bag.errors import BagError
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter


def is_hidden_topic(name: str) -> bool:
    """rcl's rule: a topic is hidden when any token of its name starts with ``_``."""
    return any(token.startswith("_") for token in name.split("/") if token)


@dataclass(frozen=True)
class TopicSelection:
    """Which topics to record, as ``ros2 bag record`` selects them.

    A topic is taken when ``all`` is set, or it is named in ``topics``, or ``regex`` matches
    somewhere in its name (``re.search``, as rosbag2's ``regex_search``); then it is dropped
    again when named in ``exclude_topics`` or matched by ``exclude_regex``. Hidden topics are
    taken only when named explicitly or with ``include_hidden``.
    """

    all: bool = False
    topics: tuple[str, ...] = ()
    regex: str = ""
    exclude_topics: tuple[str, ...] = ()
    exclude_regex: str = ""
    include_hidden: bool = False
    _re: Any = field(default=None, init=False, repr=False, compare=False)
    _exclude_re: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "topics", tuple(_absolute(t) for t in self.topics if t))
        object.__setattr__(
            self, "exclude_topics", tuple(_absolute(t) for t in self.exclude_topics if t)
        )
        if not (self.all or self.topics or self.regex):
            raise ValueError("nothing to record: name topics, give a regex, or select all")
        for attr, pattern in (("_re", self.regex), ("_exclude_re", self.exclude_regex)):
            try:
                object.__setattr__(self, attr, re.compile(pattern) if pattern else None)
            except re.error as exc:
                raise ValueError(f"invalid regular expression {pattern!r}: {exc}") from exc

    def matches(self, name: str) -> bool:
        named = name in self.topics
        taken = self.all or named or bool(self._re and self._re.search(name))
        if not taken:
            return False
        if name in self.exclude_topics or (self._exclude_re and self._exclude_re.search(name)):
            return False
        return named or self.include_hidden or not is_hidden_topic(name)


def _absolute(name: str) -> str:
    return name if name.startswith("/") else "/" + name


@dataclass(slots=True)
class TopicStats:
    """Counts of one recorded topic (see the module docstring for the meanings)."""

    topic: str
    type: str
    received: int = 0
    written: int = 0
    dropped: int = 0
    gaps: int = 0
    missed_at_start: int = 0
    bytes: int = 0
    publishers: int = 0
    last_sequence: int | None = None
    max_lag_ns: int = 0
    max_backlog: int = 0
    probe_end: int = 0  # take time of the largest lag while its backlog is being counted [ns]
    probe_count: int = 0

    def as_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for key in ("last_sequence", "max_lag_ns", "probe_end", "probe_count"):
            d.pop(key)
        d["max_lag_s"] = self.max_lag_ns * 1e-9
        d["max_backlog"] = max(self.max_backlog, self.probe_count if self.probe_end else 0)
        return d


_MESSAGE, _TOPIC = 0, 1


class RecordingSink:
    """Queue plus writer thread in front of a :class:`BagWriter`.

    :param bag: the (not yet opened) bag.
    :param queue_limit: messages the queue may hold before it drops [messages].
    :param idle_s: how long the writer thread sleeps when the queue is empty [s]. Each wake-up
        costs about as much CPU as writing a few dozen messages, and the queue, not the disk, is
        what keeps a message once it is taken: 20 wake-ups a second, not 100.
    """

    def __init__(self, bag: BagWriter, *, queue_limit: int = 100_000, idle_s: float = 0.05) -> None:
        if queue_limit < 1:
            raise ValueError(f"queue_limit = {queue_limit} must be >= 1")
        self.bag = bag
        self.queue_limit = queue_limit
        self._idle_s = idle_s
        self._queue: collections.deque[tuple[Any, ...]] = collections.deque()
        self.stats: dict[str, TopicStats] = {}
        self.error: str | None = None
        self.max_queue = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bag-writer", daemon=True)
        self._closed = False
        self.metadata: dict[str, Any] | None = None

    # -- control (any thread) ----------------------------------------------------------------
    @property
    def writer_tid(self) -> int | None:
        """The writer thread's native id once started (its scheduling is the owner's choice)."""
        return self._thread.native_id

    def start(self) -> RecordingSink:
        """Open the bag and start the writer thread.

        :raises BagError: when the bag cannot be created.
        """
        self.bag.open()
        self._thread.start()
        return self

    def add_topic(
        self,
        name: str,
        type_name: str,
        offered_qos_profiles: Sequence[QosProfile],
        type_description_hash: str | None = None,
    ) -> TopicStats:
        """Register a topic; returns the handle to pass to :meth:`push`."""
        if name in self.stats:
            return self.stats[name]
        st = TopicStats(name, type_name, publishers=len(offered_qos_profiles))
        self.stats[name] = st
        self._queue.append(
            (_TOPIC, name, type_name, list(offered_qos_profiles), type_description_hash)
        )
        return st

    # -- hot path (the receiving thread) ------------------------------------------------------
    def push(
        self,
        st: TopicStats,
        data: bytes,
        log_time: int,
        publish_time: int,
        sequence: int | None = None,
        take_time: int = 0,
    ) -> None:
        """Queue one serialized message of topic ``st`` (never blocks, never raises).

        :param take_time: wall-clock time the message was taken [ns] (0: no lag figures).
        """
        st.received += 1
        st.bytes += len(data)
        if take_time and publish_time:
            if st.probe_end:  # counting the backlog behind the largest lag so far
                if publish_time <= st.probe_end:
                    st.probe_count += 1
                else:
                    st.max_backlog = max(st.max_backlog, st.probe_count)
                    st.probe_end = 0
            if take_time - publish_time > st.max_lag_ns:
                st.max_lag_ns = take_time - publish_time
                if st.probe_end:
                    st.max_backlog = max(st.max_backlog, st.probe_count)
                st.probe_end, st.probe_count = take_time, 1
        if sequence is not None and sequence > 0:
            last = st.last_sequence
            # At most one publisher: also while the graph poll sees none for a moment, as after
            # a writer and this reader lost each other (a participant lease ran out) and matched
            # again, where the jump in the numbers is exactly what was lost meanwhile.
            if st.publishers <= 1:
                if last is None:
                    st.missed_at_start += sequence - 1
                elif sequence > last + 1:
                    st.gaps += sequence - last - 1
            st.last_sequence = sequence
        else:
            sequence = 0
        if self.error is not None or len(self._queue) >= self.queue_limit:
            st.dropped += 1
            return
        self._queue.append((_MESSAGE, st, data, log_time, publish_time, sequence))

    # -- writer thread -----------------------------------------------------------------------
    def _run(self) -> None:
        q = self._queue
        bag = self.bag
        while True:
            n = len(q)
            if n > self.max_queue:
                self.max_queue = n
            if not n:
                if self._stop.is_set():
                    return
                try:
                    bag.flush_if_due()
                except BagError as exc:
                    self._fail(str(exc))
                    return
                self._stop.wait(self._idle_s)
                continue
            item = q.popleft()
            try:
                if item[0] == _MESSAGE:
                    _, st, data, log_time, publish_time, seq = item
                    bag.write(st.topic, data, log_time, publish_time, seq)
                    st.written += 1
                else:
                    _, name, type_name, qos, type_hash = item
                    bag.add_topic(name, type_name, qos, type_description_hash=type_hash)
            except BagError as exc:
                if item[0] == _MESSAGE:
                    item[1].dropped += 1
                self._fail(str(exc))
                return

    def _fail(self, message: str) -> None:
        self.error = message
        # Everything still queued is lost; count it where it belongs.
        while self._queue:
            item = self._queue.popleft()
            if item[0] == _MESSAGE:
                item[1].dropped += 1
        self.bag.abort()  # keep what is on disk recoverable; no summary can be written now

    # -- end ---------------------------------------------------------------------------------
    def totals(self) -> dict[str, int]:
        keys = ("received", "written", "dropped", "gaps", "missed_at_start", "bytes")
        return {k: sum(getattr(s, k) for s in self.stats.values()) for k in keys}

    def max_lag_s(self) -> float:
        """The largest lag of any topic [s] (see the module docstring)."""
        return max((s.max_lag_ns for s in self.stats.values()), default=0) * 1e-9

    def summary(self) -> dict[str, Any]:
        """Per-topic and total counts, the bag's files and the error if any (JSON-able)."""
        return {
            "bag": str(self.bag.bag_dir),
            "files": [p.name for p in self.bag.file_paths],
            "topics": [s.as_dict() for s in self.stats.values()],
            "totals": self.totals(),
            "max_queue": self.max_queue,
            "max_lag_s": self.max_lag_s(),
            "error": self.error,
        }

    def close(
        self, timeout: float = 60.0, extra_custom_data: Mapping[str, str] | None = None
    ) -> dict[str, Any]:
        """Write out the queue, finish the bag (summary, metadata.yaml); return :meth:`summary`.

        The counts go into the bag's custom_data (``slidercrank.recorder_summary``) so that a
        bag says what it lost.
        """
        if self._closed:
            return self.summary()
        self._closed = True
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout)
        if self._thread.is_alive():
            self._fail(f"the writer thread did not finish within {timeout:.0f} s")
        if self.error is None:
            try:
                for k, v in (extra_custom_data or {}).items():
                    self.bag.set_custom_data(k, v)
                self.bag.set_custom_data(
                    "slidercrank.recorder_summary", json.dumps(self.summary(), sort_keys=True)
                )
                self.metadata = self.bag.close()
            except BagError as exc:
                self._fail(str(exc))
        return self.summary()


def format_summary(summary: Mapping[str, Any]) -> str:
    """A table of the per-topic counts for the console."""
    rows = [("topic", "type", "received", "written", "dropped", "gaps", "missed@start",
             "max backlog [msgs / s]")]  # fmt: skip
    for t in summary["topics"]:
        rows.append(
            (t["topic"], t["type"], str(t["received"]), str(t["written"]), str(t["dropped"]),
             str(t["gaps"]), str(t["missed_at_start"]),
             f"{t.get('max_backlog', 0)} / {t.get('max_lag_s', 0.0):.3f}")
        )  # fmt: skip
    tot = summary["totals"]
    rows.append(
        ("total", "", str(tot["received"]), str(tot["written"]), str(tot["dropped"]),
         str(tot["gaps"]), str(tot["missed_at_start"]), "")
    )  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.append(f"bag: {summary['bag']} ({', '.join(summary['files'])})")
    if summary.get("error"):
        lines.append(f"ERROR: {summary['error']}")
    return "\n".join(lines)
