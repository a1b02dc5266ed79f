#!/usr/bin/env python3
"""Whether the plant's and the controller's per-sample Python grows with the run's length.

One process, no middleware: the plant's per-sample path (the emulated device through
:class:`~slidercrank_driver.supervisor.DeviceSupervisor`, the command path, the timing window,
the CDR encoding) and the controller node's (decode, pairing, core, encode; its publish
replaced by a list), closed in lockstep, with the
:class:`~slidercrank_interface.hot_loop.IdleCollector` run after each sample as the loop runs
it. Printed per block of simulated seconds: CPU per sample (controller, plant step, all), the
unfrozen objects the collector tracks, and each generation's collections (count, longest).
Figures only; docs/realtime.md has the runs.

    .venv/bin/python scripts/bench_hot_path_growth.py [--seconds 60] [--block 5]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import rclpy
from rclpy.context import Context

from slidercrank_analysis.lockstep import plant_setup
from slidercrank_controller.controller_node import ControllerNode
from slidercrank_driver.command_path import CommandPath
from slidercrank_driver.status import TimingWindow
from slidercrank_driver.supervisor import DeviceSupervisor
from slidercrank_interface.cdr import decode_command, encode_joint_state, encode_wrench
from slidercrank_interface.hardware import ActuatorGuard
from slidercrank_interface.hot_loop import IdleCollector
from slidercrank_plant.emulated import EmulatedDevice

PLANT_YAML = Path(__file__).resolve().parents[1] / "ros_ws/src/slidercrank_plant/config/plant.yaml"


def _options(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated seconds (60)")
    ap.add_argument("--block", type=float, default=5.0, help="seconds per printed line (5)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the closed loop in one process and print the figures per block."""
    args = _options(argv)
    plant, imperfection, node_params = plant_setup(PLANT_YAML)
    device = EmulatedDevice(plant, imperfection, node_params)
    device.open()
    device.enable()
    guard = ActuatorGuard(node_params.limits)
    guard.set_active(True, 0.0)
    supervisor = DeviceSupervisor(device, guard, node_params.period_ns, node_params.max_speed)
    path = CommandPath(guard, node_params.period_ns, lockstep=True)
    timing = TimingWindow()
    from slidercrank_interface.ros_env import apply_isolation_defaults

    apply_isolation_defaults()  # the controller node joins a graph: localhost, a private domain
    context = Context()
    rclpy.init(context=context)
    ctrl = ControllerNode(context=context, batched=True)
    sent: list[bytes] = []
    ctrl._send_command = sent.append  # (no middleware)
    collections: dict[int, list[float]] = {0: [], 1: [], 2: []}
    started = [0.0]

    def on_gc(phase: str, info: dict[str, Any]) -> None:
        if phase == "start":
            started[0] = time.perf_counter()
        else:
            collections[info["generation"]].append(time.perf_counter() - started[0])

    gc.callbacks.append(on_gc)
    collector = IdleCollector()
    collector.start()
    sample = supervisor.first()
    path.begin(0, 0.0)
    dt = node_params.period_ns / 1e9
    steps, block = int(args.seconds / dt), max(1, int(args.block / dt))
    cpu = [0.0, 0.0]  # controller, plant step
    t0 = time.thread_time()
    for k in range(steps):
        stamp = path.stamp_ns()
        js = encode_joint_state(
            stamp, (sample.theta, sample.x_p), (sample.theta_dot, sample.v_p), (0.0, sample.force)
        )
        wrench = encode_wrench(stamp, (sample.rod_load_x, sample.rod_load_y, 0.0))
        path.published(k * dt)
        timing.published(k * dt)
        c0 = time.thread_time()
        ctrl._on_joint_state(js)
        ctrl._on_rod_load(wrench)
        ctrl.after_wake()
        cpu[0] += time.thread_time() - c0
        decoded = decode_command(sent.pop())
        assert decoded is not None
        path.on_command(decoded[3], decoded[1], decoded[2], k * dt)
        if k % 100 == 0:
            timing.close(k * dt, dt, path.latencies)
        c0 = time.thread_time()
        sample = supervisor.step(path.plant_now(), path.k + 1)
        path.k += 1
        cpu[1] += time.thread_time() - c0
        collector.collect_due()
        if (k + 1) % block == 0:
            total = time.thread_time() - t0
            gens = ", ".join(
                f"gen{g} {len(v)} (max {1e3 * max(v, default=0.0):.2f} ms)"
                for g, v in collections.items()
            )
            print(
                f"{(k + 1) * dt:6.0f} s: CPU per sample {1e6 * total / block:6.1f} us "
                f"(controller {1e6 * cpu[0] / block:5.1f}, "
                f"plant step {1e6 * cpu[1] / block:5.1f}); "
                f"unfrozen tracked objects {len(gc.get_objects())}; collections {gens}",
                flush=True,
            )
            t0, cpu = time.thread_time(), [0.0, 0.0]
            collections = {0: [], 1: [], 2: []}
    collector.stop()
    ctrl.destroy_node()
    rclpy.shutdown(context=context)
    return 0


if __name__ == "__main__":
    sys.exit(main())
