#!/usr/bin/env python3
"""Paper law vs the project's default law vs the issue-8 strategy, side by side (one table).

Each strategy is the controller of ``--params`` (default the package's ``config/controller.yaml``)
with a few parameters changed (:data:`STRATEGIES`), run from rest (resting angle + 0.05 rad) on
the offline core for ``--duration`` seconds, and measured with the run analysis of
``slidercrank_analysis.analysis`` (the one the bag report uses), so every column is measured the
same way: time to rotation (confirmed: the second dead centre passed in one direction), start-up
peak rod load (up to that time + 0.25 s), steady frequency and rod load at the turning points and
cycle peak (means over the last ``--cycles`` cycles, default 50 ≈ 10 s: the default law's
dead-centre load wanders by ±0.7 N over seconds, so 10 cycles are a noisy measure), peak
actuator force, energy spent (∫ |F v_p| dt over
the run, and up to rotation).

``--rig`` adds the plant's sensor noise and actuator lag (the rig model, :data:`RIG`).
``--force-scan`` shows where the start-up limit is: for each launch height F it gives the lowest
turning-point energy from which one stroke can still pass a dead centre at the resonance speed,
the rod load the model predicts at that turning point, and the start-up peak measured in a run.

Prints one markdown table and writes it with the numbers as JSON to ``--out``
(``compare.md``, ``compare.json``; ``force_scan.md`` / ``.json`` for the scan).

Examples::

    .venv/bin/python scripts/compare_strategies.py --out runs/compare
    .venv/bin/python scripts/compare_strategies.py --rig --out runs/compare-rig
    .venv/bin/python scripts/compare_strategies.py --force-scan 0.8,1,1.25,1.5,2,2.5,3
"""

from __future__ import annotations

import json
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import offline
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.startup import DEAD_CENTRE_ANGLE, EnergyStartup
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    existing_path,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.table import ParameterError, replaced
from slidercrank_model import dynamics as dyn
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.kinematics import x_p as piston_position
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.rod_load import rod_load

#: name -> (column title, parameter changes on top of the YAML).
STRATEGIES: dict[str, tuple[str, dict[str, Any]]] = {
    "paper": ("paper law (as printed)", {"law": "paper", "startup": "law"}),
    "default": ("default law ('resonance')", {"law": "resonance", "startup": "law"}),
    "strategy": (
        "issue 8: start-up 'energy' + law 'extremum'",
        {"law": "extremum", "startup": "energy"},
    ),
    "energy-resonance": (
        "start-up 'energy' + law 'resonance'",
        {"law": "resonance", "startup": "energy"},
    ),
    "seek": (
        "law 'seek' (exact switch-off)",
        {"law": "seek", "startup": "law", "exact_switch_off": True},
    ),
    "seek-energy": (
        "start-up 'energy' + law 'seek'",
        {"law": "seek", "startup": "energy", "exact_switch_off": True},
    ),
    "strategy-tp": (
        "start-up 'energy' + 'extremum' on turning points",
        {"law": "extremum", "startup": "energy", "extremum.cost": "turning_points"},
    ),
}

#: The imperfection model of ``--rig``: the noise and lag the default law's tests use.
RIG = ImperfectionParams(
    seed=11,
    theta_noise_std=1e-3,
    x_p_noise_std=20e-6,
    rod_load_noise_std=0.2,
    actuator_time_constant=2e-3,
)


def measure(
    plant: PlantParams,
    ctrl: ControllerParams,
    duration: float,
    rig: ImperfectionParams | None,
    cycles: int = 50,
) -> dict[str, Any]:
    """One run from rest, measured by the run analysis (steady: the last ``cycles`` cycles)."""
    res = offline.run(plant, ctrl, duration, imperfection=rig, cycles=cycles)
    a, controller = res.analysis, res.lockstep.controller
    assert controller is not None
    onset, load, act = a.onset, a.rod_load, a.actuator
    return {
        "time_to_rotation_s": onset.t_confirmed if onset.reached else None,
        "rotating_at_end": onset.rotating_at_end,
        "startup_peak_N": load.startup_peak,
        "startup_peak_t_s": load.startup_peak_t,
        "overall_peak_N": load.overall_peak,
        "steady_frequency_Hz": a.steady_frequency,
        "tp_load_mean_N": load.turning_points_mean,
        "tp_load_max_N": load.turning_points_max,
        "cycle_peak_mean_N": load.cycle_peak_mean,
        "cycle_peak_max_N": load.cycle_peak_max,
        "peak_force_N": act.peak_force,
        "energy_abs_J": act.energy_abs,
        "energy_net_J": act.energy_net,
        "energy_startup_J": act.energy_startup,
        "startup_restarts": controller.startup_restarts,
    }


