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

from helpers import GIVE_UP_S, wait_until
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import Fault
from slidercrank_interface.sample_msgs import ns_from_time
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
        pred: Callable[[], bool], timeout: float = GIVE_UP_S, what: str = "condition"
    ) -> None:
        wait_until(pred, timeout, lambda: executor.spin_once(timeout_sec=0.01), what)

    yield start, spin_until
    for n in made:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


# Lockstep tests that are not about the lockstep wait itself give it a wall-clock timeout far
# beyond any stall of a loaded machine: every sample is answered, so it never runs out, and what
# they prove is decided on the plant's own (simulated) clock.
NEVER_S = 120.0  # lockstep_wait_timeout [s]


def efforts_at(peer: Peer, i: int) -> float:
    return peer.joint_states[i].effort[1]


def start_lockstep(graph, **params: object):
    """A lockstep plant whose wall-clock wait never runs out (see NEVER_S) and its peer."""
    start, _ = graph
    params.setdefault("lockstep_wait_timeout", NEVER_S)
    return start(clock_mode="lockstep", **params)


def test_lockstep_publishes_exactly_one_sample_per_step(graph):
    _, spin_until = graph
    _plant, peer = start_lockstep(graph)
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
    _, spin_until = graph
    _plant, peer = start_lockstep(
        graph, force_limit=2.0, force_of=lambda js: 1.5 * math.sin(js.position[0])
    )
    spin_until(lambda: len(peer.joint_states) > 300, what="300 samples")
    first = [
        (tuple(js.position), tuple(js.velocity), tuple(js.effort)) for js in peer.joint_states[:300]
    ]

    from slidercrank_model.oscillation import rest_angle
    from slidercrank_model.physical_params import PlantParams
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
    # Plant time (lockstep): valid answers up to sample 99, then only NaN (rejected: they do not
    # feed the watchdog), valid ones again from sample 300 (ignored while the fault is latched).
    def force_of(js: JointState) -> float:
        k = ns_from_time(js.header.stamp) // 1_000_000
        return 1.0 if k < 100 or k >= 300 else math.nan

    plant, peer = start_lockstep(graph, command_timeout=0.05, force_of=force_of)
    _, spin_until = graph
    spin_until(lambda: len(peer.joint_states) > 400, what="400 samples")
    efforts = [js.effort[1] for js in peer.joint_states[:400]]
    # Sample k carries the force applied over step k-1 -> k. The last valid answer (to sample 99,
    # plant time 99 ms) is held through the NaNs until 50 ms of plant time have passed.
    drop = next(k for k in range(100, 400) if efforts[k] == 0.0)
    assert efforts[1:drop] == [1.0] * (drop - 1)
    assert 149 <= drop <= 151, f"the force dropped at sample {drop}, 0.05 s after sample 99?"
    assert efforts[drop:] == [0.0] * (400 - drop)  # valid answers from 300 on are ignored
    assert plant.guard.fault is Fault.COMMAND_TIMEOUT and plant.guard.counters.timeouts == 1
    spin_until(lambda: any(s.fault == Fault.COMMAND_TIMEOUT for s in peer.status), what="status")
    # ... until the clear-fault service restores actuation.
    client = peer.create_client(ClearFault, itf.SERVICE_CLEAR_FAULT)
    spin_until(client.service_is_ready, what="clear_fault service")
    k_request = plant.path.k  # faulted, the plant runs on: the clear takes effect after this sample
    future = client.call_async(ClearFault.Request())
    spin_until(future.done, what="clear_fault response")
    assert future.result().cleared_fault == Fault.COMMAND_TIMEOUT
    # The peer may still be working off samples published before the clear (the faulted plant
    # runs at the nominal rate): wait for the first applied command, then 100 samples more.
    spin_until(lambda: peer.joint_states[-1].effort[1] == 1.0, what="the command applied again")
    j = next(i for i in range(len(peer.joint_states) - 1, -1, -1) if efforts_at(peer, i) == 0.0)
    j += 1
    spin_until(lambda: len(peer.joint_states) > j + 100, what="samples after clearing")
    assert ns_from_time(peer.joint_states[j].header.stamp) // 1_000_000 > k_request
    assert all(efforts_at(peer, i) == 0.0 for i in range(drop, j))  # latched until cleared
    assert all(efforts_at(peer, i) == 1.0 for i in range(j, j + 100))  # then applied again
    assert plant.guard.fault is Fault.NONE and plant.guard.counters.timeouts == 1


