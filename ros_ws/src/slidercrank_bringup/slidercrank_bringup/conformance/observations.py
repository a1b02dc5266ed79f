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


@dataclass(frozen=True)
class Applied:
    """Commands the suite sent and the piston efforts that followed (CMD-RESPONSE and the other
    effort clauses; judged by :func:`.checks.judge_applied`)."""

    sample_t: tuple[int, ...]
    """The samples' times [ns] (stamps; in one time base with :attr:`answer_t`)."""
    efforts: tuple[float, ...]
    """Their piston efforts [N]."""
    answer_t: tuple[int, ...]
    """When each command of the phase was answered [ns]."""
    expected: float
    """The force the commands must show as [N]."""
    latency_ns: int
    """The command-to-effort latency the contract allows in this clock mode [ns]."""
    tol: float
    """|effort - expected| allowed [N]."""
    came: int
    """Samples received in the phase."""
    wanted: int
    """Samples the phase waited for."""


@dataclass(frozen=True)
class Counted:
    """A counter of plant_status over a phase: its increment and what it must count."""

    key: str
    increment: int | None
    """None: no plant_status before and after the phase."""
    sent: int
    """Commands the counter must count."""
    late: int
    """The suite's own answers a realtime driver rightly rejected as stale (also counted)."""


@dataclass(frozen=True)
class Clamp:
    """CMD-CLAMP: twice the limit either way, and commands_clamped over both."""

    limit: float
    high: Applied
    low: Applied
    counted: Counted


@dataclass(frozen=True)
class Rejecting:
    """CMD-NONFINITE, CMD-STALE: a held force while commands the driver must reject are sent."""

    hold: Applied
    held_after_first: tuple[float, ...]
    """Efforts of the samples after the first answer of the phase [N]."""
    counted: Counted
    fault: int
    """plant_status fault after the phase (FAULT_NONE when none came)."""
    fault_message: str


@dataclass(frozen=True)
class Trip:
    """CMD-WATCHDOG, CMD-WATCHDOG-FRESH: valid commands stop, the force must drop to 0 N."""

    what: str
    delay_s: float | None
    """From the last valid command sent to the first 0 N sample (None: it never came)."""
    timeout_s: float
    early_s: float
    margin_s: float
    fault: int | None
    """plant_status fault after the drop (None: no status)."""
    cleared_after: bool | None = None
    """The suite's clear_fault afterwards succeeded (None: not tried)."""
    tail: tuple[tuple[float, float], ...] = ()
    """Realtime: the valid commands of the last ``timeout_s`` + ``margin_s`` before the silence,
    oldest first, each as (sent how long before the last one [s], the suite's lag in sending it:
    the answered sample's send instant to the command's [s]); empty: not known (lockstep, where
    only the answer to the current sample counts)."""


@dataclass(frozen=True)
class ServiceAnswer:
    """A response of clear_fault or reset (answered False: none within the timeout)."""

    answered: bool
    success: bool = False
    cleared_fault: int = 0
    message: str = ""


@dataclass(frozen=True)
class Reset:
    """SRV-RESET: a reset one or more turns away, then a NaN one, then back."""

    target: float
    """theta0 asked [rad]."""
    call: ServiceAnswer
    after_theta: tuple[float, ...]
    """θ of the samples sent between the call and ``samples`` samples after its answer [rad]."""
    after_theta_dot: tuple[float, ...]
    nan: ServiceAnswer
    """The answer to a reset to theta0 = NaN."""
    back: ServiceAnswer
    """The answer to the reset back to the start angle."""


@dataclass(frozen=True)
class FaultCleared:
    """SRV-CLEAR-FAULT: clear_fault on the latched fault, the force after it, a second call."""

    latched: bool
    first: ServiceAnswer
    applied: Applied
    second: ServiceAnswer
    fault_after: int | None
    """plant_status fault after both calls (None: no status)."""


@dataclass(frozen=True)
class LifecycleState:
    """A get_state answer (answered False: none)."""

    answered: bool
    id: int = 0
    label: str = ""


@dataclass(frozen=True)
class Deactivated:
    """LC-INACTIVE: deactivate while a force is commanded."""

    force: float
    tol: float
    transition_ok: bool
    state: LifecycleState
    efforts_after: tuple[float, ...]
    """Efforts of the samples the driver sent after it answered the transition [N]."""
    came: int
    """Samples received after the answer (also those sent before it)."""
    waited_s: float
    status_lifecycle: int | None
    """plant_status lifecycle_state after (None: no status)."""
    diag_level: int | None
    """The level of the driver's /diagnostics sent with or after that status (None: none)."""


@dataclass(frozen=True)
class Activated:
    """LC-ACTIVE: activate, and the force applied again."""

    transition_ok: bool
    state: LifecycleState
    applied: Applied


@dataclass(frozen=True)
class Endpoint:
    """One publisher or subscription of a contract topic in the driver's namespace."""

    node: str
    """The endpoint's node, fully qualified."""
    own: bool
    """It is the driver's (for a read-only source: any node but the suite's)."""
    topic_type: str
    reliability: str
    """The offered QoS reliability by name ("RELIABLE", "BEST_EFFORT")."""
    durability: str


@dataclass(frozen=True)
class GraphView:
    """The graph as the suite saw it at one instant (IF-*, QOS-* clauses)."""

    full_names: Mapping[str, str]
    """The full name of each contract topic (by its key: "joint_states" ...) in the namespace."""
    publishers: Mapping[str, tuple[Endpoint, ...]]
    """By contract topic key."""
    subscribers: Mapping[str, tuple[Endpoint, ...]]


@dataclass(frozen=True)
class NodeSeen:
    """IF-NODE: the driver's node discovered within the discovery timeout, and the others seen."""

    found: bool
    others: tuple[str, ...]


@dataclass(frozen=True)
class Served:
    """IF-SERVICES: the full name of each contract service and the types the driver's node
    serves under each name (once they were all there, or at the discovery timeout)."""

    names: Mapping[str, str]
    """Contract service key -> full name."""
    served: Mapping[str, tuple[str, ...]]


@dataclass(frozen=True)
class ClosedLoop:
    """What the closed-loop phase saw."""

    seconds: float
    """Mechanism time asked for [s]."""
    failure: str
    """Why the loop could not be run ('' when it ran)."""
    statuses: tuple[StatusRecord, ...] = ()
    """plant_status over the loop (from the controller's first command on)."""
    theta: tuple[float, ...] = ()
    t_s: tuple[float, ...] = ()
    """The crank angle over the loop and its stamps [s]."""
    lost: dict[str, int | None] = field(default_factory=dict)
    """Messages lost in the recording per sensor / command topic (None: not countable)."""
    recorded: dict[str, int] = field(default_factory=dict)
    bag: str = ""
    mode: str = "realtime"
    suite_lag_p99_s: float | None = None
    """The suite's own answer lag (sample sent -> answer sent), p99 over its phases before the
    loop [s]: how well this machine runs a 1 kHz Python answerer (None: no answers)."""
    command_gap_max_s: float | None = None
    """The largest gap between two consecutive commands of the controller over the loop, by
    their stamps (when the controller computed them) [s] (None: no commands recorded)."""
    command_age_max_s: float | None = None
    """The oldest sample a command of the controller answered over the loop: command stamp -
    answered sample's stamp [s] (None: no commands recorded)."""
