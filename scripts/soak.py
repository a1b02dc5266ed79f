#!/usr/bin/env python3
"""Soak: the full graph (plant, controller, recorder) for a long run in realtime, then in
lockstep; what was lost, the loop timing, CPU and memory of each process, bag growth.

    .venv/bin/python scripts/soak.py                          # 600 s realtime + 60 s lockstep
    .venv/bin/python scripts/soak.py --realtime 30 --lockstep 10 --out runs/soak-short
    .venv/bin/python scripts/soak.py --plant-param command_timeout=0.5
    .venv/bin/python scripts/soak.py --realtime 30 --lockstep 0 --live            # + live view
    .venv/bin/python scripts/soak.py --realtime 30 --lockstep 0 --live --live-stall 2

``--live``: the recorder also serves the live view (slidercrank_bag.live) and a Foxglove
WebSocket client (tests/live_client, node) watches every topic for the whole run, so the view's
cost is in the recorder's CPU figure and the client's is reported as a process of its own;
``--live-stall S``: that client stops reading S seconds after its first message (a stalled viewer).

Durations are mechanism time (the runner stops after that many seconds of samples). Each run is
the main job's :func:`slidercrank_bringup.runner.record_run` with the graph file's nodes; once a
second the processes are sampled from ``/proc`` (CPU time, resident memory), with the bag's size
and the load average. Afterwards the bag is read and compared with the publishers' own counters:

- published vs recorded per topic: ``plant_status.samples_published`` (joint_states, rod_load,
  /clock), ``controller_status.commands_sent`` (actuator_command, by sequence number),
  ``controller_status.turning_points``, the plant's status schedule (the report's count,
  ``slidercrank_analysis.analysis.topic_counts``); the recorder's own drop and
  sequence-gap counts as a second opinion, and the largest backlog it had per topic (messages
  and seconds: how much of its margin ``interface.RECORDER_MARGIN_S`` was in use);
- plant: achieved rate, deadline misses, faults; lateness of each sample behind its schedule;
- period jitter |interval - period| from the JointState stamps, send times and receive times, and
  the plant's own per-window figures;
- sample -> command latency from each command's ``sample_stamp`` (against its stamp, its receive
  time, and the send time of the sample it answers) and the plant's own figures;
- CPU (% of one core) and resident memory per process over time, with the memory slope;
- bag size per minute; lockstep: simulated seconds per wall second.

Prints the report and writes ``<out>/soak.json`` and ``<out>/soak.md``; the bags and logs stay in
``<out>/realtime`` and ``<out>/lockstep`` (``--delete-bags`` removes the bags after analysis).
Runs on localhost-only discovery and a private random domain id unless told otherwise.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np
import yaml

from slidercrank_analysis.analysis import run_data_from_arrays, topic_counts
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.reader import TopicArrays, read_bag
from slidercrank_bringup.graph import DEFAULT_GRAPH, Graph, GraphConfigError, load_graph
from slidercrank_bringup.runner import add_live, graph_env, record_run
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    check_domain_env,
    domain_id,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.contract_qos import RECORDER_MARGIN_S
from slidercrank_interface.hardware import Fault

NS = "/slidercrank"
JS, ROD, CMD = f"{NS}/joint_states", f"{NS}/rod_load", f"{NS}/actuator_command"
PLANT_STATUS, CTRL_STATUS, TP = (
    f"{NS}/plant_status",
    f"{NS}/controller_status",
    f"{NS}/turning_point",
)
CLOCK = "/clock"
CLK_TCK = os.sysconf("SC_CLK_TCK")
WARMUP_S = 30.0  # memory slopes are fitted after this much wall time (imports, caches, pools);
# in runs shorter than twice that, over the second half


# --- sampling ------------------------------------------------------------------------------------
def proc_sample(pid: int) -> tuple[float, int, int] | None:
    """CPU seconds (user + system), resident memory [bytes] and page faults (minor + major) of
    a process, None if gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    fields = stat.rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / CLK_TCK  # utime, stime (fields 14, 15)
    rss = next(
        (int(ln.split()[1]) * 1024 for ln in status.splitlines() if ln.startswith("VmRSS")), 0
    )
    faults = int(fields[7]) + int(fields[9])  # minflt, majflt (fields 10, 12)
    return cpu, rss, faults


