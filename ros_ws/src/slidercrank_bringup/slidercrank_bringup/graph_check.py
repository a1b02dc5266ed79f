"""The whole graph file checked before any process starts (no rclpy here).

Every node: its executable exists (and is executable), its name and namespace are legal ROS
names, its remaps are ``FROM:=TO`` of legal names, and, for the project's own executables, every
parameter its parameter files and overrides give is checked against the node's parameter tables
(the same tables the node declares: key, type and limit, with the table's own message). A rig
driver's executable is checked for existence only; its parameters are its own.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from slidercrank_bringup.graph import GraphConfigError, NodeSpec
from slidercrank_interface.cli_args import topic_name_problem
from slidercrank_interface.table import (
    ParameterError,
    coerce_mapping,
    load_ros_params_yaml,
    parameter_specs,
)

# rcl's rules (rcl/validate_topic_name.c, rmw/validate_namespace.c, validate_node_name.c): a
# token is letters, digits and underscores and does not start with a digit.
_TOKEN = r"[A-Za-z_][A-Za-z0-9_]*"
_NODE_NAME = re.compile(rf"^{_TOKEN}$")
_NAMESPACE = re.compile(rf"^(/|(/{_TOKEN})+)$")
# ROS parameters every node has besides its table's (rclpy declares them itself).
_IMPLICIT = frozenset({"use_sim_time", "start_type_description_service"})


def _plant_tables() -> tuple[type, ...]:
    from slidercrank_plant.emulated import TABLES  # the emulator's, as its node declares them

    return tuple(TABLES)


def _controller_tables() -> tuple[type, ...]:
    from slidercrank_controller.control_params import ControllerParams
    from slidercrank_controller.node_config import ControllerNodeParams

    return (ControllerParams, ControllerNodeParams)


#: The project's executables whose parameters the runner checks: (default node name, tables).
TABLES: dict[str, tuple[str, Callable[[], tuple[type, ...]]]] = {
    "slidercrank-plant": ("plant", _plant_tables),
    "slidercrank-controller": ("controller", _controller_tables),
}


def check_names(spec: NodeSpec) -> None:
    """The node's name, namespace and remaps are legal ROS names.

    :raises GraphConfigError: naming the node, the field and the value.
    """
    if spec.name is not None and not _NODE_NAME.match(spec.name):
        raise GraphConfigError(
            f"node {spec.key!r}: name {spec.name!r} is not a legal node name "
            "(letters, digits, '_', not starting with a digit)"
        )
    if spec.namespace is not None and not _NAMESPACE.match(spec.namespace):
        raise GraphConfigError(
            f"node {spec.key!r}: namespace {spec.namespace!r} is not a legal namespace "
            "('/' or /token/token..., tokens of letters, digits, '_', not starting with a digit)"
        )
    for a, b in spec.remaps.items():
        for name in (a, b):
            if (problem := topic_name_problem(name)) is not None:
                raise GraphConfigError(f"node {spec.key!r}: remap {a!r}: {b!r}: {problem}")


def node_parameters(spec: NodeSpec, node_name: str) -> dict[str, Any]:
    """What the node's parameter files and overrides give it, as rcl merges them (flat keys).

    :raises GraphConfigError: a parameter file without a section for the node.
    """
    name = spec.name or node_name
    merged: dict[str, Any] = {}
    for f in spec.params_files:
        try:
            merged.update(load_ros_params_yaml(f, name))
        except ParameterError as exc:
            raise GraphConfigError(f"node {spec.key!r}: {exc}") from exc
    merged.update(spec.parameters)
    return merged


def check_parameters(spec: NodeSpec, tables: tuple[type, ...], node_name: str) -> None:
    """Every parameter of the node against its tables: no unknown key, types and limits.

    :raises GraphConfigError: the first problem, with the table's own message.
    """
    given = node_parameters(spec, node_name)
    known: dict[type, set[str]] = {t: {s.name for s in parameter_specs(t)} for t in tables}
    every = set().union(*known.values())
    for key, value in sorted(given.items()):
        if key not in every and key not in _IMPLICIT:
            close = difflib.get_close_matches(key, sorted(every), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise GraphConfigError(
                f"node {spec.key!r}: unknown parameter {key!r} (= {value!r}) for "
                f"{spec.executable}{hint}"
            )
    for cls in tables:
        mine = {k: v for k, v in given.items() if k in known[cls]}
        try:
            cls(**coerce_mapping(cls, mine))
        except (ParameterError, TypeError, ValueError) as exc:
            raise GraphConfigError(f"node {spec.key!r}: {exc}") from exc


def check_graph(specs: Mapping[str, NodeSpec]) -> None:
    """The whole graph file, before any process starts (see the module docstring).

    :raises GraphConfigError: the first problem found, one line naming the node.
    """
    # The cheap checks of every node first: a misspelt executable is found without importing
    # the parameter tables (the plant's pull in scipy).
    for spec in specs.values():
        check_names(spec)
        spec.executable_path()
    for spec in specs.values():
        entry = TABLES.get(Path(spec.executable).name)
        if entry is not None:
            node_name, tables = entry
            check_parameters(spec, tables(), node_name)
