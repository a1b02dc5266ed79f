"""Parameter tables: frozen dataclasses whose fields carry their own metadata.

Shared by the plant's :class:`~slidercrank_plant.params.PlantParams` pattern and the controller's
``ControllerParams``: every field's ``metadata`` holds its description, unit, admissible range,
choices and whether it is read-only, so

* a ROS node can declare each field as a parameter generically (:func:`parameter_specs`),
* offline code can load the same ROS 2 parameter YAML (:func:`load_ros_params_yaml`,
  :func:`from_mapping`),
* validation happens once, in ``__post_init__`` (:func:`check_fields`), with an error that names
  the parameter, its value and the limit.

Plain Python (no rclpy); PyYAML is imported only when a file is read.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Collection, Iterator, Mapping
from pathlib import Path
from typing import Any, TypeVar


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or out of its admissible range."""


T = TypeVar("T")

_TYPES: dict[str, type] = {"float": float, "int": int, "bool": bool, "str": str}


def field_meta(
    description: str,
    unit: str = "",
    minimum: float | None = None,
    maximum: float | None = None,
    *,
    min_inclusive: bool = True,
    max_inclusive: bool = True,
    read_only: bool = True,
    choices: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """Metadata of one table field (pass as ``dataclasses.field(metadata=...)``).

    :param description: what the parameter is, for humans and the ROS parameter descriptor.
    :param unit: SI unit ("" for dimensionless or text).
    :param minimum: lower limit (None: unbounded).
    :param maximum: upper limit (None: unbounded).
    :param min_inclusive: whether ``minimum`` itself is admissible.
    :param max_inclusive: whether ``maximum`` itself is admissible.
    :param read_only: whether a running node may change it.
    :param choices: admissible values of a text parameter.
    """
    return {
        "description": description,
        "unit": unit,
        "min": minimum,
        "max": maximum,
        "min_inclusive": min_inclusive,
        "max_inclusive": max_inclusive,
        "read_only": read_only,
        "choices": choices,
    }


@dataclasses.dataclass(frozen=True, slots=True)
class ParamSpec:
    """One row of a parameter table, for declaring it elsewhere (e.g. as a ROS parameter)."""

    name: str
    type: type
    default: Any
    description: str
    unit: str
    min: float | None
    max: float | None
    min_inclusive: bool
    max_inclusive: bool
    read_only: bool
    choices: tuple[str, ...] | None


def _field_type(cls: type, f: dataclasses.Field[Any]) -> type:
    if isinstance(f.type, type):
        return f.type
    hints = typing.get_type_hints(cls)
    hint = hints.get(f.name, f.type)
    if isinstance(hint, type):
        return hint
    if isinstance(hint, str) and hint in _TYPES:
        return _TYPES[hint]
    raise TypeError(f"field {f.name!r} of {cls.__name__} has unsupported type {hint!r}")


def parameter_specs(cls: type) -> Iterator[ParamSpec]:
    """Iterate over the fields of the table dataclass ``cls`` with their metadata, in order."""
    for f in dataclasses.fields(cls):
        md = f.metadata
        yield ParamSpec(
            name=f.name,
            type=_field_type(cls, f),
            default=f.default,
            description=md["description"],
            unit=md["unit"],
            min=md["min"],
            max=md["max"],
            min_inclusive=md["min_inclusive"],
            max_inclusive=md.get("max_inclusive", True),
            read_only=md["read_only"],
            choices=md["choices"],
        )


def coerce_value(key: str, value: Any, expected: type) -> Any:
    """Convert a loaded value to the field's type, refusing lossy or surprising conversions.

    An int is accepted for a float field (YAML ``1`` for ``1.0``); a bool is never a number (a YAML
    ``true`` for a gain is a typo), and a float is never an int.

    :raises ParameterError: the value has the wrong type.
    """
    if expected is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ParameterError(
                f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected a "
                "number (float)"
            )
        return float(value)
    if expected is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(
                f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected an "
                "integer"
            )
        return value
    if not isinstance(value, expected):
        raise ParameterError(
            f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected "
            f"{expected.__name__}"
        )
    return value


def check_field(name: str, value: Any, md: Mapping[str, Any]) -> None:
    """Validate one value against its metadata.

    :raises ParameterError: naming the parameter, its value and the violated limit.
    """
    unit = f" {md['unit']}" if md.get("unit") else ""
    if md.get("choices") is not None:
        if value not in md["choices"]:
            allowed = ", ".join(map(repr, md["choices"]))
            raise ParameterError(f"parameter {name!r} = {value!r} is not one of {allowed}")
        return
    if isinstance(value, str):
        return
    if isinstance(value, bool):
        return
    if not isinstance(value, int | float):
        raise ParameterError(
            f"parameter {name!r} = {value!r} has type {type(value).__name__}, expected a number"
        )
    if not math.isfinite(value):
        raise ParameterError(f"parameter {name!r} = {value!r} is not a finite number")
    lo, hi = md.get("min"), md.get("max")
    if lo is not None:
        if md.get("min_inclusive", True) and value < lo:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} is below the minimum {lo}{unit}"
            )
        if not md.get("min_inclusive", True) and value <= lo:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} must be greater than {lo}{unit}"
            )
    if hi is not None:
        if md.get("max_inclusive", True) and value > hi:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} is above the maximum {hi}{unit}"
            )
        if not md.get("max_inclusive", True) and value >= hi:
            raise ParameterError(
                f"parameter {name!r} = {value!r}{unit} must be less than {hi}{unit}"
            )


