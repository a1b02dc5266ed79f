"""Checks of the graph interface and the offered QoS (contract §1, §3, §5, §7, §9): read from the
graph and the parameter service, before the suite subscribes: functions of the graph as the
suite saw it (:class:`~.observations.GraphView`, taken by :func:`.phases.graph_view`)."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import parameter_value_to_python

from slidercrank_bringup.conformance.contract import CLOCK_MODES, resolve
from slidercrank_bringup.conformance.observations import (
    Context,
    Endpoint,
    GraphView,
    NodeSeen,
    Served,
)
from slidercrank_bringup.conformance.records import Verdict
from slidercrank_bringup.conformance.registry import clause

_PARAM_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "integer": ParameterType.PARAMETER_INTEGER,
    "bool": ParameterType.PARAMETER_BOOL,
}
_SENSORS = {"QOS-JOINT-STATES": "joint_states", "QOS-ROD-LOAD": "rod_load"}


def qos_verdict(topic: str, offers: list[tuple[str, str]], want: Any) -> Verdict:
    """Offered (reliability, durability) names against the contract's profile ``want``."""
    if not offers:
        return Verdict(False, f"{topic}: no endpoint to inspect")
    wanted = (want.reliability.name, want.durability.name)
    got = sorted(set(offers))
    text = f"{topic}: {', '.join('/'.join(g) for g in got)}"
    if all(o == wanted for o in offers):
        return Verdict(True, text.lower())
    return Verdict(
        False, f"{text.lower()}, contract {wanted[0].lower()}/{wanted[1].lower()}", {"offered": got}
    )


def _qos_of(eps: tuple[Endpoint, ...]) -> list[tuple[str, str]]:
    return [(e.reliability, e.durability) for e in eps]


def _own_typed(
    ctx: Context, g: GraphView, key: str, publishers: bool
) -> tuple[tuple[Endpoint, ...], str | None]:
    """The driver's endpoints of a contract topic, and what is wrong with them (None: nothing)."""
    spec = ctx.contract.topics[key]
    eps = (g.publishers if publishers else g.subscribers).get(key, ())
    mine = tuple(e for e in eps if e.own)
    full = g.full_names[key]
    role = "publish" if publishers else "subscribe to"
    if not mine:
        return mine, f"{ctx.fqn} does not {role} {full}"
    types = {e.topic_type for e in mine}
    if types != {spec["type"]}:
        return mine, f"{full}: type {sorted(types)}, not {spec['type']}"
    return mine, None


@clause("IF-NODE")
def if_node(ctx: Context, o: NodeSeen) -> Verdict:
    return Verdict(
        o.found, f"{ctx.fqn} found" if o.found else f"{ctx.fqn} not among {list(o.others)}"
    )


def read_parameters(contract: Any, response: Any) -> tuple[dict[str, Any], list[str]]:
    """The driver's parameters from a GetParameters response (the contract's names, in order),
    and what is wrong with them; the procedure builds the run's context from the first."""
    names = list(contract.parameters_required) + list(contract.parameters_optional)
    params: dict[str, Any] = {}
    problems: list[str] = []
    for name, value in zip(names, response.values, strict=False):
        want = _PARAM_TYPES[
            contract.parameters_required.get(name)
            or contract.parameters_optional.get(name, "double")
        ]
        if value.type == ParameterType.PARAMETER_NOT_SET:
            if name in contract.parameters_required:
                problems.append(f"{name} not declared")
            continue
        if value.type != want:
            problems.append(f"{name} has type {value.type}, not {want}")
            continue
        params[name] = parameter_value_to_python(value)
    if params.get("clock_mode", "realtime") not in CLOCK_MODES:
        problems.append(f"clock_mode {params['clock_mode']!r} not in {CLOCK_MODES}")
    for name in ("rate_hz", "force_limit", "command_timeout", "status_rate_hz"):
        if name in params and not params[name] > 0:
            problems.append(f"{name} = {params[name]} must be > 0")
    return params, problems


@clause("IF-PARAMETERS")
def if_parameters(ctx: Context, response: Any) -> Verdict:
    """Judged on the GetParameters response (None: not served)."""
    if response is None:
        return Verdict(False, f"{ctx.fqn}/get_parameters not served")
    params, problems = read_parameters(ctx.contract, response)
    shown = {k: params[k] for k in ctx.contract.parameters_required if k in params}
    return Verdict(not problems, "; ".join(problems) or f"{shown}", {"parameters": params})


