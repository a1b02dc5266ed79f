"""The plant node: the slider-crank emulator behind the contract of docs/contract.md.

A lifecycle node (ros2_control hardware semantics): *unconfigured* → *inactive* (states
published, commands ignored, force 0 N) → *active* (commands applied). With ``autostart`` it
configures and activates itself, since there is no lifecycle CLI here.

Samples come from a dedicated loop thread, not an rclpy timer (a wall timer reached only ~965 Hz
here because rcl drops missed periods). The thread is the whole hot path: it waits on a wait set
of its own holding the command subscription (a raw one, unknown to any executor), takes every
command as CDR bytes while it waits for its next deadline, and publishes pre-serialized CDR
(:mod:`slidercrank_interface.cdr`); no message object is built per sample. It runs under
``SCHED_FIFO`` at ``thread_priority`` where the system allows it
(:mod:`slidercrank_interface.realtime`).

* ``realtime``: the thread waits to absolute 1 ms deadlines; a sample more than one period late
  counts as a deadline miss; stamps are the sample instants on the wall clock, exactly 1 ms apart.
  Every command taken goes through the guard, so the step applies the latest one.
* ``lockstep``: simulated time, published on ``/clock``; the thread publishes sample k, waits for
  the command answering k, applies it over the next step. Nothing else paces it, so a run is as
  fast as the round trip and bit-for-bit repeatable.

The executor (main thread) serves only services, parameters and lifecycle transitions, blocked
in its wait set otherwise, so it does not compete with the loop for the GIL; both threads share
the core under one lock. All physics and hardware behaviour is in the functional core
(:mod:`slidercrank_model.plant`, :mod:`slidercrank_interface.hardware`).
"""

from __future__ import annotations

import sys
import threading
import time
import traceback

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import WrenchStamped
from lifecycle_msgs.msg import State as LifecycleStateMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from rclpy.type_support import check_is_valid_msg_type
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_interface import interface as itf
from slidercrank_interface.cdr import (
    decode_command,
    encode_clock,
    encode_joint_state,
    encode_wrench,
)
from slidercrank_interface.convert import ns_from_time, time_from_ns
from slidercrank_interface.hardware import ActuatorGuard, ActuatorLimits, Fault
from slidercrank_interface.realtime import raise_dds_threads, refusal_warning, set_thread_priority
from slidercrank_interface.ros_env import plant_profiles_mismatch, use_plant_profiles
from slidercrank_interface.ros_main import run_table_node, wait_all_acked
from slidercrank_interface.ros_params import (
    check_unknown,
    declare_table,
    updated_table,
    value_from_arguments,
)
from slidercrank_interface.sample import Sample
from slidercrank_interface.stats import percentiles
from slidercrank_interface.table import ParameterError
from slidercrank_model.imperfection import ImperfectionParams
from slidercrank_model.integrator import NonFiniteStateError
from slidercrank_model.params import PlantParams
from slidercrank_model.plant import PlantCore
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus
from slidercrank_msgs.srv import ClearFault, ResetPlant
from slidercrank_plant.plant_config import PlantNodeParams, reset_refusal

_TABLES = (PlantParams, ImperfectionParams, PlantNodeParams)
GIL_SWITCH_S = 0.0002  # interpreter switch interval while the sample loop runs [s]
STALL_S = 0.005  # realtime: a loop pass this much later than the previous one is a stall
_PUBLISH_RING = 4096  # recent samples whose publish time is kept (answers to older ones: stale)
# At shutdown, wait this long for subscribers to acknowledge the last samples: as long as a
# recorder may be behind (what it has not taken yet dies with this process otherwise).
ACK_TIMEOUT_S = itf.RECORDER_MARGIN_S
SERVE_WAIT_S = 0.1  # the main thread's executor wait (services, parameters, lifecycle)