def check_fields(instance: Any) -> None:
    """Validate every field of a table dataclass instance (call from ``__post_init__``).

    :raises ParameterError: for the first field that fails, naming it, its value and the limit.
    """
    cls = type(instance)
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        expected = _field_type(cls, f)
        if expected is bool and not isinstance(value, bool):
            raise ParameterError(
                f"parameter {f.name!r} = {value!r} has type {type(value).__name__}, expected bool"
            )
        if expected is str and not isinstance(value, str):
            raise ParameterError(
                f"parameter {f.name!r} = {value!r} has type {type(value).__name__}, expected str"
            )
        if expected is int and (isinstance(value, bool) or not isinstance(value, int)):
            raise ParameterError(
                f"parameter {f.name!r} = {value!r} has type {type(value).__name__}, expected an "
                "integer"
            )
        check_field(f.name, value, f.metadata)


def from_mapping(
    cls: type[T],
    mapping: Mapping[str, Any],
    *,
    ignore_unknown: Collection[str] = frozenset(),
    what: str = "",
) -> T:
    """Build the table ``cls`` from ``{name: value}``; missing names keep their defaults.

    :param cls: the table dataclass.
    :param mapping: parameter values, SI units.
    :param ignore_unknown: names that may legitimately be present but belong to someone else
        (e.g. a node's own keys); any other unknown name is an error.
    :param what: noun for error messages (e.g. "controller"), default the class name.
    :raises ParameterError: unknown key, wrong type or failed validation.
    """
    specs = {s.name: s for s in parameter_specs(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in mapping.items():
        if key not in specs:
            if key in ignore_unknown:
                continue
            raise ParameterError(
                f"unknown {what or cls.__name__} parameter {key!r} (= {value!r}); known: "
                f"{', '.join(sorted(specs))}"
            )
        kwargs[key] = coerce_value(key, value, specs[key].type)
    return cls(**kwargs)


def to_mapping(instance: Any) -> dict[str, Any]:
    """``{name: value}`` of every field (the inverse of :func:`from_mapping`)."""
    return {f.name: getattr(instance, f.name) for f in dataclasses.fields(instance)}


def load_ros_params_yaml(path: str | Path, node_name: str) -> dict[str, Any]:
    """Read the ``ros__parameters`` that apply to ``node_name`` from a ROS 2 parameter file.

    As ``--params-file`` does: the ``/**`` section applies to every node and a section named
    after the node (``node``, ``/node`` or ``/namespace/node``) overrides it.

    :raises ParameterError: unreadable file or no ``ros__parameters`` for the node.
    """
    import yaml  # imported lazily: plain core use needs no YAML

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
