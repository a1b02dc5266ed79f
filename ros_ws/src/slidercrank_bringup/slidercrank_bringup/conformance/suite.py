"""The conformance run against one driver: the procedure (:class:`Suite`).

The order is the one the driver can be probed in: discovery and parameters, the observation
window, the actuation phase, the command phases, the closed loop. Each phase returns a frozen
observation (:mod:`.phases`, :mod:`.closed_loop`) and :meth:`Suite.check` gates each clause on
the contract (:func:`.registry.gate`) before its phase runs and its check judges what the phase
saw. The procedure alone decides what the run knows (:class:`~.observations.Context`: the
parameters, the clock mode); no check writes into it.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import os
import time
from collections.abc import Callable, Iterator
from typing import Any

from lifecycle_msgs.msg import State as LcState
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import GetState
from rcl_interfaces.srv import GetParameters

from slidercrank_bringup.conformance import command_phases, phases
from slidercrank_bringup.conformance.checks import Geometry
from slidercrank_bringup.conformance.closed_loop import run_closed_loop
from slidercrank_bringup.conformance.contract import (
    Contract,
    Result,
    Status,
    finish_results,
    resolve,
)
from slidercrank_bringup.conformance.interface import read_parameters
from slidercrank_bringup.conformance.observations import Motion
from slidercrank_bringup.conformance.probe import NODE_NAME, Policy
from slidercrank_bringup.conformance.registry import BlockedError, family_ids, gate, run_check
from slidercrank_bringup.conformance.session import (
    NS,
    NoPlantError,
    Session,
    SuiteError,
    adapted,
    join,
)
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ResetPlant

# The command clauses (their phases: :data:`.command_phases.PHASES`), in an order where each
# finds the driver as the one before left it.
COMMAND_CLAUSES = (
    "CMD-RESPONSE",
    "LC-STATE",
    "CMD-HOLD",
    "CMD-CLAMP",
    "CMD-NONFINITE",
    "CMD-STALE",
    "SRV-RESET",
    "CMD-WATCHDOG",
)


def process_age_s() -> float:
    """Seconds since this process started (Linux ``/proc``; 0 where it cannot be read)."""
    try:
        with open("/proc/self/stat", encoding="ascii") as f:
            start_ticks = int(f.read().rsplit(")", 1)[1].split()[19])
        with open("/proc/uptime", encoding="ascii") as f:
            uptime = float(f.read().split()[0])
    except (OSError, ValueError, IndexError):
        return 0.0
    return max(0.0, uptime - start_ticks / os.sysconf("SC_CLK_TCK"))


class Suite:
    """One conformance run against one driver (see the module docstring)."""

    def __init__(self, args: argparse.Namespace, contract: Contract) -> None:
        self.args = args
        self.contract = contract
        self.s = Session(args, contract)
        self.results: dict[str, Result] = {}
        self.initial_state = ""
        self.step_s: dict[str, float] = {}
        """Wall time of each step of the procedure [s], in order (the report's timing)."""
        self.clause_s: dict[str, float] = {}
        """Wall time of each clause's phase and check [s]."""
        self.baseline_s: float | None = None
        """Wall time from the process's start to the driver's node discovered [s]: the floor
        the run time is a ratio of on a loaded machine."""
        self._t0 = time.monotonic() - process_age_s()

    @contextlib.contextmanager
    def timed(self, name: str, into: dict[str, float] | None = None) -> Iterator[None]:
        """Add the wall time of the block to ``into`` (:attr:`step_s`) under ``name``."""
        into = self.step_s if into is None else into
        t = time.monotonic()
        try:
            yield
        finally:
            into[name] = into.get(name, 0.0) + time.monotonic() - t

    def close(self) -> None:
        """Stop answering and release the session."""
        self.s.close()

    def check(self, clause_id: str, observe: Callable[[], Any]) -> Result:
        """Gate ``clause_id`` on the contract and the results so far; if it may run, run the
        phase ``observe`` and the clause's check on what it returns; record the result."""
        s = self.s
        with self.timed(clause_id, self.clause_s):
            result = run_check(
                self.contract.clause(clause_id),
                s.ctx,
                observe,
                self.results,
                read_only=s.read_only,
                mode=s.mode,
            )
        self.results[clause_id] = result
        return result

    def on_graph(self, clause_id: str) -> Result:
        """A clause judged on the graph as it is now (:func:`.phases.graph_view`)."""
        return self.check(clause_id, lambda: phases.graph_view(self.s))

    def in_phase(self, clause_id: str) -> Result:
        """A command clause: its phase (:data:`.command_phases.PHASES`), then its check."""
        phase = command_phases.PHASES[clause_id]
        return self.check(clause_id, lambda: phase(self.s))

    def may_run(self, clause_id: str) -> bool:
        """The clause is neither n/a nor blocked now."""
        s = self.s
        c = self.contract.clause(clause_id)
        return gate(c, self.results, read_only=s.read_only, mode=s.mode) is None

    # --- the procedure -------------------------------------------------------------------------
    def run(self) -> list[Result]:
        """Every clause, in the order the driver can be probed."""
        s = self.s
        try:
            with self.timed("discovery"):
                self._discover()
            with self.timed("window"):
                window = self._observe()
            self.refuse_crowded()
            with self.timed("actuation"):
                self._motion(window)
            if not s.read_only:
                with self.timed("commands"):
                    self._commands()
                with self.timed("closed loop"):
                    self._closed_loop()
        except SuiteError as exc:
            s.notes.append(f"stopped early: {exc}")
        for clause in self.contract.clauses:
            # What was never reached because it does not apply is n/a, not "not run".
            not_here = (s.read_only and not clause.read_only_applicable) or (
                s.mode not in clause.modes
            )
            if clause.id not in self.results and not_here:
                self.check(clause.id, lambda: None)
        return finish_results(
            self.contract, self.results, "not run (the suite stopped early, see the notes)"
        )

    def _discover(self) -> None:
        a, s = self.args, self.s
        node = self.check("IF-NODE", lambda: phases.node_seen(s))
        self.baseline_s = time.monotonic() - self._t0
        if node.status is Status.FAIL:
            raise NoPlantError(
                f"no plant at {s.fqn} within {a.discovery_timeout:g} s ({node.detail}); "
                "start the driver, or give its --namespace / --node-name"
            )
        if not s.read_only:
            c = self.contract
            names = list(c.parameters_required) + list(c.parameters_optional)
            # Up to the discovery timeout for the service: at load ~30-70 the driver's services
            # were discovered more than the former 5 s after its node (IF-PARAMETERS failed).
            response = s.call(
                GetParameters,
                f"{s.fqn}/get_parameters",
                GetParameters.Request(names=names),
                timeout=a.discovery_timeout,
            )
            self.check("IF-PARAMETERS", lambda: response)
            if response is not None:
                params, _ = read_parameters(c, response)
                geometry = s.ctx.geometry
                if "r" in params and "l" in params and not a.geometry:
                    geometry = Geometry(float(params["r"]), float(params["l"]))
                s.ctx = dataclasses.replace(s.ctx, params=params, geometry=geometry)
            self._lifecycle_prepare()
        # Sensor publishers (their offers decide how the suite subscribes).
        s.wait(
            lambda: (
                bool(s.own(s.endpoints(itf.TOPIC_JOINT_STATES, True)))
                and bool(s.own(s.endpoints(itf.TOPIC_ROD_LOAD, True)))
            ),
            a.discovery_timeout,
        )
        for cid in ("IF-SENSOR-TOPICS", "QOS-JOINT-STATES", "QOS-ROD-LOAD"):
            self.on_graph(cid)
        self.refuse_crowded()
        if not s.read_only:
            # The driver's other endpoints may be discovered later than its sensor publishers
            # (seen at load ~70: none within the moment between): up to the discovery timeout.
            def endpoints_seen() -> bool:
                return all(
                    bool(s.own(s.endpoints(topic, pub)))
                    for topic, pub in (
                        (itf.TOPIC_ACTUATOR_COMMAND, False),
                        (itf.TOPIC_PLANT_STATUS, True),
                        (itf.TOPIC_DIAGNOSTICS, True),
                    )
                )

            s.wait(endpoints_seen, a.discovery_timeout)
            self.on_graph("IF-COMMAND-TOPIC")
            self.on_graph("QOS-COMMAND")
            self._refuse_other_commanders()
            for cid in ("IF-STATUS-TOPICS", "QOS-STATUS"):
                self.on_graph(cid)
            self.refuse_crowded()  # a second plant of the same name discovered meanwhile
            self.check("IF-SERVICES", lambda: phases.served(s))
        js_offers = [i.qos_profile for i in s.own(s.endpoints(itf.TOPIC_JOINT_STATES, True))]
        rod_offers = [i.qos_profile for i in s.own(s.endpoints(itf.TOPIC_ROD_LOAD, True))]
        if not s.read_only:
            # The command path first: a lockstep plant starts once it has a commander and
            # subscribers, and a realtime one's watchdog runs from its first sample.
            s.probe.cmd_pub = s.probe.create_publisher(
                ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, itf.COMMAND_QOS
            )
            s.probe.set_policy(Policy(answer=True, force=0.0))
            if not s.wait(
                lambda: s.probe.cmd_pub.get_subscription_count() >= 1, a.discovery_timeout
            ):
                s.notes.append("the driver's command subscription never matched")

            def offers(topic: str) -> list[Any]:
                return [i.qos_profile for i in s.own(s.endpoints(topic, True))]

            clock_offers = offers(itf.TOPIC_CLOCK)
            s.probe.subscribe_status(
                adapted(itf.STATUS_QOS, offers(itf.TOPIC_PLANT_STATUS) or [itf.STATUS_QOS]),
                adapted(
                    itf.DIAGNOSTICS_QOS, offers(itf.TOPIC_DIAGNOSTICS) or [itf.DIAGNOSTICS_QOS]
                ),
                adapted(itf.CLOCK_QOS, clock_offers) if clock_offers else None,
            )
        s.probe.subscribe_sensors(
            adapted(itf.SENSOR_QOS, js_offers), adapted(itf.SENSOR_QOS, rod_offers)
        )
        if not s.wait(lambda: len(s.probe.js) > 0, a.discovery_timeout):
            raise SuiteError(f"no sample on {join(s.ns, itf.TOPIC_JOINT_STATES)}")
        # The rod loads' subscription may match seconds after the joint states' (a starved
        # suite took JointStates but no WrenchStamped for 10+ s, and the window then held none):
        # the window starts once both flow.
        if not s.wait(lambda: len(s.probe.rods) > 0, a.discovery_timeout):
            s.notes.append(
                f"no sample on {join(s.ns, itf.TOPIC_ROD_LOAD)} within {a.discovery_timeout:g} s "
                "of the first JointState"
            )
        self._decide_mode()
        if not s.read_only:
            self.on_graph("IF-CLOCK")

    def _lifecycle_prepare(self) -> None:
        """Bring the driver to active if it is not (noted in the report)."""
        s = self.s
        state = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
        if state is None:
            return
        self.initial_state = state.current_state.label
        if state.current_state.id == LcState.PRIMARY_STATE_UNCONFIGURED:
            s.transition(Transition.TRANSITION_CONFIGURE)
            s.notes.append("found unconfigured: configured it")

    def refuse_crowded(self) -> None:
        """Stop when a sensor topic has more than one publisher (also one discovered late).

        A second plant (or a replay) in the namespace: every sample clause would judge two
        interleaved streams, so nothing further is measured; IF-SENSOR-TOPICS fails with what
        was found (also when it passed a moment before, on a graph not yet complete).
        """
        s = self.s
        crowded = []
        for key in ("joint_states", "rod_load"):
            name = resolve(self.contract.topics[key]["name"])
            pubs = s.endpoints(name, True)
            if len(pubs) > 1:
                who = [f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in pubs]
                crowded.append(f"{join(s.ns, name)}: {len(pubs)} publishers {who}")
        if crowded:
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
        s = self.s
        others = [
            i
            for i in s.endpoints(itf.TOPIC_ACTUATOR_COMMAND, True)
            if not i.node_name.startswith(NODE_NAME)
        ]
        if others:
            who = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for i in others})
            raise SuiteError(f"another node commands the driver ({who}): stop it first")

    def _decide_mode(self) -> None:
        a, s = self.args, self.s
        if a.clock_mode != "auto":
            mode, how = a.clock_mode, "given"
        elif "clock_mode" in s.params:
            mode, how = s.params["clock_mode"], "parameter clock_mode"
        elif s.read_only:
            # Wall-clock stamps are recent instants; simulated time starts at 0.
            mode = "realtime" if s.probe.js[0].stamp_ns > 1_000_000_000 * NS else "lockstep"
            how = "inferred from the stamps"
        else:
            mode = "lockstep" if s.own(s.endpoints(itf.TOPIC_CLOCK, True)) else "realtime"
            how = "inferred from /clock"
        s.ctx = dataclasses.replace(s.ctx, mode=mode)
        s.notes.append(f"clock mode {mode} ({how})")

    def _clear_initial_fault(self) -> None:
        """A fault latched before the suite commanded (e.g. the watchdog at start, which the
        suite's own late start caused) is cleared, and the status clauses judge only what the
        driver sent once a status said it is clear (the window starts after that status).
        """
        s = self.s
        first = s.probe.js[0].stamp_ns
        st = s.fresh_status(first, timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res, _ = s.clear_fault()
            ok = res is not None and res.success
            after = s.fresh_status(s.latest_stamp(), timeout=3.0)
            clear = after is not None and after.fault == PlantStatus.FAULT_NONE
            s.notes.append(
                f"found fault {st.fault} ({st.fault_message!r}) latched before the suite "
                f"commanded: cleared it ({'ok' if ok else 'FAILED'}"
                f"{'' if clear else ', still reported'}) before the observation window"
            )
        state = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
        if state is not None and state.current_state.id == LcState.PRIMARY_STATE_INACTIVE:
            s.transition(Transition.TRANSITION_ACTIVATE)
            s.notes.append("found inactive: activated it")

    def _observe(self) -> phases.Window:
        """The observation window and the sensor, stamp, timing and status clauses on it."""
        s = self.s
        if not s.read_only:
            self._clear_initial_fault()
        window = phases.observe_window(s, s.mark())
        # In the contract's order: DATA-LAYOUT first, which the others need.
        for cid in family_ids(self.contract, "data", "stamps", "timing"):
            self.check(cid, lambda: window)
        if not s.read_only:
            for cid in family_ids(self.contract, "status"):
                self.check(cid, lambda: window)
        return window

    def _motion(self, window: phases.Window) -> None:
        """The actuation phase (pulses; not for a read-only source) and the direction clauses on
        it and the window's motion."""
        s = self.s
        motion: list[Motion] = []

        def observe() -> Motion:
            if not motion:
                pulses = not s.read_only and self.may_run("ACT-DIRECTION")
                if pulses:
                    self._clear_before("the actuation phase")
                m = phases.actuate(s, window) if pulses else phases.motion_of_window(window)
                if m is None:
                    raise BlockedError("the window's joint values could not be read")
                motion.append(m)
            return motion[0]

        for cid in family_ids(self.contract, "actuation"):
            self.check(cid, observe)

    def _commands(self) -> None:
        """The command phases, in an order where each finds the driver as it needs it."""
        s = self.s
        limit = float(s.param("force_limit"))
        s.force = s.tol("CMD-RESPONSE", "fraction_of_limit") * limit
        s.force_tol = s.tol("CMD-RESPONSE", "force_abs_n")
        s.theta_start = s.theta_now()
        s.probe.end_window()
        self._clear_before("the command phases")
        for cid in COMMAND_CLAUSES:
            self.in_phase(cid)
        # Commanding again: the fault the watchdog latched must hold against it (as it stood
        # before the first valid command).
        latched = s.timeout_latched()
        held = self.check("FAULT-LATCHED", lambda: phases.fault_hold(s, latched))
        if held.status in (Status.BLOCKED, Status.NOT_APPLICABLE):
            s.switch(Policy(answer=True, force=s.force))
        self.in_phase("SRV-CLEAR-FAULT")
        s.ensure_clear("CMD-WATCHDOG-FRESH")
        self.in_phase("CMD-WATCHDOG-FRESH")
        s.ensure_clear("LC-INACTIVE")
        self.in_phase("LC-INACTIVE")
        self.in_phase("LC-ACTIVE")
        state = s.call(GetState, f"{s.fqn}/get_state", GetState.Request())
        if state is not None and state.current_state.id == LcState.PRIMARY_STATE_INACTIVE:
            s.transition(Transition.TRANSITION_ACTIVATE)  # not left inactive
            s.notes.append("left inactive by the lifecycle phases: activated it")
        s.switch(Policy(answer=True, force=0.0))
        s.wait_samples(s.mark(), 20)
        self._reset_to_start()
        s.notes.append(s.lag_note())

    def _clear_before(self, what: str) -> None:
        """A fault latched since the window (reported by STATUS-PLANT when it was in it) is
        cleared so that it does not hide what comes next."""
        s = self.s
        st = s.fresh_status(s.latest_stamp(), timeout=3.0)
        if st is not None and st.fault != PlantStatus.FAULT_NONE:
            res, m = s.clear_fault()
            s.wait_samples(m, 10)
            s.notes.append(
                f"fault {st.fault} ({st.fault_message!r}) latched before {what} cleared "
                f"({'ok' if res and res.success else 'FAILED'})"
            )

    def _reset_to_start(self) -> None:
        s = self.s
        res = s.call(
            ResetPlant,
            join(s.ns, itf.SERVICE_RESET),
            ResetPlant.Request(theta0=s.theta_start, theta_dot0=0.0),
        )
        if res is not None and res.success:
            s.notes.append(f"left the driver at theta = {s.theta_start:.4f} rad, at rest")

    def _closed_loop(self) -> None:
        """The project's controller and recorder against the driver (``--closed-loop S``)."""
        s = self.s
        seconds = self.args.closed_loop
        if seconds is None:
            seconds = 10.0 if s.mode == "realtime" else 0.0
        if seconds <= 0:
            self.results["LOOP-CLOSED"] = Result(
                self.contract.clause("LOOP-CLOSED"),
                Status.NOT_APPLICABLE,
                f"not run: --closed-loop {seconds:g} (the {s.mode} default; give "
                "--closed-loop S to run the controller against the driver)",
            )
            return
        s.ensure_clear("LOOP-CLOSED")
        self.check("LOOP-CLOSED", lambda: run_closed_loop(s, seconds))

    def header(self) -> dict[str, Any]:
        """What the report says about the run."""
        s = self.s
        return {
            "driver": s.fqn if not s.read_only else f"{s.ns} (read-only source)",
            "clock mode": s.mode,
            "contract": str(self.contract.path),
            "geometry": f"r = {s.geometry.r} m, l = {s.geometry.l} m",
            "parameters": dict(s.params),
            "notes": "; ".join(s.notes),
            "timing": self.timing(),
        }

    def timing(self) -> str:
        """The run's wall time by step and its slowest clauses, and the ratio to the floor (the
        time to discover the driver's node in the same run), which a loaded machine keeps."""
        total = time.monotonic() - self._t0
        steps = ", ".join(f"{k} {v:.1f}" for k, v in self.step_s.items())
        slow = sorted(self.clause_s.items(), key=lambda kv: -kv[1])[:6]
        clauses = ", ".join(f"{k} {v:.1f}" for k, v in slow if v >= 0.05)
        floor = self.baseline_s
        ratio = f" = {total / floor:.1f} x the floor" if floor else ""
        base = (
            f"; floor (process start to the driver's node discovered) {floor:.2f} s{ratio}"
            if floor is not None
            else ""
        )
        return f"{total:.1f} s wall{base}; steps [s]: {steps}; slowest clauses [s]: {clauses}"

    def dump(self, path: Any) -> None:
        """Every observation as JSON (:meth:`.session.Session.dump`)."""
        self.s.dump(path)
