"""Graph tier: the recorder falls behind on purpose (issue 17).

The graph file's recorder, controller and plant run as separate processes (as the main job starts
them); the test stops the recorder with SIGSTOP for 3 000 samples of the plant's own counter or
3 s, whichever comes first (3 s in realtime; in lockstep a stopped recorder slows the plant, see
docs/recording-margin.md), then continues it with SIGCONT. Within the
margin (``interface.RECORDER_MARGIN_S``, 10 s) nothing may be lost: the bag holds every sample,
command and status the publishers counted, the recorder counts no gap and reports the backlog
it worked off; the plant and the controller never waited for it. Past the margin (a graph started
with a small ``SLIDERCRANK_RECORDER_MARGIN_S``, stopped for 16 margins) the loss is counted the
same by the publishers' counters, the recorder's gaps, its diagnostics and the report's table.

Every wait is on the plant's counters (statuses), never a sleep; no assertion depends on how fast
this machine is (the realtime rate is compared with the plant's own rate just before the stall).

In realtime the recorder runs under ``SCHED_FIFO`` just below the plant and the controller where
the system allows it (``thread_priority``); in lockstep at normal priority, as they do.
"""

from __future__ import annotations

import dataclasses
import json
import os
import resource
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from helpers import GIVE_UP_S, wait_until
from slidercrank_analysis.report import write_report
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.reader import read_bag
from slidercrank_bag.recorder_node import THREAD_PRIORITY
from slidercrank_bringup.graph import Graph, load_graph
from slidercrank_bringup.launch import STOP_ORDER
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import Fault
from slidercrank_msgs.msg import ControllerStatus, PlantStatus

pytestmark = pytest.mark.graph

NS = f"/stall_{os.getpid()}"  # a namespace of this session (see test_faults.py)
JS, ROD, CMD = f"{NS}/joint_states", f"{NS}/rod_load", f"{NS}/actuator_command"
PLANT_STATUS, CTRL_STATUS = f"{NS}/plant_status", f"{NS}/controller_status"
STALL_SAMPLES = 3000  # how long the recorder is stopped, in samples of the plant [1 ms each]
# The watchdog of test_faults.py: on a loaded machine the Python controller's answers were seen
# up to 1.2 s late in realtime, recorder or not (the contract's 0.1 s is tested in the node tier).
COMMAND_TIMEOUT = 2.0  # [s]
START_TIMEOUT = GIVE_UP_S  # imports, discovery and the first samples on a loaded machine [s]
RUN_TIMEOUT = 180.0  # for a few thousand samples, however slow the machine is [s]


class Probe(Node):
    """The plant's and the controller's statuses and the recorder's diagnostics."""

    def __init__(self, context: object) -> None:
        super().__init__("stall_probe", namespace=NS, context=context)
        self.plant: list[PlantStatus] = []
        self.controller: list[ControllerStatus] = []
        self.recorder: list[DiagnosticStatus] = []
        self.create_subscription(PlantStatus, itf.TOPIC_PLANT_STATUS, self.plant.append, 10)
        self.create_subscription(
            ControllerStatus, itf.TOPIC_CONTROLLER_STATUS, self.controller.append, 10
        )
        self.create_subscription(DiagnosticArray, itf.TOPIC_DIAGNOSTICS, self._on_diag, 100)

    def _on_diag(self, msg: DiagnosticArray) -> None:
        self.recorder.extend(s for s in msg.status if "recorder" in s.name)

    def samples(self) -> int:
        return self.plant[-1].samples_published if self.plant else 0


@pytest.fixture
def probe(rclpy_context: object) -> Iterator[Probe]:
    node = Probe(rclpy_context)
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    executor.shutdown(timeout_sec=5)
    thread.join(timeout=5)
    node.destroy_node()


@pytest.fixture
def graph(tmp_path: Path) -> Iterator[Callable[..., Graph]]:
    """Start recorder, controller, plant of the graph file (in that order, as the main job)."""
    made: list[Graph] = []

    def start(clock_mode: str, bag: Path, probe: Probe, env: dict[str, str] | None = None) -> Graph:
        g = Graph(dict(env or os.environ), tmp_path / "logs")
        made.append(g)
        specs = {k: dataclasses.replace(s, namespace=NS) for k, s in load_graph().items()}
        specs["recorder"].args += ["-o", str(bag), "--custom-data", f"clock_mode={clock_mode}"]
        specs["plant"].parameters.update(
            clock_mode=clock_mode, wait_for_subscribers=2, command_timeout=COMMAND_TIMEOUT
        )
        if clock_mode == "lockstep":
            specs["recorder"].args.append("--use-sim-time")
            specs["controller"].parameters["use_sim_time"] = True
        g.start(specs["recorder"])
        g.start(specs["controller"])
        # The recorder must hold the controller's commands before the first sample exists.
        wait_until(
            lambda: probe.count_subscribers(CMD) >= 1,
            START_TIMEOUT,
            alive(g),
            "the recorder to subscribe to the commands",
        )
        g.start(specs["plant"])
        return g

    yield start
    for g in made:
        for p in g.procs.values():  # a stopped recorder must be continued to be stopped
            if p.returncode is None:
                os.killpg(p.popen.pid, signal.SIGCONT)
        g.stop(STOP_ORDER, grace=20.0)


