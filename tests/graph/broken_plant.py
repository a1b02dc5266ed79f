"""A deliberately broken plant for the conformance tests: the emulator with three defects.

It is the real plant node with exactly these departures from docs/contract.md, so that the
suite must fail on exactly the clauses that cover them and pass every other:

1. **wrong units**: the piston position and velocity of ``joint_states`` in millimetres
   (mm, mm/s) instead of metres;
2. **no watchdog**: the force is held for ever without fresh commands (no command timeout, no
   fault), although the ``command_timeout`` parameter still says 0.1 s; in lockstep it waits
   for ever for an answer (the ``lockstep_wait_timeout`` latches nothing either);
3. **wrong QoS**: ``joint_states`` and ``rod_load`` offered best effort instead of reliable.

Run as a process: ``python broken_plant.py --ros-args ...`` (same parameters as the plant).
The overrides reach into the kit's internals (the guard's held force) and wrap the emulated
device: acceptable for a test double that exists to be wrong in controlled places.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from slidercrank_driver.node import DriverNode
from slidercrank_interface import interface as itf
from slidercrank_interface.hardware import ActuatorGuard, Fault
from slidercrank_interface.ros_env import apply_isolation_defaults
from slidercrank_interface.sample import Sample
from slidercrank_plant.emulated import TABLES, EmulatedDevice

BEST_EFFORT_SENSORS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=itf.SENSOR_QOS.depth,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


class NoWatchdogGuard(ActuatorGuard):
    """Clamp, rejection and lifecycle as the real guard, but no command timeout."""

    def force_at(self, now: float) -> float:
        if not self.active or self.fault is not Fault.NONE:
            return 0.0
        return self._held

    def latch(self, fault: Fault, message: str) -> None:
        if fault is not Fault.COMMAND_TIMEOUT:  # the lockstep wait's timeout latches nothing
            super().latch(fault, message)


class MillimetreDevice(EmulatedDevice):
    """The emulated device reporting the piston in mm and mm/s."""

    def read(self, period_ns: int) -> Sample:
        sample = super().read(period_ns)
        return dataclasses.replace(sample, x_p=sample.x_p * 1e3, v_p=sample.v_p * 1e3)


class BrokenPlantNode(DriverNode):
    """The plant node with the three defects of the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(MillimetreDevice, TABLES, **kwargs)
        guard = NoWatchdogGuard(self.guard.limits)
        self.guard = self.path.guard = self.supervisor.guard = guard

    def create_publisher(self, msg_type: Any, topic: str, qos_profile: Any, **kw: Any) -> Any:
        if topic in (itf.TOPIC_JOINT_STATES, itf.TOPIC_ROD_LOAD):
            qos_profile = BEST_EFFORT_SENSORS
        return super().create_publisher(msg_type, topic, qos_profile, **kw)


def main() -> int:
    apply_isolation_defaults()
    rclpy.init()
    node = None
    try:
        node = BrokenPlantNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
