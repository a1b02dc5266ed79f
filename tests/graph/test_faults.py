"""Graph tier: faults injected into the running graph (issue 7).

Plant, controller and recorder run as separate OS processes, started from the graph file exactly
as the main job starts them (:mod:`slidercrank_bringup.graph`). A probe node in the test process
watches ``plant_status``, ``controller_status`` and ``/diagnostics``; where a test needs it, it
also watches the commands or plays the controller (bad commands, runaway force). Every wait is on
the graph (counters, statuses, matching), never a bare sleep; every process is killed at the end.

Timing bounds are loose on purpose: the machine is a shared 2-core box, so a check like "force 0
within the command timeout" allows for the scheduling slack of three processes.
"""

from __future__ import annotations

import dataclasses
import math
import os
import signal
import subprocess
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import WrenchStamped
from lifecycle_msgs.msg import State as LifecycleState
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from helpers import console_script, wait_until
from slidercrank_bag.bag_format import read_metadata_yaml
from slidercrank_bag.baglib import read_bag
from slidercrank_bringup.graph import Graph, NodeProcess, load_graph
from slidercrank_bringup.runner import STOP_ORDER
from slidercrank_interface import interface as itf
from slidercrank_interface.convert import ns_from_time, time_from_ns
from slidercrank_interface.hardware import Fault
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.params import PlantParams
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant

pytestmark = pytest.mark.graph

# A namespace of this test session, chosen in configuration only (as the contract allows): the
# random domain id of conftest.py has been seen shared with another session on this machine
# (a foreign controller answered this plant's samples), which a namespace of our own rules out.
NS = f"/faults_{os.getpid()}"
JS, CMD = f"{NS}/joint_states", f"{NS}/actuator_command"
# A generous watchdog: with other jobs on the 2 cores, the Python controller's answers were seen
# up to 1.2 s late (median 80 ms), which trips plant.yaml's 0.1 s before any fault is injected.
# The default 0.1 s is exercised in the node tier (tests/nodes/test_plant_node.py).
COMMAND_TIMEOUT = 2.0  # [s]
SLACK = 0.05  # scheduling slack of one hand-over between processes on this machine [s]
# How far a process's handling of a message was seen to lag behind the recorder's (a Python
# executor starved by other jobs processes its 1 kHz backlog late) [s].
LOAD_ALLOWANCE = 0.5
START_TIMEOUT = 45.0  # process start (imports), discovery and the first samples [s]


