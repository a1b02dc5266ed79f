"""Checks of the lifecycle (contract §8): the state while commands are applied, and a deactivate /
activate round trip judged on the piston effort (what :mod:`.command_phases` observed)."""

from __future__ import annotations

from lifecycle_msgs.msg import State as LcState

from slidercrank_bringup.conformance.checks import Verdict, judge_applied
from slidercrank_bringup.conformance.observations import (
    Activated,
    Context,
    Deactivated,
    LifecycleState,
)
from slidercrank_bringup.conformance.registry import BlockedError, clause


def _state_text(st: LifecycleState) -> str:
    return f"state {st.id} {st.label!r}" if st.answered else "get_state not answered"


@clause("LC-STATE")
def lc_state(ctx: Context, o: LifecycleState) -> Verdict:
    if not o.answered:
        return Verdict(False, "get_state not answered")
    ok = o.id == LcState.PRIMARY_STATE_ACTIVE and o.label == "active"
    return Verdict(ok, f"{_state_text(o)} while commands are applied")


@clause("LC-INACTIVE")
def lc_inactive(ctx: Context, o: Deactivated) -> Verdict:
    """Judged on the samples the driver sent after it answered the deactivate; none of them
    when samples did come is the suite behind the driver (blocked), no sample at all a driver
    that stopped publishing (fail)."""
    problems = []
    if not o.transition_ok:
        problems.append("deactivate refused or unanswered")
    if not o.state.answered or o.state.id != LcState.PRIMARY_STATE_INACTIVE:
        problems.append(f"get_state: {_state_text(o.state)}")
    if not o.efforts_after and o.came == 0:
        problems.append("samples stopped while inactive")
    elif not o.efforts_after:
        raise BlockedError(
            f"{o.came} samples received after the deactivate answer, none sent after it within "
            f"{o.waited_s:.0f} s: the suite is behind the driver, nothing to judge"
        )
    wrong = sum(1 for e in o.efforts_after if abs(e) > o.tol)
    if wrong:
        problems.append(f"{wrong} of {len(o.efforts_after)} samples applied a force while inactive")
    if o.status_lifecycle is not None and o.status_lifecycle != LcState.PRIMARY_STATE_INACTIVE:
        problems.append(f"plant_status lifecycle_state {o.status_lifecycle}")
    if o.diag_level is not None and o.diag_level != 1:
        problems.append(f"/diagnostics level {o.diag_level} while inactive (want WARN)")
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"inactive: {len(o.efforts_after)} samples published, all 0 N despite {o.force:g} N "
        "commands",
    )


@clause("LC-ACTIVE")
def lc_active(ctx: Context, o: Activated) -> Verdict:
    problems = []
    if not o.transition_ok:
        problems.append("activate refused or unanswered")
    if not o.state.answered or o.state.id != LcState.PRIMARY_STATE_ACTIVE:
        problems.append(f"get_state: {_state_text(o.state)}")
    v = judge_applied(o.applied, "once active, the force")
    if not v.ok:
        problems.append(v.detail)
    return Verdict(not problems, "; ".join(problems) or v.detail)
