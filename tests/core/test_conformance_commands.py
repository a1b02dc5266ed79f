"""Core tier: the command, fault, lifecycle and interface clauses judged on hand-made observations
(no graph): each check is a function of what its phase saw, and each must fail what the contract
forbids with the figure that decides it."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

import pytest

from slidercrank_bringup.conformance import commands, faults, interface, lifecycle
from slidercrank_bringup.conformance.contract import load_contract
from slidercrank_bringup.conformance.observations import (
    Activated,
    Applied,
    Clamp,
    Context,
    Counted,
    Deactivated,
    Endpoint,
    FaultCleared,
    GraphView,
    LifecycleState,
    Rejecting,
    Reset,
    Served,
    ServiceAnswer,
    Trip,
)
from slidercrank_bringup.conformance.records import Geometry
from slidercrank_bringup.conformance.registry import FAMILIES, BlockedError

CONTRACT = load_contract()
CTX = Context(CONTRACT, "realtime", False, {"rate_hz": 1000.0}, Geometry(0.0221, 0.127), "/", "p")
MS = 1_000_000
TIMEOUT = 1  # plant_status fault COMMAND_TIMEOUT
ACTIVE, INACTIVE = 3, 2  # lifecycle_msgs State ids


def applied(efforts: list[float], expected: float = 2.0, delay: int = 1) -> Applied:
    """Samples every ms; commands answered at 0..n-delay ms asking ``expected``."""
    n = len(efforts)
    return Applied(
        sample_t=tuple(k * MS for k in range(n)),
        efforts=tuple(efforts),
        answer_t=tuple(k * MS for k in range(n - delay)),
        expected=expected,
        latency_ns=2 * MS,
        tol=1e-3,
        came=n,
        wanted=n,
    )


GOOD = applied([0.0] + [2.0] * 40)


def test_a_force_applied_and_held_passes_and_one_that_drops_fails():
    assert commands.cmd_response(CTX, GOOD).ok
    dropped = applied([0.0] + [2.0] * 20 + [0.0] * 20)
    v = commands.cmd_response(CTX, dropped)
    assert not v.ok and "not held" in v.detail and v.values["wrong"] == 19  # up to the last command


def test_too_few_samples_is_a_fail_with_the_counts():
    short = dataclasses.replace(GOOD, came=12, wanted=41)
    v = commands.cmd_response(CTX, short)
    assert (v.ok, v.detail) == (False, "only 12 of 41 samples came")


def test_clamp_counts_the_clamped_commands():
    hi = applied([0.0] + [5.0] * 30, expected=5.0)
    lo = applied([5.0] + [-5.0] * 30, expected=-5.0)
    ok = Clamp(5.0, hi, lo, Counted("commands_clamped", 60, 60, 0))
    assert commands.cmd_clamp(CTX, ok).ok
    miscounted = dataclasses.replace(ok, counted=Counted("commands_clamped", 0, 60, 0))
    v = commands.cmd_clamp(CTX, miscounted)
    assert not v.ok and "commands_clamped +0 for 60 sent" in v.detail
    # A driver that passes +-10 N through unclamped.
    through = dataclasses.replace(ok, high=applied([0.0] + [10.0] * 30, expected=5.0))
    assert not commands.cmd_clamp(CTX, through).ok


def rejecting(held: list[float], inc: int | None = 3, fault: int = 0) -> Rejecting:
    return Rejecting(GOOD, tuple(held), Counted("commands_rejected", inc, 3, 0), fault, "")


def test_nonfinite_commands_must_be_rejected_counted_and_not_latch_a_fault():
    assert commands.cmd_nonfinite(CTX, rejecting([2.0] * 30)).ok
    v = commands.cmd_nonfinite(CTX, rejecting([2.0] * 10 + [float("nan")] + [2.0] * 10))
    assert not v.ok and "did not stay" in v.detail
    v = commands.cmd_nonfinite(CTX, rejecting([2.0] * 30, inc=0))
    assert not v.ok and "commands_rejected +0 for 3 sent" in v.detail
    v = commands.cmd_nonfinite(CTX, rejecting([2.0] * 30, fault=4))
    assert not v.ok and "a fault was latched" in v.detail
    # No plant_status to count by: not judged on the counter, said so.
    v = commands.cmd_nonfinite(CTX, rejecting([2.0] * 30, inc=None))
    assert v.ok and "not checked" in v.detail


def reset(theta: list[float], theta_dot: list[float] | None = None, **kw: object) -> Reset:
    base = Reset(
        target=7.0,
        call=ServiceAnswer(True, True),
        after_theta=tuple(theta),
        after_theta_dot=tuple(theta_dot or [0.0] * len(theta)),
        nan=ServiceAnswer(True, False, 0, "theta0 must be finite"),
        back=ServiceAnswer(True, True),
    )
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_reset_must_jump_to_theta0_at_rest_and_refuse_nan():
    assert srv(reset([0.7, 7.0, 7.0])).ok
    v = srv(reset([0.7, 0.71, 0.72]))
    assert not v.ok and "no sample within" in v.detail and "closest 6.28" in v.detail
    v = srv(reset([0.7, 7.0], [0.0, 3.0]))
    assert not v.ok and "theta_dot = 3" in v.detail
    v = srv(reset([7.0], nan=ServiceAnswer(True, True)))
    assert not v.ok and "NaN was accepted" in v.detail
    with pytest.raises(BlockedError, match="nothing to judge"):
        srv(reset([]))
    v = srv(reset([], call=ServiceAnswer(True, False, 0, "refused")))
    assert not v.ok and "reset refused" in v.detail


def srv(o: Reset):
    return commands.srv_reset(CTX, o)


def trip(delay: float | None, fault: int | None = TIMEOUT, **kw: object) -> Trip:
    base = Trip("commands stopped (command_timeout)", delay, 0.1, 5e-4, 0.03, fault)
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_the_watchdog_trips_after_the_timeout_and_reports_the_fault():
    assert commands.cmd_watchdog(CTX, trip(0.105)).ok
    v = commands.cmd_watchdog(CTX, trip(0.2))
    assert not v.ok and v.values["delay_s"] == 0.2
    assert not commands.cmd_watchdog(CTX, trip(0.05)).ok
    assert "never dropped" in commands.cmd_watchdog(CTX, trip(None)).detail
    v = commands.cmd_watchdog(CTX, trip(0.105, fault=0))
    assert not v.ok and "not COMMAND_TIMEOUT" in v.detail
    v = faults.cmd_watchdog_fresh(CTX, trip(0.105, cleared_after=False))
    assert not v.ok and "could not clear" in v.detail


def rt_trip(delay: float | None, tail: list[tuple[float, float]]) -> Trip:
    """A realtime CMD-WATCHDOG of the tests' 0.5 s timeout and 0.25 s margin; ``tail`` as
    :attr:`Trip.tail` (sent how long before the last command, the suite's lag sending it)."""
    return Trip(
        "commands stopped (command_timeout)", delay, 0.5, 5e-4, 0.25, TIMEOUT, tail=tuple(tail)
    )


#: The suite's last 300 answers, one per ms, each sent 1 ms after its sample (quiet).
PROMPT = [((299 - k) * 1e-3, 1e-3) for k in range(300)]


def test_a_correct_watchdog_under_delivery_delay_passes_and_an_early_one_fails():
    """A suite behind on a busy core (session 7: its answers 142 ms late at p99) sends its last
    answers more than half the 0.5 s timeout after their samples. A correct driver may take
    them as stale (contract section 6) and trip 0.5 s after the last fresh one, which the suite
    sent 60 ms before its last: 0.44 s after the last sent, "earlier than the timeout" for the
    former judge, right by the contract. (Session 7's "0.4989 s" was the other way a correct
    driver looked early, most likely: the suite timed its send after the publish returned, its
    thread then waiting 1.1 ms for the CPU or the GIL; it is now timed before the publish.)"""
    late_tail = [((299 - k) * 1e-3, 0.2 if k < 240 else 0.3) for k in range(300)]
    v = commands.cmd_watchdog(CTX, rt_trip(0.441, late_tail))
    assert v.ok, v.detail
    assert v.values["early_reference_before_last_s"] == pytest.approx(0.060)
    # Delivery delay alone makes a correct driver look late, within the margin: passes.
    assert commands.cmd_watchdog(CTX, rt_trip(0.5 + 0.142, PROMPT)).ok
    # A driver whose watchdog trips at 0.4 s though its command_timeout says 0.5 s fails, with
    # a prompt tail and with the late one (measured from the last fresh command: 0.46 s).
    v = commands.cmd_watchdog(CTX, rt_trip(0.400, PROMPT))
    assert not v.ok and "0 N after 0.4 s, earlier than the timeout 0.5 s" in v.detail
    v = commands.cmd_watchdog(CTX, rt_trip(0.400, late_tail))
    assert not v.ok and "0.46 s after the last fresh one), earlier than the timeout" in v.detail
    # Every answer of the tail late: an early trip cannot be told from a correct one.
    all_late = [(b, 0.3) for b, _ in PROMPT]
    with pytest.raises(BlockedError, match="cannot be told from a correct one"):
        commands.cmd_watchdog(CTX, rt_trip(0.4, all_late))
    # ... but a late trip is late from the last command sent whatever the tail.
    assert not commands.cmd_watchdog(CTX, rt_trip(0.8, all_late)).ok


def cleared(**kw: object) -> FaultCleared:
    base = FaultCleared(
        latched=True,
        first=ServiceAnswer(True, True, TIMEOUT, "cleared"),
        applied=GOOD,
        second=ServiceAnswer(True, True, 0, "no fault"),
        fault_after=0,
    )
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_clear_fault_clears_the_latched_fault_and_only_that():
    assert faults.srv_clear_fault(CTX, cleared()).ok
    with pytest.raises(BlockedError, match="no COMMAND_TIMEOUT"):
        faults.srv_clear_fault(CTX, cleared(latched=False))
    v = faults.srv_clear_fault(CTX, cleared(first=ServiceAnswer(True, True, 0, "")))
    assert not v.ok and "cleared_fault=0" in v.detail
    v = faults.srv_clear_fault(CTX, cleared(applied=applied([0.0] * 41)))
    assert not v.ok and "after clearing, the force 2 N never appeared" in v.detail
    v = faults.srv_clear_fault(CTX, cleared(fault_after=TIMEOUT))
    assert not v.ok and "still reports fault 1" in v.detail


def deactivated(efforts: list[float], **kw: object) -> Deactivated:
    base = Deactivated(
        force=2.0,
        tol=1e-3,
        transition_ok=True,
        state=LifecycleState(True, INACTIVE, "inactive"),
        efforts_after=tuple(efforts),
        came=len(efforts),
        waited_s=5.0,
        status_lifecycle=INACTIVE,
        diag_level=1,
    )
    return dataclasses.replace(base, **kw)  # type: ignore[arg-type]


def test_inactive_means_zero_force_and_no_samples_seen_is_blocked_not_failed():
    assert lifecycle.lc_inactive(CTX, deactivated([0.0] * 50)).ok
    v = lifecycle.lc_inactive(CTX, deactivated([0.0] * 40 + [2.0] * 10))
    assert not v.ok and "10 of 50 samples applied a force while inactive" in v.detail
    # Samples came but all were sent before the answer: the suite behind, nothing to judge.
    with pytest.raises(BlockedError, match="12 samples received"):
        lifecycle.lc_inactive(CTX, deactivated([], came=12))
    v = lifecycle.lc_inactive(CTX, deactivated([], came=0))
    assert not v.ok and "samples stopped while inactive" in v.detail
    v = lifecycle.lc_inactive(CTX, deactivated([0.0] * 50, diag_level=0))
    assert not v.ok and "level 0 while inactive" in v.detail


def test_lifecycle_state_and_activation():
    assert lifecycle.lc_state(CTX, LifecycleState(True, ACTIVE, "active")).ok
    assert not lifecycle.lc_state(CTX, LifecycleState(True, INACTIVE, "inactive")).ok
    assert not lifecycle.lc_state(CTX, LifecycleState(False)).ok
    on = Activated(True, LifecycleState(True, ACTIVE, "active"), GOOD)
    assert lifecycle.lc_active(CTX, on).ok
    v = lifecycle.lc_active(CTX, dataclasses.replace(on, applied=applied([0.0] * 41)))
    assert not v.ok and "once active, the force" in v.detail


def ep(node: str = "/p", own: bool = True, t: str = "", rel: str = "RELIABLE") -> Endpoint:
    return Endpoint(node, own, t, rel, "VOLATILE")


def graph(**pubs: tuple[Endpoint, ...]) -> GraphView:
    """Every contract topic served as contracted by /p, but for ``pubs``."""
    topics = CONTRACT.topics
    full = {k: f"/{k}" for k in topics}
    from slidercrank_bringup.conformance.contract import resolve

    def right(key: str) -> tuple[Endpoint, ...]:
        q = resolve(topics[key]["qos"])
        return (Endpoint("/p", True, topics[key]["type"], q.reliability.name, q.durability.name),)

    publishers = {k: right(k) for k in topics if k not in ("actuator_command", "clock")}
    publishers.update(pubs)
    return GraphView(full, publishers, {"actuator_command": right("actuator_command")})


def test_the_interface_clauses_judge_the_graph_as_seen():
    g = graph()
    for check in (
        interface.if_sensor_topics,
        interface.qos_joint_states,
        interface.qos_rod_load,
        interface.if_command_topic,
        interface.qos_command,
        interface.if_status_topics,
        interface.qos_status,
        interface.if_clock,
    ):
        v = check(CTX, g)
        assert v.ok, (check.__name__, v.detail)
    js_type = CONTRACT.topics["joint_states"]["type"]
    crowded = graph(joint_states=(ep(t=js_type), ep("/replay", own=False, t=js_type)))
    v = interface.if_sensor_topics(CTX, crowded)
    assert not v.ok and "'/replay'" in v.detail
    best_effort = graph(rod_load=(ep(t=CONTRACT.topics["rod_load"]["type"], rel="BEST_EFFORT"),))
    v = interface.qos_rod_load(CTX, best_effort)
    assert not v.ok and "best_effort" in v.detail and "contract reliable" in v.detail
    clock = graph(clock=(ep(t=CONTRACT.topics["clock"]["type"]),))
    v = interface.if_clock(CTX, clock)
    assert not v.ok and "realtime driver publishes /clock" in v.detail
    assert not interface.if_clock(dataclasses.replace(CTX, mode="lockstep"), g).ok
    no_cmd = dataclasses.replace(g, subscribers={})
    assert not interface.if_command_topic(CTX, no_cmd).ok


def test_services_missing_or_of_another_type_fail():
    names = {k: f"/{k}" for k in CONTRACT.services}
    all_served = {f"/{k}": (spec["type"],) for k, spec in CONTRACT.services.items()}
    assert interface.if_services(CTX, Served(names, all_served)).ok
    wrong = dict(all_served, **{"/reset": ("std_srvs/srv/Trigger",)})
    v = interface.if_services(CTX, Served(names, wrong))
    assert not v.ok and v.detail == "/reset (slidercrank_msgs/srv/ResetPlant) not served"


def test_no_check_module_drives_the_driver():
    """The check families import no session, probe or phase: a check cannot reach the graph,
    only the observation it is given."""
    forbidden = {"session", "probe", "phases", "command_phases", "closed_loop"}
    for name in FAMILIES:
        mod = __import__(name, fromlist=["x"])
        tree = ast.parse(Path(mod.__file__).read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                last = node.module.rsplit(".", 1)[-1]
                assert last not in forbidden, f"{name} imports {node.module}"