# --- the probe: watches the graph, optionally plays the controller ---------------------------
class Probe(Node):
    """Statuses (and, on request, commands / joint states) with their monotonic receive times."""

    def __init__(
        self,
        context: object,
        *,
        commands: bool = False,
        answer: Callable[[JointState], list[tuple[float, Any]]] | None = None,
    ) -> None:
        super().__init__("fault_probe", namespace=NS, context=context)
        self.plant: list[tuple[float, PlantStatus]] = []
        self.controller: list[tuple[float, ControllerStatus]] = []
        self.diagnostics: list[tuple[float, DiagnosticStatus]] = []
        self.commands: list[tuple[float, ActuatorCommand]] = []
        self.joint_states: list[JointState] = []
        self.rod_loads: list[WrenchStamped] = []
        self.sent = 0
        self.answer = answer
        self.error: str | None = None
        self.create_subscription(
            PlantStatus, itf.TOPIC_PLANT_STATUS, self._stamped(self.plant), itf.STATUS_QOS
        )
        self.create_subscription(
            ControllerStatus,
            itf.TOPIC_CONTROLLER_STATUS,
            self._stamped(self.controller),
            itf.STATUS_QOS,
        )
        self.create_subscription(
            DiagnosticArray, itf.TOPIC_DIAGNOSTICS, self._on_diag, itf.DIAGNOSTICS_QOS
        )
        if commands:
            self.create_subscription(
                ActuatorCommand,
                itf.TOPIC_ACTUATOR_COMMAND,
                self._stamped(self.commands),
                itf.COMMAND_QOS,
            )
        if answer is not None:
            # Deep enough that a burst of ten commands per sample is never overwritten unsent.
            qos = QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE
            )
            self.pub = self.create_publisher(ActuatorCommand, itf.TOPIC_ACTUATOR_COMMAND, qos)
            self.create_subscription(
                JointState, itf.TOPIC_JOINT_STATES, self._on_js, itf.SENSOR_QOS
            )
            # The plant starts once both sensor topics have a reader.
            self.create_subscription(
                WrenchStamped, itf.TOPIC_ROD_LOAD, self.rod_loads.append, itf.SENSOR_QOS
            )

    @staticmethod
    def _stamped(store: list) -> Callable[[Any], None]:
        return lambda msg: store.append((time.monotonic(), msg))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic()
        self.diagnostics.extend((now, s) for s in msg.status)

    def _on_js(self, js: JointState) -> None:
        self.joint_states.append(js)
        assert self.answer is not None
        for force, stamp in self.answer(js):
            cmd = ActuatorCommand(force=force, sequence=self.sent)
            cmd.sample_stamp = stamp
            self.pub.publish(cmd)
            self.sent += 1

    # -- queries (main thread; the lists only grow, appends are atomic) --------------------------
    def plant_since(self, t: float) -> list[PlantStatus]:
        return [m for r, m in list(self.plant) if r >= t]

    def controller_since(self, t: float) -> list[ControllerStatus]:
        return [m for r, m in list(self.controller) if r >= t]

    def last_plant(self) -> PlantStatus | None:
        return self.plant[-1][1] if self.plant else None

    def plant_diagnostics_since(self, t: float) -> list[DiagnosticStatus]:
        return [s for r, s in list(self.diagnostics) if r >= t and f"{NS}/plant" in s.name]

    def call(self, srv_type: type, name: str, request: object, timeout: float = 15.0) -> Any:
        client = self.create_client(srv_type, name)
        try:
            wait_until(client.service_is_ready, timeout, what=f"service {name}")
            future = client.call_async(request)
            wait_until(future.done, timeout, what=f"the answer of {name}")
            return future.result()
        finally:
            self.destroy_client(client)


@pytest.fixture
def make_probe(rclpy_context) -> Iterator[Callable[..., Probe]]:
    """Build the probe; it spins on a background thread until the test ends."""
    made: list[tuple[Probe, SingleThreadedExecutor, threading.Thread]] = []

    def make(**kwargs: Any) -> Probe:
        probe = Probe(rclpy_context, **kwargs)
        executor = SingleThreadedExecutor(context=rclpy_context)
        executor.add_node(probe)
        thread = threading.Thread(target=_spin, args=(probe, executor), daemon=True)
        thread.start()
        made.append((probe, executor, thread))
        return probe

    yield make
    for probe, executor, thread in made:
        executor.shutdown(timeout_sec=5)
        thread.join(timeout=5)
        probe.destroy_node()
    for probe, _, _ in made:
        assert probe.error is None, f"the probe's callbacks failed:\n{probe.error}"


def _spin(probe: Probe, executor: SingleThreadedExecutor) -> None:
    # Ends when the executor is shut down at the end of the test; a failing callback ends it
    # early, and the test then fails on what the probe stopped seeing, plus this traceback.
    try:
        executor.spin()
    except Exception:
        if probe.context.ok():  # not an effect of the shutdown at the end
            probe.error = traceback.format_exc()


@pytest.fixture
def procs(tmp_path: Path) -> Iterator[Callable[..., NodeProcess]]:
    """Start nodes of the graph file (with changes); all are stopped or killed afterwards."""
    graph = Graph(dict(os.environ), tmp_path / "logs")

    def start(
        key: str,
        *,
        as_key: str | None = None,
        args: tuple[str, ...] = (),
        params_files: list[Path] | None = None,
        **parameters: object,
    ) -> NodeProcess:
        spec = load_graph()[key]
        spec.namespace = NS
        spec.args += list(args)
        spec.parameters.update(parameters)
        if params_files is not None:
            spec.params_files = params_files
        return graph.start(dataclasses.replace(spec, key=as_key or key))

    yield start
    graph.stop(STOP_ORDER, grace=10.0)


