"""Checks of the lifecycle (contract §8): the state while commands are applied, and a deactivate /
activate round trip judged on the piston effort."""

from __future__ import annotations

import time

from lifecycle_msgs.msg import State as LcState
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import GetState

from slidercrank_bringup.conformance.checks import JointRecord, Verdict
from slidercrank_bringup.conformance.observations import Context, DiagRecord
from slidercrank_bringup.conformance.probe import Policy
from slidercrank_bringup.conformance.registry import BlockedError, clause
from slidercrank_bringup.conformance.session import Session


@clause("LC-STATE")
def lc_state(ctx: Context, s: Session) -> Verdict:
    res = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
    if res is None:
        return Verdict(False, "get_state not answered")
    state = res.current_state
    ok = state.id == LcState.PRIMARY_STATE_ACTIVE and state.label == "active"
    return Verdict(ok, f"state {state.id} {state.label!r} while commands are applied")


@clause("LC-INACTIVE")
def lc_inactive(ctx: Context, s: Session) -> Verdict:
    s.wait_samples(s.switch(Policy(answer=True, force=s.force)), 10)
    res = s.transition(Transition.TRANSITION_DEACTIVATE)
    t_resp = time.time_ns()
    m = s.mark()
    problems = []
    if res is None or not res.success:
        problems.append("deactivate refused or unanswered")
    state = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
    if state is None or state.current_state.id != LcState.PRIMARY_STATE_INACTIVE:
        problems.append(f"get_state: {getattr(state, 'current_state', None)}")
    n = int(s.tol("LC-INACTIVE", "samples"))

    def sent_after() -> list[JointRecord]:
        return [r for r in s.probe.js[m.js :] if r.source_ns > t_resp]

    # Judged on samples the driver sent after it answered; a suite behind the driver first
    # takes the ones still queued from before (the window extends until n such have come).
    s.wait(lambda: len(sent_after()) >= n, s.sample_timeout(n))
    after = sent_after()
    came = len(s.probe.js) - m.js
    if not after and came == 0:
        problems.append("samples stopped while inactive")
    elif not after:
        raise BlockedError(
            f"{came} samples received after the deactivate answer, none sent after it within "
            f"{s.sample_timeout(n):.0f} s: the suite is behind the driver, nothing to judge"
        )
    wrong = sum(1 for r in after if abs(s.effort(r)) > s.force_tol)
    if wrong:
        problems.append(f"{wrong} of {len(after)} samples applied a force while inactive")
    st = s.fresh_status(s.latest_stamp(), timeout=3.0)
    if st is not None and st.lifecycle_state != LcState.PRIMARY_STATE_INACTIVE:
        problems.append(f"plant_status lifecycle_state {st.lifecycle_state}")
    # The /diagnostics sent with that status (or after it): it may come a little later.
    since = st.stamp_ns if st else 0

    def diags_since() -> list[DiagRecord]:
        return [d for d in s.probe.diag if d.stamp_ns >= since and d.received_ns > m.t_ns]

    s.wait(lambda: bool(diags_since()), 3.0)
    diags = diags_since()
    if diags and diags[-1].level != 1:
        problems.append(f"/diagnostics level {diags[-1].level} while inactive (want WARN)")
    return Verdict(
        not problems,
        "; ".join(problems)
        or f"inactive: {len(after)} samples published, all 0 N despite {s.force:g} N commands",
    )


@clause("LC-ACTIVE")
def lc_active(ctx: Context, s: Session) -> Verdict:
    res = s.transition(Transition.TRANSITION_ACTIVATE)
    t_resp = time.time_ns()
    # From the first sample sent after the answer: an inactive driver does not wait for
    # answers, so what is still queued at the suite is of the inactive state (SRV-CLEAR-FAULT).
    m = s.mark_after(t_resp)
    problems = []
    if res is None or not res.success:
        problems.append("activate refused or unanswered")
    state = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
    if state is None or state.current_state.id != LcState.PRIMARY_STATE_ACTIVE:
        problems.append(f"get_state: {getattr(state, 'current_state', None)}")
    v = s.applied_since(m, "once active, the force")
    if not v.ok:
        problems.append(v.detail)
    return Verdict(not problems, "; ".join(problems) or v.detail)
