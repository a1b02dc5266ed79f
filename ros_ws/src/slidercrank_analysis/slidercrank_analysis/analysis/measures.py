"""Figures of merit of one run: frequency, amplitude growth, rod load, pulses, work, Eq. 7.

Where the paper shows each: per-cycle operating frequency (Fig. 10), amplitude growth towards ∓r
(Fig. 6b), rod load at the turning points and cycle-peak rod load (Figs. 7, 9; "1.5 N rod load
compared to approximately 17 N") and the start-up peak, pulse heights and actuator force and work
(Fig. 8), the equivalent crank mass (Eq. 7, Fig. 11).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slidercrank_analysis.analysis.data import (
    EMPTY,
    SIDE_BDC,
    SIDE_TDC,
    BoolArray,
    CommandArrays,
    FloatArray,
    SampleArrays,
    TurningPointArrays,
    max_or_nan,
    mean_or_nan,
)
from slidercrank_analysis.analysis.events import Passages, RotationOnset, same_side_frequency
from slidercrank_model.oscillation import equivalent_crank_mass
from slidercrank_model.physical_params import PlantParams


@dataclass(frozen=True)
class FrequencySeries:
    """Operating frequency per cycle (paper Fig. 10)."""

    t: FloatArray
    """Time of the turning point that ends the cycle [s]."""
    frequency: FloatArray
    """1 / period of that cycle (same-side turning points) [Hz]."""


def operating_frequency(tps: TurningPointArrays) -> FrequencySeries:
    """Per-cycle operating frequency at each turning point (both sides) [Hz], Fig. 10."""
    f = same_side_frequency(tps.t, tps.side)
    ok = np.isfinite(f)
    return FrequencySeries(t=tps.t[ok], frequency=f[ok])


def steady_frequency(tps: TurningPointArrays, cycles: int = 10) -> float:
    """Mean frequency over the last ``cycles`` cycles [Hz]: cycles / elapsed time.

    Uses the last ``2 cycles + 1`` turning points (alternating sides), so the estimate is the
    number of full cycles over the time they took. NaN with fewer turning points.
    """
    n = 2 * cycles + 1
    if len(tps) < n or cycles < 1:
        return math.nan
    dt = float(tps.t[-1] - tps.t[-n])
    return cycles / dt if dt > 0.0 else math.nan


@dataclass(frozen=True)
class AmplitudeGrowth:
    """Piston position at the turning points against the dead centres (paper Fig. 6b)."""

    t_bdc: FloatArray
    """Times of the BDC-side turning points [s]."""
    x_bdc: FloatArray
    """x_p there [m] (→ −r)."""
    t_tdc: FloatArray
    """Times of the TDC-side turning points [s]."""
    x_tdc: FloatArray
    """x_p there [m] (→ +r)."""
    r: float
    """Crank radius [m]: the dead centres are at ∓r."""

    @property
    def error_bdc(self) -> FloatArray:
        """BDC error x_p + r [m] (0 once the dead centre is reached)."""
        return self.x_bdc + self.r

    @property
    def error_tdc(self) -> FloatArray:
        """TDC error x_p − r [m]."""
        return self.x_tdc - self.r


def amplitude_growth(tps: TurningPointArrays, r: float) -> AmplitudeGrowth:
    """Turning-point positions per side, Fig. 6b."""
    b = tps.side == SIDE_BDC
    d = tps.side == SIDE_TDC
    return AmplitudeGrowth(tps.t[b], tps.x_p[b], tps.t[d], tps.x_p[d], float(r))


@dataclass(frozen=True)
class CyclePeaks:
    """The largest rod load of each cycle (BDC-side turning point to the next)."""

    t_start: FloatArray
    """Start of the cycle [s]."""
    t_end: FloatArray
    """End of the cycle [s]."""
    peak: FloatArray
    """max |rod load| over the cycle [N]."""


def cycle_peaks(samples: SampleArrays, tps: TurningPointArrays) -> CyclePeaks:
    """max |rod load| over each cycle between successive BDC-side turning points."""
    tb = tps.t[tps.side == SIDE_BDC]
    if tb.size < 2:
        return CyclePeaks(EMPTY.copy(), EMPTY.copy(), EMPTY.copy())
    load = samples.rod_load
    lo = np.searchsorted(samples.t, tb[:-1], side="left")
    hi = np.searchsorted(samples.t, tb[1:], side="right")
    peaks = np.array([load[a:b].max() if b > a else np.nan for a, b in zip(lo, hi, strict=True)])
    return CyclePeaks(tb[:-1].copy(), tb[1:].copy(), peaks)


@dataclass(frozen=True)
class RodLoadFigures:
    """Rod-load figures of merit [N]; "at the turning points" and "cycle peak" differ."""

    turning_points_mean: float
    """Steady rod load at the turning points: mean over the last cycles."""
    turning_points_max: float
    """Steady rod load at the turning points: max over the last cycles."""
    cycle_peak_mean: float
    """Steady cycle-peak rod load (max over each cycle): mean over the last cycles."""
    cycle_peak_max: float
    """Steady cycle-peak rod load: max over the last cycles."""
    startup_peak: float
    """max |rod load| from the start until rotation is confirmed + margin (whole run if never)."""
    startup_peak_t: float
    """When the start-up peak occurred [s]."""
    overall_peak: float
    """max |rod load| over the whole run."""
    nominal: float
    """k r, the spring force at the dead centres (paper: ≈ 17 N) [N]."""
    cycles: int
    """Number of cycles the steady figures average over (may be fewer than asked)."""


def rod_load_figures(
    samples: SampleArrays,
    tps: TurningPointArrays,
    onset: RotationOnset,
    params: PlantParams,
    cycles: int = 10,
    startup_margin: float = 0.25,
) -> RodLoadFigures:
    """Steady rod load at the turning points and per cycle peak, and the start-up peak.

    :param cycles: the steady state is the last ``cycles`` cycles (2 ``cycles`` turning points).
    :param startup_margin: start-up lasts this long after rotation is confirmed [s].
    """
    load = samples.rod_load
    n_tp = min(len(tps), 2 * cycles)
    tp_last = tps.rod_load[len(tps) - n_tp :]
    peaks = cycle_peaks(samples, tps)
    n_c = min(peaks.peak.size, cycles)
    pk_last = peaks.peak[peaks.peak.size - n_c :]
    t_stop = onset.t_confirmed + startup_margin if onset.reached else math.inf
    m = samples.t <= t_stop
    if np.any(m):
        i = int(np.argmax(np.where(m, load, -np.inf)))
        startup, startup_t = float(load[i]), float(samples.t[i])
    else:
        startup, startup_t = math.nan, math.nan
    return RodLoadFigures(
        turning_points_mean=mean_or_nan(tp_last),
        turning_points_max=max_or_nan(tp_last),
        cycle_peak_mean=mean_or_nan(pk_last),
        cycle_peak_max=max_or_nan(pk_last),
        startup_peak=startup,
        startup_peak_t=startup_t,
        overall_peak=max_or_nan(load),
        nominal=params.k * params.r,
        cycles=min(n_c, n_tp // 2),
    )


# ---- actuator --------------------------------------------------------------------------------


@dataclass(frozen=True)
class PulseSeries:
    """The launch pulses actually commanded: one row per pulse (a run of non-zero force)."""

    t_start: FloatArray
    """Start of the pulse [s]."""
    duration: FloatArray
    """Length of the pulse [s]."""
    height: FloatArray
    """Force at the start of the pulse [N] (constant over a pulse for a perfect actuator)."""

    @property
    def positive(self) -> BoolArray:
        """Mask of the positive pulses (launch from the BDC side)."""
        return self.height > 0.0

    @property
    def negative(self) -> BoolArray:
        """Mask of the negative pulses (launch from the TDC side)."""
        return self.height < 0.0


def pulse_series(t: FloatArray, force: FloatArray) -> PulseSeries:
    """Pulses of a piecewise-constant force: maximal runs of samples with one non-zero sign.

    :param t: times of the force values [s] (command sample stamps, or sample times).
    :param force: the force held from each time to the next [N].
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(force, dtype=float)
    if f.size == 0:
        return PulseSeries(EMPTY.copy(), EMPTY.copy(), EMPTY.copy())
    s = np.sign(f)
    edges = np.flatnonzero(np.diff(s) != 0) + 1
    starts = np.concatenate(([0], edges))
    ends = np.concatenate((edges, [f.size]))
    keep = s[starts] != 0
    starts, ends = starts[keep], ends[keep]
    dt = float(np.median(np.diff(t))) if t.size > 1 else 0.0
    t_end = np.where(ends < t.size, t[np.minimum(ends, t.size - 1)], t[-1] + dt)
    return PulseSeries(t[starts].copy(), t_end - t[starts], f[starts].copy())


