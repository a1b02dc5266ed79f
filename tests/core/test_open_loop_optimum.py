"""The stored open-loop optima of Table 1 (issue 27 item 1) against the orbits they must beat,
in both directions of rotation, no ROS."""

from __future__ import annotations

import pytest

from slidercrank_analysis.offline import SPIN_SPEED
from slidercrank_analysis.optimum import (
    SPIN_SPEEDS,
    TABLE1,
    TABLE1_DIRECTIONS,
    best_orbit,
    for_direction,
    steady_figures,
)
from slidercrank_model.physical_params import PlantParams

CYCLE_PEAK = "rod_load_cycle_peak_max_n"
# The heights session 7 stored as the optimum (a Nelder-Mead counter-clockwise only).
CCW_ONLY_OPTIMUM = (0.96642, -1.269822)


def test_the_two_directions_differ_at_the_optimums_heights_and_the_better_one_is_stored():
    o = TABLE1["cycle_peak"]
    plant = PlantParams()
    ccw = steady_figures(plant, o.pulse_positive, o.pulse_negative, exact_switch_off=True)
    cw = steady_figures(
        plant, o.pulse_positive, o.pulse_negative, exact_switch_off=True, theta_dot0=-SPIN_SPEED
    )
    assert ccw["rotating_at_end"] and cw["rotating_at_end"]
    assert (ccw["rotation_direction"], cw["rotation_direction"]) == (1, -1)
    # Same heights: counter-clockwise a 2.95 N cycle peak, clockwise the optimum's 2.30 N.
    assert ccw[CYCLE_PEAK] > cw[CYCLE_PEAK] + 0.5
    assert cw[CYCLE_PEAK] == pytest.approx(o.cycle_peak_max, abs=1e-4)
    assert cw["steady_frequency_hz"] == pytest.approx(o.frequency, abs=1e-4)
    assert o.direction == -1
    best = best_orbit(
        plant, o.pulse_positive, o.pulse_negative, "cycle_peak", exact_switch_off=True
    )
    assert best["start_speed_rad_s"] == -SPIN_SPEED and best[CYCLE_PEAK] == cw[CYCLE_PEAK]
    assert SPIN_SPEEDS == (SPIN_SPEED, -SPIN_SPEED)


def test_no_known_orbit_is_below_the_stored_optimum_of_its_direction():
    # The optimum a counter-clockwise-only search stored (2.583 N) lies 12 % above the clockwise
    # orbit of the heights stored now; it stays the counter-clockwise reference (2.580 N now).
    o = TABLE1["cycle_peak"]
    plant = PlantParams()
    old = best_orbit(plant, *CCW_ONLY_OPTIMUM, "cycle_peak", exact_switch_off=True)
    assert old["rotating_at_end"]
    assert o.cycle_peak_max < old[CYCLE_PEAK] - 0.2
    assert o.cycle_peak_max == pytest.approx(2.302, abs=0.001)
    ccw = TABLE1_DIRECTIONS[1]
    f = steady_figures(plant, ccw.pulse_positive, ccw.pulse_negative, exact_switch_off=True)
    assert f["rotation_direction"] == 1 and ccw.direction == 1
    assert f[CYCLE_PEAK] == pytest.approx(ccw.cycle_peak_max, abs=1e-4)
    ccw_at_old = steady_figures(plant, *CCW_ONLY_OPTIMUM, exact_switch_off=True)
    assert ccw.cycle_peak_max <= ccw_at_old[CYCLE_PEAK]
    # A run is measured against the optimum of the direction it turns.
    assert for_direction({"rotation_direction": 1}) is ccw
    assert for_direction({"rotation_direction": -1}) is TABLE1_DIRECTIONS[-1] is o
    assert for_direction({"rotation_direction": 0}) is o
