"""Node tier: the driver kit with a tiny fake device, in-process with its own rclpy context.

Bad devices (raising, non-finite, blocking), a second commander, whom a waiting driver waits
for, and what the kit refuses at start-up.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import ClassVar

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from helpers import GIVE_UP_S, wait_until
from slidercrank_driver.contract_params import DriverParams
from slidercrank_driver.device import Device, DeviceError
from slidercrank_driver.node import DriverNode
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import Fault
from slidercrank_interface.table import ParameterError
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ClearFault

NEVER_S = 120.0  # lockstep_wait_timeout: every sample is answered, the wait never runs out


class FakeDevice(Device):
    """A crank turning at 1 rad/s whatever the force; ``bad_at`` step k does ``bad``."""

    supports_lockstep: ClassVar[bool] = True
    hardware_id: ClassVar[str] = "fake-rig-0001"

    def __init__(self, kit: DriverParams) -> None:
        self.kit = kit
        self.k = 0
        self.force = 0.0
        self.bad_at = -1
        self.bad: Callable[[], object] = lambda: None
        self.pause_s = 0.0

    def open(self) -> None:
        self.k = 0

    def close(self) -> None:
        pass

    def write(self, force: float) -> None:
        self.force = force

    def read(self, period_ns: int) -> tuple[float, ...]:
        if period_ns:
            self.k += 1
        if self.pause_s:
            time.sleep(self.pause_s)
        if self.k == self.bad_at:
            return self.bad()  # type: ignore[return-value]
        theta = self.k * self.kit.dt
        return (theta, 1.0, 0.0, 0.0, 0.0, 0.0, self.force)


class Peer(Node):
    """Reads the driver's topics and, while ``answering``, answers every sample with 1 N."""

    def __init__(self, context: object, name: str = "peer", commands: bool = True) -> None:
        super().__init__(name, namespace=itf.DEFAULT_NAMESPACE, context=context)
        self.answering = commands
        self.joint_states: list[JointState] = []
        self.status: list[PlantStatus] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.sequence = 0
        if commands:
            self.pub = self.create_publisher(
                ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
            )
        self.create_subscription(JointState, itf.TOPIC_JOINT_STATES, self._on_js, itf.SENSOR_QOS)
        self.create_subscription(WrenchStamped, itf.TOPIC_ROD_LOAD, lambda m: None, itf.SENSOR_QOS)
        self.create_subscription(
            PlantStatus, itf.TOPIC_PLANT_STATUS, self.status.append, itf.STATUS_QOS
        )
        self.create_subscription(
            DiagnosticArray,
            itf.TOPIC_DIAGNOSTICS,
            lambda m: self.diagnostics.extend(m.status),
            itf.DIAGNOSTICS_QOS,
        )

    def _on_js(self, js: JointState) -> None:
        self.joint_states.append(js)
        if self.answering:
            msg = ActuatorCommand(force=1.0, sequence=self.sequence)
            msg.sample_stamp = js.header.stamp
            self.sequence += 1
            self.pub.publish(msg)


@pytest.fixture
def kit(rclpy_context):
    """Start a driver with a FakeDevice (parameter overrides) and peers in one executor."""
    made: list[Node] = []
    executor = SingleThreadedExecutor(context=rclpy_context)

    def start(
        peers: int = 1,
        device_class: Callable[..., Device] = FakeDevice,
        tables: tuple[type, ...] = (DriverParams,),
        **params: object,
    ):
        params.setdefault("clock_mode", "lockstep")
        params.setdefault("lockstep_wait_timeout", NEVER_S)
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        node = DriverNode(
            device_class, tables, context=rclpy_context, parameter_overrides=overrides
        )
        made.append(node)
        executor.add_node(node)
        out = []
        for i in range(peers):
            peer = Peer(rclpy_context, f"peer{i}")
            executor.add_node(peer)
            made.append(peer)
            out.append(peer)
        return node, out

    def spin_until(pred: Callable[[], bool], what: str, timeout: float = GIVE_UP_S) -> None:
        wait_until(pred, timeout, lambda: executor.spin_once(timeout_sec=0.01), what)

    def add_peer(name: str, commands: bool = True) -> Peer:
        peer = Peer(rclpy_context, name, commands)
        executor.add_node(peer)
        made.append(peer)
        return peer

    yield start, spin_until, add_peer
    for n in made:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def faulted(peer: Peer, fault: Fault) -> PlantStatus | None:
    return next((s for s in peer.status if s.fault == fault), None)


