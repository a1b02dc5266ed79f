"""The conformance suite's checks as plain functions over recorded observations (no rclpy).

:mod:`slidercrank_bringup.conformance` (the rclpy shell) records what a running node publishes
and how it answers the suite's commands; each function here judges one clause of the contract
(``config/contract.yaml``) from those records and returns a :class:`Verdict`. Times are integer
nanoseconds: sample stamps (``header.stamp``), DDS source timestamps (the publisher's send
instant, wall clock) and the suite's own receive instants.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from slidercrank_bringup.conformance.observations import Applied, Counted
from slidercrank_bringup.conformance.records import (
    AWAKE_GAP_S,
    NS,
    Answer,
    Geometry,
    JointArrays,
    JointRecord,
    RodRecord,
    Verdict,
    WindowWatch,
    joint_arrays,
)
from slidercrank_bringup.conformance.registry import BlockedError
from slidercrank_model import kinematics

__all__ = [
    "AWAKE_GAP_S",
    "NS",
    "Answer",
    "Geometry",
    "JointArrays",
    "JointRecord",
    "RodRecord",
    "Verdict",
    "WindowWatch",
    "joint_arrays",
]


def _fmt(x: float) -> str:
    return f"{x:.4g}"


def published_during(counters: Sequence[tuple[int, int]], lo_ns: int, hi_ns: int) -> int | None:
    """Samples the driver says it published between stamps ``lo_ns`` and ``hi_ns``: the rise of
    its ``samples_published`` over the statuses stamped in that span (stamp, counter), or
    ``None`` when fewer than two statuses lie in it."""
    inside = sorted((t, n) for t, n in counters if lo_ns <= t <= hi_ns)
    if len(inside) < 2:
        return None
    return inside[-1][1] - inside[0][1]


def shortfall_is_the_suites(
    n_js: int,
    n_rods: int,
    min_samples: int,
    driver_silent: bool,
    published: int | None,
    max_stall_s: float,
) -> str | None:
    """Why too few samples in the window are the suite's own doing (then the clause is not
    judged), or ``None`` when they are the driver's (it fails).

    The driver's: it fell silent while the suite was awake to receive (``driver_silent``), or its
    own ``samples_published`` counter does not show ``min_samples`` either, or it gave none while
    the suite was running throughout. The suite's: the driver's counter rose by at least
    ``min_samples`` while the suite, stalled by the machine, took fewer; or the suite stalled
    (longer than :data:`AWAKE_GAP_S`) so that it saw no counter of the window either.
    """
    if driver_silent or (published is not None and published < min_samples):
        return None
    if published is None:
        if max_stall_s <= AWAKE_GAP_S:
            return None
        return (
            f"the suite took only {n_js} JointState / {n_rods} WrenchStamped (need "
            f"{min_samples}) and no two plant_status of the window: the suite itself was not "
            f"running for up to {max_stall_s:.1f} s (machine load), nothing to judge the driver by"
        )
    return (
        f"the suite took only {n_js} JointState / {n_rods} WrenchStamped (need {min_samples}) "
        f"while the driver's samples_published rose by {published} in the window: the suite "
        f"itself was not running for up to {max_stall_s:.1f} s (machine load), not the driver"
    )


# --- layout ---------------------------------------------------------------------------------------
def layout(
    js: Sequence[JointRecord],
    rods: Sequence[RodRecord],
    joints: tuple[str, str],
    frame: str,
    min_samples: int,
) -> Verdict:
    """Joint names, array lengths and the rod-load frame (DATA-LAYOUT)."""
    problems: list[str] = []
    if len(js) < min_samples or len(rods) < min_samples:
        return Verdict(
            False,
            f"only {len(js)} JointState / {len(rods)} WrenchStamped received (need {min_samples})",
            {"joint_states": len(js), "rod_load": len(rods)},
        )
    bad_names = sum(1 for m in js if not set(joints) <= set(m.names))
    bad_len = sum(
        1 for m in js if not (len(m.position) == len(m.velocity) == len(m.effort) == len(m.names))
    )
    bad_frame = sum(1 for w in rods if w.frame_id != frame)
    unused = sum(1 for w in rods if w.force[2] != 0.0 or any(t != 0.0 for t in w.torque))
    if bad_names:
        problems.append(f"{bad_names} JointState lack {joints[0]!r} or {joints[1]!r}")
    if bad_len:
        problems.append(f"{bad_len} JointState with position/velocity/effort not one per name")
    if bad_frame:
        seen = sorted({w.frame_id for w in rods if w.frame_id != frame})[:3]
        problems.append(f"{bad_frame} WrenchStamped not in frame {frame!r} (seen {seen})")
    if unused:
        problems.append(f"{unused} WrenchStamped with force.z or torque not 0")
    values = {"joint_states": len(js), "rod_load": len(rods), "names": list(js[0].names)}
    if problems:
        return Verdict(False, "; ".join(problems), values)
    return Verdict(True, f"{len(js)} samples, joints {list(js[0].names)}, frame {frame!r}", values)


# --- values -------------------------------------------------------------------------------------
def value_ranges(
    a: JointArrays,
    rods: Sequence[RodRecord],
    geometry: Geometry,
    max_speed: float,
    force_limit: float | None,
    x_p_margin: float,
    rod_load_max: float,
) -> Verdict:
    """Finite values within the mechanism's physical range (DATA-RANGE)."""
    problems: list[str] = []
    arrays = {
        "theta": a.theta,
        "theta_dot": a.theta_dot,
        "x_p": a.x_p,
        "v_p": a.v_p,
        "effort": np.concatenate([a.crank_effort, a.piston_effort]),
    }
    for name, arr in arrays.items():
        n = int(np.count_nonzero(~np.isfinite(arr)))
        if n:
            problems.append(f"{n} non-finite {name}")
    rod = np.array([w.force[:2] for w in rods], dtype=float).reshape(-1, 2)
    if np.count_nonzero(~np.isfinite(rod)):
        problems.append(f"{int(np.count_nonzero(~np.isfinite(rod)))} non-finite rod load values")
    with np.errstate(invalid="ignore"):
        x_max = float(np.nanmax(np.abs(a.x_p)))
        w_max = float(np.nanmax(np.abs(a.theta_dot)))
        f_max = float(np.nanmax(np.abs(a.piston_effort)))
        c_max = float(np.nanmax(np.abs(a.crank_effort)))
        r_max = float(np.nanmax(np.hypot(rod[:, 0], rod[:, 1]))) if len(rod) else 0.0
    bound = geometry.r + x_p_margin
    if x_max > bound:
        problems.append(
            f"|x_p| up to {_fmt(x_max)} > r + margin = {_fmt(bound)} m "
            "(piston position in metres, 0 at half stroke?)"
        )
    if w_max > max_speed:
        problems.append(f"|theta_dot| up to {_fmt(w_max)} > max_speed {_fmt(max_speed)} rad/s")
    if force_limit is not None and f_max > force_limit * (1 + 1e-9) + 1e-12:
        problems.append(f"|piston effort| up to {_fmt(f_max)} > force_limit {_fmt(force_limit)} N")
    if c_max != 0.0:
        problems.append(f"crank effort up to {_fmt(c_max)}, must be 0 (passive joint)")
    if r_max > rod_load_max:
        problems.append(f"|rod load| up to {_fmt(r_max)} > {_fmt(rod_load_max)} N")
    values = {
        "x_p_abs_max_m": x_max,
        "theta_dot_abs_max_rad_s": w_max,
        "piston_effort_abs_max_n": f_max,
        "rod_load_max_n": r_max,
        "theta_range_rad": [float(np.nanmin(a.theta)), float(np.nanmax(a.theta))],
    }
    if problems:
        return Verdict(False, "; ".join(problems), values)
    return Verdict(
        True,
        f"|x_p| <= {_fmt(x_max)} m, |theta_dot| <= {_fmt(w_max)} rad/s, "
        f"|effort| <= {_fmt(f_max)} N, |rod load| <= {_fmt(r_max)} N",
        values,
    )


