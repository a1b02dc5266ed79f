"""``slidercrank-run``: start the graph as separate processes; the main job records a full run.

* ``slidercrank-run main [--lockstep] [--duration 40]``: recorder, controller and plant from the
  graph file, the paper's closed-loop start-up from rest for ``duration`` seconds of mechanism
  time, live progress, clean shutdown (Ctrl-C or any node failing stops them all), then the
  report: ``runs/<timestamp>/`` holds ``bag/``, ``report.md``, ``summary.json``, figures and logs.
* ``slidercrank-run graph [--lockstep]``: the same graph without the time limit or the report,
  until Ctrl-C.
* ``--live [--live-port 8765] [--live-host 127.0.0.1]`` (both): the recorder also serves every
  topic to Foxglove (``ws://localhost:8765``, :mod:`slidercrank_bag.live`).

Discovery stays on this host and, unless ``ROS_DOMAIN_ID`` is set, the run picks a private
random domain id (printed), so two runs on one machine never mix.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import json
import os
import re
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path
from typing import Any

from slidercrank_bag.live import DEFAULT_HOST, DEFAULT_PORT
from slidercrank_bringup.graph import (
    DEFAULT_GRAPH,
    Graph,
    GraphConfigError,
    NodeSpec,
    load_graph,
)
from slidercrank_bringup.graph_check import check_graph
from slidercrank_interface.cli_args import (
    ArgumentParser,
    UsageError,
    check_domain_env,
    domain_id,
    fail,
    number,
    output_dir,
)
from slidercrank_interface.ros_env import apply_isolation_defaults, random_domain_id

LAYOUT = DEFAULT_GRAPH.parent / "foxglove_layout.json"

# How long the main job looks for a foreign plant before starting its own [s] (discovery).
FOREIGN_PLANT_WINDOW_S = 3.5
STOP_ORDER = ("plant", "controller", "recorder")  # sensors stop first; the recorder finishes last


def graph_env(domain_id: int | None) -> dict[str, str]:
    """The environment of a graph run (also applied to this process, whose monitor joins it).

    Localhost-only discovery unless the caller chose a range; the domain id is ``domain_id``,
    else ``$ROS_DOMAIN_ID``, else a random private one in 1..101.
    """
    apply_isolation_defaults()
    env = dict(os.environ)
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    elif "ROS_DOMAIN_ID" not in env:
        env["ROS_DOMAIN_ID"] = str(random_domain_id())
    os.environ.update(env)  # the monitor node (this process) joins the same graph
    return env


class _Monitor:
    """An rclpy node in the runner's process that follows the statuses for progress and stop.

    It subscribes by absolute name to where the graph file puts each node's topics (namespace
    and remaps of the plant and of the controller), so a renamed or moved plant is followed.
    """

    def __init__(self, plant: NodeSpec, controller: NodeSpec | None) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from slidercrank_interface import interface as itf
        from slidercrank_msgs.msg import ControllerStatus, PlantStatus

        self._rclpy = rclpy
        from rclpy.signals import SignalHandlerOptions

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self.node = Node("run_monitor", namespace=plant.namespace or "/")
        self.plant: PlantStatus | None = None
        self.controller: ControllerStatus | None = None
        commander = controller or plant  # a graph without a controller: its command topic
        self.joint_states = plant.resolve(itf.TOPIC_JOINT_STATES)
        self.command = commander.resolve(itf.TOPIC_ACTUATOR_COMMAND)
        self.plant_status_topic = plant.resolve(itf.TOPIC_PLANT_STATUS)
        self.node.create_subscription(
            PlantStatus, self.plant_status_topic, self._on_plant, itf.STATUS_QOS
        )
        if controller is not None:
            self.node.create_subscription(
                ControllerStatus,
                controller.resolve(itf.TOPIC_CONTROLLER_STATUS),
                self._on_ctrl,
                itf.STATUS_QOS,
            )
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        # Shutting the executor down while it spins ends the monitor; nothing to report.
        with contextlib.suppress(Exception):
            self.executor.spin()

    def _on_plant(self, msg: object) -> None:
        self.plant = msg

    def _on_ctrl(self, msg: object) -> None:
        self.controller = msg

    def subscribers(self, topic: str) -> int:
        """Subscribers of a topic (absolute name)."""
        return self.node.count_subscribers(topic)

    def publishers(self, topic: str) -> int:
        """Publishers of a topic (absolute name)."""
        return self.node.count_publishers(topic)

    def second_plant(self) -> str | None:
        """What the controller says about a second plant in the namespace, if anything."""
        c = self.controller
        if c is not None and c.sensor_publishers > 1:
            return f"the controller reports: {c.warning}"
        return None

    def mechanism_time(self) -> float:
        """Seconds of mechanism time published by the plant so far."""
        p = self.plant
        return 0.0 if p is None or p.nominal_rate <= 0 else p.samples_published / p.nominal_rate

    def progress(self) -> str:
        """One line of live progress."""
        p, c = self.plant, self.controller
        parts = [f"[{self.mechanism_time():7.2f} s]"]
        if c is not None:
            parts.append("rotating   " if c.rotating else "oscillating")
            parts.append(f"f={c.frequency:5.2f} Hz")
            parts.append(f"pulses {c.pulse_height_positive:+.3f}/{c.pulse_height_negative:+.3f} N")
            parts.append(f"rod load BDC {c.rod_load_bdc:5.2f} N TDC {c.rod_load_tdc:5.2f} N")
        if p is not None:
            parts.append(f"plant {p.achieved_rate:6.0f} Hz")
            if p.fault:
                parts.append(f"FAULT {p.fault_message}")
        if c is not None and c.warning:
            parts.append(f"WARNING {c.warning}")
        return "  ".join(parts)

    def close(self) -> None:
        self.executor.shutdown()
        # The spin thread must be gone before the process can end (an rclpy wait set still
        # held by a daemon thread at exit aborts the interpreter).
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self._rclpy.try_shutdown()


WAIT_WORD_S = 5.0
"""Whoever waits says so at least this often [s]."""
RECORDER_DEAD_GRACE_S = 3.0
"""Stop grace for the rest once the recorder died [s]: there is nothing left to keep, and a
node waiting for a dead reader's acknowledgements would hold the stop for its DDS lease (~20 s)."""
_LIVE_LINE = re.compile(r"live view on (ws://\S+)")


