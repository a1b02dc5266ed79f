"""The controller node: act-and-wait control of any node that honours the plant contract.

It pairs the plant's JointState and WrenchStamped by stamp into one sample, feeds the core
(:class:`slidercrank_controller.controller.ActAndWaitController`) and answers every sample with
one ``ActuatorCommand`` carrying that sample's stamp and a sequence number, so the plant's
watchdog is fed and lockstep can advance. Turning points go out as events, the status at a low
rate. Samples with non-finite values or duplicate / out-of-order stamps are dropped and counted,
never fed to the core. When samples stop, the controller publishes no command at all: the plant's
watchdog, not the controller, decides what is safe. When they resume after the plant was lost
(stamps from the start again, or a hole longer than ``sample_timeout``), the core restarts from
its initial state, since the mechanism did too.

The hot path works on CDR bytes (:mod:`slidercrank_interface.cdr`): raw subscriptions, a fast decode
of the plant's own JointState layout (the full ``deserialize_message`` for any other valid
JointState: other joint order, extra joints; warned once), pairing by stamp in O(1), the command
published pre-serialized. In its own process (:func:`main`) the node drains every queued message
of a wake-up, steps the core through all of them in order, and answers only the newest pair: a
controller that fell behind answers the present, not a backlog sample by sample; the older pairs
are counted as ``skipped``. In lockstep there is never more than one pair to answer. Driven by an
executor instead (one message per callback), it answers every pair at once.
"""

from __future__ import annotations

import itertools
import math
import sys
import threading
import time

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.subscription import Subscription
from sensor_msgs.msg import JointState

from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.node_config import ControllerNodeParams
from slidercrank_controller.output_msgs import status_msg, turning_point_msg
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.cdr import decode_joint_state, decode_wrench, encode_command
from slidercrank_interface.hot_loop import IdleCollector
from slidercrank_interface.raw_spin import DrainedOnly, raw_publisher
from slidercrank_interface.realtime import enter_realtime, raise_dds_threads
from slidercrank_interface.ros_env import use_recorder_profiles
from slidercrank_interface.ros_main import run_table_node, serve_draining, wait_all_acked
from slidercrank_interface.ros_params import check_unknown, declare_table, updated_table
from slidercrank_interface.sample import Sample
from slidercrank_interface.sample_msgs import (
    NS_PER_S,
    SampleFormatError,
    joint_values,
    ns_from_time,
    time_from_ns,
)
from slidercrank_interface.table import ParameterError
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, TurningPoint

_TABLES = (ControllerParams, ControllerNodeParams)
# At shutdown, wait this long for subscribers to acknowledge the last commands: as long as a
# recorder may be behind.
ACK_TIMEOUT_S = itf.RECORDER_MARGIN_S
# Two plants: at least this many joint_states in one status period to judge, and this many
# publication sequence numbers going backwards among them (one stream never does).
MIX_MIN_MESSAGES = 20
MIX_MIN_REVERSALS = 2
WATCH_LIMIT = 20_000
# While no sample comes (none yet, or the plant was lost), say in the log what the controller
# waits for: first this long after the wait began, then at this period (the status's warning
# says it all along).
WAIT_FIRST_LOG_S = 2.0
WAIT_LOG_EVERY_S = 5.0
# The executor serves only the status timer (10 Hz by default), parameters and /clock's time
# source (drained on the hot path anyway): one spin_once every 50 ms, not two every 5 ms. Each
# costs ~0.25 ms of CPU even with nothing ready (it rebuilds its wait set): 0.5 % of a core
# instead of 10 %. A faster status (status_rate_hz) gets two turns per status period.
SERVE_TICK_S = 0.05
SERVE_CALLS_PER_TICK = 1


