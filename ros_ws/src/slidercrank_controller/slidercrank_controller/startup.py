"""Energy shaping against the separatrix: a start-up without the nominal rod load (issue 8).

Why the paper's start-up transmits k r once. Both laws of :mod:`.laws` raise the pulses a little
per turning point (loop 1) until the crank rotates, so the oscillation creeps up to the
separatrix, the energy level V_dc = V(0) = V(π) = ½ k r² = 0.1856 J of the dead centres. Two
bands of mechanical energy E = ½ M(θ) θ̇² + V(θ) (Eq. 1) are then crossed slowly, and in both
the pin carries close to k r = 16.8 N (Table 1 numbers, this model, F = 0):

* *below* V_dc the crank turns back close to a dead centre with θ̇ = 0. There the piston cannot
  accelerate (dx_p/dθ → 0) and the pin holds the spring: at a turning point 10° from TDC
  (0.0044 J below V_dc) |R| = 12.2 N, at 15° (0.011 J below) 9.1 N, at 20° (0.021 J below)
  6.8 N, at 30° (0.047 J below) 4.2 N;
* *above* V_dc the crank passes the dead centre slowly. There v_p = 0 and
  R_x = k x_p − F + m_p x_p″ θ̇², with x_p″ = −r(1 + r/l) at TDC and +r(1 − r/l) at BDC, so
  |R| < 8 N needs θ̇ > 21.7 rad/s at TDC and > 25.9 rad/s at BDC (F = 0), i.e. a kinetic
  energy ½ M(0) θ̇² of at least 7.3 mJ / 10.5 mJ above V_dc (M(0) = M(π) = 3.12e-5 kg m²).
  The load is smallest (the spring is carried by the piston's inertia alone, s = 0 in
  :func:`.laws.signed_axial_load`) at 30.0 rad/s (14.0 mJ) and 35.7 rad/s (19.9 mJ).

So below 8 N the energy must *jump* the band [V_dc − 0.011 J, V_dc + 0.0105 J] (about 22 mJ)
within one stroke, and land at the dead centre a further ≈ 10 mJ up, at the resonance speed.
The actuator can carry part of the load at a dead centre too, but only |F| ≤ 3 N of the 16.8 N;
the inertia term is the only way to the rest, which is why the passage must be fast.

What one stroke can give. A launch of height F over the stroke from a turning point at x_tp to
the far dead centre does F (r + |x_tp|) of work, minus the damper's C ∫ v_p dx (≈ 0.02 J per
half stroke at the resonance speed). The paper's profile ends each launch at mid-stroke
(x_mid = −1.94 mm), which halves that: with 3 N it cannot lift a turning point that is safely
below the band (20° from TDC, 6.8 N) over it. Letting the launch run until an *energy target* is
reached (the launch/wait split as the control variable) gives up to 3 N · 42 mm = 0.127 J per
stroke, several times the jump. Pulse heights stay at one value, the launch still starts at a
turning point and ends before the next: it is an act-and-wait profile whose switch-off point is
computed from the measured state.

The strategy (:class:`EnergyStartup`), one stroke at a time, from each turning point:

1. *Pass* stroke, when this stroke can reach the far dead centre with the target energy
   E_pass = V_dc + ½ M θ̇*² (θ̇* the speed at which the signed dead-centre load is
   ``arrival_load``, 0: resonance) and ``pass_margin`` to spare:
   F (r + |x_tp|) − D ≥ E_pass + margin − E_tp. The launch ends as soon as the energy *predicted
   on arrival*, E − D(θ) (D: the damper's loss coasting from θ to the dead centre, tabulated
   from the model at start), reaches E_pass. Once the crank rotates every stroke is a pass
   stroke.
2. Otherwise a *pump* stroke: the launch ends when the predicted energy at the coming turning
   point reaches E_pump, the *lowest* turning-point energy from which the next stroke can still
   pass (plus ``pump_margin``), computed at start by scanning the turning angles. That is as far
   below the band as the actuator allows, so the last turning point before rotation, where the
   start-up peak occurs, carries as little load as possible: the achievable start-up peak is set
   by F_max (see ``scripts/compare_strategies.py --force-scan``).
3. After ``handover`` rotating turning points the controller hands over to its closed-loop law
   (the paper's act-and-wait profile again) with pulse heights that do the same work as the last
   launches did, W / (x_mid + r) and −W / (r − x_mid), so the change is bumpless.

The model (masses, inertias, k, C, g) is the controller's own copy of Table 1
(``model_*`` parameters): the energy needs it, the measurement gives θ, θ̇ only. An actuator lag
τ keeps supplying ≈ F v_p τ after the switch-off; ``actuator_lead`` [s] subtracts it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from slidercrank_controller.act_and_wait import Phase, PulseHeights
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_plant import dynamics as dyn
from slidercrank_plant import kinematics as kin
from slidercrank_plant.params import PlantParams
from slidercrank_plant.rod_load import rod_load
from slidercrank_plant.sample import Sample

#: Crank angle of each dead centre [rad].
DEAD_CENTRE_ANGLE = {Side.TDC: 0.0, Side.BDC: math.pi}

#: Stroke kinds of :class:`EnergyStartup`.
PUMP = "pump"
PASS = "pass"


def _other(side: Side) -> Side:
    return Side.BDC if side is Side.TDC else Side.TDC


def _wrap(angle: float) -> float:
    """Angle wrapped into [−π, π) [rad]."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