def kinematics_position(a: JointArrays, geometry: Geometry, abs_tol: float) -> Verdict:
    """x_p against the crank geometry x_p(θ) (DATA-KINEMATICS-POSITION)."""
    err = np.abs(a.x_p - kinematics.x_p(a.theta, geometry))
    worst = float(np.nanmax(err)) if len(err) else math.nan
    values = {
        "max_error_m": worst,
        "tolerance_m": abs_tol,
        "samples": len(err),
        "theta_span_rad": float(np.ptp(a.theta)) if len(err) else 0.0,
    }
    if not worst <= abs_tol:
        i = int(np.nanargmax(err))
        return Verdict(
            False,
            f"|x_p - x_p(theta)| up to {_fmt(worst)} m > {_fmt(abs_tol)} m "
            f"(theta = {_fmt(a.theta[i])} rad: x_p = {_fmt(a.x_p[i])}, geometry gives "
            f"{_fmt(float(kinematics.x_p(a.theta[i], geometry)))} m)",
            values,
        )
    return Verdict(
        True, f"max |x_p - x_p(theta)| = {_fmt(worst)} m over {len(err)} samples", values
    )


def kinematics_velocity(
    a: JointArrays, geometry: Geometry, abs_tol: float, rel_tol: float
) -> Verdict:
    """v_p against (dx_p/dθ) θ̇ (DATA-KINEMATICS-VELOCITY)."""
    expected = kinematics.dx_p_dtheta(a.theta, geometry) * a.theta_dot
    err = np.abs(a.v_p - expected)
    allowed = abs_tol + rel_tol * np.abs(expected)
    excess = err - allowed
    worst = float(np.nanmax(err)) if len(err) else math.nan
    values = {"max_error_m_s": worst, "abs_tol_m_s": abs_tol, "rel_tol": rel_tol}
    if len(err) == 0 or not np.all(excess <= 0):
        i = int(np.nanargmax(excess)) if len(err) else 0
        return Verdict(
            False,
            f"|v_p - (dx_p/dtheta) theta_dot| up to {_fmt(worst)} m/s beyond "
            f"{_fmt(abs_tol)} m/s + {_fmt(rel_tol)} |v| (v_p = {_fmt(a.v_p[i])}, "
            f"geometry gives {_fmt(expected[i])} m/s)",
            values,
        )
    return Verdict(True, f"max |v_p - (dx_p/dtheta) theta_dot| = {_fmt(worst)} m/s", values)


