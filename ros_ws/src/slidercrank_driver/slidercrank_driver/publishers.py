"""The driver's publishers, with the contract's names and QoS (docs/contract.md §2, §3).

The sample topics carry pre-serialized CDR from the loop thread; the status topics messages
built at the status rate (:mod:`slidercrank_driver.status`).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_interface import contract_qos as itf
from slidercrank_interface.raw_spin import raw_publisher
from slidercrank_msgs.msg import PlantStatus


class Publishers:
    """``joint_states``, ``rod_load`` (SENSOR_QOS), ``plant_status`` (STATUS_QOS),
    ``/diagnostics`` (DIAGNOSTICS_QOS) and, in lockstep, ``/clock`` (CLOCK_QOS) of ``node``."""

    def __init__(self, node: Node, lockstep: bool) -> None:
        self.js: Any = node.create_publisher(JointState, itf.TOPIC_JOINT_STATES, itf.SENSOR_QOS)
        self.rod: Any = node.create_publisher(WrenchStamped, itf.TOPIC_ROD_LOAD, itf.SENSOR_QOS)
        self.status: Any = node.create_publisher(
            PlantStatus, itf.TOPIC_PLANT_STATUS, itf.STATUS_QOS
        )
        self.diag: Any = node.create_publisher(
            DiagnosticArray, itf.TOPIC_DIAGNOSTICS, itf.DIAGNOSTICS_QOS
        )
        self.clock: Any = (
            node.create_publisher(Clock, itf.TOPIC_CLOCK, itf.CLOCK_QOS) if lockstep else None
        )
        # The loop thread's sends of pre-serialized samples, on the handles.
        self.send_js = raw_publisher(self.js)
        self.send_rod = raw_publisher(self.rod)
        self.send_clock = None if self.clock is None else raw_publisher(self.clock)

    def samples(self) -> Iterator[Any]:
        """The publishers whose every message a recorder must get (joint states, rod load,
        /clock): the ones :meth:`DriverNode.destroy_node` waits to be acknowledged."""
        yield from (p for p in (self.js, self.rod, self.clock) if p is not None)

    def destroy(self, node: Node) -> None:
        """Remove them from ``node`` (cleanup)."""
        for pub in (self.js, self.rod, self.status, self.diag, self.clock):
            if pub is not None:
                node.destroy_publisher(pub)
