"""``slidercrank-rig-driver``: the example rig driver, the kit plus a CiA 402 drive on UDP.

This module is what a lab writes (with, unless the drive's vendor ships one, a client of the
drive's protocol: :mod:`.client`). The kit (:mod:`slidercrank_driver`) does the contract; this
maps its lifecycle onto the drive's states (configure: SWITCHED_ON, activate: OPERATION_ENABLED)
and the drive's failures onto latched faults (docs/rig-example.md has the table). An I/O
timeout or a lost link is raised once, naming it; then every call fails at once with the same
message (a dead link must not cost the loop a timeout per period) until a new configure.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

from slidercrank_driver.contract_params import DriverParams
from slidercrank_driver.device import Device, DeviceError
from slidercrank_driver.main import run_driver
from slidercrank_interface.table import check_fields, field_meta
from slidercrank_rig_example import client as cl

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class RigParams:
    """The example driver's own parameters (declared beside the kit's, no prefix)."""

    device_host: str = field(default="127.0.0.1", metadata=field_meta("the drive's address"))
    device_port: int = field(default=47402, metadata=field_meta("its UDP port", "", 1, 65535))
    io_timeout: float = field(
        default=0.1,
        metadata=field_meta("longest wait for the drive's answer or sample", "s", 1e-3, 10.0),
    )
    # The rig's geometry, for those who check the encoders against it (the conformance suite).
    r: float = field(default=0.0221, metadata=field_meta("crank radius", "m", 1e-3, 1.0))
    l: float = field(default=0.127, metadata=field_meta("connecting rod length", "m", 1e-3, 1.0))

    def __post_init__(self) -> None:
        check_fields(self)


class RigDevice(Device):
    """The example drive (``slidercrank-rig-device``) as the kit's device."""

    supports_lockstep = True  # the example device can be paced (its clock_mode lockstep)
    hardware_id = "slidercrank-rig-example CiA 402 drive on UDP"

    def __init__(self, driver: DriverParams, rig: RigParams) -> None:
        self.driver = driver
        self.client = cl.DeviceClient(rig.device_host, rig.device_port, rig.io_timeout)
        self._broken: str | None = None
        self._enabled = False

    def open(self) -> None:
        self._broken = None
        try:
            self._call(self.client.open)
        except DeviceError:
            if self.client.fault() is None:
                raise
            self._call(self.client.fault_reset)  # configure starts a drive from scratch
        hello = self.client.hello
        assert hello is not None  # the answer to CONNECT, taken before any fault
        mode = "lockstep" if hello.lockstep else "realtime"
        if mode != self.driver.clock_mode or hello.period_ns != self.driver.period_ns:
            self.client.close()
            raise DeviceError(
                f"the drive at {self.client.where} runs {mode} with a period of "
                f"{hello.period_ns} ns; the driver's clock_mode is {self.driver.clock_mode} "
                f"with {self.driver.period_ns} ns"
            )

    def close(self) -> None:
        self.client.close()

    def enable(self) -> None:
        self._call(self.client.enable)
        self._enabled = True

    def disable(self) -> None:
        self._enabled = False
        if self.client.fault() is None:
            self._call(self.client.disable)

    def write(self, force: float) -> None:
        self._call(self.client.write_force, force)

    def read(self, period_ns: int) -> tuple[float, ...]:
        # Realtime: the newest sample, no wait (a wait would tie the kit's loop to the drive's
        # clock); read(0): the next one the drive sends.
        frame = self._call(self.client.read if period_ns else self.client.read_now)
        return frame[1:8]  # theta ... force: the kit's READING_FIELDS order

    def reset(self, theta0: float, theta_dot0: float) -> bool:
        self._call(self.client.reset, theta0, theta_dot0)  # a refusal raises, naming the reason
        return True

    def fault(self) -> str | None:
        return self.client.fault()

    def clear_fault(self) -> str | None:
        # CiA 402 fault reset (FAULT -> SWITCHED_ON), enabled again if it was; a lost link stays.
        if self.client.fault() is not None:
            self._call(self.client.fault_reset)
            if self._enabled:
                self._call(self.client.enable)
        return None

    def _call(self, method: Callable[..., T], *args: object) -> T:
        if self._broken is not None:
            raise DeviceError(self._broken)
        try:
            return method(*args)
        except (cl.DeviceTimeoutError, cl.DeviceConnectionError) as exc:
            self._broken = str(exc)
            raise DeviceError(self._broken) from exc
        except cl.DeviceError as exc:
            raise DeviceError(str(exc)) from exc


def main(args: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-rig-driver``."""
    return run_driver(
        RigDevice,
        (DriverParams, RigParams),
        "slidercrank-rig-driver",
        "The example rig driver: the driver kit and a CiA 402 drive on UDP.",
        args,
    )


if __name__ == "__main__":
    sys.exit(main())