def alive(g: Graph) -> Callable[[], None]:
    def check() -> None:
        dead = g.failed()
        assert dead is None, f"{dead.spec.key} exited with {dead.returncode}:\n{dead.tail()}"
        time.sleep(0.02)

    return check


def stall_recorder(g: Graph, probe: Probe, samples: int) -> tuple[int, int, float]:
    """SIGSTOP the recorder for ``samples`` more samples of the plant or ``samples`` ms, whichever
    comes first; SIGCONT it.

    The wall-clock bound is the fault's length, not a synchronisation: a stalled recorder slows a
    lockstep plant (its writers keep resending to a reader that never acknowledges), and a
    process not run for longer than the DDS participant lease (20 s) is dropped from the graph.

    :returns: the plant's sample counter seen just after the stop and just before the continue,
        and the length of the stall [s].
    """
    wait_until(lambda: probe.samples() >= 4000, START_TIMEOUT, alive(g), "4000 samples")
    rec = g.procs["recorder"].popen.pid
    os.killpg(rec, signal.SIGSTOP)
    t_stop = time.monotonic()
    n_stop = probe.samples()
    wait_until(
        lambda: probe.samples() >= n_stop + samples or time.monotonic() - t_stop >= samples / 1e3,
        RUN_TIMEOUT,
        alive(g),
        f"{samples} samples with the recorder stopped",
    )
    n_cont = probe.samples()
    os.killpg(rec, signal.SIGCONT)
    return n_stop, n_cont, time.monotonic() - t_stop


def finish(g: Graph, probe: Probe, after: int) -> dict[str, int]:
    """Run on for ``after`` samples, then stop plant, controller, recorder; return exit codes."""
    target = probe.samples() + after
    wait_until(lambda: probe.samples() >= target, RUN_TIMEOUT, alive(g), f"{after} more samples")
    return g.stop(STOP_ORDER, grace=60.0)


