"""Figures of merit of one run, from its samples and controller events (plain numpy, no rclpy).

The input is a :class:`RunData`: the plant's samples as columns (:class:`SampleArrays`), and,
when they were recorded, the controller's turning-point events, its commands and both status
topics. :func:`run_data_from_bag` builds one from a bag (through
:func:`slidercrank_bag.reader.read_bag`), :func:`run_data_from_samples` from the offline
lockstep loop (:mod:`slidercrank_analysis.lockstep`), so a bag of a lockstep run and the same
run offline give the same arrays and the same figures.

What is computed, and where the paper shows it:

* dead-centre passages and the onset of continuous rotation (section 3: "at approximately
  25 s ... the crank mechanism starts rotating"), :func:`rotation_onset`;
* turning points of the piston (section 2.2), from the controller's events or from the samples
  (:func:`find_turning_points`); per-cycle operating frequency (Fig. 10),
  :func:`operating_frequency`; oscillation amplitude growth towards ∓r (Fig. 6b),
  :func:`amplitude_growth`;
* rod load at the turning points and cycle-peak rod load (Figs. 7, 9; "1.5 N rod load compared
  to approximately 17 N"), :func:`rod_load_figures`, and the start-up peak;
* pulse heights over time and actuator force and work (Fig. 8), :func:`pulse_series`,
  :func:`actuator_figures`;
* equivalent crank mass (Eq. 7, Fig. 11), :func:`equivalent_mass_series`;
* per-topic sample counts and losses against the publishers' own counters, and the plant's loop
  timing, :func:`topic_counts`, :func:`timing_figures`.

Every result is a frozen dataclass of floats/ints/arrays; :func:`analyse` computes them all.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from slidercrank_model.oscillation import equivalent_crank_mass
from slidercrank_model.params import PlantParams

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]

#: Sides of a turning point, as ``slidercrank_msgs/TurningPoint.SIDE_*``.
SIDE_BDC = 0
SIDE_TDC = 1

#: Topic names of the graph (default namespace ``/slidercrank``; see
#: slidercrank_interface.interface).
DEFAULT_NAMESPACE = "/slidercrank"
JOINT_STATES = "joint_states"
ROD_LOAD = "rod_load"
ACTUATOR_COMMAND = "actuator_command"
TURNING_POINT = "turning_point"
PLANT_STATUS = "plant_status"
CONTROLLER_STATUS = "controller_status"
CRANK_JOINT = "crank_joint"
PISTON_JOINT = "piston_joint"

#: The topics of the graph the analysis decodes (relative to the namespace).
_RUN_TOPICS = (
    JOINT_STATES, ROD_LOAD, ACTUATOR_COMMAND, TURNING_POINT, PLANT_STATUS, CONTROLLER_STATUS,
)  # fmt: skip

#: ``slidercrank_msgs/PlantStatus.FAULT_*`` by value.
FAULT_NAMES = {1: "COMMAND_TIMEOUT", 2: "STATE_OUT_OF_RANGE", 3: "NON_FINITE_STATE"}

_EMPTY = np.zeros(0)


# ---- the run's data -------------------------------------------------------------------------


@dataclass(frozen=True)
class SampleArrays:
    """The plant's samples as columns, SI units (one row per sample, time ascending)."""

    t: FloatArray
    """Sample time [s] from the first sample (header stamp; simulated time in lockstep)."""
    theta: FloatArray
    """Crank angle, unwrapped [rad] (0 at TDC)."""
    theta_dot: FloatArray
    """Crank angular velocity [rad/s]."""
    x_p: FloatArray
    """Piston position [m] (0 at half stroke, +r at TDC)."""
    v_p: FloatArray
    """Piston velocity [m/s]."""
    force: FloatArray
    """Actuator force applied during the step that ended at this sample [N]."""
    rod_load_x: FloatArray
    """Rod load on the piston along x [N]."""
    rod_load_y: FloatArray
    """Rod load on the piston along y [N]."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def rod_load(self) -> FloatArray:
        """Rod load magnitude [N]."""
        return np.hypot(self.rod_load_x, self.rod_load_y)

    def between(self, t0: float, t1: float) -> SampleArrays:
        """The samples with ``t0 <= t <= t1``."""
        m = (self.t >= t0) & (self.t <= t1)
        return SampleArrays(*(getattr(self, f)[m] for f in _SAMPLE_FIELDS))


_SAMPLE_FIELDS = ("t", "theta", "theta_dot", "x_p", "v_p", "force", "rod_load_x", "rod_load_y")


@dataclass(frozen=True)
class TurningPointArrays:
    """Turning points of the piston as columns (one row per turning point, time ascending)."""

    t: FloatArray
    """Time of the turning point [s]."""
    side: IntArray
    """:data:`SIDE_BDC` (piston at its negative extreme) or :data:`SIDE_TDC`."""
    x_p: FloatArray
    """Piston position there [m]."""
    theta: FloatArray
    """Crank angle there [rad]."""
    rod_load: FloatArray
    """Rod load magnitude there [N]."""
    rod_load_x: FloatArray
    """Axial rod load there [N]."""
    frequency: FloatArray
    """1 / (time since the previous turning point of the same side) [Hz]; NaN when unknown."""
    rotating: BoolArray | None = None
    """The controller's rotation flag there (events only)."""
    pulse_positive: FloatArray | None = None
    """Positive pulse height the controller chose there [N] (events only)."""
    pulse_negative: FloatArray | None = None
    """Negative pulse height the controller chose there [N] (events only)."""
    source: str = "samples"
    """'events' (the controller's TurningPoint messages) or 'samples' (found here)."""

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class CommandArrays:
    """The controller's actuator commands as columns."""

    t: FloatArray
    """Command stamp [s] (controller clock)."""
    sample_t: FloatArray
    """Stamp of the sample the command answers [s]."""
    sequence: IntArray
    """The sender's sequence number [-]."""
    force: FloatArray
    """Commanded force [N]."""

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class StatusArrays:
    """A status topic (plant or controller) as columns: stamp plus numeric fields."""

    t: FloatArray
    """Status stamp [s]."""
    fields: dict[str, FloatArray]
    """Numeric fields by message field name."""
    text: dict[str, str] = field(default_factory=dict)
    """Text fields of the last message, where known (e.g. ``clock_mode``)."""

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def last(self, name: str) -> float:
        """The field's value in the last message (NaN when absent or empty)."""
        col = self.fields.get(name)
        return float(col[-1]) if col is not None and col.size else math.nan