class CoastLoss:
    """Damper loss D(θ) [J] coasting (F = 0) from θ to a destination with a given end energy.

    The destination is a dead centre (``to_turning_point=False``: arrive there with energy
    ``end_energy``) or the turning angle where V(θ) = ``end_energy`` on the way to it. The crank
    reaches the destination along the half-turn it is on, so the table is kept per branch:
    θ = θ_d + b u, b = ±1, u ∈ [0, π]. Integrated backwards from the destination,

        dD/du = C (dx_p/dθ)² |θ̇|,   ½ M(θ) θ̇² = end_energy + D − V(θ)     (Eq. 1, A.8)

    on a grid of ``points`` angles. D is small next to E (≤ 0.04 J), so the coarse explicit
    integration is accurate to well under a millijoule.
    """

    def __init__(
        self,
        model: PlantParams,
        destination: Side,
        end_energy: float,
        *,
        to_turning_point: bool,
        points: int = 721,
    ) -> None:
        self.destination = destination
        self.end_energy = end_energy
        theta_d = DEAD_CENTRE_ANGLE[destination]
        self._theta_d = theta_d
        self._u = np.linspace(0.0, math.pi, points)
        self._loss: dict[int, np.ndarray] = {}
        for b in (1, -1):
            th = theta_d + b * self._u
            mid = theta_d + b * 0.5 * (self._u[1:] + self._u[:-1])
            v_mid = dyn.potential_energy(mid, model)
            m_mid = dyn.mass(mid, model)
            x1_mid = kin.dx_p_dtheta(mid, model)
            du = np.diff(self._u)
            loss = np.zeros(points)
            if to_turning_point:
                below = np.flatnonzero(dyn.potential_energy(th, model) <= end_energy)
                start = int(below[0]) if below.size else points
            else:
                start = 0
            d = 0.0
            for i in range(start, points - 1):
                # Kinetic energy half a grid step further out; <= 0 only next to the turning
                # angle (the coast starts from rest there) or beyond reach: no loss added.
                kinetic = end_energy + d - float(v_mid[i])
                if kinetic > 0.0:
                    w = math.sqrt(2.0 * kinetic / float(m_mid[i]))
                    d += model.c * float(x1_mid[i]) ** 2 * w * float(du[i])
                loss[i + 1] = d
            self._loss[b] = loss

    def __call__(self, theta: float) -> float:
        """D [J] from ``theta`` [rad, unwrapped] to the destination along the current branch."""
        d = _wrap(theta - self._theta_d)
        b = 1 if d >= 0.0 else -1
        return float(np.interp(abs(d), self._u, self._loss[b]))

    def branch(self, theta: float) -> int:
        """Branch sign b of ``theta`` relative to the destination (see the class docstring)."""
        return 1 if _wrap(theta - self._theta_d) >= 0.0 else -1


