"""Core tier: the hot loops' garbage collector (slidercrank_interface.hot_loop) and the
controller's waiting message, without ROS."""

from __future__ import annotations

import gc
import weakref

import pytest

from slidercrank_controller.controller_node import waiting_message
from slidercrank_interface.hot_loop import IdleCollector


class _Cycle:
    def __init__(self) -> None:
        self.me = self


@pytest.fixture
def collector():
    was = gc.isenabled()
    c = IdleCollector()
    yield c
    gc.unfreeze()
    if was:
        gc.enable()


def test_the_idle_collector_collects_cycles_only_when_called_and_due(collector):
    collector.start()
    assert not gc.isenabled() and gc.get_freeze_count() > 0
    assert collector.collect_due() == -1  # nothing allocated since the start: nothing due
    cycle = _Cycle()
    ref = weakref.ref(cycle)
    del cycle
    for _ in range(2 * collector.thresholds[0]):  # far past the young generation's threshold
        _Cycle()
    assert ref() is not None  # automatic collection is off: the cycle waits for the loop
    assert collector.collect_due() == 0
    assert ref() is None and collector.collections[0] == 1
    collector.stop()
    assert gc.isenabled()


def test_the_idle_collector_runs_older_generations_by_pythons_thresholds(collector):
    collector.start()
    t0, t1, _t2 = collector.thresholds
    generations = []
    keep = []
    for _ in range(t1 + 1):
        keep.extend(_Cycle() for _ in range(t0))  # survivors: counts grow as Python's would
        generations.append(collector.collect_due())
    assert generations[:t1] == [0] * t1 and generations[t1] == 1


def test_the_waiting_message_names_the_topics_and_what_is_missing():
    topics = ["/ns/joint_states", "/ns/rod_load"]
    none = waiting_message(topics, [], 3.2, 0)
    assert none.startswith("waiting 3 s for a sample on /ns/joint_states and /ns/rod_load: ")
    assert "no publisher of them on the graph yet" in none
    silent = waiting_message(topics, ["/ns/plant"], 12.0, 500)
    assert "the next sample (after 500)" in silent
    assert silent.endswith("published by /ns/plant, but no sample arrives")


def test_an_inactive_collector_leaves_pythons_alone():
    was = gc.isenabled()
    c = IdleCollector(active=False)
    c.start()
    assert gc.isenabled() == was
    for _ in range(2 * c.thresholds[0]):
        _Cycle()
    assert c.collect_due() == -1
    c.stop()
    assert gc.isenabled() == was
