"""Checks of plant_status and /diagnostics over the observation window (contract §10)."""

from __future__ import annotations

from lifecycle_msgs.msg import State as LcState

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import Verdict
from slidercrank_bringup.conformance.registry import clause
from slidercrank_bringup.conformance.suite import Suite
from slidercrank_msgs.msg import PlantStatus


@clause("STATUS-PLANT")
def status_plant(s: Suite) -> Verdict:
    statuses = s.window_statuses
    v = chk.status_period(
        [st.stamp_ns for st in statuses],
        float(s.param("status_rate_hz")),
        s.tol("STATUS-PLANT", "period_rel"),
    )
    problems = [] if v.ok else [v.detail]
    for st in statuses:
        if st.lifecycle_state != LcState.PRIMARY_STATE_ACTIVE:
            problems.append(f"lifecycle_state {st.lifecycle_state} while active")
        if st.fault != PlantStatus.FAULT_NONE:
            problems.append(f"fault {st.fault} ({st.fault_message!r}) without cause")
        if "clock_mode" in s.params and st.clock_mode != s.params["clock_mode"]:
            problems.append(f"clock_mode {st.clock_mode!r} != parameter")
        if "force_limit" in s.params and st.force_limit != s.params["force_limit"]:
            problems.append(f"force_limit {st.force_limit} != parameter")
        if "rate_hz" in s.params and st.nominal_rate != s.params["rate_hz"]:
            problems.append(f"nominal_rate {st.nominal_rate} != parameter rate_hz")
        if problems:
            break
    dec = chk.monotonic_counters([st.counters for st in statuses])
    if dec:
        problems.append(f"counters decreased: {dec}")
    return Verdict(not problems, "; ".join(problems) or f"{v.detail}, consistent", v.values)


@clause("STATUS-DIAGNOSTICS")
def status_diagnostics(s: Suite) -> Verdict:
    diags = s.window_diags
    problems = []
    if not diags:
        problems.append(
            f"no DiagnosticStatus named '{s.fqn}: ...' on /diagnostics in the window "
            f"({s.probe.other_diag} other statuses seen)"
        )
    else:
        missing = [k for k in s.contract.diagnostics_keys if k not in diags[-1].values]
        if missing:
            problems.append(f"keys missing: {missing}")
        levels = sorted({d.level for d in diags})
        if levels != [0]:
            problems.append(f"levels {levels} while active without fault (want OK = 0)")
        if not diags[-1].hardware_id:
            problems.append("hardware_id empty")
    detail = (
        f"{len(diags)} statuses '{diags[-1].name}', level OK, {len(diags[-1].values)} keys"
        if diags
        else ""
    )
    return Verdict(not problems, "; ".join(problems) or detail)
