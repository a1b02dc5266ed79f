"""The runner's own rclpy node: it follows the plant's and the controller's statuses for the
live progress line and for stopping, and counts a topic's publishers and subscribers."""

from __future__ import annotations

import contextlib
import threading

from slidercrank_bringup.graph import NodeSpec


class RunMonitor:
    """An rclpy node in the runner's process that follows the statuses for progress and stop.

    It subscribes by absolute name to where the graph file puts each node's topics (namespace
    and remaps of the plant and of the controller), so a renamed or moved plant is followed.
    """

    def __init__(self, plant: NodeSpec, controller: NodeSpec | None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from slidercrank_interface import contract_qos as itf
        from slidercrank_interface.ros_env import apply_isolation_defaults
        from slidercrank_msgs.msg import ControllerStatus, PlantStatus

        self._rclpy = rclpy
        from rclpy.signals import SignalHandlerOptions

        apply_isolation_defaults()  # the runner's main set them already; a library user too
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("run_monitor", namespace=plant.namespace or "/")
        self.plant: PlantStatus | None = None
        self.controller: ControllerStatus | None = None
        commander = controller or plant  # a graph without a controller: its command topic
        self.joint_states = plant.resolve(itf.TOPIC_JOINT_STATES)
        self.command = commander.resolve(itf.TOPIC_ACTUATOR_COMMAND)
        self.plant_status_topic = plant.resolve(itf.TOPIC_PLANT_STATUS)
        self.node.create_subscription(
            PlantStatus, self.plant_status_topic, self._on_plant, itf.STATUS_QOS
        )
        if controller is not None:
            self.node.create_subscription(
                ControllerStatus,
                controller.resolve(itf.TOPIC_CONTROLLER_STATUS),
                self._on_ctrl,
                itf.STATUS_QOS,
            )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        # Shutting the executor down while it spins ends the monitor; nothing to report.
        with contextlib.suppress(Exception):
            self.executor.spin()

    def _on_plant(self, msg: object) -> None:
        self.plant = msg

    def _on_ctrl(self, msg: object) -> None:
        self.controller = msg

    def subscribers(self, topic: str) -> int:
        """Subscribers of a topic (absolute name)."""
        return self.node.count_subscribers(topic)

    def publishers(self, topic: str) -> int:
        """Publishers of a topic (absolute name)."""
        return self.node.count_publishers(topic)

    def second_plant(self) -> str | None:
        """What the controller says about a second plant in the namespace, if anything."""
        c = self.controller
        if c is not None and c.sensor_publishers > 1:
            return f"the controller reports: {c.warning}"
        return None

    def mechanism_time(self) -> float:
        """Seconds of mechanism time published by the plant so far."""
        p = self.plant
        return 0.0 if p is None or p.nominal_rate <= 0 else p.samples_published / p.nominal_rate

    def progress(self) -> str:
        """One line of live progress."""
        p, c = self.plant, self.controller
        parts = [f"[{self.mechanism_time():7.2f} s]"]
        if c is not None:
            parts.append("rotating   " if c.rotating else "oscillating")
            parts.append(f"f={c.frequency:5.2f} Hz")
            parts.append(f"pulses {c.pulse_height_positive:+.3f}/{c.pulse_height_negative:+.3f} N")
            parts.append(f"rod load BDC {c.rod_load_bdc:5.2f} N TDC {c.rod_load_tdc:5.2f} N")
        if p is not None:
            parts.append(f"plant {p.achieved_rate:6.0f} Hz")
            if p.fault:
                parts.append(f"FAULT {p.fault_message}")
        if c is not None and c.warning:
            parts.append(f"WARNING {c.warning}")
        return "  ".join(parts)

    def close(self) -> None:
        self.executor.shutdown()
        # The spin thread must be gone before the process can end (an rclpy wait set still
        # held by a daemon thread at exit aborts the interpreter).
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown()
