"""The observation window against a starved suite (issue 12): silence counted in time the suite was
awake, and a sample shortfall judged as the driver's (fail) or the suite's (not judged)."""

from __future__ import annotations

import pytest

from slidercrank_bringup.conformance import checks as chk

MIN = 100


def poll(watch: chk.WindowWatch, times: list[float], counts: list[int]) -> None:
    """Polls at ``times`` with the receiving thread alive at each."""
    for t, n in zip(times, counts, strict=True):
        watch.update(t, n, t)


def test_a_driver_silent_while_the_suite_polls_accumulates_silence():
    w = chk.WindowWatch(0.0)
    times = [0.01 * i for i in range(1, 201)]  # 2 s of polls every 10 ms, no sample
    poll(w, times, [0] * len(times))
    assert w.silent_s == pytest.approx(2.0)
    assert w.awake_s == pytest.approx(2.0)
    assert w.stalled_s == 0.0


def test_a_stall_of_the_suite_is_not_the_drivers_silence():
    w = chk.WindowWatch(0.0)
    poll(w, [0.01, 0.02], [5, 5])
    w.update(13.2, 5, 13.2)  # the suite's loop did not run for 13.18 s
    assert w.silent_s == pytest.approx(0.01)
    assert w.awake_s == pytest.approx(0.02)
    assert w.stalled_s == pytest.approx(13.18)
    assert w.max_stall_s == pytest.approx(13.18)


def test_a_starved_receiving_thread_is_a_stall_too():
    """The loop polls on time, but the thread that takes the samples has not run for 1 s."""
    w = chk.WindowWatch(0.0)
    for i in range(1, 101):
        w.update(0.01 * i, 7, 0.0)  # receiver last alive at t = 0
    assert w.silent_s == pytest.approx(chk.AWAKE_GAP_S, abs=0.011)  # until its lag passed that
    assert w.max_stall_s == pytest.approx(1.0)


def test_a_new_sample_resets_the_silence():
    w = chk.WindowWatch(0.0)
    poll(w, [0.1, 0.2, 0.3], [1, 1, 2])
    assert w.silent_s == 0.0
    assert w.awake_s == pytest.approx(0.3)


def test_published_during_is_the_counter_rise_over_the_statuses_in_the_span():
    counters = [(100, 10), (200, 110), (300, 2010), (400, 5000)]
    assert chk.published_during(counters, 150, 350) == 1900
    assert chk.published_during(counters, 0, 10_000) == 4990
    assert chk.published_during(counters, 250, 350) is None  # one status only


def test_too_few_samples_are_the_drivers_when_it_fell_silent():
    assert chk.shortfall_is_the_suites(45, 0, MIN, True, 2000, 13.2) is None


def test_too_few_samples_are_the_drivers_when_its_counter_shows_too_few():
    assert chk.shortfall_is_the_suites(45, 45, MIN, False, 45, 0.0) is None
    assert chk.shortfall_is_the_suites(45, 45, MIN, False, 99, 5.0) is None


def test_too_few_samples_are_the_drivers_when_it_gives_no_counter_to_a_suite_awake():
    assert chk.shortfall_is_the_suites(45, 45, MIN, False, None, 0.0) is None


def test_too_few_samples_and_no_counter_seen_by_a_stalled_suite_are_the_suites():
    why = chk.shortfall_is_the_suites(562, 0, MIN, False, None, 10.0)
    assert why is not None
    assert "562 JointState / 0 WrenchStamped" in why and "no two plant_status" in why
    assert "10.0 s" in why


def test_too_few_samples_are_the_suites_when_the_driver_counted_them_sent():
    why = chk.shortfall_is_the_suites(45, 0, MIN, False, 2000, 13.2)
    assert why is not None
    assert "45 JointState / 0 WrenchStamped" in why
    assert "rose by 2000" in why
    assert "13.2 s" in why
