"""The graph's names: namespace, node, topic, service and joint names (docs/contract.md §2).

Without rclpy, so that offline tools (the bag analysis, the report) resolve the same names as the
nodes; :mod:`slidercrank_interface.contract_qos` re-exports them beside the QoS profiles. Names are
relative: they resolve in the node's namespace (``/slidercrank`` by default), so a second
mechanism or the rig driver lives under another namespace chosen in configuration only.
``/diagnostics`` and ``/clock`` are global, as in every ROS 2 graph.
"""

from __future__ import annotations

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


def resolve(namespace: str, name: str) -> str:
    """The fully qualified name of ``name`` in ``namespace`` (a global name stays as it is).

    :param namespace: e.g. ``/slidercrank`` or ``/`` (a trailing slash is ignored).
    :param name: relative (``joint_states``) or global (``/clock``).
    """
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"
