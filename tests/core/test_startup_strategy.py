"""Issue 8 on the offline core: start-up 'energy' and law 'extremum', no ROS.

Start-up: from rest to continuous rotation with a start-up peak rod load under 8 N while the
actuator force never exceeds 3 N, also with the rig's sensor noise and actuator lag; the model
pieces it relies on (dead-centre speed, coast losses) against the plant itself. Extremum seeking:
the loop arithmetic on a synthetic cost, then convergence from both sides of the optimum on the
real plant core, with and without noise and lag.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import replace

import numpy as np
import pytest

from slidercrank_analysis import analysis as ana
from slidercrank_analysis import offline
from slidercrank_analysis.offline import rest_start
from slidercrank_controller.act_and_wait import PulseHeights, PulseLimits
from slidercrank_controller.control_params import ControllerParams, ParameterError
from slidercrank_controller.controller import ActAndWaitController
from slidercrank_controller.extremum import ExtremumConfig, ExtremumSeekingLaw
from slidercrank_controller.laws import ResonanceConfig, ResonanceLaw
from slidercrank_controller.startup import DEAD_CENTRE_ANGLE, dead_centre_speed
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.table import replaced
from slidercrank_model import dynamics as dyn
from slidercrank_model.energy import CoastLoss
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_model.rod_load import rod_load

P = PlantParams()
K_R = P.max_static_spring_force  # 16.8 N, the nominal load the paper's start-up transmits
STRATEGY = replace(ControllerParams(), startup="energy", law="extremum")
#: The noise and lag the default law's tests use.
RIG = ImperfectionParams(
    seed=11, theta_noise_std=1e-3, x_p_noise_std=20e-6, rod_load_noise_std=0.2,
    actuator_time_constant=2e-3,
)  # fmt: skip


def startup_run(
    ctrl: ControllerParams = STRATEGY,
    duration: float = 6.0,
    theta0: float | None = None,
    rig: ImperfectionParams | None = None,
) -> tuple[ana.Analysis, ActAndWaitController]:
    res = offline.run(P, ctrl, duration, theta0=theta0, imperfection=rig)
    assert res.lockstep.controller is not None
    return res.analysis, res.lockstep.controller


# ---- the model pieces ----------------------------------------------------------------------


@pytest.mark.parametrize("side", [Side.TDC, Side.BDC])
def test_dead_centre_speed_zeroes_the_signed_load(side):
    theta = 0.0 if side is Side.TDC else math.pi
    w = dead_centre_speed(P, side, 0.0)
    # s = k r - m_p |x_p''| w^2 = 0: w^2 = k / (m_p (1 ± r/l)), up to the rod's own inertia.
    w_piston = math.sqrt(P.k / (P.m_p * (1.0 + (1 if side is Side.TDC else -1) * P.r / P.l)))
    assert w == pytest.approx(w_piston, rel=0.02)
    rx, _ = rod_load(theta, w, float(dyn.acceleration(theta, w, 0.0, P)), 0.0, P)
    assert abs(float(rx)) < 1e-9
    assert dead_centre_speed(P, side, 2.0) < w  # a positive signed load: slower


def test_coast_loss_matches_a_coast_of_the_plant():
    """Started with E_dc + D(θ0), a free coast of the plant core arrives with E_dc."""
    w_dc = dead_centre_speed(P, Side.TDC, 0.0)
    e_dc = float(dyn.energy(0.0, w_dc, P))
    table = CoastLoss(P, DEAD_CENTRE_ANGLE[Side.TDC], e_dc, to_turning_point=False)
    for theta0 in (1.2, 2.0, -1.5):  # both branches; towards TDC θ falls on (0, π), rises below
        e0 = e_dc + table(theta0)
        speed = math.sqrt(2.0 * (e0 - float(dyn.potential_energy(theta0, P))) / dyn.mass(theta0, P))
        plant = PlantCore(P, theta0, -math.copysign(speed, theta0))
        s = plant.sample()
        while s.theta * theta0 > 0.0:  # until the crank passes TDC
            s = plant.step(0.0)
        arrived = float(dyn.energy(s.theta, s.theta_dot, P))
        assert table(theta0) > 0.005  # a real stroke, not a sliver
        assert arrived == pytest.approx(e_dc, abs=3e-4)


def test_too_small_a_launch_is_refused_with_a_clear_message():
    with pytest.raises(ParameterError, match="cannot carry the crank over"):
        ActAndWaitController(replaced(STRATEGY, {"energy.force": 1.0}))


# ---- start-up ------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def clean_start() -> tuple[ana.Analysis, ActAndWaitController]:
    return startup_run(duration=8.0)


def test_rotation_from_rest_without_the_nominal_load(clean_start):
    a, ctl = clean_start
    assert a.onset.reached and a.onset.rotating_at_end
    assert a.onset.t_confirmed < 1.0  # the default law needs 7.2 s
    # The bound, and what the model allows with 3 N (docs/beyond-the-paper.md: 3.9 N at
    # the last turning point before the passing stroke).
    assert a.rod_load.startup_peak < 8.0
    assert a.rod_load.startup_peak == pytest.approx(4.1, abs=0.4)
    # Not only until rotation: through the settling strokes, the hand-over and after.
    assert a.rod_load.overall_peak < 6.0
    assert a.actuator.peak_force <= 3.0
    assert a.actuator.peak_command <= 3.0
    assert ctl.startup_restarts == 0
    assert not ctl.in_startup  # handed over to the law


def test_strokes_pump_then_pass_then_settle(clean_start):
    _, ctl = clean_start
    st = ctl.startup
    kinds = [k for _, k, _, _ in st.strokes]
    first_pass = kinds.index("pass")
    assert kinds[:first_pass] == ["pump"] * first_pass and first_pass >= 2
    assert "pump" not in kinds[first_pass:]
    assert kinds.count("settle") == STRATEGY.energy.handover
    # Every arrival at a dead centre lands in the window of |R| < 8 N (±6 mJ around the
    # resonance energy): the passage is fast, as the module docstring argues.
    errors = [e for _, _, e in st.arrivals]
    assert len(errors) >= STRATEGY.energy.handover
    assert max(abs(e) for e in errors) < 5e-3
    # The last settling heights are the law's steady ones (docs/controller.md: +0.88 / -1.30 N).
    h = ctl.heights
    assert h.positive == pytest.approx(0.88, abs=0.06)
    assert h.negative == pytest.approx(-1.30, abs=0.06)


@pytest.mark.parametrize(
    "theta0",
    [rest_angle(P) - 0.05, rest_angle(P) + 0.3, rest_angle(P, 1.5 * math.pi) + 0.05],
    ids=["below-rest", "far-from-rest", "mirror-branch"],
)
def test_rotation_from_other_starts(theta0):
    a, _ = startup_run(duration=4.0, theta0=theta0)
    assert a.onset.reached and a.onset.rotating_at_end
    assert a.rod_load.startup_peak < 5.0
    assert a.rod_load.overall_peak < 6.0
    assert a.actuator.peak_force <= 3.0


@pytest.mark.parametrize(
    "rig",
    [
        RIG,
        replace(RIG, seed=3, actuator_time_constant=5e-3, actuator_delay_steps=2),
    ],
    ids=["noise+2ms-lag", "noise+5ms-lag+2-step-delay"],
)
def test_rotation_with_sensor_noise_and_actuator_lag(rig):
    a, ctl = startup_run(duration=6.0, rig=rig)
    assert a.onset.reached and a.onset.rotating_at_end
    assert a.rod_load.startup_peak < 6.0
    assert a.rod_load.overall_peak < 7.0
    assert a.actuator.peak_command <= 3.0 and a.actuator.peak_force <= 3.0
    assert ctl.startup_restarts == 0
    # The lead it measured from its own launches: the delay plus the lag's area, which for the
    # rig's lag discretised at dt is dt a / (1 - a), a = exp(-dt/τ) (≈ τ - dt/2).
    dt = 1e-3
    a_lag = math.exp(-dt / rig.actuator_time_constant)
    lead = rig.actuator_delay_steps * dt + dt * a_lag / (1.0 - a_lag)
    assert ctl.startup.actuator_lead == pytest.approx(lead, rel=0.03)


def test_without_the_lead_a_lagging_actuator_overshoots():
    """The measured lead is what keeps a 5 ms + 2 ms actuator under 8 N (it is not decoration)."""
    rig = replace(RIG, seed=3, actuator_time_constant=5e-3, actuator_delay_steps=2)
    a, _ = startup_run(replaced(STRATEGY, {"energy.estimate_lead": False}), duration=2.0, rig=rig)
    assert a.rod_load.startup_peak > 8.0


# ---- extremum seeking: the arithmetic -------------------------------------------------------


def _tp(index: int, side: Side, load: float) -> TurningPoint:
    return TurningPoint(
        index=index, side=side, t=0.1 * index, detected_t=0.1 * index, x_p=0.0, theta=0.0,
        theta_dot=0.0, rod_load_x=load, rod_load_y=0.0, rod_load=abs(load),
        position_error=0.0, period=0.2, frequency=5.0,
    )  # fmt: skip


#: Law 'extremum' on turning points with a short dither period, for the synthetic costs below.
SYNTHETIC = ExtremumConfig(cost="turning_points", half_period=4, settle=1)


def test_extremum_seeking_steps_down_a_synthetic_gradient():
    """Cost J = |reference - 2|: the estimate walks to 2 from either side, then straddles it."""
    inner = ResonanceLaw(ResonanceConfig(), PulseLimits(0.0, 5.0))  # the defaults
    for start in (-2.0, 5.3):
        law = ExtremumSeekingLaw(inner, replace(SYNTHETIC, initial_reference=start))
        heights = PulseHeights(0.9, -1.3)
        for i in range(2000):
            cost = abs(law.reference - 2.0) + 0.5
            law.update(heights, _tp(i, Side.BDC if i % 2 else Side.TDC, cost), True)
        steps = law.history
        assert len(steps) > 30
        # Travelling: the full step, the gradient sign right.
        first = steps[0]
        assert first.new_estimate - first.estimate == pytest.approx(0.75 if start < 2.0 else -0.75)
        assert law.estimate == pytest.approx(2.0, abs=0.3)
        assert law.amplitude == pytest.approx(0.25)  # the dither shrank at the optimum


def test_extremum_seeking_pauses_while_not_rotating():
    inner = ResonanceLaw(ResonanceConfig(), PulseLimits(0.0, 5.0))  # the defaults
    law = ExtremumSeekingLaw(inner, replace(SYNTHETIC, initial_reference=1.0))
    heights = PulseHeights(0.9, -1.3)
    for i in range(100):
        step = law.update(heights, _tp(i, Side.TDC, 5.0), False)
        # Loop 1 only, at the estimate (no dither, no load term).
        assert step.load_term_positive == 0.0 and step.load_term_negative == 0.0
    assert law.history == [] and law.reference == 1.0


# ---- extremum seeking on the plant ---------------------------------------------------------


def _seek(cost: str, start: float, duration: float, rig: ImperfectionParams | None = None):
    ctrl = replaced(STRATEGY, {"extremum.cost": cost, "extremum.initial_reference": start})
    plant = PlantCore(P, rest_start(P), imperfection=rig)
    ctl = ActAndWaitController(ctrl)
    s = plant.sample()
    loads: list[tuple[float, float, float]] = []  # (t, |R| at a turning point, frequency)
    losses = 0
    was = False
    for _ in range(round(duration / plant.dt)):
        s = plant.step(ctl.step(s))
        losses += was and not ctl.rotating
        was = ctl.rotating
        for e in ctl.last_events:
            loads.append((e.turning_point.t, e.turning_point.rod_load, e.turning_point.frequency))
    return ctl, np.array(loads), losses


@pytest.mark.parametrize("start", [3.0, -3.0], ids=["from-below-5.00Hz", "from-above-5.27Hz"])
def test_extremum_seeking_on_turning_points_converges_from_either_side(start):
    """|R| at a dead centre is √(s² + R_y²): lowest at s = 0, f = 5.14 Hz (docs/controller.md)."""
    ctl, loads, losses = _seek("turning_points", start, 60.0)
    assert losses == 0
    law = ctl.law
    assert isinstance(law, ExtremumSeekingLaw)
    assert abs(law.estimate) < 0.6
    t, load, freq = loads.T
    early = (t > 3.0) & (t < 6.0)  # before the search moved: the load of the start reference
    late = t > 45.0
    assert np.mean(load[early]) > 2.5
    assert np.mean(load[late]) < 1.2
    assert np.mean(freq[late]) == pytest.approx(5.14, abs=0.03)
    # The reference walked monotonically towards the optimum until it got there.
    est = [h.estimate for h in law.history] + [law.estimate]
    arrived = next(i for i, e in enumerate(est) if abs(e) < 0.8)
    assert arrived >= 3
    assert all((b - a) * start < 0 for a, b in itertools.pairwise(est[: arrived + 1]))


@pytest.mark.parametrize("start", [3.0, -3.0], ids=["from-below", "from-above"])
def test_extremum_seeking_on_the_cycle_peak_converges_from_either_side(start):
    """Measured with the reference held (40 s runs): lowest cycle peak at s_ref ≈ -0.5…-1 N."""
    ctl, loads, losses = _seek("cycle_peak", start, 60.0)
    assert losses == 0
    assert -1.5 < ctl.law.estimate < 0.0
    t, _, freq = loads.T
    assert 5.14 < np.mean(freq[t > 45.0]) < 5.21


def test_extremum_seeking_with_noise_and_lag():
    ctl, loads, losses = _seek("cycle_peak", 3.0, 60.0, rig=RIG)
    assert losses == 0 and ctl.rotating
    assert -1.5 < ctl.law.estimate < 0.0
    t, load, _ = loads.T
    # At the start the dither takes the reference to +4 N, plus 0.2 N of load-cell noise.
    assert np.max(load[t > 1.0]) < 7.0
    assert np.mean(load[t > 45.0]) < 2.0  # the cycle-peak optimum has s ≈ -0.8 N: |R| ≈ 1 N


def test_update_params_keeps_the_search_state():
    ctl = ActAndWaitController(STRATEGY)
    plant = PlantCore(P, rest_start(P))
    s = plant.sample()
    for _ in range(20000):
        s = plant.step(ctl.step(s))
    law = ctl.law
    history = list(law.history)
    assert history
    ctl.update_params(replaced(STRATEGY, {"extremum.gain": 0.5}))
    assert ctl.law is not law and ctl.law.estimate == law.estimate
    assert ctl.law.history == history


def test_an_actuator_too_slow_for_the_window_leaves_the_start_up_to_the_law():
    """20 ms of command latency: no stroke can be placed in a ±6 mJ window, so the strategy gives
    up after its first launch and the law's loop 1 starts the crank (with the paper's k r)."""
    rig = replace(RIG, actuator_delay_steps=20)
    a, ctl = startup_run(duration=30.0, rig=rig)
    st = ctl.startup
    assert st.abandoned.startswith("actuator lead")
    assert len(st.strokes) == 1  # gave up at the end of the first launch
    assert a.onset.reached and a.onset.rotating_at_end
    assert ctl.startup_restarts == 0
    # Never worse than the law on its own: about the nominal load once, nothing beyond it.
    assert a.rod_load.startup_peak < 1.1 * K_R
    assert a.rod_load.overall_peak < 1.1 * K_R
