"""Node tier: the controller node in-process, fed samples by a test peer that plays the plant."""

from __future__ import annotations

import dataclasses
import math
import random

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from helpers import GIVE_UP_S, wait_until
from slidercrank_controller import controller_node
from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.controller_node import MIX_MIN_MESSAGES, ControllerNode
from slidercrank_interface import cdr
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.sample_msgs import ns_from_time, sample_to_msgs
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, TurningPoint


class FakePlant(Node):
    """Publishes sample pairs on demand and collects what the controller sends back."""

    def __init__(self, context: object) -> None:
        super().__init__("fake_plant", namespace=itf.DEFAULT_NAMESPACE, context=context)
        self.pub_js = self.create_publisher(JointState, itf.TOPIC_JOINT_STATES, itf.SENSOR_QOS)
        self.pub_rod = self.create_publisher(WrenchStamped, itf.TOPIC_ROD_LOAD, itf.SENSOR_QOS)
        self.commands: list[ActuatorCommand] = []
        self.events: list[TurningPoint] = []
        self.status: list[ControllerStatus] = []
        self.create_subscription(
            ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, self.commands.append, itf.COMMAND_QOS
        )
        self.create_subscription(
            TurningPoint, itf.TOPIC_TURNING_POINT, self.events.append, itf.EVENT_QOS
        )
        self.create_subscription(
            ControllerStatus, itf.TOPIC_CONTROLLER_STATUS, self.status.append, itf.STATUS_QOS
        )

    def send(self, js: JointState, wrench: WrenchStamped, rod_first: bool = False) -> None:
        if rod_first:
            self.pub_rod.publish(wrench)
            self.pub_js.publish(js)
        else:
            self.pub_js.publish(js)
            self.pub_rod.publish(wrench)


@pytest.fixture
def pair(rclpy_context):
    executor = SingleThreadedExecutor(context=rclpy_context)
    made: list[Node] = []

    def start(**params: object) -> tuple[ControllerNode, FakePlant]:
        ctrl = ControllerNode(
            context=rclpy_context,
            parameter_overrides=[Parameter(k, value=v) for k, v in params.items()],
        )
        plant = FakePlant(rclpy_context)
        for n in (ctrl, plant):
            executor.add_node(n)
            made.append(n)

        def matched() -> bool:
            return (
                plant.pub_js.get_subscription_count() >= 1
                and plant.pub_rod.get_subscription_count() >= 1
                and len(plant.commands) == 0
                and ctrl.count_subscribers(f"{itf.DEFAULT_NAMESPACE}/actuator_command") >= 1
            )

        spin(matched, what="matching")
        return ctrl, plant

    def spin(pred, timeout: float = GIVE_UP_S, what: str = "condition") -> None:
        wait_until(pred, timeout, lambda: executor.spin_once(timeout_sec=0.01), what)

    yield start, spin
    for n in made:
        executor.remove_node(n)
        n.destroy_node()
    executor.shutdown()


def test_answers_every_sample_like_the_core_with_its_stamp(pair):
    start, spin = pair
    _ctrl, fake = start()
    params = PlantParams()
    core = PlantCore(params, rest_angle(params) + 0.05)
    reference = ActAndWaitController(ControllerParams())
    expected: list[float] = []
    sample = core.sample()
    n = 1500
    for k in range(n):
        stamp_ns = k * 1_000_000
        js, wrench = sample_to_msgs(sample, stamp_ns)
        fake.send(js, wrench, rod_first=k % 2 == 1)  # either half may come first
        spin(lambda k=k: len(fake.commands) > k, what=f"the answer to sample {k}")
        force = fake.commands[k].force
        # The offline core, fed the same sample, returns the same force.
        expected.append(reference.step(dataclasses.replace(sample, t=stamp_ns / 1e9)))
        sample = core.step(force)
    assert [c.force for c in fake.commands] == expected
    assert [ns_from_time(c.sample_stamp) for c in fake.commands] == [
        k * 1_000_000 for k in range(n)
    ]
    assert [c.sequence for c in fake.commands] == list(range(n))
    spin(lambda: len(fake.events) >= 10, what="turning-point events")
    assert all(e.side in (TurningPoint.SIDE_BDC, TurningPoint.SIDE_TDC) for e in fake.events)
    # rclpy-serialized messages (padding uninitialised) take the fast decode.
    assert _ctrl.full_decodes == 0 and _ctrl.skipped == 0
    spin(lambda: bool(fake.status), what="a status")
    assert fake.status[-1].samples_skipped == 0  # one answer per sample: nothing skipped


