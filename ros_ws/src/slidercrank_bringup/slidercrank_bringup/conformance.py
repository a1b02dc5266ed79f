"""``slidercrank-conformance``: check a *running* plant against the contract, over the real graph.

The plant may be the emulator (realtime or lockstep), a bag replay (``--read-only``) or the rig's
driver. The suite is one rclpy node in the driver's namespace that behaves like a controller: it
answers every sample with an ``ActuatorCommand`` (so a lockstep plant advances and a realtime
plant's watchdog stays fed) and scripts the answers phase by phase to probe the command
semantics, calls the services and the lifecycle transitions, and reads the offered QoS from the
graph. Each clause of ``config/contract.yaml`` gets pass / fail / n/a / blocked with the figures
behind it; the checks themselves are :mod:`slidercrank_bringup.conformance_checks`.

Usage::

    slidercrank-conformance                                  # /slidercrank/plant, report on stdout
    slidercrank-conformance --namespace /rig --node-name rig_driver --json report.json
    slidercrank-conformance --read-only --window 3           # a bag replay: sensor clauses only
    slidercrank-conformance --set DATA-KINEMATICS-POSITION.abs_m=5e-4   # a noisier encoder

Exit status 0 only when no clause failed, was blocked or could not run. What the suite leaves
behind: the driver active, at the state it found (reset), and - since the suite stops commanding
when it exits - a command-timeout fault latched a command timeout later, as the contract demands.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from lifecycle_msgs.msg import State as LcState
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_bringup import conformance_checks as chk
from slidercrank_bringup.conformance_checks import Answer, JointRecord, RodRecord, Verdict
from slidercrank_bringup.contract import (
    CLOCK_MODES,
    DEFAULT_CONTRACT,
    Contract,
    ContractError,
    Result,
    Status,
    exit_code,
    finish_results,
    format_report,
    load_contract,
    report_json,
    resolve,
)
from slidercrank_interface import interface as itf
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    check_domain_env,
    existing_path,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.convert import ns_from_time, time_from_ns
from slidercrank_interface.qos import adapted_request
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_interface.ros_env import apply_isolation_defaults
from slidercrank_model.params import PlantParams
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant

NODE_NAME = "slidercrank_conformance"
CLIENT_NODE_NAME = "slidercrank_conformance_clients"
NS = chk.NS
POLL_S = 0.005
FAULT_COMMAND_TIMEOUT = PlantStatus.FAULT_COMMAND_TIMEOUT
_PARAM_TYPES = {
    "double": ParameterType.PARAMETER_DOUBLE,
    "string": ParameterType.PARAMETER_STRING,
    "integer": ParameterType.PARAMETER_INTEGER,
    "bool": ParameterType.PARAMETER_BOOL,
}


class SuiteError(RuntimeError):
    """The suite cannot go on (the driver vanished, discovery timed out ...)."""


def _join(namespace: str, name: str) -> str:
    """Fully qualified name of ``name`` (relative names resolve in ``namespace``)."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def _adapted(profile: QoSProfile, offers: list[QoSProfile]) -> QoSProfile:
    """A subscription for ``profile``'s topic that matches every offer (never more durable than
    ``profile``: the sensor samples are read live)."""
    return adapted_request(offers, profile.depth, profile.durability)


@dataclass
class Policy:
    """How the suite answers each sample (changed by the main thread between phases)."""

    answer: bool = True
    force: float = 0.0
    every: int = 1
    """Answer only every n-th sample (zero-order-hold probe, realtime only)."""
    queue: list[float] = field(default_factory=list)
    """Forces for the next answers, before ``force`` takes over again."""
    stale_left: int = 0
    """Samples still preceded by two stale commands (future and too old) of ``stale_force``."""
    stale_force: float = 0.0
    stale_old_ns: int = 0


@dataclass
class StatusRecord:
    """One PlantStatus, as plain values."""

    received_ns: int
    stamp_ns: int
    lifecycle_state: int
    clock_mode: str
    fault: int
    fault_message: str
    force_limit: float
    nominal_rate: float
    counters: dict[str, int]


@dataclass
class DiagRecord:
    """One DiagnosticStatus of the driver."""

    received_ns: int
    stamp_ns: int
    level: int
    name: str
    hardware_id: str
    message: str
    values: dict[str, str]