# --- stamps -------------------------------------------------------------------------------------
def stamps_paired(js_stamps: Sequence[int], rod_stamps: Sequence[int]) -> Verdict:
    """Each stamp on both sensor topics, over the span both topics cover (STAMP-PAIRED)."""
    if not js_stamps or not rod_stamps:
        return Verdict(False, "no samples on one of the sensor topics")
    lo = max(min(js_stamps), min(rod_stamps))
    hi = min(max(js_stamps), max(rod_stamps))
    a = {s for s in js_stamps if lo <= s <= hi}
    b = {s for s in rod_stamps if lo <= s <= hi}
    only_js, only_rod = len(a - b), len(b - a)
    values = {"paired": len(a & b), "joint_states_only": only_js, "rod_load_only": only_rod}
    if only_js or only_rod or not (a & b):
        return Verdict(
            False,
            f"{only_js} JointState stamps without a WrenchStamped, {only_rod} the other way "
            f"({len(a & b)} paired)",
            values,
        )
    return Verdict(True, f"{len(a & b)} samples, every stamp on both topics", values)


def stamps_monotonic(named: dict[str, Sequence[int]]) -> Verdict:
    """Strictly increasing stamps, per topic in arrival order (STAMP-MONOTONIC)."""
    problems = []
    values: dict[str, Any] = {}
    for topic, stamps in named.items():
        d = np.diff(np.asarray(stamps, dtype=np.int64))
        bad = int(np.count_nonzero(d <= 0))
        values[f"{topic}_not_increasing"] = bad
        if bad:
            problems.append(f"{topic}: {bad} stamps not after their predecessor")
    if problems:
        return Verdict(False, "; ".join(problems), values)
    return Verdict(True, "strictly increasing on " + ", ".join(named), values)