def _rig_layout(js: JointState) -> JointState:
    """The same sample as a rig driver might send it: other order, extra joints, a frame id."""
    pos, vel, eff = list(js.position), list(js.velocity), list(js.effort)
    rig = JointState(
        name=["encoder_aux", "piston_joint", "crank_joint"],
        position=[7.0, pos[1], pos[0]],
        velocity=[8.0, vel[1], vel[0]],
        effort=[9.0, eff[1], eff[0]],
    )
    rig.header.stamp = js.header.stamp
    rig.header.frame_id = "rig_base"
    return rig


def test_any_valid_joint_state_layout_is_answered_as_the_emulators(pair):
    start, spin = pair
    ctrl, fake = start()
    params = PlantParams()
    core = PlantCore(params, rest_angle(params) + 0.05)
    reference = ActAndWaitController(ControllerParams())
    sample = core.sample()
    n = 400
    for k in range(n):
        js, wrench = sample_to_msgs(sample, k * 1_000_000)
        fake.send(js if k % 3 == 0 else _rig_layout(js), wrench)  # layouts mixed
        spin(lambda k=k: len(fake.commands) > k, what=f"the answer to sample {k}")
        expected = reference.step(dataclasses.replace(sample, t=k * 1e-3))
        assert fake.commands[k].force == expected
        sample = core.step(fake.commands[k].force)
    assert ctrl.full_decodes == n - len(range(0, n, 3))
    assert ctrl.layout_warnings == 1  # one warning, however many such messages
    assert ctrl.dropped == 0


def test_a_joint_state_without_the_joints_is_dropped(pair):
    start, spin = pair
    ctrl, fake = start()
    sample = PlantCore(PlantParams(), 1.5).sample()
    js, wrench = sample_to_msgs(sample, 1_000_000)
    js.name = ["crank_joint", "slider"]
    fake.send(js, wrench)
    spin(lambda: ctrl.dropped == 1, what="the drop")
    fake.send(*sample_to_msgs(sample, 2_000_000))
    spin(lambda: len(fake.commands) == 1, what="the answer to the good sample")
    assert ns_from_time(fake.commands[0].sample_stamp) == 2_000_000