class ControllerNode(Node):
    """Act-and-wait controller on the graph (see the module docstring)."""

    def __init__(self, *, batched: bool = False, **kwargs: object) -> None:
        """:param batched: answer only the newest pair of each wake-up (:meth:`after_wake`
            called by the spin loop); otherwise every pair is answered in its callback.
        :param kwargs: passed on to the node (``context``, ``parameter_overrides`` ...)."""
        kwargs.setdefault("namespace", itf.DEFAULT_NAMESPACE)
        super().__init__(itf.CONTROLLER_NODE_NAME, **kwargs)
        check_unknown(self, _TABLES)
        self.law_params = declare_table(self, ControllerParams)
        self.cfg = declare_table(self, ControllerNodeParams)
        self.core = ActAndWaitController(self.law_params)
        # Whether /clock drives the node's clock (what ROSClock.ros_time_is_active says, read
        # once here and on a change of use_sim_time instead of at every answer).
        self._node_clock = self.get_clock()
        self._sim_time = bool(self.get_parameter("use_sim_time").value)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.received = 0
        self.dropped = 0
        self.sent = 0
        self.restarts = 0
        self.skipped = 0  # pairs stepped through the core but not answered (a newer one was)
        self._batched = batched
        self._answer: tuple[int, float] | None = None  # (stamp, force) of the newest pair
        self._unanswered = 0  # pairs since the last answer
        self.dds_priority = 0  # SCHED_FIFO priority of Fast DDS's threads (set by main)
        self.full_decodes = 0  # JointStates not in the emulator's layout (decoded in full)
        self.layout_warnings = 0  # warnings about that (one)
        self._sequence = 0
        self._last_ns: int | None = None
        self._last_wall = time.monotonic()
        self._stale = True
        # Halves waiting for their other half, by stamp (insertion order = arrival order).
        self._unpaired_js: dict[int, tuple[float, ...]] = {}
        self._unpaired_wrench: dict[int, tuple[float, float]] = {}
        # Set by the status timer when more than one node publishes a sensor topic here: the
        # hot path then only checks this flag and commands nothing (two mixed streams).
        self.mixed_sources = False
        self.sensor_publishers = 0
        self._warning = ""
        self._waiting = ""  # what the controller waits for while no sample comes ("": none)
        self._wait_since = time.monotonic()
        self._wait_logged = self._wait_since - WAIT_LOG_EVERY_S + WAIT_FIRST_LOG_S
        self._watcher: Subscription | None = None
        self._sequences: list[int] = []

        self._pub_cmd = self.create_publisher(
            ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
        )
        self._send_command = raw_publisher(self._pub_cmd)
        self._pub_tp = self.create_publisher(TurningPoint, itf.TOPIC_TURNING_POINT, itf.EVENT_QOS)
        self._pub_status = self.create_publisher(
            ControllerStatus, itf.TOPIC_CONTROLLER_STATUS, itf.STATUS_QOS
        )
        # Batched (own process), the sample subscriptions are the drain loop's alone: its
        # executor, serving the status timer and parameters, never waits on or takes them.
        hot = DrainedOnly() if batched else None
        self.create_subscription(
            JointState,
            itf.TOPIC_JOINT_STATES,
            self._on_joint_state,
            itf.CONTROL_READER_QOS,
            raw=True,
            callback_group=hot,
        )
        self.create_subscription(
            WrenchStamped,
            itf.TOPIC_ROD_LOAD,
            self._on_rod_load,
            itf.CONTROL_READER_QOS,
            raw=True,
            callback_group=hot,
        )
        # The status and the staleness check run on the steady clock: they must tick when the
        # samples (and, in lockstep, simulated time) stop.
        self.create_timer(
            1.0 / self.cfg.status_rate_hz,
            self._publish_status,
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )

    # --- parameters ----------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        if "use_sim_time" in changes:  # (rclpy's time source switches the clock to it)
            self._sim_time = bool(changes["use_sim_time"])
        try:
            law_params = updated_table(self.law_params, changes)
            self.core.update_params(law_params)
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.law_params = law_params
        return SetParametersResult(successful=True)

    # --- decoding and pairing (raw CDR) -------------------------------------------------------
    def _on_joint_state(self, data: bytes) -> None:
        fast = decode_joint_state(data)
        if fast is not None:  # crank_joint, piston_joint; position, velocity, effort
            stamp, (theta, x_p, theta_dot, v_p, _crank_effort, force) = fast
            values: tuple[float, ...] = (theta, theta_dot, x_p, v_p, force)
        else:
            try:
                msg = deserialize_message(data, JointState)
                stamp, values = ns_from_time(msg.header.stamp), joint_values(msg)
            except (SampleFormatError, RuntimeError, ValueError) as exc:
                self.dropped += 1
                self.get_logger().warn(f"sample dropped: {exc}", throttle_duration_sec=1.0)
                return
            self.full_decodes += 1
            if self.layout_warnings == 0:
                self.layout_warnings += 1
                self.get_logger().warn(
                    f"JointState layout differs from the emulator's ({list(msg.name)}, frame "
                    f"{msg.header.frame_id!r}): decoding each message in full (slower)"
                )
        wrench = self._unpaired_wrench.pop(stamp, None)
        if wrench is None:
            self._keep(self._unpaired_js, stamp, values)
        else:
            self._on_pair(stamp, values, wrench)

    def _on_rod_load(self, data: bytes) -> None:
        fast = decode_wrench(data)
        if fast is None:
            msg = deserialize_message(data, WrenchStamped)
            stamp, force = ns_from_time(msg.header.stamp), (msg.wrench.force.x, msg.wrench.force.y)
        else:
            stamp, force = fast[0], (fast[1][0], fast[1][1])
        js = self._unpaired_js.pop(stamp, None)
        if js is None:
            self._keep(self._unpaired_wrench, stamp, force)
        else:
            self._on_pair(stamp, js, force)

    def _keep(
        self, store: dict[int, tuple[float, ...]], stamp: int, half: tuple[float, ...]
    ) -> None:
        if stamp in store:  # a second message with this stamp: a duplicate
            self.dropped += 1
            return
        store[stamp] = half
        if len(store) > self.cfg.max_unpaired:  # the other half never came: evict the oldest
            del store[next(iter(store))]
            self.dropped += 1

    def _prune(self, stamp: int) -> None:
        """Drop the halves older than ``stamp``: they can no longer be used in order.

        The stores are in arrival order, which is stamp order, so this looks at the front only
        (O(1) per sample; an out-of-order half behind a newer one goes when it reaches the
        front, or by ``max_unpaired``).
        """
        for store in (self._unpaired_js, self._unpaired_wrench):
            while store:
                oldest = next(iter(store))
                if oldest >= stamp:
                    break
                del store[oldest]
                self.dropped += 1

    # --- one sample ----------------------------------------------------------------------------
    def _on_pair(self, stamp: int, js: tuple[float, ...], wrench: tuple[float, float]) -> None:
        if self.mixed_sources:  # two plants: refuse to command (see _check_sources)
            return
        self.received += 1
        last_ns = self._last_ns
        if last_ns is not None:
            # The plant restarted (stamps from the start again after it was lost) or the stream
            # has a hole longer than sample_timeout: the mechanism did not continue where the
            # core left it, so the core starts afresh. Decided on the stamps, not on wall time,
            # so a stall of this process alone (samples queued, none lost) restarts nothing.
            gap = stamp - last_ns
            if (gap <= 0 and self._stale) or gap > self.cfg.sample_timeout * 1e9:
                self.get_logger().warn("the plant's samples restarted: the controller restarts")
                self.core.reset()
                self.restarts += 1
                self._last_ns = last_ns = None
                self._answer, self._unanswered = None, 0
        self._last_wall = time.monotonic()
        self._stale = False
        theta, theta_dot, x_p, v_p, force = js
        rod_x, rod_y = wrench
        t = stamp / NS_PER_S
        # The sum of finite floats is finite except on overflow (then a false "not finite": the
        # values are beyond any mechanism anyway); NaN or inf anywhere makes it non-finite.
        if not math.isfinite(t + theta + theta_dot + x_p + v_p + rod_x + rod_y) or (
            last_ns is not None and stamp <= last_ns
        ):
            self.dropped += 1
            return
        self._last_ns = stamp
        if self._unpaired_js or self._unpaired_wrench:  # (in step, both are empty here)
            self._prune(stamp)
        force = self.core.step(Sample(t, theta, theta_dot, x_p, v_p, rod_x, rod_y, force))
        self._answer = (stamp, force)
        self._unanswered += 1
        if self.core.last_events:
            sample_stamp = time_from_ns(stamp)
            for event in self.core.last_events:
                self._pub_tp.publish(turning_point_msg(event, sample_stamp))
        if not self._batched:
            self.after_wake()

    def after_wake(self) -> None:
        """Answer the newest pair not answered yet (the older ones of this wake-up are skipped)."""
        if self._answer is None:
            return
        stamp, force = self._answer
        if self.sent == 0:  # the graph is matched now: Fast DDS's threads are all there
            raise_dds_threads(self.dds_priority)
        self.skipped += self._unanswered - 1
        self._answer, self._unanswered = None, 0
        # The node's clock (simulated time in lockstep); rclpy's Clock.now() costs ~25 us, so
        # the system clock it would return anyway is read directly when no /clock drives it.
        now = self._node_clock.now().nanoseconds if self._sim_time else time.time_ns()
        self._send_command(encode_command(now, stamp, self._sequence, force))
        self._sequence += 1
        self.sent += 1

    def _check_sources(self) -> None:
        """Two live plants in this namespace: stop commanding and say why (status timer).

        Two plants (or a plant and a replay) on one domain and namespace interleave their
        samples: pairing drops half of them and the law sees a meaningless mechanism. The graph
        alone cannot tell: a plant that was killed stays on it as a publisher until its DDS lease
        runs out (tens of seconds), while a new one already publishes. So while more than one
        publisher is seen, a raw watcher of ``joint_states`` (never the hot path) collects the
        publication sequence numbers: each publisher numbers its own messages, so two live
        streams show them going back and forth, one stream never does.
        """
        counts = [
            self.count_publishers(topic) for topic in (itf.TOPIC_JOINT_STATES, itf.TOPIC_ROD_LOAD)
        ]
        self.sensor_publishers = max(counts)
        if self.sensor_publishers <= 1:
            if self._watcher is not None:
                self.destroy_subscription(self._watcher)
                self._watcher = None
            if self.mixed_sources:
                self.get_logger().warn("one sensor publisher again: commanding resumes")
            self.mixed_sources, self._warning = False, ""
            return
        if self._watcher is None:
            self._sequences.clear()
            self._watcher = self.create_subscription(
                JointState,
                itf.TOPIC_JOINT_STATES,
                self._watch,
                itf.SENSOR_QOS,
                raw=True,
            )
            return
        seqs, self._sequences = self._sequences, []
        if len(seqs) < MIX_MIN_MESSAGES:
            return  # too few to judge: keep the current verdict
        back = sum(1 for a, b in itertools.pairwise(seqs) if b < a)
        mixed = back >= MIX_MIN_REVERSALS
        if mixed and not self.mixed_sources:
            nodes = self._sensor_nodes()
            self._warning = (
                f"{self.sensor_publishers} publishers of the sensor topics in "
                f"{self.get_namespace()} (joint_states: {', '.join(nodes) or '?'}) and their "
                "samples interleave: a second plant? commanding nothing until one is left"
            )
            self.get_logger().error(self._warning)
        elif not mixed and self.mixed_sources:
            self.get_logger().warn("one sample stream again: commanding resumes")
            self._warning = ""
        self.mixed_sources = mixed

    def _watch(self, data: bytes, info: dict[str, int]) -> None:
        if len(self._sequences) < WATCH_LIMIT:  # bounded if the status timer is late
            self._sequences.append(int(info.get("publication_sequence_number", 0)))

    def _publish_status(self) -> None:
        self._check_sources()
        lost = time.monotonic() - self._last_wall > self.cfg.sample_timeout
        if lost and not self._stale and not self.mixed_sources:
            self._stale = True
            self._wait_since = self._wait_logged = time.monotonic()
            self.get_logger().warn(
                f"no sample for {self.cfg.sample_timeout:g} s: plant lost, commanding nothing"
            )
        self._report_waiting()
        self._pub_status.publish(
            status_msg(
                self.core.status(),
                self.get_clock().now().to_msg(),
                received=self.received,
                dropped=self.dropped,
                sent=self.sent,
                stale=self._stale,
                skipped=self.skipped,
                sensor_publishers=self.sensor_publishers,
                warning=self._warning or self._waiting,
            )
        )

    def _report_waiting(self) -> None:
        """While no sample comes, say what for: in the status's warning at once, in the log
        :data:`WAIT_FIRST_LOG_S` after the wait began and every :data:`WAIT_LOG_EVERY_S`."""
        if not self._stale or self.mixed_sources:
            self._waiting = ""
            return
        self._waiting = waiting_message(
            [self.resolve_topic_name(t) for t in (itf.TOPIC_JOINT_STATES, itf.TOPIC_ROD_LOAD)],
            self._sensor_nodes(),
            time.monotonic() - self._wait_since,
            self.received,
        )
        now = time.monotonic()
        if now - self._wait_logged >= WAIT_LOG_EVERY_S:
            self._wait_logged = now
            self.get_logger().warn(self._waiting)

    def _sensor_nodes(self) -> list[str]:
        """The nodes publishing joint_states, as the graph names them (status timer only)."""
        return [
            # (a node that is gone, or not yet known, shows as rmw's _NODE_NAME_UNKNOWN_)
            "a node not named on the graph"
            if "_UNKNOWN_" in i.node_name
            else f"{i.node_namespace.rstrip('/')}/{i.node_name}"
            for i in self.get_publishers_info_by_topic(
                self.resolve_topic_name(itf.TOPIC_JOINT_STATES)
            )
        ]

    def destroy_node(self) -> None:
        """Let subscribers acknowledge the last commands and events, then go."""
        if self.context.ok():
            wait_all_acked((self._pub_cmd, self._pub_tp), ACK_TIMEOUT_S)
        super().destroy_node()


