"""Declare parameter tables (frozen dataclasses with field metadata) as ROS 2 parameters.

The one place where a parameter table (:func:`slidercrank_model.physical_params.parameter_specs`)
meets rclpy: every field becomes a parameter with a descriptor (description with unit, range,
read-only flag), declared once. Overrides from ``--params-file`` / ``-p`` are validated by the table
itself *before* declaration, so a bad file fails with the table's message (key, value, limit) rather
than an rclpy exception, and keys that no table knows (typos) are errors too. A sub-table field
(:func:`slidercrank_interface.table.sub_table`) is declared as its parameters ``<field>.<name>``, as
rcl names the keys of a nested parameter file.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any, TypeVar

import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from slidercrank_interface.table import (
    ParameterError,
    ParamSpec,
    coerce_mapping,
    load_ros_params_yaml,
    parameter_specs,
    replaced,
    value_of,
)

T = TypeVar("T")

# Parameters every rclpy node may carry without declaring them.
IMPLICIT_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


def _descriptor(spec: ParamSpec) -> ParameterDescriptor:
    unit = f" [{spec.unit}]" if spec.unit else ""
    choices = f" (one of: {', '.join(spec.choices)})" if spec.choices else ""
    desc = ParameterDescriptor(
        description=f"{spec.description}{unit}{choices}", read_only=spec.read_only
    )
    if spec.type is tuple:
        desc.type = ParameterType.PARAMETER_STRING_ARRAY
    if spec.type is float and spec.min is not None and spec.max is not None:
        desc.floating_point_range = [
            FloatingPointRange(from_value=float(spec.min), to_value=float(spec.max), step=0.0)
        ]
    elif spec.type is int and spec.min is not None and spec.max is not None:
        desc.integer_range = [
            IntegerRange(from_value=int(spec.min), to_value=int(spec.max), step=1)
        ]
    return desc


_RCL_TRUE = frozenset({"true", "True", "TRUE", "yes", "Yes", "YES", "on", "On", "ON"})
_RCL_FALSE = frozenset({"false", "False", "FALSE", "no", "No", "NO", "off", "Off", "OFF"})


def _rule_value(text: str) -> Any:
    """A ``-p`` value typed as rcl's YAML parser types it (bool, integer, double, list, string)."""
    if text in _RCL_TRUE:
        return True
    if text in _RCL_FALSE:
        return False
    try:
        return int(text, 10)
    except ValueError:
        pass
    try:
        return float(text)
    except ValueError:
        pass
    if text.startswith("["):
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            return text
        if isinstance(value, list):
            return value
    return text


def _ros_options(argv: list[str], flags: tuple[str, ...]) -> Iterator[str]:
    """The values of the options ``flags`` in ``argv``'s ``--ros-args`` sections, in order."""
    in_ros = False
    i = 0
    while i < len(argv):
        arg = argv[i]
        if arg == "--ros-args":
            in_ros = True
        elif arg == "--":
            in_ros = False
        elif in_ros and arg in flags and i + 1 < len(argv):
            yield argv[i + 1]
            i += 1
        i += 1


def command_line_overrides(argv: list[str]) -> list[Parameter]:
    """The ``-p name:=value`` rules of ``argv``'s ``--ros-args`` sections, in order.

    rcl drops a ``-p`` rule silently when a ``--params-file`` gives the same key a value of
    another type (``--params-file plant.yaml -p force_limit:=abc`` starts with the file's 5.0).
    A node passes these rules as its explicit ``parameter_overrides``, which rclpy applies on
    top of rcl's merge: the command line wins, and its value is validated like any other.
    """
    rules: list[Parameter] = []
    for rule in _ros_options(argv, ("-p", "--param")):
        name, sep, value = rule.partition(":=")
        if sep and name and ":" not in name:
            rules.append(Parameter(name, value=_rule_value(value)))
    return rules


def value_from_arguments(argv: list[str], name: str, default: Any, node_name: str) -> Any:
    """The value parameter ``name`` of node ``node_name`` will take from ``argv``, read before
    ``rclpy.init``.

    As rcl merges them: the ``--params-file`` files in order, each read as
    :func:`slidercrank_interface.table.load_ros_params_yaml` reads it for the node (named
    ``node_name`` unless a ``__node:=`` remap renames it), then the ``-p name:=value`` rules
    (:func:`command_line_overrides`); ``default`` when none gives it. A file that cannot be
    read, or has no section for the node, is skipped (rcl reports the unreadable one at init).
    """
    for remap in _ros_options(argv, ("-r", "--remap")):
        target, sep, new_name = remap.partition("__node:=")
        if sep and target in ("", f"{node_name}:") and new_name:
            node_name = new_name
    value = default
    for path in _ros_options(argv, ("--params-file",)):
        try:
            params = load_ros_params_yaml(path, node_name)
        except ParameterError:
            continue
        if name in params:
            value = params[name]
    for rule in command_line_overrides(argv):
        if rule.name == name:
            value = rule.value
    return value


def overrides_of(node: Node) -> dict[str, Any]:
    """The parameter overrides given to ``node`` (``--params-file``, ``-p``), as plain values."""
    # rclpy keeps the overrides it parsed from the node's arguments here; there is no public
    # accessor in Jazzy, and re-parsing argv would miss overrides passed programmatically.
    return {name: p.value for name, p in node._parameter_overrides.items()}


def check_unknown(node: Node, tables: Iterable[type]) -> None:
    """Fail on override keys that none of ``tables`` declares (a typo must not pass silently).

    :raises ParameterError: naming the unknown key and its value.
    """
    known = set(IMPLICIT_PARAMETERS)
    for cls in tables:
        known.update(s.name for s in parameter_specs(cls))
    for key, value in sorted(overrides_of(node).items()):
        if key not in known:
            raise ParameterError(
                f"unknown parameter {key!r} (= {value!r}) for node {node.get_name()!r}; "
                f"known: {', '.join(sorted(known - IMPLICIT_PARAMETERS))}"
            )


def declare_table(node: Node, cls: type[T]) -> T:
    """Declare every parameter of ``cls`` (sub-tables' as ``<field>.<name>``) on ``node`` and
    return the validated table.

    :raises ParameterError: an override of the wrong type or outside its limits.
    """
    specs = list(parameter_specs(cls))
    given = overrides_of(node)
    names = {s.name for s in specs}
    mine = {k: v for k, v in given.items() if k in names}
    table = cls(**coerce_mapping(cls, mine))  # validates with the table's own messages
    for spec in specs:
        value = value_of(table, spec.name)
        if spec.type is tuple:
            # rclpy infers [] as a byte array: an empty string array is declared by its type.
            value = list(value) if value else Parameter.Type.STRING_ARRAY
        node.declare_parameter(spec.name, value, _descriptor(spec), ignore_override=True)
    return table


def updated_table(table: T, changes: dict[str, Any]) -> T:
    """``table`` with ``changes`` applied and validated (for on-set-parameters callbacks).

    :raises ParameterError: a changed value of the wrong type or outside its limits.
    """
    names = {s.name for s in parameter_specs(type(table))}
    mine = {k: v for k, v in changes.items() if k in names}
    return replaced(table, mine)
