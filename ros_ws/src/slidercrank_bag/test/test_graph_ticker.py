"""Core tier: the recorder's and the live node's on_tick (GraphTicker), on a clock of the test's."""

from __future__ import annotations

from types import SimpleNamespace

from slidercrank_bag import recorder_node
from slidercrank_bag.recorder_node import GraphTicker


def test_polls_at_once_then_each_at_its_own_period(monkeypatch):
    now = [100.0]
    monkeypatch.setattr(recorder_node, "time", SimpleNamespace(monotonic=lambda: now[0]))
    calls: list[tuple[str, float]] = []
    ticker = GraphTicker(
        {"polling_interval": 0.25, "status_period": 1.0},
        lambda: calls.append(("poll", now[0])),
        lambda: calls.append(("status", now[0])),
    )
    for t in (100.0, 100.125, 100.25, 100.5, 100.625, 101.0, 101.125, 102.5):
        now[0] = t
        ticker()
    assert calls == [
        ("poll", 100.0),  # the first poll at once
        ("poll", 100.25),
        ("poll", 100.5),
        ("poll", 101.0),  # due at 100.75; the next 0.25 s after this tick: none at 101.125
        ("status", 101.0),  # one status period after the ticker was made
        ("poll", 102.5),
        ("status", 102.5),
    ]
