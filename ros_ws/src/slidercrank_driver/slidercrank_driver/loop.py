"""The sample loop: the driver's one hot thread, realtime-paced or lockstep-paced.

Samples come from this thread, not an rclpy timer (a wall timer reached only ~965 Hz here,
since rcl drops missed periods). It waits on a wait set of its own holding the command
subscription (a raw one that no executor knows), takes every command as CDR bytes while it waits
for its next sample instant, and publishes pre-serialized CDR
(:mod:`slidercrank_interface.cdr`): no message object per sample, no executor on the hot path.

* realtime: absolute deadlines ``t0 + k · period``; a sample more than one period late is a
  deadline miss; a pass more than :data:`STALL_S` after the previous one is a stall, excused to
  the commander (:func:`~slidercrank_driver.command_path.stall_excuse`).
* lockstep: sample k is published, then the loop waits for the command answering it and steps;
  with nobody to wait on (inactive, faulted) or after ``lockstep_wait_timeout`` it runs on at
  the nominal rate (or the answers' pace).
"""

from __future__ import annotations

import sys
import threading
import time
import traceback
from typing import TYPE_CHECKING

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.serialization import deserialize_message

from slidercrank_driver.command_path import stall_excuse
from slidercrank_driver.publishers import Publishers
from slidercrank_driver.status import (
    LoopCounters,
    TimingWindow,
    status_messages,
    waiting_diagnostics,
)
from slidercrank_driver.supervisor import second_commander
from slidercrank_interface.cdr import (
    decode_command,
    encode_clock,
    encode_joint_state,
    encode_wrench,
)
from slidercrank_interface.hardware import Fault
from slidercrank_interface.hot_loop import IdleCollector
from slidercrank_interface.realtime import enter_realtime, raise_dds_threads
from slidercrank_interface.sample import Sample
from slidercrank_interface.sample_msgs import ns_from_time
from slidercrank_msgs.msg import ActuatorCommand

if TYPE_CHECKING:
    from slidercrank_driver.node import DriverNode

GIL_SWITCH_S = 0.0002  # interpreter switch interval while the sample loop runs [s]
STALL_S = 0.005  # realtime: a loop pass this much later than the previous one is a stall [s]
WAIT_FIRST_REPORT_S = 2.0  # waiting for readers: the first word after this long [s] ...
WAIT_REPORT_S = 4.0  # ... then one this often (the house rule: at least every 5 s) [s]


