"""The suite's observing phases: each drives the driver through the :class:`~.session.Session`
and returns a frozen observation (:mod:`.observations`) that the checks judge.

- :func:`observe_window`: answering 0 N for ``--window`` s (and until it holds enough samples);
- :func:`actuate`: force pulses from near rest and the free motion after them;
- :func:`fault_hold`: valid commands again after the watchdog latched its fault;
- :func:`node_seen`, :func:`graph_view`, :func:`served`: the graph (the interface clauses).

The command, fault and lifecycle phases are :mod:`.command_phases`.
"""

from __future__ import annotations

import time

import numpy as np
from rclpy.node import NodeNameNonExistentError

from slidercrank_bringup.conformance import checks as chk
from slidercrank_bringup.conformance.contract import resolve
from slidercrank_bringup.conformance.interface import missing_services
from slidercrank_bringup.conformance.observations import (
    Endpoint,
    FaultHold,
    GraphView,
    Motion,
    NodeSeen,
    Pulse,
    Served,
    Window,
)
from slidercrank_bringup.conformance.probe import NODE_NAME, Mark, Policy
from slidercrank_bringup.conformance.records import NS, JointRecord, RodRecord
from slidercrank_bringup.conformance.session import Session, join
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.srv import ResetPlant

JOINTS = (itf.CRANK_JOINT, itf.PISTON_JOINT)
GIVE_UP_WALL_S = 120.0
"""Wall time past its awake give-up after which the observation window ends however starved the
suite was (it then says so; the shortfall is judged by :func:`chk.shortfall_is_the_suites`)."""


def _layout_ok(js: list[JointRecord]) -> bool:
    return bool(js) and all(
        set(JOINTS) <= set(m.names) and len(m.position) == len(m.velocity) == len(m.names)
        for m in js
    )


