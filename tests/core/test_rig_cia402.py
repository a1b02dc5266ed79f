"""The example drive's CiA 402 state machine (slidercrank_rig_example.cia402) and the device
core around it (device_core): the standard's transitions and statuswords, illegal controlwords
refused, fault and fault reset, the drive's watchdog, force only in OPERATION_ENABLED."""

from __future__ import annotations

import math

import pytest

from slidercrank_rig_example import cia402
from slidercrank_rig_example import protocol as p
from slidercrank_rig_example.cia402 import CONTROLWORD, Command, ErrorCode, State, StateMachine
from slidercrank_rig_example.device_core import (
    WATCHDOG_MAX_S,
    DeviceCore,
    DeviceParams,
    ResetRefusal,
)

CW = CONTROLWORD
MS = 1_000_000  # ns


def machine_in(state: State) -> StateMachine:
    m = StateMachine()
    path = {
        State.SWITCH_ON_DISABLED: [],
        State.READY_TO_SWITCH_ON: [Command.SHUTDOWN],
        State.SWITCHED_ON: [Command.SHUTDOWN, Command.SWITCH_ON],
        State.OPERATION_ENABLED: [Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION],
        State.QUICK_STOP_ACTIVE: [
            Command.SHUTDOWN,
            Command.SWITCH_ON,
            Command.ENABLE_OPERATION,
            Command.QUICK_STOP,
        ],
    }[state]
    for c in path:
        assert m.apply(CW[c]), c
    assert m.state is state
    return m


def test_the_controlwords_are_the_standard_ones():
    assert CW[Command.SHUTDOWN] == 0x06
    assert CW[Command.SWITCH_ON] == 0x07
    assert CW[Command.ENABLE_OPERATION] == 0x0F
    assert CW[Command.DISABLE_OPERATION] == 0x07
    assert CW[Command.DISABLE_VOLTAGE] == 0x00
    assert CW[Command.QUICK_STOP] == 0x02
    assert CW[Command.FAULT_RESET] == 0x80


@pytest.mark.parametrize(
    ("state", "word"),
    [
        (State.SWITCH_ON_DISABLED, 0x0240),
        (State.READY_TO_SWITCH_ON, 0x0231),
        (State.SWITCHED_ON, 0x0233),
        (State.OPERATION_ENABLED, 0x0237),
        (State.QUICK_STOP_ACTIVE, 0x0207),
        (State.FAULT, 0x0208),
    ],
)
def test_statuswords_decode_to_their_state(state, word):
    assert cia402.statusword_of(state) == word
    assert cia402.state_of(word) is state
    assert cia402.state_of(word | cia402.SW_WARNING | 0x0C00) is state  # x bits ignored


def test_a_statusword_of_no_state_is_refused():
    with pytest.raises(ValueError, match="0x0001 matches no CiA 402 state"):
        cia402.state_of(0x0001)


@pytest.mark.parametrize(
    ("start", "command", "end", "number"),
    [
        (State.SWITCH_ON_DISABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON, 2),
        (State.READY_TO_SWITCH_ON, Command.SWITCH_ON, State.SWITCHED_ON, 3),
        (State.SWITCHED_ON, Command.ENABLE_OPERATION, State.OPERATION_ENABLED, 4),
        (State.OPERATION_ENABLED, Command.DISABLE_OPERATION, State.SWITCHED_ON, 5),
        (State.SWITCHED_ON, Command.SHUTDOWN, State.READY_TO_SWITCH_ON, 6),
        (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED, 7),
        (State.OPERATION_ENABLED, Command.SHUTDOWN, State.READY_TO_SWITCH_ON, 8),
        (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED, 9),
        (State.SWITCHED_ON, Command.QUICK_STOP, State.SWITCH_ON_DISABLED, 10),
        (State.OPERATION_ENABLED, Command.QUICK_STOP, State.QUICK_STOP_ACTIVE, 11),
        (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE, State.SWITCH_ON_DISABLED, 12),
        (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION, State.OPERATION_ENABLED, 16),
    ],
)
def test_each_transition_of_the_standard(start, command, end, number):
    m = machine_in(start)
    assert m.apply(CW[command])
    assert (m.state, m.last_transition) == (end, number)


@pytest.mark.parametrize(
    ("start", "command"),
    [
        (State.SWITCH_ON_DISABLED, Command.SWITCH_ON),  # skips READY_TO_SWITCH_ON
        (State.SWITCH_ON_DISABLED, Command.ENABLE_OPERATION),
        (State.READY_TO_SWITCH_ON, Command.ENABLE_OPERATION),  # skips SWITCHED_ON
        (State.SWITCH_ON_DISABLED, Command.FAULT_RESET),  # no fault to reset
        (State.SWITCHED_ON, Command.SWITCH_ON),  # already there
    ],
)
def test_an_illegal_controlword_is_refused_and_counted(start, command):
    m = machine_in(start)
    assert not m.apply(CW[command])
    assert m.state is start
    assert m.refused == 1


def test_fault_from_any_state_and_its_reset():
    for start in (State.SWITCH_ON_DISABLED, State.SWITCHED_ON, State.OPERATION_ENABLED):
        m = machine_in(start)
        m.fault(ErrorCode.CURRENT)
        assert (m.state, m.error_code, m.last_transition) == (State.FAULT, 0x2310, 14)
        assert cia402.state_of(m.statusword) is State.FAULT
        for c in (Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION):
            assert not m.apply(CW[c])  # nothing but a fault reset leaves FAULT
        assert m.state is State.FAULT
        assert m.apply(CW[Command.FAULT_RESET])
        assert (m.state, m.error_code, m.last_transition) == (State.SWITCH_ON_DISABLED, 0, 15)


