"""Node tier: the plant node in-process, with its own rclpy context, driven by a test peer."""

from __future__ import annotations

import math
from collections.abc import Callable

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from helpers import wait_until
from slidercrank_interface import interface as itf
from slidercrank_interface.convert import ns_from_time
from slidercrank_interface.hardware import Fault
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant
from slidercrank_plant.plant_node import PlantNode


class Peer(Node):
    """Stands in for a controller: answers every sample with ``force_of(js)`` while enabled."""

    def __init__(self, context: object, force_of: Callable[[JointState], float]) -> None:
        super().__init__("peer", namespace=itf.DEFAULT_NAMESPACE, context=context)
        self.force_of = force_of
        self.answering = True
        self.joint_states: list[JointState] = []
        self.rod_loads: list[WrenchStamped] = []
        self.status: list[PlantStatus] = []
        self.sequence = 0
        self.pub = self.create_publisher(
            ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
        )
        self.create_subscription(JointState, itf.TOPIC_JOINT_STATES, self._on_js, itf.SENSOR_QOS)
        self.create_subscription(
            WrenchStamped, itf.TOPIC_ROD_LOAD, self.rod_loads.append, itf.SENSOR_QOS
        )
        self.create_subscription(
            PlantStatus, itf.TOPIC_PLANT_STATUS, self.status.append, itf.STATUS_QOS
        )

    def _on_js(self, js: JointState) -> None:
        self.joint_states.append(js)
        if self.answering:
            self.command(self.force_of(js), js)

    def command(self, force: float, js: JointState) -> None:
        msg = ActuatorCommand(force=force, sequence=self.sequence)
        msg.sample_stamp = js.header.stamp
        self.sequence += 1
        self.pub.publish(msg)


@pytest.fixture
def graph(rclpy_context):
    """Start a plant (with parameter overrides) and a peer in one executor; yield a handle."""
    made: list[Node] = []
    executor = SingleThreadedExecutor(context=rclpy_context)

    def start(force_of: Callable[[JointState], float] = lambda js: 0.0, **params: object):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        plant = PlantNode(context=rclpy_context, parameter_overrides=overrides)
        peer = Peer(rclpy_context, force_of)
        for n in (plant, peer):
            executor.add_node(n)
            made.append(n)
        return plant, peer

    def spin_until(
        pred: Callable[[], bool], timeout: float = 20.0, what: str = "condition"
    ) -> None:
        wait_until(pred, timeout, lambda: executor.spin_once(timeout_sec=0.01), what)

    yield start, spin_until
    for n in made:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_lockstep_publishes_exactly_one_sample_per_step(graph):
    start, spin_until = graph
    _plant, peer = start(clock_mode="lockstep")
    n = 500  # 0.5 s of simulated time
    spin_until(lambda: len(peer.joint_states) > n, what=f"{n + 1} samples")
    stamps = [ns_from_time(js.header.stamp) for js in peer.joint_states]
    # Samples 0..n are published at 0, 1, ..., n ms of simulated time, exactly 1 ms apart.
    assert stamps[: n + 1] == [k * 1_000_000 for k in range(n + 1)]
    spin_until(lambda: len(peer.rod_loads) > n, what="rod loads")
    assert [ns_from_time(w.header.stamp) for w in peer.rod_loads[: n + 1]] == stamps[: n + 1]
    assert all(js.name == ["crank_joint", "piston_joint"] for js in peer.joint_states)
    assert all(w.header.frame_id == "piston_pin" for w in peer.rod_loads)


def test_lockstep_runs_are_bit_identical(graph):
    start, spin_until = graph
    _plant, peer = start(
        clock_mode="lockstep", force_limit=2.0, force_of=lambda js: 1.5 * math.sin(js.position[0])
    )
    spin_until(lambda: len(peer.joint_states) > 300, what="300 samples")
    first = [
        (tuple(js.position), tuple(js.velocity), tuple(js.effort)) for js in peer.joint_states[:300]
    ]

    from slidercrank_model.oscillation import rest_angle
    from slidercrank_model.params import PlantParams
    from slidercrank_model.plant import PlantCore

    params = PlantParams()
    core = PlantCore(params, rest_angle(params) + 0.05)
    s = core.sample()
    offline = [((s.theta, s.x_p), (s.theta_dot, s.v_p), (0.0, s.force))]
    for _ in range(299):
        s = core.step(1.5 * math.sin(s.theta))
        offline.append(((s.theta, s.x_p), (s.theta_dot, s.v_p), (0.0, s.force)))
    assert first == offline


