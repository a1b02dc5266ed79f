"""The ``main()`` of every node of the project: initialise, spin, shut down (try/finally).

The ros2/demos Jazzy pattern, with one change: rclpy's own SIGINT/SIGTERM handler shuts the
context down *before* the ``finally`` runs, so a node could no longer wait for its subscribers to
acknowledge the last samples (a recorder would miss them). Here the signals only set a flag; the
spin loop ends, the node is destroyed while the context is still valid, then rclpy shuts down.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from slidercrank_plant.params import ParameterError
from slidercrank_plant.ros_env import apply_isolation_defaults

SPIN_TIMEOUT_S = 0.05  # how soon a signal is noticed when nothing else wakes the executor


def run_node(make_node: Callable[[], Node], prog: str, args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT/SIGTERM or a shutdown, destroy it; exit code.

    :param make_node: builds the node (after ``rclpy.init``).
    :param prog: the executable's name for error messages.
    :param args: command-line arguments (``sys.argv`` when ``None``).
    :returns: 0 on a clean stop, 1 on invalid parameters or when the node reports ``crashed``.
    """
    apply_isolation_defaults()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    node: Node | None = None
    try:
        node = make_node()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
    except ParameterError as exc:
        print(f"{prog}: invalid parameters: {exc}", file=sys.stderr)
        return 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 1 if getattr(node, "crashed", False) else 0
