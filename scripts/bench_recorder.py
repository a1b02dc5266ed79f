#!/usr/bin/env python3
"""Benchmark of the recorder and the replay: throughput, CPU, losses, replay lateness.

Publishes JointState + WrenchStamped (the plant's two sample topics) at ``--rate`` Hz for
``--duration`` s from this process to ``slidercrank-record`` in another, then replays the bag
with ``slidercrank-replay``; prints one JSON object::

    .venv/bin/python scripts/bench_recorder.py --rate 1000 --duration 10

CPU is the recorder's (replay's) user + system time from /proc over its wall time while busy,
in % of one core. Runs on a private ROS domain with localhost discovery.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rate", type=float, default=1000.0, help="per topic [Hz]")
    parser.add_argument("--duration", type=float, default=10.0, help="[s]")
    parser.add_argument("--keep", action="store_true", help="keep the bag (path printed)")
    args = parser.parse_args()
    from slidercrank_interface.ros_env import isolated_env

    os.environ.update(isolated_env())

    import rclpy
    from geometry_msgs.msg import WrenchStamped
    from rclpy.duration import Duration
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from slidercrank_bag.bag_format import read_metadata_yaml

    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    bag = work / "bag"
    topics = ["/bench/joint_states", "/bench/rod_load"]
    rec_log = open(work / "recorder.log", "wb")  # noqa: SIM115 - closed at the end
    rec = subprocess.Popen(
        [sys.executable, "-m", "slidercrank_bag.recorder_node", "-o", str(bag), *topics],
        stdout=rec_log, stderr=subprocess.STDOUT,
    )  # fmt: skip
    rclpy.init()
    node = Node("bench_publisher")
    js_pub = node.create_publisher(JointState, topics[0], 10)
    w_pub = node.create_publisher(WrenchStamped, topics[1], 10)
    deadline = time.monotonic() + 30
    while js_pub.get_subscription_count() < 1 or w_pub.get_subscription_count() < 1:
        if time.monotonic() > deadline or rec.poll() is not None:
            print("the recorder did not subscribe", file=sys.stderr)
            rec.kill()
            return 1
        time.sleep(0.01)
    js = JointState(name=["crank", "slider"], position=[0.0, 0.0], velocity=[0.0, 0.0])
    w = WrenchStamped()
    n = int(args.rate * args.duration)
    period = 1.0 / args.rate
    cpu0, wall0 = cpu_seconds(rec.pid), time.monotonic()
    t = wall0
    for i in range(n):
        stamp = node.get_clock().now().to_msg()
        js.header.stamp = w.header.stamp = stamp
        js.position = [float(i), 0.0]
        js_pub.publish(js)
        w_pub.publish(w)
        t += period
        if (left := t - time.monotonic()) > 0:
            time.sleep(left)
    js_pub.wait_for_all_acked(Duration(seconds=10))
    w_pub.wait_for_all_acked(Duration(seconds=10))
    time.sleep(0.2)
    cpu1, wall1 = cpu_seconds(rec.pid), time.monotonic()
    rec.send_signal(signal.SIGINT)
    rc = rec.wait(timeout=60)
    node.destroy_node()
    rclpy.shutdown()
    rec_log.close()
    meta = read_metadata_yaml(bag)
    summary = json.loads(meta["custom_data"]["slidercrank.recorder_summary"])
    written = {t["topic"]: t["written"] for t in summary["topics"]}

    play = subprocess.run(
        [sys.executable, "-m", "slidercrank_bag.replay_node", str(bag)],
        capture_output=True, text=True, timeout=args.duration * 3 + 60, check=True,
    )  # fmt: skip
    replay = json.loads(play.stdout[play.stdout.index("{") :])
    result = {
        "rate_hz_per_topic": args.rate,
        "duration_s": args.duration,
        "published_per_topic": n,
        "written": written,
        "lost": {k: n - v for k, v in written.items()},
        "dropped_gaps": [summary["totals"]["dropped"], summary["totals"]["gaps"]],
        "messages_per_s": round(sum(written.values()) / (wall1 - wall0), 1),
        "recorder_cpu_percent": round(100 * (cpu1 - cpu0) / (wall1 - wall0), 1),
        "recorder_exit": rc,
        "bag_bytes": sum(p.stat().st_size for p in bag.glob("*.mcap")),
        "bytes_per_message": round(
            sum(p.stat().st_size for p in bag.glob("*.mcap")) / max(1, sum(written.values())), 1
        ),
        "replay_published": replay["total"],
        "replay_lateness_ms": {k: round(v, 3) for k, v in replay["lateness_ms"].items()},
        "replay_play_s": replay["play_wall_s"],
        "replay_cpu_percent": replay["play_cpu_percent"],
    }
    print(json.dumps(result, indent=1))
    if not args.keep:
        for p in sorted(work.rglob("*"), reverse=True):
            p.unlink() if p.is_file() else p.rmdir()
        work.rmdir()
    else:
        print(f"bag: {bag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
