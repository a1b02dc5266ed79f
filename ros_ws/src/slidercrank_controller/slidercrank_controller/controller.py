"""The act-and-wait controller core: one sample in, one actuator force out.

:class:`ActAndWaitController` chains the pieces of this package for one
:class:`~slidercrank_interface.sample.Sample` at a time:

1. :class:`~.turning_points.RotationDetector` (dead-centre passages: rotating, direction),
2. :class:`~.turning_points.TurningPointDetector` (velocity sign change of the piston),
3. at a turning point, the pulse law (:mod:`.laws`; fixed heights in open loop),
4. :class:`~.act_and_wait.ActAndWaitProfile` (launch / wait phase) -> the force [N] to hold over
   the next step (zero-order hold at the plant).

With ``startup: energy`` (closed loop) the start-up strategy of :mod:`.startup` holds the
actuator instead of steps 3-4 until the crank rotates, then hands over to the law at a turning
point; it takes over again if rotation is lost.

It is plain Python (no rclpy) and deterministic: the same samples give the same forces and
events, which is what lets an offline run and a lockstep run through the ROS graph be compared
sample for sample. The events and the status are plain frozen dataclasses for the node to turn
into ``slidercrank_msgs`` messages.

Offline loop::

    controller = ActAndWaitController(ControllerParams())
    sample = plant.sample()
    for _ in range(n):
        force = controller.step(sample)
        sample = plant.step(force)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, replace

from slidercrank_controller.act_and_wait import ActAndWaitProfile, LateWork, Phase, PulseHeights
from slidercrank_controller.control_params import ControllerParams
from slidercrank_controller.extremum import ExtremumSeekingLaw
from slidercrank_controller.laws import (
    LawStep,
    OpenLoop,
    PaperLaw,
    PulseLaw,
    ResonanceLaw,
    signed_axial_load,
)
from slidercrank_controller.seek import SeekLaw
from slidercrank_controller.startup import EnergyStartup
from slidercrank_controller.turning_points import (
    DeadCentrePassage,
    RotationDetector,
    Side,
    TurningPoint,
    TurningPointDetector,
)
from slidercrank_interface.sample import Sample
from slidercrank_model import dynamics
from slidercrank_model.kinematics import d2x_p_dtheta2
from slidercrank_model.kinematics import x_p as piston_position


@dataclass(frozen=True, slots=True)
class TurningPointEvent:
    """A turning point and the controller's decision there (msg ``TurningPoint``)."""

    turning_point: TurningPoint
    """Where and when (position, angle, rod load, position error, period, frequency)."""
    pulse_height_positive: float
    """Positive pulse height chosen for the next launches [N]."""
    pulse_height_negative: float
    """Negative pulse height chosen for the next launches [N]."""
    rotating: bool
    """Whether the crank rotated continuously at this turning point."""
    direction: int
    """+1 counter-clockwise, -1 clockwise, 0 not rotating."""
    law_step: LawStep
    """What the law did here: loop 1 and loop 2 changes of each pulse magnitude [N]."""


@dataclass(frozen=True, slots=True)
class ControllerStatus:
    """Snapshot of the controller (``slidercrank_msgs/ControllerStatus`` minus node counters)."""

    t: float
    """Time of the last sample [s] (NaN before the first)."""
    mode: str
    """'closed_loop' or 'open_loop'."""
    law: str
    """Closed-loop law name; '' in open loop."""
    phase: Phase
    """Profile phase holding after the last sample."""
    rotating: bool
    """True while the crank rotates continuously."""
    direction: int
    """+1 counter-clockwise, -1 clockwise, 0 not rotating."""
    pulse_height_positive: float
    """Current positive pulse height [N]."""
    pulse_height_negative: float
    """Current negative pulse height [N]."""
    position_error_bdc: float
    """Position error at the last BDC-side turning point, x_p + r [m] (NaN: none yet)."""
    position_error_tdc: float
    """Position error at the last TDC-side turning point, x_p - r [m] (NaN: none yet)."""
    rod_load_bdc: float
    """Rod load magnitude at the last BDC-side turning point [N] (NaN: none yet)."""
    rod_load_tdc: float
    """Rod load magnitude at the last TDC-side turning point [N] (NaN: none yet)."""
    frequency: float
    """Frequency of the last complete cycle [Hz]; 0 when unknown."""
    force: float
    """Last force returned [N]."""
    turning_points: int
    """Turning points found since start or reset."""
    samples: int
    """Samples processed since start or reset."""


