"""Equation of motion of the spring-loaded slider crank (paper Eq. 1, 2, A.9, A.10), SI units.

One degree of freedom, the crank angle θ [rad]. Lagrange's equation with T = ½ M(θ) θ̇² gives

    M(θ) θ̈ + ½ M′(θ) θ̇² + V′(θ) = Q                                              (Eq. 2 / A.10)

with M the reflected inertia [kg m²], M′ = dM/dθ, V′ = dV/dθ [N m] and Q the generalised force
(torque about the crank pivot) of the non-conservative forces [N m]:

    Q = Q_C + Q_act,   Q_C = −C (dx_p/dθ)² θ̇   (Eq. A.9),   Q_act = F_act dx_p/dθ   (virtual work)

The functions below mirror the paper's terms one by one (the comments name them); the fast
scalar version used for stepping lives in :mod:`slidercrank_model.integrator` and is tested
against these.

Paper inconsistencies handled here (the paper is the spec, not the truth):

(a) Rod inertia counted twice. Table 1's I_l = 533 kg mm² equals m_l l²/3 = 532.3 kg mm², the
    inertia of a uniform rod about its *end*, yet Eq. 1 adds the rod's translational energy
    ½ m_l v_l² at its centre of mass as well, so the rod's inertia m_l (l/2)² is counted twice.
    ``inertia_convention='paper'`` (default) keeps Eq. 2 as printed so the paper's figures are
    reproduced; ``'consistent'`` puts the centroidal inertia I_l − m_l (l/2)² into the ½ I φ̇²
    term (König's theorem). See :attr:`PlantParams.rod_tilt_inertia`.
(b) Eq. A.3 prints the rod's translational term as ½ ((…)² + (…)²) θ̇², without m_l; Eq. 2,
    Eq. 4 and Eq. 5 all carry m_l. A.3 is a typesetting slip: Eq. 2 is implemented.
(c) Eq. 6 is in :mod:`slidercrank_model.oscillation`; (d) F_s,max in :mod:`~.physical_params`.

Gravity: V contains m_r g (r/2) sin θ + m_l g (l/2) sin φ = (m_r + m_l) g (r/2) sin θ (Eq. 1 with
l sin φ = r sin θ): gravity acts along −y in the mechanism plane; the piston's weight is carried
by the slider rail and does no work.
"""

from __future__ import annotations

import numpy as np

from slidercrank_model.kinematics import Angle, a, d2x_p_dtheta2, da_dtheta, dx_p_dtheta, x_p
from slidercrank_model.physical_params import PlantParams


def mass(theta: Angle, p: PlantParams) -> Angle:
    """Reflected inertia M(θ) [kg m²], the coefficient of θ̈ in Eq. 2."""
    r, s, c = p.r, np.sin(theta), np.cos(theta)
    aa = a(theta, p)
    return (
        p.I_r  # I_r θ̈: crank about its pivot
        + p.rod_tilt_inertia * r * r * c * c / (aa * aa)  # I_l (r² cos² θ / a²) θ̈: rod tilting
        + p.m_p * (r * s + r * r * s * c / aa) ** 2  # m_p (r sin θ + r² sin θ cos θ / a)² θ̈
        + p.m_l * ((r * s + 0.5 * r * r * s * c / aa) ** 2 + (0.5 * r * c) ** 2)  # m_l v_l² / θ̇²
    )


def half_mass_derivative(theta: Angle, p: PlantParams) -> Angle:
    """½ M′(θ) [kg m²/rad], the coefficient of θ̇² in Eq. 2 (each term is w · dw/dθ)."""
    r, s, c = p.r, np.sin(theta), np.cos(theta)
    aa = a(theta, p)
    da = da_dtheta(theta, p)
    cos2_minus_sin2 = c * c - s * s
    return (
        # I_l θ̇² (r cos θ / a) (−r sin θ a − (da/dθ) r cos θ) / a²
        p.rod_tilt_inertia * (r * c / aa) * (-r * s * aa - da * r * c) / (aa * aa)
        # m_p θ̇² (r sin θ + r² sin θ cos θ / a)
        #        (r cos θ + (r² (cos² θ − sin² θ) a − (da/dθ) r² sin θ cos θ) / a²)
        + p.m_p
        * (r * s + r * r * s * c / aa)
        * (r * c + (r * r * cos2_minus_sin2 * aa - da * r * r * s * c) / (aa * aa))
        # m_l θ̇² (r sin θ + (r²/2) sin θ cos θ / a)
        #        (r cos θ + ½ (r² (cos² θ − sin² θ) a − (da/dθ) r² sin θ cos θ) / a²)
        + p.m_l
        * (r * s + 0.5 * r * r * s * c / aa)
        * (r * c + 0.5 * (r * r * cos2_minus_sin2 * aa - da * r * r * s * c) / (aa * aa))
        # − m_l θ̇² ((r/2) cos θ) (r/2) sin θ
        - p.m_l * (0.5 * r * c) * (0.5 * r * s)
    )


