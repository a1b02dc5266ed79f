"""Rod load: the reaction in the piston–connecting-rod pin, by Newton–Euler (SI units).

Convention (as :class:`~slidercrank_interface.sample.Sample`): R = (R_x, R_y) is the force of the
connecting rod ON the piston at the pin B [N]; x along the slider towards TDC, y up. Gravity
acts along −y; the piston's own weight is carried by the slider rail, not by the pin.

Piston, x (the rail takes y):
    m_p ẍ_p = F_act − k x_p − C v_p + R_x
    ⇒ R_x = m_p ẍ_p − F_act + k x_p + C v_p,   ẍ_p = x_p″ θ̇² + x_p′ θ̈

Connecting rod, moments about the crank pin A (eliminates the unknown crank-pin force); forces on
the rod: −R at B, −m_l g ŷ at G, the crank's force at A:
    (B − A) × (−R) + (G − A) × (−m_l g ŷ) = I_G ω̇ + (G − A) × m_l a_G
with B − A = (a, −r sin θ), G − A = (B − A)/2, the rod's angular acceleration about +z ω̇ = −φ̈
(φ is measured from the slider axis at B towards A, see :func:`~.kinematics.phi`), so
    R_y = −[r sin θ R_x + m_l g a/2 + I_G ω̇ + (m_l/2)(a ÿ_G + r sin θ ẍ_G)] / a,
a ≥ √(l² − r²) > 0, never singular.

I_G is the rod's inertia about its centre of mass *as the selected convention has it*
(:attr:`PlantParams.rod_tilt_inertia`): with ``'paper'`` the rod is a body whose centroidal
inertia is Table 1's I_l, exactly the body Eq. 1's T describes, so the load is consistent with
the integrated motion in either convention (a test checks the crank's moment balance).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from slidercrank_model import kinematics as kin
from slidercrank_model.kinematics import Angle
from slidercrank_model.physical_params import PlantParams


def rod_load(
    theta: Angle, theta_dot: Angle, theta_ddot: Angle, force: Angle, p: PlantParams
) -> tuple[Angle, Angle]:
    """(R_x, R_y) [N], force of the rod on the piston at the pin (numpy, broadcasts).

    :param theta: crank angle [rad]; :param theta_dot: [rad/s]; :param theta_ddot: [rad/s²]
        (from the equation of motion with the same ``force``); :param force: F_act [N].
    """
    w2 = theta_dot * theta_dot
    s = np.sin(theta)
    aa = kin.a(theta, p)
    x1 = kin.dx_p_dtheta(theta, p)
    xpp = kin.d2x_p_dtheta2(theta, p) * w2 + x1 * theta_ddot  # ẍ_p
    r_x = p.m_p * xpp - force + p.k * kin.x_p(theta, p) + p.c * x1 * theta_dot
    g1x, g1y = kin.rod_com_dtheta(theta, p)
    g2x, g2y = kin.rod_com_dtheta2(theta, p)
    a_gx = g2x * w2 + g1x * theta_ddot  # ẍ_G
    a_gy = g2y * w2 + g1y * theta_ddot  # ÿ_G
    omega_dot = -(kin.d2phi_dtheta2(theta, p) * w2 + kin.dphi_dtheta(theta, p) * theta_ddot)
    r_y = (
        -(
            p.r * s * r_x
            + 0.5 * p.m_l * p.g * aa
            + p.rod_tilt_inertia * omega_dot
            + 0.5 * p.m_l * (aa * a_gy + p.r * s * a_gx)
        )
        / aa
    )
    return r_x, r_y


def make_pin_state(
    p: PlantParams,
) -> Callable[[float, float, float, float], tuple[float, float, float, float]]:
    """Fast scalar piston state and rod load: ``f(θ, θ̇, θ̈, F_act) -> (x_p, v_p, R_x, R_y)``.

    Units m, m/s, N, N. Same equations as :func:`rod_load` (tested equal), in :mod:`math`.
    """
    r, l = float(p.r), float(p.l)
    r2, l2 = r * r, l * l
    m_p, m_l, I_t = float(p.m_p), float(p.m_l), float(p.rod_tilt_inertia)
    k, C, half_mlg = float(p.k), float(p.c), 0.5 * p.m_l * p.g
    sin, cos, sqrt = math.sin, math.cos, math.sqrt

    def pin_state(
        th: float, w: float, wd: float, force: float
    ) -> tuple[float, float, float, float]:
        s = sin(th)
        c = cos(th)
        a = sqrt(l2 - r2 * s * s)
        ia = 1.0 / a
        a1 = -r2 * s * c * ia  # da/dθ
        a2 = -(r2 * (c * c - s * s) + a1 * a1) * ia  # d²a/dθ²
        ww = w * w
        xp = r * c + a - l
        x1 = -r * s + a1  # dx_p/dθ
        vp = x1 * w
        r_x = m_p * ((-r * c + a2) * ww + x1 * wd) - force + k * xp + C * vp
        f1 = r * c * ia  # dφ/dθ
        f2 = (-r * s - f1 * a1) * ia  # d²φ/dθ²
        a_gx = (-r * c + 0.5 * a2) * ww + (-r * s + 0.5 * a1) * wd
        a_gy = 0.5 * r * (c * wd - s * ww)
        omega_dot = -(f2 * ww + f1 * wd)
        r_y = -(
            r * s * r_x + half_mlg * a + I_t * omega_dot + 0.5 * m_l * (a * a_gy + r * s * a_gx)
        )
        return xp, vp, r_x, r_y * ia

    return pin_state


def make_rod_load(p: PlantParams) -> Callable[[float, float, float, float], tuple[float, float]]:
    """Fast scalar :func:`rod_load`: ``f(θ, θ̇, θ̈, F_act) -> (R_x, R_y)`` [N]."""
    pin_state = make_pin_state(p)

    def load(th: float, w: float, wd: float, force: float) -> tuple[float, float]:
        return pin_state(th, w, wd, force)[2:]

    return load