def thread_cpu(pid: int) -> dict[str, float]:
    """CPU seconds per kind of thread of a process: ``main`` (the thread the process started
    with), ``dds.udp``, ``dds.asyn``, ``dds.ev`` ... (Fast DDS's, their numbers dropped), and
    ``other`` (any other thread, e.g. the plant's loop thread, named like its process)."""
    out: dict[str, float] = {}
    try:
        tids = os.listdir(f"/proc/{pid}/task")
    except OSError:
        return out
    for tid in tids:
        try:
            stat = Path(f"/proc/{pid}/task/{tid}/stat").read_text()
        except OSError:  # (the thread ended meanwhile)
            continue
        comm = stat[stat.index("(") + 1 : stat.rindex(")")]
        if int(tid) == pid:
            kind = "main"
        elif comm.startswith("dds."):
            kind = ".".join(comm.split(".")[:2])
        else:
            kind = "other"
        fields = stat.rsplit(")", 1)[1].split()
        out[kind] = out.get(kind, 0.0) + (int(fields[11]) + int(fields[12])) / CLK_TCK
    return out


THREADS_OF = ("plant", "controller", "recorder")  # the processes whose threads are sampled


LIVE_CLIENT = Path(__file__).resolve().parents[1] / "tests" / "live_client" / "client.mjs"
LIVE_LINE = re.compile(r"live view on (ws://\S+)")


class LiveWatcher:
    """The node Foxglove client of tests/live_client, started once the recorder serves."""

    def __init__(self, recorder_log: Path, log: Path, stall_s: float | None) -> None:
        self.recorder_log, self.log, self.stall_s = recorder_log, log, stall_s
        self.proc: subprocess.Popen[bytes] | None = None

    def poll(self) -> None:
        if self.proc is not None or not self.recorder_log.exists():
            return
        m = LIVE_LINE.search(self.recorder_log.read_text(errors="replace"))
        if m:
            argv = ["node", str(LIVE_CLIENT), "--url", m.group(1), "--duration", "86400"]
            argv += ["--stall", f"{self.stall_s:g}"] if self.stall_s is not None else []
            with open(self.log, "wb") as out:
                self.proc = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT)

    def stop(self) -> str:
        """End the client; return what it printed (messages and bytes per topic)."""
        if self.proc is None:
            return "the live client never started"
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        return self.log.read_text(errors="replace")


class Sampler:
    """Once a second (record_run's ``on_tick``): every node process, this process, bag, load."""

    def __init__(self, bag_dir: Path, live: LiveWatcher | None = None) -> None:
        self.bag_dir = bag_dir
        self.live = live
        self.t0 = time.monotonic()
        self.wall0 = time.time()  # (the bag's send times are on the system clock)
        self.procs: dict[str, list[tuple[float, float, int, int]]] = {}  # (t, cpu s, rss B, faults)
        self.threads: dict[str, list[tuple[float, dict[str, float]]]] = {}  # (t, thread_cpu)
        self.bag: list[tuple[float, int]] = []
        self.load: list[tuple[float, float]] = []

    def __call__(self, graph: Graph) -> None:
        t = time.monotonic() - self.t0
        pids = {key: p.popen.pid for key, p in graph.procs.items() if p.returncode is None}
        pids["soak (monitor)"] = os.getpid()
        if self.live is not None:
            self.live.poll()
            if self.live.proc is not None:
                pids["live client (node)"] = self.live.proc.pid
        for key, pid in pids.items():
            s = proc_sample(pid)
            if s is not None:
                self.procs.setdefault(key, []).append((t, *s))
                if key in THREADS_OF:
                    self.threads.setdefault(key, []).append((t, thread_cpu(pid)))
        size = sum(f.stat().st_size for f in self.bag_dir.glob("*") if f.is_file())
        self.bag.append((t, size))
        self.load.append((t, os.getloadavg()[0]))