@dataclass(frozen=True)
class RunData:
    """Everything the analysis reads of one run."""

    samples: SampleArrays
    """The plant's samples (JointState paired with WrenchStamped by stamp)."""
    params: PlantParams = field(default_factory=PlantParams)
    """Mechanism parameters of the run (Table 1 unless the bag says otherwise)."""
    turning_points: TurningPointArrays | None = None
    """The controller's turning-point events (None when not recorded)."""
    commands: CommandArrays | None = None
    """The controller's commands (None when not recorded)."""
    plant_status: StatusArrays | None = None
    """``plant_status`` messages (None when not recorded)."""
    controller_status: StatusArrays | None = None
    """``controller_status`` messages (None when not recorded)."""
    recorded: dict[str, int] = field(default_factory=dict)
    """Messages in the bag per topic (the recorder's count)."""
    topic_stamps: dict[str, IntArray] = field(default_factory=dict)
    """Header stamps [ns] per sensor/command topic, for the loss accounting (as recorded)."""
    time_origin_ns: int = 0
    """Stamp of the first sample [ns]: every time [s] of the run counts from it."""
    namespace: str = DEFAULT_NAMESPACE
    """Namespace of the plant and controller topics."""
    recorder_summary: dict[str, Any] | None = None
    """The recorder's own per-topic summary, if the bag holds it."""
    custom_data: dict[str, str] = field(default_factory=dict)
    """The bag's ``custom_data`` (how it was made)."""


# ---- dead-centre passages and rotation -------------------------------------------------------


@dataclass(frozen=True)
class Passages:
    """Dead-centre passages of the crank: θ crossing a multiple of π."""

    t: FloatArray
    """Crossing time, interpolated between samples [s]."""
    m: IntArray
    """The dead centre passed, θ = m π (even m: TDC, odd m: BDC)."""
    direction: IntArray
    """+1 when θ rose through it, −1 when it fell."""

    def __len__(self) -> int:
        return int(self.t.shape[0])


def dead_centre_passages(t: FloatArray, theta: FloatArray, hysteresis: float = 0.0) -> Passages:
    """Every crossing of θ = mπ [rad] in a sampled, unwrapped crank angle.

    With ``hysteresis`` > 0 a dead centre counts as passed only once θ is that far beyond it
    and as passed back only once θ is that far before it (so encoder noise around a dead centre
    cannot count it repeatedly); the time is that of the last crossing of mπ before, so that a
    noise-free run gives the same times with and without hysteresis.

    :param t: sample times [s].
    :param theta: crank angle [rad], unwrapped.
    :param hysteresis: angle band [rad], >= 0.
    """
    t = np.asarray(t, dtype=float)
    theta = np.asarray(theta, dtype=float)
    if theta.size < 2:
        return Passages(_EMPTY.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64))
    if hysteresis <= 0.0:
        j = np.floor(theta / math.pi).astype(np.int64)
        idx = np.flatnonzero(np.diff(j) != 0)
        ts: list[float] = []
        ms: list[int] = []
        ds: list[int] = []
        for i in idx:
            j0, j1 = int(j[i]), int(j[i + 1])
            step = 1 if j1 > j0 else -1
            # One sample never moves the crank by π; the loop only guards degenerate input.
            for jj in range(j0, j1, step):
                m = jj + 1 if step > 0 else jj
                th0, th1 = theta[i], theta[i + 1]
                s = (m * math.pi - th0) / (th1 - th0) if th1 != th0 else 0.0
                ts.append(float(t[i] + min(max(s, 0.0), 1.0) * (t[i + 1] - t[i])))
                ms.append(m)
                ds.append(step)
        return Passages(np.asarray(ts), np.asarray(ms, np.int64), np.asarray(ds, np.int64))
    # With hysteresis: a small state machine over the samples that leave the current band.
    h = float(hysteresis)
    jc = math.floor(theta[0] / math.pi)  # θ lies in [jc π, (jc+1) π) up to the band
    ts, ms, ds = [], [], []
    # Only samples outside the current band can pass anything; the band moves with each
    # passage, so scan the candidates where θ leaves the band around the nearest multiple of π.
    cand = np.flatnonzero(np.abs(theta / math.pi - np.rint(theta / math.pi)) * math.pi >= h)

    def crossing(i: int, m: int, d: int) -> float:
        # Last crossing of mπ before sample i (θ on the near side at k, not at k + 1).
        target = m * math.pi
        k = i - 1
        while k > 0 and d * (theta[k] - target) >= 0.0:
            k -= 1
        th0, th1 = theta[k], theta[k + 1]
        frac = (target - th0) / (th1 - th0) if th1 != th0 else 0.0
        return float(t[k] + min(max(frac, 0.0), 1.0) * (t[k + 1] - t[k]))

    for i in cand[cand > 0]:
        th = theta[i]
        while th >= (jc + 1) * math.pi + h:
            jc += 1
            ts.append(crossing(int(i), jc, 1))
            ms.append(jc)
            ds.append(1)
        while th < jc * math.pi - h:
            ts.append(crossing(int(i), jc, -1))
            ms.append(jc)
            ds.append(-1)
            jc -= 1
    return Passages(np.asarray(ts), np.asarray(ms, np.int64), np.asarray(ds, np.int64))