def _job(
    args: tuple[str, dict[str, Any], float, bool, str, int],
) -> tuple[str, dict[str, Any], float]:
    name, changes, duration, use_rig, yaml, cycles = args
    t0 = time.monotonic()
    ctrl = replaced(ControllerParams.from_ros_yaml(yaml), {"mode": "closed_loop", **changes})
    res = measure(PlantParams(), ctrl, duration, RIG if use_rig else None, cycles)
    return name, res, time.monotonic() - t0


def _f(value: float | None, digits: int = 2) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "—"
    return f"{value:.{digits}f}"


ROWS: list[tuple[str, str, int]] = [
    ("time to rotation [s]", "time_to_rotation_s", 2),
    ("start-up peak rod load [N]", "startup_peak_N", 2),
    ("steady frequency [Hz]", "steady_frequency_Hz", 3),
    ("steady rod load at the turning points, mean [N]", "tp_load_mean_N", 2),
    ("steady cycle-peak rod load, mean [N]", "cycle_peak_mean_N", 2),
    ("steady cycle-peak rod load, max [N]", "cycle_peak_max_N", 2),
    ("largest rod load of the run [N]", "overall_peak_N", 2),
    ("peak actuator force [N]", "peak_force_N", 2),
    ("energy spent ∫ abs(F v_p) dt, whole run [J]", "energy_abs_J", 2),
    ("energy spent until rotation [J]", "energy_startup_J", 3),
]


