"""The drive's state machine after CiA 402 (IEC 61800-7-201), pure Python.

States, the controlword commands and the statusword bits carry the names of CiA 402 (and of
ros2_canopen's ``cia402_driver``). The device runs :class:`StateMachine`; the host only decodes
statuswords (:func:`state_of`) and builds controlwords (:data:`CONTROLWORD`). Transition numbers
are the standard's::

    NOT_READY_TO_SWITCH_ON --1--> SWITCH_ON_DISABLED --2 shutdown--> READY_TO_SWITCH_ON
    READY_TO_SWITCH_ON --3 switch on--> SWITCHED_ON --4 enable operation--> OPERATION_ENABLED
    OPERATION_ENABLED --5 disable operation--> SWITCHED_ON --6 shutdown--> READY_TO_SWITCH_ON
    READY_TO_SWITCH_ON --7 disable voltage / quick stop--> SWITCH_ON_DISABLED
    OPERATION_ENABLED --8 shutdown--> READY_TO_SWITCH_ON, --9 disable voltage--> SWITCH_ON_DISABLED
    SWITCHED_ON --10 disable voltage / quick stop--> SWITCH_ON_DISABLED
    OPERATION_ENABLED --11 quick stop--> QUICK_STOP_ACTIVE
    QUICK_STOP_ACTIVE --12 disable voltage--> SWITCH_ON_DISABLED
    QUICK_STOP_ACTIVE --16 enable operation--> OPERATION_ENABLED
    any --13 fault--> FAULT_REACTION_ACTIVE --14 (force 0 N)--> FAULT --15 fault reset-->
    SWITCH_ON_DISABLED

A controlword that names no transition from the current state is refused: the state stays and
the refusal is counted, as a drive ignores it.
"""

from __future__ import annotations

from enum import Enum, IntEnum

# Controlword bits (0x6040).
CW_SWITCH_ON = 1 << 0
CW_ENABLE_VOLTAGE = 1 << 1
CW_QUICK_STOP = 1 << 2  # active low: 0 asks for a quick stop
CW_ENABLE_OPERATION = 1 << 3
CW_FAULT_RESET = 1 << 7  # acts on its rising edge

# Statusword bits (0x6041).
SW_READY_TO_SWITCH_ON = 1 << 0
SW_SWITCHED_ON = 1 << 1
SW_OPERATION_ENABLED = 1 << 2
SW_FAULT = 1 << 3
SW_VOLTAGE_ENABLED = 1 << 4
SW_QUICK_STOP = 1 << 5  # active low: 0 while a quick stop is active
SW_SWITCH_ON_DISABLED = 1 << 6
SW_WARNING = 1 << 7
SW_REMOTE = 1 << 9


class State(Enum):
    """The drive states of CiA 402."""

    NOT_READY_TO_SWITCH_ON = "not ready to switch on"
    SWITCH_ON_DISABLED = "switch on disabled"
    READY_TO_SWITCH_ON = "ready to switch on"
    SWITCHED_ON = "switched on"
    OPERATION_ENABLED = "operation enabled"
    QUICK_STOP_ACTIVE = "quick stop active"
    FAULT_REACTION_ACTIVE = "fault reaction active"
    FAULT = "fault"


class Command(Enum):
    """The device control commands of CiA 402."""

    SHUTDOWN = "shutdown"
    SWITCH_ON = "switch on"
    DISABLE_VOLTAGE = "disable voltage"
    QUICK_STOP = "quick stop"
    DISABLE_OPERATION = "disable operation"
    ENABLE_OPERATION = "enable operation"
    FAULT_RESET = "fault reset"


