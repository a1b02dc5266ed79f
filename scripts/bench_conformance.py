#!/usr/bin/env python3
"""The conformance suite's run time in lockstep (issue 24: under 30 s) beside a trivial baseline
measured in the same run, so that a loaded machine still shows the ratio.

    .venv/bin/python scripts/bench_conformance.py                        # the contract's timeouts
    .venv/bin/python scripts/bench_conformance.py --wait-timeout 8 --window 2   # the tests' own
    .venv/bin/python scripts/bench_conformance.py --runs 3

Per run: the emulator in lockstep (``slidercrank-plant -p clock_mode:=lockstep``) on a private
domain; the baseline, a Python process that starts rclpy and waits for the plant's node on the
graph (process start to one node discovered, timed from outside); then ``slidercrank-conformance``
against the plant. Printed: the suite's wall time (from outside), its report's ``timing`` line
(steps, slowest clauses), the ratio suite / baseline, the verdict, the 1-minute load average and
the host's CPU steal over the run (``/proc/stat``), and the target per run: wall < 30 s PASS or
FAIL (on a loaded machine read the ratio). Ends with one JSON line of every run's figures.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_bringup.runner import graph_env
from slidercrank_interface.cli_args import ArgumentParser, number

VENV_BIN = Path(sys.executable).parent
TARGET_S = 30.0  # issue 24: the suite's run time in lockstep

#: The baseline: process start to one node discovered (the plant's), nothing else.
BASELINE = """
import sys, time
import rclpy
from rclpy.node import Node
rclpy.init()
node = Node("bench_conformance_baseline")
while ("plant", "/slidercrank") not in node.get_node_names_and_namespaces():
    rclpy.spin_once(node, timeout_sec=0.01)
rclpy.shutdown()
"""


def cpu_times() -> list[int]:
    """The host's aggregate CPU counters of ``/proc/stat`` (user ... steal) [ticks]."""
    with open("/proc/stat", encoding="ascii") as f:
        return [int(x) for x in f.readline().split()[1:9]]


def steal_percent(before: list[int], after: list[int]) -> float:
    """Steal as % of all CPU time between two :func:`cpu_times`."""
    d = [b - a for a, b in zip(before, after, strict=True)]
    return 100.0 * d[7] / max(1, sum(d))


def one_run(args: argparse.Namespace, out: Path, k: int) -> dict[str, Any]:
    """Plant, baseline, suite; the figures of one run."""
    env = graph_env(None)  # a private domain (the runs follow each other on it)
    plant_args = ["-p", "clock_mode:=lockstep"]
    if args.wait_timeout is not None:
        plant_args += ["-p", f"lockstep_wait_timeout:={args.wait_timeout}"]
    cpu0, load0 = cpu_times(), os.getloadavg()[0]
    with open(out / f"plant-{k}.log", "w", encoding="utf-8") as log:
        plant = subprocess.Popen(
            [str(VENV_BIN / "slidercrank-plant"), "--ros-args", *plant_args],
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    try:
        t = time.monotonic()
        subprocess.run([sys.executable, "-c", BASELINE], env=env, check=True, timeout=300)
        baseline = time.monotonic() - t
        report = out / f"report-{k}.json"
        suite_cmd = [str(VENV_BIN / "slidercrank-conformance"), "--json", str(report)]
        if args.window is not None:
            suite_cmd += ["--window", str(args.window)]
        t = time.monotonic()
        with open(out / f"suite-{k}.log", "w", encoding="utf-8") as log:
            rc = subprocess.run(suite_cmd, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
        wall = time.monotonic() - t
    finally:
        plant.send_signal(2)
        try:
            plant.wait(timeout=20)
        except subprocess.TimeoutExpired:
            plant.kill()
            plant.wait()
    cpu1, load1 = cpu_times(), os.getloadavg()[0]
    doc = json.loads(report.read_text()) if report.exists() else {}
    counts: dict[str, int] = {}
    for c in doc.get("clauses", []):
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    return {
        "suite_wall_s": round(wall, 1),
        "baseline_s": round(baseline, 2),
        "ratio": round(wall / baseline, 1),
        "exit": rc,
        "conforms": doc.get("conforms"),
        "clauses": counts,
        "timing": doc.get("header", {}).get("timing", ""),
        "load_1min": [round(load0, 1), round(load1, 1)],
        "steal_percent": round(steal_percent(cpu0, cpu1), 1),
        "target": f"wall < {TARGET_S:g} s: {'PASS' if wall < TARGET_S else 'FAIL'}",
    }


def main() -> int:
    p = ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=1, help="runs, one after the other")
    p.add_argument(
        "--wait-timeout",
        type=number(0.0, 60.0, min_inclusive=False, unit="s"),
        default=None,
        help="the plant's lockstep_wait_timeout [s] (default: its own, 2 s)",
    )
    p.add_argument(
        "--window",
        type=number(0.0, 60.0, min_inclusive=False, unit="s"),
        default=None,
        help="the suite's --window [s] (default: its own)",
    )
    p.add_argument("--out", type=Path, default=None, help="logs and reports here")
    args = p.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench-conformance-"))
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for k in range(args.runs):
        r = one_run(args, out, k)
        runs.append(r)
        print(
            f"run {k + 1}: suite {r['suite_wall_s']} s wall, baseline {r['baseline_s']} s "
            f"(process start to one node discovered) -> {r['ratio']} x; exit {r['exit']}, "
            f"clauses {r['clauses']}; load {r['load_1min']}, steal {r['steal_percent']} %; "
            f"{r['target']}\n  timing: {r['timing']}",
            flush=True,
        )
    print(json.dumps({"out": str(out), "runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
