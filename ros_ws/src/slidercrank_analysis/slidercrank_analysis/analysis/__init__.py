"""The analysis of one run (plain numpy; only reading a bag imports the bag package): every
figure of merit from its samples and the controller's events.

One concern per module: :mod:`.data` (the run as columns), :mod:`.bag` (a run from a bag),
:mod:`.events` (dead-centre passages, rotation onset, turning points), :mod:`.measures`
(frequency, amplitude, rod load, pulses, work, Eq. 7), :mod:`.losses` (per-topic counts against
the publishers' counters, loop timing). :func:`analyse` computes them all into one frozen
:class:`Analysis`; the names below are the package's public API (as the modules define them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slidercrank_analysis.analysis.bag import (
    params_from_custom_data,
    run_data_from_arrays,
    run_data_from_bag,
)
from slidercrank_analysis.analysis.data import (
    SIDE_BDC,
    SIDE_TDC,
    CommandArrays,
    RunData,
    SampleArrays,
    StatusArrays,
    TurningPointArrays,
    run_data_from_samples,
    truncate,
)
from slidercrank_analysis.analysis.events import (
    Passages,
    RotationOnset,
    dead_centre_passages,
    find_turning_points,
    refine_turning_times,
    rotation_onset,
    same_side_frequency,
    turning_points_of,
)
from slidercrank_analysis.analysis.losses import (
    FAULT_NAMES,
    TimingFigures,
    TopicCount,
    timing_figures,
    topic_counts,
)
from slidercrank_analysis.analysis.measures import (
    ActuatorFigures,
    AmplitudeGrowth,
    CyclePeaks,
    EquivalentMassSeries,
    FrequencySeries,
    PulseFigures,
    PulseSeries,
    RodLoadFigures,
    actuator_figures,
    actuator_work,
    amplitude_growth,
    cycle_peaks,
    equivalent_mass_series,
    operating_frequency,
    pulse_figures,
    pulse_series,
    rod_load_figures,
    steady_frequency,
)

__all__ = [
    "FAULT_NAMES", "SIDE_BDC", "SIDE_TDC", "ActuatorFigures", "AmplitudeGrowth", "Analysis",
    "CommandArrays", "CyclePeaks", "EquivalentMassSeries", "FrequencySeries", "Passages",
    "PulseFigures", "PulseSeries", "RodLoadFigures", "RotationOnset", "RunData", "SampleArrays",
    "StatusArrays", "TimingFigures", "TopicCount", "TurningPointArrays", "actuator_figures",
    "actuator_work", "amplitude_growth", "analyse", "cycle_peaks", "dead_centre_passages",
    "equivalent_mass_series", "find_turning_points", "operating_frequency",
    "params_from_custom_data", "pulse_figures", "pulse_series", "refine_turning_times",
    "rod_load_figures", "rotation_onset", "run_data_from_arrays", "run_data_from_bag",
    "run_data_from_samples", "same_side_frequency", "steady_frequency", "timing_figures",
    "topic_counts", "truncate", "turning_points_of",
]  # fmt: skip


@dataclass(frozen=True)
class Analysis:
    """All figures of merit and series of one run."""

    duration: float
    """Time from the first to the last sample [s]."""
    samples: int
    """Samples analysed."""
    passages: Passages
    onset: RotationOnset
    turning_points: TurningPointArrays
    frequency: FrequencySeries
    steady_frequency: float
    """Mean frequency over the last cycles [Hz]."""
    amplitude: AmplitudeGrowth
    rod_load: RodLoadFigures
    pulses: PulseSeries
    pulse_figures: PulseFigures
    actuator: ActuatorFigures
    equivalent_mass: EquivalentMassSeries
    topics: dict[str, TopicCount]
    timing: TimingFigures
    cycles: int
    """Cycles that define the steady state."""


def analyse(
    run: RunData,
    cycles: int = 10,
    startup_margin: float = 0.25,
    position_hysteresis: float = 0.0,
    angle_hysteresis: float = 0.01,
    rotation_timeout: float = 1.0,
) -> Analysis:
    """Every figure of merit of one run.

    :param cycles: the steady state is the last ``cycles`` cycles.
    :param startup_margin: start-up lasts this long after rotation is confirmed [s].
    :param position_hysteresis: for turning points found in the samples (noisy runs) [m].
    :param angle_hysteresis: band of the dead-centre passages [rad] (default: the controller's
        ``rotation_angle_hysteresis``); it keeps encoder noise from breaking a rotation into
        back-and-forth passages and changes nothing in a noise-free run.
    :param rotation_timeout: longest time between dead-centre passages of one rotation [s].
    """
    s = run.samples
    if len(s) == 0:
        raise ValueError("the run has no samples")
    passages = dead_centre_passages(s.t, s.theta, angle_hysteresis)
    tps = turning_points_of(run, position_hysteresis)
    t_ctrl = math.nan
    if tps.rotating is not None and np.any(tps.rotating):
        t_ctrl = float(tps.t[np.argmax(tps.rotating)])
    onset = rotation_onset(passages, float(s.t[-1]), rotation_timeout, t_ctrl)
    if run.commands is not None and len(run.commands):
        pulses = pulse_series(run.commands.sample_t, run.commands.force)
    else:
        # force[k] was applied over the step ending at t[k]: it was commanded at t[k-1].
        pulses = pulse_series(s.t[:-1], s.force[1:])
    return Analysis(
        duration=float(s.t[-1] - s.t[0]),
        samples=len(s),
        passages=passages,
        onset=onset,
        turning_points=tps,
        frequency=operating_frequency(tps),
        steady_frequency=steady_frequency(tps, cycles),
        amplitude=amplitude_growth(tps, run.params.r),
        rod_load=rod_load_figures(s, tps, onset, run.params, cycles, startup_margin),
        pulses=pulses,
        pulse_figures=pulse_figures(pulses, onset, cycles),
        actuator=actuator_figures(s, run.commands, onset),
        equivalent_mass=equivalent_mass_series(s, tps, run.params, passages),
        topics=topic_counts(run),
        timing=timing_figures(run.plant_status, run.controller_status),
        cycles=cycles,
    )
