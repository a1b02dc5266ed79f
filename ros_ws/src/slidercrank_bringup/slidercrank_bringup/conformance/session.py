"""The suite's handle on one driver (:class:`Session`): its two nodes and threads, the records,
and the primitives the phases drive the driver with (wait, mark, switch the answering policy,
hold a force, call a service, trip the watchdog).

The procedure (:mod:`.suite`) owns the session and its :class:`~.observations.Context`; phases
drive the driver through it and return frozen observations.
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
from pathlib import Path
from typing import Any

import numpy as np
from lifecycle_msgs.srv import ChangeState
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.checks import Answer, JointRecord
from slidercrank_bringup.conformance.contract import Contract
from slidercrank_bringup.conformance.observations import Applied, Context, Counted, StatusRecord
from slidercrank_bringup.conformance.probe import NODE_NAME, Mark, Policy, Probe
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.qos_adapter import adapted_request
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_model.physical_params import PlantParams
from slidercrank_msgs.msg import PlantStatus
from slidercrank_msgs.srv import ClearFault

CLIENT_NODE_NAME = "slidercrank_conformance_clients"
NS = chk.NS
POLL_S = 0.005
#: Period of the "waiting for" line of a wait that names what it waits for [s].
SAY_WAITING_S = 5.0
FAULT_COMMAND_TIMEOUT = PlantStatus.FAULT_COMMAND_TIMEOUT


class NoPlantError(RuntimeError):
    """The driver node never appeared: nothing to judge (one line, exit 1, no report)."""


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


class Session:
    """The suite's nodes, threads and records for one driver, and the primitives on them."""

    def __init__(self, args: argparse.Namespace, contract: Contract) -> None:
        self.args = args
        self.contract = contract
        self.read_only: bool = args.read_only
        self.ns = args.namespace if args.namespace.startswith("/") else "/" + args.namespace
        self.node_name = args.node_name
        self.fqn = join(self.ns, self.node_name)
        self.notes: list[str] = []
        geometry = (
            chk.Geometry(*args.geometry)
            if args.geometry
            else chk.Geometry(PlantParams().r, PlantParams().l)
        )
        self.ctx = Context(
            contract, "realtime", self.read_only, {}, geometry, self.ns, self.node_name
        )
        """Replaced by the procedure as it learns the parameters and the clock mode."""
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
        self._service_clients: dict[tuple[Any, str], Any] = {}
        self.force = 0.0
        self.force_tol = 1e-6
        self.theta_start = 0.0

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

    # --- what the procedure decided -----------------------------------------------------------
    @property
    def mode(self) -> str:
        """The driver's clock mode."""
        return self.ctx.mode

    @property
    def params(self) -> dict[str, Any]:
        """The driver's parameters (IF-PARAMETERS)."""
        return dict(self.ctx.params)

    @property
    def geometry(self) -> chk.Geometry:
        """Crank radius and rod length."""
        return self.ctx.geometry

    def tol(self, clause_id: str, key: str) -> float:
        """A tolerance of the contract."""
        return self.ctx.tol(clause_id, key)

    def param(self, name: str) -> Any:
        """A driver parameter, or the contract's default."""
        return self.ctx.param(name)

    @property
    def period_ns(self) -> int:
        """Sample period [ns]."""
        return self.ctx.period_ns

    def wait(self, pred: Callable[[], bool], timeout: float, what: str | None = None) -> bool:
        """Poll ``pred`` until true (True) or ``timeout`` s pass (False).

        :param what: what is awaited; when given, a line on stderr says so every
            :data:`SAY_WAITING_S` s of the wait (a user at the terminal knows what it waits for).
        """
        start = time.monotonic()
        deadline, say = start + timeout, start + SAY_WAITING_S
        while not pred():
            now = time.monotonic()
            if now > deadline:
                return False
            if what is not None and now >= say:
                print(
                    f"slidercrank-conformance: waiting for {what} "
                    f"({now - start:.0f} s of {timeout:g} s)",
                    file=sys.stderr,
                    flush=True,
                )
                say += SAY_WAITING_S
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

    def wait_answered(self, since: Mark, n: int) -> bool:
        """Wait for ``n`` samples after ``since`` and, in realtime, for ``n`` that the driver sent
        after the first answer since ``since``.

        After a stall the suite answers the samples queued at it in one burst; counted on
        arrival, a phase's samples would then all precede any effect of its answers (and the
        clauses on them be blocked for want of evidence, not for the driver's behaviour).
        """
        if not self.wait_samples(since, n):
            return False
        if self.mode == "lockstep":  # one answer per sample: the count above is the same
            return True

        def answered() -> bool:
            answers = self.answers(since)
            if not answers:
                return False
            first = answers[0].sent_wall_ns
            return sum(1 for r in self.probe.js[since.js :] if r.source_ns > first) >= n

        return self.wait(answered, self.sample_timeout(n))

    def sample_time(self, rec: JointRecord) -> int:
        """Time base of command timing for a sample: its stamp (lockstep, simulated time) or
        its DDS send instant (realtime, wall clock: the suite's own lag is then not counted)."""
        return rec.stamp_ns if self.mode == "lockstep" else rec.source_ns

    def answer_time(self, answer: Answer) -> int:
        """The same time base for a command: the answered stamp or the command's send instant."""
        return answer.sample_stamp_ns if self.mode == "lockstep" else answer.sent_wall_ns

    def effort(self, rec: JointRecord) -> float:
        """The piston effort of a sample [N] (NaN when missing)."""
        names = rec.names
        i = names.index(itf.PISTON_JOINT) if itf.PISTON_JOINT in names else 1
        return rec.effort[i] if len(rec.effort) > i else math.nan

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
        """Call a service; the response, or None after ``timeout`` s.

        One client per service for the whole run: a new client's endpoints must be matched
        by the driver's before its first request is answered, and the suite calls the same
        few services some twenty times."""
        key = (srv_type, name)
        client = self._service_clients.get(key)
        if client is None:
            client = self._service_clients[key] = self.clients.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=timeout):
            return None
        future = client.call_async(request)
        self.wait(future.done, timeout)
        if not future.done():
            client.remove_pending_request(future)
            return None
        return future.result()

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

    # --- helpers of the phases -----------------------------------------------------------------
    def answer_lags(self) -> np.ndarray:
        """The suite's lag in answering, per answer so far: the sample's send instant to the
        answer's [s] (its own load, not the driver's)."""
        src = {r.stamp_ns: r.source_ns for r in self.probe.js}
        return np.asarray(
            [
                (a.sent_wall_ns - src[a.sample_stamp_ns]) / NS
                for a in self.probe.answers
                if a.sample_stamp_ns in src
            ],
            dtype=float,
        )

    def lag_note(self) -> str:
        """How promptly the suite answered (its own load, not the driver's)."""
        arr = self.answer_lags()
        if not len(arr):
            return "no answers sent"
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
    ) -> tuple[Applied, Mark]:
        """Answer ``force`` for ``samples`` samples (and the allowed latency); what was applied
        (judged against ``expected``, default ``force``)."""
        m = self.switch(Policy(answer=True, force=force, **policy))
        n = samples + max(1, self.latency_ns() // self.period_ns)
        self.wait_answered(m, n)
        return self.applied(m, self.mark(), force if expected is None else expected, n), m

    def applied_since(self, m: Mark, samples: int = 30) -> Applied:
        """What was applied of the answers sent since ``m`` (``self.force``) over ``samples``
        samples after the allowed latency."""
        n = samples + max(1, self.latency_ns() // self.period_ns)
        self.wait_answered(m, n)
        return self.applied(m, self.mark(), self.force, n)

    def applied(self, m: Mark, end: Mark, expected: float, wanted: int) -> Applied:
        """The efforts and answers between two marks, frozen for :func:`.checks.judge_applied`."""
        times, efforts = self.arrays(m, end)
        return Applied(
            sample_t=tuple(int(x) for x in times),
            efforts=tuple(float(e) for e in efforts),
            answer_t=tuple(self.answer_time(a) for a in self.answers(m, end)),
            expected=expected,
            latency_ns=self.latency_ns(),
            tol=self.force_tol,
            came=end.js - m.js,
            wanted=wanted,
        )

    def counted(
        self, key: str, before: StatusRecord | None, m: Mark, until: Mark | None, sent: int
    ) -> Counted:
        """The increment of counter ``key`` from ``before`` to a status after the last answer
        between the marks; ``sent`` it must count, plus the suite's own late answers (read
        again after the wait for the status, while which the suite answered on)."""
        ans = self.answers(m, until)
        inc = self.counters_between(before, ans[-1] if ans else None)
        late = self.late(self.answers(m, until))
        return Counted(key, None if inc is None else inc[key], sent, late)

    def watchdog_trip(
        self, silence: Policy, wait_s: float, *, wall_clock: bool
    ) -> tuple[float | None, JointRecord | None, tuple[tuple[float, float], ...]]:
        """Command ``self.force``, then answer by ``silence`` (no valid command from then on):
        how long after the last valid command the force dropped to 0 N [s] (None: it did not
        within ``wait_s``), the first zero-force sample, and (realtime) the valid commands
        before the silence as :attr:`.observations.Trip.tail` (CMD-WATCHDOG,
        CMD-WATCHDOG-FRESH).

        :param wall_clock: time the delay on the wall clock (the command's send instant, the
            sample's) in either clock mode, instead of :meth:`answer_time`/:meth:`sample_time`.
        """
        self.switch(Policy(answer=True, force=self.force))
        self.wait_samples(self.mark(), 10)
        timeout = float(self.param("command_timeout"))
        if self.mode == "realtime":
            # Fall silent right after a prompt answer where the machine allows (up to 2 s):
            # the early bound is measured from the last command that surely reached the
            # driver fresh (:func:`.checks.early_reference`).
            self.wait(lambda: self._last_lag_s() <= 0.1 * timeout, 2.0)
        m = self.switch(silence)
        valid = [a for a in self.probe.answers[: m.answers] if math.isfinite(a.force)]
        last = valid[-1]
        if wall_clock:
            ref, key = last.sent_wall_ns, _send_instant
        else:
            ref, key = self.answer_time(last), self.sample_time
        tail: tuple[tuple[float, float], ...] = ()
        if self.mode == "realtime":
            src = {r.stamp_ns: r.source_ns for r in self.probe.js[max(0, m.js - 20_000) : m.js]}
            span = (timeout + 1.0) * NS
            tail = tuple(
                (
                    (last.sent_wall_ns - a.sent_wall_ns) / NS,
                    (a.sent_wall_ns - src[a.sample_stamp_ns]) / NS,
                )
                for a in valid[-20_000:]
                if last.sent_wall_ns - a.sent_wall_ns <= span and a.sample_stamp_ns in src
            )
        zero = self.wait_effort(m, ref, 0.0, wait_s, key=key)
        delay = None if zero is None else (key(zero) - ref) / NS
        return delay, zero, tail

    def _last_lag_s(self) -> float:
        """The suite's lag in sending its latest answer (its sample's send instant to the
        answer's) [s]; infinite when that sample is not the latest received."""
        with self.probe.lock:
            a = self.probe.answers[-1] if self.probe.answers else None
            r = self.probe.js[-1] if self.probe.js else None
        if a is None or r is None or a.sample_stamp_ns != r.stamp_ns:
            return math.inf
        return (a.sent_wall_ns - r.source_ns) / NS

    def timeout_latched(self) -> bool:
        """The watchdog phase left a COMMAND_TIMEOUT latched (as the next plant_status says)."""
        st = self.fresh_status(self.latest_stamp(), timeout=3.0)
        return st is not None and st.fault == FAULT_COMMAND_TIMEOUT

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
