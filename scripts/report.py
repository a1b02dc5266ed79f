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

import shutil
import sys
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import merit
from slidercrank_analysis.figures import sweep_problem
from slidercrank_analysis.report import write_report
from slidercrank_bag.errors import BagError
from slidercrank_bag.provenance import bag_places
from slidercrank_bringup.launch import report_kwargs
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    existing_path,
    fail,
    number,
    output_dir,
)

PROG = "report.py"


def main(argv: list[str] | None = None) -> int:
    """Parse and check the arguments, then write the report."""
    ap = ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("bag", type=Path, help="bag directory (or one .mcap file)")
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--sweep", type=Path, help="open-loop sweep.json (or its directory): Fig. 9")
    ap.add_argument(
        "--cycles",
        type=number(1, integer=True),
        default=10,
        help="cycles of the steady state, >= 1 (10)",
    )
    ap.add_argument(
        "--startup-margin",
        type=number(0.0, 60.0, unit="s"),
        default=0.25,
        help="start-up lasts this long after rotation is confirmed [s] (0.25)",
    )
    ap.add_argument(
        "--namespace",
        help="the plant's namespace (default: where the bag says the plant was, else the one "
        "namespace holding joint_states and rod_load)",
    )
    ap.add_argument("--plant-node", help="the plant's node name (default: from the bag, plant)")
    ap.add_argument(
        "--controller-namespace",
        help="the controller's namespace (default: from the bag, else the plant's)",
    )
    ap.add_argument("--no-model-figures", action="store_true", help="skip Figs. 2 and 3")
    ap.add_argument("--quiet", action="store_true", help="no progress output")
    args = ap.parse_args(argv)
    try:
        existing_path(args.bag, "BAG")
        bag = args.bag.parent if args.bag.name == "metadata.yaml" else args.bag
        for arg, ns in (
            ("--namespace", args.namespace),
            ("--controller-namespace", args.controller_namespace),
        ):
            if ns is not None and not ns.startswith("/"):
                raise UsageError(f"{arg} {ns!r}: must start with '/'")
        given = {
            "plant_namespace": args.namespace,
            "plant_node": args.plant_node,
            "controller_namespace": args.controller_namespace,
        }
        problem = sweep_problem(args.sweep) if args.sweep is not None else None
        if problem:
            raise UsageError(problem)
        output_dir(args.out, "--out")
        # A bag that cannot be read (still recorded, empty, unfinished, damaged) stops here.
        places = bag_places(bag, {k: v for k, v in given.items() if v})
    except (UsageError, BagError) as exc:
        return fail(PROG, exc)
    created = not args.out.exists()  # only what this run created is removed after a failure
    try:
        summary = write_report(
            bag,
            args.out,
            sweep=args.sweep,
            model_figures=not args.no_model_figures,
            cycles=args.cycles,
            startup_margin=args.startup_margin,
            **report_kwargs(places),
            **({"progress": None} if args.quiet else {}),
        )
    except (OSError, KeyError, ValueError, RuntimeError) as exc:  # BagError is a RuntimeError
        if created:
            shutil.rmtree(args.out, ignore_errors=True)
        return fail(PROG, f"{bag}: {exc}")
    # The headline figures as every script prints them (slidercrank_analysis.merit).
    for line in merit.headline_lines(summary):
        print(line)
    print(f"{'messages lost':30s} {summary.get('messages_lost_total')}")
    print(f"report: {args.out / 'report.md'}")
    return 0 if summary.get("rotation_reached") else 3


if __name__ == "__main__":
    sys.exit(main())
