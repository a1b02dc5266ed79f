#!/usr/bin/env python3
"""CPU cost of the live view at the graph's message pattern, without the graph around it.

    .venv/bin/python scripts/bench_live.py                 # 20 s per phase, thinning 1 in 5
    .venv/bin/python scripts/bench_live.py --seconds 10 --thin 1

One process feeds a :class:`~slidercrank_bag.live.LiveView` what the recorder hands it at
1 kHz: per millisecond a JointState, a WrenchStamped, an ActuatorCommand and a /clock (real CDR
of the graph's sizes), plant and controller status at 10 Hz, a turning point at ~4 Hz and
diagnostics at 2 Hz, paced to absolute 1 ms deadlines. Phases, alternating (A B C A B C ...):

- A: the same loop, offers to a no-op (the pacing's own cost, subtracted);
- B: the view, no client connected;
- C: the view with the node Foxglove client of tests/live_client subscribed to every topic;
- D (``--stall``): the same client stops reading after 1 s (frames dropped for it, counted).

The figure is this process's CPU time (all threads: the SDK's server runs in its own) per wall
second, in % of one core, minus phase A; the client's CPU is read from /proc and shown apart.
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_bag.live import LiveView
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, PlantStatus, TurningPoint

CLIENT = Path(__file__).resolve().parents[1] / "tests" / "live_client" / "client.mjs"
NS = "/slidercrank"
CLK_TCK = os.sysconf("SC_CLK_TCK")


def messages() -> dict[str, tuple[str, bytes, int]]:
    """topic: (type, CDR bytes, period in ms)."""
    js = JointState(name=["crank_joint", "piston_joint"], position=[1.0, 0.01])
    js.velocity, js.effort = [2.0, 0.02], [0.0, 0.5]
    js.header.stamp = Time(sec=12, nanosec=345_000_000)
    rod = WrenchStamped()
    rod.header.frame_id = "piston_pin"
    diag = DiagnosticArray(
        status=[
            DiagnosticStatus(
                name="/slidercrank/recorder: recording",
                values=[KeyValue(key=f"/slidercrank/topic{i}/received", value="123456")
                        for i in range(30)],
            )
        ]
    )  # fmt: skip
    return {
        f"{NS}/joint_states": ("sensor_msgs/msg/JointState", serialize_message(js), 1),
        f"{NS}/rod_load": ("geometry_msgs/msg/WrenchStamped", serialize_message(rod), 1),
        f"{NS}/actuator_command": (
            "slidercrank_msgs/msg/ActuatorCommand",
            serialize_message(ActuatorCommand()),
            1,
        ),
        "/clock": ("rosgraph_msgs/msg/Clock", serialize_message(Clock()), 1),
        f"{NS}/plant_status": (
            "slidercrank_msgs/msg/PlantStatus",
            serialize_message(PlantStatus(clock_mode="realtime")),
            100,
        ),
        f"{NS}/controller_status": (
            "slidercrank_msgs/msg/ControllerStatus",
            serialize_message(ControllerStatus(law="act_and_wait")),
            100,
        ),
        f"{NS}/turning_point": (
            "slidercrank_msgs/msg/TurningPoint",
            serialize_message(TurningPoint()),
            250,
        ),
        "/diagnostics": ("diagnostic_msgs/msg/DiagnosticArray", serialize_message(diag), 500),
    }


def proc_cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK_TCK


def feed(
    offer: Callable[[str, bytes, int], None],
    msgs: dict[str, tuple[str, bytes, int]],
    seconds: float,
) -> tuple[float, int]:
    """Offer the pattern for ``seconds``; return (CPU s of this process per wall s, offers)."""
    plan = [(topic, data, period) for topic, (_, data, period) in msgs.items()]
    n = int(seconds * 1000)
    offers = 0
    t0, c0 = time.monotonic(), time.process_time()
    for k in range(n):
        deadline = t0 + (k + 1) * 1e-3
        now_ns = time.time_ns()
        for topic, data, period in plan:
            if k % period == 0:
                offer(topic, data, now_ns)
                offers += 1
        delay = deadline - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    wall = time.monotonic() - t0
    return (time.process_time() - c0) / wall, offers


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="per phase (20)")
    parser.add_argument("--rounds", type=int, default=2, help="A B C rounds (2)")
    parser.add_argument("--thin", type=int, default=5, help="1 kHz topics: 1 in n (5)")
    parser.add_argument(
        "--stall", action="store_true", help="phase D: the client stops reading after 1 s"
    )
    args = parser.parse_args(argv)
    msgs = messages()
    view = LiveView(port=0, thin=args.thin).start()
    for topic, (type_name, _, _) in msgs.items():
        view.add_topic(topic, type_name)
    client = None
    rows: dict[str, list[float]] = {"A": [], "B": [], "C": [], "D": [], "client": []}
    stalled_dropped: list[int] = []
    try:
        for _ in range(args.rounds):
            rows["A"].append(feed(lambda *a: None, msgs, args.seconds)[0])
            rows["B"].append(feed(view.offer, msgs, args.seconds)[0])
            for key, extra in [("C", []), *([("D", ["--stall", "1"])] if args.stall else [])]:
                client = subprocess.Popen(
                    ["node", str(CLIENT), "--url", view.url, "--duration", "86400", *extra],
                    stdout=subprocess.PIPE,
                    text=True,
                )
                while view.stats()["clients"] != 1 or sum(
                    len(c) for c in view._subscribers.values()
                ) < len(msgs):
                    time.sleep(0.05)  # a benchmark, not a test: wait for the subscriptions
                c0, t0 = proc_cpu_s(client.pid), time.monotonic()
                cpu, offers = feed(view.offer, msgs, args.seconds)
                rows[key].append(cpu)
                if key == "C":
                    rows["client"].append((proc_cpu_s(client.pid) - c0) / (time.monotonic() - t0))
                else:
                    stalled_dropped.append(view.stats()["dropped"] - sum(stalled_dropped))
                client.terminate()
                out, _ = client.communicate(timeout=10)
                client = None
                while view.stats()["clients"]:
                    time.sleep(0.05)  # until the server has seen it go
        s = view.stats()
    finally:
        if client is not None:
            client.kill()
        view.close()
    a = statistics.mean(rows["A"])
    print(f"pattern: {offers / args.seconds:.0f} messages/s offered, 1 kHz topics 1 in {args.thin}")
    print(f"A pacing loop alone            {100 * a:6.2f} % of a core  {_each(rows['A'])}")
    phases = [("B", "view, no client"), ("C", "view + 1 client (all topics)")]
    phases += [("D", "view + 1 client, stalls")] if args.stall else []
    for key, what in phases:
        extra = [100 * (x - a) for x in rows[key]]
        print(f"{key} {what:<28} {statistics.mean(extra):6.2f} % of a core above A  "
              f"({', '.join(f'{x:.2f}' for x in extra)})")  # fmt: skip
    if args.stall:
        print(f"  dropped for the stalled client per phase D: {stalled_dropped}")
    client_pct = [100 * x for x in rows["client"]]
    print(f"  the node client itself        {statistics.mean(client_pct):6.2f} % of a core")
    seen = re.sub(r"\s+", " ", out.strip())[:400]
    print(f"  last client saw: {seen}")
    print(f"  view: forwarded {s['forwarded']} of {s['offered']}, dropped for slow clients "
          f"{s['dropped']}, errors {s['errors']}")  # fmt: skip
    return 0


def _each(xs: list[float]) -> str:
    return "(" + ", ".join(f"{100 * x:.2f}" for x in xs) + ")"


if __name__ == "__main__":
    sys.exit(main())
