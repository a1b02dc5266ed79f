"""Run analysis (slidercrank_analysis.analysis): synthetic series with known answers, offline runs.

No ROS: the arrays are built by hand or by the offline cores, exactly as a bag would give them.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from slidercrank_analysis import analysis as ana
from slidercrank_analysis import offline as ctl_offline
from slidercrank_analysis.report import markdown, summary_dict
from slidercrank_bag.reader import TopicArrays
from slidercrank_controller.control_params import ControllerParams
from slidercrank_model.kinematics import dx_p_dtheta
from slidercrank_model.physical_params import PlantParams

DT = 1e-3
P = PlantParams()
DURATION = 16.0  # closed-loop start-up: rotation at ≈ 7 s, settled by ≈ 14 s


def sine_samples(
    f: float, amp: float, duration: float, phase: float = 0.3, **cols: np.ndarray
) -> ana.SampleArrays:
    """x_p = amp sin(2π f t + phase) with its exact velocity; other columns zero unless given."""
    t = np.arange(round(duration / DT) + 1) * DT
    w = 2.0 * math.pi * f
    base = {
        "t": t,
        "theta": np.full(t.shape, 1.5),
        "theta_dot": np.zeros(t.shape),
        "x_p": amp * np.sin(w * t + phase),
        "v_p": amp * w * np.cos(w * t + phase),
        "force": np.zeros(t.shape),
        "rod_load_x": np.zeros(t.shape),
        "rod_load_y": np.zeros(t.shape),
    }
    base.update(cols)
    return ana.SampleArrays(**base)


# ---- turning points and frequency on a sine of known frequency ---------------------------------


@pytest.mark.parametrize("f", [3.7, 4.85, 5.3])
def test_sine_gives_its_frequency_and_turning_points(f):
    s = sine_samples(f, 0.02, 10.0)
    tps = ana.find_turning_points(s)
    # phase 0.3: maxima at (π/2 − 0.3 + 2πk)/ω, minima half a period later.
    w = 2.0 * math.pi * f
    t_max = (math.pi / 2 - 0.3 + 2 * math.pi * np.arange(60)) / w
    t_max = t_max[(t_max > 0) & (t_max < 10.0 - DT)]
    tdc = tps.t[tps.side == ana.SIDE_TDC]
    assert tdc.size == t_max.size
    # Linear interpolation of the v_p zero crossing: error O((ω dt)² dt), far below one sample.
    assert np.max(np.abs(tdc - t_max)) < 2e-6
    assert np.all(np.diff(tps.side) != 0)  # sides alternate
    assert np.all(tps.x_p[tps.side == ana.SIDE_TDC] > 0.0199)
    assert np.all(tps.x_p[tps.side == ana.SIDE_BDC] < -0.0199)
    assert ana.steady_frequency(tps, cycles=10) == pytest.approx(f, rel=1e-6)
    fr = ana.operating_frequency(tps)
    assert np.allclose(fr.frequency, f, rtol=1e-5)
    assert fr.t.size == len(tps) - 2  # the first turning point of each side has no period


def test_noisy_sine_with_hysteresis_finds_each_turning_point_once():
    f = 4.5
    clean = sine_samples(f, 0.02, 6.0)
    rng = np.random.default_rng(3)
    noisy = dataclasses.replace(
        clean,
        x_p=clean.x_p + rng.normal(0.0, 2e-5, clean.t.size),
        v_p=clean.v_p + rng.normal(0.0, 2e-2, clean.t.size),
    )
    n_clean = len(ana.find_turning_points(clean))
    assert len(ana.find_turning_points(noisy)) > n_clean  # the bare sign test chatters
    tps = ana.find_turning_points(noisy, position_hysteresis=1e-3)
    assert len(tps) == n_clean
    assert np.all(np.diff(tps.side) != 0)
    assert ana.steady_frequency(tps, cycles=10) == pytest.approx(f, rel=2e-3)


def test_steady_frequency_needs_enough_cycles():
    tps = ana.find_turning_points(sine_samples(5.0, 0.02, 1.0))
    assert math.isnan(ana.steady_frequency(tps, cycles=10))
    assert ana.steady_frequency(tps, cycles=3) == pytest.approx(5.0, rel=1e-6)


# ---- dead centres and rotation ---------------------------------------------------------------


def test_passages_and_rotation_onset_of_a_uniform_rotation():
    omega = 20.0
    t = np.arange(0, 2001) * DT
    theta = 1.0 + omega * t
    p = ana.dead_centre_passages(t, theta)
    m = np.arange(1, 14)  # π ... 13π lie in (1, 41]
    assert np.array_equal(p.m, m)
    assert np.all(p.direction == 1)
    assert np.allclose(p.t, (m * math.pi - 1.0) / omega, atol=1e-12)
    on = ana.rotation_onset(p, t_end=float(t[-1]))
    assert on.reached and on.rotating_at_end and on.direction == 1
    assert on.t_onset == pytest.approx((math.pi - 1.0) / omega)
    assert on.t_confirmed == pytest.approx((2 * math.pi - 1.0) / omega)
    assert on.revolutions == pytest.approx(6.5)


def test_clockwise_rotation_and_hysteresis():
    t = np.arange(0, 1001) * DT
    theta = 5.0 - 30.0 * t + 0.004 * np.sin(2 * math.pi * 300 * t)  # with a little "noise"
    p0 = ana.dead_centre_passages(t, theta)
    p = ana.dead_centre_passages(t, theta, hysteresis=0.01)
    assert np.all(p.direction == -1)
    assert np.array_equal(p.m, np.arange(1, -8, -1))  # π, 0, −π ... −7π (θ: 5 → −25 rad)
    assert len(p0) >= len(p)
    on = ana.rotation_onset(p, float(t[-1]))
    assert on.reached and on.direction == -1
    # Noise on θ: without the band every dead centre is passed back and forth and the rotation
    # is broken into runs of one; with it, one passage each, at a time of a real crossing.
    rng = np.random.default_rng(1)
    noisy = 5.0 - 30.0 * t + rng.normal(0.0, 0.04, t.size)
    p_raw = ana.dead_centre_passages(t, noisy)
    p_h = ana.dead_centre_passages(t, noisy, hysteresis=0.15)
    assert len(p_raw) > len(p_h) == 9
    assert np.allclose(p_h.t, (5.0 - np.arange(1, -8, -1) * math.pi) / 30.0, atol=5e-3)
    on_h, on_raw = ana.rotation_onset(p_h, float(t[-1])), ana.rotation_onset(p_raw, float(t[-1]))
    assert on_h.rotating_at_end and on_h.revolutions == 4.5
    assert not on_raw.rotating_at_end and on_raw.revolutions == 4.5
    # Noise-free: the band changes no time.
    clean = 1.0 + 20.0 * t
    assert np.allclose(
        ana.dead_centre_passages(t, clean, 0.01).t, ana.dead_centre_passages(t, clean).t, atol=1e-12
    )


def test_oscillation_around_a_dead_centre_is_not_rotation():
    # θ swinging ±0.3 rad about BDC passes π back and forth but never the next dead centre.
    t = np.arange(0, 3001) * DT
    theta = math.pi + 0.3 * np.sin(2 * math.pi * 2.0 * t)
    p = ana.dead_centre_passages(t, theta)
    assert len(p) >= 10
    assert set(p.m.tolist()) == {1}
    on = ana.rotation_onset(p, float(t[-1]))
    assert not on.reached and math.isnan(on.t_onset) and on.direction == 0
    # And a crank that never reaches a dead centre has no passages at all.
    assert len(ana.dead_centre_passages(t, 1.5 + 0.5 * np.sin(t))) == 0


def test_rotation_stopping_is_not_rotating_at_end():
    t = np.arange(0, 4001) * DT
    theta = np.where(t < 1.0, 1.0 + 20.0 * t, 21.0)  # rotates for 1 s, then stops
    on = ana.rotation_onset(ana.dead_centre_passages(t, theta), float(t[-1]), timeout=1.0)
    assert on.reached and not on.rotating_at_end


# ---- rod load ----------------------------------------------------------------------------


def test_rod_load_peaks_of_a_known_series():
    f, duration = 5.0, 4.0
    s0 = sine_samples(f, 0.02, duration, phase=math.pi / 2)  # starts at a maximum (TDC side)
    t = s0.t
    # Load: 1 N + a bump of (2 + cycle index) N in the middle of each cycle, and 0.5 N more at
    # the TDC-side turning points (t = k / f) than elsewhere.
    cycle = np.floor(t * f)
    frac = t * f - cycle
    bump = (2.0 + cycle) * np.exp(-(((frac - 0.75) / 0.02) ** 2))
    at_tdc = 0.5 * np.exp(-(((frac - np.rint(frac)) / 0.01) ** 2))
    load = 1.0 + bump + at_tdc
    s = dataclasses.replace(s0, rod_load_x=load * 0.6, rod_load_y=load * 0.8)
    assert np.allclose(s.rod_load, load)
    tps = ana.find_turning_points(s)
    tdc = tps.side == ana.SIDE_TDC
    assert np.allclose(tps.rod_load[tdc], 1.5, atol=1e-6)
    assert np.allclose(tps.rod_load[~tdc], 1.0, atol=1e-6)
    peaks = ana.cycle_peaks(s, tps)
    # BDC-side turning points at t = (k + 0.5)/f: cycle k+0.5 .. k+1.5 holds the bump of k+1.
    k = np.rint(peaks.t_start * f - 0.5)
    assert np.allclose(peaks.peak, 1.0 + 2.0 + k, atol=1e-3)
    onset = ana.RotationOnset(True, 1.0, 1.0, 1, True, 3.0)
    rl = ana.rod_load_figures(s, tps, onset, P, cycles=5, startup_margin=0.5)
    assert rl.turning_points_mean == pytest.approx(1.25, abs=1e-6)  # 10 TPs, half of each side
    assert rl.turning_points_max == pytest.approx(1.5, abs=1e-6)
    assert rl.cycle_peak_max == pytest.approx(peaks.peak[-1])
    assert rl.cycle_peak_mean == pytest.approx(np.mean(peaks.peak[-5:]))
    # Start-up: up to 1.5 s, the largest bump there is cycle 0's at t = 0.15 s ... cycle 1's.
    m = s.t <= 1.5
    assert rl.startup_peak == pytest.approx(float(np.max(load[m])))
    assert rl.startup_peak_t <= 1.5
    assert rl.nominal == pytest.approx(760.0 * 0.0221)


# ---- actuator ------------------------------------------------------------------------------


def test_work_of_a_known_force():
    amp, f = 0.02, 5.0
    s0 = sine_samples(f, amp, 2.0, phase=0.0)
    # F = +2 N while the piston moves up, −1 N while it moves down: always motoring,
    # ∫F v dt = 2·(2 amp) + 1·(2 amp) per cycle; 10 full cycles.
    force = np.where(s0.v_p > 0.0, 2.0, -1.0)
    force = np.concatenate(([0.0], force[:-1]))  # force[k] acts over the step ending at k
    s = dataclasses.replace(s0, force=force)
    net, absolute, cum = ana.actuator_work(s)
    assert net == pytest.approx(10 * 3.0 * 2 * amp, rel=2e-3)
    assert absolute == pytest.approx(net, rel=1e-3)
    assert cum[-1] == pytest.approx(absolute)
    # A braking force gives negative net work and the same absolute work.
    net_b, abs_b, _ = ana.actuator_work(dataclasses.replace(s, force=-force))
    assert net_b == pytest.approx(-net) and abs_b == pytest.approx(absolute)
    # Constant force: exactly F (x_end − x_0).
    net_c, _, _ = ana.actuator_work(dataclasses.replace(s, force=np.full(s.t.shape, 1.5)))
    assert net_c == pytest.approx(1.5 * (s.x_p[-1] - s.x_p[0]), abs=1e-15)


def test_pulse_series():
    t = np.arange(20) * 0.1
    f = np.array([0, 0, 1.0, 1.0, 1.0, 0, 0, -1.2, -1.2, 0, 1.1, 1.1, 0, 0, -1.3, 0, 0, 0, 0, 0.9])
    ps = ana.pulse_series(t, f)
    assert np.allclose(ps.height, [1.0, -1.2, 1.1, -1.3, 0.9])
    assert np.allclose(ps.t_start, [0.2, 0.7, 1.0, 1.4, 1.9])
    assert np.allclose(ps.duration, [0.3, 0.2, 0.2, 0.1, 0.1])
    onset = ana.RotationOnset(True, 1.05, 1.1, 1, True, 1.0)
    pf = ana.pulse_figures(ps, onset, cycles=2)
    assert (pf.first_positive, pf.first_negative) == (1.0, -1.2)
    assert (pf.at_rotation_positive, pf.at_rotation_negative) == (1.1, -1.2)
    assert pf.final_positive == pytest.approx(1.0) and pf.final_negative == pytest.approx(-1.25)
    assert (pf.max_positive, pf.min_negative) == (1.1, -1.3)
    assert (pf.count_positive, pf.count_negative) == (3, 2)


def test_equivalent_mass_is_eq7():
    t = np.arange(0, 501) * DT
    theta = 0.4 + 8.0 * t + 2.0 * t**2
    theta_dot = 8.0 + 4.0 * t
    v_p = dx_p_dtheta(theta, P) * theta_dot
    s = ana.SampleArrays(t, theta, theta_dot, np.zeros_like(t), v_p, *(np.zeros_like(t),) * 3)
    tps = ana.find_turning_points(s)
    em = ana.equivalent_mass_series(s, tps, P)
    ok = np.abs(v_p) > 1e-3
    assert np.allclose(em.m_eq[ok], P.I_r * theta_dot[ok] ** 2 / v_p[ok] ** 2, rtol=1e-9)
    # At a dead centre Eq. 7 is infinite (at θ = π numerically so: sin π = 1.2e-16).
    dc = dataclasses.replace(s, theta=np.where(t < 0.25, 0.0, math.pi))
    m_dc = ana.equivalent_mass_series(dc, tps, P).m_eq
    assert np.all(np.isinf(m_dc[t < 0.25])) and np.all(m_dc[t >= 0.25] > 1e25)


# ---- topic counts ------------------------------------------------------------------------


def test_topic_counts_against_the_publishers_counters():
    ns = "/slidercrank"
    n = 1000
    stamps = np.arange(n, dtype=np.int64) * 1_000_000
    js = np.delete(stamps, [0, 1, 500])  # two missed at the start, one inside
    status = ana.StatusArrays(
        t=np.array([0.5, 0.9]), fields={"samples_published": np.array([501.0, 901.0])}
    )
    ctrl = ana.StatusArrays(
        t=np.array([0.9]),
        fields={"commands_sent": np.array([1000.0]), "turning_points": np.array([9.0])},
    )
    seq = np.delete(np.arange(n), [10, 11])
    commands = ana.CommandArrays(seq * 1e-3, seq * 1e-3, seq.astype(np.int64), np.zeros(seq.size))
    run = ana.RunData(
        samples=sine_samples(5.0, 0.02, 0.1),
        commands=commands,
        plant_status=status,
        controller_status=ctrl,
        recorded={
            f"{ns}/joint_states": js.size,
            f"{ns}/rod_load": n,
            f"{ns}/actuator_command": seq.size,
            f"{ns}/turning_point": 9,
            "/rosout": 4,
        },
        topic_stamps={f"{ns}/joint_states": js, f"{ns}/rod_load": stamps},
    )
    c = ana.topic_counts(run)
    assert c[f"{ns}/joint_states"].published == 901
    assert c[f"{ns}/joint_states"].recorded_until == 898  # stamps 0..900 ms minus 3
    assert c[f"{ns}/joint_states"].lost == 3
    assert c[f"{ns}/joint_states"].gaps == 1  # the two at the start are before the first stamp
    assert c[f"{ns}/rod_load"].lost == 0 and c[f"{ns}/rod_load"].gaps == 0
    assert c[f"{ns}/actuator_command"].gaps == 2
    assert c[f"{ns}/actuator_command"].published == 1000
    assert c[f"{ns}/turning_point"].lost == 0
    assert c["/rosout"].published is None and c["/rosout"].lost is None


def test_timing_figures_skip_the_start_up_window():
    fields = {
        "achieved_rate": np.array([200.0, 999.0, 1001.0]),
        "nominal_rate": np.full(3, 1000.0),
        "period_jitter_p50": np.array([0.5, 1e-5, 3e-5]),
        "period_jitter_p99": np.array([0.9, 2e-4, 1e-4]),
        "period_jitter_max": np.array([1.0, 5e-4, 3e-4]),
        "command_latency_p50": np.array([0.1, 2e-4, 4e-4]),
        "command_latency_p99": np.array([0.2, 6e-4, 8e-4]),
        "command_latency_max": np.array([0.3, 9e-4, 1e-3]),
        "deadline_misses": np.array([0.0, 1.0, 2.0]),
        "commands_received": np.array([10.0, 100.0, 200.0]),
        "fault": np.zeros(3),
    }
    tm = ana.timing_figures(ana.StatusArrays(np.array([0.1, 0.2, 0.3]), fields), None)
    assert tm.windows == 2
    assert tm.achieved_rate_mean == pytest.approx(1000.0)
    assert tm.achieved_rate_min == pytest.approx(999.0)
    assert tm.jitter_p50 == pytest.approx(2e-5)
    assert tm.jitter_p99 == pytest.approx(2e-4)
    assert tm.jitter_max == pytest.approx(5e-4)
    assert tm.latency_max == pytest.approx(1e-3)
    assert tm.deadline_misses == 2 and tm.commands_received == 200
    assert tm.samples_dropped_by_controller == tm.samples_skipped_by_controller == -1
    # The controller's counters come from its last status; an older bag has no samples_skipped.
    plant = ana.StatusArrays(np.array([0.1, 0.2, 0.3]), fields)
    ctrl = {"samples_dropped": np.array([0.0, 3.0]), "samples_skipped": np.array([5.0, 42.0])}
    tm = ana.timing_figures(plant, ana.StatusArrays(np.array([0.1, 0.2]), ctrl))
    assert (tm.samples_dropped_by_controller, tm.samples_skipped_by_controller) == (3, 42)
    del ctrl["samples_skipped"]
    tm = ana.timing_figures(plant, ana.StatusArrays(np.array([0.1, 0.2]), ctrl))
    assert (tm.samples_dropped_by_controller, tm.samples_skipped_by_controller) == (3, -1)


# ---- an offline closed-loop start-up -----------------------------------------------------------


@pytest.fixture(scope="module")
def closed_loop():
    """16 s closed-loop start-up from rest (default law): the lockstep loop, as arrays, analysed."""
    ref = ctl_offline.run(P, ControllerParams(), DURATION)
    return ref.data, ref.analysis, ref


def test_offline_start_up_reaches_rotation_like_the_controller_says(closed_loop):
    _, an, ref = closed_loop
    assert an.onset.reached and an.onset.rotating_at_end
    assert ref.rotation_time == an.onset.t_confirmed
    assert an.onset.t_onset < an.onset.t_confirmed
    # The controller's own flag comes at a turning point after the second dead centre.
    assert an.onset.t_confirmed < an.onset.t_controller < an.onset.t_confirmed + 0.25
    # Energy and peak force: the same sums over the loop's commands (all within the force limit,
    # so the guard passes them unchanged) and sample positions.
    x = np.array([s.x_p for s in ref.lockstep.samples])
    f = np.asarray(ref.lockstep.commands)
    assert an.actuator.energy_net == pytest.approx(float(np.sum(f[:-1] * np.diff(x))), rel=1e-9)
    assert an.actuator.peak_command == float(np.max(np.abs(f)))
    # The paper's start-up: the nominal load (≈ k r ≈ 17 N) is transmitted once before rotation.
    assert 0.8 * P.k * P.r < an.rod_load.startup_peak < 1.3 * P.k * P.r


def test_offline_turning_points_from_samples_match_the_events(closed_loop):
    run, an, _ = closed_loop
    ev = an.turning_points
    assert ev.source == "events"
    found = ana.find_turning_points(run.samples)
    assert found.source == "samples"
    assert len(found) == len(ev)
    assert np.array_equal(found.side, ev.side)
    assert np.allclose(found.rod_load, ev.rod_load, rtol=0, atol=1e-12)
    assert np.allclose(found.x_p, ev.x_p, rtol=0, atol=1e-15)
    # The events carry the extreme sample's time; refined, they match the interpolated crossing.
    raw = run.turning_points
    assert np.max(np.abs(raw.t - ev.t)) <= DT and np.any(raw.t != ev.t)
    assert np.max(np.abs(found.t - ev.t)) < 1e-12


def test_offline_frequency_dips_before_rotation_then_jumps(closed_loop):
    """Paper Fig. 10: the frequency falls as the oscillation grows, then jumps at rotation."""
    _, an, _ = closed_loop
    fr = an.frequency
    t_rot = an.onset.t_confirmed
    before = fr.frequency[fr.t < t_rot - 0.5]
    i_min = int(np.argmin(fr.frequency))
    assert abs(fr.t[i_min] - t_rot) < 0.5  # the minimum is at the onset of rotation
    assert before[0] - fr.frequency[i_min] > 0.5  # a clear dip from the small-amplitude start
    assert np.all(np.diff(before[2:]) < 0.05)  # falling (up to a cycle's quantisation)
    assert an.steady_frequency > fr.frequency[i_min] + 0.8  # and back up once rotating
    # Fig. 6b: the turning points approach ∓r from inside and reach them once rotating.
    a = an.amplitude
    assert np.all(a.x_bdc >= -P.r - 1e-9) and np.all(a.x_tdc <= P.r + 1e-9)
    # (up to the sampling: the extreme sample lies within (ω dt)² r (1 + r/l) / 2 of ∓r)
    assert abs(a.error_bdc[-1]) < 2e-5 and abs(a.error_tdc[-1]) < 2e-5
    # Fig. 11: the equivalent crank mass grows while oscillating, inf once rotating.
    em = an.equivalent_mass
    osc = em.m_eq_cycle_max[em.t_cycle < t_rot - 1.0]
    assert osc[-1] > 5 * osc[0]
    assert np.all(np.isinf(em.m_eq_cycle_max[em.t_cycle > t_rot + 0.5]))


def test_offline_pulses_and_steady_load(closed_loop):
    _, an, _ = closed_loop
    pf = an.pulse_figures
    assert pf.first_positive > 0.0 > pf.first_negative
    assert pf.count_positive >= 40 and abs(pf.count_positive - pf.count_negative) <= 1
    # The position loop raised the pulses until rotation.
    assert pf.at_rotation_positive > pf.first_positive
    assert pf.at_rotation_negative < pf.first_negative
    # The paper's steady claim: rod load at the turning points below 10 % of k r.
    assert an.rod_load.turning_points_mean < 0.1 * P.k * P.r
    assert an.rod_load.cycle_peak_mean > an.rod_load.turning_points_mean
    assert an.actuator.energy_abs >= an.actuator.energy_net > 0.0


# ---- a recording that started after the plant (issue 25) ----------------------------------------


def _bag_arrays(run: ana.RunData, start_s: float) -> dict[str, TopicArrays]:
    """The topic arrays a bag of ``run`` holds when its recorder joined at ``start_s``: the
    lockstep stamps (sample k at k ms), a plant status after every 100th sample and a
    controller status every 100 ms (as the nodes publish them), nothing stamped before."""
    ns = "/slidercrank"
    s, cmd, tp = run.samples, run.commands, run.turning_points
    assert cmd is not None and tp is not None
    k = np.arange(len(s), dtype=np.int64)
    stamps = k * 1_000_000
    keep = stamps >= round(start_s * 1e9)

    def topic(name: str, stamp_ns: np.ndarray, mask: np.ndarray, **fields: np.ndarray):
        cols = {f: np.asarray(v, dtype=float)[mask] for f, v in fields.items()}
        st = stamp_ns[mask]
        return TopicArrays(f"{ns}/{name}", "", st.copy(), st.copy(), st, cols)

    js = topic(
        "joint_states", stamps, keep,
        **{"position.crank_joint": s.theta, "velocity.crank_joint": s.theta_dot,
           "position.piston_joint": s.x_p, "velocity.piston_joint": s.v_p,
           "effort.piston_joint": s.force},
    )  # fmt: skip
    rl = topic("rod_load", stamps, keep, **{"force.x": s.rod_load_x, "force.y": s.rod_load_y})
    at = k % 100 == 0
    ps = topic(
        "plant_status", stamps[at], keep[at],
        samples_published=k[at] + 1, nominal_rate=np.full(at.sum(), 1000.0),
    )  # fmt: skip
    seq = cmd.sequence
    cmd_stamps = np.rint(cmd.sample_t * 1e9).astype(np.int64)
    ca = topic(
        "actuator_command", cmd_stamps, cmd_stamps >= round(start_s * 1e9),
        sample_stamp=cmd.sample_t, sequence=seq, force=cmd.force,
    )  # fmt: skip
    tp_stamps = np.rint(tp.t * 1e9).astype(np.int64)
    tpa = topic(
        "turning_point", tp_stamps, tp_stamps >= round(start_s * 1e9),
        time=tp.t, side=tp.side, piston_position=tp.x_p, crank_angle=tp.theta,
        rod_load=tp.rod_load, rod_load_x=tp.rod_load_x, frequency=np.nan_to_num(tp.frequency),
        rotating=tp.rotating, pulse_height_positive=tp.pulse_positive,
        pulse_height_negative=tp.pulse_negative, index=np.arange(len(tp)),
    )  # fmt: skip
    # The controller's last status comes before its last turning point (it counts 97 of 98).
    cs_at = stamps[at][stamps[at] < tp_stamps[-1]]
    cs = topic(
        "controller_status", cs_at, cs_at >= round(start_s * 1e9),
        commands_sent=cs_at // 1_000_000 + 1,
        turning_points=np.searchsorted(tp_stamps, cs_at, side="right"),
        samples_dropped=np.zeros(cs_at.size),
    )  # fmt: skip
    return {a.topic: a for a in (js, rl, ps, ca, tpa, cs)}


def test_a_recording_that_started_late_counts_from_the_plants_first_sample(closed_loop):
    """The recorder joined 3 s after the plant: no loss, 3000 samples 'not recorded (started
    late)', times (rotation) from the plant's first sample, no second publisher suspected."""
    offline, an_offline, _ = closed_loop
    full = ana.run_data_from_arrays(_bag_arrays(offline, 0.0))
    assert full.time_origin_ns == 0 and np.array_equal(full.samples.t, offline.samples.t)
    late = ana.run_data_from_arrays(_bag_arrays(offline, 3.0))
    assert late.plant_first_stamp_ns == 0 and "plant's first sample" in late.time_origin
    assert late.samples.t[0] == 3.0
    an_late = ana.analyse(late)
    assert an_late.onset.t_confirmed == an_offline.onset.t_confirmed > 3.0
    counts = ana.topic_counts(late)
    for name in ("joint_states", "rod_load"):
        c = counts[f"/slidercrank/{name}"]
        assert (c.lost, c.not_recorded_at_start, c.gaps) == (0, 3000, 0), c
    c = counts["/slidercrank/actuator_command"]
    assert c.lost == 0 and c.not_recorded_at_start == int(np.sum(offline.commands.sample_t < 3))
    c = counts["/slidercrank/turning_point"]
    assert c.lost == 0 and c.recorded_until + c.not_recorded_at_start == c.published
    assert c.recorded > c.recorded_until  # those after the controller's last status
    c = counts["/slidercrank/plant_status"]
    assert (c.lost, c.not_recorded_at_start) == (0, 30), c
    summary = summary_dict(late, an_late)
    assert summary["messages_lost_total"] == 0 and summary["topics_over_counted"] == []
    assert summary["time_to_rotation_s"] == an_offline.onset.t_confirmed
    text = markdown(summary, Path("bag"))
    assert "not recorded (started late)" in text and "messages lost" not in text
    assert "second plant" not in text and "two plants" not in text


def test_passages_are_the_controllers_rotation_detector_over_a_whole_run(closed_loop):
    """One definition, two forms: the controller's online RotationDetector and the analysis'
    whole-run passages find the same dead centres in the same direction, with the same band."""
    from slidercrank_controller.turning_points import RotationDetector, Side
    from slidercrank_interface.sample import Sample

    run, _, _ = closed_loop
    s = run.samples
    h = 0.01
    det = RotationDetector(angle_hysteresis=h)
    online = []
    names = ("t", "theta", "theta_dot", "x_p", "v_p", "rod_load_x", "rod_load_y", "force")
    for i in range(len(s)):
        sample = Sample(**{f: float(getattr(s, f)[i]) for f in names})
        if (p := det.update(sample)) is not None:
            online.append(p)
    whole = ana.dead_centre_passages(s.t, s.theta, h)
    assert len(online) == len(whole) > 10
    assert [round(p.angle / math.pi) for p in online] == whole.m.tolist()
    assert [p.direction for p in online] == whole.direction.tolist()
    assert [p.dead_centre for p in online] == [
        Side.TDC if m % 2 == 0 else Side.BDC for m in whole.m
    ]
    # The detector confirms a passage at the sample beyond the band; the analysis reports the
    # interpolated crossing of mπ before it.
    assert np.all(np.asarray([p.t for p in online]) >= whole.t)


def test_a_renamed_plant_and_a_controller_elsewhere(closed_loop):
    """Plant as /rig/rig_driver, controller in /ctl (issue 23): the same run, the same counts."""
    offline, an_offline, _ = closed_loop
    moved = {}
    for topic, a in _bag_arrays(offline, 0.0).items():
        name = topic.rsplit("/", 1)[1]
        ns = "/rig" if name in ("joint_states", "rod_load", "plant_status") else "/ctl"
        moved[f"{ns}/{name}"] = dataclasses.replace(a, topic=f"{ns}/{name}")
    with pytest.raises(KeyError, match="lacks /slidercrank/joint_states"):
        ana.run_data_from_arrays(moved)
    run = ana.run_data_from_arrays(moved, namespace="/rig", controller_namespace="/ctl")
    an = ana.analyse(run)
    assert an.turning_points.source == "events" and len(an.turning_points) > 50
    assert an.onset.t_confirmed == an_offline.onset.t_confirmed
    assert an.rod_load.turning_points_mean == an_offline.rod_load.turning_points_mean
    counts = ana.topic_counts(run)
    assert counts["/ctl/actuator_command"].lost == 0 and counts["/rig/joint_states"].lost == 0
    assert counts["/ctl/turning_point"].published is not None
    # The plant's physics from its own section of the parameter file the bag holds.
    yaml_text = "rig_driver:\n  ros__parameters:\n    inertia_convention: paper\n    k: 700.0\n"
    custom = {"slidercrank.config.rig.yaml": yaml_text}
    assert ana.params_from_custom_data(custom, "rig_driver").k == 700.0
    assert ana.params_from_custom_data(custom, "plant").k == PlantParams().k


def test_a_report_folder_with_an_earlier_report_is_refused(tmp_path):
    """write_report never replaces an earlier report silently (issue 25): refused before the
    bag is read, the folder untouched."""
    from slidercrank_analysis.report import ReportExistsError, write_report

    out = tmp_path / "report"
    out.mkdir()
    (out / "summary.json").write_text("{}")
    with pytest.raises(ReportExistsError, match=r"summary.json exists \(an earlier report\)"):
        write_report(tmp_path / "no-bag", out, progress=None)
    assert sorted(p.name for p in out.iterdir()) == ["summary.json"]
    # With replace=True it goes on (and here fails on the missing bag, not on the folder).
    with pytest.raises(Exception) as exc:
        write_report(tmp_path / "no-bag", out, replace=True, progress=None)
    assert not isinstance(exc.value, ReportExistsError)


def test_a_second_commander_is_named_in_the_timing_figures_and_the_fault_by_name():
    """Issue 25.3: the report shows how many nodes published commands at once, and the kit's
    SECOND_COMMANDER / DEVICE faults by name (the names come from the one Fault definition)."""
    base = {"achieved_rate": np.full(3, 1000.0), "nominal_rate": np.full(3, 1000.0)}
    fields = {**base, "command_publishers": np.array([2.0, 1.0, 1.0]), "fault": np.array([0, 5, 5])}
    tm = ana.timing_figures(ana.StatusArrays(np.array([0.1, 0.2, 0.3]), fields), None)
    assert tm.command_publishers_max == 2  # the start-up window counts too
    assert tm.first_fault == tm.fault_at_end == "SECOND_COMMANDER"
    assert (
        ana.timing_figures(
            ana.StatusArrays(np.array([0.1]), {**base, "fault": np.array([4])}), None
        ).first_fault
        == "DEVICE"
    )
    # A bag of a plant without the field: unknown, not 0.
    older = ana.timing_figures(ana.StatusArrays(np.array([0.1, 0.2]), {"fault": np.zeros(2)}), None)
    assert older.command_publishers_max == -1
