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
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np
import pyarrow.parquet as pq
import yaml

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


# ---- the robustness study, whole, as its command runs it (issue 28, item 3) --------------------

ROBUSTNESS = st.STUDIES_DIR / "robustness_model_error.yaml"
TARGET_WALL_S = 60.0  # the goal: the study in <= 60 s on 2 workers
AIM_CPU_S = 90.0  # this session's aim: <= 45 CPU s per worker, everything included


def _tree(cmd: list[str], cwd: Path) -> tuple[float, float, int]:
    """Wall s, CPU s (user + system of the process and every child it waited for) and the
    return code of ``cmd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    # No bytecode written into the trees run (the baseline may be another's checkout).
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    rc = subprocess.run(cmd, cwd=cwd, env=env, stdout=subprocess.DEVNULL, check=False).returncode
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, rc


def _study_file(tmp: Path, grid: int) -> Path:
    """The robustness study, its k and m_p grids at ``grid`` points (9: the study as shipped)."""
    if grid == 9:
        return ROBUSTNESS
    doc = yaml.safe_load(ROBUSTNESS.read_text(encoding="utf-8"))
    for axis in doc["axes"]:
        if "grid" in axis:
            axis["grid"]["num"] = grid
    path = tmp / f"robustness_{grid}x{grid}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return path


def _study_run(tree: Path, study: Path, out: Path) -> dict[str, float]:
    """One run of ``slidercrank-study`` of ``tree`` (its own venv) on 2 workers."""
    python = str(tree / ".venv" / "bin" / "python")
    cmd = [python, "-m", "slidercrank_analysis.study", str(study), "--out", str(out)]
    cmd += ["--figures", str(out / "fig"), "--workers", "2", "--no-progress"]
    wall, cpu, rc = _tree(cmd, tree)
    table = pq.read_table(out / "results.parquet")
    task_cpu = table.column("cpu_s").to_numpy()
    return {"wall": wall, "cpu": cpu, "rc": rc, "tasks": table.num_rows, "sum": task_cpu.sum()}


def _same_results(a: Path, b: Path) -> bool:
    """Every column but the tasks' CPU seconds equal (the figures, to the bit)."""
    ta, tb = (pq.read_table(p / "results.parquet") for p in (a, b))
    keep = [c for c in ta.column_names if c != "cpu_s"]
    return bool(ta.select(keep).equals(tb.select(keep)))


def _split(tmp: Path, study_path: Path) -> dict[str, float]:
    """Where a task's CPU goes, in this process: one task of each strategy (CPU s per task), and
    the fixed costs of a run (imports, cluster start-up, figures; CPU s per run)."""
    from slidercrank_analysis.analysis import analyse, run_data_from_samples
    from slidercrank_analysis.study.spec import build_table, figures_of_merit

    study = st.load_study(study_path)
    firsts: dict[str, st.Task] = {}
    for task in study.tasks:
        firsts.setdefault(str(task.labels["strategy"]), task)
    store = st.Store(tmp / "split")
    store.create(study)
    parts = {"tables": 0.0, "simulation": 0.0, "merit": 0.0, "store": 0.0}
    clock = time.process_time
    for task in firsts.values():
        spec = task.spec
        t0 = clock()
        tables = {s: build_table(s, spec["params"][s]) for s in st.SECTIONS}
        t1 = clock()
        run = run_lockstep_offline(
            tables["plant"], tables["imperfection"], tables["node"], tables["controller"],
            int(spec["steps"]),
        )  # fmt: skip
        t2 = clock()
        data = run_data_from_samples(run.samples, run.commands, run.events, tables["plant"])
        result = figures_of_merit(analyse(data, cycles=int(spec["cycles"])), spec["outputs"])
        t3 = clock()
        store.write(task, {**result, "cpu_s": t3 - t0})
        t4 = clock()
        for key, dt in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=True):
            parts[key] += dt / len(firsts)
    py = sys.executable
    here = Path(__file__).resolve().parents[1]
    imports = "import slidercrank_analysis.study.cli, dask.distributed"
    parts["imports"] = _tree([py, "-c", imports], here)[1]
    cluster = (
        "import logging; from dask.distributed import Client, LocalCluster; "
        "from slidercrank_analysis.study.run import _warm_up; "
        "c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, "
        "dashboard_address=None, silence_logs=logging.ERROR); cl = Client(c); "
        "cl.run(_warm_up); cl.close(); c.close()"
    )
    parts["cluster"] = _tree([py, "-c", cluster], here)[1] - parts["imports"]
    table = store.collect(study)
    t0 = clock()
    st.plot_study(study, table, tmp / "split-fig")
    parts["figures"] = clock() - t0
    return parts


