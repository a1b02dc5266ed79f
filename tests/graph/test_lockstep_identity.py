"""Graph tier: a lockstep run through ROS (three processes, recorded) equals the offline loop.

Plant, controller and recorder run as separate OS processes, exactly as the main job starts them
(the session's shared run, ``lockstep_recording`` in tests/conftest.py: the configured graph with
larger first pulses, which makes no difference to the identity); the bag's commands are then
compared sample for sample with the offline loop of the same cores
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`): bit-identical forces, stamps and
turning points.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_bag.reader import read_bag
from slidercrank_controller.control_params import ControllerParams


@pytest.fixture(scope="module")
def lockstep_run(lockstep_recording):
    # 6 s: long enough for ~50 turning points and many law updates.
    return lockstep_recording.specs, lockstep_recording.run_dir, lockstep_recording


def test_lockstep_commands_equal_the_offline_loop(lockstep_run):
    specs, run_dir, rec = lockstep_run
    arrays = read_bag(
        run_dir / "bag",
        topics=["/slidercrank/actuator_command", "/slidercrank/joint_states"],
    )
    cmd = arrays["/slidercrank/actuator_command"]
    js = arrays["/slidercrank/joint_states"]
    n = len(cmd)
    assert n >= rec.duration * 1000
    # Commands answer samples 0, 1, 2, ... in order, each exactly once.
    answered_ns = np.rint(np.asarray(cmd["sample_stamp"]) * 1e9).astype(np.int64)
    assert np.array_equal(answered_ns, np.arange(n) * 1_000_000)
    assert np.array_equal(np.asarray(cmd["sequence"]), np.arange(n))

    plant, rig, node = plant_setup(specs["plant"].params_files[0])
    ctrl = dataclasses.replace(
        ControllerParams.from_ros_yaml(specs["controller"].params_files[0]), **rec.pulses
    )
    offline = run_lockstep_offline(plant, rig, node, ctrl, steps=n - 1)
    assert np.array_equal(np.asarray(cmd["force"]), np.asarray(offline.commands))
    m = min(len(js), n)
    assert np.array_equal(
        np.asarray(js["position.crank_joint"][:m]),
        np.asarray([s.theta for s in offline.samples[:m]]),
    )
    assert len(offline.events) > 30  # the comparison covered many law updates


def test_lockstep_bag_counts_equal_published(lockstep_run):
    _, run_dir, _ = lockstep_run
    arrays = read_bag(
        run_dir / "bag",
        topics=["/slidercrank/joint_states", "/slidercrank/rod_load", "/slidercrank/plant_status"],
    )
    js, rod = arrays["/slidercrank/joint_states"], arrays["/slidercrank/rod_load"]
    status = arrays["/slidercrank/plant_status"]
    assert len(js) == len(rod)
    # The last status counts what the plant had published by then; nothing before it is missing.
    last_count = int(status["samples_published"][-1])
    assert len(js) >= last_count
    stamps_ns = np.rint(js.stamp[:last_count] * 1e9).astype(np.int64)
    assert np.array_equal(stamps_ns, np.arange(last_count) * 1_000_000)


def test_replayed_plant_topics_drive_a_fresh_controller_to_the_same_commands(
    lockstep_run, rclpy_context, tmp_path
):
    """Plant topics from the lockstep bag, replayed into a new controller process at the recorded
    timing, give back the recorded commands sample for sample.

    In realtime the controller answers the newest pair of each wake-up (docs/contract.md §6): a
    replay that delivers a burst gets one answer for it, but the core has stepped through every
    sample, so each answer equals the recorded command of the sample it answers."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile

    from helpers import Process, console_script, wait_until
    from slidercrank_interface import contract_qos as itf
    from slidercrank_msgs.msg import ActuatorCommand

    specs, run_dir, _ = lockstep_run
    recorded = read_bag(run_dir / "bag", topics=["/slidercrank/actuator_command"])
    recorded_cmd = recorded["/slidercrank/actuator_command"]
    node = Node("command_probe", namespace=itf.DEFAULT_NAMESPACE, context=rclpy_context)
    got: list[ActuatorCommand] = []
    # A deep history: this probe spins slower than the controller publishes.
    deep = QoSProfile(depth=20_000, reliability=itf.COMMAND_QOS.reliability)
    node.create_subscription(ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, got.append, deep)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)

    def spin() -> None:
        executor.spin_once(timeout_sec=0.01)

    ctrl = Process(specs["controller"].argv(), log=tmp_path / "controller.log")
    replay = None
    try:
        wait_until(
            lambda: node.count_publishers(f"{itf.DEFAULT_NAMESPACE}/actuator_command") >= 1,
            30.0,
            spin,
            "the controller's command publisher",
        )
        replay = Process(
            [
                console_script("slidercrank-replay"),
                str(run_dir / "bag"),
                "--rate",
                "1",
                "--topics",
                "/slidercrank/joint_states",
                "/slidercrank/rod_load",
                "--wait-for-subscribers",
                "30",
            ],
            log=tmp_path / "replay.log",
        )
        n = len(recorded_cmd)
        last_ns = (n - 1) * 1_000_000
        try:
            wait_until(
                # (>=: the bag may hold samples after the last command, when the plant ran on
                # at the nominal rate while the recording controller was stopped first)
                lambda: bool(got) and _ns(got[-1].sample_stamp) >= last_ns,
                120.0,
                spin,
                f"the answer to the last of {n} replayed samples",
            )
        except AssertionError as exc:
            raise AssertionError(
                f"{exc}; got {len(got)}\nreplay:\n{replay.output()[-2000:]}\n"
                f"controller:\n{ctrl.output()[-2000:]}"
            ) from None
        assert replay.wait_exit("the replay to end") == 0, replay.output()
    finally:
        if replay is not None:
            replay.stop()
        ctrl.stop()
        executor.remove_node(node)
        node.destroy_node()
    answered = [_ns(c.sample_stamp) for c in got]
    assert answered == sorted(set(answered))  # in order, each sample answered at most once
    assert all(a % 1_000_000 == 0 for a in answered) and answered[-1] >= last_ns
    assert [c.sequence for c in got] == list(range(len(got)))
    got = [c for c, a in zip(got, answered, strict=True) if a <= last_ns]  # recorded ones only
    k = np.asarray(answered[: len(got)]) // 1_000_000
    assert np.array_equal(np.asarray([c.force for c in got]), np.asarray(recorded_cmd["force"])[k])
    assert len(got) >= n // 20  # the comparison covered many samples, not just the last


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_the_recording_holds_every_clock_tick_from_0_s(lockstep_run):
    # The runner makes the plant wait for /clock's readers too (wait_for_clock_subscribers): a
    # recorder that matched the sensor topics first once missed the first 86 /clock messages.
    _, run_dir, _ = lockstep_run
    arrays = read_bag(run_dir / "bag", topics=["/clock", "/slidercrank/joint_states"])
    clock_ns = np.rint(np.asarray(arrays["/clock"]["clock"]) * 1e9).astype(np.int64)
    assert np.array_equal(clock_ns, np.arange(len(arrays["/slidercrank/joint_states"])) * 1_000_000)
