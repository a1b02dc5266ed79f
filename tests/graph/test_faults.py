"""Graph tier: faults injected into the running graph (issue 7).

Plant, controller and recorder run as separate OS processes, started from the graph file exactly
as the main job starts them (:mod:`slidercrank_bringup.graph`). A probe node in the test process
watches ``plant_status``, ``controller_status`` and ``/diagnostics``; where a test needs it, it
also watches the commands or plays the controller (bad commands, runaway force). Every wait is on
the graph (counters, statuses, matching), never a bare sleep; every process is killed at the end.

Where a test proves logic (counts of rejected or clamped commands, fault latching, a dead
recorder sparing the loop) the graph runs in lockstep, as ``slidercrank-run main --lockstep``
does: the plant waits for the answer to each sample, so what happens to a command does not
depend on how fast this machine is, and the wall-clock limits that remain (the lockstep wait, the
controller's plant-lost timeout) are set beyond any stall, since every sample is answered.
A controller killed is found out by the lockstep wait (its realtime timing is the conformance
suite's CMD-WATCHDOG); a plant killed by the controller's wall-clock plant-lost timeout, set
beyond a loaded round trip. Where realtime is the subject (a burst of commands taken by the
realtime plant), an answer rejected as stale or a watchdog trip is allowed only as far as the
plant's own figures of that run (``plant_status`` command latency) show answers later than the
timeout, and the failure message quotes them.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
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

from helpers import GIVE_UP_S, console_script, run_to_end, wait_until
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.reader import read_bag
from slidercrank_bringup.graph import Graph, NodeProcess, load_graph
from slidercrank_bringup.launch import STOP_ORDER
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import Fault
from slidercrank_interface.sample_msgs import ns_from_time, time_from_ns
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.physical_params import PlantParams
from slidercrank_msgs.msg import ActuatorCommand, ControllerStatus, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant

pytestmark = pytest.mark.graph

# A namespace of this test session, chosen in configuration only (as the contract allows): the
# random domain id of conftest.py has been seen shared with another session on this machine
# (a foreign controller answered this plant's samples), which a namespace of our own rules out.
NS = f"/faults_{os.getpid()}"
JS, CMD = f"{NS}/joint_states", f"{NS}/actuator_command"
# Realtime tests: a generous watchdog. With other jobs on the 2 cores, the Python controller's
# answers were seen up to 1.2 s late (median 80 ms), which trips plant.yaml's 0.1 s before any
# fault is injected. The default 0.1 s is exercised in the node tier (test_plant_node.py).
COMMAND_TIMEOUT = 2.0  # [s]
# Give-up times of the waits: how long a probe waits for the state it needs before it fails
# saying what it saw. Not a bound on anything proven (a loaded machine is only slower).
START_TIMEOUT = GIVE_UP_S  # process start (imports), discovery and the first samples [s]
WAIT = 60.0  # any later state [s]
# Lockstep: wall-clock limits beyond any stall (every sample is answered, so they never run out).
NEVER_S = 60.0  # [s], the largest controller sample_timeout
LOCKSTEP_PLANT: dict[str, object] = {"clock_mode": "lockstep", "lockstep_wait_timeout": NEVER_S}
LOCKSTEP_CONTROLLER: dict[str, object] = {"use_sim_time": True, "sample_timeout": NEVER_S}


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
        self.stopping = False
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
        probe.stopping = True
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
        if probe.context.ok() and not probe.stopping:  # not an effect of the shutdown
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


def wait_controller_commanding(probe: Probe, sent: int, *nodes: NodeProcess) -> ControllerStatus:
    """Wait for a controller status with at least ``sent`` commands sent, not stale; return it.

    The probe matches each process on its own: it can have the plant's statuses (the loop is
    closed) and none of the controller's yet. On a time-out the message says what it saw.
    """

    def found() -> ControllerStatus | None:
        return next(
            (
                s
                for _, s in reversed(list(probe.controller))
                if s.commands_sent >= sent and not s.samples_stale
            ),
            None,
        )

    try:
        wait_until(lambda: found() is not None, WAIT, alive(*nodes), f"{sent} commands sent")
    except AssertionError as exc:
        last = probe.controller[-1][1] if probe.controller else None
        raise AssertionError(
            f"{exc}; the probe had {len(probe.controller)} controller statuses (last: {last}), "
            f"{probe.count_publishers(itf.TOPIC_CONTROLLER_STATUS)} publishers of them"
        ) from None
    status = found()
    assert status is not None
    return status


def start_recorded_graph(
    procs: Callable[..., NodeProcess],
    probe: Probe,
    bag: Path,
    *,
    lockstep: bool = False,
    rec_args: tuple[str, ...] = (),
    **plant_overrides: object,
) -> tuple[NodeProcess, NodeProcess, NodeProcess]:
    """Recorder, controller, then plant (as the main job: the bag starts at sample 0)."""
    before = probe.count_subscribers(CMD)
    sim = ("--use-sim-time",) if lockstep else ()
    rec = procs("recorder", args=("-o", str(bag), "--chunk-interval", "0.2", *sim, *rec_args))
    ctrl = procs("controller", **(LOCKSTEP_CONTROLLER if lockstep else {}))
    wait_until(
        lambda: probe.count_subscribers(CMD) > before,
        START_TIMEOUT,
        alive(rec, ctrl),
        "the recorder to subscribe to the commands",
    )
    plant_params = dict(LOCKSTEP_PLANT) if lockstep else {"command_timeout": COMMAND_TIMEOUT}
    plant_params.update(plant_overrides)
    return rec, ctrl, procs("plant", wait_for_subscribers=2, **plant_params)


def seen_since(probe: Probe, t: float) -> dict[str, object]:
    """What the probe saw of plant and controller since ``t`` (for a failure message)."""
    plant, ctrl = probe.plant_since(t), probe.controller_since(t)
    forces = [c.force for r, c in list(probe.commands) if r >= t]
    return {
        "plant statuses": len(plant),
        "plant (samples, fault, applied, commanded, received, rejected)": [
            (
                s.samples_published,
                int(s.fault),
                s.applied_force,
                s.commanded_force,
                s.commands_received,
                s.commands_rejected,
            )
            for s in plant[-12:]
        ],
        "controller (received, sent, phase, heights, rotating, turning points, force, stale)": [
            (
                s.samples_received,
                s.commands_sent,
                s.phase,
                (s.pulse_height_positive, s.pulse_height_negative),
                s.rotating,
                s.turning_points,
                s.force,
                s.samples_stale,
            )
            for s in ctrl[-12:]
        ],
        "commands": len(forces),
        "non-zero commands": sum(f != 0.0 for f in forces),
    }


def plant_figures(statuses: list[PlantStatus]) -> dict[str, float]:
    """The plant's own timing figures over ``statuses`` (its status windows) [s]."""
    return {
        "command latency max": max((s.command_latency_max for s in statuses), default=0.0),
        "period jitter max": max((s.period_jitter_max for s in statuses), default=0.0),
    }


