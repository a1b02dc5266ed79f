"""``slidercrank-live``: every topic of a running graph to Foxglove, as a node of its own.

For a graph whose recorder is not this project's (a rig's), or to watch without recording::

    slidercrank-live                                  # ws://127.0.0.1:8765, every topic
    slidercrank-live --live-port 9000 -e '^/rig/'     # other port, some topics
    slidercrank-live --live-host 0.0.0.0              # open it to the network (deliberately)

The node subscribes raw to every topic that has a publisher (found by polling the graph, QoS
adapted to the offers as the recorder does) and hands each message to a
:class:`~slidercrank_bag.live.LiveView`; it publishes the view's counters on
``/diagnostics`` and is spun by :func:`~slidercrank_interface.raw_spin.spin_draining`. The same view
runs inside the recorder with ``slidercrank-record --live`` (``slidercrank-run ... --live``).
"""

from __future__ import annotations

import argparse
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter

from slidercrank_bag.live import add_live_arguments, diagnostic_status, live_view_from
from slidercrank_bag.recorder_node import GraphTicker, GraphTopicsParams, new_topics
from slidercrank_bag.recording import TopicSelection
from slidercrank_interface.qos_adapter import adapted_request
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_interface.ros_env import use_recorder_profiles
from slidercrank_interface.ros_main import run_node, strip_ros_args
from slidercrank_interface.ros_params import check_unknown, declare_table
from slidercrank_interface.table import check_fields, field_meta, parameter_specs, to_mapping

NODE_NAME = "slidercrank_live"


@dataclass(frozen=True, slots=True)
class LiveNodeParams(GraphTopicsParams):
    """The live node's parameter table (the view's, plus the topic selection)."""

    subscription_depth: int = field(
        default=1000, metadata=field_meta("keep-last depth", "messages", 1, 2**31)
    )

    def __post_init__(self) -> None:
        check_fields(self)


class LiveNode(Node):
    """Raw subscriptions to every topic, handed to a :class:`LiveView`."""

    def __init__(self, parameter_overrides: list[Parameter] | None = None) -> None:
        super().__init__(
            NODE_NAME,
            parameter_overrides=parameter_overrides or [],
            start_parameter_services=False,  # spin_draining serves subscriptions only
        )
        check_unknown(self, [LiveNodeParams])
        p = to_mapping(declare_table(self, LiveNodeParams))
        self.selection = TopicSelection(
            all=not p["regex"],
            regex=p["regex"],
            exclude_regex=p["exclude_regex"],
            include_hidden=p["include_hidden_topics"],
        )
        self._depth = int(p["subscription_depth"])
        self._use_sim_time = bool(self.get_parameter("use_sim_time").value)
        self.view = live_view_from(p, self.get_logger().info)
        self._served: set[str] = set()
        self._skipped: set[str] = set()
        self._status_pub = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._tick = GraphTicker(p, self.poll_graph, self.publish_status)

    def poll_graph(self) -> None:
        """Subscribe to newly seen topics that have a publisher and an installed type."""
        for found in new_topics(
            self, self.selection, self._served, self._skip, skipped=self._skipped, ignore_own=True
        ):
            self.view.add_topic(found.name, found.type_name)
            qos = adapted_request(found.offers, self._depth)
            self.create_subscription(
                found.msg_type, found.name, self._callback(found.name), qos, raw=True
            )
            self._served.add(found.name)
            self.get_logger().info(f"serving {found.name} [{found.type_name}]")

    def _skip(self, name: str, why: str) -> None:
        self._skipped.add(name)
        self.get_logger().warning(f"not serving {name}: {why}")

    def _callback(self, topic: str) -> Callable[[bytes, dict[str, Any]], None]:
        offer = self.view.offer
        if self._use_sim_time:
            clock = self.get_clock()
            return lambda data, info: offer(topic, data, clock.now().nanoseconds)
        return lambda data, info: offer(topic, data, info["received_timestamp"])

    def publish_status(self) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [diagnostic_status(self.view, f"{self.get_fully_qualified_name()}: live")]
        self._status_pub.publish(msg)

    def serve(self, stop: threading.Event) -> int:
        """Serve until ``stop`` is set; return the exit code."""
        try:
            spin_draining(self, stop.is_set, self._tick)
        finally:
            self.view.close()
        s = self.view.stats()
        self.get_logger().info(
            f"live view closed: {s['forwarded']} of {s['offered']} messages forwarded, "
            f"{s['clients_seen']} client(s), {s['dropped']} frames dropped for slow clients"
        )
        return 0


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-live``."""
    argv = list(sys.argv if argv is None else argv)
    plain = strip_ros_args(argv, "slidercrank-live")
    if plain is None:
        return 1
    parser = argparse.ArgumentParser(
        prog="slidercrank-live",
        description="Serve every topic of the graph to Foxglove (Foxglove WebSocket protocol).",
        epilog="Every option is also a ROS parameter: --ros-args -p live_port:=9000.",
    )
    add_live_arguments(parser, with_switch=False)
    parser.add_argument("-e", "--regex")
    parser.add_argument("-x", "--exclude-regex")
    parser.add_argument("--include-hidden-topics", action="store_true", default=None)
    parser.add_argument("--use-sim-time", action="store_true", default=None)
    args = parser.parse_args(plain)
    overrides = [
        Parameter(name, value=getattr(args, name))
        for name in (s.name for s in parameter_specs(LiveNodeParams))
        if getattr(args, name, None) is not None
    ]
    if args.use_sim_time:
        overrides.append(Parameter("use_sim_time", value=True))
    # The recorder's participant (UDP on the loopback, no shared memory): it only reads, as the
    # recorder does, and a late joiner finds a running graph's participants sooner over UDP than
    # over shared memory (docs/live.md: the last one a median 1.1 s after joining, not 2.4 s).
    use_recorder_profiles()
    return run_node(
        lambda: LiveNode(overrides),
        "slidercrank-live",
        argv,
        run=lambda node, stop: node.serve(stop),
        errors=(OSError, ValueError),
    )


if __name__ == "__main__":
    sys.exit(main())
