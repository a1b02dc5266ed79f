"""The act-and-wait (bang-bang) force profile of paper section 2.2, Fig. 4.

Over one cycle the actuator force on the slider is

* a constant positive pulse (``launch``) from each BDC-side turning point until mid-stroke,
* nothing (``wait``, inertial motion) until the TDC-side turning point,
* a constant negative pulse from there until mid-stroke,
* nothing until the next BDC-side turning point,

both while the crank still oscillates and once it rotates. The paper fixes mid-stroke by the crank
angle ("from BDC to 90° crank angle and ... from TDC to -90°"); an oscillating crank never reaches
those angles, so mid-stroke is the piston position there, x_mid = x_p(90°) = √(l² - r²) - l
(-1.94 mm with Table 1). That is the same switching point once the crank rotates, in either
direction (x_p(θ) = x_p(-θ)), and it is *not* the spring's rest position (x_p = 0), which keeps
the launch and coast parts at the same axial positions as the paper wants.

The pulse width is therefore set by geometry, the heights are the control variables. A launch
that starts on the far side of mid-stroke (a small oscillation whose BDC-side end lies above
x_mid) ends at once; a launch ends at the first sample past x_mid and stays ended until the next
turning point, so noise on x_p around x_mid cannot switch the pulse on again.
"""

from __future__ import annotations

import math
import statistics
from collections import deque
from dataclasses import dataclass
from enum import IntEnum

from slidercrank_controller.turning_points import Side


class Phase(IntEnum):
    """Profile phase; the values match ``slidercrank_msgs/ControllerStatus.PHASE_*``."""

    WAIT = 0
    """No actuation (coasting), also before the first turning point."""
    LAUNCH_POSITIVE = 1
    """Positive pulse: BDC-side turning point -> mid-stroke."""
    LAUNCH_NEGATIVE = 2
    """Negative pulse: TDC-side turning point -> mid-stroke."""


@dataclass(frozen=True, slots=True)
class PulseHeights:
    """The two pulse heights, signed as the force they command [N]."""

    positive: float
    """Height of the launch from the BDC side [N], >= 0."""
    negative: float
    """Height of the launch from the TDC side [N], <= 0."""

    def __post_init__(self) -> None:
        if not (self.positive >= 0.0 and math.isfinite(self.positive)):
            raise ValueError(f"positive pulse height {self.positive!r} must be >= 0 and finite")
        if not (self.negative <= 0.0 and math.isfinite(self.negative)):
            raise ValueError(f"negative pulse height {self.negative!r} must be <= 0 and finite")

    def launched_at(self, side: Side) -> float:
        """The height of the pulse that starts at a turning point of ``side`` [N]."""
        return self.positive if side is Side.BDC else self.negative


@dataclass(frozen=True, slots=True)
class PulseLimits:
    """Limits of each pulse magnitude in closed loop [N]: where they are checked and applied.

    :raises ValueError: unless 0 <= minimum <= maximum < inf (the message names the
        parameters ``pulse_min`` / ``pulse_max``).
    """

    minimum: float
    """Lower limit of each pulse magnitude [N] (``pulse_min``)."""
    maximum: float
    """Upper limit of each pulse magnitude [N] (``pulse_max``)."""

    def __post_init__(self) -> None:
        if not (self.minimum >= 0.0 and math.isfinite(self.maximum)):
            raise ValueError(
                f"pulse limits must satisfy 0 <= pulse_min <= pulse_max < inf, got "
                f"pulse_min = {self.minimum!r} N, pulse_max = {self.maximum!r} N"
            )
        if self.minimum > self.maximum:
            raise ValueError(
                f"parameter 'pulse_min' = {self.minimum!r} N is above the limit "
                f"'pulse_max' = {self.maximum!r} N"
            )

    def contains(self, magnitude: float) -> bool:
        """Whether a pulse magnitude lies within the limits."""
        return self.minimum <= magnitude <= self.maximum

    def clip_magnitude(self, magnitude: float) -> float:
        """A pulse magnitude clipped to the limits [N]."""
        return min(self.maximum, max(self.minimum, magnitude))

    def clip(self, heights: PulseHeights) -> PulseHeights:
        """Both heights with their magnitudes clipped to the limits."""
        return PulseHeights(
            positive=self.clip_magnitude(heights.positive),
            negative=-self.clip_magnitude(-heights.negative),
        )

    def add(self, heights: PulseHeights, d_positive: float, d_negative: float) -> PulseHeights:
        """Add magnitude changes to both pulses, each magnitude clipped to the limits."""
        return PulseHeights(
            positive=self.clip_magnitude(heights.positive + d_positive),
            negative=-self.clip_magnitude(-heights.negative + d_negative),
        )


