#!/usr/bin/env python3
"""The example rig's realtime read on a kit-like deadline loop, with and without a wait.

    .venv/bin/python scripts/bench_rig_read.py                 # 5000 periods per variant
    .venv/bin/python scripts/bench_rig_read.py --waits 0 0.5 --periods 10000

Starts ``slidercrank-rig-device`` (realtime, 1 kHz), then for each wait (a fraction of the period)
runs a loop on absolute deadlines ``t0 + k·period`` that writes a force and reads a sample each
period with :meth:`DeviceClient.read`, as the kit's loop does. Printed per variant: the read's
duration (p50, p90, p99), the passes published more than a period after their deadline, the
passes that found their deadline still ahead (a kit loop takes commands only then), the loop's
CPU, samples repeated and skipped. A shared machine: compare the variants of one run only.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
import time
from pathlib import Path

import _venv  # noqa: F401  (first: re-runs the script under .venv/bin/python)

from slidercrank_rig_example.client import DeviceClient

VENV_BIN = Path(sys.executable).parent


def run(port: int, wait_fraction: float, periods: int) -> dict[str, float]:
    """One loop of ``periods`` at 1 kHz against the device; its figures."""
    c = DeviceClient("127.0.0.1", port, 2.0)
    c.open()
    c.enable()
    period = 1e-3
    durations, misses, waited = [], 0, 0
    cpu0, t0 = time.process_time(), time.monotonic()
    for k in range(periods):
        deadline = t0 + (k + 1) * period
        if (delay := deadline - time.monotonic()) > 0:
            waited += 1
            time.sleep(delay)
        start = time.monotonic()
        c.write_force(0.0)
        c.read(wait_fraction * period)
        end = time.monotonic()
        durations.append(end - start)
        misses += end - deadline > period
    cpu = 100 * (time.process_time() - cpu0) / (time.monotonic() - t0)
    c.disable()
    c.close()
    durations.sort()
    q = lambda f: durations[int(f * (len(durations) - 1))] * 1e6  # noqa: E731
    return {
        "read_p50_us": q(0.5),
        "read_p90_us": q(0.9),
        "read_p99_us": q(0.99),
        "deadline_misses": misses,
        "passes_on_time": waited,
        "cpu_percent": cpu,
        "repeated": c.samples_repeated,
        "skipped": c.samples_skipped,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--waits", type=float, nargs="+", default=[0.5, 0.0, 0.5, 0.0])
    ap.add_argument("--periods", type=int, default=5000)
    args = ap.parse_args()
    for wait in args.waits:
        dev = subprocess.Popen(  # a fresh device each: it ends its session at the client's CLOSE
            [str(VENV_BIN / "slidercrank-rig-device"), "-p", "port=0"],
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert dev.stdout is not None
            found = re.search(r"listening on [0-9.]+:(\d+)", dev.stdout.readline())
            if not found:
                print("the device did not say its port", file=sys.stderr)
                return 1
            figures = run(int(found.group(1)), wait, args.periods)
        finally:
            dev.terminate()
            dev.wait(timeout=10)
        shown = ", ".join(f"{k} {v:.0f}" for k, v in figures.items())
        print(f"wait {wait:g} period: {shown} (of {args.periods})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