def stamp_period(stamps: Sequence[int], period_ns: int, tol_ns: int) -> Verdict:
    """Consecutive stamps one period apart, nothing missing (STAMP-PERIOD)."""
    d = np.diff(np.asarray(stamps, dtype=np.int64))
    if len(d) == 0:
        return Verdict(False, "fewer than two samples")
    dev = np.abs(d - period_ns)
    gaps = int(np.count_nonzero(d >= 2 * period_ns - tol_ns))
    off = int(np.count_nonzero(dev > tol_ns))
    values = {
        "period_ns": period_ns,
        "intervals": len(d),
        "max_deviation_ns": int(dev.max()),
        "off_period": off,
        "gaps": gaps,
    }
    if off:
        return Verdict(
            False,
            f"{off} of {len(d)} stamp intervals off {period_ns} ns by more than {tol_ns} ns "
            f"(max {int(dev.max())} ns, {gaps} gaps of a sample or more)",
            values,
        )
    return Verdict(
        True, f"{len(d)} intervals of {period_ns} ns (max deviation {int(dev.max())} ns)", values
    )


def stamp_clock_realtime(
    stamps: Sequence[int],
    source_ns: Sequence[int],
    latency_max_s: float,
    spread_max_s: float,
    live: bool,
) -> Verdict:
    """Realtime stamps are wall-clock sample instants (STAMP-CLOCK).

    The offset send instant − stamp must be steady (spread ≤ ``spread_max_s``: the stamps advance
    with the wall clock) and, for a live driver, small and not negative (≤ ``latency_max_s``: the
    stamp is the instant of this sample, taken just before it was sent). A replay shifts every
    stamp by one constant, so only the spread is asked of it.
    """
    off = (np.asarray(source_ns, dtype=np.int64) - np.asarray(stamps, dtype=np.int64)) / NS
    if len(off) == 0:
        return Verdict(False, "no samples")
    med = float(np.median(off))
    spread = float(np.percentile(off, 99) - np.min(off))
    values = {
        "send_minus_stamp_median_s": med,
        "send_minus_stamp_min_s": float(off.min()),
        "spread_p99_minus_min_s": spread,
    }
    problems = []
    if spread > spread_max_s:
        problems.append(
            f"send instant - stamp varies by {_fmt(spread)} s > {_fmt(spread_max_s)} s "
            "(stamps do not advance with the wall clock)"
        )
    if live and not (float(off.min()) >= -1e-3 and med <= latency_max_s):
        problems.append(
            f"send instant - stamp: median {_fmt(med)} s, min {_fmt(float(off.min()))} s, not in "
            f"[0, {_fmt(latency_max_s)}] s (stamps are not this host's wall clock at the sample)"
        )
    if problems:
        return Verdict(False, "; ".join(problems), values)
    what = f"median {_fmt(med * 1e3)} ms after the stamp" if live else "constant offset"
    return Verdict(True, f"wall-clock stamps, sent {what} (spread {_fmt(spread * 1e3)} ms)", values)


