"""The ``main()`` of every node of the project: initialise, spin, shut down (try/finally).

The ros2/demos Jazzy pattern, with two changes.

* The spin: subscriptions are drained by :func:`slidercrank_interface.raw_spin.spin_draining` and an
  executor serves the rest every few milliseconds, since a SingleThreadedExecutor alone costs a
  third of a core per 2 kHz of messages (measured in :mod:`slidercrank_interface.raw_spin`) and a
  node at 1 kHz fell behind on this machine.
* The signals: rclpy's own SIGINT/SIGTERM handler shuts the context down *before* the
  ``finally`` runs, so a node could no longer wait for its subscribers to acknowledge the last
  samples (a recorder would miss them). Here the signals only set a flag; the spin loop ends, the
  node is destroyed while the context is still valid, then rclpy shuts down.
"""

from __future__ import annotations

import argparse
import faulthandler
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from slidercrank_interface.cli_args import ArgumentParser, UsageError, check_domain_env
from slidercrank_interface.raw_spin import spin_draining
from slidercrank_interface.ros_env import apply_isolation_defaults
from slidercrank_interface.ros_params import command_line_overrides
from slidercrank_interface.table import ParameterError, parameter_specs

N = TypeVar("N", bound=Node)

# The hot path is the 1 kHz subscriptions, drained by spin_draining (a third of the CPU of an
# rclpy executor, see raw_spin); every TICK_S the executor serves everything else.
TICK_S = 0.005
EXECUTOR_CALLS_PER_TICK = 2


def run_node(
    make_node: Callable[[], N],
    prog: str,
    args: list[str] | None = None,
    *,
    run: Callable[[N, threading.Event], int] | None = None,
    errors: tuple[type[Exception], ...] = (),
) -> int:
    """Create the node, run it until SIGINT/SIGTERM or a shutdown, destroy it; exit code.

    :param make_node: builds the node (after ``rclpy.init``).
    :param prog: the executable's name for error messages.
    :param args: command-line arguments (``sys.argv`` when ``None``).
    :param run: the node's own loop, ``run(node, stop) -> exit code`` (a recorder, a replay);
        default: drain its subscriptions and let an executor serve the rest until ``stop``.
    :param errors: further exceptions that mean "bad configuration": message and exit 1.
    :returns: 0 on a clean stop, 1 on invalid parameters or when the node reports ``crashed``.
    """
    # A native crash (rcl, Fast DDS, a device library) would leave only exit code -11 in a log:
    # with the handler the log holds every thread's Python stack at the crash.
    faulthandler.enable(all_threads=True)
    apply_isolation_defaults()
    try:
        check_domain_env()
    except UsageError as exc:
        _cannot_start(prog, exc)
        return 1
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:  # rcl parses --params-file here: a missing or broken file
        _cannot_start(prog, exc)
        return 1
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node: N | None = None
    try:
        node = make_node()
        if run is not None:
            return run(node, stop)
        serve_draining(node, stop)
    except ParameterError as exc:
        print(f"{prog}: invalid parameters: {exc}", file=sys.stderr, flush=True)
        return 1
    except errors as exc:
        print(f"{prog}: {exc}", file=sys.stderr, flush=True)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if getattr(node, "crashed", False) else 0


def serve_draining(
    node: Node,
    stop: threading.Event,
    after_wake: Callable[[], None] | None = None,
    tick_s: float = TICK_S,
    calls_per_tick: int = EXECUTOR_CALLS_PER_TICK,
) -> int:
    """The default spin: drain the subscriptions, let an executor serve the rest every tick.

    :param after_wake: called after each wake-up's messages were all handled (see
        :func:`slidercrank_interface.raw_spin.spin_draining`).
    :param tick_s: period of the executor's turns [s]; each costs ~0.2 ms of CPU here (it
        rebuilds its wait set of every entity of the node), so a node whose executor serves
        only low-rate work takes a longer tick.
    :param calls_per_tick: ``spin_once`` calls per tick (each handles at most one callback).
    """
    executor = SingleThreadedExecutor()
    executor.add_node(node)

    def serve_the_rest() -> None:
        # Services, timers, lifecycle and parameter requests: a little of the executor's
        # work per tick (it may take a subscription message too, on this same thread).
        for _ in range(calls_per_tick):
            executor.spin_once(timeout_sec=0.0)

    spin_draining(node, stop.is_set, on_tick=serve_the_rest, tick_s=tick_s, after_wake=after_wake)
    return 0


