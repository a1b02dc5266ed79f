"""The kit's parameters: what every driver on the graph exposes (docs/contract.md), one table.

A driver's own parameters are its device's tables (:class:`~slidercrank_driver.device.Device`);
the emulator adds its start state by subclassing this table
(:class:`slidercrank_plant.plant_config.PlantNodeParams`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from slidercrank_interface.hardware import ActuatorLimits
from slidercrank_interface.realtime import DEFAULT_THREAD_PRIORITY, PRIORITY_MAX
from slidercrank_interface.table import ParameterError, check_fields, field_meta, parameter_specs

CLOCK_MODES = ("realtime", "lockstep")

THETA0_LIMIT = 1.0e6
"""Largest crank angle magnitude a start or reset may ask for [rad]: beyond it a 1 ms step no
longer changes theta in double precision."""


@dataclass(frozen=True, slots=True)
class DriverParams:
    """Parameters of a driver node (the kit's part), SI units; validated once at construction."""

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
    lock_memory: bool = field(
        default=True,
        metadata=field_meta(
            "lock the process's memory (mlockall, as ros2_control's lock_memory) so the sample "
            "loop takes no page fault; refused: a warning naming the memlock limit it needs"
        ),
    )
    cpu_affinity: int = field(
        default=-1,
        metadata=field_meta(
            "CPU the sample thread runs on (as ros2_control's cpu_affinity, one CPU); -1: any; "
            "a CPU this process may not use: a warning, any CPU",
            "",
            -1,
            1023,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)

    @property
    def dt(self) -> float:
        """Integration step and sample period [s]."""
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        """The sample period on the stamp grid [ns]: sample k is stamped base + k · period_ns."""
        return round(1e9 / self.rate_hz)

    @property
    def limits(self) -> ActuatorLimits:
        """The guard's limits (force limit, command timeout)."""
        return ActuatorLimits(self.force_limit, self.command_timeout)

    @property
    def lockstep(self) -> bool:
        """Whether the clock is simulated time paced by the answers."""
        return self.clock_mode == "lockstep"


def reset_refusal(theta0: float, theta_dot0: float, max_speed: float) -> str | None:
    """Why a reset to (``theta0``, ``theta_dot0``) is refused, or None when it is acceptable.

    Finite, ``|theta0| <= THETA0_LIMIT``, ``|theta_dot0| <= max_speed``; the message names the
    value and the limit.
    """
    if not (math.isfinite(theta0) and math.isfinite(theta_dot0)):
        return f"theta0 = {theta0} rad and theta_dot0 = {theta_dot0} rad/s must be finite"
    if abs(theta0) > THETA0_LIMIT:
        return f"theta0 = {theta0:g} rad is beyond the limit +-{THETA0_LIMIT:g} rad"
    if abs(theta_dot0) > max_speed:
        return f"theta_dot0 = {theta_dot0:g} rad/s is beyond max_speed {max_speed:g} rad/s"
    return None


def kit_table(tables: Sequence[type]) -> type[DriverParams]:
    """The one table of ``tables`` that is the kit's (:class:`DriverParams` or a subclass).

    :raises ParameterError: none or several, or two tables declaring one parameter name.
    """
    kits = [t for t in tables if isinstance(t, type) and issubclass(t, DriverParams)]
    if len(kits) != 1:
        raise ParameterError(
            f"a driver's tables need exactly one DriverParams (or subclass), got "
            f"{[t.__name__ for t in tables]}"
        )
    seen: dict[str, str] = {}
    for cls in tables:
        for spec in parameter_specs(cls):
            if spec.name in seen:
                raise ParameterError(
                    f"parameter {spec.name!r} is declared by both {seen[spec.name]} and "
                    f"{cls.__name__}: rename the device's"
                )
            seen[spec.name] = cls.__name__
    return kits[0]
