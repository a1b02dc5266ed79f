#!/usr/bin/env python3
"""Closed-loop start-up from rest on the offline lockstep loop, for each law side by side.

The plant runs with the tables of ``--plant-params`` (default the plant node's ``plant.yaml``:
physics, imperfection, start rule, rate, force limit), started from rest by the node's rule; the
controller with the parameters of ``--params`` (default
``ros_ws/src/slidercrank_controller/config/controller.yaml``) and each law of ``--laws``. The
loop is :func:`slidercrank_analysis.lockstep.run_lockstep_offline` (the graph's lockstep run, bit
for bit) and the figures are the report's (:mod:`slidercrank_analysis.merit`; steady = the last
``--cycles`` cycles), printed per law and written to ``--out/closed_loop.json``. With
``--late``/``--unanswered`` (random, seeded) or ``--timing-bag`` (the schedule of a realtime
bag) the plant holds each answer when the realtime job would
(:mod:`slidercrank_analysis.command_timing`) instead of at once as in lockstep. The "best
window" rows show the rotating ``--window`` seconds with the lowest turning-point load. ``--plot``
adds ``closed_loop.png`` with the paper's start-up figures per law: position errors at the
turning points (Fig. 6b), rod load (Fig. 7), actuator force and pulse heights (Fig. 8), cycle
frequency (Fig. 10).

Example::

    .venv/bin/python scripts/closed_loop_offline.py --out runs/closed_loop --plot
"""

from __future__ import annotations

import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import merit
from slidercrank_analysis.command_timing import CommandTiming, timing_from_run
from slidercrank_analysis.lockstep import plant_setup
from slidercrank_analysis.offline import PLANT_YAML, OfflineRun, run
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.laws import LAW_NAMES
from slidercrank_controller.turning_points import Side
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    existing_path,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.table import ParameterError, replaced


