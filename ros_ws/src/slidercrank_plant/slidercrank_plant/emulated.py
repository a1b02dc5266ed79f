"""The emulated device: the model's plant core behind the kit's Device protocol.

The slider-crank emulator is this device on the kit (:mod:`slidercrank_plant.plant_node`), and
the offline lockstep loop (:func:`slidercrank_analysis.lockstep.run_lockstep_offline`) steps the
same device through the same guard, so a lockstep graph run and the offline run agree bit for
bit. The physics and the imperfection model are :class:`slidercrank_model.plant.PlantCore`'s.
"""

from __future__ import annotations

from typing import ClassVar

from slidercrank_driver.device import Device, DeviceError
from slidercrank_interface.hardware import Fault
from slidercrank_interface.sample import Sample
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.integrator import NonFiniteStateError
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_plant.plant_config import PlantNodeParams

TABLES = (PlantParams, ImperfectionParams, PlantNodeParams)
"""The emulator's parameter tables, in the order :class:`EmulatedDevice` takes them."""


class EmulatedDevice(Device):
    """The mechanism of Table 1 integrated at the kit's rate, force held over each step.

    :param physics: the mechanism's parameters (Table 1).
    :param imperfection: the sensor and actuator imperfection model (all 0: perfect).
    :param node: the node's table (start state, rate).
    """

    supports_lockstep: ClassVar[bool] = True
    hardware_id: ClassVar[str] = "slidercrank-emulator"

    def __init__(
        self, physics: PlantParams, imperfection: ImperfectionParams, node: PlantNodeParams
    ) -> None:
        self.physics = physics
        self.imperfection = imperfection
        self.node = node
        self.core: PlantCore | None = None
        self._force = 0.0

    def open(self) -> None:
        """Build the core at the start state (θ0 from :meth:`PlantNodeParams.start_angle`)."""
        node = self.node
        self.core = PlantCore(
            self.physics,
            node.start_angle(self.physics),
            node.theta_dot0,
            dt=node.dt,
            imperfection=self.imperfection,
            # Sample k at k·period_ns/1e9 s, its stamp's time: the offline loop then hands the
            # controller the device's sample as it is (no re-stamped copy).
            step_ns=node.period_ns,
        )
        self._force = 0.0

    def close(self) -> None:
        """Nothing to disconnect: the core stays as it is (a new configure builds it again)."""

    def write(self, force: float) -> None:
        """Hold ``force`` [N] over the next step."""
        self._force = force

    def read(self, period_ns: int) -> Sample:
        """One step with the force written (``period_ns`` is the core's own step), or the
        current sample when ``period_ns`` is 0.

        :raises DeviceError: the state would become non-finite (``NON_FINITE_STATE``); the
            mechanism is then held still at its angle.
        """
        core = self.core
        assert core is not None, "read() before open()"
        if period_ns == 0:
            return core.sample()
        try:
            return core.step(self._force)
        except NonFiniteStateError as exc:
            # The core refused the step (state unchanged): hold still, actuation is stopped.
            theta = core.theta
            core.reset(theta, 0.0)
            raise DeviceError(
                f"non-finite state ({exc}); held at theta = {theta:.6f} rad with zero speed",
                Fault.NON_FINITE_STATE,
            ) from exc

    def reset(self, theta0: float, theta_dot0: float) -> bool:
        """Put the mechanism at (θ0 [rad], θ̇0 [rad/s]), no force."""
        assert self.core is not None
        self.core.reset(theta0, theta_dot0)
        self._force = 0.0
        return True