@dataclass(frozen=True)
class RotationOnset:
    """When (and whether) the crank went from oscillating to rotating continuously."""

    reached: bool
    """True when the crank passed two dead centres in a row in one direction."""
    t_onset: float
    """Time of the first dead-centre passage of the first such run [s] (NaN: never)."""
    t_confirmed: float
    """Time of the second passage of that run, when rotation is certain [s] (NaN: never)."""
    direction: int
    """+1 counter-clockwise (θ rising), −1 clockwise, 0 never rotated."""
    rotating_at_end: bool
    """True when the run ends still rotating (the last run of passages reaches the end)."""
    revolutions: float
    """Net dead centres passed (forward minus back), / 2 [rev]."""
    t_controller: float = math.nan
    """First turning-point event with ``rotating`` true [s] (NaN: no events or never)."""


def rotation_onset(
    passages: Passages, t_end: float, timeout: float = 1.0, t_controller: float = math.nan
) -> RotationOnset:
    """Onset of continuous rotation from the dead-centre passages.

    A *run* is a sequence of passages of successive dead centres (m, m ± 1, m ± 2 ...) in one
    direction, each within ``timeout`` of the previous. The crank rotates from the first passage
    of the first run of at least two passages (half a revolution without turning back; an
    oscillating crank never passes both dead centres) — the definition of
    :class:`slidercrank_controller.turning_points.RotationDetector`, which confirms it at the
    second passage.

    :param passages: from :func:`dead_centre_passages`.
    :param t_end: time of the last sample [s].
    :param timeout: longest time between passages of one run [s].
    :param t_controller: the controller's own onset, carried into the result.
    """
    n = len(passages)
    runs: list[tuple[int, int]] = []  # [first, last] passage index of each run
    start = 0
    for i in range(1, n + 1):
        cont = (
            i < n
            and passages.direction[i] == passages.direction[i - 1]
            and passages.m[i] == passages.m[i - 1] + passages.direction[i]
            and passages.t[i] - passages.t[i - 1] <= timeout
        )
        if not cont:
            if n:
                runs.append((start, i - 1))
            start = i
    rotating_runs = [(a, b) for a, b in runs if b > a]
    if not rotating_runs:
        return RotationOnset(False, math.nan, math.nan, 0, False, 0.0, t_controller)
    a = rotating_runs[0][0]
    last_b = rotating_runs[-1][1]
    at_end = last_b == n - 1 and t_end - passages.t[last_b] <= timeout
    revs = abs(int(np.sum(passages.direction))) / 2.0  # net: noise passages cancel
    return RotationOnset(
        reached=True,
        t_onset=float(passages.t[a]),
        t_confirmed=float(passages.t[a + 1]),
        direction=int(passages.direction[a]),
        rotating_at_end=bool(at_end),
        revolutions=float(revs),
        t_controller=t_controller,
    )


# ---- turning points ------------------------------------------------------------------------


