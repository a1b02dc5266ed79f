"""Energy planning physics of the mechanism: coast losses, dead-centre speeds, pump targets.

What the controller's energy start-up (``slidercrank_controller.startup``) asks of the model:
the damper's loss D(θ) coasting to a dead centre or a turning point (Eq. 1, A.8), the crank speed
at which the signed axial rod load at a dead centre takes a given value, and the lowest
turning-point energy from which a stroke can still pass the far dead centre. A dead centre is
named by its crank angle θ_d: 0 (TDC, x_p = +r) or π (BDC, x_p = −r). The stroke state machine
that uses them stays in the controller.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from slidercrank_model import dynamics as dyn
from slidercrank_model import kinematics as kin
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.rod_load import rod_load

#: Crank angles of the dead centres [rad].
TDC_ANGLE = 0.0
BDC_ANGLE = math.pi


def wrap(angle: float) -> float:
    """Angle wrapped into [−π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class CoastLoss:
    """Damper loss D(θ) [J] coasting (F = 0) from θ to a destination with a given end energy.

    The destination is the dead centre at ``theta_d`` (``to_turning_point=False``: arrive there
    with energy ``end_energy``) or the turning angle where V(θ) = ``end_energy`` on the way to it.
    The crank reaches the destination along the half-turn it is on, so the table is kept per
    branch: θ = θ_d + b u, b = ±1, u ∈ [0, π]. Integrated backwards from the destination,

        dD/du = C (dx_p/dθ)² |θ̇|,   ½ M(θ) θ̇² = end_energy + D − V(θ)     (Eq. 1, A.8)

    on a grid of ``points`` angles. D is small next to E (≤ 0.04 J), so the coarse explicit
    integration is accurate to well under a millijoule.
    """

    def __init__(
        self,
        model: PlantParams,
        theta_d: float,
        end_energy: float,
        *,
        to_turning_point: bool,
        points: int = 721,
    ) -> None:
        self.end_energy = end_energy
        self._theta_d = theta_d
        self._u = np.linspace(0.0, math.pi, points)
        self._loss: dict[int, np.ndarray] = {}
        for b in (1, -1):
            th = theta_d + b * self._u
            mid = theta_d + b * 0.5 * (self._u[1:] + self._u[:-1])
            v_mid = dyn.potential_energy(mid, model)
            m_mid = dyn.mass(mid, model)
            x1_mid = kin.dx_p_dtheta(mid, model)
            du = np.diff(self._u)
            loss = np.zeros(points)
            if to_turning_point:
                below = np.flatnonzero(dyn.potential_energy(th, model) <= end_energy)
                start = int(below[0]) if below.size else points
            else:
                start = 0
            d = 0.0
            for i in range(start, points - 1):
                # Kinetic energy half a grid step further out; <= 0 only next to the turning
                # angle (the coast starts from rest there) or beyond reach: no loss added.
                kinetic = end_energy + d - float(v_mid[i])
                if kinetic > 0.0:
                    w = math.sqrt(2.0 * kinetic / float(m_mid[i]))
                    d += model.c * float(x1_mid[i]) ** 2 * w * float(du[i])
                loss[i + 1] = d
            self._loss[b] = loss

    def __call__(self, theta: float) -> float:
        """D [J] from ``theta`` [rad, unwrapped] to the destination along the current branch."""
        d = wrap(theta - self._theta_d)
        b = 1 if d >= 0.0 else -1
        return float(np.interp(abs(d), self._u, self._loss[b]))

    def branch(self, theta: float) -> int:
        """Branch sign b of ``theta`` relative to the destination (see the class docstring)."""
        return 1 if wrap(theta - self._theta_d) >= 0.0 else -1


def dead_centre_speed(model: PlantParams, theta_d: float, signed_load: float) -> float:
    """Crank speed |θ̇| [rad/s] at which the signed axial load at a dead centre is ``signed_load``.

    s = +R_x at TDC (``theta_d`` = 0), −R_x at BDC (π) with F = 0; s = k r at rest and falls with
    θ̇² (the piston's inertia takes over the spring), so the root is unique.

    :raises ValueError: ``signed_load`` is not below the load at rest.
    """
    # Imported here: scipy.optimize costs seconds under load, and importing the controller's
    # parameters (the graph-file check of slidercrank-run) must not pay for it.
    from scipy.optimize import brentq

    sign = 1.0 if math.cos(theta_d) > 0.0 else -1.0
    name = "TDC" if sign > 0.0 else "BDC"

    def s(w: float) -> float:
        thdd = float(dyn.acceleration(theta_d, w, 0.0, model))
        return sign * float(rod_load(theta_d, w, thdd, 0.0, model)[0]) - signed_load

    if not s(0.0) > 0.0:
        raise ValueError(
            f"signed arrival load {signed_load!r} N must be below the load at rest "
            f"{s(0.0) + signed_load:.3f} N at the {name}"
        )
    hi = 10.0
    while s(hi) > 0.0:
        hi *= 2.0
        if hi > 1e5:
            raise ValueError(f"no crank speed gives the signed load {signed_load!r} N")
    return float(brentq(s, 0.0, hi, xtol=1e-12))


def lowest_turning_angle(
    model: PlantParams, theta_s: float, branch: int, can_pass: Callable[[float, float, float], bool]
) -> float:
    """The furthest turning angle from the dead centre ``theta_s`` that can still pass next [rad].

    The turning angle θ = θ_s + b u (u ∈ [0.1°, 90°] from the dead centre) is bisected: the
    energy there is V(θ) (θ̇ = 0), lower the further out, and ``can_pass(θ, E, x_p)`` (whether
    a stroke from rest at θ reaches the other dead centre as wanted) holds from every u up to the
    limit.

    :raises ValueError: no turning point passes, not even next to the dead centre.
    """

    def feasible(u: float) -> bool:
        th = theta_s + branch * u
        e = float(dyn.potential_energy(th, model))
        return can_pass(th, e, float(kin.x_p(th, model)))

    lo, hi = math.radians(0.1), 0.5 * math.pi
    if not feasible(lo):
        raise ValueError("no turning point can pass")
    if feasible(hi):
        lo = hi
    while hi - lo > 1e-4:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return theta_s + branch * lo