class ActAndWaitProfile:
    """Phase logic of the profile: which pulse (if any) is on at each sample.

    :param x_mid: mid-stroke piston position x_p(90°) where each launch ends [m].
    """

    def __init__(self, x_mid: float, *, exact_switch_off: bool = False) -> None:
        if not math.isfinite(x_mid):
            raise ValueError(f"x_mid = {x_mid!r} must be finite")
        self._x_mid = x_mid
        self._exact = exact_switch_off
        self.reset()

    @property
    def x_mid(self) -> float:
        """Mid-stroke position where the launches end [m]."""
        return self._x_mid

    @property
    def phase(self) -> Phase:
        """Phase after the last update."""
        return self._phase

    def reset(self) -> None:
        """Back to waiting for the first turning point."""
        self._phase = Phase.WAIT
        self._fraction = 1.0

    @property
    def fraction(self) -> float:
        """Share of the pulse height to hold over the next step: 1, except on the last step of a
        launch with ``exact_switch_off`` (the part of that step before x_mid)."""
        return self._fraction

    def update(
        self, x_p: float, turning_point: Side | None, v_p: float = 0.0, dt: float = 0.0
    ) -> Phase:
        """Advance the phase by one sample.

        :param x_p: piston position of the sample [m].
        :param turning_point: side of the turning point confirmed at this sample, if any.
        :param v_p: piston velocity of the sample [m/s] (``exact_switch_off`` only).
        :param dt: time to the next sample [s] (``exact_switch_off`` only; 0: unknown).
        :returns: the phase that holds over the step that follows this sample.
        """
        if turning_point is Side.BDC:
            self._phase = Phase.LAUNCH_POSITIVE
        elif turning_point is Side.TDC:
            self._phase = Phase.LAUNCH_NEGATIVE
        ended = (self._phase is Phase.LAUNCH_POSITIVE and x_p >= self._x_mid) or (
            self._phase is Phase.LAUNCH_NEGATIVE and x_p <= self._x_mid
        )
        if ended:
            self._phase = Phase.WAIT
        if self._exact:
            self._fraction = self._last_step_share(x_p, v_p, dt)
        return self._phase

    def _last_step_share(self, x_p: float, v_p: float, dt: float) -> float:
        """The part of the next step a launch still has before x_mid (1: all of it).

        A launch ends at the first sample past x_mid, so it overshoots by up to one step
        (v_p dt ≈ 0.7 mm at 1 kHz) and does up to F v_p dt (≈ 1 mJ) more work than the profile's,
        different from cycle to cycle: that work is the cycle-to-cycle jitter of the dead-centre
        speeds (≈ ±0.5 N of signed load). Holding F (x_mid − x_p) / (v_p dt) over the last step
        does the profile's work F |x_mid − x_tp| to first order, as a switch-off between
        samples would.
        """
        if self._phase is Phase.WAIT or dt <= 0.0:
            return 1.0
        ahead = v_p * dt
        remaining = self._x_mid - x_p
        if ahead * remaining > 0.0 and abs(ahead) > abs(remaining):
            return remaining / ahead
        return 1.0

    @staticmethod
    def force(phase: Phase, heights: PulseHeights) -> float:
        """Actuator force for ``phase`` with the given pulse heights [N]."""
        if phase is Phase.LAUNCH_POSITIVE:
            return heights.positive
        if phase is Phase.LAUNCH_NEGATIVE:
            return heights.negative
        return 0.0