# --- statistics ----------------------------------------------------------------------------------
def pct(x: np.ndarray, scale: float = 1.0) -> dict[str, float]:
    """p50 / p99 / p99.9 / max (and the count) of ``x`` times ``scale``."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        nan = float("nan")
        return {"n": 0, "p50": nan, "p99": nan, "p99_9": nan, "max": nan}
    return {
        "n": int(x.size),
        "p50": float(np.percentile(x, 50) * scale),
        "p99": float(np.percentile(x, 99) * scale),
        "p99_9": float(np.percentile(x, 99.9) * scale),
        "max": float(x.max() * scale),
    }


WINDOW_SAMPLES = 100  # a window of the per-window figures: 0.1 s at 1 kHz, as the plant's status


def window_p99(k: np.ndarray, values: np.ndarray, per: int = WINDOW_SAMPLES) -> np.ndarray:
    """p99 of ``values`` per window of ``per`` consecutive sample indices ``k`` (finite only;
    windows without a value are left out), in the windows' order."""
    k, values = np.asarray(k), np.asarray(values, dtype=float)
    ok = np.isfinite(values)
    w, v = k[ok] // per, values[ok]
    order = np.argsort(w, kind="stable")
    w, v = w[order], v[order]
    starts = np.flatnonzero(np.r_[True, w[1:] != w[:-1]]) if len(w) else np.zeros(0, int)
    return np.array([np.percentile(part, 99) for part in np.split(v, starts[1:])] if len(w) else [])


def window_summary(p99_ms: np.ndarray) -> dict[str, float]:
    """The per-window p99s [ms]: their median and max, and how many windows exceed 2 and 5 ms."""
    p = np.asarray(p99_ms, dtype=float)
    if p.size == 0:
        return {"windows": 0, "median": float("nan"), "max": float("nan"), "over_2ms": 0,
                "over_5ms": 0}  # fmt: skip
    return {
        "windows": int(p.size),
        "median": float(np.median(p)),
        "max": float(p.max()),
        "over_2ms": int((p > 2.0).sum()),
        "over_5ms": int((p > 5.0).sum()),
    }


def sample_to_next_command(
    js_sent: np.ndarray, cmd_sent: np.ndarray, k_answered: np.ndarray
) -> np.ndarray:
    """Per sample k: from its send time to the first command sent that answers k or a later
    sample [s] (inf: none did). A sample the controller skipped (it answered a newer one of the
    same wake-up) counts until that answer, so skipping hides no latency."""
    n = len(js_sent)
    base = js_sent[0] if n else 0
    first = np.full(n, np.inf)
    np.minimum.at(first, k_answered, (np.asarray(cmd_sent) - base).astype(float))
    cover = np.minimum.accumulate(first[::-1])[::-1]
    return (cover - (np.asarray(js_sent) - base).astype(float)) * 1e-9


def slope_per_min(t: np.ndarray, y: np.ndarray) -> float:
    """Least-squares slope of y over t [s], per minute; NaN with fewer than 3 points."""
    if len(t) < 3 or np.ptp(t) <= 0:
        return float("nan")
    return float(np.polyfit(t, y, 1)[0] * 60.0)


def jitter(times_ns: np.ndarray, period_s: float) -> dict[str, float]:
    """|interval - period| [ms] of consecutive times."""
    return pct(np.abs(np.diff(times_ns.astype(np.int64)) * 1e-9 - period_s), 1e3)


# --- one run -------------------------------------------------------------------------------------
def count_published_vs_recorded(a: dict[str, TopicArrays], meta: dict) -> dict:
    """Per topic: what the publisher says it sent, what the bag holds, what is missing (the
    report's count, :func:`slidercrank_analysis.analysis.topic_counts`)."""
    counts = {
        t["topic_metadata"]["name"]: int(t["message_count"])
        for t in meta["topics_with_message_count"]
    }
    out: dict[str, dict[str, Any]] = {}
    for topic, c in topic_counts(run_data_from_arrays(a, recorded_counts=counts)).items():
        out[topic] = {
            "published": c.published,
            "recorded": c.recorded_until,
            "lost": c.lost,
            "recorded_total": c.recorded,
            "gaps": c.gaps,
            "not_recorded_at_start": c.not_recorded_at_start,
            "source": c.counter or "recorder only",
        }
    return out