def _wait(
    cond: Callable[[], bool],
    timeout: float,
    graph: Graph,
    what: str,
    say: Callable[[str], None],
    also: Callable[[], None] = lambda: None,
) -> None:
    """Wait for ``cond``, saying what for every :data:`WAIT_WORD_S`; a node's death ends it."""
    start = time.monotonic()
    next_word = start + WAIT_WORD_S
    while not cond():
        also()
        dead = graph.failed()
        if dead is not None:
            raise RuntimeError(
                f"{dead.spec.key} exited with {dead.returncode} while waiting for {what}:\n"
                f"{dead.tail()}"
            )
        now = time.monotonic()
        if now > start + timeout:
            raise RuntimeError(f"timed out after {timeout:g} s waiting for {what}")
        if now >= next_word:
            say(f"waiting for {what} ({now - start:.0f} s of at most {timeout:g} s)")
            next_word = now + WAIT_WORD_S
        time.sleep(0.05)


def plant_readers(specs: Mapping[str, NodeSpec]) -> int:
    """How many readers of its sensor topics the plant waits for: the controller and the
    recorder of the graph file (each that is there)."""
    return sum(k in specs for k in ("controller", "recorder"))


def configure_clock(specs: dict[str, NodeSpec], *, lockstep: bool) -> None:
    """What ``main`` and ``graph`` both give the nodes, so that they start the same graph.

    The plant: the clock mode and to wait for its readers (the controller and the recorder)
    before its first sample, so the bag starts at sample 0; in lockstep also for the readers of
    ``/clock``. The controller and the recorder: simulated time in lockstep.
    """
    if "plant" not in specs:
        raise GraphConfigError("the graph file lacks the node 'plant'")
    plant = specs["plant"]
    readers = plant_readers(specs)
    plant.parameters.update(clock_mode="lockstep" if lockstep else "realtime")
    if readers:
        plant.parameters["wait_for_subscribers"] = readers
    if lockstep:
        if "recorder" in specs:
            specs["recorder"].args.append("--use-sim-time")
        if "controller" in specs:
            specs["controller"].parameters["use_sim_time"] = True
        if readers:
            # The recorder and the controller read /clock: a recorder that matched the sensor
            # topics first missed the first /clock messages (86 of a lockstep soak's).
            plant.parameters["wait_for_clock_subscribers"] = readers


