"""The swap-in contract, proven over the real graph: the conformance suite as a process against
the emulator (realtime, lockstep), a bag replay, and a plant broken on purpose; and the controller,
unchanged, closing the loop against the emulator renamed in configuration only.

Each test prints the suite's report (``pytest -s`` or ``-rP`` shows it).
"""

from __future__ import annotations

import json
import math
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.time import Time

from helpers import GIVE_UP_S, Process, console_script, wait_until
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bringup.conformance.contract import load_contract
from slidercrank_bringup.graph import Graph, load_graph
from slidercrank_interface import contract_qos as itf
from slidercrank_msgs.msg import ControllerStatus, PlantStatus

pytestmark = pytest.mark.graph

HERE = Path(__file__).resolve().parent
CONTRACT = load_contract()
ALL = set(CONTRACT.ids)
READ_ONLY_APPLICABLE = {
    "IF-SENSOR-TOPICS",
    "QOS-JOINT-STATES",
    "QOS-ROD-LOAD",
    "DATA-LAYOUT",
    "DATA-RANGE",
    "DATA-KINEMATICS-POSITION",
    "DATA-KINEMATICS-VELOCITY",
    "ENC-CONSISTENCY",
    "ROD-LOAD-SENSOR",
    "STAMP-PAIRED",
    "STAMP-MONOTONIC",
    "STAMP-PERIOD",
    "STAMP-CLOCK",
    "TIME-RATE",
    "TIME-JITTER",
}
LOCKSTEP_NOT_APPLICABLE = {"TIME-RATE", "TIME-JITTER", "CMD-HOLD", "LOOP-CLOSED"}
"""In lockstep the closed loop is its own option (--closed-loop S), off by default."""
# Lockstep: the plant's wait for an answer is still wall time, and the suite (a Python process)
# was seen answering up to 2.3 s late (p50 1.5 s) at a load average of 35 on the two cores,
# which latched spontaneous timeouts under the default 2 s. 8 s keeps CMD-WATCHDOG's check of
# the lockstep wait (it waits that long once) and no longer races the machine.
LOCKSTEP = ("-p", "clock_mode:=lockstep", "-p", "lockstep_wait_timeout:=8.0")


def run_suite(tmp_path: Path, name: str, *args: str) -> tuple[int, dict]:
    """Run ``slidercrank-conformance`` as a process; return its exit code and JSON report."""
    report = tmp_path / f"{name}.json"
    proc = Process(
        [console_script("slidercrank-conformance"), "--json", str(report), *args],
        log=tmp_path / f"{name}.log",
    )
    try:
        rc = proc.wait_exit("the conformance suite to end")
    finally:
        proc.stop()
    print(f"\n===== slidercrank-conformance {' '.join(args)} (exit {rc})\n{proc.output()}")
    assert report.exists(), proc.output()
    return rc, json.loads(report.read_text())


def statuses(report: dict) -> dict[str, str]:
    return {c["id"]: c["status"] for c in report["clauses"]}


def by_status(report: dict, status: str) -> set[str]:
    return {cid for cid, s in statuses(report).items() if s == status}


def plant(tmp_path: Path, name: str, *ros_args: str, script: str | None = None) -> Process:
    exe = [sys.executable, str(HERE / script)] if script else [console_script("slidercrank-plant")]
    return Process([*exe, "--ros-args", *ros_args], log=tmp_path / f"{name}.log")


def test_contract_file_is_consistent_with_the_suite_and_the_docs():
    # Every clause has a registered check (tests/core/test_conformance_registry.py proves it one
    # to one), a section in docs/contract.md and resolvable names.
    from slidercrank_bringup.conformance.contract import resolve
    from slidercrank_bringup.conformance.registry import registry

    doc = (Path(__file__).resolve().parents[2] / "docs" / "contract.md").read_text()
    assert set(registry()) == ALL
    for cid in CONTRACT.ids:
        assert f"`{cid}`" in doc, f"{cid} is not in docs/contract.md"
    for spec in list(CONTRACT.topics.values()) + list(CONTRACT.services.values()):
        if "name" in spec:
            assert isinstance(resolve(spec["name"]), str)
        if "qos" in spec:
            assert resolve(spec["qos"]).depth > 0
    ro = {c.id for c in CONTRACT.clauses if c.read_only_applicable}
    assert ro == READ_ONLY_APPLICABLE


