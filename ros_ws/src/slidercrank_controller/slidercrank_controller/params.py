"""Parameters of the act-and-wait controller as one frozen, validated table (SI units).

Same pattern as :class:`slidercrank_model.params.PlantParams`, through the generic table
helpers that module provides (one place for both packages): each field's metadata carries its
description, unit, admissible range and whether a running node may change it, so the controller
node declares the ROS parameters generically (:func:`parameter_specs`) and offline scripts load
the same YAML file (``config/controller.yaml``, ``/**: ros__parameters:``) with
:meth:`ControllerParams.from_ros_yaml`.

The defaults are the tuned values of the default law (see :mod:`slidercrank_controller.laws` and
``docs/controller.md``); the geometry defaults are Table 1's r and l.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from slidercrank_controller.laws import LAW_NAMES
from slidercrank_interface.table import (
    ParameterError,
    ParamSpec,
    check_fields,
    coerce_mapping,
    field_meta,
    load_ros_params_yaml,
)
from slidercrank_interface.table import parameter_specs as _table_specs
from slidercrank_model.params import PlantParams

#: Control modes (the ``mode`` parameter).
MODES: tuple[str, ...] = ("closed_loop", "open_loop")

#: Start-up strategies (the ``startup`` parameter), the default first.
STARTUP_NAMES: tuple[str, ...] = ("law", "energy")

#: Costs the extremum-seeking law can minimise (``extremum_cost``), the default first.
EXTREMUM_COSTS: tuple[str, ...] = ("cycle_peak", "turning_points")

#: Node name whose section of a ROS parameter file holds the controller's parameters.
NODE_NAME = "controller"

__all__ = [
    "EXTREMUM_COSTS",
    "MODES",
    "NODE_NAME",
    "STARTUP_NAMES",
    "ControllerParams",
    "ParameterError",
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
    # The metadata layout is the plant's (slidercrank_model.params), so one generic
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


#: Physics parameters the controller keeps a model of (as ``model_<name>``; r and l are shared).
MODEL_KEYS = ("k", "c", "m_r", "m_l", "m_p", "I_r", "I_l", "g", "inertia_convention")
_PLANT_FIELDS = {f.name: f for f in fields(PlantParams)}


def _model_field(name: str) -> Any:
    """``model_<name>``: the plant's own field (default, unit, limits), read-only, described as the
    controller's model, so the two tables cannot drift apart."""
    plant = _PLANT_FIELDS[name]
    meta = dict(plant.metadata)
    meta["description"] = f"model (start-up 'energy' only): {meta['description']}"
    meta["read_only"] = True
    return field(default=plant.default, metadata=meta)


