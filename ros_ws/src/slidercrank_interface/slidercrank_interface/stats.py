"""Order statistics in plain Python (no numpy), for the nodes' 10 Hz status windows.

The plant's ``PlantStatus`` jitter and latency percentiles come from here, so any node or
analysis that states a percentile of a window states numpy's own value without numpy's cost.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


def percentiles(ordered: Sequence[float], percents: Sequence[float]) -> list[float]:
    """``numpy.percentile(ordered, percents)`` (its default, linear method), bit for bit.

    Plain Python on an already sorted sequence: for a window of 100 values this costs a tenth
    of numpy's call (array conversion and the general machinery dominate at that size).

    :param ordered: the values, sorted ascending, finite, at least one.
    :param percents: the percentiles wanted, 0..100.
    :return: one value per entry of ``percents``, in their order.
    """
    n = len(ordered)
    out = []
    for p in percents:
        virtual = (n - 1) * (p / 100)
        if virtual >= n - 1:
            out.append(ordered[-1])
            continue
        below = math.floor(virtual)
        a, b = ordered[below], ordered[below + 1]
        gamma = virtual - below
        diff = b - a
        # numpy's _lerp: from the nearer end, so that gamma = 1 gives b exactly
        out.append(b - diff * (1 - gamma) if gamma >= 0.5 else a + diff * gamma)
    return out
