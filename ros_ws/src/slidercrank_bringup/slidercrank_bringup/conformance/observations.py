"""What the suite's phases observed, frozen: the checks take these as arguments (no rclpy here).

A phase (:mod:`.phases`, :mod:`.closed_loop`) drives the driver and returns one of these; the
check of a clause (``@clause``) is a function ``(Context, observation) -> Verdict`` and writes
nothing back. :class:`Context` is what every check may read of the run: the contract, the clock
mode, the driver's parameters and the geometry.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from slidercrank_bringup.conformance.contract import Contract
from slidercrank_bringup.conformance.records import (
    NS,
    Answer,
    Geometry,
    JointArrays,
    JointRecord,
    RodRecord,
)


@dataclass(frozen=True)
class StatusRecord:
    """One PlantStatus, as plain values."""

    received_ns: int
    stamp_ns: int
    lifecycle_state: int
    clock_mode: str
    fault: int
    fault_message: str
    force_limit: float
    nominal_rate: float
    counters: Mapping[str, int]


@dataclass(frozen=True)
class DiagRecord:
    """One DiagnosticStatus of the driver."""

    received_ns: int
    stamp_ns: int
    level: int
    name: str
    hardware_id: str
    message: str
    values: Mapping[str, str]


@dataclass(frozen=True)
class Context:
    """What every check may read of the run (built by the procedure, never by a check)."""

    contract: Contract
    mode: str
    """The driver's clock mode: 'realtime' or 'lockstep'."""
    read_only: bool
    params: Mapping[str, Any]
    """The driver's parameters as IF-PARAMETERS read them (empty before, or for a replay)."""
    geometry: Geometry
    ns: str
    node_name: str

    @property
    def fqn(self) -> str:
        """The driver's fully qualified node name."""
        return f"{self.ns.rstrip('/')}/{self.node_name}"

    def tol(self, clause_id: str, key: str) -> float:
        """A tolerance of the contract."""
        return self.contract.clause(clause_id).tol(key)

    def param(self, name: str) -> Any:
        """A driver parameter, or the contract's default."""
        if name in self.params:
            return self.params[name]
        return self.contract.defaults[name]

    @property
    def period_ns(self) -> int:
        """Sample period [ns]."""
        return round(NS / float(self.param("rate_hz")))


@dataclass(frozen=True)
class Window:
    """The observation window: the suite answering 0 N while the driver runs on its own."""

    js: tuple[JointRecord, ...]
    rods: tuple[RodRecord, ...]
    """The rod loads stamped within the window's JointState stamps."""
    arrays: JointArrays | None
    """The joint values as arrays, when the layout lets them be found (else None)."""
    statuses: tuple[StatusRecord, ...]
    """plant_status stamped within the window (empty for a read-only source)."""
    diags: tuple[DiagRecord, ...]
    """The driver's /diagnostics stamped in the window."""
    all_statuses: tuple[StatusRecord, ...]
    """Every plant_status received so far (the counters of a shortfall)."""
    clock_ns: tuple[int, ...] | None
    """/clock values received (None for a read-only source)."""
    other_diag: int
    """DiagnosticStatus of other nodes seen."""
    span_ns: tuple[int, int]
    """The window's span in stamps (lo, hi) for the driver's counters."""
    driver_silent: bool
    """The driver fell silent while the suite was awake."""
    max_stall_s: float
    """The longest interval the suite itself was not running."""


@dataclass(frozen=True)
class Pulse:
    """One force pulse of the actuation phase and the motion around it."""

    force: float
    """The commanded force [N]."""
    before: int
    """Index (in :attr:`Motion.arrays`) of the last sample before the pulse was applied."""
    last: int
    """Index of the last sample that carried the pulse's force (-1: it never showed)."""


@dataclass(frozen=True)
class Motion:
    """The actuation phase (force pulses from near rest, then free motion) with the window before
    it: the samples in which the sensors' directions can be judged."""

    arrays: JointArrays
    rod_x: Any
    """Rod load x per sample [N] (NaN where no WrenchStamped had the stamp); numpy array."""
    rod_y: Any
    pulses: tuple[Pulse, ...] = ()
    """Empty for a read-only source (no commands: only the window's own motion)."""
    settled: bool = True
    """The mechanism came near rest before the first pulse."""
    settle_v_p: float = 0.0
    """|v_p| max over the last samples before the first pulse [m/s]."""


@dataclass(frozen=True)
class FaultHold:
    """Commanding again after the watchdog latched a fault (FAULT-LATCHED)."""

    latched: bool
    """The watchdog phase left COMMAND_TIMEOUT latched (as plant_status said right after)."""
    force: float
    efforts: tuple[float, ...]
    """Piston efforts of the samples after the switch to commanding."""
    statuses: tuple[StatusRecord, ...]
    diags: tuple[DiagRecord, ...]
    answers: tuple[Answer, ...] = field(default=())