def find_turning_points(
    samples: SampleArrays, position_hysteresis: float = 0.0
) -> TurningPointArrays:
    """Turning points of the piston (velocity sign changes) found in the samples.

    Each candidate is where ``v_p`` changes sign (+ → −: TDC side, the piston's positive
    extreme; − → +: BDC side). The values (position, angle, rod load) are those of the sample
    with the extreme x_p, as the controller reports them; the time is the zero crossing of v_p
    interpolated linearly between the two samples around it, which makes per-cycle periods
    accurate to well below one sample. With ``position_hysteresis`` > 0, extremes that differ by
    less than that from the previous opposite extreme are dropped (noise wiggles), keeping the
    more extreme of two same-side candidates.

    :param samples: the run's samples.
    :param position_hysteresis: smallest swing of x_p between two turning points [m].
    """
    v = samples.v_p
    x = samples.x_p
    t = samples.t
    if v.size < 2:
        return _tp_arrays(samples, np.zeros(0, np.int64), np.zeros(0, np.int64), _EMPTY.copy())
    s = np.sign(v)
    # Zero velocity samples take the sign of the previous non-zero one (a piston at rest at the
    # start has no sign yet and produces no turning point).
    nz = s != 0
    idx_last = np.where(nz, np.arange(s.size), 0)
    np.maximum.accumulate(idx_last, out=idx_last)
    s = np.where(nz | (idx_last > 0), s[idx_last], 0)
    change = np.flatnonzero((s[:-1] != 0) & (s[1:] != 0) & (s[:-1] != s[1:]))
    sides = np.where(s[change] > 0, SIDE_TDC, SIDE_BDC).astype(np.int64)
    # Extreme sample of the two around the sign change.
    ext = np.where(
        sides == SIDE_TDC,
        np.where(x[change + 1] > x[change], change + 1, change),
        np.where(x[change + 1] < x[change], change + 1, change),
    )
    # Interpolated zero crossing of v_p (between the last sample with the old sign and the next).
    v0, v1 = v[change], v[change + 1]
    frac = np.where(v0 != v1, v0 / (v0 - v1), 0.0)
    tz = t[change] + np.clip(frac, 0.0, 1.0) * (t[change + 1] - t[change])
    if position_hysteresis > 0.0 and change.size:
        keep: list[int] = []
        for k in range(change.size):
            if not keep:
                keep.append(k)
                continue
            last = keep[-1]
            if sides[k] == sides[last]:
                more = (
                    x[ext[k]] > x[ext[last]] if sides[k] == SIDE_TDC else x[ext[k]] < x[ext[last]]
                )
                if more:
                    keep[-1] = k
            elif abs(x[ext[k]] - x[ext[last]]) >= position_hysteresis:
                keep.append(k)
        sel = np.asarray(keep, dtype=np.int64)
        ext, sides, tz = ext[sel], sides[sel], tz[sel]
    return _tp_arrays(samples, ext, sides, tz)


def _tp_arrays(
    samples: SampleArrays, ext: IntArray, sides: IntArray, tz: FloatArray
) -> TurningPointArrays:
    return TurningPointArrays(
        t=np.asarray(tz, dtype=float),
        side=np.asarray(sides, dtype=np.int64),
        x_p=samples.x_p[ext],
        theta=samples.theta[ext],
        rod_load=samples.rod_load[ext],
        rod_load_x=samples.rod_load_x[ext],
        frequency=same_side_frequency(tz, sides),
        source="samples",
    )


def same_side_frequency(t: FloatArray, side: IntArray) -> FloatArray:
    """1 / (time since the previous turning point of the same side) [Hz]; NaN for the first."""
    t = np.asarray(t, dtype=float)
    out = np.full(t.shape, np.nan)
    for s in (SIDE_BDC, SIDE_TDC):
        idx = np.flatnonzero(side == s)
        if idx.size > 1:
            dt = np.diff(t[idx])
            out[idx[1:]] = np.where(dt > 0.0, 1.0 / np.where(dt > 0.0, dt, 1.0), np.nan)
    return out


def refine_turning_times(tps: TurningPointArrays, samples: SampleArrays) -> TurningPointArrays:
    """Turning-point times moved from the extreme sample to the interpolated zero of v_p.

    The controller reports the time of the sample with the extreme x_p, so its periods are
    quantised to the sample period (0.5 % of a 5 Hz cycle at 1 kHz: visible steps in Fig. 10).
    Where v_p changes sign between the extreme sample and a neighbour, the crossing is
    interpolated linearly as in :func:`find_turning_points`; elsewhere (noise) the time stays.
    The frequencies are recomputed from the refined times.
    """
    if len(tps) == 0 or len(samples) < 2:
        return tps
    t, v = samples.t, samples.v_p
    i = np.clip(np.searchsorted(t, tps.t), 0, t.size - 1)
    out = tps.t.copy()
    for k, j in enumerate(i):
        if abs(t[j] - tps.t[k]) > 1e-9:
            continue  # not a sample time of this run: leave it
        for a in (j - 1, j):
            if 0 <= a < t.size - 1 and v[a] != v[a + 1] and (v[a] > 0.0) != (v[a + 1] > 0.0):
                out[k] = t[a] + (v[a] / (v[a] - v[a + 1])) * (t[a + 1] - t[a])
                break
    return dataclasses.replace(tps, t=out, frequency=same_side_frequency(out, tps.side))


def turning_points_of(run: RunData, position_hysteresis: float = 0.0) -> TurningPointArrays:
    """The run's turning points: the controller's events when recorded (their times refined by
    :func:`refine_turning_times`), else found in the samples."""
    if run.turning_points is not None and len(run.turning_points) > 0:
        return refine_turning_times(run.turning_points, run.samples)
    return find_turning_points(run.samples, position_hysteresis)