class SampleLoop:
    """The loop thread of a :class:`~slidercrank_driver.node.DriverNode`.

    :param node: the driver node (its lock, command path, supervisor, publishers).
    :param own_process: the node is its process's only business: the thread takes
        ``thread_priority``, ``cpu_affinity`` and ``lock_memory`` (realtime only; embedded in a
        host process it leaves scheduling to the host).
    """

    def __init__(self, node: DriverNode, own_process: bool) -> None:
        self.node = node
        self.own_process = own_process
        self.priority = 0
        """SCHED_FIFO priority the thread got (0: normal scheduling)."""
        self.crashed = False
        self.timing = TimingWindow()
        self.counters = LoopCounters()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake = _rclpy.GuardCondition(node.context.handle)
        self._logged_fault = Fault.NONE
        self._every_for: object = None
        self._every = 1

    # --- thread ----------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the thread (configure)."""
        # Two threads share the GIL: with the default 5 ms switch interval the loop thread,
        # woken at its deadline, could wait up to 5 ms for the executor thread to let go.
        sys.setswitchinterval(GIL_SWITCH_S)
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="plant-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread; the force is 0 N from here on."""
        self._stop.set()
        node = self.node
        with node.lock:
            node.guard.set_active(False, node.path.plant_now())
        self.wake()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
        self._thread = None

    def wake(self) -> None:
        """Wake the loop's wait (a lifecycle change, a cleared fault)."""
        self._wake.trigger_guard_condition()

    def _run(self) -> None:
        node = self.node
        cfg = node.cfg
        log = node.get_logger()
        # Lockstep has no deadline and runs flat out: at SCHED_FIFO it outran a recorder at
        # normal priority on a loaded machine (messages lost), so it keeps normal scheduling.
        realtime = self.own_process and not cfg.lockstep
        rt = (
            enter_realtime(cfg.thread_priority, cfg.cpu_affinity, cfg.lock_memory)
            if realtime
            else enter_realtime(0)
        )
        for warning in rt.warnings:
            log.warn(warning)
        self.priority = rt.priority
        try:
            self._loop()
        except Exception:  # a dead loop must take the process down, not leave a silent node
            log.fatal(f"plant loop failed:\n{traceback.format_exc()}")
            self.crashed = True
            node.context.try_shutdown()

    def _out(self) -> Publishers:
        pubs = self.node.pubs
        assert pubs is not None, "the loop runs only while configured"
        return pubs

    # --- waiting for the graph -------------------------------------------------------------------
    def missing(self) -> str:
        """Whom the loop still waits for before sample 0, one line ("" when nobody)."""
        node, cfg = self.node, self.node.cfg
        pubs = self._out()
        need = cfg.wait_for_subscribers
        parts = []
        for pub in (pubs.js, pubs.rod):
            have = pub.get_subscription_count()
            if have < need:
                readers = node.get_subscriptions_info_by_topic(pub.topic_name)
                names = ", ".join(_node_names(readers)) or "none"
                parts.append(f"{pub.topic_name}: {have} of {need} readers ({names})")
        if cfg.lockstep and node.commanders() < 1:
            parts.append(f"a commander on {node.command_topic}")
        clock = pubs.clock
        if clock is not None and clock.get_subscription_count() < cfg.wait_for_clock_subscribers:
            parts.append(
                f"{clock.topic_name}: {clock.get_subscription_count()} of "
                f"{cfg.wait_for_clock_subscribers} readers"
            )
        if node.autostart_pending.is_set():
            parts.append("the end of autostart (configure, activate)")
        return "; ".join(parts)

    def graph_ready(self) -> bool:
        """Whether the required readers (and, in lockstep, a commander and the /clock readers)
        are matched and autostart is done."""
        node, cfg = self.node, self.node.cfg
        pubs = self._out()
        need = cfg.wait_for_subscribers
        clock = pubs.clock
        return (
            not node.autostart_pending.is_set()
            and pubs.js.get_subscription_count() >= need
            and pubs.rod.get_subscription_count() >= need
            and (not cfg.lockstep or node.commanders() >= 1)
            and (clock is None or clock.get_subscription_count() >= cfg.wait_for_clock_subscribers)
        )

    def _wait_for_graph(self) -> bool:
        """Wait until :meth:`graph_ready`, saying whom for every few seconds (false: stopped)."""
        start = time.monotonic()
        next_report = start + WAIT_FIRST_REPORT_S
        while not self._stop.is_set():
            if self.graph_ready():
                return True
            now = time.monotonic()
            if now >= next_report:
                next_report = now + WAIT_REPORT_S
                self._report_waiting(now - start)
            self._stop.wait(0.01)
        return False

    def _report_waiting(self, waited: float) -> None:
        whom = self.missing()
        if not whom:
            return
        node, pubs = self.node, self._out()
        node.get_logger().warn(f"no sample yet after {waited:.0f} s: waiting for {whom}")
        stamp = 0 if node.cfg.lockstep else time.time_ns()
        pubs.diag.publish(
            waiting_diagnostics(
                node.get_fully_qualified_name(), node.device.hardware_id, stamp, whom
            )
        )

    # --- the loop --------------------------------------------------------------------------------
    def _loop(self) -> None:
        node = self.node
        path, guard = node.path, node.guard
        dt = node.cfg.period_ns / 1e9
        if not self._wait_for_graph():
            return
        raise_dds_threads(self.priority)  # (threads Fast DDS added while matching)
        # Python's cyclic GC from here on runs in the slack after each sample, not in whichever
        # thread's allocation crosses its threshold (a collection in the executor's thread
        # holds the GIL from this one). Before sample 0: its full collection takes ~40 ms here.
        # Its own process only: embedded, the collector is the host's.
        collector = IdleCollector(active=self.own_process)
        collector.start()
        t0_wall = time.monotonic()
        path.begin(0 if node.cfg.lockstep else time.time_ns(), t0_wall)
        last_pass = t0_wall  # realtime: when the loop last ran
        with node.lock:
            guard.set_active(guard.active, path.plant_now())
            self._publish(node.supervisor.first())
        wait_set = _rclpy.WaitSet(1, 1, 0, 0, 0, 0, node.context.handle)
        lockstep = node.cfg.lockstep
        while not self._stop.is_set():
            if lockstep:
                self._await_answer(wait_set, dt)
                if self._stop.is_set():
                    break
            else:
                deadline = t0_wall + (path.k + 1) * dt
                if (delay := deadline - time.monotonic()) <= 0:
                    # Behind its deadlines the loop does not wait, but what arrived meanwhile
                    # still counts: a catch-up that took no command would hold a stale force
                    # and, longer than command_timeout, trip the watchdog (found on the rig).
                    self._take_commands(wait_set, 0.0)
                while delay > 0 and not self._stop.is_set():
                    self._take_commands(wait_set, delay)
                    delay = deadline - time.monotonic()
                if -delay > dt:
                    self.counters.deadline_misses += 1
                now = time.monotonic()
                excused = stall_excuse(now - last_pass, dt, STALL_S)
                last_pass = now
                if excused > 0.0:
                    self.counters.stalls += 1
                    with node.lock:
                        guard.excuse(excused)
            with node.lock:
                self._step_once()
            collector.collect_due()  # the sample is out: the slack before the next deadline
        collector.stop()

    def _step_once(self) -> None:
        """Advance one step with the guarded force and publish the new sample (lock held)."""
        node = self.node
        path, guard = node.path, node.guard
        sample = node.supervisor.step(path.plant_now(), path.k + 1)
        path.k += 1
        if guard.fault is not self._logged_fault:  # a fault goes to the log once
            self._logged_fault = guard.fault
            if guard.fault is not Fault.NONE:
                node.get_logger().error(f"fault latched: {guard.fault_message}")
        self._publish(sample)

    def _waiting_on_nobody(self) -> bool:
        guard = self.node.guard
        return self._stop.is_set() or not guard.active or guard.fault is not Fault.NONE

    def _await_answer(self, wait_set: _rclpy.WaitSet, dt: float) -> None:
        """Lockstep: take commands until the current sample is answered (or nobody is waited
        on); a wait that runs out latches the command-timeout fault."""
        node = self.node
        path, guard, cfg = node.path, node.guard, node.cfg
        # Always the full wait while active without a fault: right after clear_fault or
        # activate (coming from the nominal-rate run below), a wait of one dt latched a new
        # timeout before the first answer could arrive.
        end = time.monotonic() + cfg.lockstep_wait_timeout
        timed_out = False
        while not (path.answered or self._waiting_on_nobody()):
            remaining = end - time.monotonic()
            if remaining <= 0:
                timed_out = True
                break
            self._take_commands(wait_set, remaining)
        with node.lock:
            if self._stop.is_set():
                return
            answered = path.answered
            # Only a wait that ran out is a timeout: one that ended because nobody was waited on
            # (faulted, inactive) stays none when clear_fault or activate lands before this lock.
            if timed_out and not answered and guard.active and guard.fault is Fault.NONE:
                guard.latch(
                    Fault.COMMAND_TIMEOUT,
                    f"lockstep: no command answered sample {path.k} within "
                    f"{cfg.lockstep_wait_timeout:g} s; force set to 0 N",
                )
                guard.counters.timeouts += 1
        if not answered:  # not waiting on anyone: run on at the nominal rate (or the answers')
            end = time.monotonic() + dt
            while (remaining := end - time.monotonic()) > 0 and not (
                self._stop.is_set() or path.answered
            ):
                self._take_commands(wait_set, remaining)

    def _take_commands(self, wait_set: _rclpy.WaitSet, timeout_s: float) -> None:
        """Wait up to ``timeout_s`` for commands (or a wake-up) and handle all that are queued."""
        node = self.node
        sub = node.command_sub
        assert sub is not None
        wait_set.clear_entities()
        wait_set.add_subscription(sub)
        wait_set.add_guard_condition(self._wake)
        wait_set.wait(max(0, int(timeout_s * 1e9)))
        taken = []
        with sub:
            while (t := sub.take_message(ActuatorCommand, True)) is not None:
                taken.append(t[0])
        if not taken:
            return
        now_wall = time.monotonic()
        path = node.path
        with node.lock:
            for data in taken:
                decoded = decode_command(data)
                if decoded is None:  # not this project's layout: the full decode
                    msg = deserialize_message(data, ActuatorCommand)
                    answered = ns_from_time(msg.sample_stamp)
                    path.on_command(msg.force, answered, msg.sequence, now_wall)
                else:
                    path.on_command(decoded[3], decoded[1], decoded[2], now_wall)

    # --- publishing ------------------------------------------------------------------------------
    def _publish(self, sample: Sample) -> None:
        node, pubs = self.node, self._out()
        path = node.path
        stamp_ns = path.stamp_ns()
        if pubs.send_clock is not None:
            pubs.send_clock(encode_clock(stamp_ns))
        # The layout of slidercrank_interface.sample_msgs.sample_to_msgs, serialized directly.
        js = encode_joint_state(
            stamp_ns,
            (sample.theta, sample.x_p),
            (sample.theta_dot, sample.v_p),
            (0.0, sample.force),
        )
        wrench = encode_wrench(stamp_ns, (sample.rod_load_x, sample.rod_load_y, 0.0))
        # Taken before sending: an answer may be received (clock read) before publish() returns.
        now = time.monotonic()
        pubs.send_js(js)
        pubs.send_rod(wrench)
        path.published(now)
        self.timing.published(now)
        self.counters.samples_published += 1
        if path.k % self._status_every() == 0:
            self._publish_status(stamp_ns, sample, now)

    def _status_every(self) -> int:
        """Samples per status (plant_status, /diagnostics)."""
        cfg = self.node.cfg
        if cfg is not self._every_for:  # (the table changed: count again, not per sample)
            self._every_for, self._every = cfg, max(1, round(cfg.rate_hz / cfg.status_rate_hz))
        return self._every

    def _publish_status(self, stamp_ns: int, sample: Sample, now: float) -> None:
        node, pubs = self.node, self._out()
        path, guard, counters = node.path, node.guard, self.counters
        counters.command_publishers = node.commanders()
        counters.device_stalls = node.supervisor.device_stalls
        if second_commander(counters.command_publishers, path.interleaved):
            self._second_commander()
        path.interleaved = 0
        stats = self.timing.close(now, node.cfg.period_ns / 1e9, path.latencies)
        st, diag = status_messages(
            name=node.get_fully_qualified_name(),
            hardware_id=node.device.hardware_id,
            stamp_ns=stamp_ns,
            lifecycle_id=node.lifecycle_id,
            clock_mode=node.cfg.clock_mode,
            nominal_rate=node.cfg.rate_hz,
            sample=sample,
            guard=guard,
            stats=stats,
            counters=counters,
        )
        pubs.status.publish(st)
        pubs.diag.publish(diag)

    def _second_commander(self) -> None:
        """Two live commanders interleave: latch the fault naming them (lock held)."""
        node = self.node
        topic = node.command_topic
        names = ", ".join(_node_names(node.get_publishers_info_by_topic(topic)))
        node.guard.latch(
            Fault.SECOND_COMMANDER,
            f"{self.counters.command_publishers} publishers of {topic} ({names}) and their "
            "command sequences interleave: a second commander? force set to 0 N; stop one, "
            "then call clear_fault",
        )


def _node_names(infos: list[object]) -> list[str]:
    """``/namespace/name`` of each endpoint (``TopicEndpointInfo``)."""
    out = []
    for info in infos:
        ns = str(getattr(info, "node_namespace", ""))
        out.append(f"{ns.rstrip('/')}/{getattr(info, 'node_name', '?')}")
    return out
