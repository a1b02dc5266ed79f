"""The plant node's own parameters (hardware behaviour, clocks, start state) as one table.

The physics parameters are :class:`slidercrank_model.params.PlantParams` (Table 1) and the
imperfection model :class:`slidercrank_model.imperfection.ImperfectionParams`; this table holds
what a rig driver must expose as well (docs/contract.md): force limit, command timeout, rates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from slidercrank_interface.realtime import DEFAULT_THREAD_PRIORITY, PRIORITY_MAX
from slidercrank_interface.table import check_fields, field_meta
from slidercrank_model.oscillation import rest_angle
from slidercrank_model.params import PlantParams

CLOCK_MODES = ("realtime", "lockstep")


@dataclass(frozen=True, slots=True)
class PlantNodeParams:
    """Parameters of the plant node, SI units; validated once at construction."""

    clock_mode: str = field(
        default="realtime",
        metadata=field_meta(
            "realtime: wall clock, samples on absolute 1 ms deadlines; lockstep: simulated time on "
            "/clock, each step waits for the command answering the previous sample",
            choices=CLOCK_MODES,
        ),
    )
    rate_hz: float = field(
        default=1000.0,
        metadata=field_meta(
            "sample rate of the plant (integration step 1/rate_hz)", "Hz", 10.0, 10000.0
        ),
    )
    status_rate_hz: float = field(
        default=10.0,
        metadata=field_meta("rate of plant_status and /diagnostics", "Hz", 0.1, 100.0),
    )
    force_limit: float = field(
        default=5.0,
        metadata=field_meta(
            "largest actuator force magnitude; commands beyond are clamped",
            "N",
            0.0,
            1000.0,
            read_only=False,
        ),
    )
    command_timeout: float = field(
        default=0.1,
        metadata=field_meta(
            "longest time without a fresh command while active before the force drops to 0 N "
            "and a fault is latched (plant clock)",
            "s",
            0.0,
            60.0,
            min_inclusive=False,
            read_only=False,
        ),
    )
    lockstep_wait_timeout: float = field(
        default=2.0,
        metadata=field_meta(
            "lockstep: longest wall time to wait for the command answering a sample before the "
            "command-timeout fault is latched and the plant runs on at the nominal rate",
            "s",
            0.0,
            600.0,
            min_inclusive=False,
            read_only=False,
        ),
    )
    wait_for_subscribers: int = field(
        default=1,
        metadata=field_meta(
            "subscribers each sensor topic must have (controller, recorder ...) before the "
            "first sample is published, so a recording starts with sample 0; lockstep also "
            "waits for a command publisher",
            "",
            0,
            100,
        ),
    )
    wait_for_clock_subscribers: int = field(
        default=0,
        metadata=field_meta(
            "lockstep: subscribers /clock must have (recorder, use_sim_time controller) before "
            "the first sample, so a recording of simulated time starts at 0 s too (the recorder "
            "may discover /clock after the sensor topics)",
            "",
            0,
            100,
        ),
    )
    autostart: bool = field(
        default=True,
        metadata=field_meta(
            "configure and activate on start-up (there is no ros2 lifecycle CLI "
            "here); false: stay unconfigured until a lifecycle transition"
        ),
    )
    start_from_rest: bool = field(
        default=True,
        metadata=field_meta("start at the resting angle plus rest_offset (true) or at theta0"),
    )
    rest_offset: float = field(
        default=0.05,
        metadata=field_meta("offset from the resting angle when start_from_rest", "rad", -3.2, 3.2),
    )
    theta0: float = field(
        default=1.5,
        metadata=field_meta(
            "initial crank angle when not start_from_rest (0 at TDC)", "rad", -1.0e6, 1.0e6
        ),
    )
    theta_dot0: float = field(
        default=0.0,
        metadata=field_meta("initial crank angular velocity", "rad/s", -1000.0, 1000.0),
    )
    max_speed: float = field(
        default=500.0,
        metadata=field_meta(
            "physical range of the crank speed; beyond it a state fault is latched and "
            "actuation stops",
            "rad/s",
            0.0,
            1.0e5,
            min_inclusive=False,
        ),
    )

    thread_priority: int = field(
        default=DEFAULT_THREAD_PRIORITY,
        metadata=field_meta(
            "SCHED_FIFO priority of the sample thread, as ros2_control's thread_priority "
            "(needs root or an rtprio limit; refused: a warning, normal priority); 0 = normal "
            "scheduling",
            "",
            0,
            PRIORITY_MAX,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def dt(self) -> float:
        """Integration step and sample period [s]."""
        return 1.0 / self.rate_hz

    def start_angle(self, plant: PlantParams) -> float:
        """The initial crank angle θ(0) [rad], the one start rule of the node and the offline loop:
        the resting angle plus ``rest_offset`` when ``start_from_rest``, else ``theta0``."""
        return rest_angle(plant) + self.rest_offset if self.start_from_rest else self.theta0


def _theta0_limit() -> float:
    (meta,) = (f.metadata for f in fields(PlantNodeParams) if f.name == "theta0")
    return float(meta["max"])


THETA0_LIMIT = _theta0_limit()
"""Largest crank angle magnitude a start or reset may ask for [rad] (the theta0 parameter's
range): beyond it a 1 ms step no longer changes theta in double precision."""


def reset_refusal(theta0: float, theta_dot0: float, max_speed: float) -> str | None:
    """Why a reset to (``theta0``, ``theta_dot0``) is refused, or None when it is acceptable.

    The same limits as the start state's parameters: finite, ``|theta0| <= THETA0_LIMIT``,
    ``|theta_dot0| <= max_speed``; the message names the value and the limit.
    """
    if not (math.isfinite(theta0) and math.isfinite(theta_dot0)):
        return f"theta0 = {theta0} rad and theta_dot0 = {theta_dot0} rad/s must be finite"
    if abs(theta0) > THETA0_LIMIT:
        return f"theta0 = {theta0:g} rad is beyond the limit +-{THETA0_LIMIT:g} rad"
    if abs(theta_dot0) > max_speed:
        return f"theta_dot0 = {theta_dot0:g} rad/s is beyond max_speed {max_speed:g} rad/s"
    return None
