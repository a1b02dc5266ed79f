"""Checks of the latched faults (contract §6) and clear_fault (§7): the fault CMD-WATCHDOG latched
is held against commands, cleared, and provoked once more by rejected commands alone."""

from __future__ import annotations

import math
import time

import numpy as np

from slidercrank_bringup.conformance.checks import NS, Verdict
from slidercrank_bringup.conformance.observations import Context, FaultHold
from slidercrank_bringup.conformance.probe import Policy
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_bringup.conformance.session import FAULT_COMMAND_TIMEOUT, Session
from slidercrank_msgs.msg import PlantStatus


@clause("FAULT-LATCHED")
def fault_latched(ctx: Context, o: FaultHold) -> Verdict:
    """Judged on the valid commands sent after CMD-WATCHDOG latched its fault: a fault that clears
    itself on them fails (only clear_fault may clear it); blocked only when none was latched."""
    if not o.latched:
        raise BlockedError("no COMMAND_TIMEOUT fault latched (CMD-WATCHDOG)")
    tol = ctx.tol("CMD-RESPONSE", "force_abs_n")
    efforts = np.asarray(o.efforts, dtype=float)
    wrong = int(np.count_nonzero(np.abs(efforts) > tol))
    problems = []
    cleared = [st for st in o.statuses if st.fault != FAULT_COMMAND_TIMEOUT]
    if wrong:
        problems.append(
            f"{wrong} of {len(efforts)} samples applied a force while the COMMAND_TIMEOUT fault "
            f"should be latched ({o.force:g} N commanded, 0 N required until clear_fault)"
        )
    if cleared:
        problems.append(
            f"the COMMAND_TIMEOUT fault cleared itself on valid commands alone (plant_status "
            f"fault {cleared[0].fault} in {len(cleared)} of {len(o.statuses)} statuses after "
            "them): only clear_fault may clear a latched fault"
        )
    elif not o.statuses or any(not st.fault_message for st in o.statuses):
        problems.append("plant_status did not keep reporting the fault with a message")
    if not o.diags or any(d.level != 2 for d in o.diags):
        levels = sorted({d.level for d in o.diags})
        problems.append(f"/diagnostics levels {levels} with a fault (want ERROR = 2)")
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"{len(efforts)} samples at 0 N despite {o.force:g} N commands; "
        f"plant_status and /diagnostics (ERROR) report it",
        {"samples": len(efforts), "applied": wrong},
    )


@clause("SRV-CLEAR-FAULT")
def srv_clear_fault(ctx: Context, s: Session) -> Verdict:
    s.require_timeout_latched()
    res, _ = s.clear_fault()
    t_resp = time.time_ns()
    if res is None:
        return Verdict(False, "clear_fault not answered")
    # Judged from the first sample the driver sent after it answered: a faulted driver does not
    # wait for answers (lockstep runs on at the nominal rate), so the samples still queued at
    # the suite when the answer came are samples of the fault, and their answers answer samples
    # the driver has left. (Two samples after the answer were once not enough: a suite some
    # 30 ms behind judged only queued samples, "2 N never appeared".)
    m = s.mark_after(t_resp)
    problems = []
    if not res.success or res.cleared_fault != FAULT_COMMAND_TIMEOUT:
        problems.append(f"response success={res.success} cleared_fault={res.cleared_fault}")
    v = s.applied_since(m, "after clearing, the force")
    if not v.ok:
        problems.append(v.detail)
    again, _ = s.clear_fault()
    if again is None or not again.success or again.cleared_fault != PlantStatus.FAULT_NONE:
        problems.append("a second clear_fault did not report FAULT_NONE")
    st = s.fresh_status(s.latest_stamp(), timeout=3.0)
    if st is not None and st.fault != PlantStatus.FAULT_NONE:
        problems.append(f"plant_status still reports fault {st.fault}")
    second = again.message if again is not None else ""
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"cleared COMMAND_TIMEOUT ({res.message!r}); {v.detail}; a second call: {second!r}",
    )


@clause("CMD-WATCHDOG-FRESH")
def cmd_watchdog_fresh(ctx: Context, s: Session) -> Verdict:
    timeout = float(s.param("command_timeout"))
    if s.mode == "lockstep":
        margin = s.tol("CMD-WATCHDOG-FRESH", "lockstep_margin_samples") * s.period_ns / NS
        # plant time: as many samples as the timeout spans
        wait_s = s.sample_timeout(round(timeout * float(s.param("rate_hz"))))
    else:
        margin = s.tol("CMD-WATCHDOG-FRESH", "realtime_margin_s")
        wait_s = timeout + margin + 1.0
    v, zero = s.watchdog_trip(
        Policy(answer=True, force=math.nan),
        timeout,
        5e-4,
        margin,
        wait_s,
        "answered only with NaN (command_timeout)",
        wall_clock=False,
    )
    problems = [] if v.ok else [v.detail]
    if zero is not None:
        st = s.fresh_status(zero.stamp_ns, timeout=3.0)
        if st is None or st.fault != FAULT_COMMAND_TIMEOUT:
            problems.append("plant_status does not report COMMAND_TIMEOUT")
    # Back to actuation for the lifecycle phases.
    s.switch(Policy(answer=True, force=s.force))
    if zero is not None:
        res, m2 = s.clear_fault()
        s.wait_samples(m2, 20)
        if res is None or not res.success:
            problems.append("could not clear the fault afterwards")
    return Verdict(not problems, "; ".join(problems) or v.detail, v.values)