def live_layout(specs: Mapping[str, NodeSpec], run_dir: Path) -> Path:
    """The Foxglove layout for this graph: the package's for a plant in ``/slidercrank``, else
    one for the plant's namespace written into the run folder."""
    from slidercrank_bringup.foxglove_layout import NAMESPACE, layout_json

    ns = run_places(specs)["plant_namespace"]
    if ns == NAMESPACE:
        return LAYOUT
    path = run_dir / "foxglove_layout.json"
    path.write_text(layout_json(ns), encoding="utf-8")
    return path


class _LiveAddress:
    """Prints the live view's address once the recorder says where it serves (port 0: the one
    the OS gave)."""

    def __init__(self, graph: Graph, wanted: bool, layout: Path = LAYOUT) -> None:
        self.graph, self.pending, self.layout = graph, wanted, layout

    def __call__(self) -> None:
        proc = self.graph.procs.get("recorder")
        if not self.pending or proc is None:
            return
        found = _LIVE_LINE.search(proc.log.read_text(errors="replace"))
        if found:
            url = found.group(1).replace("ws://127.0.0.1:", "ws://localhost:")
            layout = self.layout
            print(f"live view: {url} (Foxglove: open connection; layout: {layout})", flush=True)
            self.pending = False


def start_graph(
    graph: Graph,
    specs: Mapping[str, NodeSpec],
    monitor: _Monitor,
    env: Mapping[str, str],
    say: Callable[[str], None],
    live: _LiveAddress,
) -> None:
    """Start the graph file's nodes in the order ``main`` and ``graph`` share.

    Every node but the plant first (recorder, controller, then any others); once the recorder
    holds the controller's command topic, and no foreign plant publishes where ours will, the
    plant, which then waits for its readers (:func:`configure_clock`).

    :raises RuntimeError: a node died while waiting, a wait timed out, or a foreign plant runs.
    """
    order = [k for k in ("recorder", "controller") if k in specs]
    order += [k for k in specs if k not in (*order, "plant")]
    for key in order:
        graph.start(specs[key])
    if "recorder" in specs:
        # The recorder must hold the controller's topics before the first sample exists.
        _wait(
            lambda: monitor.subscribers(monitor.command) >= 1,
            30.0,
            graph,
            f"the recorder to subscribe to {monitor.command}",
            say,
            also=live,
        )
    # A plant of someone else's on this domain and namespace would mix its samples with
    # ours. Fast DDS matches most participants in 0.05-0.2 s, but about one in ten only at
    # the next announcement (~3 s): look for one over that window, not at one instant.
    window_end = time.monotonic() + FOREIGN_PLANT_WINDOW_S
    foreign = monitor.publishers(monitor.joint_states)
    while not foreign and time.monotonic() < window_end:
        live()
        time.sleep(0.05)
        foreign = monitor.publishers(monitor.joint_states)
    if foreign:
        raise RuntimeError(
            f"{foreign} publisher(s) of {monitor.joint_states} before the plant was started: "
            "another plant runs on this domain and namespace "
            f"(ROS_DOMAIN_ID={env.get('ROS_DOMAIN_ID')}); stop it or choose another domain"
        )
    graph.start(specs["plant"])
    live()


def stop_graph(graph: Graph) -> dict[str, int]:
    """Stop every node (sensors first, the recorder last); quickly once the recorder is dead."""
    rec = graph.procs.get("recorder")
    if rec is not None and rec.returncode is not None:
        return graph.stop_at_once(RECORDER_DEAD_GRACE_S)
    return graph.stop(STOP_ORDER)


