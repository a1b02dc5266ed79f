"""Checks of the command semantics (contract §6) and the reset service (§7), judged on what the
command phases (:mod:`.command_phases`) observed: a force, one command per 10 samples, beyond the
limit, non-finite, stale, none at all; the piston effort and the counters."""

from __future__ import annotations

from slidercrank_bringup.conformance.checks import (
    NS,
    Verdict,
    judge_applied,
    judge_count,
    watchdog_delay,
)
from slidercrank_bringup.conformance.observations import (
    Applied,
    Clamp,
    Context,
    Rejecting,
    Reset,
    Trip,
)
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_msgs.msg import PlantStatus

FAULT_COMMAND_TIMEOUT = PlantStatus.FAULT_COMMAND_TIMEOUT


@clause("CMD-RESPONSE")
def cmd_response(ctx: Context, o: Applied) -> Verdict:
    return judge_applied(o)


@clause("CMD-HOLD", not_applicable_why="lockstep: every sample is answered before the next step")
def cmd_hold(ctx: Context, o: Applied) -> Verdict:
    every = int(ctx.tol("CMD-HOLD", "every"))
    v = judge_applied(o)
    return Verdict(v.ok, f"one command per {every} samples: {v.detail}", v.values)


@clause("CMD-CLAMP")
def cmd_clamp(ctx: Context, o: Clamp) -> Verdict:
    limit = o.limit
    problems = [v.detail for v in (judge_applied(o.high), judge_applied(o.low)) if not v.ok]
    note, counted = judge_count(o.counted)
    c = o.counted
    # The late ones are rejected before they are clamped: allow for them downwards.
    if c.increment is not None and c.late:
        counted = c.sent - c.late <= c.increment <= c.sent
    if not counted:
        problems.append(note)
    return Verdict(
        not problems,
        "; ".join(problems) or f"+-{2 * limit:g} N applied as +-{limit:g} N; {note}",
    )


def _rejecting(o: Rejecting, problems: list[str]) -> tuple[list[str], str]:
    note, counted = judge_count(o.counted)
    if not counted:
        problems.append(note)
    return problems, note


@clause("CMD-NONFINITE")
def cmd_nonfinite(ctx: Context, o: Rejecting) -> Verdict:
    v = judge_applied(o.hold)
    problems = [] if v.ok else [v.detail]
    # NaN is not the held force either.
    held = [e for e in o.held_after_first if not abs(e - o.hold.expected) <= o.hold.tol]
    if held:
        seen = sorted(set(o.held_after_first))
        problems.append(f"the held force did not stay through them (efforts seen {seen})")
    problems, note = _rejecting(o, problems)
    if o.fault != PlantStatus.FAULT_NONE:
        problems.append(f"a fault was latched: {o.fault_message!r}")
    return Verdict(
        not problems,
        "; ".join(problems) or f"NaN, +inf, -inf rejected, {o.hold.expected:g} N held; {note}",
    )


@clause("CMD-STALE")
def cmd_stale(ctx: Context, o: Rejecting) -> Verdict:
    k = int(ctx.tol("CMD-STALE", "commands"))
    old = round(2 * float(ctx.param("command_timeout")) * NS)
    v = judge_applied(o.hold)
    problems = [] if v.ok else [v.detail.replace("not held", "changed by a stale command")]
    problems, note = _rejecting(o, problems)
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"{k} answering a future sample and {k} one {old / NS:g} s old ignored; {note}",
    )


@clause("SRV-RESET")
def srv_reset(ctx: Context, o: Reset) -> Verdict:
    problems = []
    n = int(ctx.tol("SRV-RESET", "samples"))
    if not o.call.answered or not o.call.success:
        shown = o.call.message if o.call.answered else None
        problems.append(f"reset refused or unanswered: {shown!r}")
    elif not o.after_theta:
        raise BlockedError(
            f"no sample sent between the reset call and {n} samples after its answer came: "
            "nothing to judge it by"
        )
    else:
        tol = ctx.tol("SRV-RESET", "theta_abs_rad")
        dist = [abs(th - o.target) for th in o.after_theta]
        near = [k for k, d in enumerate(dist) if d <= tol]
        if not near:
            problems.append(
                f"no sample within {tol} rad of theta0 = {o.target:.4f} rad after the reset "
                f"(closest {min(dist):.4g} rad, {len(dist)} samples)"
            )
        else:
            # The first sample after the jump is one step after the reset.
            w = o.after_theta_dot[near[0]]
            if abs(w) > ctx.tol("SRV-RESET", "theta_dot_abs_rad_s"):
                problems.append(f"theta_dot = {w:.3g} rad/s right after a reset to 0 rad/s")
    if not o.nan.answered:
        problems.append("a reset to theta0 = NaN was not answered")
    elif o.nan.success:
        problems.append("a reset to theta0 = NaN was accepted")
    if not o.back.success:
        problems.append("the reset back to the start angle failed")
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"jumped to theta0 = {o.target:.4f} rad at rest; NaN refused: {o.nan.message!r}",
    )


def judge_trip(o: Trip) -> Verdict:
    """The drop to 0 N after the timeout (:func:`.checks.watchdog_delay`) and the fault
    plant_status reports after it."""
    v = watchdog_delay(o.delay_s, o.timeout_s, o.early_s, o.margin_s, o.what, o.tail)
    problems = [] if v.ok else [v.detail]
    if o.fault is None:
        problems.append("no plant_status reports the fault")
    elif o.fault != FAULT_COMMAND_TIMEOUT:
        problems.append(f"plant_status fault = {o.fault}, not COMMAND_TIMEOUT")
    if o.cleared_after is False:
        problems.append("could not clear the fault afterwards")
    return Verdict(not problems, "; ".join(problems) or v.detail, v.values)


@clause("CMD-WATCHDOG")
def cmd_watchdog(ctx: Context, o: Trip) -> Verdict:
    v = judge_trip(o)
    return Verdict(v.ok, v.detail + ("; fault COMMAND_TIMEOUT latched" if v.ok else ""), v.values)