def plot(runs: dict[str, OfflineRun], path: Path) -> None:
    """Figs. 6b, 7, 8 and 10 of the paper for each law (one column per law)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, len(runs), figsize=(6 * len(runs), 11), sharex="col", squeeze=False)
    for col, (law, res) in enumerate(runs.items()):
        tps = [e.turning_point for e in res.events]
        bdc = [tp for tp in tps if tp.side is Side.BDC]
        tdc = [tp for tp in tps if tp.side is Side.TDC]
        ax = axes[0][col]
        ax.plot(
            [tp.t for tp in bdc],
            [tp.position_error * 1e3 for tp in bdc],
            ".",
            ms=3,
            label="BDC error x_p + r",
        )
        ax.plot(
            [tp.t for tp in tdc],
            [tp.position_error * 1e3 for tp in tdc],
            ".",
            ms=3,
            label="TDC error x_p - r",
        )
        ax.set_ylabel("position error [mm]")
        ax.set_title(f"law '{law}': position errors (Fig. 6b)")
        ax.legend(fontsize=8)
        ax = axes[1][col]
        s, cmd = res.data.samples, res.data.commands
        assert cmd is not None
        ax.plot(s.t, s.rod_load, lw=0.4, label="|R|")
        ax.plot(
            [tp.t for tp in tps],
            [tp.rod_load for tp in tps],
            ".",
            ms=2,
            label="|R| at turning points",
        )
        ax.set_ylabel("rod load [N]")
        ax.set_title("rod load (Fig. 7)")
        ax.legend(fontsize=8)
        ax = axes[2][col]
        ax.plot(cmd.sample_t, cmd.force, lw=0.4, label="force")
        ax.plot(
            [e.turning_point.t for e in res.events],
            [e.pulse_height_positive for e in res.events],
            lw=1,
            label="pulse +",
        )
        ax.plot(
            [e.turning_point.t for e in res.events],
            [e.pulse_height_negative for e in res.events],
            lw=1,
            label="pulse -",
        )
        ax.set_ylabel("actuator force [N]")
        ax.set_title("actuation (Fig. 8)")
        ax.legend(fontsize=8)
        ax = axes[3][col]
        ax.plot(
            [tp.t for tp in bdc if tp.frequency > 0],
            [tp.frequency for tp in bdc if tp.frequency > 0],
            ".-",
            ms=3,
            lw=0.5,
        )
        if res.rotation_time is not None:
            for a in axes[:, col]:
                a.axvline(res.rotation_time, color="grey", ls=":", lw=1)
        ax.set_ylabel("cycle frequency [Hz]")
        ax.set_xlabel("time [s]")
        ax.set_title("operating frequency (Fig. 10)")
        for a in axes[:, col]:
            a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def best_window(res: OfflineRun, window: float) -> dict[str, float] | None:
    """The rotating window (consecutive, ``window`` long) with the lowest mean turning-point load.

    Shows how close a law came before its end state (the paper law passes near the minimum on
    its way to stalling).
    """
    best: dict[str, float] | None = None
    n = int(res.duration // window)
    for i in range(n):
        evs = [e for e in res.events if i * window <= e.turning_point.t < (i + 1) * window]
        if len(evs) < 4 or not all(e.rotating for e in evs):
            continue
        load = sum(e.turning_point.rod_load for e in evs) / len(evs)
        freqs = [e.turning_point.frequency for e in evs if e.turning_point.frequency > 0]
        if best is None or load < best["tp_load_mean_N"]:
            best = {
                "start_s": i * window,
                "tp_load_mean_N": load,
                "frequency_Hz": sum(freqs) / len(freqs) if freqs else 0.0,
            }
    return best


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments, run each law from rest, print and write the figures."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--params", type=Path, default=DEFAULT_YAML, help="controller parameter file (ROS 2 format)"
    )
    ap.add_argument(
        "--plant-params",
        type=Path,
        default=PLANT_YAML,
        help="plant node parameter file (ROS 2 format; default the plant's config/plant.yaml)",
    )
    ap.add_argument(
        "--laws",
        default=",".join(LAW_NAMES),
        help=f"comma-separated laws (default {','.join(LAW_NAMES)})",
    )
    ap.add_argument(
        "--duration",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=200.0,
        help="simulated time [s] (default 200)",
    )
    ap.add_argument(
        "--cycles",
        type=number(1, 1.0e6, integer=True),
        default=10,
        help="steady state: the last cycles (default 10)",
    )
    ap.add_argument(
        "--window",
        type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
        default=10.0,
        help="length of the 'best window' [s] (default 10)",
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("runs/closed_loop_offline"),
        help="output directory (default runs/closed_loop_offline)",
    )
    ap.add_argument("--plot", action="store_true", help="also write closed_loop.png")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a controller parameter on top of --params, e.g. exact_switch_off=true (repeatable)",
    )
    ap.add_argument(
        "--late",
        type=number(0.0, 1.0),
        default=0.0,
        help="share of the answers the plant holds 1..--max-delay steps late (default 0)",
    )
    ap.add_argument(
        "--unanswered",
        type=number(0.0, 1.0),
        default=0.0,
        help="share of the samples left unanswered (a newer one answered; default 0)",
    )
    ap.add_argument(
        "--max-delay",
        type=number(1, 1000, integer=True),
        default=1,
        help="largest delay of a late answer [samples] (default 1)",
    )
    ap.add_argument(
        "--timing-seed", type=number(0, 2**31, integer=True), default=0, help="(default 0)"
    )
    ap.add_argument(
        "--timing-bag",
        type=Path,
        default=None,
        help="take the answers' timing from this realtime bag (repeated beyond its length)",
    )
    args = ap.parse_args(argv)
    laws = [s.strip() for s in args.laws.split(",") if s.strip()]
    for law in laws:
        if law not in LAW_NAMES:
            ap.error(f"argument --laws: unknown law {law!r} (one of {', '.join(LAW_NAMES)})")
    if not laws:
        ap.error(f"argument --laws: no law given (one of {', '.join(LAW_NAMES)})")
    if args.window > args.duration:
        ap.error(f"argument --window: {args.window:g} s is longer than --duration")
    arg = "--params"
    try:
        existing_path(args.params, "--params", kind="file")
        base = ControllerParams.from_ros_yaml(args.params)
        base = replaced(base, dict(_setting(item) for item in args.set))
        arg = "--plant-params"
        existing_path(args.plant_params, "--plant-params", kind="file")
        plant, imperfection, node = plant_setup(args.plant_params)
        output_dir(args.out, "--out")
        arg = "--timing-bag"
        timing = _timing(args, round(args.duration * node.rate_hz) + 1)
    except (UsageError, ParameterError, OSError) as exc:
        path = {"--params": args.params, "--timing-bag": args.timing_bag}.get(
            arg, args.plant_params
        )
        return fail(ap.prog, f"{arg} '{path}': {exc}" if isinstance(exc, ParameterError) else exc)
    runs: dict[str, OfflineRun] = {}
    for law in laws:
        t0 = time.monotonic()
        runs[law] = run(
            plant,
            replace(base, mode="closed_loop", law=law),
            args.duration,
            imperfection=imperfection,
            node=node,
            cycles=args.cycles,
            timing=timing,
        )
        print(
            f"law '{law}': {args.duration:g} s simulated in {time.monotonic() - t0:.1f} s",
            flush=True,
        )

    if timing is not None:
        shares = timing.summary()
        print(
            f"command timing: {100 * shares['late']:.2f} % of the answers late (up to "
            f"{shares['max_delay']:.0f} samples), {100 * shares['unanswered']:.2f} % unanswered"
        )
    k_r = plant.max_static_spring_force
    windows = {law: best_window(r, args.window) for law, r in runs.items()}
    heads = {law: merit.headline(r.figures) for law, r in runs.items()}
    print(
        f"\nstart from rest, {args.duration:g} s, steady state the last {args.cycles} cycles "
        f"(k r = {k_r:.2f} N; paper: ~25 s to rotation, ~5 Hz, 1.5 N)"
    )
    print(f"{'':30s}" + "".join(f"{law:>14s}" for law in runs))
    for key, label, digits in merit.HEADLINE:
        cells = "".join(f"{merit.format_figure(heads[law][key], digits):>14s}" for law in runs)
        print(f"{label:30s}{cells}")
    for key, label, digits in (
        ("start_s", f"best {args.window:g} s window: start [s]", 0),
        ("tp_load_mean_N", "best window: R at TPs [N]", 2),
        ("frequency_Hz", "best window: frequency [Hz]", 3),
    ):
        cells = "".join(
            f"{_f(None if windows[law] is None else windows[law][key], digits):>14s}"
            for law in runs
        )
        print(f"{label:30s}{cells}")

    args.out.mkdir(parents=True, exist_ok=True)
    doc = {
        "params_file": str(args.params),
        "plant_params_file": str(args.plant_params),
        "duration_s": args.duration,
        "steady_cycles": args.cycles,
        "window_s": args.window,
        "command_timing": None if timing is None else timing.summary(),
        "timing_bag": None if args.timing_bag is None else str(args.timing_bag),
        "k_r_N": k_r,
        "laws": {
            law: {
                "params": replace(base, law=law).to_mapping(),
                **r.summary(),
                "best_rotating_window": windows[law],
            }
            for law, r in runs.items()
        },
    }
    (args.out / "closed_loop.json").write_text(json.dumps(doc, indent=2), encoding="utf-8")
    if args.plot:
        plot(runs, args.out / "closed_loop.png")
    print(f"wrote {args.out}/closed_loop.json" + (", closed_loop.png" if args.plot else ""))
    return 0


def _timing(args: Any, samples: int) -> CommandTiming | None:
    """The command timing of the arguments (None: lockstep)."""
    if args.timing_bag is not None:
        from slidercrank_analysis.analysis.bag import run_data_from_bag

        existing_path(args.timing_bag, "--timing-bag", kind="dir")
        return timing_from_run(run_data_from_bag(args.timing_bag))
    if args.late == 0.0 and args.unanswered == 0.0:
        return None
    return CommandTiming.random(
        samples,
        late=args.late,
        unanswered=args.unanswered,
        max_delay=args.max_delay,
        seed=args.timing_seed,
    )


def _setting(item: str) -> tuple[str, object]:
    """``NAME=VALUE`` with VALUE parsed as YAML (true, 0.5, energy)."""
    import yaml

    name, sep, value = item.partition("=")
    if not sep:
        raise ParameterError(f"--set {item!r}: expected NAME=VALUE")
    return name.strip(), yaml.safe_load(value)


def _f(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


if __name__ == "__main__":
    sys.exit(main())