def recorder_losses(graph: Graph) -> str | None:
    """What the recorder's exit table says it did not record (its ``total`` row), None when it
    recorded everything it was sent (or printed no table)."""
    proc = graph.procs.get("recorder")
    if proc is None or not proc.log.is_file():
        return None
    rows = [ln.split() for ln in proc.log.read_text(errors="replace").splitlines()]
    totals = [r for r in rows if len(r) == 6 and r[0] == "total" and "".join(r[1:]).isdigit()]
    if not totals:
        return None
    dropped, gaps, missed = (int(x) for x in totals[-1][3:])
    if not (dropped or gaps or missed):
        return None
    return (
        f"the bag is incomplete: {dropped} dropped, {gaps} in gaps, {missed} missed at the start "
        f"(the recorder's table: {proc.log})"
    )


def _print(line: str) -> None:
    print(line, flush=True)


def record_run(
    specs: dict[str, NodeSpec],
    run_dir: Path,
    *,
    lockstep: bool,
    duration: float,
    env: dict[str, str],
    quiet: bool = False,
    stop: threading.Event | None = None,
    configs: tuple[Path, ...] = (),
    custom_data: dict[str, str] | None = None,
    on_tick: Callable[[Graph], None] | None = None,
    live: bool = False,
) -> str | None:
    """Record recorder + controller + plant for ``duration`` s of mechanism time into run_dir/bag.

    Start order (:func:`start_graph`): recorder, controller, then (once the recorder holds the
    controller's topics) the plant, which waits for two subscribers per sensor topic, so the bag
    starts at sample 0. Stop order: plant, controller, recorder (which then finishes the bag).

    :param configs: further configuration files to store in the bag (the graph file ...).
    :param custom_data: further key/values for the bag's metadata.
    :param on_tick: called about once per wall second while the plant runs, with the graph (its
        processes' pids, e.g. for a soak's CPU and memory samples).
    :param live: print the live view's address once the recorder serves it.
    :returns: None on success, else what failed.
    """
    missing = [k for k in ("plant", "controller", "recorder") if k not in specs]
    if missing:
        raise GraphConfigError(f"the graph file lacks the node(s) {missing}")
    clock = "lockstep" if lockstep else "realtime"
    rec, ctrl, plant = specs["recorder"], specs["controller"], specs["plant"]
    config_args = [str(f) for s in (plant, ctrl) for f in s.params_files]
    rec.args += [
        "-o",
        str(run_dir / "bag"),
        "--run-config",
        *config_args,
        "--custom-data",
        f"clock_mode={clock}",
        f"duration_s={duration:g}",
        *(f"{k}={v}" for k, v in run_places(specs).items()),
    ]
    configure_clock(specs, lockstep=lockstep)
    stop = stop or threading.Event()
    graph = Graph(env, run_dir / "logs")
    monitor = _Monitor(plant, ctrl)
    failure: str | None = None
    codes: dict[str, int] = {}
    say = (lambda _line: None) if quiet else _print
    try:
        layout = live_layout(specs, run_dir) if live else LAYOUT
        start_graph(graph, specs, monitor, env, _print, _LiveAddress(graph, live, layout))
        next_print = next_tick = 0.0
        next_word = time.monotonic() + WAIT_WORD_S
        while not stop.is_set() and monitor.mechanism_time() < duration:
            dead = graph.failed()
            if dead is not None:
                failure = f"{dead.spec.key} exited with {dead.returncode}:\n{dead.tail()}"
                break
            failure = monitor.second_plant()
            if failure is not None:
                break
            now = time.monotonic()
            if monitor.plant is None and now >= next_word:
                # The plant waits for its readers, or has not been discovered yet: say so.
                _print(f"waiting for the plant's first status on {monitor.plant_status_topic}")
                next_word = now + WAIT_WORD_S
            if now >= next_print:
                say(monitor.progress())
                next_print = now + 1.0
            if on_tick is not None and now >= next_tick:
                on_tick(graph)
                next_tick = now + 1.0
            time.sleep(0.02)
        if stop.is_set():
            failure = "interrupted"
        say(monitor.progress())
    except RuntimeError as exc:
        failure = str(exc)
    finally:
        codes = stop_graph(graph)
        monitor.close()
    say(f"stopped: {', '.join(f'{k} exit {v}' for k, v in codes.items())}")
    if failure is None and codes.get("recorder") != 0:
        failure = f"the recorder exited with {codes.get('recorder')}"
    return failure


