"""``slidercrank-run``: start the graph as separate processes; the main job records a full run.

* ``slidercrank-run main [--lockstep] [--duration 40]``: recorder, controller and plant from the
  graph file, the paper's closed-loop start-up from rest for ``duration`` seconds of mechanism
  time, live progress, clean shutdown (Ctrl-C or any node failing stops them all), then the
  report: ``runs/<timestamp>/`` holds ``bag/``, ``report.md``, ``summary.json``, figures and logs.
* ``slidercrank-run graph [--lockstep]``: the same graph, started the same way
  (:mod:`slidercrank_bringup.launch`), without the time limit or the report, until Ctrl-C.
* ``--plant EXECUTABLE [--plant-params FILE]`` (both): another plant (a rig driver) in the graph
  file's plant entry. The whole graph file is checked before anything starts
  (:mod:`slidercrank_bringup.graph_check`).
* ``--live [--live-port 8765] [--live-host 127.0.0.1]`` (both): the recorder also serves every
  topic to Foxglove (``ws://localhost:8765``, :mod:`slidercrank_bag.live`).

Discovery stays on this host and, unless ``ROS_DOMAIN_ID`` is set, the run picks a private
random domain id (printed), so two runs on one machine never mix.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Mapping
from datetime import datetime
from pathlib import Path

from slidercrank_bag.live import DEFAULT_HOST, DEFAULT_PORT
from slidercrank_bringup.graph import (
    DEFAULT_GRAPH,
    Graph,
    GraphConfigError,
    NodeSpec,
    load_graph,
)
from slidercrank_bringup.graph_check import check_graph
from slidercrank_bringup.launch import (
    LAYOUT,
    WAIT_WORD_S,
    LiveAddress,
    add_live,
    configure_clock,
    live_layout,
    recorder_losses,
    report_kwargs,
    run_places,
    start_graph,
    stop_graph,
    swap_plant,
)
from slidercrank_bringup.launch import STOP_ORDER as STOP_ORDER  # imported from here by others
from slidercrank_bringup.monitor import RunMonitor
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
    monitor = RunMonitor(plant, ctrl)
    failure: str | None = None
    codes: dict[str, int] = {}
    say = (lambda _line: None) if quiet else _print
    try:
        layout = live_layout(specs, run_dir) if live else LAYOUT
        start_graph(graph, specs, monitor, env, _print, LiveAddress(graph, live, layout))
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
    first = next(iter(specs.values()))
    plant = specs.get("plant") or NodeSpec("plant", "", namespace=first.namespace)
    monitor = RunMonitor(plant, specs.get("controller"))
    stop = _stop_on_signals()
    print(f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']}; logs and bag in {run_dir}", flush=True)
    rc = 0
    warned = None
    live = LiveAddress(graph, args.live, live_layout(specs, run_dir) if args.live else LAYOUT)
    try:
        start_graph(graph, specs, monitor, env, _print, live)
        print(f"running: {', '.join(graph.procs)} (Ctrl-C stops them)", flush=True)
        next_word = time.monotonic() + WAIT_WORD_S
        heard = "plant" not in specs  # nothing to wait for without a plant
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
