"""The suite's node (:class:`Probe`): it records what the driver publishes and answers every sample
with an ``ActuatorCommand`` as the current :class:`Policy` says; and the plain records it keeps."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from slidercrank_bringup.conformance.observations import DiagRecord, StatusRecord
from slidercrank_bringup.conformance.records import NS, Answer, JointRecord, RodRecord
from slidercrank_interface import contract_qos as itf
from slidercrank_interface.sample_msgs import ns_from_time, time_from_ns
from slidercrank_msgs.msg import ActuatorCommand, PlantStatus

NODE_NAME = "slidercrank_conformance"


@dataclass
class Policy:
    """How the suite answers each sample (changed by the main thread between phases)."""

    answer: bool = True
    force: float = 0.0
    every: int = 1
    """Answer only every n-th sample (zero-order-hold probe, realtime only)."""
    queue: list[float] = field(default_factory=list)
    """Forces for the next answers, before ``force`` takes over again."""
    stale_left: int = 0
    """Samples still preceded by two stale commands (future and too old) of ``stale_force``."""
    stale_force: float = 0.0
    stale_old_ns: int = 0


class Probe(Node):
    """The suite's node: subscriptions that record, the answering command publisher, clients."""

    def __init__(self, namespace: str) -> None:
        super().__init__(NODE_NAME, namespace=namespace, start_parameter_services=False)
        self.lock = threading.Lock()
        self.js: list[JointRecord] = []
        self.rods: list[RodRecord] = []
        self.status: list[StatusRecord] = []
        self.diag: list[DiagRecord] = []
        self.other_diag = 0
        self.clock: list[int] = []
        self.answers: list[Answer] = []
        self.policy = Policy(answer=False)
        self.cmd_pub: Any = None
        self.driver_fqn = ""
        self.window_subs: list[Any] = []
        self._end_window = False
        self._sequence = 0
        self._seen = 0
        self.alive_s = time.monotonic()
        """When the receiving (draining) thread last ran its housekeeping [monotonic s]."""

    # --- recording ---------------------------------------------------------------------------
    def subscribe_sensors(self, js_qos: QoSProfile, rod_qos: QoSProfile) -> None:
        """Record both sensor topics (the answering runs in the JointState callback)."""
        self.create_subscription(JointState, itf.TOPIC_JOINT_STATES, self._on_js, js_qos)
        self.window_subs.append(
            self.create_subscription(WrenchStamped, itf.TOPIC_ROD_LOAD, self._on_rod, rod_qos)
        )

    def subscribe_status(
        self, status_qos: QoSProfile, diag_qos: QoSProfile, clock_qos: QoSProfile | None
    ) -> None:
        """Record plant_status, the driver's /diagnostics and (lockstep) /clock."""
        self.create_subscription(PlantStatus, itf.TOPIC_PLANT_STATUS, self._on_status, status_qos)
        self.create_subscription(DiagnosticArray, itf.TOPIC_DIAGNOSTICS, self._on_diag, diag_qos)
        if clock_qos is not None:
            self.window_subs.append(
                self.create_subscription(Clock, itf.TOPIC_CLOCK, self._on_clock, clock_qos)
            )

    def end_window(self) -> None:
        """Drop the subscriptions only the observation window needs (less load afterwards).

        Done by :meth:`on_tick` on the draining thread: destroying a subscription that thread is
        waiting on would free it under the wait set.
        """
        self._end_window = True

    def on_tick(self) -> None:
        """Housekeeping on the draining thread (see :func:`spin_draining`)."""
        self.alive_s = time.monotonic()
        if self._end_window:
            self._end_window = False
            for sub in self.window_subs:
                self.destroy_subscription(sub)
            self.window_subs.clear()

    def _on_js(self, msg: JointState, info: dict[str, int]) -> None:
        stamp = ns_from_time(msg.header.stamp)
        rec = JointRecord(
            stamp_ns=stamp,
            source_ns=int(info["source_timestamp"]),
            received_ns=time.monotonic_ns(),
            names=tuple(msg.name),
            position=tuple(msg.position),
            velocity=tuple(msg.velocity),
            effort=tuple(msg.effort),
        )
        with self.lock:
            self.js.append(rec)
            p = self.policy
            if not p.answer or self.cmd_pub is None:
                return
            self._seen += 1
            if p.every > 1 and self._seen % p.every:
                return
            if p.stale_left > 0:
                p.stale_left -= 1
                self._send(p.stale_force, stamp + NS)  # a sample not published yet
                self._send(p.stale_force, max(0, stamp - p.stale_old_ns))  # an old one
            force = p.queue.pop(0) if p.queue else p.force
            # Timed before the publish: the driver may take the command during it, and a suite
            # preempted after it (a busy core) recorded a later instant, so that a correct
            # watchdog tripped "0.4989 s after the last command" of a 0.5 s timeout.
            sent_wall, sent_mono = time.time_ns(), time.monotonic_ns()
            self._send(force, stamp, sent_wall)
            self.answers.append(Answer(stamp, force, sent_mono, sent_wall))

    def _send(self, force: float, sample_stamp_ns: int, now_wall_ns: int | None = None) -> None:
        msg = ActuatorCommand(force=force, sequence=self._sequence)
        # wall clock, cheaper than a Clock
        msg.header.stamp = time_from_ns(time.time_ns() if now_wall_ns is None else now_wall_ns)
        msg.sample_stamp = time_from_ns(sample_stamp_ns)
        self._sequence += 1
        self.cmd_pub.publish(msg)

    def _on_rod(self, msg: WrenchStamped, info: dict[str, int]) -> None:
        f, t = msg.wrench.force, msg.wrench.torque
        self.rods.append(
            RodRecord(
                stamp_ns=ns_from_time(msg.header.stamp),
                source_ns=int(info["source_timestamp"]),
                received_ns=time.monotonic_ns(),
                frame_id=msg.header.frame_id,
                force=(f.x, f.y, f.z),
                torque=(t.x, t.y, t.z),
            )
        )

    def _on_status(self, msg: PlantStatus) -> None:
        self.status.append(
            StatusRecord(
                received_ns=time.monotonic_ns(),
                stamp_ns=ns_from_time(msg.header.stamp),
                lifecycle_state=msg.lifecycle_state,
                clock_mode=msg.clock_mode,
                fault=msg.fault,
                fault_message=msg.fault_message,
                force_limit=msg.force_limit,
                nominal_rate=msg.nominal_rate,
                counters={
                    "samples_published": msg.samples_published,
                    "deadline_misses": msg.deadline_misses,
                    "commands_received": msg.commands_received,
                    "commands_rejected": msg.commands_rejected,
                    "commands_clamped": msg.commands_clamped,
                    "command_timeouts": msg.command_timeouts,
                },
            )
        )

    def _on_diag(self, msg: DiagnosticArray) -> None:
        now = time.monotonic_ns()
        for st in msg.status:
            if self.driver_fqn and st.name.startswith(self.driver_fqn + ":"):
                self.diag.append(
                    DiagRecord(
                        received_ns=now,
                        stamp_ns=ns_from_time(msg.header.stamp),
                        level=int.from_bytes(st.level, "little")
                        if isinstance(st.level, bytes)
                        else int(st.level),
                        name=st.name,
                        hardware_id=st.hardware_id,
                        message=st.message,
                        values={kv.key: kv.value for kv in st.values},
                    )
                )
            else:
                self.other_diag += 1

    def _on_clock(self, msg: Clock) -> None:
        self.clock.append(ns_from_time(msg.clock))

    # --- commanding --------------------------------------------------------------------------
    def set_policy(self, policy: Policy) -> tuple[int, int]:
        """Switch the answering policy; returns the (sample, answer) counts at the switch."""
        with self.lock:
            self.policy = policy
            self._seen = 0
            return len(self.js), len(self.answers)


@dataclass
class Mark:
    """Where a phase starts in the records."""

    js: int
    answers: int
    t_ns: int
