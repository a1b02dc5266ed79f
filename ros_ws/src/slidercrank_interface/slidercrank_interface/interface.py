"""The plant side of the graph: names, QoS profiles and joint names (docs/contract.md).

Every node of the project (plant, controller, recorder, replay, conformance suite) takes topic
names and QoS from here, so the contract has one source. Names are relative: they resolve in the
node's namespace (``/slidercrank`` by default), so a second mechanism or the rig driver lives
under another namespace chosen in configuration only. ``/diagnostics`` and ``/clock`` are global,
as in every ROS 2 graph.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

DEFAULT_NAMESPACE = "/slidercrank"
PLANT_NODE_NAME = "plant"
CONTROLLER_NODE_NAME = "controller"

TOPIC_JOINT_STATES = "joint_states"
TOPIC_ROD_LOAD = "rod_load"
TOPIC_ACTUATOR_COMMAND = "actuator_command"
TOPIC_PLANT_STATUS = "plant_status"
TOPIC_TURNING_POINT = "turning_point"
TOPIC_CONTROLLER_STATUS = "controller_status"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_CLOCK = "/clock"
SERVICE_RESET = "reset"
SERVICE_CLEAR_FAULT = "clear_fault"

# ros2_control naming: <joint>/<interface>.
CRANK_JOINT = "crank_joint"
PISTON_JOINT = "piston_joint"
JOINT_NAMES = (CRANK_JOINT, PISTON_JOINT)
ROD_LOAD_FRAME = "piston_pin"

# Sensor topics: reliable, so a recorder or a lockstep controller loses nothing; a 1 s history
# (1000 samples at 1 kHz) rides out the 10-30 ms scheduling spikes seen on a shared machine
# without the writer dropping unacknowledged samples. Volatile: a late joiner wants live data.
SENSOR_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Commands: reliable (lockstep waits for each answer; a lost one would stall a step), and as
# deep as the sensor topics: a subscriber (the plant, a recorder) that is not run for a while
# must still find every command when it resumes (100 lost some in a loaded 10-minute soak).
COMMAND_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1000,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# Events (turning points): reliable, and transient-local so a late recorder or monitor still gets
# the recent ones.
EVENT_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# Low-rate status: reliable, transient-local (a late subscriber gets the recent ones at once);
# 10 deep (1 s) so a recorder that stalls loses none (depth 1 lost some in a loaded soak).
STATUS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)

# /diagnostics as diagnostic_updater publishes it: reliable, volatile, depth 10.
DIAGNOSTICS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

# /clock (lockstep): reliable so a recorder keeps every tick; rclpy's time source subscribes best
# effort, which a reliable writer serves.
CLOCK_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
