"""Replay node: a bag back onto the graph with its recorded timing (``ros2 bag play``).

``slidercrank-replay``::

    slidercrank-replay runs/x/bag                         # everything, recorded timing
    slidercrank-replay bag -r 2.0 --start-offset 5        # twice as fast, from 5 s in
    slidercrank-replay bag --topics /slidercrank/joint_states /slidercrank/rod_load \\
        --remap /slidercrank/joint_states:=/replay/joint_states --clock 100
    slidercrank-replay bag --wait-for-subscribers 10      # start once every topic has a reader

Each option is a ROS parameter of the same name (underscores) as well.

- Order and timing: log-time (receive-time) order over all files; each message is published at
  its due time (:class:`~slidercrank_bag.playback.PlaybackSchedule`) by sleeping to absolute
  deadlines on the monotonic clock (an rclpy timer drops periods at 1 kHz here). The summary
  says how late publications were (p50/p99/max).
- Data: the bag's CDR bytes are published as they are (``Publisher.publish(bytes)``), nothing
  is decoded.
- QoS: reliability and durability as recorded when all recorded offers agree (rosbag2's
  ``adapt_offer_to_recorded_offers``), else reliable/volatile; keep-last history with
  ``publisher_depth`` (rosbag2: 10; deeper so that a 1 kHz reliable replay never overwrites
  samples not yet acknowledged). Deadline and liveliness are left unspecified: compatible with
  every subscriber.
- ``clock`` > 0: ``rosgraph_msgs/Clock`` on ``/clock`` at that rate [Hz] carrying the bag time
  being played (for nodes with ``use_sim_time``).
- At the end it waits (up to 5 s) until reliable subscribers acknowledged everything, prints the
  summary and exits 0; SIGINT/SIGTERM stop it early (exit 0); a bad bag or option exits 1.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from slidercrank_bag.errors import BagError
from slidercrank_bag.playback import (
    BagTopic,
    PlaybackSchedule,
    PlaybackStats,
    bag_mcap_files,
    bag_start_time,
    bag_time_range,
    bag_topics,
    iter_bag_messages,
    parse_remaps,
    prefetch,
    select_topics,
)
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.recorder_node import message_class
from slidercrank_bag.recording import TopicSelection
from slidercrank_interface.cli_args import ArgumentParser, UsageError, fail, topic_name_problem
from slidercrank_interface.ros_main import run_node, strip_ros_args
from slidercrank_interface.ros_params import check_unknown, command_line_overrides, declare_table
from slidercrank_interface.table import check_fields, field_meta, parameter_specs, to_mapping

NODE_NAME = "slidercrank_replay"
MAX_SLEEP_S = 0.1
"""Longest single sleep, so that a stop request is seen within this time [s]."""


# Each field is a ROS parameter and a command-line option (read at start: read-only).
@dataclass(frozen=True, slots=True)
class ReplayParams:
    """The replay's parameter table."""

    bag: str = field(default="", metadata=field_meta("bag directory or .mcap file"))
    rate: float = field(
        default=1.0,
        metadata=field_meta("playback speed factor", "", 0.0, 1.0e6, min_inclusive=False),
    )
    start_offset: float = field(
        default=0.0, metadata=field_meta("skip this much bag time", "s", 0.0, 1.0e9)
    )
    topics: tuple[str, ...] = field(default=(), metadata=field_meta("only these topics"))
    regex: str = field(default="", metadata=field_meta("only topics matching this"))
    exclude_topics: tuple[str, ...] = field(default=(), metadata=field_meta("not these topics"))
    exclude_regex: str = field(default="", metadata=field_meta("not topics matching this"))
    remap: tuple[str, ...] = field(default=(), metadata=field_meta("FROM:=TO topic renames"))
    clock: float = field(
        default=0.0, metadata=field_meta("publish /clock at this rate, 0 = no", "Hz", 0.0, 1.0e6)
    )
    delay: float = field(default=0.0, metadata=field_meta("wait before playing", "s", 0.0, 1.0e6))
    wait_for_subscribers: float = field(
        default=0.0,
        metadata=field_meta(
            "wait up to this long until every topic has a subscriber", "s", 0.0, 1.0e6
        ),
    )
    publisher_depth: int = field(
        default=1000, metadata=field_meta("keep-last depth", "messages", 1, 2**31)
    )

    def __post_init__(self) -> None:
        check_fields(self)