class _TimingWindow:
    """Publish-time statistics of the current status window (wall clock)."""

    __slots__ = ("intervals", "last_publish", "latencies", "samples", "window_start")

    def __init__(self) -> None:
        self.intervals: list[float] = []
        self.latencies: list[float] = []
        self.last_publish: float | None = None
        self.window_start = time.monotonic()
        self.samples = 0

    def published(self, now: float) -> None:
        if self.last_publish is not None:
            self.intervals.append(now - self.last_publish)
        self.last_publish = now
        self.samples += 1

    def close(self, now: float, period: float) -> dict[str, float]:
        span = now - self.window_start
        jitter = sorted([abs(x - period) for x in self.intervals]) or [0.0]
        lat = sorted(self.latencies) or [0.0]
        j50, j99 = percentiles(jitter, (50, 99))
        l50, l99 = percentiles(lat, (50, 99))
        stats = {
            "achieved_rate": self.samples / span if span > 0 else 0.0,
            "period_jitter_p50": j50,
            "period_jitter_p99": j99,
            "period_jitter_max": jitter[-1],
            "command_latency_p50": l50,
            "command_latency_p99": l99,
            "command_latency_max": lat[-1],
        }
        self.intervals.clear()
        self.latencies.clear()
        self.window_start = now
        self.samples = 0
        return stats


