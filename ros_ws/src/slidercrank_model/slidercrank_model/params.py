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

import math
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

#: Inertia conventions of the connecting rod (issue 3 (a), see :mod:`slidercrank_model.dynamics`).
INERTIA_CONVENTIONS: tuple[str, ...] = ("paper", "consistent")


class ParameterError(ValueError):
    """A plant parameter is missing, unknown, of the wrong type or out of its admissible range."""


def field_meta(
    description: str,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    min_inclusive: bool = True,
    read_only: bool = True,
    choices: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Metadata of one parameter-table field (pass as ``dataclasses.field(metadata=...)``).

    :param description: what the parameter is, for humans and the ROS parameter descriptor.
    :param unit: SI unit ("" for dimensionless, boolean or text).
    :param minimum: lower limit (None: unbounded).
    :param maximum: upper limit (None: unbounded).
    :param min_inclusive: whether ``minimum`` itself is admissible.
    :param read_only: whether a running node may change it.
    :param choices: admissible values of a text parameter.
    """
    return {
        "description": description,
        "unit": unit,
        "min": minimum,
        "max": maximum,
        "min_inclusive": min_inclusive,
        "read_only": read_only,
        "choices": choices,
    }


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


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One row of the parameter table, for declaring it elsewhere (e.g. as a ROS parameter)."""

    name: str
    type: type
    default: Any
    description: str
    unit: str
    min: float | None
    max: float | None
    min_inclusive: bool
    read_only: bool
    choices: tuple[str, ...] | None


_TYPES: dict[str, type] = {"float": float, "str": str, "int": int, "bool": bool}


def _field_type(f: Any) -> type:
    # With postponed annotations f.type is the annotation's text.
    return _TYPES[f.type] if isinstance(f.type, str) else f.type


def parameter_specs(cls: type = PlantParams) -> Iterator[ParamSpec]:
    """Iterate over the fields of a parameter dataclass with their metadata, in table order.

    :param cls: :class:`PlantParams` (default) or another dataclass whose fields carry the same
        metadata (e.g. :class:`slidercrank_model.imperfection.RigParams`).
    """
    for f in fields(cls):
        md = f.metadata
        yield ParamSpec(
            name=f.name,
            type=_field_type(f),
            default=f.default,
            description=md["description"],
            unit=md["unit"],
            min=md["min"],
            max=md["max"],
            min_inclusive=md["min_inclusive"],
            read_only=md["read_only"],
            choices=md["choices"],
        )


#: Names of all physics parameters (keys of the plant YAML that :class:`PlantParams` owns).
PHYSICS_KEYS: frozenset[str] = frozenset(f.name for f in fields(PlantParams))


def load_ros_params_yaml(path: str | Path, node_name: str = "slidercrank_plant") -> dict[str, Any]:
    """Read the ``ros__parameters`` that apply to ``node_name`` from a ROS 2 parameter file.

    As ``--params-file`` does: the ``/**`` section applies to every node and a section named
    after the node (``node``, ``/node`` or ``/namespace/node``) overrides it.

    :raises ParameterError: unreadable file or no ``ros__parameters`` for the node.
    """
    import yaml  # the ROS node and bringup need it anyway; imported lazily for plain core use

    try:
        doc = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"cannot read parameter file {str(path)!r}: {exc}") from exc
    if not isinstance(doc, dict):
        raise ParameterError(f"parameter file {str(path)!r} is not a mapping of node sections")
    merged: dict[str, Any] = {}
    found = False
    wildcard = [v for k, v in doc.items() if k == "/**"]
    named = [
        v for k, v in doc.items() if k != "/**" and str(k).rstrip("/").split("/")[-1] == node_name
    ]
    for section in (*wildcard, *named):
        if not isinstance(section, dict) or "ros__parameters" not in section:
            raise ParameterError(
                f"parameter file {str(path)!r}: a node section lacks 'ros__parameters'"
            )
        params = section["ros__parameters"] or {}
        if not isinstance(params, dict):
            raise ParameterError(f"parameter file {str(path)!r}: 'ros__parameters' not a mapping")
        merged.update(params)
        found = True
    if not found:
        raise ParameterError(
            f"parameter file {str(path)!r} has no '/**' or {node_name!r} section with "
            "'ros__parameters'"
        )
    return merged


def coerce_mapping(
    cls: type, mapping: Mapping[str, Any], *, ignore_unknown: Collection[str] = frozenset()
) -> dict[str, Any]:
    """Check the keys and types of ``mapping`` against the fields of ``cls`` (see
    :meth:`PlantParams.from_mapping`) and return the constructor keyword arguments."""
    specs = {s.name: s for s in parameter_specs(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in mapping.items():
        if key not in specs:
            if key in ignore_unknown:
                continue
            raise ParameterError(
                f"unknown parameter {key!r} (= {value!r}) for {cls.__name__}; known parameters: "
                f"{', '.join(sorted(specs))}"
            )
        kwargs[key] = _coerce(key, value, specs[key].type)
    return kwargs


def check_fields(obj: Any) -> None:
    """Validate every field of a parameter dataclass instance against its metadata.

    :raises ParameterError: naming the field, its value and the violated limit.
    """
    for f in fields(obj):
        _check_field(f.name, getattr(obj, f.name), f.metadata, _field_type(f))


def _coerce(key: str, value: Any, expected: type) -> Any:
    # bool is an int subclass: reject it explicitly, a YAML 'true' for a mass is a typo.
    if expected is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected a "
                "number (float)"
            )
        return float(value)
    if expected is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise ParameterError(
            f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected an integer"
        )
    if not isinstance(value, expected):
        raise ParameterError(
            f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected "
            f"{expected.__name__}"
        )
    return value


def _check_field(name: str, value: Any, md: Mapping[str, Any], ftype: type) -> None:
    unit = f" {md['unit']}" if md["unit"] else ""
    if md["choices"] is not None:
        if value not in md["choices"]:
            raise ParameterError(
                f"parameter {name!r} = {value!r} is not one of "
                f"{', '.join(map(repr, md['choices']))}"
            )
        return
    if ftype in (bool, str):
        if not isinstance(value, ftype):
            raise ParameterError(
                f"parameter {name!r} = {value!r} has type {type(value).__name__}, expected "
                f"{ftype.__name__}"
            )
        return
    allowed = int if ftype is int else (int, float)
    if isinstance(value, bool) or not isinstance(value, allowed):
        raise ParameterError(
            f"parameter {name!r} = {value!r} has type {type(value).__name__}, expected "
            f"{'an integer' if ftype is int else 'a number'}"
        )
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name!r} = {value!r} is not a finite number")
    lo, hi = md["min"], md["max"]
    if lo is not None:
        if md["min_inclusive"] and value < lo:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} is below the minimum {lo}{unit}"
            )
        if not md["min_inclusive"] and value <= lo:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} must be greater than {lo}{unit}"
            )
    if hi is not None and value > hi:
        raise ParameterError(
            f"parameter {name!r} = {value!r}{unit} is above the maximum {hi}{unit}"
        )
