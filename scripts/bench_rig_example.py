#!/usr/bin/env python3
"""The example rig driver (+ its device process) beside the emulator, closed loop, one run.

    .venv/bin/python scripts/bench_rig_example.py                   # 20 s warm-up, 30 s window
    .venv/bin/python scripts/bench_rig_example.py --window 60 --out runs/bench-rig

Two closed loops at once on this machine, each in its own namespace: ``/emu`` (slidercrank-plant
+ slidercrank-controller) and ``/rig`` (slidercrank-rig-driver + slidercrank-rig-device +
slidercrank-controller), with the graph files' parameters (command_timeout and io_timeout 0.5 s
for a shared machine). After the warm-up, CPU time of every process is read from ``/proc`` at the
start and the end of the same window; printed: CPU per process (% of one core), the plant side's
total per loop and the ratio rig / emulator, and from the statuses each loop's plant rate,
deadline misses, stalls, faults, the controller's rotation and crank frequency. The machine may
be shared: only the ratios of one run mean anything.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

sys.path.insert(0, str(Path(__file__).resolve().parent))
import soak

from slidercrank_bringup.runner import graph_env

VENV_BIN = Path(sys.executable).parent
REPO = Path(__file__).resolve().parents[1]
NAMESPACES = ("/emu", "/rig")
SHARED_MACHINE = ["-p", "command_timeout:=0.5", "-p", "wait_for_subscribers:=1"]


class Statuses:
    """The latest plant and controller status of each namespace (an rclpy node in a thread)."""

    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.signals import SignalHandlerOptions

        from slidercrank_interface import contract_qos as itf
        from slidercrank_interface.ros_env import apply_isolation_defaults
        from slidercrank_msgs.msg import ControllerStatus, PlantStatus

        apply_isolation_defaults()
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self._rclpy = rclpy
        self.node = Node("bench_rig_example")
        self.latest: dict[tuple[str, str], Any] = {}
        for ns in NAMESPACES:
            for kind, msg, topic in (
                ("plant", PlantStatus, itf.TOPIC_PLANT_STATUS),
                ("controller", ControllerStatus, itf.TOPIC_CONTROLLER_STATUS),
            ):
                self.node.create_subscription(
                    msg, f"{ns}/{topic}", self._keep(ns, kind), itf.STATUS_QOS
                )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _keep(self, ns: str, kind: str) -> Any:
        def keep(msg: object) -> None:
            self.latest[(ns, kind)] = msg

        return keep

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # the executor shut down under the spin: the end of the bench
            return

    def close(self) -> None:
        self.executor.shutdown()
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown()


def start(argv: list[str], log: Path, env: dict[str, str]) -> subprocess.Popen[bytes]:
    with open(log, "wb") as out:
        return subprocess.Popen(
            argv, stdout=out, stderr=subprocess.STDOUT, env=env, start_new_session=True
        )


def figures(st: Statuses, ns: str) -> dict[str, Any]:
    p, c = st.latest.get((ns, "plant")), st.latest.get((ns, "controller"))
    out: dict[str, Any] = {}
    if p is not None:
        out.update(
            samples=p.samples_published,
            plant_rate_hz=round(p.achieved_rate, 1),
            deadline_misses=p.deadline_misses,
            stalls=getattr(p, "stalls", None),
            fault=p.fault_message or None,
        )
    if c is not None:
        out.update(rotating=bool(c.rotating), frequency_hz=round(c.frequency, 3))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--warmup", type=float, default=20.0, help="wall seconds before the window")
    ap.add_argument("--window", type=float, default=30.0, help="measured wall seconds")
    ap.add_argument("--out", type=Path, default=Path("runs") / "bench-rig-example")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    env = graph_env(None)
    ctrl_yaml = REPO / "ros_ws/src/slidercrank_controller/config/controller.yaml"
    plant_yaml = REPO / "ros_ws/src/slidercrank_plant/config/plant.yaml"
    rig_yaml = REPO / "ros_ws/src/slidercrank_rig_example/config/rig.yaml"
    procs: dict[str, subprocess.Popen[bytes]] = {}
    procs["rig device"] = start(
        [str(VENV_BIN / "slidercrank-rig-device"), "-p", "port=0"], args.out / "device.log", env
    )
    log = args.out / "device.log"
    deadline = time.monotonic() + 60.0
    while not (found := re.search(r"listening on [0-9.]+:(\d+)", log.read_text())):
        if time.monotonic() > deadline or procs["rig device"].poll() is not None:
            print(log.read_text(), file=sys.stderr)
            return 1
        time.sleep(0.1)
    port = found.group(1)
    for ns in NAMESPACES:
        name = ns.strip("/")
        procs[f"{name} controller"] = start(
            [
                str(VENV_BIN / "slidercrank-controller"),
                "--ros-args",
                "-r",
                f"__ns:={ns}",
                "--params-file",
                str(ctrl_yaml),
            ],
            args.out / f"{name}-controller.log",
            env,
        )
    procs["emu plant (slidercrank-plant)"] = start(
        [
            str(VENV_BIN / "slidercrank-plant"),
            "--ros-args",
            "-r",
            "__ns:=/emu",
            "--params-file",
            str(plant_yaml),
            *SHARED_MACHINE,
        ],
        args.out / "emu-plant.log",
        env,
    )
    procs["rig driver (slidercrank-rig-driver)"] = start(
        [
            str(VENV_BIN / "slidercrank-rig-driver"),
            "--ros-args",
            "-r",
            "__ns:=/rig",
            "--params-file",
            str(rig_yaml),
            *SHARED_MACHINE,
            "-p",
            "io_timeout:=0.5",
            "-p",
            f"device_port:={port}",
        ],
        args.out / "rig-driver.log",
        env,
    )
    st = Statuses()
    try:
        time.sleep(args.warmup)
        before = {k: soak.proc_sample(p.pid) for k, p in procs.items()}
        first = {ns: figures(st, ns) for ns in NAMESPACES}
        t0 = time.monotonic()
        load0 = os.getloadavg()[0]
        time.sleep(args.window)
        span = time.monotonic() - t0
        after = {k: soak.proc_sample(p.pid) for k, p in procs.items()}
        last = {ns: figures(st, ns) for ns in NAMESPACES}
        load1 = os.getloadavg()[0]
    finally:
        st.close()
        for p in procs.values():
            p.send_signal(2)
        for p in procs.values():
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
    cpu: dict[str, float | None] = {}
    for k in procs:
        b, a = before[k], after[k]
        cpu[k] = None if a is None or b is None else round(100.0 * (a[0] - b[0]) / span, 1)
    emu = cpu["emu plant (slidercrank-plant)"]
    rig_driver, rig_device = cpu["rig driver (slidercrank-rig-driver)"], cpu["rig device"]
    rig = None if rig_driver is None or rig_device is None else round(rig_driver + rig_device, 1)
    report = {
        "window_s": round(span, 1),
        "load_average_1min": [load0, load1],
        "cpu_percent_of_one_core": cpu,
        "plant_side_total": {"emu": emu, "rig (driver + device)": rig},
        "ratio_rig_over_emu": None if not (emu and rig) else round(rig / emu, 2),
        "at_window_start": first,
        "at_window_end": last,
    }
    text = json.dumps(report, indent=2)
    print(text)
    (args.out / "bench.json").write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
