"""Node tier: the controller node in-process, fed samples by a test peer that plays the plant."""

from __future__ import annotations

import dataclasses
import math

import pytest
from geometry_msgs.msg import WrenchStamped
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from helpers import wait_until
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.controller_node import ControllerNode
from slidercrank_controller.params import ControllerParams
from slidercrank_interface import interface as itf
from slidercrank_interface.convert import ns_from_time, sample_to_msgs
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.params import PlantParams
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

    def spin(pred, timeout: float = 20.0, what: str = "condition") -> None:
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
    spin(lambda: bool(fake.status) and fake.status[-1].samples_stale, what="stale status")
    assert len(fake.commands) == 1  # nothing is sent without a sample to answer
    # The plant comes back (a restart: stamps from 0 again): the controller answers again.
    fake.send(*sample_to_msgs(sample, 0))
    spin(lambda: len(fake.commands) == 2, what="answer after the plant came back")
    assert ctrl.restarts == 1
