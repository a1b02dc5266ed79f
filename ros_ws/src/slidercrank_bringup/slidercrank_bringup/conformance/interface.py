"""Checks of the graph interface and the offered QoS (contract §1, §3, §5, §7, §9): read from the
graph and the parameter service, before the suite subscribes. They read the graph through the
:class:`~.session.Session` (their observation is the graph itself, queried as they judge)."""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import ParameterType
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile

from slidercrank_bringup.conformance.checks import Verdict
from slidercrank_bringup.conformance.contract import CLOCK_MODES, resolve
from slidercrank_bringup.conformance.observations import Context
from slidercrank_bringup.conformance.probe import NODE_NAME
from slidercrank_bringup.conformance.registry import clause
from slidercrank_bringup.conformance.session import Session, join
from slidercrank_interface import contract_qos as itf

_PARAM_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "integer": ParameterType.PARAMETER_INTEGER,
    "bool": ParameterType.PARAMETER_BOOL,
}
_SENSORS = {"QOS-JOINT-STATES": "joint_states", "QOS-ROD-LOAD": "rod_load"}


def qos_verdict(topic: str, offers: list[QoSProfile], want: QoSProfile) -> Verdict:
    """Offered reliability and durability against the contract's profile."""
    if not offers:
        return Verdict(False, f"{topic}: no endpoint to inspect")
    got = sorted({(o.reliability.name, o.durability.name) for o in offers})
    ok = all(o.reliability == want.reliability and o.durability == want.durability for o in offers)
    text = f"{topic}: {', '.join('/'.join(g) for g in got)}"
    if ok:
        return Verdict(True, text.lower())
    return Verdict(
        False,
        f"{text.lower()}, contract {want.reliability.name.lower()}/{want.durability.name.lower()}",
        {"offered": got},
    )


def _own_typed(s: Session, key: str, publishers: bool) -> tuple[list[Any], str | None]:
    """The driver's endpoints of a contract topic, and what is wrong with them (None: nothing)."""
    spec = s.contract.topics[key]
    name = resolve(spec["name"])
    mine = s.own(s.endpoints(name, publishers))
    full = join(s.ns, name)
    role = "publish" if publishers else "subscribe to"
    if not mine:
        return mine, f"{s.fqn} does not {role} {full}"
    types = {i.topic_type for i in mine}
    if types != {spec["type"]}:
        return mine, f"{full}: type {sorted(types)}, not {spec['type']}"
    return mine, None


@clause("IF-NODE")
def if_node(ctx: Context, s: Session) -> Verdict:
    found = s.wait(
        lambda: (s.node_name, s.ns) in s.probe.get_node_names_and_namespaces(),
        s.args.discovery_timeout,
        what=f"the plant node {s.fqn}",
    )
    seen = sorted(
        f"{ns.rstrip('/')}/{n}"
        for n, ns in s.probe.get_node_names_and_namespaces()
        if not n.startswith(NODE_NAME)
    )
    return Verdict(found, f"{s.fqn} found" if found else f"{s.fqn} not among {seen}")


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
def if_sensor_topics(ctx: Context, s: Session) -> Verdict:
    """One publisher each, the driver, with the contract's type (a crowded topic: the procedure
    then stops, :meth:`.suite.Suite.refuse_crowded`)."""
    problems = []
    for key in _SENSORS.values():
        spec = s.contract.topics[key]
        name = resolve(spec["name"])
        pubs = s.endpoints(name, True)
        mine = s.own(pubs)
        full = join(s.ns, name)
        if len(pubs) != 1 or len(mine) != 1:
            who = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs]
            problems.append(f"{full}: publishers {who or 'none'} (want exactly one, the driver)")
        types = {i.topic_type for i in mine}
        if mine and types != {spec["type"]}:
            problems.append(f"{full}: type {sorted(types)}, not {spec['type']}")
    return Verdict(not problems, "; ".join(problems) or "one publisher each, types as contracted")


def _sensor_qos(s: Session, clause_id: str) -> Verdict:
    spec = s.contract.topics[_SENSORS[clause_id]]
    name = resolve(spec["name"])
    mine = s.own(s.endpoints(name, True))
    if not mine:
        return Verdict(False, "no publisher to inspect")
    return qos_verdict(join(s.ns, name), [i.qos_profile for i in mine], resolve(spec["qos"]))


@clause("QOS-JOINT-STATES")
def qos_joint_states(ctx: Context, s: Session) -> Verdict:
    return _sensor_qos(s, "QOS-JOINT-STATES")


@clause("QOS-ROD-LOAD")
def qos_rod_load(ctx: Context, s: Session) -> Verdict:
    return _sensor_qos(s, "QOS-ROD-LOAD")


@clause("IF-COMMAND-TOPIC")
def if_command_topic(ctx: Context, s: Session) -> Verdict:
    _, err = _own_typed(s, "actuator_command", False)
    return Verdict(err is None, err or "subscribed, type as contracted")


@clause("QOS-COMMAND")
def qos_command(ctx: Context, s: Session) -> Verdict:
    cmd, _ = _own_typed(s, "actuator_command", False)
    return qos_verdict(
        join(s.ns, itf.TOPIC_ACTUATOR_COMMAND), [i.qos_profile for i in cmd], itf.COMMAND_QOS
    )


@clause("IF-STATUS-TOPICS")
def if_status_topics(ctx: Context, s: Session) -> Verdict:
    _, err1 = _own_typed(s, "plant_status", True)
    _, err2 = _own_typed(s, "diagnostics", True)
    errs = [e for e in (err1, err2) if e]
    return Verdict(not errs, "; ".join(errs) or "both published")


@clause("QOS-STATUS")
def qos_status(ctx: Context, s: Session) -> Verdict:
    st, _ = _own_typed(s, "plant_status", True)
    dg, _ = _own_typed(s, "diagnostics", True)
    v1 = qos_verdict(
        join(s.ns, itf.TOPIC_PLANT_STATUS), [i.qos_profile for i in st], itf.STATUS_QOS
    )
    v2 = qos_verdict(itf.TOPIC_DIAGNOSTICS, [i.qos_profile for i in dg], itf.DIAGNOSTICS_QOS)
    return Verdict(v1.ok and v2.ok, f"{v1.detail}; {v2.detail}")


@clause("IF-SERVICES")
def if_services(ctx: Context, s: Session) -> Verdict:
    """Waits for the services up to the discovery timeout: a driver that was just configured
    creates them after its topics, and their discovery may come later (seen at load ~10)."""

    def missing() -> list[str]:
        served = dict(s.probe.get_service_names_and_types_by_node(s.node_name, s.ns))
        out = []
        for spec in s.contract.services.values():
            name = (
                join(s.ns, resolve(spec["name"]))
                if "name" in spec
                else join(s.fqn, spec["node_relative"])
            )
            if spec["type"] not in served.get(name, []):
                out.append(f"{name} ({spec['type']}) not served")
        return out

    s.wait(lambda: not missing(), s.args.discovery_timeout)
    problems = missing()
    return Verdict(not problems, "; ".join(problems) or "all served")


@clause("IF-CLOCK")
def if_clock(ctx: Context, s: Session) -> Verdict:
    clocks = s.own(s.endpoints(itf.TOPIC_CLOCK, True))
    if ctx.mode == "lockstep":
        types = {i.topic_type for i in clocks}
        ok = types == {s.contract.topics["clock"]["type"]}
        return Verdict(ok, f"/clock published, type {sorted(types) or 'none'}")
    return Verdict(
        not clocks, "no /clock (wall time)" if not clocks else "a realtime driver publishes /clock"
    )
