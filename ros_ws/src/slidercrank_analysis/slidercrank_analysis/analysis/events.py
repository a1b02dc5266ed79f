"""Events of a run: dead-centre passages, the onset of rotation and the piston's turning points.

The same definitions as the controller's online detectors
(:mod:`slidercrank_controller.turning_points`: a turning point is a sign change of v_p, a
dead-centre passage a crossing of θ = mπ with the same hysteresis band, rotation two passages in
a row), applied to a whole run at once and with the crossing times interpolated between samples;
tests/core/test_analysis.py checks that both find the same events in the same samples.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from slidercrank_analysis.analysis.data import (
    EMPTY,
    SIDE_BDC,
    SIDE_TDC,
    FloatArray,
    IntArray,
    RunData,
    SampleArrays,
    TurningPointArrays,
)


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
        return Passages(EMPTY.copy(), np.zeros(0, np.int64), np.zeros(0, np.int64))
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
    outside = np.abs(theta / math.pi - np.rint(theta / math.pi)) * math.pi >= h
    # The band's state changes only where θ crosses some mπ ± h: visit those samples (and the
    # next one, against a rounding difference at an edge), a few per half turn instead of all.
    lo, hi = np.floor((theta - h) / math.pi), np.floor((theta + h) / math.pi)
    edge = np.zeros(theta.size, dtype=bool)
    edge[1:] = (lo[1:] != lo[:-1]) | (hi[1:] != hi[:-1])
    edge[1:] |= edge[:-1].copy()
    cand = np.flatnonzero(outside & edge)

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
        return _tp_arrays(samples, np.zeros(0, np.int64), np.zeros(0, np.int64), EMPTY.copy())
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
