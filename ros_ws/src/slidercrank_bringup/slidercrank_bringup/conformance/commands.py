"""Checks of the command semantics (contract §6) and the reset service (§7): the suite scripts
its answers phase by phase (a force, one command per 10 samples, beyond the limit, non-finite,
stale, none at all) and judges the piston effort and the counters."""

from __future__ import annotations

import math
import time

import numpy as np

from slidercrank_bringup.conformance.checks import NS, Verdict
from slidercrank_bringup.conformance.observations import Context
from slidercrank_bringup.conformance.probe import Mark, Policy
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_bringup.conformance.session import FAULT_COMMAND_TIMEOUT, Session, join
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.msg import PlantStatus
from slidercrank_msgs.srv import ResetPlant


@clause("CMD-RESPONSE")
def cmd_response(ctx: Context, s: Session) -> Verdict:
    v, _ = s.hold(s.force, int(s.tol("CMD-RESPONSE", "hold_samples")))
    return v


@clause("CMD-HOLD", not_applicable_why="lockstep: every sample is answered before the next step")
def cmd_hold(ctx: Context, s: Session) -> Verdict:
    every = int(s.tol("CMD-HOLD", "every"))
    v, _ = s.hold(-s.force, int(s.tol("CMD-HOLD", "samples")), every=every)
    return Verdict(v.ok, f"one command per {every} samples: {v.detail}", v.values)


@clause("CMD-CLAMP")
def cmd_clamp(ctx: Context, s: Session) -> Verdict:
    limit = float(s.param("force_limit"))
    n = int(s.tol("CMD-CLAMP", "samples"))
    before = s.last_status()
    v_hi, m_hi = s.hold(2.0 * limit, n, expected=limit)
    v_lo, _ = s.hold(-2.0 * limit, n, expected=-limit)
    back = s.switch(Policy(answer=True, force=s.force))
    sent = s.answers(m_hi, back)
    problems = [v.detail for v in (v_hi, v_lo) if not v.ok]
    inc = s.counters_between(before, sent[-1] if sent else None)
    note = s.count_check(problems, inc, "commands_clamped", len(sent), s.late(sent))
    # The late ones are rejected before they are clamped: allow for them downwards.
    if inc is not None and s.late(sent):
        problems = [p for p in problems if not p.startswith("commands_clamped")]
        if not len(sent) - s.late(sent) <= inc["commands_clamped"] <= len(sent):
            problems.append(note)
    return Verdict(
        not problems,
        "; ".join(problems) or f"+-{2 * limit:g} N applied as +-{limit:g} N; {note}",
    )


@clause("CMD-NONFINITE")
def cmd_nonfinite(ctx: Context, s: Session) -> Verdict:
    bad = [math.nan, math.inf, -math.inf]

    def held_through(v: Verdict, m: Mark) -> list[str]:
        times, efforts = s.arrays(m)
        ans = s.answers(m)
        problems = [] if v.ok else [v.detail]
        held = efforts[times > s.answer_time(ans[0])] if ans else efforts[:0]
        if np.any(np.abs(held - s.force) > s.force_tol):
            seen = sorted({float(e) for e in held})
            problems.append(f"the held force did not stay through them (efforts seen {seen})")
        return problems

    problems, note = s.hold_rejecting("CMD-NONFINITE", len(bad), held_through, queue=list(bad))
    st = s.last_status()
    if st is not None and st.fault != PlantStatus.FAULT_NONE:
        problems.append(f"a fault was latched: {st.fault_message!r}")
    return Verdict(
        not problems,
        "; ".join(problems) or f"NaN, +inf, -inf rejected, {s.force:g} N held; {note}",
    )


@clause("CMD-STALE")
def cmd_stale(ctx: Context, s: Session) -> Verdict:
    k = int(s.tol("CMD-STALE", "commands"))
    old = round(2 * float(s.param("command_timeout")) * NS)

    def unchanged(v: Verdict, m: Mark) -> list[str]:
        return [] if v.ok else [v.detail.replace("not held", "changed by a stale command")]

    problems, note = s.hold_rejecting(
        "CMD-STALE", 2 * k, unchanged, stale_left=k, stale_force=-s.force, stale_old_ns=old
    )
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"{k} answering a future sample and {k} one {old / NS:g} s old ignored; {note}",
    )


