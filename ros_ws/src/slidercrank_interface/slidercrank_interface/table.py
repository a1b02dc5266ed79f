"""Parameter tables: frozen dataclasses whose fields carry description, unit, range and flags.

One table gives the ROS parameter descriptors (:mod:`slidercrank_interface.ros_params`), loads
offline from the same YAML file (:func:`load_ros_params_yaml`, :func:`coerce_mapping`) and refuses
typos naming key, value and limit (:func:`check_fields`). No rclpy, no physics: the plant's
:class:`~slidercrank_model.params.PlantParams`, the controller's and the nodes' tables use it.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or out of its admissible range."""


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


def parameter_specs(cls: type) -> Iterator[ParamSpec]:
    """Iterate over the fields of a parameter dataclass with their metadata, in table order.

    :param cls: a dataclass whose fields carry :func:`field_meta` metadata (e.g.
        :class:`slidercrank_model.params.PlantParams`).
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
    :meth:`slidercrank_model.params.PlantParams.from_mapping`) and return the constructor keyword
    arguments."""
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