def observe_window(s: Session, start: Mark) -> Window:
    """Answer 0 N from ``start`` for ``--window`` s and until the window holds the samples its
    clauses need; what it saw."""
    a, ctx = s.args, s.ctx
    end = time.monotonic() + a.window
    min_samples = int(ctx.tol("DATA-LAYOUT", "min_samples"))
    if ctx.mode == "lockstep" and not ctx.read_only:
        # Plant time, not wall time, decides what the window holds: enough samples for the
        # status clause's statuses however slowly a loaded machine runs the round trip.
        per_status = float(ctx.param("rate_hz")) / float(ctx.param("status_rate_hz"))
        min_samples = max(min_samples, round(4 * per_status))
    # Silence and the give-up are counted in time the suite was awake (WindowWatch): a suite
    # the machine starves for seconds is not a driver that stopped. The window ends after its
    # wall-time length once it holds enough samples of both sensor topics.
    probe = s.probe
    rods0 = len(probe.rods)
    js_watch = chk.WindowWatch(time.monotonic())
    rod_watch = chk.WindowWatch(time.monotonic())
    silence_s = 1.0 + (a.window if ctx.read_only else 0)
    give_up_s = a.window + s.sample_timeout(min_samples)
    wall_cap = time.monotonic() + give_up_s + GIVE_UP_WALL_S
    silent = False
    lo_stamp: int | None = None
    i_rod, rods_in_span = rods0, 0
    while True:
        now = time.monotonic()
        alive = probe.alive_s
        n_js = len(probe.js) - start.js
        n_rods = len(probe.rods) - rods0
        js_watch.update(now, n_js, alive)
        rod_watch.update(now, n_rods, alive)
        # The rod loads may come seconds after the joint states of the same samples (seen on a
        # loaded machine: the suite behind, the first WrenchStamped taken 9.6-11 s after the
        # first JointState of its stamp): the window waits, up to the give-up, for rod loads of
        # its own stamps (those of older samples, still coming in, are not the window's).
        if lo_stamp is None and n_js > 0:
            lo_stamp = probe.js[start.js].stamp_ns
        if lo_stamp is not None:
            rods_now = probe.rods[i_rod:]
            rods_in_span += sum(1 for r in rods_now if r.stamp_ns >= lo_stamp)
            i_rod += len(rods_now)
        rods_done = rods_in_span >= min_samples or rod_watch.silent_s > give_up_s
        if now >= end and n_js >= min_samples and rods_done:
            break
        if js_watch.silent_s > silence_s:
            silent = True
            s.notes.append(
                f"samples stopped during the observation window ({js_watch.silent_s:.1f} s "
                "without a JointState while the suite was running)"
            )
            break
        if js_watch.awake_s > give_up_s or now > wall_cap:
            s.notes.append(
                f"observation window gave up with {n_js} JointState / {n_rods} WrenchStamped "
                f"after {js_watch.awake_s:.1f} s awake, {js_watch.stalled_s:.1f} s stalled"
            )
            break
        time.sleep(0.01)
    if js_watch.max_stall_s > chk.AWAKE_GAP_S:
        s.notes.append(
            f"the suite itself was not running for up to {js_watch.max_stall_s:.1f} s "
            f"({js_watch.stalled_s:.1f} s in all) during the observation window"
        )
    stop = s.mark()
    js = probe.js[start.js : stop.js]
    lo, hi = (js[0].stamp_ns, js[-1].stamp_ns) if js else (0, -1)
    span_hi = time.time_ns() if ctx.mode == "realtime" else s.latest_stamp()
    short = len(js) < min_samples or len(probe.rods) - rods0 < min_samples
    if short and not ctx.read_only:
        # Whose shortfall it is, the driver's counter says: wait for its statuses of the window
        # (a suite behind the driver has not taken them yet).
        s.fresh_status(span_hi, timeout=5.0)
    s.notes.append(
        f"observation window: {len(js)} samples over {(stop.t_ns - start.t_ns) / NS:.2f} s"
    )
    return Window(
        js=tuple(js),
        rods=tuple(r for r in probe.rods if lo <= r.stamp_ns <= hi),
        arrays=chk.joint_arrays(js, JOINTS) if _layout_ok(js) else None,
        statuses=tuple(st for st in probe.status if lo <= st.stamp_ns <= hi),
        diags=tuple(d for d in probe.diag if start.t_ns <= d.received_ns <= stop.t_ns),
        all_statuses=tuple(probe.status),
        clock_ns=None if ctx.read_only else tuple(probe.clock),
        other_diag=probe.other_diag,
        span_ns=(js[0].stamp_ns if js else 0, span_hi),
        driver_silent=silent,
        max_stall_s=js_watch.max_stall_s,
    )


def _rod_columns(js: list[JointRecord], rods: list[RodRecord]) -> tuple[np.ndarray, np.ndarray]:
    """Rod load x, y per JointState (by stamp; NaN where no WrenchStamped carries it)."""
    by_stamp = {r.stamp_ns: r.force for r in rods}
    nan = (np.nan, np.nan, np.nan)
    cols = np.array([by_stamp.get(m.stamp_ns, nan)[:2] for m in js], dtype=float).reshape(-1, 2)
    return cols[:, 0], cols[:, 1]


def motion_of_window(w: Window) -> Motion | None:
    """The window's own motion (a read-only source takes no pulses); None without arrays."""
    if w.arrays is None:
        return None
    rx, ry = _rod_columns(list(w.js), list(w.rods))
    return Motion(arrays=w.arrays, rod_x=rx, rod_y=ry)


def _settle(s: Session, rest_v: float, n_max: int) -> float:
    """Answer 0 N until |v_p| stays within ``rest_v`` over 50 samples, at most ``n_max`` samples;
    the largest |v_p| of the last 50."""
    m0 = s.switch(Policy(answer=True, force=0.0))
    deadline = time.monotonic() + s.sample_timeout(n_max)
    recent = 50

    def still() -> bool:
        recs = s.probe.js[-recent:]
        return len(s.probe.js) - m0.js >= recent and max(_v_p(r) for r in recs) <= rest_v

    while not still() and len(s.probe.js) - m0.js < n_max and time.monotonic() < deadline:
        time.sleep(0.01)
    return max((_v_p(r) for r in s.probe.js[-recent:]), default=0.0)