@clause("SRV-RESET")
def srv_reset(ctx: Context, s: Session) -> Verdict:
    name = join(s.ns, itf.SERVICE_RESET)
    # The start angle (near rest: small accelerations, so the first sample after the reset
    # shows theta_dot0) one or more turns away from where the crank is now (unwrapped
    # angles), so that the jump is unmistakable.
    turns = round((s.theta_now() - s.theta_start) / math.tau) + 1
    target = s.theta_start + turns * math.tau
    m = s.mark()
    t_call = time.time_ns()
    res = s.call(ResetPlant, name, ResetPlant.Request(theta0=target, theta_dot0=0.0))
    t_resp = time.time_ns()
    problems = []
    if res is None or not res.success:
        problems.append(f"reset refused or unanswered: {getattr(res, 'message', None)!r}")
    else:
        # The samples sent between the call and shortly after the answer (DDS send instants,
        # so samples still queued at the suite do not count as "after the reset").
        horizon = t_resp + int(s.tol("SRV-RESET", "samples")) * s.period_ns
        s.wait(lambda: s.probe.js[-1].source_ns > horizon, s.sample_timeout(100))
        ic = s.probe.js[-1].names.index(itf.CRANK_JOINT)
        recs = [r for r in s.probe.js[m.js :] if t_call < r.source_ns <= horizon]
        if not recs:
            raise BlockedError(
                f"no sample sent between the reset call and {int(s.tol('SRV-RESET', 'samples'))} "
                "samples after its answer came: nothing to judge it by"
            )
        dist = [abs(r.position[ic] - target) for r in recs]
        tol = s.tol("SRV-RESET", "theta_abs_rad")
        near = [r for r, d in zip(recs, dist, strict=True) if d <= tol]
        if not near:
            closest = f"{min(dist):.4g}" if dist else "none"
            problems.append(
                f"no sample within {tol} rad of theta0 = {target:.4f} rad after the reset "
                f"(closest {closest} rad, {len(recs)} samples)"
            )
        else:
            # The first sample after the jump is one step after the reset.
            w = near[0].velocity[ic]
            if abs(w) > s.tol("SRV-RESET", "theta_dot_abs_rad_s"):
                problems.append(f"theta_dot = {w:.3g} rad/s right after a reset to 0 rad/s")
    bad = s.call(ResetPlant, name, ResetPlant.Request(theta0=math.nan, theta_dot0=0.0))
    if bad is None:
        problems.append("a reset to theta0 = NaN was not answered")
    elif bad.success:
        problems.append("a reset to theta0 = NaN was accepted")
    back = s.call(ResetPlant, name, ResetPlant.Request(theta0=s.theta_start, theta_dot0=0.0))
    if back is None or not back.success:
        problems.append("the reset back to the start angle failed")
    refused = bad.message if bad is not None else ""
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"jumped to theta0 = {target:.4f} rad at rest; NaN refused: {refused!r}",
    )


@clause("CMD-WATCHDOG")
def cmd_watchdog(ctx: Context, s: Session) -> Verdict:
    lockstep = s.mode == "lockstep"
    timeout = float(s.param("lockstep_wait_timeout" if lockstep else "command_timeout"))
    if lockstep:
        early = s.tol("CMD-WATCHDOG", "lockstep_early_s")
        margin = s.tol("CMD-WATCHDOG", "lockstep_margin_s")
        what = "lockstep, no answer (lockstep_wait_timeout)"
    else:
        early, margin = 5e-4, s.tol("CMD-WATCHDOG", "realtime_margin_s")
        what = "commands stopped (command_timeout)"
    # Wall clock on both sides: the command's send instant, the zero-force sample's.
    v, zero = s.watchdog_trip(
        Policy(answer=False), timeout, early, margin, timeout + margin + 1.0, what, wall_clock=True
    )
    problems = [] if v.ok else [v.detail]
    st = s.fresh_status(zero.stamp_ns, timeout=3.0) if zero else s.last_status()
    if st is None:
        problems.append("no plant_status reports the fault")
    elif st.fault != FAULT_COMMAND_TIMEOUT:
        problems.append(f"plant_status fault = {st.fault}, not COMMAND_TIMEOUT")
    return Verdict(
        not problems,
        "; ".join(problems) or f"{v.detail}; fault COMMAND_TIMEOUT latched",
        v.values,
    )