# Realtime on a shared 2-core machine: scheduling stalls of the plant or the suite reach 0.1-0.4 s
# under load (measured here while other test runs shared the machine). With the default 0.1 s
# command timeout such a stall trips the watchdog - rightly, but that is the machine, not the
# contract. The realtime runs therefore give the emulator a 0.5 s timeout (the jitter and
# stamp-offset bounds scale with it: half of it) and allow the same 0.25 s for a stall in the
# command response and the watchdog trip; the contract's own defaults are for the rig.
REALTIME_SHARED_MACHINE = ("-p", "command_timeout:=0.5")
STALL_S = 0.25
STALL_ALLOWANCE = [
    f"--set={key}={STALL_S}"
    for key in (
        "CMD-RESPONSE.realtime_latency_s",
        "CMD-WATCHDOG.realtime_margin_s",
        "CMD-WATCHDOG-FRESH.realtime_margin_s",
    )
]
# The clauses a loaded machine cannot spoil: the graph interface, QoS, and the samples' content
# and order. Every other one is judged on answers arriving in time (or, for the stamp clauses,
# on a reader that keeps up within its queue).
UNTIMED = {c for c in ALL if c.split("-")[0] in ("IF", "QOS", "DATA")} | {"STAMP-MONOTONIC"}


def suite_answer_lag_max(report: dict) -> float | None:
    """The suite's own measured answer lag (sample sent -> answer sent), max, in seconds."""
    found = re.search(r"suite answer lag .* max ([0-9.]+) ms over", report["header"]["notes"])
    return float(found.group(1)) * 1e-3 if found else None


def loop_closed_blocked_by_the_machine(report: dict) -> set[str]:
    """``{"LOOP-CLOSED"}`` when the suite itself reported it blocked by the machine (its own
    answers late at p99 beyond LOOP-CLOSED's ``machine_lag_p99_s`` while the driver missed
    deadlines, or a watchdog trip after the controller fell silent: docs/contract.md §13),
    said on stdout; else the empty set. A failed LOOP-CLOSED is never excused here."""
    c = next(c for c in report["clauses"] if c["id"] == "LOOP-CLOSED")
    if c["status"] != "blocked" or not c["detail"].startswith("blocked by the machine"):
        return set()
    print(f"\nLOOP-CLOSED {c['detail']}")
    return {"LOOP-CLOSED"}


def test_emulator_realtime_renamed_in_configuration_conforms(tmp_path):
    """Realtime is the subject. Allows: when the suite measured its own answers, in this run,
    later than the stall allowance (STALL_S), this machine was too loaded to judge timing: then
    only the UNTIMED clauses must pass, and the test prints what it could not judge. Otherwise
    every clause must pass (and the failure message quotes the measured lag), TIME-RATE
    excepted as far as the plant's own lateness (send instant - stamp) varied in this run: a
    stall of the plant and its catch-up move the rate of a 2 s window."""
    # The emulator under another namespace and node name, chosen by remapping only.
    p = plant(
        tmp_path, "plant", "-r", "__ns:=/rig", "-r", "__node:=rig_driver", *REALTIME_SHARED_MACHINE
    )
    try:
        rc, report = run_suite(
            tmp_path,
            "realtime",
            "--namespace",
            "/rig",
            "--node-name",
            "rig_driver",
            "--window",
            "2",
            "--dump",
            str(tmp_path / "dump.json"),
            *STALL_ALLOWANCE,
        )
    finally:
        assert p.stop() == 0, p.output()
    assert report["header"]["clock mode"] == "realtime"
    rate = next(c for c in report["clauses"] if c["id"] == "TIME-RATE")
    if rate["status"] == "fail":
        # A stall of the plant itself, then its catch-up, moves the rate of a 2 s window: allowed
        # as far as the plant's own lateness (send instant - stamp) in this run explains it.
        js = json.loads((tmp_path / "dump.json").read_text())["joint_states"]
        late = [(r["source_ns"] - r["stamp_ns"]) * 1e-9 for r in js]
        stall = max(late) - min(late)
        v = rate["values"]
        off = abs(v["rate_hz"] - v["nominal_hz"]) * v["span_s"] / v["nominal_hz"]  # [s]
        assert off <= stall, (
            f"TIME-RATE {rate['detail']}: {off:.3f} s off, the plant's own lateness in this run "
            f"varied by only {stall:.3f} s"
        )
        print(f"\nTIME-RATE off by {off:.3f} s: the plant's measured stall {stall:.3f} s")
        excused = {"TIME-RATE"}
    else:
        excused = set()
    machine = loop_closed_blocked_by_the_machine(report)
    lag = suite_answer_lag_max(report)
    if lag is not None and lag > STALL_S:
        # This run cannot judge the driver's timing: only the untimed clauses are proven.
        assert by_status(report, "pass") >= UNTIMED, (statuses(report), f"answer lag {lag} s")
        not_judged = sorted(ALL - by_status(report, "pass"))
        print(f"\nthe suite answered up to {lag:.3f} s late (allowance {STALL_S} s): {not_judged}")
        return
    assert by_status(report, "pass") | excused | machine == ALL, (
        statuses(report),
        f"the suite's own answers were at most {lag} s late in this run (allowance {STALL_S} s)",
    )
    assert (rc == 0 and report["conforms"]) or (
        (excused or machine)
        and by_status(report, "fail") <= excused
        and by_status(report, "blocked") <= machine
    )