def robustness(baseline: Path | None, grid: int, repeats: int) -> int:
    """The robustness study on 2 workers, this tree beside ``baseline`` (today's path)."""
    tmp = Path(tempfile.mkdtemp(prefix="bench_study_robustness_"))
    here = Path(__file__).resolve().parents[1]
    trees = {"new": here, **({"today": baseline.resolve()} if baseline else {})}
    full = len(st.load_study(ROBUSTNESS).tasks)
    runs: dict[str, list[dict[str, float]]] = {k: [] for k in trees}
    try:
        study_path = _study_file(tmp, grid)
        n = len(st.load_study(study_path).tasks)
        print(f"# robustness study: {n} of its {full} tasks of 40 s, 2 workers; load {_load()}")
        for rep in range(repeats):
            for name, tree in trees.items():
                r = _study_run(tree, study_path, tmp / f"{name}-{rep}")
                runs[name].append(r)
                print(
                    f"  {name} ({tree}), run {rep + 1}: wall {r['wall']:.1f} s, CPU "
                    f"{r['cpu']:.1f} s (tasks {r['sum']:.1f}), rc {r['rc']:.0f}, "
                    f"load {_load()}",
                    flush=True,
                )
        same = (
            all(_same_results(tmp / f"new-{i}", tmp / f"today-{i}") for i in range(repeats))
            if baseline
            else None
        )
        parts = _split(tmp, study_path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)

    def row(name: str) -> tuple[float, float, float, float]:
        wall = float(np.median([r["wall"] for r in runs[name]]))
        cpu = float(np.median([r["cpu"] for r in runs[name]]))
        per_task = float(np.median([r["sum"] / r["tasks"] for r in runs[name]]))
        fixed = cpu - float(np.median([r["sum"] for r in runs[name]]))
        return wall, cpu, per_task, fixed + per_task * full

    print()
    print("| robustness study, 2 workers | " + " | ".join(trees) + " |")
    print("|---|" + "---|" * len(trees))
    rows = {name: row(name) for name in trees}
    for i, what in enumerate(
        ("wall s", "CPU s, whole process tree", "task CPU s (mean)", f"CPU s for {full} tasks")
    ):
        print(f"| {what} | " + " | ".join(f"{rows[k][i]:.3f}" for k in trees) + " |")
    if baseline:
        print(f"| results equal to today's (every figure, bit for bit) | {same} | |")
    print()
    print("Where the CPU goes (this tree, in-process; the first task of each strategy):")
    for key, what in (
        ("imports", "start-up and imports of the study command [s per run]"),
        ("cluster", "2 workers spawned, imports, closed [s per run]"),
        ("tables", "parameter tables [s per task]"),
        ("simulation", "lockstep: plant + guard + imperfection + controller [s per task]"),
        ("merit", "run data + analysis + figures of merit [s per task]"),
        ("store", "the task's Parquet part [s per task]"),
        ("figures", "the five heatmaps [s per run]"),
    ):
        print(f"  {what}: {parts[key]:.3f}")
    wall, _, _, total = rows["new"]
    print()
    extrapolated = "" if n == full else f" (extrapolated from {n} tasks)"
    print(f"Verdict{extrapolated}:")
    if n == full:
        print(f"  wall {wall:.1f} s <= {TARGET_WALL_S:g} s: {'PASS' if wall <= 60 else 'FAIL'}")
    print(
        f"  CPU {total:.1f} s / 2 = {total / 2:.1f} s <= {TARGET_WALL_S:g} s (load-independent):"
        f" {'PASS' if total / 2 <= TARGET_WALL_S else 'FAIL'}"
    )
    print(f"  CPU {total:.1f} s <= {AIM_CPU_S:g} s (the aim, margin): "
          f"{'PASS' if total <= AIM_CPU_S else 'FAIL'}")  # fmt: skip
    print(f"# load average after {_load()}")
    ok = all(r["rc"] == 0 for rs in runs.values() for r in rs) and same is not False
    return 0 if ok else 1


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tasks", type=int, default=16, help="runs per measurement (default 16)")
    ap.add_argument("--duration", type=float, default=10.0, help="mechanism s per run (10)")
    ap.add_argument("--repeats", type=int, default=2, help="alternations 1 / 2 workers (2)")
    ap.add_argument("--serial-tasks", type=int, default=4, help="runs timed serially (4)")
    ap.add_argument(
        "--robustness", action="store_true", help="time the robustness study instead (below)"
    )
    ap.add_argument(
        "--baseline", type=Path, default=None, help="--robustness: a checkout of today's path "
        "with its own .venv (scripts/setup.sh), e.g. /work/main; run beside this tree",
    )  # fmt: skip
    ap.add_argument("--grid", type=int, default=9, help="--robustness: k, m_p points (9)")
    args = ap.parse_args(argv)
    if args.robustness:
        return robustness(args.baseline, args.grid, args.repeats)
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
