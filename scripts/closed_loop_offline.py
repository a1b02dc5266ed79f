#!/usr/bin/env python3
"""Closed-loop start-up from rest on the offline core, for each law side by side.

The mechanism starts at its resting angle + 0.05 rad, at rest; the controller runs with the
parameters of ``--params`` (default ``ros_ws/src/slidercrank_controller/config/controller.yaml``)
and each law of ``--laws``. Printed per law and written to ``--out/closed_loop.json``: time to
rotation, rotation losses, steady frequency, rod load at the turning points and cycle peak (last
``--window`` seconds), start-up peak rod load, peak actuator force, energy spent and steady
power, final pulse heights. ``--plot`` adds ``closed_loop.png`` with the paper's start-up figures
per law: position errors at the turning points (Fig. 6b), rod load (Fig. 7), actuator force and
pulse heights (Fig. 8), cycle frequency (Fig. 10).

Example::

    .venv/bin/python scripts/closed_loop_offline.py --out runs/closed_loop --plot
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

from slidercrank_analysis.offline import OfflineRun, run
from slidercrank_controller.laws import LAW_NAMES
from slidercrank_controller.params import DEFAULT_YAML, ControllerParams
from slidercrank_controller.turning_points import Side
from slidercrank_model.params import PlantParams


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
        ax.plot(res.series["t"], res.series["rod_load"], lw=0.4, label="|R|")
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
        ax.plot(res.series["t"], res.series["force"], lw=0.4, label="force")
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
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--params", type=Path, default=DEFAULT_YAML, help="controller parameter file (ROS 2 format)"
    )
    ap.add_argument(
        "--laws",
        default=",".join(LAW_NAMES),
        help=f"comma-separated laws (default {','.join(LAW_NAMES)})",
    )
    ap.add_argument(
        "--duration", type=float, default=200.0, help="simulated time [s] (default 200)"
    )
    ap.add_argument(
        "--window", type=float, default=10.0, help="steady window at the end [s] (default 10)"
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("runs/closed_loop_offline"),
        help="output directory (default runs/closed_loop_offline)",
    )
    ap.add_argument("--plot", action="store_true", help="also write closed_loop.png")
    args = ap.parse_args(argv)

    base = ControllerParams.from_ros_yaml(args.params)
    laws = [s.strip() for s in args.laws.split(",") if s.strip()]
    for law in laws:
        if law not in LAW_NAMES:
            ap.error(f"unknown law {law!r} (one of {', '.join(LAW_NAMES)})")
    plant = PlantParams()
    runs: dict[str, OfflineRun] = {}
    for law in laws:
        t0 = time.monotonic()
        runs[law] = run(
            plant,
            replace(base, mode="closed_loop", law=law),
            args.duration,
            steady_window=args.window,
            keep_events=True,
            record_every=5 if args.plot else 0,
        )
        print(
            f"law '{law}': {args.duration:g} s simulated in {time.monotonic() - t0:.1f} s",
            flush=True,
        )

    k_r = plant.max_static_spring_force
    rows = [
        ("time to rotation [s]", lambda r: _f(r.rotation_time, 2)),
        ("rotation losses", lambda r: str(r.rotation_losses)),
        ("rotating in the window", lambda r: str(r.steady.rotating)),
        ("steady frequency [Hz]", lambda r: _f(r.steady.frequency, 3)),
        ("rod load at TPs, mean [N]", lambda r: _f(r.steady.tp_load_mean, 2)),
        ("rod load at TPs, p90 [N]", lambda r: _f(r.steady.tp_load_p90, 2)),
        ("rod load at TPs, max [N]", lambda r: _f(r.steady.tp_load_max, 2)),
        ("  (mean / k r) [%]", lambda r: _f(100.0 * r.steady.tp_load_mean / k_r, 1)),
        ("cycle peak, mean [N]", lambda r: _f(r.steady.cycle_peak_mean, 2)),
        ("cycle peak, max [N]", lambda r: _f(r.steady.cycle_peak_max, 2)),
        ("start-up peak rod load [N]", lambda r: _f(r.startup_peak, 2)),
        ("peak actuator force [N]", lambda r: _f(r.peak_force, 3)),
        ("energy spent [J]", lambda r: _f(r.energy, 2)),
        ("steady power [W]", lambda r: _f(r.steady.power, 3)),
        ("pulse + at the end [N]", lambda r: _f(r.steady.pulse_positive, 3)),
        ("pulse - at the end [N]", lambda r: _f(r.steady.pulse_negative, 3)),
        ("best window: start [s]", lambda r: _f(_bw(r, "start_s"), 0)),
        ("best window: R at TPs [N]", lambda r: _f(_bw(r, "tp_load_mean_N"), 2)),
        ("best window: frequency [Hz]", lambda r: _f(_bw(r, "frequency_Hz"), 3)),
    ]
    windows = {law: best_window(r, args.window) for law, r in runs.items()}

    def _bw(r: OfflineRun, key: str) -> float | None:
        w = windows[next(law for law, x in runs.items() if x is r)]
        return None if w is None else w[key]

    print(
        f"\nstart from rest, {args.duration:g} s, steady window {args.window:g} s "
        f"(k r = {k_r:.2f} N; paper: ~25 s to rotation, ~5 Hz, 1.5 N)"
    )
    print(f"{'':30s}" + "".join(f"{law:>14s}" for law in runs))
    for name, fmt in rows:
        print(f"{name:30s}" + "".join(f"{fmt(r):>14s}" for r in runs.values()))

    args.out.mkdir(parents=True, exist_ok=True)
    doc = {
        "params_file": str(args.params),
        "duration_s": args.duration,
        "window_s": args.window,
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


def _f(value: float | None, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


if __name__ == "__main__":
    sys.exit(main())