def analyse(run_dir: Path, sampler: Sampler, lockstep: bool, wall_s: float) -> dict[str, Any]:
    """The soak figures of one recorded run."""
    bag = run_dir / "bag"
    meta = read_metadata_yaml(bag)
    present = {t["topic_metadata"]["name"] for t in meta["topics_with_message_count"]}
    wanted = [t for t in (JS, ROD, CMD, PLANT_STATUS, CTRL_STATUS, TP) if t in present]
    t_read = time.monotonic()
    a = read_bag(bag, topics=wanted, progress=_progress, progress_every=200_000)
    print(f"  read the bag in {time.monotonic() - t_read:.0f} s", flush=True)
    js, cmd, ps = a[JS], a[CMD], a[PLANT_STATUS]
    period = 1.0 / float(ps["nominal_rate"][-1])
    recorder = json.loads(meta["custom_data"].get("slidercrank.recorder_summary", "{}"))
    rec_topics = {t["topic"]: t for t in recorder.get("topics", [])}
    topics = count_published_vs_recorded(a, meta)
    for topic, row in topics.items():
        r = rec_topics.get(topic, {})
        row["recorder_dropped"] = r.get("dropped")
        row["recorder_gaps"] = r.get("gaps")
        row["recorder_missed_at_start"] = r.get("missed_at_start")
        row["recorder_max_backlog"] = r.get("max_backlog")
        row["recorder_max_lag_s"] = r.get("max_lag_s")

    # Plant: rate over the whole run from its status (send times are wall time in both modes).
    n = ps["samples_published"]
    span_wall = (ps.publish_time[-1] - ps.publish_time[0]) * 1e-9
    faults = [  # the messages are in the plant's log
        {"fault": Fault(f).name, "latched_by_sample": k} for f, k in _fault_onsets(ps["fault"], n)
    ]
    plant = {
        "samples_published": int(n[-1]),
        "achieved_rate_hz": float((n[-1] - n[0]) / span_wall) if span_wall > 0 else float("nan"),
        "window_rate_hz": {
            "mean": float(np.mean(ps["achieved_rate"][1:])),
            "min": float(np.min(ps["achieved_rate"][1:])),
            "p1": float(np.percentile(ps["achieved_rate"][1:], 1)),
        },
        "deadline_misses": int(ps["deadline_misses"][-1]),
        "commands_received": int(ps["commands_received"][-1]),
        "commands_rejected": int(ps["commands_rejected"][-1]),
        "commands_clamped": int(ps["commands_clamped"][-1]),
        "command_timeouts": int(ps["command_timeouts"][-1]),
        "faults": faults,
        "own_period_jitter_ms": {
            "p50_median": float(np.median(ps["period_jitter_p50"][1:]) * 1e3),
            "p99_max": float(np.max(ps["period_jitter_p99"][1:]) * 1e3),
            "max": float(np.max(ps["period_jitter_max"][1:]) * 1e3),
        },
        "own_command_latency_ms": {
            "p50_median": float(np.median(ps["command_latency_p50"][1:]) * 1e3),
            "p99_median": float(np.median(ps["command_latency_p99"][1:]) * 1e3),
            "p99_max": float(np.max(ps["command_latency_p99"][1:]) * 1e3),
            "max": float(np.max(ps["command_latency_max"][1:]) * 1e3),
        },
    }
    timing: dict[str, Any] = {
        # The interval between two samples sent (ros2_control's "periodicity" is its inverse).
        "period_ms": pct(np.diff(js.publish_time.astype(np.int64)) * 1e-9, 1e3),
        "period_jitter_ms": {
            "stamps": jitter(js.stamp_ns, period),
            "send_times": jitter(js.publish_time, period),
        },
    }
    if not lockstep:  # in lockstep the recorder logs in simulated time (--use-sim-time)
        timing["period_jitter_ms"]["receive_times"] = jitter(js.log_time, period)
        timing["sample_lateness_ms"] = pct((js.publish_time - js.stamp_ns) * 1e-9, 1e3)

    # Sample -> command: match each command to the sample it answers (by stamp).
    ans_ns = np.rint(cmd["sample_stamp"] * 1e9).astype(np.int64)
    k = np.rint((ans_ns - js.stamp_ns[0]) / (period * 1e9)).astype(np.int64)
    ok = (k >= 0) & (k < len(js))
    ok[ok] &= np.abs(js.stamp_ns[k[ok]] - ans_ns[ok]) < 1000  # float seconds: 0.2 us rounding
    latency: dict[str, Any] = {
        "matched_commands": int(ok.sum()),
        "sample_sent_to_command_sent_ms": pct(
            (cmd.publish_time[ok] - js.publish_time[k[ok]]) * 1e-9, 1e3
        ),
    }
    # Every sample, answered or skipped, to the first command at least as fresh; per 0.1 s.
    cover = sample_to_next_command(js.publish_time, cmd.publish_time[ok], k[ok])
    latency["sample_sent_to_next_command_sent_ms"] = pct(cover, 1e3)
    windows = window_p99(np.arange(len(js)), cover * 1e3)
    timing["sample_to_command_window_p99_ms"] = window_summary(windows)
    timing["sample_to_command_window_p99_series_ms"] = windows.round(3).tolist()
    if not lockstep:
        latency["command_stamp_minus_sample_stamp_ms"] = pct(
            cmd.stamp_ns - ans_ns, 1e-6
        )  # controller's clock at computing minus the sample instant
        latency["command_received_minus_sample_stamp_ms"] = pct((cmd.log_time - ans_ns) * 1e-9, 1e3)
        latency["sample_sent_to_command_received_ms"] = pct(
            (cmd.log_time[ok] - js.publish_time[k[ok]]) * 1e-9, 1e3
        )

    processes = {}
    # The span the plant sampled, on the sampler's clock: a process's CPU over it leaves out
    # its start-up (imports, configuration, discovery), as the floor's figures do.
    sampling = (js.publish_time[[0, -1]] * 1e-9 - sampler.wall0) if len(js) else np.zeros(2)
    for key, rows in sampler.procs.items():
        arr = np.asarray(rows, dtype=float)
        t, cpu, rss, faults = arr[:, 0], arr[:, 1], arr[:, 2], arr[:, 3]
        cpu_pct = np.diff(cpu) / np.diff(t) * 100.0 if len(t) > 1 else np.zeros(1)
        inside = np.flatnonzero((t >= sampling[0]) & (t <= sampling[1]))
        a, b = (inside[0], inside[-1]) if len(inside) > 1 else (0, 0)
        late = t >= min(WARMUP_S, 0.5 * t[-1])
        processes[key] = {
            "samples": len(t),
            "cpu_percent_mean": float((cpu[-1] - cpu[0]) / (t[-1] - t[0]) * 100.0)
            if len(t) > 1
            else float("nan"),
            "cpu_percent_while_sampling": float((cpu[b] - cpu[a]) / (t[b] - t[a]) * 100.0)
            if b > a
            else float("nan"),
            "cpu_percent_p95": float(np.percentile(cpu_pct, 95)),
            # Page faults per second while the plant sampled (a locked process takes none).
            "page_faults_per_s_while_sampling": float((faults[b] - faults[a]) / (t[b] - t[a]))
            if b > a
            else float("nan"),
            # Per kind of thread (thread_cpu), % of a core, over the same span.
            "thread_cpu_percent_while_sampling": _thread_split(
                sampler.threads.get(key, []), t[a], t[b]
            ),
            "rss_mb_after_warmup": float(rss[late][0] / 2**20),
            "rss_mb_last": float(rss[-1] / 2**20),
            "rss_mb_max": float(rss.max() / 2**20),
            "rss_slope_mb_per_min": slope_per_min(t[late], rss[late] / 2**20),
            "series": {"t_s": t.round(1).tolist(), "cpu_s": cpu.round(2).tolist(),
                       "rss_mb": (rss / 2**20).round(2).tolist()},
        }  # fmt: skip
    bag_rows = np.asarray(sampler.bag, dtype=float)
    load = np.asarray(sampler.load, dtype=float)
    sim_s = (js.stamp_ns[-1] - js.stamp_ns[0]) * 1e-9
    sim_wall = (js.publish_time[-1] - js.publish_time[0]) * 1e-9
    return {
        "clock_mode": "lockstep" if lockstep else "realtime",
        "wall_s": wall_s,
        "mechanism_s": sim_s,
        "simulated_s_per_wall_s": sim_s / sim_wall if sim_wall > 0 else float("nan"),
        "topics": topics,
        "recorder_margin_s": RECORDER_MARGIN_S,
        "recorder_max_lag_s": recorder.get("max_lag_s"),
        # A counter that trails the bag (a controller restart resets its turning points) gives
        # a negative difference: no loss, and it must not offset another topic's loss.
        "lost_total": int(sum(max(0, r.get("lost") or 0) for r in topics.values())),
        "plant": plant,
        "timing": timing,
        "latency": latency,
        "processes": processes,
        "bag": {
            "bytes": int(sum(f.stat().st_size for f in bag.glob("*") if f.is_file())),
            "mb_per_min_fit": slope_per_min(bag_rows[:, 0], bag_rows[:, 1] / 2**20)
            if len(bag_rows) > 2
            else float("nan"),
            "message_count": int(meta["message_count"]),
        },
        "load_average_1min": {
            "mean": float(load[:, 1].mean()) if len(load) else float("nan"),
            "max": float(load[:, 1].max()) if len(load) else float("nan"),
        },
    }


