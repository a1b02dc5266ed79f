#!/usr/bin/env python3
"""Throughput of slidercrank-study: runs/s on 1 and 2 local Dask workers, side by side.

One benchmark study (``--tasks`` runs of ``--duration`` s of mechanism time, the default
controller from rest with seeded start offsets) is run alternately on an embedded LocalCluster of
1 and of 2 worker processes (``--repeats`` times each, fresh output folders, the clusters'
start-up not counted), and serially in this process. Also measured in the same run:

* the per-task cost against today's ``scripts/compare_strategies.py`` path (its ``measure``:
  the same lockstep loop + analysis since the one-loop redesign) for the same runs, CPU seconds;
* where a task's time goes: one lockstep step (plant + guard + controller) against the plant's
  step alone, and the core's batch stepper (``integrator.make_batch_stepper``) per mechanism and
  step for batches of 1 … 256 mechanisms, i.e. what stepping many mechanisms per task as arrays
  could save at most while the controllers are still stepped one by one.

The machine is shared: the load average is printed before and after; compare the ratios of one
run, not single times. Example::

    nice -n 10 .venv/bin/python scripts/bench_study.py
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np

from slidercrank_analysis import study as st
from slidercrank_analysis.lockstep import run_lockstep_offline
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.integrator import make_batch_stepper
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_plant.plant_config import PlantNodeParams

sys.path.insert(0, str(Path(__file__).resolve().parent))
import compare_strategies  # today's path, measured as it is

STUDY = """
study: bench
seed: 15
duration: {duration}
random:
  draws: {tasks}
  params:
    node.rest_offset: {{uniform: [0.03, 0.07]}}
