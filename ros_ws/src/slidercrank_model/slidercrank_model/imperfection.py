"""Optional imperfection model of the emulated rig: sensor quantisation and noise, actuator lag and
transport delay ("rig" alone means the real rig, whose driver takes the plant's place).

Off by default (every field 0): :class:`ImperfectionParams` ``()`` changes nothing. Seeded, so a
run with imperfection is still exactly reproducible. Only what a controller *sees* and what the
actuator *applies* is affected; the mechanism itself is integrated exactly as without one.

Modelling choices (simple, stated so a controller test knows what it is up against):

- Encoders: θ_meas = q_θ · round((θ + n_θ)/q_θ), n_θ ~ N(0, σ_θ²); likewise x_p. θ̇ and v_p are
  passed through unchanged (a rig's velocity estimate is a driver matter, not modelled here).
- Load cell: Gaussian noise of σ_R on each of R_x and R_y.
- Actuator: the command goes through a transport delay of ``actuator_delay_steps`` samples
  (zeros before the first command), then a first-order lag τ dF/dt = u − F discretised exactly
  for a step input, F_k = F_{k−1} + (1 − e^(−dt/τ)) (u_k − F_{k−1}), and F_k is held over the
  step (the lag's variation within one 1 ms step is neglected).
- One draw of 4 standard normals per sample, in a fixed order, from numpy's PCG64 seeded with
  ``seed``; :meth:`Imperfection.reset` reseeds, so a reset run repeats a fresh run exactly. The
  normals are drawn :data:`NORMALS_BLOCK` samples at a time: numpy fills an array element by
  element from the one stream, so the values are those of one draw of 4 per sample.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from slidercrank_interface.sample import Sample
from slidercrank_interface.table import check_fields, field_meta


@dataclass(frozen=True, slots=True)
class ImperfectionParams:
    """Imperfection model parameters, SI units; all zero = perfect sensors and actuator."""

    seed: int = field(
        default=0, metadata=field_meta("seed of the noise generator", "", 0, 2**63 - 1)
    )
    theta_resolution: float = field(
        default=0.0,
        metadata=field_meta("crank encoder quantisation step (0 = off)", "rad", 0.0, 1.0),
    )
    theta_noise_std: float = field(
        default=0.0, metadata=field_meta("crank encoder Gaussian noise, std", "rad", 0.0, 1.0)
    )
    x_p_resolution: float = field(
        default=0.0,
        metadata=field_meta("piston encoder quantisation step (0 = off)", "m", 0.0, 0.1),
    )
    x_p_noise_std: float = field(
        default=0.0, metadata=field_meta("piston encoder Gaussian noise, std", "m", 0.0, 0.1)
    )
    rod_load_noise_std: float = field(
        default=0.0,
        metadata=field_meta("load cell Gaussian noise on each component, std", "N", 0.0, 1.0e4),
    )
    actuator_time_constant: float = field(
        default=0.0,
        metadata=field_meta("actuator first-order lag time constant (0 = off)", "s", 0.0, 10.0),
    )
    actuator_delay_steps: int = field(
        default=0,
        metadata=field_meta(
            "actuator transport delay in samples (1 sample = dt)", "samples", 0, 10_000
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def is_perfect(self) -> bool:
        """True when every imperfection is off."""
        return (
            self.theta_resolution == 0.0
            and self.theta_noise_std == 0.0
            and self.x_p_resolution == 0.0
            and self.x_p_noise_std == 0.0
            and self.rod_load_noise_std == 0.0
            and self.actuator_time_constant == 0.0
            and self.actuator_delay_steps == 0
        )


#: Samples' worth of standard normals drawn at once (one numpy call per block, not per sample).
NORMALS_BLOCK = 1024


def _quantise(value: float, step: float) -> float:
    # Round half up, not half to even: an encoder count boundary has no parity.
    return step * math.floor(value / step + 0.5) if step > 0.0 else value


class Imperfection:
    """Stateful imperfection model for a plant sampled every ``dt`` [s]."""

    def __init__(
        self,
        params: ImperfectionParams,
        dt: float,
        make_sample: Callable[..., Sample] = Sample,
    ) -> None:
        """:param make_sample: builds the measured sample from Sample's fields, positionally
        (the plant core passes its compiled constructor)."""
        self.params = params
        self._dt = dt
        self._make_sample = make_sample
        tau = params.actuator_time_constant
        self._lag_gain = 1.0 if tau == 0.0 else -math.expm1(-dt / tau)
        self.reset()

    def reset(self) -> None:
        """Forget the actuator history and reseed the noise."""
        self._rng = np.random.Generator(np.random.PCG64(self.params.seed))
        self._normals: list[float] = []
        self._next = 0
        self._delay: deque[float] = deque([0.0] * self.params.actuator_delay_steps)
        self._force = 0.0

    def actuate(self, command: float) -> float:
        """Force actually applied over the coming step [N] for the command issued now [N]."""
        if self._delay:
            self._delay.append(command)
            command = self._delay.popleft()
        self._force += self._lag_gain * (command - self._force)
        return self._force

    def measure(self, true: Sample) -> Sample:
        """The sample as the rig's sensors report it."""
        p = self.params
        i = self._next
        if i == len(self._normals):
            self._normals = self._rng.standard_normal(4 * NORMALS_BLOCK).tolist()
            i = 0
        n0, n1, n2, n3 = self._normals[i : i + 4]
        self._next = i + 4
        return self._make_sample(
            true.t,
            _quantise(true.theta + p.theta_noise_std * n0, p.theta_resolution),  # θ
            true.theta_dot,
            _quantise(true.x_p + p.x_p_noise_std * n1, p.x_p_resolution),  # x_p
            true.v_p,
            true.rod_load_x + p.rod_load_noise_std * n2,
            true.rod_load_y + p.rod_load_noise_std * n3,
            true.force,
        )