def make_law(params: ControllerParams) -> PulseLaw:
    """The pulse law selected by ``params`` (open loop: fixed heights), with its sub-table."""
    if params.mode == "open_loop":
        return OpenLoop()
    if params.law == "paper":
        return PaperLaw(params.paper, params.pulse_limits)
    resonance = ResonanceLaw(params.resonance, params.pulse_limits)
    if params.law == "extremum":
        return ExtremumSeekingLaw(resonance, params.extremum)
    if params.law == "seek":
        return SeekLaw(resonance, params.seek)
    return resonance


def make_startup(params: ControllerParams) -> EnergyStartup | None:
    """The start-up strategy selected by ``params`` (None: the law's own loop 1)."""
    if params.mode != "closed_loop" or params.startup != "energy":
        return None
    from slidercrank_interface.table import ParameterError

    try:
        x_mid = float(piston_position(0.5 * math.pi, params.model))
        return EnergyStartup(params.model, params.energy, x_mid)
    except ParameterError:
        raise
    except ValueError as exc:
        raise ParameterError(f"start-up 'energy' impossible with these parameters: {exc}") from exc


def _observer(law: PulseLaw) -> Callable[[Sample], None] | None:
    """The law's per-sample ``observe`` (the laws that measure between turning points), if any."""
    observe: Callable[[Sample], None] | None = getattr(law, "observe", None)
    return observe