def test_fault_reset_acts_on_the_rising_edge_only():
    m = StateMachine()
    m.fault(ErrorCode.SENSOR)
    m.apply(CW[Command.DISABLE_VOLTAGE])
    assert m.apply(0x80)
    m.fault(ErrorCode.SENSOR)
    assert not m.apply(0x80)  # bit 7 still high: no edge
    assert m.state is State.FAULT
    m.apply(0x00)
    assert m.apply(0x80)
    assert m.state is State.SWITCH_ON_DISABLED


def test_the_first_fault_is_kept():
    m = StateMachine()
    m.fault(ErrorCode.COMMUNICATION)
    m.fault(ErrorCode.CURRENT)
    assert m.error_code == ErrorCode.COMMUNICATION


def test_error_texts_name_the_code():
    assert cia402.error_text(0x8130) == "0x8130 drive watchdog: no force frame in time"
    assert "does not know" in cia402.error_text(0x1234)


# --- the device core ---------------------------------------------------------------------------
def enabled_core(**changes: object) -> DeviceCore:
    core = DeviceCore(DeviceParams(**changes))  # type: ignore[arg-type]
    for c in (Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION):
        core.controlword(CW[c], 0)
    assert core.machine.state is State.OPERATION_ENABLED
    return core


def test_force_is_applied_only_in_operation_enabled():
    core = DeviceCore(DeviceParams())
    core.force(2.0, 0)
    assert core.step(MS).force == 0.0
    assert core.forces_ignored == 1
    for c in (Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION):
        core.controlword(CW[c], MS)
    core.force(2.0, 2 * MS)
    assert core.step(3 * MS).force == 2.0
    core.controlword(CW[Command.DISABLE_OPERATION], 3 * MS)
    assert core.step(4 * MS).force == 0.0  # disabled: 0 N at once, nothing held


def test_force_is_clamped_at_the_drive_limit_and_nan_ignored():
    core = enabled_core(force_limit=3.0)
    core.force(8.0, 0)
    assert core.step(MS).force == 3.0
    core.force(math.nan, MS)
    assert core.step(2 * MS).force == 3.0
    assert core.forces_ignored == 1


def test_the_drive_watchdog_faults_with_0x8130_and_0_n():
    core = enabled_core(watchdog_timeout=0.01)
    core.force(1.0, 0)
    for k in range(1, 11):
        assert core.step(k * MS).force == 1.0  # 10 ms: still within
    s = core.step(11 * MS)
    assert s.force == 0.0
    assert cia402.state_of(s.statusword) is State.FAULT
    assert s.error_code == ErrorCode.COMMUNICATION


def test_the_watchdog_arms_with_the_first_force_after_enable_and_is_off_at_zero():
    core = DeviceCore(DeviceParams(watchdog_timeout=0.01))
    for c in (Command.SHUTDOWN, Command.SWITCH_ON, Command.ENABLE_OPERATION):
        core.controlword(CW[c], 0)
    core.step(500 * MS)  # enabled long ago, no force yet: not armed
    assert core.machine.state is State.OPERATION_ENABLED
    core.force(1.0, 500 * MS)
    core.step(505 * MS)
    assert core.machine.state is State.OPERATION_ENABLED
    core.step(511 * MS)
    assert core.machine.error_code == ErrorCode.COMMUNICATION
    off = enabled_core(watchdog_timeout=0.0)
    off.force(1.0, 0)
    off.step(10_000 * MS)
    assert off.machine.state is State.OPERATION_ENABLED


def test_an_injected_fault_drops_the_force_and_the_reset_refuses():
    core = enabled_core()
    core.force(1.0, 0)
    core.fault(ErrorCode.TEMPERATURE)
    s = core.step(MS)
    assert (s.force, s.error_code) == (0.0, 0x4310)
    assert core.reset(1.0, 0.0) is ResetRefusal.FAULT
    core.controlword(CW[Command.FAULT_RESET], MS)
    assert core.reset(1.0, 0.0) is ResetRefusal.NONE
    assert core.sample().theta == 1.0
    assert core.reset(math.nan, 0.0) is ResetRefusal.OUT_OF_RANGE


def test_overspeed_faults_with_0x8611():
    core = DeviceCore(DeviceParams(max_speed=1.0))
    assert core.reset(1.5, 0.9) is ResetRefusal.NONE
    assert core.reset(1.5, 1.1) is ResetRefusal.OUT_OF_RANGE
    core.plant.reset(1.5, 50.0)  # spun up from outside (as by hand)
    s = core.step(MS)
    assert (cia402.state_of(s.statusword), s.error_code) == (State.FAULT, ErrorCode.STATE)


def test_the_sample_counter_runs_on_through_a_reset():
    core = DeviceCore(DeviceParams())
    for k in range(1, 4):
        assert core.step(k * MS).k == k
    core.reset(2.0, 0.0)
    assert core.sample().k == 3
    assert core.step(4 * MS).k == 4


def test_a_watchdog_beyond_what_hello_can_carry_is_refused_naming_it():
    # HELLO carries the watchdog in ns as a u32 (<= 4.29 s): 5 s crashed the device at CONNECT.
    with pytest.raises(ValueError, match="watchdog_timeout"):
        DeviceParams(watchdog_timeout=5.0)
    hello = p.Hello(1_000_000, round(WATCHDOG_MAX_S * 1e9), 0, 0, 0)
    assert p.decode(p.encode(hello, 0))[1] == hello
