"""``slidercrank-study STUDY.yaml``: validate, run (resuming), write the results and figures."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from slidercrank_analysis.study.plot import plot_study
from slidercrank_analysis.study.run import ClusterError, run_study
from slidercrank_analysis.study.spec import StudyError
from slidercrank_analysis.study.store import StudyFolderError
from slidercrank_analysis.study.tasks import load_study


def main(argv: list[str] | None = None) -> int:
    """``slidercrank-study STUDY.yaml``: validate, run (resuming), write results and figures."""
    ap = argparse.ArgumentParser(
        prog="slidercrank-study",
        description="Run a study (sweeps, robustness maps) of offline lockstep runs on Dask.",
    )
    ap.add_argument("study", type=Path, help="study YAML file")
    ap.add_argument("--out", type=Path, default=None, help="output folder (runs/studies/NAME)")
    ap.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    ap.add_argument("--scheduler", default=None, help="existing Dask cluster, tcp://HOST:PORT")
    ap.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    ap.add_argument("--figures", type=Path, default=None, help="folder for the PNGs (--out)")
    ap.add_argument("--check", action="store_true", help="validate and count the tasks only")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    if args.workers < 1:
        ap.error(f"--workers = {args.workers} must be at least 1")
    if args.serial and args.scheduler:
        ap.error("--serial and --scheduler exclude each other")
    try:
        study = load_study(args.study)
    except StudyError as exc:
        print(f"slidercrank-study: {args.study}: {exc}", file=sys.stderr)
        return 1
    if args.check:
        print(f"{study.name}: valid, {len(study.tasks)} tasks of {study.duration:g} s")
        return 0
    out = args.out or Path("runs") / "studies" / study.name
    try:
        outcome = run_study(
            study,
            out,
            serial=args.serial,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.no_progress,
        )
    except (StudyFolderError, ClusterError, OSError) as exc:
        print(f"slidercrank-study: {exc}", file=sys.stderr)
        return 1
    now = "nothing to run"
    if outcome.ran:
        rate = outcome.ran / outcome.wall_s if outcome.wall_s > 0 else math.inf
        now = f"{outcome.ran} run now in {outcome.wall_s:.1f} s, {rate:.2f} runs/s"
    print(
        f"[study] {study.name}: {outcome.table.num_rows}/{outcome.total} tasks have results "
        f"({now}; {outcome.skipped} from before) -> {out / 'results.parquet'}"
    )
    if study.plots and outcome.table.num_rows:
        for p in plot_study(study, outcome.table, args.figures or out):
            print(f"[study] figure: {p}")
    if outcome.failed:
        print(f"[study] {len(outcome.failed)} task(s) failed:", file=sys.stderr)
        for f in outcome.failed:
            print(f"  task {f['task']} {f['labels']}: {f['error']}", file=sys.stderr)
        print(f"  (parameters and tracebacks: {out / 'failed'})", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