class PlantNode(LifecycleNode):
    """Emulated slider-crank actuator hardware (see the module docstring)."""

    def __init__(self, *, own_process: bool = False, **kwargs: object) -> None:
        """:param own_process: the node is its process's only business (``slidercrank-plant``):
            the sample thread takes ``thread_priority``. Embedded in another process (tests, a
            composition) it leaves scheduling to its host, since a SCHED_FIFO thread that
            shares the host's GIL would take the interpreter from the host's own threads.
        :param kwargs: passed on to the node (``context``, ``parameter_overrides`` ...)."""
        kwargs.setdefault("namespace", itf.DEFAULT_NAMESPACE)
        super().__init__(itf.PLANT_NODE_NAME, **kwargs)
        self._own_process = own_process
        self._priority = 0  # SCHED_FIFO priority the loop thread got (0: normal scheduling)
        check_unknown(self, _TABLES)
        self.physics = declare_table(self, PlantParams)
        self.imperfection = declare_table(self, ImperfectionParams)
        self.cfg = declare_table(self, PlantNodeParams)
        self._every_for: PlantNodeParams | None = None  # the table _every was counted for
        self._every = 1
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._dt_ns = round(1e9 / self.cfg.rate_hz)
        self._lock = threading.Lock()
        self._cmd_sub: _rclpy.Subscription | None = None
        self._wake = _rclpy.GuardCondition(self.context.handle)  # wakes the loop's wait
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._core: PlantCore | None = None
        self.guard = ActuatorGuard(ActuatorLimits(self.cfg.force_limit, self.cfg.command_timeout))
        self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_UNCONFIGURED
        self._k = 0  # index of the last published sample
        self._stamp_base_ns = 0
        self._t0_wall = 0.0
        self._answer_k = -1  # index of the newest sample answered by a command (lockstep)
        self._pub_k = [-1] * _PUBLISH_RING  # sample index and publish wall time, by k % ring
        self._pub_wall = [0.0] * _PUBLISH_RING
        self._timing = _TimingWindow()
        self._samples_published = 0
        self._deadline_misses = 0
        self.crashed = False
        self._logged_fault = Fault.NONE
        # With autostart, sample 0 waits until both transitions are done, so a lockstep run
        # starts active whatever the thread timing (the first answer is never ignored).
        self._autostart_pending = threading.Event()
        if self.cfg.autostart:
            self._autostart_pending.set()
            self._autostart_timer = self.create_timer(0.0, self._autostart)

    # --- lifecycle -----------------------------------------------------------------------------
    def _autostart(self) -> None:
        self.destroy_timer(self._autostart_timer)
        self.trigger_configure()
        self.trigger_activate()
        self._autostart_pending.clear()

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the core, create the interfaces and start publishing states (inactive)."""
        theta0 = self.cfg.start_angle(self.physics)
        self._core = PlantCore(
            self.physics,
            theta0,
            self.cfg.theta_dot0,
            dt=self.cfg.dt,
            imperfection=self.imperfection,
        )
        self._pub_js = self.create_publisher(JointState, itf.TOPIC_JOINT_STATES, itf.SENSOR_QOS)
        self._pub_rod = self.create_publisher(WrenchStamped, itf.TOPIC_ROD_LOAD, itf.SENSOR_QOS)
        self._pub_status = self.create_publisher(
            PlantStatus, itf.TOPIC_PLANT_STATUS, itf.STATUS_QOS
        )
        self._pub_diag = self.create_publisher(
            DiagnosticArray, itf.TOPIC_DIAGNOSTICS, itf.DIAGNOSTICS_QOS
        )
        self._pub_clock = (
            self.create_publisher(Clock, itf.TOPIC_CLOCK, itf.CLOCK_QOS) if self._lockstep else None
        )
        # Taken by the loop thread only (raw, from its own wait set): not on the node, so no
        # executor sees it.
        check_is_valid_msg_type(ActuatorCommand)  # loads its type support
        with self.handle:
            self._cmd_sub = _rclpy.Subscription(
                self.handle,
                ActuatorCommand,
                self.resolve_topic_name(itf.TOPIC_ACTUATOR_COMMAND),
                itf.CONTROL_READER_QOS.get_c_qos_profile(),
            )
        self._srv_reset = self.create_service(ResetPlant, itf.SERVICE_RESET, self._on_reset)
        self._srv_clear = self.create_service(
            ClearFault, itf.SERVICE_CLEAR_FAULT, self._on_clear_fault
        )
        self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_INACTIVE
        # Two threads share the GIL: with the default 5 ms switch interval the loop thread,
        # woken at its deadline, could wait up to 5 ms for the executor thread to let go.
        sys.setswitchinterval(GIL_SWITCH_S)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="plant-loop", daemon=True)
        self._thread.start()
        self.get_logger().info(
            f"configured: {self.cfg.clock_mode} at {self.cfg.rate_hz:g} Hz, theta0 = "
            f"{theta0:.4f} rad, inertia convention {self.physics.inertia_convention!r}"
        )
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Commands are applied from now on; the watchdog starts."""
        with self._lock:
            self.guard.set_active(True, self._plant_now())
            self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_ACTIVE
        self.get_logger().info("active: commands are applied")
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Commands are ignored and the force is 0 N; states are still published."""
        with self._lock:
            self.guard.set_active(False, self._plant_now())
            self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_INACTIVE
        self._wake.trigger_guard_condition()
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop and remove the interfaces."""
        self._stop_loop()
        for pub in (self._pub_js, self._pub_rod, self._pub_status, self._pub_diag):
            self.destroy_publisher(pub)
        if self._pub_clock is not None:
            self.destroy_publisher(self._pub_clock)
        if self._cmd_sub is not None:
            self._cmd_sub.destroy_when_not_in_use()
            self._cmd_sub = None
        self.destroy_service(self._srv_reset)
        self.destroy_service(self._srv_clear)
        self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_UNCONFIGURED
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop the loop (the force is 0 N from here on)."""
        self._stop_loop()
        self._lifecycle_id = LifecycleStateMsg.PRIMARY_STATE_FINALIZED
        return TransitionCallbackReturn.SUCCESS

    def _commanders(self) -> int:
        """Publishers matched to the raw command subscription (0 before it exists)."""
        return 0 if self._cmd_sub is None else int(self._cmd_sub.get_publisher_count())

    def destroy_node(self) -> None:
        """Stop the loop thread, let subscribers acknowledge what was sent, then go."""
        self._stop_loop()
        # Without this the last sample of one topic can die with the participant while the
        # other topic's arrived: a recorder would see one more rod load than joint states.
        if self.context.ok():
            pubs = (getattr(self, n, None) for n in ("_pub_js", "_pub_rod", "_pub_clock"))
            wait_all_acked(pubs, ACK_TIMEOUT_S)
        super().destroy_node()

    def _stop_loop(self) -> None:
        self._stop.set()
        with self._lock:
            self.guard.set_active(False, self._plant_now())
        self._wake.trigger_guard_condition()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    # --- parameters ----------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: p.value for p in params}
        try:
            cfg = updated_table(self.cfg, changes)
            limits = ActuatorLimits(cfg.force_limit, cfg.command_timeout)
        except (ParameterError, ValueError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        with self._lock:
            self.cfg = cfg
            self.guard.limits = limits
        return SetParametersResult(successful=True)

    # --- clocks --------------------------------------------------------------------------------
    @property
    def _status_every(self) -> int:
        """Samples per status (plant_status, /diagnostics)."""
        cfg = self.cfg
        if cfg is not self._every_for:  # (the table changed: count again, not per sample)
            self._every_for, self._every = cfg, max(1, round(cfg.rate_hz / cfg.status_rate_hz))
        return self._every

    @property
    def _lockstep(self) -> bool:
        return self.cfg.clock_mode == "lockstep"

    def _plant_now(self) -> float:
        """Plant time [s]: simulated time of the last sample (lockstep) or wall time since start."""
        if self._lockstep:
            return self._k * self._dt_ns / 1e9
        return time.monotonic() - self._t0_wall

    # --- commands (loop thread) ----------------------------------------------------------------
    def _take_commands(self, wait_set: _rclpy.WaitSet, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for commands (or a wake-up) and handle all that are queued."""
        assert self._cmd_sub is not None
        wait_set.clear_entities()
        wait_set.add_subscription(self._cmd_sub)
        wait_set.add_guard_condition(self._wake)
        wait_set.wait(max(0, int(timeout_s * 1e9)))
        taken = []
        with self._cmd_sub:
            while (t := self._cmd_sub.take_message(ActuatorCommand, True)) is not None:
                taken.append(t[0])
        if not taken:
            return
        now_wall = time.monotonic()
        with self._lock:
            for data in taken:
                decoded = decode_command(data)
                if decoded is None:  # not this project's layout: the full decode
                    msg = deserialize_message(data, ActuatorCommand)
                    self._on_command(msg.force, ns_from_time(msg.sample_stamp), now_wall)
                else:
                    self._on_command(decoded[3], decoded[1], now_wall)

    def _on_command(self, force: float, answered_ns: int, now_wall: float) -> None:
        """One command (lock held). Commands are handled in arrival order: the latest wins."""
        k_answered, rest = divmod(answered_ns - self._stamp_base_ns, self._dt_ns)
        published = self._published_at(k_answered) if rest == 0 else None
        # An answer is stale only if its sample went out longer ago than the timeout both
        # in wall time and in samples since: a stall of this process (wall time passes, no
        # samples) or its catch-up afterwards (samples pass quickly) does not make a prompt
        # answer stale. A sample not (or no longer) known — not published yet, off the
        # 1 ms grid, far in the past — is rejected.
        age = (
            float("nan")
            if published is None
            else max(0.0, min(now_wall - published, (self._k - k_answered) * self._dt_ns / 1e9))
        )
        if self._lockstep and k_answered != self._k:
            age = float("nan")  # lockstep: only the answer to the current sample counts
        self.guard.command(force, self._plant_now(), age)
        if published is not None:
            self._timing.latencies.append(now_wall - published)
        if self._lockstep and k_answered == self._k:
            self._answer_k = self._k

    def _published_at(self, k: int) -> float | None:
        """Wall time sample ``k`` was published, if it is among the recent ones."""
        slot = k % _PUBLISH_RING
        return self._pub_wall[slot] if 0 <= k <= self._k and self._pub_k[slot] == k else None

    def _on_reset(self, req: ResetPlant.Request, res: ResetPlant.Response) -> ResetPlant.Response:
        refusal = reset_refusal(req.theta0, req.theta_dot0, self.cfg.max_speed)
        if refusal is not None:
            res.success, res.message = False, refusal
        elif self._core is None:
            res.success, res.message = False, "the plant is not configured"
        else:
            with self._lock:
                self._core.reset(req.theta0, req.theta_dot0)
                self.guard.set_active(self.guard.active, self._plant_now())
            res.success = True
            res.message = f"reset to theta0 = {req.theta0} rad, theta_dot0 = {req.theta_dot0} rad/s"
        return res

    def _on_clear_fault(
        self, req: ClearFault.Request, res: ClearFault.Response
    ) -> ClearFault.Response:
        with self._lock:
            message = self.guard.fault_message
            cleared = self.guard.clear_fault(self._plant_now())
        self._wake.trigger_guard_condition()
        res.success = True
        res.cleared_fault = int(cleared)
        res.message = f"cleared: {message}" if cleared is not Fault.NONE else "no fault was latched"
        return res

    # --- the sample loop (its own thread) --------------------------------------------------------
    def _graph_ready(self) -> bool:
        """Whether the required subscribers (and, in lockstep, a commander and the /clock
        subscribers) are matched and the node is active."""
        need = self.cfg.wait_for_subscribers
        clock = self._pub_clock
        return (
            not self._autostart_pending.is_set()
            and self._pub_js.get_subscription_count() >= need
            and self._pub_rod.get_subscription_count() >= need
            and (not self._lockstep or self._commanders() >= 1)
            and (
                clock is None
                or clock.get_subscription_count() >= self.cfg.wait_for_clock_subscribers
            )
        )

    def _wait_for_graph(self) -> bool:
        """Wait until :meth:`_graph_ready` (false: stopped first)."""
        while not self._stop.is_set():
            if self._graph_ready():
                return True
            self._stop.wait(0.01)
        return False

    def _publish(self, sample: Sample) -> None:
        stamp_ns = self._stamp_base_ns + self._k * self._dt_ns
        if self._pub_clock is not None:
            self._pub_clock.publish(encode_clock(stamp_ns))
        # The layout of slidercrank_interface.convert.sample_to_msgs, serialized directly.
        js = encode_joint_state(
            stamp_ns,
            (sample.theta, sample.x_p),
            (sample.theta_dot, sample.v_p),
            (0.0, sample.force),
        )
        wrench = encode_wrench(stamp_ns, (sample.rod_load_x, sample.rod_load_y, 0.0))
        # Taken before sending: an answer may be received (clock read) before publish() returns.
        now = time.monotonic()
        self._pub_js.publish(js)
        self._pub_rod.publish(wrench)
        slot = self._k % _PUBLISH_RING
        self._pub_k[slot], self._pub_wall[slot] = self._k, now
        self._timing.published(now)
        self._samples_published += 1
        if self._k % self._status_every == 0:
            self._publish_status(stamp_ns, sample, now)

    def _run(self) -> None:
        # Lockstep has no deadline and runs flat out: at SCHED_FIFO it outran a recorder at
        # normal priority on a loaded machine (messages lost), so it keeps normal scheduling.
        realtime = self._own_process and not self._lockstep
        self._priority = self.cfg.thread_priority if realtime else 0
        refused = set_thread_priority(self._priority)
        if refused is not None:
            self.get_logger().warn(refusal_warning(self.cfg.thread_priority, refused))
            self._priority = 0
        raise_dds_threads(self._priority)
        try:
            self._loop()
        except Exception:  # a dead loop must take the process down, not leave a silent node
            self.get_logger().fatal(f"plant loop failed:\n{traceback.format_exc()}")
            self.crashed = True
            self.context.try_shutdown()

    def _loop(self) -> None:
        assert self._core is not None
        dt = self._dt_ns / 1e9
        if not self._wait_for_graph():
            return
        raise_dds_threads(self._priority)  # (threads Fast DDS added while matching)
        self._stamp_base_ns = 0 if self._lockstep else time.time_ns()
        self._t0_wall = time.monotonic()
        self._last_pass = self._t0_wall  # realtime: when the loop last ran
        with self._lock:
            self._k = 0
            self.guard.set_active(self.guard.active, self._plant_now())
            sample = self._core.sample()
            self._publish(sample)
        wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, self.context.handle)
        while not self._stop.is_set():
            if self._lockstep:
                self._await_answer(wait_set, dt)
                if self._stop.is_set():
                    break
            else:
                deadline = self._t0_wall + (self._k + 1) * dt
                while (delay := deadline - time.monotonic()) > 0 and not self._stop.is_set():
                    self._take_commands(wait_set, delay)
                if -delay > dt:
                    self._deadline_misses += 1
                # A gap between two passes of this loop well beyond one period means this process
                # was not run: no controller could have answered meanwhile, so that time does
                # not count against it. (Catching up afterwards runs passes back to back.)
                now = time.monotonic()
                gap = now - self._last_pass
                self._last_pass = now
                if gap > STALL_S:
                    with self._lock:
                        self.guard.excuse(gap - dt)
            with self._lock:
                self._step_once()

    def _waiting_on_nobody(self) -> bool:
        return self._stop.is_set() or not self.guard.active or self.guard.fault is not Fault.NONE

    def _await_answer(self, wait_set: _rclpy.WaitSet, dt: float) -> None:
        """Lockstep: take commands until sample ``_k`` is answered (or nobody is waited on)."""
        # Always the full wait while active without a fault: right after clear_fault or
        # activate (coming from the nominal-rate run below), a wait of one dt latched a new
        # timeout before the first answer could arrive.
        end = time.monotonic() + self.cfg.lockstep_wait_timeout
        timed_out = False
        while not (self._answer_k >= self._k or self._waiting_on_nobody()):
            remaining = end - time.monotonic()
            if remaining <= 0:
                timed_out = True
                break
            self._take_commands(wait_set, remaining)
        with self._lock:
            if self._stop.is_set():
                return
            answered = self._answer_k >= self._k
            # Only a wait that ran out is a timeout: one that ended because nobody was waited on
            # (faulted, inactive) stays none when clear_fault or activate lands before this lock.
            if timed_out and not answered and self.guard.active and self.guard.fault is Fault.NONE:
                self.guard.latch(
                    Fault.COMMAND_TIMEOUT,
                    f"lockstep: no command answered sample {self._k} within "
                    f"{self.cfg.lockstep_wait_timeout:g} s; force set to 0 N",
                )
                self.guard.counters.timeouts += 1
            idle = not answered
        if idle:  # not waiting on anyone: run on at the nominal rate (or the answers' pace)
            end = time.monotonic() + dt
            while (remaining := end - time.monotonic()) > 0 and not (
                self._stop.is_set() or self._answer_k >= self._k
            ):
                self._take_commands(wait_set, remaining)

    def _step_once(self) -> None:
        """Advance one step with the guarded force and publish the new sample (lock held)."""
        assert self._core is not None
        force = self.guard.force_at(self._plant_now())
        try:
            sample = self._core.step(force)
        except NonFiniteStateError as exc:
            # The core refused the step (state unchanged): stop actuation and hold still.
            self.guard.latch(
                Fault.NON_FINITE_STATE,
                f"non-finite state at step {self._k + 1} ({exc}); held at theta = "
                f"{self._core.theta:.6f} rad with zero speed and actuation stopped",
            )
            self._core.reset(self._core.theta, 0.0)
            sample = self._core.sample()
        self._k += 1
        if abs(sample.theta_dot) > self.cfg.max_speed:
            self.guard.latch(
                Fault.STATE_OUT_OF_RANGE,
                f"crank speed {sample.theta_dot:.1f} rad/s beyond max_speed "
                f"{self.cfg.max_speed:g} rad/s; actuation stopped",
            )
        if self.guard.fault is not self._logged_fault:  # a fault goes to the log once
            self._logged_fault = self.guard.fault
            if self.guard.fault is not Fault.NONE:
                self.get_logger().error(f"fault latched: {self.guard.fault_message}")
        self._publish(sample)

    # --- status ----------------------------------------------------------------------------------
    def _publish_status(self, stamp_ns: int, sample: Sample, now: float) -> None:
        stats = self._timing.close(now, self._dt_ns / 1e9)
        c = self.guard.counters
        st = PlantStatus()
        st.header.stamp = time_from_ns(stamp_ns)
        st.lifecycle_state = self._lifecycle_id
        st.clock_mode = self.cfg.clock_mode
        st.fault = int(self.guard.fault)
        st.fault_message = self.guard.fault_message
        st.applied_force = sample.force
        st.commanded_force = self.guard.commanded_force
        st.force_limit = self.guard.limits.force_limit
        st.nominal_rate = self.cfg.rate_hz
        for key, value in stats.items():
            setattr(st, key, value)
        st.samples_published = self._samples_published
        st.deadline_misses = self._deadline_misses
        st.commands_received = c.received
        st.commands_rejected = c.rejected
        st.commands_clamped = c.clamped
        st.command_timeouts = c.timeouts
        self._pub_status.publish(st)

        diag = DiagnosticStatus()
        diag.name = f"{self.get_fully_qualified_name()}: slider-crank actuator"
        diag.hardware_id = "slidercrank-emulator"
        if self.guard.fault is not Fault.NONE:
            diag.level, diag.message = DiagnosticStatus.ERROR, self.guard.fault_message
        elif self._lifecycle_id != LifecycleStateMsg.PRIMARY_STATE_ACTIVE:
            diag.level, diag.message = DiagnosticStatus.WARN, "inactive: commands ignored"
        else:
            diag.level, diag.message = DiagnosticStatus.OK, "active"
        values = {
            "fault": self.guard.fault.name,
            "clock_mode": self.cfg.clock_mode,
            "applied_force [N]": sample.force,
            "force_limit [N]": self.guard.limits.force_limit,
            "command_timeout [s]": self.guard.limits.command_timeout,
            "nominal_rate [Hz]": self.cfg.rate_hz,
            "achieved_rate [Hz]": stats["achieved_rate"],
            "period_jitter_p50 [s]": stats["period_jitter_p50"],
            "period_jitter_p99 [s]": stats["period_jitter_p99"],
            "period_jitter_max [s]": stats["period_jitter_max"],
            "deadline_misses": self._deadline_misses,
            "samples_published": self._samples_published,
            "commands_received": c.received,
            "commands_rejected": c.rejected,
            "commands_clamped": c.clamped,
            "command_timeouts": c.timeouts,
        }
        diag.values = [
            KeyValue(key=k, value=f"{v:.6g}" if isinstance(v, float) else str(v))
            for k, v in values.items()
        ]
        arr = DiagnosticArray()
        arr.header.stamp = st.header.stamp
        arr.status = [diag]
        self._pub_diag.publish(arr)