def kill(proc: NodeProcess) -> None:
    """SIGKILL a node's process group and reap it."""
    os.killpg(proc.popen.pid, signal.SIGKILL)
    assert proc.popen.wait(timeout=10) == -signal.SIGKILL


def alive(*nodes: NodeProcess) -> Callable[[], None]:
    """A ``step`` for :func:`wait_until` that fails at once when one of ``nodes`` died."""

    def check() -> None:
        for n in nodes:
            assert n.returncode is None, f"{n.spec.key} exited with {n.returncode}:\n{n.tail()}"
        time.sleep(0.02)

    return check


def wait_loop_closed(
    probe: Probe, since: float, *nodes: NodeProcess, commands: int = 500, what: str = "the loop"
) -> None:
    """Wait until a plant status since ``since`` shows ``commands`` received, no fault, active.

    On a time-out the message says what the probe saw of the graph.
    """

    def closed() -> bool:
        return any(
            s.commands_received >= commands
            and s.fault == Fault.NONE
            and s.lifecycle_state == LifecycleState.PRIMARY_STATE_ACTIVE
            for s in probe.plant_since(since)
        )

    try:
        wait_until(closed, START_TIMEOUT, alive(*nodes), f"{what} to close")
    except AssertionError as exc:
        seen = {
            "joint_states publishers / subscribers": (
                probe.count_publishers(JS),
                probe.count_subscribers(JS),
            ),
            "command publishers / subscribers": (
                probe.count_publishers(CMD),
                probe.count_subscribers(CMD),
            ),
            "last plant status": probe.last_plant(),
            "probe error": probe.error,
        }
        logs = "\n".join(f"--- {n.spec.key}:\n{n.tail()}" for n in nodes)
        raise AssertionError(f"{exc}; the probe saw {seen}\n{logs}") from None


def start_recorded_graph(
    procs: Callable[..., NodeProcess], probe: Probe, bag: Path
) -> tuple[NodeProcess, NodeProcess, NodeProcess]:
    """Recorder, controller, then plant (as the main job: the bag starts at sample 0)."""
    before = probe.count_subscribers(CMD)
    rec = procs("recorder", args=("-o", str(bag), "--chunk-interval", "0.2"))
    ctrl = procs("controller")
    wait_until(
        lambda: probe.count_subscribers(CMD) > before,
        START_TIMEOUT,
        alive(rec, ctrl),
        "the recorder to subscribe to the commands",
    )
    return rec, ctrl, procs("plant", wait_for_subscribers=2, command_timeout=COMMAND_TIMEOUT)


