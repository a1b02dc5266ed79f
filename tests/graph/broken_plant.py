"""A deliberately broken plant for the conformance tests: the emulator with chosen defects.

It is the real plant node with exactly the chosen departures from docs/contract.md (``--defects
a,b``; the default is the first three), so that the suite must fail on the clauses that cover
them:

1. **wrong units**: the piston position and velocity of ``joint_states`` in millimetres
   (mm, mm/s) instead of metres;
2. **no watchdog**: the force is held for ever without fresh commands (no command timeout, no
   fault), although the ``command_timeout`` parameter still says 0.1 s; in lockstep it waits
   for ever for an answer (the ``lockstep_wait_timeout`` latches nothing either);
3. **wrong QoS** (``best-effort``): ``joint_states`` and ``rod_load`` offered best effort;
4. ``force-sign``: the force is applied with its sign flipped between the command and the drive
   (the effort still reports the commanded force, as a driver that believes it applied it);
5. ``rod-zero``: the rod load is always 0 N (a dead or unconnected load cell);
6. ``self-clearing``: a latched COMMAND_TIMEOUT clears itself on the next valid command;
7. ``encoder-backwards``: the crank angle counts backwards (clockwise), its velocity does not;
8. ``missing-counter``: rejected commands are not counted (``commands_rejected`` stays);
9. ``diag-key``: the diagnostics key ``applied_force [N]`` is published as ``applied_force``;
10. ``early-watchdog``: the watchdog trips after :data:`EARLY_FACTOR` × ``command_timeout``
    while the parameter still says ``command_timeout`` (a timeout shortened in the drive, or
    given in other units than the parameter).

Run as a process: ``python broken_plant.py [--defects a,b] --ros-args ...`` (the plant's
parameters; the defects ``units`` and ``no-watchdog`` are 1 and 2).
The sensor and actuator defects wrap the emulated device (where a rig driver's own mistakes
would sit), the guard's and the publishers' reach into the kit's internals: acceptable for a
test double that exists to be wrong in controlled places.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from typing import Any

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from slidercrank_driver.node import DriverNode
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import ActuatorGuard, CommandOutcome, Fault
from slidercrank_interface.ros_env import apply_isolation_defaults
from slidercrank_interface.sample import Sample
from slidercrank_plant.emulated import TABLES, EmulatedDevice

BEST_EFFORT_SENSORS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=itf.SENSOR_QOS.depth,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)


DEFAULT_DEFECTS = ("units", "no-watchdog", "best-effort")
DEFECTS = (
    *DEFAULT_DEFECTS,
    "force-sign",
    "rod-zero",
    "self-clearing",
    "encoder-backwards",
    "missing-counter",
    "diag-key",
    "early-watchdog",
)
EARLY_FACTOR = 0.8
"""The early-watchdog defect's timeout, as a fraction of the ``command_timeout`` it reports."""


class BrokenGuard(ActuatorGuard):
    """The real guard with the guard's defects among ``defects``."""

    defects: frozenset[str] = frozenset()

    def force_at(self, now: float) -> float:
        if "no-watchdog" not in self.defects:
            return super().force_at(now)
        if not self.active or self.fault is not Fault.NONE:
            return 0.0
        return self._held

    def latch(self, fault: Fault, message: str) -> None:
        # Without a watchdog the lockstep wait's timeout latches nothing either.
        if "no-watchdog" not in self.defects or fault is not Fault.COMMAND_TIMEOUT:
            super().latch(fault, message)

    def command(self, force: float, now: float, answered_age: float = 0.0) -> CommandOutcome:
        if (
            "self-clearing" in self.defects
            and self.fault is Fault.COMMAND_TIMEOUT
            and math.isfinite(force)
            and 0.0 <= answered_age <= self.limits.command_timeout
        ):
            self.fault, self.fault_message = Fault.NONE, ""
        rejected = self.counters.rejected
        outcome = super().command(force, now, answered_age)
        if "missing-counter" in self.defects:
            self.counters.rejected = rejected
        return outcome


def _renaming(publish: Any) -> Any:
    """A /diagnostics ``publish`` that renames ``applied_force [N]`` (the diag-key defect)."""

    def renamed(msg: Any) -> None:
        for st in msg.status:
            for kv in st.values:
                if kv.key == "applied_force [N]":
                    kv.key = "applied_force"
        publish(msg)

    return renamed


class BrokenDevice(EmulatedDevice):
    """The emulated device with the sensor and actuator defects among ``defects``."""

    defects: frozenset[str] = frozenset()

    def write(self, force: float) -> None:
        super().write(-force if "force-sign" in self.defects else force)

    def read(self, period_ns: int) -> Sample:
        sample = super().read(period_ns)
        d = self.defects
        if "units" in d:
            sample = dataclasses.replace(sample, x_p=sample.x_p * 1e3, v_p=sample.v_p * 1e3)
        if "force-sign" in d:  # reports the force it believes it applied
            sample = dataclasses.replace(sample, force=-sample.force)
        if "rod-zero" in d:
            sample = dataclasses.replace(sample, rod_load_x=0.0, rod_load_y=0.0)
        if "encoder-backwards" in d:
            sample = dataclasses.replace(sample, theta=-sample.theta)
        return sample


class BrokenPlantNode(DriverNode):
    """The plant node with the defects of the module docstring chosen by ``defects``."""

    def __init__(self, defects: frozenset[str] = frozenset(DEFAULT_DEFECTS), **kwargs: Any) -> None:
        self.defects = defects
        device = type("Device", (BrokenDevice,), {"defects": defects})
        super().__init__(device, TABLES, **kwargs)
        limits = self.guard.limits
        if "early-watchdog" in defects:
            limits = dataclasses.replace(
                limits, command_timeout=EARLY_FACTOR * limits.command_timeout
            )
        guard = type("Guard", (BrokenGuard,), {"defects": defects})(limits)
        self.guard = self.path.guard = self.supervisor.guard = guard

    def create_publisher(self, msg_type: Any, topic: str, qos_profile: Any, **kw: Any) -> Any:
        if "best-effort" in self.defects and topic in (itf.TOPIC_JOINT_STATES, itf.TOPIC_ROD_LOAD):
            qos_profile = BEST_EFFORT_SENSORS
        pub = super().create_publisher(msg_type, topic, qos_profile, **kw)
        if "diag-key" in self.defects and topic == itf.TOPIC_DIAGNOSTICS:
            pub.publish = _renaming(pub.publish)
        return pub


def _defects(argv: list[str]) -> tuple[frozenset[str], list[str]]:
    """The ``--defects a,b`` option (before ``--ros-args``) and the remaining arguments."""
    if len(argv) >= 2 and argv[0] == "--defects":
        chosen = frozenset(d for d in argv[1].split(",") if d)
        unknown = sorted(chosen - set(DEFECTS))
        if unknown:
            raise SystemExit(f"broken_plant.py: unknown defects {unknown}; known {DEFECTS}")
        return chosen, argv[2:]
    return frozenset(DEFAULT_DEFECTS), argv


def main() -> int:
    defects, rest = _defects(sys.argv[1:])
    apply_isolation_defaults()
    rclpy.init(args=[sys.argv[0], *rest])
    node = None
    try:
        node = BrokenPlantNode(defects)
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