def test_watchdog_zeroes_the_force_and_latches_a_fault(graph):
    start, spin_until = graph
    plant, peer = start(
        clock_mode="lockstep",
        command_timeout=0.05,
        lockstep_wait_timeout=0.2,
        force_of=lambda js: 1.0,
    )
    spin_until(lambda: len(peer.joint_states) > 100, what="samples")
    assert peer.joint_states[50].effort[1] == 1.0  # the command is applied (zero-order hold)
    peer.answering = False
    spin_until(lambda: plant.guard.fault is Fault.COMMAND_TIMEOUT, what="the timeout fault")
    n = len(peer.joint_states)
    spin_until(lambda: len(peer.joint_states) > n + 20, what="samples after the fault")
    assert all(js.effort[1] == 0.0 for js in peer.joint_states[n:])
    # Commands are ignored while the fault is latched ...
    peer.answering = True
    spin_until(lambda: len(peer.joint_states) > n + 60, what="more samples")
    assert peer.joint_states[-1].effort[1] == 0.0
    spin_until(lambda: any(s.fault == Fault.COMMAND_TIMEOUT for s in peer.status), what="status")
    # ... until the clear-fault service restores actuation.
    client = peer.create_client(ClearFault, itf.SERVICE_CLEAR_FAULT)
    spin_until(client.service_is_ready, what="clear_fault service")
    future = client.call_async(ClearFault.Request())
    spin_until(future.done, what="clear_fault response")
    assert future.result().cleared_fault == Fault.COMMAND_TIMEOUT
    m = len(peer.joint_states)
    spin_until(lambda: len(peer.joint_states) > m + 20, what="samples after clearing")
    assert peer.joint_states[-1].effort[1] == 1.0


def test_nan_commands_are_rejected_and_clamps_counted(graph):
    start, spin_until = graph
    values = iter([float("nan"), float("inf"), 50.0, -50.0] + [0.5] * 10_000)
    plant, peer = start(clock_mode="lockstep", force_limit=3.0, force_of=lambda js: next(values))
    spin_until(lambda: len(peer.joint_states) > 200, what="samples")
    efforts = [js.effort[1] for js in peer.joint_states[:10]]
    # Sample k carries the force applied over step k-1 -> k, i.e. the answer to sample k-1.
    assert efforts[1] == 0.0 and efforts[2] == 0.0  # NaN and inf never integrated
    assert efforts[3] == 3.0 and efforts[4] == -3.0  # clamped at the force limit
    assert efforts[5] == 0.5
    assert plant.guard.counters.rejected == 2
    assert plant.guard.counters.clamped == 2
    assert all(math.isfinite(v) for js in peer.joint_states for v in js.position)


def test_reset_puts_the_mechanism_at_the_requested_state(graph):
    start, spin_until = graph
    _plant, peer = start(clock_mode="lockstep")
    spin_until(lambda: len(peer.joint_states) > 10, what="samples")
    client = peer.create_client(ResetPlant, itf.SERVICE_RESET)
    spin_until(client.service_is_ready, what="reset service")
    future = client.call_async(ResetPlant.Request(theta0=0.3, theta_dot0=25.0))
    spin_until(future.done, what="reset response")
    assert future.result().success
    n = len(peer.joint_states)
    spin_until(lambda: len(peer.joint_states) > n + 5, what="samples after reset")
    after = [js for js in peer.joint_states[n - 1 :] if abs(js.position[0] - 0.3) < 0.05]
    assert after, "no sample near the reset state"
    assert after[0].velocity[0] == pytest.approx(25.0, abs=0.5)
    bad = client.call_async(ResetPlant.Request(theta0=float("nan"), theta_dot0=0.0))
    spin_until(bad.done, what="refused reset")
    assert not bad.result().success and "finite" in bad.result().message


def test_inactive_publishes_states_and_ignores_commands(graph):
    start, spin_until = graph
    plant, peer = start(clock_mode="realtime", autostart=False, force_of=lambda js: 2.0)
    plant.trigger_configure()
    spin_until(lambda: len(peer.joint_states) > 50, what="states while inactive")
    assert all(js.effort[1] == 0.0 for js in peer.joint_states)
    assert plant.guard.counters.ignored > 0
    plant.trigger_activate()
    spin_until(lambda: peer.joint_states[-1].effort[1] == 2.0, what="commands applied once active")
    plant.trigger_deactivate()
    # Samples already in flight may still carry the force; once one shows 0 N, all later do.
    spin_until(lambda: peer.joint_states[-1].effort[1] == 0.0, what="0 N once inactive")
    n = len(peer.joint_states)
    spin_until(lambda: len(peer.joint_states) > n + 50, what="states after deactivation")
    assert all(js.effort[1] == 0.0 for js in peer.joint_states[n:])
    assert plant.guard.counters.ignored > 0
