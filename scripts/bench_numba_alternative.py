#!/usr/bin/env python3
"""The alternative not taken: numba on the reference closures, beside the C step and plain Python.

numba is not a dependency of the project; run this with an interpreter that has it (Python 3.11,
numpy as pinned), the repository's sources are put on the path::

    python3.11 -m venv /tmp/nb && /tmp/nb/bin/pip install numba==0.68.1 numpy==2.4.6
    nice -n 10 /tmp/nb/bin/python scripts/bench_numba_alternative.py

Per RK6 step of 1 ms from Python (wall µs, min of 5 repeats, one process): the readable Python
reference (``integrator._make_rk6`` on ``_make_split`` with :mod:`math`), the same two closures
compiled by ``numba.njit`` (no second implementation), and the compiled C ``Stepper.step``; the
numba compile time (paid by every process that steps a plant: each plant node, each Dask worker);
and how many of 20 000 random states give bit-identical results against the reference.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
import timeit
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [
    str(REPO / "ros_ws/src/slidercrank_model"),
    str(REPO / "ros_ws/src/slidercrank_interface"),
]


def main() -> int:
    """Measure and print the table."""
    # Not re-run under .venv (which has no numba): its own interpreter is the point; --help
    # works with any python3.
    argparse.ArgumentParser(
        prog="bench_numba_alternative.py", description=__doc__.split("\n")[0]
    ).parse_args()
    import numba
    import numpy as np

    from slidercrank_model import integrator as ig
    from slidercrank_model.physical_params import PlantParams

    p = PlantParams()
    h = 1e-3
    split_py = ig._make_split(p, math.sin, math.cos, math.sqrt)
    rk6_py = ig._make_rk6(split_py, h)
    t0 = time.perf_counter()
    split_nb = numba.njit(split_py)
    rk6_nb = numba.njit(ig._make_rk6(split_nb, h))
    rk6_nb(1.0, 0.5, *split_nb(1.0, 0.5), 0.3)  # compiles both
    compile_s = time.perf_counter() - t0
    core = ig.make_compiled_stepper(p, h)

    rng = np.random.default_rng(28)
    same_nb = same_c = 0
    n_states = 20000
    for th, w, f in zip(
        rng.uniform(-10, 10, n_states),
        rng.uniform(-40, 40, n_states),  # one step (no substeps): what rk6 alone covers
        rng.normal(0, 2, n_states),
        strict=True,
    ):
        th, w, f = float(th), float(w), float(f)
        ref = rk6_py(th, w, *split_py(th, w), f)
        same_nb += rk6_nb(th, w, *split_nb(th, w), f) == ref
        same_c += core.step(th, w, f)[:2] == ref[:2]

    al, ga = split_py(1.0, 0.5)
    n = 20000
    g = {"rk6_py": rk6_py, "rk6_nb": rk6_nb, "core": core, "al": al, "ga": ga}

    def per_call(stmt: str) -> float:
        return min(timeit.repeat(stmt, globals=g, number=n, repeat=5)) / n * 1e6

    py = per_call("rk6_py(1.0, 0.5, al, ga, 0.3)")
    nb = per_call("rk6_nb(1.0, 0.5, al, ga, 0.3)")
    c = per_call("core.step(1.0, 0.5, 0.3)")
    print(f"# numba {numba.__version__}, numpy {np.__version__}, Python {sys.version.split()[0]}")
    print()
    print("| execution of the reference RK6 step | µs per step | vs Python | bit-identical |")
    print("|---|---|---|---|")
    print(f"| plain Python (math, the reference) | {py:.2f} | 1x | {n_states} / {n_states} |")
    print(
        f"| numba.njit of the same closures | {nb:.2f} | {py / nb:.1f}x | {same_nb} / {n_states} |"
    )
    print(
        f"| C extension (_fastcore.Stepper.step) | {c:.2f} | {py / c:.1f}x | "
        f"{same_c} / {n_states} |"
    )
    print()
    print(f"numba compile time, first call in a process: {compile_s:.1f} s wall")
    return 0


if __name__ == "__main__":
    sys.exit(main())
