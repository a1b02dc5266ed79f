#!/usr/bin/env python3
"""How long the runner takes where a user waits on it (docs/bad-input.md), each figure beside
its baseline in the same run.

* the graph-file check: ``slidercrank-run main --graph G`` with one unknown plant parameter
  (every node's tables imported and checked) against ``--duration 0`` (refused by argparse,
  nothing imported) [s];
* a recorder SIGKILLed 3 s into a lockstep main job to the runner's exit [s].

Example::

    scripts/bench_runner_edges.py --runs 3
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import yaml

from slidercrank_bringup.graph import DEFAULT_GRAPH
from slidercrank_interface.cli_args import ArgumentParser, number
from slidercrank_interface.ros_env import isolated_env

RUN = str(Path(sys.executable).with_name("slidercrank-run"))


def _timed(argv: list[str]) -> float:
    t0 = time.monotonic()
    subprocess.run(argv, capture_output=True, check=False, timeout=600)
    return time.monotonic() - t0


def _children(pid: int) -> dict[int, str]:
    out: dict[int, str] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                cmdline = Path(f"/proc/{child}/cmdline").read_bytes()
                out[int(child)] = cmdline.decode(errors="replace")
            except OSError:
                continue
    return out


def _stop_after_recorder_kill(out: Path) -> float:
    proc = subprocess.Popen(
        [RUN, "main", "--lockstep", "--duration", "600", "--quiet", "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 300
        while not any("slidercrank-plant" in c for c in _children(proc.pid).values()):
            if time.monotonic() > deadline:
                raise RuntimeError("the plant did not start within 300 s")
            time.sleep(0.1)
        time.sleep(3.0)
        (rec,) = [p for p, c in _children(proc.pid).items() if "slidercrank-record" in c]
        os.kill(rec, signal.SIGKILL)
        t0 = time.monotonic()
        proc.wait(timeout=120)
        return time.monotonic() - t0
    finally:
        if proc.poll() is None:
            # The nodes run in their own sessions: kill them by pid, then the runner.
            for child in _children(proc.pid):
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(child, signal.SIGKILL)
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def main(argv: list[str] | None = None) -> int:
    """Print the figures, one line per run."""
    ap = ArgumentParser(prog="bench_runner_edges.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=number(1, 100, integer=True), default=3, help="(3)")
    args = ap.parse_args(argv)
    os.environ.update(isolated_env())
    with tempfile.TemporaryDirectory() as tmp:
        doc = yaml.safe_load(DEFAULT_GRAPH.read_text())
        doc["nodes"]["plant"].setdefault("parameters", {})["forcelimit"] = 2.0
        graph = Path(tmp) / "graph.yaml"
        graph.write_text(yaml.safe_dump(doc))
        load = os.getloadavg()[0]
        print(f"load average {load:.1f} on {os.cpu_count()} cores")
        for _ in range(args.runs):
            base = _timed([RUN, "main", "--duration", "0"])
            check = _timed([RUN, "main", "--graph", str(graph), "--out", f"{tmp}/runs"])
            print(f"graph-file check {check:5.2f} s   baseline (--duration 0) {base:5.2f} s")
        for i in range(args.runs):
            stop = _stop_after_recorder_kill(Path(tmp) / f"k{i}")
            print(f"recorder SIGKILLed: runner exit after {stop:5.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
