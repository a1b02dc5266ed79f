"""Pulse-height laws of the act-and-wait controller (paper section 2.2, Fig. 5).

At every turning point a law may change a pulse height. Loop 1, the position (transient)
controller, raises it from the position error against the dead centre (the piston stopping short
of -r or +r while the crank still oscillates); loop 2, the rod-load controller, acts on the rod
load measured at the turning point. Heights are handled as magnitudes here (the positive pulse
``+|F|``, the negative one ``-|F|``) and clipped to ``[pulse_min, pulse_max]``
(:class:`~.act_and_wait.PulseLimits`). Numbers quoted below are from this project's plant core
with Table 1 (see ``docs/controller.md`` for the runs).

``paper`` -- the law as printed
    At a turning point the pulse launched there (BDC side: the positive pulse, TDC side: the
    negative one: the error "determines the pulse height in the next cycle") becomes

        |F| <- |F| + k_position e - k_load (|R| - R_ref)

    with e >= 0 the shortfall against the dead centre, |R| the rod load magnitude there and R_ref
    the reference rod load. Both loops always act; loop 1 "dominates" through its higher gain
    while e > 0, loop 2 acts alone once e = 0 (rotation). The paper gives no gains; the defaults
    (3 N/m, 1e-4) reproduce its start-up (rotation, then a falling rod load).

    Why it stalls. Loop 2 assumes that a lower pulse gives a lower rod load. Once rotating, the
    turning-point load on the piston is exactly (v_p = 0 and x_p' = 0 at a dead centre)

        R_x = m_p x_p''(θ) θ̇² + k x_p,   x_p'' = -r (1 + r/l) at TDC, +r (1 - r/l) at BDC,

    so |R| is large when the crank is slow (the spring's k r is not balanced by inertia), falls
    to a minimum near the resonance (θ̇² ≈ k / (m_p (1 ± r/l)), 5.1 Hz here) and rises again
    beyond it: the V of the paper's Fig. 9. On the slow branch, where rotation begins, a smaller
    pulse means a slower crank and a *larger* |R|; there loop 2 is positive feedback. With an
    R_ref below the reachable minimum ("as low as possible") it carries the pulses over the
    minimum onto the slow branch, keeps lowering them as the load rises, and the crank stops
    passing its dead centres: it then oscillates with about the nominal k r load, loop 1 and
    loop 2 in a standoff. Two more failure modes show with other gains: a loop 2 strong enough
    to matter in steady state also balances loop 1 *below* the separatrix during start-up
    (k_position e = k_load (|R| - R_ref) at some e > 0: never rotates), and a pulse that first
    rotates on the slow branch is lowered until rotation is lost at once.

``resonance`` -- the default
    The same two loops, changed so that loop 2 has the right sign on both branches:

    1. Loop 2 uses the *signed* axial load s = +R_x at TDC, -R_x at BDC = k r - m_p |x_p''| θ̇²,
       the part of the spring load the crank has to supply because the piston arrives too slowly
       (s > 0 below the dead centre's resonance speed, s < 0 above it). s falls monotonically
       with the crank speed, so ``|F| <- |F| + k_load (s - s_ref)`` raises the pulse on the slow
       branch and lowers it on the fast one: an integral controller whose sign is right on both
       sides of the minimum, settling at s = s_ref (default 0: the dead centre is passed on
       inertia alone; what remains at the pin is the rod's weight and tilt, ~0.6 N).
    2. Each turning point adjusts the pulse that *drives the piston towards it*: the TDC-side
       error and load set the positive pulse (launched at BDC, it decides how fast the piston
       reaches TDC), the BDC-side ones the negative pulse. The two dead centres have different
       resonance speeds (the factor (1 + r/l)/(1 - r/l) = 1.42 in θ̇²) and the crank passes them at
       nearly the same speed unless the two pulses differ; with a pulse per dead centre both
       loads reach s_ref (here at about +0.88 N / -1.30 N), which the paper's common ratio
       (+1.02 / -1.1) cannot: its best is |R| ~ 1.2 N at the turning points.
    3. Loop 2 acts only while the crank rotates (during the oscillation R is the spring load and
       says nothing about the speed at a dead centre), loop 1 only while it does not, with a
       margin (1 mm) on the shortfall so the pulses keep rising until the separatrix is crossed
       rather than creeping towards it.
    4. A step limit per turning point (0.05 N): the loads grow with θ̇², so far from resonance the
       loop gain is many times the tuned one; the limit keeps a large excursion (the first
       rotating cycles, a disturbance) from overshooting onto the other branch.

    Gain. Measured around the set point, ds/d|F| is [[-183, -167], [-131, -135]] N/N (rows s_TDC,
    s_BDC; columns positive, negative pulse), eigenvalues -309 (both pulses together) and -8.8
    (one against the other). One update per pulse per cycle with k_load = 0.002 contracts the
    common mode by 0.38 per cycle and the differential one by 0.98 (~10 s); a larger gain
    converges faster but amplifies the cycle-to-cycle jitter of s (~0.5 N, from the 1 ms
    quantisation of the launch instants), and beyond ~0.006 the common mode rings.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from slidercrank_controller.act_and_wait import PulseHeights, PulseLimits
from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.table import check_fields, field_meta

#: Names of the selectable laws (the ``law`` parameter), the default first. ``extremum`` (the
#: ``resonance`` law with its reference found online by extremum seeking) lives in
#: :mod:`slidercrank_controller.extremum`, ``seek`` (the same with a decaying dither, then
#: held) in :mod:`slidercrank_controller.seek`.
LAW_NAMES: tuple[str, ...] = ("resonance", "paper", "extremum", "seek")


@dataclass(frozen=True, slots=True)
class LawStep:
    """What a law did at one turning point (changes of the pulse magnitudes, before clipping)."""

    heights: PulseHeights
    """The pulse heights after the update [N]."""
    position_term_positive: float
    """Loop 1's change of the positive pulse's magnitude [N]."""
    position_term_negative: float
    """Loop 1's change of the negative pulse's magnitude [N]."""
    load_term_positive: float
    """Loop 2's change of the positive pulse's magnitude [N]."""
    load_term_negative: float
    """Loop 2's change of the negative pulse's magnitude [N]."""
    load_signal: float
    """The rod-load quantity loop 2 compared with its reference [N] (|R| or the signed s)."""


class PulseLaw(Protocol):
    """A rule that updates the pulse heights at a turning point."""

    @property
    def name(self) -> str:
        """The law's name (a value of the ``law`` parameter)."""
        ...

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """Return the heights to use from this turning point on.

        :param heights: heights in force before this turning point [N].
        :param tp: the turning point just found.
        :param rotating: whether the crank rotates continuously at this turning point.
        """
        ...


