"""Test publisher process: JointState + WrenchStamped at a fixed rate, numbered.

Message i carries ``position[0] = i`` (JointState) and ``wrench.force.x = i`` (WrenchStamped),
so a recording can be checked for holes. It waits until every topic has a subscriber (never a
sleep), publishes ``--count`` messages per topic to absolute deadlines, prints one JSON line
``{"published": {...}, "start_ns": ..., "end_ns": ...}`` and waits until reliable delivery is
acknowledged. Prints ``matched`` when it starts publishing.

    python tests/graph/bag_publisher.py --count 2000 --rate 1000 --prefix /t
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_interface import contract_qos as itf
from slidercrank_interface.ros_main import wait_all_acked


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, required=True)
    parser.add_argument("--rate", type=float, default=1000.0)
    parser.add_argument("--prefix", default="/t")
    parser.add_argument("--match-timeout", type=float, default=30.0)
    parser.add_argument(
        "--ack-timeout",
        type=float,
        default=10.0,
        help="at the end, wait this long [s] for every reader to acknowledge everything",
    )
    parser.add_argument(
        "--sim-clock",
        action="store_true",
        help="publish /clock = 1000 s + i ms before message i and stamp messages with it",
    )
    args = parser.parse_args()
    rclpy.init()
    node = Node("bag_test_publisher")
    # The contract's QoS (10 s of history): with the depth of 10 it had, a recorder more than
    # 10 ms behind on a loaded machine lost the oldest messages (5944 of 6000 recorded once).
    js_pub = node.create_publisher(JointState, f"{args.prefix}/joint_states", itf.SENSOR_QOS)
    w_pub = node.create_publisher(WrenchStamped, f"{args.prefix}/rod_load", itf.SENSOR_QOS)
    clock_pub = node.create_publisher(Clock, "/clock", itf.CLOCK_QOS) if args.sim_clock else None
    try:
        deadline = time.monotonic() + args.match_timeout
        while js_pub.get_subscription_count() < 1 or w_pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                print("no subscriber matched", flush=True)
                return 2
            time.sleep(0.01)
        print("matched", flush=True)
        js = JointState()
        js.name = ["crank", "slider"]
        w = WrenchStamped()
        period = 1.0 / args.rate
        start_ns = time.time_ns()
        t = time.monotonic()
        for i in range(args.count):
            if clock_pub is not None:
                stamp = Time(sec=1000 + i // 1000, nanosec=(i % 1000) * 1_000_000)
                clock_pub.publish(Clock(clock=stamp))
            else:
                stamp = node.get_clock().now().to_msg()
            js.header.stamp = stamp
            w.header.stamp = stamp
            js.position = [float(i), 0.5 * i]
            js.velocity = [1.0, 2.0]
            w.wrench.force.x = float(i)
            js_pub.publish(js)
            w_pub.publish(w)
            t += period
            left = t - time.monotonic()
            if left > 0:
                time.sleep(left)
        end_ns = time.time_ns()
        wait_all_acked((js_pub, w_pub), args.ack_timeout)
        published = {
            f"{args.prefix}/joint_states": args.count,
            f"{args.prefix}/rod_load": args.count,
        }
        print(
            json.dumps({"published": published, "start_ns": start_ns, "end_ns": end_ns}), flush=True
        )
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
