#!/usr/bin/env python3
"""Open-loop sweep of the act-and-wait pulse heights (paper section 3, Fig. 9).

For each pair of fixed pulse heights the offline core (plant + controller, no ROS) runs

* from rest (resting angle + 0.05 rad): does the crank start rotating, and when;
* spinning (TDC at 60 rad/s): can these pulses *sustain* rotation (the branch below the pulses
  that start it, which a start from rest never shows),

and the last ``--cycles`` cycles of each run give the steady frequency, the rod load at the
turning points and the cycle-peak rod load (the report's figures,
:mod:`slidercrank_analysis.merit`; each run is the offline lockstep loop, actuator guard
included). Printed and written to ``--out``: ``sweep.csv`` (one row per run),
``sweep.json`` (rows + summary: minimal pulses that rotate from rest, minimal sustaining pulses,
minimal rotating frequency, the lowest loads and where they are) and ``sweep.png`` (rod load
against frequency as Fig. 9, and frequency against pulse height).

By default the pulses move along the paper's ratio -1.1 / 1.02 (``F- = -ratio F+``); ``--negative``
gives a grid instead. Runs in parallel processes (``--workers``, default 2).

``--optimise`` finds the open-loop optimum instead (:mod:`slidercrank_analysis.optimum`): the
grid of ``--positive`` x ``--negative`` started spinning, then Nelder-Mead from the best cell,
once for the cycle-peak max and once for the turning-point load max over the last 41 cycles;
writes ``optimum.json`` and ``optimum_map.png`` (the grid's cycle-peak max over the plane with
the searches' points and both optima). ``--exact-switch-off`` runs the profile of law ``seek``,
``--plant k=798`` (repeatable) a mechanism other than Table 1, ``--rig-noise`` the "1x" noise,
``--spin-speeds`` the start speeds of each pair's runs (the better orbit counts).

Example::

    .venv/bin/python scripts/sweep_open_loop.py --out runs/sweep
    .venv/bin/python scripts/sweep_open_loop.py --positive 0.8:1.2:0.02 --negative=-1.4:-1.0:0.02
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np

from slidercrank_analysis.offline import (
    PAPER_MIN_PULSES,
    PAPER_RATIO,
    SweepPoint,
    best_points,
    sweep_point,
    sweep_row,
)
from slidercrank_analysis.optimum import SPIN_SPEEDS, Optimum
from slidercrank_interface.cli_args import ArgumentParser, UsageError, fail, number, output_dir
from slidercrank_model.physical_params import PlantParams


def _range(text: str) -> list[float]:
    """'a:b:step' (inclusive of b within half a step) or a single number."""
    try:
        parts = [float(x) for x in text.split(":")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP, got {text!r}") from None
    if not all(math.isfinite(x) for x in parts):
        raise argparse.ArgumentTypeError(f"expected finite START:STOP:STEP, got {text!r}")
    if len(parts) == 1:
        return parts
    if len(parts) != 3 or parts[2] == 0.0:
        raise argparse.ArgumentTypeError(f"expected START:STOP:STEP, got {text!r}")
    a, b, step = parts
    n = math.floor((b - a) / step + 0.5) + 1
    return [round(a + i * step, 10) for i in range(max(n, 0))]


def _job(args: tuple[dict[str, object], float, float, str, float, int]) -> SweepPoint:
    plant_kw, positive, negative, start, duration, cycles = args
    return sweep_point(PlantParams(**plant_kw), positive, negative, start, duration, cycles)


def _row(p: SweepPoint) -> dict[str, object]:
    row: dict[str, object] = {
        "pulse_positive_N": p.pulse_positive,
        "pulse_negative_N": p.pulse_negative,
        "start": p.start,
        "time_to_rotation_s": p.rotation_time,
    }
    row.update(sweep_row(p))
    return row


def summarise(points: list[SweepPoint]) -> dict[str, object]:
    """The sweep's headline figures (see the module docstring)."""

    def smallest(start: str) -> SweepPoint | None:
        ok = [p for p in points if p.start == start and p.rotating]
        return min(ok, key=lambda p: (p.pulse_positive, -p.pulse_negative)) if ok else None

    def brief(p: SweepPoint | None) -> dict[str, object] | None:
        if p is None:
            return None
        return {
            "pulse_positive_N": p.pulse_positive,
            "pulse_negative_N": p.pulse_negative,
            "start": p.start,
            "time_to_rotation_s": p.rotation_time,
            "frequency_Hz": p.figures["steady_frequency_hz"],
            "tp_load_mean_N": p.figures["rod_load_turning_points_n"],
            "tp_load_max_N": p.figures["rod_load_turning_points_max_n"],
            "cycle_peak_mean_N": p.figures["rod_load_cycle_peak_n"],
            "cycle_peak_max_N": p.figures["rod_load_cycle_peak_max_n"],
        }

    rotating = [p for p in points if p.rotating]
    best = best_points(points)
    return {
        "paper": {
            "min_pulses_N": list(PAPER_MIN_PULSES),
            "min_frequency_Hz": 4.0,
            "steady_tp_load_N": 1.5,
        },
        "min_rotating_from_rest": brief(smallest("rest")),
        "min_sustaining_spinning": brief(smallest("spin")),
        "min_rotating_frequency_Hz": min(p.figures["steady_frequency_hz"] for p in rotating)
        if rotating
        else None,
        "lowest_tp_load": brief(best["tp_load"]),
        "lowest_cycle_peak": brief(best["cycle_peak"]),
        "runs": len(points),
        "rotating_runs": len(rotating),
    }