def assert_explained_by_timing(
    statuses: list[PlantStatus], last: PlantStatus, base: PlantStatus | None = None
) -> None:
    """Rejected answers (all valid here, so stale) and watchdog trips since ``base`` are allowed
    only if the plant itself measured a command latency beyond the timeout in ``statuses``."""
    rejected = last.commands_rejected - (base.commands_rejected if base else 0)
    trips = last.command_timeouts - (base.command_timeouts if base else 0)
    if rejected or trips:
        figures = plant_figures(statuses)
        assert figures["command latency max"] > COMMAND_TIMEOUT, (
            f"{rejected} valid commands rejected and {trips} watchdog trips, but the plant's own "
            f"figures {figures} show no answer later than the {COMMAND_TIMEOUT} s timeout"
        )


# --- controller killed ---------------------------------------------------------------------------
# Lockstep: the plant notices a dead controller when no answer comes within its lockstep wait.
# That wait is wall time: long enough that a loaded machine never trips it on a live controller
# (answers were seen 2.3 s late at load 35), short enough to wait for it once or twice.
KILL_WAIT_S = 8.0
MS = 1_000_000  # one sample period [ns]
LOST_S = 5.0  # controller sample_timeout where a dead plant is the subject [s]


def wait_commanding(probe: Probe, since: float, *nodes: NodeProcess, what: str) -> None:
    """Wait until a controller status since ``since`` shows more than 300 commands sent and
    fresh samples (a controller started while the graph runs)."""
    wait_until(
        lambda: any(
            s.commands_sent > 300 and not s.samples_stale for s in probe.controller_since(since)
        ),
        START_TIMEOUT,
        alive(*nodes),
        f"{what} to command",
    )