#: Largest share of a pulse height that a launch gives back for late work: a stall of tens of
#: milliseconds (hundreds of mJ) must not turn one launch into its opposite or double it.
LATE_WORK_SHARE = 0.5

#: Strokes per side whose median late work is the actuator's usual one (not given back).
USUAL_STROKES = 9


class LateWork:
    """The work the plant applied beyond the controller's answers as sent, given back at the next
    launch (parameter ``late_work_compensation``).

    Over one step the plant holds one force, so its work there is exactly F (x_k − x_{k−1}); each
    sample reports the force it held over the step that ended there (``Sample.force``). Where
    that is not the answer to the previous sample (the answer came late or was never sent) the
    difference does (F_applied − F_answered) Δx_p of work the controller did not mean: a
    switch-off held one step late at 1 N and 0.7 m/s is 0.7 mJ, ≈ 0.35–0.8 N of load at the next
    dead centre, and the crank keeps that energy for many strokes (the damper takes ≈ 10 % per
    stroke) while loop 2 winds it into the pulse heights.

    Only the *unusual* part counts: an actuator's lag or transport delay does the same extra work
    in every stroke (≈ F v_p τ), which loop 2 already settles like any model error; giving it
    back would fight the law. So the late work of each stroke (turning point to turning point)
    is compared with the median of the last :data:`USUAL_STROKES` strokes to the same side, and
    only the difference becomes the *excess*. The next launch starts with its height changed by
    −excess / (its distance to x_mid), so the crank's energy is the one the answers meant again
    after it. In lockstep every answer is held as sent and the excess is exactly 0.
    """

    def __init__(self) -> None:
        self._dirty = True
        self.reset()

    def reset(self) -> None:
        """No excess, no history."""
        if not self._dirty:  # the controller resets every step before rotation: no allocation
            return
        self._dirty = False
        self.excess = 0.0
        """Unusual work applied beyond the answers and not given back yet [J]."""
        self.total = 0.0
        """|work| applied beyond the answers since start or reset [J]."""
        self._stroke = 0.0
        self._usual: dict[Side, deque[float]] = {side: deque(maxlen=USUAL_STROKES) for side in Side}

    def record(self, applied: float, answered: float, dx: float) -> None:
        """One step: the force held [N], the controller's answer for it [N], Δx_p [m]."""
        if applied != answered:
            self._dirty = True
            work = (applied - answered) * dx
            self._stroke += work
            self.total += abs(work)

    def arrive(self, side: Side) -> None:
        """A turning point of ``side``: the stroke that ended here adds its unusual late work."""
        self._dirty = True
        usual = self._usual[side]
        work = self._stroke
        self._stroke = 0.0
        # Until half the window is there every stroke is usual (a lag shows from the first one).
        if len(usual) > USUAL_STROKES // 2:
            self.excess += work - statistics.median(usual)
        usual.append(work)

    def launch_height(self, height: float, distance: float, limits: PulseLimits) -> float:
        """The height of a launch of the law's ``height`` [N] over ``distance`` to x_mid [m]
        that gives the excess back, within ±:data:`LATE_WORK_SHARE` of it and the limits."""
        magnitude = abs(height)
        if self.excess == 0.0 or magnitude == 0.0 or distance <= 0.0:
            return height
        # (an open-loop height may lie outside the limits: it is then never moved further out)
        lo = min(magnitude, max(limits.minimum, (1.0 - LATE_WORK_SHARE) * magnitude))
        hi = max(magnitude, min(limits.maximum, (1.0 + LATE_WORK_SHARE) * magnitude))
        new = min(hi, max(lo, magnitude - self.excess / distance))
        self.excess -= (magnitude - new) * distance
        return math.copysign(new, height)