def test_behind_it_answers_the_newest_pair_and_counts_the_skipped(rclpy_context):
    """In its own process the controller handles a whole wake-up, then answers once."""
    ctrl = ControllerNode(context=rclpy_context, batched=True)
    peer = FakePlant(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(peer)
    try:
        wait_until(
            lambda: ctrl.count_subscribers(f"{itf.DEFAULT_NAMESPACE}/actuator_command") >= 1,
            20.0,
            lambda: executor.spin_once(timeout_sec=0.01),
            "matching",
        )
        params = PlantParams()
        core = PlantCore(params, rest_angle(params) + 0.05)
        reference = ActAndWaitController(ControllerParams())
        sample = core.sample()
        for k in range(5):  # five pairs queued while the controller was not run
            stamp = k * 1_000_000
            ctrl._on_joint_state(
                cdr.encode_joint_state(
                    stamp,
                    (sample.theta, sample.x_p),
                    (sample.theta_dot, sample.v_p),
                    (0.0, sample.force),
                )
            )
            ctrl._on_rod_load(cdr.encode_wrench(stamp, (sample.rod_load_x, sample.rod_load_y, 0)))
            force = reference.step(dataclasses.replace(sample, t=stamp / 1e9))
            sample = core.step(0.0)
        assert peer.commands == [] and ctrl.received == 5  # stepped, not answered yet
        ctrl.after_wake()
        wait_until(
            lambda: len(peer.commands) == 1,
            20.0,
            lambda: executor.spin_once(timeout_sec=0.01),
            "the answer",
        )
        assert ns_from_time(peer.commands[0].sample_stamp) == 4_000_000
        assert peer.commands[0].force == force  # the core saw all five, in order
        assert ctrl.skipped == 4 and ctrl.sent == 1 and peer.commands[0].sequence == 0
        ctrl.after_wake()  # nothing new: nothing sent
        assert ctrl.sent == 1
        ctrl._publish_status()  # the count goes out in ControllerStatus
        wait_until(
            lambda: bool(peer.status),
            20.0,
            lambda: executor.spin_once(timeout_sec=0.01),
            "the status",
        )
        st = peer.status[-1]
        assert (st.samples_skipped, st.samples_received, st.commands_sent) == (4, 5, 1)
    finally:
        executor.remove_node(peer)
        peer.destroy_node()
        ctrl.destroy_node()
        executor.shutdown()


def test_bad_samples_are_dropped_and_counted_never_answered(pair):
    start, spin = pair
    ctrl, fake = start()
    params = PlantParams()
    sample = PlantCore(params, 1.5).sample()

    def msgs(k: int, **change: float):
        return sample_to_msgs(dataclasses.replace(sample, **change), k * 1_000_000)

    fake.send(*msgs(10))
    spin(lambda: len(fake.commands) == 1, what="first answer")
    fake.send(*msgs(11, theta=math.nan))  # NaN
    fake.send(*msgs(10))  # duplicate stamp
    fake.send(*msgs(5))  # out of order
    fake.send(*msgs(12))  # good
    spin(lambda: len(fake.commands) == 2, what="the answer to the good sample")
    spin(lambda: ctrl.dropped == 3, what="three drops")
    assert ns_from_time(fake.commands[1].sample_stamp) == 12 * 1_000_000
    assert ctrl.received == 5


def test_no_samples_no_commands_and_stale_reported(pair):
    start, spin = pair
    ctrl, fake = start(sample_timeout=0.2)
    sample = PlantCore(PlantParams(), 1.5).sample()
    fake.send(*sample_to_msgs(sample, 1_000_000))
    spin(lambda: len(fake.commands) == 1, what="one answer")
    # A stale status computed after that answer (on the controller's clock): the controller
    # starts out stale, and a status from before the sample may still be on its way.
    answered = ns_from_time(fake.commands[0].header.stamp)
    spin(
        lambda: any(
            st.samples_stale and ns_from_time(st.header.stamp) > answered for st in fake.status
        ),
        what="a stale status after the answer",
    )
    assert len(fake.commands) == 1  # nothing is sent without a sample to answer
    # The plant comes back (a restart: stamps from 0 again): the controller answers again.
    fake.send(*sample_to_msgs(sample, 0))
    spin(lambda: len(fake.commands) == 2, what="answer after the plant came back")
    assert ctrl.restarts == 1


def test_two_plants_are_noticed_and_never_commanded(pair, rclpy_context):
    start, spin = pair
    ctrl, fake = start()
    sample = PlantCore(PlantParams(), 1.5).sample()
    fake.send(*sample_to_msgs(sample, 1_000_000))
    spin(lambda: len(fake.commands) == 1, what="the answer while one plant publishes")
    second = FakePlant(rclpy_context)  # a second plant in the same namespace
    try:
        spin(
            lambda: bool(fake.status) and fake.status[-1].sensor_publishers == 2,
            what="a status counting two sensor publishers",
        )
        # A publisher that sends nothing (a killed plant lingers on the graph until its DDS
        # lease runs out) stops nothing: the one live stream is still answered.
        k = 2
        for _ in range(3 * MIX_MIN_MESSAGES):
            fake.send(*sample_to_msgs(sample, k * 1_000_000))
            k += 1
        spin(lambda: len(fake.commands) == 1 + 3 * MIX_MIN_MESSAGES, what="answers, one stream")
        n_status = len(fake.status)
        spin(lambda: len(fake.status) > n_status + 2, what="statuses after one stream")
        assert fake.status[-1].warning == "" and not ctrl.mixed_sources
        # Both plants publish: their samples interleave.
        while not ctrl.mixed_sources:
            for _ in range(MIX_MIN_MESSAGES):
                fake.send(*sample_to_msgs(sample, k * 1_000_000))
                second.send(*sample_to_msgs(sample, k * 1_000_000 + 500_000))
                k += 1
            spin(lambda n=n_status: len(fake.status) > n, what="a status after mixed samples")
            n_status = len(fake.status)
            assert k < 10_000, "the two streams were never noticed"
        spin(lambda: "samples interleave" in fake.status[-1].warning, what="the warning")
        status = fake.status[-1]
        assert status.sensor_publishers == 2
        assert "2 publishers of the sensor topics in /slidercrank" in status.warning
        assert "commanding nothing" in status.warning
        n_status = len(fake.status)
        spin(lambda: len(fake.status) > n_status + 1, what="commands in flight to arrive")
        answered = len(fake.commands)
        for _ in range(3 * MIX_MIN_MESSAGES):  # both plants' samples arrive; none is answered
            fake.send(*sample_to_msgs(sample, k * 1_000_000))
            second.send(*sample_to_msgs(sample, k * 1_000_000 + 500_000))
            k += 1
        n_status = len(fake.status)
        spin(lambda: len(fake.status) > n_status + 2, what="statuses while mixed")
        assert len(fake.commands) == answered
        assert ctrl.mixed_sources and not fake.status[-1].samples_stale  # not "plant lost"
    finally:
        second.destroy_node()
    spin(
        lambda: bool(fake.status) and fake.status[-1].sensor_publishers == 1,
        what="one sensor publisher again",
    )
    # No interleaving any more; with no sample for a while, it says it waits for one.
    assert "samples interleave" not in fake.status[-1].warning
    fake.send(*sample_to_msgs(sample, (k + 10) * 1_000_000))
    spin(lambda: len(fake.commands) == answered + 1, what="commanding again with one plant")
    n_status = len(fake.status)
    spin(lambda: len(fake.status) > n_status + 1, what="statuses while commanding")
    assert fake.status[-1].warning == ""


def test_nested_sub_table_parameters_are_declared_overridden_and_changed(rclpy_context):
    """``resonance.k_load`` and ``model.k`` as rcl names a nested file's keys."""
    ctrl = ControllerNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("resonance.k_load", value=0.003),
            Parameter("model.k", value=700.0),
        ],
    )
    try:
        assert ctrl.law_params.resonance.k_load == 0.003
        assert ctrl.law_params.model.k == 700.0 and ctrl.core.params.model.k == 700.0
        assert ctrl.get_parameter("resonance.k_load").value == 0.003
        assert ctrl.get_parameter("model.r").value == PlantParams().r
        (k_desc, gain_desc) = ctrl.describe_parameters(["model.k", "resonance.k_load"])
        assert k_desc.read_only and not gain_desc.read_only
        assert "spring" in k_desc.description
        rng = k_desc.floating_point_range[0]
        assert (rng.from_value, rng.to_value) == (0.0, 1.0e7)  # the plant's range
        # A running change of a gain reaches the core; a bad one is refused naming the key.
        (ok,) = ctrl.set_parameters([Parameter("resonance.k_load", value=0.004)])
        assert ok.successful and ctrl.core.params.resonance.k_load == 0.004
        (bad,) = ctrl.set_parameters([Parameter("resonance.k_load", value=-1.0)])
        assert not bad.successful and "resonance.k_load out of range" in bad.reason  # descriptor
        # A rule across fields of the sub-table (no descriptor range): the table's own message.
        (cross,) = ctrl.set_parameters([Parameter("extremum.dither_min", value=2.0)])
        assert not cross.successful and "'extremum.dither_min' = 2.0 N is above" in cross.reason
        assert ctrl.core.params.resonance.k_load == 0.004
        (frozen,) = ctrl.set_parameters([Parameter("model.k", value=800.0)])
        assert not frozen.successful and ctrl.core.params.model.k == 700.0
    finally:
        ctrl.destroy_node()