CONTROLWORD: dict[Command, int] = {
    Command.SHUTDOWN: CW_QUICK_STOP | CW_ENABLE_VOLTAGE,  # 0x06
    Command.SWITCH_ON: CW_QUICK_STOP | CW_ENABLE_VOLTAGE | CW_SWITCH_ON,  # 0x07
    Command.DISABLE_VOLTAGE: 0x00,
    Command.QUICK_STOP: CW_ENABLE_VOLTAGE,  # 0x02
    Command.DISABLE_OPERATION: CW_QUICK_STOP | CW_ENABLE_VOLTAGE | CW_SWITCH_ON,  # 0x07
    Command.ENABLE_OPERATION: CW_ENABLE_OPERATION
    | CW_QUICK_STOP
    | CW_ENABLE_VOLTAGE
    | CW_SWITCH_ON,  # 0x0F
    Command.FAULT_RESET: CW_FAULT_RESET,  # 0x80
}
"""The controlword a host sends for each command."""

# Statusword patterns: (mask, value) per state, as the standard decodes them.
_PATTERN: dict[State, tuple[int, int]] = {
    State.NOT_READY_TO_SWITCH_ON: (0x4F, 0x00),
    State.SWITCH_ON_DISABLED: (0x4F, 0x40),
    State.READY_TO_SWITCH_ON: (0x6F, 0x21),
    State.SWITCHED_ON: (0x6F, 0x23),
    State.OPERATION_ENABLED: (0x6F, 0x27),
    State.QUICK_STOP_ACTIVE: (0x6F, 0x07),
    State.FAULT_REACTION_ACTIVE: (0x4F, 0x0F),
    State.FAULT: (0x4F, 0x08),
}

# (from, command) -> (to, CiA 402 transition number).
_TRANSITIONS: dict[tuple[State, Command], tuple[State, int]] = {
    (State.SWITCH_ON_DISABLED, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 2),
    (State.READY_TO_SWITCH_ON, Command.SWITCH_ON): (State.SWITCHED_ON, 3),
    (State.SWITCHED_ON, Command.ENABLE_OPERATION): (State.OPERATION_ENABLED, 4),
    (State.OPERATION_ENABLED, Command.DISABLE_OPERATION): (State.SWITCHED_ON, 5),
    (State.SWITCHED_ON, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 6),
    (State.READY_TO_SWITCH_ON, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 7),
    (State.READY_TO_SWITCH_ON, Command.QUICK_STOP): (State.SWITCH_ON_DISABLED, 7),
    (State.OPERATION_ENABLED, Command.SHUTDOWN): (State.READY_TO_SWITCH_ON, 8),
    (State.OPERATION_ENABLED, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 9),
    (State.SWITCHED_ON, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 10),
    (State.SWITCHED_ON, Command.QUICK_STOP): (State.SWITCH_ON_DISABLED, 10),
    (State.OPERATION_ENABLED, Command.QUICK_STOP): (State.QUICK_STOP_ACTIVE, 11),
    (State.QUICK_STOP_ACTIVE, Command.DISABLE_VOLTAGE): (State.SWITCH_ON_DISABLED, 12),
    (State.QUICK_STOP_ACTIVE, Command.ENABLE_OPERATION): (State.OPERATION_ENABLED, 16),
    (State.FAULT, Command.FAULT_RESET): (State.SWITCH_ON_DISABLED, 15),
}


class ErrorCode(IntEnum):
    """Error codes (0x603F, the CiA 301 emergency code classes) this device reports."""

    NONE = 0x0000
    CURRENT = 0x2310  # continuous over-current
    VOLTAGE = 0x3210  # DC link over-voltage
    TEMPERATURE = 0x4310  # excess temperature of the drive
    SENSOR = 0x7300  # encoder or load cell
    COMMUNICATION = 0x8130  # the drive's own watchdog: no force frame in time
    STATE = 0x8611  # the mechanism left its range (speed, non-finite state)


ERROR_TEXT = {
    ErrorCode.NONE: "no error",
    ErrorCode.CURRENT: "continuous over-current",
    ErrorCode.VOLTAGE: "DC link over-voltage",
    ErrorCode.TEMPERATURE: "excess temperature of the drive",
    ErrorCode.SENSOR: "encoder or load cell fault",
    ErrorCode.COMMUNICATION: "drive watchdog: no force frame in time",
    ErrorCode.STATE: "mechanism out of range",
}


