"""Parameter tables: frozen dataclasses whose fields carry description, unit, range and flags.

One table gives the ROS parameter descriptors (:mod:`slidercrank_interface.ros_params`), loads
offline from the same YAML file (:func:`load_ros_params_yaml`, :func:`coerce_mapping`) and refuses
typos naming key, value and limit (:func:`check_fields`). No rclpy, no physics: the plant's
:class:`~slidercrank_model.physical_params.PlantParams`, the controller's and the nodes'
tables use it.

A field declared with :func:`sub_table` holds another table: its fields are the parameters
``<field>.<name>`` (as ros2_controllers' nested parameter YAML, ``linear.x.has_velocity_limits``),
given in a YAML file nested or dotted, and the sub-table validates itself when it is built.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Iterator, Mapping
from dataclasses import dataclass, field, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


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


def sub_table(cls: type, description: str = "") -> Any:
    """A table field whose value is the table ``cls`` (default ``cls()``): its parameters are
    ``<field>.<name>``.

    :param cls: a parameter dataclass (fields with :func:`field_meta`, possibly sub-tables).
    :param description: prefixed to each of its parameters' descriptions.
    """
    return field(default_factory=cls, metadata={"table": cls, "description": description})


def _sub_table(f: Any) -> type | None:
    cls: type | None = f.metadata.get("table")
    return cls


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


# tuple[str, ...]: a string array (topic lists); a tuple, so the frozen table stays hashable.
_TYPES: dict[str, type] = {
    "float": float,
    "str": str,
    "int": int,
    "bool": bool,
    "tuple[str, ...]": tuple,
}


def _field_type(f: Any) -> type:
    # With postponed annotations f.type is the annotation's text.
    return _TYPES[f.type] if isinstance(f.type, str) else f.type


def parameter_specs(cls: type, prefix: str = "", described: str = "") -> Iterator[ParamSpec]:
    """Iterate over the fields of a parameter dataclass with their metadata, in table order.

    A sub-table's fields come in its place, named ``<field>.<name>`` (recursively).

    :param cls: a dataclass whose fields carry :func:`field_meta` metadata (e.g.
        :class:`slidercrank_model.physical_params.PlantParams`) or are :func:`sub_table` fields.
    :param prefix: prepended to every name (``"model."``).
    :param described: prepended to every description.
    """
    for f in fields(cls):
        md = f.metadata
        sub = _sub_table(f)
        if sub is not None:
            text = f"{described}{md['description']}: " if md["description"] else described
            yield from parameter_specs(sub, f"{prefix}{f.name}.", text)
            continue
        yield ParamSpec(
            name=prefix + f.name,
            type=_field_type(f),
            default=f.default,
            description=described + md["description"],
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
    after the node (``node``, ``/node`` or ``/namespace/node``) overrides it, key by key; nested
    mappings become dotted names (``model: {k: 760.0}`` is ``model.k``, as rcl reads it).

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
        merged.update(flatten(params))
        found = True
    if not found:
        raise ParameterError(
            f"parameter file {str(path)!r} has no '/**' or {node_name!r} section with "
            "'ros__parameters'"
        )
    return merged


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``mapping`` with nested mappings turned into dotted names (``{"a": {"b": 1}}`` ->
    ``{"a.b": 1}``), as rcl reads a parameter file."""
    flat: dict[str, Any] = {}
    for key, value in mapping.items():
        if isinstance(value, Mapping):
            flat.update(flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def coerce_mapping(
    cls: type,
    mapping: Mapping[str, Any],
    *,
    ignore_unknown: Collection[str] = frozenset(),
    base: Any = None,
    prefix: str = "",
) -> dict[str, Any]:
    """Check the keys and types of ``mapping`` against the fields of ``cls`` (see
    :meth:`slidercrank_model.physical_params.PlantParams.from_mapping`) and return the constructor
    keyword arguments.

    Keys of a sub-table are ``<field>.<name>`` (or a nested mapping under ``<field>``); its
    keyword argument is the sub-table built from them (over ``base``'s sub-table if given, else
    over its defaults), validated by its own class.

    :param base: an instance of ``cls`` whose sub-tables the changes apply to.
    :param prefix: the name of ``cls``'s sub-table in the enclosing table, for messages.
    """
    plain = {f.name: f for f in fields(cls) if _sub_table(f) is None}
    subs = {f.name: cls_ for f in fields(cls) if (cls_ := _sub_table(f)) is not None}
    kwargs: dict[str, Any] = {}
    nested: dict[str, dict[str, Any]] = {}
    for key, value in flatten(mapping).items():
        head, dot, rest = key.partition(".")
        if dot and head in subs:
            nested.setdefault(head, {})[rest] = value
        elif key in plain:
            kwargs[key] = _coerce(prefix + key, value, _field_type(plain[key]))
        elif key not in ignore_unknown:
            known = [s.name for s in parameter_specs(cls)]
            raise ParameterError(
                f"unknown parameter {prefix + key!r} (= {value!r}) for {cls.__name__}; known "
                f"parameters: {', '.join(sorted(prefix + k for k in known))}"
            )
    for head, values in nested.items():
        sub_cls, name = subs[head], f"{prefix}{head}."
        sub_base = getattr(base, head) if base is not None else None
        args = coerce_mapping(sub_cls, values, base=sub_base, prefix=name)
        try:
            kwargs[head] = replace(sub_base, **args) if sub_base is not None else sub_cls(**args)
        except ParameterError as exc:
            # The sub-table names its own fields; say where they are in this table.
            raise ParameterError(str(exc).replace("parameter '", f"parameter '{name}")) from exc
    return kwargs


def replaced(table: T, changes: Mapping[str, Any]) -> T:
    """``table`` with ``changes`` (dotted or nested keys into sub-tables) applied and validated:
    :func:`dataclasses.replace` for a table with sub-tables.

    :raises ParameterError: an unknown key, a value of the wrong type or outside its limits.
    """
    return replace(table, **coerce_mapping(type(table), changes, base=table))  # type: ignore[type-var]


def coerce_flat(cls: type, mapping: Mapping[str, Any]) -> dict[str, Any]:
    """The keys and types of ``mapping`` checked against every parameter of ``cls`` (nested or
    dotted keys), returned as ``{dotted name: value}`` (what :func:`to_mapping` gives; the
    table checks the ranges when it is built from it with :func:`coerce_mapping`).

    :raises ParameterError: an unknown key or a value of the wrong type.
    """
    specs = {s.name: s for s in parameter_specs(cls)}
    out: dict[str, Any] = {}
    for key, value in flatten(mapping).items():
        if key not in specs:
            raise ParameterError(
                f"unknown parameter {key!r} (= {value!r}) for {cls.__name__}; known parameters: "
                f"{', '.join(sorted(specs))}"
            )
        out[key] = _coerce(key, value, specs[key].type)
    return out


def to_mapping(table: Any) -> dict[str, Any]:
    """``{name: value}`` of every parameter of ``table``, sub-tables' as ``<field>.<name>``
    (the inverse of :func:`coerce_mapping`)."""
    flat: dict[str, Any] = {}
    for f in fields(table):
        value = getattr(table, f.name)
        if _sub_table(f) is not None:
            flat.update({f"{f.name}.{k}": v for k, v in to_mapping(value).items()})
        else:
            flat[f.name] = value
    return flat


def value_of(table: Any, name: str) -> Any:
    """The value of parameter ``name`` (dotted into sub-tables) of ``table``."""
    for part in name.split("."):
        table = getattr(table, part)
    return table


def check_fields(obj: Any) -> None:
    """Validate every field of a parameter dataclass instance against its metadata.

    :raises ParameterError: naming the field, its value and the violated limit.
    """
    for f in fields(obj):
        sub = _sub_table(f)
        if sub is None:
            _check_field(f.name, getattr(obj, f.name), f.metadata, _field_type(f))
        elif not (is_dataclass(getattr(obj, f.name)) and isinstance(getattr(obj, f.name), sub)):
            # A sub-table validated itself when it was built; only its type is left to check.
            raise ParameterError(
                f"parameter table {f.name!r} = {getattr(obj, f.name)!r} is not a {sub.__name__}"
            )


def _coerce(key: str, value: Any, expected: type) -> Any:
    if expected is tuple:
        if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
            raise ParameterError(
                f"parameter {key!r} = {value!r} has type {type(value).__name__}, expected a "
                "list of strings"
            )
        return tuple(value)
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
    if ftype is tuple:
        if not (isinstance(value, tuple) and all(isinstance(v, str) for v in value)):
            raise ParameterError(f"parameter {name!r} = {value!r} is not a list of strings")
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