def dead_centre_speed(model: PlantParams, side: Side, signed_load: float) -> float:
    """Crank speed |θ̇| [rad/s] at which the signed axial load at a dead centre is ``signed_load``.

    s = +R_x at TDC, −R_x at BDC (:func:`.laws.signed_axial_load`) with F = 0; s = k r at rest
    and falls with θ̇² (the piston's inertia takes over the spring), so the root is unique.

    :raises ValueError: ``signed_load`` is not below the load at rest.
    """
    theta = DEAD_CENTRE_ANGLE[side]
    sign = 1.0 if side is Side.TDC else -1.0

    def s(w: float) -> float:
        thdd = float(dyn.acceleration(theta, w, 0.0, model))
        return sign * float(rod_load(theta, w, thdd, 0.0, model)[0]) - signed_load

    if not s(0.0) > 0.0:
        raise ValueError(
            f"signed arrival load {signed_load!r} N must be below the load at rest "
            f"{s(0.0) + signed_load:.3f} N at the {side.name}"
        )
    hi = 10.0
    while s(hi) > 0.0:
        hi *= 2.0
        if hi > 1e5:
            raise ValueError(f"no crank speed gives the signed load {signed_load!r} N")
    return float(brentq(s, 0.0, hi, xtol=1e-12))


@dataclass(frozen=True, slots=True)
class PumpTarget:
    """End energy of the pump strokes towards one side, on one branch of the crank."""

    energy: float
    """Energy at the turning point the pump stroke aims for [J]."""
    turning_angle: float
    """Crank angle of that turning point [rad] (in [0, 2π))."""
    loss: CoastLoss
    """Damper loss to that turning point."""


