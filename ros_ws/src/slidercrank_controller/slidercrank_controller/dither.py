"""The dither search shared by laws ``extremum`` and ``seek``: its parameters, the measured cost
of a cycle, the half-period means and the gradient step (the laws' docstrings say how each
uses them)."""

from __future__ import annotations

from dataclasses import field
from typing import Any, Protocol

from slidercrank_controller.turning_points import Side, TurningPoint
from slidercrank_interface.sample import Sample
from slidercrank_interface.table import ParameterError, field_meta

#: The parameters both searches declare: name -> (description, unit, minimum, maximum,
#: min_inclusive). Each law adds its own name in front and chooses default and writability.
_SEARCH_FIELDS: dict[str, tuple[str, str, float, float, bool]] = {
    "initial_reference": (
        "initial estimate of the signed dead-centre load reference of the inner 'resonance' "
        "loop with the lowest cost (> 0: slower, < 0: faster than resonance)",
        "N",
        -100.0,
        100.0,
        True,
    ),
    "dither": (
        "first (and largest) square-wave dither amplitude on the reference",
        "N",
        0.0,
        100.0,
        False,
    ),
    "half_period": ("cycles per dither step", "cycles", 2, 1000, True),
    "settle": (
        "cycles after each dither switch left out of the cost average",
        "cycles",
        0,
        999,
        True,
    ),
    "gain": (
        "reference change per unit of measured cost gradient, per dither period (1/κ: a Newton "
        "step)",
        "N",
        0.0,
        100.0,
        True,
    ),
    "max_step": (
        "largest reference change per dither period at the first amplitude (scaled by the "
        "amplitude over the first one)",
        "N",
        0.0,
        100.0,
        False,
    ),
    "reference_min": ("lowest reference (fastest)", "N", -100.0, 100.0, True),
    "reference_max": ("highest reference (slowest)", "N", -100.0, 100.0, True),
}


def search_field(law: str, name: str, default: float, *, read_only: bool = False) -> Any:
    """A dataclass field of a search law's configuration with the shared metadata.

    :param law: the law's name (in the description).
    :param name: one of the shared parameters (``initial_reference``, ``dither``,
        ``half_period``, ``settle``, ``gain``, ``max_step``, ``reference_min``, ``reference_max``).
    :param default: the law's default.
    :param read_only: whether a running node may not change it.
    """
    description, unit, lo, hi, min_inclusive = _SEARCH_FIELDS[name]
    return field(
        default=default,
        metadata=field_meta(
            f"law '{law}': {description}",
            unit,
            lo,
            hi,
            min_inclusive=min_inclusive,
            read_only=read_only,
        ),
    )


class SearchConfig(Protocol):
    """What the search reads of a law's configuration."""

    @property
    def reference_min(self) -> float: ...
    @property
    def reference_max(self) -> float: ...
    @property
    def initial_reference(self) -> float: ...
    @property
    def dither(self) -> float: ...
    @property
    def settle(self) -> int: ...
    @property
    def half_period(self) -> int: ...
    @property
    def gain(self) -> float: ...
    @property
    def max_step(self) -> float: ...


def check_search(config: SearchConfig) -> None:
    """The checks across fields of a dither search's configuration (laws 'extremum', 'seek').

    :raises ParameterError: an empty reference range, no cycle left to measure after the
        settling ones, or an initial reference outside the range.
    """
    if config.reference_min > config.reference_max:
        raise ParameterError(
            f"parameter 'reference_min' = {config.reference_min!r} N is above the limit "
            f"'reference_max' = {config.reference_max!r} N"
        )
    if config.settle >= config.half_period:
        raise ParameterError(
            f"parameter 'settle' = {config.settle!r} cycles must be below "
            f"'half_period' = {config.half_period!r} cycles (nothing left to measure)"
        )
    if not config.reference_min <= config.initial_reference <= config.reference_max:
        raise ParameterError(
            f"parameter 'initial_reference' = {config.initial_reference!r} N lies outside "
            f"[reference_min, reference_max] = [{config.reference_min!r}, "
            f"{config.reference_max!r}] N"
        )


def clip_reference(config: SearchConfig, value: float) -> float:
    """``value`` clipped to [reference_min, reference_max] [N]."""
    return min(config.reference_max, max(config.reference_min, value))


def gradient_step(
    config: SearchConfig, amplitude: float, cost_plus: float, cost_minus: float
) -> tuple[float, float]:
    """The step of one dither period from the mean costs at ŝ + a and ŝ − a.

    g = (J₊ − J₋) / 2a, change = −clip(γ g, ±max_step · a / a₀) with a₀ = ``dither``.

    :returns: (g [N/N], the reference change [N]).
    """
    gradient = (cost_plus - cost_minus) / (2.0 * amplitude)
    limit = config.max_step * amplitude / config.dither
    return gradient, min(limit, max(-limit, -config.gain * gradient))


class CycleCost:
    """The measured cost of each cycle (one BDC-side turning point to the next): its peak |R|
    plus ``turning_point_weight`` × its larger turning-point load; or, ``per_turning_point``,
    |R| at every turning point.
    """

    def __init__(self, turning_point_weight: float = 0.0, *, per_turning_point: bool = False):
        self.turning_point_weight = turning_point_weight
        self.per_turning_point = per_turning_point
        self.reset()

    def reset(self) -> None:
        """No cycle started yet."""
        self._peak = -1.0  # < 0: no cycle started yet
        self._tp = 0.0

    def copy_from(self, other: CycleCost) -> None:
        """Continue the cycle ``other`` is in."""
        self._peak, self._tp = other._peak, other._tp

    def observe(self, sample: Sample) -> None:
        """Every sample: the peak between the turning points."""
        if self._peak >= 0.0:
            self._peak = max(self._peak, sample.rod_load)

    def at(self, tp: TurningPoint) -> float | None:
        """The cost ending at ``tp`` [N] (None: no cycle completed)."""
        if self.per_turning_point:
            return tp.rod_load
        cost: float | None = None
        if tp.side is Side.BDC:
            if self._peak >= 0.0:
                tp_load = max(self._tp, tp.rod_load)
                cost = max(self._peak, tp.rod_load) + self.turning_point_weight * tp_load
            self._peak = tp.rod_load
            self._tp = tp.rod_load
        else:
            self._tp = max(self._tp, tp.rod_load)
        return cost


class HalfPeriod:
    """The mean cost over a dither step of ``half_period`` cycles, the first ``settle`` cycles
    left out (two turning points per cycle)."""

    def __init__(self, config: SearchConfig) -> None:
        self.config = config
        self.reset()

    def reset(self) -> None:
        """A new step begins."""
        self.turning_points = 0
        """Turning points in the step so far."""
        self._sum = 0.0
        self._n = 0

    def copy_from(self, other: HalfPeriod) -> None:
        """Continue the step ``other`` is in."""
        self.turning_points, self._sum, self._n = other.turning_points, other._sum, other._n

    def add(self, cost: float | None) -> bool:
        """Count a turning point and its cost; True once the step is complete."""
        self.turning_points += 1
        if cost is not None and self.turning_points > 2 * self.config.settle:
            self._sum += cost
            self._n += 1
        return self.turning_points >= 2 * self.config.half_period

    def mean(self) -> float | None:
        """The step's mean cost (None: nothing measured)."""
        return self._sum / self._n if self._n else None
