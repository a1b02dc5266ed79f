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
"""

from __future__ import annotations

import math
import sys
import time

from geometry_msgs.msg import WrenchStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.convert import command_msg, status_msg, turning_point_msg
from slidercrank_controller.node_config import ControllerNodeParams
from slidercrank_controller.params import ControllerParams
from slidercrank_interface import interface as itf
from slidercrank_interface.convert import SampleFormatError, msgs_to_sample, ns_from_time
from slidercrank_interface.ros_main import run_node
from slidercrank_interface.ros_params import check_unknown, declare_table, updated_table
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import ParameterError
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, TurningPoint

_TABLES = (ControllerParams, ControllerNodeParams)
ACK_TIMEOUT_S = 2.0  # at shutdown, wait this long for subscribers to acknowledge the last commands


class ControllerNode(Node):
    """Act-and-wait controller on the graph (see the module docstring)."""

    def __init__(self, **kwargs: object) -> None:
        """:param kwargs: passed on to the node (``context``, ``parameter_overrides`` ...)."""
        kwargs.setdefault("namespace", itf.DEFAULT_NAMESPACE)
        super().__init__(itf.CONTROLLER_NODE_NAME, **kwargs)
        check_unknown(self, _TABLES)
        self.law_params = declare_table(self, ControllerParams)
        self.cfg = declare_table(self, ControllerNodeParams)
        self.core = ActAndWaitController(self.law_params)
        self.add_on_set_parameters_callback(self._on_set_parameters)

        self.received = 0
        self.dropped = 0
        self.sent = 0
        self.restarts = 0
        self._sequence = 0
        self._last_ns: int | None = None
        self._last_wall = time.monotonic()
        self._stale = True
        self._unpaired_js: dict[int, JointState] = {}
        self._unpaired_wrench: dict[int, WrenchStamped] = {}

        self._pub_cmd = self.create_publisher(
            ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
        )
        self._pub_tp = self.create_publisher(TurningPoint, itf.TOPIC_TURNING_POINT, itf.EVENT_QOS)
        self._pub_status = self.create_publisher(
            ControllerStatus, itf.TOPIC_CONTROLLER_STATUS, itf.STATUS_QOS
        )
        self.create_subscription(
            JointState, itf.TOPIC_JOINT_STATES, self._on_joint_state, itf.SENSOR_QOS
        )
        self.create_subscription(
            WrenchStamped, itf.TOPIC_ROD_LOAD, self._on_rod_load, itf.SENSOR_QOS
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
        try:
            law_params = updated_table(self.law_params, changes)
            self.core.update_params(law_params)
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        self.law_params = law_params
        return SetParametersResult(successful=True)

    # --- pairing -------------------------------------------------------------------------------
    def _on_joint_state(self, msg: JointState) -> None:
        stamp = ns_from_time(msg.header.stamp)
        wrench = self._unpaired_wrench.pop(stamp, None)
        if wrench is None:
            self._keep(self._unpaired_js, stamp, msg)
        else:
            self._on_pair(stamp, msg, wrench)

    def _on_rod_load(self, msg: WrenchStamped) -> None:
        stamp = ns_from_time(msg.header.stamp)
        js = self._unpaired_js.pop(stamp, None)
        if js is None:
            self._keep(self._unpaired_wrench, stamp, msg)
        else:
            self._on_pair(stamp, js, msg)

    def _keep(self, store: dict[int, object], stamp: int, msg: object) -> None:
        if stamp in store:  # a second message with this stamp: a duplicate
            self.dropped += 1
            return
        store[stamp] = msg
        while len(store) > self.cfg.max_unpaired:  # the other half never came
            del store[min(store)]
            self.dropped += 1

    # --- one sample ----------------------------------------------------------------------------
    def _on_pair(self, stamp: int, js: JointState, wrench: WrenchStamped) -> None:
        self.received += 1
        if self._last_ns is not None:
            # The plant restarted (stamps from the start again after it was lost) or the stream
            # has a hole longer than sample_timeout: the mechanism did not continue where the
            # core left it, so the core starts afresh. Decided on the stamps, not on wall time,
            # so a stall of this process alone (samples queued, none lost) restarts nothing.
            gap = stamp - self._last_ns
            if (gap <= 0 and self._stale) or gap > self.cfg.sample_timeout * 1e9:
                self.get_logger().warn("the plant's samples restarted: the controller restarts")
                self.core.reset()
                self.restarts += 1
                self._last_ns = None
        self._last_wall = time.monotonic()
        self._stale = False
        try:
            sample = msgs_to_sample(js, wrench)
        except SampleFormatError as exc:
            self.dropped += 1
            self.get_logger().warn(f"sample dropped: {exc}", throttle_duration_sec=1.0)
            return
        if not _finite(sample) or (self._last_ns is not None and stamp <= self._last_ns):
            self.dropped += 1
            return
        self._last_ns = stamp
        # Pairs older than this one can no longer be used in order.
        for store in (self._unpaired_js, self._unpaired_wrench):
            for old in [s for s in store if s < stamp]:
                del store[old]
                self.dropped += 1
        force = self.core.step(sample)
        now = self.get_clock().now().to_msg()
        self._pub_cmd.publish(command_msg(force, js.header.stamp, self._sequence, now))
        self._sequence += 1
        self.sent += 1
        for event in self.core.last_events:
            self._pub_tp.publish(turning_point_msg(event, js.header.stamp))

    def _publish_status(self) -> None:
        if time.monotonic() - self._last_wall > self.cfg.sample_timeout and not self._stale:
            self._stale = True
            self.get_logger().warn(
                f"no sample for {self.cfg.sample_timeout:g} s: plant lost, commanding nothing"
            )
        self._pub_status.publish(
            status_msg(
                self.core.status(),
                self.get_clock().now().to_msg(),
                received=self.received,
                dropped=self.dropped,
                sent=self.sent,
                stale=self._stale,
            )
        )

    def destroy_node(self) -> None:
        """Let subscribers acknowledge the last commands and events, then go."""
        if self.context.ok():
            for pub in (self._pub_cmd, self._pub_tp):
                pub.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
        super().destroy_node()


def _finite(sample: Sample) -> bool:
    return all(
        math.isfinite(v)
        for v in (
            sample.t,
            sample.theta,
            sample.theta_dot,
            sample.x_p,
            sample.v_p,
            sample.rod_load_x,
            sample.rod_load_y,
        )
    )


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C / SIGTERM; exit 1 on invalid parameters."""
    return run_node(ControllerNode, "slidercrank-controller", args)


if __name__ == "__main__":
    sys.exit(main())
