"""Core tier: the conformance suite's registry. One check per clause of contract.yaml, one clause
per check, and the gate that decides from the YAML alone (read_only, modes, needs) whether a
check runs. No graph: the checks run on stand-in suites."""

from __future__ import annotations

import ast
import importlib.util
from pathlib import Path

import pytest
import yaml

from slidercrank_bringup.conformance.checks import NS, Geometry, JointRecord
from slidercrank_bringup.conformance.contract import (
    DEFAULT_CONTRACT,
    Result,
    Status,
    load_contract,
)
from slidercrank_bringup.conformance.observations import Context, FaultHold, Window
from slidercrank_bringup.conformance.registry import (
    FAMILIES,
    clause,
    family_ids,
    gate,
    registry,
    run_check,
)

CONTRACT = load_contract()


def _decorated_ids(module: str) -> list[str]:
    """The clause ids of the ``@clause("ID")`` decorators in a family module's source."""
    path = importlib.util.find_spec(module).origin  # type: ignore[union-attr]
    tree = ast.parse(Path(path).read_text(encoding="utf-8"))
    ids = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                if (
                    isinstance(dec, ast.Call)
                    and getattr(dec.func, "id", None) == "clause"
                    and isinstance(dec.args[0], ast.Constant)
                ):
                    ids.append(dec.args[0].value)
    return ids


def test_every_clause_has_exactly_one_check_and_every_check_a_clause():
    written = [cid for module in FAMILIES for cid in _decorated_ids(module)]
    assert sorted(written) == sorted(CONTRACT.ids), "one @clause per clause of contract.yaml"
    checks = registry()
    assert set(checks) == set(CONTRACT.ids)
    for cid, check in checks.items():
        assert check.clause_id == cid
        assert check.fn.__module__ in FAMILIES


def test_a_second_check_for_a_clause_is_refused():
    before = registry()["IF-NODE"]
    with pytest.raises(ValueError, match="IF-NODE has two checks"):
        clause("IF-NODE")(lambda s: None)
    assert registry()["IF-NODE"] is before


def _result(cid: str, status: Status) -> Result:
    return Result(CONTRACT.clause(cid), status, "")


def test_a_clause_whose_needs_failed_or_did_not_run_is_blocked_and_its_check_not_called():
    c = CONTRACT.clause("DATA-RANGE")
    assert c.needs == ("DATA-LAYOUT",)

    def phase() -> None:
        raise AssertionError("the phase of a blocked clause must not run")

    failed = {"DATA-LAYOUT": _result("DATA-LAYOUT", Status.FAIL)}
    for results, why in ((failed, "failed"), ({}, "not run")):
        r = run_check(c, object(), phase, results, read_only=False, mode="realtime")
        assert (r.status, r.detail) == (Status.BLOCKED, "needs DATA-LAYOUT"), why
    # A need that does not apply (n/a) is no failure.
    na = {n: _result(n, Status.NOT_APPLICABLE) for n in CONTRACT.clause("LC-ACTIVE").needs}
    assert gate(CONTRACT.clause("LC-ACTIVE"), na, read_only=False, mode="lockstep") is None


def test_needs_are_read_from_the_contract_file(tmp_path):
    doc = yaml.safe_load(DEFAULT_CONTRACT.read_text(encoding="utf-8"))
    for entry in doc["clauses"]:
        if entry["id"] == "STAMP-PAIRED":
            entry["needs"] = ["IF-NODE"]
    path = tmp_path / "contract.yaml"
    path.write_text(yaml.safe_dump(doc), encoding="utf-8")
    edited = load_contract(path)
    results = {
        "DATA-LAYOUT": _result("DATA-LAYOUT", Status.FAIL),
        "IF-NODE": _result("IF-NODE", Status.PASS),
    }
    args = {"read_only": False, "mode": "realtime"}
    blocked = gate(CONTRACT.clause("STAMP-PAIRED"), results, **args)
    assert blocked is not None and blocked.status is Status.BLOCKED
    assert gate(edited.clause("STAMP-PAIRED"), results, **args) is None


def test_modes_and_read_only_come_from_the_contract_with_the_checks_reason():
    r = run_check(
        CONTRACT.clause("TIME-RATE"), object(), object, {}, read_only=False, mode="lockstep"
    )
    assert (r.status, r.detail) == (
        Status.NOT_APPLICABLE,
        registry()["TIME-RATE"].not_applicable_why,
    )
    assert "lockstep" in r.detail
    r = run_check(
        CONTRACT.clause("CMD-HOLD"), object(), object, {}, read_only=False, mode="lockstep"
    )
    assert (r.status, r.detail) == (
        Status.NOT_APPLICABLE,
        "lockstep: every sample is answered before the next step",
    )
    r = run_check(CONTRACT.clause("IF-NODE"), object(), object, {}, read_only=True, mode="realtime")
    assert (r.status, r.detail) == (Status.NOT_APPLICABLE, "read-only source: takes no commands")


def _window(period_ns: int, n: int = 2001) -> Window:
    """What TIME-RATE judges: a window's samples, sent ``period_ns`` apart."""
    t0 = 1_700_000_000 * NS
    js = [JointRecord(t0 + k * 1_000_000, t0 + k * period_ns, 0, (), (), (), ()) for k in range(n)]
    return Window(tuple(js), (), None, (), (), (), None, 0, (0, 0), False, 0.0)


CTX = Context(CONTRACT, "realtime", False, {"rate_hz": 1000.0}, Geometry(0.0221, 0.127), "/", "p")


def test_a_clause_whose_needs_passed_runs_its_check_on_the_phases_observation():
    c = CONTRACT.clause("TIME-RATE")
    ok = {"DATA-LAYOUT": _result("DATA-LAYOUT", Status.PASS)}
    args = {"read_only": False, "mode": "realtime"}
    on_time = run_check(c, CTX, lambda: _window(1_000_000), ok, **args)
    assert on_time.status is Status.PASS, on_time.detail
    slow = run_check(c, CTX, lambda: _window(1_100_000), ok, **args)
    assert slow.status is Status.FAIL, slow.detail


def test_a_check_that_finds_nothing_to_test_reports_blocked():
    hold = FaultHold(latched=False, force=2.0, efforts=(), statuses=(), diags=())
    needs = {n: _result(n, Status.PASS) for n in CONTRACT.clause("FAULT-LATCHED").needs}
    r = run_check(
        CONTRACT.clause("FAULT-LATCHED"), CTX, lambda: hold, needs, read_only=False, mode="realtime"
    )
    assert (r.status, r.detail) == (
        Status.BLOCKED,
        "no COMMAND_TIMEOUT fault latched (CMD-WATCHDOG)",
    )


def test_the_observation_phase_runs_its_families_in_the_contracts_order():
    window = family_ids(CONTRACT, "data", "stamps", "timing")
    assert window[0] == "DATA-LAYOUT"  # what the others need comes first
    assert window == [cid for cid in CONTRACT.ids if cid.split("-")[0] in ("DATA", "STAMP", "TIME")]
    assert family_ids(CONTRACT, "status") == ["STATUS-PLANT", "STATUS-DIAGNOSTICS"]
    every = family_ids(CONTRACT, *(m.rsplit(".", 1)[1] for m in FAMILIES))
    assert every == list(CONTRACT.ids)