def stamp_clock_lockstep(
    stamps: Sequence[int], clock_ns: Sequence[int] | None, period_ns: int
) -> Verdict:
    """Lockstep stamps are simulated time k·dt from 0, each announced on /clock (STAMP-CLOCK).

    ``clock_ns``: the /clock values received (None for a read-only source, whose /clock is
    not the contract's).
    """
    s = np.asarray(stamps, dtype=np.int64)
    if len(s) == 0:
        return Verdict(False, "no samples")
    off_grid = int(np.count_nonzero(s % period_ns))
    values: dict[str, Any] = {"first_stamp_ns": int(s[0]), "off_grid": off_grid}
    problems = []
    if off_grid:
        problems.append(f"{off_grid} stamps not a multiple of the period {period_ns} ns")
    if clock_ns is not None:
        clocks = np.asarray(clock_ns, dtype=np.int64)
        if len(clocks) == 0:
            problems.append("no /clock message received")
        else:
            covered = s[(s >= clocks.min()) & (s <= clocks.max())]
            missing = int(np.count_nonzero(~np.isin(covered, clocks)))
            values.update(clock_messages=len(clocks), stamps_not_on_clock=missing)
            if missing or len(covered) == 0:
                problems.append(f"{missing} of {len(covered)} sample stamps never sent on /clock")
    if problems:
        return Verdict(False, "; ".join(problems), values)
    on_clock = ", each also on /clock" if clock_ns is not None else " (simulated time from 0)"
    return Verdict(True, f"stamps k * {period_ns} ns{on_clock}", values)


# --- timing -------------------------------------------------------------------------------------
def publication_rate(source_ns: Sequence[int], rate_hz: float, rel_tol: float) -> Verdict:
    """Samples per second of sending time against ``rate_hz`` (TIME-RATE)."""
    s = np.asarray(source_ns, dtype=np.int64)
    if len(s) < 2:
        return Verdict(False, "fewer than two samples")
    span = (s[-1] - s[0]) / NS
    rate = (len(s) - 1) / span if span > 0 else math.inf
    values = {"rate_hz": rate, "nominal_hz": rate_hz, "span_s": span, "samples": len(s)}
    if abs(rate - rate_hz) > rel_tol * rate_hz:
        return Verdict(
            False,
            f"{_fmt(rate)} Hz over {_fmt(span)} s, not within {rel_tol:.0%} of {rate_hz:g}",
            values,
        )
    return Verdict(True, f"{rate:.1f} Hz over {span:.2f} s ({len(s)} samples)", values)


def publication_jitter(
    source_ns: Sequence[int], rate_hz: float, p99_max_s: float, max_s: float
) -> Verdict:
    """|send interval − period| p50/p99/max (TIME-JITTER)."""
    d = np.diff(np.asarray(source_ns, dtype=np.int64)).astype(np.float64) / NS
    if len(d) == 0:
        return Verdict(False, "fewer than two samples")
    j = np.abs(d - 1.0 / rate_hz)
    p50, p99, jmax = (float(np.percentile(j, 50)), float(np.percentile(j, 99)), float(j.max()))
    values = {"p50_s": p50, "p99_s": p99, "max_s": jmax, "intervals": len(d)}
    text = f"p50 {p50 * 1e3:.3f} ms, p99 {p99 * 1e3:.3f} ms, max {jmax * 1e3:.2f} ms"
    if p99 > p99_max_s or jmax > max_s:
        return Verdict(
            False, f"{text}; allowed p99 {p99_max_s * 1e3:g} ms, max {max_s * 1e3:g} ms", values
        )
    return Verdict(True, text, values)


