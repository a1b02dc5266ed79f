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
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from slidercrank_analysis import analysis as ana
from slidercrank_analysis import lockstep
from slidercrank_analysis import study as st
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits
from slidercrank_interface.sample import Sample
from slidercrank_model import plant as plant_module
from slidercrank_model.imperfection import Imperfection, ImperfectionParams, _quantise
from slidercrank_model.integrator import make_reference_stepper, make_split_acceleration
from slidercrank_model.params import PlantParams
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
            return Sample(
                t=t,
                theta=thn,
                theta_dot=wn,
                x_p=x_p,
                v_p=v_p,
                rod_load_x=r_x,
                rod_load_y=r_y,
                force=force,
            )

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
    patched = [m for m in list(sys.modules.values()) if getattr(m, "PlantCore", None) is PlantCore]
    for m in patched:
        m.PlantCore = cls  # type: ignore[attr-defined]
    try:
        yield
    finally:
        for m in patched:
            m.PlantCore = PlantCore  # type: ignore[attr-defined]
    assert plant_module.PlantCore is PlantCore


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


def main(argv: list[str] | None = None) -> int:
    """Measure and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=20000, help="steps per loop measurement")
    ap.add_argument("--duration", type=float, default=40.0, help="mechanism s per task (40)")
    ap.add_argument("--task", default="default", help="robustness-study task label to run")
    args = ap.parse_args(argv)
    n = args.steps
    print(
        f"# bench_offline: {os.cpu_count()} cores, load average before "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}",
        flush=True,
    )

    spec = best_task("robustness_model_error.yaml", args.task)
    spec["steps"] = round(args.duration * float(spec["params"]["node"]["rate_hz"]))
    tables = {s: st._build(s, spec["params"][s]) for s in st.SECTIONS}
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
    rows: list[tuple[str, float, float | None]] = []  # (what, new µs, today's µs)

    def plant_steps(cls: type[PlantCore], imp: ImperfectionParams) -> float:
        core = cls(plant, theta0, imperfection=imp)
        force = (0.0, 1.0, 0.0, -1.0)

        def loop() -> None:
            step = core.step
            for k in range(n):
                step(force[(k >> 7) & 3])

        return cpu(loop) / n

    perfect = ImperfectionParams()
    for imp, what in ((perfect, "perfect"), (rig_noise, "with imperfection")):
        rows.append(
            (
                f"plant step ({what})",
                plant_steps(PlantCore, imp),
                plant_steps(ReferencePlantCore, imp),
            )
        )

    guard = ActuatorGuard(ActuatorLimits(node.force_limit, node.command_timeout))
    guard.set_active(True, 0.0)

    def guard_loop() -> None:
        for k in range(n):
            now = k / 1000.0
            guard.command(0.5, now, 0.0)
            guard.force_at(now)

    rows.append(("actuator guard (command + force_at)", cpu(guard_loop) / n, None))
    run = lockstep.run_lockstep_offline(plant, perfect, node, ctrl, n)
    samples = run.samples[:n]
    controller = ActAndWaitController(ctrl)

    def controller_loop() -> None:
        step = controller.step
        for s in samples:
            step(s)

    rows.append(("controller step (its samples of a lockstep run)", cpu(controller_loop) / n, None))

    def restamp() -> None:
        replace = dataclasses.replace
        for k, s in enumerate(samples):
            replace(s, t=k * 1_000_000 / 1e9)

    rows.append(("sample re-stamped (dataclasses.replace)", cpu(restamp) / n, None))

    def construct() -> None:
        for s in samples:
            Sample(s.t, s.theta, s.theta_dot, s.x_p, s.v_p, s.rod_load_x, s.rod_load_y, s.force)

    rows.append(("Sample(...) constructed (8 positional)", cpu(construct) / n, None))

    loops: dict[str, tuple[float, float]] = {}
    for imp, what in ((perfect, "perfect"), (rig_noise, "with imperfection")):
        new = cpu(lambda imp=imp: lockstep.run_lockstep_offline(plant, imp, node, ctrl, n)) / n
        with plant_class(ReferencePlantCore):
            old = cpu(lambda imp=imp: lockstep.run_lockstep_offline(plant, imp, node, ctrl, n)) / n
        loops[what] = (new, old)
        rows.append((f"lockstep step, whole loop ({what})", new, old))

    # One study task: lockstep run + report figures, and the figures alone.
    t_new = cpu(lambda: st.run_task(spec))
    with plant_class(ReferencePlantCore):
        t_old = cpu(lambda: st.run_task(spec))
    run = lockstep.run_lockstep_offline(plant, tables["imperfection"], node, ctrl, spec["steps"])

    def figures() -> None:
        data = ana.run_data_from_samples(run.samples, run.commands, run.events, plant)
        st.figures_of_merit(ana.analyse(data, cycles=int(spec["cycles"])), spec["outputs"])

    t_fig = cpu(figures)

    print()
    print(f"Per 1 kHz step, CPU µs ({n} steps)")
    print()
    print("| what | compiled core (new) | pure-Python reference (today) | ratio |")
    print("|---|---|---|---|")
    for what, new, old in rows:
        old_s = f"{old * 1e6:.2f}" if old is not None else "(same)"
        ratio = f"{old / new:.1f}x" if old is not None else ""
        print(f"| {what} | {new * 1e6:.2f} | {old_s} | {ratio} |")
    for what, (new, old) in loops.items():
        print(
            f"| real time per core, lockstep loop ({what}) | {1e-3 / new:.0f}x | "
            f"{1e-3 / old:.0f}x | |"
        )
    print()
    print(f"Study task: {spec['steps']} steps ({args.duration:g} s), robustness task {args.task!r}")
    print()
    print("| what | CPU s (new) | CPU s (today) | ratio |")
    print("|---|---|---|---|")
    print(
        f"| run_task (lockstep + report figures) | {t_new:.3f} | {t_old:.3f} | "
        f"{t_old / t_new:.1f}x |"
    )
    print(f"| report figures alone (run data + analyse + figures of merit) | {t_fig:.3f} | | |")
    print(
        f"| real time per core, whole task | {args.duration / t_new:.0f}x | "
        f"{args.duration / t_old:.0f}x | |"
    )
    print()
    print(f"# load average after {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0 if math.isfinite(t_new) else 1


if __name__ == "__main__":
    sys.exit(main())
