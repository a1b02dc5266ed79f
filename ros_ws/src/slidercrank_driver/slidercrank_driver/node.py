"""The driver node: a device behind the contract of docs/contract.md (the kit's lifecycle shell).

A lifecycle node with ros2_control hardware semantics: *unconfigured* → configure (the device
opens; states published, commands ignored, 0 N: *inactive*) → activate (the drive is enabled,
commands applied: *active*) → deactivate / cleanup / shutdown. With ``autostart`` it configures
and activates itself, since there is no lifecycle CLI here. The hot path is
:class:`~slidercrank_driver.loop.SampleLoop`'s thread; the executor (main thread) serves only
services, parameters and lifecycle transitions. Both share the device under one lock: the
device never sees two calls at once.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

from lifecycle_msgs.msg import State as LifecycleStateMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.type_support import check_is_valid_msg_type

from slidercrank_driver.command_path import CommandPath
from slidercrank_driver.contract_params import DriverParams, kit_table, reset_refusal
from slidercrank_driver.device import Device
from slidercrank_driver.loop import SampleLoop
from slidercrank_driver.publishers import Publishers
from slidercrank_driver.supervisor import DeviceSupervisor
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.hardware import ActuatorGuard, Fault
from slidercrank_interface.ros_main import wait_all_acked
from slidercrank_interface.ros_params import check_unknown, declare_table, updated_table
from slidercrank_interface.table import ParameterError
from slidercrank_msgs.msg import ActuatorCommand
from slidercrank_msgs.srv import ClearFault, ResetPlant

# At shutdown, wait this long for subscribers to acknowledge the last samples: as long as a
# recorder may be behind (what it has not taken yet dies with this process otherwise).
ACK_TIMEOUT_S = itf.RECORDER_MARGIN_S


class DriverNode(LifecycleNode):
    """A rig's device (or the emulator) as the plant of the graph (see the module docstring).

    :param make_device: builds the device from the validated tables, in the order of
        ``tables`` (no I/O yet: :meth:`Device.open` is called on configure).
    :param tables: the parameter tables: the kit's (:class:`DriverParams` or a subclass) and
        the device's own; all declared as parameters of this node.
    :param own_process: the node is its process's only business (its ``main``): the loop
        thread takes ``thread_priority``, ``cpu_affinity`` and ``lock_memory``.
    :param kwargs: passed on to the node (``context``, ``parameter_overrides``, ``namespace``).
    :raises ParameterError: an invalid or unknown parameter, lockstep on a device that cannot
        be paced.
    """

    def __init__(
        self,
        make_device: Callable[..., Device],
        tables: Sequence[type],
        *,
        own_process: bool = False,
        **kwargs: object,
    ) -> None:
        kwargs.setdefault("namespace", itf.DEFAULT_NAMESPACE)
        super().__init__(itf.PLANT_NODE_NAME, **kwargs)
        kit = kit_table(tables)
        check_unknown(self, tables)
        values: list[object] = [declare_table(self, cls) for cls in tables]
        cfg = next(v for v in values if isinstance(v, kit))
        self.cfg: DriverParams = cfg
        self.device = make_device(*values)
        if cfg.lockstep and not self.device.supports_lockstep:
            raise ParameterError(
                f"clock_mode 'lockstep': the device {type(self.device).__name__} cannot be "
                "paced (supports_lockstep is false); use clock_mode 'realtime'"
            )
        self.lock = threading.Lock()
        self.guard = ActuatorGuard(cfg.limits)
        self.path = CommandPath(self.guard, cfg.period_ns, cfg.lockstep)
        self.supervisor = DeviceSupervisor(self.device, self.guard, cfg.period_ns, cfg.max_speed)
        self.loop = SampleLoop(self, own_process)
        self.pubs: Publishers | None = None
        self.command_sub: _rclpy.Subscription | None = None
        self.command_topic = self.resolve_topic_name(itf.TOPIC_ACTUATOR_COMMAND)
        self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_UNCONFIGURED
        self._opened = False
        self._failed = False
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # With autostart, sample 0 waits until both transitions are done, so a lockstep run
        # starts active whatever the thread timing (the first answer is never ignored).
        self.autostart_pending = threading.Event()
        if cfg.autostart:
            self.autostart_pending.set()
            self._autostart_timer = self.create_timer(0.0, self._autostart)

    @property
    def crashed(self) -> bool:
        """The loop died, or autostart could not configure or activate the device (exit 1)."""
        return self.loop.crashed or self._failed

    def commanders(self) -> int:
        """Publishers matched to the raw command subscription (0 before it exists)."""
        sub = self.command_sub
        return 0 if sub is None else int(sub.get_publisher_count())

    # --- lifecycle -------------------------------------------------------------------------------
    def _autostart(self) -> None:
        self.destroy_timer(self._autostart_timer)
        ok = self.trigger_configure() == TransitionCallbackReturn.SUCCESS
        if ok:
            ok = self.trigger_activate() == TransitionCallbackReturn.SUCCESS
        if not ok:  # the reason is in the log; a process that cannot drive its device ends
            self._failed = True
        self.autostart_pending.clear()

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Open the device, create the interfaces, start the loop (inactive: 0 N)."""
        if not self._opened:
            failure = self.supervisor.call("open()", self.device.open)
            if failure is not None:
                self.get_logger().error(f"configure failed: {failure}")
                return TransitionCallbackReturn.FAILURE
            self._opened = True
        self.pubs = Publishers(self, self.cfg.lockstep)
        # Taken by the loop thread only (raw, from its own wait set): not on the node, so no
        # executor sees it.
        check_is_valid_msg_type(ActuatorCommand)  # loads its type support
        with self.handle:
            self.command_sub = _rclpy.Subscription(
                self.handle,
                ActuatorCommand,
                self.command_topic,
                itf.CONTROL_READER_QOS.get_c_qos_profile(),
            )
        self._srv_reset = self.create_service(ResetPlant, itf.SERVICE_RESET, self._on_reset)
        self._srv_clear = self.create_service(
            ClearFault, itf.SERVICE_CLEAR_FAULT, self._on_clear_fault
        )
        self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_INACTIVE
        self.loop.start()
        self.get_logger().info(
            f"configured: {self.cfg.clock_mode} at {self.cfg.rate_hz:g} Hz, device "
            f"{type(self.device).__name__} ({self.device.hardware_id})"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Enable the drive; commands are applied from now on; the watchdog starts."""
        with self.lock:
            failure = self.supervisor.call("enable()", self.device.enable)
            if failure is None:
                self.guard.set_active(True, self.path.plant_now())
                self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_ACTIVE
        if failure is not None:
            self.get_logger().error(f"activate failed: {failure}")
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info("active: commands are applied")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Commands are ignored, 0 N, the drive disabled; states are still published."""
        with self.lock:
            self.guard.set_active(False, self.path.plant_now())
            self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_INACTIVE
            failure = self.supervisor.call("disable()", self.device.disable)
        if failure is not None:
            self.get_logger().error(f"deactivate: {failure}")
        self.loop.wake()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop, remove the interfaces, close the device."""
        self.loop.stop()
        if self.pubs is not None:
            self.pubs.destroy(self)
            self.pubs = None
        if self.command_sub is not None:
            self.command_sub.destroy_when_not_in_use()
            self.command_sub = None
        self.destroy_service(self._srv_reset)
        self.destroy_service(self._srv_clear)
        self._close()
        self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_UNCONFIGURED
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop (the force is 0 N from here on) and close the device."""
        self.loop.stop()
        self._close()
        self.lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_FINALIZED
        return TransitionCallbackReturn.SUCCESS

    def destroy_node(self) -> None:
        """Stop the loop, let subscribers acknowledge what was sent, close the device, go."""
        self.loop.stop()
        # Without this the last sample of one topic can die with the participant while the
        # other topic's arrived: a recorder would see one more rod load than joint states.
        if self.context.ok() and self.pubs is not None:
            wait_all_acked(self.pubs.samples(), ACK_TIMEOUT_S)
        self._close()
        super().destroy_node()

    def _close(self) -> None:
        if not self._opened:
            return
        with self.lock:
            for what, method in (
                ("disable()", self.device.disable),
                ("close()", self.device.close),
            ):
                failure = self.supervisor.call(what, method)
                if failure is not None:
                    self.get_logger().error(failure)
        self._opened = False

    # --- parameters and services -----------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            cfg = updated_table(self.cfg, changes)
            limits = cfg.limits
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self.lock:
            self.cfg = cfg
            self.guard.limits = limits
        return SetParametersResult(successful=True)

    def _on_reset(self, req: ResetPlant.Request, res: ResetPlant.Response) -> ResetPlant.Response:
        refusal = reset_refusal(req.theta0, req.theta_dot0, self.cfg.max_speed)
        if refusal is None and not self._opened:
            refusal = "the plant is not configured"
        if refusal is None:
            with self.lock:
                try:
                    done = self.device.reset(req.theta0, req.theta_dot0)
                except Exception as exc:  # a device's bug refuses the reset, with its cause
                    done, refusal = False, f"device reset() raised {type(exc).__name__}: {exc}"
                if done is True:
                    self.guard.set_active(self.guard.active, self.path.plant_now())
                elif refusal is None:
                    refusal = f"the device {type(self.device).__name__} does not reset"
        if refusal is not None:
            res.success, res.message = False, refusal
        else:
            res.success = True
            res.message = f"reset to theta0 = {req.theta0} rad, theta_dot0 = {req.theta_dot0} rad/s"
        return res

    def _on_clear_fault(
        self, req: ClearFault.Request, res: ClearFault.Response
    ) -> ClearFault.Response:
        with self.lock:
            message = self.guard.fault_message
            refusal = None
            if self.guard.fault is not Fault.NONE:
                # The device's own fault first (a drive in FAULT would be latched again at once).
                try:
                    refusal = self.device.clear_fault()
                except Exception as exc:  # a device's bug keeps the fault, with its cause
                    refusal = f"device clear_fault() raised {type(exc).__name__}: {exc}"
            if refusal is not None:
                res.success = False
                res.cleared_fault = int(Fault.NONE)
                res.message = f"not cleared ({message}): the device says {refusal}"
                return res
            cleared = self.guard.clear_fault(self.path.plant_now())
        self.loop.wake()
        res.success = True
        res.cleared_fault = int(cleared)
        res.message = f"cleared: {message}" if cleared is not Fault.NONE else "no fault was latched"
        return res
