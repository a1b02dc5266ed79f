"""What the example device does, without its socket: drive, encoders and load cell in one object.

The mechanism is the model's plant core (Eq. 2 integrated at 1 ms, :mod:`slidercrank_model.plant`);
around it the drive of a lab: the CiA 402 state machine (:mod:`.cia402`), a force applied only in
OPERATION_ENABLED and clamped at the drive's own limit, and the drive's watchdog: no force frame
for ``watchdog_timeout`` while enabled → FAULT 0x8130 and 0 N. It arms with the first force
frame after enable, as a fieldbus drive's process-data watchdog does (a host may enable the
drive some time before it streams set-points: the kit waits for its readers in between).
Times are integer nanoseconds on the device's clock (monotonic wall time in realtime, k·period
in lockstep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

from slidercrank_interface.realtime import DEFAULT_THREAD_PRIORITY, PRIORITY_MAX
from slidercrank_interface.table import check_fields, field_meta
from slidercrank_model.integrator import NonFiniteStateError
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_rig_example.cia402 import ErrorCode, State, StateMachine
from slidercrank_rig_example.protocol import SampleFrame, StatusWord

CLOCK_MODES = ("realtime", "lockstep")
THETA0_LIMIT = 1.0e6  # largest |θ0| a reset takes [rad]: beyond it a step no longer moves θ


class ResetRefusal(IntEnum):
    """Why a RESET was refused (the ACK's ``reason``; 0: done)."""

    NONE = 0
    FAULT = 1
    OUT_OF_RANGE = 2


RESET_REFUSAL_TEXT = {
    ResetRefusal.FAULT: "the drive is in FAULT (fault reset first)",
    ResetRefusal.OUT_OF_RANGE: f"not finite, |theta0| > {THETA0_LIMIT:g} rad or beyond max_speed",
}


WATCHDOG_MAX_S = 4.0  # HELLO carries the watchdog in ns as a u32: at most 4.29 s


@dataclass(frozen=True, slots=True)
class DeviceParams:
    """Parameters of the example device process, SI units."""

    host: str = field(default="127.0.0.1", metadata=field_meta("address the device listens on"))
    port: int = field(
        default=47402,
        metadata=field_meta("UDP port the device listens on (0: any free one)", "", 0, 65535),
    )
    clock_mode: str = field(
        default="realtime",
        metadata=field_meta(
            "realtime: own 1 kHz clock on absolute deadlines, samples streamed; lockstep: one "
            "step per force frame",
            choices=CLOCK_MODES,
        ),
    )
    rate_hz: float = field(
        default=1000.0, metadata=field_meta("sample rate of the device", "Hz", 10.0, 10000.0)
    )
    watchdog_timeout: float = field(
        default=0.5,
        metadata=field_meta(
            "the drive's watchdog: no force frame for this long while enabled -> FAULT, 0 N "
            "(0: off)",
            "s",
            0.0,
            WATCHDOG_MAX_S,
        ),
    )
    force_limit: float = field(
        default=10.0,
        metadata=field_meta("largest force the drive applies; beyond it clamps", "N", 0.0, 1000.0),
    )
    max_speed: float = field(
        default=500.0,
        metadata=field_meta("crank speed beyond which the drive faults", "rad/s", 0.0, 1.0e5),
    )
    rest_offset: float = field(
        default=0.05,
        metadata=field_meta("start angle: the resting angle plus this", "rad", -3.2, 3.2),
    )
    thread_priority: int = field(
        default=DEFAULT_THREAD_PRIORITY,
        metadata=field_meta(
            "SCHED_FIFO priority of the device loop (0: normal scheduling)", "", 0, PRIORITY_MAX
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def period_ns(self) -> int:
        """The sample period [ns]."""
        return round(1e9 / self.rate_hz)


class DeviceCore:
    """The device's behaviour: state machine, held force, watchdog, mechanism.

    :param params: the device's table.
    :param physics: the mechanism (Table 1 by default).
    """

    def __init__(self, params: DeviceParams, physics: PlantParams | None = None) -> None:
        self.params = params
        self.physics = physics or PlantParams()
        self.machine = StateMachine()
        self.plant = PlantCore(
            self.physics, rest_angle(self.physics) + params.rest_offset, dt=params.period_ns * 1e-9
        )
        self.k = 0  # samples since the device started (not reset by RESET)
        self._held = 0.0
        self._last_force_ns: int | None = None  # the last force frame while enabled [ns]
        self._watchdog_ns = round(params.watchdog_timeout * 1e9)
        self.forces_ignored = 0  # force frames outside OPERATION_ENABLED (or non-finite)

    def status(self) -> StatusWord:
        """The statusword and error code now."""
        return StatusWord(self.machine.statusword, self.machine.error_code)

    def controlword(self, controlword: int, now_ns: int) -> StatusWord:
        """Take a controlword (entering OPERATION_ENABLED starts the watchdog at ``now_ns``)."""
        was_enabled = self.machine.enabled
        self.machine.apply(controlword)
        if self.machine.enabled and not was_enabled:
            self._last_force_ns = None  # armed by the first force frame
        if not self.machine.enabled:
            self._held = 0.0
        return self.status()

    def force(self, force: float, now_ns: int) -> None:
        """Take a force set-point [N]: held (clamped) while enabled, else ignored and counted."""
        if not (self.machine.enabled and math.isfinite(force)):
            self.forces_ignored += 1
            return
        limit = self.params.force_limit
        self._held = min(max(force, -limit), limit)
        self._last_force_ns = now_ns

    def fault(self, code: int) -> None:
        """Enter FAULT with error ``code``; the force drops to 0 N."""
        self.machine.fault(code)
        self._held = 0.0

    def step(self, now_ns: int) -> SampleFrame:
        """Run the watchdog at ``now_ns``, then one period with the held force; the new sample."""
        m = self.machine
        last = self._last_force_ns
        if (
            m.enabled
            and self._watchdog_ns
            and last is not None
            and now_ns - last > self._watchdog_ns
        ):
            self.fault(ErrorCode.COMMUNICATION)
        try:
            s = self.plant.step(self._held if m.enabled else 0.0)
        except NonFiniteStateError:
            self.fault(ErrorCode.STATE)
        else:
            if abs(s.theta_dot) > self.params.max_speed:
                self.fault(ErrorCode.STATE)
        self.k += 1
        return self.sample()

    def sample(self) -> SampleFrame:
        """The current sample with the state it was taken in."""
        s = self.plant.sample()
        return SampleFrame(
            self.k,
            s.theta,
            s.theta_dot,
            s.x_p,
            s.v_p,
            s.rod_load_x,
            s.rod_load_y,
            s.force,
            self.machine.statusword,
            self.machine.error_code,
        )

    def reset(self, theta0: float, theta_dot0: float) -> ResetRefusal:
        """Put the mechanism at (θ0 [rad], θ̇0 [rad/s]) unless in FAULT or out of range."""
        if self.machine.state is State.FAULT:
            return ResetRefusal.FAULT
        finite = math.isfinite(theta0) and math.isfinite(theta_dot0)
        if not finite or abs(theta_dot0) > self.params.max_speed or abs(theta0) > THETA0_LIMIT:
            return ResetRefusal.OUT_OF_RANGE
        self.plant.reset(theta0, theta_dot0)
        return ResetRefusal.NONE