@dataclass(frozen=True)
class PulseFigures:
    """Pulse heights at landmarks of the run [N] (positive / negative launch)."""

    first_positive: float
    first_negative: float
    at_rotation_positive: float
    """Height of the last pulse that started before the rotation onset (NaN if never)."""
    at_rotation_negative: float
    final_positive: float
    """Mean over the last ``cycles`` pulses of the sign."""
    final_negative: float
    max_positive: float
    min_negative: float
    """The most negative pulse."""
    count_positive: int
    count_negative: int


def pulse_figures(pulses: PulseSeries, onset: RotationOnset, cycles: int = 10) -> PulseFigures:
    """First, at-rotation, final and extreme pulse heights per sign."""

    def pick(mask: BoolArray) -> tuple[float, float, float, float]:
        h, ts = pulses.height[mask], pulses.t_start[mask]
        if h.size == 0:
            return math.nan, math.nan, math.nan, math.nan
        before = h[ts <= onset.t_onset] if onset.reached else h[:0]
        at = float(before[-1]) if before.size else math.nan
        ext = float(h.max()) if h[0] > 0 else float(h.min())
        return float(h[0]), at, float(np.mean(h[-cycles:])), ext

    p, n = pick(pulses.positive), pick(pulses.negative)
    return PulseFigures(
        first_positive=p[0],
        first_negative=n[0],
        at_rotation_positive=p[1],
        at_rotation_negative=n[1],
        final_positive=p[2],
        final_negative=n[2],
        max_positive=p[3],
        min_negative=n[3],
        count_positive=int(np.count_nonzero(pulses.positive)),
        count_negative=int(np.count_nonzero(pulses.negative)),
    )