def error_text(code: int) -> str:
    """``"0x8130 drive watchdog: ..."``: the code and what it means (or that it is unknown)."""
    try:
        return f"0x{code:04X} {ERROR_TEXT[ErrorCode(code)]}"
    except ValueError:
        return f"0x{code:04X} (an error code this driver does not know)"


def command_of(controlword: int, previous: int) -> Command | None:
    """The command a controlword gives after ``previous`` (None: no command of CiA 402).

    Fault reset acts on the rising edge of bit 7; the other commands are decoded from bits 0-3
    as the standard's table does (``x`` bits ignored).
    """
    if controlword & CW_FAULT_RESET:
        return Command.FAULT_RESET if not previous & CW_FAULT_RESET else None
    if not controlword & CW_ENABLE_VOLTAGE:
        return Command.DISABLE_VOLTAGE
    if not controlword & CW_QUICK_STOP:
        return Command.QUICK_STOP
    if not controlword & CW_SWITCH_ON:
        return Command.SHUTDOWN
    if controlword & CW_ENABLE_OPERATION:
        return Command.ENABLE_OPERATION
    # 0x07 is "switch on" from READY_TO_SWITCH_ON and "disable operation" from
    # OPERATION_ENABLED: one bit pattern, the state tells them apart (StateMachine.apply).
    return Command.SWITCH_ON


def statusword_of(state: State, warning: bool = False) -> int:
    """The statusword the device reports in ``state`` (voltage enabled and remote set)."""
    value = _PATTERN[state][1]
    if state in (State.READY_TO_SWITCH_ON, State.SWITCHED_ON, State.OPERATION_ENABLED):
        value |= SW_VOLTAGE_ENABLED
    return value | SW_REMOTE | (SW_WARNING if warning else 0)


def state_of(statusword: int) -> State:
    """The state a statusword reports.

    :raises ValueError: the bits match no state of CiA 402.
    """
    for state, (mask, value) in _PATTERN.items():
        if statusword & mask == value:
            return state
    raise ValueError(f"statusword 0x{statusword:04X} matches no CiA 402 state")


class StateMachine:
    """The device's CiA 402 state machine: it starts in SWITCH_ON_DISABLED (transitions 0 and 1
    are the device's own start-up) with no error."""

    def __init__(self) -> None:
        self.state = State.SWITCH_ON_DISABLED
        self.error_code = ErrorCode.NONE.value
        self.refused = 0  # controlwords that named no transition from the state they met
        self.last_transition = 1
        self._previous = CONTROLWORD[Command.DISABLE_VOLTAGE]

    @property
    def statusword(self) -> int:
        """The statusword of the current state."""
        return statusword_of(self.state)

    @property
    def enabled(self) -> bool:
        """True in OPERATION_ENABLED: the only state in which the drive applies a force."""
        return self.state is State.OPERATION_ENABLED

    def apply(self, controlword: int) -> bool:
        """Take a controlword; True when it made a transition, False when it was refused."""
        command = command_of(controlword, self._previous)
        self._previous = controlword
        if command is Command.SWITCH_ON and self.state is State.OPERATION_ENABLED:
            command = Command.DISABLE_OPERATION
        found = None if command is None else _TRANSITIONS.get((self.state, command))
        if found is None:
            self.refused += 1
            return False
        self.state, self.last_transition = found
        if self.state is State.SWITCH_ON_DISABLED:
            self.error_code = ErrorCode.NONE.value
        return True

    def fault(self, code: int) -> None:
        """Enter FAULT with ``code`` (transitions 13 and 14; the force is 0 N from here on).

        A second fault while in FAULT keeps the first code: the cause that stopped the drive is
        the one to report.
        """
        if self.state in (State.FAULT, State.FAULT_REACTION_ACTIVE):
            return
        self.state = State.FAULT
        self.error_code = code
        self.last_transition = 14
