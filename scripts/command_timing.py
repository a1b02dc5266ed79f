#!/usr/bin/env python3
"""Per stroke of recorded runs: the answers the plant held late, the work it did beyond them and
the rod load at the turning point that follows (docs/controller.md, "Late and unanswered
commands").

Example::

    .venv/bin/python scripts/command_timing.py /work/runs8/seek/20261222-003256/bag --from 12
"""

from __future__ import annotations

import sys
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)
import numpy as np

from slidercrank_analysis.analysis.bag import run_data_from_bag
from slidercrank_analysis.command_timing import UNANSWERED, strokes, timing_from_run
from slidercrank_interface.cli_args import ArgumentParser, existing_path, fail, number


def main(argv: list[str] | None = None) -> int:
    """Print the late answers and late work of each bag's strokes after ``--from``."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bags", nargs="+", type=Path, help="bag directories")
    ap.add_argument(
        "--from",
        dest="t_from",
        type=number(0.0, 1.0e6, unit="s"),
        default=12.0,
        help="count from this time [s] (default 12)",
    )
    ap.add_argument(
        "--work",
        type=number(0.0, 1.0, unit="J"),
        default=1e-4,
        help="list the strokes with more late work than this [J] (default 1e-4)",
    )
    args = ap.parse_args(argv)
    for bag in args.bags:
        try:
            existing_path(bag, "bags", kind="dir")
            run = run_data_from_bag(bag)
            timing = timing_from_run(run)
            rows = [r for r in strokes(run, timing) if r.t >= args.t_from]
        except (OSError, ValueError, KeyError) as exc:
            return fail(ap.prog, f"{bag}: {exc}")
        assert run.commands is not None
        k0 = round(args.t_from * 1000)
        d = np.asarray(timing.delays[k0:])
        c = run.commands
        lat = 1e3 * (c.t - c.sample_t)[c.sample_t >= args.t_from]
        print(
            f"{bag}: after {args.t_from:g} s {len(rows)} strokes, answers late "
            f"{int(np.sum(d > 0))}, unanswered {int(np.sum(d == UNANSWERED))} of {d.size}; "
            f"command stamp - sample stamp p50 / p99 / max {np.percentile(lat, 50):.2f} / "
            f"{np.percentile(lat, 99):.2f} / {lat.max():.2f} ms; strokes with a late change of "
            f"the answer {sum(1 for r in rows if r.late_answers)}"
        )
        for r in rows:
            if abs(r.late_work) > args.work:
                print(
                    f"  {r.t:8.3f} s  late work {1e3 * r.late_work:+.3f} mJ  late changes "
                    f"{r.late_answers}  unanswered {r.unanswered}  next turning point "
                    f"{r.next_load:.2f} N"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
