"""The plant core: the mechanism stepped at a fixed rate with a zero-order-hold force.

The ROS node, the offline loops and the tests all drive this one object; its step is the
compiled RK6 step with the pin state (:func:`~slidercrank_model.integrator.make_compiled_stepper`,
bit-for-bit equal to the readable Python reference)::

    plant = PlantCore(PlantParams(), theta0=math.radians(10.0))
    sample = plant.sample()            # t = 0
    for _ in range(n):
        sample = plant.step(force)     # force held over [t, t + dt], sample at t + dt

Exactly deterministic: the same parameters, initial state and force sequence give bit-identical
samples (no wall clock, no unseeded randomness, time counted as k·dt).
"""

from __future__ import annotations

import math

from slidercrank_interface.sample import Sample
from slidercrank_model import dynamics
from slidercrank_model.imperfection import Imperfection, ImperfectionParams
from slidercrank_model.integrator import make_compiled_stepper
from slidercrank_model.physical_params import PlantParams


class PlantCore:
    """Slider crank of Table 1 integrated with fixed steps of ``dt`` [s].

    :param params: mechanism parameters.
    :param theta0: initial crank angle [rad] (0 = TDC).
    :param theta_dot0: initial crank angular velocity [rad/s].
    :param dt: step [s]; 1 ms is the rate the accuracy requirements are stated for.
    :param imperfection: optional sensor/actuator imperfection model (``None``: perfect
        sensors and actuator).
    :param step_ns: if given, sample k is stamped k·``step_ns``/1e9 [s] (integer nanoseconds,
        the time a graph message carries, as a lockstep controller sees it) instead of k·dt;
        the step itself is still ``dt``.
    """

    def __init__(
        self,
        params: PlantParams,
        theta0: float,
        theta_dot0: float = 0.0,
        dt: float = 1e-3,
        imperfection: ImperfectionParams | None = None,
        step_ns: int | None = None,
    ) -> None:
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f"dt = {dt!r} s must be a positive finite number")
        if step_ns is not None and not (isinstance(step_ns, int) and step_ns > 0):
            raise ValueError(f"step_ns = {step_ns!r} must be a positive integer")
        self.params = params
        self.dt = float(dt)
        # t_k = (k · scale) / div: k·dt / 1.0 (exact), or k·step_ns / 1e9 as a stamp converts.
        self._t_scale: float | int = self.dt if step_ns is None else step_ns
        self._t_div = 1.0 if step_ns is None else 1e9
        core = make_compiled_stepper(params, self.dt)
        self._advance = core.advance_sample  # step + pin state + Sample in one compiled call
        self._split = core.split
        self._pin_state = core.pin_state
        self._new_sample = core.sample
        self._imperfection = (
            None
            if imperfection is None or imperfection.is_perfect
            else Imperfection(imperfection, self.dt, make_sample=core.sample)
        )
        self.reset(theta0, theta_dot0)

    def reset(self, theta0: float, theta_dot0: float = 0.0) -> Sample:
        """Put the mechanism at (θ0 [rad], θ̇0 [rad/s]), t = 0, no force; return that sample."""
        if not (math.isfinite(theta0) and math.isfinite(theta_dot0)):
            raise ValueError(
                f"initial state theta0={theta0!r} rad, theta_dot0={theta_dot0!r} rad/s "
                "must be finite"
            )
        self._k = 0
        self._theta = float(theta0)
        self._theta_dot = float(theta_dot0)
        if self._imperfection is not None:
            self._imperfection.reset()
        alpha, gamma = self._split(self._theta, self._theta_dot)
        th, w, f = self._theta, self._theta_dot, 0.0
        true = self._new_sample(0.0, th, w, *self._pin_state(th, w, alpha + f * gamma, f), f)
        self._sample = true if self._imperfection is None else self._imperfection.measure(true)
        return self._sample

    def sample(self) -> Sample:
        """The sample at the current instant (as measured, if an imperfection model is set)."""
        return self._sample

    def step(self, force: float) -> Sample:
        """Apply ``force`` [N] on the slider (+x) over one step, advance, return the new sample.

        The returned sample's ``force`` is the force actually applied during the step (after
        the imperfection model's delay and lag, if any); its rod load is evaluated at the new
        state with that force still acting (the end of the held interval).

        :raises ValueError: ``force`` is not finite (the state is unchanged).
        :raises NonFiniteStateError: the state would become non-finite (state unchanged).
        """
        if not math.isfinite(force):
            raise ValueError(f"force = {force!r} N is not finite; not applied")
        imperfection = self._imperfection
        applied = float(force) if imperfection is None else imperfection.actuate(float(force))
        # The new state's sample at t = (k+1)·dt; its rod load with the applied force still acting
        # (the end of the held interval).
        t = ((self._k + 1) * self._t_scale) / self._t_div
        true = self._advance(self._theta, self._theta_dot, applied, t)
        self._k += 1
        self._theta = true.theta
        self._theta_dot = true.theta_dot
        self._sample = true if imperfection is None else imperfection.measure(true)
        return self._sample

    @property
    def t(self) -> float:
        """Time since the last reset [s], k·dt (k·step_ns/1e9 if ``step_ns`` was given)."""
        return (self._k * self._t_scale) / self._t_div

    @property
    def steps(self) -> int:
        """Steps taken since the last reset."""
        return self._k

    @property
    def theta(self) -> float:
        """True crank angle [rad] (unwrapped; not affected by the imperfection model's sensors)."""
        return self._theta

    @property
    def theta_dot(self) -> float:
        """True crank angular velocity [rad/s]."""
        return self._theta_dot

    def energy(self) -> float:
        """Mechanical energy T + V of the true state [J] (Eq. 1)."""
        return float(dynamics.energy(self._theta, self._theta_dot, self.params))