# --- commands -----------------------------------------------------------------------------------
def applied_within(
    sample_t: np.ndarray,
    efforts: np.ndarray,
    answer_t: Sequence[int],
    expected: float,
    latency_ns: int,
    tol: float,
    *,
    what: str = "the force",
) -> Verdict:
    """Commands sent at ``answer_t`` (all asking ``expected`` once applied) show on the effort.

    ``sample_t`` and ``answer_t`` share one time base: sample stamps and answered stamps
    (lockstep: the answer to sample k must show on sample k+1), or the samples' DDS send instants
    and the commands' send instants (realtime: wall clock, so the suite's own lag in answering
    is not counted against the driver). The first sample after the first command must carry
    ``expected`` within ``latency_ns``, and every later sample up to the last command must keep it
    (the zero-order hold).
    """
    if len(answer_t) == 0:
        return Verdict(False, "no command was sent in this phase")
    a, b = int(answer_t[0]), int(answer_t[-1])
    sel = (sample_t > a) & (sample_t <= b)
    st, ef = sample_t[sel], efforts[sel]
    if len(st) == 0:
        # Nothing to judge: no sample came between the first and the last command (a suite so
        # far behind that it answered only samples it had already left).
        raise BlockedError(
            f"no sample came between the first and the last of {len(answer_t)} commands: "
            f"{what} could not be observed"
        )
    hit = np.nonzero(np.abs(ef - expected) <= tol)[0]
    if len(hit) == 0:
        seen = sorted({round(float(v), 6) for v in ef})[:5]
        return Verdict(
            False, f"{what} {expected:g} N never appeared on the piston effort (seen {seen})"
        )
    delay = int(st[hit[0]] - a)
    after = st > a + latency_ns
    wrong = int(np.count_nonzero(np.abs(ef[after] - expected) > tol))
    values = {"delay_s": delay / NS, "samples": int(np.count_nonzero(after)), "wrong": wrong}
    if delay > latency_ns:
        return Verdict(
            False,
            f"{what} {expected:g} N applied {delay / NS * 1e3:.1f} ms after the command "
            f"(allowed {latency_ns / NS * 1e3:.1f} ms)",
            values,
        )
    if wrong:
        bad = ef[after][np.abs(ef[after] - expected) > tol]
        return Verdict(
            False,
            f"{what} {expected:g} N not held: {wrong} later samples differ (e.g. {bad[0]:g} N)",
            values,
        )
    return Verdict(
        True,
        f"{what} {expected:g} N applied {delay / NS * 1e3:.1f} ms after the command, "
        f"held over {values['samples']} samples",
        values,
    )


def judge_applied(a: Applied, what: str = "the force") -> Verdict:
    """:func:`applied_within` on an :class:`~.observations.Applied` (failed when fewer samples
    came than the phase waited for)."""
    if a.came < a.wanted:
        return Verdict(False, f"only {a.came} of {a.wanted} samples came")
    return applied_within(
        np.asarray(a.sample_t, dtype=np.int64),
        np.asarray(a.efforts, dtype=float),
        a.answer_t,
        a.expected,
        a.latency_ns,
        a.tol,
        what=what,
    )


def judge_count(c: Counted) -> tuple[str, bool]:
    """One counter increment of a :class:`~.observations.Counted`: its note, and whether it is
    within [sent, sent + late] (True when there was no plant_status to check it by)."""
    if c.increment is None:
        return f"{c.key} not checked (no plant_status)", True
    note = f"{c.key} +{c.increment} for {c.sent} sent"
    if c.late:
        note += f" (+ up to {c.late} of the suite's own late answers)"
    return note, c.sent <= c.increment <= c.sent + c.late


def stays(
    stamps: np.ndarray, efforts: np.ndarray, lo_ns: int, hi_ns: int, expected: float, tol: float
) -> tuple[int, int]:
    """(samples in (lo, hi], of which differ from ``expected``)."""
    sel = (stamps > lo_ns) & (stamps <= hi_ns)
    return int(np.count_nonzero(sel)), int(np.count_nonzero(np.abs(efforts[sel] - expected) > tol))


#: A command the suite sent within this fraction of ``command_timeout`` after the sample it
#: answers is fresh at the driver unless its delivery took longer than the rest of the timeout:
#: the early bound of a watchdog trip is measured from the last such command.
FRESH_LAG_FRACTION = 0.5


