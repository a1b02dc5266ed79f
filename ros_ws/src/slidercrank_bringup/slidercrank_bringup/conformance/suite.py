"""The conformance run against one driver: the :class:`Suite`, its phases and its helpers.

The procedure (:meth:`Suite.run`) is the order the driver can be probed in: discovery and
parameters, the observation window, the command phases. At each clause it calls
:meth:`Suite.check`, which gates the clause on the contract (:func:`.registry.gate`) and runs the
clause's registered check; between them it does what the checks need (subscribing, clearing a
fault an earlier phase left latched, switching the answering policy).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from lifecycle_msgs.msg import State as LcState
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import Answer, JointRecord, Verdict
from slidercrank_bringup.conformance.contract import (
    Contract,
    Result,
    Status,
    finish_results,
    resolve,
)
from slidercrank_bringup.conformance.probe import (
    NODE_NAME,
    DiagRecord,
    Mark,
    Policy,
    Probe,
    StatusRecord,
)
from slidercrank_bringup.conformance.registry import BlockedError, family_ids, run_check
from slidercrank_interface import interface as itf
from slidercrank_interface.qos import adapted_request
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_model.params import PlantParams
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant

CLIENT_NODE_NAME = "slidercrank_conformance_clients"
NS = chk.NS
POLL_S = 0.005
GIVE_UP_WALL_S = 120.0
"""Wall time past its awake give-up after which the observation window ends however starved the
suite was (it then says so; the shortfall is judged by :func:`chk.shortfall_is_the_suites`)."""
FAULT_COMMAND_TIMEOUT = PlantStatus.FAULT_COMMAND_TIMEOUT


class SuiteError(RuntimeError):
    """The suite cannot go on (the driver vanished, discovery timed out ...)."""


def join(namespace: str, name: str) -> str:
    """Fully qualified name of ``name`` (relative names resolve in ``namespace``)."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def adapted(profile: QoSProfile, offers: list[QoSProfile]) -> QoSProfile:
    """A subscription for ``profile``'s topic that matches every offer, never more durable than
    ``profile`` (the sensor samples are read live)."""
    return adapted_request(offers, profile.depth, profile.durability)


def _send_instant(rec: JointRecord) -> int:
    return rec.source_ns


