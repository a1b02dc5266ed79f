"""Turning-point and rotation detection (slidercrank_controller.turning_points), no ROS.

Synthetic motion with known extremes, the real plant core oscillating and rotating, and both with
sensor noise: exactly one turning point per half cycle, on the right side, at the right place.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from slidercrank_controller.turning_points import (
    RotationDetector,
    Side,
    TurningPoint,
    TurningPointDetector,
)
from slidercrank_interface.sample import Sample
from slidercrank_model import kinematics
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.oscillation import oscillation_period
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.plant import PlantCore

R = 0.0221
DT = 1e-3


def _sample(t: float, x: float, v: float, theta: float = 0.0, rx: float = 0.0) -> Sample:
    return Sample(
        t=t, theta=theta, theta_dot=0.0, x_p=x, v_p=v, rod_load_x=rx, rod_load_y=0.0, force=0.0
    )


def _sine(amplitude: float, freq: float, duration: float, offset: float = 0.0) -> list[Sample]:
    """x = offset + A sin(2π f t + 0.3): extremes at known times; 0.3 rad keeps t=0 off them."""
    w = 2.0 * math.pi * freq
    out = []
    for k in range(round(duration / DT) + 1):
        t = k * DT
        out.append(
            _sample(
                t, offset + amplitude * math.sin(w * t + 0.3), amplitude * w * math.cos(w * t + 0.3)
            )
        )
    return out


def _detect(samples: list[Sample], det: TurningPointDetector) -> list[TurningPoint]:
    return [tp for s in samples if (tp := det.update(s)) is not None]


def test_synthetic_sine_one_turning_point_per_half_cycle_at_the_extremes():
    freq, amp, duration = 4.7, 0.015, 10.0
    tps = _detect(_sine(amp, freq, duration), TurningPointDetector(R))
    # Extremes at 2π f t + 0.3 = π/2 + nπ, inside (0, duration].
    expected = [
        (math.pi / 2 + n * math.pi - 0.3) / (2 * math.pi * freq)
        for n in range(200)
        if 0.0 < (math.pi / 2 + n * math.pi - 0.3) / (2 * math.pi * freq) < duration - DT
    ]
    assert len(tps) == len(expected)
    for n, (tp, t_ext) in enumerate(zip(tps, expected, strict=True)):
        assert tp.index == n
        assert tp.side is (Side.TDC if n % 2 == 0 else Side.BDC)
        assert abs(tp.t - t_ext) <= DT  # the extreme sample is within one sample of the extreme
        assert tp.detected_t - tp.t <= DT + 1e-12  # confirmed at the next sample at the latest
        assert tp.x_p == pytest.approx(amp if tp.side is Side.TDC else -amp, abs=amp * 1e-3)
        target = R if tp.side is Side.TDC else -R
        assert tp.position_error == pytest.approx(tp.x_p - target, abs=1e-15)
        assert tp.shortfall == pytest.approx(R - amp, abs=amp * 1e-3)
    # The first of each side has no period yet; the others one cycle, quantised to the sample.
    assert tps[0].period == 0.0 and tps[1].period == 0.0 and tps[0].frequency == 0.0
    for tp in tps[2:]:
        assert tp.period == pytest.approx(1.0 / freq, abs=DT * 1.01)
        assert tp.frequency == pytest.approx(freq, rel=DT * freq * 1.1)


def test_detector_waits_at_rest_and_reports_the_load_of_the_extreme_sample():
    det = TurningPointDetector(R)
    assert det.update(_sample(0.0, 0.01, 0.0)) is None  # at rest: no direction yet
    assert det.moving == 0
    assert det.update(_sample(0.001, 0.011, 0.5, rx=1.0)) is None
    assert det.update(_sample(0.002, 0.012, 0.2, rx=2.0)) is None
    tp = det.update(_sample(0.003, 0.0119, -0.1, rx=3.0))
    assert tp is not None and tp.side is Side.TDC
    assert (tp.t, tp.x_p, tp.rod_load_x, tp.detected_t) == (0.002, 0.012, 2.0, 0.003)
    assert det.moving == -1


def _noisy(samples: list[Sample], sx: float, sv: float, seed: int) -> list[Sample]:
    rng = np.random.default_rng(seed)
    out = []
    for s in samples:
        nx, nv = rng.normal(0.0, sx), rng.normal(0.0, sv)
        out.append(_sample(s.t, s.x_p + nx, s.v_p + nv))
    return out


def test_noise_chatters_the_bare_sign_test_but_not_the_hysteresis_detector():
    freq, amp, duration = 5.0, 0.02, 6.0
    clean = _sine(amp, freq, duration)
    n_true = len(_detect(clean, TurningPointDetector(R)))
    noisy = _noisy(clean, sx=20e-6, sv=0.03, seed=3)
    # The noise is strong enough to matter: the plain sign test counts far too many reversals.
    assert len(_detect(noisy, TurningPointDetector(R))) > 1.5 * n_true
    det = TurningPointDetector(
        R, velocity_hysteresis=0.09, position_hysteresis=100e-6, min_interval=0.02
    )
    tps = _detect(noisy, det)
    assert len(tps) == n_true
    assert [tp.side for tp in tps] == [Side.TDC, Side.BDC] * (n_true // 2) + [Side.TDC] * (
        n_true % 2
    )
    for tp in tps[2:]:
        assert tp.period == pytest.approx(1.0 / freq, abs=0.01)
        assert abs(abs(tp.x_p) - amp) < 5 * 20e-6  # the extreme sample, up to the noise


def test_detector_rejects_bad_settings():
    with pytest.raises(ValueError, match=r"r = 0\.0"):
        TurningPointDetector(0.0)
    with pytest.raises(ValueError, match=r"min_interval = -1"):
        TurningPointDetector(R, min_interval=-1.0)


def _free_run(
    theta0: float, duration: float, params: PlantParams, rig: ImperfectionParams | None = None
):
    plant = PlantCore(params, theta0, imperfection=rig)
    out = [plant.sample()]
    for _ in range(round(duration / plant.dt)):
        out.append(plant.step(0.0))
    return out


@pytest.mark.parametrize("theta0_deg", [30.0, 140.0])
def test_simulated_free_oscillation_period_matches_eq5(theta0_deg):
    p = PlantParams(c=0.0)
    theta0 = math.radians(theta0_deg)
    duration = 12.0
    tps = _detect(_free_run(theta0, duration, p), TurningPointDetector(p.r))
    t_os = oscillation_period(p, theta0)
    n_half = int(2.0 * duration / t_os)
    assert len(tps) in (n_half, n_half - 1)  # the last half period may end after the run
    assert all(a.side is not b.side for a, b in itertools.pairwise(tps))
    # Released above the rest angle (x_p < 0 side for 140°) the piston first moves the other way.
    first_side = Side.BDC if kinematics.x_p(theta0, p) > 0.0 else Side.TDC
    assert tps[0].side is first_side
    for side in Side:
        times = [tp.t for tp in tps if tp.side is side]
        measured = (times[-1] - times[0]) / (len(times) - 1)
        assert measured == pytest.approx(t_os, abs=2 * DT / (len(times) - 1))
    # Free oscillation (C = 0): every turning point is an oscillation end short of the dead centre
    # with the same shortfall on its side (energy conserved).
    for side in Side:
        errs = [tp.position_error for tp in tps if tp.side is side]
        assert np.ptp(errs) < 2e-6 and all(tp.shortfall > 1e-3 for tp in tps if tp.side is side)


def test_simulated_rotation_turning_points_are_the_dead_centres_each_once():
    p = PlantParams(c=0.0)  # undamped: it keeps rotating
    plant = PlantCore(p, 0.3, 60.0)
    det = TurningPointDetector(p.r)
    rot = RotationDetector(angle_hysteresis=0.01)
    tps, passages = [], []
    s = plant.sample()
    while plant.t < 1.5:
        if (ps := rot.update(s)) is not None:
            passages.append(ps)
        if (tp := det.update(s)) is not None:
            tps.append(tp)
        s = plant.step(0.0)
    assert len(tps) >= 6
    assert len(tps) == len(passages)
    for tp, ps in zip(tps, passages, strict=True):
        assert tp.side is ps.dead_centre
        # At the dead centre to within one sample of crank travel δ = θ̇ dt, i.e. within
        # x_p'' δ² / 2 of ∓r.
        delta = abs(tp.theta_dot) * DT
        assert abs(tp.theta - ps.angle) <= delta
        assert abs(tp.position_error) <= 0.5 * p.r * (1.0 + p.r / p.l) * delta**2
        assert abs(tp.detected_t - ps.t) <= DT * 1.001  # the 0.01 rad passage hysteresis


def test_rig_noise_and_differentiated_velocity_need_the_hysteresis():
    """Encoder noise on x_p and a velocity differentiated from it, as a rig driver would have."""
    p = PlantParams()
    rig = ImperfectionParams(seed=7, x_p_noise_std=20e-6, x_p_resolution=5e-6, theta_noise_std=1e-3)
    samples = _free_run(math.radians(60.0), 6.0, p, rig)
    true_count = len(_detect(_free_run(math.radians(60.0), 6.0, p), TurningPointDetector(p.r)))
    diffed = [samples[0]] + [
        _sample(b.t, b.x_p, (b.x_p - a.x_p) / DT) for a, b in itertools.pairwise(samples)
    ]
    assert len(_detect(diffed, TurningPointDetector(p.r))) > 3 * true_count
    det = TurningPointDetector(
        p.r, velocity_hysteresis=0.05, position_hysteresis=150e-6, min_interval=0.02
    )
    assert len(_detect(diffed, det)) == true_count


# ---- rotation -------------------------------------------------------------------------------


def _theta_samples(thetas: list[float]) -> list[Sample]:
    return [
        Sample(
            t=k * DT,
            theta=th,
            theta_dot=0.0,
            x_p=0.0,
            v_p=0.0,
            rod_load_x=0.0,
            rod_load_y=0.0,
            force=0.0,
        )
        for k, th in enumerate(thetas)
    ]


def _feed(det: RotationDetector, samples: list[Sample]) -> list[tuple[float, bool, int]]:
    states = []
    for s in samples:
        det.update(s)
        states.append((s.t, det.rotating, det.direction))
    return states


@pytest.mark.parametrize("direction", [+1, -1])
def test_rotation_after_two_passages_in_one_direction(direction):
    omega = 30.0 * direction
    thetas = [1.5 + omega * k * DT for k in range(400)]  # from 1.5 rad over 12 rad
    det = RotationDetector()
    passages = [ps for s in _theta_samples(thetas) if (ps := det.update(s)) is not None]
    # θ from 1.5 rad: CCW passes π (BDC) then 2π (TDC); CW passes 0 (TDC) then -π (BDC).
    first = Side.BDC if direction > 0 else Side.TDC
    assert [ps.dead_centre for ps in passages[:2]] == [
        first,
        Side.TDC if first is Side.BDC else Side.BDC,
    ]
    assert all(ps.direction == direction for ps in passages)
    assert len(passages) == 4  # 12 rad of travel from 1.5 rad
    det.reset()
    states = _feed(det, _theta_samples(thetas))
    t_second = passages[1].t
    assert all(not rot for t, rot, _ in states if t < t_second)
    assert all(rot and d == direction for t, rot, d in states if t >= t_second)


def test_oscillation_never_rotates_and_a_reversal_ends_rotation():
    osc = [1.48 + 1.4 * math.sin(2 * math.pi * 4.0 * k * DT) for k in range(3000)]
    det = RotationDetector()
    assert not any(rot for _, rot, _ in _feed(det, _theta_samples(osc)))
    assert det.last_passage is None
    # Rotate CCW for three half-turns, then fall back short of the next dead centre.
    up = [0.2 + 30.0 * k * DT for k in range(300)]  # to 9.2 rad: passes π, 2π (rotating)
    back = [up[-1] - 20.0 * k * DT for k in range(1, 20)]  # turns back before 3π
    det.reset()
    states = _feed(det, _theta_samples(up + back))
    i_turn = len(up)
    assert states[i_turn - 1][1] is True
    assert states[-1][1] is False and states[-1][2] == 0


def test_rotation_timeout_and_angle_noise():
    # A crank that stops dead just past a dead centre: rotating until the timeout.
    thetas = [2.8 + 30.0 * k * DT for k in range(200)] + [8.8] * 1500
    det = RotationDetector(timeout=0.5)
    states = _feed(det, _theta_samples(thetas))
    t_last_passage = det.last_passage.t
    assert any(rot for _, rot, _ in states)
    assert all(not rot for t, rot, _ in states if t > t_last_passage + 0.5 + DT)
    # Encoder noise around a dead centre: one passage with hysteresis, several without.
    rng = np.random.default_rng(5)
    slow = [math.pi - 0.02 + 0.5 * k * DT + rng.normal(0.0, 3e-3) for k in range(100)]
    det = RotationDetector(angle_hysteresis=0.01)
    counted = [ps for s in _theta_samples(slow) if (ps := det.update(s)) is not None]
    assert len(counted) == 1 and counted[0].dead_centre is Side.BDC
    det0 = RotationDetector(angle_hysteresis=0.0)
    chatter = [ps for s in _theta_samples(slow) if (ps := det0.update(s)) is not None]
    assert len(chatter) > 1
