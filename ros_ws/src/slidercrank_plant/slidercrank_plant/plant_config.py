"""The emulator's node table: the kit's table plus the start state of the emulated mechanism.

The physics parameters are :class:`slidercrank_model.physical_params.PlantParams` (Table 1) and the
imperfection model :class:`slidercrank_model.imperfection.ImperfectionParams`; what every driver
exposes (force limit, command timeout, rates, clocks) is the kit's
:class:`slidercrank_driver.contract_params.DriverParams`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from slidercrank_driver.contract_params import (
    CLOCK_MODES,
    THETA0_LIMIT,
    DriverParams,
    reset_refusal,
)
from slidercrank_interface.table import field_meta
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams

__all__ = ["CLOCK_MODES", "THETA0_LIMIT", "PlantNodeParams", "reset_refusal"]


@dataclass(frozen=True, slots=True)
class PlantNodeParams(DriverParams):
    """Parameters of the plant node (the kit's and the start state), SI units; validated once
    at construction."""

    start_from_rest: bool = field(
        default=True,
        metadata=field_meta("start at the resting angle plus rest_offset (true) or at theta0"),
    )
    rest_offset: float = field(
        default=0.05,
        metadata=field_meta("offset from the resting angle when start_from_rest", "rad", -3.2, 3.2),
    )
    theta0: float = field(
        default=1.5,
        metadata=field_meta(
            "initial crank angle when not start_from_rest (0 at TDC)",
            "rad",
            -THETA0_LIMIT,
            THETA0_LIMIT,
        ),
    )
    theta_dot0: float = field(
        default=0.0,
        metadata=field_meta("initial crank angular velocity", "rad/s", -1000.0, 1000.0),
    )

    def start_angle(self, plant: PlantParams) -> float:
        """The initial crank angle θ(0) [rad], the one start rule of the node and the offline loop:
        the resting angle plus ``rest_offset`` when ``start_from_rest``, else ``theta0``."""
        return rest_angle(plant) + self.rest_offset if self.start_from_rest else self.theta0
