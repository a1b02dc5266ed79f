"""The stored open-loop optimum of Table 1 (issue 27 item 1) against the orbits it must beat,
no ROS."""

from __future__ import annotations

import pytest

from slidercrank_analysis.offline import SPIN_SPEED
from slidercrank_analysis.optimum import SPIN_SPEEDS, TABLE1, best_orbit, steady_figures
from slidercrank_model.physical_params import PlantParams

CYCLE_PEAK = "rod_load_cycle_peak_max_n"
# The heights session 7 stored as the optimum (a Nelder-Mead from the fast spin only).
FAST_SPIN_OPTIMUM = (0.96642, -1.269822)


def test_two_orbits_coexist_at_the_optimums_heights_and_the_better_one_is_stored():
    o = TABLE1["cycle_peak"]
    plant = PlantParams()
    fast = steady_figures(plant, o.pulse_positive, o.pulse_negative, exact_switch_off=True)
    slow = steady_figures(
        plant, o.pulse_positive, o.pulse_negative, exact_switch_off=True, theta_dot0=30.0
    )
    assert fast["rotating_at_end"] and slow["rotating_at_end"]
    # Same heights, two steady orbits: from a fast spin one with a 3.3 N cycle peak, from just
    # below resonance the optimum's 2.30 N.
    assert fast[CYCLE_PEAK] > slow[CYCLE_PEAK] + 0.5
    assert slow[CYCLE_PEAK] == pytest.approx(o.cycle_peak_max, abs=1e-4)
    assert slow["steady_frequency_hz"] == pytest.approx(o.frequency, abs=1e-4)
    best = best_orbit(
        plant, o.pulse_positive, o.pulse_negative, "cycle_peak", exact_switch_off=True
    )
    assert best["start_speed_rad_s"] == 30.0 and best[CYCLE_PEAK] == slow[CYCLE_PEAK]
    assert SPIN_SPEEDS[0] == SPIN_SPEED


def test_no_known_constant_height_orbit_is_below_the_stored_optimum():
    # The optimum a fast-spin-only search stored (2.583 N) lies 12 % above the orbit of the
    # heights stored now: a search must run every pair from both start speeds.
    o = TABLE1["cycle_peak"]
    plant = PlantParams()
    old = best_orbit(plant, *FAST_SPIN_OPTIMUM, "cycle_peak", exact_switch_off=True)
    assert old["rotating_at_end"]
    assert o.cycle_peak_max < old[CYCLE_PEAK] - 0.2
    assert o.cycle_peak_max == pytest.approx(2.302, abs=0.001)
