"""Core tier: the actuator guard's hardware semantics, without ROS."""

from __future__ import annotations

import math

import pytest

from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits, CommandOutcome, Fault


def make(limit: float = 3.0, timeout: float = 0.1) -> ActuatorGuard:
    guard = ActuatorGuard(ActuatorLimits(force_limit=limit, command_timeout=timeout))
    guard.set_active(True, now=0.0)
    return guard


def test_zero_order_hold_between_commands():
    g = make()
    assert g.command(1.25, now=0.001) is CommandOutcome.APPLIED
    assert [g.force_at(t) for t in (0.002, 0.05, 0.1)] == [1.25, 1.25, 1.25]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_commands_are_rejected_and_never_applied(bad):
    g = make()
    g.command(0.5, now=0.0)
    assert g.command(bad, now=0.001) is CommandOutcome.REJECTED
    assert g.force_at(0.002) == 0.5
    assert g.counters.rejected == 1 and g.counters.received == 2


def test_clamp_at_the_force_limit_is_counted():
    g = make(limit=3.0)
    assert g.command(50.0, now=0.0) is CommandOutcome.CLAMPED
    assert g.force_at(0.001) == 3.0
    assert g.command(-1e300, now=0.002) is CommandOutcome.CLAMPED
    assert g.force_at(0.003) == -3.0
    assert g.counters.clamped == 2


def test_stale_or_future_answers_are_rejected():
    g = make(timeout=0.1)
    assert g.command(1.0, now=1.0, answered_age=0.2) is CommandOutcome.REJECTED
    assert g.command(1.0, now=1.0, answered_age=-0.001) is CommandOutcome.REJECTED
    assert g.command(1.0, now=1.0, answered_age=math.nan) is CommandOutcome.REJECTED
    assert g.command(1.0, now=1.0, answered_age=0.05) is CommandOutcome.APPLIED


def test_watchdog_trips_latches_and_only_clear_restores():
    g = make(timeout=0.1)
    g.command(2.0, now=0.0)
    assert g.force_at(0.1) == 2.0  # exactly at the timeout: still fresh
    assert g.force_at(0.1001) == 0.0
    assert g.fault is Fault.COMMAND_TIMEOUT and g.counters.timeouts == 1
    assert g.command(2.0, now=0.11) is CommandOutcome.IGNORED
    assert g.force_at(0.111) == 0.0
    assert g.clear_fault(now=0.2) is Fault.COMMAND_TIMEOUT
    assert g.force_at(0.2) == 0.0  # held force was dropped with the fault
    g.command(1.5, now=0.201)
    assert g.force_at(0.202) == 1.5
    assert g.clear_fault(now=0.3) is Fault.NONE


def test_inactive_ignores_commands_and_applies_nothing():
    g = ActuatorGuard(ActuatorLimits(3.0, 0.1))
    assert g.command(1.0, now=0.0) is CommandOutcome.IGNORED
    assert g.force_at(10.0) == 0.0  # no watchdog while inactive
    assert g.fault is Fault.NONE


def test_first_latched_fault_wins():
    g = make()
    g.latch(Fault.STATE_OUT_OF_RANGE, "too fast")
    g.latch(Fault.COMMAND_TIMEOUT, "late")
    assert g.fault is Fault.STATE_OUT_OF_RANGE and g.fault_message == "too fast"


@pytest.mark.parametrize(("limit", "timeout"), [(-1.0, 0.1), (math.nan, 0.1), (1.0, 0.0)])
def test_limits_are_validated(limit, timeout):
    with pytest.raises(ValueError, match="must be"):
        ActuatorLimits(limit, timeout)


def test_a_stall_of_the_plant_itself_is_excused_from_the_watchdog():
    g = make(timeout=0.1)
    g.command(1.0, now=0.0)
    g.excuse(0.3)  # the plant's own loop was not run for 0.3 s
    assert g.force_at(0.35) == 1.0  # 0.35 - 0.3 = 0.05 s without a command: still fresh
    assert g.force_at(0.41) == 0.0  # 0.11 s of the plant's own time: tripped
    assert g.fault is Fault.COMMAND_TIMEOUT
