"""Turning points of the piston and dead-centre passages of the crank, from sampled motion.

Two detectors, each fed one :class:`~slidercrank_interface.sample.Sample` at a time:

* :class:`TurningPointDetector` finds where the piston's velocity changes sign (paper section 2.2:
  the "oscillating points" during start-up, the dead centres TDC/BDC once the crank rotates) and
  classifies each as BDC side (the piston's negative extreme, towards x_p = -r) or TDC side.
* :class:`RotationDetector` finds where the crank passes a dead centre (θ crossing a multiple of
  π) and from the sequence of passages decides whether the crank rotates continuously and in
  which direction.

Both are plain Python (no rclpy) and deterministic: the same samples give the same events.

Noise. The plant can add encoder noise to θ and x_p (and a node may derive velocities from them).
A bare sign test would then fire many times around each extreme. The detectors therefore take
optional hysteresis bands and a minimum interval; with all of them at 0 they reduce to the exact
sign test, which is what the noise-free paper model wants (no added delay before the launch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

from slidercrank_interface.sample import Sample


class Side(IntEnum):
    """Side of the stroke; the values match ``slidercrank_msgs/TurningPoint.SIDE_*``."""

    BDC = 0
    """Piston at its negative extreme (towards x_p = -r, crank towards θ = π)."""
    TDC = 1
    """Piston at its positive extreme (towards x_p = +r, crank towards θ = 0)."""


@dataclass(frozen=True, slots=True)
class TurningPoint:
    """One turning point of the piston (velocity sign change), SI units.

    The values are those of the sample with the extreme piston position of the stroke that just
    ended; ``detected_t`` is the time of the (possibly later) sample that confirmed the reversal.
    """

    index: int
    """Running count of turning points since start or reset, from 0 [-]."""
    side: Side
    """BDC side (negative extreme) or TDC side (positive extreme)."""
    t: float
    """Time of the turning point [s]."""
    detected_t: float
    """Time of the sample at which the reversal was confirmed [s] (= ``t`` without hysteresis)."""
    x_p: float
    """Piston position there [m]."""
    theta: float
    """Crank angle there, unwrapped [rad]."""
    theta_dot: float
    """Crank angular velocity there [rad/s]."""
    rod_load_x: float
    """Rod load on the piston along the slider axis there [N]."""
    rod_load_y: float
    """Rod load on the piston across the slider axis there [N]."""
    rod_load: float
    """Rod load magnitude there [N]."""
    position_error: float
    """``x_p - (-r)`` on the BDC side, ``x_p - (+r)`` on the TDC side [m] (0 once rotating)."""
    period: float
    """Time since the previous turning point of the same side [s]; 0 when unknown."""
    frequency: float
    """``1 / period`` [Hz]; 0 when unknown."""

    @property
    def shortfall(self) -> float:
        """Distance by which the piston stopped short of this side's dead centre [m], >= 0."""
        return max(0.0, -self.position_error if self.side is Side.TDC else self.position_error)


class TurningPointDetector:
    """Finds the piston's turning points from sampled motion.

    A reversal from rising to falling x_p (a TDC-side turning point) is confirmed at the first
    sample where all of these hold (mirror conditions for the BDC side):

    * ``v_p < -velocity_hysteresis``;
    * x_p has fallen at least ``position_hysteresis`` below the highest x_p of the stroke;
    * at least ``min_interval`` has passed since the previous turning point.

    With every setting at 0 this is the plain sign test ``v_p < 0``. The event carries the
    values of the extreme sample of the stroke (the true turning point up to one sample), so the
    hysteresis delays the confirmation, not the reported position or rod load.

    :param r: crank radius [m], for the position errors against -r and +r.
    :param velocity_hysteresis: velocity band around 0 that does not count as reversed [m/s].
    :param position_hysteresis: retreat from the extreme needed to confirm a reversal [m].
    :param min_interval: minimum time between two turning points [s].
    """

    def __init__(
        self,
        r: float,
        velocity_hysteresis: float = 0.0,
        position_hysteresis: float = 0.0,
        min_interval: float = 0.0,
    ) -> None:
        if not (r > 0.0 and math.isfinite(r)):
            raise ValueError(f"r = {r!r} must be positive and finite")
        for name, value in (
            ("velocity_hysteresis", velocity_hysteresis),
            ("position_hysteresis", position_hysteresis),
            ("min_interval", min_interval),
        ):
            if not (value >= 0.0 and math.isfinite(value)):
                raise ValueError(f"{name} = {value!r} must be >= 0 and finite")
        self._r = r
        self._v_h = velocity_hysteresis
        self._x_h = position_hysteresis
        self._min_interval = min_interval
        self.reset()

    def reset(self) -> None:
        """Forget all history (direction of motion, extremes, periods, the count)."""
        self._moving = 0  # +1 rising x_p (towards TDC), -1 falling, 0 not yet known
        self._extreme: Sample | None = None
        self._last_t: float | None = None
        self._last_t_side: dict[Side, float] = {}
        self._count = 0

    @property
    def count(self) -> int:
        """Number of turning points found since start or reset."""
        return self._count

    @property
    def moving(self) -> int:
        """Current direction of the piston: +1 towards TDC, -1 towards BDC, 0 unknown yet."""
        return self._moving

    def update(self, sample: Sample) -> TurningPoint | None:
        """Feed one sample; return the turning point it confirms, if any.

        :param sample: the next sample (times must not decrease).
        """
        v = sample.v_p
        if self._moving == 0:
            # At rest nothing has turned yet: wait for a clear direction of motion.
            if v > self._v_h:
                self._moving, self._extreme = 1, sample
            elif v < -self._v_h:
                self._moving, self._extreme = -1, sample
            return None

        ext = self._extreme
        assert ext is not None
        if self._moving > 0:
            if sample.x_p >= ext.x_p:
                ext = self._extreme = sample
            reversed_ = v < -self._v_h and ext.x_p - sample.x_p >= self._x_h
            side = Side.TDC
        else:
            if sample.x_p <= ext.x_p:
                ext = self._extreme = sample
            reversed_ = v > self._v_h and sample.x_p - ext.x_p >= self._x_h
            side = Side.BDC
        if not reversed_:
            return None
        if self._last_t is not None and sample.t - self._last_t < self._min_interval:
            return None

        previous_same = self._last_t_side.get(side)
        period = ext.t - previous_same if previous_same is not None else 0.0
        frequency = 1.0 / period if period > 0.0 else 0.0
        target = self._r if side is Side.TDC else -self._r
        event = TurningPoint(
            index=self._count,
            side=side,
            t=ext.t,
            detected_t=sample.t,
            x_p=ext.x_p,
            theta=ext.theta,
            theta_dot=ext.theta_dot,
            rod_load_x=ext.rod_load_x,
            rod_load_y=ext.rod_load_y,
            rod_load=ext.rod_load,
            position_error=ext.x_p - target,
            period=period,
            frequency=frequency,
        )
        self._count += 1
        self._last_t = sample.t
        self._last_t_side[side] = ext.t
        self._moving = -self._moving
        self._extreme = sample
        return event