@clause("IF-SENSOR-TOPICS")
def if_sensor_topics(ctx: Context, g: GraphView) -> Verdict:
    """One publisher each, the driver, with the contract's type (a crowded topic: the procedure
    then stops, :meth:`.suite.Suite.refuse_crowded`)."""
    problems = []
    for key in _SENSORS.values():
        spec = ctx.contract.topics[key]
        pubs = g.publishers.get(key, ())
        mine = [e for e in pubs if e.own]
        full = g.full_names[key]
        if len(pubs) != 1 or len(mine) != 1:
            who = [e.node for e in pubs]
            problems.append(f"{full}: publishers {who or 'none'} (want exactly one, the driver)")
        types = {e.topic_type for e in mine}
        if mine and types != {spec["type"]}:
            problems.append(f"{full}: type {sorted(types)}, not {spec['type']}")
    return Verdict(not problems, "; ".join(problems) or "one publisher each, types as contracted")


def _sensor_qos(ctx: Context, g: GraphView, clause_id: str) -> Verdict:
    key = _SENSORS[clause_id]
    mine = tuple(e for e in g.publishers.get(key, ()) if e.own)
    if not mine:
        return Verdict(False, "no publisher to inspect")
    want = resolve(ctx.contract.topics[key]["qos"])
    return qos_verdict(g.full_names[key], _qos_of(mine), want)


@clause("QOS-JOINT-STATES")
def qos_joint_states(ctx: Context, g: GraphView) -> Verdict:
    return _sensor_qos(ctx, g, "QOS-JOINT-STATES")


@clause("QOS-ROD-LOAD")
def qos_rod_load(ctx: Context, g: GraphView) -> Verdict:
    return _sensor_qos(ctx, g, "QOS-ROD-LOAD")


def _topic_qos(ctx: Context, g: GraphView, key: str, publishers: bool) -> Verdict:
    eps, _ = _own_typed(ctx, g, key, publishers)
    return qos_verdict(g.full_names[key], _qos_of(eps), resolve(ctx.contract.topics[key]["qos"]))


@clause("IF-COMMAND-TOPIC")
def if_command_topic(ctx: Context, g: GraphView) -> Verdict:
    _, err = _own_typed(ctx, g, "actuator_command", False)
    return Verdict(err is None, err or "subscribed, type as contracted")


@clause("QOS-COMMAND")
def qos_command(ctx: Context, g: GraphView) -> Verdict:
    return _topic_qos(ctx, g, "actuator_command", False)


@clause("IF-STATUS-TOPICS")
def if_status_topics(ctx: Context, g: GraphView) -> Verdict:
    _, err1 = _own_typed(ctx, g, "plant_status", True)
    _, err2 = _own_typed(ctx, g, "diagnostics", True)
    errs = [e for e in (err1, err2) if e]
    return Verdict(not errs, "; ".join(errs) or "both published")


@clause("QOS-STATUS")
def qos_status(ctx: Context, g: GraphView) -> Verdict:
    v1 = _topic_qos(ctx, g, "plant_status", True)
    v2 = _topic_qos(ctx, g, "diagnostics", True)
    return Verdict(v1.ok and v2.ok, f"{v1.detail}; {v2.detail}")


def missing_services(ctx: Context, o: Served) -> list[str]:
    """The contract's services the driver's node does not serve with the contract's type."""
    out = []
    for key, spec in ctx.contract.services.items():
        name = o.names[key]
        if spec["type"] not in o.served.get(name, ()):
            out.append(f"{name} ({spec['type']}) not served")
    return out


@clause("IF-SERVICES")
def if_services(ctx: Context, o: Served) -> Verdict:
    problems = missing_services(ctx, o)
    return Verdict(not problems, "; ".join(problems) or "all served")


@clause("IF-CLOCK")
def if_clock(ctx: Context, g: GraphView) -> Verdict:
    clocks = [e for e in g.publishers.get("clock", ()) if e.own]
    if ctx.mode == "lockstep":
        types = {e.topic_type for e in clocks}
        ok = types == {ctx.contract.topics["clock"]["type"]}
        return Verdict(ok, f"/clock published, type {sorted(types) or 'none'}")
    return Verdict(
        not clocks, "no /clock (wall time)" if not clocks else "a realtime driver publishes /clock"
    )
