"""Recorder node: every selected topic, serialized, into a rosbag2 MCAP bag.

``slidercrank-record`` is the project's ``ros2 bag record -s mcap``::

    slidercrank-record -a -o runs/x/bag                 # all topics (hidden ones excluded)
    slidercrank-record /slidercrank/joint_states /slidercrank/rod_load -o bag
    slidercrank-record -e '^/slidercrank/' -x 'status$' --max-bag-duration 60
    slidercrank-record --ros-args --params-file recorder.yaml

Each option is a ROS parameter of the same name (underscores), so a YAML file works as well.

Behaviour, and where it follows rosbag2 Jazzy:

- Topics are found by polling the graph every ``polling_interval`` s, also those that appear
  after the start. A topic is subscribed once it has a publisher (its offered QoS is needed);
  its type must be importable (``pkg.msg``), otherwise it is skipped with a warning.
- Subscriptions are raw (serialized CDR in, written as is). Their QoS adapts to the offers
  (rosbag2's ``adapt_request_to_offers``): reliable when every publisher is reliable, else best
  effort; transient-local when every publisher is, else volatile. History keep-last with
  ``subscription_depth`` (rosbag2 uses 10; here ``interface.MARGIN_SAMPLES``, 10 s at 1 kHz, the
  reader's half of the recorder's margin: a recorder whose Python thread falls behind while its
  DDS threads run overwrites nothing for that long). The offered profiles go into the bag.
- Times, as rosbag2's recorder: ``publish_time`` = the publisher's ``source_timestamp``;
  ``log_time`` = the middleware's ``received_timestamp`` (wall clock), or the node's clock when
  ``use_sim_time`` is true - in a lockstep run (the plant publishes ``/clock``) log times are then
  simulated time, as ``ros2 bag record --use-sim-time`` writes them. They are the last /clock
  taken before the message, which can be a step or a few off the sample's time either way
  (/clock and the data are different topics, with no order between them); the messages' header
  stamps carry the exact sample time.
- Status: a ``diagnostic_msgs/DiagnosticArray`` on ``status_topic`` every ``status_period`` s
  with the per-topic counts (received, written, dropped, gaps, missed at start, the largest
  backlog in messages and seconds); WARN once anything was lost or the recorder fell further
  behind than ``interface.RECORDER_MARGIN_S``, ERROR when the bag cannot be written. On exit a
  table of the same.
- The bag directory is locked (``flock``) from before its first file until the process ends,
  with the marker ``recording.lock`` beside the files until the bag is finished cleanly, so
  ``slidercrank-bag-recover`` never touches a live bag (:mod:`slidercrank_bag.bag_lock`).
- SIGINT/SIGTERM: the bag is finished (summary, metadata.yaml) and the process exits 0.
  An unwritable output, a full disk or any write error: a message naming the file and the
  reason, exit code 1; the bag keeps what was written (``slidercrank-bag-recover``). Nothing of
  this touches other processes.
- Spinning: :func:`~slidercrank_interface.raw_spin.spin_draining` (see there for the executor
  measurements); a writer thread takes the disk
  (:class:`~slidercrank_bag.recording.RecordingSink`). In a realtime run (not ``use_sim_time``)
  the spinning thread and Fast DDS's threads run under ``SCHED_FIFO`` at ``thread_priority``
  (default :data:`THREAD_PRIORITY`, below the plant's and the controller's 50, so it never
  delays them but no longer waits behind every normal process of a busy machine); refused: a
  warning and normal priority, as the plant (:mod:`slidercrank_interface.realtime`). The writer
  thread runs at ``writer_thread_priority`` (default one below), refused the same way.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import sys
import threading
import time
from collections.abc import Callable, Container, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile

from slidercrank_bag.bag_lock import BagLock
from slidercrank_bag.definitions import split_type_name
from slidercrank_bag.errors import BagError
from slidercrank_bag.live import (
    LiveViewParams,
    add_live_arguments,
    diagnostic_status,
    live_view_from,
)
from slidercrank_bag.mcap_file import DEFAULT_CHUNK_INTERVAL_S, DEFAULT_CHUNK_SIZE
from slidercrank_bag.metadata import default_bag_name
from slidercrank_bag.provenance import run_info
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.recording import RecordingSink, TopicSelection, TopicStats, format_summary
from slidercrank_bag.writer import BagWriter
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.cli_args import ArgumentParser
from slidercrank_interface.hot_loop import IdleCollector
from slidercrank_interface.qos_adapter import adapted_request
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_interface.realtime import (
    DEFAULT_THREAD_PRIORITY,
    PRIORITY_MAX,
    enter_realtime,
    raise_dds_threads,
    refusal_warning,
    set_thread_priority,
)
from slidercrank_interface.ros_env import use_recorder_profiles
from slidercrank_interface.ros_main import run_node, strip_ros_args
from slidercrank_interface.ros_params import check_unknown, command_line_overrides, declare_table
from slidercrank_interface.table import (
    ParameterError,
    check_fields,
    field_meta,
    parameter_specs,
    to_mapping,
)

NODE_NAME = "slidercrank_recorder"
THREAD_PRIORITY = DEFAULT_THREAD_PRIORITY - 10  # below the plant's and the controller's
# The writer thread shares the interpreter with the spinning thread: at normal priority it was
# preempted holding the GIL (as the plant's executor thread was, docs/realtime.md), and the
# spinning thread waited with it. One below that thread, so it never delays it.
WRITER_PRIORITY = THREAD_PRIORITY - 1

# In realtime, messages gather this long after a wake-up before they are taken: the ~2.5
# wake-ups per ms (about one per message at 3 topics x 1 kHz), each with the wait's fixed cost,
# become at most 100 a second. Log times come from the middleware (received_timestamp), not
# from the take, and the reader's history holds seconds. Not on simulated time: a log time is
# then the last /clock taken before the message, and a batch would give all its messages one.
GATHER_S = 0.01

COMPRESSIONS = ("zstd", "lz4", "none")  # the bag writer's chunk compressions


@dataclass(frozen=True, slots=True)
class GraphTopicsParams(LiveViewParams):
    """The rows of a node that takes topics from the running graph as they appear (the
    recorder, the live node): the topic selection, the graph poll and the status period."""

    regex: str = field(default="", metadata=field_meta("take topics matching this regex"))
    exclude_regex: str = field(default="", metadata=field_meta("do not take topics matching this"))
    include_hidden_topics: bool = field(
        default=False, metadata=field_meta("also take hidden topics")
    )
    polling_interval: float = field(
        default=0.2,
        metadata=field_meta("graph poll period", "s", 0.0, 3600.0, min_inclusive=False),
    )
    status_period: float = field(
        default=1.0,
        metadata=field_meta("status publication period", "s", 0.0, 3600.0, min_inclusive=False),
    )

    def __post_init__(self) -> None:
        check_fields(self)


class GraphTicker:
    """The ``on_tick`` of a :class:`GraphTopicsParams` node (``spin_draining``): ``poll`` every
    ``polling_interval``, the first at once, and ``status`` every ``status_period``, the first
    one period after the ticker is made."""

    __slots__ = ("_next_poll", "_next_status", "_poll", "_poll_s", "_status", "_status_s")

    def __init__(
        self, p: Mapping[str, Any], poll: Callable[[], None], status: Callable[[], None]
    ) -> None:
        self._poll, self._status = poll, status
        self._poll_s, self._status_s = float(p["polling_interval"]), float(p["status_period"])
        self._next_poll = 0.0
        self._next_status = time.monotonic() + self._status_s

    def __call__(self) -> None:
        now = time.monotonic()
        if now >= self._next_poll:
            self._poll()
            self._next_poll = now + self._poll_s
        if now >= self._next_status:
            self._status()
            self._next_status = now + self._status_s


# Each field is a ROS parameter and a command-line option (read at start: read-only).
@dataclass(frozen=True, slots=True)
class RecorderParams(GraphTopicsParams):
    """The recorder's parameter table, checked before the bag directory is created."""

    output: str = field(
        default="", metadata=field_meta("bag directory (default rosbag2_<date-time>)")
    )
    all: bool = field(default=False, metadata=field_meta("record every topic"))
    topics: tuple[str, ...] = field(default=(), metadata=field_meta("topics to record"))
    exclude_topics: tuple[str, ...] = field(default=(), metadata=field_meta("topics not to record"))
    max_bag_size: int = field(
        default=0, metadata=field_meta("split at this file size, 0 = no", "B", 0, 2**62)
    )
    max_bag_duration: float = field(
        default=0.0, metadata=field_meta("split at this span, 0 = no", "s", 0.0, 1.0e9)
    )
    chunk_compression: str = field(
        default="zstd", metadata=field_meta("chunk compression", choices=COMPRESSIONS)
    )
    chunk_size: int = field(
        default=DEFAULT_CHUNK_SIZE, metadata=field_meta("chunk size", "B", 1024, 2**40)
    )
    chunk_interval: float = field(
        default=DEFAULT_CHUNK_INTERVAL_S,
        metadata=field_meta(
            "longest time a chunk stays open, what a kill can lose",
            "s",
            0.0,
            3600.0,
            min_inclusive=False,
        ),
    )
    queue_limit: int = field(
        default=100_000, metadata=field_meta("writer queue", "messages", 1, 2**31)
    )
    subscription_depth: int = field(
        default=itf.MARGIN_SAMPLES,
        metadata=field_meta(
            "keep-last depth; the default holds interface.RECORDER_MARGIN_S at 1 kHz",
            "messages",
            1,
            2**31,
        ),
    )
    thread_priority: int = field(
        default=THREAD_PRIORITY,
        metadata=field_meta(
            "SCHED_FIFO priority of the spinning thread in a realtime run (not with "
            "use_sim_time); refused: a warning, normal priority; 0 = normal scheduling",
            "",
            0,
            PRIORITY_MAX,
        ),
    )
    writer_thread_priority: int = field(
        default=WRITER_PRIORITY,
        metadata=field_meta(
            "SCHED_FIFO priority of the bag writer thread in a realtime run (not with "
            "use_sim_time), below the spinning thread's; refused: a warning, normal priority; "
            "0 = normal scheduling",
            "",
            0,
            PRIORITY_MAX,
        ),
    )
    status_topic: str = field(default="/diagnostics", metadata=field_meta("'' = no status"))
    custom_data: tuple[str, ...] = field(
        default=(), metadata=field_meta("KEY=VALUE entries for the bag")
    )
    run_config_files: tuple[str, ...] = field(
        default=(),
        metadata=field_meta("files (e.g. the run's YAML) attached to the bag and in custom_data"),
    )
    live: bool = field(
        default=False,
        metadata=field_meta("serve the topics to Foxglove as well (slidercrank_bag.live)"),
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if 0 < self.max_bag_size < 1024:  # rosbag2_storage_mcap's get_minimum_split_file_size()
            raise ParameterError(
                f"parameter 'max_bag_size' = {self.max_bag_size} B is below 1024 B (0: no split)"
            )


def message_class(type_name: str) -> type:
    """Import the Python class of ``pkg/msg/Type``.

    :raises ImportError: when the package or the type is not installed.
    """
    pkg, kind, name = split_type_name(type_name)
    module = importlib.import_module(f"{pkg}.{kind}")
    try:
        return getattr(module, name)
    except AttributeError as exc:
        raise ImportError(f"{pkg}.{kind} has no type {name}") from exc


def qos_record(profile: QoSProfile) -> QosProfile:
    """rclpy's view of an offered profile -> what the bag stores."""

    def ns(d: Any) -> int:
        return int(d.nanoseconds)

    return QosProfile(
        history=int(profile.history),
        depth=int(profile.depth),
        reliability=int(profile.reliability),
        durability=int(profile.durability),
        deadline_ns=ns(profile.deadline),
        lifespan_ns=ns(profile.lifespan),
        liveliness=int(profile.liveliness),
        liveliness_lease_duration_ns=ns(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


@dataclass(frozen=True, slots=True)
class FoundTopic:
    """A selected topic with one installed type and at least one publisher (:func:`new_topics`)."""

    name: str
    type_name: str
    msg_type: type
    offers: list[QoSProfile]
    """The publishers' QoS profiles (the request is :func:`adapted_request` of them)."""
    type_hash: str | None
    """The publishers' type description hash when they agree on one."""


def new_topics(
    node: Node,
    selection: TopicSelection,
    taken: Container[str],
    skip: Callable[[str, str], None],
    *,
    skipped: Container[str] = (),
    ignore_own: bool = False,
) -> Iterator[FoundTopic]:
    """The topics of the graph to subscribe to now (the recorder's and the live view's rule).

    A topic is found when ``selection`` matches it, it is neither ``taken`` nor ``skipped``, it has
    one type, at least one publisher (none yet: looked at again at the next poll) and its type
    is installed. ``skip(name, why)`` is called for a topic that can never be taken (several
    types, type not installed); the caller remembers it in ``skipped``.

    :param ignore_own: leave out topics whose only publisher is ``node`` (its own /diagnostics).
    """
    for name, types in node.get_topic_names_and_types():
        if name in taken or name in skipped or not selection.matches(name):
            continue
        if len(types) != 1:
            skip(name, f"it has {len(types)} types {types}")
            continue
        endpoints = node.get_publishers_info_by_topic(name)
        if not endpoints:
            continue  # no offer to adapt to yet; look again at the next poll
        if ignore_own and all(e.node_name == node.get_name() for e in endpoints):
            continue
        type_name = types[0]
        try:
            msg_type = message_class(type_name)
        except (ImportError, ValueError) as exc:
            skip(name, f"its type {type_name} is not installed ({exc})")
            continue
        hashes = {str(e.topic_type_hash) for e in endpoints} - {"", "None"}
        yield FoundTopic(
            name,
            type_name,
            msg_type,
            [e.qos_profile for e in endpoints],
            hashes.pop() if len(hashes) == 1 else None,
        )


class RecorderNode(Node):
    """Subscribes raw to the selected topics and feeds a :class:`RecordingSink`."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__(
            NODE_NAME,
            parameter_overrides=parameter_overrides or [],
            start_parameter_services=False,  # served by nothing: spin_draining serves subscriptions
        )
        check_unknown(self, [RecorderParams])
        p = to_mapping(declare_table(self, RecorderParams))
        self.selection = TopicSelection(
            all=p["all"],
            topics=tuple(p["topics"] or ()),
            regex=p["regex"],
            exclude_topics=tuple(p["exclude_topics"] or ()),
            exclude_regex=p["exclude_regex"],
            include_hidden=p["include_hidden_topics"],
        )
        self._use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self._depth = int(p["subscription_depth"])
        self._thread_priority = int(p["thread_priority"])
        self._priority = 0  # taken by record()
        self._writer_priority = int(p["writer_thread_priority"])
        self.writer_priority = 0
        """SCHED_FIFO priority the bag writer thread got (0: normal scheduling)."""
        custom = run_info()
        custom["slidercrank.recorder_parameters"] = repr(p)
        custom["slidercrank.use_sim_time"] = str(self._use_sim_time).lower()
        for entry in p["custom_data"] or ():
            key, sep, value = entry.partition("=")
            if not sep or not key:
                raise ValueError(f"custom_data entry {entry!r} is not KEY=VALUE")
            custom[key] = value
        attachments: list[tuple[str, bytes]] = []
        for file_name in p["run_config_files"] or ():
            path = Path(file_name)
            try:
                data = path.read_bytes()
            except OSError as exc:
                raise ValueError(f"run_config_files: cannot read '{path}': {exc.strerror}") from exc
            attachments.append((path.name, data))
            custom[f"slidercrank.config.{path.name}"] = data.decode("utf-8", errors="replace")
        # Before the bag exists: a port in use stops the recorder without leaving an empty bag.
        self.live = live_view_from(p, self.get_logger().info) if p["live"] else None
        output = Path(p["output"] or default_bag_name())
        self._lock = _hold_bag_dir(output)
        bag = BagWriter(
            output,
            compression=p["chunk_compression"],
            chunk_size=int(p["chunk_size"]),
            chunk_interval_s=float(p["chunk_interval"]),
            max_bagfile_size=int(p["max_bag_size"]),
            max_bagfile_duration_s=float(p["max_bag_duration"]),
            custom_data=custom,
        )
        self.sink = RecordingSink(bag, queue_limit=int(p["queue_limit"]))
        try:
            self.sink.start()  # raises BagError with the path and the reason
        except BagError:
            self._lock.release()
            with contextlib.suppress(OSError):
                output.rmdir()  # only if empty: nothing half-made is left behind
            raise
        self._lock.write_marker()  # removed when the bag is finished cleanly
        for name, data in attachments:
            media = "application/yaml" if name.endswith((".yaml", ".yml")) else "text/plain"
            bag.add_attachment(name, media, data)
        self._subscribed: dict[str, TopicStats] = {}
        self._skipped: set[str] = set()
        self._status_pub = (
            self.create_publisher(DiagnosticArray, p["status_topic"], 10)
            if p["status_topic"]
            else None
        )
        self._tick = GraphTicker(p, self.poll_graph, self.publish_status)
        self.get_logger().info(f"recording into '{bag.bag_dir}'")

    # -- graph -----------------------------------------------------------------------------
    def poll_graph(self) -> None:
        """Subscribe to newly seen selected topics; refresh publisher counts."""
        for name, st in self._subscribed.items():
            # (the count only: the endpoint infos cost ~10 x as much, per topic 5 times a second)
            st.publishers = self.count_publishers(name)
        for found in new_topics(
            self, self.selection, self._subscribed, self._skip, skipped=self._skipped
        ):
            name, type_name = found.name, found.type_name
            stats = self.sink.add_topic(
                name,
                type_name,
                [qos_record(q) for q in found.offers],
                type_description_hash=found.type_hash,
            )
            self._subscribed[name] = stats
            if self.live is not None:
                self.live.add_topic(name, type_name)
            self.create_subscription(
                found.msg_type,
                name,
                self._callback(stats),
                adapted_request(found.offers, self._depth),
                raw=True,
            )
            self.get_logger().info(f"subscribed to {name} [{type_name}]")
            raise_dds_threads(self._priority)  # (threads Fast DDS added while matching)

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not recording {name}: {why}")

    def _callback(self, stats: TopicStats) -> Any:
        """The function called for each raw message taken of one topic (the live view's tap)."""
        push = self.sink.push if self.live is None else self.live.tee(self.sink.push, stats.topic)
        now_ns = time.time_ns
        if self._use_sim_time:
            clock = self.get_clock()

            def on_message_sim(data: bytes, info: dict[str, Any]) -> None:
                push(
                    stats,
                    data,
                    clock.now().nanoseconds,
                    info["source_timestamp"],
                    info.get("publication_sequence_number"),
                    now_ns(),
                )

            return on_message_sim

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            push(
                stats,
                data,
                info["received_timestamp"],
                info["source_timestamp"],
                info.get("publication_sequence_number"),
                now_ns(),
            )

        return on_message

    # -- status ----------------------------------------------------------------------------
    def publish_status(self) -> None:
        if self._status_pub is None:
            return
        totals = self.sink.totals()
        lost = totals["dropped"] + totals["gaps"]
        if self.sink.error:
            level, text = DiagnosticStatus.ERROR, f"bag write failed: {self.sink.error}"
        elif lost:
            level, text = DiagnosticStatus.WARN, f"{lost} messages lost"
        elif self.sink.max_lag_s() > itf.RECORDER_MARGIN_S:
            level = DiagnosticStatus.WARN
            text = (
                f"fell {self.sink.max_lag_s():.1f} s behind, beyond the "
                f"{itf.RECORDER_MARGIN_S:g} s margin (nothing lost)"
            )
        else:
            level, text = DiagnosticStatus.OK, f"recording {len(self._subscribed)} topics"
        values = [
            KeyValue(key="bag", value=str(self.sink.bag.bag_dir)),
            *(KeyValue(key=f"total/{k}", value=str(v)) for k, v in totals.items()),
            KeyValue(key="margin_s", value=f"{itf.RECORDER_MARGIN_S:g}"),
            KeyValue(key="max_lag_s", value=f"{self.sink.max_lag_s():.4f}"),
        ]
        for st in self.sink.stats.values():
            d = st.as_dict()
            for key in ("received", "written", "dropped", "gaps", "missed_at_start", "max_backlog"):
                values.append(KeyValue(key=f"{st.topic}/{key}", value=str(d[key])))
            values.append(KeyValue(key=f"{st.topic}/max_lag_s", value=f"{d['max_lag_s']:.4f}"))
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [
            DiagnosticStatus(
                level=level,
                name=f"{self.get_fully_qualified_name()}: recording",
                message=text,
                values=values,
            )
        ]
        if self.live is not None:
            name = f"{self.get_fully_qualified_name()}: live view"
            msg.status.append(diagnostic_status(self.live, name))
        self._status_pub.publish(msg)

    def _take_priority(self) -> None:
        # Lockstep (simulated time) has no deadline and the plant runs at normal priority there.
        realtime = not self._use_sim_time
        rt = enter_realtime(self._thread_priority if realtime else 0)
        writer = self._writer_priority if realtime else 0
        refused = set_thread_priority(writer, self.sink.writer_tid or 0) if writer else None
        for warning in rt.warnings:
            self.get_logger().warn(warning)
        if refused is not None:
            self.get_logger().warn(f"bag writer thread: {refusal_warning(writer, refused)}")
            writer = 0
        self._priority, self.writer_priority = rt.priority, writer

    # -- run -------------------------------------------------------------------------------
    def record(self, stop: threading.Event) -> int:
        """Record until ``stop`` is set or the bag fails; finish the bag; return the exit code."""
        self._take_priority()
        # Python's cyclic GC runs on this thread after a batch, not in whichever thread crosses
        # its threshold: a collection in the bag writer (normal priority, 36 ms once here) held
        # the interpreter, and this real-time thread with it, while other processes ran.
        collector = IdleCollector()
        collector.start()
        try:
            spin_draining(
                self,
                lambda: stop.is_set() or self.sink.error is not None,
                self._tick,
                after_wake=collector.collect_due,
                gather_s=0.0 if self._use_sim_time else GATHER_S,
            )
        finally:
            collector.stop()
        if self.live is not None:
            self.live.close()
        for sub in list(self.subscriptions):
            if sub.raw:
                self.destroy_subscription(sub)
        summary = self.sink.close()
        if not summary["error"]:
            self._lock.remove_marker()
        self._lock.release()
        if self._status_pub is not None:
            self.publish_status()
        print(format_summary(summary), flush=True)
        if summary["error"]:
            self.get_logger().error(f"recording failed: {summary['error']}")
            return 1
        return 0


def _hold_bag_dir(output: Path) -> BagLock:
    """Create the (new or empty) bag directory and take its lock before any file exists in it,
    so that recovery never touches this bag while it is recorded
    (:mod:`slidercrank_bag.bag_lock`).

    :raises BagError: the directory cannot be created or another recorder holds it.
    """
    if output.exists() and (not output.is_dir() or any(output.iterdir())):
        raise BagError(f"output '{output}' already exists and is not an empty directory")
    try:
        output.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BagError(f"cannot create the bag in '{output}': {exc.strerror or exc}") from exc
    return BagLock.acquire(output, purpose="record into it")


def _parse_args(argv: list[str]) -> tuple[argparse.Namespace, list[Parameter]]:
    parser = ArgumentParser(
        prog="slidercrank-record",
        description="Record topics into a rosbag2 MCAP bag (ros2 bag record -s mcap).",
        epilog="Every option is also a ROS parameter: --ros-args --params-file FILE / -p name:=v.",
    )
    parser.add_argument("topics", nargs="*", help="topics to record")
    parser.add_argument("-a", "--all", action="store_true", default=None)
    parser.add_argument("-e", "--regex")
    parser.add_argument("-x", "--exclude-regex")
    parser.add_argument("--exclude-topics", nargs="+")
    parser.add_argument("--include-hidden-topics", action="store_true", default=None)
    parser.add_argument("-o", "--output")
    parser.add_argument("-b", "--max-bag-size", type=int, help="[bytes]")
    parser.add_argument("-d", "--max-bag-duration", type=float, help="[s]")
    parser.add_argument("-p", "--polling-interval", type=float, help="[s]")
    parser.add_argument("--chunk-compression", choices=COMPRESSIONS)
    parser.add_argument("--chunk-size", type=int, help="[bytes]")
    parser.add_argument("--chunk-interval", type=float, help="[s]")
    parser.add_argument("--queue-limit", type=int)
    parser.add_argument("--subscription-depth", type=int)
    parser.add_argument("--status-period", type=float, help="[s]")
    parser.add_argument("--status-topic")
    parser.add_argument("--custom-data", nargs="+", metavar="KEY=VALUE")
    parser.add_argument("--run-config", dest="run_config_files", nargs="+", metavar="FILE")
    parser.add_argument("--use-sim-time", action="store_true", default=None)
    add_live_arguments(parser, with_switch=True)
    args = parser.parse_args(argv)
    overrides: list[Parameter] = []
    for name in (s.name for s in parameter_specs(RecorderParams)):
        value = getattr(args, name, None)
        if value is None or (name == "topics" and not value):
            continue
        overrides.append(Parameter(name, value=list(value) if isinstance(value, list) else value))
    if args.use_sim_time:
        overrides.append(Parameter("use_sim_time", value=True))
    return args, overrides


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-record``."""
    argv = list(sys.argv if argv is None else argv)
    plain = strip_ros_args(argv, "slidercrank-record")
    if plain is None:
        return 1
    _, overrides = _parse_args(plain)
    overrides = [*command_line_overrides(argv), *overrides]  # the options win over -p
    use_recorder_profiles()  # before the participant exists (UDP only: see the file)
    # SIGINT and SIGTERM both mean "finish": the node's own loop ends and cleans up.
    return run_node(
        lambda: RecorderNode(overrides),
        "slidercrank-record",
        argv,
        run=lambda node, stop: node.record(stop),
        errors=(BagError, ValueError, OSError),
    )


if __name__ == "__main__":
    sys.exit(main())