# --- controller killed ---------------------------------------------------------------------------
def test_controller_killed_zeroes_the_force_latches_the_fault_and_recovers_after_clearing(
    tmp_path, procs, make_probe
):
    probe = make_probe(commands=True)
    bag = tmp_path / "bag"
    rec, ctrl, plant = start_recorded_graph(procs, probe, bag)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, rec, ctrl, plant)
    # Kill early in a launch phase (it began at most ~12 samples ago and lasts ~50 ms), so the
    # force the plant holds is not 0 N even if a few more commands go out before the kill lands.
    wait_until(
        lambda: (
            len(probe.commands) >= 12
            and all(abs(c.force) > 0 for _, c in probe.commands[-3:])
            and probe.commands[-12][1].force == 0.0
            and time.monotonic() - probe.commands[-1][0] < 0.003
        ),
        20.0,
        what="a command of a launch phase",
    )
    kill(ctrl)
    t_kill, t_kill_ns = time.monotonic(), time.time_ns()

    wait_until(
        lambda: any(s.fault == Fault.COMMAND_TIMEOUT for s in probe.plant_since(t_kill)),
        10.0,
        alive(rec, plant),
        "the command-timeout fault",
    )
    wait_until(
        lambda: any(
            d.level == DiagnosticStatus.ERROR for d in probe.plant_diagnostics_since(t_kill)
        ),
        10.0,
        alive(rec, plant),
        "an ERROR on /diagnostics",
    )
    diag = next(
        d for d in probe.plant_diagnostics_since(t_kill) if d.level == DiagnosticStatus.ERROR
    )
    assert "no command for" in diag.message and "force set to 0 N" in diag.message
    values = {kv.key: kv.value for kv in diag.values}
    assert values["fault"] == "COMMAND_TIMEOUT" and values["command_timeouts"] == "1"
    faulted = probe.plant_since(t_kill)[-1]
    assert faulted.applied_force == 0.0 and faulted.command_timeouts == 1

    # The controller comes back: its commands are ignored while the fault is latched ...
    t_restart, t_restart_ns = time.monotonic(), time.time_ns()
    ctrl2 = procs("controller", as_key="controller-restarted")
    wait_until(
        lambda: any(
            s.commands_sent > 300 and not s.samples_stale for s in probe.controller_since(t_restart)
        ),
        START_TIMEOUT,
        alive(rec, plant, ctrl2),
        "the restarted controller to command",
    )
    received_before = probe.plant_since(t_restart)[-1].commands_received
    wait_until(
        lambda: probe.last_plant().commands_received > received_before + 100,
        10.0,
        alive(rec, plant, ctrl2),
        "the plant to receive the new commands",
    )
    ignored = probe.last_plant()
    assert ignored.fault == Fault.COMMAND_TIMEOUT and ignored.applied_force == 0.0
    # ... until the fault is cleared: then they are applied again.
    t_clear_ns = time.time_ns()
    res = probe.call(ClearFault, itf.SERVICE_CLEAR_FAULT, ClearFault.Request())
    assert res.success and res.cleared_fault == Fault.COMMAND_TIMEOUT
    # Meanwhile the unactuated mechanism came to rest, where act-and-wait has no turning point
    # to act on; the operator puts it back at the start state, as after a power cycle.
    start = rest_angle(PlantParams()) + 0.05
    reset = probe.call(ResetPlant, itf.SERVICE_RESET, ResetPlant.Request(theta0=start))
    assert reset.success, reset.message
    t_clear = time.monotonic()
    wait_until(
        lambda: any(
            s.fault == Fault.NONE and abs(s.applied_force) > 0 for s in probe.plant_since(t_clear)
        ),
        20.0,
        alive(rec, plant, ctrl2),
        "a non-zero applied force after clearing",
    )
    n_after = probe.last_plant().samples_published
    wait_until(
        lambda: probe.last_plant().samples_published > n_after + 1000,
        20.0,
        alive(rec, plant, ctrl2),
        "a second of closed loop",
    )
    final = probe.last_plant()
    assert final.fault == Fault.NONE and final.command_timeouts == 1

    for p in (plant, ctrl2):
        p.stop()
    assert rec.stop() == 0, rec.tail()

    arrays = read_bag(bag, topics=[JS, CMD])
    js, cmd = arrays[JS], arrays[CMD]
    killed = cmd.log_time < t_kill_ns  # the killed controller's commands
    assert killed.sum() > 500
    last_log = int(cmd.log_time[killed][-1])
    f_last = float(cmd["force"][killed][-1])
    assert f_last != 0.0  # killed in a launch phase
    effort, stamps = js["effort.piston_joint"], js.stamp_ns
    # The last force the plant applied before the fault is the dead controller's last command,
    # held (zero-order hold) for the command timeout, then 0 N until the fault was cleared, the
    # restarted controller's commands notwithstanding.
    before = stamps < t_clear_ns
    e, s = effort[before], stamps[before]
    last = int(np.flatnonzero(e != 0.0)[-1])
    assert e[last] == f_last
    first = last
    while first > 0 and e[first - 1] == f_last:
        first -= 1
    assert (s[last] - s[first]) * 1e-9 >= COMMAND_TIMEOUT - LOAD_ALLOWANCE
    assert (s[last + 1] - last_log) * 1e-9 <= COMMAND_TIMEOUT + LOAD_ALLOWANCE
    assert (s[-1] - s[last]) * 1e-9 > 1.0 and s[last] < t_restart_ns
    # The recorder kept recording through the fault: none missing.
    assert np.all(np.diff(stamps) == 1_000_000)