def test_emulator_lockstep_conforms(tmp_path):
    # SRV-CLEAR-FAULT once failed here ("2 N never appeared"), for two reasons: a clear landing
    # as the faulted plant's wait ended latched a new timeout (fixed in the plant, node test
    # test_a_clear_landing_as_the_lockstep_wait_ends_latches_no_new_timeout), and a suite some
    # 30 ms behind the faulted plant (which runs on without waiting) judged only samples still
    # queued from before the clear (now judged from the first sample sent after the answer).
    p = plant(tmp_path, "plant", *LOCKSTEP)
    try:
        rc, report = run_suite(tmp_path, "lockstep", "--window", "2")
    finally:
        p.stop()
    assert by_status(report, "n/a") == LOCKSTEP_NOT_APPLICABLE, statuses(report)
    assert by_status(report, "pass") == ALL - LOCKSTEP_NOT_APPLICABLE, statuses(report)
    assert rc == 0


def test_broken_plant_fails_exactly_on_its_defects(tmp_path):
    # Wrong units (mm), no watchdog, best-effort sensor QoS (tests/graph/broken_plant.py).
    # In lockstep: what is proven is the suite's verdict on each defect, not the machine's
    # timing, and in realtime a stalled run failed CMD-RESPONSE on this machine's load (which
    # then blocked the watchdog clauses). Lockstep's no-watchdog shows twice: no answer -> the
    # plant waits for ever holding the force (CMD-WATCHDOG); NaN answers -> the held force is
    # never dropped on plant time (CMD-WATCHDOG-FRESH).
    # Its lockstep_wait_timeout latches nothing (it waits for ever): the value only sizes the
    # suite's wait for a drop that never comes, so 2 s instead of LOCKSTEP's 8 s.
    lockstep = ("-p", "clock_mode:=lockstep", "-p", "lockstep_wait_timeout:=2.0")
    p = plant(tmp_path, "broken", *lockstep, script="broken_plant.py")
    try:
        rc, report = run_suite(tmp_path, "broken", "--window", "2")
    finally:
        p.stop()
    units = {"DATA-RANGE", "DATA-KINEMATICS-POSITION", "DATA-KINEMATICS-VELOCITY"}
    watchdog = {"CMD-WATCHDOG", "CMD-WATCHDOG-FRESH"}
    qos = {"QOS-JOINT-STATES", "QOS-ROD-LOAD"}
    # Without a watchdog no fault can be provoked: what needs one is blocked, not passed; and a
    # piston in millimetres gives the pulses and the rod-load sign no scale (they need DATA-RANGE).
    blocked = {"FAULT-LATCHED", "SRV-CLEAR-FAULT", "ACT-DIRECTION", "ROD-LOAD-SENSOR"}
    assert report["header"]["clock mode"] == "lockstep"
    assert by_status(report, "fail") == units | watchdog | qos, statuses(report)
    assert by_status(report, "blocked") == blocked, statuses(report)
    assert by_status(report, "n/a") == LOCKSTEP_NOT_APPLICABLE, statuses(report)
    assert by_status(report, "pass") == (
        ALL - units - watchdog - qos - blocked - LOCKSTEP_NOT_APPLICABLE
    ), statuses(report)
    assert rc == 1 and not report["conforms"]
    details = {c["id"]: c["detail"] for c in report["clauses"]}
    assert "best_effort" in details["QOS-JOINT-STATES"]
    assert "never dropped to 0 N" in details["CMD-WATCHDOG"]
    assert "never dropped to 0 N" in details["CMD-WATCHDOG-FRESH"]
    values = {c["id"]: c["values"] for c in report["clauses"]}
    assert values["CMD-WATCHDOG"]["timeout_s"] == 2.0, values["CMD-WATCHDOG"]


