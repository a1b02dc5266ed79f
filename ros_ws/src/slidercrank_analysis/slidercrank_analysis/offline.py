"""Offline runs for the scripts, sweeps and tests: the lockstep loop, analysed as a bag is.

Every run here is :func:`slidercrank_analysis.lockstep.run_lockstep_offline` (plant core,
actuator guard, controller core, in the graph's order and arithmetic, so a lockstep graph run
gives the same commands bit for bit) followed by :func:`slidercrank_analysis.analysis.analyse`
and the figures of merit of :mod:`slidercrank_analysis.merit`: the numbers are the report's.
Used by ``scripts/sweep_open_loop.py``, ``scripts/closed_loop_offline.py`` and the tests. No rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from slidercrank_analysis import merit
from slidercrank_analysis.analysis import Analysis, RunData, analyse, run_data_from_samples
from slidercrank_analysis.command_timing import CommandTiming, run_with_timing
from slidercrank_analysis.lockstep import LockstepRun, plant_setup, run_lockstep_offline
from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.controller import TurningPointEvent
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.physical_params import PlantParams
from slidercrank_plant.plant_config import PlantNodeParams

#: Crank speed at TDC for a start "spinning" [rad/s]: enough for the first revolution whatever
#: the pulses, so the rotating branch can be mapped below the pulses that start from rest.
SPIN_SPEED = 60.0

#: The plant node's parameter file (start rule, rate, force limit of the offline loop).
PLANT_YAML = Path(__file__).resolve().parents[2] / "slidercrank_plant" / "config" / "plant.yaml"


@dataclass(slots=True)
class OfflineRun:
    """One offline lockstep run with its analysis (the report's figures)."""

    duration: float
    """Simulated time [s]."""
    theta0: float
    """Initial crank angle [rad]."""
    theta_dot0: float
    """Initial crank speed [rad/s]."""
    lockstep: LockstepRun
    """Samples, commands and turning-point events of the loop."""
    data: RunData
    """The same arrays a bag of the run gives."""
    analysis: Analysis
    """:func:`slidercrank_analysis.analysis.analyse` of ``data``."""

    @property
    def events(self) -> list[TurningPointEvent]:
        """The controller's turning-point events in order."""
        return self.lockstep.events

    @property
    def figures(self) -> dict[str, Any]:
        """The figures of merit (:func:`slidercrank_analysis.merit.figures`)."""
        return merit.figures(self.analysis)

    @property
    def rotation_time(self) -> float | None:
        """Time to rotation [s] (confirmed from the samples); None when never."""
        t: float | None = self.figures["time_to_rotation_s"]
        return t

    def summary(self) -> dict[str, object]:
        """Plain-JSON dictionary: the start and the figures of merit."""
        return {
            "duration_s": self.duration,
            "theta0_rad": self.theta0,
            "theta_dot0_rad_s": self.theta_dot0,
            **self.figures,
        }


def node_params(
    theta0: float | None = None, theta_dot0: float = 0.0, base: PlantNodeParams | None = None
) -> PlantNodeParams:
    """The plant node's parameters for a start at ``theta0`` (None: its start rule, from rest).

    :param base: the node's table (default: :data:`PLANT_YAML`'s).
    """
    node = base if base is not None else plant_setup(PLANT_YAML)[2]
    if theta0 is None:
        return replace(node, start_from_rest=True, theta_dot0=theta_dot0)
    return replace(node, start_from_rest=False, theta0=theta0, theta_dot0=theta_dot0)


def rest_start(plant: PlantParams, node: PlantNodeParams | None = None) -> float:
    """Initial angle of a start from rest, by the plant node's own rule [rad]."""
    return node_params(base=node).start_angle(plant)


def run(
    plant_params: PlantParams,
    controller_params: ControllerParams,
    duration: float,
    *,
    theta0: float | None = None,
    theta_dot0: float = 0.0,
    imperfection: ImperfectionParams | None = None,
    node: PlantNodeParams | None = None,
    cycles: int = 10,
    timing: CommandTiming | None = None,
) -> OfflineRun:
    """Run the lockstep loop from (θ0, θ̇0) for ``duration`` seconds and analyse it.

    :param plant_params: the mechanism.
    :param controller_params: the controller.
    :param duration: simulated time [s].
    :param theta0: initial crank angle [rad]; default: the plant node's start from rest.
    :param theta_dot0: initial crank speed [rad/s].
    :param imperfection: sensor/actuator imperfection model of the plant (default none).
    :param node: the plant node's table (rate, force limit, ...; default :data:`PLANT_YAML`'s).
    :param cycles: the steady state is the last ``cycles`` cycles (as the report's).
    :param timing: when the plant holds each answer (default: lockstep, every answer over the
        step after its sample; :mod:`slidercrank_analysis.command_timing`).
    """
    if not duration > 0.0:
        raise ValueError(f"duration = {duration!r} s must be > 0")
    cfg = node_params(theta0, theta_dot0, node)
    steps = round(duration * cfg.rate_hz)
    imperfect = imperfection or ImperfectionParams()
    loop = (
        run_lockstep_offline(plant_params, imperfect, cfg, controller_params, steps)
        if timing is None
        else run_with_timing(plant_params, imperfect, cfg, controller_params, steps, timing)
    )
    data = run_data_from_samples(loop.samples, loop.commands, loop.events, plant_params)
    return OfflineRun(
        duration=duration,
        theta0=cfg.start_angle(plant_params),
        theta_dot0=theta_dot0,
        lockstep=loop,
        data=data,
        analysis=analyse(data, cycles=cycles),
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
    figures: dict[str, Any]
    """The figures of merit (:func:`slidercrank_analysis.merit.figures`)."""

    @property
    def rotating(self) -> bool:
        """The run ends rotating."""
        return bool(self.figures["rotating_at_end"])


def sweep_point(
    plant_params: PlantParams,
    positive: float,
    negative: float,
    start: str,
    duration: float,
    cycles: int = 10,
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
        cycles=cycles,
    )
    return SweepPoint(positive, negative, start, result.rotation_time, result.figures)


def sweep_row(p: SweepPoint) -> dict[str, Any]:
    """The figures of one sweep point as a flat row (``sweep.json``/``sweep.csv``; Fig. 9 reads
    ``rotating``, ``frequency``, ``tp_load_mean`` and ``cycle_peak_mean``)."""
    f = p.figures
    return {
        "rotating": p.rotating,
        "frequency": f["steady_frequency_hz"],
        "tp_load_mean": f["rod_load_turning_points_n"],
        "tp_load_max": f["rod_load_turning_points_max_n"],
        "cycle_peak_mean": f["rod_load_cycle_peak_n"],
        "cycle_peak_max": f["rod_load_cycle_peak_max_n"],
        "startup_peak": f["startup_peak_rod_load_n"],
        "pulse_positive": f["pulse_heights_n"]["final"]["positive"],
        "pulse_negative": f["pulse_heights_n"]["final"]["negative"],
        "energy": f["energy_j"]["absolute"],
    }


def best_points(points: list[SweepPoint]) -> dict[str, SweepPoint | None]:
    """The steadily rotating points with the lowest turning-point load and cycle peak.

    :returns: ``{"tp_load": point, "cycle_peak": point}`` (None when nothing rotates).
    """
    rotating = [p for p in points if p.rotating]
    if not rotating:
        return {"tp_load": None, "cycle_peak": None}
    return {
        "tp_load": min(rotating, key=lambda p: p.figures["rod_load_turning_points_n"]),
        "cycle_peak": min(rotating, key=lambda p: p.figures["rod_load_cycle_peak_n"]),
    }
