"""Parameters of the act-and-wait controller as one frozen, validated table (SI units).

Same pattern as :class:`slidercrank_model.physical_params.PlantParams`, through the generic table
helpers of :mod:`slidercrank_interface.table`: each field's metadata carries its description,
unit, admissible range and whether a running node may change it, so the controller node declares
the ROS parameters generically (:func:`parameter_specs`) and offline scripts load the same YAML
file (``config/controller.yaml``, ``/**: ros__parameters:``) with
:meth:`ControllerParams.from_ros_yaml`.

Nested sub-tables, as ros2_controllers' parameter files: each law's own configuration dataclass
is its sub-table (``resonance.*`` :class:`~.laws.ResonanceConfig`, ``paper.*``
:class:`~.laws.PaperConfig`, ``extremum.*`` :class:`~.extremum.ExtremumConfig`, ``seek.*``
:class:`~.seek.SeekConfig`, ``energy.*``
:class:`~.startup.EnergyConfig`), the detectors' are ``turning_points.*`` and ``rotation.*``, and
``model.*`` is the plant's own :class:`~slidercrank_model.physical_params.PlantParams` (same names,
descriptions, ranges and Table 1 defaults; r and l among them).

The defaults are the tuned values of the default law (see :mod:`slidercrank_controller.laws` and
``docs/controller.md``).
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from slidercrank_controller.act_and_wait import PulseLimits
from slidercrank_controller.extremum import EXTREMUM_COSTS, ExtremumConfig
from slidercrank_controller.laws import LAW_NAMES, PaperConfig, ResonanceConfig
from slidercrank_controller.seek import SeekConfig
from slidercrank_controller.startup import EnergyConfig
from slidercrank_interface.package_files import shipped_file
from slidercrank_interface.table import (
    ParameterError,
    ParamSpec,
    check_fields,
    coerce_mapping,
    field_meta,
    load_ros_params_yaml,
    sub_table,
    to_mapping,
)
from slidercrank_interface.table import parameter_specs as _table_specs
from slidercrank_model.physical_params import PlantParams

#: Control modes (the ``mode`` parameter).
MODES: tuple[str, ...] = ("closed_loop", "open_loop")

#: Start-up strategies (the ``startup`` parameter), the default first.
STARTUP_NAMES: tuple[str, ...] = ("law", "energy")

#: Node name whose section of a ROS parameter file holds the controller's parameters.
NODE_NAME = "controller"

__all__ = [
    "EXTREMUM_COSTS",
    "MODES",
    "NODE_NAME",
    "STARTUP_NAMES",
    "ControllerParams",
    "ParameterError",
    "RotationConfig",
    "TurningPointConfig",
    "parameter_specs",
]


def _m(
    description: str,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    min_inclusive: bool = True,
    read_only: bool = False,
    choices: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    # The metadata layout is the plant's (slidercrank_model.physical_params), so one generic
    # declaration routine in the nodes serves both tables.
    return field_meta(
        description,
        unit,
        minimum,
        maximum,
        min_inclusive=min_inclusive,
        read_only=read_only,
        choices=choices,
    )


@dataclass(frozen=True, slots=True)
class TurningPointConfig:
    """Turning-point detection (parameters ``turning_points.<name>``; see
    :class:`~.turning_points.TurningPointDetector`); read-only: changing it mid-run would
    invalidate the detector's history."""

    velocity_hysteresis: float = field(
        default=0.0,
        metadata=field_meta(
            "turning points: |v_p| below this does not count as reversed (0: exact sign test; "
            "raise with velocity noise)",
            "m/s",
            0.0,
            10.0,
        ),
    )
    position_hysteresis: float = field(
        default=0.0,
        metadata=field_meta(
            "turning points: retreat of x_p from its extreme needed to confirm a reversal "
            "(0: none; a few noise standard deviations with encoder noise)",
            "m",
            0.0,
            1.0,
        ),
    )
    min_interval: float = field(
        default=0.02,
        metadata=field_meta(
            "turning points: minimum time between two of them (no double detections)",
            "s",
            0.0,
            10.0,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class RotationConfig:
    """Rotation detection (parameters ``rotation.<name>``; see
    :class:`~.turning_points.RotationDetector`); read-only."""

    angle_hysteresis: float = field(
        default=0.01,
        metadata=field_meta(
            "rotation: a dead centre counts as passed this far beyond it, and a retreat of this "
            "much counts as turning back (0.01 rad: well under one 1 ms sample of a rotating "
            "crank, several times the encoder noise the imperfection model offers)",
            "rad",
            0.0,
            1.0,
        ),
    )
    timeout: float = field(
        default=1.0,
        metadata=field_meta(
            "rotation: longest time between dead-centre passages that still counts as rotating",
            "s",
            0.0,
            100.0,
            min_inclusive=False,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


# Gains, references and limits may change while running (they only shape the next pulse);
# mode, law, start-up, the detectors and the model are read-only: changing them mid-run would
# invalidate the detectors' history, so they need a restart (or a reset of the core).
@dataclass(frozen=True, slots=True)
class ControllerParams:
    """Act-and-wait controller settings, SI units; validated once at construction."""

    mode: str = field(
        default="closed_loop",
        metadata=_m(
            "'closed_loop': the pulse heights follow the law; 'open_loop': they stay at "
            "pulse_positive / pulse_negative",
            choices=MODES,
            read_only=True,
        ),
    )
    law: str = field(
        default="resonance",
        metadata=_m(
            "closed-loop law: 'resonance' (default, converges: signed dead-centre rod load, "
            "pulse paired with the side it drives towards), 'paper' (as printed, section 2.2) "
            "or 'extremum' ('resonance' with its reference found online by extremum seeking "
            "on the measured rod load) or 'seek' (the same on the cycle peak with a decaying "
            "dither, then held)",
            choices=LAW_NAMES,
            read_only=True,
        ),
    )
    startup: str = field(
        default="law",
        metadata=_m(
            "start-up: 'law' (the law's loop 1 raises the pulses until rotation, the paper) or "
            "'energy' (launches of energy.force ended at a model-based energy target: rotation "
            "without the nominal load, then the law takes over)",
            choices=STARTUP_NAMES,
            read_only=True,
        ),
    )
    pulse_positive: float = field(
        default=0.5,
        metadata=_m(
            "positive pulse height (launch from the BDC side): fixed in open loop, initial "
            "value in closed loop",
            "N",
            0.0,
            1000.0,
            read_only=True,
        ),
    )
    pulse_negative: float = field(
        default=-0.5,
        metadata=_m(
            "negative pulse height (launch from the TDC side): fixed in open loop, initial "
            "value in closed loop",
            "N",
            -1000.0,
            0.0,
            read_only=True,
        ),
    )
    exact_switch_off: bool = field(
        default=False,
        metadata=_m(
            "end each launch at x_mid between samples once the crank rotates: the last step "
            "of a launch holds the share of the pulse height that does the profile's work up "
            "to x_mid (false, and before rotation: the launch ends at the first sample past "
            "x_mid, up to one step late)",
            read_only=True,
        ),
    )
    late_work_compensation: bool = field(
        default=True,
        metadata=_m(
            "with exact_switch_off, once rotating: give the unusual work the plant applied "
            "beyond the answers as sent (an answer held late or never sent: the applied force "
            "each sample reports) back at the next launch, whose height changes by that work "
            "over its distance to x_mid (at most half the height), and let the law see the "
            "turning points as its answers meant them; lockstep holds every answer as sent: "
            "no change there",
        ),
    )
    pulse_min: float = field(
        default=0.0,
        metadata=_m("lower limit of each pulse magnitude in closed loop", "N", 0.0, 1000.0),
    )
    pulse_max: float = field(
        default=5.0,
        metadata=_m("upper limit of each pulse magnitude in closed loop", "N", 0.0, 1000.0),
    )
    resonance: ResonanceConfig = sub_table(ResonanceConfig)
    paper: PaperConfig = sub_table(PaperConfig)
    extremum: ExtremumConfig = sub_table(ExtremumConfig)
    seek: SeekConfig = sub_table(SeekConfig)
    energy: EnergyConfig = sub_table(EnergyConfig)
    turning_points: TurningPointConfig = sub_table(TurningPointConfig)
    rotation: RotationConfig = sub_table(RotationConfig)
    model: PlantParams = sub_table(
        PlantParams,
        "the controller's model of the mechanism (r, l: the dead centres; the rest: "
        "start-up 'energy' only)",
    )

    def __post_init__(self) -> None:
        check_fields(self)
        try:
            limits = self.pulse_limits  # the one check of pulse_min <= pulse_max
        except ValueError as exc:
            raise ParameterError(str(exc)) from None
        if self.mode == "closed_loop":
            for name, magnitude in (
                ("pulse_positive", self.pulse_positive),
                ("pulse_negative", -self.pulse_negative),
            ):
                if not limits.contains(magnitude):
                    raise ParameterError(
                        f"parameter {name!r} = {getattr(self, name)!r} N: its magnitude must lie "
                        f"within the limits pulse_min = {self.pulse_min!r} N and "
                        f"pulse_max = {self.pulse_max!r} N in closed loop"
                    )

    @property
    def pulse_limits(self) -> PulseLimits:
        """``pulse_min`` / ``pulse_max`` as the limits the laws and the controller clip to."""
        return PulseLimits(self.pulse_min, self.pulse_max)

    @classmethod
    def from_mapping(
        cls, mapping: Mapping[str, Any], *, ignore_unknown: Collection[str] = frozenset()
    ) -> ControllerParams:
        """Build from ``{name: value}``; missing names keep their defaults.

        :param ignore_unknown: keys that belong to the node, not to the core.
        :raises ParameterError: unknown key, wrong type or failed validation.
        """
        return cls(**coerce_mapping(cls, mapping, ignore_unknown=ignore_unknown))

    @classmethod
    def from_ros_yaml(
        cls,
        path: str | Path,
        node_name: str = NODE_NAME,
        *,
        ignore_unknown: Collection[str] | None = None,
    ) -> ControllerParams:
        """Load from a ROS 2 parameter file (``/**`` and the node's section).

        :param ignore_unknown: keys to skip; ``None``: the controller node's own keys
            (:class:`~slidercrank_controller.node_config.ControllerNodeParams`), so a misspelt
            key is still an error.
        :raises ParameterError: unreadable file, unknown key, wrong type or failed validation.
        """
        raw = load_ros_params_yaml(path, node_name)
        if ignore_unknown is None:
            from slidercrank_controller.node_config import ControllerNodeParams

            ignore_unknown = frozenset(f.name for f in fields(ControllerNodeParams))
        return cls.from_mapping(raw, ignore_unknown=ignore_unknown)

    def to_mapping(self) -> dict[str, Any]:
        """``{name: value}`` of every parameter, sub-tables' dotted (``model.k``; the inverse
        of :meth:`from_mapping`)."""
        return to_mapping(self)


def parameter_specs() -> Iterator[ParamSpec]:
    """Iterate over the fields of :class:`ControllerParams` with their metadata, in order."""
    return _table_specs(ControllerParams)


#: Names of all core parameters (the keys of the controller YAML that the core owns, dotted).
CORE_KEYS: frozenset[str] = frozenset(s.name for s in _table_specs(ControllerParams))

#: The controller's default parameter file: the source tree's, else the colcon install's share.
DEFAULT_YAML = shipped_file("slidercrank_controller", "config/controller.yaml", __file__)
