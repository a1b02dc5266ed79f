#!/usr/bin/env python3
"""The paper's figures as PNG: the model figures always, a run's figures from its bag.

* always: Fig. 2 (free response θ(t), F_act = 0) and Fig. 3 (Eq. 5 frequency vs release angle,
  with and without gravity), from the model with Table 1 (or ``--plant-params``);
* ``--bag``: Figs. 6b, 7, 8, 10 and 11 of the recorded run;
* ``--sweep``: Fig. 9 from the open-loop sweep's ``sweep.json`` (``scripts/sweep_open_loop.py``).

See :mod:`slidercrank_analysis.figures`. Example::

    .venv/bin/python scripts/paper_figures.py --out runs/figures --bag runs/x/bag \\
        --sweep runs/sweep_open_loop/sweep.json
"""

from __future__ import annotations

import sys
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_analysis import analysis, figures
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    existing_path,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.table import ParameterError
from slidercrank_model.physical_params import PlantParams


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments and draw the figures."""
    ap = ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True, help="output directory (created)")
    ap.add_argument("--bag", type=Path, help="bag of a run: Figs. 6b, 7, 8, 10, 11")
    ap.add_argument("--sweep", type=Path, help="open-loop sweep.json (or its directory): Fig. 9")
    ap.add_argument(
        "--plant-params", type=Path, help="plant parameter file (ROS YAML) for the model figures"
    )
    ap.add_argument(
        "--cycles",
        type=number(1, integer=True),
        default=10,
        help="cycles of the steady state, >= 1 (10)",
    )
    args = ap.parse_args(argv)
    try:
        if args.bag is not None:
            existing_path(args.bag, "--bag")
        problem = figures.sweep_problem(args.sweep) if args.sweep is not None else None
        if problem:
            raise UsageError(problem)
        params = None
        if args.plant_params:
            existing_path(args.plant_params, "--plant-params", kind="file")
            try:
                params = PlantParams.from_ros_yaml(args.plant_params, node_name="plant")
            except ParameterError as exc:
                raise UsageError(f"--plant-params '{args.plant_params}': {exc}") from exc
        output_dir(args.out, "--out")
    except UsageError as exc:
        return fail(ap.prog, exc)
    run = an = None
    if args.bag is not None:  # read (and analyse) first: nothing is written for a bad bag
        print(f"reading {args.bag}", file=sys.stderr, flush=True)
        try:
            run = analysis.run_data_from_bag(
                args.bag,
                params=params,
                progress=lambda done, total: print(
                    f"  {done}/{total} messages", file=sys.stderr, flush=True
                ),
            )
            an = analysis.analyse(run, cycles=args.cycles)
        except (OSError, KeyError, ValueError, RuntimeError) as exc:  # BagError: RuntimeError
            return fail(ap.prog, f"--bag '{args.bag}': {exc}")
    written: dict[str, Path] = {}
    print("drawing Figs. 2 and 3 (model)", file=sys.stderr, flush=True)
    written.update(figures.model_figures(args.out, params))
    if run is not None and an is not None:
        written.update(figures.run_figures(args.out, run, an))
    if args.sweep is not None:
        rows = figures.load_sweep_rows(args.sweep)
        path = args.out / figures.FILE_NAMES["fig9"]
        written["fig9"] = figures.fig9_rod_load_vs_frequency(path, rows, an)
    for key, path in written.items():
        print(f"{key:6s} {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
