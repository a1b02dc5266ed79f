#!/usr/bin/env python3
"""Benchmark of the recorder: CPU against the floor, losses, a stalled recorder, replay.

One publisher process plays the plant and the controller on the wire: pre-serialized JointState +
WrenchStamped + ActuatorCommand as ``bytes`` at ``--rate`` Hz each, at absolute deadlines, with
the contract's QoS (``interface.SENSOR_QOS`` / ``COMMAND_QOS``). Two recorders take the same
stream at the same time: ``slidercrank-record`` and the floor's recorder role (raw takes from a
wait set, no executor, nothing kept: ``/work/shared/tools/rclpy_floor.py``, re-implemented here
so the script runs on a fresh clone). Prints one JSON object::

    .venv/bin/python scripts/bench_recorder.py --rate 1000 --duration 10
    .venv/bin/python scripts/bench_recorder.py --duration 12 --stall 3 --no-replay
    .venv/bin/python scripts/bench_recorder.py --duration 20 --stall 12 --no-replay  # past margin

CPU is each process's user + system time from /proc over the publishing window, in % of one core;
``recorder_over_floor`` is the ratio (same run, same messages). ``--stall S`` sends SIGSTOP to
``slidercrank-record`` a third into the run and SIGCONT S seconds later: the publisher's own
timing (period jitter, lateness behind its deadlines, longest ``publish`` call) is printed for
the samples sent before, during and after the stall, with the recorder's loss and largest
backlog. Resident memory (VmHWM, the peak) of the publisher and both recorders is printed too.
The publisher runs under ``SCHED_FIFO`` at the plant's ``thread_priority`` (50) as the plant does
in realtime (``--publisher-priority 0``: normal scheduling, where the ``SCHED_FIFO`` 40 recorder
catching up takes the CPU from it); ``--recorder-priority`` sets the recorder's. Its Fast DDS
profile is the realtime plant's (asynchronous writers); ``--publisher-clock lockstep`` gives it
the lockstep plant's (synchronous writers) for an A/B.
Runs on a private ROS domain with localhost discovery.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_interface.cli_args import ArgumentParser, number
from slidercrank_interface.realtime import DEFAULT_THREAD_PRIORITY, PRIORITY_MAX
from slidercrank_plant.plant_config import CLOCK_MODES

TOPICS = ("/bench/joint_states", "/bench/rod_load", "/bench/actuator_command")
COUNTS = ("written", "dropped", "gaps", "max_lag_s", "max_backlog")


def proc_cpu(pid: int) -> float:
    """User + system CPU seconds of a process."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def proc_mem_mb(pid: int, key: str = "VmHWM") -> float:
    """A memory figure of /proc/<pid>/status (VmHWM: peak resident set) [MiB]."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024
    return float("nan")


# --- roles (child processes) -------------------------------------------------------------------
def _types() -> tuple[type, type, type]:
    from geometry_msgs.msg import WrenchStamped
    from sensor_msgs.msg import JointState

    from slidercrank_msgs.msg import ActuatorCommand

    return JointState, WrenchStamped, ActuatorCommand


def publisher_role(rate: float, duration: float, out: Path, priority: int, clock: str) -> None:
    """Publish the three topics at absolute deadlines; dump the timing of every period.

    At ``priority`` > 0 the publishing thread and Fast DDS's threads run under ``SCHED_FIFO``
    as the plant's do in a realtime run (its ``thread_priority``); refused: normal scheduling.
    The process takes the Fast DDS profile a plant of clock mode ``clock`` takes
    (:func:`slidercrank_interface.ros_env.use_plant_profiles`).
    """
    import numpy as np
    import rclpy
    from rclpy.duration import Duration
    from rclpy.serialization import serialize_message

    from slidercrank_interface import contract_qos as itf
    from slidercrank_interface.realtime import raise_dds_threads, set_thread_priority
    from slidercrank_interface.ros_env import use_plant_profiles

    use_plant_profiles(clock)  # before rclpy.init, as the plant's main does
    rclpy.init()
    node = rclpy.create_node("bench_publisher", start_parameter_services=False)
    types = _types()
    qos = (itf.SENSOR_QOS, itf.SENSOR_QOS, itf.COMMAND_QOS)
    pubs = [node.create_publisher(t, n, q) for t, n, q in zip(types, TOPICS, qos, strict=True)]
    js = types[0](name=["crank_joint", "piston_joint"], position=[0.1, 0.2], velocity=[0.3, 0.4])
    js.effort = [0.0, 1.0]
    blobs = [bytearray(serialize_message(m)) for m in (js, types[1](), types[2]())]
    deadline = time.monotonic() + 60
    while any(p.get_subscription_count() < 2 for p in pubs) and time.monotonic() < deadline:
        time.sleep(0.02)
    if priority and set_thread_priority(priority) is None:
        raise_dds_threads(priority)  # after matching: the plant does it again then too
    else:
        priority = 0
    print("ready", flush=True)
    n = int(rate * duration)
    period = 1.0 / rate
    sched = np.empty(n)
    sent = np.empty(n)
    took = np.empty(n)
    cpu = np.empty(n)
    t0 = time.monotonic() + 0.2
    for k in range(n):
        due = t0 + k * period
        if (left := due - time.monotonic()) > 0:
            time.sleep(left)
        start = time.monotonic()
        stamp = time.time_ns()
        for blob in blobs:
            struct.pack_into("<iI", blob, 4, stamp // 1_000_000_000, stamp % 1_000_000_000)
        for pub, blob in zip(pubs, blobs, strict=True):
            pub.publish(bytes(blob))
        end = time.monotonic()
        sched[k], sent[k], took[k], cpu[k] = due, start, end - start, time.process_time()
    np.savez(out, sched=sched, sent=sent, took=took, cpu=cpu)
    for p in pubs:
        p.wait_for_all_acked(Duration(seconds=30))
    print(json.dumps({"rss_peak_mb": proc_mem_mb(os.getpid()), "priority": priority}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def floor_role(seconds: float) -> None:
    """The floor's recorder: raw takes of every topic from one wait set, nothing kept."""
    import rclpy
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("bench_floor_recorder", start_parameter_services=False)
    qos = QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST
    )
    subs = [
        node.create_subscription(t, n, lambda m: None, qos, raw=True)
        for t, n in zip(_types(), TOPICS, strict=True)
    ]
    ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, node.context.handle)
    taken = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end and rclpy.ok():  # (SIGINT shuts the context down)
        ws.clear_entities()
        for s in subs:
            ws.add_subscription(s.handle)
        ws.wait(100_000_000)
        for s in subs:
            with s.handle:
                while s.handle.take_message(s.msg_type, True) is not None:
                    taken += 1
    print(json.dumps({"taken": taken, "rss_peak_mb": proc_mem_mb(os.getpid())}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


# --- analysis ----------------------------------------------------------------------------------
def timing(npz: Path, windows: dict[str, tuple[float, float]], period: float) -> dict:
    """Publisher timing per window of send times: jitter, lateness, longest publish call [ms]."""
    import numpy as np

    d = np.load(npz)
    out = {}
    for name, (a, b) in windows.items():
        m = (d["sent"] >= a) & (d["sent"] < b)
        if m.sum() < 2:
            continue
        sent = d["sent"][m]
        jit = np.abs(np.diff(sent) - period) * 1e3
        late = (sent - d["sched"][m]) * 1e3
        cpu = d["cpu"][m]
        out[name] = {
            "samples": int(m.sum()),
            "process_cpu_us_per_sample": round(float((cpu[-1] - cpu[0]) / (m.sum() - 1) * 1e6), 1),
            "rate_hz": round(float((m.sum() - 1) / (sent[-1] - sent[0])), 2),
            "jitter_ms_p50_p99_max": [round(float(np.percentile(jit, q)), 3) for q in (50, 99)]
            + [round(float(jit.max()), 3)],
            "late_ms_p99_max": [
                round(float(np.percentile(late, 99)), 3), round(float(late.max()), 3)
            ],
            "publish_call_ms_p99_max": [
                round(float(np.percentile(d["took"][m], 99) * 1e3), 3),
                round(float(d["took"][m].max() * 1e3), 3),
            ],
        }  # fmt: skip
    return out


def main() -> int:
    parser = ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--rate",
        type=number(0.0, 1.0e5, min_inclusive=False, unit="Hz"),
        default=1000.0,
        help="per topic [Hz]",
    )
    parser.add_argument(
        "--duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=10.0,
        help="[s]",
    )
    parser.add_argument(
        "--stall", type=number(0.0, 1.0e6, unit="s"), default=0.0, help="SIGSTOP the recorder [s]"
    )
    parser.add_argument(
        "--recorder-transports", help="FASTDDS_BUILTIN_TRANSPORTS of the recorder only"
    )
    parser.add_argument(
        "--publisher-priority",
        type=number(0, PRIORITY_MAX, integer=True),
        default=DEFAULT_THREAD_PRIORITY,
        help="SCHED_FIFO priority of the publisher (the plant's thread_priority; 0 = normal)",
    )
    parser.add_argument(
        "--recorder-priority",
        type=number(0, PRIORITY_MAX, integer=True),
        help="the recorder's thread_priority parameter (default: its own default)",
    )
    parser.add_argument(
        "--publisher-clock",
        choices=CLOCK_MODES,
        default="realtime",
        help="publish with the Fast DDS profile of a plant of this clock mode (lockstep: "
        "synchronous writers, the realtime plant's before issue 17's remedy)",
    )
    parser.add_argument("--no-replay", action="store_true", help="skip the replay part")
    parser.add_argument("--keep", action="store_true", help="keep the bag (path printed)")
    parser.add_argument("--role", help=argparse.SUPPRESS)
    parser.add_argument("--npz", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.role == "publisher":
        publisher_role(
            args.rate, args.duration, args.npz, int(args.publisher_priority), args.publisher_clock
        )
        return 0
    if args.role == "floor":
        floor_role(args.duration)
        return 0
    from slidercrank_bag.metadata import read_metadata_yaml
    from slidercrank_interface.ros_env import isolated_env

    env = isolated_env()
    work = Path(tempfile.mkdtemp(prefix="bench_recorder_"))
    bag = work / "bag"
    logs = {k: open(work / f"{k}.log", "w+") for k in ("recorder", "floor", "publisher")}  # noqa: SIM115
    me = [sys.executable, __file__, "--rate", str(args.rate)]
    rec_env = dict(env)
    if args.recorder_transports:  # e.g. UDPv4: the recorder's participant without shared memory
        rec_env["FASTDDS_BUILTIN_TRANSPORTS"] = args.recorder_transports
    rec_cmd = [sys.executable, "-m", "slidercrank_bag.recorder_node", "-o", str(bag), *TOPICS]
    if args.recorder_priority is not None:
        rec_cmd += ["--ros-args", "-p", f"thread_priority:={args.recorder_priority}"]
    rec = subprocess.Popen(
        rec_cmd,
        stdout=logs["recorder"], stderr=subprocess.STDOUT, env=rec_env,
    )  # fmt: skip
    floor = subprocess.Popen(
        [*me, "--role", "floor", "--duration", str(args.duration + args.stall + 90)],
        stdout=logs["floor"], stderr=subprocess.STDOUT, env=env,
    )  # fmt: skip
    npz = work / "publisher.npz"
    pub = subprocess.Popen(
        [*me, "--role", "publisher", "--duration", str(args.duration), "--npz", str(npz),
         "--publisher-priority", str(args.publisher_priority),
         "--publisher-clock", args.publisher_clock],
        stdout=logs["publisher"], stderr=subprocess.STDOUT, env=env,
    )  # fmt: skip
    procs = (rec, floor, pub)
    try:
        deadline = time.monotonic() + 90
        while "ready" not in Path(logs["publisher"].name).read_text():
            if time.monotonic() > deadline or any(p.poll() is not None for p in procs):
                print("the recorders did not subscribe", file=sys.stderr)
                return 1
            time.sleep(0.02)
        c0 = {"recorder": proc_cpu(rec.pid), "floor": proc_cpu(floor.pid)}
        wall0 = time.monotonic()
        windows = {}
        if args.stall > 0:
            t_stop = wall0 + args.duration / 3
            time.sleep(max(0.0, t_stop - time.monotonic()))
            rec.send_signal(signal.SIGSTOP)
            t_stop = time.monotonic()
            time.sleep(args.stall)
            rec.send_signal(signal.SIGCONT)
            t_cont = time.monotonic()
            windows = {
                "before_stall": (wall0, t_stop),
                "during_stall": (t_stop, t_cont),
                "stall_first_half": (t_stop, (t_stop + t_cont) / 2),
                "stall_second_half": ((t_stop + t_cont) / 2, t_cont),
                "after_stall": (t_cont, float("inf")),
            }
        pub.wait(timeout=args.duration * 3 + 120)
        wall1 = time.monotonic()
        c1 = {"recorder": proc_cpu(rec.pid), "floor": proc_cpu(floor.pid)}
        mem = {"recorder": proc_mem_mb(rec.pid), "floor": proc_mem_mb(floor.pid)}
        rec.send_signal(signal.SIGINT)
        rc = rec.wait(timeout=120)
        floor.send_signal(signal.SIGINT)
        floor.wait(timeout=30)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
        for f in logs.values():
            f.close()
    pub_out = json.loads(Path(logs["publisher"].name).read_text().splitlines()[-1])
    meta = read_metadata_yaml(bag)
    summary = json.loads(meta["custom_data"]["slidercrank.recorder_summary"])
    n = int(args.rate * args.duration)
    cpu = {k: round(100 * (c1[k] - c0[k]) / (wall1 - wall0), 1) for k in c0}
    result = {
        "rate_hz_per_topic": args.rate,
        "duration_s": args.duration,
        "published_per_topic": n,
        "lost": {t["topic"]: n - t["written"] for t in summary["topics"]},
        "recorder_counts": {t["topic"]: {k: t.get(k) for k in COUNTS} for t in summary["topics"]},
        "cpu_percent": cpu,
        "recorder_over_floor": round(cpu["recorder"] / cpu["floor"], 2) if cpu["floor"] else None,
        "rss_peak_mb": {
            **{k: round(v, 1) for k, v in mem.items()},
            "publisher": round(pub_out["rss_peak_mb"], 1),
        },
        "publisher_priority": pub_out["priority"],
        "publisher_clock": args.publisher_clock,
        "recorder_exit": rc,
        "bag_bytes": sum(p.stat().st_size for p in bag.glob("*.mcap")),
        "publisher_timing": timing(npz, windows or {"all": (0.0, float("inf"))}, 1 / args.rate),
    }
    if args.stall > 0:
        result["stall_s"] = args.stall
    if not args.no_replay:
        play = subprocess.run(
            [sys.executable, "-m", "slidercrank_bag.replay_node", str(bag)],
            capture_output=True, text=True, timeout=args.duration * 3 + 60, check=True, env=env,
        )  # fmt: skip
        replay = json.loads(play.stdout[play.stdout.index("{") :])
        result.update(
            replay_published=replay["total"],
            replay_lateness_ms={k: round(v, 3) for k, v in replay["lateness_ms"].items()},
            replay_cpu_percent=replay["play_cpu_percent"],
        )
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
