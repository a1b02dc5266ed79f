"""Checks of the latched faults (contract §6) and clear_fault (§7): the fault CMD-WATCHDOG latched
is held against commands, cleared, and provoked once more by rejected commands alone (judged on
what :mod:`.command_phases` observed)."""

from __future__ import annotations

import numpy as np

from slidercrank_bringup.conformance.checks import Verdict, judge_applied
from slidercrank_bringup.conformance.commands import FAULT_COMMAND_TIMEOUT, judge_trip
from slidercrank_bringup.conformance.observations import Context, FaultCleared, FaultHold, Trip
from slidercrank_bringup.conformance.registry import BlockedError, clause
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
def srv_clear_fault(ctx: Context, o: FaultCleared) -> Verdict:
    """Judged from the first sample the driver sent after it answered (the phase's
    :attr:`~.observations.FaultCleared.applied`)."""
    if not o.latched:
        raise BlockedError("no COMMAND_TIMEOUT fault latched (CMD-WATCHDOG)")
    first, again = o.first, o.second
    if not first.answered:
        return Verdict(False, "clear_fault not answered")
    problems = []
    if not first.success or first.cleared_fault != FAULT_COMMAND_TIMEOUT:
        problems.append(f"response success={first.success} cleared_fault={first.cleared_fault}")
    v = judge_applied(o.applied, "after clearing, the force")
    if not v.ok:
        problems.append(v.detail)
    if not again.answered or not again.success or again.cleared_fault != PlantStatus.FAULT_NONE:
        problems.append("a second clear_fault did not report FAULT_NONE")
    if o.fault_after is not None and o.fault_after != PlantStatus.FAULT_NONE:
        problems.append(f"plant_status still reports fault {o.fault_after}")
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"cleared COMMAND_TIMEOUT ({first.message!r}); {v.detail}; a second call: "
        f"{again.message!r}",
    )


@clause("CMD-WATCHDOG-FRESH")
def cmd_watchdog_fresh(ctx: Context, o: Trip) -> Verdict:
    return judge_trip(o)
