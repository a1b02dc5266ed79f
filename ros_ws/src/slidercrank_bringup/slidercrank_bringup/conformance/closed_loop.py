"""The closed-loop phase (``--closed-loop S``): the project's controller and recorder against the
driver, as the main job runs them (the graph file's nodes, moved into the driver's namespace),
for S seconds of mechanism time; what it saw as a frozen :class:`ClosedLoop`.

The suite answers until the controller's command publisher and sample subscription are matched,
then falls silent; it answers again before the controller stops (so that the driver's watchdog
stays fed), and the recorder stops last and finishes its bag.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from slidercrank_bringup.conformance.observations import ClosedLoop
from slidercrank_bringup.conformance.probe import Policy
from slidercrank_bringup.conformance.session import Session
from slidercrank_bringup.graph import DEFAULT_GRAPH, Graph, load_graph
from slidercrank_bringup.runner import STOP_ORDER
from slidercrank_interface import contract_qos as itf

#: How long after the suite falls silent a hand-over fault is cleared, beyond the driver's
#: command_timeout [s]: matched is not answering (a controller's first command came 0.86 s after
#: its endpoints matched, on a fresh clone), and a watchdog trip in that gap is the suite's doing.
HANDOVER_S = 2.0


def _specs(s: Session, out: Path) -> dict[str, Any]:
    specs = load_graph(DEFAULT_GRAPH)
    rec, ctrl = specs["recorder"], specs["controller"]
    for spec in (rec, ctrl):
        spec.namespace = s.ns
    rec.args += ["-o", str(out / "bag")]
    if s.mode == "lockstep":
        rec.args.append("--use-sim-time")
        ctrl.parameters["use_sim_time"] = True
    return {"recorder": rec, "controller": ctrl}


def _command_timing(run: Any, lo_ns: int, hi_ns: int) -> tuple[float | None, float | None]:
    """The controller's largest gap between commands and oldest answered sample [s] among its
    commands stamped in (``lo_ns``, ``hi_ns``] (None, None: none recorded)."""
    cmd = run.commands
    if cmd is None or not len(cmd):
        return None, None
    t = np.asarray(cmd.t, dtype=float)
    origin = run.time_origin_ns * 1e-9
    sel = (t + origin > lo_ns * 1e-9) & (t + origin <= hi_ns * 1e-9)
    if not np.any(sel):
        return None, None
    ts = np.sort(t[sel])
    gap = float(np.max(np.diff(ts))) if len(ts) > 1 else 0.0
    age = float(np.max(t[sel] - np.asarray(cmd.sample_t, dtype=float)[sel]))
    return gap, age


def _lost(
    bag: Path, namespace: str, lo_ns: int = 0, hi_ns: int = 0
) -> tuple[dict[str, int | None], dict[str, int], tuple[float | None, float | None]]:
    """Messages lost in the recording: for the sensor topics the samples missing inside the
    recorded run of stamps (the driver ran before the recorder joined, so its own counter
    counts more than the bag can hold), for the commands the controller's ``commands_sent``
    against the bag (the controller started after the recorder); and the controller's command
    timing between the stamps (:func:`_command_timing`)."""
    from slidercrank_analysis.analysis import run_data_from_bag, topic_counts

    run = run_data_from_bag(bag, namespace=namespace)
    counts = topic_counts(run)
    ns = namespace.rstrip("/")
    sensors = [f"{ns}/{t}" for t in (itf.TOPIC_JOINT_STATES, itf.TOPIC_ROD_LOAD)]
    cmd = f"{ns}/{itf.TOPIC_ACTUATOR_COMMAND}"
    lost: dict[str, int | None] = {t: counts[t].gaps if t in counts else None for t in sensors}
    lost[cmd] = counts[cmd].lost if cmd in counts else None
    recorded = {t: counts[t].recorded for t in [*sensors, cmd] if t in counts}
    return lost, recorded, _command_timing(run, lo_ns, hi_ns)


def run_closed_loop(s: Session, seconds: float) -> ClosedLoop:
    """Run the controller and the recorder against the driver for ``seconds`` of its samples."""
    out = Path(tempfile.mkdtemp(prefix="slidercrank-conformance-loop-"))
    specs = _specs(s, out)
    graph = Graph(dict(os.environ), out / "logs")
    rate = float(s.param("rate_hz"))
    probe = s.probe
    jst = f"{s.ns.rstrip('/')}/{itf.TOPIC_JOINT_STATES}"
    cmd = f"{s.ns.rstrip('/')}/{itf.TOPIC_ACTUATOR_COMMAND}"
    failure = ""
    lags = s.answer_lags()
    lag_p99 = float(np.percentile(lags, 99)) if len(lags) else None
    first = 0
    t_end = 0
    try:
        graph.start(specs["recorder"])
        subs0 = 1  # the suite's own
        if not s.wait(lambda: probe.count_subscribers(jst) > subs0, 30.0):
            failure = "the recorder never subscribed to the samples"
        graph.start(specs["controller"])
        ok = s.wait(
            lambda: probe.count_publishers(cmd) >= 2 and probe.count_subscribers(jst) >= 3,
            30.0,
        )
        if not ok and not failure:
            failure = "the controller never joined the driver's topics"
        dead = graph.failed()
        if dead is not None:
            failure = f"{dead.spec.key} exited with {dead.returncode}: {dead.tail()}"
        if not failure:
            s.switch(Policy(answer=False))
            # The hand-over: while the suite and the controller both answered, the driver may
            # rightly have latched SECOND_COMMANDER (docs/contract.md). That fault is the suite's
            # own doing: the controller commands alone for a moment, what the hand-over latched
            # is cleared, and the loop is judged from then on.
            handover_s = HANDOVER_S + float(s.param("command_timeout"))
            s.wait_samples(s.mark(), max(1, round(handover_s * rate)))
            s.ensure_clear("LOOP-CLOSED (the hand-over from the suite to the controller)")
            m = s.mark()
            first = probe.js[m.js - 1].stamp_ns if m.js else 0
            n = round(seconds * rate)
            deadline = time.monotonic() + s.sample_timeout(n) + seconds
            while len(probe.js) - m.js < n and time.monotonic() < deadline:
                dead = graph.failed()
                if dead is not None:
                    failure = f"{dead.spec.key} exited with {dead.returncode}: {dead.tail()}"
                    break
                time.sleep(0.05)
            t_end = s.latest_stamp()
            s.fresh_status(t_end, timeout=3.0)
            js = probe.js[m.js :]
    finally:
        s.switch(Policy(answer=True, force=0.0))
        codes = graph.stop(tuple(k for k in STOP_ORDER if k in specs))
    if failure:
        return ClosedLoop(seconds, failure, mode=s.mode, bag=str(out / "bag"))
    if codes.get("recorder") != 0:
        return ClosedLoop(seconds, f"the recorder exited with {codes.get('recorder')}")
    crank = [r.names.index(itf.CRANK_JOINT) if itf.CRANK_JOINT in r.names else -1 for r in js]
    theta = tuple(r.position[i] for r, i in zip(js, crank, strict=True) if i >= 0)
    t_s = tuple(r.stamp_ns * 1e-9 for r, i in zip(js, crank, strict=True) if i >= 0)
    lost, recorded, (gap, age) = _lost(out / "bag", s.ns, first, t_end)
    return ClosedLoop(
        seconds=seconds,
        failure="",
        statuses=tuple(st for st in probe.status if first < st.stamp_ns <= t_end),
        theta=theta,
        t_s=t_s,
        lost=lost,
        recorded=recorded,
        bag=str(out / "bag"),
        mode=s.mode,
        suite_lag_p99_s=lag_p99,
        command_gap_max_s=gap,
        command_age_max_s=age,
    )
