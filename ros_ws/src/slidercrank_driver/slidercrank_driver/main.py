"""A driver executable's ``main()``: parameters, middleware profile, init, serve, shut down.

A rig driver's whole entry point (declared as a ``console_scripts`` entry point of its
package, docs/rig-driver.md)::

    def main(args: list[str] | None = None) -> int:
        return run_driver(MyDevice, (DriverParams, MyParams), "my-rig-driver", "My rig.", args)
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Callable, Sequence

from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from slidercrank_driver.contract_params import kit_table
from slidercrank_driver.device import Device
from slidercrank_driver.node import DriverNode
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.realtime import set_thread_priority
from slidercrank_interface.ros_env import plant_profiles_mismatch, use_plant_profiles
from slidercrank_interface.ros_main import run_table_node
from slidercrank_interface.ros_params import value_from_arguments

SERVE_WAIT_S = 0.1  # the main thread's executor wait (services, parameters, lifecycle) [s]


def serve(node: DriverNode, stop: threading.Event) -> int:
    """The main thread: services, parameters and lifecycle, until ``stop`` or a shutdown.

    Nothing on it runs at the sample rate (the loop thread takes the commands), so it waits in
    the executor's wait set, without the GIL, and wakes only for a request.

    :returns: 1 when the loop died or autostart failed, else 0.
    """
    mismatch = plant_profiles_mismatch(node.cfg.clock_mode)
    if mismatch is not None:
        node.get_logger().warning(mismatch)
    # The executor's thread shares the GIL with the SCHED_FIFO loop: at normal priority, preempted
    # while it held the interpreter (each turn ~0.25 ms, every SERVE_WAIT_S), it held the loop
    # with it (gaps of 2-7 ms every ~0.1 s on a busy machine, docs/realtime.md). One below the
    # loop; in realtime, as its own process, as the loop takes its priority.
    if node.loop.own_process and not node.cfg.lockstep and node.cfg.thread_priority > 1:
        set_thread_priority(node.cfg.thread_priority - 1)  # (refused: the loop's warning says so)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        while not stop.is_set() and node.context.ok() and not node.crashed:
            executor.spin_once(timeout_sec=SERVE_WAIT_S)
    except ExternalShutdownException:
        pass
    finally:
        executor.remove_node(node)
    return 1 if node.crashed else 0


def clock_mode_of(argv: list[str], tables: Sequence[type]) -> str:
    """The ``clock_mode`` a driver started with ``argv`` will take, read before ``rclpy.init``
    (:func:`slidercrank_interface.ros_params.value_from_arguments`; else the table's default).

    Only the middleware profile depends on it
    (:func:`slidercrank_interface.ros_env.use_plant_profiles`); the node reads the parameter
    itself and warns if the two differ.
    """
    default = kit_table(tables)().clock_mode
    return str(value_from_arguments(argv, "clock_mode", default, itf.PLANT_NODE_NAME))


def run_driver(
    make_device: Callable[..., Device],
    tables: Sequence[type],
    prog: str,
    description: str,
    args: list[str] | None = None,
) -> int:
    """Run a driver node until Ctrl-C / SIGTERM; exit 1 on invalid parameters or when the
    device cannot be configured and activated (the reason is logged).

    ``--help`` lists every parameter of ``tables``. A realtime driver's process gets the
    plant's Fast DDS profile (asynchronous writers), chosen here before ``rclpy.init``.

    :param make_device: builds the device: ``make_device(*tables' values)`` (a class will do).
    :param tables: the kit's table (:class:`~slidercrank_driver.contract_params.DriverParams` or a
        subclass) and the device's own tables, in the order ``make_device`` takes them.
    :param prog: the executable's name (messages, ``--help``).
    :param description: one line for ``--help``.
    :param args: the command line (``sys.argv`` when None).
    """
    argv = list(sys.argv if args is None else args)
    tables = tuple(tables)
    use_plant_profiles(clock_mode_of(argv, tables))

    def make(**kwargs: object) -> DriverNode:
        return DriverNode(make_device, tables, **kwargs)

    return run_table_node(
        make, prog, description, tables, argv, run=serve, node_kwargs={"own_process": True}
    )