class ActAndWaitController:
    """Act-and-wait controller of paper section 2.2 for one mechanism.

    :param params: validated controller parameters.
    """

    _heights: PulseHeights

    def __init__(self, params: ControllerParams) -> None:
        self._params = params
        self._x_mid = float(piston_position(0.5 * math.pi, params.model))
        self._law = make_law(params)
        self._observe = _observer(self._law)
        self._rotation = RotationDetector(**asdict(params.rotation))
        self._turning = TurningPointDetector(params.model.r, **asdict(params.turning_points))
        self._profile = ActAndWaitProfile(self._x_mid, exact_switch_off=params.exact_switch_off)
        self._startup = make_startup(params)
        self._late = LateWork()
        # The sampled switch-off varies a launch's work by up to F v_p dt itself, so the late
        # work of an imperfect actuator differs from stroke to stroke there: given back, it
        # raised the default law's loads with a 5 ms lag (docs/controller.md). Only a profile
        # meant to do its work exactly gets it back.
        self._compensate = params.late_work_compensation and params.exact_switch_off
        # ds/dE at each dead centre [N/J]: s = k r − m_p |x_p''| θ̇² and E = ½ M θ̇² there, so
        # energy e more than the answers meant lowers s by 2 m_p |x_p''| e / M (Eq. 2's M).
        self._load_per_joule = {
            side: 2.0
            * params.model.m_p
            * abs(float(d2x_p_dtheta2(angle, params.model)))
            / float(dynamics.mass(angle, params.model))
            for side, angle in ((Side.TDC, 0.0), (Side.BDC, math.pi))
        }
        self.reset()

    # ---- configuration ------------------------------------------------------------------------

    @property
    def params(self) -> ControllerParams:
        """The parameters in use."""
        return self._params

    @property
    def x_mid(self) -> float:
        """Mid-stroke x_p(90°) where each launch ends [m]."""
        return self._x_mid

    def update_params(self, params: ControllerParams) -> None:
        """Switch to new gains, references or limits without losing the controller's state.

        Only the fields that are not read-only (see :mod:`.control_params`) may differ; the current
        pulse heights are kept (clipped to the new limits in closed loop).

        :raises ValueError: a read-only field differs.
        """
        from slidercrank_controller.control_params import parameter_specs
        from slidercrank_interface.table import value_of

        changed = [
            s.name
            for s in parameter_specs()
            if s.read_only and value_of(params, s.name) != value_of(self._params, s.name)
        ]
        if changed:
            raise ValueError(
                f"read-only controller parameters cannot change while running: {', '.join(changed)}"
            )
        self._params = params
        self._compensate = params.late_work_compensation and params.exact_switch_off
        old_law, self._law = self._law, make_law(params)
        self._observe = _observer(self._law)
        if isinstance(old_law, ExtremumSeekingLaw) and isinstance(self._law, ExtremumSeekingLaw):
            self._law.take_state_from(old_law)
        if isinstance(old_law, SeekLaw) and isinstance(self._law, SeekLaw):
            self._law.take_state_from(old_law)
        if params.mode == "closed_loop":
            self._heights = params.pulse_limits.clip(self._heights)

    def reset(self) -> None:
        """Back to the state after construction (initial pulse heights, no history)."""
        self._rotation.reset()
        self._turning.reset()
        self._profile.reset()
        if self._startup is not None:
            self._startup.reset()
        law_reset = getattr(self._law, "reset", None)
        if law_reset is not None:
            law_reset()
        self.startup_restarts = 0
        """How often the start-up strategy took over again after rotation was lost."""
        self._was_rotating = False
        self._heights = PulseHeights(self._params.pulse_positive, self._params.pulse_negative)
        self._last_events: tuple[TurningPointEvent, ...] = ()
        self._last_passage: DeadCentrePassage | None = None
        self._last_tp: dict[Side, TurningPoint] = {}
        self._frequency = 0.0
        self._force = 0.0
        self._t = math.nan
        self._x_p = math.nan
        self._samples = 0
        self._late.reset()
        self._launch: PulseHeights | None = None  # the launch in progress, late work given back

    # ---- running ------------------------------------------------------------------------------

    def step(self, sample: Sample) -> float:
        """Process one sample and return the actuator force to hold until the next one [N].

        The turning-point events this sample produced are in :attr:`last_events` afterwards.
        """
        self._samples += 1
        # The step this answer is held over, taken as the last one (lockstep: exactly dt).
        dt = sample.t - self._t if math.isfinite(self._t) else 0.0
        self._t = sample.t
        rotation = self._rotation
        self._last_passage = rotation.update(sample)
        if not rotation.rotating:
            # Oscillating, the strokes differ in themselves (no usual late work to judge by) and
            # loop 1 counts on the work each launch did: nothing is given back before rotation.
            self._late.reset()
        elif self._compensate and math.isfinite(self._x_p):
            # sample.force: what the plant held over the step that ended here; self._force: the
            # answer to the sample before, meant for that step.
            self._late.record(sample.force, self._force, sample.x_p - self._x_p)
        self._x_p = sample.x_p
        tp = self._turning.update(sample)
        if self._startup is not None and self._startup_step(sample, tp):
            self._late.reset()  # the start-up places its launches itself (its actuator lead)
            return self._force
        if self._observe is not None:
            self._observe(sample)
        events: tuple[TurningPointEvent, ...] = ()
        side: Side | None = None
        if tp is not None:
            side = tp.side
            rotating = rotation.rotating
            self._late.arrive(side)
            step: LawStep = self._law.update(self._heights, self._as_meant(tp), rotating)
            self._heights = step.heights
            self._last_tp[tp.side] = tp
            if tp.frequency > 0.0:
                self._frequency = tp.frequency
            events = (
                TurningPointEvent(
                    turning_point=tp,
                    pulse_height_positive=self._heights.positive,
                    pulse_height_negative=self._heights.negative,
                    rotating=rotating,
                    direction=self._rotation.direction,
                    law_step=step,
                ),
            )
        self._last_events = events
        profile = self._profile
        phase = profile.update(sample.x_p, side, sample.v_p, dt)
        if side is not None:
            self._launch = self._launch_heights(side, sample.x_p, phase)
        # The exact switch-off once rotating only: the sampled one's late switch-offs add work
        # that loop 1 counts on, so the start-up keeps the default's time to rotation.
        share = profile.fraction if rotation.rotating else 1.0
        heights = self._heights if self._launch is None else self._launch
        self._force = ActAndWaitProfile.force(phase, heights) * share
        return self._force

    def _as_meant(self, tp: TurningPoint) -> TurningPoint:
        """The turning point as the law's answers would have made it: the late work not given
        back yet (:class:`~.act_and_wait.LateWork`) arrived here as crank energy and lowered the
        signed load s by ``ds/dE`` × that work; the law must not integrate what it did not do
        (one late switch-off is ≈ 0.7 N at the next dead centre)."""
        excess = self._late.excess
        if excess == 0.0:
            return tp
        shift = self._load_per_joule[tp.side] * excess  # s as meant = s measured + shift
        rx = tp.rod_load_x + (shift if tp.side is Side.TDC else -shift)
        return replace(tp, rod_load_x=rx, rod_load=math.hypot(rx, tp.rod_load_y))

    def _launch_heights(self, side: Side, x_p: float, phase: Phase) -> PulseHeights | None:
        """The heights of the launch starting at this turning point: the law's, with the work the
        plant applied beyond the answers given back (:class:`~.act_and_wait.LateWork`); None:
        the law's as they are."""
        if self._late.excess == 0.0 or phase is Phase.WAIT:
            return None
        h = self._heights
        distance = abs(self._x_mid - x_p)
        height = self._late.launch_height(h.launched_at(side), distance, self._params.pulse_limits)
        if side is Side.BDC:
            return PulseHeights(height, h.negative)
        return PulseHeights(h.positive, height)

    def _startup_step(self, sample: Sample, tp: TurningPoint | None) -> bool:
        """Let the start-up strategy answer ``sample``; False once the law is in charge."""
        startup = self._startup
        assert startup is not None
        rotating = self._rotation.rotating
        if startup.done and not startup.abandoned and self._was_rotating and not rotating:
            # Rotation lost after the hand-over: start up again rather than creep back.
            startup.reset()
            self._profile.reset()
            self.startup_restarts += 1
        self._was_rotating = rotating
        if startup.done:
            return False
        force = startup.step(sample, tp, rotating)
        if force is None and startup.abandoned:
            # The law's own loop 1 starts the crank, from its current heights.
            self._profile.reset()
            return False
        if force is None:
            # Hand-over at this turning point: the law starts from heights doing the same work.
            self._heights = self._params.pulse_limits.clip(startup.handover_heights)
            return False
        events: tuple[TurningPointEvent, ...] = ()
        if tp is not None:
            self._last_tp[tp.side] = tp
            if tp.frequency > 0.0:
                self._frequency = tp.frequency
            s = signed_axial_load(tp)
            launch = startup.config.force
            events = (
                TurningPointEvent(
                    turning_point=tp,
                    pulse_height_positive=launch,
                    pulse_height_negative=-launch,
                    rotating=rotating,
                    direction=self._rotation.direction,
                    law_step=LawStep(PulseHeights(launch, -launch), 0.0, 0.0, 0.0, 0.0, s),
                ),
            )
        self._last_events = events
        self._force = force
        return True

    @property
    def late_work(self) -> LateWork:
        """The work the plant applied beyond the answers (:class:`~.act_and_wait.LateWork`)."""
        return self._late

    @property
    def startup(self) -> EnergyStartup | None:
        """The start-up strategy (None: the law's own loop 1 starts the crank)."""
        return self._startup

    @property
    def law(self) -> PulseLaw:
        """The pulse law in use."""
        return self._law

    @property
    def in_startup(self) -> bool:
        """True while the start-up strategy, not the law, commands the actuator."""
        return self._startup is not None and not self._startup.done

    @property
    def last_events(self) -> tuple[TurningPointEvent, ...]:
        """Turning-point events produced by the most recent :meth:`step` (zero or one)."""
        return self._last_events

    @property
    def last_passage(self) -> DeadCentrePassage | None:
        """Dead-centre passage confirmed by the most recent :meth:`step`, if any."""
        return self._last_passage

    @property
    def heights(self) -> PulseHeights:
        """Current pulse heights [N]."""
        return self._heights

    @property
    def phase(self) -> Phase:
        """Profile phase holding after the last sample."""
        if self.in_startup:
            assert self._startup is not None
            return self._startup.phase
        return self._profile.phase

    @property
    def rotating(self) -> bool:
        """True while the crank rotates continuously."""
        return self._rotation.rotating

    def status(self) -> ControllerStatus:
        """A snapshot for the status message."""
        bdc = self._last_tp.get(Side.BDC)
        tdc = self._last_tp.get(Side.TDC)
        closed = self._params.mode == "closed_loop"
        return ControllerStatus(
            t=self._t,
            mode=self._params.mode,
            law=self._params.law if closed else "",
            phase=self.phase,
            rotating=self._rotation.rotating,
            direction=self._rotation.direction,
            pulse_height_positive=self._heights.positive,
            pulse_height_negative=self._heights.negative,
            position_error_bdc=bdc.position_error if bdc else math.nan,
            position_error_tdc=tdc.position_error if tdc else math.nan,
            rod_load_bdc=bdc.rod_load if bdc else math.nan,
            rod_load_tdc=tdc.rod_load if tdc else math.nan,
            frequency=self._frequency,
            force=self._force,
            turning_points=self._turning.count,
            samples=self._samples,
        )