def signed_axial_load(tp: TurningPoint) -> float:
    """s: the axial rod load at a turning point, positive when the crank must hold the spring.

    s = +R_x on the TDC side, -R_x on the BDC side [N]. At a dead centre
    R_x = m_p x_p'' θ̇² + k x_p, so s = k r - m_p |x_p''| θ̇²: positive below the dead centre's
    resonance speed, negative above it.
    """
    return tp.rod_load_x if tp.side is Side.TDC else -tp.rod_load_x


def _clip(value: float, lo: float, hi: float) -> float:
    return min(hi, max(lo, value))


class OpenLoop:
    """Fixed pulse heights (paper section 3, Fig. 9 sweeps)."""

    name = "open_loop"

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """Keep the heights; see :meth:`PulseLaw.update`."""
        return LawStep(heights, 0.0, 0.0, 0.0, 0.0, tp.rod_load)


# The laws' configurations are their sub-tables of the controller's parameters (``paper.*``,
# ``resonance.*``; :class:`slidercrank_controller.control_params.ControllerParams`): gains and
# references may change while running, they only shape the next pulse.
@dataclass(frozen=True, slots=True)
class PaperConfig:
    """Configuration of law ``paper`` (parameters ``paper.<name>``), validated at construction."""

    k_position: float = field(
        default=3.0,
        metadata=field_meta(
            "law 'paper', loop 1: pulse increase per metre of shortfall against the dead "
            "centre, per turning point",
            "N/m",
            0.0,
            1.0e5,
            read_only=False,
        ),
    )
    k_load: float = field(
        default=1.0e-4,
        metadata=field_meta(
            "law 'paper', loop 2: pulse decrease per newton of rod load above the reference, "
            "per turning point",
            "",
            0.0,
            10.0,
            read_only=False,
        ),
    )
    reference_load: float = field(
        default=1.0,
        metadata=field_meta(
            "law 'paper', loop 2: reference rod load magnitude at the turning points ('as low "
            "as possible'; the paper reaches 1.5 N)",
            "N",
            0.0,
            1000.0,
            read_only=False,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class ResonanceConfig:
    """Configuration of law ``resonance`` (parameters ``resonance.<name>``), validated at
    construction."""

    k_position: float = field(
        default=2.0,
        metadata=field_meta(
            "law 'resonance', loop 1: pulse increase per metre of shortfall (+ margin) against "
            "the dead centre, per turning point, while the crank does not rotate",
            "N/m",
            0.0,
            1.0e5,
            read_only=False,
        ),
    )
    position_margin: float = field(
        default=1.0e-3,
        metadata=field_meta(
            "law 'resonance', loop 1: margin added to the shortfall, so the pulses keep rising "
            "until the crank rotates instead of creeping towards the separatrix",
            "m",
            0.0,
            1.0,
            read_only=False,
        ),
    )
    k_load: float = field(
        default=0.002,
        metadata=field_meta(
            "law 'resonance', loop 2: pulse change per newton of signed axial rod-load error at "
            "a dead centre, per turning point, while the crank rotates",
            "",
            0.0,
            10.0,
            read_only=False,
        ),
    )
    reference_load: float = field(
        default=0.0,
        metadata=field_meta(
            "law 'resonance', loop 2: reference of the signed axial rod load at the dead "
            "centres (0: they are passed on inertia alone, the resonance)",
            "N",
            -1000.0,
            1000.0,
            read_only=False,
        ),
    )
    max_step: float = field(
        default=0.05,
        metadata=field_meta(
            "law 'resonance': largest change of a pulse height at one turning point",
            "N",
            0.0,
            1000.0,
            min_inclusive=False,
            read_only=False,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class PaperLaw:
    """The paper's two loops as printed (see the module docstring).

    :param config: gains and reference (:class:`PaperConfig`).
    :param limits: limits of each pulse magnitude.
    """

    config: PaperConfig
    limits: PulseLimits
    name: str = "paper"

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """|F| <- |F| + k_position e - k_load (|R| - R_ref) for the pulse launched at ``tp``."""
        c = self.config
        position_term = c.k_position * tp.shortfall
        load_term = -c.k_load * (tp.rod_load - c.reference_load)
        own = position_term + load_term
        if tp.side is Side.BDC:  # the positive pulse starts here
            new = self.limits.add(heights, own, 0.0)
            return LawStep(new, position_term, 0.0, load_term, 0.0, tp.rod_load)
        new = self.limits.add(heights, 0.0, own)
        return LawStep(new, 0.0, position_term, 0.0, load_term, tp.rod_load)


@dataclass(frozen=True, slots=True)
class ResonanceLaw:
    """The default law (see the module docstring).

    :param config: gains, reference, margin and step limit (:class:`ResonanceConfig`).
    :param limits: limits of each pulse magnitude.
    """

    config: ResonanceConfig
    limits: PulseLimits
    name: str = "resonance"

    def update(self, heights: PulseHeights, tp: TurningPoint, rotating: bool) -> LawStep:
        """Loop 1 (not rotating) or loop 2 (rotating) on the pulse that drives towards ``tp``."""
        c = self.config
        s = signed_axial_load(tp)
        if rotating:
            position_term = 0.0
            load_term = c.k_load * (s - c.reference_load)
        else:
            position_term = c.k_position * (tp.shortfall + c.position_margin)
            load_term = 0.0
        # The loads grow with the square of the crank speed, so far from resonance the local
        # loop gain is many times the tuned one; the step limit keeps a large excursion (a
        # disturbance, the first rotating cycles) from overshooting into the opposite branch.
        change = _clip(position_term + load_term, -c.max_step, c.max_step)
        # The positive pulse (launched at BDC) decides the arrival at TDC and vice versa.
        if tp.side is Side.TDC:
            new = self.limits.add(heights, change, 0.0)
            return LawStep(new, position_term, 0.0, load_term, 0.0, s)
        new = self.limits.add(heights, 0.0, change)
        return LawStep(new, 0.0, position_term, 0.0, load_term, s)