@dataclass(frozen=True, slots=True)
class DeadCentrePassage:
    """The crank passing one of its dead centres."""

    t: float
    """Time of the sample at which the passage was confirmed [s]."""
    dead_centre: Side
    """TDC (θ = 2kπ) or BDC (θ = (2k+1)π)."""
    angle: float
    """The unwrapped angle of that dead centre, a multiple of π [rad]."""
    direction: int
    """+1 when θ rose through it (counter-clockwise), -1 when it fell."""


class RotationDetector:
    """Continuous rotation vs oscillation, and the direction, from the crank angle.

    The crank *rotates* once it has passed two dead centres in a row in the same direction
    without turning back in between (half a revolution, TDC to BDC or BDC to TDC). It stops
    rotating when it turns back (θ retreats by more than ``angle_hysteresis`` from its extreme
    since the last passage: an oscillating crank never passes both dead centres), when it passes
    a dead centre in the other direction, or when no dead centre is passed within ``timeout``.

    A passage of the dead centre at ``mπ`` counts once θ is ``angle_hysteresis`` beyond it, so
    encoder noise around a dead centre cannot count it twice.

    :param angle_hysteresis: angle band for passages and reversals [rad], >= 0.
    :param timeout: longest time between passages that still counts as rotation [s], > 0.
    """

    def __init__(self, angle_hysteresis: float = 0.0, timeout: float = 1.0) -> None:
        if not (angle_hysteresis >= 0.0 and math.isfinite(angle_hysteresis)):
            raise ValueError(f"angle_hysteresis = {angle_hysteresis!r} must be >= 0 and finite")
        if not (timeout > 0.0 and math.isfinite(timeout)):
            raise ValueError(f"timeout = {timeout!r} must be positive and finite")
        self._h = angle_hysteresis
        self._timeout = timeout
        self.reset()

    def reset(self) -> None:
        """Forget all history."""
        self._j: int | None = None  # θ lies in the half-turn [jπ, (j+1)π) (with hysteresis)
        self._last: DeadCentrePassage | None = None
        self._run = 0  # passages in a row in one direction without turning back
        self._extreme = 0.0  # most advanced θ (in the run's direction) since the last passage
        self._rotating = False
        self._direction = 0

    @property
    def rotating(self) -> bool:
        """True while the crank rotates continuously."""
        return self._rotating

    @property
    def direction(self) -> int:
        """+1 counter-clockwise (θ rising), -1 clockwise, 0 when not rotating."""
        return self._direction if self._rotating else 0

    @property
    def last_passage(self) -> DeadCentrePassage | None:
        """The most recent dead-centre passage, if any."""
        return self._last

    def update(self, sample: Sample) -> DeadCentrePassage | None:
        """Feed one sample; return the dead-centre passage it confirms, if any.

        :param sample: the next sample (times must not decrease).
        """
        theta = sample.theta
        if self._j is None:
            self._j = math.floor(theta / math.pi)
            self._extreme = theta
            return None

        passage: DeadCentrePassage | None = None
        # One sample moves the crank far less than π; the loop only guards degenerate input.
        while theta >= (self._j + 1) * math.pi + self._h:
            self._j += 1
            passage = self._passed(sample.t, self._j, +1)
        while theta < self._j * math.pi - self._h:
            passage = self._passed(sample.t, self._j, -1)
            self._j -= 1

        last = self._last
        if passage is None and last is not None:
            d = last.direction
            if d * theta > d * self._extreme:
                self._extreme = theta
            elif d * (self._extreme - theta) > self._h:
                # Turned back without reaching the next dead centre: oscillating.
                self._run = 0
                self._rotating = False
            if sample.t - last.t > self._timeout:
                self._run = 0
                self._rotating = False
        return passage

    def _passed(self, t: float, m: int, direction: int) -> DeadCentrePassage:
        passage = DeadCentrePassage(
            t=t,
            dead_centre=Side.TDC if m % 2 == 0 else Side.BDC,
            angle=m * math.pi,
            direction=direction,
        )
        last = self._last
        if last is not None and last.direction == direction and self._run > 0:
            self._run += 1
        else:
            self._run = 1
        self._rotating = self._run >= 2
        self._direction = direction
        self._extreme = m * math.pi
        self._last = passage
        return passage