# --- recorder killed -----------------------------------------------------------------------------
def test_recorder_killed_leaves_plant_and_controller_running_and_the_bag_recovers(
    tmp_path, procs, make_probe
):
    probe = make_probe()
    bag = tmp_path / "bag"
    rec, ctrl, plant = start_recorded_graph(procs, probe, bag)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, rec, ctrl, plant, commands=1500)
    kill(rec)
    t_kill = time.monotonic()
    base, base_ctrl = probe.last_plant(), probe.controller[-1][1]
    # Two more seconds of closed loop: samples out, answers back, no fault, nothing stale.
    # (Throughput is not compared: on the shared machine it varies as much with or without the
    # recorder.)
    wait_until(
        lambda: (
            probe.last_plant().samples_published > base.samples_published + 2000
            and probe.last_plant().commands_received > base.commands_received + 1000
            and probe.controller[-1][1].commands_sent > base_ctrl.commands_sent + 1000
        ),
        30.0,
        alive(ctrl, plant),
        "two more seconds of closed loop",
    )
    after = probe.last_plant()
    assert after.fault == Fault.NONE and after.command_timeouts == 0
    assert after.commands_rejected == base.commands_rejected
    statuses = probe.controller_since(t_kill)
    assert not any(s.samples_stale for s in statuses)
    assert statuses[-1].samples_dropped == base_ctrl.samples_dropped
    res = probe.call(ClearFault, itf.SERVICE_CLEAR_FAULT, ClearFault.Request())
    assert res.success and res.cleared_fault == Fault.NONE  # its services still answer
    assert plant.returncode is None and ctrl.returncode is None

    assert not (bag / "metadata.yaml").exists()
    res = subprocess.run(
        [console_script("slidercrank-bag-recover"), str(bag)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stdout + res.stderr
    meta = read_metadata_yaml(bag)
    assert meta["custom_data"]["slidercrank.recovered"]
    arrays = read_bag(bag, topics=[JS, CMD])
    js, cmd = arrays[JS], arrays[CMD]
    assert len(js) > 1000
    assert np.all(np.diff(js.stamp_ns) == 1_000_000)  # the recovered prefix has no hole
    assert np.array_equal(cmd["sequence"], np.arange(len(cmd)))
    answered_ns = np.rint((cmd["sample_stamp"] - js.stamp[0]) * 1e3).astype(np.int64)
    assert np.array_equal(answered_ns, np.arange(len(cmd)))  # one command per sample, in order


# --- plant killed --------------------------------------------------------------------------------
def test_plant_killed_silences_the_controller_and_a_new_plant_closes_the_loop(
    tmp_path, procs, make_probe
):
    probe = make_probe(commands=True)
    ctrl = procs("controller")
    plant = procs("plant", command_timeout=COMMAND_TIMEOUT)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, ctrl, plant)
    kill(plant)
    t_kill, t_kill_ns = time.monotonic(), time.time_ns()
    wait_until(
        lambda: any(s.samples_stale for s in probe.controller_since(t_kill)),
        10.0,
        alive(ctrl),
        "the controller to report the plant lost",
    )
    t_stale = time.monotonic()
    stale = next(s for s in probe.controller_since(t_kill) if s.samples_stale)
    wait_until(
        lambda: len(probe.controller_since(t_stale + 1.0)) >= 2, 10.0, alive(ctrl), "statuses"
    )
    later = probe.controller_since(t_stale + 1.0)[-1]
    assert later.samples_stale and later.commands_sent == stale.commands_sent
    # After the plant died the controller only worked off the samples it had already received
    # (a starved executor lags), and it has sent nothing since it noticed the loss.
    late = [c for r, c in probe.commands if r > t_kill]
    assert all(ns_from_time(c.sample_stamp) < t_kill_ns for c in late)
    assert not [c for r, c in probe.commands if r > t_stale + SLACK]

    t_restart, t_restart_ns = time.monotonic(), time.time_ns()
    plant2 = procs("plant", as_key="plant-restarted", command_timeout=COMMAND_TIMEOUT)
    wait_loop_closed(probe, t_restart, ctrl, plant2, what="the loop with the new plant")
    wait_until(
        lambda: any(not s.samples_stale for s in probe.controller_since(t_restart)),
        10.0,
        alive(ctrl, plant2),
        "the controller to see samples again",
    )
    status = probe.last_plant()
    assert status.fault == Fault.NONE and status.commands_rejected == 0
    assert status.command_timeouts == 0
    # The commands answer the new plant's samples (stamps after its start), none an old one.
    wait_until(
        lambda: len([r for r, _ in probe.commands if r > t_restart]) >= 500,
        10.0,
        alive(ctrl, plant2),
        "the new commands",
    )
    new = [c for r, c in probe.commands if r > t_restart]
    assert all(ns_from_time(c.sample_stamp) > t_restart_ns for c in new)
    assert ctrl.returncode is None  # the same controller process throughout
    assert "controller restarts" in ctrl.log.read_text()


# --- bad commands --------------------------------------------------------------------------------
SPECIAL_VALUES = [math.nan, math.inf, -math.inf, 1e300, -1e300, 50.0]
WRONG_STAMPS = ["future", "far_past", "zero"]
NORMAL_FORCE, BURST_FORCE, WRONG_STAMP_FORCE = 0.1, 0.3, 1.0
FORCE_LIMIT = 2.0


class BadCommander:
    """Plays the controller: answers every sample with 0.1 N, and in between, by phase, the bad
    commands (each for REPEAT samples, then as many normal answers) or a burst of ten commands
    per sample."""

    BURST_SAMPLES = 300  # 0.3 s at 10 kHz
    REPEAT = 50  # the plant takes commands in batches when the GIL hands over late (load)

    def __init__(self) -> None:
        # Each bad command answers REPEAT samples in a row: a lone one may be superseded by the
        # next answer before the plant's next step when the plant works off a backlog.
        self.script: list[tuple[float, str]] = [
            item
            for item in [(v, "sample") for v in SPECIAL_VALUES]
            + [(WRONG_STAMP_FORCE, s) for s in WRONG_STAMPS]
            for _ in range(self.REPEAT)
        ]
        self.phase = "normal"
        self.k = 0
        self.burst_sent = 0
        self.specials_done = threading.Event()
        self.burst_done = threading.Event()

    def __call__(self, js: JointState) -> list[tuple[float, Any]]:
        stamp = js.header.stamp
        self.k += 1
        if self.phase == "specials" and self.script and self.k % (2 * self.REPEAT) < self.REPEAT:
            force, kind = self.script.pop(0)
            ns = ns_from_time(stamp)
            wrong = {"sample": ns, "future": ns + 10**9, "far_past": ns - 10 * 10**9, "zero": 0}
            if not self.script:
                self.specials_done.set()
            return [(force, time_from_ns(wrong[kind]))]
        if self.phase == "burst" and not self.burst_done.is_set():
            self.burst_sent += 10
            if self.burst_sent >= 10 * self.BURST_SAMPLES:
                self.burst_done.set()
            return [(BURST_FORCE, stamp)] * 10
        return [(NORMAL_FORCE, stamp)]


def test_bad_commands_are_rejected_or_clamped_and_counted_and_the_plant_stays_stable(
    tmp_path, procs, make_probe
):
    # A parameter file with two keys only: every other parameter keeps its default.
    params = tmp_path / "plant.yaml"
    params.write_text(
        f"/**:\n  ros__parameters:\n    force_limit: {FORCE_LIMIT}\n"
        f"    command_timeout: {COMMAND_TIMEOUT}\n"
    )
    commander = BadCommander()
    probe = make_probe(answer=commander)
    plant = procs("plant", params_files=[params])
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, plant, commands=300)
    base = probe.last_plant()
    assert base.force_limit == FORCE_LIMIT and base.nominal_rate == 1000.0  # default kept

    # NaN, +-inf, 1e300, -1e300, 50 N, then a valid force answering a wrong stamp.
    commander.phase = "specials"
    wait_until(commander.specials_done.is_set, 30.0, alive(plant), "the bad commands")
    sent = probe.sent
    wait_until(
        lambda: probe.last_plant().commands_received >= sent,
        20.0,
        alive(plant),
        "the plant to count every command sent",
    )
    bad = probe.last_plant()
    repeat = BadCommander.REPEAT
    assert bad.commands_rejected - base.commands_rejected == (3 + len(WRONG_STAMPS)) * repeat
    assert bad.commands_clamped - base.commands_clamped == 3 * repeat
    assert bad.fault == Fault.NONE and bad.command_timeouts == 0

    # Ten commands per sample: all valid, taken (the newest wins), nothing rejected.
    commander.phase = "burst"
    wait_until(commander.burst_done.is_set, 30.0, alive(plant), "the burst")
    n = probe.last_plant().samples_published
    wait_until(
        lambda: probe.last_plant().samples_published > n + 500,
        20.0,
        alive(plant),
        "samples after the burst",
    )
    sent = probe.sent
    # Every command of the burst arrives and is counted (the plant works its backlog off).
    wait_until(
        lambda: probe.last_plant().commands_received >= sent,
        20.0,
        alive(plant),
        "the plant to count the burst",
    )
    final = probe.last_plant()
    assert final.commands_rejected == bad.commands_rejected
    assert final.commands_clamped == bad.commands_clamped
    assert final.fault == Fault.NONE and final.command_timeouts == 0
    assert final.lifecycle_state == LifecycleState.PRIMARY_STATE_ACTIVE

    efforts = {js.effort[1] for js in probe.joint_states}
    # NaN, inf and the wrong-stamp 1 N never applied; 1e300, -1e300, 50 N clamped to the limit.
    assert efforts <= {0.0, NORMAL_FORCE, BURST_FORCE, FORCE_LIMIT, -FORCE_LIMIT}, efforts
    assert {FORCE_LIMIT, -FORCE_LIMIT, BURST_FORCE} <= efforts
    values = [v for js in probe.joint_states for v in (*js.position, *js.velocity, *js.effort)]
    values += [v for w in probe.rod_loads for v in (w.wrench.force.x, w.wrench.force.y)]
    assert all(math.isfinite(v) for v in values)
    assert max(abs(js.velocity[0]) for js in probe.joint_states) < 100.0  # no kick
    stamps = np.array([ns_from_time(js.header.stamp) for js in probe.joint_states])
    assert np.all(np.diff(stamps) == 1_000_000)  # the sample stream never faltered


