#!/usr/bin/env python3
"""Law ``seek`` on the perturbed mechanisms against their open-loop optima (issue 27, item 3).

Reads the results of the studies ``config/studies/seek_robustness.yaml`` (noise 0 and 1x, one
seed per task) and ``seek_robustness_noise.yaml`` (1x, three seeds per corner) and prints, per
corner of true k, m_p (±5 %, the controller keeping Table 1) and start-up, the steady cycle-peak
max against the stored optimum of that mechanism in the direction the run rotates
(:data:`slidercrank_analysis.optimum.PERTURBED`: noise 0, and under the 1x noise the best
constant heights' seed-mean; the direction the run's onset had), with
pass/fail of the target (rotating at the end, cycle-peak max ≤ ``--bound`` × the optimum). Under
noise the ratio is the mean over the three seeds of the second study of each seed's ratio (the
mean cycle peak and the worst seed beside it).

Example::

    .venv/bin/python scripts/seek_robustness.py
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis.optimum import PERTURBED
from slidercrank_interface.cli_args import ArgumentParser, fail, number

STRATEGIES = ("seek", "seek_energy")
#: ↺ counter-clockwise (+1), ↻ clockwise (−1).
_ARROW = {1: "↺", -1: "↻"}


def _direction(row: dict[str, Any]) -> int:
    """The run's direction of rotation (+1 counter-clockwise; at its onset)."""
    return 1 if float(row["rotation_direction"]) > 0.0 else -1


def _optima(by_direction: dict[int, float], rows: list[dict[str, Any]]) -> str:
    return " / ".join(f"{by_direction[d]:.3f}" for d in sorted({_direction(r) for r in rows}))


def _rows(path: Path) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    return list(pq.read_table(path).to_pylist())


def main(argv: list[str] | None = None) -> int:
    """Print the table and the verdict; exit 1 if a target is missed."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--study",
        type=Path,
        default=Path("runs/studies/seek_robustness/results.parquet"),
        help="results of seek_robustness.yaml",
    )
    ap.add_argument(
        "--noise-study",
        type=Path,
        default=Path("runs/studies/seek_robustness_noise/results.parquet"),
        help="results of seek_robustness_noise.yaml",
    )
    ap.add_argument(
        "--bound",
        type=number(1.0, 10.0),
        default=1.15,
        help="cycle-peak max / optimum (default 1.15)",
    )
    args = ap.parse_args(argv)
    try:
        single, seeds = _rows(args.study), _rows(args.noise_study)
    except OSError as exc:
        return fail(ap.prog, exc)
    missed = 0
    print(
        "| k, m_p factor | start-up | optimum noise 0 (direction) [N] | seek noise 0 [N] (ratio) "
        "| optimum 1x (directions of the seeds) [N] | seek 1x, 3 seeds mean / worst [N] (mean "
        "ratio) | rotating | target |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for (kf, mf), optima in sorted(PERTURBED.items()):
        for strategy in STRATEGIES:
            clean = [
                r
                for r in single
                if (r["k_factor"], r["m_p_factor"], r["strategy"], r["noise"])
                == (kf, mf, strategy, "0")
            ]
            noisy = [
                r
                for r in seeds
                if (r["k_factor"], r["m_p_factor"], r["strategy"]) == (kf, mf, strategy)
            ]
            if not clean or not noisy:
                return fail(ap.prog, f"no results for k x {kf}, m_p x {mf}, {strategy}")
            c = float(clean[0]["cycle_peak_max_N"])
            d0 = _direction(clean[0])
            peaks = [float(r["cycle_peak_max_N"]) for r in noisy]
            mean = sum(peaks) / len(peaks)
            ratios = [float(r["cycle_peak_max_N"]) / optima["1x"][_direction(r)] for r in noisy]
            rotating = all(bool(r["rotating_at_end"]) for r in [*clean, *noisy])
            r0, r1 = c / optima["0"][d0], sum(ratios) / len(ratios)
            ok = rotating and r0 <= args.bound and r1 <= args.bound
            missed += not ok
            dirs = "".join(_ARROW[_direction(r)] for r in noisy)
            print(
                f"| {kf:g}, {mf:g} | {strategy} | {_ARROW[d0]} {optima['0'][d0]:.3f} | "
                f"{c:.3f} ({r0:.3f}) | {dirs} {_optima(optima['1x'], noisy)} | "
                f"{mean:.3f} / {max(peaks):.3f} ({r1:.3f}) | "
                f"{sum(bool(r['rotating_at_end']) for r in [*clean, *noisy])}/"
                f"{len(clean) + len(noisy)} | {'pass' if ok else 'MISS'} |"
            )
    print(
        f"\n{'all pass' if not missed else f'{missed} MISS'} (bound {args.bound:g} x the optimum)"
    )
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