def _check_profile(node: PlantNode) -> None:
    mismatch = plant_profiles_mismatch(node.cfg.clock_mode)
    if mismatch is not None:
        node.get_logger().warning(mismatch)


def serve(node: PlantNode, stop: threading.Event) -> int:
    """The main thread: services, parameters and lifecycle, until ``stop`` or a shutdown.

    Nothing on it runs at the sample rate (the loop thread takes the commands), so it waits in
    the executor's wait set, without the GIL, and wakes only for a request.
    """
    _check_profile(node)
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


def clock_mode_of(argv: list[str]) -> str:
    """The ``clock_mode`` the plant started with ``argv`` will take, read before ``rclpy.init``
    (:func:`slidercrank_interface.ros_params.value_from_arguments`; else the table's default).

    Only the middleware profile depends on it
    (:func:`slidercrank_interface.ros_env.use_plant_profiles`); the node reads the parameter
    itself and warns if the two differ.
    """
    default = PlantNodeParams().clock_mode
    return str(value_from_arguments(argv, "clock_mode", default, itf.PLANT_NODE_NAME))


def main(args: list[str] | None = None) -> int:
    """Run the node until Ctrl-C / SIGTERM; exit 1 on invalid parameters.

    A realtime plant's process gets its own Fast DDS profile (asynchronous writers, see
    :func:`slidercrank_interface.ros_env.use_plant_profiles`), chosen here before ``rclpy.init``.
    """
    argv = list(sys.argv if args is None else args)
    use_plant_profiles(clock_mode_of(argv))
    return run_table_node(
        PlantNode,
        "slidercrank-plant",
        "The slider-crank emulator (1 kHz plant node, docs/contract.md).",
        _TABLES,
        argv,
        run=serve,
        node_kwargs={"own_process": True},
    )


if __name__ == "__main__":
    sys.exit(main())