def freeze_in_a_launch_phase(
    probe: Probe,
    ctrl: NodeProcess,
    restart: Callable[[int], NodeProcess],
    *others: NodeProcess,
) -> tuple[NodeProcess, int, int, PlantStatus, int]:
    """Stop (SIGSTOP) the controller while the force it commands is not 0 N; return the stopped
    controller, the commands the plant had received before it started (0 for the first), the
    plant's timeout count before, its faulted status and the sample whose answer it holds.

    A stopped process sends nothing more: for the plant it died at that instant, and it is
    SIGKILLed afterwards. In lockstep the plant applied the answer to sample k-1 and waits for
    the one to k (its fault message names k); by the time its wait runs out (KILL_WAIT_S) every
    answer sent has arrived at the plant, whose faulted status then holds that answer
    (``commanded_force``) and counts every command the controller sent. A freeze that landed
    after a launch phase ended (0 N held: the drop to 0 N would be invisible) is undone - the
    stopped controller killed and a new one started (``restart(n)``), clear, reset - and the
    next launch phase is taken once the new controller answers the faulted plant's samples:
    this waits for a state, it repeats no check. Not SIGCONT: a controller stopped for seconds
    heard no sample after it (seen once in a fresh-clone run: "no sample for 60 s" while the
    plant published ~48 000; likely the stopped participant's shared-memory port given up by
    the writer, the recorder's case in docs/recording-margin.md), so the plant, cleared, waited
    for an answer that never came and latched a second timeout.
    """
    seen: list[float] = []
    timeouts = probe.last_plant().command_timeouts
    base = 0
    for n in range(10):
        # The plant's 10 Hz statuses, not a copy of the 1 kHz commands: with a core busy, the
        # probe fell seconds behind them (and missed the fault's statuses for 60 s).
        wait_until(
            lambda: probe.last_plant().commanded_force != 0.0,
            WAIT,
            alive(ctrl, *others),
            "a plant status in a launch phase",
        )
        os.killpg(ctrl.popen.pid, signal.SIGSTOP)
        t_freeze = time.monotonic()

        def tripped(s: PlantStatus, before: int = timeouts) -> bool:
            return s.fault == Fault.COMMAND_TIMEOUT and s.command_timeouts > before

        wait_until(
            lambda t=t_freeze: any(tripped(s) for s in probe.plant_since(t)),
            WAIT,
            alive(*others),
            "the command-timeout fault after the controller stopped",
        )
        faulted = next(s for s in probe.plant_since(t_freeze) if tripped(s))
        # The plant waits at sample k and holds the answer to k-1 (after an undo the controller
        # may also have sent answers to samples the faulted plant had left: those were rejected
        # and leave the commanded force alone). The held force is the plant's own figure: the
        # probe's copy of the commands can lag seconds behind a busy core.
        k = int(re.search(r"answered sample (\d+)", faulted.fault_message).group(1))
        seen.append(faulted.commanded_force)
        if faulted.commanded_force != 0.0:
            return ctrl, base, timeouts, faulted, k - 1
        timeouts = faulted.command_timeouts
        kill(ctrl)
        # Everything the stopped controller sent had arrived when the plant's wait ran out.
        base = faulted.commands_received
        t_restart = time.monotonic()
        ctrl = restart(n)
        # A lockstep plant publishes each sample once: a controller that is not taking them
        # when the fault is cleared never sees the one the plant then waits for.
        wait_commanding(probe, t_restart, ctrl, *others, what="the new controller")
        assert probe.call(ClearFault, itf.SERVICE_CLEAR_FAULT, ClearFault.Request()).success
        start = rest_angle(PlantParams()) + 0.05
        assert probe.call(ResetPlant, itf.SERVICE_RESET, ResetPlant.Request(theta0=start)).success
        wait_loop_closed(probe, time.monotonic(), ctrl, *others, what="the loop again")
    raise AssertionError(f"ten freezes, each after a launch phase ended: held forces {seen}")