class Watcher:
    """An in-test node keeping the messages of a few topics: ``latest`` and ``history``."""

    def __init__(self, context: object, namespace: str) -> None:
        self.node = Node("test_watcher", namespace=namespace, context=context)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.node)
        self.latest: dict[str, object] = {}
        self.history: dict[str, list[Any]] = {}

    def follow(self, msg_type: type, topic: str) -> None:
        kept = self.history.setdefault(topic, [])

        def keep(msg: object) -> None:
            self.latest[topic] = msg
            kept.append(msg)

        self.node.create_subscription(msg_type, topic, keep, itf.STATUS_QOS)

    def spin_until(self, pred, timeout: float, what: str) -> None:
        wait_until(pred, timeout, lambda: self.executor.spin_once(timeout_sec=0.05), what)

    def close(self) -> None:
        self.executor.remove_node(self.node)
        self.node.destroy_node()
        self.executor.shutdown()


def test_replay_of_a_recorded_run_passes_the_sensor_clauses(tmp_path, rclpy_context):
    bag = tmp_path / "bag"
    ns = itf.DEFAULT_NAMESPACE
    topics = [f"{ns}/{itf.TOPIC_JOINT_STATES}", f"{ns}/{itf.TOPIC_ROD_LOAD}"]
    rec = Process(
        [console_script("slidercrank-record"), *topics, "-o", str(bag)], log=tmp_path / "rec.log"
    )
    ctrl = Process([console_script("slidercrank-controller")], log=tmp_path / "controller.log")
    # Recorded in lockstep: a realtime recording on a loaded shared machine carries the
    # emulator's own stalls (a 0.4 s gap in its send instants was seen here), which a replay
    # reproduces faithfully and the suite then rightly fails on TIME-JITTER. Lockstep stamps are
    # simulated time, so the timing clauses do not apply and the rest is deterministic. The plant
    # waits for both readers (controller, recorder), so the bag starts at sample 0.
    emu = plant(tmp_path, "plant", "-p", "clock_mode:=lockstep", "-p", "wait_for_subscribers:=2")
    watcher = Watcher(rclpy_context, ns)
    watcher.follow(PlantStatus, itf.TOPIC_PLANT_STATUS)
    try:
        watcher.spin_until(
            lambda: (
                getattr(watcher.latest.get(itf.TOPIC_PLANT_STATUS), "samples_published", 0) >= 4500
            ),
            GIVE_UP_S,
            "4.5 s of samples recorded",
        )
        rec.send_signal(signal.SIGINT)
        assert rec.wait_exit("the recorder to end") == 0, rec.output()
    finally:
        watcher.close()
        for p in (emu, ctrl, rec):
            p.stop()
    counts = {
        t["topic_metadata"]["name"]: t["message_count"]
        for t in read_metadata_yaml(bag)["topics_with_message_count"]
    }
    assert min(counts.values()) >= 4000, counts

    suite = Process(
        [
            console_script("slidercrank-conformance"),
            "--read-only",
            "--window",
            "2",
            "--json",
            str(tmp_path / "replay.json"),
        ],
        log=tmp_path / "replay-suite.log",
    )
    replay = Process(
        [console_script("slidercrank-replay"), str(bag), "--wait-for-subscribers", "30"],
        log=tmp_path / "replay.log",
    )
    try:
        rc = suite.wait_exit("the conformance suite to end")
    finally:
        suite.stop()
        replay.stop()
    print(f"\n===== slidercrank-conformance --read-only (exit {rc})\n{suite.output()}")
    report = json.loads((tmp_path / "replay.json").read_text())
    timing = {"TIME-RATE", "TIME-JITTER"}
    assert report["header"]["clock mode"] == "lockstep"  # inferred from the stamps
    assert by_status(report, "pass") == READ_ONLY_APPLICABLE - timing, statuses(report)
    assert by_status(report, "n/a") == ALL - READ_ONLY_APPLICABLE | timing
    why = {c["id"]: c["detail"] for c in report["clauses"] if c["status"] == "n/a"}
    assert {why[c] for c in ALL - READ_ONLY_APPLICABLE} == {"read-only source: takes no commands"}
    assert rc == 0