# ---- frequency, amplitude, rod load ---------------------------------------------------------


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
        return CyclePeaks(_EMPTY.copy(), _EMPTY.copy(), _EMPTY.copy())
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
        turning_points_mean=_mean(tp_last),
        turning_points_max=_max(tp_last),
        cycle_peak_mean=_mean(pk_last),
        cycle_peak_max=_max(pk_last),
        startup_peak=startup,
        startup_peak_t=startup_t,
        overall_peak=_max(load),
        nominal=params.k * params.r,
        cycles=min(n_c, n_tp // 2),
    )


def _mean(a: FloatArray) -> float:
    return float(np.mean(a)) if a.size else math.nan


def _max(a: FloatArray) -> float:
    return float(np.max(a)) if a.size else math.nan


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
        return PulseSeries(_EMPTY.copy(), _EMPTY.copy(), _EMPTY.copy())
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
        peak_force=_max(np.abs(samples.force)),
        peak_command=_max(np.abs(commands.force)) if commands is not None else math.nan,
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
        return EquivalentMassSeries(samples.t, m, _EMPTY.copy(), _EMPTY.copy())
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


# ---- topics and timing -----------------------------------------------------------------------


@dataclass(frozen=True)
class TopicCount:
    """Messages of one topic: what the bag holds against what its publisher says it sent."""

    recorded: int
    """Messages in the bag."""
    published: int | None
    """The publisher's own count at its last status message (None: no counter for the topic)."""
    counted_until_s: float
    """Stamp of the status message that gave ``published`` [s] (NaN: none)."""
    recorded_until: int | None
    """Messages in the bag stamped no later than that status (comparable with ``published``)."""
    lost: int | None
    """``published − recorded_until`` (None when unknown, or when the bag holds more than the
    publisher counted: then the counter does not describe the recorded stream)."""
    gaps: int | None
    """Messages missing inside the recorded sequence (stamps at the sample period, or sequence
    numbers); None when the topic has no regular sequence."""


def topic_counts(run: RunData) -> dict[str, TopicCount]:
    """Per-topic recorded counts against the publishers' counters.

    The plant counts every sample it published (``plant_status.samples_published``; its status
    is published right after the sample with the same stamp, so the samples stamped up to the
    status stamp are exactly those counted). The controller counts its commands
    (``controller_status.commands_sent``) and turning points. Topics without such a counter get
    ``published = None``.
    """
    ns = run.namespace.rstrip("/")
    js, rl = f"{ns}/{JOINT_STATES}", f"{ns}/{ROD_LOAD}"
    cmd, tp = f"{ns}/{ACTUATOR_COMMAND}", f"{ns}/{TURNING_POINT}"
    counters: dict[str, tuple[StatusArrays | None, str]] = {
        js: (run.plant_status, "samples_published"),
        rl: (run.plant_status, "samples_published"),
        cmd: (run.controller_status, "commands_sent"),
        tp: (run.controller_status, "turning_points"),
    }
    out: dict[str, TopicCount] = {}
    for topic, n in sorted(run.recorded.items()):
        status, key = counters.get(topic, (None, ""))
        stamps = run.topic_stamps.get(topic)
        published: int | None = None
        until = math.nan
        rec_until: int | None = None
        lost: int | None = None
        if status is not None and len(status) and key in status.fields:
            published = int(status.fields[key][-1])
            until = float(status.t[-1])
            if stamps is not None:
                limit = run.time_origin_ns + round(until * 1e9)
                rec_until = int(np.count_nonzero(stamps <= limit))
            else:
                rec_until = n
            # More recorded than counted cannot be a loss: a second publisher of the topic
            # (two plants) or a restarted one; the difference is no figure of anything.
            lost = published - rec_until if published >= rec_until else None
        gaps: int | None = None
        if topic == cmd and run.commands is not None and len(run.commands):
            seq = np.sort(run.commands.sequence)
            gaps = int(seq[-1] - seq[0] + 1 - np.unique(seq).size)
        elif topic in (js, rl) and stamps is not None and stamps.size > 1:
            gaps = _stamp_gaps(stamps)
        out[topic] = TopicCount(n, published, until, rec_until, lost, gaps)
    return out


def _stamp_gaps(stamps: IntArray) -> int:
    """Missing messages of a regularly stamped stream (stamps at a fixed period)."""
    s = np.unique(stamps)
    if s.size < 2:
        return 0
    step = int(np.median(np.diff(s)))
    if step <= 0:
        return 0
    return int(np.sum(np.maximum(np.rint(np.diff(s) / step).astype(np.int64) - 1, 0)))


