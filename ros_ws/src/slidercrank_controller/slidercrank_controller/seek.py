"""Law ``seek``: find the lowest measured cycle peak, then hold it (issue 27).

The ``resonance`` law (:mod:`.laws`) settles the signed dead-centre load s at a model-based
reference (0: the dead centres passed on inertia alone); the cycle peak, the largest |R| over a
cycle, is lowest elsewhere: it occurs just after the top dead centre, when the negative launch
pushes the piston while dx_p/dθ is still small, so a crank slightly faster than resonance
(s < 0, the inertia taking part of the pulse) lowers it. Where exactly depends on the mechanism,
so this law finds it from the measurement:

* the inner loop is the ``resonance`` law with its gains (loop 1 until rotation, loop 2 after),
  its reference s_ref = ŝ ± a moved by a square-wave dither, + − − + (:data:`DITHER_SEQUENCE`),
  switched every ``half_period`` cycles; the cost J of a cycle is its measured peak plus
  ``turning_point_weight`` × its larger turning-point load, averaged over each half period
  after ``settle`` cycles (the inner loop's common mode settles in ≈ 3 cycles). The search
  starts once the inner loop has settled (mean |s − ŝ| < ``settled_load``);
* after each full period, g = (J₊ − J₋) / 2a and ŝ ← ŝ − clip(γ g, ±max_step · a / a₀): near
  the minimum J ≈ J* + ½ κ (s − s*)² with κ ≈ 0.7 N/N², so γ ≈ 1/κ is a Newton step;
* the inner loop's differential mode (one pulse against the other, ≈ 50 cycles in the
  ``resonance`` law) is settled directly: once per cycle F+ rises and |F−| falls by
  ``differential_gain`` × (s_TDC − s_BDC). Without it the ``law`` start-up's search began, and
  the reference was held, with the two dead centres still apart, and the search's first
  gradients measured that transient;
* the dither decays, a ← ``decay`` · a per period from a₀ = ``dither``; once it is below
  ``dither_off`` it is switched off and ŝ is held: the law then *is* the ``resonance`` law at
  the found reference, without any search cost left.

What makes holding the optimum possible is the profile's exact switch-off
(``exact_switch_off``, :class:`~.act_and_wait.ActAndWaitProfile`): a launch ended at the first
sample past mid-stroke does up to F v_p dt ≈ 1 mJ of extra work, different in every cycle, which
is ±0.5 N of dead-centre load and 0.3–0.7 N between the mean and the max cycle peak even with
fixed pulses; ended between samples the jitter nearly vanishes. If rotation is lost the search
restarts from the held ŝ with the dither at its last amplitude (no dither once held).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from slidercrank_controller import dither as search
from slidercrank_controller.act_and_wait import PulseHeights
from slidercrank_controller.laws import LawStep, ResonanceLaw, signed_axial_load
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import check_fields, field_meta

#: Dither signs over one period, each held for ``half_period`` cycles: + − − + cancels a linear
#: drift of the cost (the inner loop's slow differential mode, ≈ 50 cycles) from the gradient.
DITHER_SEQUENCE: tuple[float, ...] = (1.0, -1.0, -1.0, 1.0)


@dataclass(frozen=True, slots=True)
class SeekConfig:
    """Configuration of law ``seek`` (parameters ``seek.<name>``), validated at construction;
    its inner loop is law ``resonance`` with the ``resonance.*`` gains."""

    initial_reference: float = search.search_field(
        "seek", "initial_reference", -0.5, read_only=True
    )
    turning_point_weight: float = field(
        default=0.6,
        metadata=field_meta(
            "law 'seek': weight of the cycle's larger turning-point load in the cost (cost = "
            "cycle peak + weight × that load; 0: the cycle peak alone)",
            "",
            0.0,
            100.0,
            read_only=False,
        ),
    )
    dither: float = search.search_field("seek", "dither", 0.5, read_only=True)
    decay: float = field(
        default=0.5,
        metadata=field_meta(
            "law 'seek': dither amplitude factor per dither period",
            "",
            0.0,
            1.0,
            min_inclusive=False,
        ),
    )
    dither_off: float = field(
        default=0.1,
        metadata=field_meta(
            "law 'seek': below this amplitude the dither stops and the reference is held",
            "N",
            0.0,
            100.0,
        ),
    )
    settled_load: float = field(
        default=1.0,
        metadata=field_meta(
            "law 'seek': the search starts (and restarts after a loss of rotation) once the "
            "inner loop's mean |s − s_ref| over a half period is below this",
            "N",
            0.0,
            1000.0,
            min_inclusive=False,
            read_only=False,
        ),
    )
    differential_gain: float = field(
        default=0.005,
        metadata=field_meta(
            "law 'seek': once per cycle (at the TDC side) F+ rises and |F−| falls by this × "
            "(s_TDC − s_BDC): the inner loop's slow differential mode settled directly",
            "",
            0.0,
            1.0,
            read_only=False,
        ),
    )
    half_period: int = search.search_field("seek", "half_period", 6, read_only=True)
    settle: int = search.search_field("seek", "settle", 3, read_only=True)
    gain: float = search.search_field("seek", "gain", 1.5)
    max_step: float = search.search_field("seek", "max_step", 0.5)
    reference_min: float = search.search_field("seek", "reference_min", -5.0)
    reference_max: float = search.search_field("seek", "reference_max", 5.0)

    def __post_init__(self) -> None:
        check_fields(self)
        search.check_search(self)


@dataclass(frozen=True, slots=True)
class SeekPeriod:
    """One completed dither period of :class:`SeekLaw`."""

    t: float
    """Time of the turning point that completed it [s]."""
    estimate: float
    """Reference estimate ŝ during the period [N]."""
    amplitude: float
    """Dither amplitude a during the period [N]."""
    cost_plus: float
    """Mean cycle peak with ŝ + a [N]."""
    cost_minus: float
    """Mean cycle peak with ŝ − a [N]."""
    new_estimate: float
    """ŝ after the step [N]."""


class SeekLaw:
    """The ``resonance`` law with its reference found by a decaying-dither search, then held.

    :param inner: the inner ``resonance`` law (its ``reference_load`` is replaced online).
    :param config: dither, its decay, gain and the reference's range (:class:`SeekConfig`).
    """

    name = "seek"

    # state of the dither period in progress (set by _restart_period)
    _warm: bool
    _error: float
    _sign: float
    _quarter: int
    _costs: dict[float, list[float]]

    def __init__(self, inner: ResonanceLaw, config: SeekConfig) -> None:
        self.inner = inner
        self.config = config
        self._cost = search.CycleCost(config.turning_point_weight)
        self._step_cost = search.HalfPeriod(config)
        self.reset()

    def reset(self) -> None:
        """Back to the initial estimate and amplitude, no history."""
        self._estimate = self.config.initial_reference
        self._amplitude = self.config.dither
        self.history: list[SeekPeriod] = []
        """Every completed dither period, in order."""
        self._last_s: dict[Side, float] = {}
        self._restart_period()

    def take_state_from(self, other: SeekLaw) -> None:
        """Continue where ``other`` was (new gains, same estimate, amplitude and period)."""
        self._estimate = search.clip_reference(self.config, other._estimate)
        self._amplitude = other._amplitude
        self.history = other.history
        self._last_s = dict(other._last_s)
        self._warm, self._sign, self._error = other._warm, other._sign, other._error
        self._step_cost.copy_from(other._step_cost)
        self._quarter = other._quarter
        self._costs = {k: list(v) for k, v in other._costs.items()}
        self._cost.copy_from(other._cost)

    def _restart_period(self) -> None:
        self._warm = True  # not measured until the inner loop has settled
        self._error = 0.0
        self._quarter = 0
        self._sign = DITHER_SEQUENCE[0]
        self._step_cost.reset()
        self._costs = {1.0: [], -1.0: []}
        self._cost.reset()

    @property
    def estimate(self) -> float:
        """Current estimate ŝ of the best reference [N]."""
        return self._estimate

    @property
    def amplitude(self) -> float:
        """Current dither amplitude a [N] (0: held)."""
        return self._amplitude

    @property
    def holding(self) -> bool:
        """True once the dither is off and the reference is held."""
        return self._amplitude == 0.0

    @property
    def reference(self) -> float:
        """Reference the inner law uses now: ŝ ± a while searching, ŝ warming up or holding."""
        if self._warm or self.holding:
            return self._estimate
        return search.clip_reference(self.config, self._estimate + self._sign * self._amplitude)

    def observe(self, sample: Sample) -> None:
        """Feed every sample (the cycle peak needs the load between the turning points)."""
        self._cost.observe(sample)

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """Dither bookkeeping, then the inner law with the current reference."""
        if not rotating:
            self._restart_period()
        elif not self.holding:
            self._measure(tp)
        c = self.inner.config
        law = replace(self.inner, config=replace(c, reference_load=self.reference))
        step = law.update(heights, tp, rotating)
        s = signed_axial_load(tp)
        if not rotating:
            self._last_s.clear()
            return step
        other = self._last_s.get(Side.BDC)
        self._last_s[tp.side] = s
        gain = self.config.differential_gain
        if gain == 0.0 or tp.side is not Side.TDC or other is None:
            return step
        # One pulse up, the other down by u: ds/du ≈ (−16, +4) N/N (the law module's matrix),
        # so s_TDC − s_BDC contracts by 1 − 20 × gain per cycle; the sum, the energy of a cycle
        # and so the frequency, stays.
        u = max(-c.max_step, min(c.max_step, gain * (s - other)))
        return replace(
            step,
            heights=self.inner.limits.add(step.heights, u, -u),
            load_term_positive=step.load_term_positive + u,
            load_term_negative=step.load_term_negative - u,
        )

    def _measure(self, tp: TurningPoint) -> None:
        cost = self._cost.at(tp)
        if self._warm:
            self._error += abs(signed_axial_load(tp) - self._estimate)
        if not self._step_cost.add(cost):
            return
        if self._warm:
            # Searching starts once the inner loop has settled at the estimate: a cost measured
            # during the start-up transient says nothing about the reference.
            self._warm = self._error / self._step_cost.turning_points >= self.config.settled_load
            self._error = 0.0
        else:
            mean = self._step_cost.mean()
            if mean is not None:
                self._costs[self._sign].append(mean)
            self._quarter += 1
            if self._quarter == len(DITHER_SEQUENCE):
                self._quarter = 0
                if self._costs[1.0] and self._costs[-1.0]:
                    self._step(tp.t)
                self._costs = {1.0: [], -1.0: []}
            self._sign = DITHER_SEQUENCE[self._quarter]
        self._step_cost.reset()

    def _step(self, t: float) -> None:
        cfg, a = self.config, self._amplitude
        j_plus = sum(self._costs[1.0]) / len(self._costs[1.0])
        j_minus = sum(self._costs[-1.0]) / len(self._costs[-1.0])
        new = search.clip_reference(
            cfg, self._estimate + search.gradient_step(cfg, a, j_plus, j_minus)[1]
        )
        self.history.append(SeekPeriod(t, self._estimate, a, j_plus, j_minus, new))
        self._estimate = new
        a *= cfg.decay
        self._amplitude = a if a >= cfg.dither_off else 0.0