def test_nan_commands_are_rejected_and_clamps_counted(graph):
    _, spin_until = graph
    values = iter([float("nan"), float("inf"), 50.0, -50.0] + [0.5] * 10_000)
    plant, peer = start_lockstep(graph, force_limit=3.0, force_of=lambda js: next(values))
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
    _, spin_until = graph
    _plant, peer = start_lockstep(graph)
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
    # Physically absurd is refused like NaN, with the limit (at 1e20 rad a step moves nothing).
    absurd = client.call_async(ResetPlant.Request(theta0=1e20, theta_dot0=0.0))
    spin_until(absurd.done, what="refused absurd reset")
    assert not absurd.result().success
    assert absurd.result().message == "theta0 = 1e+20 rad is beyond the limit +-1e+06 rad"
    fast = client.call_async(ResetPlant.Request(theta0=0.3, theta_dot0=1e9))
    spin_until(fast.done, what="refused fast reset")
    assert not fast.result().success and "beyond max_speed 500 rad/s" in fast.result().message


def test_inactive_publishes_states_and_ignores_commands(graph):
    # Lockstep: which command meets which lifecycle state is then decided by the plant's steps,
    # not by how fast this process answers (in realtime a late answer is stale and a starved
    # test process tripped the 0.1 s watchdog before its first command was applied).
    _, spin_until = graph
    plant, peer = start_lockstep(graph, autostart=False, force_of=lambda js: 2.0)
    plant.trigger_configure()
    spin_until(lambda: len(peer.joint_states) > 50, what="states while inactive")
    assert all(js.effort[1] == 0.0 for js in peer.joint_states)
    c = plant.guard.counters
    # Inactive, the plant runs on at the nominal rate without waiting for answers: one in time
    # is ignored, one after the step answers an old sample (rejected); none is applied.
    spin_until(lambda: c.received >= 20, what="commands while inactive")
    assert c.received == c.ignored + c.rejected
    plant.trigger_activate()
    spin_until(lambda: peer.joint_states[-1].effort[1] == 2.0, what="commands applied once active")
    first = next(i for i, js in enumerate(peer.joint_states) if js.effort[1] == 2.0)
    spin_until(lambda: len(peer.joint_states) > first + 100, what="samples while active")
    n_active = len(peer.joint_states)
    # Active, every sample waits for its answer: the force never lapses.
    assert all(js.effort[1] == 2.0 for js in peer.joint_states[first:n_active])
    assert plant.guard.fault is Fault.NONE
    plant.trigger_deactivate()
    # Samples already in flight may still carry the force; once one shows 0 N, all later do.
    spin_until(lambda: peer.joint_states[-1].effort[1] == 0.0, what="0 N once inactive")
    n = len(peer.joint_states)
    applied, received = c.received - c.ignored - c.rejected, c.received
    spin_until(lambda: c.received > received + 20, what="commands after deactivation")
    spin_until(lambda: len(peer.joint_states) > n + 50, what="states after deactivation")
    assert all(js.effort[1] == 0.0 for js in peer.joint_states[n:])
    assert c.received - c.ignored - c.rejected == applied  # none applied since