def _reset_to_rest(s: Session, theta: float) -> bool:
    """Ask the driver to reset to ``theta`` at rest (a lightly damped mechanism otherwise swings
    for seconds before it settles: most of the lockstep suite's time went into that wait); a
    driver that refuses (the contract allows it) is waited for instead (:func:`_settle`)."""
    m = s.switch(Policy(answer=True, force=0.0))
    res = s.call(
        ResetPlant, join(s.ns, itf.SERVICE_RESET), ResetPlant.Request(theta0=theta, theta_dot0=0.0)
    )
    s.wait_samples(m, 5)
    return bool(res is not None and res.success)


def actuate(s: Session, w: Window) -> Motion:
    """Force pulses of ±``fraction_of_limit`` × force_limit for ``pulse_s`` each, each from near
    rest and followed by ``free_s`` of free motion at 0 N; the window's samples come first, so
    that the encoders and the load cell are judged over all the motion seen. Before each pulse
    the driver is asked to reset to the centre of the window's swing at rest.

    A pulse is judged over its first ``pulse_s`` of applied force: a suite late with its next
    answer holds the force longer on a realtime driver, which then does not matter."""
    ctx = s.ctx
    cid = "ACT-DIRECTION"
    rate = float(ctx.param("rate_hz"))
    force = ctx.tol(cid, "fraction_of_limit") * float(ctx.param("force_limit"))
    n_pulse = max(1, round(ctx.tol(cid, "pulse_s") * rate))
    n_free = max(1, round(ctx.tol(cid, "free_s") * rate))
    n_settle = round(ctx.tol(cid, "settle_s") * rate)
    rest_v = ctx.tol(cid, "rest_v_p_m_s")
    tol = ctx.tol("CMD-RESPONSE", "force_abs_n")
    start = s.mark()
    marks: list[tuple[float, Mark]] = []
    settle_v = 0.0
    # The centre of the window's swing: near the mechanism's rest angle.
    rest_theta = None
    if w.arrays is not None and len(w.arrays.theta):
        rest_theta = 0.5 * float(np.min(w.arrays.theta) + np.max(w.arrays.theta))
    for f in (force, -force):
        if rest_theta is not None:
            _reset_to_rest(s, rest_theta)
        settle_v = max(settle_v, _settle(s, rest_v, n_settle))
        m = s.switch(Policy(answer=True, force=0.0, queue=[f] * n_pulse))
        marks.append((f, m))
        s.wait_samples(m, n_pulse + n_free)
    end = s.mark()
    js = list(w.js) + s.probe.js[start.js : end.js]
    lo, hi = js[0].stamp_ns, js[-1].stamp_ns
    rods = [r for r in s.probe.rods if lo <= r.stamp_ns <= hi]
    arrays = chk.joint_arrays(js, JOINTS)
    rx, ry = _rod_columns(js, rods)
    offset = len(w.js) - start.js
    applied = np.abs(arrays.piston_effort[:, None] - np.array([force, -force])) <= tol
    pulses = []
    for k, (f, m) in enumerate(marks):
        lo_i, hi_i = m.js + offset, end.js + offset
        hits = np.nonzero(applied[lo_i:hi_i, k])[0] + lo_i
        if not len(hits) or hits[0] == 0:
            pulses.append(Pulse(f, -1, -1))
            continue
        first = int(hits[0])
        last = first
        while last + 1 < min(len(applied), first + n_pulse) and applied[last + 1, k]:
            last += 1
        pulses.append(Pulse(f, first - 1, last))
    return Motion(
        arrays=arrays,
        rod_x=rx,
        rod_y=ry,
        pulses=tuple(pulses),
        settled=settle_v <= rest_v,
        settle_v_p=settle_v,
    )