def test_controller_closes_the_loop_against_the_emulator_renamed_in_the_graph_file(
    tmp_path, rclpy_context
):
    # Only the graph file changes: the plant runs as /rig/rig_driver, the controller (default
    # name and namespace, its code and parameter file untouched) is remapped onto /rig's topics.
    graph_file = tmp_path / "graph.yaml"
    graph_file.write_text(
        yaml.safe_dump(
            {
                "namespace": "/slidercrank",
                "nodes": {
                    "controller": {
                        "executable": "slidercrank-controller",
                        "params_files": ["pkg://slidercrank_controller/config/controller.yaml"],
                        "parameters": {"use_sim_time": True},
                        "remaps": {
                            itf.TOPIC_JOINT_STATES: f"/rig/{itf.TOPIC_JOINT_STATES}",
                            itf.TOPIC_ROD_LOAD: f"/rig/{itf.TOPIC_ROD_LOAD}",
                            itf.TOPIC_ACTUATOR_COMMAND: f"/rig/{itf.TOPIC_ACTUATOR_COMMAND}",
                        },
                    },
                    "plant": {
                        "executable": "slidercrank-plant",
                        "name": "rig_driver",
                        "namespace": "/rig",
                        "params_files": ["pkg://slidercrank_plant/config/plant.yaml"],
                        "parameters": {"clock_mode": "lockstep"},
                    },
                },
            }
        )
    )
    import os

    specs = load_graph(graph_file)
    graph = Graph(dict(os.environ), tmp_path / "logs")
    watcher = Watcher(rclpy_context, "/slidercrank")
    watcher.follow(ControllerStatus, itf.TOPIC_CONTROLLER_STATUS)
    watcher.follow(PlantStatus, f"/rig/{itf.TOPIC_PLANT_STATUS}")
    try:
        graph.start(specs["controller"])
        graph.start(specs["plant"])

        # Rotation comes after 7.19 s of mechanism time (README), in lockstep at whatever pace
        # the machine gives: a load of 17 on the two cores once took more than the give-up for
        # it. So the wait gives up after GIVE_UP_S without a new plant sample, or once the plant
        # ran far past 7.19 s (not_rotating_samples), and says how far the loop had come.
        not_rotating_samples = 30_000
        progress = {"samples": -1, "since": time.monotonic()}

        def rotating() -> bool:
            st = watcher.latest.get(itf.TOPIC_CONTROLLER_STATUS)
            assert graph.failed() is None, graph.failed().tail()
            plant_st = watcher.latest.get(f"/rig/{itf.TOPIC_PLANT_STATUS}")
            n = getattr(plant_st, "samples_published", -1)
            if n != progress["samples"]:
                progress.update(samples=n, since=time.monotonic())
            stalled = time.monotonic() - progress["since"]
            assert stalled < GIVE_UP_S and n < not_rotating_samples, (
                f"not rotating after {n} plant samples, none new for {stalled:.0f} s: last "
                f"plant status {plant_st}, last controller status {st}"
            )
            return bool(st is not None and st.rotating)

        watcher.spin_until(rotating, math.inf, "the controller to report rotation")

        # Node names travel on their own discovery topic and may come after the data (seen
        # once: the rig driver's samples and statuses received, its name not yet known).
        def nodes() -> set[str]:
            found = watcher.node.get_node_names_and_namespaces()
            return {f"{ns.rstrip('/')}/{n}" for n, ns in found}

        wanted = {"/rig/rig_driver", "/slidercrank/controller"}
        watcher.spin_until(lambda: wanted <= nodes(), GIVE_UP_S, "both node names")
        assert wanted <= nodes(), nodes()
        assert watcher.node.count_publishers("/slidercrank/joint_states") == 0
        assert watcher.node.count_publishers("/rig/joint_states") == 1
        ctrl = watcher.latest[itf.TOPIC_CONTROLLER_STATUS]
        st = watcher.latest[f"/rig/{itf.TOPIC_PLANT_STATUS}"]
        print(
            f"\nrotating after {st.samples_published / st.nominal_rate:.2f} s of mechanism "
            f"time, {ctrl.frequency:.2f} Hz, pulses {ctrl.pulse_height_positive:+.3f} / "
            f"{ctrl.pulse_height_negative:+.3f} N, commands sent {ctrl.commands_sent}, "
            f"plant fault {st.fault}"
        )
        assert ctrl.commands_sent > 1000
        assert st.fault == PlantStatus.FAULT_NONE
        # No command lost: in lockstep the plant has the answer to every sample before the one
        # its status went out with.
        assert st.commands_received >= st.samples_published - 1
        # Nor sent and not received, compared at one instant: each node publishes its status on
        # its own timer, so the latest two can be a second of mechanism time apart either way
        # (seen: controller 7.49 s, plant 8.50 s). The plant's last status stamped no later than
        # the controller's (both in simulated time) counts commands the controller had sent.
        t_ctrl = Time.from_msg(ctrl.header.stamp).nanoseconds
        before = [
            s
            for s in watcher.history[f"/rig/{itf.TOPIC_PLANT_STATUS}"]
            if Time.from_msg(s.header.stamp).nanoseconds <= t_ctrl
        ]
        assert before, f"no plant status stamped at or before the controller's {t_ctrl} ns"
        assert ctrl.commands_sent >= before[-1].commands_received, (ctrl, before[-1])
    finally:
        watcher.close()
        codes = graph.stop(("plant", "controller"))
    assert codes == {"plant": 0, "controller": 0}, codes