def test_a_clear_landing_as_the_lockstep_wait_ends_latches_no_new_timeout(graph):
    # The race behind a flake of the lockstep conformance run (SRV-CLEAR-FAULT: "a second
    # clear_fault did not report FAULT_NONE"): faulted, the loop stops waiting for an answer
    # (nobody is waited on); clear_fault lands before the loop takes its lock. That end of the
    # wait is no timeout. The clear is made to land exactly there by the check the loop calls.
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

    # More subscribers wanted than there are: the loop thread waits for the graph, and the test
    # thread runs the wait itself.
    plant, _peer = start_lockstep(graph, autostart=False, wait_for_subscribers=5)
    plant.trigger_configure()
    plant.guard.set_active(True, 0.0)
    plant.guard.latch(Fault.COMMAND_TIMEOUT, "latched by the test")
    waiting_on_nobody = plant.loop._waiting_on_nobody

    def cleared_right_after_the_check() -> bool:
        nobody = waiting_on_nobody()
        plant.guard.clear_fault(plant.path.plant_now())
        return nobody

    plant.loop._waiting_on_nobody = cleared_right_after_the_check
    wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, plant.context.handle)
    plant.loop._await_answer(wait_set, 0.001)
    assert plant.guard.fault is Fault.NONE, plant.guard.fault_message
    assert plant.guard.counters.timeouts == 0


def test_realtime_steps_with_the_newest_answer_taken_before_each_deadline(graph):
    # Realtime: the loop takes every command as it arrives and steps with the latest at each
    # deadline. Each answer carries a force unique to the sample it
    # answers, so every sample shows which answer its step applied: always one to an earlier
    # sample, never older than the one applied before (the newest wins), every command counted.
    # What is proven is the order, not the timing: the watchdog is out of the way (a loaded
    # machine may starve this process for longer than the contract's 0.1 s).
    def force_of(js: JointState) -> float:
        return (ns_from_time(js.header.stamp) // 1_000_000 % 1_000_000 + 1) * 1e-6

    start, spin_until = graph
    plant, peer = start(command_timeout=60.0, force_of=force_of)
    spin_until(lambda: len(peer.joint_states) > 300, what="300 samples")
    peer.answering = False
    sent = peer.sequence
    c = plant.guard.counters
    spin_until(lambda: c.received == sent, what="every command taken")
    answered = {force_of(js): ns_from_time(js.header.stamp) for js in peer.joint_states}
    applied = [
        (ns_from_time(js.header.stamp), answered[js.effort[1]])
        for js in peer.joint_states
        if js.effort[1] != 0.0
    ]
    assert len(applied) > 100
    assert all(sample > source for sample, source in applied)  # an answer to an earlier sample
    sources = [source for _, source in applied]
    assert sources == sorted(sources)  # the newest answer taken wins; none goes back
    assert c.rejected == 0 and plant.guard.fault is Fault.NONE
    spin_until(lambda: any(s.command_latency_p50 > 0.0 for s in peer.status), what="latency")
    s = next(s for s in peer.status if s.command_latency_p50 > 0.0)
    assert s.command_latency_p50 <= s.command_latency_p99 <= s.command_latency_max


def test_lockstep_waits_for_its_clock_subscribers_so_clock_starts_at_0(graph):
    # wait_for_clock_subscribers: a recorder can match the sensor topics before /clock (a lockstep
    # soak's bag missed the first 86 /clock messages). Here the peer (reader and commander) is
    # matched first, as the plant itself counts them: no sample until /clock has its subscriber,
    # which then gets /clock from 0 s on, one message per sample.
    from rosgraph_msgs.msg import Clock

    _, spin_until = graph
    plant, peer = start_lockstep(graph, wait_for_clock_subscribers=1)
    spin_until(
        lambda: (
            plant.pubs is not None  # made when configured
            and plant.pubs.js.get_subscription_count() >= 1
            and plant.pubs.rod.get_subscription_count() >= 1
            and plant.commanders() >= 1
        ),
        what="the peer matched as reader and commander",
    )
    assert not plant.loop.graph_ready()  # the loop's own test: /clock has no subscriber yet
    assert plant.loop.counters.samples_published == 0 and peer.joint_states == []
    clocks: list[Clock] = []
    peer.create_subscription(Clock, itf.TOPIC_CLOCK, clocks.append, itf.CLOCK_QOS)
    n = 100
    spin_until(lambda: len(clocks) > n and len(peer.joint_states) > n, what=f"{n + 1} samples")
    assert [ns_from_time(c.clock) for c in clocks[: n + 1]] == [k * 1_000_000 for k in range(n + 1)]
    assert ns_from_time(peer.joint_states[0].header.stamp) == 0
