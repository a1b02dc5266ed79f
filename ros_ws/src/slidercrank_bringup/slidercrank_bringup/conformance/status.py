"""Checks of plant_status and /diagnostics over the observation window (contract §10)."""

from __future__ import annotations

from lifecycle_msgs.msg import State as LcState

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import Verdict
from slidercrank_bringup.conformance.observations import Context, Window
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_msgs.msg import PlantStatus


def _unless_the_suite_stalled(
    ctx: Context, w: Window, v: Verdict, stall_problems: int, problems: int
) -> Verdict:
    """A status clause failed only on what a stall of the suite causes (a watchdog fault, an
    ERROR level, messages missing or late: ``stall_problems`` of its ``problems``) in a window in
    which the suite itself was not running for half the driver's timeout or more is not judged:
    the suite's silence latches the driver's watchdog, and its missed messages are its own.

    :raises BlockedError: that is the case (with the failure it would have been).
    """
    key = "command_timeout" if ctx.mode == "realtime" else "lockstep_wait_timeout"
    timeout = float(ctx.param(key))
    only_stall = problems > 0 and stall_problems == problems
    if not v.ok and only_stall and w.max_stall_s >= 0.5 * timeout:
        raise BlockedError(
            f"the suite itself was not running for up to {w.max_stall_s:.2f} s in the window "
            f"({key} {timeout:g} s): not judged (it saw: {v.detail})"
        )
    return v


@clause("STATUS-PLANT")
def status_plant(ctx: Context, w: Window) -> Verdict:
    statuses = w.statuses
    v = chk.status_period(
        [st.stamp_ns for st in statuses],
        float(ctx.param("status_rate_hz")),
        ctx.tol("STATUS-PLANT", "period_rel"),
    )
    problems = [] if v.ok else [v.detail]
    stall = len(problems)
    p = ctx.params
    for st in statuses:
        if st.lifecycle_state != LcState.PRIMARY_STATE_ACTIVE:
            problems.append(f"lifecycle_state {st.lifecycle_state} while active")
        if st.fault != PlantStatus.FAULT_NONE:
            problems.append(f"fault {st.fault} ({st.fault_message!r}) without cause")
            stall += st.fault == PlantStatus.FAULT_COMMAND_TIMEOUT
        if "clock_mode" in p and st.clock_mode != p["clock_mode"]:
            problems.append(f"clock_mode {st.clock_mode!r} != parameter")
        if "force_limit" in p and st.force_limit != p["force_limit"]:
            problems.append(f"force_limit {st.force_limit} != parameter")
        if "rate_hz" in p and st.nominal_rate != p["rate_hz"]:
            problems.append(f"nominal_rate {st.nominal_rate} != parameter rate_hz")
        if problems:
            break
    dec = chk.monotonic_counters([dict(st.counters) for st in statuses])
    if dec:
        problems.append(f"counters decreased: {dec}")
    verdict = Verdict(not problems, "; ".join(problems) or f"{v.detail}, consistent", v.values)
    return _unless_the_suite_stalled(ctx, w, verdict, stall, len(problems))


@clause("STATUS-DIAGNOSTICS")
def status_diagnostics(ctx: Context, w: Window) -> Verdict:
    diags = w.diags
    problems = []
    stall = 0
    if not diags:
        problems.append(
            f"no DiagnosticStatus named '{ctx.fqn}: ...' on /diagnostics in the window "
            f"({w.other_diag} other statuses seen)"
        )
        stall += 1
    else:
        missing = [k for k in ctx.contract.diagnostics_keys if k not in diags[-1].values]
        if missing:
            problems.append(f"keys missing: {missing}")
        levels = sorted({d.level for d in diags})
        if levels != [0]:
            problems.append(f"levels {levels} while active without fault (want OK = 0)")
            stall += set(levels) <= {0, 2}
        if not diags[-1].hardware_id:
            problems.append("hardware_id empty")
    detail = (
        f"{len(diags)} statuses '{diags[-1].name}', level OK, {len(diags[-1].values)} keys"
        if diags
        else ""
    )
    verdict = Verdict(not problems, "; ".join(problems) or detail)
    return _unless_the_suite_stalled(ctx, w, verdict, stall, len(problems))
