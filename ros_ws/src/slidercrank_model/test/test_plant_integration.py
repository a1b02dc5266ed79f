"""Plant integration: Eq. 5 frequency, energy conservation, order, ZOH, determinism, PlantCore."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from slidercrank_interface.sample import Sample
from slidercrank_model import dynamics as dyn
from slidercrank_model import kinematics as kin
from slidercrank_model import oscillation as osc
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.integrator import (
    MAX_STEP_ANGLE,
    MAX_SUBSTEPS,
    NonFiniteStateError,
    make_acceleration,
    make_batch_stepper,
    make_stepper,
    substeps_for,
)
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_model.rod_load import rod_load

DT = 1e-3


def simulate_free(p: PlantParams, theta0: float, periods: float):
    """Free run through PlantCore; returns t, θ, θ̇, θ̈ at every sample."""
    plant = PlantCore(p, theta0)
    acc = make_acceleration(p)
    n = int(periods * osc.oscillation_period(p, theta0) / DT) + 2
    t, th, w, wd = (np.empty(n) for _ in range(4))
    s = plant.sample()
    for i in range(n):
        if i:
            s = plant.step(0.0)
        t[i], th[i], w[i] = s.t, s.theta, s.theta_dot
        wd[i] = acc(s.theta, s.theta_dot, 0.0)
    return t, th, w, wd


@pytest.mark.parametrize("convention", ["paper", "consistent"])
@pytest.mark.parametrize("g", [9.81, 0.0])
@pytest.mark.parametrize("theta0_deg", [10.0, 50.0, 100.0, 140.0, 170.0])
def test_free_oscillation_frequency_matches_eq5(theta0_deg, g, convention):
    p = PlantParams(c=0.0, g=g, inertia_convention=convention)
    theta0 = math.radians(theta0_deg)
    t, th, w, wd = simulate_free(p, theta0, periods=10.5)
    lo, _, hi = osc.turning_angles(p, theta0)
    # Released at rest: the first half swing goes towards the opposite turning angle.
    direction = -1 if theta0 == lo else 1
    times = osc.turning_times(t, w, wd, direction=direction)
    assert len(times) >= 10
    period = osc.mean_period(times)
    expected = osc.oscillation_period(p, theta0)
    assert abs(period - expected) / expected < 1e-6
    # The swing reaches the opposite turning angle of Eq. 4 and never passes it (energy bound);
    # samples are 1 ms apart, so the sampled extreme lies within ½ θ̈ (0.5 ms)² of it.
    if theta0 == lo:
        assert hi - 1e-5 < th.max() <= hi + 1e-9
    else:
        assert lo - 1e-9 <= th.min() < lo + 1e-5


def test_energy_conserved_over_60_s():
    # The hardest case measured: release near TDC, centroidal (smaller) rod inertia.
    p = PlantParams(c=0.0, inertia_convention="consistent")
    plant = PlantCore(p, math.radians(10.0))
    e0 = plant.energy()
    worst = 0.0
    for k in range(60_000):
        plant.step(0.0)
        if k % 97 == 0:
            worst = max(worst, abs(plant.energy() - e0))
    worst = max(worst, abs(plant.energy() - e0))
    assert plant.t == pytest.approx(60.0, abs=1e-9)
    assert worst / abs(e0) < 1e-6


def test_substep_rule():
    assert substeps_for(0.0, DT) == 1
    assert substeps_for(MAX_STEP_ANGLE / DT, DT) == 1  # the paper's motion: one step per 1 ms
    assert substeps_for(-MAX_STEP_ANGLE / DT * 1.01, DT) == 2
    counts = [substeps_for(w, DT) for w in (50.0, 100.0, 200.0, 400.0, 1e6)]
    assert counts == sorted(counts) and counts[-1] == MAX_SUBSTEPS


@pytest.mark.parametrize("convention", ["paper", "consistent"])
def test_energy_conserved_in_fast_rotation(convention):
    # Crank spinning through the dead centres at up to 200 rad/s: substeps keep the drift small.
    p = PlantParams(c=0.0, inertia_convention=convention)
    plant = PlantCore(p, 0.0, 200.0)
    e0 = plant.energy()
    worst = 0.0
    for _ in range(500):
        plant.step(0.0)
        worst = max(worst, abs(plant.energy() - e0))
    assert plant.theta > 2 * math.pi * 5  # it rotates
    assert worst / e0 < 1e-7


def test_damped_motion_settles_at_the_rest_angle():
    p = PlantParams(c=40.0)  # heavy damping so the test is short
    plant = PlantCore(p, math.radians(150.0))
    for _ in range(3000):
        plant.step(0.0)
    assert plant.theta == pytest.approx(osc.rest_angle(p), abs=1e-9)
    assert abs(plant.theta_dot) < 1e-7


def test_energy_balance_with_damping_and_force():
    # dE/dt = F v_p - C v_p^2: integrate the power over each 1 ms step by Simpson's rule, the
    # midpoint state from a separate half-step integration.
    p = PlantParams()
    plant = PlantCore(p, math.radians(30.0))
    half = make_stepper(p, DT / 2)
    force, work, e0 = 2.5, 0.0, plant.energy()
    for _ in range(200):
        v0 = plant.sample().v_p
        th_m, w_m, _ = half(plant.theta, plant.theta_dot, force)
        v_m = float(kin.dx_p_dtheta(th_m, p)) * w_m
        v1 = plant.step(force).v_p
        power = [force * v - p.c * v * v for v in (v0, v_m, v1)]
        work += DT / 6 * (power[0] + 4 * power[1] + power[2])
    assert abs(work) > 1e-3
    assert plant.energy() - e0 == pytest.approx(work, rel=1e-7)


def test_integrator_is_sixth_order():
    p = PlantParams()
    th0, w0, f = math.radians(20.0), 3.0, 1.5

    def run(dt, t_end=0.4):
        step = make_stepper(p, dt, max_angle=1.0)  # plain fixed steps: no substeps here
        th, w = th0, w0
        for _ in range(round(t_end / dt)):
            th, w, _ = step(th, w, f)
        return th

    ref = solve_ivp(
        lambda t, y: [y[1], float(dyn.acceleration(y[0], y[1], f, p))],
        (0, 0.4),
        [th0, w0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-14,
    ).y[0, -1]
    errors = [abs(run(dt) - ref) for dt in (8e-3, 4e-3)]
    order = math.log2(errors[0] / errors[1])
    assert 5.5 < order < 6.6, errors
    assert abs(run(1e-3) - ref) < 1e-10


def test_step_holds_the_force_over_the_step():
    p = PlantParams()
    th0, w0, f = 0.7, -12.0, 4.0
    plant = PlantCore(p, th0, w0)
    s = plant.step(f)
    ref = solve_ivp(
        lambda t, y: [y[1], float(dyn.acceleration(y[0], y[1], f, p))],
        (0, DT),
        [th0, w0],
        method="DOP853",
        rtol=1e-13,
        atol=1e-15,
    ).y[:, -1]
    assert s.theta == pytest.approx(ref[0], abs=1e-13)
    assert s.theta_dot == pytest.approx(ref[1], abs=1e-10)
    assert s.force == f
    assert s.t == DT


def test_sample_fields_are_consistent():
    p = PlantParams()
    plant = PlantCore(p, 2.0, 5.0)
    s0 = plant.sample()
    assert s0.t == 0.0 and s0.force == 0.0 and s0.theta == 2.0 and s0.theta_dot == 5.0
    s = plant.step(-3.0)
    assert s.x_p == pytest.approx(float(kin.x_p(s.theta, p)), abs=1e-17)
    assert s.v_p == pytest.approx(float(kin.dx_p_dtheta(s.theta, p)) * s.theta_dot, rel=1e-12)
    thdd = float(dyn.acceleration(s.theta, s.theta_dot, -3.0, p))
    r_x, r_y = rod_load(s.theta, s.theta_dot, thdd, -3.0, p)
    assert (s.rod_load_x, s.rod_load_y) == pytest.approx((float(r_x), float(r_y)), rel=1e-10)
    assert plant.sample() is s
    assert (plant.theta, plant.theta_dot) == (s.theta, s.theta_dot)
    assert plant.energy() == pytest.approx(float(dyn.energy(s.theta, s.theta_dot, p)), rel=1e-15)


def forced_run(plant: PlantCore, n: int, seed: int) -> list[Sample]:
    rng = np.random.default_rng(seed)
    return [plant.step(float(f)) for f in rng.uniform(-3.0, 3.0, n)]


def test_exactly_deterministic_and_reset_repeats_a_fresh_run():
    p = PlantParams()
    rig = ImperfectionParams(
        seed=11,
        theta_noise_std=1e-4,
        x_p_resolution=1e-5,
        rod_load_noise_std=0.05,
        actuator_time_constant=2e-3,
        actuator_delay_steps=2,
    )
    a = PlantCore(p, 1.0, imperfection=rig)
    b = PlantCore(p, 1.0, imperfection=rig)
    run_a, run_b = forced_run(a, 500, 1), forced_run(b, 500, 1)
    assert run_a == run_b  # dataclass equality: every float bit-identical
    a.reset(1.0)
    assert a.t == 0.0
    assert forced_run(a, 500, 1) == run_a
    a.reset(0.3, 2.0)
    assert (a.theta, a.theta_dot, a.steps) == (0.3, 2.0, 0)


def _batch_vs_scalar(p, th, w, f, n):
    batch, scalar = make_batch_stepper(p), make_stepper(p)
    bt, bw = th.copy(), w.copy()
    st = [(float(a), float(b)) for a, b in zip(th, w, strict=True)]
    fastest = 0.0
    for _ in range(n):
        bt, bw = batch(bt, bw, f)
        st = [scalar(a, b, float(ff))[:2] for (a, b), ff in zip(st, f, strict=True)]
        fastest = max(fastest, *(abs(s[1]) for s in st))
    return bt, bw, np.array([s[0] for s in st]), np.array([s[1] for s in st]), fastest


def test_batch_stepper_agrees_with_scalar_stepper():
    p = PlantParams()
    th = np.radians([10.0, 45.0, 120.0, 170.0])
    w = np.array([0.0, 5.0, -20.0, 3.0])
    f = np.array([0.0, 0.5, -0.5, 0.2])
    # All stay below MAX_STEP_ANGLE / dt (single steps, the same arithmetic as the scalar one).
    bt, bw, st, sw, fastest = _batch_vs_scalar(p, th, w, f, 300)
    assert fastest < MAX_STEP_ANGLE / DT
    np.testing.assert_allclose(bt, st, rtol=0, atol=1e-12)
    np.testing.assert_allclose(bw, sw, rtol=0, atol=1e-9)
    # With a fast member the whole batch substeps: different but equally accurate steps.
    th, w, f = np.append(th, 0.0), np.append(w, 150.0), np.append(f, 0.5)
    bt, bw, st, sw, fastest = _batch_vs_scalar(p, th, w, f, 300)
    assert fastest > MAX_STEP_ANGLE / DT
    np.testing.assert_allclose(bt, st, rtol=0, atol=1e-7)
    np.testing.assert_allclose(bw, sw, rtol=0, atol=1e-5)


def test_non_finite_force_and_state_are_refused():
    plant = PlantCore(PlantParams(), 1.0)
    before = plant.sample()
    for bad in (math.nan, math.inf, -math.inf):
        with pytest.raises(ValueError, match="not finite"):
            plant.step(bad)
    assert plant.sample() == before and plant.steps == 0
    with pytest.raises(NonFiniteStateError, match="non-finite"):
        plant.step(1e308)
    assert plant.sample() == before and plant.steps == 0
    batch = make_batch_stepper(PlantParams())
    with pytest.raises(NonFiniteStateError):
        batch(np.array([1.0, 2.0]), np.array([0.0, 0.0]), np.array([0.0, 1e308]))
    with pytest.raises(ValueError, match="dt"):
        PlantCore(PlantParams(), 1.0, dt=0.0)
    with pytest.raises(ValueError, match="finite"):
        PlantCore(PlantParams(), math.nan)


def test_perfect_rig_is_no_rig():
    p = PlantParams()
    assert forced_run(PlantCore(p, 1.0, imperfection=ImperfectionParams()), 50, 2) == forced_run(
        PlantCore(p, 1.0), 50, 2
    )


def test_rig_actuator_delay_and_lag():
    p = PlantParams()
    delayed = PlantCore(p, 1.0, imperfection=ImperfectionParams(actuator_delay_steps=3))
    applied = [delayed.step(f).force for f in (1.0, 2.0, 3.0, 4.0, 5.0)]
    assert applied == [0.0, 0.0, 0.0, 1.0, 2.0]
    tau = 5e-3
    lagged = PlantCore(p, 1.0, imperfection=ImperfectionParams(actuator_time_constant=tau))
    applied = [lagged.step(2.0).force for _ in range(20)]
    expected = [2.0 * (1 - math.exp(-(k + 1) * DT / tau)) for k in range(20)]
    assert applied == pytest.approx(expected, rel=1e-12)


def test_rig_sensors_quantise_and_add_noise():
    p = PlantParams()
    q = 2 * math.pi / 4096
    quant = PlantCore(
        p, 1.0, imperfection=ImperfectionParams(theta_resolution=q, x_p_resolution=1e-5)
    )
    for f in np.linspace(-3.0, 3.0, 100):
        s = quant.step(float(f))
        assert s.theta / q == pytest.approx(round(s.theta / q), abs=1e-6)
        assert abs(s.theta - quant.theta) <= q / 2 + 1e-15
        assert s.x_p / 1e-5 == pytest.approx(round(s.x_p / 1e-5), abs=1e-6)
    sigma = 0.2
    noisy = PlantCore(p, 1.0, imperfection=ImperfectionParams(seed=5, rod_load_noise_std=sigma))
    clean = PlantCore(p, 1.0)
    dx = [
        n.rod_load_x - c.rod_load_x
        for n, c in zip(forced_run(noisy, 2000, 4), forced_run(clean, 2000, 4), strict=True)
    ]
    assert np.std(dx) == pytest.approx(sigma, rel=0.08)
    assert abs(np.mean(dx)) < 4 * sigma / math.sqrt(2000)
