#!/usr/bin/env python3
"""The run report of a recorded bag: report.md, summary.json and the paper's figures.

Reads the bag, computes the figures of merit and draws Figs. 2, 3, 6b, 7, 8, 10, 11 (and Fig. 9
with ``--sweep``), see :mod:`slidercrank_analysis.report`. Progress goes to stderr; the headline
numbers are printed at the end. Exit status 0 when rotation was reached, 3 when not.

Example::

    .venv/bin/python scripts/report.py runs/20261213-110000/bag --out runs/20261213-110000
    .venv/bin/python scripts/report.py BAG --out DIR --sweep runs/sweep_open_loop/sweep.json
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from slidercrank_analysis import merit
from slidercrank_analysis.report import write_report


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments and write the report."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path, help="bag directory (or one .mcap file)")
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--sweep", type=Path, help="open-loop sweep.json (or its directory): Fig. 9")
    ap.add_argument("--cycles", type=int, default=10, help="cycles of the steady state (10)")
    ap.add_argument(
        "--startup-margin",
        type=float,
        default=0.25,
        help="start-up lasts this long after rotation is confirmed [s] (0.25)",
    )
    ap.add_argument("--namespace", default="/slidercrank", help="graph namespace (/slidercrank)")
    ap.add_argument("--no-model-figures", action="store_true", help="skip Figs. 2 and 3")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    args = ap.parse_args(argv)
    if args.cycles < 1:
        ap.error("--cycles must be >= 1")
    try:
        summary = write_report(
            args.bag,
            args.out,
            sweep=args.sweep,
            model_figures=not args.no_model_figures,
            cycles=args.cycles,
            startup_margin=args.startup_margin,
            namespace=args.namespace,
            **({"progress": None} if args.quiet else {}),
        )
    except (OSError, KeyError, ValueError, RuntimeError) as exc:  # BagError is a RuntimeError
        print(f"report: {args.bag}: {exc}", file=sys.stderr)
        if not (args.bag / "metadata.yaml").is_file():
            print("report: an unfinished bag? try: slidercrank-bag-recover BAG", file=sys.stderr)
        return 1
    # The headline figures as every script prints them (slidercrank_analysis.merit).
    for line in merit.headline_lines(summary):
        print(line)
    print(f"{'messages lost':30s} {summary.get('messages_lost_total')}")
    print(f"report: {args.out / 'report.md'}")
    return 0 if summary.get("rotation_reached") else 3


if __name__ == "__main__":
    sys.exit(main())
