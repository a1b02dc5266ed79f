#!/usr/bin/env python3
"""Speed of the offline closed loop: today's pure-Python plant step beside the compiled one.

Measured in one run, CPU seconds of this process (``time.process_time``), so the figures hold on
a shared machine as ratios:

* per 1 kHz step, µs: the plant step alone, through :class:`PlantCore` (compiled, the path the
  node and every offline loop take) and through the readable Python reference it was before
  (:func:`integrator.make_reference_stepper` + :func:`rod_load.make_pin_state`, the same numbers
  bit for bit); perfect and with the rig of ``rig_imperfections.yaml`` (noise 1x, lag, delay,
  quantisation); the
  actuator guard, the controller, the lockstep loop's sample re-stamping; and the whole
  lockstep step (:func:`run_lockstep_offline`: plant + guard + imperfection + controller) both
  ways, with the real-time factor per core it gives;
* per study task (one run of ``--duration`` s of the robustness study, ``--task``): the task
  both ways, and the report's figures alone (run data + analysis + figures of merit).

Example::

    nice -n 10 .venv/bin/python scripts/bench_offline.py
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import math
import os
import statistics
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import analysis as ana
from slidercrank_analysis import lockstep
from slidercrank_analysis import study as st
from slidercrank_analysis.study.spec import build_table
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits
from slidercrank_interface.sample import Sample
from slidercrank_model import plant as plant_module
from slidercrank_model.imperfection import Imperfection, ImperfectionParams, _quantise
from slidercrank_model.integrator import make_reference_stepper, make_split_acceleration
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_model.rod_load import make_pin_state

REPO = Path(__file__).resolve().parents[1]
STUDIES = REPO / "ros_ws/src/slidercrank_analysis/config/studies"


class ReferenceImperfection(Imperfection):
    """:class:`Imperfection` as it measured before: one numpy draw of 4 normals per sample."""

    def measure(self, true: Sample) -> Sample:
        """The sample as the rig's sensors report it (the old per-sample draw)."""
        p = self.params
        n = self._rng.standard_normal(4)
        return Sample(
            t=true.t,
            theta=_quantise(true.theta + p.theta_noise_std * float(n[0]), p.theta_resolution),
            theta_dot=true.theta_dot,
            x_p=_quantise(true.x_p + p.x_p_noise_std * float(n[1]), p.x_p_resolution),
            v_p=true.v_p,
            rod_load_x=true.rod_load_x + p.rod_load_noise_std * float(n[2]),
            rod_load_y=true.rod_load_y + p.rod_load_noise_std * float(n[3]),
            force=true.force,
        )


class ReferencePlantCore(PlantCore):
    """:class:`PlantCore` as it stepped before the compiled step: the pure-Python reference.

    The same numbers bit for bit (tests/core/test_fastcore.py); only the execution differs.
    """

    def __init__(self, params: PlantParams, *args: Any, **kwargs: Any) -> None:
        super().__init__(params, *args, **kwargs)
        stepper = make_reference_stepper(params, self.dt)
        pin_state = make_pin_state(params)

        def advance(th: float, w: float, force: float, t: float) -> Sample:
            thn, wn, wd = stepper(th, w, force)
            x_p, v_p, r_x, r_y = pin_state(thn, wn, wd, force)
            return Sample(t, thn, wn, x_p, v_p, r_x, r_y, force)

        self._advance = advance  # type: ignore[method-assign]
        self._split = make_split_acceleration(params)  # type: ignore[method-assign]
        self._pin_state = pin_state  # type: ignore[method-assign]
        self._new_sample = Sample  # type: ignore[method-assign]
        if self._imperfection is not None:
            self._imperfection = ReferenceImperfection(self._imperfection.params, self.dt)
        self.reset(self.theta, self.theta_dot)


