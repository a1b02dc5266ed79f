#!/usr/bin/env python3
"""The realtime graph against the floor of rclpy + Fast DDS, measured side by side in one run.

    .venv/bin/python scripts/bench_realtime.py                    # floor, graph 30 s, floor
    .venv/bin/python scripts/bench_realtime.py --seconds 20 --lockstep 10 --out runs/bench-rt
    .venv/bin/python scripts/bench_realtime.py --seconds 20 --floor-priority 50  # like for like

The floor is the graph's message pattern with nothing else: three processes (plant, controller,
recorder) exchanging pre-serialized CDR at 1 kHz through raw takes from a wait set, no executor,
no message objects, no physics (the lead's ``rclpy_floor.py``, re-implemented here so the
benchmark needs nothing outside the repo). It runs before and after the graph, each as long as
the graph; the graph is the main job's recorded run (:func:`slidercrank_bringup.runner.record_run`,
through ``scripts/soak.py``'s sampler and analysis). Printed: CPU per process (% of one core)
while the plant samples (the whole run beside it), the total and the ratio graph / floor, the
graph's split per thread (main, Fast DDS's ``dds.*``, other: the plant's loop), page faults per
second; per run p50 / p99 / p99.9 / max of the period and of sample -> command; the
p99 of sample -> command per 0.1 s window (how many windows above 2 and 5 ms); deadline misses
per 10 s and the ratio graph / floor; losses, how far the recorder fell behind, the load
average; optionally the lockstep rate. Targets (issues 11, 28): CPU <= 1.2 x floor, p50 <=
floor p50 + 1 ms, p99 <= 2 x floor p99 + 2 ms, misses <= 2 x floor's over the same duration, no
window above 5 ms while the floor's stay below 2 ms (a graph window above 5 ms beside a floor
whose own reached 2 ms is NOT JUDGED: too noisy a machine); one PASS / MISSED line each. The
machine may be shared: only the ratios of one run mean anything. ``--transport-like-floor``
runs the graph on the floor's middleware set-up (shared memory, synchronous writers): the
difference is what the graph's own transport costs.

``--thread-priority 0`` runs the graph's plant and controller at normal priority, as the floor
runs by default; ``--floor-priority 50`` runs the floor's plant and controller (and their Fast DDS
threads) under SCHED_FIFO 50 and its recorder at 40, as the graph runs. On a busy machine the
floor at normal priority misses most of its deadlines (docs/realtime.md), so only the second
compares like with like.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import struct
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
import soak

from slidercrank_bringup.runner import graph_env
from slidercrank_interface.realtime import FLOOR_QUIET_WINDOW_MS, window_target
from slidercrank_interface.ros_env import FASTDDS_PROFILES, PROFILES_ENV, PUBLICATION_MODE_ENV

FLOOR_ROLES = ("recorder", "controller", "plant")
QUANTILES = ("p50", "p99", "p99_9", "max")
WINDOW_KEYS = ("windows", "median", "max", "over_2ms", "over_5ms")


# --- the floor (one role per process) -----------------------------------------------------------
def _floor_role(role: str, seconds: float, priority: int = 0) -> dict[str, Any]:
    import rclpy
    from geometry_msgs.msg import PointStamped, WrenchStamped
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from slidercrank_interface.contract_qos import JOINT_NAMES, ROD_LOAD_FRAME, SENSOR_QOS
    from slidercrank_interface.realtime import raise_dds_threads, set_thread_priority
    from slidercrank_interface.ros_env import apply_isolation_defaults

    apply_isolation_defaults()
    rclpy.init()
    node = rclpy.create_node("floor_" + role, start_parameter_services=False)
    # As the graph's processes take theirs: the recorder 10 below the plant and the controller.
    if priority:
        priority = max(1, priority - 10) if role == "recorder" else priority
        if set_thread_priority(priority) is None:
            raise_dds_threads(priority)
    qos = SENSOR_QOS  # the graph's sensor and command writers' QoS (reliable, keep last)
    js = JointState(name=list(JOINT_NAMES), position=[0.1, 0.2], velocity=[0.3, 0.4])
    js.effort = [0.0, 1.0]
    wr = WrenchStamped()
    wr.header.frame_id = ROD_LOAD_FRAME
    js_b, wr_b, cmd_b = (bytearray(serialize_message(m)) for m in (js, wr, PointStamped()))

    def drain(sub: Any) -> list[bytes]:
        out = []
        with sub.handle:
            while (t := sub.handle.take_message(sub.msg_type, True)) is not None:
                out.append(t[0])
        return out

    def cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    result: dict[str, Any] = {"role": role}
    if role == "plant":
        pj = node.create_publisher(JointState, "js", qos)
        pw = node.create_publisher(WrenchStamped, "wr", qos)
        sc = node.create_subscription(PointStamped, "cmd", lambda m: None, qos, raw=True)
        t_wait = time.monotonic() + 20
        while time.monotonic() < t_wait and (
            pj.get_subscription_count() < 2 or pw.get_subscription_count() < 2
        ):
            time.sleep(0.05)
        time.sleep(1.0)
        raise_dds_threads(priority)  # (threads Fast DDS added while matching)
        ws = _rclpy.WaitSet(1, 0, 0, 0, 0, 0, node.context.handle)
        sent: dict[int, float] = {}
        lat: list[float] = []
        answered_k: list[int] = []  # the sample each latency is of
        sent_at = [0.0] * int(seconds * 1000)  # send time of each sample
        misses, k, n = 0, 0, int(seconds * 1000)
        t0, c0 = time.monotonic(), cpu()
        while k < n:
            deadline = t0 + (k + 1) * 1e-3
            while (rem := deadline - time.monotonic()) > 0:
                ws.clear_entities()
                ws.add_subscription(sc.handle)
                ws.wait(int(rem * 1e9))
                for m in drain(sc):
                    kk = struct.unpack_from("<I", m, 8)[0]
                    if kk in sent:
                        lat.append(time.monotonic() - sent.pop(kk))
                        answered_k.append(kk - 1)
            if -rem > 1e-3:
                misses += 1
            k += 1
            struct.pack_into("<iI", js_b, 4, 0, k)
            struct.pack_into("<iI", wr_b, 4, 0, k)
            sent[k] = sent_at[k - 1] = time.monotonic()
            pj.publish(bytes(js_b))
            pw.publish(bytes(wr_b))
        el, c = time.monotonic() - t0, cpu() - c0
        windows = soak.window_p99(np.array(answered_k, dtype=int), np.array(lat) * 1e3)
        result["window_p99_ms"] = soak.window_summary(windows)
        result["window_p99_series_ms"] = windows.round(3).tolist()
        result["latency_pct_ms"] = soak.pct(np.array(lat), 1e3)
        result["period_ms"] = soak.pct(np.diff(np.array(sent_at)), 1e3)
        lat.sort()

        def q(f: float) -> float:
            return 1e3 * lat[min(len(lat) - 1, int(f * len(lat)))] if lat else float("nan")

        result.update(
            rate_hz=n / el,
            cpu_percent=100 * c / el,
            deadline_misses=misses,
            samples=n,
            answered=len(lat),
            latency_ms={"p50": q(0.5), "p99": q(0.99), "max": q(1.0)},
        )
        time.sleep(0.5)
    else:
        if role == "controller":
            subs = [
                node.create_subscription(JointState, "js", lambda m: None, qos, raw=True),
                node.create_subscription(WrenchStamped, "wr", lambda m: None, qos, raw=True),
            ]
            pc = node.create_publisher(PointStamped, "cmd", qos)
        else:
            subs = [
                node.create_subscription(t, name, lambda m: None, qos, raw=True)
                for t, name in ((JointState, "js"), (WrenchStamped, "wr"), (PointStamped, "cmd"))
            ]
        ws = _rclpy.WaitSet(len(subs), 0, 0, 0, 0, 0, node.context.handle)
        pend: list[dict[int, bytes]] = [{}, {}]
        taken, first, last, c_first, c_last = 0, None, None, 0.0, 0.0
        end = time.monotonic() + seconds + 25
        while time.monotonic() < end:
            ws.clear_entities()
            for s in subs:
                ws.add_subscription(s.handle)
            ws.wait(100_000_000)
            got = 0
            for i, s in enumerate(subs):
                msgs = drain(s)
                got += len(msgs)
                taken += len(msgs)
                if role == "controller":
                    for m in msgs:
                        pend[i][struct.unpack_from("<I", m, 8)[0]] = m
            if got:
                if first is None:
                    first, c_first = time.monotonic(), cpu()
                last, c_last = time.monotonic(), cpu()
            elif last is not None and time.monotonic() - last > 2.0:
                break
            if role == "controller":
                for kk in sorted(set(pend[0]) & set(pend[1])):
                    pend[0].pop(kk)
                    pend[1].pop(kk)
                    struct.pack_into("<iI", cmd_b, 4, 0, kk)
                    pc.publish(bytes(cmd_b))
        span = (last - first) if first and last and last > first else float("nan")
        result.update(cpu_percent=100 * (c_last - c_first) / span, messages_taken=taken)
    node.destroy_node()
    rclpy.shutdown()
    return result


def run_floor(seconds: float, env: dict[str, str], priority: int = 0) -> dict[str, Any]:
    """The three floor roles as child processes; their figures.

    :param priority: 0: normal scheduling, as ``rclpy_floor.py`` runs; else the plant and
        controller roles (and their Fast DDS threads) under SCHED_FIFO at it, the recorder 10
        below, as the graph runs.
    """
    load0 = os.getloadavg()[0]
    procs = {
        r: subprocess.Popen(
            [
                sys.executable,
                __file__,
                "--floor-role",
                r,
                "--seconds",
                str(seconds),
                "--floor-priority",
                str(priority),
            ],
            env=env,
            stdout=subprocess.PIPE,
            text=True,
        )
        for r in FLOOR_ROLES
    }
    out: dict[str, Any] = {}
    for r, p in procs.items():
        try:
            so, _ = p.communicate(timeout=seconds + 60)
        except subprocess.TimeoutExpired:
            p.kill()
            so, _ = p.communicate()
        lines = [ln for ln in so.splitlines() if ln.startswith("{")]
        out[r] = json.loads(lines[-1]) if lines else {"role": r, "error": f"exit {p.returncode}"}
    pl = out["plant"]
    return {
        "errors": {r: out[r]["error"] for r in FLOOR_ROLES if "error" in out[r]},
        "cpu_percent": {r: out[r].get("cpu_percent", float("nan")) for r in FLOOR_ROLES},
        "cpu_percent_total": sum(out[r].get("cpu_percent", float("nan")) for r in FLOOR_ROLES),
        "latency_ms": pl.get("latency_ms", {}),
        "deadline_misses": pl.get("deadline_misses"),
        "samples": pl.get("samples"),
        "recorder_took": out["recorder"].get("messages_taken"),
        "load_average_1min": [load0, os.getloadavg()[0]],  # at its start and its end
        "latency_pct_ms": pl.get("latency_pct_ms", {}),
        "period_ms": pl.get("period_ms", {}),
        "window_p99_ms": pl.get("window_p99_ms", {}),
        "window_p99_series_ms": pl.get("window_p99_series_ms", []),
    }


# --- the report --------------------------------------------------------------------------------
def compare(floors: list[dict[str, Any]], graph: dict[str, Any]) -> dict[str, Any]:
    """Graph vs the mean of the floor runs: CPU per role and in total, latency, targets."""

    def mean(values: list[float]) -> float:
        return sum(values) / len(values)

    def finite_mean(values: list[float]) -> float:  # a floor role that failed gives no figure
        ok = [v for v in values if v == v]
        return mean(ok) if ok else float("nan")

    floor_cpu = {r: finite_mean([f["cpu_percent"][r] for f in floors]) for r in FLOOR_ROLES}
    floor_total = sum(floor_cpu.values())
    # While the plant samples, as the floor's roles count from their first message: the whole
    # run also holds the plant's start-up (imports, configuration: ~1-1.5 s of CPU here).
    graph_cpu = {r: graph["processes"][r]["cpu_percent_while_sampling"] for r in FLOOR_ROLES}
    graph_total = sum(graph_cpu.values())
    whole_run = {r: graph["processes"][r]["cpu_percent_mean"] for r in FLOOR_ROLES}
    f50 = mean([f["latency_ms"]["p50"] for f in floors])
    f99 = mean([f["latency_ms"]["p99"] for f in floors])
    # From the bag's send times (plant's sample, controller's command): independent of when the
    # recorder got them; the command's way back to the plant (~0.1 ms) is left out.
    lat = graph["latency"]["sample_sent_to_command_sent_ms"]
    received = graph["latency"]["sample_sent_to_command_received_ms"]
    own = graph["plant"]["own_command_latency_ms"]
    # Misses over the same duration: per 10 s of samples of each.
    floor_rate = [10_000 * f["deadline_misses"] / f["samples"] for f in floors]
    graph_rate = 10_000 * graph["plant"]["deadline_misses"] / graph["plant"]["samples_published"]
    windows = graph["timing"]["sample_to_command_window_p99_ms"]
    # Issue 28 item 6 compares like with like: a window of the graph above 5 ms counts only on a
    # machine where the floor's windows stay below 2 ms (both floor runs, each side of the graph).
    floor_window_max = max(f["window_p99_ms"].get("max", float("nan")) for f in floors)
    floor_quiet = floor_window_max < FLOOR_QUIET_WINDOW_MS
    return {
        "cpu_percent": {"floor": floor_cpu, "graph": graph_cpu},
        "cpu_total": {"floor": floor_total, "graph": graph_total},
        "cpu_ratio": graph_total / floor_total,
        "cpu_percent_whole_run": whole_run,
        "cpu_ratio_whole_run": sum(whole_run.values()) / floor_total,
        "thread_cpu_percent": {  # the graph's processes: main, dds.udp, dds.asyn, other ...
            r: graph["processes"][r].get("thread_cpu_percent_while_sampling", {})
            for r in FLOOR_ROLES
        },
        "page_faults_per_s": {
            r: graph["processes"][r].get("page_faults_per_s_while_sampling") for r in FLOOR_ROLES
        },
        "latency_ms": {
            "floor_p50": f50,
            "floor_p99": f99,
            "graph_p50": lat["p50"],
            "graph_p99": lat["p99"],
            "graph_max": lat["max"],
            "graph_received_by_recorder_p50": received["p50"],
            "graph_received_by_recorder_p99": received["p99"],
            "plant_own_p50_median": own["p50_median"],
            "plant_own_p99_median": own["p99_median"],
        },
        "targets": {
            "cpu <= 1.2 x floor (issue 23 item 2)": graph_total <= 1.2 * floor_total,
            "p50 <= floor p50 + 1 ms": lat["p50"] <= f50 + 1.0,
            "p99 <= 2 x floor p99 + 2 ms": lat["p99"] <= 2 * f99 + 2.0,
            "deadline misses <= 2 x floor over the same duration (issue 28 item 6)": (
                graph_rate <= 2 * mean(floor_rate)
            ),
            # None: not judged (a graph window above 5 ms while the floor's own windows reached
            # 2 ms: too noisy a machine to blame the graph).
            "no 0.1 s window with p99 > 5 ms while the floor's stay < 2 ms (issue 28 item 6)": (
                window_target(windows["over_5ms"], floor_window_max)
            ),
        },
        "windows_like_for_like": {
            "floor_window_max_ms": floor_window_max,
            "floor_quiet": floor_quiet,
            "graph_over_5ms": windows["over_5ms"],
            "floor_over_5ms": [f["window_p99_ms"].get("over_5ms") for f in floors],
            "graph_over_2ms": windows["over_2ms"],
            "floor_over_2ms": [f["window_p99_ms"].get("over_2ms") for f in floors],
        },
        "deadline_misses": {
            "floor": [f["deadline_misses"] for f in floors],
            "graph": graph["plant"]["deadline_misses"],
            "graph_samples": graph["plant"]["samples_published"],
            "floor_per_10s": floor_rate,
            "graph_per_10s": graph_rate,
            "ratio": graph_rate / mean(floor_rate) if mean(floor_rate) > 0 else float("inf"),
        },
        "lost": graph["lost_total"],
        "recorder_max_lag_s": graph.get("recorder_max_lag_s"),
        "statistics": {  # per run: p50 / p99 / p99.9 / max
            "period_ms": {
                "floor": [f["period_ms"] for f in floors],
                "graph": graph["timing"]["period_ms"],
            },
            "sample_to_command_ms": {
                "floor": [f["latency_pct_ms"] for f in floors],
                "graph": graph["latency"]["sample_sent_to_next_command_sent_ms"],
            },
        },
        "window_p99_ms": {  # per 0.1 s window
            "floor": [f["window_p99_ms"] for f in floors],
            "graph": graph["timing"]["sample_to_command_window_p99_ms"],
        },
    }


def _row(*cells: object) -> str:
    return "| " + " | ".join(f"{c:.2f}" if isinstance(c, float) else str(c) for c in cells) + " |"


def print_report(cmp: dict[str, Any], floors: list[dict[str, Any]], lockstep: Any) -> None:
    for i, f in enumerate(floors):
        for role, error in (f.get("errors") or {}).items():
            print(f"floor run {i + 1}: the {role} role failed ({error}): its figures left out")
    c = cmp["cpu_percent"]
    print("\n| process | floor CPU [% of a core] | graph CPU | graph / floor |")
    print("|---|---|---|---|")
    for r in FLOOR_ROLES:
        print(_row(r, c["floor"][r], c["graph"][r], c["graph"][r] / c["floor"][r]))
    t = cmp["cpu_total"]
    print(_row("**total**", t["floor"], t["graph"], cmp["cpu_ratio"]))
    w = cmp["cpu_percent_whole_run"]
    print(
        "(graph CPU while the plant samples; over the whole run, start-up included: "
        + ", ".join(f"{r} {w[r]:.2f}" for r in FLOOR_ROLES)
        + f", ratio {cmp['cpu_ratio_whole_run']:.2f})"
    )
    for r, split in cmp["thread_cpu_percent"].items():
        if split:
            print(
                f"graph {r} per thread while sampling: "
                + ", ".join(f"{k} {v:.1f}" for k, v in split.items() if v >= 0.1)
            )
    pf = cmp["page_faults_per_s"]
    print("graph page faults per s while sampling: " + ", ".join(f"{r} {pf[r]:.1f}" for r in pf))
    lat = cmp["latency_ms"]
    print("\n| sample -> answer [ms] | p50 | p99 |")
    print("|---|---|---|")
    for i, f in enumerate(floors):
        print(
            _row(
                f"floor run {i + 1} (at the plant)", f["latency_ms"]["p50"], f["latency_ms"]["p99"]
            )
        )
    print(_row("graph (sample sent -> command sent, bag)", lat["graph_p50"], lat["graph_p99"]))
    print(
        _row(
            "graph (sample sent -> command received by the recorder)",
            lat["graph_received_by_recorder_p50"],
            lat["graph_received_by_recorder_p99"],
        )
    )
    print(
        _row(
            "graph, plant's own (median of 0.1 s windows)",
            lat["plant_own_p50_median"],
            lat["plant_own_p99_median"],
        )
    )
    st = cmp["statistics"]
    print("\n| per run [ms] | p50 | p99 | p99.9 | max |")
    print("|---|---|---|---|---|")
    for name, key in (("period", "period_ms"), ("sample -> command", "sample_to_command_ms")):
        for i, f in enumerate(st[key]["floor"]):
            print(_row(f"{name}, floor run {i + 1}", *(f.get(q) for q in QUANTILES)))
        print(_row(f"{name}, graph", *(st[key]["graph"].get(q) for q in QUANTILES)))
    print(
        "(graph sample -> command: each sample to the first command answering it or a newer "
        "one, from the bag's send times)"
    )
    wp = cmp["window_p99_ms"]
    print(
        "\n| sample -> command p99 per 0.1 s window [ms] | windows | median | max | > 2 ms "
        "| > 5 ms |"
    )
    print("|---|---|---|---|---|---|")
    for i, f in enumerate(wp["floor"]):
        print(_row(f"floor run {i + 1}", *(f.get(q) for q in WINDOW_KEYS)))
    print(_row("graph", *(wp["graph"].get(q) for q in WINDOW_KEYS)))
    d = cmp["deadline_misses"]
    print(
        f"\ndeadline misses (> 1 ms late): floor {d['floor']} of {floors[0]['samples']}, "
        f"graph {d['graph']} of {d['graph_samples']} (per 10 s: floor "
        f"{', '.join(f'{r:.1f}' for r in d['floor_per_10s'])}, graph {d['graph_per_10s']:.1f}; "
        f"graph / floor {d['ratio']:.2f}); graph lost {cmp['lost']}, recorder at most "
        f"{cmp['recorder_max_lag_s']} s behind"
    )
    la = cmp.get("load_average_1min") or {}
    if la:
        print(
            f"load average (1 min) during the graph: mean {la['mean']:.2f}, max {la['max']:.2f}; "
            "at the floor runs' start and end: "
            + ", ".join(f"{a:.2f}-{b:.2f}" for a, b in (f["load_average_1min"] for f in floors))
        )
    prio = cmp.get("floor_priority") or 0
    how = f"SCHED_FIFO {prio} (recorder {max(1, prio - 10)})" if prio else "normal"
    print(f"floor scheduling: {how} (rclpy_floor.py: normal)")
    if cmp.get("transport_like_floor"):
        print("graph transport: the floor's (--transport-like-floor: shared memory, synchronous)")
    if cmp.get("plant_synchronous"):
        print("graph transport: the plant's writers synchronous (--plant-synchronous)")
    ll = cmp["windows_like_for_like"]
    print(
        f"windows like for like: floor's worst window {ll['floor_window_max_ms']:.2f} ms "
        f"({'below' if ll['floor_quiet'] else 'NOT below'} {FLOOR_QUIET_WINDOW_MS:g} ms); windows "
        f"> 5 ms: graph {ll['graph_over_5ms']}, floor {ll['floor_over_5ms']}; > 2 ms: graph "
        f"{ll['graph_over_2ms']}, floor {ll['floor_over_2ms']}"
    )
    for name, ok in cmp["targets"].items():
        verdict = "PASS" if ok else "MISSED"
        if ok is None:
            verdict = (
                f"NOT JUDGED (the graph had {ll['graph_over_5ms']} windows above 5 ms, but "
                f"the floor's reached {ll['floor_window_max_ms']:.2f} ms: the machine was too "
                "noisy for this target; re-run on a quieter one)"
            )
        print(f"{verdict}: {name}")
    if lockstep is not None:
        print(f"lockstep: {lockstep:.2f} simulated s per wall s")


def main(argv: list[str] | None = None) -> int:
    """Floor, graph, floor (and a lockstep run); print and write the comparison."""
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--seconds", type=float, default=30.0, help="realtime graph run [s] (30)")
    ap.add_argument(
        "--floor-seconds", type=float, default=None, help="each floor run [s] (as --seconds)"
    )
    ap.add_argument("--graph", type=Path, default=None, help="graph file (the default graph)")
    ap.add_argument("--keep-bags", action="store_true", help="keep the graph runs' bags")
    ap.add_argument("--lockstep", type=float, default=0.0, help="a lockstep run too [s] (0)")
    ap.add_argument("--out", type=Path, default=None, help="(runs/bench-realtime-<date-time>)")
    ap.add_argument(
        "--thread-priority",
        type=int,
        default=None,
        help="plant and controller thread_priority (default: the graph file's; 0 = normal)",
    )
    ap.add_argument(
        "--floor-priority",
        type=int,
        default=0,
        help="SCHED_FIFO priority of the floor's plant and controller (recorder 10 below), as "
        "the graph's; 0 = normal scheduling, as rclpy_floor.py runs (0)",
    )
    ap.add_argument(
        "--transport-like-floor",
        action="store_true",
        help="run the graph with the floor's middleware set-up (every process on the project's "
        "default profile: shared memory, synchronous writers) instead of its own (recorder and "
        "controller on UDP, the plant's asynchronous writers): what the transport costs",
    )
    ap.add_argument(
        "--plant-synchronous",
        action="store_true",
        help="run the graph's plant with synchronous writers (RMW_FASTRTPS_PUBLICATION_MODE="
        "SYNCHRONOUS: no asynchronous sender thread), the rest of its transport as its own",
    )
    ap.add_argument("--floor-role", choices=FLOOR_ROLES, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.floor_role:
        result = _floor_role(args.floor_role, args.seconds, args.floor_priority)
        print(json.dumps(result), flush=True)
        return 0
    out = args.out or Path("runs") / datetime.now().strftime("bench-realtime-%Y%m%d-%H%M%S")
    out.mkdir(parents=True, exist_ok=True)
    env = graph_env(None)
    graph_env_ = dict(env)
    if args.transport_like_floor:
        # A copy of the project's profile under another name: no process then swaps it for its
        # own (ros_env.use_recorder_profiles / use_plant_profiles leave a user's file alone).
        copy = out / "fastdds_profiles_like_floor.xml"
        copy.write_bytes(FASTDDS_PROFILES.read_bytes())
        graph_env_[PROFILES_ENV] = str(copy.resolve())
    if args.plant_synchronous:  # (ros_env.use_plant_profiles leaves a mode set by the user)
        graph_env_[PUBLICATION_MODE_ENV] = "SYNCHRONOUS"
    graph_file = args.graph or soak.DEFAULT_GRAPH
    if args.floor_seconds is None:
        args.floor_seconds = args.seconds
    if args.thread_priority is not None:  # the graph file with that priority for both
        doc = yaml.safe_load(graph_file.read_text(encoding="utf-8"))
        for key in ("plant", "controller"):
            entry = doc["nodes"][key]
            entry["parameters"] = {**(entry.get("parameters") or {}),
                                   "thread_priority": args.thread_priority}  # fmt: skip
        graph_file = out / "graph.yaml"  # (its parameter files are pkg:// paths)
        graph_file.write_text(yaml.safe_dump(doc), encoding="utf-8")
    soak_args = argparse.Namespace(
        graph=graph_file,
        plant_param=[],
        progress=False,
        delete_bags=not args.keep_bags,
        live=False,  # the soak's options this benchmark does not use
        live_stall=None,
    )
    floors = []
    print(f"bench: floor {args.floor_seconds:g} s", flush=True)
    floors.append(run_floor(args.floor_seconds, env, args.floor_priority))
    graph = soak.run_one(soak_args, out, False, args.seconds, graph_env_)
    print(f"bench: floor {args.floor_seconds:g} s", flush=True)
    floors.append(run_floor(args.floor_seconds, env, args.floor_priority))
    lockstep = None
    if args.lockstep > 0:
        lock = soak.run_one(soak_args, out, True, args.lockstep, env)
        lockstep = lock["simulated_s_per_wall_s"]
    cmp = compare(floors, graph)
    cmp["lockstep_simulated_s_per_wall_s"] = lockstep
    cmp["load_average_1min"] = graph["load_average_1min"]
    cmp["thread_priority"] = args.thread_priority
    cmp["floor_priority"] = args.floor_priority
    cmp["transport_like_floor"] = args.transport_like_floor
    cmp["plant_synchronous"] = args.plant_synchronous
    print_report(cmp, floors, lockstep)
    (out / "bench.json").write_text(
        json.dumps({"floors": floors, "graph": graph, "comparison": cmp}, indent=1),
        encoding="utf-8",
    )
    print(f"\nbench: wrote {out / 'bench.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