@dataclass(frozen=True)
class TimingFigures:
    """The plant loop's timing over the run, from ``plant_status`` (all times in s)."""

    clock_mode: str
    """'realtime' or 'lockstep' ('' when unknown)."""
    windows: int
    """Status windows summarised."""
    nominal_rate: float
    """Nominal sample rate [Hz]."""
    achieved_rate_mean: float
    """Mean achieved sample rate over the windows [Hz] (wall clock; lockstep runs slower)."""
    achieved_rate_min: float
    """Slowest window [Hz]."""
    jitter_p50: float
    """Median of the windows' period-jitter medians [s]."""
    jitter_p99: float
    """Largest of the windows' 99th percentiles [s]."""
    jitter_max: float
    """Largest period jitter [s]."""
    deadline_misses: int
    """Deadlines missed in total (realtime)."""
    latency_p50: float
    """Median of the windows' sample-to-command latency medians [s]."""
    latency_p99: float
    """Largest of the windows' 99th percentiles [s]."""
    latency_max: float
    """Largest sample-to-command latency [s]."""
    commands_received: int
    commands_rejected: int
    commands_clamped: int
    command_timeouts: int
    faults: int
    """Status windows with a latched fault."""
    first_fault_s: float
    """Stamp of the first status with a latched fault [s] (NaN: none)."""
    first_fault: str
    """That fault's name ('' when none), as ``slidercrank_msgs/PlantStatus.FAULT_*``."""
    fault_at_end: str
    """The fault latched at the last status ('' when clear)."""
    samples_dropped_by_controller: int
    """Samples the controller dropped (NaN, duplicate, out of order, unpaired); -1 unknown."""
    samples_skipped_by_controller: int = -1
    """Realtime: paired samples the controller stepped through but answered a newer one of the
    same wake-up instead (``controller_status.samples_skipped``); -1 unknown (or an older bag)."""


def timing_figures(plant_status: StatusArrays | None, ctrl: StatusArrays | None) -> TimingFigures:
    """Summarise the plant's per-window timing statistics over the run.

    The first window is skipped when there are others: it spans start-up (discovery, the
    first command) and says nothing about the steady loop.
    """
    nan = math.nan
    dropped = int(ctrl.last("samples_dropped")) if ctrl is not None and len(ctrl) else -1
    skipped_last = ctrl.last("samples_skipped") if ctrl is not None and len(ctrl) else math.nan
    skipped = int(skipped_last) if math.isfinite(skipped_last) else -1
    if plant_status is None or len(plant_status) == 0:
        return TimingFigures("", 0, nan, nan, nan, nan, nan, nan, 0, nan, nan, nan, 0, 0, 0, 0, 0,
                             nan, "", "", dropped, skipped)  # fmt: skip
    f = plant_status.fields
    sl = slice(1, None) if len(plant_status) > 1 else slice(None)

    def col(name: str) -> FloatArray:
        c = f.get(name)
        return c[sl][np.isfinite(c[sl])] if c is not None else _EMPTY

    def med(name: str) -> float:
        c = col(name)
        return float(np.median(c)) if c.size else nan

    def last_int(name: str) -> int:
        v = plant_status.last(name)
        return int(v) if math.isfinite(v) else 0

    rate = col("achieved_rate")
    fault = f.get("fault")
    faulted = np.flatnonzero(fault > 0) if fault is not None else np.zeros(0, np.int64)
    return TimingFigures(
        clock_mode=plant_status.text.get("clock_mode", ""),
        windows=int(rate.size),
        nominal_rate=plant_status.last("nominal_rate"),
        achieved_rate_mean=_mean(rate),
        achieved_rate_min=float(rate.min()) if rate.size else nan,
        jitter_p50=med("period_jitter_p50"),
        jitter_p99=_max(col("period_jitter_p99")),
        jitter_max=_max(col("period_jitter_max")),
        deadline_misses=last_int("deadline_misses"),
        latency_p50=med("command_latency_p50"),
        latency_p99=_max(col("command_latency_p99")),
        latency_max=_max(col("command_latency_max")),
        commands_received=last_int("commands_received"),
        commands_rejected=last_int("commands_rejected"),
        commands_clamped=last_int("commands_clamped"),
        command_timeouts=last_int("command_timeouts"),
        faults=int(faulted.size),
        first_fault_s=float(plant_status.t[faulted[0]]) if faulted.size else nan,
        first_fault=(
            FAULT_NAMES.get(int(fault[faulted[0]]), "?")
            if fault is not None and faulted.size
            else ""
        ),
        fault_at_end=FAULT_NAMES.get(int(fault[-1]), "?")
        if fault is not None and fault[-1]
        else "",
        samples_dropped_by_controller=dropped,
        samples_skipped_by_controller=skipped,
    )


# ---- everything ------------------------------------------------------------------------------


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


def truncate(run: RunData, t_end: float) -> RunData:
    """The run up to ``t_end`` [s]: samples, turning points and commands (by the sample they
    answer) no later than that; status topics and counts are kept as they are."""
    tps = run.turning_points
    if tps is not None:
        m = tps.t <= t_end
        tps = dataclasses.replace(
            tps,
            **{
                f.name: getattr(tps, f.name)[m]
                for f in dataclasses.fields(tps)
                if isinstance(getattr(tps, f.name), np.ndarray)
            },
        )
    cmd = run.commands
    if cmd is not None:
        m = cmd.sample_t <= t_end
        cmd = CommandArrays(cmd.t[m], cmd.sample_t[m], cmd.sequence[m], cmd.force[m])
    return dataclasses.replace(
        run, samples=run.samples.between(-math.inf, t_end), turning_points=tps, commands=cmd
    )


# ---- building a RunData -----------------------------------------------------------------------