def _live_status(bag: Path) -> dict[str, str]:
    """The recorder's last live-view status in the bag (counts, drops)."""
    from rosbags.highlevel import AnyReader

    last: dict[str, str] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, _, raw in reader.messages(connections=conns):
            for st in reader.deserialize(raw, conn.msgtype).status:
                if st.name.endswith(": live view"):
                    last = {kv.key: kv.value for kv in st.values} | {"message": st.message}
    return last


def _thread_split(
    rows: list[tuple[float, dict[str, float]]], t_a: float, t_b: float
) -> dict[str, float]:
    """CPU per kind of thread between the samples taken at ``t_a`` and ``t_b`` [% of a core]."""
    at = {t: cpu for t, cpu in rows}
    if t_b <= t_a or t_a not in at or t_b not in at:
        return {}
    first, last = at[t_a], at[t_b]
    split = {k: (v - first.get(k, 0.0)) / (t_b - t_a) * 100.0 for k, v in last.items()}
    return dict(sorted(split.items(), key=lambda kv: -kv[1]))


def _fault_onsets(fault: np.ndarray, samples: np.ndarray) -> list[tuple[int, int]]:
    """(fault code, samples published at the first status showing it) for each latch."""
    f = fault.astype(int)
    on = np.flatnonzero((f != 0) & np.concatenate(([True], f[:-1] == 0)))
    return [(int(f[i]), int(samples[i])) for i in on]


