"""The open-loop optimum: the two fixed pulse heights with the lowest steady rod load.

The act-and-wait profile of paper Fig. 4 keeps its widths (launch from each turning point to
mid-stroke), so a steady orbit is set by the two pulse heights (F+, F−) alone. The optimum is
the pair that minimises a steady figure of merit of the report (:mod:`.merit`) over that plane:
the cycle-peak rod load (max |R| per cycle) or the rod load at the turning points, each taken
as its *max* over the steady window (the last :data:`STEADY_CYCLES` cycles ≈ 8 s of a run, the
window of the closed-loop targets) of an open-loop run started spinning (:func:`.offline.
sweep_point`). The valley is narrow along F+ + |F−| (the energy per cycle, i.e. the
frequency) and wide across it, so :func:`find_optimum` refines a coarse grid cell with
Nelder–Mead in the coordinates (sum, difference). The mechanism is not symmetric in the
direction of rotation (the rod's weight): at the same heights the clockwise orbit's cycle peak
can be 11 % below the counter-clockwise one's, so each pair is run in both directions
(:data:`SPIN_SPEEDS`) and the better orbit counts; :data:`TABLE1_DIRECTIONS` keeps the optimum
of each direction, the one a run is measured against (:func:`for_direction`).

:data:`TABLE1` stores the result for Table 1 (``scripts/sweep_open_loop.py --optimise``
recomputes it; the figures and the date are in ``docs/controller.md``); :func:`distance` says
how far a run's figures are from an optimum, which the report prints beside them.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from slidercrank_analysis.offline import SPIN_SPEED, open_loop_params, run
from slidercrank_controller.control_params import ControllerParams
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams

#: Steady window of the optimum and of the closed-loop targets: the last 41 cycles (≈ 8 s at
#: the optimum's 5.15 Hz).
STEADY_CYCLES = 41

#: Start speeds of the open-loop runs [rad/s]: counter-clockwise (θ rising, the report's
#: direction +1) and clockwise. Counter-clockwise alone misses the better orbit
#: (docs/controller.md: Table 1's cycle-peak optimum 2.583 N instead of 2.302 N).
SPIN_SPEEDS: tuple[float, ...] = (SPIN_SPEED, -SPIN_SPEED)

#: Objectives: name -> the figure of merit (:func:`.merit.figures` key) it minimises.
OBJECTIVES: dict[str, str] = {
    "cycle_peak": "rod_load_cycle_peak_max_n",
    "turning_points": "rod_load_turning_points_max_n",
}


@dataclass(frozen=True, slots=True)
class Optimum:
    """One optimum of the (F+, F−) plane and the steady figures of its orbit."""

    objective: str
    """'cycle_peak' or 'turning_points' (:data:`OBJECTIVES`)."""
    pulse_positive: float
    """[N]"""
    pulse_negative: float
    """[N]"""
    frequency: float
    """Steady frequency [Hz]."""
    cycle_peak_max: float
    """[N]"""
    cycle_peak_mean: float
    """[N]"""
    tp_load_max: float
    """[N]"""
    tp_load_mean: float
    """[N]"""
    evaluations: int = 0
    """Open-loop runs the search took (0: stored)."""
    start_speed: float = SPIN_SPEED
    """Start speed of the run that reached this orbit [rad/s] (:data:`SPIN_SPEEDS`)."""

    @property
    def direction(self) -> int:
        """Direction of rotation of the orbit: +1 counter-clockwise, −1 clockwise."""
        return 1 if self.start_speed > 0.0 else -1

    @property
    def value(self) -> float:
        """The minimised figure [N]."""
        return self.cycle_peak_max if self.objective == "cycle_peak" else self.tp_load_max


#: The optima for Table 1 with the profile of law ``seek`` (``exact_switch_off``:
#: ``scripts/sweep_open_loop.py --optimise --exact-switch-off``, both directions; the commands
#: and the date in docs/controller.md): clockwise, the better direction.
TABLE1: dict[str, Optimum] = {
    "cycle_peak": Optimum(
        "cycle_peak", 0.905963, -1.318669, 5.19674, 2.30204, 2.30009, 2.00160, 1.42891, 38, -60.0
    ),
    "turning_points": Optimum(
        "turning_points",
        0.884482,
        -1.326918,
        5.14139,
        2.74981,
        2.74979,
        0.59997,
        0.58358,
        40,
        -60.0,
    ),
}

#: Table 1's cycle-peak optimum (exact switch-off) per direction of rotation (+1
#: counter-clockwise, −1 clockwise): the reference of a run that turns that way.
TABLE1_DIRECTIONS: dict[int, Optimum] = {
    1: Optimum(
        "cycle_peak", 0.974227, -1.262735, 5.20326, 2.58029, 2.57761, 1.87932, 1.47012, 20, 60.0
    ),
    -1: TABLE1["cycle_peak"],
}

#: The same with the launches ended at the first sample past mid-stroke (the other laws), from
#: the fast spin only (computed before :data:`SPIN_SPEEDS`; docs/controller.md).
TABLE1_SAMPLED: dict[str, Optimum] = {
    "cycle_peak": Optimum(
        "cycle_peak", 1.005703, -1.197109, 5.16958, 2.95296, 2.72579, 2.28166, 1.00393, 40
    ),
    "turning_points": Optimum(
        "turning_points", 0.99845, -1.198416, 5.13193, 3.37693, 3.08070, 1.18543, 0.75658, 40
    ),
}


#: The cycle-peak optima (exact switch-off) of the mechanisms of the robustness studies
#: (``config/studies/seek_robustness*.yaml``): (k factor, m_p factor) -> {noise level:
#: {direction: cycle-peak max [N]}}; "0": noise-free, "1x": the studies' 1x sensor noise, the
#: best constant heights' mean over three noise seeds (:func:`seed_mean_figures`); direction +1
#: counter-clockwise (session 8's searches), −1 clockwise (session 9's). Each the best pair a
#: Nelder–Mead search evaluated (an upper bound of the optimum); heights, frequencies, commands
#: and date in docs/controller.md.
PERTURBED: dict[tuple[float, float], dict[str, dict[int, float]]] = {
    (0.95, 0.95): {"0": {1: 2.5556, -1: 2.2571}, "1x": {1: 3.0802, -1: 2.8733}},
    (0.95, 1.05): {"0": {1: 2.5736, -1: 2.3382}, "1x": {1: 3.0760, -1: 3.0487}},
    (1.05, 0.95): {"0": {1: 2.7880, -1: 2.2836}, "1x": {1: 3.1332, -1: 2.8431}},
    (1.05, 1.05): {"0": {1: 2.7115, -1: 2.3526}, "1x": {1: 3.1822, -1: 2.9262}},
}


def steady_figures(
    plant: PlantParams,
    positive: float,
    negative: float,
    *,
    duration: float = 30.0,
    imperfection: ImperfectionParams | None = None,
    exact_switch_off: bool = False,
    theta_dot0: float = SPIN_SPEED,
) -> dict[str, Any]:
    """The figures of merit of the open-loop orbit with fixed pulses, started spinning.

    :param exact_switch_off: the controller's ``exact_switch_off`` (launches end at x_mid
        between samples).
    :param theta_dot0: the start speed at TDC [rad/s].
    """
    base = ControllerParams(exact_switch_off=exact_switch_off)
    result = run(
        plant,
        open_loop_params(positive, negative, base),
        duration,
        theta0=0.0,
        theta_dot0=theta_dot0,
        imperfection=imperfection,
        cycles=STEADY_CYCLES,
    )
    return result.figures


def seed_mean_figures(
    plant: PlantParams,
    positive: float,
    negative: float,
    imperfection: ImperfectionParams,
    seeds: int,
    *,
    duration: float = 30.0,
    exact_switch_off: bool = False,
    theta_dot0: float = SPIN_SPEED,
) -> dict[str, Any]:
    """:func:`steady_figures` under noise: each numeric figure's mean over ``seeds`` noise seeds.

    The optimum of a noisy mechanism is the pair with the lowest *expected* steady figure of the
    measured rod load; the same seeds (``imperfection.seed`` + 0 … ``seeds`` − 1) at every pair
    (common random numbers) keep the search's comparisons free of seed-to-seed scatter.
    ``rotating_at_end`` is true only if every seed rotates.
    """
    runs = [
        steady_figures(
            plant,
            positive,
            negative,
            duration=duration,
            imperfection=replace(imperfection, seed=imperfection.seed + i),
            exact_switch_off=exact_switch_off,
            theta_dot0=theta_dot0,
        )
        for i in range(seeds)
    ]
    out: dict[str, Any] = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, float) and all(isinstance(r.get(key), float) for r in runs):
            out[key] = sum(float(r[key]) for r in runs) / seeds
    out["rotating_at_end"] = all(bool(r["rotating_at_end"]) for r in runs)
    out["seeds"] = seeds
    return out


def best_orbit(
    plant: PlantParams,
    positive: float,
    negative: float,
    objective: str,
    *,
    spin_speeds: tuple[float, ...] = SPIN_SPEEDS,
    imperfection: ImperfectionParams | None = None,
    seeds: int = 1,
    duration: float = 30.0,
    exact_switch_off: bool = False,
) -> dict[str, Any]:
    """The steady figures of the better orbit of fixed pulses over the start speeds: the rotating
    run with the lowest figure of ``objective`` (:data:`OBJECTIVES`); the first run if none
    rotates. ``start_speed_rad_s`` says which start it was.

    :param seeds: with ``imperfection``, each start's figures are the mean over this many noise
        seeds (:func:`seed_mean_figures`).
    """
    key = OBJECTIVES[objective]
    runs: list[dict[str, Any]] = []
    for speed in spin_speeds:
        if imperfection is not None and seeds > 1:
            f = seed_mean_figures(
                plant,
                positive,
                negative,
                imperfection,
                seeds,
                duration=duration,
                exact_switch_off=exact_switch_off,
                theta_dot0=speed,
            )
        else:
            f = steady_figures(
                plant,
                positive,
                negative,
                duration=duration,
                imperfection=imperfection,
                exact_switch_off=exact_switch_off,
                theta_dot0=speed,
            )
        runs.append({**f, "start_speed_rad_s": speed})
    rotating = [f for f in runs if f["rotating_at_end"]]
    return min(rotating, key=lambda f: float(f[key])) if rotating else runs[0]


def _optimum(objective: str, p: float, n: float, f: dict[str, Any], evals: int) -> Optimum:
    return Optimum(
        objective=objective,
        pulse_positive=p,
        pulse_negative=n,
        frequency=float(f["steady_frequency_hz"]),
        cycle_peak_max=float(f["rod_load_cycle_peak_max_n"]),
        cycle_peak_mean=float(f["rod_load_cycle_peak_n"]),
        tp_load_max=float(f["rod_load_turning_points_max_n"]),
        tp_load_mean=float(f["rod_load_turning_points_n"]),
        evaluations=evals,
        start_speed=float(f.get("start_speed_rad_s", SPIN_SPEED)),
    )


def find_optimum(
    plant: PlantParams,
    objective: str,
    start: tuple[float, float],
    *,
    sum_step: float = 0.01,
    difference_step: float = 0.05,
    tolerance: float = 0.002,
    max_evaluations: int = 40,
    imperfection: ImperfectionParams | None = None,
    seeds: int = 1,
    duration: float = 30.0,
    exact_switch_off: bool = False,
    spin_speeds: tuple[float, ...] = SPIN_SPEEDS,
    progress: Callable[[float, float, float], None] | None = None,
) -> Optimum:
    """Nelder–Mead on the steady figure of ``objective`` from ``start`` (F+, F−) [N].

    :param sum_step: initial simplex step along F+ + |F−| [N] (the narrow direction).
    :param difference_step: initial simplex step along F+ − |F−| [N].
    :param tolerance: stop when the simplex is this small in both coordinates [N].
    :param seeds: with ``imperfection``, the value of a pair is its mean over this many noise
        seeds (:func:`seed_mean_figures`).
    :param spin_speeds: start speeds of each pair's runs; the better orbit counts
        (:func:`best_orbit`).
    :param progress: called with (F+, F−, value) after every pair.
    """
    from scipy.optimize import minimize

    key = OBJECTIVES[objective]
    cache: dict[tuple[float, float], dict[str, Any]] = {}

    def heights(z: np.ndarray) -> tuple[float, float]:
        s, d = float(z[0]), float(z[1])
        return round(0.5 * (s + d), 6), round(-0.5 * (s - d), 6)

    def cost(z: np.ndarray) -> float:
        p, n = heights(z)
        if p < 0.0 or n > 0.0:
            return math.inf
        if (p, n) not in cache:
            f = best_orbit(
                plant,
                p,
                n,
                objective,
                spin_speeds=spin_speeds,
                imperfection=imperfection,
                seeds=seeds,
                duration=duration,
                exact_switch_off=exact_switch_off,
            )
            cache[(p, n)] = f
            value = float(f[key]) if f["rotating_at_end"] else math.inf
            if progress is not None:
                progress(p, n, value)
        f = cache[(p, n)]
        return float(f[key]) if f["rotating_at_end"] else math.inf

    p0, n0 = start
    z0 = np.array([p0 - n0, p0 + n0])
    simplex = z0 + np.array([[0.0, 0.0], [sum_step, 0.0], [0.0, difference_step]])
    res = minimize(
        cost,
        z0,
        method="Nelder-Mead",
        options={
            "initial_simplex": simplex,
            "xatol": tolerance,
            "fatol": 1e-3,
            "maxfev": max_evaluations,
        },
    )
    best = min(cache, key=lambda k: float(cache[k][key]) if cache[k]["rotating_at_end"] else 1e9)
    del res
    return _optimum(objective, best[0], best[1], cache[best], len(cache))


def distance(figures: dict[str, Any], optimum: Optimum) -> dict[str, float]:
    """How far a run's steady figures are from ``optimum``: ratios to the optimum's value.

    :param figures: :func:`.merit.figures` of the run (with the same steady window).
    :returns: ``cycle_peak_max_ratio``, ``tp_load_max_ratio`` and ``frequency_error``
        (relative); NaN where the run has no figure.
    """

    def ratio(key: str, ref: float) -> float:
        v = figures.get(key)
        return float(v) / ref if v is not None and ref > 0 else math.nan

    f = figures.get("steady_frequency_hz")
    return {
        "cycle_peak_max_ratio": ratio("rod_load_cycle_peak_max_n", optimum.cycle_peak_max),
        "tp_load_max_ratio": ratio("rod_load_turning_points_max_n", optimum.tp_load_max),
        "frequency_error": float(f) / optimum.frequency - 1.0 if f else math.nan,
    }


def for_direction(figures: dict[str, Any]) -> Optimum:
    """Table 1's cycle-peak optimum (exact switch-off) in the direction the run rotates
    (``rotation_direction`` of :func:`.merit.figures`; the better direction's if it has none)."""
    direction = figures.get("rotation_direction")
    return TABLE1_DIRECTIONS.get(direction, TABLE1["cycle_peak"])  # type: ignore[arg-type]


def report_entry(figures: dict[str, Any], plant: PlantParams) -> dict[str, Any] | None:
    """The stored Table 1 optima and the run's distance from them (None: another mechanism);
    with the exact switch-off the optimum of the run's direction (:func:`for_direction`).

    :param figures: the run's :func:`.merit.figures`.
    :param plant: the run's mechanism (the optimum is stored for Table 1 only).
    """
    if plant != PlantParams() or not TABLE1:
        return None
    return {
        name: {
            "optimum": {
                "pulse_positive_n": o.pulse_positive,
                "pulse_negative_n": o.pulse_negative,
                "frequency_hz": o.frequency,
                "cycle_peak_max_n": o.cycle_peak_max,
                "tp_load_max_n": o.tp_load_max,
            },
            **distance(figures, o),
        }
        for name, o in (
            ("exact_switch_off", for_direction(figures)),
            ("sampled_switch_off", TABLE1_SAMPLED["cycle_peak"]),
        )
    }


def markdown_lines(entry: dict[str, Any] | None) -> list[str]:
    """The report's lines on the open-loop optimum (:func:`report_entry`)."""
    if entry is None:
        return []

    def num(value: Any, spec: str) -> str:
        ok = isinstance(value, int | float) and math.isfinite(value)
        return format(value, spec) if ok else "-"

    lines = ["", "## Distance from the open-loop optimum (Table 1)", ""]
    for name, e in entry.items():
        o = e["optimum"]
        ratio, error = e["cycle_peak_max_ratio"], e["frequency_error"]
        lines.append(
            f"- {name.replace('_', ' ')}: optimum F+ = {o['pulse_positive_n']:.3f} N, "
            f"F− = {o['pulse_negative_n']:.3f} N, {o['frequency_hz']:.3f} Hz, cycle peak max "
            f"{o['cycle_peak_max_n']:.3f} N (last {STEADY_CYCLES} cycles); this run: cycle peak "
            f"max × {num(ratio, '.3f')}, frequency "
            f"{num(100 * error if isinstance(error, float) else None, '+.2f')} %"
        )
    return lines