@contextlib.contextmanager
def plant_class(cls: type[PlantCore]) -> Iterator[None]:
    """Every loaded module's ``PlantCore`` name bound to ``cls`` for the duration."""
    original = plant_module.PlantCore  # this module's own name is among those rebound
    patched = [m for m in list(sys.modules.values()) if getattr(m, "PlantCore", None) is original]
    for m in patched:
        m.PlantCore = cls  # type: ignore[attr-defined]
    try:
        yield
    finally:
        for m in patched:
            m.PlantCore = original  # type: ignore[attr-defined]


def cpu(fn: Callable[[], object]) -> float:
    """CPU seconds of one call of ``fn``."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def best_task(name: str, label: str) -> dict[str, Any]:
    """The spec of the study task whose labels contain ``label`` (e.g. ``default``)."""
    study = st.load_study(STUDIES / name)
    for task in study.tasks:
        if label in str(task.labels):
            return dict(task.spec)
    raise SystemExit(f"no task of {name} matches {label!r}")


def print_rows(
    rows: list[tuple[str, list[float], list[float] | None]], scale: float, digits: int
) -> None:
    """Table rows: the median of each path then every run, and today / new."""

    def fmt(xs: list[float]) -> str:
        every = ", ".join(f"{x * scale:.{digits}f}" for x in xs)
        return f"{statistics.median(xs) * scale:.{digits}f} ({every})"

    for what, new_s, old_s in rows:
        if old_s is None:
            print(f"| {what} | {fmt(new_s)} | (same code) | |")
        else:
            ratio = statistics.median(old_s) / statistics.median(new_s)
            print(f"| {what} | {fmt(new_s)} | {fmt(old_s)} | {ratio:.1f}x |")


def main(argv: list[str] | None = None) -> int:
    """Measure and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per loop measurement")
    ap.add_argument("--duration", type=float, default=40.0, help="mechanism s per task (40)")
    ap.add_argument("--task", default="default", help="robustness-study task label to run")
    ap.add_argument("--repeats", type=int, default=3, help="alternations new / today (3)")
    args = ap.parse_args(argv)
    n = args.steps
    print(
        f"# bench_offline: {os.cpu_count()} cores, load average before "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}",
        flush=True,
    )

    spec = best_task("robustness_model_error.yaml", args.task)
    spec["steps"] = round(args.duration * float(spec["params"]["node"]["rate_hz"]))
    tables = {s: build_table(s, spec["params"][s]) for s in st.SECTIONS}
    plant, node, ctrl = tables["plant"], tables["node"], tables["controller"]
    # The rig of rig_imperfections.yaml: noise 1x, lag 5 ms, delay 2, 12-bit / 10 µm encoders.
    rig_noise = ImperfectionParams(
        seed=1,
        theta_noise_std=1.0e-3,
        x_p_noise_std=20.0e-6,
        rod_load_noise_std=0.2,
        actuator_time_constant=0.005,
        actuator_delay_steps=2,
        theta_resolution=2.0 * math.pi / 4096,
        x_p_resolution=10.0e-6,
    )
    theta0 = node.start_angle(plant)
    perfect = ImperfectionParams()
    reps = args.repeats
    # (what, [new per repeat], [today's per repeat] or None), CPU s per step
    rows: list[tuple[str, list[float], list[float] | None]] = []

    def measure(what: str, new: Callable[[], object], old: Callable[[], object] | None) -> None:
        """``reps`` alternations of the new and today's path, CPU s per step."""
        a: list[float] = []
        b: list[float] = []
        for _ in range(reps):
            a.append(cpu(new) / n)
            if old is not None:
                b.append(cpu(old) / n)
        rows.append((what, a, b if old is not None else None))
        print(f"  measured: {what}", flush=True)

    def plant_loop(cls: type[PlantCore], imp: ImperfectionParams) -> Callable[[], None]:
        core = cls(plant, theta0, imperfection=imp)
        force = (0.0, 1.0, 0.0, -1.0)

        def loop() -> None:
            step = core.step
            for k in range(n):
                step(force[(k >> 7) & 3])

        return loop

    def old_path(fn: Callable[[], object]) -> Callable[[], object]:
        def run() -> object:
            with plant_class(ReferencePlantCore):
                return fn()

        return run

    for imp, what in ((perfect, "perfect"), (rig_noise, "rig imperfection")):
        measure(
            f"plant step ({what})", plant_loop(PlantCore, imp), plant_loop(ReferencePlantCore, imp)
        )

    guard = ActuatorGuard(ActuatorLimits(node.force_limit, node.command_timeout))
    guard.set_active(True, 0.0)

    def guard_loop() -> None:
        for k in range(n):
            now = k / 1000.0
            guard.command(0.5, now, 0.0)
            guard.force_at(now)

    measure("actuator guard (command + force_at)", guard_loop, None)
    samples = lockstep.run_lockstep_offline(plant, perfect, node, ctrl, n).samples[:n]

    def controller_loop() -> None:
        step = ActAndWaitController(ctrl).step
        for s in samples:
            step(s)

    measure("controller step (the samples of a lockstep run)", controller_loop, None)

    def restamp() -> None:
        replace = dataclasses.replace
        for k, s in enumerate(samples):
            replace(s, t=k * 1_000_000 / 1e9)

    measure("sample re-stamped in the loop (dataclasses.replace)", restamp, None)

    def construct() -> None:
        for s in samples:
            Sample(s.t, s.theta, s.theta_dot, s.x_p, s.v_p, s.rod_load_x, s.rod_load_y, s.force)

    measure("Sample(...) by its dataclass __init__", construct, None)
    loops = []
    for imp, what in ((perfect, "perfect"), (rig_noise, "rig imperfection")):

        def loop(imp: ImperfectionParams = imp) -> object:
            return lockstep.run_lockstep_offline(plant, imp, node, ctrl, n)

        measure(f"lockstep step, whole loop ({what})", loop, old_path(loop))
        loops.append(rows[-1])

    # One study task (lockstep run + report figures), and the report figures alone.
    run = lockstep.run_lockstep_offline(plant, tables["imperfection"], node, ctrl, spec["steps"])

    def figures() -> None:
        data = ana.run_data_from_samples(run.samples, run.commands, run.events, plant)
        st.figures_of_merit(ana.analyse(data, cycles=int(spec["cycles"])), spec["outputs"])

    task_rows: list[tuple[str, list[float], list[float] | None]] = []
    a: list[float] = []
    b: list[float] = []
    f: list[float] = []
    for _ in range(reps):
        a.append(cpu(lambda: st.run_task(spec)))
        b.append(cpu(old_path(lambda: st.run_task(spec))))
        f.append(cpu(figures))
    task_rows.append(("run_task (lockstep + report figures)", a, b))
    task_rows.append(("report figures alone (run data + analyse + figures of merit)", f, None))

    print()
    print(f"Per 1 kHz step, CPU µs: median ({reps} alternating runs of {n} steps each)")
    print()
    print("| what | compiled core (new) | pure-Python reference (today) | today / new |")
    print("|---|---|---|---|")
    print_rows(rows, 1e6, 2)
    for what, new_s, old_s in loops:
        assert old_s is not None
        print(
            f"| real time per core, {what.split(', ')[1]} | "
            f"{1e-3 / statistics.median(new_s):.0f}x | {1e-3 / statistics.median(old_s):.0f}x | |"
        )
    print()
    print(
        f"Study task: {spec['steps']} steps ({args.duration:g} s), robustness task "
        f"{args.task!r}, CPU s: median ({reps} alternating runs)"
    )
    print()
    print("| what | new | today | today / new |")
    print("|---|---|---|---|")
    print_rows(task_rows, 1.0, 3)
    t_new, t_old = statistics.median(a), statistics.median(b)
    print(
        f"| real time per core, whole task | {args.duration / t_new:.0f}x | "
        f"{args.duration / t_old:.0f}x | |"
    )
    print()
    print(f"# load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if math.isfinite(t_new) else 1


if __name__ == "__main__":
    sys.exit(main())
