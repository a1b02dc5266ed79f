#!/usr/bin/env python3
"""CPU cost of the report's figures of a run beside the closed loop that produced it.

A study task is the lockstep closed loop
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`) plus the report's figures of merit
(:func:`slidercrank_analysis.analysis.analyse` of the run's arrays, then
:func:`slidercrank_analysis.merit.figures`). This prints, for ``--duration`` s of mechanism time
(default 40 s, the main job's run) and ``--repeats`` rounds, the CPU seconds of the loop and of
the figures beside each other, the figures split by step, and the figures' budget (issue 28:
0.1 CPU s beyond the loop for a 40 s run). CPU time (``time.process_time``) of this process
only; on a shared machine compare the ratios of one run. Example::

    nice -n 10 .venv/bin/python scripts/bench_analysis.py --duration 40 --repeats 3
"""

from __future__ import annotations

import argparse
import time

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import merit
from slidercrank_analysis.analysis import analyse, events, losses, measures, run_data_from_samples
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_analysis.offline import PLANT_YAML
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams

BUDGET_S = 0.1  # issue 28: the report's figures of a 40 s run beyond the loop [CPU s]


def main(argv: list[str] | None = None) -> int:
    """Run the loop and the figures ``--repeats`` times; print every round and the worst."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=40.0, help="mechanism time [s] (40)")
    ap.add_argument("--repeats", type=int, default=3, help="rounds (3)")
    args = ap.parse_args(argv)
    plant, imperfection, node = plant_setup(PLANT_YAML)
    ctrl = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    steps = round(args.duration * node.rate_hz)
    print(f"{args.duration:g} s of mechanism time ({steps} steps), plant.yaml + controller.yaml")
    header = f"{'round':>5} {'loop':>8} {'figures':>8} {'ratio':>7}   figures by step [CPU ms]"
    print(header)
    worst = 0.0
    for i in range(args.repeats):
        t = time.process_time()
        run = run_lockstep_offline(plant, imperfection, node, ctrl, steps)
        t_loop, t = time.process_time() - t, time.process_time()
        data = run_data_from_samples(run.samples, run.commands, run.events, plant)
        t_data, t = time.process_time() - t, time.process_time()
        an = analyse(data)
        t_an, t = time.process_time() - t, time.process_time()
        merit.figures(an)
        t_fig, t = time.process_time() - t, time.process_time()
        # The heaviest steps of analyse, timed once more on their own.
        s = data.samples
        events.dead_centre_passages(s.t, s.theta, 0.01)
        t_pass, t = time.process_time() - t, time.process_time()
        tps = events.turning_points_of(data)
        t_tp, t = time.process_time() - t, time.process_time()
        measures.equivalent_mass_series(s, tps, data.params)
        t_eq7, t = time.process_time() - t, time.process_time()
        losses.topic_counts(data)
        t_loss = time.process_time() - t
        total = t_data + t_an + t_fig
        worst = max(worst, total)
        ms = 1e3
        print(
            f"{i + 1:>5} {t_loop:>7.3f}s {total:>7.3f}s {total / t_loop:>7.2%}   "
            f"arrays {t_data * ms:.1f}, analyse {t_an * ms:.1f} (passages {t_pass * ms:.1f}, "
            f"turning points {t_tp * ms:.1f}, Eq. 7 {t_eq7 * ms:.1f}, losses {t_loss * ms:.1f}),"
            f" merit {t_fig * ms:.1f}"
        )
    scale = 40.0 / args.duration
    print(
        f"figures, worst round: {worst:.3f} CPU s ({worst * scale:.3f} s per 40 s run); "
        f"budget {BUDGET_S:g} s per 40 s run: {'within' if worst * scale <= BUDGET_S else 'OVER'}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
