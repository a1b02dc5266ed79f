"""Plant physics: Eq. 2's M, M′, V′ and the rod load against independent derivations.

The reference here never uses slidercrank_plant's formulas: it places the bodies (crank pin,
piston pin found as the far intersection of the rod circle with the slider axis, rod centre
of mass, rod angle by arctan) and differentiates the positions by complex step, then builds
T and V from them (Eq. 1's physics, König's theorem for the rod).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from slidercrank_model import dynamics as dyn
from slidercrank_model import kinematics as kin
from slidercrank_model import oscillation as osc
from slidercrank_model.integrator import make_acceleration, make_split_acceleration
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.rod_load import make_pin_state, make_rod_load, rod_load

THETA = np.linspace(-2.0 * math.pi, 2.0 * math.pi, 241) + 0.0123  # includes near-dead-centre
CONVENTIONS = ("paper", "consistent")
CS = 1e-30  # complex-step size: derivatives exact to rounding


def bodies(theta, p: PlantParams):
    """Independent positions: crank pin A, piston pin x_B, rod COM G, rod angle psi (about +z)."""
    ax, ay = p.r * np.cos(theta), p.r * np.sin(theta)
    # Far root of (x_B - ax)^2 + ay^2 = l^2 on the slider axis y = 0.
    xb = ax + np.sqrt(p.l**2 - ay**2)
    gx, gy = 0.5 * (ax + xb), 0.5 * ay
    psi = math.pi - np.arctan(ay / (xb - ax))  # angle of A - B = (-(xb - ax), ay)
    return ax, ay, xb, gx, gy, psi


def d_dtheta(fun, theta):
    """Complex-step derivative of every output of ``fun`` with respect to theta."""
    return [np.imag(v) / CS for v in fun(theta + 1j * CS)]


def rod_com_inertia(p: PlantParams) -> float:
    return p.I_l if p.inertia_convention == "paper" else p.I_l - p.m_l * (p.l / 2) ** 2


def reference_mass(theta, p: PlantParams):
    _, _, dxb, dgx, dgy, dpsi = d_dtheta(lambda t: bodies(t, p), theta)
    return p.I_r + rod_com_inertia(p) * dpsi**2 + p.m_l * (dgx**2 + dgy**2) + p.m_p * dxb**2


def reference_potential(theta, p: PlantParams):
    _, ay, xb, _, gy, _ = bodies(theta, p)
    return p.m_r * p.g * ay / 2 + p.m_l * p.g * gy + 0.5 * p.k * (xb - p.l) ** 2


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_mass_matches_body_positions(convention):
    p = PlantParams(inertia_convention=convention)
    np.testing.assert_allclose(dyn.mass(THETA, p), reference_mass(THETA, p), rtol=1e-13)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_mass_derivative_matches_finite_differences(convention):
    p = PlantParams(inertia_convention=convention)
    h = 1e-3  # Richardson-extrapolated central difference, error ~h^4 M^(5)
    ref = (
        8 * (reference_mass(THETA + h, p) - reference_mass(THETA - h, p))
        - (reference_mass(THETA + 2 * h, p) - reference_mass(THETA - 2 * h, p))
    ) / (12 * h)
    scale = np.max(np.abs(ref))
    np.testing.assert_allclose(dyn.mass_derivative(THETA, p), ref, rtol=0, atol=1e-9 * scale)
    assert scale > 1e-4  # M′ is not trivially zero (rod tilt and piston terms vary with θ)


@pytest.mark.parametrize("g", [9.81, 0.0])
def test_potential_derivative_matches_complex_step(g):
    p = PlantParams(g=g)
    ref = np.imag(reference_potential(THETA + 1j * CS, p)) / CS
    np.testing.assert_allclose(dyn.potential_derivative(THETA, p), ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        dyn.potential_energy(THETA, p), reference_potential(THETA, p), rtol=1e-12, atol=1e-16
    )


def test_potential_second_derivative_matches_complex_step():
    p = PlantParams()
    ref = np.imag(dyn.potential_derivative(THETA + 1j * CS, p)) / CS
    np.testing.assert_allclose(
        dyn.potential_second_derivative(THETA, p), ref, rtol=1e-11, atol=1e-14
    )


def test_kinematics_match_body_positions():
    p = PlantParams()
    xb = bodies(THETA, p)[2]
    np.testing.assert_allclose(kin.x_p(THETA, p), xb - p.l, atol=1e-16)
    _, _, dxb, dgx, dgy, dpsi = d_dtheta(lambda t: bodies(t, p), THETA)
    np.testing.assert_allclose(kin.dx_p_dtheta(THETA, p), dxb, rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(kin.rod_com_dtheta(THETA, p), (dgx, dgy), rtol=1e-12, atol=1e-17)
    np.testing.assert_allclose(kin.dphi_dtheta(THETA, p), -dpsi, rtol=1e-12, atol=1e-15)
    # Dead centres and mid stroke.
    assert kin.x_p(0.0, p) == pytest.approx(p.r, abs=1e-17)
    assert kin.x_p(math.pi, p) == pytest.approx(-p.r, abs=1e-17)
    np.testing.assert_allclose(np.sin(kin.phi(THETA, p)) * p.l, p.r * np.sin(THETA), atol=1e-17)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_fast_acceleration_equals_readable_equation(convention):
    p = PlantParams(inertia_convention=convention)
    acc = make_acceleration(p)
    split = make_split_acceleration(p)
    rng = np.random.default_rng(1)
    for th, w, f in zip(
        THETA, rng.uniform(-80, 80, THETA.size), rng.uniform(-20, 20, THETA.size), strict=True
    ):
        ref = float(dyn.acceleration(th, w, f, p))
        assert acc(th, w, f) == pytest.approx(ref, rel=1e-12, abs=1e-9)
        alpha, gamma = split(th, w)
        assert gamma == pytest.approx(float(kin.dx_p_dtheta(th, p) / dyn.mass(th, p)), rel=1e-12)
        assert alpha == pytest.approx(float(dyn.acceleration(th, w, 0.0, p)), rel=1e-12, abs=1e-9)


def test_paper_and_consistent_differ_by_the_double_counted_rod_inertia():
    paper, consistent = PlantParams(), PlantParams(inertia_convention="consistent")
    assert paper.I_l == pytest.approx(paper.m_l * paper.l**2 / 3, rel=2e-3)  # Table 1 = end inertia
    dm = dyn.mass(THETA, paper) - dyn.mass(THETA, consistent)
    np.testing.assert_allclose(
        dm,
        paper.m_l * (paper.l / 2) ** 2 * kin.dphi_dtheta(THETA, paper) ** 2,
        rtol=1e-12,
        atol=1e-18,
    )


def crank_moment_residual(theta, theta_dot, force, p: PlantParams, load_p=None):
    """I_r θ̈ minus the moment about the pivot of the forces on the crank [N m].

    Independent of the rod-load derivation (which balances the piston and the rod about the
    crank pin): the crank's force at its pin follows from the rod's Newton equation with the
    independent body positions.
    """
    thdd = float(dyn.acceleration(theta, theta_dot, force, p))
    r_x, r_y = rod_load(theta, theta_dot, thdd, force, load_p or p)
    # Rod COM acceleration from the independent positions (complex step, then central FD).
    h = 1e-5

    def g_vel(t):
        _, _, _, dgx, dgy, _ = d_dtheta(lambda s: bodies(s, p), np.array([t]))
        return dgx[0], dgy[0]

    dgx, dgy = g_vel(theta)
    ddgx = (g_vel(theta + h)[0] - g_vel(theta - h)[0]) / (2 * h)
    ddgy = (g_vel(theta + h)[1] - g_vel(theta - h)[1]) / (2 * h)
    a_gx = ddgx * theta_dot**2 + dgx * thdd
    a_gy = ddgy * theta_dot**2 + dgy * thdd
    # Rod: m_l a_G = P - R - m_l g ŷ, P the crank's force on the rod.
    p_x = p.m_l * a_gx + r_x
    p_y = p.m_l * a_gy + r_y + p.m_l * p.g
    ax, ay = p.r * math.cos(theta), p.r * math.sin(theta)
    moment = ax * (-p_y) - ay * (-p_x) - p.m_r * p.g * 0.5 * ax
    return p.I_r * thdd - moment, abs(moment) + p.I_r * abs(thdd)


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_rod_load_satisfies_crank_moment_balance(convention):
    p = PlantParams(inertia_convention=convention)
    rng = np.random.default_rng(7)
    for _ in range(25):
        th, w, f = rng.uniform(-4, 4), rng.uniform(-60, 60), rng.uniform(-10, 10)
        residual, scale = crank_moment_residual(th, w, f, p)
        assert abs(residual) < 1e-7 * scale + 1e-12, (th, w, f, residual, scale)
    # The balance is sensitive: the rod load of the other convention does not satisfy it.
    other = PlantParams(inertia_convention="paper" if convention == "consistent" else "consistent")
    residual, scale = crank_moment_residual(0.4, 40.0, 1.0, p, load_p=other)
    assert abs(residual) > 1e-3 * scale


def test_rod_load_of_a_massless_rod_acts_along_the_rod():
    # A (nearly) massless rod is a two-force member: the pin force is parallel to B - A.
    m = 1e-9
    p = PlantParams(m_l=m, I_l=m * 0.127**2 / 3, inertia_convention="consistent", g=0.0)
    rng = np.random.default_rng(3)
    for _ in range(20):
        th, w, f = rng.uniform(-4, 4), rng.uniform(-60, 60), rng.uniform(-10, 10)
        thdd = float(dyn.acceleration(th, w, f, p))
        r_x, r_y = rod_load(th, w, thdd, f, p)
        direction = np.array([float(kin.a(th, p)), -p.r * math.sin(th)])  # B - A
        cross = r_x * direction[1] - r_y * direction[0]
        assert abs(cross) < 1e-6 * math.hypot(r_x, r_y) * np.linalg.norm(direction)


def test_rod_load_static_weight_of_the_rod():
    # At rest with the spring relaxed (x_p = 0, g only): the pin carries about half the rod's
    # weight, and the piston x-balance gives R_x = m_p ẍ_p - F + k x_p.
    p = PlantParams()
    th = osc.rest_angle(p)
    thdd = float(dyn.acceleration(th, 0.0, 0.0, p))
    assert abs(thdd) < 1e-9
    r_x, r_y = rod_load(th, 0.0, thdd, 0.0, p)
    assert r_x == pytest.approx(p.k * float(kin.x_p(th, p)), abs=1e-9)
    # Rod statics about the crank pin: a R_y + r sin θ R_x + m_l g a/2 = 0.
    a = float(kin.a(th, p))
    assert r_y == pytest.approx(-0.5 * p.m_l * p.g - p.r * math.sin(th) * r_x / a, rel=1e-12)
    assert r_y == pytest.approx(-0.5 * p.m_l * p.g, rel=2e-2)  # mostly half the rod's weight


@pytest.mark.parametrize("convention", CONVENTIONS)
def test_fast_pin_state_equals_readable_rod_load(convention):
    p = PlantParams(inertia_convention=convention)
    pin, load = make_pin_state(p), make_rod_load(p)
    rng = np.random.default_rng(5)
    for _ in range(50):
        th, w, wd, f = (
            rng.uniform(-7, 7),
            rng.uniform(-80, 80),
            rng.uniform(-3e3, 3e3),
            rng.uniform(-9, 9),
        )
        x_p, v_p, r_x, r_y = pin(th, w, wd, f)
        ref_x, ref_y = rod_load(th, w, wd, f, p)
        assert (r_x, r_y) == pytest.approx((float(ref_x), float(ref_y)), rel=1e-11, abs=1e-11)
        assert load(th, w, wd, f) == (r_x, r_y)
        assert x_p == pytest.approx(float(kin.x_p(th, p)), abs=1e-17)
        assert v_p == pytest.approx(float(kin.dx_p_dtheta(th, p)) * w, rel=1e-12, abs=1e-15)


def test_generalised_forces():
    p = PlantParams()
    th, w = 1.1, 7.0
    x1 = float(kin.dx_p_dtheta(th, p))
    # Eq. A.9 by the power balance A.8: Q_C θ̇ = -C v_p².
    assert float(dyn.damping_torque(th, w, p)) * w == pytest.approx(-p.c * (x1 * w) ** 2, rel=1e-14)
    # Virtual work of the actuator: Q_act θ̇ = F v_p.
    assert float(dyn.actuator_torque(th, 3.0, p)) * w == pytest.approx(3.0 * x1 * w, rel=1e-14)
