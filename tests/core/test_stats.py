"""Core tier: the plain-Python percentiles of the status windows equal numpy's, bit for bit."""

from __future__ import annotations

import random

import numpy as np

from slidercrank_interface.stats import percentiles


def test_status_percentiles_are_numpys_bit_for_bit():
    rng = random.Random(11)
    for n in (1, 2, 3, 99, 100, 101, 1000):
        for _ in range(50):
            values = sorted(
                rng.choice((rng.random() * 1e-3, rng.expovariate(1e4), 0.0)) for _ in range(n)
            )
            expected = [float(v) for v in np.percentile(np.asarray(values), (50, 99))]
            assert percentiles(values, (50, 99)) == expected


def test_every_percent_from_either_end_is_numpys():
    rng = random.Random(12)
    percents = (0, 1, 25, 50, 75, 99, 99.9, 100)
    for n in (1, 2, 7, 100):
        values = sorted(rng.uniform(-1.0, 1.0) for _ in range(n))
        expected = [float(v) for v in np.percentile(np.asarray(values), percents)]
        assert percentiles(values, percents) == expected
