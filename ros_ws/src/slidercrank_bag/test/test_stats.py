"""Core tier: the plain-Python percentiles (status windows, replay lateness) equal numpy's."""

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


def test_a_replays_lateness_figures_are_numpys_percentiles():
    from slidercrank_bag.playback import PlaybackStats

    late = [0.004, 0.001, 0.0, 0.010, 0.002, 0.003, 0.0005]
    got = PlaybackStats(lateness_s=list(late)).summary()["lateness_ms"]
    assert got["p50"] == 1e3 * float(np.percentile(late, 50))
    assert got["p99"] == 1e3 * float(np.percentile(late, 99))
    assert got["max"] == 10.0
    assert PlaybackStats().summary()["lateness_ms"] == {"p50": 0.0, "p99": 0.0, "max": 0.0}
