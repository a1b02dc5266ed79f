#!/usr/bin/env python3
"""Law ``seek`` on the perturbed mechanisms against their open-loop optima (issue 27, item 3).

Reads the results of the studies ``config/studies/seek_robustness.yaml`` (noise 0 and 1x, one
seed per task) and ``seek_robustness_noise.yaml`` (1x, three seeds per corner) and prints, per
corner of true k, m_p (±5 %, the controller keeping Table 1) and start-up, the steady cycle-peak
max against the stored optimum of that mechanism (:data:`slidercrank_analysis.optimum.PERTURBED`:
noise 0, and under the 1x noise the best constant heights' seed-mean), with pass/fail of the
target (rotating at the end, cycle-peak max ≤ ``--bound`` × the optimum). Under noise the law's
figure is the mean over the three seeds of the second study (its worst seed beside it).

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
        "| k, m_p factor | start-up | optimum noise 0 [N] | seek noise 0 [N] (ratio) | "
        "optimum 1x [N] | seek 1x, 3 seeds mean / worst [N] (ratio of the mean) | rotating | "
        "target |"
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
            peaks = [float(r["cycle_peak_max_N"]) for r in noisy]
            mean = sum(peaks) / len(peaks)
            rotating = all(bool(r["rotating_at_end"]) for r in [*clean, *noisy])
            r0, r1 = c / optima["0"], mean / optima["1x"]
            ok = rotating and r0 <= args.bound and r1 <= args.bound
            missed += not ok
            print(
                f"| {kf:g}, {mf:g} | {strategy} | {optima['0']:.3f} | {c:.3f} ({r0:.3f}) | "
                f"{optima['1x']:.3f} | {mean:.3f} / {max(peaks):.3f} ({r1:.3f}) | "
                f"{sum(bool(r['rotating_at_end']) for r in [*clean, *noisy])}/"
                f"{len(clean) + len(noisy)} | {'pass' if ok else 'MISS'} |"
            )
    print(
        f"\n{'all pass' if not missed else f'{missed} MISS'} (bound {args.bound:g} x the optimum)"
    )
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