def plot(points: list[SweepPoint], path: Path) -> None:
    """Fig. 9 (rod load vs frequency) and frequency vs positive pulse height."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for start, marker in (("rest", "o"), ("spin", "x")):
        rot = sorted(
            (p for p in points if p.start == start and p.rotating),
            key=lambda p: p.figures["steady_frequency_hz"],
        )
        if rot:
            f = [p.figures["steady_frequency_hz"] for p in rot]
            ax1.plot(
                f,
                [p.figures["rod_load_turning_points_n"] for p in rot],
                marker,
                ms=4,
                label=f"at turning points, mean ({start})",
            )
            ax1.plot(
                f,
                [p.figures["rod_load_cycle_peak_n"] for p in rot],
                marker,
                ms=4,
                mfc="none",
                label=f"cycle peak, mean ({start})",
            )
        mine = sorted((p for p in points if p.start == start), key=lambda p: p.pulse_positive)
        ax2.plot(
            [p.pulse_positive for p in mine],
            [p.figures["steady_frequency_hz"] if p.rotating else np.nan for p in mine],
            marker + "-",
            ms=4,
            label=f"rotating, from {start}",
        )
    ax1.set_xlabel("steady rotating frequency [Hz]")
    ax1.set_ylabel("rod load [N]")
    ax1.set_yscale("log")
    ax1.set_title("Rod load vs operating frequency (paper Fig. 9)")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(fontsize=8)
    ax2.axvline(PAPER_MIN_PULSES[0], color="grey", ls=":", label="paper minimal pulse +1.02 N")
    ax2.set_xlabel("positive pulse height [N]")
    ax2.set_ylabel("steady frequency [Hz]")
    ax2.set_title("Frequency vs pulse height (open loop)")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run the sweep, print and write the results."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--positive",
        type=_range,
        default=_range("0.95:1.25:0.005"),
        help="positive pulse heights START:STOP:STEP [N] (default 0.95:1.25:0.005)",
    )
    ap.add_argument(
        "--ratio",
        type=number(0.0, 100.0, min_inclusive=False),
        default=PAPER_RATIO,
        help="F- = -ratio * F+ when --negative is not given (default 1.1/1.02)",
    )
    ap.add_argument(
        "--negative",
        type=_range,
        default=None,
        help="negative pulse heights START:STOP:STEP [N]: sweep the grid instead",
    )
    ap.add_argument(
        "--starts", default="rest,spin", help="comma-separated starts: rest, spin (default both)"
    )
    ap.add_argument(
        "--duration-rest",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=40.0,
        help="[s] (default 40)",
    )
    ap.add_argument(
        "--duration-spin",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=20.0,
        help="[s] (default 20)",
    )
    ap.add_argument(
        "--cycles",
        type=number(1, 1.0e6, integer=True),
        default=20,
        help="steady state: the last cycles (default 20)",
    )
    ap.add_argument(
        "--workers",
        type=number(1, 64, integer=True),
        default=2,
        help="processes (default 2; 1: serial)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("runs/sweep_open_loop"),
        help="output directory (default runs/sweep_open_loop)",
    )
    ap.add_argument("--no-plot", action="store_true", help="skip the PNG")
    ap.add_argument(
        "--optimise", action="store_true", help="find the open-loop optimum (module docstring)"
    )
    ap.add_argument(
        "--exact-switch-off", action="store_true", help="--optimise: launches end between samples"
    )
    ap.add_argument(
        "--plant",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="--optimise: a plant parameter other than Table 1's (repeatable)",
    )
    ap.add_argument(
        "--rig-noise", action="store_true", help='--optimise: the "1x" sensor noise of the studies'
    )
    ap.add_argument(
        "--noise-seeds",
        type=number(1, 1000, integer=True),
        default=1,
        help="--optimise --rig-noise: a pair's value is its mean over this many noise seeds "
        "(default 1)",
    )
    ap.add_argument(
        "--start",
        default=None,
        metavar="F+,F-",
        help="--optimise: start the searches here instead of the grid's best cell [N]",
    )
    ap.add_argument(
        "--objectives",
        default="cycle_peak,turning_points",
        help="--optimise: comma-separated objectives (default cycle_peak,turning_points)",
    )
    ap.add_argument(
        "--spin-speeds",
        default=",".join(f"{v:g}" for v in SPIN_SPEEDS),
        metavar="W,...",
        help="--optimise: start speeds of each pair's runs, the better orbit counts [rad/s] "
        f"(default {','.join(f'{v:g}' for v in SPIN_SPEEDS)})",
    )
    ap.add_argument(
        "--evaluations",
        type=number(3, 1000, integer=True),
        default=40,
        help="--optimise: runs per Nelder-Mead search (default 40)",
    )
    args = ap.parse_args(argv)
    if args.optimise:
        return optimise(args, ap)

    starts = [s.strip() for s in args.starts.split(",") if s.strip()]
    for s in starts:
        if s not in ("rest", "spin"):
            ap.error(f"argument --starts: unknown start {s!r} (rest, spin)")
    if any(p < 0.0 for p in args.positive) or (
        args.negative is not None and any(n > 0.0 for n in args.negative)
    ):
        ap.error("argument --positive/--negative: positive pulses must be >= 0, negative <= 0")
    if not starts or not args.positive:
        ap.error("arguments --starts/--positive: nothing to sweep")
    try:
        output_dir(args.out, "--out")
    except UsageError as exc:
        return fail(ap.prog, exc)
    if args.negative is None:
        pairs = [(p, -round(args.ratio * p, 10)) for p in args.positive]
    else:
        pairs = [(p, n) for p in args.positive for n in args.negative]
    durations = {"rest": args.duration_rest, "spin": args.duration_spin}
    plant_kw = PlantParams().to_mapping()
    jobs = [(plant_kw, p, n, s, durations[s], args.cycles) for s in starts for (p, n) in pairs]
    print(
        f"sweep: {len(jobs)} runs ({len(pairs)} pulse pairs x {starts}), {args.workers} worker(s)",
        flush=True,
    )

    t0 = time.monotonic()
    points: list[SweepPoint] = []
    if args.workers <= 1:
        results = map(_job, jobs)
        for i, pt in enumerate(results, 1):
            points.append(pt)
            _progress(i, len(jobs), pt, t0)
    else:
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            futures = [pool.submit(_job, j) for j in jobs]
            for i, fut in enumerate(as_completed(futures), 1):
                pt = fut.result()
                points.append(pt)
                _progress(i, len(jobs), pt, t0)
    points.sort(key=lambda p: (p.start, p.pulse_positive, -p.pulse_negative))

    args.out.mkdir(parents=True, exist_ok=True)
    rows = [_row(p) for p in points]
    with (args.out / "sweep.csv").open("w", newline="", encoding="utf-8") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    summary = summarise(points)
    (args.out / "sweep.json").write_text(
        json.dumps({"summary": summary, "rows": rows}, indent=2), encoding="utf-8"
    )
    if not args.no_plot:
        plot(points, args.out / "sweep.png")
    _print_summary(summary)
    print(f"wrote {args.out}/sweep.csv, sweep.json" + ("" if args.no_plot else ", sweep.png"))
    return 0


#: The "1x" sensor noise of config/studies/rig_imperfections.yaml.
RIG_NOISE = {"theta_noise_std": 1.0e-3, "x_p_noise_std": 20.0e-6, "rod_load_noise_std": 0.2}


def optimise(args: argparse.Namespace, ap: ArgumentParser) -> int:
    """``--optimise``: the grid, then both Nelder-Mead searches; print and write the optimum."""
    from dataclasses import asdict

    from slidercrank_analysis.optimum import OBJECTIVES, best_orbit, find_optimum
    from slidercrank_interface.table import ParameterError, replaced
    from slidercrank_model.imperfection import ImperfectionParams

    start_at: tuple[float, float] | None = None
    if args.start is not None:
        try:
            sp, sn = (float(x) for x in args.start.split(","))
        except ValueError:
            ap.error(f"argument --start: expected F+,F- in newtons, got {args.start!r}")
        start_at = (sp, sn)
    elif args.negative is None:
        ap.error("argument --optimise: needs the grid's --negative (or --start)")
    try:
        speeds = tuple(float(x) for x in args.spin_speeds.split(",") if x.strip())
    except ValueError:
        ap.error(f"argument --spin-speeds: expected speeds in rad/s, got {args.spin_speeds!r}")
    if not speeds or any(v == 0.0 for v in speeds):
        ap.error(f"argument --spin-speeds: expected non-zero speeds, got {args.spin_speeds!r}")
    try:
        changes: dict[str, object] = {}
        for item in args.plant:
            name, _, value = item.partition("=")
            changes[name.strip()] = float(value)
        plant = replaced(PlantParams(), changes)
        output_dir(args.out, "--out")
    except (ValueError, ParameterError, UsageError) as exc:
        return fail(ap.prog, exc)
    imperfection = ImperfectionParams(seed=11, **RIG_NOISE) if args.rig_noise else None
    exact = bool(args.exact_switch_off)
    t0 = time.monotonic()
    grid: list[dict[str, Any]] = []
    for p in args.positive if start_at is None else []:
        for n in args.negative:
            f = best_orbit(
                plant,
                p,
                n,
                "cycle_peak",
                spin_speeds=speeds,
                imperfection=imperfection,
                exact_switch_off=exact,
            )
            grid.append({"pulse_positive_N": p, "pulse_negative_N": n, **_brief(f)})
            print(f"grid {time.monotonic() - t0:6.1f} s  F+={p:.3f} F-={n:.3f}  {grid[-1]}")
    searched: dict[str, list[tuple[float, float, float]]] = {}
    optima = {}
    wanted = [o.strip() for o in args.objectives.split(",") if o.strip()]
    for objective in wanted:
        if objective not in OBJECTIVES:
            ap.error(f"argument --objectives: unknown {objective!r} ({', '.join(OBJECTIVES)})")
    for objective in wanted:
        field = "cycle_peak_max_N" if objective == "cycle_peak" else "tp_load_max_N"
        rows = [r for r in grid if r["rotating"]]
        if start_at is not None:
            start = start_at
        elif rows:
            best = min(rows, key=lambda r: float(r[field]))
            start = (float(best["pulse_positive_N"]), float(best["pulse_negative_N"]))
        else:
            return fail(ap.prog, "nothing in the grid rotates")
        points: list[tuple[float, float, float]] = []
        searched[objective] = points
        optima[objective] = find_optimum(
            plant,
            objective,
            start,
            max_evaluations=args.evaluations,
            imperfection=imperfection,
            seeds=args.noise_seeds,
            exact_switch_off=exact,
            spin_speeds=speeds,
            progress=_recorder(objective, points, t0),
        )
    doc = {
        "plant": changes,
        "rig_noise": bool(args.rig_noise),
        "noise_seeds": args.noise_seeds if args.rig_noise else 0,
        "exact_switch_off": exact,
        "spin_speeds_rad_s": list(speeds),
        "optima": {k: asdict(v) for k, v in optima.items()},
        "grid": grid,
        "searched": searched,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "optimum.json").write_text(json.dumps(doc, indent=2), encoding="utf-8")
    if not args.no_plot and grid:
        _plot_map(grid, searched, optima, args.out / "optimum_map.png")
    for name, o in optima.items():
        print(
            f"optimum ({name}): F+={o.pulse_positive:.4f} N F-={o.pulse_negative:.4f} N "
            f"f={o.frequency:.4f} Hz  cycle peak max/mean={o.cycle_peak_max:.3f}/"
            f"{o.cycle_peak_mean:.3f} N  TP load max/mean={o.tp_load_max:.3f}/"
            f"{o.tp_load_mean:.3f} N  ({o.evaluations} pairs, from {o.start_speed:g} rad/s)"
        )
    print(f"wrote {args.out}/optimum.json" + ("" if args.no_plot else ", optimum_map.png"))
    return 0


def _recorder(
    objective: str, points: list[tuple[float, float, float]], t0: float
) -> Callable[[float, float, float], None]:
    """A progress callback of one search: keeps and prints every run."""

    def seen(p: float, n: float, v: float) -> None:
        points.append((p, n, v))
        print(f"{objective} {time.monotonic() - t0:6.1f} s  F+={p:.5f} F-={n:.5f}  {v:.4f}")

    return seen


def _brief(f: dict[str, Any]) -> dict[str, Any]:
    return {
        "rotating": bool(f["rotating_at_end"]),
        "frequency_Hz": f["steady_frequency_hz"],
        "cycle_peak_max_N": f["rod_load_cycle_peak_max_n"],
        "cycle_peak_mean_N": f["rod_load_cycle_peak_n"],
        "tp_load_max_N": f["rod_load_turning_points_max_n"],
        "tp_load_mean_N": f["rod_load_turning_points_n"],
    }


def _plot_map(
    grid: list[dict[str, Any]],
    searched: dict[str, list[tuple[float, float, float]]],
    optima: dict[str, Optimum],
    path: Path,
) -> None:
    """The grid's cycle-peak max over the (F+, F-) plane, the searches and the optima."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    ps = sorted({float(r["pulse_positive_N"]) for r in grid})
    ns = sorted({float(r["pulse_negative_N"]) for r in grid})
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for ax, field, title in (
        (axes[0], "cycle_peak_max_N", "cycle-peak rod load, max [N]"),
        (axes[1], "tp_load_max_N", "rod load at the turning points, max [N]"),
    ):
        z = np.full((len(ns), len(ps)), np.nan)
        for r in grid:
            if r["rotating"]:
                i = ns.index(float(r["pulse_negative_N"]))
                j = ps.index(float(r["pulse_positive_N"]))
                z[i, j] = float(r[field])
        mesh = ax.pcolormesh(ps, ns, z, shading="nearest", norm=LogNorm(), cmap="viridis")
        fig.colorbar(mesh, ax=ax, label=title)
        for (name, pts), marker in zip(searched.items(), "os^v", strict=False):
            ax.plot(
                [p[0] for p in pts],
                [p[1] for p in pts],
                marker,
                ms=3,
                mfc="none",
                color="w",
                label=f"search: {name}",
            )
        for (name, o), marker in zip(optima.items(), "*XPD", strict=False):
            ax.plot(
                o.pulse_positive,
                o.pulse_negative,
                marker,
                ms=14,
                color="r",
                label=f"optimum: {name}",
            )
        ax.set_xlabel("positive pulse F+ [N]")
        ax.set_ylabel("negative pulse F- [N]")
        ax.set_title(title)
        ax.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _progress(i: int, n: int, p: SweepPoint, t0: float) -> None:
    s = p.figures
    state = (
        f"rotating f={s['steady_frequency_hz']:6.3f} Hz  "
        f"R_tp mean={s['rod_load_turning_points_n']:7.2f} N  "
        f"peak={s['rod_load_cycle_peak_n']:7.2f} N"
        if p.rotating
        else "not rotating"
    )
    rot = f"t_rot={p.rotation_time:6.2f} s" if p.rotation_time is not None else "t_rot=   -   "
    print(
        f"[{i:4d}/{n}] {time.monotonic() - t0:6.1f} s  {p.start:4s} "
        f"F+={p.pulse_positive:6.3f} F-={p.pulse_negative:7.3f}  {rot}  {state}",
        flush=True,
    )


def _print_summary(summary: dict[str, object]) -> None:
    print(
        "\nsummary (paper: minimal pulses +1.02 N / -1.1 N, minimal frequency ~4 Hz, "
        "steady load ~1.5 N)"
    )
    for key in (
        "min_rotating_from_rest",
        "min_sustaining_spinning",
        "lowest_tp_load",
        "lowest_cycle_peak",
    ):
        v = summary[key]
        if v is None:
            print(f"  {key:24s}: none")
            continue
        assert isinstance(v, dict)
        print(
            f"  {key:24s}: F+={v['pulse_positive_N']:.3f} N F-={v['pulse_negative_N']:.3f} N "
            f"({v['start']})  f={v['frequency_Hz']:.3f} Hz  R_tp mean={v['tp_load_mean_N']:.2f} N"
            f"  cycle peak mean={v['cycle_peak_mean_N']:.2f} N"
        )
    f_min = summary["min_rotating_frequency_Hz"]
    print(
        f"  min_rotating_frequency   : {f_min:.3f} Hz"
        if f_min is not None
        else "  min_rotating_frequency   : none"
    )


if __name__ == "__main__":
    sys.exit(main())