def test_controller_killed_zeroes_the_force_latches_the_fault_and_recovers_after_clearing(
    tmp_path, procs, make_probe
):
    """Lockstep: which command was the last, what the plant held and when it dropped to 0 N are
    then decided by the plant's steps (in realtime a loaded machine tripped the watchdog on the
    live controller too). The realtime watchdog's timing is the conformance suite's
    CMD-WATCHDOG (tests/graph/test_conformance.py) and, on plant time, the node tier's."""
    probe = make_probe()  # the commands are judged on the bag
    bag = tmp_path / "bag"
    rec, ctrl, plant = start_recorded_graph(
        procs, probe, bag, lockstep=True, lockstep_wait_timeout=KILL_WAIT_S
    )
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, rec, ctrl, plant)
    t_kill = time.monotonic()
    ctrl, base, timeouts, faulted, j = freeze_in_a_launch_phase(
        probe,
        ctrl,
        lambda n: procs("controller", as_key=f"controller-undo-{n}", **LOCKSTEP_CONTROLLER),
        rec,
        plant,
    )
    kill(ctrl)
    assert faulted.applied_force == 0.0 and faulted.command_timeouts == timeouts + 1
    # What the stopped controller had sent reached the plant before its lockstep wait ran out
    # (KILL_WAIT_S later), and nothing came after: the plant's own count, not the probe's copy
    # (which lagged behind a busy core: 513 where the bag held 1 701). Its last one answered j.
    received = faulted.commands_received - base

    # The ERROR of this fault (a freeze that had to be undone latched one before it).
    def this_fault(d: DiagnosticStatus) -> bool:
        counts = [kv.value for kv in d.values if kv.key == "command_timeouts"]
        return d.level == DiagnosticStatus.ERROR and counts == [str(timeouts + 1)]

    wait_until(
        lambda: any(this_fault(d) for d in probe.plant_diagnostics_since(t_kill)),
        WAIT,
        alive(rec, plant),
        f"an ERROR on /diagnostics with command_timeouts {timeouts + 1}",
    )
    diag = next(d for d in probe.plant_diagnostics_since(t_kill) if this_fault(d))
    assert "no command answered" in diag.message and "force set to 0 N" in diag.message
    values = {kv.key: kv.value for kv in diag.values}
    assert values["fault"] == "COMMAND_TIMEOUT"

    # The controller comes back: its commands are ignored while the fault is latched ...
    t_restart = time.monotonic()
    ctrl2 = procs("controller", as_key="controller-restarted", **LOCKSTEP_CONTROLLER)
    wait_commanding(probe, t_restart, rec, plant, ctrl2, what="the restarted controller")
    received_before = probe.last_plant().commands_received
    wait_until(
        lambda: probe.last_plant().commands_received > received_before + 100,
        WAIT,
        alive(rec, plant, ctrl2),
        "the plant to receive the new commands",
    )
    ignored = probe.last_plant()
    assert ignored.fault == Fault.COMMAND_TIMEOUT and ignored.applied_force == 0.0
    # ... until the fault is cleared: then they are applied again.
    res = probe.call(ClearFault, itf.SERVICE_CLEAR_FAULT, ClearFault.Request())
    assert res.success and res.cleared_fault == Fault.COMMAND_TIMEOUT
    # Meanwhile the unactuated mechanism came to rest, where act-and-wait has no turning point
    # to act on; the operator puts it back at the start state, as after a power cycle.
    start = rest_angle(PlantParams()) + 0.05
    reset = probe.call(ResetPlant, itf.SERVICE_RESET, ResetPlant.Request(theta0=start))
    assert reset.success, reset.message
    t_clear = time.monotonic()
    # That the force is applied again is judged on the bag below, sample by sample: the plant's
    # 10 Hz status snapshots of the applied force phase-lock with the ~5 Hz act-and-wait cycle
    # (seen: 92 % of them in launches at a 48 % duty cycle) and can miss every launch for
    # seconds (offline, over the 100 phases of a reset: up to 2.6 s of plant time).
    try:
        wait_until(
            lambda: any(s.fault == Fault.NONE for s in probe.plant_since(t_clear)),
            WAIT,
            alive(rec, plant, ctrl2),
            "a plant status without the fault after clearing",
        )
    except AssertionError as exc:
        raise AssertionError(f"{exc}; the probe saw {seen_since(probe, t_clear)}") from None
    n_after = probe.last_plant().samples_published
    wait_until(
        lambda: probe.last_plant().samples_published > n_after + 1000,
        WAIT,
        alive(rec, plant, ctrl2),
        "a second of closed loop",
    )
    final = probe.last_plant()
    assert final.fault == Fault.NONE and final.command_timeouts == timeouts + 1

    # Stopped gracefully they would wait up to ACK_TIMEOUT_S for the killed controller's readers
    # (matched until their lease runs out) to acknowledge; the bag needs no clean end of theirs.
    kill(plant)
    kill(ctrl2)
    assert rec.stop() == 0, rec.tail()

    arrays = read_bag(bag, topics=[JS, CMD])
    js, cmd = arrays[JS], arrays[CMD]
    # The killed controller's commands come first, in order (the restarted controller's first
    # ones may be missing: matched after discovery). The SIGSTOP may have cut its last write
    # short between its two readers: a copy the recorder or the plant missed was never repeated
    # (the writer was stopped, then killed). So the bag holds the plant's count, or one less
    # (the recorder missed the answer to j), or one more (the plant missed the answer to j+1,
    # seen: 619 in the bag, 618 received); its last one answers j plus that difference.
    # Judged for the first controller only: one started while the graph ran (after an undone
    # freeze) can be missing from the bag altogether (seen: the recorder matched a restarted
    # controller's writer after 1 738 of its commands), so its share rests on the plant's
    # faulted status above and on the efforts below.
    assert received > 0, (base, received)
    if base == 0:
        seq = cmd["sequence"]
        breaks = np.diff(seq) != 1
        n_killed = 1 + int(np.argmax(breaks)) if np.any(breaks) else len(seq)
        assert received >= 500, received  # the loop had closed on 500 answers
        assert abs(n_killed - received) <= 1, (n_killed, received)
        assert np.array_equal(seq[:n_killed], np.arange(n_killed))
        last_answered = int(np.rint(np.asarray(cmd["sample_stamp"])[n_killed - 1] * 1e9))
        assert last_answered == (j + n_killed - received) * MS, (last_answered, j, n_killed)
    f_last = faulted.commanded_force  # the answer to sample j, as the plant took it
    assert f_last != 0.0  # killed in a launch phase
    effort, stamps = js["effort.piston_joint"], js.stamp_ns
    # Lockstep: sample j+1 carries the answer to sample j, the last one the plant got from the
    # dead controller; every later sample 0 N until the fault was cleared, the restarted
    # controller's commands notwithstanding.
    i = int(np.searchsorted(stamps, (j + 1) * MS))
    assert stamps[i] == (j + 1) * MS and effort[i] == f_last
    applied_again = np.flatnonzero(effort[i + 1 :] != 0.0)
    assert applied_again.size, f"no force applied in the {len(effort) - i - 1} samples after j+1"
    resumed = i + 1 + int(applied_again[0])
    assert np.all(effort[i + 1 : resumed] == 0.0) and resumed - i > 300
    # The recorder kept recording through the fault: none missing.
    assert stamps[0] == 0 and np.all(np.diff(stamps) == 1_000_000)