# Gains, references and limits may change while running (they only shape the next pulse);
# geometry, mode, law and the detectors' settings are read-only: changing them mid-run would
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
            "on the measured rod load)",
            choices=LAW_NAMES,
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
    pulse_min: float = field(
        default=0.0,
        metadata=_m("lower limit of each pulse magnitude in closed loop", "N", 0.0, 1000.0),
    )
    pulse_max: float = field(
        default=5.0,
        metadata=_m("upper limit of each pulse magnitude in closed loop", "N", 0.0, 1000.0),
    )
    # ---- law 'resonance' (the default) --------------------------------------------------------
    resonance_k_position: float = field(
        default=2.0,
        metadata=_m(
            "law 'resonance', loop 1: pulse increase per metre of shortfall (+ margin) against "
            "the dead centre, per turning point, while the crank does not rotate",
            "N/m",
            0.0,
            1.0e5,
        ),
    )
    resonance_position_margin: float = field(
        default=1.0e-3,
        metadata=_m(
            "law 'resonance', loop 1: margin added to the shortfall, so the pulses keep rising "
            "until the crank rotates instead of creeping towards the separatrix",
            "m",
            0.0,
            1.0,
        ),
    )
    resonance_k_load: float = field(
        default=0.002,
        metadata=_m(
            "law 'resonance', loop 2: pulse change per newton of signed axial rod-load error at "
            "a dead centre, per turning point, while the crank rotates",
            "",
            0.0,
            10.0,
        ),
    )
    resonance_reference_load: float = field(
        default=0.0,
        metadata=_m(
            "law 'resonance', loop 2: reference of the signed axial rod load at the dead "
            "centres (0: they are passed on inertia alone, the resonance)",
            "N",
            -1000.0,
            1000.0,
        ),
    )
    resonance_max_step: float = field(
        default=0.05,
        metadata=_m(
            "law 'resonance': largest change of a pulse height at one turning point",
            "N",
            0.0,
            1000.0,
            min_inclusive=False,
        ),
    )
    # ---- law 'paper' (section 2.2 as printed) -------------------------------------------------
    paper_k_position: float = field(
        default=3.0,
        metadata=_m(
            "law 'paper', loop 1: pulse increase per metre of shortfall against the dead "
            "centre, per turning point",
            "N/m",
            0.0,
            1.0e5,
        ),
    )
    paper_k_load: float = field(
        default=1.0e-4,
        metadata=_m(
            "law 'paper', loop 2: pulse decrease per newton of rod load above the reference, "
            "per turning point",
            "",
            0.0,
            10.0,
        ),
    )
    paper_reference_load: float = field(
        default=1.0,
        metadata=_m(
            "law 'paper', loop 2: reference rod load magnitude at the turning points ('as low "
            "as possible'; the paper reaches 1.5 N)",
            "N",
            0.0,
            1000.0,
        ),
    )
    # ---- law 'extremum' (steady state: extremum seeking on the measured rod load) -------------
    extremum_cost: str = field(
        default="cycle_peak",
        metadata=_m(
            "law 'extremum': the measured rod load it minimises: 'cycle_peak' (largest |R| of "
            "each cycle) or 'turning_points' (|R| at the turning points)",
            choices=EXTREMUM_COSTS,
            read_only=True,
        ),
    )
    extremum_initial_reference: float = field(
        default=0.0,
        metadata=_m(
            "law 'extremum': initial estimate of the best signed dead-centre load reference of "
            "the inner 'resonance' loop (> 0: slower, < 0: faster than resonance)",
            "N",
            -100.0,
            100.0,
            read_only=True,
        ),
    )
    extremum_dither: float = field(
        default=1.0,
        metadata=_m(
            "law 'extremum': largest square-wave dither amplitude on the reference (while "
            "travelling towards the optimum)",
            "N",
            0.0,
            100.0,
            min_inclusive=False,
        ),
    )
    extremum_dither_min: float = field(
        default=0.25,
        metadata=_m(
            "law 'extremum': smallest dither amplitude (once straddling the optimum)",
            "N",
            0.0,
            100.0,
            min_inclusive=False,
        ),
    )
    extremum_half_period: int = field(
        default=12,
        metadata=_m("law 'extremum': cycles per half period of the dither", "cycles", 2, 1000),
    )
    extremum_settle: int = field(
        default=5,
        metadata=_m(
            "law 'extremum': cycles after each dither switch left out of the cost average",
            "cycles",
            0,
            999,
        ),
    )
    extremum_gain: float = field(
        default=1.5,
        metadata=_m(
            "law 'extremum': reference change per unit of measured cost gradient, per dither "
            "period",
            "N",
            0.0,
            100.0,
        ),
    )
    extremum_max_step: float = field(
        default=0.75,
        metadata=_m(
            "law 'extremum': largest change of the reference per dither period (scaled by "
            "the dither amplitude over its largest value)",
            "N",
            0.0,
            100.0,
            min_inclusive=False,
        ),
    )
    extremum_reference_min: float = field(
        default=-8.0,
        metadata=_m("law 'extremum': lowest reference (fastest)", "N", -100.0, 100.0),
    )
    extremum_reference_max: float = field(
        default=8.0,
        metadata=_m("law 'extremum': highest reference (slowest)", "N", -100.0, 100.0),
    )
    # ---- start-up 'energy' (energy shaping against the separatrix, docs/beyond-the-paper.md) --
    startup: str = field(
        default="law",
        metadata=_m(
            "start-up: 'law' (the law's loop 1 raises the pulses until rotation, the paper) or "
            "'energy' (launches of energy_force ended at a model-based energy target: rotation "
            "without the nominal load, then the law takes over)",
            choices=STARTUP_NAMES,
            read_only=True,
        ),
    )
    energy_force: float = field(
        default=3.0,
        metadata=_m(
            "start-up 'energy': launch height (the actuator's peak force during start-up)",
            "N",
            0.0,
            1000.0,
            min_inclusive=False,
            read_only=True,
        ),
    )
    energy_arrival_load: float = field(
        default=0.0,
        metadata=_m(
            "start-up 'energy': signed axial rod load aimed for at the dead centres (0: the "
            "resonance speed, the spring carried by inertia alone)",
            "N",
            -100.0,
            16.0,
            read_only=True,
        ),
    )
    energy_pass_margin: float = field(
        default=0.005,
        metadata=_m(
            "start-up 'energy': a stroke goes over the dead centre only if a full launch could "
            "bring this much more energy than the target",
            "J",
            0.0,
            1.0,
            read_only=True,
        ),
    )
    energy_pump_margin: float = field(
        default=0.005,
        metadata=_m(
            "start-up 'energy': the strokes before it aim this far above the lowest "
            "turning-point energy from which the passing stroke is possible",
            "J",
            0.0,
            1.0,
            read_only=True,
        ),
    )
    energy_actuator_lead: float = field(
        default=0.0,
        metadata=_m(
            "start-up 'energy': actuator lag + delay whose work after a switch-off "
            "(≈ F v_p lead) is anticipated (0: ideal actuator); the initial value when "
            "energy_estimate_lead",
            "s",
            0.0,
            1.0,
            read_only=True,
        ),
    )
    energy_estimate_lead: bool = field(
        default=True,
        metadata=_m(
            "start-up 'energy': measure the lead from each launch (the area between the "
            "command and the applied force the plant reports)",
            read_only=True,
        ),
    )
    energy_max_lead: float = field(
        default=0.010,
        metadata=_m(
            "start-up 'energy': give up and leave the start-up to the law when the measured "
            "actuator lead exceeds this or varies by more than half between launches (command "
            "latency too long or too variable to place a stroke's energy)",
            "s",
            0.0,
            1.0,
            min_inclusive=False,
            read_only=True,
        ),
    )
    energy_start_delay: float = field(
        default=0.0,
        metadata=_m(
            "start-up 'energy': command nothing for this long after the first sample (a "
            "realtime graph on a loaded machine answers late while it is still starting up)",
            "s",
            0.0,
            100.0,
            read_only=True,
        ),
    )
    energy_handover: int = field(
        default=8,
        metadata=_m(
            "start-up 'energy': settling strokes once rotating (the law's profile, heights set "
            "from the energy at arrival) before the closed-loop law takes over",
            "strokes",
            1,
            10000,
            read_only=True,
        ),
    )
    # ---- the controller's model of the mechanism (start-up 'energy' only; Table 1) -----------
    model_k: float = _model_field("k")
    model_c: float = _model_field("c")
    model_m_r: float = _model_field("m_r")
    model_m_l: float = _model_field("m_l")
    model_m_p: float = _model_field("m_p")
    model_I_r: float = _model_field("I_r")  # noqa: N815 (Table 1's symbol, as PlantParams.I_r)
    model_I_l: float = _model_field("I_l")  # noqa: N815 (Table 1's symbol, as PlantParams.I_l)
    model_g: float = _model_field("g")
    model_inertia_convention: str = _model_field("inertia_convention")
    # ---- detection ----------------------------------------------------------------------------
    tp_velocity_hysteresis: float = field(
        default=0.0,
        metadata=_m(
            "turning points: |v_p| below this does not count as reversed (0: exact sign test; "
            "raise with velocity noise)",
            "m/s",
            0.0,
            10.0,
            read_only=True,
        ),
    )
    tp_position_hysteresis: float = field(
        default=0.0,
        metadata=_m(
            "turning points: retreat of x_p from its extreme needed to confirm a reversal "
            "(0: none; a few noise standard deviations with encoder noise)",
            "m",
            0.0,
            1.0,
            read_only=True,
        ),
    )
    tp_min_interval: float = field(
        default=0.02,
        metadata=_m(
            "turning points: minimum time between two of them (no double detections)",
            "s",
            0.0,
            10.0,
            read_only=True,
        ),
    )
    rotation_angle_hysteresis: float = field(
        default=0.01,
        metadata=_m(
            "rotation: a dead centre counts as passed this far beyond it, and a retreat of this "
            "much counts as turning back (0.01 rad: well under one 1 ms sample of a rotating "
            "crank, several times the encoder noise the rig model offers)",
            "rad",
            0.0,
            1.0,
            read_only=True,
        ),
    )
    rotation_timeout: float = field(
        default=1.0,
        metadata=_m(
            "rotation: longest time between dead-centre passages that still counts as rotating",
            "s",
            0.0,
            100.0,
            min_inclusive=False,
            read_only=True,
        ),
    )
    r: float = field(
        default=0.0221,
        metadata=_m(
            "crank radius (Table 1: 22.1 mm): dead centres at x_p = -r and +r",
            "m",
            0.0,
            10.0,
            min_inclusive=False,
            read_only=True,
        ),
    )
    l: float = field(
        default=0.127,
        metadata=_m(
            "connecting rod length (Table 1: 127 mm): mid-stroke x_p(90°) = sqrt(l² - r²) - l",
            "m",
            0.0,
            10.0,
            min_inclusive=False,
            read_only=True,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.r < self.l:
            raise ParameterError(
                f"parameter 'r' = {self.r!r} m must be below the connecting rod length "
                f"'l' = {self.l!r} m"
            )
        if self.pulse_min > self.pulse_max:
            raise ParameterError(
                f"parameter 'pulse_min' = {self.pulse_min!r} N is above the limit "
                f"'pulse_max' = {self.pulse_max!r} N"
            )
        if self.extremum_reference_min > self.extremum_reference_max:
            raise ParameterError(
                f"parameter 'extremum_reference_min' = {self.extremum_reference_min!r} N is above "
                f"the limit 'extremum_reference_max' = {self.extremum_reference_max!r} N"
            )
        if self.extremum_dither_min > self.extremum_dither:
            raise ParameterError(
                f"parameter 'extremum_dither_min' = {self.extremum_dither_min!r} N is above the "
                f"limit 'extremum_dither' = {self.extremum_dither!r} N"
            )
        if self.extremum_settle >= self.extremum_half_period:
            raise ParameterError(
                f"parameter 'extremum_settle' = {self.extremum_settle!r} cycles must be below "
                f"'extremum_half_period' = {self.extremum_half_period!r} cycles (nothing left "
                "to measure)"
            )
        if self.mode == "closed_loop":
            for name, magnitude in (
                ("pulse_positive", self.pulse_positive),
                ("pulse_negative", -self.pulse_negative),
            ):
                if not self.pulse_min <= magnitude <= self.pulse_max:
                    raise ParameterError(
                        f"parameter {name!r} = {getattr(self, name)!r} N: its magnitude must lie "
                        f"within the limits pulse_min = {self.pulse_min!r} N and "
                        f"pulse_max = {self.pulse_max!r} N in closed loop"
                    )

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

    def model(self) -> PlantParams:
        """The controller's model of the mechanism (``r``, ``l`` and the ``model_*`` fields).

        :raises ParameterError: the model is not a valid mechanism.
        """
        values = {name: getattr(self, f"model_{name}") for name in MODEL_KEYS}
        return PlantParams(r=self.r, l=self.l, **values)

    def to_mapping(self) -> dict[str, Any]:
        """``{name: value}`` of every field (the inverse of :meth:`from_mapping`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


def parameter_specs() -> Iterator[ParamSpec]:
    """Iterate over the fields of :class:`ControllerParams` with their metadata, in order."""
    return _table_specs(ControllerParams)


#: Names of all core parameters (the keys of the controller YAML that the core owns).
CORE_KEYS: frozenset[str] = frozenset(f.name for f in fields(ControllerParams))

#: The controller's default parameter file in the source tree.
DEFAULT_YAML = Path(__file__).resolve().parents[1] / "config" / "controller.yaml"
