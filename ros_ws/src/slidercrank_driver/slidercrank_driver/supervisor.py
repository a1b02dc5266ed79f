"""The device behind the guard, without ROS: one step, the device's failures and stalls.

:meth:`DeviceSupervisor.step` is the one guard-then-device step of the project: the driver's
loop thread calls it at every sample instant and the offline lockstep loop
(:func:`slidercrank_analysis.lockstep.run_lockstep_offline`) calls it for the emulated device,
so both apply the same force to the same device code.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from slidercrank_driver.device import Device, DeviceError, check_reading
from slidercrank_interface.hardware import ActuatorGuard, Fault
from slidercrank_interface.sample import Sample

SECOND_COMMANDER_MIN = 2
"""Commands whose sender sequence did not rise, within one status window, that make two
publishers of the command topic two live commanders (a restarted commander gives one)."""


class DeviceSupervisor:
    """Calls the device, turns its failures into latched faults and counts its stalls.

    :param device: the driver's device.
    :param guard: the actuator guard (its latched fault holds 0 N).
    :param period_ns: the sample period [ns]: a device call longer than this is a stall.
    :param max_speed: the crank speed's physical range [rad/s] (beyond: a state fault).
    :param timed: count device stalls (the driver's loop); the offline loop has no wall clock
        to keep and skips the two clock reads per step.
    """

    def __init__(
        self,
        device: Device,
        guard: ActuatorGuard,
        period_ns: int,
        max_speed: float,
        timed: bool = True,
    ) -> None:
        self.device = device
        self.guard = guard
        self.period_ns = period_ns
        self.max_speed = max_speed
        self.timed = timed
        # A device without a fault register of its own is not asked every step.
        self._asks_fault = type(device).fault is not Device.fault
        self.device_stalls = 0
        """Device steps (write + read) that took longer than one period."""
        self.last: Sample | None = None
        """The last valid reading (what is published again when a read fails)."""

    def call(self, what: str, method: Callable[..., Any], *args: Any) -> str | None:
        """Call a lifecycle method of the device (open, enable, disable, close, reset).

        :returns: None when it returned, else the failure, naming the method and the cause.
        """
        try:
            method(*args)
        except Exception as exc:  # a device's bug is a refusal with its cause, never a crash
            return _failure(what, exc)
        return None

    def first(self) -> Sample:
        """The reading now, without a step (sample 0); a failure latches a device fault and
        sample 0 is all zeros."""
        sample: Sample | str
        try:
            sample = check_reading(self.device.read(0))
        except Exception as exc:
            sample = _failure("read(0)", exc)
            self._latch(exc, sample)
        else:
            if isinstance(sample, str):
                self.guard.latch(Fault.DEVICE, f"device: {sample}; force set to 0 N")
        if isinstance(sample, str):
            sample = Sample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        self.last = sample
        return sample

    def step(self, now: float, k: int) -> Sample:
        """Write the guarded force for the step starting at plant time ``now`` [s], read the
        sample at its end (index ``k``) and check it; the sample to publish.

        A failing device call latches a fault naming it and the last valid reading is published
        again with 0 N; a reading beyond ``max_speed`` latches a state fault.
        """
        force = self.guard.force_at(now)
        device = self.device
        started = time.monotonic() if self.timed else 0.0
        sample: Sample | str | None = None
        try:
            device.write(force)
        except Exception as exc:
            self._latch(exc, f"step {k}: {_failure('write', exc)}")
        else:
            try:
                sample = check_reading(device.read(self.period_ns))
            except Exception as exc:
                self._latch(exc, f"step {k}: {_failure('read', exc)}")
        if self.timed and time.monotonic() - started > self.period_ns * 1e-9:
            self.device_stalls += 1
        if isinstance(sample, str):
            self.guard.latch(Fault.DEVICE, f"device: step {k}: {sample}; force set to 0 N")
            sample = None
        if sample is None:
            assert self.last is not None
            return dataclasses.replace(self.last, force=0.0)
        if self._asks_fault:
            try:
                problem = device.fault()
            except Exception as exc:
                problem = _failure("fault()", exc)
            if problem is not None:
                self.guard.latch(Fault.DEVICE, f"device fault: {problem}; force set to 0 N")
        if abs(sample.theta_dot) > self.max_speed:
            self.guard.latch(
                Fault.STATE_OUT_OF_RANGE,
                f"crank speed {sample.theta_dot:.1f} rad/s beyond max_speed "
                f"{self.max_speed:g} rad/s; actuation stopped",
            )
        self.last = sample
        return sample

    def _latch(self, exc: BaseException, message: str) -> None:
        fault = exc.fault if isinstance(exc, DeviceError) else Fault.DEVICE
        self.guard.latch(fault, f"{message}; force set to 0 N")


def _failure(what: str, exc: BaseException) -> str:
    if isinstance(exc, DeviceError):
        return f"device {what}: {exc}"
    return f"device {what} raised {type(exc).__name__}: {exc}"


def second_commander(publishers: int, interleaved: int) -> bool:
    """Whether the command topic has two live commanders: more than one publisher and, within
    one status window, at least :data:`SECOND_COMMANDER_MIN` commands whose sequence did not rise.

    A killed commander stays a publisher until its lease runs out and a restarted one starts
    its sequence at 0 once; only two live senders interleave their sequences again and again.
    """
    return publishers >= 2 and interleaved >= SECOND_COMMANDER_MIN