def table(results: dict[str, dict[str, Any]], header: str) -> str:
    """The markdown table: one row per figure, one column per strategy."""
    names = list(results)
    lines = [
        header,
        "",
        "| | " + " | ".join(STRATEGIES[n][0] for n in names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for title, key, digits in ROWS:
        cells = [_f(results[n][key], digits) for n in names]
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    ends = ["rotating" if results[n]["rotating_at_end"] else "not rotating" for n in names]
    lines.append("| at the end of the run | " + " | ".join(ends) + " |")
    return "\n".join(lines) + "\n"


# ---- the start-up limit ----------------------------------------------------------------------


def force_scan(
    forces: list[float], yaml: str, duration: float, workers: int
) -> tuple[str, list[dict[str, Any]]]:
    """The lowest start-up peak against the launch height (see the module docstring)."""
    plant = PlantParams()
    base = replace(ControllerParams.from_ros_yaml(yaml), startup="energy", law="resonance")
    v_dc = float(dyn.potential_energy(0.0, plant))
    rows: list[dict[str, Any]] = []
    jobs = []
    for f in forces:
        ctrl = replaced(base, {"energy.force": f, "pulse_max": max(base.pulse_max, f)})
        row: dict[str, Any] = {"force_N": f}
        try:
            st = EnergyStartup(
                plant,
                replace(ctrl.energy, actuator_lead=0.0),
                float(piston_position(0.5 * math.pi, plant)),
            )
        except ValueError as exc:
            row["feasible"] = False
            row["reason"] = str(exc)
            rows.append(row)
            continue
        row["feasible"] = True
        # The last turning point before the passing stroke, per side (branch of the rest angle):
        # its energy below the separatrix and the rod load there with the launch switched on.
        worst = 0.0
        for side in DEAD_CENTRE_ANGLE:
            for b in (1, -1):
                pt = st.pump[(side, b)]
                th = pt.turning_angle
                if not (0.0 < th < math.pi):  # the branch a start from 85° oscillates on
                    continue
                sign = 1.0 if side.name == "BDC" else -1.0  # the next launch goes away from it
                thdd = float(dyn.acceleration(th, 0.0, sign * f, plant))
                rx, ry = rod_load(th, 0.0, thdd, sign * f, plant)
                worst = max(worst, math.hypot(float(rx), float(ry)))
                row[f"below_separatrix_{side.name}_mJ"] = 1e3 * (v_dc - pt.energy)
                row[f"turning_angle_{side.name}_deg"] = math.degrees(th)
        row["predicted_peak_N"] = worst
        rows.append(row)
        jobs.append((f"F={f:g}", {"energy.force": f, "pulse_max": ctrl.pulse_max}, f))
    todo = [
        (name, {"law": "resonance", "startup": "energy", **ch}, duration, False, yaml, 10)
        for name, ch, _ in jobs
    ]
    with ProcessPoolExecutor(max_workers=workers) as ex:
        measured = {name: res for name, res, _ in ex.map(_job, todo)}
    for row in rows:
        res = measured.get(f"F={row['force_N']:g}")
        if res is not None:
            row["measured_startup_peak_N"] = res["startup_peak_N"]
            row["time_to_rotation_s"] = res["time_to_rotation_s"]
    lines = [
        "Start-up 'energy' against the launch height F (offline core, Table 1, from rest; the "
        "energy must jump the band around the separatrix V_dc = 0.1856 J in one stroke)",
        "",
        "| F [N] | last turning point below V_dc (TDC / BDC side) [mJ] | its angle (TDC / BDC "
        "side) [°] | predicted rod load there [N] | measured start-up peak [N] | time to "
        "rotation [s] |",
        "|---|---|---|---|---|---|",
    ]
    for row in rows:
        if not row["feasible"]:
            lines.append(
                f"| {row['force_N']:g} | no turning point from which one stroke passes | — | — "
                "| — | — |"
            )
            continue
        lines.append(
            f"| {row['force_N']:g} | {_f(row.get('below_separatrix_TDC_mJ'), 1)} / "
            f"{_f(row.get('below_separatrix_BDC_mJ'), 1)} | "
            f"{_f(row.get('turning_angle_TDC_deg'), 1)} / {_f(row.get('turning_angle_BDC_deg'), 1)}"
            f" | {_f(row['predicted_peak_N'])} | {_f(row.get('measured_startup_peak_N'))} | "
            f"{_f(row.get('time_to_rotation_s'))} |"
        )
    return "\n".join(lines) + "\n", rows


def _floats(text: str) -> list[float]:
    parse = number(0.0, 100.0, min_inclusive=False, unit="N")
    return [parse(x) for x in text.split(",") if x.strip()]


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run the strategies, print and write the table."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--params", type=Path, default=DEFAULT_YAML, help="controller YAML")
    ap.add_argument(
        "--strategies",
        default="paper,default,strategy",
        help=f"comma-separated, of {', '.join(STRATEGIES)} (default paper,default,strategy)",
    )
    ap.add_argument(
        "--duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=200.0,
        help="simulated time [s]",
    )
    ap.add_argument("--rig", action="store_true", help="sensor noise + actuator lag (RIG)")
    ap.add_argument("--force-scan", type=_floats, default=None, help="launch heights [N], a,b,..")
    ap.add_argument(
        "--scan-duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=10.0,
        help="[s] per scan run",
    )
    ap.add_argument(
        "--workers",
        type=number(1, 64, integer=True),
        default=2,
        help="parallel processes (default 2)",
    )
    ap.add_argument(
        "--cycles",
        type=number(1, integer=True),
        default=50,
        help="steady state: the last N cycles (default 50)",
    )
    ap.add_argument("--out", type=Path, default=Path("runs/compare_strategies"))
    args = ap.parse_args(argv)
    names = [s.strip() for s in args.strategies.split(",") if s.strip()]
    unknown = [n for n in names if n not in STRATEGIES]
    if unknown or not names:
        ap.error(
            f"argument --strategies: unknown {unknown or 'none given'} "
            f"(known: {', '.join(STRATEGIES)})"
        )
    try:
        existing_path(args.params, "--params", kind="file")
        ControllerParams.from_ros_yaml(args.params)
        output_dir(args.out, "--out")
    except (UsageError, ParameterError, OSError) as exc:
        return fail(
            ap.prog, f"--params '{args.params}': {exc}" if isinstance(exc, ParameterError) else exc
        )
    args.out.mkdir(parents=True, exist_ok=True)
    yaml = str(args.params)

    if args.force_scan is not None:
        text, rows = force_scan(args.force_scan, yaml, args.scan_duration, args.workers)
        print(text)
        (args.out / "force_scan.md").write_text(text)
        (args.out / "force_scan.json").write_text(json.dumps(rows, indent=2) + "\n")
        return 0

    jobs = [(n, STRATEGIES[n][1], args.duration, args.rig, yaml, args.cycles) for n in names]
    results: dict[str, dict[str, Any]] = {}
    with ProcessPoolExecutor(max_workers=args.workers) as ex:
        for name, res, wall in ex.map(_job, jobs):
            print(f"{name}: {args.duration:g} s simulated in {wall:.1f} s", flush=True)
            results[name] = res
    header = (
        f"Offline core, Table 1, from rest (resting angle + 0.05 rad), {args.duration:g} s, "
        f"{'with sensor noise and a 2 ms actuator lag' if args.rig else 'perfect rig'}; "
        f"controller {Path(yaml).name} with the changes of compare_strategies.STRATEGIES; "
        f"figures by slidercrank_analysis.analysis (steady: last {args.cycles} cycles)."
    )
    text = table(results, header)
    print()
    print(text)
    (args.out / "compare.md").write_text(text)
    (args.out / "compare.json").write_text(
        json.dumps({"duration_s": args.duration, "rig": args.rig, "results": results}, indent=2)
        + "\n"
    )
    print(f"written: {args.out / 'compare.md'}, {args.out / 'compare.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