def replay_qos(offers: tuple[QosProfile, ...], depth: int) -> QoSProfile:
    """The profile to offer for a topic recorded with ``offers``."""
    same = len({(o.reliability, o.durability) for o in offers}) == 1
    reliable = not same or offers[0].reliability != "best_effort"
    transient = same and offers[0].durability == "transient_local"
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE,
    )


class ReplayNode(Node):
    """Publishes a bag's messages at their recorded times."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__(
            NODE_NAME,
            parameter_overrides=parameter_overrides or [],
            start_parameter_services=False,  # the play loop does not spin
        )
        check_unknown(self, [ReplayParams])
        p = to_mapping(declare_table(self, ReplayParams))
        if not p["bag"]:
            raise ValueError("no bag given: slidercrank-replay BAG (a bag directory or .mcap file)")
        self.p = p
        self.files = bag_mcap_files(p["bag"])
        selected = bool(p["topics"] or p["regex"])
        selection = (
            TopicSelection(
                all=not selected,
                topics=tuple(p["topics"] or ()),
                regex=p["regex"],
                exclude_topics=tuple(p["exclude_topics"] or ()),
                exclude_regex=p["exclude_regex"],
                include_hidden=True,
            )
            if selected or p["exclude_topics"] or p["exclude_regex"]
            else None
        )
        first, last = bag_time_range(self.files)
        span_s = (last - first) / 1e9
        if p["start_offset"] > span_s:
            raise ValueError(
                f"parameter 'start_offset' = {p['start_offset']!r} s is beyond the end of the "
                f"bag ({span_s:.3f} s long): nothing would be played"
            )
        self.topics: dict[str, BagTopic] = select_topics(bag_topics(self.files), selection)
        if not self.topics:
            raise ValueError(f"no topic of '{p['bag']}' is selected")
        self.remap = parse_remaps(p["remap"] or ())
        self.topic_publishers: dict[str, Any] = {}
        for name, topic in self.topics.items():
            try:
                msg_type = message_class(topic.type)
            except (ImportError, ValueError) as exc:
                raise ValueError(f"cannot replay {name}: type {topic.type} ({exc})") from exc
            self.topic_publishers[name] = self.create_publisher(
                msg_type,
                self.remap.get(name, name),
                replay_qos(topic.offered_qos_profiles, int(p["publisher_depth"])),
            )
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if p["clock"] > 0 else None
        self.stats = PlaybackStats(published=dict.fromkeys(self.topics, 0))

    def _sleep_until(self, deadline: float, stop: threading.Event) -> bool:
        """Sleep to ``deadline`` (monotonic) in slices; False when stopped meanwhile."""
        while True:
            if stop.is_set():
                return False
            left = deadline - time.monotonic()
            if left <= 0.0:
                return True
            time.sleep(min(left, MAX_SLEEP_S))

    def _publish_clock(self, schedule: PlaybackSchedule, now: float) -> None:
        assert self.clock_pub is not None
        t = schedule.bag_time(now)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(t, 1_000_000_000)
        self.clock_pub.publish(msg)
        self.stats.clock_messages += 1

    def play(self, stop: threading.Event) -> int:
        """Play the bag once; return the exit code."""
        p = self.p
        if p["wait_for_subscribers"] > 0:
            deadline = time.monotonic() + p["wait_for_subscribers"]
            while time.monotonic() < deadline and not stop.is_set():
                if all(pub.get_subscription_count() > 0 for pub in self.topic_publishers.values()):
                    break
                time.sleep(0.01)
            missing = [
                n for n, pub in self.topic_publishers.items() if pub.get_subscription_count() == 0
            ]
            if missing:
                self.get_logger().warning(f"playing without subscribers on {missing}")
        start = bag_start_time(self.files) + int(p["start_offset"] * 1e9)
        schedule = PlaybackSchedule(start, time.monotonic() + p["delay"], float(p["rate"]))
        clock_period = 1.0 / p["clock"] if p["clock"] > 0 else 0.0
        next_clock = schedule.t0
        published = self.stats.published
        lateness = self.stats.lateness_s
        cpu0, wall0 = time.process_time(), time.monotonic()
        # The prefetch thread holds the GIL while it parses; hand it back to the player sooner
        # than the default 5 ms when the player's sleep ends.
        sys.setswitchinterval(0.0005)
        for msg in prefetch(iter_bag_messages(self.files, set(self.topics), start)):
            due = schedule.due(msg.log_time)
            while clock_period and next_clock < due:
                if not self._sleep_until(next_clock, stop):
                    break
                self._publish_clock(schedule, max(next_clock, schedule.t0))
                next_clock += clock_period
            if not self._sleep_until(due, stop):
                break
            self.topic_publishers[msg.topic].publish(msg.data)
            lateness.append(time.monotonic() - due)
            published[msg.topic] += 1
        for name, pub in self.topic_publishers.items():
            if not pub.wait_for_all_acked(Duration(seconds=5)):
                self.get_logger().warning(f"{name}: not every subscriber acknowledged in 5 s")
        wall = time.monotonic() - wall0
        summary = self.stats.summary()
        summary["play_wall_s"] = round(wall, 3)
        summary["play_cpu_percent"] = round(100 * (time.process_time() - cpu0) / max(wall, 1e-9), 1)
        summary["bag"] = str(p["bag"])
        summary["rate"] = p["rate"]
        print(json.dumps(summary, indent=1, sort_keys=True), flush=True)
        return 0


def _parse_args(argv: list[str]) -> list[Parameter]:
    parser = ArgumentParser(
        prog="slidercrank-replay",
        description="Play a rosbag2 MCAP bag onto the graph (ros2 bag play).",
        epilog="Every option is also a ROS parameter: --ros-args --params-file FILE / -p name:=v.",
    )
    parser.add_argument("bag", nargs="?", help="bag directory or .mcap file")
    parser.add_argument("-r", "--rate", type=float)
    parser.add_argument("--start-offset", type=float, help="[s]")
    parser.add_argument("--topics", nargs="+")
    parser.add_argument("-e", "--regex")
    parser.add_argument("--exclude-topics", nargs="+")
    parser.add_argument("-x", "--exclude-regex")
    # --remap FROM:=TO ... is taken out of argv by split_remaps() before this parser runs;
    # declared here for --help only.
    parser.add_argument(
        "--remap",
        nargs="+",
        metavar="FROM:=TO",
        help="publish topic FROM of the bag as TO (repeatable pairs, e.g. "
        "/slidercrank/joint_states:=/replay/joint_states)",
    )
    parser.add_argument("--clock", type=float, help="publish /clock at this rate [Hz]")
    parser.add_argument("-d", "--delay", type=float, help="[s]")
    parser.add_argument("--wait-for-subscribers", type=float, metavar="TIMEOUT", help="[s]")
    parser.add_argument("--publisher-depth", type=int)
    args = parser.parse_args(argv)
    return [
        Parameter(name, value=getattr(args, name))
        for name in (s.name for s in parameter_specs(ReplayParams))
        if getattr(args, name, None) is not None
    ]  # "remap" is never an attribute here: see split_remaps()


def split_remaps(argv: list[str]) -> tuple[list[str], list[str]]:
    """Take ``--remap FROM:=TO ...`` out of ``argv`` (before ``--ros-args``).

    rcl reads any bare ``FROM:=TO`` argument as a (deprecated) global remapping rule and
    ``remove_ros_args`` deletes it, so these values must leave the command line before either
    sees it.
    """
    rest: list[str] = []
    remaps: list[str] = []
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            rest += argv[i:]
            break
        if arg == "--remap":
            i += 1
            if i >= len(argv) or argv[i].startswith("-"):
                raise UsageError("argument --remap: expected at least one FROM:=TO")
            while i < len(argv) and not argv[i].startswith("-"):
                source, sep, target = argv[i].partition(":=")
                if not (sep and source and target):
                    raise UsageError(f"argument --remap: {argv[i]!r} is not FROM:=TO")
                for name in (source, target):
                    if (problem := topic_name_problem(name)) is not None:
                        raise UsageError(f"argument --remap: {argv[i]!r}: {problem}")
                remaps.append(argv[i])
                i += 1
            continue
        rest.append(arg)
        i += 1
    return rest, remaps


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-replay``."""
    try:
        argv, remaps = split_remaps(list(sys.argv if argv is None else argv))
    except UsageError as exc:
        return fail("slidercrank-replay", exc)
    plain = strip_ros_args(argv, "slidercrank-replay")
    if plain is None:
        return 1
    overrides = [*command_line_overrides(argv), *_parse_args(plain)]  # the options win over -p
    if remaps:
        overrides.append(Parameter("remap", value=remaps))
    # SIGINT and SIGTERM both mean "finish": the node's own loop ends and cleans up.
    return run_node(
        lambda: ReplayNode(overrides),
        "slidercrank-replay",
        argv,
        run=lambda node, stop: node.play(stop),
        errors=(BagError, ValueError),
    )


if __name__ == "__main__":
    sys.exit(main())
