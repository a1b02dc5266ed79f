"""The plant side of the graph: names, QoS profiles and joint names (docs/contract.md).

Every node of the project (plant, controller, recorder, replay, conformance suite) takes topic
names and QoS from here, so the contract has one source. Names are relative: they resolve in the
node's namespace (``/slidercrank`` by default), so a second mechanism or the rig driver lives
under another namespace chosen in configuration only. ``/diagnostics`` and ``/clock`` are global,
as in every ROS 2 graph.
"""

from __future__ import annotations

import math
import os

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The names live in an rclpy-free module (the bag analysis reads them too).
from slidercrank_interface.names import (  # noqa: F401 - re-exported: the nodes read them here
    CONTROLLER_NODE_NAME,
    CRANK_JOINT,
    DEFAULT_NAMESPACE,
    JOINT_NAMES,
    PISTON_JOINT,
    PLANT_NODE_NAME,
    ROD_LOAD_FRAME,
    SERVICE_CLEAR_FAULT,
    SERVICE_RESET,
    TOPIC_ACTUATOR_COMMAND,
    TOPIC_CLOCK,
    TOPIC_CONTROLLER_STATUS,
    TOPIC_DIAGNOSTICS,
    TOPIC_JOINT_STATES,
    TOPIC_PLANT_STATUS,
    TOPIC_ROD_LOAD,
    TOPIC_TURNING_POINT,
)

MARGIN_ENV = "SLIDERCRANK_RECORDER_MARGIN_S"
DEFAULT_RECORDER_MARGIN_S = 10.0


def _margin_from_env() -> float:
    text = os.environ.get(MARGIN_ENV, "")
    if not text:
        return DEFAULT_RECORDER_MARGIN_S
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and 0.0 < value <= 600.0):
        raise ValueError(f"{MARGIN_ENV} = {text!r}: expected seconds in (0, 600]")
    return value


# How far behind its publishers the recorder may fall without losing a message, and the sample
# rate that margin is sized for: every topic with a publisher counter keeps this much history on
# BOTH sides, since for reliable keep-last the writer overwrites samples not yet acknowledged (a
# recorder process that is not run at all) and the reader overwrites samples not yet taken (a
# recorder whose DDS threads run but whose Python thread is behind). Keep-last, never keep-all:
# a keep-all writer whose history is full blocks ``publish`` (up to max_blocking_time), and the
# plant's sample loop must never wait on a reader. Beyond the margin messages are lost, and the
# recorder counts them (sequence gaps). ``SLIDERCRANK_RECORDER_MARGIN_S`` changes the margin for
# every process started with it (a test uses a small one); docs/contract.md §3.
RECORDER_MARGIN_S = _margin_from_env()
NOMINAL_RATE_HZ = 1000.0  # the contract's sample rate (plant.yaml rate_hz)
MARGIN_SAMPLES = max(1, round(RECORDER_MARGIN_S * NOMINAL_RATE_HZ))  # 10 000 by default
STATUS_RATE_HZ = 10.0  # plant and controller status, plant diagnostics (at most)
MARGIN_STATUS = max(10, round(RECORDER_MARGIN_S * STATUS_RATE_HZ))  # 100 by default


def _reliable(depth: int, durability: DurabilityPolicy = DurabilityPolicy.VOLATILE) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=durability,
    )


# Sensor topics (1 kHz): reliable, so a recorder or a lockstep controller loses nothing; the
# recorder's margin deep. Volatile: a late joiner wants live data.
SENSOR_QOS = _reliable(MARGIN_SAMPLES)

# Commands (one per sample): reliable (lockstep waits for each answer; a lost one would stall a
# step), the recorder's margin deep like the samples.
COMMAND_QOS = _reliable(MARGIN_SAMPLES)

# What a control loop reads with (the controller's sensor subscriptions, the plant's command
# subscription): 1 s, the depth these readers had before the recorder's margin grew. Deep enough
# that a scheduling hiccup drops no sample (a dropped half of a pair is a dropped sample for the
# controller), never a 10 s backlog to work through; whether a loop that is behind answers each
# sample or only the newest is the loop's business (issue 11). Reliable, volatile: matches the
# writers above; a reader that overwrites acknowledges anyway, so it never holds a writer's history.
CONTROL_READER_QOS = _reliable(1000)

# Events (turning points, a few per crank revolution): reliable, and transient-local so a late
# recorder or monitor still gets the recent ones; at least the margin at 10 Hz.
EVENT_QOS = _reliable(max(100, MARGIN_STATUS), DurabilityPolicy.TRANSIENT_LOCAL)

# Low-rate status (10 Hz): reliable, transient-local (a late subscriber gets the recent ones at
# once); the margin deep.
STATUS_QOS = _reliable(MARGIN_STATUS, DurabilityPolicy.TRANSIENT_LOCAL)

# /diagnostics as diagnostic_updater publishes it (reliable, volatile), the margin deep at 10 Hz.
DIAGNOSTICS_QOS = _reliable(MARGIN_STATUS)

# /clock (lockstep, one tick per sample): reliable so a recorder keeps every tick, the margin
# deep; rclpy's time source subscribes best effort, which a reliable writer serves.
CLOCK_QOS = _reliable(MARGIN_SAMPLES)