# --- numerical safety ----------------------------------------------------------------------------
def test_runaway_speed_latches_a_fault_stops_actuation_and_stays_finite(
    tmp_path, procs, make_probe
):
    def bang_bang(js: JointState) -> list[tuple[float, Any]]:
        # The largest force, always along the piston's motion: pure energy input.
        return [(math.copysign(1000.0, js.velocity[1] or 1.0), js.header.stamp)]

    probe = make_probe(answer=bang_bang)
    plant = procs("plant", force_limit=1000.0, command_timeout=COMMAND_TIMEOUT)
    t0 = time.monotonic()
    wait_until(
        lambda: any(s.fault == Fault.STATE_OUT_OF_RANGE for s in probe.plant_since(t0)),
        START_TIMEOUT,
        alive(plant),
        "the state-out-of-range fault",
    )
    t_fault = time.monotonic()
    n = len(probe.joint_states)
    wait_until(lambda: len(probe.joint_states) > n + 500, 10.0, alive(plant), "samples")
    status = probe.last_plant()
    assert status.fault == Fault.STATE_OUT_OF_RANGE and "max_speed" in status.fault_message
    assert status.applied_force == 0.0 and abs(status.commanded_force) == 1000.0
    assert status.command_timeouts == 0
    js = probe.joint_states
    k = next(i for i, m in enumerate(js) if abs(m.velocity[0]) > 500.0)
    assert all(m.effort[1] == 0.0 for m in js[k + 1 :])  # actuation stopped at once
    assert all(math.isfinite(v) for m in js for v in (*m.position, *m.velocity, *m.effort))
    assert all(math.isfinite(w.wrench.force.x + w.wrench.force.y) for w in probe.rod_loads)
    diag = [d for d in probe.plant_diagnostics_since(t_fault) if d.level == DiagnosticStatus.ERROR]
    assert diag and "max_speed" in diag[-1].message

    # The reset service refuses states outside the physical range, and non-finite ones.
    res = probe.call(ResetPlant, itf.SERVICE_RESET, ResetPlant.Request(theta0=0.0, theta_dot0=1e6))
    assert not res.success and "max_speed" in res.message
    res = probe.call(
        ResetPlant, itf.SERVICE_RESET, ResetPlant.Request(theta0=math.inf, theta_dot0=0.0)
    )
    assert not res.success and "finite" in res.message
    assert probe.last_plant().fault == Fault.STATE_OUT_OF_RANGE  # still latched