def _progress(done: int, total: int) -> None:
    print(f"  reading bag: {done}/{total} messages", flush=True)


# --- the report ----------------------------------------------------------------------------------
def _f(x: Any, nd: int = 2) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return "nan" if not np.isfinite(x) else f"{x:.{nd}f}"
    return str(x)


def markdown(report: dict[str, Any]) -> str:
    """The report as markdown tables."""
    lines = [
        "# Soak report",
        "",
        f"- command: `{report['command']}`",
        f"- started: {report['started']}, host: {report['host']['cpus']} CPUs, "
        f"ROS_DOMAIN_ID={report['domain_id']}",
        "",
    ]
    for run in report["runs"]:
        p, tm, lat = run["plant"], run["timing"], run["latency"]
        lines += [
            f"## {run['clock_mode']}: {run['mechanism_s']:.1f} s of mechanism time in "
            f"{run['wall_s']:.1f} s wall ({run['simulated_s_per_wall_s']:.3f} simulated s per "
            f"wall s); load average {run['load_average_1min']['mean']:.2f} "
            f"(max {run['load_average_1min']['max']:.2f})",
            "",
            f"**Lost: {run['lost_total']}**",
            "",
            f"Recorder margin {run.get('recorder_margin_s', '-')} s; the largest backlog it had "
            "is per topic below (messages sent but not yet taken, and how long ago the oldest "
            "of them was sent).",
            "",
            "| topic | published | recorded | lost | in bag | recorder drops / gaps / missed at "
            "start | largest backlog [messages / s] | source |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for topic, r in run["topics"].items():
            lines.append(
                f"| {topic} | {_f(r.get('published'))} | {_f(r.get('recorded'))} | "
                f"{_f(r.get('lost'))} | {r['recorded_total']} | {_f(r.get('recorder_dropped'))} "
                f"/ {_f(r.get('recorder_gaps'))} / {_f(r.get('recorder_missed_at_start'))} | "
                f"{_f(r.get('recorder_max_backlog'))} / {_f(r.get('recorder_max_lag_s'), 3)} | "
                f"{r['source']} |"
            )
        lines += [
            "",
            f"Plant: {p['samples_published']} samples, achieved {p['achieved_rate_hz']:.2f} Hz "
            f"(per 0.1 s window: mean {p['window_rate_hz']['mean']:.1f}, min "
            f"{p['window_rate_hz']['min']:.1f} Hz), deadline misses {p['deadline_misses']}, "
            f"commands received {p['commands_received']}, rejected {p['commands_rejected']}, "
            f"clamped {p['commands_clamped']}, timeouts {p['command_timeouts']}, faults "
            f"{p['faults'] or 'none'}.",
            "",
            "| figure [ms] | p50 | p99 | max |",
            "|---|---|---|---|",
        ]
        rows = [(f"period jitter, {k}", v) for k, v in tm["period_jitter_ms"].items()]
        if "sample_lateness_ms" in tm:
            rows.append(("sample sent behind its schedule", tm["sample_lateness_ms"]))
        rows += [
            (k.removesuffix("_ms").replace("_", " "), v)
            for k, v in lat.items()
            if k != "matched_commands"
        ]
        for name, v in rows:
            lines.append(f"| {name} | {_f(v['p50'], 3)} | {_f(v['p99'], 3)} | {_f(v['max'], 3)} |")
        oj, ol = p["own_period_jitter_ms"], p["own_command_latency_ms"]
        lines += [
            f"| plant's own period jitter (median p50 / max p99 / max) | {_f(oj['p50_median'], 3)}"
            f" | {_f(oj['p99_max'], 3)} | {_f(oj['max'], 3)} |",
            f"| plant's own command latency (median p50 / median p99 / max) | "
            f"{_f(ol['p50_median'], 3)} | {_f(ol['p99_median'], 3)} | {_f(ol['max'], 3)} |",
            "",
            "| process | CPU mean [%] | CPU p95 [%] | RSS after warm-up / last / max [MB] | "
            "RSS slope after warm-up [MB/min] |",
            "|---|---|---|---|---|",
        ]  # fmt: skip
        for key, pr in run["processes"].items():
            lines.append(
                f"| {key} | {_f(pr['cpu_percent_mean'], 1)} | {_f(pr['cpu_percent_p95'], 1)} | "
                f"{_f(pr['rss_mb_after_warmup'], 1)} / {_f(pr['rss_mb_last'], 1)} / "
                f"{_f(pr['rss_mb_max'], 1)} | {_f(pr['rss_slope_mb_per_min'], 3)} |"
            )
        if "live" in run:
            lv = run["live"]["recorder"]
            lines += [
                "",
                f"Live view: {lv.get('message')}; forwarded {lv.get('live/forwarded')} of "
                f"{lv.get('live/offered')} messages; dropped for slow clients "
                f"{lv.get('live/dropped')} "
                f"(departed clients: offered {lv.get('live/departed/offered')}, delivered "
                f"{lv.get('live/departed/delivered')}, dropped {lv.get('live/departed/dropped')})",
                "",
                "```",
                run["live"]["client"].strip(),
                "```",
            ]
        b = run["bag"]
        lines += [
            "",
            f"Bag: {b['bytes'] / 2**20:.1f} MB, {b['message_count']} messages, "
            f"{b['mb_per_min_fit']:.2f} MB per wall minute (fit), "
            f"{b['bytes'] / 2**20 / (run['mechanism_s'] / 60):.2f} MB per mechanism minute.",
            "",
        ]
    return "\n".join(lines)


# --- main ----------------------------------------------------------------------------------------
def run_one(
    args: argparse.Namespace, out: Path, lockstep: bool, duration: float, env: dict[str, str]
) -> dict[str, Any]:
    """Record one run with sampling, then analyse it."""
    specs = load_graph(args.graph)
    for item in args.plant_param:
        key, _, value = item.partition("=")
        specs["plant"].parameters[key] = yaml.safe_load(value)
    run_dir = out / ("lockstep" if lockstep else "realtime")
    run_dir.mkdir(parents=True, exist_ok=False)
    live = None
    if args.live:
        add_live(specs, "127.0.0.1", 0)  # a free port; the watcher reads it from the log
        live = LiveWatcher(run_dir / "logs" / "recorder.log", run_dir / "live_client.log",
                           args.live_stall)  # fmt: skip
    sampler = Sampler(run_dir / "bag", live)
    print(f"soak: {'lockstep' if lockstep else 'realtime'} for {duration:g} s", flush=True)
    t0 = time.monotonic()
    failure = record_run(
        specs,
        run_dir,
        lockstep=lockstep,
        duration=duration,
        env=env,
        quiet=not args.progress,
        on_tick=sampler,
    )
    wall = time.monotonic() - t0
    live_report = live.stop() if live is not None else None
    if failure is not None:
        raise RuntimeError(f"the {'lockstep' if lockstep else 'realtime'} run failed: {failure}")
    print(f"  recorded in {wall:.0f} s wall; analysing", flush=True)
    result = analyse(run_dir, sampler, lockstep, wall)
    if live is not None:
        result["live"] = {"client": live_report, "recorder": _live_status(run_dir / "bag")}
    if args.delete_bags:
        shutil.rmtree(run_dir / "bag")
    return result


def main(argv: list[str] | None = None) -> int:
    """Run the soak and write the report; exit 1 when a run failed, 2 when anything was lost."""
    parser = ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    seconds = number(0.0, 1.0e6, unit="s")
    parser.add_argument("--realtime", type=seconds, default=600.0, help="[s], 0 = skip (600)")
    parser.add_argument("--lockstep", type=seconds, default=60.0, help="[s], 0 = skip (60)")
    parser.add_argument("--out", type=Path, default=None, help="(runs/soak-<date-time>)")
    parser.add_argument("--graph", type=Path, default=DEFAULT_GRAPH, help="graph file")
    parser.add_argument(
        "--domain-id", type=domain_id, default=None, help="0..232 (a private random one)"
    )
    parser.add_argument(
        "--plant-param", action="append", default=[], metavar="KEY=VALUE", help="plant override"
    )
    parser.add_argument("--progress", action="store_true", help="the runner's live progress")
    parser.add_argument("--delete-bags", action="store_true", help="remove the bags afterwards")
    parser.add_argument("--live", action="store_true", help="live view on, watched by a client")
    parser.add_argument(
        "--live-stall", type=seconds, default=None, metavar="S", help="the client stalls after S s"
    )
    args = parser.parse_args(argv)
    if args.realtime == 0 and args.lockstep == 0:
        parser.error("arguments --realtime/--lockstep: both 0, nothing to run")
    for item in args.plant_param:
        key, sep, _ = item.partition("=")
        if not (sep and key):
            parser.error(f"argument --plant-param: {item!r} is not KEY=VALUE")
    out = args.out or Path("runs") / datetime.now().strftime("soak-%Y%m%d-%H%M%S")
    try:
        if args.domain_id is None:
            check_domain_env()
        output_dir(out, "--out")
        load_graph(args.graph)
    except (UsageError, GraphConfigError) as exc:
        return fail(parser.prog, exc)
    out.mkdir(parents=True, exist_ok=True)
    env = graph_env(args.domain_id)
    report: dict[str, Any] = {
        "command": " ".join(
            [".venv/bin/python scripts/soak.py", *(argv if argv is not None else sys.argv[1:])]
        ),
        "started": datetime.now().isoformat(timespec="seconds"),
        "host": {"cpus": os.cpu_count(), "load_average_at_start": os.getloadavg()},
        "domain_id": env["ROS_DOMAIN_ID"],
        "runs": [],
    }
    try:
        for lockstep, duration in ((False, args.realtime), (True, args.lockstep)):
            if duration > 0:
                report["runs"].append(run_one(args, out, lockstep, duration, env))
    except RuntimeError as exc:
        print(f"soak: {exc}", file=sys.stderr)
        return 1
    finally:
        (out / "soak.json").write_text(json.dumps(report, indent=1), encoding="utf-8")
    text = markdown(report)
    (out / "soak.md").write_text(text, encoding="utf-8")
    print(text)
    print(f"\nsoak: wrote {out / 'soak.md'} and {out / 'soak.json'}")
    return 2 if any(r["lost_total"] for r in report["runs"]) else 0


if __name__ == "__main__":
    sys.exit(main())
