"""The plant node: the slider-crank emulator, i.e. the driver kit with the emulated device.

Everything of docs/contract.md is the kit's (:mod:`slidercrank_driver.node`: lifecycle, topics,
stamps, guard, watchdog, status, clocks); the mechanism is
:class:`~slidercrank_plant.emulated.EmulatedDevice`. A rig's driver is the same kit with its own
device (docs/rig-driver.md).
"""

from __future__ import annotations

import sys

from slidercrank_driver.main import clock_mode_of as driver_clock_mode_of
from slidercrank_driver.main import run_driver
from slidercrank_driver.node import DriverNode
from slidercrank_plant.emulated import TABLES, EmulatedDevice

DESCRIPTION = "The slider-crank emulator (1 kHz plant node, docs/contract.md)."


class PlantNode(DriverNode):
    """The emulator as a node (tests, composition); ``slidercrank-plant`` runs it via
    :func:`main`.

    :param own_process: see :class:`~slidercrank_driver.node.DriverNode`.
    :param kwargs: passed on to the node (``context``, ``parameter_overrides`` ...).
    """

    def __init__(self, *, own_process: bool = False, **kwargs: object) -> None:
        super().__init__(EmulatedDevice, TABLES, own_process=own_process, **kwargs)


def clock_mode_of(argv: list[str]) -> str:
    """The ``clock_mode`` the plant started with ``argv`` will take, read before ``rclpy.init``
    (:func:`slidercrank_driver.main.clock_mode_of`)."""
    return driver_clock_mode_of(argv, TABLES)


def main(args: list[str] | None = None) -> int:
    """Run the emulator until Ctrl-C / SIGTERM; exit 1 on invalid parameters."""
    return run_driver(EmulatedDevice, TABLES, "slidercrank-plant", DESCRIPTION, args)


if __name__ == "__main__":
    sys.exit(main())