def run_data_from_samples(
    samples: Sequence[Any],
    commands: Sequence[float] | None,
    events: Sequence[Any] | None,
    params: PlantParams,
) -> RunData:
    """A :class:`RunData` from lists of samples, the answer to each and turning-point events.

    :param samples: :class:`slidercrank_interface.sample.Sample` objects, time ascending.
    :param commands: the force commanded in answer to each sample [N] (None: not known).
    :param events: the controller's turning-point events (None: not known).
    :param params: the mechanism parameters.
    """
    rows = np.array(
        [
            (s.t, s.theta, s.theta_dot, s.x_p, s.v_p, s.force, s.rod_load_x, s.rod_load_y)
            for s in samples
        ],
        dtype=float,
    ).reshape(-1, 8)
    arrays = SampleArrays(*(rows[:, i].copy() for i in range(8)))
    cmd = None
    if commands is not None:
        n = min(len(commands), len(arrays))
        cmd = CommandArrays(
            arrays.t[:n].copy(),
            arrays.t[:n].copy(),
            np.arange(n, dtype=np.int64),
            np.asarray(commands[:n], dtype=float),
        )
    tps = _tp_from_events(list(events)) if events is not None else None
    return RunData(samples=arrays, params=params, turning_points=tps, commands=cmd)


def _tp_from_events(events: list[Any]) -> TurningPointArrays:
    tp = [e.turning_point for e in events]

    def col(get: Callable[[Any], float], dtype: Any = float) -> npt.NDArray[Any]:
        return np.asarray([get(x) for x in tp], dtype=dtype)

    freq = col(lambda x: x.frequency)
    return TurningPointArrays(
        t=col(lambda x: x.t),
        side=col(lambda x: int(x.side), np.int64),
        x_p=col(lambda x: x.x_p),
        theta=col(lambda x: x.theta),
        rod_load=col(lambda x: x.rod_load),
        rod_load_x=col(lambda x: x.rod_load_x),
        frequency=np.where(freq > 0.0, freq, np.nan),
        rotating=np.asarray([e.rotating for e in events], dtype=bool),
        pulse_positive=np.asarray([e.pulse_height_positive for e in events], dtype=float),
        pulse_negative=np.asarray([e.pulse_height_negative for e in events], dtype=float),
        source="events",
    )


def _status(arrays: Any, t0_ns: int, text: Mapping[str, str] | None = None) -> StatusArrays:
    t = (arrays.stamp_ns - t0_ns) / 1e9
    return StatusArrays(t=t, fields=dict(arrays.fields), text=dict(text or {}))


def run_data_from_arrays(
    arrays: Mapping[str, Any],
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    custom_data: Mapping[str, str] | None = None,
    recorder_summary: dict[str, Any] | None = None,
    plant_text: Mapping[str, str] | None = None,
) -> RunData:
    """A :class:`RunData` from :func:`slidercrank_bag.reader.read_bag`'s topic arrays.

    JointState and WrenchStamped are paired by header stamp (a sample is one stamp on both); a
    stamp present on only one of them (a message the recorder missed) is left out of the samples
    and shows in the per-topic counts.

    :param arrays: ``{topic: TopicArrays}``; needs at least the joint-state and rod-load topics.
    :param params: mechanism parameters (Table 1 by default).
    :param namespace: namespace of the graph's topics.
    :param plant_text: text fields of the last plant status (``clock_mode``), which the reader's
        numeric columns leave out.
    """
    ns = namespace.rstrip("/")
    js, rl = arrays.get(f"{ns}/{JOINT_STATES}"), arrays.get(f"{ns}/{ROD_LOAD}")
    if js is None or rl is None:
        raise KeyError(
            f"the bag lacks {ns}/{JOINT_STATES} or {ns}/{ROD_LOAD}; it has {sorted(arrays)}"
        )
    common, i_js, i_rl = np.intersect1d(js.stamp_ns, rl.stamp_ns, return_indices=True)
    # Times count from the first sample (a realtime run is stamped with the wall clock; in
    # lockstep the first sample is stamped 0 and nothing changes). ns / 1e9 as the controller
    # rebuilds sample times, so a lockstep bag and the offline loop agree to the bit.
    t0_ns = int(common[0]) if common.size else 0
    t0 = t0_ns / 1e9

    def rel(stamp_ns: IntArray) -> FloatArray:
        return (stamp_ns - t0_ns) / 1e9

    samples = SampleArrays(
        t=rel(common),
        theta=js[f"position.{CRANK_JOINT}"][i_js],
        theta_dot=js[f"velocity.{CRANK_JOINT}"][i_js],
        x_p=js[f"position.{PISTON_JOINT}"][i_js],
        v_p=js[f"velocity.{PISTON_JOINT}"][i_js],
        force=js[f"effort.{PISTON_JOINT}"][i_js],
        rod_load_x=rl["force.x"][i_rl],
        rod_load_y=rl["force.y"][i_rl],
    )
    tps = None
    if (a := arrays.get(f"{ns}/{TURNING_POINT}")) is not None and len(a):
        order = np.argsort(a["time"], kind="stable")
        freq = a["frequency"][order]
        tps = TurningPointArrays(
            t=a["time"][order] - t0,
            side=a["side"][order].astype(np.int64),
            x_p=a["piston_position"][order],
            theta=a["crank_angle"][order],
            rod_load=a["rod_load"][order],
            rod_load_x=a["rod_load_x"][order],
            frequency=np.where(freq > 0.0, freq, np.nan),
            rotating=a["rotating"][order] > 0.5,
            pulse_positive=a["pulse_height_positive"][order],
            pulse_negative=a["pulse_height_negative"][order],
            source="events",
        )
    commands = None
    if (a := arrays.get(f"{ns}/{ACTUATOR_COMMAND}")) is not None and len(a):
        order = np.argsort(a["sample_stamp"], kind="stable")
        commands = CommandArrays(
            t=rel(a.stamp_ns[order]),
            sample_t=a["sample_stamp"][order] - t0,
            sequence=a["sequence"][order].astype(np.int64),
            force=a["force"][order],
        )
    ps = arrays.get(f"{ns}/{PLANT_STATUS}")
    cs = arrays.get(f"{ns}/{CONTROLLER_STATUS}")
    stamps = {
        t: arrays[t].stamp_ns
        for t in (f"{ns}/{JOINT_STATES}", f"{ns}/{ROD_LOAD}", f"{ns}/{ACTUATOR_COMMAND}")
        if t in arrays
    }
    return RunData(
        samples=samples,
        params=params if params is not None else PlantParams(),
        turning_points=tps,
        commands=commands,
        plant_status=_status(ps, t0_ns, plant_text) if ps is not None and len(ps) else None,
        controller_status=_status(cs, t0_ns) if cs is not None and len(cs) else None,
        recorded={t: len(a) for t, a in arrays.items()},
        topic_stamps=stamps,
        time_origin_ns=t0_ns,
        namespace=namespace,
        recorder_summary=recorder_summary,
        custom_data=dict(custom_data or {}),
    )