class Suite:
    """One conformance run against one driver (see the module docstring)."""

    def __init__(self, args: argparse.Namespace, contract: Contract) -> None:
        self.args = args
        self.contract = contract
        self.read_only: bool = args.read_only
        self.ns = args.namespace if args.namespace.startswith("/") else "/" + args.namespace
        self.node_name = args.node_name
        self.fqn = join(self.ns, self.node_name)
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
        # What one check finds and a later one (or the procedure) uses.
        self.param_response: Any = None
        self.crowded: list[str] = []
        self.window_rods: list[chk.RodRecord] = []
        self.window_arr: chk.JointArrays | None = None
        self.window_statuses: list[StatusRecord] = []
        self.window_diags: list[DiagRecord] = []
        self.window_watch = chk.WindowWatch(time.monotonic())
        self.window_driver_silent = False
        self.window_span_ns = (0, -1)
        self.fault_mark: Mark | None = None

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
    def check(self, clause_id: str) -> Result:
        """Run the registered check of ``clause_id`` unless the contract says it does not apply or
        is blocked now; record and return the result."""
        result = run_check(
            self.contract.clause(clause_id),
            self,
            self.results,
            read_only=self.read_only,
            mode=self.mode,
        )
        self.results[clause_id] = result
        return result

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

    def mark_after(self, t_wall_ns: int) -> Mark:
        """The mark once a sample the driver sent after ``t_wall_ns`` (wall clock; its DDS send
        instant) has come: the samples still queued at the suite at that instant lie before it."""
        self.wait(
            lambda: bool(self.probe.js) and self.probe.js[-1].source_ns > t_wall_ns,
            self.sample_timeout(100),
        )
        return self.mark()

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
        full = join(self.ns, topic)
        if publishers:
            return list(self.probe.get_publishers_info_by_topic(full))
        return list(self.probe.get_subscriptions_info_by_topic(full))

    def own(self, infos: list[Any]) -> list[Any]:
        """The endpoints that belong to the driver (any, for a read-only source)."""
        if self.read_only and not self.args.node_name_given:
            return [i for i in infos if not i.node_name.startswith(NODE_NAME)]
        return [i for i in infos if i.node_name == self.node_name and i.node_namespace == self.ns]

    # --- the procedure -------------------------------------------------------------------------
    def run(self) -> list[Result]:
        """Every clause, in the order the driver can be probed."""
        try:
            self._discover()
            self._observe()
            self.refuse_crowded()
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
                self.check(clause.id)
        return finish_results(
            self.contract, self.results, "not run (the suite stopped early, see the notes)"
        )

    def _discover(self) -> None:
        a = self.args
        if self.check("IF-NODE").status is Status.FAIL:
            raise SuiteError(f"no node {self.fqn} within {a.discovery_timeout:g} s")
        if not self.read_only:
            c = self.contract
            names = list(c.parameters_required) + list(c.parameters_optional)
            self.param_response = self.call(
                GetParameters, f"{self.fqn}/get_parameters", GetParameters.Request(names=names)
            )
            self.check("IF-PARAMETERS")
            self._lifecycle_prepare()
        # Sensor publishers (their offers decide how the suite subscribes).
        self.wait(
            lambda: (
                bool(self.own(self.endpoints(itf.TOPIC_JOINT_STATES, True)))
                and bool(self.own(self.endpoints(itf.TOPIC_ROD_LOAD, True)))
            ),
            a.discovery_timeout,
        )
        for cid in ("IF-SENSOR-TOPICS", "QOS-JOINT-STATES", "QOS-ROD-LOAD"):
            self.check(cid)
        self.refuse_crowded(self.crowded)
        if not self.read_only:
            self.check("IF-COMMAND-TOPIC")
            self.check("QOS-COMMAND")
            self._refuse_other_commanders()
            for cid in ("IF-STATUS-TOPICS", "QOS-STATUS", "IF-SERVICES"):
                self.check(cid)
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
                adapted(itf.STATUS_QOS, status_offers or [itf.STATUS_QOS]),
                adapted(itf.DIAGNOSTICS_QOS, diag_offers or [itf.DIAGNOSTICS_QOS]),
                adapted(itf.CLOCK_QOS, clock_offers) if clock_offers else None,
            )
        self.probe.subscribe_sensors(
            adapted(itf.SENSOR_QOS, js_offers), adapted(itf.SENSOR_QOS, rod_offers)
        )
        if not self.wait(lambda: len(self.probe.js) > 0, a.discovery_timeout):
            raise SuiteError(f"no sample on {join(self.ns, itf.TOPIC_JOINT_STATES)}")
        self._decide_mode()
        if not self.read_only:
            self.check("IF-CLOCK")
            self._clear_initial_fault()

    def _lifecycle_prepare(self) -> None:
        """Bring the driver to active if it is not (noted in the report)."""
        state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
        if state is None:
            return
        self.initial_state = state.current_state.label
        if state.current_state.id == LcState.PRIMARY_STATE_UNCONFIGURED:
            self.transition(Transition.TRANSITION_CONFIGURE)
            self.notes.append("found unconfigured: configured it")

    def refuse_crowded(self, crowded: list[str] | None = None) -> None:
        """Stop when a sensor topic has more than one publisher (also one discovered late).

        A second plant (or a replay) in the namespace: every sample clause would judge two
        interleaved streams, so nothing further is measured.
        """
        if crowded is None:
            crowded = []
            for key in ("joint_states", "rod_load"):
                name = resolve(self.contract.topics[key]["name"])
                pubs = self.endpoints(name, True)
                if len(pubs) > 1:
                    who = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs]
                    crowded.append(f"{join(self.ns, name)}: {len(pubs)} publishers {who}")
            if crowded:  # found after the interface check passed: it does not hold
                self.results["IF-SENSOR-TOPICS"] = Result(
                    self.contract.clause("IF-SENSOR-TOPICS"),
                    Status.FAIL,
                    f"{'; '.join(crowded)} (want exactly one, the driver)",
                )
        if crowded:
            raise SuiteError(
                f"a second plant on this domain and namespace? {'; '.join(crowded)}: the samples "
                "would mix, no further clause is checked"
            )

    def _refuse_other_commanders(self) -> None:
        """Stop when another node publishes the driver's commands (the suite would fight it)."""
        others = [
            i
            for i in self.endpoints(itf.TOPIC_ACTUATOR_COMMAND, True)
            if not i.node_name.startswith(NODE_NAME)
        ]
        if others:
            who = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in others})
            raise SuiteError(f"another node commands the driver ({who}): stop it first")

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

    def _clear_initial_fault(self) -> None:
        """A fault latched before the suite commanded (e.g. the watchdog at start) is cleared."""
        first = self.probe.js[0].stamp_ns
        st = self.fresh_status(first, timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res = self.call(
                ClearFault, join(self.ns, itf.SERVICE_CLEAR_FAULT), ClearFault.Request()
            )
            self.notes.append(
                f"found fault {st.fault} ({st.fault_message!r}) latched before the suite "
                f"commanded: cleared it ({'ok' if res is not None and res.success else 'FAILED'})"
            )
        state = self.call(GetState, f"{self.fqn}/get_state", GetState.Request())
        if state is not None and state.current_state.id == LcState.PRIMARY_STATE_INACTIVE:
            self.transition(Transition.TRANSITION_ACTIVATE)
            self.notes.append("found inactive: activated it")

    def _observe(self) -> None:
        """The observation window: answering 0 N, then the sensor, stamp, timing and status
        clauses judged on what it holds."""
        a = self.args
        start = self.mark()
        end = time.monotonic() + a.window
        min_samples = int(self.tol("DATA-LAYOUT", "min_samples"))
        if self.mode == "lockstep" and not self.read_only:
            # Plant time, not wall time, decides what the window holds: enough samples for the
            # status clause's statuses however slowly a loaded machine runs the round trip.
            per_status = float(self.param("rate_hz")) / float(self.param("status_rate_hz"))
            min_samples = max(min_samples, round(4 * per_status))
        # Silence and the give-up are counted in time the suite was awake (WindowWatch): a suite
        # the machine starves for seconds is not a driver that stopped. The window ends after its
        # wall-time length once it holds enough samples of both sensor topics.
        rods0 = len(self.probe.rods)
        js_watch = chk.WindowWatch(time.monotonic())
        rod_watch = chk.WindowWatch(time.monotonic())
        silence_s = 1.0 + (a.window if self.read_only else 0)
        give_up_s = a.window + self.sample_timeout(min_samples)
        wall_cap = time.monotonic() + give_up_s + GIVE_UP_WALL_S
        self.window_driver_silent = False
        while True:
            now = time.monotonic()
            alive = self.probe.alive_s
            n_js = len(self.probe.js) - start.js
            n_rods = len(self.probe.rods) - rods0
            js_watch.update(now, n_js, alive)
            rod_watch.update(now, n_rods, alive)
            rods_done = n_rods >= min_samples or rod_watch.silent_s > silence_s
            if now >= end and n_js >= min_samples and rods_done:
                break
            if js_watch.silent_s > silence_s:
                self.window_driver_silent = True
                self.notes.append(
                    f"samples stopped during the observation window ({js_watch.silent_s:.1f} s "
                    "without a JointState while the suite was running)"
                )
                break
            if js_watch.awake_s > give_up_s or now > wall_cap:
                self.notes.append(
                    f"observation window gave up with {n_js} JointState / {n_rods} WrenchStamped "
                    f"after {js_watch.awake_s:.1f} s awake, {js_watch.stalled_s:.1f} s stalled"
                )
                break
            time.sleep(0.01)
        self.window_watch = js_watch
        if js_watch.max_stall_s > chk.AWAKE_GAP_S:
            self.notes.append(
                f"the suite itself was not running for up to {js_watch.max_stall_s:.1f} s "
                f"({js_watch.stalled_s:.1f} s in all) during the observation window"
            )
        stop = self.mark()
        js = self.probe.js[start.js : stop.js]
        lo, hi = (js[0].stamp_ns, js[-1].stamp_ns) if js else (0, -1)
        self.window_js = js
        self.window_span_ns = (
            js[0].stamp_ns if js else 0,
            time.time_ns() if self.mode == "realtime" else self.latest_stamp(),
        )
        self.window_rods = [r for r in self.probe.rods if lo <= r.stamp_ns <= hi]
        self.notes.append(
            f"observation window: {len(js)} samples over {(stop.t_ns - start.t_ns) / NS:.2f} s"
        )
        # In the contract's order: DATA-LAYOUT first, which the others need.
        for cid in family_ids(self.contract, "data", "stamps", "timing"):
            self.check(cid)
        if not self.read_only:
            self.window_statuses = [st for st in self.probe.status if lo <= st.stamp_ns <= hi]
            self.window_diags = [
                d for d in self.probe.diag if start.t_ns <= d.received_ns <= stop.t_ns
            ]
            for cid in family_ids(self.contract, "status"):
                self.check(cid)

    def _commands(self) -> None:
        """The command phases, in an order where each finds the driver as it needs it."""
        limit = float(self.param("force_limit"))
        self.force = self.tol("CMD-RESPONSE", "fraction_of_limit") * limit
        self.force_tol = self.tol("CMD-RESPONSE", "force_abs_n")
        self.theta_start = self.theta_now()
        self.probe.end_window()
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            # Reported by STATUS-PLANT already; cleared so that it does not hide the rest.
            res, _ = self.clear_fault()
            self.notes.append(
                f"fault {st.fault} ({st.fault_message!r}) latched during the observation window "
                f"cleared before the command phases ({'ok' if res and res.success else 'FAILED'})"
            )
        for cid in (
            "CMD-RESPONSE",
            "LC-STATE",
            "CMD-HOLD",
            "CMD-CLAMP",
            "CMD-NONFINITE",
            "CMD-STALE",
            "SRV-RESET",
            "CMD-WATCHDOG",
        ):
            self.check(cid)
        # Commanding again: the fault the watchdog latched must hold against it.
        self.fault_mark = self.switch(Policy(answer=True, force=self.force))
        self.check("FAULT-LATCHED")
        self.check("SRV-CLEAR-FAULT")
        self.ensure_clear("CMD-WATCHDOG-FRESH")
        self.check("CMD-WATCHDOG-FRESH")
        self.ensure_clear("LC-INACTIVE")
        self.check("LC-INACTIVE")
        active = self.check("LC-ACTIVE")
        if active.status not in (Status.PASS, Status.FAIL) and (
            self.results["LC-INACTIVE"].status is Status.FAIL
        ):
            self.transition(Transition.TRANSITION_ACTIVATE)  # not left inactive
        self.switch(Policy(answer=True, force=0.0))
        self.wait_samples(self.mark(), 20)
        res = self.call(
            ResetPlant,
            join(self.ns, itf.SERVICE_RESET),
            ResetPlant.Request(theta0=self.theta_start, theta_dot0=0.0),
        )
        if res is not None and res.success:
            self.notes.append(f"left the driver at theta = {self.theta_start:.4f} rad, at rest")
        self.notes.append(self.lag_note())

    # --- helpers of the checks -----------------------------------------------------------------
    def lag_note(self) -> str:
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

    def theta_now(self) -> float:
        rec = self.probe.js[-1]
        if itf.CRANK_JOINT not in rec.names:
            return 0.0
        return rec.position[rec.names.index(itf.CRANK_JOINT)]

    def counters_between(
        self, before: StatusRecord | None, last: Answer | None
    ) -> dict[str, int] | None:
        """Counter increments from ``before`` to a status published after ``last`` arrived."""
        if before is None or last is None:
            return None
        after = self.fresh_status(self.answer_time(last) + 20 * self.period_ns)
        if after is None:
            return None
        return {k: after.counters[k] - before.counters[k] for k in before.counters}

    def hold(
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

    def applied_since(self, m: Mark, what: str, samples: int = 30) -> Verdict:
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

    def count_check(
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

    def hold_rejecting(
        self,
        clause_id: str,
        rejected: int,
        judge: Callable[[Verdict, Mark], list[str]],
        **policy: Any,
    ) -> tuple[list[str], str]:
        """Hold ``self.force`` over the clause's ``samples`` while ``policy`` also sends commands
        the driver must reject (CMD-NONFINITE, CMD-STALE).

        :param rejected: how many of them ``commands_rejected`` must count.
        :param judge: the problems of the hold, from its verdict and its mark (before the
            counters are looked at, so they come first in the detail).
        :return: the problems, the counter's among them, and the counter's note.
        """
        before = self.last_status()
        v, m = self.hold(self.force, int(self.tol(clause_id, "samples")), **policy)
        problems = judge(v, m)
        ans = self.answers(m)
        inc = self.counters_between(before, ans[-1] if ans else None)
        # The answers once more: counters_between waited for a status, the suite answered on.
        note = self.count_check(
            problems, inc, "commands_rejected", rejected, self.late(self.answers(m))
        )
        return problems, note

    def watchdog_trip(
        self,
        silence: Policy,
        timeout: float,
        early: float,
        margin: float,
        wait_s: float,
        what: str,
        *,
        wall_clock: bool,
    ) -> tuple[Verdict, JointRecord | None]:
        """Command ``self.force``, then answer by ``silence`` (no valid command from then on) and
        judge how long after the last valid command the force drops to 0 N (CMD-WATCHDOG,
        CMD-WATCHDOG-FRESH; :func:`chk.watchdog_delay`).

        :param timeout: the driver's timeout the drop must follow [s].
        :param early: how much earlier than ``timeout`` the drop may come [s].
        :param margin: how much later [s].
        :param wait_s: how long to wait for the zero-force sample [s].
        :param wall_clock: time the delay on the wall clock (the command's send instant, the
            sample's) in either clock mode, instead of :meth:`answer_time`/:meth:`sample_time`.
        :return: the verdict on the delay, and the first zero-force sample (None: none came).
        """
        self.switch(Policy(answer=True, force=self.force))
        self.wait_samples(self.mark(), 10)
        m = self.switch(silence)
        last = [a for a in self.probe.answers[: m.answers] if math.isfinite(a.force)][-1]
        if wall_clock:
            ref, key = last.sent_wall_ns, _send_instant
        else:
            ref, key = self.answer_time(last), self.sample_time
        zero = self.wait_effort(m, ref, 0.0, wait_s, key=key)
        delay = None if zero is None else (key(zero) - ref) / NS
        return chk.watchdog_delay(delay, timeout, early, margin, what), zero

    def require_timeout_latched(self) -> None:
        """The watchdog phase left a COMMAND_TIMEOUT latched.

        :raises BlockedError: it did not (there is no fault to test the clause with).
        """
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is None or st.fault != FAULT_COMMAND_TIMEOUT:
            raise BlockedError("no COMMAND_TIMEOUT fault latched (CMD-WATCHDOG)")

    def ensure_clear(self, before: str) -> None:
        """Clear a fault an earlier phase left latched, so that ``before`` starts clean."""
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res, m = self.clear_fault()
            self.wait_samples(m, 10)
            ok = res is not None and res.success
            self.notes.append(
                f"cleared fault {st.fault} before {before} ({'ok' if ok else 'FAILED'})"
            )

    def clear_fault(self) -> tuple[Any, Mark]:
        res = self.call(ClearFault, join(self.ns, itf.SERVICE_CLEAR_FAULT), ClearFault.Request())
        return res, self.mark()

    def transition(self, transition_id: int) -> Any:
        req = ChangeState.Request()
        req.transition.id = transition_id
        return self.call(ChangeState, f"{self.fqn}/change_state", req)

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