class EnergyStartup:
    """The start-up strategy of the module docstring, fed one sample at a time.

    :param model: the controller's model of the mechanism.
    :param force: launch height [N] (> 0, the actuator's limit for this strategy).
    :param arrival_load: signed axial load aimed for at the dead centres [N] (0: resonance).
    :param pass_margin: a stroke passes only if it could deliver this much more energy [J].
    :param pump_margin: pump strokes aim this far above the lowest energy that can pass [J].
    :param actuator_lead: time constant of the work the actuator still does after a switch-off
        (lag + delay) [s]; 0 for an ideal actuator.
    :param handover: rotating turning points before the closed-loop law takes over (>= 1).
    :param x_mid: mid-stroke position where the law's launches end [m].
    """

    def __init__(
        self,
        model: PlantParams,
        force: float,
        arrival_load: float,
        pass_margin: float,
        pump_margin: float,
        actuator_lead: float,
        handover: int,
        x_mid: float,
    ) -> None:
        if not (force > 0.0 and math.isfinite(force)):
            raise ValueError(f"launch force {force!r} N must be positive and finite")
        if handover < 1:
            raise ValueError(f"handover = {handover!r} turning points must be >= 1")
        self.model = model
        self.force = force
        self.pass_margin = pass_margin
        self.pump_margin = pump_margin
        self.actuator_lead = actuator_lead
        self.handover = handover
        self.x_mid = x_mid
        self.dead_centre_energy = float(dyn.potential_energy(0.0, model))
        #: Target crank speed [rad/s] and energy [J] on arrival at each dead centre.
        self.arrival_speed = {s: dead_centre_speed(model, s, arrival_load) for s in Side}
        self.pass_energy = {
            s: float(dyn.energy(DEAD_CENTRE_ANGLE[s], self.arrival_speed[s], model)) for s in Side
        }
        self.pass_loss = {
            s: CoastLoss(model, s, self.pass_energy[s], to_turning_point=False) for s in Side
        }
        self.pump = {(s, b): self._pump_target(s, b) for s in Side for b in (1, -1)}
        self.reset()

    # ---- set-up -------------------------------------------------------------------------------

    def best_arrival(self, destination: Side, theta: float, energy: float, x_p: float) -> float:
        """Most energy a full launch from (θ, x_p, E) can bring to ``destination``'s dead centre.

        E + F |x_dc − x_p| − D(θ) [J]; D is the loss of a coast at the target energy, an upper
        bound for a stroke that starts from rest, so the estimate errs on the safe side.
        """
        x_dc = self.model.r if destination is Side.TDC else -self.model.r
        return energy + self.force * abs(x_dc - x_p) - self.pass_loss[destination](theta)

    def can_pass(self, destination: Side, theta: float, energy: float, x_p: float) -> bool:
        """Whether a stroke from here reaches ``destination`` with the target energy + margin."""
        need = self.pass_energy[destination] + self.pass_margin
        return self.best_arrival(destination, theta, energy, x_p) >= need

    def _pump_target(self, side: Side, branch: int) -> PumpTarget:
        """Lowest turning-point energy on ``side`` (branch ``branch``) that can still pass next.

        Turning angles are scanned from the dead centre outwards (u = 0.1° … 90°); the energy
        there is V(θ) (θ̇ = 0), the next stroke goes to the other side.
        """
        theta_s = DEAD_CENTRE_ANGLE[side]
        nxt = _other(side)
        best_u = None
        for u in np.linspace(math.radians(0.1), 0.5 * math.pi, 900):
            th = theta_s + branch * float(u)
            e = float(dyn.potential_energy(th, self.model))
            x = float(kin.x_p(th, self.model))
            if self.can_pass(nxt, th, e, x):
                best_u = float(u)
            else:
                break
        if best_u is None:
            raise ValueError(
                f"a launch of {self.force!r} N cannot carry the crank over the "
                f"{nxt.name} dead centre from any turning point (more force needed)"
            )
        th = theta_s + branch * best_u
        energy = float(dyn.potential_energy(th, self.model)) + self.pump_margin
        loss = CoastLoss(self.model, side, energy, to_turning_point=True)
        return PumpTarget(energy, th % (2.0 * math.pi), loss)

    # ---- running ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Back to the start: no stroke yet, not handed over."""
        self._done = False
        self._destination: Side | None = None
        self._kind = PUMP
        self._launching = False
        self._sign = 0.0
        self._rotating_tps = 0
        self._force = 0.0
        self._x_last: float | None = None
        self._work = 0.0
        self._works: dict[float, list[float]] = {1.0: [], -1.0: []}
        self._handover_heights: PulseHeights | None = None
        self.strokes: list[tuple[float, str, Side]] = []
        """(time, kind, destination) of every stroke started."""

    @property
    def done(self) -> bool:
        """True once the closed-loop law has taken over."""
        return self._done

    @property
    def kind(self) -> str:
        """Kind of the current stroke: 'pump' or 'pass'."""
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
        """Pulse heights for the law at the hand-over [N] (valid once :attr:`done`)."""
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
        if self._x_last is not None:
            self._work += self._force * (sample.x_p - self._x_last)
        self._x_last = sample.x_p
        energy = self.energy(sample)
        if tp is not None:
            if self._sign != 0.0:
                self._works[self._sign].append(self._work)
            self._work = 0.0
            if rotating:
                self._rotating_tps += 1
                if self._rotating_tps >= self.handover:
                    self._hand_over()
                    self._force = 0.0
                    return None
            self._start_stroke(sample, tp, energy, rotating)
        if self._launching and self._launch_complete(sample, energy):
            self._launching = False
        self._force = self._sign * self.force if self._launching else 0.0
        return self._force

    def _start_stroke(
        self, sample: Sample, tp: TurningPoint, energy: float, rotating: bool
    ) -> None:
        dest = _other(tp.side)
        self._destination = dest
        self._sign = 1.0 if dest is Side.TDC else -1.0
        if rotating or self.can_pass(dest, sample.theta, energy, sample.x_p):
            self._kind = PASS
        else:
            self._kind = PUMP
        self._launching = True
        self.strokes.append((sample.t, self._kind, dest))

    def _launch_complete(self, sample: Sample, energy: float) -> bool:
        dest = self._destination
        assert dest is not None
        # Work the actuator still does after a switch-off (lag, delay): ≈ F_applied v_p τ.
        still = self.actuator_lead * abs(sample.force * sample.v_p)
        if self._kind == PASS:
            loss = self.pass_loss[dest]
            return energy - loss(sample.theta) + still >= self.pass_energy[dest]
        target = self.pump[(dest, self.pass_loss[dest].branch(sample.theta))]
        return energy - target.loss(sample.theta) + still >= target.energy

    def _hand_over(self) -> None:
        r = self.model.r

        def mean_last(values: list[float]) -> float:
            tail = values[-2:]
            return sum(tail) / len(tail) if tail else 0.0

        positive = max(0.0, mean_last(self._works[1.0])) / (self.x_mid + r)
        negative = max(0.0, mean_last(self._works[-1.0])) / (r - self.x_mid)
        self._handover_heights = PulseHeights(positive=positive, negative=-negative)
        self._done = True
        self._launching = False
        self._sign = 0.0
