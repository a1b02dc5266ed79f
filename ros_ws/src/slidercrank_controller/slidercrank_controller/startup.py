"""Energy shaping against the separatrix: a start-up without the nominal rod load (issue 8).

Why the paper's start-up transmits k r once. Both laws of :mod:`.laws` raise the pulses a little
per turning point (loop 1) until the crank rotates, so the oscillation creeps up to the
separatrix, the energy level V_dc = V(0) = V(π) = ½ k r² = 0.1856 J of the dead centres. Two
bands of mechanical energy E = ½ M(θ) θ̇² + V(θ) (Eq. 1) are then crossed slowly, and in both
the pin carries close to k r = 16.8 N (Table 1 numbers, this model):

* *below* V_dc the crank turns back close to a dead centre with θ̇ = 0. There the piston cannot
  accelerate (dx_p/dθ → 0) and the pin holds the spring: at a turning point 10° from TDC
  (4.4 mJ below V_dc) |R| = 12.2 N, at 20° (21 mJ below) 6.8 N, at 30° (47 mJ below) 4.2 N
  (F = 0). |R| < 8 N needs the turning point ≥ 17.2° from TDC (15 mJ below V_dc; 20 mJ with the
  next launch of −3 N already on, which adds to the spring) and ≥ 23.5° from BDC (20 mJ; 27 mJ);
* *above* V_dc the crank passes the dead centre slowly. There v_p = 0 and
  R_x = k x_p − F + m_p x_p″ θ̇², with x_p″ = −r(1 + r/l) at TDC and +r(1 − r/l) at BDC, so
  |R| < 8 N needs θ̇ > 21.7 rad/s at TDC and > 25.9 rad/s at BDC (F = 0), i.e. a kinetic
  energy ½ M(0) θ̇² of at least 7.3 mJ / 10.5 mJ above V_dc (M(0) = M(π) = 3.12e-5 kg m²), and
  θ̇ < 36.4 / 43.4 rad/s (20.7 / 29.4 mJ). The load is smallest, 0.56 N (the spring carried by
  the piston's inertia alone, s = 0 in :func:`.laws.signed_axial_load`; what remains is the
  rod's weight), at 30.0 rad/s (14.0 mJ) and 35.7 rad/s (19.9 mJ).

So below 8 N the energy must *jump* a band of 25–35 mJ around V_dc within one stroke and land
in a window ±6 mJ wide (3 % of E) at the dead centre. The actuator can carry part of the load
at a dead centre too, but only |F| ≤ 3 N of the 16.8 N: the inertia term m_p x_p″ θ̇² is the only
way to the rest, which is why the passage must be fast, and at resonance it is all of it.

What one stroke can give. A launch of height F from a turning point at x_tp does F |Δx| of work
over the distance Δx it lasts, minus the damper's C ∫ v_p dx (≈ 25 mJ per half stroke at the
resonance speed). The paper's profile ends each launch at mid-stroke (x_mid = −1.94 mm): with
3 N the lowest turning point from which one such stroke still passes is 18.8° from TDC
(8.5 N there) or 20.1° from BDC (10.9 N): the paper's profile cannot start below 8 N with a 3 N
actuator. Letting the launch run on until an *energy target* is reached (the launch/wait split
as the second control variable) gives up to F (r + |x_tp|), 0.13 J at 3 N, and the last turning
point can then lie 37° from TDC (69 mJ below V_dc, 3.7 N). The launch still starts at a turning
point and ends before the next: an act-and-wait profile whose switch-off is computed from the
measured state.

The strategy (:class:`EnergyStartup`), one stroke at a time, from each turning point:

1. *Pass* stroke, when this stroke can reach the far dead centre with the target energy
   E_pass = V_dc + ½ M θ̇*² (θ̇* the speed at which the signed dead-centre load is
   ``arrival_load``, 0: resonance) and ``pass_margin`` to spare:
   F (r + |x_tp|) − D ≥ E_pass + margin − E_tp. The launch (height F) ends as soon as the energy
   *predicted on arrival*, E − D(θ) (D: the damper's loss coasting from θ to the dead centre,
   tabulated from the model at start, :class:`CoastLoss`), reaches E_pass.
2. Otherwise a *pump* stroke: the launch ends when the predicted energy at the coming turning
   point reaches E_pump, the *lowest* turning-point energy from which the next stroke can still
   pass (plus ``pump_margin``), found by bisection over the turning angles. That is as far below
   the band as the actuator allows, so the last turning point before rotation, where the
   start-up peak occurs, carries as little load as possible: the start-up peak is set by F
   (``scripts/compare_strategies.py --force-scan``: no passing stroke at all below ≈ 1.2 N,
   10 N at 1.5 N, 6.3 N at 2 N, 4.1 N at 3 N).
3. Once the crank rotates, *settling* strokes on the law's own profile (launch from the dead
   centre to mid-stroke) with the height set per stroke from the energy:
   h = (E_pass(next) − E + D + c) / |x_mid − x_p|, c an integral correction from the energy
   error at each arrival (half of it per stroke). After ``handover`` of them the closed-loop law
   takes over with the last heights: the profile is the same, so the heights are the law's own
   steady heights and the change is bumpless.

The model (masses, inertias, k, C, g) is the controller's own copy of Table 1
(``model_*`` parameters): the energy needs it, the measurement gives θ, θ̇ only. With the 3 %
window, the model must hold k and m_p to about ±3 %: the largest rod load of the first 6 s is
≤ 5 N with ±2 % on either, ≤ 7.3 N with ±3 %, 8–15 N with ±5 %. The damper is learnt: each pump
stroke compares the loss it saw with the model's, and the ratio scales every later D (±5 % on C
changes nothing, twice the model's C still starts at 5 N).

The actuator. A lag τ and a transport delay d keep the force on after the switch-off command and
supply ≈ F v_p (τ + d) more, 10 mJ at 3 N, 0.7 m/s and τ + d = 5 ms: the width of the window.
The strategy measures τ + d itself: for a first-order lag plus delay, the area between a
constant command u and the applied force F(t) that the plant reports (``Sample.force``) is
exactly (u − F₀)(τ + d) once the step response from F₀ has settled, so each long launch gives
lead = Σ (u − F) dt / (u − F₀). The switch-off then anticipates lead · |F v_p|, and a settling
launch is spread over the lagging distance lead · v_p too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from slidercrank_controller.act_and_wait import Phase, PulseHeights
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import check_fields, field_meta
from slidercrank_model import dynamics as dyn
from slidercrank_model import energy as model_energy
from slidercrank_model.energy import CoastLoss
from slidercrank_model.physical_params import PlantParams

#: Crank angle of each dead centre [rad].
DEAD_CENTRE_ANGLE = {Side.TDC: model_energy.TDC_ANGLE, Side.BDC: model_energy.BDC_ANGLE}

#: Stroke kinds of :class:`EnergyStartup`.
PUMP = "pump"
PASS = "pass"
SETTLE = "settle"

#: Fraction of the arrival energy error corrected per settling stroke.
SETTLE_GAIN = 0.5


def _other(side: Side) -> Side:
    return Side.BDC if side is Side.TDC else Side.TDC


def dead_centre_speed(model: PlantParams, side: Side, signed_load: float) -> float:
    """Crank speed |θ̇| [rad/s] at which the signed axial load at ``side``'s dead centre is
    ``signed_load`` (:func:`slidercrank_model.energy.dead_centre_speed`)."""
    return model_energy.dead_centre_speed(model, DEAD_CENTRE_ANGLE[side], signed_load)


@dataclass(frozen=True, slots=True)
class PumpTarget:
    """End energy of the pump strokes towards one side, on one branch of the crank."""

    energy: float
    """Energy at the turning point the pump stroke aims for [J]."""
    turning_angle: float
    """Crank angle of that turning point [rad] (in [0, 2π))."""
    loss: CoastLoss
    """Damper loss to that turning point."""


@dataclass(frozen=True, slots=True)
class EnergyConfig:
    """Configuration of start-up ``energy`` (parameters ``energy.<name>``), validated at
    construction; the model it shapes the energy with is the controller's ``model.*``."""

    force: float = field(
        default=3.0,
        metadata=field_meta(
            "start-up 'energy': launch height (the actuator's peak force during start-up)",
            "N",
            0.0,
            1000.0,
            min_inclusive=False,
        ),
    )
    arrival_load: float = field(
        default=0.0,
        metadata=field_meta(
            "start-up 'energy': signed axial rod load aimed for at the dead centres (0: the "
            "resonance speed, the spring carried by inertia alone)",
            "N",
            -100.0,
            16.0,
        ),
    )
    pass_margin: float = field(
        default=0.005,
        metadata=field_meta(
            "start-up 'energy': a stroke goes over the dead centre only if a full launch could "
            "bring this much more energy than the target",
            "J",
            0.0,
            1.0,
        ),
    )
    pump_margin: float = field(
        default=0.005,
        metadata=field_meta(
            "start-up 'energy': the strokes before it aim this far above the lowest "
            "turning-point energy from which the passing stroke is possible",
            "J",
            0.0,
            1.0,
        ),
    )
    actuator_lead: float = field(
        default=0.0,
        metadata=field_meta(
            "start-up 'energy': actuator lag + delay whose work after a switch-off "
            "(≈ F v_p lead) is anticipated (0: ideal actuator); the initial value when "
            "estimate_lead",
            "s",
            0.0,
            1.0,
        ),
    )
    estimate_lead: bool = field(
        default=True,
        metadata=field_meta(
            "start-up 'energy': measure the lead from each launch (the area between the "
            "command and the applied force the plant reports)"
        ),
    )
    max_lead: float = field(
        default=0.010,
        metadata=field_meta(
            "start-up 'energy': give up and leave the start-up to the law when the measured "
            "actuator lead exceeds this or varies by more than half between launches (command "
            "latency too long or too variable to place a stroke's energy)",
            "s",
            0.0,
            1.0,
            min_inclusive=False,
        ),
    )
    start_delay: float = field(
        default=0.0,
        metadata=field_meta(
            "start-up 'energy': command nothing for this long after the first sample (a "
            "realtime graph on a loaded machine answers late while it is still starting up)",
            "s",
            0.0,
            100.0,
        ),
    )
    handover: int = field(
        default=8,
        metadata=field_meta(
            "start-up 'energy': settling strokes once rotating (the law's profile, heights set "
            "from the energy at arrival) before the closed-loop law takes over",
            "strokes",
            1,
            10000,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


class EnergyStartup:
    """The start-up strategy of the module docstring, fed one sample at a time.

    :param model: the controller's model of the mechanism.
    :param config: launch height, targets, margins, the actuator lead and its limit, the start
        delay and the settling strokes (:class:`EnergyConfig`). With ``estimate_lead`` the
        lead is measured from the launches (module docstring); a measured lead above
        ``max_lead`` or two that differ by more than half (an actuator whose timing varies) give
        up (:attr:`abandoned`) and the law's own start-up takes over.
    :param x_mid: mid-stroke position where the law's launches end [m].
    """

    def __init__(self, model: PlantParams, config: EnergyConfig, x_mid: float) -> None:
        self.model = model
        self.config = config
        self.x_mid = x_mid
        self.dead_centre_energy = float(dyn.potential_energy(0.0, model))
        #: Target crank speed [rad/s] and energy [J] on arrival at each dead centre.
        self.arrival_speed = {s: dead_centre_speed(model, s, config.arrival_load) for s in Side}
        self.pass_energy = {
            s: float(dyn.energy(DEAD_CENTRE_ANGLE[s], self.arrival_speed[s], model)) for s in Side
        }
        self.pass_loss = {
            s: CoastLoss(model, DEAD_CENTRE_ANGLE[s], self.pass_energy[s], to_turning_point=False)
            for s in Side
        }
        self.loss_scale = 1.0
        self._nominal_pump = {(s, b): self._pump_target(s, b) for s in Side for b in (1, -1)}
        self.reset()

    # ---- set-up -------------------------------------------------------------------------------

    def best_arrival(self, destination: Side, theta: float, energy: float, x_p: float) -> float:
        """Most energy a full launch from (θ, x_p, E) can bring to ``destination``'s dead centre.

        E + F |x_dc − x_p| − D(θ) [J]; D is the loss of a coast at the target energy, an upper
        bound for a stroke that starts from rest, so the estimate errs on the safe side.
        """
        x_dc = self.model.r if destination is Side.TDC else -self.model.r
        loss = self.loss_scale * self.pass_loss[destination](theta)
        return energy + self.config.force * abs(x_dc - x_p) - loss

    def can_pass(self, destination: Side, theta: float, energy: float, x_p: float) -> bool:
        """Whether a stroke from here reaches ``destination`` with the target energy + margin."""
        need = self.pass_energy[destination] + self.config.pass_margin
        return self.best_arrival(destination, theta, energy, x_p) >= need

    def _pump_target(self, side: Side, branch: int) -> PumpTarget:
        """Lowest turning-point energy on ``side`` (branch ``branch``) that can still pass next.

        The turning angle θ = θ_side + b u (u ∈ [0.1°, 90°] from the dead centre) is bisected:
        the energy there is V(θ) (θ̇ = 0), lower the further out, and the next stroke (to the
        other side) can pass from every u up to the limit.
        """
        nxt = _other(side)

        def can_pass(theta: float, e: float, x_p: float) -> bool:
            return self.can_pass(nxt, theta, e, x_p)

        try:
            th = model_energy.lowest_turning_angle(
                self.model, DEAD_CENTRE_ANGLE[side], branch, can_pass
            )
        except ValueError:
            raise ValueError(
                f"a launch of {self.config.force!r} N cannot carry the crank over the "
                f"{nxt.name} dead centre from any turning point (more force needed)"
            ) from None
        target = float(dyn.potential_energy(th, self.model)) + self.config.pump_margin
        loss = CoastLoss(self.model, DEAD_CENTRE_ANGLE[side], target, to_turning_point=True)
        return PumpTarget(target, th % (2.0 * math.pi), loss)

    # ---- running ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the start: no stroke yet, not handed over."""
        self._done = False
        self.abandoned = ""
        """Why the strategy gave up and left the start-up to the law ('' while it has not)."""
        self._measured_lead: float | None = None
        self._destination: Side | None = None
        self._kind = PUMP
        self._launching = False
        self._sign = 0.0
        self._height = 0.0
        self._settle_strokes = 0
        self._force = 0.0
        self._x_last: float | None = None
        self._t_last = math.nan
        self._t_first: float | None = None
        self.actuator_lead = self.config.actuator_lead
        """Lead in use [s]: the initial value, then the latest measured one."""
        self._deficit = 0.0  # Σ (u − F_applied) dt over the current launch [N s]
        self._step_size = 0.0  # u − F₀: the command step at the launch start [N]
        self._launch_time = 0.0  # length of the current launch so far [s]
        self._correction = {side: 0.0 for side in Side}
        self.loss_scale = 1.0
        """Measured damper loss over the model's (from the pump strokes)."""
        self.pump = dict(self._nominal_pump)
        """Pump targets per (side, branch) for the current :attr:`loss_scale`."""
        self._pump_prediction: tuple[float, float] | None = None
        self._settle_heights: dict[float, float] = {}
        self._handover_heights: PulseHeights | None = None
        self.strokes: list[tuple[float, str, Side, float]] = []
        """(time, kind, destination, launch height [N]) of every stroke started."""
        self.arrivals: list[tuple[float, Side, float]] = []
        """(time, dead centre, energy error E − E_pass [J]) at every rotating turning point."""

    @property
    def done(self) -> bool:
        """True once the closed-loop law has taken over."""
        return self._done

    @property
    def kind(self) -> str:
        """Kind of the current stroke: 'pump', 'pass' or 'settle'."""
        return self._kind

    @property
    def phase(self) -> Phase:
        """Profile phase of the force being held."""
        if self._force > 0.0:
            return Phase.LAUNCH_POSITIVE
        if self._force < 0.0:
            return Phase.LAUNCH_NEGATIVE
        return Phase.WAIT

    @property
    def handover_heights(self) -> PulseHeights:
        """Pulse heights for the law at the hand-over [N] (valid once :attr:`done`, unless
        :attr:`abandoned`)."""
        if self._handover_heights is None:
            raise RuntimeError("the start-up has not handed over yet")
        return self._handover_heights

    def energy(self, sample: Sample) -> float:
        """Mechanical energy T + V of the sample by the model [J] (Eq. 1)."""
        return float(dyn.energy(sample.theta, sample.theta_dot, self.model))

    def step(self, sample: Sample, tp: TurningPoint | None, rotating: bool) -> float | None:
        """The force to hold after ``sample`` [N], or None: hand over to the law at ``tp``.

        :param sample: the current sample.
        :param tp: the turning point this sample confirmed, if any.
        :param rotating: whether the crank rotates continuously.
        """
        if self._t_first is None:
            self._t_first = sample.t
        if sample.t - self._t_first < self.config.start_delay:
            return 0.0
        if self._x_last is not None and self._launching:
            dt = sample.t - self._t_last
            self._launch_time += dt
            # sample.force: what the actuator applied over the step that just ended.
            self._deficit += (self._force - sample.force) * dt
        self._x_last = sample.x_p
        self._t_last = sample.t
        energy = self.energy(sample)
        if tp is not None:
            if self._launching:
                self._measure_lead()  # the last launch lasted the whole stroke
                if self.abandoned:
                    return None
            if self._kind == PUMP and self._pump_prediction is not None and not rotating:
                self._learn_loss(energy)
            self._pump_prediction = None
            if rotating:
                error = energy - self.pass_energy[tp.side]
                self.arrivals.append((sample.t, tp.side, error))
                if self._kind == SETTLE and self._destination is tp.side:
                    # Integral action on the energy at arrival: what this dead centre got too
                    # much or too little is asked for less or more next time (model and lag
                    # errors). Half the error per stroke: a model error couples the two dead
                    # centres (the start energy of one stroke is the arrival of the last), and
                    # the full error (deadbeat) then rings.
                    self._correction[tp.side] -= SETTLE_GAIN * error
                if self._settle_strokes >= self.config.handover:
                    self._hand_over()
                    self._force = 0.0
                    return None
            self._start_stroke(sample, tp, energy, rotating)
        if self._launching and self._launch_complete(sample, energy):
            self._launching = False
            self._measure_lead()
            if self.abandoned:
                return None
            if self._kind == PUMP:
                dest = self._destination
                assert dest is not None
                target = self.pump[(dest, self.pass_loss[dest].branch(sample.theta))]
                still = self.actuator_lead * abs(sample.force * sample.v_p)
                self._pump_prediction = (energy + still, target.loss(sample.theta))
        self._force = self._sign * self._height if self._launching else 0.0
        return self._force

    def _start_stroke(
        self, sample: Sample, tp: TurningPoint, energy: float, rotating: bool
    ) -> None:
        dest = _other(tp.side)
        self._destination = dest
        self._sign = 1.0 if dest is Side.TDC else -1.0
        self._height = self.config.force
        if rotating:
            self._kind = SETTLE
            self._height = self._settle_height(sample, dest, energy)
            self._settle_heights[self._sign] = self._height
            self._settle_strokes += 1
        elif self.can_pass(dest, sample.theta, energy, sample.x_p):
            self._kind = PASS
        else:
            self._kind = PUMP
        self._launching = self._height > 0.0
        self._deficit = 0.0
        self._launch_time = 0.0
        # The applied force now: the start of the response to this launch's step.
        self._step_size = self._sign * self._height - sample.force
        self.strokes.append((sample.t, self._kind, dest, self._height))

    def _settle_height(self, sample: Sample, dest: Side, energy: float) -> float:
        """Height of a launch from here to mid-stroke that brings E_pass to ``dest`` [N].

        Work needed: E_pass − E + D (the damper's loss to the dead centre) + the correction
        learnt at earlier arrivals; it is done over |x_mid − x_p| plus the distance the piston
        covers while the actuator lags behind the switch-off (lead · v_p at mid-stroke, where
        dx_p/dθ = −r and the crank speed follows from the energy).
        """
        work = (
            self.pass_energy[dest]
            - energy
            + self.loss_scale * self.pass_loss[dest](sample.theta)
            + self._correction[dest]
        )
        mid = 0.5 * math.pi
        kinetic = max(0.0, energy - float(dyn.potential_energy(mid, self.model)))
        v_mid = self.model.r * math.sqrt(2.0 * kinetic / float(dyn.mass(mid, self.model)))
        distance = abs(self.x_mid - sample.x_p) + self.actuator_lead * v_mid
        return min(self.config.force, max(0.0, work / distance))

    def _learn_loss(self, energy: float) -> None:
        """Scale the model's damper loss by what the pump stroke that just ended lost.

        The coast from the switch-off to the turning point lost E_switch − E_tp; the model said
        D. Their ratio corrects every later loss (a damper C off by a factor, mostly); the pump
        targets are recomputed when it changed by more than 5 %.
        """
        assert self._pump_prediction is not None
        e_switch, predicted = self._pump_prediction
        if predicted < 1e-3:  # too short a coast to tell
            return
        scale = min(4.0, max(0.25, (e_switch - energy) / predicted))
        if abs(scale - self.loss_scale) > 0.05 * self.loss_scale:
            self.loss_scale = scale
            self.pump = {(s, b): self._pump_target(s, b) for s in Side for b in (1, -1)}

    def _measure_lead(self) -> None:
        """Take the lead from the launch that just ended, if its response had settled.

        Only the launches before rotation count: they are the ones whose energy must be placed
        to a few millijoules (the settling launches are the law's profile, as tolerant of a
        late switch as the law itself, and too short to measure a lead).
        """
        if self._step_size == 0.0 or self._kind == SETTLE:
            return
        lead = self._deficit / self._step_size
        if not self.config.estimate_lead:
            return
        if lead > self.config.max_lead:
            # An unsettled response only underestimates: the lead is at least this long. The
            # energy error of a switch-off is ≈ F v_p × (the lead's uncertainty), and the window
            # is ±6 mJ: with tens of ms of command latency no stroke can be placed in it.
            limit = self.config.max_lead
            self._abandon(f"actuator lead {1e3 * lead:.1f} ms > {1e3 * limit:.1f} ms")
            return
        # Settled: 0.63 of a step is reached after τ + d; after 6 (τ + d) the rest is < 0.3 %.
        if lead >= 0.0 and self._launch_time >= max(0.01, 6.0 * lead):
            previous = self._measured_lead
            if previous is not None and abs(lead - previous) > max(2e-3, 0.5 * previous):
                self._abandon(
                    f"actuator lead varies: {1e3 * previous:.1f} ms, then {1e3 * lead:.1f} ms"
                )
                return
            self._measured_lead = lead
            self.actuator_lead = lead

    def _launch_complete(self, sample: Sample, energy: float) -> bool:
        dest = self._destination
        assert dest is not None
        if self._kind == SETTLE:
            # The act-and-wait profile: launch until mid-stroke (as ActAndWaitProfile).
            if self._sign > 0.0:
                return sample.x_p >= self.x_mid
            return sample.x_p <= self.x_mid
        # Work the actuator still does after a switch-off (lag, delay): ≈ F_applied v_p τ.
        still = self.actuator_lead * abs(sample.force * sample.v_p)
        if self._kind == PASS:
            loss = self.loss_scale * self.pass_loss[dest](sample.theta)
            return energy - loss + still >= self.pass_energy[dest]
        target = self.pump[(dest, self.pass_loss[dest].branch(sample.theta))]
        return energy - self.loss_scale * target.loss(sample.theta) + still >= target.energy

    def _abandon(self, reason: str) -> None:
        """Leave the start-up to the law (its loop 1): the actuator's timing is not good enough."""
        self.abandoned = reason
        self._done = True
        self._launching = False
        self._sign = 0.0
        self._force = 0.0

    def _hand_over(self) -> None:
        self._handover_heights = PulseHeights(
            positive=self._settle_heights.get(1.0, 0.0),
            negative=-self._settle_heights.get(-1.0, 0.0),
        )
        self._done = True
        self._launching = False
        self._sign = 0.0