# One deliberately broken driver per mistake a first rig driver makes (tests/graph/broken_plant.py
# --defects), each of which the suite must fail in both clock modes, naming the clause; and what
# the message must say (the direction, the sign, the unit ...). Other clauses may fail beside it
# (a backwards encoder also breaks v_p = (dx_p/dtheta) theta_dot): only the named one is asserted.
DEFECTS = {
    "force-sign": ("ACT-DIRECTION", ["pushes the wrong way", "towards BDC"]),
    "rod-zero": ("ROD-LOAD-SENSOR", ["constant at 0 N", "dead or unconnected load cell"]),
    "self-clearing": ("FAULT-LATCHED", ["cleared itself on valid commands"]),
    "encoder-backwards": ("ENC-CONSISTENCY", ["theta runs against theta_dot", "counts backwards"]),
    "units": ("DATA-RANGE", ["metres"]),
    "missing-counter": ("CMD-NONFINITE", ["commands_rejected +0 for 3 sent"]),
    "diag-key": ("STATUS-DIAGNOSTICS", ["keys missing: ['applied_force [N]']"]),
    "no-watchdog": ("CMD-WATCHDOG", ["never dropped to 0 N"]),
    "best-effort": ("QOS-JOINT-STATES", ["best_effort"]),
    # A watchdog that trips at 0.8 x the command_timeout it reports (realtime 0.4 s of 0.5 s,
    # lockstep 80 ms of plant time): only NaN answers trip it early in both clocks.
    "early-watchdog": ("CMD-WATCHDOG-FRESH", ["earlier than the timeout"]),
}


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("defect", sorted(DEFECTS))
def test_each_broken_driver_fails_its_clause_with_the_mistake_named(tmp_path, defect, mode):
    clause_id, words = DEFECTS[defect]
    if mode == "lockstep":
        # Without a watchdog the lockstep wait latches nothing: 2 s only sizes the suite's wait.
        ros = (
            LOCKSTEP
            if defect != "no-watchdog"
            else (*LOCKSTEP[:2], "-p", "lockstep_wait_timeout:=2.0")
        )
        extra: list[str] = []
    else:
        ros = REALTIME_SHARED_MACHINE
        extra = [*STALL_ALLOWANCE, "--closed-loop", "0"]
    p = Process(
        [sys.executable, str(HERE / "broken_plant.py"), "--defects", defect, "--ros-args", *ros],
        log=tmp_path / "broken.log",
    )
    try:
        rc, report = run_suite(tmp_path, f"{defect}-{mode}", "--window", "2", *extra)
    finally:
        p.stop()
    result = next(c for c in report["clauses"] if c["id"] == clause_id)
    assert rc == 1 and not report["conforms"]
    assert result["status"] != "pass", (clause_id, result)
    lag = suite_answer_lag_max(report)
    if mode == "realtime" and result["status"] == "blocked" and lag is not None and lag > STALL_S:
        # A machine too loaded to judge realtime (the suite's own answers came later than the
        # stall allowance): the clause must then be blocked with its reason, never passed.
        print(
            f"\n{clause_id} blocked, the suite answered up to {lag:.3f} s late: {result['detail']}"
        )
        return
    assert result["status"] == "fail", (clause_id, result, statuses(report))
    for word in words:
        assert word in result["detail"], (word, result["detail"])
