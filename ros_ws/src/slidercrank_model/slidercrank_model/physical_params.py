"""Table 1 of the paper as one frozen, validated parameter set (SI units).

The table below is the single source of truth for the plant's physics parameters: the dataclass
fields carry their description, unit, admissible range and whether they are read-only in their
``metadata``, so the ROS node can declare every parameter generically
(:func:`parameter_specs`) and offline code can load the same YAML file
(:func:`load_ros_params_yaml`, :meth:`PlantParams.from_mapping`).

Paper inconsistency (d): Table 1 leaves the maximum static spring force F_s,max blank; with the
spring at rest at half stroke it is reached at the dead centres, F_s,max = k r = 16.8 N
(:attr:`PlantParams.max_static_spring_force`), the "≈ 17 N" the paper quotes in section 3.
"""

from __future__ import annotations

from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from slidercrank_interface.table import (
    ParameterError,
    ParamSpec,
    check_fields,
    coerce_mapping,
    field_meta,
    load_ros_params_yaml,
)
from slidercrank_interface.table import parameter_specs as _table_specs

#: Inertia conventions of the connecting rod (issue 3 (a), see :mod:`slidercrank_model.dynamics`).
INERTIA_CONVENTIONS: tuple[str, ...] = ("paper", "consistent")


# Physical constants are read-only: changing a mass mid-run would make the state jump
# inconsistently; a different mechanism is a new configuration (node restart / reset).
@dataclass(frozen=True, slots=True)
class PlantParams:
    """Slider-crank mechanism of the paper's Table 1, SI units.

    Validated once at construction; every error names the parameter, its value and the limit.
    """

    r: float = field(
        default=0.0221,
        metadata=field_meta(
            "crank radius, pivot to crank pin (Table 1: 22.1 mm)",
            "m",
            0.0,
            10.0,
            min_inclusive=False,
        ),
    )
    l: float = field(
        default=0.127,
        metadata=field_meta(
            "connecting rod length, pin to pin (Table 1: 127 mm)",
            "m",
            0.0,
            10.0,
            min_inclusive=False,
        ),
    )
    k: float = field(
        default=760.0,
        metadata=field_meta("spring stiffness on the slider (Table 1)", "N/m", 0.0, 1.0e7),
    )
    c: float = field(
        default=1.0,
        metadata=field_meta("damping coefficient on the slider, C (Table 1)", "N s/m", 0.0, 1.0e5),
    )
    m_r: float = field(
        default=0.017,
        metadata=field_meta("crank rod mass (Table 1)", "kg", 0.0, 1.0e4, min_inclusive=False),
    )
    m_l: float = field(
        default=0.099,
        metadata=field_meta("connecting rod mass (Table 1)", "kg", 0.0, 1.0e4, min_inclusive=False),
    )
    m_p: float = field(
        default=0.72,
        metadata=field_meta(
            "piston (slider) mass (Table 1)", "kg", 0.0, 1.0e4, min_inclusive=False
        ),
    )
    I_r: float = field(
        default=2.94e-6,
        metadata=field_meta(
            "crank polar inertia about the pivot (Table 1: 2.94 kg mm^2)",
            "kg m^2",
            0.0,
            1.0e3,
            min_inclusive=False,
        ),
    )
    I_l: float = field(
        default=533e-6,
        metadata=field_meta(
            "connecting rod polar inertia as in Table 1 (533 kg mm^2 = m_l l^2/3, about the rod's "
            "end); see inertia_convention",
            "kg m^2",
            0.0,
            1.0e3,
            min_inclusive=False,
        ),
    )
    g: float = field(
        default=9.81,
        metadata=field_meta(
            "gravitational acceleration in the mechanism plane, along -y (0 allowed)",
            "m/s^2",
            0.0,
            100.0,
        ),
    )
    l_0: float = field(
        default=0.050,
        metadata=field_meta(
            "natural spring length at half stroke (Table 1; enters no "
            "equation, kept for completeness)",
            "m",
            0.0,
            100.0,
        ),
    )
    inertia_convention: str = field(
        default="paper",
        metadata=field_meta(
            "connecting rod inertia: 'paper' uses I_l as printed in Eq. 2 (double counts the "
            "rod, reproduces the paper), 'consistent' uses the centroidal I_l - m_l (l/2)^2",
            "",
            choices=INERTIA_CONVENTIONS,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)
        if not self.r < self.l:
            raise ParameterError(
                f"parameter 'r' = {self.r!r} m must be below the connecting rod length "
                f"'l' = {self.l!r} m (the mechanism could not pass its dead centres)"
            )
        if self.inertia_convention == "consistent" and self.rod_centroidal_inertia < 0.0:
            raise ParameterError(
                f"parameter 'I_l' = {self.I_l!r} kg m^2 is below the limit m_l (l/2)^2 = "
                f"{self.m_l * (0.5 * self.l) ** 2!r} kg m^2 required by inertia_convention "
                "'consistent' (the centroidal inertia I_l - m_l (l/2)^2 would be negative)"
            )

    # ---- derived quantities -------------------------------------------------------------------

    @property
    def rod_centroidal_inertia(self) -> float:
        """Centroidal inertia of the rod implied by Table 1, I_l − m_l (l/2)² [kg m²]."""
        return self.I_l - self.m_l * (0.5 * self.l) ** 2

    @property
    def rod_tilt_inertia(self) -> float:
        """Inertia multiplying ½ φ̇² in T (Eq. 1) for the selected convention [kg m²].

        'paper': I_l as printed; 'consistent': the centroidal inertia, because T already holds
        ½ m_l v_COM² (König's theorem).
        """
        if self.inertia_convention == "paper":
            return self.I_l
        return self.rod_centroidal_inertia

    @property
    def max_static_spring_force(self) -> float:
        """F_s,max = k r [N], left blank in Table 1 (paper inconsistency (d))."""
        return self.k * self.r

    # ---- loading ------------------------------------------------------------------------------

    @classmethod
    def from_mapping(
        cls, mapping: Mapping[str, Any], *, ignore_unknown: Collection[str] = frozenset()
    ) -> PlantParams:
        """Build from a ``{name: value}`` mapping; missing names keep the Table 1 default.

        :param mapping: parameter values, SI units.
        :param ignore_unknown: names that are not physics parameters but may legitimately be
            present (e.g. the node's own keys); any other unknown name is an error.
        :raises ParameterError: unknown key, wrong type or failed validation.
        """
        return cls(**coerce_mapping(cls, mapping, ignore_unknown=ignore_unknown))

    @classmethod
    def from_ros_yaml(
        cls,
        path: str | Path,
        node_name: str = "slidercrank_plant",
        *,
        ignore_unknown: Collection[str] | None = None,
    ) -> PlantParams:
        """Load from a ROS 2 parameter file (see :func:`load_ros_params_yaml`).

        :param ignore_unknown: non-physics keys to skip; ``None`` skips every key that is not a
            physics parameter (the node's keys share the file), at the price of not catching a
            misspelt physics key — pass the node's key set to catch those.
        """
        raw = load_ros_params_yaml(path, node_name)
        if ignore_unknown is None:
            ignore_unknown = frozenset(raw) - PHYSICS_KEYS
        return cls.from_mapping(raw, ignore_unknown=ignore_unknown)

    def to_mapping(self) -> dict[str, Any]:
        """``{name: value}`` of every field (the inverse of :meth:`from_mapping`)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


#: Names of all physics parameters (keys of the plant YAML that :class:`PlantParams` owns).
PHYSICS_KEYS: frozenset[str] = frozenset(f.name for f in fields(PlantParams))


def parameter_specs(cls: type = PlantParams) -> Iterator[ParamSpec]:
    """The rows of a parameter table (:func:`slidercrank_interface.table.parameter_specs`);
    default :class:`PlantParams`."""
    return _table_specs(cls)
