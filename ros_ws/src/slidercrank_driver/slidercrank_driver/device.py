"""The device protocol: what a rig driver writes; the kit (:mod:`slidercrank_driver.node`) does
the rest of docs/contract.md (lifecycle, topics and QoS, stamps, guard, watchdog, status, clocks).

A device is a few methods called by the kit, always from one thread at a time::

    open()            on_configure: connect, bring the drive to "ready" (no force)
    enable()          on_activate: drive operation enabled (force follows write())
    write(force)      the guarded force to apply from now on (zero-order hold) [N]
    read(period_ns)   the reading at the end of the period that just passed
    disable()         on_deactivate: drive disabled (0 N)
    close()           on_cleanup / shutdown: disconnect; never raises
    reset(θ0, θ̇0)     optional: put the mechanism in a state (False: refused)
    fault()           optional: a device-side fault to latch (None: healthy)

Every sample period the kit calls ``write(guard force)`` and then ``read(period_ns)``; an
emulated device integrates one step with the force written, a real one returns what its sensors
say now. ``read(0)`` is the reading now without advancing (sample 0, after a reset).

Bad devices: a method that raises (:class:`DeviceError` for a cause the device names, any other
exception for a bug) or a reading that is not finite or not of :data:`READING_FIELDS` latches a
fault naming the cause and holds 0 N; the loop goes on publishing. A call that blocks longer than
a period is counted as a stall (status, /diagnostics) and not charged to the commander.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar

from slidercrank_interface.hardware import Fault
from slidercrank_interface.sample import Sample

READING_FIELDS = ("theta", "theta_dot", "x_p", "v_p", "rod_load_x", "rod_load_y", "force")
"""A reading's values in order, SI units, REP-103 axes (:class:`~slidercrank_interface.sample.
Sample`): crank angle [rad] (0 at TDC, unwrapped), crank speed [rad/s], piston position [m] and
velocity [m/s], rod load on the piston pin along x and y [N], force applied over the period [N]."""

Reading = Sample | Sequence[float]
"""What :meth:`Device.read` returns: a :class:`Sample` (its ``t`` is ignored: the kit stamps on
its own grid) or a sequence of the 7 values of :data:`READING_FIELDS`."""


class DeviceError(Exception):
    """A device-side failure with a cause the device names (timeout, lost link, drive fault).

    The kit latches ``fault`` with ``str(error)`` as the fault message and holds 0 N.

    :param message: the cause, one line, e.g. ``"drive: no reply within 2 ms (read)"``.
    :param fault: the fault to latch; ``Fault.DEVICE`` unless the device knows better
        (the emulator latches ``NON_FINITE_STATE`` when its integrator fails).
    """

    def __init__(self, message: str, fault: Fault = Fault.DEVICE) -> None:
        super().__init__(message)
        self.fault = fault


class Device(ABC):
    """Base of a rig's device: subclass it and implement :meth:`open`, :meth:`close`,
    :meth:`read` and :meth:`write`; the others have defaults.

    The kit builds the device with the validated parameter tables of the driver
    (:func:`slidercrank_driver.main.run_driver`: the kit's table first, then the device's own),
    calls :meth:`open` on configure and never calls two methods at once.
    """

    supports_lockstep: ClassVar[bool] = False
    """The device can be paced by the kit (simulated time, ``clock_mode: lockstep``): an emulated
    device can, a real rig cannot (the kit refuses lockstep with a message otherwise)."""

    hardware_id: ClassVar[str] = "slidercrank-device"
    """The ``hardware_id`` of the driver's /diagnostics status (a model or serial number)."""

    @abstractmethod
    def open(self) -> None:
        """Connect and bring the drive to "ready" with no force (lifecycle *configure*).

        :raises DeviceError: the device cannot be reached or readied (configure fails).
        """

    @abstractmethod
    def close(self) -> None:
        """Disconnect (lifecycle *cleanup* / shutdown). Must not raise; called after a fault too."""

    def enable(self) -> None:  # noqa: B027 (optional: a drive without an enable step)
        """Enable drive operation: the force follows :meth:`write` (lifecycle *activate*).

        :raises DeviceError: the drive refused (activate fails).
        """

    def disable(self) -> None:  # noqa: B027 (optional)
        """Disable drive operation, 0 N (lifecycle *deactivate*, shutdown, before close)."""

    @abstractmethod
    def read(self, period_ns: int) -> Reading:
        """The reading at the end of the period of ``period_ns`` that just passed [ns].

        An emulated device advances one step with the force last written; a real device
        returns its sensors' latest values. ``period_ns = 0``: the reading now, no step.

        :raises DeviceError: no valid reading (timeout, lost link, device fault).
        """

    @abstractmethod
    def write(self, force: float) -> None:
        """Apply ``force`` [N] from now on (finite, within the force limit: already guarded).

        :raises DeviceError: the force could not be sent.
        """

    def reset(self, theta0: float, theta_dot0: float) -> bool:
        """Put the mechanism at (``theta0`` [rad], ``theta_dot0`` [rad/s]) (the ``reset``
        service; values already checked against the limits). A real rig refuses (default).

        :returns: whether it was done.
        """
        return False

    def fault(self) -> str | None:
        """A device-side fault to latch now (e.g. the drive's fault register), else None.

        Called once per sample after :meth:`read`; keep it cheap (a flag the reads set).
        """
        return None

    def clear_fault(self) -> str | None:
        """Clear the device's own fault; called by the ``clear_fault`` service while the kit holds a
        latched fault, before the kit clears it (a CiA 402 drive: fault reset, then enabled again
        if it was). Never called with two device calls at once.

        :returns: None when the device is ready to drive again (the kit then clears its fault);
            else why not — the kit keeps the fault latched and answers with this reason.
        """
        return None


def check_reading(reading: object) -> Sample | str:
    """The reading as a :class:`Sample` (``t`` = 0), or why it is not one (for the fault).

    :param reading: what :meth:`Device.read` returned.
    """
    if isinstance(reading, Sample):
        # The hot path (every sample of the emulator): one sum is finite iff every term is.
        try:
            total = (
                reading.theta
                + reading.theta_dot
                + reading.x_p
                + reading.v_p
                + reading.rod_load_x
                + reading.rod_load_y
                + reading.force
            )
            if total - total == 0.0:
                return reading
        except TypeError:
            pass  # a field that is no number: named below
        values: tuple[float, ...] = (
            reading.theta,
            reading.theta_dot,
            reading.x_p,
            reading.v_p,
            reading.rod_load_x,
            reading.rod_load_y,
            reading.force,
        )
    else:
        try:
            values = tuple(reading)
        except TypeError:
            return (
                f"read() returned {type(reading).__name__}, not a Sample or a sequence of "
                f"{len(READING_FIELDS)} floats ({', '.join(READING_FIELDS)})"
            )
        if len(values) != len(READING_FIELDS):
            return (
                f"read() returned {len(values)} values, expected {len(READING_FIELDS)} "
                f"({', '.join(READING_FIELDS)})"
            )
    for name, value in zip(READING_FIELDS, values, strict=True):
        if not isinstance(value, float | int) or isinstance(value, bool):
            return f"read() returned {name} = {value!r}, not a number"
        if not math.isfinite(value):
            return f"read() returned {name} = {value!r}, not finite"
    if isinstance(reading, Sample):
        return reading
    return Sample(0.0, *(float(v) for v in values))