def run_data_from_bag(
    bag_dir: Path | str,
    params: PlantParams | None = None,
    namespace: str = DEFAULT_NAMESPACE,
    progress: Callable[[int, int], None] | None = None,
) -> RunData:
    """Read a bag of a run (see :func:`run_data_from_arrays`).

    Every topic is counted; only the graph's own topics are decoded (``/clock``,
    ``/diagnostics`` and ``/rosout`` are counted from the bag's summary, not read). The
    mechanism parameters are, in order: ``params``, the plant's parameter file attached to the
    bag by the runner (``--run-config``), Table 1.

    :param progress: ``progress(done, total)`` while reading (the reader's callback).
    """
    from slidercrank_bag.metadata import read_metadata_yaml
    from slidercrank_bag.reader import read_bag

    ns = namespace.rstrip("/")
    bag_dir = Path(bag_dir)
    # Without metadata.yaml (a recorder that was killed) the reader decides whether it is readable.
    has_meta = bag_dir.is_dir() and (bag_dir / "metadata.yaml").is_file()
    meta = read_metadata_yaml(bag_dir) if has_meta else {}
    info = meta.get("rosbag2_bagfile_information", meta)
    counts: dict[str, int] = {}
    for entry in info.get("topics_with_message_count", []) or []:
        counts[entry["topic_metadata"]["name"]] = int(entry["message_count"])
    custom = {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}
    wanted = [f"{ns}/{t}" for t in _RUN_TOPICS]
    present = set(counts) if counts else None
    topics = [t for t in wanted if present is None or t in present]
    arrays = read_bag(bag_dir, topics=topics, progress=progress)
    if params is None:
        params = params_from_custom_data(custom)
    summary = None
    if "slidercrank.recorder_summary" in custom:
        import json

        try:
            summary = json.loads(custom["slidercrank.recorder_summary"])
        except ValueError:
            summary = None
    run = run_data_from_arrays(
        arrays,
        params=params,
        namespace=namespace,
        custom_data=custom,
        recorder_summary=summary,
        # The plant publishes /clock only in lockstep; the runner also notes the mode.
        plant_text={
            "clock_mode": custom.get("clock_mode")
            or ("lockstep" if counts.get("/clock", 0) > 0 else "realtime" if counts else "")
        },
    )
    recorded = dict(counts)
    recorded.update(run.recorded)
    return dataclasses.replace(run, recorded=recorded)


def params_from_custom_data(custom: Mapping[str, str]) -> PlantParams:
    """The plant's physics from the parameter file the recorder copied into ``custom_data``.

    The runner hands the graph's parameter files to the recorder (``--run-config``), which
    stores each as ``slidercrank.config.<file name>``; the one with the plant's physics keys is
    read as the plant node reads it. Table 1 when there is none (``-p`` overrides on the
    plant's command line are not in the bag).
    """
    import tempfile

    for key, text in custom.items():
        if not key.startswith("slidercrank.config.") or "inertia_convention" not in text:
            continue
        with tempfile.NamedTemporaryFile("w", suffix=".yaml", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            try:
                return PlantParams.from_ros_yaml(f.name, node_name="plant")
            except ValueError:
                continue
    return PlantParams()