"""


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _per_step(fn: object, steps: int) -> float:
    t0 = time.process_time()
    fn()  # type: ignore[operator]
    return (time.process_time() - t0) / steps


def step_costs(steps: int = 5000) -> dict[str, float]:
    """CPU seconds per step: lockstep loop, plant alone, batch stepper per mechanism."""
    plant = PlantParams()
    ctrl = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    node = PlantNodeParams()
    out = {
        "lockstep": _per_step(
            lambda: run_lockstep_offline(plant, ImperfectionParams(), node, ctrl, steps), steps
        )
    }
    core = PlantCore(plant, rest_angle(plant) + 0.05)

    def plant_only() -> None:
        for _ in range(steps):
            core.step(0.5)

    out["plant_step"] = _per_step(plant_only, steps)
    controller = ActAndWaitController(ctrl)
    samples = [core.step(0.5) for _ in range(steps)]

    def controller_only() -> None:
        for s in samples:
            controller.step(s)

    out["controller_step"] = _per_step(controller_only, steps)
    batch = make_batch_stepper(plant)
    for n in (1, 16, 64, 256):
        th = np.full(n, rest_angle(plant) + 0.05)
        w = np.zeros(n)
        f = np.full(n, 0.5)
        reps = max(200, steps // max(1, n // 16))

        def stepped(
            th: np.ndarray = th, w: np.ndarray = w, f: np.ndarray = f, reps: int = reps
        ) -> None:
            a, b = th, w
            for _ in range(reps):
                a, b = batch(a, b, f)

        out[f"batch_{n}"] = _per_step(stepped, reps) / n
    return out


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", type=int, default=16, help="runs per measurement (default 16)")
    ap.add_argument("--duration", type=float, default=10.0, help="mechanism s per run (10)")
    ap.add_argument("--repeats", type=int, default=2, help="alternations 1 / 2 workers (2)")
    ap.add_argument("--serial-tasks", type=int, default=4, help="runs timed serially (4)")
    args = ap.parse_args(argv)
    print(f"# bench_study: {os.cpu_count()} cores, load average before {_load()}")
    tmp = Path(tempfile.mkdtemp(prefix="bench_study_"))
    try:
        path = tmp / "bench.yaml"
        path.write_text(STUDY.format(duration=args.duration, tasks=args.tasks))
        study = st.load_study(path)

        # Per-task cost, serially in this process: the study's task against compare_strategies.
        ctrl = replace(ControllerParams.from_ros_yaml(DEFAULT_YAML), mode="closed_loop")
        n = min(args.serial_tasks, len(study.tasks))
        t_study: list[float] = []
        t_compare: list[float] = []
        for task in study.tasks[:n]:
            t0 = time.process_time()
            res = st.run_task(task.spec)
            t_study.append(time.process_time() - t0)
            assert "error" not in res, res
            t0 = time.process_time()
            compare_strategies.measure(PlantParams(), ctrl, args.duration, None, 10)
            t_compare.append(time.process_time() - t0)

        rates: dict[int, list[float]] = {1: [], 2: []}
        shares: dict[int, list[float]] = {1: [], 2: []}  # CPU the workers got: Σ cpu_s / wall
        for rep in range(args.repeats):
            for workers in (1, 2):
                out = tmp / f"w{workers}-{rep}"
                o = st.run_study(study, out, workers=workers, progress=False, log=lambda _: None)
                assert o.ran == len(study.tasks) and not o.failed
                rates[workers].append(o.ran / o.wall_s)
                cpu = float(np.sum(o.table.column("cpu_s").to_numpy()))
                shares[workers].append(cpu / o.wall_s)
                print(
                    f"  {workers} worker(s), repeat {rep + 1}: {o.ran} runs in {o.wall_s:.1f} s "
                    f"= {o.ran / o.wall_s:.2f} runs/s, workers got {cpu / o.wall_s:.2f} cores "
                    f"(load {_load()})",
                    flush=True,
                )
        costs = step_costs()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    r1, r2 = (float(np.median(rates[w])) for w in (1, 2))
    ms = 1e3
    print()
    print(f"Study: {args.tasks} runs of {args.duration:g} s (default controller, from rest)")
    print()
    print("| measure | value |")
    print("|---|---|")
    print(f"| runs/s, 1 worker (median of {args.repeats}) | {r1:.3f} |")
    print(f"| runs/s, 2 workers (median of {args.repeats}) | {r2:.3f} |")
    print(f"| 2 workers / 1 worker | {r2 / r1:.2f}x (target >= 1.8x on an idle machine) |")
    c1, c2 = (float(np.median(shares[w])) for w in (1, 2))
    print(f"| cores the workers got (Σ task CPU / wall), 1 / 2 workers | {c1:.2f} / {c2:.2f} |")
    print(
        f"| runs per CPU-second of the workers, 1 / 2 workers | {r1 / c1:.3f} / {r2 / c2:.3f} "
        "(equal: Dask adds no per-run cost; the speed-up is the CPU the machine gives) |"
    )
    print(f"| CPU s per task, study (lockstep loop + report figures) | {np.mean(t_study):.3f} |")
    print(
        f"| CPU s per task, compare_strategies.measure | "
        f"{np.mean(t_compare):.3f} ({np.mean(t_study) / np.mean(t_compare):.2f}x) |"
    )
    print(
        f"| CPU µs per lockstep step (plant + guard + controller) | {costs['lockstep'] * 1e6:.1f} |"
    )
    print(f"| CPU µs per plant step (PlantCore.step alone) | {costs['plant_step'] * 1e6:.1f} |")
    print(f"| CPU µs per controller step alone | {costs['controller_step'] * 1e6:.1f} |")
    for n in (1, 16, 64, 256):
        print(
            f"| CPU µs per mechanism-step, batch stepper, {n} mechanisms | "
            f"{costs[f'batch_{n}'] * 1e6:.2f} |"
        )
    rest = costs["lockstep"] - costs["plant_step"]
    best = costs["lockstep"] / (rest + costs["batch_256"])
    print(
        f"| lockstep step without the plant (guard, controller, sample) | {rest * 1e6:.1f} µs; "
        f"batch plant at 256: at most {best:.2f}x per step |"
    )
    print()
    print(f"# load average after {_load()}; ms per task at 2 workers {ms / r2:.0f}")
    if not math.isfinite(r2 / r1):
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