def make_run_dir(parent: Path, pattern: str) -> Path:
    """Create ``parent/<now formatted with pattern>`` (a new directory).

    :raises UsageError: when it cannot be created (named, with the reason).
    """
    run_dir = parent / datetime.now().strftime(pattern)
    try:
        run_dir.mkdir(parents=True, exist_ok=False)
    except OSError as exc:
        raise UsageError(f"--out '{parent}': cannot create '{run_dir}': {exc.strerror}") from exc
    return run_dir


def add_live(specs: dict[str, NodeSpec], host: str, port: int) -> str:
    """Let the graph's recorder serve the live view; return its address (as asked: port 0 is
    the OS's choice, printed by :func:`start_graph` once the recorder serves)."""
    if "recorder" not in specs:
        raise GraphConfigError("--live needs the graph file's recorder (it serves the view)")
    specs["recorder"].args += ["--live", "--live-host", host, "--live-port", str(port)]
    return f"ws://{'localhost' if host == '127.0.0.1' else host}:{port}"


def _namespace_of(topic: str) -> str:
    return topic.rsplit("/", 1)[0] or "/"


def run_places(specs: Mapping[str, NodeSpec]) -> dict[str, str]:
    """Where the graph file puts the run's topics: the plant's namespace and node name and the
    controller's namespace (namespaces and remaps applied); stored in the bag's custom_data
    (:data:`slidercrank_bag.provenance.PLACE_KEYS`) and given to the report."""
    from slidercrank_interface import interface as itf

    plant = specs["plant"]
    places = {
        "plant_namespace": _namespace_of(plant.resolve(itf.TOPIC_JOINT_STATES)),
        "plant_node": plant.name or itf.PLANT_NODE_NAME,
    }
    ctrl = specs.get("controller")
    places["controller_namespace"] = (
        _namespace_of(ctrl.resolve(itf.TOPIC_CONTROLLER_STATUS))
        if ctrl is not None
        else places["plant_namespace"]
    )
    return places


def report_kwargs(places: Mapping[str, str]) -> dict[str, Any]:
    """The places as :func:`slidercrank_analysis.report.write_report`'s keyword arguments.

    Only what differs from the report's defaults is passed beside ``namespace`` (its
    ``plant_node`` and ``controller_namespace`` parameters are newer than the plain call).
    """
    kwargs: dict[str, Any] = {"namespace": places["plant_namespace"]}
    if places.get("plant_node", "plant") != "plant":
        kwargs["plant_node"] = places["plant_node"]
    if places.get("controller_namespace", kwargs["namespace"]) != kwargs["namespace"]:
        kwargs["controller_namespace"] = places["controller_namespace"]
    return kwargs