def _v_p(rec: JointRecord) -> float:
    if itf.PISTON_JOINT not in rec.names:
        return 0.0
    return abs(rec.velocity[rec.names.index(itf.PISTON_JOINT)])


def fault_hold(s: Session, latched: bool) -> FaultHold:
    """Command ``s.force`` again after the watchdog phase and record what the driver does with
    it over FAULT-LATCHED's ``samples`` (``latched``: the watchdog left COMMAND_TIMEOUT latched)."""
    m = s.switch(Policy(answer=True, force=s.force))
    n = int(s.tol("FAULT-LATCHED", "samples"))
    s.wait_samples(m, n)
    # The statuses and diagnostics the driver sent after its first sample past the switch.
    first = s.probe.js[m.js].stamp_ns if len(s.probe.js) > m.js else s.latest_stamp()
    s.fresh_status(s.latest_stamp(), timeout=3.0)
    s.wait(lambda: bool(s.probe.diag) and s.probe.diag[-1].received_ns >= m.t_ns, 3.0)
    _, efforts = s.arrays(m)
    return FaultHold(
        latched=latched,
        force=s.force,
        efforts=tuple(float(e) for e in efforts),
        statuses=tuple(st for st in s.probe.status if st.stamp_ns >= first),
        diags=tuple(d for d in s.probe.diag if d.received_ns >= m.t_ns),
    )


def node_seen(s: Session) -> NodeSeen:
    """Wait up to the discovery timeout for the driver's node; the other nodes seen."""
    found = s.wait(
        lambda: (s.node_name, s.ns) in s.probe.get_node_names_and_namespaces(),
        s.args.discovery_timeout,
        what=f"the plant node {s.fqn}",
    )
    others = sorted(
        f"{ns.rstrip('/')}/{n}"
        for n, ns in s.probe.get_node_names_and_namespaces()
        if not n.startswith(NODE_NAME)
    )
    return NodeSeen(found, tuple(others))


def graph_view(s: Session) -> GraphView:
    """The endpoints of every contract topic in the driver's namespace, now."""
    names: dict[str, str] = {}
    pubs: dict[str, tuple[Endpoint, ...]] = {}
    subs: dict[str, tuple[Endpoint, ...]] = {}
    for key, spec in s.contract.topics.items():
        name = resolve(spec["name"])
        names[key] = join(s.ns, name)
        for publishers, into in ((True, pubs), (False, subs)):
            infos = s.endpoints(name, publishers)
            own = {id(i) for i in s.own(infos)}
            into[key] = tuple(
                Endpoint(
                    node=f"{i.node_namespace.rstrip('/')}/{i.node_name}",
                    own=id(i) in own,
                    topic_type=i.topic_type,
                    reliability=i.qos_profile.reliability.name,
                    durability=i.qos_profile.durability.name,
                )
                for i in infos
            )
    return GraphView(full_names=names, publishers=pubs, subscribers=subs)


def served(s: Session) -> Served:
    """The services of the driver's node; waits up to the discovery timeout for the contract's
    (a driver just configured creates them after its topics, and their discovery may come
    later: seen at load ~10)."""
    names = {
        key: join(s.ns, resolve(spec["name"]))
        if "name" in spec
        else join(s.fqn, spec["node_relative"])
        for key, spec in s.contract.services.items()
    }

    def now() -> Served:
        try:
            by_node = s.probe.get_service_names_and_types_by_node(s.node_name, s.ns)
        except NodeNameNonExistentError:
            # rcl's graph names no such node at this instant (a second plant of the same name
            # discovered or leaving, seen on a fresh clone): none of its services seen yet.
            by_node = []
        return Served(names, {n: tuple(types) for n, types in by_node})

    s.wait(lambda: not missing_services(s.ctx, now()), s.args.discovery_timeout)
    return now()
