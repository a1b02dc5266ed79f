"""The figures of merit of a run: one definition for the report, the scripts, the sweeps, the tests.

Every figure is computed by :func:`slidercrank_analysis.analysis.analyse` (from a bag or from the
offline lockstep loop alike); this module names the headline ones and formats them, so
``report.md``/``summary.json``, ``scripts/report.py``, ``scripts/closed_loop_offline.py`` and
``scripts/sweep_open_loop.py`` print the same numbers for the same run. Definitions:

* **rotation losses**: how often the controller's ``rotating`` flag fell after it had risen;
* **time to rotation**: the second dead-centre passage of the first run of passages in one
  direction (rotation confirmed from the samples, :class:`~.analysis.RotationOnset`);
* **steady state**: the last ``cycles`` (default 10) complete cycles of the run (2 ``cycles``
  turning points); **rotating**: the run ends rotating;
* **steady frequency**: the mean same-side cycle frequency over the steady state;
* **rod load at the turning points** and **cycle peak** (max |R| between successive BDC-side
  turning points): mean and max over the steady state;
* **start-up peak**: max |R| from the start until rotation is confirmed + 0.25 s (whole run if
  never): the nominal ≈ k r load the paper's conclusion mentions;
* **energy**: ∫ |F v_p| dt [J] (exact for the zero-order-hold force).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from slidercrank_analysis.analysis import Analysis

#: The headline figures: (summary key, label, decimals), in the order they are printed.
HEADLINE: tuple[tuple[str, str, int], ...] = (
    ("rotation_reached", "rotation reached", 0),
    ("time_to_rotation_s", "time to rotation [s]", 3),
    ("rotation_losses", "rotation losses", 0),
    ("rotating_at_end", "rotating at the end", 0),
    ("steady_frequency_hz", "steady frequency [Hz]", 3),
    ("rod_load_turning_points_n", "rod load at TPs, mean [N]", 3),
    ("rod_load_turning_points_max_n", "rod load at TPs, max [N]", 3),
    ("rod_load_cycle_peak_n", "cycle peak, mean [N]", 3),
    ("rod_load_cycle_peak_max_n", "cycle peak, max [N]", 3),
    ("startup_peak_rod_load_n", "start-up peak rod load [N]", 3),
    ("peak_force_n", "peak actuator force [N]", 3),
    ("energy_abs_j", "energy spent [J]", 3),
    ("pulse_final_positive_n", "pulse + at the end [N]", 3),
    ("pulse_final_negative_n", "pulse - at the end [N]", 3),
)


def figures(an: Analysis) -> dict[str, Any]:
    """The figures of merit of one analysed run (``summary.json``'s keys, same values).

    :param an: :func:`slidercrank_analysis.analysis.analyse` of the run.
    """
    o, rl, pf, act = an.onset, an.rod_load, an.pulse_figures, an.actuator
    return {
        "rotation_reached": o.reached,
        "rotation_losses": rotation_losses(an),
        "rotating_at_end": o.rotating_at_end,
        "time_to_rotation_s": o.t_confirmed if o.reached else None,
        "rotation_onset_s": o.t_onset if o.reached else None,
        "time_to_rotation_controller_s": o.t_controller,
        "rotation_direction": o.direction,
        "revolutions": o.revolutions,
        "steady_frequency_hz": an.steady_frequency,
        "rod_load_turning_points_n": rl.turning_points_mean,
        "rod_load_turning_points_max_n": rl.turning_points_max,
        "rod_load_cycle_peak_n": rl.cycle_peak_mean,
        "rod_load_cycle_peak_max_n": rl.cycle_peak_max,
        "startup_peak_rod_load_n": rl.startup_peak,
        "startup_peak_time_s": rl.startup_peak_t,
        "overall_peak_rod_load_n": rl.overall_peak,
        "nominal_rod_load_n": rl.nominal,
        "steady_load_fraction_of_nominal": rl.turning_points_mean / rl.nominal
        if rl.nominal > 0
        else None,
        "pulse_heights_n": {
            "first": {"positive": pf.first_positive, "negative": pf.first_negative},
            "at_rotation": {
                "positive": pf.at_rotation_positive,
                "negative": pf.at_rotation_negative,
            },
            "final": {"positive": pf.final_positive, "negative": pf.final_negative},
            "extreme": {"positive": pf.max_positive, "negative": pf.min_negative},
            "count": {"positive": pf.count_positive, "negative": pf.count_negative},
        },
        "peak_force_n": act.peak_force,
        "peak_command_n": act.peak_command,
        "energy_j": {
            "net": act.energy_net,
            "absolute": act.energy_abs,
            "startup_absolute": act.energy_startup,
        },
    }


def rotation_losses(an: Analysis) -> int | None:
    """How often the controller's rotating flag fell after it had risen (None: no events)."""
    flag = an.turning_points.rotating
    if flag is None:
        return None
    return int(np.count_nonzero(flag[:-1] & ~flag[1:]))


def headline(summary: dict[str, Any]) -> dict[str, Any]:
    """The :data:`HEADLINE` figures of a :func:`figures` (or ``summary.json``) mapping."""
    flat = {
        **summary,
        "energy_abs_j": summary["energy_j"]["absolute"],
        "pulse_final_positive_n": summary["pulse_heights_n"]["final"]["positive"],
        "pulse_final_negative_n": summary["pulse_heights_n"]["final"]["negative"],
    }
    return {key: flat[key] for key, _, _ in HEADLINE}


def format_figure(value: Any, decimals: int) -> str:
    """One figure as printed: ``-`` for none/NaN, yes/no for flags, fixed decimals."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    return f"{value:.{decimals}f}"


def headline_lines(summary: dict[str, Any]) -> list[str]:
    """``label  value`` lines of the headline figures (what the scripts print)."""
    values = headline(summary)
    return [f"{label:30s} {format_figure(values[key], d)}" for key, label, d in HEADLINE]