def early_reference(tail: Sequence[tuple[float, float]], timeout_s: float) -> float | None:
    """How long before the last valid command the last surely fresh one was sent [s] (0: the
    last one is; None: none of ``tail`` is).

    A driver takes a command no earlier than the suite sent it, and rejects one whose sample is
    older than ``timeout_s`` when it arrives (contract §6, stale): so a correct watchdog trips
    no earlier than ``timeout_s`` after the last command that surely reached it fresh. An
    answer the suite itself sent late (its lag beyond ``FRESH_LAG_FRACTION`` × ``timeout_s``)
    may rightly have been rejected, and is no reference for the early bound.

    :param tail: (sent how long before the last valid command [s], the suite's lag sending it
        [s]) per command, oldest first (:class:`~.observations.Trip`).
    """
    if not tail:
        return 0.0
    for before_s, lag_s in reversed(tail):
        if lag_s <= FRESH_LAG_FRACTION * timeout_s:
            return before_s
    return None


def watchdog_delay(
    delay_s: float | None,
    timeout_s: float,
    early_s: float,
    margin_s: float,
    what: str,
    tail: Sequence[tuple[float, float]] = (),
) -> Verdict:
    """A watchdog trip ``delay_s`` after the last valid command sent, expected ≈ ``timeout_s``:
    no later than ``timeout_s`` + ``margin_s`` after the last one, no earlier than ``timeout_s``
    - ``early_s`` after the last one that surely reached the driver fresh
    (:func:`early_reference` of ``tail``; the last one when ``tail`` is empty)."""
    values = {"delay_s": delay_s, "timeout_s": timeout_s}
    if delay_s is None:
        return Verdict(False, f"{what}: the force never dropped to 0 N", values)
    # The late bound from the last command sent: a driver that rejected some of the last
    # ones as stale trips earlier, never later.
    if delay_s > timeout_s + margin_s:
        return Verdict(
            False,
            f"{what}: 0 N only after {_fmt(delay_s)} s > timeout {_fmt(timeout_s)} s + "
            f"{_fmt(margin_s)} s",
            values,
        )
    before = early_reference(tail, timeout_s)
    if before is None:
        raise BlockedError(
            f"{what}: 0 N after {_fmt(delay_s)} s, but every command of the last "
            f"{_fmt(timeout_s)} s was sent more than {FRESH_LAG_FRACTION:g} x the timeout "
            "after its sample (the suite behind: the driver may rightly have rejected them as "
            "stale), so an early trip cannot be told from a correct one"
        )
    values["early_reference_before_last_s"] = before
    if delay_s + before < timeout_s - early_s:
        since = "" if before == 0 else f" ({_fmt(delay_s + before)} s after the last fresh one)"
        return Verdict(
            False,
            f"{what}: 0 N after {_fmt(delay_s)} s{since}, earlier than the timeout "
            f"{_fmt(timeout_s)} s",
            values,
        )
    return Verdict(
        True, f"{what}: 0 N after {_fmt(delay_s)} s (timeout {_fmt(timeout_s)} s)", values
    )


# --- status -------------------------------------------------------------------------------------
def status_period(stamps_ns: Sequence[int], status_rate_hz: float, rel_tol: float) -> Verdict:
    """plant_status stamps ≈ 1/status_rate_hz apart (median)."""
    d = np.diff(np.asarray(stamps_ns, dtype=np.int64)) / NS
    if len(d) < 2:
        return Verdict(False, f"only {len(d) + 1} plant_status messages in the window")
    med = float(np.median(d))
    period = 1.0 / status_rate_hz
    values = {"median_period_s": med, "nominal_period_s": period, "messages": len(d) + 1}
    if abs(med - period) > rel_tol * period:
        return Verdict(
            False,
            f"plant_status every {_fmt(med)} s, not {_fmt(period)} s +- {rel_tol:.0%}",
            values,
        )
    return Verdict(True, f"every {_fmt(med)} s", values)


def monotonic_counters(rows: Sequence[dict[str, int]]) -> list[str]:
    """Names of counters that decreased between consecutive status messages."""
    bad = []
    for key in rows[0] if rows else ():
        seq = [r[key] for r in rows]
        if any(b < a for a, b in itertools.pairwise(seq)):
            bad.append(key)
    return bad
