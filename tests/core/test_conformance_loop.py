"""Core tier: LOOP-CLOSED judged on closed-loop observations (no graph, no processes)."""

from __future__ import annotations

import dataclasses
import math

import pytest

from slidercrank_bringup.conformance.contract import load_contract
from slidercrank_bringup.conformance.loop import loop_closed
from slidercrank_bringup.conformance.observations import ClosedLoop, Context, StatusRecord
from slidercrank_bringup.conformance.records import NS, Geometry
from slidercrank_bringup.conformance.registry import BlockedError

CTX = Context(
    load_contract(), "realtime", False, {"rate_hz": 1000.0}, Geometry(0.0221, 0.127), "/", "p"
)
COUNTERS = (
    "samples_published",
    "deadline_misses",
    "commands_received",
    "commands_rejected",
    "commands_clamped",
    "command_timeouts",
)


def _status(k: int, fault: int = 0, **inc: int) -> StatusRecord:
    counters = {
        key: inc.get(key, k if key in ("samples_published", "commands_received") else 0)
        for key in COUNTERS
    }
    return StatusRecord(
        0, k * NS // 1000, 3, "realtime", fault, "x" if fault else "", 5.0, 1000.0, counters
    )


def _loop(rotating: bool = True, **kw: object) -> ClosedLoop:
    t = [k * 1e-3 for k in range(10_000)]
    # Rotating: theta rises 2 pi per 0.2 s; else an oscillation of 0.3 rad about 1.5 rad.
    theta = [
        (k * 1e-3) * 10 * math.pi if rotating else 1.5 + 0.3 * math.sin(k * 0.03)
        for k in range(10_000)
    ]
    base = ClosedLoop(
        seconds=10.0,
        failure="",
        statuses=tuple(_status(k) for k in range(0, 10_001, 100)),
        theta=tuple(theta),
        t_s=tuple(t),
        lost={"/joint_states": 0, "/rod_load": 0, "/actuator_command": 0},
    )
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_a_loop_that_rotates_without_fault_or_loss_passes():
    v = loop_closed(CTX, _loop())
    assert v.ok, v.detail
    assert "rotation reached" in v.detail and v.values["rotated"]


def test_a_rig_that_does_not_rotate_passes_when_every_sample_was_answered():
    v = loop_closed(CTX, _loop(rotating=False))
    assert v.ok, v.detail
    assert "no rotation" in v.detail


def test_a_fault_a_trip_or_a_loss_fails_naming_it():
    sts = _loop().statuses
    faulted = (*sts[:-1], _status(10_000, fault=1, command_timeouts=1, samples_published=10_000))
    v = loop_closed(CTX, _loop(statuses=faulted))
    assert not v.ok and "fault(s) latched under the controller" in v.detail
    assert "the watchdog tripped 1 time(s)" in v.detail
    v = loop_closed(CTX, _loop(lost={"/joint_states": 3, "/rod_load": 0, "/actuator_command": 0}))
    assert not v.ok and "lost in the recording: {'/joint_states': 3}" in v.detail


def test_a_loop_that_could_not_run_fails_and_one_without_statuses_is_blocked():
    v = loop_closed(CTX, _loop(failure="the controller never joined the driver's topics"))
    assert not v.ok and "never joined" in v.detail
    with pytest.raises(BlockedError, match="only 0 plant_status"):
        loop_closed(CTX, _loop(statuses=()))


@pytest.mark.parametrize(("every", "ok"), [(20, True), (4, False)])
def test_deadline_misses_are_bounded_at_the_contracts_fraction(every, ok):
    """One sample in 20 late passes (the emulator missed 1.5-8.1 % in the main job on a quiet
    machine), one in 4 fails with the count."""
    sts = tuple(_status(k, deadline_misses=k // every) for k in range(0, 10_001, 100))
    v = loop_closed(CTX, _loop(statuses=sts))
    assert v.ok is ok, v.detail
    if not ok:
        assert "2500 deadline misses in 10000 samples (allowed 1000)" in v.detail


TRIPPED = (*_loop().statuses[:-1], _status(10_000, fault=1, command_timeouts=1))
"""The watchdog tripped once over the loop (COMMAND_TIMEOUT latched)."""
MISSED = tuple(_status(k, deadline_misses=k // 4) for k in range(0, 10_001, 100))
"""One sample in four late."""
RT = dataclasses.replace(CTX, params={"rate_hz": 1000.0, "command_timeout": 0.5})


def test_misses_on_a_machine_that_kept_time_for_nobody_are_blocked_by_the_machine():
    """The evidence is the run's: the suite's own answers 142 ms late at p99 (a busy core)."""
    with pytest.raises(BlockedError, match=r"blocked by the machine: .* 142\.0 ms late at p99"):
        loop_closed(RT, _loop(statuses=MISSED, suite_lag_p99_s=0.142))
    # The same misses while the suite kept time: the driver's.
    v = loop_closed(RT, _loop(statuses=MISSED, suite_lag_p99_s=0.001))
    assert not v.ok and "2500 deadline misses" in v.detail
    # A loss stays the driver's (or the recorder's) failure, the machine named beside it.
    lossy = {"/joint_states": 3, "/rod_load": 0, "/actuator_command": 0}
    v = loop_closed(RT, _loop(statuses=MISSED, suite_lag_p99_s=0.142, lost=lossy))
    assert not v.ok and "lost in the recording" in v.detail and "the machine's" in v.detail


def test_a_trip_after_the_controller_fell_silent_is_blocked_one_under_fresh_commands_fails():
    # The controller sent nothing for 0.6 s (> the 0.5 s timeout): the trip was right.
    with pytest.raises(BlockedError, match=r"controller itself sent no command for 0\.600 s"):
        loop_closed(RT, _loop(statuses=TRIPPED, command_gap_max_s=0.6, command_age_max_s=0.01))
    # ... or it answered a sample 0.55 s old (stale at the driver).
    with pytest.raises(BlockedError, match="blocked by the machine"):
        loop_closed(RT, _loop(statuses=TRIPPED, command_gap_max_s=0.002, command_age_max_s=0.55))
    # Commands every 2 ms, none older than 10 ms: the driver tripped on its own.
    v = loop_closed(RT, _loop(statuses=TRIPPED, command_gap_max_s=0.002, command_age_max_s=0.01))
    assert not v.ok and "the watchdog tripped 1 time(s)" in v.detail
    assert "fault(s) latched under the controller" in v.detail
    # Nothing recorded of the controller's commands: no evidence, the driver's.
    v = loop_closed(RT, _loop(statuses=TRIPPED))
    assert not v.ok and "the watchdog tripped" in v.detail
    # A fault other than COMMAND_TIMEOUT is never excused.
    other = (*_loop().statuses[:-1], _status(10_000, fault=4, command_timeouts=1))
    v = loop_closed(RT, _loop(statuses=other, command_gap_max_s=0.6))
    assert not v.ok and "fault(s) latched" in v.detail


def test_a_timeout_fault_without_a_counted_trip_is_never_passed():
    # COMMAND_TIMEOUT reported while the trip counter stayed (latched before the loop's first
    # status): with the controller's gap as evidence it is blocked, never passed.
    latched = (*_loop().statuses[:-1], _status(10_000, fault=1))
    with pytest.raises(BlockedError, match="blocked by the machine"):
        loop_closed(RT, _loop(statuses=latched, command_gap_max_s=0.6))
    v = loop_closed(RT, _loop(statuses=latched, command_gap_max_s=0.002))
    assert not v.ok and "fault(s) latched under the controller" in v.detail