# --- recorder killed -----------------------------------------------------------------------------
CHUNK_B = 1024  # the recorder's smallest chunk size [B]


def wait_recorder_written(probe: Probe, topic: str, n: int, *nodes: NodeProcess) -> int:
    """Wait until the recorder's own status says it wrote ``n`` messages of ``topic``; return
    the count of the newest such status."""
    key = f"{topic}/written"

    def written() -> int:
        counts = [
            int(kv.value) for _, d in list(probe.diagnostics) for kv in d.values if kv.key == key
        ]
        return max(counts, default=-1)

    try:
        wait_until(lambda: written() >= n, WAIT, alive(*nodes), f"the recorder to write {n}")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: its newest status said {written()} of {topic}") from None
    return written()


def test_recorder_killed_leaves_plant_and_controller_running_and_the_bag_recovers(
    tmp_path, procs, make_probe
):
    """Lockstep: a dead recorder must not disturb plant and controller; in realtime that was
    judged on counts (dropped, stale) that a loaded machine alone moves."""
    probe = make_probe()
    bag = tmp_path / "bag"
    # The smallest chunks: what a kill loses is the open chunk, so with 1 KiB chunks everything
    # the recorder had written but the last few messages is on disk, however far behind it was.
    rec, ctrl, plant = start_recorded_graph(
        procs, probe, bag, lockstep=True, rec_args=("--chunk-size", str(CHUNK_B))
    )
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, rec, ctrl, plant, commands=1500)
    # The recorder's own count of what it wrote (at load 18 it had written 595 of 1500 samples).
    written = wait_recorder_written(probe, JS, 1500, rec, ctrl, plant)
    # The plant's status says the loop closed; the controller's is a separate match of the probe
    # with another process, which can come seconds later: wait for it too before the kill.
    base_ctrl = wait_controller_commanding(probe, 1000, rec, ctrl, plant)
    kill(rec)
    base = probe.last_plant()
    # Two more seconds of closed loop: samples out, answers back, no fault, nothing stale.
    wait_until(
        lambda: (
            probe.last_plant().samples_published > base.samples_published + 2000
            and probe.last_plant().commands_received > base.commands_received + 1000
            and probe.controller[-1][1].commands_sent > base_ctrl.commands_sent + 1000
        ),
        WAIT,
        alive(ctrl, plant),
        "two more seconds of closed loop",
    )
    after = probe.last_plant()
    assert after.fault == Fault.NONE and after.command_timeouts == 0
    assert after.commands_rejected == base.commands_rejected == 0
    # Lockstep: every sample answered, in order, before the next one.
    assert after.commands_received >= after.samples_published - 1
    # The controller's statuses since the kill, by content (a status from before it may still
    # arrive late: the probe's match with the controller is its own).
    statuses = [
        s for _, s in list(probe.controller) if s.samples_received > base_ctrl.samples_received
    ]
    assert statuses and not any(s.samples_stale for s in statuses)
    assert statuses[-1].samples_dropped == base_ctrl.samples_dropped == 0
    res = probe.call(ClearFault, itf.SERVICE_CLEAR_FAULT, ClearFault.Request())
    assert res.success and res.cleared_fault == Fault.NONE  # its services still answer
    assert plant.returncode is None and ctrl.returncode is None
    # Done with them. Stopped gracefully, they would wait ACK_TIMEOUT_S (10 s) for the dead
    # recorder's readers, which stay matched until their lease runs out, to acknowledge.
    kill(plant)
    kill(ctrl)

    assert not (bag / "metadata.yaml").exists()
    res = run_to_end(
        [console_script("slidercrank-bag-recover"), str(bag)],
        capture_output=True,
        text=True,
        what="slidercrank-bag-recover to end",
    )
    assert res.returncode == 0, res.stdout + res.stderr
    meta = read_metadata_yaml(bag)
    assert meta["custom_data"]["slidercrank.recovered"]
    arrays = read_bag(bag, topics=[JS, CMD])
    js, cmd = arrays[JS], arrays[CMD]
    # All it had written, but what one open chunk holds (a JointState record is > 100 B).
    assert len(js) >= written - CHUNK_B // 100, (len(js), written)
    assert js.stamp_ns[0] == 0  # lockstep: simulated time from sample 0
    assert np.all(np.diff(js.stamp_ns) == 1_000_000)  # the recovered prefix has no hole
    assert np.array_equal(cmd["sequence"], np.arange(len(cmd)))
    answered_ns = np.rint((cmd["sample_stamp"] - js.stamp[0]) * 1e3).astype(np.int64)
    assert np.array_equal(answered_ns, np.arange(len(cmd)))  # one command per sample, in order