def parameter_help(tables: Iterable[type]) -> str:
    """The parameters of ``tables`` for ``--help``: name, default, unit, limits, description."""
    lines = ["parameters (--ros-args --params-file FILE / -p name:=value):"]
    for cls in tables:
        for spec in parameter_specs(cls):
            limits = ""
            if spec.choices:
                limits = f" one of {', '.join(spec.choices)};"
            elif spec.min is not None or spec.max is not None:
                lo = (
                    ""
                    if spec.min is None
                    else f"{spec.min:g} {'<=' if spec.min_inclusive else '<'} "
                )
                hi = "" if spec.max is None else f" <= {spec.max:g}"
                limits = f" {lo}{spec.name}{hi};"
            unit = f" [{spec.unit}]" if spec.unit else ""
            ro = " (read-only)" if spec.read_only else ""
            lines.append(f"  {spec.name} = {spec.default!r}{unit}{ro}:{limits} {spec.description}")
    return "\n".join(lines)


def node_command_line(
    argv: list[str], prog: str, description: str, tables: Iterable[type]
) -> int | None:
    """Check a node's arguments outside ``--ros-args``: ``--help`` prints the help (exit 0).

    A node without options of its own takes nothing else: any other argument is refused.

    :returns: None to go on, else the exit code (0 after ``--help``, 1 for a bad argument).
    """
    plain = strip_ros_args(argv, prog)
    if plain is None:
        return 1
    parser = ArgumentParser(
        prog=prog,
        description=description,
        epilog=parameter_help(tables),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        usage=f"{prog} [--ros-args [--params-file FILE] [-p name:=value] [-r from:=to] ...]",
    )
    try:
        parser.parse_args(plain)
    except SystemExit as exc:
        return int(exc.code or 0)
    return None


def run_table_node(
    node_class: Callable[..., N],
    prog: str,
    description: str,
    tables: Iterable[type],
    args: list[str] | None = None,
    *,
    run: Callable[[N, threading.Event], int] | None = None,
    node_kwargs: dict[str, Any] | None = None,
) -> int:
    """The ``main()`` of a node whose parameters are the tables ``tables`` (plant, controller).

    ``--help`` lists the parameters; any other argument outside ``--ros-args`` is refused; the
    ``-p`` rules are passed as explicit overrides, so that rcl cannot drop one silently next to
    a ``--params-file`` (:func:`slidercrank_interface.ros_params.command_line_overrides`).

    :param run: the node's own loop (see :func:`run_node`).
    :param node_kwargs: further keyword arguments of ``node_class``.
    """
    argv = list(sys.argv if args is None else args)
    code = node_command_line(argv, prog, description, tables)
    if code is not None:
        return code
    rules = command_line_overrides(argv)
    kwargs = dict(node_kwargs or {})
    return run_node(lambda: node_class(parameter_overrides=rules, **kwargs), prog, argv, run=run)


def wait_all_acked(publishers: Iterable[Any], timeout_s: float) -> bool:
    """Wait until every reliable subscriber acknowledged everything ``publishers`` sent.

    One deadline for all of them: a subscriber that never answers (stopped, or gone before its
    lease ran out) costs ``timeout_s`` once, not once per publisher.

    :returns: true when everything was acknowledged in time.
    """
    deadline = time.monotonic() + timeout_s
    ok = True
    for pub in publishers:
        if pub is not None:
            left = max(0.0, deadline - time.monotonic())
            ok = bool(pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))) and ok
    return ok


def strip_ros_args(argv: list[str], prog: str) -> list[str] | None:
    """``argv[1:]`` without the ROS arguments, for a node's own argument parser.

    :returns: None (after printing why) when rcl cannot parse the ROS arguments, e.g. a missing
        or malformed ``--params-file``; the caller exits 1.
    """
    try:
        return remove_ros_args(argv)[1:]
    except _rclpy.RCLError as exc:
        _cannot_start(prog, exc)
        return None


def _cannot_start(prog: str, exc: Exception) -> None:
    print(f"{prog}: cannot start: {exc}", file=sys.stderr, flush=True)
