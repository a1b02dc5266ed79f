"""Setup self-check: the interfaces import and one custom message crosses two OS processes.

Run as ``python -m slidercrank_bringup.selfcheck``; exits 0 on success, 1 with a message that says
which part failed (type support, discovery, delivery).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time

from slidercrank_interface.cli_args import ArgumentParser
from slidercrank_interface.ros_env import apply_isolation_defaults, isolated_env

MATCH_TIMEOUT_S = 15.0
EXPECTED_FORCE = 1.25
EXPECTED_SEQUENCE = 42


def _listen(timeout: float) -> int:
    import rclpy
    from rclpy.node import Node

    from slidercrank_msgs.msg import ActuatorCommand

    apply_isolation_defaults()  # started by the talker with its isolated environment, or by hand
    rclpy.init()
    node = Node("selfcheck_listener")
    got: list[ActuatorCommand] = []
    node.create_subscription(ActuatorCommand, "selfcheck", got.append, 10)
    try:
        deadline = time.monotonic() + timeout
        while not got and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if not got:
        print("selfcheck: the listener received nothing", file=sys.stderr)
        return 1
    msg = got[0]
    if msg.force != EXPECTED_FORCE or msg.sequence != EXPECTED_SEQUENCE:
        print(f"selfcheck: received a corrupted message: {msg}", file=sys.stderr)
        return 1
    print("selfcheck: listener received ActuatorCommand(force=1.25 N, sequence=42)")
    return 0


def _talk() -> int:
    import rclpy
    from rclpy.node import Node

    try:
        from slidercrank_msgs.msg import ActuatorCommand, PlantStatus, TurningPoint  # noqa: F401
        from slidercrank_msgs.srv import ClearFault, ResetPlant  # noqa: F401
    except ImportError as exc:
        print(f"selfcheck: slidercrank_msgs does not import: {exc}", file=sys.stderr)
        return 1

    env = isolated_env()
    listener = subprocess.Popen(
        [sys.executable, "-m", "slidercrank_bringup.selfcheck", "--listen"], env=env
    )
    import os

    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    rclpy.init()
    node = Node("selfcheck_talker")
    pub = node.create_publisher(ActuatorCommand, "selfcheck", 10)
    try:
        deadline = time.monotonic() + MATCH_TIMEOUT_S
        while pub.get_subscription_count() == 0:
            if time.monotonic() > deadline or listener.poll() is not None:
                print("selfcheck: the two processes did not discover each other", file=sys.stderr)
                listener.kill()
                return 1
            rclpy.spin_once(node, timeout_sec=0.05)
        msg = ActuatorCommand(force=EXPECTED_FORCE, sequence=EXPECTED_SEQUENCE)
        # Volatile QoS: keep sending until the listener confirms by exiting.
        while listener.poll() is None and time.monotonic() < deadline + MATCH_TIMEOUT_S:
            pub.publish(msg)
            rclpy.spin_once(node, timeout_sec=0.05)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if listener.poll() is None:
        listener.kill()
    return listener.wait()


def main(argv: list[str] | None = None) -> int:
    """Run the self-check (talker side) or, with ``--listen``, its listener process."""
    parser = ArgumentParser(prog="slidercrank-selfcheck", description=__doc__)
    parser.add_argument("--listen", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    return _listen(2 * MATCH_TIMEOUT_S) if args.listen else _talk()


if __name__ == "__main__":
    sys.exit(main())
