"""The check of the closed-loop phase (contract §12): the project's controller and recorder ran
against the driver as in the main job (:mod:`.closed_loop`)."""

from __future__ import annotations

import numpy as np

from slidercrank_bringup.conformance.observations import ClosedLoop, Context
from slidercrank_bringup.conformance.records import Verdict
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_msgs.msg import PlantStatus


@clause("LOOP-CLOSED")
def loop_closed(ctx: Context, c: ClosedLoop) -> Verdict:
    """Rotation reached, or (a rig that may not rotate under test) the controller's commands
    answered without a fault; no watchdog trip; nothing lost in the recording; the driver's rate
    and deadline misses within the contract's bounds.

    Blocked, not failed, when every problem is the machine's by the run's own evidence
    (:func:`machine_excuses`): deadline misses while the suite's own answers were late, a
    watchdog trip after the controller itself left the driver without a fresh command."""
    if c.failure:
        return Verdict(False, f"the closed loop did not run: {c.failure}")
    sts = c.statuses
    if len(sts) < 2:
        raise BlockedError(f"only {len(sts)} plant_status messages over the closed loop")
    problems = []
    excused = machine_excuses(ctx, c)
    faults = sorted(
        {(st.fault, st.fault_message) for st in sts if st.fault != PlantStatus.FAULT_NONE}
    )
    timeout_only = all(f == PlantStatus.FAULT_COMMAND_TIMEOUT for f, _ in faults)
    if faults and not (timeout_only and "trip" in excused):
        problems.append(f"fault(s) latched under the controller: {faults}")
    a, b = sts[0].counters, sts[-1].counters
    inc = {k: b[k] - a[k] for k in a}
    trips = inc["command_timeouts"]
    if trips and "trip" not in excused:
        problems.append(f"the watchdog tripped {trips} time(s)")
    samples = inc["samples_published"]
    span = (sts[-1].stamp_ns - sts[0].stamp_ns) * 1e-9
    rate = samples / span if span > 0 else 0.0
    nominal = float(ctx.param("rate_hz"))
    rel = ctx.tol("LOOP-CLOSED", "rate_rel")
    if ctx.mode == "realtime" and abs(rate - nominal) > rel * nominal:
        problems.append(f"{rate:.1f} Hz under the controller, not {nominal:g} Hz +- {rel:.0%}")
    misses = inc["deadline_misses"]
    allowed = ctx.tol("LOOP-CLOSED", "deadline_miss_fraction") * max(samples, 1)
    too_many = misses > allowed
    if too_many and "misses" not in excused:
        problems.append(f"{misses} deadline misses in {samples} samples (allowed {allowed:.0f})")
    lost = {t: n for t, n in c.lost.items() if n}
    unknown = [t for t, n in c.lost.items() if n is None]
    if lost:
        problems.append(f"lost in the recording: {lost}")
    turned = rotated(c)
    answered = inc["commands_received"]
    if not turned and answered < samples - 1 - inc["commands_rejected"]:
        problems.append(
            f"no rotation, and only {answered} of {samples} samples answered by the controller"
        )
    values = {
        "seconds": c.seconds,
        "rotated": turned,
        "samples": samples,
        "rate_hz": rate,
        "increments": inc,
        "lost": c.lost,
        "recorded": c.recorded,
        "bag": c.bag,
        "suite_lag_p99_s": c.suite_lag_p99_s,
        "command_gap_max_s": c.command_gap_max_s,
        "command_age_max_s": c.command_age_max_s,
    }
    machine = [
        why
        for key, why in excused.items()
        if (key == "trip" and bool(trips or faults)) or (key == "misses" and too_many)
    ]
    if problems:
        also = f"; also, the machine's: {'; '.join(machine)}" if machine else ""
        return Verdict(False, "; ".join(problems) + also, values)
    if machine:
        raise BlockedError(
            f"blocked by the machine: {'; '.join(machine)} (nothing else wrong: "
            f"{'rotation reached' if turned else 'no rotation'}, 0 lost in the recording)"
        )
    what = "rotation reached" if turned else f"no rotation, {answered} samples answered"
    note = f" (not countable: {unknown})" if unknown else ""
    return Verdict(
        True,
        f"{c.seconds:g} s under the controller: {what}, no fault, {rate:.0f} Hz, {misses} "
        f"deadline misses, 0 lost in the recording{note}",
        values,
    )


def machine_excuses(ctx: Context, c: ClosedLoop) -> dict[str, str]:
    """What the run's own evidence puts on the machine (realtime), by problem: ``"misses"``
    when the suite's own answers were later than ``machine_lag_p99_s`` at p99 (no 1 kHz
    Python process kept time here, the controller is one); ``"trip"`` when the controller
    itself left a gap of ``command_timeout`` - CMD-WATCHDOG's ``realtime_margin_s`` between two
    commands, or answered a sample that old (a correct watchdog then trips)."""
    if ctx.mode != "realtime":
        return {}
    out = {}
    p99, limit = c.suite_lag_p99_s, ctx.tol("LOOP-CLOSED", "machine_lag_p99_s")
    if p99 is not None and p99 > limit:
        out["misses"] = (
            f"deadline misses while the suite's own answers were {p99 * 1e3:.1f} ms late at p99 "
            f"(> {limit * 1e3:g} ms: this machine held 1 kHz for no Python process)"
        )
    timeout = float(ctx.param("command_timeout"))
    silent = timeout - ctx.tol("CMD-WATCHDOG", "realtime_margin_s")
    gap, age = c.command_gap_max_s, c.command_age_max_s
    if (gap is not None and gap >= silent) or (age is not None and age >= silent):
        out["trip"] = (
            f"a watchdog trip after the controller itself sent no command for "
            f"{gap or 0:.3f} s / answered a sample {age or 0:.3f} s old (command_timeout "
            f"{timeout:g} s: the controller starved, the trip right)"
        )
    return out


def rotated(c: ClosedLoop) -> bool:
    """The crank rotated continuously at some point of the loop (two dead centres in a row)."""
    from slidercrank_analysis.analysis import dead_centre_passages, rotation_onset

    if len(c.t_s) < 2:
        return False
    t = np.asarray(c.t_s) - c.t_s[0]
    onset = rotation_onset(dead_centre_passages(t, np.asarray(c.theta)), float(t[-1]))
    return bool(onset.reached)