# --- plant killed --------------------------------------------------------------------------------
def test_plant_killed_silences_the_controller_and_a_new_plant_closes_the_loop(
    tmp_path, procs, make_probe
):
    """Lockstep (in realtime a loaded machine alone made the controller lose samples and the
    new plant trip its watchdog). The controller's plant-lost timeout is wall time, as it must
    be: LOST_S, beyond a loaded lockstep round trip, so only the dead plant makes it stale."""
    probe = make_probe(commands=True)
    ctrl = procs("controller", use_sim_time=True, sample_timeout=LOST_S)
    plant = procs("plant", **LOCKSTEP_PLANT)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, ctrl, plant)
    commanding = wait_controller_commanding(probe, 500, ctrl, plant)
    kill(plant)

    # Stale after samples flowed (the controller also starts stale, before its first sample: a
    # late match of the probe with it delivers those statuses of its history too).
    def lost(s: ControllerStatus) -> bool:
        return s.samples_stale and s.samples_received >= commanding.samples_received

    wait_until(
        lambda: any(lost(s) for _, s in list(probe.controller)),
        WAIT,
        alive(ctrl),
        "the controller to report the plant lost",
    )
    stale = next(s for _, s in list(probe.controller) if lost(s))
    # Ten more of its statuses (1 s of its status timer): still lost, and nothing sent since
    # (sequence numbers from 0: none at or beyond the count it had sent when it noticed).
    n_status = len(probe.controller)
    wait_until(lambda: len(probe.controller) >= n_status + 10, WAIT, alive(ctrl), "statuses")
    later = probe.controller[-1][1]
    assert later.samples_stale and later.commands_sent == stale.commands_sent
    assert max(c.sequence for _, c in probe.commands) < stale.commands_sent

    t_restart = time.monotonic()
    plant2 = procs("plant", as_key="plant-restarted", **LOCKSTEP_PLANT)
    wait_loop_closed(probe, t_restart, ctrl, plant2, what="the loop with the new plant")
    wait_until(
        lambda: any(not s.samples_stale for s in probe.controller_since(t_restart)),
        WAIT,
        alive(ctrl, plant2),
        "the controller to see samples again",
    )
    status = probe.last_plant()
    assert status.fault == Fault.NONE and status.commands_rejected == 0
    assert status.command_timeouts == 0
    # The commands answer the new plant's samples, from its sample 0 on, one each, in order.
    wait_until(
        lambda: sum(c.sequence >= stale.commands_sent for _, c in probe.commands) >= 500,
        WAIT,
        alive(ctrl, plant2),
        "the new commands",
    )
    new = [c for _, c in probe.commands if c.sequence >= stale.commands_sent][:500]
    assert [ns_from_time(c.sample_stamp) for c in new] == [k * MS for k in range(500)]
    assert ctrl.returncode is None  # the same controller process throughout
    assert "controller restarts" in ctrl.log.read_text()
    # Stopped gracefully, the controller would wait ACK_TIMEOUT_S for the killed plant's reader.
    kill(plant2)
    kill(ctrl)


# --- bad commands --------------------------------------------------------------------------------
SPECIAL_VALUES = [math.nan, math.inf, -math.inf, 1e300, -1e300, 50.0]
WRONG_STAMPS = ["future", "far_past", "zero"]
NORMAL_FORCE, BURST_FORCE, WRONG_STAMP_FORCE = 0.1, 0.3, 1.0
FORCE_LIMIT = 2.0