@dataclass(frozen=True)
class ActuatorFigures:
    """Actuator force and work over the run."""

    peak_force: float
    """max |applied force| [N]."""
    peak_command: float
    """max |commanded force| [N] (NaN without recorded commands)."""
    energy_net: float
    """∫ F v_p dt [J]: net work done on the mechanism."""
    energy_abs: float
    """∫ |F v_p| dt [J]: work the actuator handles, motoring and braking."""
    energy_startup: float
    """∫ |F v_p| dt up to the rotation onset [J] (NaN if never)."""


def actuator_work(samples: SampleArrays) -> tuple[float, float, FloatArray]:
    """Net and absolute actuator work [J], and the cumulative absolute work per sample.

    The force is held constant over each step (zero-order hold) and ``force[k]`` is the force of
    the step that ended at sample k, so the work of step k is exactly F_k (x_k − x_{k−1}):
    ∫ F v_p dt = Σ F_k Δx_k, without a quadrature error. The absolute work Σ |F_k Δx_k| equals
    ∫ |F v_p| dt except in the few steps where v_p changes sign (turning points), where the
    force is then at most one step old.
    """
    if len(samples) < 2:
        return 0.0, 0.0, np.zeros(len(samples))
    w = samples.force[1:] * np.diff(samples.x_p)
    cum = np.concatenate(([0.0], np.cumsum(np.abs(w))))
    return float(np.sum(w)), float(cum[-1]), cum


def actuator_figures(
    samples: SampleArrays, commands: CommandArrays | None, onset: RotationOnset
) -> ActuatorFigures:
    """Peak force and work of the actuator."""
    net, absolute, cum = actuator_work(samples)
    if onset.reached and len(samples):
        i = int(np.searchsorted(samples.t, onset.t_onset, side="right")) - 1
        e_start = float(cum[max(i, 0)])
    else:
        e_start = math.nan
    return ActuatorFigures(
        peak_force=max_or_nan(np.abs(samples.force)),
        peak_command=max_or_nan(np.abs(commands.force)) if commands is not None else math.nan,
        energy_net=net,
        energy_abs=absolute,
        energy_startup=e_start,
    )


# ---- Eq. 7 -----------------------------------------------------------------------------------


@dataclass(frozen=True)
class EquivalentMassSeries:
    """Equivalent crank mass m_r,eq = I_r θ̇² / v_p² (Eq. 7, Fig. 11)."""

    t: FloatArray
    """Sample times [s]."""
    m_eq: FloatArray
    """m_r,eq at each sample [kg]; inf at the dead centres."""
    t_cycle: FloatArray
    """End of each half cycle (turning point) [s]."""
    m_eq_cycle_max: FloatArray
    """Largest m_r,eq over each half cycle [kg] (at the turning point while oscillating)."""


def equivalent_mass_series(
    samples: SampleArrays,
    tps: TurningPointArrays,
    params: PlantParams,
    passages: Passages | None = None,
) -> EquivalentMassSeries:
    """Eq. 7 along the run, and its per-half-cycle maximum (the envelope of Fig. 11).

    ½ m_r,eq v_p² = ½ I_r θ̇² gives m_r,eq = I_r θ̇²/v_p² = I_r / (dx_p/dθ)², since
    v_p = (dx_p/dθ) θ̇: the angle alone fixes it, which avoids 0/0 at the turning points of an
    oscillation (θ̇ = v_p = 0 there). It is infinite at the dead centres, which a rotating crank
    passes (the paper: "eq. 7 goes to infinity"): with ``passages``, the envelope of a half
    cycle in which a dead centre was passed is inf, not the (finite, sampling-dependent) value
    of the sample that happened to land nearest to the dead centre.
    """
    m = np.asarray(equivalent_crank_mass(params, samples.theta), dtype=float)
    if len(tps) < 2:
        return EquivalentMassSeries(samples.t, m, EMPTY.copy(), EMPTY.copy())
    lo = np.searchsorted(samples.t, tps.t[:-1], side="left")
    hi = np.searchsorted(samples.t, tps.t[1:], side="right")
    env = np.array([m[a:b].max() if b > a else np.nan for a, b in zip(lo, hi, strict=True)])
    if passages is not None and len(passages):
        # A rotating crank's turning points are its dead centres: the passage lies at an end of
        # the half cycle, within a sample or two of the turning point's time.
        tol = 2.0 * float(np.median(np.diff(samples.t))) if len(samples) > 1 else 0.0
        first = np.searchsorted(passages.t, tps.t[:-1] - tol, side="left")
        after = np.searchsorted(passages.t, tps.t[1:] + tol, side="right")
        env = np.where(after > first, np.inf, env)
    return EquivalentMassSeries(samples.t, m, tps.t[1:].copy(), env)
