"""Offline runs: the plant core and the controller core in one plain loop, with their figures.

Shared by the tests and the scripts (``scripts/sweep_open_loop.py``,
``scripts/closed_loop_offline.py``)::

    sample = plant.sample()
    for each step:  force = controller.step(sample);  sample = plant.step(force)

This is the same computation a lockstep run through the ROS graph performs, so the figures here
are those of the graph up to transport. No rclpy.

Definitions of the reported figures (the vocabulary of ``docs/controller.md``):

* **time to rotation**: time of the sample at which the controller first reports continuous
  rotation (the second dead centre passed in one direction without turning back).
* **steady window**: the last ``steady_window`` seconds of the run. The run counts as *rotating
  steadily* when every turning point in it was a rotating one.
* **rod load at the turning points**: magnitude |R| at the turning-point samples of the window
  (mean, 90th percentile, max).
* **cycle peak**: the largest |R| of all samples within one cycle (BDC-side turning point to the
  next); mean and max over the complete cycles in the window.
* **start-up peak**: the largest |R| from t = 0 up to the time to rotation (the whole run when
  the crank never rotates): the nominal ≈ k r load the paper's conclusion mentions.
* **energy**: actuator work ∫ F v_p dt [J], exact for the zero-order-hold force
  (Σ F_k (x_p,k+1 - x_p,k)); **power**: that work per second over the steady window [W].
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from slidercrank_controller.controller import ActAndWaitController, TurningPointEvent
from slidercrank_controller.laws import signed_axial_load
from slidercrank_controller.params import ControllerParams
from slidercrank_controller.turning_points import Side
from slidercrank_model.imperfection import RigParams
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.params import PlantParams
from slidercrank_model.plant import PlantCore

#: Offset from the resting angle for a start "from rest" [rad] (as the plant node's default).
REST_OFFSET = 0.05

#: Crank speed at TDC for a start "spinning" [rad/s]: enough for the first revolution whatever
#: the pulses, so the rotating branch can be mapped below the pulses that start from rest.
SPIN_SPEED = 60.0


@dataclass(frozen=True, slots=True)
class SteadyFigures:
    """Figures of the steady window of a run (see the module docstring)."""

    rotating: bool
    """Every turning point of the window was a rotating one."""
    turning_points: int
    """Turning points in the window."""
    frequency: float
    """Mean cycle frequency of the window's turning points [Hz]."""
    frequency_spread: float
    """Max - min of those cycle frequencies [Hz]."""
    tp_load_mean: float
    """Mean |R| at the turning points [N]."""
    tp_load_p90: float
    """90th percentile of |R| at the turning points [N]."""
    tp_load_max: float
    """Max |R| at the turning points [N]."""
    signed_load_tdc: float
    """Mean signed axial load s at the TDC-side turning points [N] (> 0: below resonance)."""
    signed_load_bdc: float
    """Mean signed axial load s at the BDC-side turning points [N]."""
    cycle_peak_mean: float
    """Mean over complete cycles of the cycle's largest |R| [N]."""
    cycle_peak_max: float
    """Largest |R| of the window [N]."""
    pulse_positive: float
    """Positive pulse height at the end [N]."""
    pulse_negative: float
    """Negative pulse height at the end [N]."""
    power: float
    """Mean actuator power over the window [W]."""


@dataclass(slots=True)
class OfflineRun:
    """Result of :func:`run`: the headline figures, and the turning-point events if kept."""

    duration: float
    """Simulated time [s]."""
    theta0: float
    """Initial crank angle [rad]."""
    theta_dot0: float
    """Initial crank speed [rad/s]."""
    rotation_time: float | None
    """Time to rotation [s]; None when the crank never rotated."""
    rotation_losses: int
    """How often continuous rotation was lost after it had begun."""
    startup_peak: float
    """Largest |R| up to the time to rotation (whole run if none) [N]."""
    peak_force: float
    """Largest |F| commanded [N]."""
    energy: float
    """Actuator work over the run [J]."""
    steady: SteadyFigures
    """Figures of the steady window."""
    events: list[TurningPointEvent] = field(default_factory=list)
    """All turning-point events (only when ``keep_events``)."""
    series: dict[str, list[float]] = field(default_factory=dict)
    """Decimated time series t, theta, x_p, force, rod_load (only when ``record_every`` > 0)."""

    def summary(self) -> dict[str, object]:
        """Plain-JSON dictionary of the headline figures."""
        return {
            "duration_s": self.duration,
            "theta0_rad": self.theta0,
            "theta_dot0_rad_s": self.theta_dot0,
            "time_to_rotation_s": self.rotation_time,
            "rotation_losses": self.rotation_losses,
            "startup_peak_rod_load_N": self.startup_peak,
            "peak_force_N": self.peak_force,
            "energy_J": self.energy,
            "steady": asdict(self.steady),
        }