class BadCommander:
    """Plays the controller of a lockstep plant: answers every sample with 0.1 N, and in
    between, in the ``specials`` phase, with the bad commands, each for REPEAT samples, then as
    many normal answers. A special value is the answer to its sample; a command answering a
    wrong stamp answers no sample, so the sample's own answer follows it."""

    REPEAT = 50

    def __init__(self) -> None:
        self.script: list[tuple[float, str]] = [
            item
            for item in [(v, "sample") for v in SPECIAL_VALUES]
            + [(WRONG_STAMP_FORCE, s) for s in WRONG_STAMPS]
            for _ in range(self.REPEAT)
        ]
        self.phase = "normal"
        self.k = 0
        self.specials_done = threading.Event()

    def __call__(self, js: JointState) -> list[tuple[float, Any]]:
        stamp = js.header.stamp
        self.k += 1
        if self.phase == "specials" and self.script and self.k % (2 * self.REPEAT) < self.REPEAT:
            force, kind = self.script.pop(0)
            if not self.script:
                self.specials_done.set()
            if kind == "sample":
                return [(force, stamp)]
            ns = ns_from_time(stamp)
            wrong = {"future": ns + 10**9, "far_past": ns - 10 * 10**9, "zero": 0}[kind]
            return [(force, time_from_ns(wrong)), (NORMAL_FORCE, stamp)]
        return [(NORMAL_FORCE, stamp)]


def test_bad_commands_are_rejected_or_clamped_and_counted_and_the_plant_stays_stable(
    tmp_path, procs, make_probe
):
    """Lockstep: each command meets a known sample, so the counts are exact (in realtime, valid
    answers that arrived late on a loaded machine were rejected as stale with the bad ones)."""
    # A parameter file with three keys only: every other parameter keeps its default.
    params = tmp_path / "plant.yaml"
    params.write_text(
        f"/**:\n  ros__parameters:\n    force_limit: {FORCE_LIMIT}\n"
        f"    clock_mode: lockstep\n    lockstep_wait_timeout: {NEVER_S}\n"
    )
    commander = BadCommander()
    probe = make_probe(answer=commander)
    plant = procs("plant", params_files=[params])
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, plant, commands=300)
    base = probe.last_plant()
    assert base.force_limit == FORCE_LIMIT and base.nominal_rate == 1000.0  # default kept
    assert base.commands_rejected == base.commands_clamped == 0

    # NaN, +-inf, 1e300, -1e300, 50 N, then a valid force answering a wrong stamp.
    commander.phase = "specials"
    wait_until(commander.specials_done.is_set, WAIT, alive(plant), "the bad commands")
    n = probe.last_plant().samples_published
    wait_until(
        lambda: probe.last_plant().samples_published > n + 500,
        WAIT,
        alive(plant),
        "500 samples of normal answers after them",
    )
    sent = probe.sent
    wait_until(
        lambda: probe.last_plant().commands_received >= sent,
        WAIT,
        alive(plant),
        "the plant to count every command sent",
    )
    final = probe.last_plant()
    repeat = BadCommander.REPEAT
    assert final.commands_rejected == (3 + len(WRONG_STAMPS)) * repeat
    assert final.commands_clamped == 3 * repeat
    assert final.fault == Fault.NONE and final.command_timeouts == 0
    assert final.lifecycle_state == LifecycleState.PRIMARY_STATE_ACTIVE

    efforts = {js.effort[1] for js in probe.joint_states}
    # NaN, inf and the wrong-stamp 1 N never applied; 1e300, -1e300, 50 N clamped to the limit.
    assert efforts == {0.0, NORMAL_FORCE, FORCE_LIMIT, -FORCE_LIMIT}, efforts
    assert_finite_and_steady(probe, lockstep=True)


def assert_finite_and_steady(probe: Probe, *, lockstep: bool) -> None:
    """Every value the plant published is finite, no kick, and the stream never faltered.

    In lockstep the probe, as the commander, has every sample (the plant waits for its answer);
    in realtime a probe starved by the machine may lose samples from its queue, so there the
    stamps are only checked to be on the 1 ms grid and increasing.
    """
    values = [v for js in probe.joint_states for v in (*js.position, *js.velocity, *js.effort)]
    values += [v for w in probe.rod_loads for v in (w.wrench.force.x, w.wrench.force.y)]
    assert all(math.isfinite(v) for v in values)
    assert max(abs(js.velocity[0]) for js in probe.joint_states) < 100.0  # no kick
    steps = np.diff([ns_from_time(js.header.stamp) for js in probe.joint_states])
    if lockstep:
        assert np.all(steps == 1_000_000)  # the sample stream never faltered
    else:
        assert np.all(steps > 0) and np.all(steps % 1_000_000 == 0), sorted(set(steps))[:10]


class BurstCommander:
    """Answers every sample with 0.1 N, in the ``burst`` phase with ten commands of 0.3 N."""

    BURST_SAMPLES = 300  # 0.3 s at 10 kHz

    def __init__(self) -> None:
        self.phase = "normal"
        self.burst_sent = 0
        self.burst_done = threading.Event()

    def __call__(self, js: JointState) -> list[tuple[float, Any]]:
        stamp = js.header.stamp
        if self.phase == "burst" and not self.burst_done.is_set():
            self.burst_sent += 10
            if self.burst_sent >= 10 * self.BURST_SAMPLES:
                self.burst_done.set()
            return [(BURST_FORCE, stamp)] * 10
        return [(NORMAL_FORCE, stamp)]