@pytest.mark.parametrize(
    ("bad", "words"),
    [
        (lambda: (_ for _ in ()).throw(DeviceError("drive: no reply within 2 ms")), "no reply"),
        (lambda: 1 / 0, "device read raised ZeroDivisionError: division by zero"),
        (lambda: (math.nan, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0), "theta = nan, not finite"),
        (lambda: (0.0, 1.0), "read() returned 2 values, expected 7"),
    ],
)
def test_a_bad_device_latches_a_fault_with_its_cause_and_the_loop_goes_on(kit, bad, words):
    start, spin_until, _ = kit
    node, (peer,) = start()
    node.device.bad_at, node.device.bad = 50, bad  # type: ignore[attr-defined]
    spin_until(lambda: faulted(peer, Fault.DEVICE) is not None, "the device fault in the status")
    status = faulted(peer, Fault.DEVICE)
    assert status is not None and words in status.fault_message, status.fault_message
    assert "step 50" in status.fault_message
    n = len(peer.joint_states)
    spin_until(lambda: len(peer.joint_states) > n + 50, "samples after the fault")
    # From the fault on, 0 N is written and published; the loop did not die.
    assert node.device.force == 0.0  # type: ignore[attr-defined]
    assert all(js.effort[1] == 0.0 for js in peer.joint_states[51:])
    assert all(js.effort[1] == 1.0 for js in peer.joint_states[2:50])
    assert not node.crashed
    spin_until(
        lambda: any(
            d.level == DiagnosticStatus.ERROR and words in d.message for d in peer.diagnostics
        ),
        "the fault on /diagnostics",
    )


def test_a_device_that_blocks_longer_than_a_period_is_counted_as_a_stall(kit):
    start, spin_until, _ = kit
    node, (peer,) = start(rate_hz=500.0)
    node.device.pause_s = 0.004  # type: ignore[attr-defined]  # 2 periods of 2 ms
    spin_until(lambda: any(s.device_stalls >= 10 for s in peer.status), "stalls in the status")
    assert node.supervisor.device_stalls >= 10
    spin_until(
        lambda: any(
            kv.key == "device_stalls" and int(kv.value) >= 10
            for d in peer.diagnostics
            for kv in d.values
        ),
        "device_stalls on /diagnostics",
    )
    assert faulted(peer, Fault.DEVICE) is None  # slow is not broken


def test_a_loop_behind_its_deadlines_still_takes_the_commands(kit):
    # Every pass takes 1.5 periods: the realtime loop never finds a deadline ahead (nor a
    # stall to excuse). It must still take the answers that arrive, or it holds a stale force
    # and its watchdog trips after command_timeout (the rig example's closed-loop gap).
    start, spin_until, _ = kit
    node, (peer,) = start(clock_mode="realtime", command_timeout=0.1)
    node.device.pause_s = 0.0015  # type: ignore[attr-defined]
    spin_until(
        lambda: bool(peer.status) and peer.status[-1].deadline_misses >= 600,
        "600 deadline misses in the status",
    )
    last = peer.status[-1]
    assert faulted(peer, Fault.COMMAND_TIMEOUT) is None, faulted(peer, Fault.COMMAND_TIMEOUT)
    assert last.fault == Fault.NONE, last.fault_message
    assert last.commands_received >= last.samples_published // 2, (
        last.commands_received,
        last.samples_published,
    )


def test_a_second_commander_latches_a_fault_naming_both(kit):
    start, spin_until, add_peer = kit
    node, (first,) = start()
    spin_until(lambda: len(first.joint_states) > 200, "the loop closed with one commander")
    assert faulted(first, Fault.SECOND_COMMANDER) is None
    assert first.status and first.status[-1].command_publishers == 1
    second = add_peer("controller2")
    second.sequence = 100_000  # another sender's count: the two interleave
    spin_until(lambda: faulted(first, Fault.SECOND_COMMANDER) is not None, "the second commander")
    status = faulted(first, Fault.SECOND_COMMANDER)
    assert status is not None and status.command_publishers == 2
    assert "/slidercrank/peer0" in status.fault_message
    assert "/slidercrank/controller2" in status.fault_message
    assert "clear_fault" in status.fault_message
    assert node.guard.fault is Fault.SECOND_COMMANDER