class Probe(Node):
    """The suite's node: subscriptions that record, the answering command publisher, clients."""

    def __init__(self, namespace: str) -> None:
        super().__init__(NODE_NAME, namespace=namespace, start_parameter_services=False)
        self.lock = threading.Lock()
        self.js: list[JointRecord] = []
        self.rods: list[RodRecord] = []
        self.status: list[StatusRecord] = []
        self.diag: list[DiagRecord] = []
        self.other_diag = 0
        self.clock: list[int] = []
        self.answers: list[Answer] = []
        self.policy = Policy(answer=False)
        self.cmd_pub: Any = None
        self.driver_fqn = ""
        self.window_subs: list[Any] = []
        self._end_window = False
        self._sequence = 0
        self._seen = 0

    # --- recording ---------------------------------------------------------------------------
    def subscribe_sensors(self, js_qos: QoSProfile, rod_qos: QoSProfile) -> None:
        """Record both sensor topics (the answering runs in the JointState callback)."""
        self.create_subscription(JointState, itf.TOPIC_JOINT_STATES, self._on_js, js_qos)
        self.window_subs.append(
            self.create_subscription(WrenchStamped, itf.TOPIC_ROD_LOAD, self._on_rod, rod_qos)
        )

    def subscribe_status(
        self, status_qos: QoSProfile, diag_qos: QoSProfile, clock_qos: QoSProfile | None
    ) -> None:
        """Record plant_status, the driver's /diagnostics and (lockstep) /clock."""
        self.create_subscription(PlantStatus, itf.TOPIC_PLANT_STATUS, self._on_status, status_qos)
        self.create_subscription(DiagnosticArray, itf.TOPIC_DIAGNOSTICS, self._on_diag, diag_qos)
        if clock_qos is not None:
            self.window_subs.append(
                self.create_subscription(Clock, itf.TOPIC_CLOCK, self._on_clock, clock_qos)
            )

    def end_window(self) -> None:
        """Drop the subscriptions only the observation window needs (less load afterwards).

        Done by :meth:`on_tick` on the draining thread: destroying a subscription that thread is
        waiting on would free it under the wait set.
        """
        self._end_window = True

    def on_tick(self) -> None:
        """Housekeeping on the draining thread (see :func:`spin_draining`)."""
        if self._end_window:
            self._end_window = False
            for sub in self.window_subs:
                self.destroy_subscription(sub)
            self.window_subs.clear()

    def _on_js(self, msg: JointState, info: dict[str, int]) -> None:
        stamp = ns_from_time(msg.header.stamp)
        rec = JointRecord(
            stamp_ns=stamp,
            source_ns=int(info["source_timestamp"]),
            received_ns=time.monotonic_ns(),
            names=tuple(msg.name),
            position=tuple(msg.position),
            velocity=tuple(msg.velocity),
            effort=tuple(msg.effort),
        )
        with self.lock:
            self.js.append(rec)
            p = self.policy
            if not p.answer or self.cmd_pub is None:
                return
            self._seen += 1
            if p.every > 1 and self._seen % p.every:
                return
            if p.stale_left > 0:
                p.stale_left -= 1
                self._send(p.stale_force, stamp + NS)  # a sample not published yet
                self._send(p.stale_force, max(0, stamp - p.stale_old_ns))  # an old one
            force = p.queue.pop(0) if p.queue else p.force
            self._send(force, stamp)
            self.answers.append(Answer(stamp, force, time.monotonic_ns(), time.time_ns()))

    def _send(self, force: float, sample_stamp_ns: int) -> None:
        msg = ActuatorCommand(force=force, sequence=self._sequence)
        msg.header.stamp = time_from_ns(time.time_ns())  # wall clock, cheaper than a Clock
        msg.sample_stamp = time_from_ns(sample_stamp_ns)
        self._sequence += 1
        self.cmd_pub.publish(msg)

    def _on_rod(self, msg: WrenchStamped, info: dict[str, int]) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self.rods.append(
            RodRecord(
                stamp_ns=ns_from_time(msg.header.stamp),
                source_ns=int(info["source_timestamp"]),
                received_ns=time.monotonic_ns(),
                frame_id=msg.header.frame_id,
                force=(f.x, f.y, f.z),
                torque=(t.x, t.y, t.z),
            )
        )

    def _on_status(self, msg: PlantStatus) -> None:
        self.status.append(
            StatusRecord(
                received_ns=time.monotonic_ns(),
                stamp_ns=ns_from_time(msg.header.stamp),
                lifecycle_state=msg.lifecycle_state,
                clock_mode=msg.clock_mode,
                fault=msg.fault,
                fault_message=msg.fault_message,
                force_limit=msg.force_limit,
                nominal_rate=msg.nominal_rate,
                counters={
                    "samples_published": msg.samples_published,
                    "deadline_misses": msg.deadline_misses,
                    "commands_received": msg.commands_received,
                    "commands_rejected": msg.commands_rejected,
                    "commands_clamped": msg.commands_clamped,
                    "command_timeouts": msg.command_timeouts,
                },
            )
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic_ns()
        for st in msg.status:
            if self.driver_fqn and st.name.startswith(self.driver_fqn + ":"):
                self.diag.append(
                    DiagRecord(
                        received_ns=now,
                        stamp_ns=ns_from_time(msg.header.stamp),
                        level=int.from_bytes(st.level, "little")
                        if isinstance(st.level, bytes)
                        else int(st.level),
                        name=st.name,
                        hardware_id=st.hardware_id,
                        message=st.message,
                        values={kv.key: kv.value for kv in st.values},
                    )
                )
            else:
                self.other_diag += 1

    def _on_clock(self, msg: Clock) -> None:
        self.clock.append(ns_from_time(msg.clock))

    # --- commanding --------------------------------------------------------------------------
    def set_policy(self, policy: Policy) -> tuple[int, int]:
        """Switch the answering policy; returns the (sample, answer) counts at the switch."""
        with self.lock:
            self.policy = policy
            self._seen = 0
            return len(self.js), len(self.answers)


@dataclass
class Mark:
    """Where a phase starts in the records."""

    js: int
    answers: int
    t_ns: int


class Suite:
    """One conformance run against one driver (see the module docstring)."""

    def __init__(self, args: argparse.Namespace, contract: Contract) -> None:
        self.args = args
        self.contract = contract
        self.read_only: bool = args.read_only
        self.ns = args.namespace if args.namespace.startswith("/") else "/" + args.namespace
        self.node_name = args.node_name
        self.fqn = _join(self.ns, self.node_name)
        self.results: dict[str, Result] = {}
        self.notes: list[str] = []
        self.params: dict[str, Any] = {}
        self.mode = "realtime"
        self.piston_i = 1
        # Two nodes, two threads: the 1 kHz subscriptions are drained by spin_draining (a third
        # of the SingleThreadedExecutor's CPU per message, measured in raw_spin), so the suite
        # answers promptly on a loaded machine; services and clients need an executor.
        self.probe = Probe(self.ns)
        self.probe.driver_fqn = self.fqn
        self.clients = Node(CLIENT_NODE_NAME, namespace=self.ns, start_parameter_services=False)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.clients)
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(
                target=spin_draining,
                args=(self.probe, self._stop.is_set, self.probe.on_tick),
                name="suite-samples",
            ),
            threading.Thread(target=self._spin_clients, name="suite-clients"),
        ]
        for t in self._threads:
            t.start()
        self.force = 0.0
        self.force_tol = 1e-6
        self.theta_start = 0.0
        self.geometry = chk.Geometry(PlantParams().r, PlantParams().l)
        if args.geometry:
            self.geometry = chk.Geometry(*args.geometry)
        self.window_js: list[JointRecord] = []
        self.initial_state = ""

    def _spin_clients(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        """Stop answering, stop both threads and release the nodes."""
        self.probe.set_policy(Policy(answer=False))
        self._stop.set()
        for t in self._threads:
            t.join(timeout=5.0)
        self.executor.shutdown(timeout_sec=2.0)
        self.clients.destroy_node()
        self.probe.destroy_node()

    # --- bookkeeping -------------------------------------------------------------------------
    def put(self, clause_id: str, verdict: Verdict | Status, detail: str = "") -> None:
        """Record the outcome of ``clause_id``."""
        clause = self.contract.clause(clause_id)
        if isinstance(verdict, Verdict):
            status = Status.PASS if verdict.ok else Status.FAIL
            self.results[clause_id] = Result(clause, status, verdict.detail, verdict.values)
        else:
            self.results[clause_id] = Result(clause, verdict, detail)

    def runnable(self, clause_id: str) -> bool:
        """Whether to run ``clause_id`` now; if not, its n/a or blocked result is recorded."""
        clause = self.contract.clause(clause_id)
        if self.read_only and not clause.read_only_applicable:
            self.put(clause_id, Status.NOT_APPLICABLE, "read-only source: takes no commands")
            return False
        if self.mode not in clause.modes:
            why = {
                "TIME-RATE": "lockstep: the answering node sets the pace",
                "TIME-JITTER": "lockstep: the answering node sets the pace",
                "CMD-HOLD": "lockstep: every sample is answered before the next step",
            }.get(clause_id, f"only for {', '.join(clause.modes)}")
            self.put(clause_id, Status.NOT_APPLICABLE, why)
            return False
        bad = [n for n in clause.needs if n in self.results and not self.results[n].status.ok]
        unknown = [n for n in clause.needs if n not in self.results]
        if bad or unknown:
            self.put(clause_id, Status.BLOCKED, f"needs {', '.join(bad + unknown)}")
            return False
        return True

    def tol(self, clause_id: str, key: str) -> float:
        """A tolerance of the contract."""
        return self.contract.clause(clause_id).tol(key)

    def param(self, name: str) -> Any:
        """A driver parameter, or the contract's default."""
        if name in self.params:
            return self.params[name]
        return self.contract.defaults[name]

    @property
    def period_ns(self) -> int:
        """Sample period [ns]."""
        return round(NS / float(self.param("rate_hz")))

    def wait(self, pred: Callable[[], bool], timeout: float) -> bool:
        """Poll ``pred`` until true (True) or ``timeout`` s pass (False)."""
        deadline = time.monotonic() + timeout
        while not pred():
            if time.monotonic() > deadline:
                return False
            time.sleep(POLL_S)
        return True

    def sample_timeout(self, n: int) -> float:
        """Wall time allowed for ``n`` samples (lockstep may run slower than real time)."""
        return 10.0 + 5.0 * n / float(self.param("rate_hz"))

    def mark(self) -> Mark:
        """The current record counts."""
        with self.probe.lock:
            return Mark(len(self.probe.js), len(self.probe.answers), time.monotonic_ns())

    def switch(self, policy: Policy) -> Mark:
        """Change the answering policy; the mark of the switch."""
        n_js, n_ans = self.probe.set_policy(policy)
        return Mark(n_js, n_ans, time.monotonic_ns())

    def wait_samples(self, since: Mark, n: int) -> bool:
        """Wait for ``n`` samples after ``since``."""
        return self.wait(lambda: len(self.probe.js) >= since.js + n, self.sample_timeout(n))

    def sample_time(self, rec: JointRecord) -> int:
        """Time base of command timing for a sample: its stamp (lockstep, simulated time) or
        its DDS send instant (realtime, wall clock: the suite's own lag is then not counted)."""
        return rec.stamp_ns if self.mode == "lockstep" else rec.source_ns

    def answer_time(self, answer: Answer) -> int:
        """The same time base for a command: the answered stamp or the command's send instant."""
        return answer.sample_stamp_ns if self.mode == "lockstep" else answer.sent_wall_ns

    def effort(self, rec: JointRecord) -> float:
        """The piston effort of a sample [N] (NaN when missing)."""
        return rec.effort[self.piston_i] if len(rec.effort) > self.piston_i else math.nan

    def arrays(self, since: Mark, until: Mark | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(times, piston efforts) of the samples between two marks (see :meth:`sample_time`)."""
        recs = self.probe.js[since.js : None if until is None else until.js]
        times = np.array([self.sample_time(r) for r in recs], dtype=np.int64)
        return times, np.array([self.effort(r) for r in recs], dtype=float)

    def wait_effort(
        self,
        since: Mark,
        after: int,
        expected: float,
        timeout: float,
        key: Callable[[JointRecord], int] | None = None,
    ) -> JointRecord | None:
        """The first sample after ``since`` with ``key(sample) > after`` and effort ``expected``;
        waits up to ``timeout`` s for it, scanning only what is new."""
        key = key or self.sample_time
        i = since.js
        deadline = time.monotonic() + timeout
        while True:
            recs = self.probe.js
            for rec in recs[i:]:
                if key(rec) > after and abs(self.effort(rec) - expected) <= self.force_tol:
                    return rec
            i = len(recs)
            if time.monotonic() > deadline:
                return None
            time.sleep(0.005)

    def late(self, answers: list[Answer]) -> int:
        """Answers the suite sent so late that a realtime driver must call them stale."""
        if self.mode == "lockstep":
            return 0
        limit = 0.8 * float(self.param("command_timeout")) * NS
        return sum(1 for a in answers if a.sent_wall_ns - a.sample_stamp_ns > limit)

    def answers(self, since: Mark, until: Mark | None = None) -> list[Answer]:
        """Answers sent between two marks."""
        return self.probe.answers[since.answers : None if until is None else until.answers]

    def fresh_status(self, after_stamp_ns: int, timeout: float = 5.0) -> StatusRecord | None:
        """The first plant_status stamped after ``after_stamp_ns`` (waits for it)."""

        def find() -> StatusRecord | None:
            for s in reversed(self.probe.status):
                if s.stamp_ns > after_stamp_ns:
                    return s
            return None

        self.wait(lambda: find() is not None, timeout)
        return find()

    def last_status(self) -> StatusRecord | None:
        """The newest plant_status received."""
        return self.probe.status[-1] if self.probe.status else None

    def latest_stamp(self) -> int:
        """Stamp of the newest sample received."""
        return self.probe.js[-1].stamp_ns if self.probe.js else 0

    def latency_ns(self, clause_id: str = "CMD-RESPONSE") -> int:
        """Command-to-effort latency allowed in this clock mode [ns]."""
        if self.mode == "lockstep":
            return int(self.tol(clause_id, "lockstep_latency_samples")) * self.period_ns
        return round(self.tol(clause_id, "realtime_latency_s") * NS)

    def call(self, srv_type: Any, name: str, request: Any, timeout: float = 5.0) -> Any:
        """Call a service; the response, or None after ``timeout`` s."""
        client = self.clients.create_client(srv_type, name)
        try:
            if not client.wait_for_service(timeout_sec=timeout):
                return None
            future = client.call_async(request)
            self.wait(future.done, timeout)
            return future.result() if future.done() else None
        finally:
            self.clients.destroy_client(client)

    # --- graph -------------------------------------------------------------------------------
    def endpoints(self, topic: str, publishers: bool) -> list[Any]:
        """Publishers (or subscriptions) of a topic of the driver's namespace."""
        full = _join(self.ns, topic)
        if publishers:
            return list(self.probe.get_publishers_info_by_topic(full))
        return list(self.probe.get_subscriptions_info_by_topic(full))

    def own(self, infos: list[Any]) -> list[Any]:
        """The endpoints that belong to the driver (any, for a read-only source)."""
        if self.read_only and not self.args.node_name_given:
            return [i for i in infos if not i.node_name.startswith(NODE_NAME)]
        return [i for i in infos if i.node_name == self.node_name and i.node_namespace == self.ns]

    def run(self) -> list[Result]:
        """Every clause, in the order the driver can be probed."""
        try:
            self._discover()
            self._observe()
            self._refuse_crowded()
            if not self.read_only:
                self._commands()
        except SuiteError as exc:
            self.notes.append(f"stopped early: {exc}")
        for clause in self.contract.clauses:
            # What was never reached because it does not apply is n/a, not "not run".
            not_here = (self.read_only and not clause.read_only_applicable) or (
                self.mode not in clause.modes
            )
            if clause.id not in self.results and not_here:
                self.runnable(clause.id)
        return finish_results(
            self.contract, self.results, "not run (the suite stopped early, see the notes)"
        )

    def _discover(self) -> None:
        a = self.args
        if self.runnable("IF-NODE"):
            found = self.wait(
                lambda: (self.node_name, self.ns) in self.probe.get_node_names_and_namespaces(),
                a.discovery_timeout,
            )
            seen = sorted(
                f"{ns.rstrip('/')}/{n}"
                for n, ns in self.probe.get_node_names_and_namespaces()
                if not n.startswith(NODE_NAME)
            )
            self.put(
                "IF-NODE",
                Verdict(found, f"{self.fqn} found" if found else f"{self.fqn} not among {seen}"),
            )
            if not found:
                raise SuiteError(f"no node {self.fqn} within {a.discovery_timeout:g} s")
        if not self.read_only:
            self._read_parameters()
            self._lifecycle_prepare()
        # Sensor publishers (their offers decide how the suite subscribes).
        self.wait(
            lambda: (
                bool(self.own(self.endpoints(itf.TOPIC_JOINT_STATES, True)))
                and bool(self.own(self.endpoints(itf.TOPIC_ROD_LOAD, True)))
            ),
            a.discovery_timeout,
        )
        self._check_sensor_topics()
        if not self.read_only:
            self._check_driver_topics()
        js_offers = [i.qos_profile for i in self.own(self.endpoints(itf.TOPIC_JOINT_STATES, True))]
        rod_offers = [i.qos_profile for i in self.own(self.endpoints(itf.TOPIC_ROD_LOAD, True))]
        if not self.read_only:
            # The command path first: a lockstep plant starts once it has a commander and
            # subscribers, and a realtime one's watchdog runs from its first sample.
            self.probe.cmd_pub = self.probe.create_publisher(
                ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
            )
            self.probe.set_policy(Policy(answer=True, force=0.0))
            if not self.wait(
                lambda: self.probe.cmd_pub.get_subscription_count() >= 1, a.discovery_timeout
            ):
                self.notes.append("the driver's command subscription never matched")
            status_offers = [
                i.qos_profile for i in self.own(self.endpoints(itf.TOPIC_PLANT_STATUS, True))
            ]
            diag_offers = [
                i.qos_profile for i in self.own(self.endpoints(itf.TOPIC_DIAGNOSTICS, True))
            ]
            clock_offers = [i.qos_profile for i in self.own(self.endpoints(itf.TOPIC_CLOCK, True))]
            self.probe.subscribe_status(
                _adapted(itf.STATUS_QOS, status_offers or [itf.STATUS_QOS]),
                _adapted(itf.DIAGNOSTICS_QOS, diag_offers or [itf.DIAGNOSTICS_QOS]),
                _adapted(itf.CLOCK_QOS, clock_offers) if clock_offers else None,
            )
        self.probe.subscribe_sensors(
            _adapted(itf.SENSOR_QOS, js_offers), _adapted(itf.SENSOR_QOS, rod_offers)
        )
        if not self.wait(lambda: len(self.probe.js) > 0, a.discovery_timeout):
            raise SuiteError(f"no sample on {_join(self.ns, itf.TOPIC_JOINT_STATES)}")
        self._decide_mode()
        if not self.read_only:
            self._clear_initial_fault()

    def _read_parameters(self) -> None:
        c = self.contract
        names = list(c.parameters_required) + list(c.parameters_optional)
        res = self.call(
            GetParameters, f"{self.fqn}/get_parameters", GetParameters.Request(names=names)
        )
        if not self.runnable("IF-PARAMETERS"):
            return
        if res is None:
            self.put("IF-PARAMETERS", Verdict(False, f"{self.fqn}/get_parameters not served"))
            return
        problems = []
        for name, value in zip(names, res.values, strict=False):
            want = _PARAM_TYPES[
                c.parameters_required.get(name) or c.parameters_optional.get(name, "double")
            ]
            if value.type == ParameterType.PARAMETER_NOT_SET:
                if name in c.parameters_required:
                    problems.append(f"{name} not declared")
                continue
            if value.type != want:
                problems.append(f"{name} has type {value.type}, not {want}")
                continue
            self.params[name] = parameter_value_to_python(value)
        if self.params.get("clock_mode", "realtime") not in CLOCK_MODES:
            problems.append(f"clock_mode {self.params['clock_mode']!r} not in {CLOCK_MODES}")
        for name in ("rate_hz", "force_limit", "command_timeout", "status_rate_hz"):
            if name in self.params and not self.params[name] > 0:
                problems.append(f"{name} = {self.params[name]} must be > 0")
        if "r" in self.params and "l" in self.params and not self.args.geometry:
            self.geometry = chk.Geometry(float(self.params["r"]), float(self.params["l"]))
        shown = {k: self.params[k] for k in c.parameters_required if k in self.params}
        self.put(
            "IF-PARAMETERS",
            Verdict(not problems, "; ".join(problems) or f"{shown}", {"parameters": self.params}),
        )

    def _lifecycle_prepare(self) -> None:
        """Bring the driver to active if it is not (noted in the report)."""
        state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
        if state is None:
            return
        self.initial_state = state.current_state.label
        if state.current_state.id == LcState.PRIMARY_STATE_UNCONFIGURED:
            self._transition(Transition.TRANSITION_CONFIGURE)
            self.notes.append("found unconfigured: configured it")

    def _transition(self, transition_id: int) -> Any:
        req = ChangeState.Request()
        req.transition.id = transition_id
        return self.call(ChangeState, f"{self.fqn}/change_state", req)

    def _check_sensor_topics(self) -> None:
        topics = self.contract.topics
        problems = []
        crowded = []
        qos: dict[str, Verdict] = {}
        for key, clause in (("joint_states", "QOS-JOINT-STATES"), ("rod_load", "QOS-ROD-LOAD")):
            spec = topics[key]
            name = resolve(spec["name"])
            pubs = self.endpoints(name, True)
            mine = self.own(pubs)
            full = _join(self.ns, name)
            if len(pubs) != 1 or len(mine) != 1:
                who = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs]
                problems.append(
                    f"{full}: publishers {who or 'none'} (want exactly one, the driver)"
                )
                if len(pubs) > 1:
                    crowded.append(f"{full}: {len(pubs)} publishers {who}")
            types = {i.topic_type for i in mine}
            if mine and types != {spec["type"]}:
                problems.append(f"{full}: type {sorted(types)}, not {spec['type']}")
            if mine:
                qos[clause] = _qos_verdict(
                    full, [i.qos_profile for i in mine], resolve(spec["qos"])
                )
        self.put(
            "IF-SENSOR-TOPICS",
            Verdict(not problems, "; ".join(problems) or "one publisher each, types as contracted"),
        )
        for clause in ("QOS-JOINT-STATES", "QOS-ROD-LOAD"):
            if self.runnable(clause):
                self.put(clause, qos.get(clause, Verdict(False, "no publisher to inspect")))
        self._refuse_crowded(crowded)

    def _refuse_crowded(self, crowded: list[str] | None = None) -> None:
        """Stop when a sensor topic has more than one publisher (also one discovered late).

        A second plant (or a replay) in the namespace: every sample clause would judge two
        interleaved streams, so nothing further is measured.
        """
        if crowded is None:
            crowded = []
            for key in ("joint_states", "rod_load"):
                full = _join(self.ns, resolve(self.contract.topics[key]["name"]))
                pubs = self.endpoints(resolve(self.contract.topics[key]["name"]), True)
                if len(pubs) > 1:
                    who = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs]
                    crowded.append(f"{full}: {len(pubs)} publishers {who}")
            if crowded:  # found after the interface check passed: it does not hold
                self.put(
                    "IF-SENSOR-TOPICS",
                    Verdict(False, f"{'; '.join(crowded)} (want exactly one, the driver)"),
                )
        if crowded:
            raise SuiteError(
                f"a second plant on this domain and namespace? {'; '.join(crowded)}: the samples "
                "would mix, no further clause is checked"
            )

    def _check_driver_topics(self) -> None:
        topics = self.contract.topics

        def own_typed(key: str, publishers: bool) -> tuple[list[Any], str | None]:
            spec = topics[key]
            name = resolve(spec["name"])
            mine = self.own(self.endpoints(name, publishers))
            full = _join(self.ns, name)
            role = "publish" if publishers else "subscribe to"
            if not mine:
                return mine, f"{self.fqn} does not {role} {full}"
            types = {i.topic_type for i in mine}
            if types != {spec["type"]}:
                return mine, f"{full}: type {sorted(types)}, not {spec['type']}"
            return mine, None

        if self.runnable("IF-COMMAND-TOPIC"):
            cmd, err = own_typed("actuator_command", False)
            self.put(
                "IF-COMMAND-TOPIC", Verdict(err is None, err or "subscribed, type as contracted")
            )
            if self.runnable("QOS-COMMAND"):
                self.put(
                    "QOS-COMMAND",
                    _qos_verdict(
                        _join(self.ns, itf.TOPIC_ACTUATOR_COMMAND),
                        [i.qos_profile for i in cmd],
                        itf.COMMAND_QOS,
                    ),
                )
            others = [
                i
                for i in self.endpoints(itf.TOPIC_ACTUATOR_COMMAND, True)
                if not i.node_name.startswith(NODE_NAME)
            ]
            if others:
                who = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in others})
                raise SuiteError(f"another node commands the driver ({who}): stop it first")
        if self.runnable("IF-STATUS-TOPICS"):
            st, err1 = own_typed("plant_status", True)
            dg, err2 = own_typed("diagnostics", True)
            errs = [e for e in (err1, err2) if e]
            self.put("IF-STATUS-TOPICS", Verdict(not errs, "; ".join(errs) or "both published"))
            if self.runnable("QOS-STATUS"):
                v1 = _qos_verdict(
                    _join(self.ns, itf.TOPIC_PLANT_STATUS),
                    [i.qos_profile for i in st],
                    itf.STATUS_QOS,
                )
                v2 = _qos_verdict(
                    itf.TOPIC_DIAGNOSTICS, [i.qos_profile for i in dg], itf.DIAGNOSTICS_QOS
                )
                self.put(
                    "QOS-STATUS",
                    Verdict(v1.ok and v2.ok, f"{v1.detail}; {v2.detail}"),
                )
        if self.runnable("IF-SERVICES"):
            served = dict(self.probe.get_service_names_and_types_by_node(self.node_name, self.ns))
            problems = []
            for spec in self.contract.services.values():
                name = (
                    _join(self.ns, resolve(spec["name"]))
                    if "name" in spec
                    else _join(self.fqn, spec["node_relative"])
                )
                if spec["type"] not in served.get(name, []):
                    problems.append(f"{name} ({spec['type']}) not served")
            self.put("IF-SERVICES", Verdict(not problems, "; ".join(problems) or "all served"))

    def _decide_mode(self) -> None:
        a = self.args
        if a.clock_mode != "auto":
            self.mode = a.clock_mode
            how = "given"
        elif "clock_mode" in self.params:
            self.mode = self.params["clock_mode"]
            how = "parameter clock_mode"
        elif self.read_only:
            # Wall-clock stamps are recent instants; simulated time starts at 0.
            self.mode = "realtime" if self.probe.js[0].stamp_ns > 1_000_000_000 * NS else "lockstep"
            how = "inferred from the stamps"
        else:
            self.mode = (
                "lockstep" if self.own(self.endpoints(itf.TOPIC_CLOCK, True)) else "realtime"
            )
            how = "inferred from /clock"
        self.notes.append(f"clock mode {self.mode} ({how})")
        if not self.read_only and self.runnable("IF-CLOCK"):
            clocks = self.own(self.endpoints(itf.TOPIC_CLOCK, True))
            if self.mode == "lockstep":
                types = {i.topic_type for i in clocks}
                ok = types == {self.contract.topics["clock"]["type"]}
                self.put(
                    "IF-CLOCK", Verdict(ok, f"/clock published, type {sorted(types) or 'none'}")
                )
            else:
                self.put(
                    "IF-CLOCK",
                    Verdict(
                        not clocks,
                        "no /clock (wall time)"
                        if not clocks
                        else "a realtime driver publishes /clock",
                    ),
                )

    def _clear_initial_fault(self) -> None:
        """A fault latched before the suite commanded (e.g. the watchdog at start) is cleared."""
        first = self.probe.js[0].stamp_ns
        st = self.fresh_status(first, timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res = self.call(
                ClearFault, _join(self.ns, itf.SERVICE_CLEAR_FAULT), ClearFault.Request()
            )
            self.notes.append(
                f"found fault {st.fault} ({st.fault_message!r}) latched before the suite "
                f"commanded: cleared it ({'ok' if res is not None and res.success else 'FAILED'})"
            )
        state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
        if state is not None and state.current_state.id == LcState.PRIMARY_STATE_INACTIVE:
            self._transition(Transition.TRANSITION_ACTIVATE)
            self.notes.append("found inactive: activated it")

    # --- the observation window ------------------------------------------------------------------
    def _observe(self) -> None:
        a = self.args
        start = self.mark()
        end = time.monotonic() + a.window
        min_samples = int(self.tol("DATA-LAYOUT", "min_samples"))
        if self.mode == "lockstep" and not self.read_only:
            # Plant time, not wall time, decides what the window holds: enough samples for the
            # status clause's statuses however slowly a loaded machine runs the round trip.
            per_status = float(self.param("rate_hz")) / float(self.param("status_rate_hz"))
            min_samples = max(min_samples, round(4 * per_status))
        last_n, last_change = 0, time.monotonic()
        while time.monotonic() < end or len(self.probe.js) - start.js < min_samples:
            n = len(self.probe.js)
            if n != last_n:
                last_n, last_change = n, time.monotonic()
            elif time.monotonic() - last_change > 1.0 + (a.window if self.read_only else 0):
                self.notes.append("samples stopped during the observation window")
                break
            if time.monotonic() > end + self.sample_timeout(min_samples):
                break
            time.sleep(0.01)
        stop = self.mark()
        js = self.probe.js[start.js : stop.js]
        lo, hi = (js[0].stamp_ns, js[-1].stamp_ns) if js else (0, -1)
        rods = [r for r in self.probe.rods if lo <= r.stamp_ns <= hi]
        self.window_js = js
        self.notes.append(
            f"observation window: {len(js)} samples over {(stop.t_ns - start.t_ns) / NS:.2f} s"
        )
        self._sensor_clauses(js, rods)
        if not self.read_only:
            statuses = [s for s in self.probe.status if lo <= s.stamp_ns <= hi]
            diags = [d for d in self.probe.diag if start.t_ns <= d.received_ns <= stop.t_ns]
            self._status_clauses(statuses, diags)

    def _sensor_clauses(self, js: list[JointRecord], rods: list[RodRecord]) -> None:
        joints = (itf.CRANK_JOINT, itf.PISTON_JOINT)
        if self.runnable("DATA-LAYOUT"):
            self.put(
                "DATA-LAYOUT",
                chk.layout(
                    js,
                    rods,
                    joints,
                    itf.ROD_LOAD_FRAME,
                    int(self.tol("DATA-LAYOUT", "min_samples")),
                ),
            )
        if not self.results["DATA-LAYOUT"].status.ok:
            for cid in (
                "DATA-RANGE",
                "DATA-KINEMATICS-POSITION",
                "DATA-KINEMATICS-VELOCITY",
                "STAMP-PAIRED",
                "STAMP-MONOTONIC",
                "STAMP-PERIOD",
                "STAMP-CLOCK",
                "TIME-RATE",
                "TIME-JITTER",
            ):
                self.runnable(cid)
            return
        self.piston_i = js[0].names.index(itf.PISTON_JOINT)
        arr = chk.joint_arrays(js, joints)
        g = self.geometry
        if self.runnable("DATA-RANGE"):
            self.put(
                "DATA-RANGE",
                chk.value_ranges(
                    arr,
                    rods,
                    g,
                    float(self.param("max_speed")),
                    float(self.param("force_limit")),
                    self.tol("DATA-RANGE", "x_p_margin_m"),
                    self.tol("DATA-RANGE", "rod_load_max_n"),
                ),
            )
        if self.runnable("DATA-KINEMATICS-POSITION"):
            self.put(
                "DATA-KINEMATICS-POSITION",
                chk.kinematics_position(arr, g, self.tol("DATA-KINEMATICS-POSITION", "abs_m")),
            )
        if self.runnable("DATA-KINEMATICS-VELOCITY"):
            self.put(
                "DATA-KINEMATICS-VELOCITY",
                chk.kinematics_velocity(
                    arr,
                    g,
                    self.tol("DATA-KINEMATICS-VELOCITY", "abs_m_s"),
                    self.tol("DATA-KINEMATICS-VELOCITY", "rel"),
                ),
            )
        js_st = [m.stamp_ns for m in js]
        rod_st = [w.stamp_ns for w in rods]
        if self.runnable("STAMP-PAIRED"):
            self.put("STAMP-PAIRED", chk.stamps_paired(js_st, rod_st))
        if self.runnable("STAMP-MONOTONIC"):
            self.put(
                "STAMP-MONOTONIC",
                chk.stamps_monotonic({itf.TOPIC_JOINT_STATES: js_st, itf.TOPIC_ROD_LOAD: rod_st}),
            )
        if self.runnable("STAMP-PERIOD"):
            key = "lockstep_abs_s" if self.mode == "lockstep" else "realtime_abs_s"
            self.put(
                "STAMP-PERIOD",
                chk.stamp_period(js_st, self.period_ns, round(self.tol("STAMP-PERIOD", key) * NS)),
            )
        if self.runnable("STAMP-CLOCK"):
            if self.mode == "lockstep":
                clocks = None if self.read_only else list(self.probe.clock)
                self.put("STAMP-CLOCK", chk.stamp_clock_lockstep(js_st, clocks, self.period_ns))
            else:
                self.put(
                    "STAMP-CLOCK",
                    chk.stamp_clock_realtime(
                        js_st,
                        [m.source_ns for m in js],
                        self.tol("STAMP-CLOCK", "latency_max_s"),
                        self.tol("STAMP-CLOCK", "offset_spread_fraction_of_timeout")
                        * float(self.param("command_timeout")),
                        live=not self.read_only,
                    ),
                )
        src = [m.source_ns for m in js]
        rate = float(self.param("rate_hz"))
        if self.runnable("TIME-RATE"):
            self.put("TIME-RATE", chk.publication_rate(src, rate, self.tol("TIME-RATE", "rel")))
        if self.runnable("TIME-JITTER"):
            self.put(
                "TIME-JITTER",
                chk.publication_jitter(
                    src,
                    rate,
                    self.tol("TIME-JITTER", "p99_s"),
                    self.tol("TIME-JITTER", "max_fraction_of_timeout")
                    * float(self.param("command_timeout")),
                ),
            )

    def _status_clauses(self, statuses: list[StatusRecord], diags: list[DiagRecord]) -> None:
        if self.runnable("STATUS-PLANT"):
            v = chk.status_period(
                [s.stamp_ns for s in statuses],
                float(self.param("status_rate_hz")),
                self.tol("STATUS-PLANT", "period_rel"),
            )
            problems = [] if v.ok else [v.detail]
            for s in statuses:
                if s.lifecycle_state != LcState.PRIMARY_STATE_ACTIVE:
                    problems.append(f"lifecycle_state {s.lifecycle_state} while active")
                if s.fault != PlantStatus.FAULT_NONE:
                    problems.append(f"fault {s.fault} ({s.fault_message!r}) without cause")
                if "clock_mode" in self.params and s.clock_mode != self.params["clock_mode"]:
                    problems.append(f"clock_mode {s.clock_mode!r} != parameter")
                if "force_limit" in self.params and s.force_limit != self.params["force_limit"]:
                    problems.append(f"force_limit {s.force_limit} != parameter")
                if "rate_hz" in self.params and s.nominal_rate != self.params["rate_hz"]:
                    problems.append(f"nominal_rate {s.nominal_rate} != parameter rate_hz")
                if problems:
                    break
            dec = chk.monotonic_counters([s.counters for s in statuses])
            if dec:
                problems.append(f"counters decreased: {dec}")
            self.put(
                "STATUS-PLANT",
                Verdict(not problems, "; ".join(problems) or f"{v.detail}, consistent", v.values),
            )
        if self.runnable("STATUS-DIAGNOSTICS"):
            problems = []
            if not diags:
                problems.append(
                    f"no DiagnosticStatus named '{self.fqn}: ...' on /diagnostics in the window "
                    f"({self.probe.other_diag} other statuses seen)"
                )
            else:
                missing = [k for k in self.contract.diagnostics_keys if k not in diags[-1].values]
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
            self.put("STATUS-DIAGNOSTICS", Verdict(not problems, "; ".join(problems) or detail))

    # --- the command phases --------------------------------------------------------------------
    def _commands(self) -> None:
        limit = float(self.param("force_limit"))
        self.force = self.tol("CMD-RESPONSE", "fraction_of_limit") * limit
        self.force_tol = self.tol("CMD-RESPONSE", "force_abs_n")
        self.theta_start = self._theta_now()
        self.probe.end_window()
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            # Reported by STATUS-PLANT already; cleared so that it does not hide the rest.
            res, _ = self._clear()
            self.notes.append(
                f"fault {st.fault} ({st.fault_message!r}) latched during the observation window "
                f"cleared before the command phases ({'ok' if res and res.success else 'FAILED'})"
            )
        self._cmd_response()
        self._lc_state()
        self._cmd_hold()
        self._cmd_clamp(limit)
        self._cmd_nonfinite()
        self._cmd_stale()
        self._srv_reset()
        self._cmd_watchdog()
        self._fault_latched()
        self._srv_clear_fault()
        self._cmd_watchdog_fresh()
        self._lifecycle()
        self.switch(Policy(answer=True, force=0.0))
        self.wait_samples(self.mark(), 20)
        res = self.call(
            ResetPlant,
            _join(self.ns, itf.SERVICE_RESET),
            ResetPlant.Request(theta0=self.theta_start, theta_dot0=0.0),
        )
        if res is not None and res.success:
            self.notes.append(f"left the driver at theta = {self.theta_start:.4f} rad, at rest")
        self.notes.append(self._lag_note())

    def _lag_note(self) -> str:
        """How promptly the suite answered (its own load, not the driver's)."""
        src = {r.stamp_ns: r.source_ns for r in self.probe.js}
        lags = [
            (a.sent_wall_ns - src[a.sample_stamp_ns]) / NS
            for a in self.probe.answers
            if a.sample_stamp_ns in src
        ]
        if not lags:
            return "no answers sent"
        arr = np.asarray(lags)
        text = (
            f"suite answer lag (sample sent -> answer sent) p50 {np.percentile(arr, 50) * 1e3:.2f}"
            f" ms, p99 {np.percentile(arr, 99) * 1e3:.2f} ms, max {arr.max() * 1e3:.1f} ms over "
            f"{len(arr)} answers"
        )
        if self.mode == "realtime" and arr.max() > 0.5 * float(self.param("command_timeout")):
            text += (
                " - WARNING: beyond half the command timeout, so failures of the timing, "
                "watchdog and status clauses may be this machine's load rather than the driver"
            )
        return text

    def _theta_now(self) -> float:
        rec = self.probe.js[-1]
        if itf.CRANK_JOINT not in rec.names:
            return 0.0
        return rec.position[rec.names.index(itf.CRANK_JOINT)]

    def _counters_between(
        self, before: StatusRecord | None, last: Answer | None
    ) -> dict[str, int] | None:
        """Counter increments from ``before`` to a status published after ``last`` arrived."""
        if before is None or last is None:
            return None
        after = self.fresh_status(self.answer_time(last) + 20 * self.period_ns)
        if after is None:
            return None
        return {k: after.counters[k] - before.counters[k] for k in before.counters}

    def _hold(
        self, force: float, samples: int, expected: float | None = None, **policy: Any
    ) -> tuple[Verdict, Mark]:
        """Answer ``force`` for ``samples`` samples; judge whether ``expected`` is applied."""
        m = self.switch(Policy(answer=True, force=force, **policy))
        latency = self.latency_ns()
        n = samples + max(1, latency // self.period_ns)
        if not self.wait_samples(m, n):
            return Verdict(False, f"only {len(self.probe.js) - m.js} of {n} samples came"), m
        end = self.mark()
        times, efforts = self.arrays(m, end)
        v = chk.applied_within(
            times,
            efforts,
            [self.answer_time(a) for a in self.answers(m, end)],
            force if expected is None else expected,
            latency,
            self.force_tol,
        )
        return v, m

    def _applied_since(self, m: Mark, what: str, samples: int = 30) -> Verdict:
        """Whether the answers sent since ``m`` (``self.force``) are applied and held over
        ``samples`` samples after the allowed latency."""
        latency = self.latency_ns()
        self.wait_samples(m, samples + max(1, latency // self.period_ns))
        end = self.mark()
        times, efforts = self.arrays(m, end)
        return chk.applied_within(
            times,
            efforts,
            [self.answer_time(a) for a in self.answers(m, end)],
            self.force,
            latency,
            self.force_tol,
            what=what,
        )

    def _count_check(
        self, problems: list[str], inc: dict[str, int] | None, key: str, sent: int, late: int
    ) -> str:
        """Judge one counter increment: ``sent`` counted, plus up to ``late`` of the suite's own
        answers that a realtime driver rightly rejected as stale."""
        if inc is None:
            return f"{key} not checked (no plant_status)"
        got = inc[key]
        note = f"{key} +{got} for {sent} sent"
        if late:
            note += f" (+ up to {late} of the suite's own late answers)"
        if not sent <= got <= sent + late:
            problems.append(note)
        return note

    def _cmd_response(self) -> None:
        if not self.runnable("CMD-RESPONSE"):
            return
        v, _ = self._hold(self.force, int(self.tol("CMD-RESPONSE", "hold_samples")))
        self.put("CMD-RESPONSE", v)

    def _lc_state(self) -> None:
        if not self.runnable("LC-STATE"):
            return
        res = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
        if res is None:
            self.put("LC-STATE", Verdict(False, "get_state not answered"))
            return
        s = res.current_state
        ok = s.id == LcState.PRIMARY_STATE_ACTIVE and s.label == "active"
        self.put("LC-STATE", Verdict(ok, f"state {s.id} {s.label!r} while commands are applied"))

    def _cmd_hold(self) -> None:
        if not self.runnable("CMD-HOLD"):
            return
        every = int(self.tol("CMD-HOLD", "every"))
        v, _ = self._hold(-self.force, int(self.tol("CMD-HOLD", "samples")), every=every)
        self.put(
            "CMD-HOLD", Verdict(v.ok, f"one command per {every} samples: {v.detail}", v.values)
        )

    def _cmd_clamp(self, limit: float) -> None:
        if not self.runnable("CMD-CLAMP"):
            return
        n = int(self.tol("CMD-CLAMP", "samples"))
        before = self.last_status()
        v_hi, m_hi = self._hold(2.0 * limit, n, expected=limit)
        v_lo, _ = self._hold(-2.0 * limit, n, expected=-limit)
        back = self.switch(Policy(answer=True, force=self.force))
        sent = self.answers(m_hi, back)
        problems = [v.detail for v in (v_hi, v_lo) if not v.ok]
        inc = self._counters_between(before, sent[-1] if sent else None)
        note = self._count_check(problems, inc, "commands_clamped", len(sent), self.late(sent))
        # The late ones are rejected before they are clamped: allow for them downwards.
        if inc is not None and self.late(sent):
            problems = [p for p in problems if not p.startswith("commands_clamped")]
            if not len(sent) - self.late(sent) <= inc["commands_clamped"] <= len(sent):
                problems.append(note)
        self.put(
            "CMD-CLAMP",
            Verdict(
                not problems,
                "; ".join(problems) or f"+-{2 * limit:g} N applied as +-{limit:g} N; {note}",
            ),
        )

    def _cmd_nonfinite(self) -> None:
        if not self.runnable("CMD-NONFINITE"):
            return
        before = self.last_status()
        bad = [math.nan, math.inf, -math.inf]
        v, m = self._hold(self.force, int(self.tol("CMD-NONFINITE", "samples")), queue=list(bad))
        times, efforts = self.arrays(m)
        ans = self.answers(m)
        problems = [] if v.ok else [v.detail]
        held = efforts[times > self.answer_time(ans[0])] if ans else efforts[:0]
        if np.any(np.abs(held - self.force) > self.force_tol):
            seen = sorted({float(e) for e in held})
            problems.append(f"the held force did not stay through them (efforts seen {seen})")
        inc = self._counters_between(before, ans[-1] if ans else None)
        note = self._count_check(
            problems, inc, "commands_rejected", len(bad), self.late(self.answers(m))
        )
        st = self.last_status()
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            problems.append(f"a fault was latched: {st.fault_message!r}")
        self.put(
            "CMD-NONFINITE",
            Verdict(
                not problems,
                "; ".join(problems) or f"NaN, +inf, -inf rejected, {self.force:g} N held; {note}",
            ),
        )

    def _cmd_stale(self) -> None:
        if not self.runnable("CMD-STALE"):
            return
        before = self.last_status()
        k = int(self.tol("CMD-STALE", "commands"))
        old = round(2 * float(self.param("command_timeout")) * NS)
        v, m = self._hold(
            self.force,
            int(self.tol("CMD-STALE", "samples")),
            stale_left=k,
            stale_force=-self.force,
            stale_old_ns=old,
        )
        problems = [] if v.ok else [v.detail.replace("not held", "changed by a stale command")]
        ans = self.answers(m)
        inc = self._counters_between(before, ans[-1] if ans else None)
        note = self._count_check(
            problems, inc, "commands_rejected", 2 * k, self.late(self.answers(m))
        )
        self.put(
            "CMD-STALE",
            Verdict(
                not problems,
                "; ".join(problems)
                or f"{k} answering a future sample and {k} one {old / NS:g} s old ignored; {note}",
            ),
        )

    def _srv_reset(self) -> None:
        if not self.runnable("SRV-RESET"):
            return
        name = _join(self.ns, itf.SERVICE_RESET)
        # The start angle (near rest: small accelerations, so the first sample after the reset
        # shows theta_dot0) one or more turns away from where the crank is now (unwrapped
        # angles), so that the jump is unmistakable.
        turns = round((self._theta_now() - self.theta_start) / math.tau) + 1
        target = self.theta_start + turns * math.tau
        m = self.mark()
        t_call = time.time_ns()
        res = self.call(ResetPlant, name, ResetPlant.Request(theta0=target, theta_dot0=0.0))
        t_resp = time.time_ns()
        problems = []
        if res is None or not res.success:
            problems.append(f"reset refused or unanswered: {getattr(res, 'message', None)!r}")
        else:
            # The samples sent between the call and shortly after the answer (DDS send instants,
            # so samples still queued at the suite do not count as "after the reset").
            horizon = t_resp + int(self.tol("SRV-RESET", "samples")) * self.period_ns
            self.wait(lambda: self.probe.js[-1].source_ns > horizon, self.sample_timeout(100))
            ic = self.probe.js[-1].names.index(itf.CRANK_JOINT)
            recs = [r for r in self.probe.js[m.js :] if t_call < r.source_ns <= horizon]
            dist = [abs(r.position[ic] - target) for r in recs]
            tol = self.tol("SRV-RESET", "theta_abs_rad")
            near = [r for r, d in zip(recs, dist, strict=True) if d <= tol]
            if not near:
                closest = f"{min(dist):.4g}" if dist else "none"
                problems.append(
                    f"no sample within {tol} rad of theta0 = {target:.4f} rad after the reset "
                    f"(closest {closest} rad, {len(recs)} samples)"
                )
            else:
                # The first sample after the jump is one step after the reset.
                w = near[0].velocity[ic]
                if abs(w) > self.tol("SRV-RESET", "theta_dot_abs_rad_s"):
                    problems.append(f"theta_dot = {w:.3g} rad/s right after a reset to 0 rad/s")
        bad = self.call(ResetPlant, name, ResetPlant.Request(theta0=math.nan, theta_dot0=0.0))
        if bad is None or bad.success:
            problems.append("a reset to theta0 = NaN was accepted")
        back = self.call(
            ResetPlant, name, ResetPlant.Request(theta0=self.theta_start, theta_dot0=0.0)
        )
        if back is None or not back.success:
            problems.append("the reset back to the start angle failed")
        refused = bad.message if bad is not None else ""
        self.put(
            "SRV-RESET",
            Verdict(
                not problems,
                "; ".join(problems)
                or f"jumped to theta0 = {target:.4f} rad at rest; NaN refused: {refused!r}",
            ),
        )

    def _cmd_watchdog(self) -> None:
        if not self.runnable("CMD-WATCHDOG"):
            return
        self.switch(Policy(answer=True, force=self.force))
        self.wait_samples(self.mark(), 10)
        m = self.switch(Policy(answer=False))
        last = self.probe.answers[-1]
        lockstep = self.mode == "lockstep"
        timeout = float(self.param("lockstep_wait_timeout" if lockstep else "command_timeout"))
        if lockstep:
            early = self.tol("CMD-WATCHDOG", "lockstep_early_s")
            margin = self.tol("CMD-WATCHDOG", "lockstep_margin_s")
            what = "lockstep, no answer (lockstep_wait_timeout)"
        else:
            early, margin = 5e-4, self.tol("CMD-WATCHDOG", "realtime_margin_s")
            what = "commands stopped (command_timeout)"
        # Wall clock on both sides: the command's send instant, the zero-force sample's.
        zero = self.wait_effort(
            m, last.sent_wall_ns, 0.0, timeout + margin + 1.0, key=lambda r: r.source_ns
        )
        delay = None if zero is None else (zero.source_ns - last.sent_wall_ns) / NS
        v = chk.watchdog_delay(delay, timeout, early, margin, what)
        problems = [] if v.ok else [v.detail]
        st = self.fresh_status(zero.stamp_ns, timeout=3.0) if zero else self.last_status()
        if st is None:
            problems.append("no plant_status reports the fault")
        elif st.fault != FAULT_COMMAND_TIMEOUT:
            problems.append(f"plant_status fault = {st.fault}, not COMMAND_TIMEOUT")
        self.put(
            "CMD-WATCHDOG",
            Verdict(
                not problems,
                "; ".join(problems) or f"{v.detail}; fault COMMAND_TIMEOUT latched",
                v.values,
            ),
        )

    def _timeout_latched(self, clause_id: str) -> bool:
        """Whether the watchdog phase left a COMMAND_TIMEOUT latched; if not, ``clause_id`` is
        blocked (there is no fault to test it with)."""
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault == FAULT_COMMAND_TIMEOUT:
            return True
        self.put(clause_id, Status.BLOCKED, "no COMMAND_TIMEOUT fault latched (CMD-WATCHDOG)")
        return False

    def _ensure_clear(self, before: str) -> None:
        """Clear a fault an earlier phase left latched, so that ``before`` starts clean."""
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res, m = self._clear()
            self.wait_samples(m, 10)
            ok = res is not None and res.success
            self.notes.append(
                f"cleared fault {st.fault} before {before} ({'ok' if ok else 'FAILED'})"
            )

    def _fault_latched(self) -> None:
        m = self.switch(Policy(answer=True, force=self.force))
        if not self.runnable("FAULT-LATCHED") or not self._timeout_latched("FAULT-LATCHED"):
            return
        n = int(self.tol("FAULT-LATCHED", "samples"))
        self.wait_samples(m, n)
        _, efforts = self.arrays(m)
        wrong = int(np.count_nonzero(np.abs(efforts) > self.force_tol))
        problems = []
        if wrong:
            problems.append(f"{wrong} of {len(efforts)} samples applied a force, fault latched")
        sts = [s for s in self.probe.status if s.received_ns >= m.t_ns]
        if not sts or any(s.fault != FAULT_COMMAND_TIMEOUT or not s.fault_message for s in sts):
            problems.append("plant_status did not keep reporting the fault with a message")
        diags = [d for d in self.probe.diag if d.received_ns >= m.t_ns]
        if not diags or any(d.level != 2 for d in diags):
            levels = sorted({d.level for d in diags})
            problems.append(f"/diagnostics levels {levels} with a fault (want ERROR = 2)")
        self.put(
            "FAULT-LATCHED",
            Verdict(
                not problems,
                "; ".join(problems)
                or f"{len(efforts)} samples at 0 N despite {self.force:g} N commands; "
                f"plant_status and /diagnostics (ERROR) report it",
            ),
        )

    def _clear(self) -> tuple[Any, Mark]:
        res = self.call(ClearFault, _join(self.ns, itf.SERVICE_CLEAR_FAULT), ClearFault.Request())
        return res, self.mark()

    def _srv_clear_fault(self) -> None:
        if not self.runnable("SRV-CLEAR-FAULT") or not self._timeout_latched("SRV-CLEAR-FAULT"):
            return
        res, m = self._clear()
        if res is None:
            self.put("SRV-CLEAR-FAULT", Verdict(False, "clear_fault not answered"))
            return
        if self.mode == "lockstep":
            # Faulted, the plant ran on without waiting: an answer sent around the clear may
            # answer a sample it had already left. Judge from two steps after the clear on.
            self.wait_samples(m, 2)
            m = self.mark()
        problems = []
        if not res.success or res.cleared_fault != FAULT_COMMAND_TIMEOUT:
            problems.append(f"response success={res.success} cleared_fault={res.cleared_fault}")
        v = self._applied_since(m, "after clearing, the force")
        if not v.ok:
            problems.append(v.detail)
        again, _ = self._clear()
        if again is None or not again.success or again.cleared_fault != PlantStatus.FAULT_NONE:
            problems.append("a second clear_fault did not report FAULT_NONE")
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            problems.append(f"plant_status still reports fault {st.fault}")
        second = again.message if again is not None else ""
        self.put(
            "SRV-CLEAR-FAULT",
            Verdict(
                not problems,
                "; ".join(problems)
                or f"cleared COMMAND_TIMEOUT ({res.message!r}); {v.detail}; a second call: "
                f"{second!r}",
            ),
        )

    def _cmd_watchdog_fresh(self) -> None:
        self._ensure_clear("CMD-WATCHDOG-FRESH")
        if not self.runnable("CMD-WATCHDOG-FRESH"):
            return
        self.switch(Policy(answer=True, force=self.force))
        self.wait_samples(self.mark(), 10)
        m = self.switch(Policy(answer=True, force=math.nan))
        valid = [a for a in self.probe.answers[: m.answers] if math.isfinite(a.force)][-1]
        timeout = float(self.param("command_timeout"))
        if self.mode == "lockstep":
            margin = self.tol("CMD-WATCHDOG-FRESH", "lockstep_margin_samples") * self.period_ns / NS
        else:
            margin = self.tol("CMD-WATCHDOG-FRESH", "realtime_margin_s")
        ref = self.answer_time(valid)
        if self.mode == "lockstep":  # plant time: as many samples as the timeout spans
            wait_s = self.sample_timeout(round(timeout * float(self.param("rate_hz"))))
        else:
            wait_s = timeout + margin + 1.0
        zero = self.wait_effort(m, ref, 0.0, wait_s)
        delay = None if zero is None else (self.sample_time(zero) - ref) / NS
        v = chk.watchdog_delay(
            delay, timeout, 5e-4, margin, "answered only with NaN (command_timeout)"
        )
        problems = [] if v.ok else [v.detail]
        if zero is not None:
            st = self.fresh_status(zero.stamp_ns, timeout=3.0)
            if st is None or st.fault != FAULT_COMMAND_TIMEOUT:
                problems.append("plant_status does not report COMMAND_TIMEOUT")
        # Back to actuation for the lifecycle phases.
        self.switch(Policy(answer=True, force=self.force))
        if zero is not None:
            res, m2 = self._clear()
            self.wait_samples(m2, 20)
            if res is None or not res.success:
                problems.append("could not clear the fault afterwards")
        self.put(
            "CMD-WATCHDOG-FRESH", Verdict(not problems, "; ".join(problems) or v.detail, v.values)
        )

    def _lifecycle(self) -> None:
        self._ensure_clear("LC-INACTIVE")
        if self.runnable("LC-INACTIVE"):
            self.wait_samples(self.switch(Policy(answer=True, force=self.force)), 10)
            res = self._transition(Transition.TRANSITION_DEACTIVATE)
            t_resp = time.time_ns()
            m = self.mark()
            problems = []
            if res is None or not res.success:
                problems.append("deactivate refused or unanswered")
            state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
            if state is None or state.current_state.id != LcState.PRIMARY_STATE_INACTIVE:
                problems.append(f"get_state: {getattr(state, 'current_state', None)}")
            n = int(self.tol("LC-INACTIVE", "samples"))
            if not self.wait_samples(m, n):
                problems.append("samples stopped while inactive")
            after = [r for r in self.probe.js[m.js :] if r.source_ns > t_resp]
            wrong = sum(1 for r in after if abs(self.effort(r)) > self.force_tol)
            if wrong or not after:
                problems.append(f"{wrong} of {len(after)} samples applied a force while inactive")
            st = self.fresh_status(self.latest_stamp(), timeout=3.0)
            if st is not None and st.lifecycle_state != LcState.PRIMARY_STATE_INACTIVE:
                problems.append(f"plant_status lifecycle_state {st.lifecycle_state}")
            diags = [d for d in self.probe.diag if d.stamp_ns > (st.stamp_ns if st else 0) - 1]
            if diags and diags[-1].level != 1:
                problems.append(f"/diagnostics level {diags[-1].level} while inactive (want WARN)")
            self.put(
                "LC-INACTIVE",
                Verdict(
                    not problems,
                    "; ".join(problems)
                    or f"inactive: {len(after)} samples published, all 0 N despite "
                    f"{self.force:g} N commands",
                ),
            )
        if self.runnable("LC-ACTIVE"):
            res = self._transition(Transition.TRANSITION_ACTIVATE)
            m = self.mark()
            problems = []
            if res is None or not res.success:
                problems.append("activate refused or unanswered")
            state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
            if state is None or state.current_state.id != LcState.PRIMARY_STATE_ACTIVE:
                problems.append(f"get_state: {getattr(state, 'current_state', None)}")
            v = self._applied_since(m, "once active, the force")
            if not v.ok:
                problems.append(v.detail)
            self.put("LC-ACTIVE", Verdict(not problems, "; ".join(problems) or v.detail))
        elif "LC-INACTIVE" in self.results and self.results["LC-INACTIVE"].status is Status.FAIL:
            self._transition(Transition.TRANSITION_ACTIVATE)

    def dump(self, path: Path) -> None:
        """Every observation as JSON, for a closer look at a failed clause."""
        p = self.probe
        doc = {
            "joint_states": [dataclasses.asdict(r) for r in p.js],
            "rod_load": [dataclasses.asdict(r) for r in p.rods],
            "answers": [dataclasses.asdict(a) for a in p.answers],
            "plant_status": [dataclasses.asdict(s) for s in p.status],
            "diagnostics": [dataclasses.asdict(d) for d in p.diag],
        }
        path.write_text(json.dumps(doc, default=str), encoding="utf-8")

    def header(self) -> dict[str, Any]:
        """What the report says about the run."""
        return {
            "driver": self.fqn if not self.read_only else f"{self.ns} (read-only source)",
            "clock mode": self.mode,
            "contract": str(self.contract.path),
            "geometry": f"r = {self.geometry.r} m, l = {self.geometry.l} m",
            "parameters": {k: v for k, v in self.params.items()},
            "notes": "; ".join(self.notes),
        }


def _qos_verdict(topic: str, offers: list[QoSProfile], want: QoSProfile) -> Verdict:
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


def _parse_set(items: list[str]) -> dict[str, float]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise ContractError(f"--set {item!r}: expected CLAUSE.key=value")
        out[key] = float(value)
    return out


def build_parser() -> argparse.ArgumentParser:
    """The command line of ``slidercrank-conformance``."""
    p = ArgumentParser(
        prog="slidercrank-conformance",
        description="Check a running plant (emulator, replay, rig driver) against the contract.",
    )
    p.add_argument("--namespace", default=itf.DEFAULT_NAMESPACE, help="driver namespace")
    p.add_argument("--node-name", default=None, help=f"driver node name ({itf.PLANT_NODE_NAME})")
    p.add_argument(
        "--read-only",
        action="store_true",
        help="a source that takes no commands (bag replay): sensor clauses only",
    )
    p.add_argument(
        "--window",
        type=number(0.0, 3600.0, min_inclusive=False, unit="s"),
        default=3.0,
        help="observation window [s]",
    )
    p.add_argument("--json", type=Path, default=None, help="write the report as JSON here")
    p.add_argument("--contract", type=Path, default=DEFAULT_CONTRACT, help="contract YAML")
    p.add_argument("--clock-mode", choices=("auto", *CLOCK_MODES), default="auto")
    p.add_argument(
        "--geometry",
        type=number(0.0, 10.0, min_inclusive=False, unit="m"),
        nargs=2,
        metavar=("R", "L"),
        help="crank radius and rod length [m] (default: the driver's r, l or Table 1)",
    )
    p.add_argument(
        "--discovery-timeout",
        type=number(0.0, 3600.0, min_inclusive=False, unit="s"),
        default=20.0,
        help="[s]",
    )
    p.add_argument(
        "--dump",
        type=Path,
        default=None,
        help="write every observation (samples, commands sent, statuses) to this JSON file",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="CLAUSE.key=value",
        help="override a tolerance of the contract (repeatable)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-conformance``."""
    args = build_parser().parse_args(argv)
    args.node_name_given = args.node_name is not None
    if args.node_name is None:
        args.node_name = itf.PLANT_NODE_NAME
    prog = "slidercrank-conformance"
    try:
        if args.geometry and not args.geometry[0] < args.geometry[1]:
            raise UsageError(
                f"--geometry {args.geometry[0]:g} {args.geometry[1]:g}: the crank radius R "
                "must be shorter than the rod L"
            )
        for arg, path in (("--json", args.json), ("--dump", args.dump)):
            if path is not None:
                output_dir(path.parent, arg)
                if path.is_dir():
                    raise UsageError(f"{arg} '{path}': is a directory, a file name is expected")
        existing_path(args.contract, "--contract", kind="file")
        contract = load_contract(args.contract, _parse_set(args.set))
        check_domain_env()
    except (ContractError, ValueError) as exc:  # UsageError is a ValueError
        return fail(prog, exc)
    apply_isolation_defaults()
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    suite = None
    try:
        suite = Suite(args, contract)
        results = suite.run()
        header = suite.header()
        if args.dump is not None:
            suite.dump(args.dump)
    finally:
        if suite is not None:
            suite.close()
        rclpy.try_shutdown()
    print(format_report(results, header), flush=True)
    if args.json is not None:
        args.json.write_text(report_json(results, header), encoding="utf-8")
    return exit_code(results)


if __name__ == "__main__":
    sys.exit(main())