def _report(
    args: argparse.Namespace,
    specs: Mapping[str, NodeSpec],
    run_dir: Path,
    stop: threading.Event,
) -> int:
    """The main job's report phase; Ctrl-C stops it, keeps the bag and says so."""
    signal.signal(signal.SIGINT, signal.default_int_handler)  # Ctrl-C now ends the report
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    bag = run_dir / "bag"
    redo = f"scripts/report.py {bag} --out {run_dir / 'report'}"
    try:
        if stop.is_set():  # Ctrl-C after the recording ended, before this handler was in place
            raise KeyboardInterrupt
        from slidercrank_analysis.report import write_report

        kwargs = report_kwargs(run_places(specs))
        if args.quiet:
            kwargs["progress"] = None
        summary = write_report(bag, run_dir, **kwargs)
    except KeyboardInterrupt:
        note = f"the report was interrupted: the bag is kept in {bag}; to make it: {redo}"
        (run_dir / "REPORT_UNFINISHED.txt").write_text(note + "\n", encoding="utf-8")
        print(f"slidercrank main job: {note}", file=sys.stderr, flush=True)
        return 1
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        note = f"the report failed ({exc}); the bag is kept in {bag}"
        (run_dir / "REPORT_UNFINISHED.txt").write_text(note + "\n", encoding="utf-8")
        print(f"slidercrank main job: {note}", file=sys.stderr, flush=True)
        return 1
    (run_dir / "run.json").write_text(
        json.dumps(
            {
                "clock_mode": "lockstep" if args.lockstep else "realtime",
                "duration_s": args.duration,
                "graph": [dataclasses.asdict(s) for s in specs.values()],
            },
            indent=2,
            default=str,
        ),
        encoding="utf-8",
    )
    print(f"report: {run_dir / 'report.md'}", flush=True)
    if not summary.get("rotation_reached"):
        print("slidercrank main job: rotation was NOT reached", file=sys.stderr)
        return 3
    return 0


def _stop_on_signals() -> threading.Event:
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return stop


def run_main(args: argparse.Namespace) -> int:
    """The main job: a recorded closed-loop start-up and its report."""
    specs = args.specs
    if args.live:
        add_live(specs, args.live_host, args.live_port)
    run_dir = make_run_dir(Path(args.out), "%Y%m%d-%H%M%S")
    env = graph_env(args.domain_id)
    clock = "lockstep" if args.lockstep else "realtime"
    print(
        f"slidercrank main job: {clock}, {args.duration:g} s of mechanism time, "
        f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}, output {run_dir}",
        flush=True,
    )
    stop = _stop_on_signals()
    failure = record_run(
        specs,
        run_dir,
        lockstep=args.lockstep,
        duration=args.duration,
        env=env,
        quiet=args.quiet,
        stop=stop,
        live=args.live,
    )
    if failure is not None:
        print(f"slidercrank main job FAILED: {failure}", file=sys.stderr, flush=True)
        print(f"logs: {run_dir / 'logs'}", file=sys.stderr)
        return 1
    return _report(args, specs, run_dir, stop)