def test_a_driver_waiting_for_its_readers_says_whom_it_waits_for(kit):
    start, spin_until, add_peer = kit
    node, _ = start(peers=0, wait_for_subscribers=2)
    watcher = add_peer("watcher", commands=False)  # 1 of 2 readers, no commander
    spin_until(lambda: node.pubs is not None and node.commanders() == 0, "configured")
    spin_until(
        lambda: any(d.message.startswith("waiting before sample 0") for d in watcher.diagnostics),
        "the waiting diagnostics",
        timeout=20.0,
    )
    msg = next(d.message for d in watcher.diagnostics if d.message.startswith("waiting"))
    assert "/slidercrank/joint_states: 1 of 2 readers (/slidercrank/watcher)" in msg, msg
    assert "a commander on /slidercrank/actuator_command" in msg
    assert watcher.joint_states == [] and node.loop.counters.samples_published == 0


def test_lockstep_on_a_device_that_cannot_be_paced_is_refused(rclpy_context):
    class RealRig(FakeDevice):
        supports_lockstep: ClassVar[bool] = False

    with pytest.raises(ParameterError, match="RealRig cannot be paced"):
        DriverNode(
            RealRig,
            (DriverParams,),
            context=rclpy_context,
            parameter_overrides=[Parameter("clock_mode", value="lockstep")],
        )


def test_a_device_that_cannot_open_fails_configure_and_the_process_ends(kit):
    class Unplugged(FakeDevice):
        def open(self) -> None:
            raise DeviceError("no drive on /dev/ttyUSB0")

    start, spin_until, _ = kit
    node, _ = start(peers=0, device_class=Unplugged)
    spin_until(lambda: node.crashed, "the failed autostart")
    assert node.pubs is None and node.loop.counters.samples_published == 0


def test_the_guide_s_minimal_driver_runs_on_the_kit(kit, tmp_path):
    """docs/rig-driver.md §2, executed as it is: samples at its encoder's angle, commands
    applied; the line count the guide states is the block's."""
    import re
    import runpy
    from pathlib import Path

    guide = (Path(__file__).resolve().parents[2] / "docs" / "rig-driver.md").read_text()
    code = re.search(r"```python\n(.*?)```", guide, re.S)
    assert code is not None
    lines = len(code.group(1).strip().splitlines())
    assert f"That is {lines} lines" in guide
    module = tmp_path / "driver.py"
    module.write_text(code.group(1))
    ns = runpy.run_path(str(module))
    start, spin_until, _ = kit
    # Realtime (the guide's device cannot be paced); the watchdog out of a busy machine's way.
    node, (peer,) = start(
        device_class=ns["RigDevice"],
        tables=(DriverParams, ns["RigParams"]),
        clock_mode="realtime",
        command_timeout=60.0,
        counts_per_rev=2048,
    )
    spin_until(lambda: len(peer.joint_states) > 100, "samples of the guide's driver")
    assert all(js.position[0] == math.pi for js in peer.joint_states)  # 1024 of 2048 counts
    spin_until(lambda: peer.joint_states[-1].effort[1] == 1.0, "the peer's 1 N applied")
    assert node.guard.fault is Fault.NONE


class DriveFaultDevice(FakeDevice):
    """A drive that faults at step 50 and whose fault reset works only once ``fixed``."""

    fixed = False

    def fault(self) -> str | None:
        return "drive fault 0x2310 over-current" if self.k >= 50 and not self.fixed else None

    def clear_fault(self) -> str | None:
        return None if self.fixed else "over-current persists (fault reset refused)"


def test_clear_fault_clears_the_device_s_own_fault_first_and_keeps_it_when_refused(kit):
    start, spin_until, _ = kit
    node, (peer,) = start(device_class=DriveFaultDevice)
    spin_until(lambda: faulted(peer, Fault.DEVICE) is not None, "the drive fault latched")
    # Refused by the drive: the kit keeps its fault latched and says why.
    res = node._on_clear_fault(ClearFault.Request(), ClearFault.Response())
    assert not res.success and "over-current persists" in res.message, res.message
    assert node.guard.fault is Fault.DEVICE
    # The drive resets: the kit clears, and the fault is not latched again at the next sample.
    node.device.fixed = True  # type: ignore[attr-defined]
    res = node._on_clear_fault(ClearFault.Request(), ClearFault.Response())
    assert res.success and res.cleared_fault == int(Fault.DEVICE), res.message
    n = len(peer.status)
    spin_until(lambda: len(peer.status) > n + 3, "statuses after the clear")
    assert all(s.fault == Fault.NONE for s in peer.status[n + 1 :])
