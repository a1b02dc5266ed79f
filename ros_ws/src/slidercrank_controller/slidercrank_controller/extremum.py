"""Extremum seeking on the measured rod load: the steady state at the lowest load, found online.

Law ``extremum`` (issue 8). The ``resonance`` law (:mod:`.laws`) settles at a *model-based*
set point: the signed dead-centre load s = k r − m_p |x_p″| θ̇² at its reference (0: the dead
centres passed on inertia alone). Whether that is where the measured rod load is lowest depends
on what the model leaves out (the rod's weight and tilt inertia, the load between the turning
points, a real rig's friction), and the cycle peak, the largest |R| over a whole cycle, is
lowest somewhere else: measured on this model with the reference held fixed (40 s from a spin,
last 10 s), the mean cycle peak is 2.5 N at s_ref = −1 N (5.18 Hz) against 2.8 N at s_ref = 0
(5.14 Hz), 3.9 N at −3 N (5.27 Hz) and 4.8 N at +3 N (5.00 Hz).

This law keeps the ``resonance`` law as the inner loop (its loop 1 until rotation, its loop 2
with the same gains) and moves the reference s_ref, one number that sets the speed at the dead
centres and so the frequency (s_ref is monotone in it: higher s_ref, slower crank), to where the
*measured* cost J is lowest:

* a square-wave dither s_ref = ŝ ± a, switched every ``half_period`` cycles;
* J averaged over each half period after ``settle`` cycles. The inner loop does not follow a
  reference step at once: s reaches a new reference within ≈ 1 s, with an overshoot, and
  wanders by ±0.7 N over a few seconds even at a fixed reference (the 1 ms quantisation of
  the launch instants). Hence the long half period (12 cycles, ≈ 2.3 s) and settle (5 cycles);
* after each full period the gradient estimate g = (J₊ − J₋) / 2a and the step
  ŝ ← ŝ − clip(γ g, ±max_step · a / a_max), ŝ clipped to its range;
* the dither adapts (as Rprop does its steps): two steps of the same sign (still travelling)
  grow a by 1.25 up to a_max = ``dither``, a sign change (straddling the optimum) shrinks it by
  0.7 down to ``dither_min``. The dither is what the search costs in steady state: near a
  minimum J ≈ J* + ½ κ (s − s*)², measured κ ≈ 0.65 N/N² for the cycle peak and ≈ 0.9 for the
  turning points, so a fixed a = 1 N would add 0.3–0.4 N; at 0.25 N it adds ≈ 0.03 N, and the
  step limit shrinking with a keeps the noise from walking ŝ away.

Far from the optimum |g| ≈ 0.5–1 and ŝ moves by max_step = 0.75 N per period (≈ 4.7 s): from
either side (ŝ = ±3 N, 5.0 / 5.27 Hz) it reaches the optimum in about 20 s. The first half
period after rotation begins (the hand-over transient) runs at ŝ and is not measured.

While the crank does not rotate there is no steady cost: the dither stops, the estimate is
kept and the period restarts (with a warm-up half) once rotation is back.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from slidercrank_controller.act_and_wait import PulseHeights
from slidercrank_controller.dither import (
    CycleCost,
    HalfPeriod,
    check_search,
    clip_reference,
    gradient_step,
    search_field,
)
from slidercrank_controller.laws import LawStep, ResonanceLaw
from slidercrank_controller.turning_points import TurningPoint
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import ParameterError, check_fields, field_meta

#: The cost names (``extremum.cost``).
COST_CYCLE_PEAK = "cycle_peak"
COST_TURNING_POINTS = "turning_points"
#: The costs the law can minimise, the default first.
EXTREMUM_COSTS: tuple[str, ...] = (COST_CYCLE_PEAK, COST_TURNING_POINTS)


@dataclass(frozen=True, slots=True)
class ExtremumConfig:
    """Configuration of law ``extremum`` (parameters ``extremum.<name>``), validated at
    construction; its inner loop is law ``resonance`` with the ``resonance.*`` gains."""

    cost: str = field(
        default=COST_CYCLE_PEAK,
        metadata=field_meta(
            "law 'extremum': the measured rod load it minimises: 'cycle_peak' (largest |R| of "
            "each cycle) or 'turning_points' (|R| at the turning points)",
            choices=EXTREMUM_COSTS,
        ),
    )
    initial_reference: float = search_field("extremum", "initial_reference", 0.0, read_only=True)
    dither: float = search_field("extremum", "dither", 1.0)
    dither_min: float = field(
        default=0.25,
        metadata=field_meta(
            "law 'extremum': smallest dither amplitude (once straddling the optimum)",
            "N",
            0.0,
            100.0,
            min_inclusive=False,
            read_only=False,
        ),
    )
    half_period: int = search_field("extremum", "half_period", 12)
    settle: int = search_field("extremum", "settle", 5)
    gain: float = search_field("extremum", "gain", 1.5)
    max_step: float = search_field("extremum", "max_step", 0.75)
    reference_min: float = search_field("extremum", "reference_min", -8.0)
    reference_max: float = search_field("extremum", "reference_max", 8.0)

    def __post_init__(self) -> None:
        check_fields(self)
        if self.dither_min > self.dither:
            raise ParameterError(
                f"parameter 'dither_min' = {self.dither_min!r} N is above the limit "
                f"'dither' = {self.dither!r} N"
            )
        check_search(self)


@dataclass(frozen=True, slots=True)
class DitherPeriod:
    """One completed dither period of :class:`ExtremumSeekingLaw`."""

    t: float
    """Time of the turning point that completed it [s]."""
    estimate: float
    """Reference estimate ŝ during the period [N]."""
    amplitude: float
    """Dither amplitude a during the period [N]."""
    cost_plus: float
    """Mean cost with ŝ + a [N]."""
    cost_minus: float
    """Mean cost with ŝ − a [N]."""
    gradient: float
    """(J₊ − J₋) / 2a [N/N]."""
    new_estimate: float
    """ŝ after the step [N]."""


class ExtremumSeekingLaw:
    """The ``resonance`` law with its reference found by extremum seeking (module docstring).

    :param inner: the inner ``resonance`` law (its ``reference_load`` is replaced online).
    :param config: cost, dither, gain and the reference's range (:class:`ExtremumConfig`).
    """

    name = "extremum"

    # state of the dither period in progress (set by _restart_period)
    _warm: bool
    _sign: float
    _costs: dict[float, float]

    def __init__(self, inner: ResonanceLaw, config: ExtremumConfig) -> None:
        self.inner = inner
        self.config = config
        self._cost = CycleCost(per_turning_point=config.cost == COST_TURNING_POINTS)
        self._step_cost = HalfPeriod(config)
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimate, no history."""
        self._estimate = self.config.initial_reference
        self._amplitude = self.config.dither
        self._last_change = 0.0
        self.history: list[DitherPeriod] = []
        """Every completed dither period, in order."""
        self._restart_period()

    def take_state_from(self, other: ExtremumSeekingLaw) -> None:
        """Continue where ``other`` was (new gains, same estimate and period in progress)."""
        self._estimate = clip_reference(self.config, other._estimate)
        self._amplitude = min(self.config.dither, max(self.config.dither_min, other._amplitude))
        self._last_change = other._last_change
        self._warm = other._warm
        self.history = other.history
        self._sign = other._sign
        self._step_cost.copy_from(other._step_cost)
        self._costs = dict(other._costs)
        self._cost.copy_from(other._cost)

    def _restart_period(self) -> None:
        self._warm = True  # the first half period after (re)start is not measured
        self._sign = 1.0
        self._step_cost.reset()
        self._costs = {}
        self._cost.reset()

    @property
    def estimate(self) -> float:
        """Current estimate ŝ of the best reference [N]."""
        return self._estimate

    @property
    def amplitude(self) -> float:
        """Current dither amplitude a [N]."""
        return self._amplitude

    @property
    def reference(self) -> float:
        """Reference the inner law uses now: ŝ ± a while rotating, ŝ while warming up [N]."""
        if self._warm:
            return self._estimate
        return clip_reference(self.config, self._estimate + self._sign * self._amplitude)

    def _inner_at(self, reference: float) -> ResonanceLaw:
        """The inner law with ``reference`` as its reference load."""
        return replace(self.inner, config=replace(self.inner.config, reference_load=reference))

    def observe(self, sample: Sample) -> None:
        """Feed every sample (the cycle peak needs the load between the turning points)."""
        self._cost.observe(sample)

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """Dither bookkeeping, then the inner law with the current reference."""
        if not rotating:
            self._restart_period()
            law = self._inner_at(self._estimate)
            return law.update(heights, tp, rotating)
        if self._step_cost.add(self._cost.at(tp)):
            if self._warm:
                self._warm = False
            else:
                mean = self._step_cost.mean()
                if mean is not None:
                    self._costs[self._sign] = mean
                if self._sign < 0.0 and len(self._costs) == 2:
                    self._step(tp.t)
                self._sign = -self._sign
            self._step_cost.reset()
        law = self._inner_at(self.reference)
        return law.update(heights, tp, rotating)

    def _step(self, t: float) -> None:
        a = self._amplitude
        j_plus, j_minus = self._costs[1.0], self._costs[-1.0]
        gradient, change = gradient_step(self.config, a, j_plus, j_minus)
        new = clip_reference(self.config, self._estimate + change)
        self.history.append(DitherPeriod(t, self._estimate, a, j_plus, j_minus, gradient, new))
        self._estimate = new
        self._costs = {}
        if change * self._last_change > 0.0:
            self._amplitude = min(self.config.dither, 1.25 * a)
        elif change * self._last_change < 0.0:
            self._amplitude = max(self.config.dither_min, 0.7 * a)
        self._last_change = change