def run_graph(args: argparse.Namespace) -> int:
    """Start the graph file's nodes as ``main`` does and keep them running until Ctrl-C or a
    node fails."""
    specs = args.specs
    if args.live:
        add_live(specs, args.live_host, args.live_port)
    configure_clock(specs, lockstep=args.lockstep)
    run_dir = make_run_dir(Path(args.out), "graph-%Y%m%d-%H%M%S")
    if "recorder" in specs:  # the bag of the run, beside its logs (not the current directory)
        specs["recorder"].args += ["-o", str(run_dir / "bag")]
    env = graph_env(args.domain_id)
    graph = Graph(env, run_dir / "logs")
    monitor = _Monitor(specs["plant"], specs.get("controller"))
    stop = _stop_on_signals()
    print(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; logs and bag in {run_dir}", flush=True)
    rc = 0
    warned = None
    live = _LiveAddress(graph, args.live, live_layout(specs, run_dir) if args.live else LAYOUT)
    try:
        start_graph(graph, specs, monitor, env, _print, live)
        print(f"running: {', '.join(graph.procs)} (Ctrl-C stops them)", flush=True)
        next_word = time.monotonic() + WAIT_WORD_S
        heard = False
        while not stop.is_set():
            live()
            now = time.monotonic()
            if not heard and monitor.plant is not None:
                heard = True
                print(f"the plant publishes: {monitor.progress()}", flush=True)
            elif not heard and now >= next_word:
                # The plant waits for its readers, or has not been discovered yet: say so.
                print(f"waiting for the plant's first status on {monitor.plant_status_topic}")
                next_word = now + WAIT_WORD_S
            dead = graph.failed()
            if dead is not None:
                print(
                    f"{dead.spec.key} exited with {dead.returncode}:\n{dead.tail()}",
                    file=sys.stderr,
                )
                rc = 1
                break
            second = monitor.second_plant()
            if second != warned and second is not None:
                print(f"slidercrank-run graph: WARNING {second}", file=sys.stderr, flush=True)
            warned = second
            time.sleep(0.1)
    except RuntimeError as exc:
        print(f"slidercrank-run graph: {exc}", file=sys.stderr, flush=True)
        rc = 1
    finally:
        stop_graph(graph)
        monitor.close()
    lost = recorder_losses(graph)
    if lost is not None:
        print(f"slidercrank-run graph: WARNING {lost}", file=sys.stderr, flush=True)
    return rc


def swap_plant(specs: dict[str, NodeSpec], executable: str, params: Path | None) -> None:
    """``--plant EXECUTABLE [--plant-params FILE]``: another plant in the graph file's plant
    entry (its name, namespace and remaps stay); the emulator's parameter files and overrides
    do not apply to it, so the given file replaces them.

    :raises UsageError: the parameter file does not exist.
    """
    if "plant" not in specs:
        raise GraphConfigError("--plant: the graph file lacks the node 'plant'")
    plant = specs["plant"]
    plant.executable = executable
    plant.parameters = {}
    plant.params_files = []
    if params is not None:
        if not params.is_file():
            raise UsageError(f"--plant-params '{params}': no such file")
        plant.params_files = [params.resolve()]


def main(argv: list[str] | None = None) -> int:
    """Console entry point ``slidercrank-run``."""
    parser = ArgumentParser(
        prog="slidercrank-run",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    for name, helptext in (
        ("main", "the main job: a recorded run and its report"),
        ("graph", "start the graph until Ctrl-C"),
    ):
        p = sub.add_parser(name, help=helptext)
        p.add_argument(
            "--graph",
            type=Path,
            default=DEFAULT_GRAPH,
            help="graph file (default: slidercrank_bringup/config/graph.yaml)",
        )
        p.add_argument(
            "--lockstep",
            action="store_true",
            help="simulated time, each step waits for the controller's answer",
        )
        p.add_argument(
            "--out",
            type=Path,
            default=Path("runs"),
            help="parent directory of the run (default runs); the graph's bag goes under it too",
        )
        p.add_argument(
            "--domain-id",
            type=domain_id,
            default=None,
            help="ROS domain id, 0..232 (default: $ROS_DOMAIN_ID or a random private one)",
        )
        p.add_argument(
            "--plant",
            metavar="EXECUTABLE",
            help="run this plant (a rig driver) instead of the graph file's (name or path)",
        )
        p.add_argument(
            "--plant-params",
            type=Path,
            metavar="FILE",
            help="the --plant's parameter file (replaces the graph file's for the plant)",
        )
        p.add_argument(
            "--live", action="store_true", help="serve every topic to Foxglove (WebSocket)"
        )
        p.add_argument(
            "--live-port",
            type=number(0, 65535, integer=True),
            default=DEFAULT_PORT,
            help="(default 8765; 0: a free port, printed once served)",
        )
        p.add_argument(
            "--live-host",
            default=DEFAULT_HOST,
            help="address of the live view (default 127.0.0.1: this machine only)",
        )
        if name == "main":
            p.add_argument(
                "--duration",
                type=number(0.0, 1.0e6, min_inclusive=False, unit="s"),
                default=40.0,
                help="mechanism time to run, > 0 [s] (default 40, as the paper's Fig. 7)",
            )
            p.add_argument("--quiet", action="store_true", help="no live progress lines")
    args = parser.parse_args(argv)
    try:
        # Everything is checked before the first directory or process exists.
        if args.domain_id is None:
            check_domain_env()
        output_dir(args.out, "--out")
        args.specs = load_graph(args.graph)
        if args.plant is not None:
            swap_plant(args.specs, args.plant, args.plant_params)
        elif args.plant_params is not None:
            raise UsageError("--plant-params needs --plant EXECUTABLE")
        check_graph(args.specs)  # the whole file, before any directory or process exists
        return run_main(args) if args.command == "main" else run_graph(args)
    except (GraphConfigError, UsageError) as exc:
        return fail("slidercrank-run", exc)


if __name__ == "__main__":
    sys.exit(main())