def rest_start(plant: PlantParams, offset: float = REST_OFFSET) -> float:
    """Initial angle of a start from rest: the resting angle plus ``offset`` [rad]."""
    return rest_angle(plant) + offset


def run(
    plant_params: PlantParams,
    controller_params: ControllerParams,
    duration: float,
    *,
    theta0: float | None = None,
    theta_dot0: float = 0.0,
    steady_window: float = 5.0,
    rig: RigParams | None = None,
    keep_events: bool = False,
    record_every: int = 0,
) -> OfflineRun:
    """Run plant and controller together from (θ0, θ̇0) for ``duration`` seconds.

    :param plant_params: the mechanism.
    :param controller_params: the controller.
    :param duration: simulated time [s].
    :param theta0: initial crank angle [rad]; default :func:`rest_start`.
    :param theta_dot0: initial crank speed [rad/s].
    :param steady_window: length of the window at the end that the steady figures describe [s].
    :param rig: optional sensor/actuator imperfection of the plant.
    :param keep_events: keep every turning-point event in the result.
    :param record_every: keep every n-th sample in ``series`` (0: none).
    """
    if not (duration > 0.0 and 0.0 < steady_window <= duration):
        raise ValueError(
            f"need 0 < steady_window ({steady_window!r} s) <= duration ({duration!r} s)"
        )
    th0 = rest_start(plant_params) if theta0 is None else theta0
    plant = PlantCore(plant_params, th0, theta_dot0, rig=rig)
    ctl = ActAndWaitController(controller_params)
    n_steps = round(duration / plant.dt)
    t_steady = duration - steady_window

    sample = plant.sample()
    rotation_time: float | None = None
    losses = 0
    was_rotating = False
    startup_peak = sample.rod_load
    peak_force = 0.0
    energy = 0.0
    steady_energy = 0.0
    events: list[TurningPointEvent] = []
    win_events: list[TurningPointEvent] = []
    cycle_peaks: list[float] = []
    cycle_peak = -1.0  # < 0: no complete cycle started in the window yet
    window_peak = 0.0
    series: dict[str, list[float]] = (
        {k: [] for k in ("t", "theta", "x_p", "force", "rod_load")} if record_every else {}
    )

    for k in range(n_steps):
        force = ctl.step(sample)
        rotating = ctl.rotating
        if rotating and rotation_time is None:
            rotation_time = sample.t
        if was_rotating and not rotating:
            losses += 1
        was_rotating = rotating
        in_window = sample.t >= t_steady
        for ev in ctl.last_events:
            if keep_events:
                events.append(ev)
            if in_window:
                win_events.append(ev)
                if ev.turning_point.side is Side.BDC:
                    if cycle_peak >= 0.0:
                        cycle_peaks.append(cycle_peak)
                    cycle_peak = 0.0
        if record_every and k % record_every == 0:
            series["t"].append(sample.t)
            series["theta"].append(sample.theta)
            series["x_p"].append(sample.x_p)
            series["force"].append(force)
            series["rod_load"].append(sample.rod_load)
        x_before = sample.x_p
        sample = plant.step(force)
        work = force * (sample.x_p - x_before)
        energy += work
        peak_force = max(peak_force, abs(force))
        load = sample.rod_load
        if rotation_time is None:
            startup_peak = max(startup_peak, load)
        if in_window:
            steady_energy += work
            window_peak = max(window_peak, load)
            if cycle_peak >= 0.0:
                cycle_peak = max(cycle_peak, load)

    steady = _steady_figures(
        win_events, cycle_peaks, window_peak, ctl, steady_energy, steady_window
    )
    return OfflineRun(
        duration=duration,
        theta0=th0,
        theta_dot0=theta_dot0,
        rotation_time=rotation_time,
        rotation_losses=losses,
        startup_peak=startup_peak,
        peak_force=peak_force,
        energy=energy,
        steady=steady,
        events=events,
        series=series,
    )