def mass_derivative(theta: Angle, p: PlantParams) -> Angle:
    """M′(θ) = dM/dθ [kg m²/rad]."""
    return 2.0 * half_mass_derivative(theta, p)


def potential_derivative(theta: Angle, p: PlantParams) -> Angle:
    """V′(θ) = dV/dθ [N m/rad] (the last two terms of Eq. 2's left-hand side)."""
    r, s, c = p.r, np.sin(theta), np.cos(theta)
    return (
        (p.m_r + p.m_l) * p.g * 0.5 * r * c  # (m_r + m_l) g (r/2) cos θ
        + p.k * (r * c + a(theta, p) - p.l) * (-r * s + da_dtheta(theta, p))
        # k (r cos θ + a − l)(−r sin θ + da/dθ)
    )


def potential_second_derivative(theta: Angle, p: PlantParams) -> Angle:
    """V″(θ) [N m/rad²] = −(m_r + m_l) g (r/2) sin θ + k ((dx_p/dθ)² + x_p d²x_p/dθ²)."""
    dx = dx_p_dtheta(theta, p)
    return -(p.m_r + p.m_l) * p.g * 0.5 * p.r * np.sin(theta) + p.k * (
        dx * dx + x_p(theta, p) * d2x_p_dtheta2(theta, p)
    )


def kinetic_energy(theta: Angle, theta_dot: Angle, p: PlantParams) -> Angle:
    """T = ½ M(θ) θ̇² [J] (Eq. 1 / Eq. 4 left-hand side)."""
    return 0.5 * mass(theta, p) * theta_dot * theta_dot


def potential_energy(theta: Angle, p: PlantParams) -> Angle:
    """V = (m_r + m_l) g (r/2) sin θ + (k/2) x_p² [J] (Eq. 1); zero spring energy at half stroke."""
    xp = x_p(theta, p)
    return (p.m_r + p.m_l) * p.g * 0.5 * p.r * np.sin(theta) + 0.5 * p.k * xp * xp


def energy(theta: Angle, theta_dot: Angle, p: PlantParams) -> Angle:
    """Mechanical energy T + V [J] (Eq. 1; conserved for C = 0, F_act = 0, Eq. 4)."""
    return kinetic_energy(theta, theta_dot, p) + potential_energy(theta, p)


def damping_torque(theta: Angle, theta_dot: Angle, p: PlantParams) -> Angle:
    """Q_C = −C (dx_p/dθ)² θ̇ [N m] (Eq. A.9: the damper force −C v_p by the power balance A.8)."""
    dx = dx_p_dtheta(theta, p)
    return -p.c * dx * dx * theta_dot


def actuator_torque(theta: Angle, force: Angle, p: PlantParams) -> Angle:
    """Q_act = F_act dx_p/dθ [N m]: the slider force F_act [N] (+x) reflected to the crank."""
    return force * dx_p_dtheta(theta, p)


def generalised_force(theta: Angle, theta_dot: Angle, force: Angle, p: PlantParams) -> Angle:
    """Q = Q_C + Q_act [N m], the right-hand side of Eq. A.10 plus the actuator."""
    return damping_torque(theta, theta_dot, p) + actuator_torque(theta, force, p)


def acceleration(theta: Angle, theta_dot: Angle, force: Angle, p: PlantParams) -> Angle:
    """θ̈ = (Q − ½ M′ θ̇² − V′) / M [rad/s²] (Eq. 2 solved for θ̈; M > 0 always)."""
    return (
        generalised_force(theta, theta_dot, force, p)
        - half_mass_derivative(theta, p) * theta_dot * theta_dot
        - potential_derivative(theta, p)
    ) / mass(theta, p)