def waiting_message(
    topics: list[str], publishers: list[str], waited_s: float, received: int
) -> str:
    """What a controller without samples says it waits for (status warning and log).

    :param topics: the sensor topics it subscribes to.
    :param publishers: the nodes that publish the first of them, as the graph shows them.
    :param waited_s: how long it has waited [s]; :param received: samples it had before.
    """
    if not publishers:
        seen = "no publisher of them on the graph yet (is the plant started, on this domain?)"
    else:
        seen = f"published by {', '.join(publishers)}, but no sample arrives"
    since = "a sample" if received == 0 else f"the next sample (after {received})"
    return f"waiting {waited_s:.0f} s for {since} on {' and '.join(topics)}: {seen}"


def _serve(node: ControllerNode, stop: threading.Event) -> int:
    # On simulated time (lockstep) there is no deadline, and at SCHED_FIFO the flat-out loop
    # outran a recorder at normal priority on a loaded machine: normal scheduling there, and
    # neither locked memory nor a pinned CPU.
    realtime = not node.get_parameter("use_sim_time").value
    cfg = node.cfg
    # The affinity is this thread's only (the hot loop); Fast DDS's threads keep any CPU.
    rt = (
        enter_realtime(cfg.thread_priority, cfg.cpu_affinity, cfg.lock_memory)
        if realtime
        else enter_realtime(0)
    )
    for warning in rt.warnings:
        node.get_logger().warn(warning)
    node.dds_priority = rt.priority
    collector = IdleCollector() if cfg.idle_gc else None
    after_wake = node.after_wake
    if collector is not None:
        collector.start()

        def after_wake() -> None:
            # The answer is out; the next sample is ~1 ms away: the slack for a collection.
            node.after_wake()
            collector.collect_due()

    try:
        return serve_draining(
            node,
            stop,
            after_wake=after_wake,
            tick_s=min(SERVE_TICK_S, 0.5 / cfg.status_rate_hz),
            calls_per_tick=SERVE_CALLS_PER_TICK,
        )
    finally:
        if collector is not None:
            collector.stop()


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C / SIGTERM; exit 1 on invalid parameters.

    The process joins with the recorder's Fast DDS profile (UDP on the loopback, no shared
    memory; :func:`slidercrank_interface.ros_env.use_recorder_profiles`), chosen before
    ``rclpy.init``.
    """
    # Over shared memory a controller started after one that was stopped (SIGSTOP) and killed
    # often heard no sample at all, as a stopped reader's orphaned port did to the recorder
    # (issue 17); over UDP every restart heard them (measured: docs/realtime.md).
    use_recorder_profiles()
    return run_table_node(
        ControllerNode,
        "slidercrank-controller",
        "The act-and-wait controller node (docs/controller.md).",
        _TABLES,
        args,
        run=_serve,
        node_kwargs={"batched": True},
    )


if __name__ == "__main__":
    sys.exit(main())
