"""Hardware semantics of the emulated actuator: what the rig's drive does with a force command.

Plain Python (no rclpy), shared by the plant node, the offline lockstep loop and the tests, so the
emulator and a rig driver can be held to one written behaviour (docs/contract.md):

* a non-finite command (NaN, ±inf) is rejected and counted, never applied;
* a command beyond the force limit is clamped to ±limit and counted;
* the applied force is held constant between commands (zero-order hold);
* while active, no fresh command within ``command_timeout`` → the force drops to 0 N and a
  command-timeout fault is latched; only :meth:`ActuatorGuard.clear_fault` restores actuation;
* a state fault (non-finite or out-of-range state) is latched the same way;
* while inactive (lifecycle), commands are ignored and the force is 0 N.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum


class Fault(IntEnum):
    """Latched faults; values equal the ``FAULT_*`` constants of slidercrank_msgs/PlantStatus."""

    NONE = 0
    COMMAND_TIMEOUT = 1
    STATE_OUT_OF_RANGE = 2
    NON_FINITE_STATE = 3
    DEVICE = 4  # the device failed (raised, returned a bad reading, reported a fault)
    SECOND_COMMANDER = 5  # commands from two live commanders interleave


class CommandOutcome(IntEnum):
    """What happened to one received command."""

    APPLIED = 0
    CLAMPED = 1
    REJECTED = 2
    IGNORED = 3  # inactive, or a fault is latched


@dataclass(frozen=True, slots=True)
class ActuatorLimits:
    """Limits of the actuator drive.

    :param force_limit: largest force magnitude the actuator applies [N].
    :param command_timeout: longest time without a fresh command before the watchdog trips [s].
    """

    force_limit: float
    command_timeout: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.force_limit) and self.force_limit >= 0.0):
            raise ValueError(f"force_limit = {self.force_limit!r} N must be finite and >= 0 N")
        if not (math.isfinite(self.command_timeout) and self.command_timeout > 0.0):
            raise ValueError(
                f"command_timeout = {self.command_timeout!r} s must be finite and > 0 s"
            )


@dataclass(slots=True)
class GuardCounters:
    """Totals since start [-]."""

    received: int = 0
    rejected: int = 0
    clamped: int = 0
    ignored: int = 0
    timeouts: int = 0


class ActuatorGuard:
    """Zero-order hold of the commanded force with clamp, rejection, watchdog and latched faults.

    Times are on the plant's clock (simulated time in lockstep, monotonic wall time in realtime).
    """

    def __init__(self, limits: ActuatorLimits) -> None:
        self.limits = limits
        self.counters = GuardCounters()
        self.fault = Fault.NONE
        self.fault_message = ""
        self.active = False
        self._held = 0.0
        self._commanded = 0.0
        self._last_fresh: float | None = None

    @property
    def commanded_force(self) -> float:
        """The last valid (finite, possibly clamped) command [N]."""
        return self._commanded

    def set_active(self, active: bool, now: float) -> None:
        """Enter or leave the active lifecycle state; the watchdog restarts at ``now``."""
        self.active = active
        self._held = 0.0
        self._last_fresh = now if active else None

    def command(self, force: float, now: float, answered_age: float = 0.0) -> CommandOutcome:
        """Take one command received at ``now`` and return what was done with it.

        :param force: commanded force [N].
        :param now: plant time of reception [s].
        :param answered_age: age of the sample the command answers, ``now`` minus that sample's
            time [s]; a command answering a future sample (< 0) or one older than the command
            timeout is stale and rejected like a non-finite one.
        """
        # Once per sample in the plant's loop and the offline loop: locals, no min/max calls.
        counters, limits = self.counters, self.limits
        counters.received += 1
        stale = not (0.0 <= answered_age <= limits.command_timeout)
        if not math.isfinite(force) or stale:
            counters.rejected += 1
            return CommandOutcome.REJECTED
        limit = limits.force_limit
        # min(max(force, -limit), limit), signed zeros included.
        clamped = limit if force > limit else (-limit if force < -limit else force)
        if clamped != force:
            counters.clamped += 1
            outcome = CommandOutcome.CLAMPED
        else:
            outcome = CommandOutcome.APPLIED
        self._commanded = clamped
        if not self.active or self.fault is not Fault.NONE:
            counters.ignored += 1
            return CommandOutcome.IGNORED
        self._held = clamped
        self._last_fresh = now
        return outcome

    def force_at(self, now: float) -> float:
        """The force to apply over the step that starts at ``now`` [N] (runs the watchdog)."""
        if not self.active or self.fault is not Fault.NONE:
            return 0.0
        assert self._last_fresh is not None
        if now - self._last_fresh > self.limits.command_timeout:
            self.counters.timeouts += 1
            self.latch(
                Fault.COMMAND_TIMEOUT,
                f"no command for {now - self._last_fresh:.4f} s "
                f"(command_timeout {self.limits.command_timeout:g} s); force set to 0 N",
            )
            return 0.0
        return self._held

    def excuse(self, duration: float) -> None:
        """Do not count ``duration`` [s] against the commander (the plant itself was stalled)."""
        if self._last_fresh is not None and duration > 0.0:
            self._last_fresh += duration

    def latch(self, fault: Fault, message: str) -> None:
        """Latch ``fault`` (the first one wins) and drop the force to 0 N."""
        if self.fault is Fault.NONE:
            self.fault = fault
            self.fault_message = message
        self._held = 0.0

    def clear_fault(self, now: float) -> Fault:
        """Clear the latched fault; the watchdog restarts at ``now``. Returns the cleared fault."""
        cleared = self.fault
        self.fault = Fault.NONE
        self.fault_message = ""
        self._held = 0.0
        if self.active:
            self._last_fresh = now
        return cleared
