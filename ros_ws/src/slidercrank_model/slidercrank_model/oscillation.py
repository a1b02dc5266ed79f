"""Free oscillation of the mechanism: rest angle, Eq. 5 period, small-amplitude frequency, Eq. 6–7.

All for the unforced, undamped system (C = 0, F_act = 0: Eq. 4 is energy conservation), with the
inertia convention and gravity of the given :class:`~slidercrank_model.physical_params.PlantParams`.

Paper inconsistency (c): Eq. 6 prints f_crit ≈ (1/2π) √(k/(m_p + m_l)) = 5.1 Hz, but with Table 1
that expression gives 4.85 Hz; 5.17 Hz is what k and m_p alone give, so the printed value matches
neither. :data:`EQ6_PRINTED_HZ`, :func:`eq6_frequency` and :func:`eq6_piston_only_frequency`
keep all three.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from slidercrank_model import dynamics as dyn
from slidercrank_model.kinematics import Angle, dx_p_dtheta
from slidercrank_model.physical_params import PlantParams

FloatArray = npt.NDArray[np.float64]

#: Eq. 6 as printed in the paper [Hz].
EQ6_PRINTED_HZ = 5.1

# Grid step of the downhill / uphill walks along V(θ): fine enough not to jump over an extremum
# of the Table 1 potential (its extrema are ≥ 1.6° from the dead centres), coarse enough to be
# cheap; each bracket is then refined by Brent's method to ~1e-15 rad.
_WALK_STEP = math.radians(0.25)
_XTOL = 1e-15


def _dV(theta: float, p: PlantParams) -> float:
    return float(dyn.potential_derivative(theta, p))


def _brentq(f: Callable[..., float], a: float, b: float, **kwargs: Any) -> float:
    # scipy.optimize is imported on first use: the import costs 0.5 s (seconds on a busy
    # machine) and most importers of this module never solve (parameter tables, graph checks).
    from scipy.optimize import brentq

    return float(brentq(f, a, b, **kwargs))


def _V(theta: float, p: PlantParams) -> float:
    return float(dyn.potential_energy(theta, p))


def rest_angle(p: PlantParams, near: float = 0.5 * math.pi) -> float:
    """Resting angle [rad]: the minimum of V (spring + gravity, Eq. 1) downhill from ``near``.

    With Table 1 ≈ 85° (the paper's "θ ≈ 85°", middle of the stroke; the spring alone would put
    it at x_p = 0); ``near=3π/2`` gives the mirror rest ≈ 275°. Condition: V′(θ) = 0, V″ > 0.
    """
    d0 = _dV(near, p)
    if d0 == 0.0 and float(dyn.potential_second_derivative(near, p)) > 0.0:
        return near
    step = -_WALK_STEP if d0 > 0.0 else _WALK_STEP
    th = near
    for _ in range(int(2.0 * math.pi / _WALK_STEP) + 1):
        nxt = th + step
        if (_dV(nxt, p) > 0.0) != (d0 > 0.0):
            lo, hi = sorted((th, nxt))
            return float(_brentq(_dV, lo, hi, args=(p,), xtol=_XTOL, rtol=4 * np.finfo(float).eps))
        th = nxt
    raise ValueError(f"no minimum of the potential found downhill from {near!r} rad")


def turning_angles(p: PlantParams, theta0: float) -> tuple[float, float, float]:
    """(θ_low, θ_rest, θ_high) [rad] of the free oscillation released at rest at ``theta0``.

    The opposite turning angle solves V(θ1) = V(θ0) on the other side of the rest angle.

    :raises ValueError: ``theta0`` is an equilibrium, or the energy exceeds the potential barrier
        on the other side (the crank would rotate over a dead centre, no oscillation).
    """
    v0, d0 = _V(theta0, p), _dV(theta0, p)
    if d0 == 0.0:
        raise ValueError(f"theta0 = {theta0!r} rad is an equilibrium (rest angle?): no oscillation")
    step = -_WALK_STEP if d0 > 0.0 else _WALK_STEP  # the crank starts moving downhill
    th, descending, rest = theta0, True, math.nan
    for _ in range(int(4.0 * math.pi / _WALK_STEP) + 1):
        nxt = th + step
        if descending:
            if (_dV(nxt, p) > 0.0) != (d0 > 0.0):
                lo, hi = sorted((th, nxt))
                rest = float(_brentq(_dV, lo, hi, args=(p,), xtol=_XTOL))
                descending, th = False, rest
                continue
        else:
            if _V(nxt, p) >= v0:
                lo, hi = sorted((th, nxt))
                theta1 = float(
                    _brentq(
                        lambda x: float(potential_drop(p, theta0, theta0 - x)), lo, hi, xtol=_XTOL
                    )
                )
                if abs(theta1 - theta0) < 1e-7:  # ~√eps: indistinguishable from rest
                    raise ValueError(
                        f"theta0 = {theta0!r} rad is the rest angle: no oscillation "
                        "(see small_amplitude_frequency)"
                    )
                return min(theta0, theta1), rest, max(theta0, theta1)
            if (_dV(nxt, p) > 0.0) == (d0 > 0.0):
                raise ValueError(
                    f"released at theta0 = {theta0!r} rad the crank passes the potential maximum "
                    f"near {nxt!r} rad and rotates: no oscillation"
                )
        th = nxt
    raise ValueError(f"no turning point found for theta0 = {theta0!r} rad")


def potential_drop(p: PlantParams, theta_a: Angle, delta: Angle) -> Angle:
    """V(θ_a) − V(θ_a − δ) [J], free of cancellation when δ is small.

    Every difference of Eq. 1's potential is written with sin(δ/2) as a factor
    (sin θ_a − sin θ_b = 2 cos σ sin(δ/2), cos θ_a − cos θ_b = −2 sin σ sin(δ/2),
    a_a² − a_b² = −r² (sin θ_a − sin θ_b)(sin θ_a + sin θ_b), σ = (θ_a + θ_b)/2), so the
    quadrature of Eq. 5 keeps full relative precision next to the turning angles, where
    V(θ0) − V(θ) → 0.
    """
    r = p.r
    theta_b = theta_a - delta
    sig = theta_a - 0.5 * delta
    s_half, c_half = np.sin(0.5 * delta), np.cos(0.5 * delta)
    d_sin = 2.0 * np.cos(sig) * s_half  # sin θ_a − sin θ_b
    d_cos = -2.0 * np.sin(sig) * s_half  # cos θ_a − cos θ_b
    a_a = np.sqrt(p.l * p.l - r * r * np.sin(theta_a) ** 2)
    a_b = np.sqrt(p.l * p.l - r * r * np.sin(theta_b) ** 2)
    d_a = -r * r * d_sin * (2.0 * np.sin(sig) * c_half) / (a_a + a_b)  # a_a − a_b
    d_x = r * d_cos + d_a  # x_p(θ_a) − x_p(θ_b)
    s_x = r * (np.cos(theta_a) + np.cos(theta_b)) + a_a + a_b - 2.0 * p.l  # x_p(θ_a) + x_p(θ_b)
    return (p.m_r + p.m_l) * p.g * 0.5 * r * d_sin + 0.5 * p.k * d_x * s_x


def oscillation_period(p: PlantParams, theta0: float, nodes: int = 64) -> float:
    """Free-oscillation period T_os [s] for release at rest at ``theta0`` [rad] (Eq. 5).

    T_os = 2 ∫_{θ_lo}^{θ_hi} √(½ M(θ) / (V(θ0) − V(θ))) dθ has integrable 1/√ singularities
    at both turning angles. With θ = θ_lo + (θ_hi − θ_lo) sin²(v/2), v ∈ [0, π], one has
    dθ = √((θ − θ_lo)(θ_hi − θ)) dv, which cancels them exactly:

        T_os = 2 ∫_0^π √(½ M(θ) / Q(θ)) dv,   Q = (V(θ0) − V(θ)) / ((θ − θ_lo)(θ_hi − θ)),

    a smooth positive integrand, so Gauss–Legendre quadrature converges exponentially.
    V(θ0) − V(θ) is taken from the nearer turning angle with :func:`potential_drop` (the two
    agree there, V(θ_lo) = V(θ_hi)), so Q keeps full precision at both ends; 64 nodes agree
    with 192 to ~1e-15 relative for release angles 10°…170° (32 already do).
    """
    lo, _, hi = turning_angles(p, theta0)
    span = hi - lo
    x, wts = np.polynomial.legendre.leggauss(nodes)
    v = 0.5 * math.pi * (1.0 + x)
    d_lo: npt.NDArray[np.float64] = span * np.sin(0.5 * v) ** 2  # θ − θ_lo
    d_hi: npt.NDArray[np.float64] = span * np.cos(0.5 * v) ** 2  # θ_hi − θ
    near_lo = v < 0.5 * math.pi
    theta = np.where(near_lo, lo + d_lo, hi - d_hi)
    # a float angle with an array offset: numpy broadcasts, the Angle TypeVar cannot say so
    drop = np.where(  # type: ignore[call-overload]
        near_lo,
        potential_drop(p, lo, -d_lo),  # type: ignore[type-var]
        potential_drop(p, hi, d_hi),  # type: ignore[type-var]
    )
    q = drop / (d_lo * d_hi)
    return float(2.0 * 0.5 * math.pi * np.dot(wts, np.sqrt(0.5 * dyn.mass(theta, p) / q)))


def oscillation_frequency(p: PlantParams, theta0: float) -> float:
    """1 / T_os [Hz] (Eq. 5; the paper's Fig. 3)."""
    return 1.0 / oscillation_period(p, theta0)


def small_amplitude_frequency(p: PlantParams, near: float = 0.5 * math.pi) -> float:
    """Linearised frequency at the rest angle, √(V″/M)/(2π) [Hz] (limit of Eq. 5 as θ0 → rest)."""
    th = rest_angle(p, near)
    return math.sqrt(float(dyn.potential_second_derivative(th, p) / dyn.mass(th, p))) / (
        2.0 * math.pi
    )


def eq6_frequency(p: PlantParams) -> float:
    """Eq. 6 evaluated: (1/2π) √(k / (m_p + m_l)) [Hz] (4.85 Hz with Table 1, printed 5.1)."""
    return math.sqrt(p.k / (p.m_p + p.m_l)) / (2.0 * math.pi)


def eq6_piston_only_frequency(p: PlantParams) -> float:
    """(1/2π) √(k / m_p) [Hz] (5.17 Hz with Table 1): closest to Eq. 6's printed 5.1 Hz."""
    return math.sqrt(p.k / p.m_p) / (2.0 * math.pi)


def equivalent_crank_mass(p: PlantParams, theta: Angle) -> Angle:
    """m_r,eq = I_r θ̇² / v_p² = I_r / (dx_p/dθ)² [kg] (Eq. 7); θ̇ cancels. inf at dead centres."""
    x1 = np.asarray(dx_p_dtheta(theta, p), dtype=float)
    with np.errstate(divide="ignore"):
        out = np.where(x1 == 0.0, np.inf, p.I_r / np.where(x1 == 0.0, 1.0, x1 * x1))
    return cast(Angle, float(out) if out.ndim == 0 else out)


def turning_times(
    t: FloatArray, theta_dot: FloatArray, theta_ddot: FloatArray, direction: int = -1
) -> FloatArray:
    """Times [s] at which θ̇ crosses zero, located between samples by cubic Hermite interpolation.

    For offline analysis of a simulated run (the period measurement of the tests and the
    benchmark); the online detector of the controller is
    :mod:`slidercrank_controller.turning_points`. Using θ̈ as the derivative makes the crossing
    accurate to O(dt⁴).

    :param direction: −1 for + → − crossings (θ at a maximum), +1 for − → +.
    """
    t = np.asarray(t, dtype=float)
    w = np.asarray(theta_dot, dtype=float)
    wd = np.asarray(theta_ddot, dtype=float)
    if direction < 0:
        idx = np.flatnonzero((w[:-1] > 0.0) & (w[1:] <= 0.0))
    else:
        idx = np.flatnonzero((w[:-1] < 0.0) & (w[1:] >= 0.0))
    out = np.empty(idx.size)
    for n, i in enumerate(idx):
        h = t[i + 1] - t[i]
        y0, y1, m0, m1 = w[i], w[i + 1], wd[i] * h, wd[i + 1] * h

        def hermite(
            s: float, y0: float = y0, y1: float = y1, m0: float = m0, m1: float = m1
        ) -> float:
            s2, s3 = s * s, s * s * s
            return (
                (2 * s3 - 3 * s2 + 1) * y0
                + (s3 - 2 * s2 + s) * m0
                + (-2 * s3 + 3 * s2) * y1
                + (s3 - s2) * m1
            )

        s = (
            0.0
            if y0 == 0.0
            else 1.0
            if y1 == 0.0
            else float(_brentq(hermite, 0.0, 1.0, xtol=1e-15))
        )
        out[n] = t[i] + s * h
    return out


def mean_period(times: FloatArray) -> float:
    """Mean period [s] from successive same-direction turning times (first to last)."""
    if len(times) < 2:
        raise ValueError("need at least two turning times for a period")
    return float((times[-1] - times[0]) / (len(times) - 1))
