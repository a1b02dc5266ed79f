"""The command, fault and lifecycle phases: each drives the driver through the
:class:`~.session.Session` and returns a frozen observation (:mod:`.observations`) that the checks
of :mod:`.commands`, :mod:`.faults` and :mod:`.lifecycle` judge. In the order the procedure runs
them (:data:`.suite.COMMAND_CLAUSES`), each finds the driver as the one before left it."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import GetState

from slidercrank_bringup.conformance.observations import (
    Activated,
    Applied,
    Clamp,
    Deactivated,
    FaultCleared,
    LifecycleState,
    Rejecting,
    Reset,
    ServiceAnswer,
    Trip,
)
from slidercrank_bringup.conformance.probe import Policy
from slidercrank_bringup.conformance.records import NS, JointRecord
from slidercrank_bringup.conformance.session import Session, join
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.msg import PlantStatus
from slidercrank_msgs.srv import ResetPlant


def response(s: Session) -> Applied:
    """CMD-RESPONSE: ``s.force`` over ``hold_samples``."""
    applied, _ = s.hold(s.force, int(s.tol("CMD-RESPONSE", "hold_samples")))
    return applied


def hold_sparse(s: Session) -> Applied:
    """CMD-HOLD: ``-s.force``, one command per ``every`` samples."""
    every = int(s.tol("CMD-HOLD", "every"))
    applied, _ = s.hold(-s.force, int(s.tol("CMD-HOLD", "samples")), every=every)
    return applied


def clamp(s: Session) -> Clamp:
    """CMD-CLAMP: twice the limit up, then down; back to ``s.force``."""
    limit = float(s.param("force_limit"))
    n = int(s.tol("CMD-CLAMP", "samples"))
    before = s.last_status()
    high, m_hi = s.hold(2.0 * limit, n, expected=limit)
    low, _ = s.hold(-2.0 * limit, n, expected=-limit)
    back = s.switch(Policy(answer=True, force=s.force))
    sent = len(s.answers(m_hi, back))
    return Clamp(limit, high, low, s.counted("commands_clamped", before, m_hi, back, sent))


def _rejecting(s: Session, clause_id: str, rejected: int, **policy: object) -> Rejecting:
    """Hold ``s.force`` over the clause's ``samples`` while ``policy`` also sends ``rejected``
    commands the driver must reject (counted by ``commands_rejected``)."""
    before = s.last_status()
    hold, m = s.hold(s.force, int(s.tol(clause_id, "samples")), **policy)
    ans = s.answers(m)
    first = s.answer_time(ans[0]) if ans else None
    held = tuple(
        e
        for t, e in zip(hold.sample_t, hold.efforts, strict=True)
        if first is not None and t > first
    )
    counted = s.counted("commands_rejected", before, m, None, rejected)
    st = s.last_status()
    return Rejecting(
        hold=hold,
        held_after_first=held,
        counted=counted,
        fault=st.fault if st is not None else PlantStatus.FAULT_NONE,
        fault_message=st.fault_message if st is not None else "",
    )


def nonfinite(s: Session) -> Rejecting:
    """CMD-NONFINITE: NaN, +inf, -inf among the answers of a held force."""
    bad = [math.nan, math.inf, -math.inf]
    return _rejecting(s, "CMD-NONFINITE", len(bad), queue=bad)


def stale(s: Session) -> Rejecting:
    """CMD-STALE: ``commands`` answering a future sample and as many twice the timeout old."""
    k = int(s.tol("CMD-STALE", "commands"))
    old = round(2 * float(s.param("command_timeout")) * NS)
    return _rejecting(s, "CMD-STALE", 2 * k, stale_left=k, stale_force=-s.force, stale_old_ns=old)


def reset(s: Session) -> Reset:
    """SRV-RESET: a reset one or more turns from where the crank is (unwrapped angles, so the
    jump is unmistakable; near rest, so the first sample after shows theta_dot0), then one to
    NaN, then back to the start angle."""
    name = join(s.ns, itf.SERVICE_RESET)
    turns = round((s.theta_now() - s.theta_start) / math.tau) + 1
    target = s.theta_start + turns * math.tau
    m = s.mark()
    t_call = time.time_ns()
    res = s.call(ResetPlant, name, ResetPlant.Request(theta0=target, theta_dot0=0.0))
    t_resp = time.time_ns()
    recs: list[JointRecord] = []
    if res is not None and res.success:
        # The first ``samples`` samples the driver sent after the answer, and those between
        # the call and it (DDS send instants, so samples still queued at the suite do not count
        # as "after the reset"). Counted in samples, not wall time: a lockstep driver on a
        # loaded machine sent only 2 samples in the 20 ms after the answer (one before the
        # jump), and SRV-RESET failed on them.
        n = int(s.tol("SRV-RESET", "samples"))

        def sent() -> list[JointRecord]:
            return [r for r in s.probe.js[m.js :] if r.source_ns > t_call]

        s.wait(lambda: sum(1 for r in sent() if r.source_ns > t_resp) >= n, s.sample_timeout(n))
        after = [r for r in sent() if r.source_ns > t_resp][:n]
        recs = [r for r in sent() if r.source_ns <= t_resp] + after
    ic = [r.names.index(itf.CRANK_JOINT) if itf.CRANK_JOINT in r.names else 0 for r in recs]
    bad = s.call(ResetPlant, name, ResetPlant.Request(theta0=math.nan, theta_dot0=0.0))
    back = s.call(ResetPlant, name, ResetPlant.Request(theta0=s.theta_start, theta_dot0=0.0))
    return Reset(
        target=target,
        call=_answer(res),
        after_theta=tuple(r.position[i] for r, i in zip(recs, ic, strict=True)),
        after_theta_dot=tuple(r.velocity[i] for r, i in zip(recs, ic, strict=True)),
        nan=_answer(bad),
        back=_answer(back),
    )


def watchdog(s: Session) -> Trip:
    """CMD-WATCHDOG: the suite stops answering (lockstep: no answer, ``lockstep_wait_timeout``);
    timed on the wall clock on both sides (the command's send instant, the zero-force sample's)."""
    lockstep = s.mode == "lockstep"
    timeout = float(s.param("lockstep_wait_timeout" if lockstep else "command_timeout"))
    if lockstep:
        early = s.tol("CMD-WATCHDOG", "lockstep_early_s")
        margin = s.tol("CMD-WATCHDOG", "lockstep_margin_s")
        what = "lockstep, no answer (lockstep_wait_timeout)"
    else:
        early, margin = 5e-4, s.tol("CMD-WATCHDOG", "realtime_margin_s")
        what = "commands stopped (command_timeout)"
    delay, zero, tail = s.watchdog_trip(
        Policy(answer=False), timeout + margin + 1.0, wall_clock=True
    )
    st = s.fresh_status(zero.stamp_ns, timeout=3.0) if zero else s.last_status()
    fault = st.fault if st is not None else None
    return Trip(what, delay, timeout, early, margin, fault, tail=tail)


def watchdog_fresh(s: Session) -> Trip:
    """CMD-WATCHDOG-FRESH: answered only with NaN; then back to ``s.force`` and the fault
    cleared for the lifecycle phases."""
    timeout = float(s.param("command_timeout"))
    if s.mode == "lockstep":
        margin = s.tol("CMD-WATCHDOG-FRESH", "lockstep_margin_samples") * s.period_ns / NS
        # plant time: as many samples as the timeout spans
        wait_s = s.sample_timeout(round(timeout * float(s.param("rate_hz"))))
    else:
        margin = s.tol("CMD-WATCHDOG-FRESH", "realtime_margin_s")
        wait_s = timeout + margin + 1.0
    delay, zero, tail = s.watchdog_trip(
        Policy(answer=True, force=math.nan), wait_s, wall_clock=False
    )
    st = s.fresh_status(zero.stamp_ns, timeout=3.0) if zero is not None else s.last_status()
    s.switch(Policy(answer=True, force=s.force))
    cleared = None
    if zero is not None:
        res, m2 = s.clear_fault()
        s.wait_samples(m2, 20)
        cleared = res is not None and res.success
    return Trip(
        "answered only with NaN (command_timeout)",
        delay,
        timeout,
        5e-4,
        margin,
        st.fault if st is not None else None,
        cleared,
        tail,
    )


def _answer(res: object) -> ServiceAnswer:
    if res is None:
        return ServiceAnswer(False)
    return ServiceAnswer(
        True,
        bool(getattr(res, "success", False)),
        int(getattr(res, "cleared_fault", 0)),
        str(getattr(res, "message", "")),
    )


def clear_latched(s: Session) -> FaultCleared:
    """SRV-CLEAR-FAULT: clear_fault on the fault CMD-WATCHDOG latched, the force after it (from
    the first sample the driver sent after it answered: a faulted driver does not wait for
    answers, so what is still queued at the suite is of the fault), a second call."""
    latched = s.timeout_latched()
    if not latched:
        empty = Applied((), (), (), s.force, s.latency_ns(), s.force_tol, 0, 0)
        none = ServiceAnswer(False)
        return FaultCleared(False, none, empty, none, None)
    res, _ = s.clear_fault()
    t_resp = time.time_ns()
    m = s.mark_after(t_resp)
    applied = s.applied_since(m)
    again, _ = s.clear_fault()
    st = s.fresh_status(s.latest_stamp(), timeout=3.0)
    return FaultCleared(
        True, _answer(res), applied, _answer(again), st.fault if st is not None else None
    )


def get_state(s: Session) -> LifecycleState:
    """LC-STATE (and the round trip's): the driver's get_state."""
    res = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
    if res is None:
        return LifecycleState(False)
    return LifecycleState(True, int(res.current_state.id), str(res.current_state.label))


def deactivate(s: Session) -> Deactivated:
    """LC-INACTIVE: deactivate while ``s.force`` is commanded; the samples the driver sent after
    it answered (a suite behind the driver first takes the ones still queued from before: the
    phase extends until ``samples`` such have come or the wait ends)."""
    s.wait_samples(s.switch(Policy(answer=True, force=s.force)), 10)
    res = s.transition(Transition.TRANSITION_DEACTIVATE)
    t_resp = time.time_ns()
    m = s.mark()
    state = get_state(s)
    n = int(s.tol("LC-INACTIVE", "samples"))

    def sent_after() -> list[JointRecord]:
        return [r for r in s.probe.js[m.js :] if r.source_ns > t_resp]

    waited = s.sample_timeout(n)
    s.wait(lambda: len(sent_after()) >= n, waited)
    after = sent_after()
    came = len(s.probe.js) - m.js
    st = s.fresh_status(s.latest_stamp(), timeout=3.0)
    # The /diagnostics sent with that status (or after it): it may come a little later.
    since = st.stamp_ns if st else 0

    def diags_since() -> list[int]:
        return [d.level for d in s.probe.diag if d.stamp_ns >= since and d.received_ns > m.t_ns]

    s.wait(lambda: bool(diags_since()), 3.0)
    levels = diags_since()
    return Deactivated(
        force=s.force,
        tol=s.force_tol,
        transition_ok=bool(res is not None and res.success),
        state=state,
        efforts_after=tuple(s.effort(r) for r in after),
        came=came,
        waited_s=waited,
        status_lifecycle=st.lifecycle_state if st is not None else None,
        diag_level=levels[-1] if levels else None,
    )


def activate(s: Session) -> Activated:
    """LC-ACTIVE: activate; the force from the first sample sent after the answer (an inactive
    driver does not wait for answers, as in :func:`clear_latched`)."""
    res = s.transition(Transition.TRANSITION_ACTIVATE)
    m = s.mark_after(time.time_ns())
    state = get_state(s)
    return Activated(bool(res is not None and res.success), state, s.applied_since(m))


#: The phase of each command clause (the procedure runs them in :data:`.suite.COMMAND_CLAUSES`).
PHASES: dict[str, Callable[[Session], object]] = {
    "CMD-RESPONSE": response,
    "LC-STATE": get_state,
    "CMD-HOLD": hold_sparse,
    "CMD-CLAMP": clamp,
    "CMD-NONFINITE": nonfinite,
    "CMD-STALE": stale,
    "SRV-RESET": reset,
    "CMD-WATCHDOG": watchdog,
    "SRV-CLEAR-FAULT": clear_latched,
    "CMD-WATCHDOG-FRESH": watchdog_fresh,
    "LC-INACTIVE": deactivate,
    "LC-ACTIVE": activate,
}