# --- the recorder's output directory full or read-only -------------------------------------------
@pytest.fixture
def tmpfs(tmp_path: Path) -> Iterator[Callable[[str], Path]]:
    """Mount a tiny tmpfs (root only); unmounted at the end."""
    mounts: list[Path] = []

    def mount(options: str) -> Path:
        where = tmp_path / f"mnt{len(mounts)}"
        where.mkdir()
        res = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
            capture_output=True,
            text=True,
            check=False,
        )
        if res.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here (needs root): {res.stderr.strip()}")
        mounts.append(where)
        return where

    yield mount
    for where in mounts:
        subprocess.run(["umount", "-l", str(where)], capture_output=True, check=False)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ("size=256k", "No space left on device"),  # full: fills after a second or two
        ("size=256k,ro", "Read-only file system"),  # unwritable: fails at once
    ],
    ids=["full", "read-only"],
)
def test_full_or_unwritable_output_stops_the_recorder_with_a_message_and_spares_the_graph(
    options, message, procs, make_probe, tmpfs
):
    probe = make_probe()
    out = tmpfs(options)
    ctrl = procs("controller")
    plant = procs("plant", command_timeout=COMMAND_TIMEOUT)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, ctrl, plant)
    rec = procs("recorder", args=("-o", str(out / "bag"), "--chunk-compression", "none"))
    wait_until(lambda: rec.returncode is not None, 60.0, alive(ctrl, plant), "the recorder to fail")
    t_failed = time.monotonic()
    assert rec.returncode == 1
    text = rec.log.read_text()
    assert message in text and str(out / "bag") in text
    assert "Traceback" not in text
    base = probe.last_plant()
    wait_until(
        lambda: (
            probe.last_plant().samples_published > base.samples_published + 2000
            and probe.last_plant().commands_received > base.commands_received + 1000
        ),
        30.0,
        alive(ctrl, plant),
        "two more seconds of closed loop",
    )
    after = probe.last_plant()
    assert after.fault == Fault.NONE and after.command_timeouts == 0
    assert not any(s.samples_stale for s in probe.controller_since(t_failed))