def published_vs_bag(bag: Path) -> tuple[dict, dict, dict]:
    """Per counted topic (published by the counter, in the bag, lost); recorder counts; arrays."""
    a = read_bag(bag, topics=[JS, ROD, CMD, PLANT_STATUS, CTRL_STATUS])
    ps, cs = a[PLANT_STATUS], a[CTRL_STATUS]
    n_pub = int(ps["samples_published"][-1])
    last = int(ps.stamp_ns[-1])
    sent = int(cs["commands_sent"][-1])
    seq = a[CMD]["sequence"].astype(np.int64)
    every = round(float(ps["nominal_rate"][-1]) / 10.0)
    counts = {
        JS: (n_pub, int(np.count_nonzero(a[JS].stamp_ns <= last))),
        ROD: (n_pub, int(np.count_nonzero(a[ROD].stamp_ns <= last))),
        CMD: (sent, int(np.count_nonzero(seq < sent))),
        PLANT_STATUS: ((n_pub - 1) // every + 1, len(ps)),
    }
    summary = json.loads(read_metadata_yaml(bag)["custom_data"]["slidercrank.recorder_summary"])
    recorder = {t["topic"]: t for t in summary["topics"]}
    return {t: (p, r, p - r) for t, (p, r) in counts.items()}, recorder, a


def plant_rate_over(ps: object, n0: int, n1: int) -> float:
    """Samples per second of the plant's own send times between its counters n0 and n1."""
    n = ps["samples_published"].astype(np.int64)
    i, j = int(np.searchsorted(n, n0)), int(np.searchsorted(n, n1))
    j = min(j, len(n) - 1)
    return float((n[j] - n[i]) / ((ps.publish_time[j] - ps.publish_time[i]) * 1e-9))


@pytest.mark.parametrize("clock_mode", ["lockstep", "realtime"])
def test_a_recorder_stopped_for_3000_samples_loses_nothing_and_the_plant_runs_on(
    tmp_path, graph, probe, clock_mode
):
    bag = tmp_path / "bag"
    g = graph(clock_mode, bag, probe)
    n_stop, n_cont, stall_s = stall_recorder(g, probe, STALL_SAMPLES)
    # The recorder's spinning (main) thread: SCHED_FIFO below the plant in realtime where this
    # runner may grant it (root or an rtprio limit), else the documented normal-priority fallback.
    soft_rtprio = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    granted = os.geteuid() == 0 or soft_rtprio == resource.RLIM_INFINITY
    granted = granted or soft_rtprio >= THREAD_PRIORITY
    rec = g.procs["recorder"].popen.pid
    scheduling = (os.sched_getscheduler(rec), os.sched_getparam(rec).sched_priority)
    if clock_mode == "realtime" and granted:
        assert scheduling == (os.SCHED_FIFO, THREAD_PRIORITY), scheduling
    else:
        assert scheduling == (os.SCHED_OTHER, 0), scheduling
    codes = finish(g, probe, 2000)
    assert codes == {"plant": 0, "controller": 0, "recorder": 0}, codes
    counts, recorder, a = published_vs_bag(bag)
    # (In realtime a controller that falls behind answers the newest sample, not each one.)
    least = {JS: n_cont, ROD: n_cont, CMD: 100, PLANT_STATUS: n_cont // 100}
    for topic, (published, _, lost) in counts.items():
        assert published > least[topic], counts
        assert lost == 0, f"{topic}: {lost} of {published} lost"
    for topic in (JS, ROD, CMD, PLANT_STATUS, CTRL_STATUS):
        r = recorder[topic]
        assert (r["gaps"], r["dropped"]) == (0, 0), r
    # The recorder really fell behind by the stall and says so (messages and seconds).
    for topic in (JS, ROD):
        assert recorder[topic]["max_backlog"] >= 0.5 * (n_cont - n_stop), recorder[topic]
        assert recorder[topic]["max_lag_s"] >= 0.5 * stall_s, recorder[topic]
    assert np.all(np.diff(a[JS].stamp_ns) == 1_000_000)  # every sample, in order
    assert np.array_equal(a[CMD]["sequence"], np.arange(len(a[CMD])))

    # The plant never waited for the recorder: no fault, nothing rejected, every sample answered
    # in lockstep; in realtime its own send times kept the nominal rate through the stall.
    ps = a[PLANT_STATUS]
    if clock_mode == "realtime":
        # Against the plant's own rate over as many samples just before the stall (the same
        # machine, the same minute), since a loaded 2-core machine may hold it below 1 kHz
        # anyway: a plant that waited for the stopped recorder would fall far below that.
        before = plant_rate_over(ps, max(1, 2 * n_stop - n_cont), n_stop)
        during = plant_rate_over(ps, n_stop, n_cont)
        assert during >= 0.5 * before, (during, before)
    else:
        assert int(ps["commands_received"][-1]) >= int(ps["samples_published"][-1]) - 1
    assert int(ps["fault"].max()) == Fault.NONE
    assert int(ps["commands_rejected"][-1]) == 0 and int(ps["command_timeouts"][-1]) == 0


def test_a_stall_past_the_margin_is_counted_by_the_recorder_and_the_report(tmp_path, graph, probe):
    margin_s = 0.5  # 500 samples of history on both sides instead of 10 000
    env = dict(os.environ, **{itf.MARGIN_ENV: str(margin_s)})
    bag = tmp_path / "bag"
    g = graph("realtime", bag, probe, env)
    # 16 margins: at 4 (2 000 samples) one run on a quiet machine lost nothing - buffers beyond the
    # histories (Fast DDS's transport) held them; the premise of this test is a certain overflow.
    stall_recorder(g, probe, 16 * round(margin_s * 1000))
    codes = finish(g, probe, 1000)
    assert codes == {"plant": 0, "controller": 0, "recorder": 0}, codes
    counts, recorder, _ = published_vs_bag(bag)
    for topic in (JS, ROD, CMD):
        lost = counts[topic][2]
        # (Commands: in realtime as many as the controller manages, maybe too few to overflow.)
        assert lost > 0 or topic == CMD, f"{topic}: a stall of 16 margins lost nothing?"
        # The recorder's own count of what it never got is the publishers' count.
        assert recorder[topic]["gaps"] == lost, (topic, recorder[topic], counts[topic])
    # Its diagnostics said so while running, with the total.
    total = sum(r["gaps"] + r["dropped"] for r in recorder.values())
    warned = [s for s in probe.recorder if s.level == DiagnosticStatus.WARN]
    assert warned and warned[-1].message == f"{total} messages lost", probe.recorder[-1:]
    # And the report's loss table has the same numbers.
    summary = write_report(
        bag, tmp_path / "report", model_figures=False, namespace=NS, progress=None
    )
    for topic in (JS, ROD, CMD):
        row = summary["topics"][topic]
        assert (row["lost"], row["gaps"]) == (counts[topic][2], counts[topic][2]), row
    assert summary["messages_lost_total"] >= sum(counts[t][2] for t in (JS, ROD, CMD))
    assert summary["sensor_topics_lossless"] is False
    text = (tmp_path / "report" / "report.md").read_text()
    assert f"{summary['messages_lost_total']} messages lost" in text
