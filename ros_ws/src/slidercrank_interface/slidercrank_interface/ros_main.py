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

import signal
import sys
import threading
from collections.abc import Callable
from typing import TypeVar

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args

from slidercrank_interface.raw_spin import spin_draining
from slidercrank_interface.ros_env import apply_isolation_defaults
from slidercrank_interface.table import ParameterError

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
    apply_isolation_defaults()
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
        executor = SingleThreadedExecutor()
        executor.add_node(node)

        def serve_the_rest() -> None:
            # Services, timers, lifecycle and parameter requests: a little of the executor's
            # work per tick (it may take a subscription message too, on this same thread).
            for _ in range(EXECUTOR_CALLS_PER_TICK):
                executor.spin_once(timeout_sec=0.0)

        spin_draining(node, stop.is_set, on_tick=serve_the_rest, tick_s=TICK_S)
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
