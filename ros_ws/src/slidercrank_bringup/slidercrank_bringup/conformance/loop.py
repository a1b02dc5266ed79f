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
    and deadline misses within the contract's bounds."""
    if c.failure:
        return Verdict(False, f"the closed loop did not run: {c.failure}")
    sts = c.statuses
    if len(sts) < 2:
        raise BlockedError(f"only {len(sts)} plant_status messages over the closed loop")
    problems = []
    faults = sorted(
        {(st.fault, st.fault_message) for st in sts if st.fault != PlantStatus.FAULT_NONE}
    )
    if faults:
        problems.append(f"fault(s) latched under the controller: {faults}")
    a, b = sts[0].counters, sts[-1].counters
    inc = {k: b[k] - a[k] for k in a}
    if inc["command_timeouts"]:
        problems.append(f"the watchdog tripped {inc['command_timeouts']} time(s)")
    samples = inc["samples_published"]
    span = (sts[-1].stamp_ns - sts[0].stamp_ns) * 1e-9
    rate = samples / span if span > 0 else 0.0
    nominal = float(ctx.param("rate_hz"))
    rel = ctx.tol("LOOP-CLOSED", "rate_rel")
    if ctx.mode == "realtime" and abs(rate - nominal) > rel * nominal:
        problems.append(f"{rate:.1f} Hz under the controller, not {nominal:g} Hz +- {rel:.0%}")
    misses = inc["deadline_misses"]
    allowed = ctx.tol("LOOP-CLOSED", "deadline_miss_fraction") * max(samples, 1)
    if misses > allowed:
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
    }
    if problems:
        return Verdict(False, "; ".join(problems), values)
    what = "rotation reached" if turned else f"no rotation, {answered} samples answered"
    note = f" (not countable: {unknown})" if unknown else ""
    return Verdict(
        True,
        f"{c.seconds:g} s under the controller: {what}, no fault, {rate:.0f} Hz, {misses} "
        f"deadline misses, 0 lost in the recording{note}",
        values,
    )


def rotated(c: ClosedLoop) -> bool:
    """The crank rotated continuously at some point of the loop (two dead centres in a row)."""
    from slidercrank_analysis.analysis import dead_centre_passages, rotation_onset

    if len(c.t_s) < 2:
        return False
    t = np.asarray(c.t_s) - c.t_s[0]
    onset = rotation_onset(dead_centre_passages(t, np.asarray(c.theta)), float(t[-1]))
    return bool(onset.reached)