def test_a_burst_of_ten_valid_commands_per_sample_is_counted_and_taken(tmp_path, procs, make_probe):
    """Realtime (how the plant takes a backlog of commands is the subject). Allows: valid answers
    rejected as stale and watchdog trips only as far as the plant's own latency figures of the
    run show answers later than the timeout (then this machine, not the plant, was late)."""
    commander = BurstCommander()
    probe = make_probe(answer=commander)
    plant = procs("plant", force_limit=FORCE_LIMIT, command_timeout=COMMAND_TIMEOUT)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, plant, commands=300)
    base = probe.last_plant()
    commander.phase = "burst"
    wait_until(commander.burst_done.is_set, WAIT, alive(plant), "the burst")
    n = probe.last_plant().samples_published
    wait_until(
        lambda: probe.last_plant().samples_published > n + 500,
        WAIT,
        alive(plant),
        "samples after the burst",
    )
    sent = probe.sent
    # Every command of the burst arrives and is counted (the plant works its backlog off).
    wait_until(
        lambda: probe.last_plant().commands_received >= sent,
        WAIT,
        alive(plant),
        "the plant to count the burst",
    )
    final = probe.last_plant()
    # The probe answers each joint state in turn (ten publishes a sample in the burst), so on a
    # busy machine its joint states lag behind its statuses: the efforts are judged once it has
    # read every sample up to the final status (seen: none of the burst read yet at load 7-9).
    last = ns_from_time(final.header.stamp)
    wait_until(
        lambda: (
            bool(probe.joint_states) and ns_from_time(probe.joint_states[-1].header.stamp) >= last
        ),
        WAIT,
        alive(plant),
        "the probe's joint states up to the final status",
    )
    assert final.commands_clamped == base.commands_clamped == 0
    assert_explained_by_timing(probe.plant_since(t0), final, base)
    assert final.lifecycle_state == LifecycleState.PRIMARY_STATE_ACTIVE
    if final.command_timeouts == 0:
        assert final.fault == Fault.NONE
        efforts = {js.effort[1] for js in probe.joint_states}
        assert efforts <= {0.0, NORMAL_FORCE, BURST_FORCE} and BURST_FORCE in efforts, efforts
    assert_finite_and_steady(probe, lockstep=False)


# --- numerical safety ----------------------------------------------------------------------------
def test_runaway_speed_latches_a_fault_stops_actuation_and_stays_finite(
    tmp_path, procs, make_probe
):
    def bang_bang(js: JointState) -> list[tuple[float, Any]]:
        # The largest force, always along the piston's motion: pure energy input.
        return [(math.copysign(1000.0, js.velocity[1] or 1.0), js.header.stamp)]

    # Lockstep: the fault that latches is decided by the mechanism, not by a late answer
    # (in realtime a stalled probe could trip the watchdog first).
    probe = make_probe(answer=bang_bang)
    plant = procs("plant", force_limit=1000.0, **LOCKSTEP_PLANT)
    t0 = time.monotonic()
    wait_until(
        lambda: any(s.fault == Fault.STATE_OUT_OF_RANGE for s in probe.plant_since(t0)),
        START_TIMEOUT,
        alive(plant),
        "the state-out-of-range fault",
    )
    t_fault = time.monotonic()
    n = len(probe.joint_states)
    wait_until(lambda: len(probe.joint_states) > n + 500, WAIT, alive(plant), "samples")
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
    # Lockstep: whether the graph is spared is judged on faults and staleness, which in
    # realtime a loaded machine alone can cause.
    probe = make_probe()
    out = tmpfs(options)
    ctrl = procs("controller", **LOCKSTEP_CONTROLLER)
    plant = procs("plant", **LOCKSTEP_PLANT)
    t0 = time.monotonic()
    wait_loop_closed(probe, t0, ctrl, plant)
    rec = procs("recorder", args=("-o", str(out / "bag"), "--chunk-compression", "none"))
    wait_until(lambda: rec.returncode is not None, WAIT, alive(ctrl, plant), "the recorder to fail")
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
        WAIT,
        alive(ctrl, plant),
        "two more seconds of closed loop",
    )
    after = probe.last_plant()
    assert after.fault == Fault.NONE and after.command_timeouts == 0
    # A status still "stale" from before the first sample (samples_received 0) may reach a
    # loaded probe late; stale after samples flowed is what the recorder's failure must not cause.
    assert not any(
        s.samples_stale and s.samples_received > 0 for s in probe.controller_since(t_failed)
    )
