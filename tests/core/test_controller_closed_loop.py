"""Closed loop from rest on the lockstep loop, against a narrow open-loop sweep, no ROS.

The figures are the report's (:mod:`slidercrank_analysis.merit`: steady = the last 10 cycles).

The sweep is recomputed here (a few pulse heights around the rod-load minimum, started spinning
so each settles in seconds), so the comparison is with what this model does, not with stored
numbers.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from slidercrank_analysis.offline import (
    PAPER_RATIO,
    OfflineRun,
    SweepPoint,
    best_points,
    run,
    sweep_point,
)
from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.laws import signed_axial_load
from slidercrank_controller.turning_points import Side
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams

P = PlantParams()
K_R = P.max_static_spring_force  # k r = 16.8 N, the nominal load (section 3: "17 N")


@pytest.fixture(scope="module")
def narrow_sweep() -> list[SweepPoint]:
    """Open loop along the paper's pulse ratio, around the rod-load minimum (~1.06 N, 5.1 Hz)."""
    return [
        sweep_point(P, f, -PAPER_RATIO * f, "spin", duration=12.0, cycles=20)
        for f in np.arange(1.035, 1.0851, 0.005)
    ]


@pytest.fixture(scope="module")
def default_run() -> OfflineRun:
    return run(P, ControllerParams(), 60.0)


def steady_tps(res: OfflineRun, cycles: int = 10) -> list:
    """The turning points of the steady state (the last ``cycles`` cycles)."""
    return [e.turning_point for e in res.events[-2 * cycles :]]


def test_narrow_sweep_brackets_the_minimum(narrow_sweep):
    assert all(p.rotating for p in narrow_sweep)
    loads = [p.figures["rod_load_turning_points_n"] for p in narrow_sweep]
    i = int(np.argmin(loads))
    assert 0 < i < len(loads) - 1  # an interior minimum: the window is wide enough
    assert loads[0] > 2.0 * loads[i] and loads[-1] > 2.0 * loads[i]
    f = [p.figures["steady_frequency_hz"] for p in narrow_sweep]
    assert all(b > a for a, b in itertools.pairwise(f))  # frequency rises with the pulse


def test_default_law_from_rest_rotates_at_low_rod_load(default_run):
    res, fig = default_run, default_run.figures
    assert res.rotation_time is not None and res.rotation_time < 15.0
    assert fig["rotation_losses"] == 0
    assert fig["rotating_at_end"]
    # The paper's claim: below 10 % of the nominal k r at the turning points in steady state.
    tps = steady_tps(res)
    assert fig["rod_load_turning_points_n"] == pytest.approx(np.mean([tp.rod_load for tp in tps]))
    assert fig["rod_load_turning_points_n"] < 0.1 * K_R
    assert np.percentile([tp.rod_load for tp in tps], 90) < 0.1 * K_R
    # Both dead centres are passed on inertia alone (the law's set point), to the sampling noise:
    # a set point, so averaged over the last 10 s (about 50 cycles, the dither averages out).
    last = [e.turning_point for e in res.events if e.turning_point.t >= res.duration - 10.0]
    for side in Side:
        assert abs(np.mean([signed_axial_load(tp) for tp in last if tp.side is side])) < 0.3
    # Start-up still carries the nominal load once (the paper's open problem, issue 8).
    assert 0.8 * K_R < fig["startup_peak_rod_load_n"] < 1.2 * K_R
    assert fig["peak_force_n"] < 1.5


def test_default_law_matches_the_best_open_loop_point(default_run, narrow_sweep):
    best = best_points(narrow_sweep)
    assert best["cycle_peak"] is not None and best["tp_load"] is not None
    res = default_run.figures
    peak, load, freq = "rod_load_cycle_peak_n", "rod_load_turning_points_n", "steady_frequency_hz"
    assert res[peak] <= 1.2 * best["cycle_peak"].figures[peak]
    assert res[freq] == pytest.approx(best["tp_load"].figures[freq], rel=0.03)
    # Two free pulse heights do at least as well at the turning points as the paper's fixed ratio.
    assert res[load] <= best["tp_load"].figures[load]


def test_paper_law_as_printed_rotates_then_stalls_on_the_slow_branch():
    res = run(P, ControllerParams(law="paper"), 200.0)
    assert res.rotation_time is not None and res.rotation_time < 15.0
    events = res.events
    i_loss = next(
        i for i in range(1, len(events)) if events[i - 1].rotating and not events[i].rotating
    )
    rotating = [e for e in events[:i_loss] if e.rotating]
    # While rotating it does approach the minimum ...
    assert min(e.turning_point.rod_load for e in rotating) < 0.15 * K_R
    # ... then keeps lowering the pulses past it: the frequency falls and the load rises again
    # (the slow branch), until the crank no longer passes a dead centre.
    f_max = max(e.turning_point.frequency for e in rotating)
    f_before_loss = np.mean([e.turning_point.frequency for e in rotating[-20:]])
    assert f_before_loss < f_max - 0.3
    assert np.mean([e.turning_point.rod_load for e in rotating[-20:]]) > 0.4 * K_R
    # At the end it oscillates with about the nominal load, far from the default law's.
    assert res.figures["rotation_losses"] >= 1
    assert not res.figures["rotating_at_end"]
    assert res.figures["rod_load_turning_points_n"] > 0.5 * K_R


def test_default_law_with_sensor_noise_and_actuator_lag():
    rig = ImperfectionParams(
        seed=11,
        theta_noise_std=1e-3,
        x_p_noise_std=20e-6,
        rod_load_noise_std=0.2,
        actuator_time_constant=2e-3,
    )
    res = run(P, ControllerParams(), 60.0, imperfection=rig)
    fig = res.figures
    assert res.rotation_time is not None and fig["rotation_losses"] == 0
    assert fig["rotating_at_end"]
    # Exactly one turning point per half cycle: sides alternate, and the count matches the
    # frequency over the window.
    tps = [e.turning_point for e in res.events]
    assert all(a.side is not b.side for a, b in itertools.pairwise(tps))
    n_window = sum(1 for tp in tps if tp.t >= 50.0)
    assert n_window == pytest.approx(2 * 10.0 * fig["steady_frequency_hz"], abs=2)
    assert fig["rod_load_turning_points_n"] < 0.1 * K_R