class _Log:
    """Stands in for the node's logger: keeps what was warned."""

    def __init__(self) -> None:
        self.warned: list[str] = []

    def warn(self, message: str, **_: object) -> None:
        self.warned.append(message)

    warning = warn

    def info(self, message: str, **_: object) -> None:
        pass

    error = info


def test_without_a_plant_it_says_what_it_waits_for(rclpy_context, monkeypatch):
    """Issue 25: a controller started without a plant says what it waits for (status warning
    at once, the log within 5 s and then every 5 s), and stops saying it once samples come."""
    log = _Log()
    monkeypatch.setattr(ControllerNode, "get_logger", lambda self: log)
    monkeypatch.setattr(controller_node, "WAIT_FIRST_LOG_S", 0.3)
    monkeypatch.setattr(controller_node, "WAIT_LOG_EVERY_S", 0.5)
    ctrl = ControllerNode(
        context=rclpy_context, parameter_overrides=[Parameter("status_rate_hz", value=20.0)]
    )
    listener = Node("listener", namespace=itf.DEFAULT_NAMESPACE, context=rclpy_context)
    status: list[ControllerStatus] = []
    listener.create_subscription(
        ControllerStatus, itf.TOPIC_CONTROLLER_STATUS, status.append, itf.STATUS_QOS
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    for n in (ctrl, listener):
        executor.add_node(n)
    fake: FakePlant | None = None
    try:
        wait_until(
            lambda: len(log.warned) >= 2,
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "two waiting messages",
        )
        topics = "/slidercrank/joint_states and /slidercrank/rod_load"
        assert f"for a sample on {topics}: no publisher of them" in log.warned[0]
        assert status and f"for a sample on {topics}" in status[-1].warning
        assert status[-1].samples_stale and status[-1].commands_sent == 0
        # A publisher appears but sends nothing: the message names it.
        fake = FakePlant(rclpy_context)
        executor.add_node(fake)
        wait_until(
            lambda: "published by /slidercrank/fake_plant" in status[-1].warning,
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "the publisher named",
        )
        wait_until(
            lambda: (
                fake.pub_js.get_subscription_count() >= 1
                and fake.pub_rod.get_subscription_count() >= 1
            ),
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "matching",
        )
        sample = PlantCore(PlantParams(), 1.5).sample()
        fake.send(*sample_to_msgs(sample, 1_000_000))
        wait_until(
            lambda: len(fake.commands) == 1,
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "the answer",
        )
        n_status = len(status)
        wait_until(
            lambda: len(status) > n_status + 1,
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "statuses after it",
        )
        assert status[-1].warning == "" and not status[-1].samples_stale
        warned = len(log.warned)
        # Samples stop: plant lost, and again it says what it waits for, counting what it had.
        wait_until(
            lambda: any("for the next sample (after 1)" in w for w in log.warned[warned:]),
            GIVE_UP_S,
            lambda: executor.spin_once(timeout_sec=0.01),
            "waiting again after the plant was lost",
        )
        assert "for the next sample (after 1)" in status[-1].warning
    finally:
        for n in (ctrl, listener, fake):
            if n is not None:
                executor.remove_node(n)
                n.destroy_node()
        executor.shutdown()


def _burst_sizes(n: int, seed: int) -> list[int]:
    """Wake-ups of a controller on a noisy machine: mostly one pair, now and then a burst."""
    rng = random.Random(seed)
    sizes: list[int] = []
    while sum(sizes) < n:
        sizes.append(rng.choice((1, 1, 1, 2, 3, 7, 20, 55)))
    sizes[-1] -= sum(sizes) - n
    return sizes


def test_turning_points_and_forces_do_not_depend_on_how_the_samples_arrive(rclpy_context):
    """Issue 28 item 7: late samples (bursts after a stall, answers skipped) shift no turning
    point and no force: detection steps the core through every sample at its stamp, only the
    answer goes to the newest. Fed one pair per wake-up, or in bursts with a half arriving in a
    later wake-up than its other half, the core sees the same samples and gives the same forces,
    and the events carry the same stamps."""
    params = PlantParams()
    plant = PlantCore(params, rest_angle(params) + 0.6)  # a large swing: turning points soon
    samples = [plant.sample()]
    for _ in range(3999):
        samples.append(plant.step(0.0))
    runs = []
    for sizes in ([1] * len(samples), _burst_sizes(len(samples), 1), _burst_sizes(len(samples), 2)):
        ctrl = ControllerNode(context=rclpy_context, batched=True)
        forces: list[tuple[int, float]] = []
        events: list[TurningPoint] = []
        step = ctrl.core.step

        def recording_step(sample, step=step, forces=forces):  # every sample the core sees
            force = step(sample)
            forces.append((round(sample.t * 1e9), force))
            return force

        ctrl.core.step = recording_step  # type: ignore[method-assign]
        ctrl._pub_tp.publish = events.append  # type: ignore[method-assign]
        k = 0
        held_wrench: bytes | None = None
        for size in sizes:
            last = k + size - 1
            for s in samples[k : k + size]:
                stamp = k * 1_000_000
                ctrl._on_joint_state(
                    cdr.encode_joint_state(
                        stamp, (s.theta, s.x_p), (s.theta_dot, s.v_p), (0.0, s.force)
                    )
                )
                if held_wrench is not None:  # the half held back from the previous wake-up
                    ctrl._on_rod_load(held_wrench)
                    held_wrench = None
                wrench = cdr.encode_wrench(stamp, (s.rod_load_x, s.rod_load_y, 0.0))
                if size > 1 and k == last:
                    held_wrench = wrench  # a burst's last half comes with the next wake-up
                else:
                    ctrl._on_rod_load(wrench)
                k += 1
            ctrl.after_wake()
        if held_wrench is not None:
            ctrl._on_rod_load(held_wrench)
            ctrl.after_wake()
        runs.append(
            (
                forces,
                [
                    (
                        ns_from_time(e.header.stamp),
                        e.side,
                        e.time,
                        e.index,
                        e.pulse_height_positive,
                        e.pulse_height_negative,
                    )
                    for e in events
                ],
                ctrl.received,
                ctrl.dropped,
                ctrl.skipped,
            )
        )
        ctrl.destroy_node()
    (forces, events, received, dropped, skipped) = runs[0]
    assert received == len(samples) and dropped == 0 and skipped == 0
    assert len(events) >= 4  # the swing turns at least twice each way in 4 s
    for other in runs[1:]:
        assert other[0] == forces  # every sample, in order, at its stamp: the same forces
        assert other[1] == events  # the same turning points at the same stamps
        assert other[2] == received and other[3] == 0
        assert other[4] > 0  # some answers were skipped (bursts)