def _steady_figures(
    events: list[TurningPointEvent],
    cycle_peaks: list[float],
    window_peak: float,
    ctl: ActAndWaitController,
    steady_energy: float,
    window: float,
) -> SteadyFigures:
    tps = [e.turning_point for e in events]
    loads = np.array([tp.rod_load for tp in tps]) if tps else np.array([math.nan])
    freqs = np.array([tp.frequency for tp in tps if tp.frequency > 0.0])
    s_tdc = [signed_axial_load(tp) for tp in tps if tp.side is Side.TDC]
    s_bdc = [signed_axial_load(tp) for tp in tps if tp.side is Side.BDC]
    return SteadyFigures(
        rotating=bool(events) and len(events) >= 4 and all(e.rotating for e in events),
        turning_points=len(events),
        frequency=float(freqs.mean()) if freqs.size else 0.0,
        frequency_spread=float(freqs.max() - freqs.min()) if freqs.size else 0.0,
        tp_load_mean=float(np.mean(loads)),
        tp_load_p90=float(np.percentile(loads, 90)),
        tp_load_max=float(np.max(loads)),
        signed_load_tdc=float(np.mean(s_tdc)) if s_tdc else math.nan,
        signed_load_bdc=float(np.mean(s_bdc)) if s_bdc else math.nan,
        cycle_peak_mean=float(np.mean(cycle_peaks)) if cycle_peaks else window_peak,
        cycle_peak_max=window_peak,
        pulse_positive=ctl.heights.positive,
        pulse_negative=ctl.heights.negative,
        power=steady_energy / window,
    )


def open_loop_params(
    positive: float, negative: float, base: ControllerParams | None = None
) -> ControllerParams:
    """Controller parameters for fixed pulse heights (positive >= 0, negative <= 0) [N]."""
    return replace(
        base or ControllerParams(),
        mode="open_loop",
        pulse_positive=positive,
        pulse_negative=negative,
    )


# ---- open-loop sweeps (paper section 3, Fig. 9) ------------------------------------------------

#: The paper's minimal pulses that rotate (section 3): +1.02 N / -1.1 N; their ratio is the
#: default direction of a one-dimensional sweep.
PAPER_MIN_PULSES = (1.02, -1.1)
PAPER_RATIO = -PAPER_MIN_PULSES[1] / PAPER_MIN_PULSES[0]


@dataclass(frozen=True, slots=True)
class SweepPoint:
    """One open-loop run of a sweep: fixed pulses, a start, its figures."""

    pulse_positive: float
    """[N]"""
    pulse_negative: float
    """[N]"""
    start: str
    """'rest' (resting angle + offset, at rest) or 'spin' (TDC at :data:`SPIN_SPEED`)."""
    rotation_time: float | None
    """Time to rotation [s] (None: never)."""
    steady: SteadyFigures
    """Steady-window figures."""


def sweep_point(
    plant_params: PlantParams,
    positive: float,
    negative: float,
    start: str,
    duration: float,
    steady_window: float = 5.0,
) -> SweepPoint:
    """Run one open-loop point of a sweep from rest or spinning.

    :param start: 'rest' or 'spin'.
    """
    if start not in ("rest", "spin"):
        raise ValueError(f"start = {start!r} must be 'rest' or 'spin'")
    theta0, theta_dot0 = (None, 0.0) if start == "rest" else (0.0, SPIN_SPEED)
    result = run(
        plant_params,
        open_loop_params(positive, negative),
        duration,
        theta0=theta0,
        theta_dot0=theta_dot0,
        steady_window=steady_window,
    )
    return SweepPoint(positive, negative, start, result.rotation_time, result.steady)


def best_points(points: list[SweepPoint]) -> dict[str, SweepPoint | None]:
    """The steadily rotating points with the lowest turning-point load and cycle peak.

    :returns: ``{"tp_load": point, "cycle_peak": point}`` (None when nothing rotates).
    """
    rotating = [p for p in points if p.steady.rotating]
    if not rotating:
        return {"tp_load": None, "cycle_peak": None}
    return {
        "tp_load": min(rotating, key=lambda p: p.steady.tp_load_mean),
        "cycle_peak": min(rotating, key=lambda p: p.steady.cycle_peak_mean),
    }
