"""Dataclass → message conversion of the controller's outputs (the only place it happens)."""

from __future__ import annotations

from builtin_interfaces.msg import Time

from slidercrank_controller.controller import ControllerStatus, TurningPointEvent
from slidercrank_controller.turning_points import Side
from slidercrank_msgs.msg import ActuatorCommand, TurningPoint
from slidercrank_msgs.msg import ControllerStatus as ControllerStatusMsg

_MODES = {
    "open_loop": ControllerStatusMsg.MODE_OPEN_LOOP,
    "closed_loop": ControllerStatusMsg.MODE_CLOSED_LOOP,
}


def command_msg(force: float, sample_stamp: Time, sequence: int, now: Time) -> ActuatorCommand:
    """The command answering the sample stamped ``sample_stamp``."""
    msg = ActuatorCommand(force=force, sequence=sequence)
    msg.header.stamp = now
    msg.sample_stamp = sample_stamp
    return msg


def turning_point_msg(event: TurningPointEvent, stamp: Time) -> TurningPoint:
    """``slidercrank_msgs/TurningPoint`` of one event, stamped with the confirming sample."""
    tp = event.turning_point
    msg = TurningPoint()
    msg.header.stamp = stamp
    msg.side = TurningPoint.SIDE_BDC if tp.side is Side.BDC else TurningPoint.SIDE_TDC
    msg.index = tp.index
    msg.time = tp.t
    msg.piston_position = tp.x_p
    msg.crank_angle = tp.theta
    msg.rod_load_x = tp.rod_load_x
    msg.rod_load_y = tp.rod_load_y
    msg.rod_load = tp.rod_load
    msg.position_error = tp.position_error
    msg.pulse_height_positive = event.pulse_height_positive
    msg.pulse_height_negative = event.pulse_height_negative
    msg.rotating = event.rotating
    msg.direction = event.direction
    msg.period = tp.period
    msg.frequency = tp.frequency
    return msg


def status_msg(
    status: ControllerStatus,
    stamp: Time,
    *,
    received: int,
    dropped: int,
    sent: int,
    stale: bool,
    skipped: int = 0,
    sensor_publishers: int = 1,
    warning: str = "",
) -> ControllerStatusMsg:
    """``slidercrank_msgs/ControllerStatus`` of a core snapshot plus the node's counters."""
    msg = ControllerStatusMsg()
    msg.header.stamp = stamp
    msg.mode = _MODES[status.mode]
    msg.law = status.law
    msg.phase = int(status.phase)
    msg.rotating = status.rotating
    msg.direction = status.direction
    msg.pulse_height_positive = status.pulse_height_positive
    msg.pulse_height_negative = status.pulse_height_negative
    msg.position_error_bdc = status.position_error_bdc
    msg.position_error_tdc = status.position_error_tdc
    msg.rod_load_bdc = status.rod_load_bdc
    msg.rod_load_tdc = status.rod_load_tdc
    msg.frequency = status.frequency
    msg.force = status.force
    msg.samples_received = received
    msg.samples_dropped = dropped
    msg.commands_sent = sent
    msg.turning_points = status.turning_points
    msg.samples_skipped = skipped
    msg.samples_stale = stale
    msg.sensor_publishers = sensor_publishers
    msg.warning = warning
    return msg
