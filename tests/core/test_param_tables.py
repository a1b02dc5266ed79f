"""Core tier: the parameter-table machinery with nested sub-tables (slidercrank_interface.table).

A sub-table field is a table of its own: its parameters are ``<field>.<name>``, given nested or
dotted, validated by its own class, and the enclosing table's messages name the dotted key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pytest

from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams, parameter_specs
from slidercrank_controller.laws import ResonanceConfig
from slidercrank_interface.table import (
    ParameterError,
    check_fields,
    coerce_flat,
    coerce_mapping,
    field_meta,
    flatten,
    load_ros_params_yaml,
    replaced,
    sub_table,
    to_mapping,
    value_of,
)
from slidercrank_interface.table import parameter_specs as table_specs
from slidercrank_model.physical_params import PlantParams
from slidercrank_model.physical_params import parameter_specs as plant_specs


@dataclass(frozen=True, slots=True)
class Axis:
    max_velocity: float = field(
        default=1.0, metadata=field_meta("largest speed", "m/s", 0.0, 10.0, read_only=False)
    )
    has_limits: bool = field(default=True, metadata=field_meta("limits apply"))

    def __post_init__(self) -> None:
        check_fields(self)


@dataclass(frozen=True, slots=True)
class Linear:
    x: Axis = sub_table(Axis, "x axis")
    y: Axis = sub_table(Axis, "y axis")


@dataclass(frozen=True, slots=True)
class Drive:
    """ros2_controllers' diff-drive layout: ``linear.x.max_velocity``."""

    rate: float = field(default=50.0, metadata=field_meta("update rate", "Hz", 1.0, 1000.0))
    linear: Linear = sub_table(Linear, "linear motion")

    def __post_init__(self) -> None:
        check_fields(self)


def test_sub_tables_give_dotted_parameters_with_prefixed_descriptions():
    specs = {s.name: s for s in table_specs(Drive)}
    assert list(specs) == [
        "rate",
        "linear.x.max_velocity",
        "linear.x.has_limits",
        "linear.y.max_velocity",
        "linear.y.has_limits",
    ]
    spec = specs["linear.y.max_velocity"]
    assert spec.description == "linear motion: y axis: largest speed"
    assert (spec.type, spec.unit, spec.min, spec.max, spec.read_only) == (
        float,
        "m/s",
        0.0,
        10.0,
        False,
    )
    assert specs["linear.x.has_limits"].read_only is True


def test_nested_and_dotted_keys_build_the_same_table():
    nested = Drive(**coerce_mapping(Drive, {"linear": {"x": {"max_velocity": 2.5}}}))
    dotted = Drive(**coerce_mapping(Drive, {"linear.x.max_velocity": 2.5}))
    assert nested == dotted
    assert nested.linear.x == Axis(2.5)
    assert Drive(**coerce_mapping(Drive, {"linear.x.max_velocity": 2})).linear.x == Axis(2.0)
    assert nested.linear.y == Axis() and nested.rate == 50.0
    assert to_mapping(nested) == {
        "rate": 50.0,
        "linear.x.max_velocity": 2.5,
        "linear.x.has_limits": True,
        "linear.y.max_velocity": 1.0,
        "linear.y.has_limits": True,
    }
    assert value_of(nested, "linear.x.max_velocity") == 2.5
    assert Drive(**coerce_mapping(Drive, to_mapping(nested))) == nested


def test_errors_name_the_dotted_key_value_and_limit():
    with pytest.raises(
        ParameterError, match=r"'linear\.x\.max_velocity' = 11\.0 m/s is above the maximum 10\.0"
    ):
        coerce_mapping(Drive, {"linear.x.max_velocity": 11.0})
    with pytest.raises(ParameterError, match=r"'linear\.y\.has_limits' = 1 has type int"):
        coerce_mapping(Drive, {"linear": {"y": {"has_limits": 1}}})
    with pytest.raises(ParameterError, match=r"unknown parameter 'linear\.z\.max_velocity'"):
        coerce_mapping(Drive, {"linear.z.max_velocity": 1.0})
    with pytest.raises(ParameterError, match=r"unknown parameter 'linear\.x\.max_speed'"):
        coerce_flat(Drive, {"linear": {"x": {"max_speed": 1.0}}})
    with pytest.raises(ParameterError, match=r"'linear' = 3 is not a Linear"):
        Drive(linear=3)  # type: ignore[arg-type]


def test_replaced_changes_one_leaf_and_keeps_the_rest():
    base = Drive(**coerce_mapping(Drive, {"linear.y.max_velocity": 4.0, "rate": 10.0}))
    new = replaced(base, {"linear.x.max_velocity": 3.0})
    assert new.linear.x.max_velocity == 3.0
    assert new.linear.y.max_velocity == 4.0 and new.rate == 10.0
    assert base.linear.x.max_velocity == 1.0  # frozen: the old table is untouched
    assert coerce_flat(Drive, {"linear": {"x": {"max_velocity": 3}}}) == {
        "linear.x.max_velocity": 3.0
    }


def test_parameter_file_nested_or_dotted_merges_key_by_key(tmp_path: Path):
    path = tmp_path / "p.yaml"
    path.write_text(
        "/**:\n  ros__parameters:\n    rate: 20.0\n    linear:\n      x:\n"
        "        max_velocity: 2.0\n        has_limits: false\n"
        "node:\n  ros__parameters:\n    linear.x.max_velocity: 3.0\n",
        encoding="utf-8",
    )
    raw = load_ros_params_yaml(path, "node")
    # As rcl merges: the node's dotted key overrides one leaf of the wildcard's nested mapping.
    assert raw == {"rate": 20.0, "linear.x.max_velocity": 3.0, "linear.x.has_limits": False}
    assert flatten({"a": {"b": {"c": 1}}, "d": 2}) == {"a.b.c": 1, "d": 2}


def test_the_controller_model_is_the_plant_table():
    """``model.*``: the plant's names, descriptions, units, ranges, flags and defaults."""
    ctrl = {s.name: s for s in parameter_specs() if s.name.startswith("model.")}
    plant = {f"model.{s.name}": s for s in plant_specs()}
    assert list(ctrl) == list(plant)
    for name, spec in ctrl.items():
        p = plant[name]
        assert (spec.type, spec.default, spec.unit, spec.min, spec.max) == (
            p.type,
            p.default,
            p.unit,
            p.min,
            p.max,
        )
        assert spec.description.endswith(p.description)
        assert spec.read_only  # physical constants
    assert ControllerParams().model == PlantParams()
    # The mechanism's own check (r < l) guards the controller's model too.
    with pytest.raises(ParameterError, match=r"'model\.r' = 0\.2 m must be below"):
        ControllerParams.from_mapping({"model.r": 0.2})


def test_each_law_sub_table_is_the_law_configuration():
    params = ControllerParams.from_ros_yaml(DEFAULT_YAML)
    assert params == ControllerParams()
    assert isinstance(params.resonance, ResonanceConfig)
    names = {s.name for s in parameter_specs()}
    for sub in ("resonance", "paper", "extremum", "energy", "turning_points", "rotation"):
        assert any(n.startswith(f"{sub}.") for n in names), sub
    # The cross-field rules live in the law's own configuration, named inside the sub-table.
    with pytest.raises(ParameterError, match=r"'extremum\.dither_min' = 2\.0 N is above"):
        replaced(params, {"extremum.dither_min": 2.0})
    with pytest.raises(ParameterError, match=r"'extremum\.initial_reference' = 9\.0 N lies"):
        replaced(params, {"extremum.initial_reference": 9.0})


def test_graph_file_parameters_may_be_nested(tmp_path: Path):
    """config/graph.yaml ``parameters:``: a nested mapping is passed as ``-p <a>.<b>:=v``."""
    from slidercrank_bringup.graph import load_graph

    graph = tmp_path / "graph.yaml"
    graph.write_text(
        "nodes:\n  controller:\n    executable: slidercrank-controller\n    parameters:\n"
        "      law: paper\n      model: {k: 700.0}\n      resonance.k_load: 0.003\n",
        encoding="utf-8",
    )
    argv = load_graph(graph)["controller"].argv()
    rules = [argv[i + 1] for i, a in enumerate(argv) if a == "-p"]
    assert rules == ["law:=paper", "model.k:=700.0", "resonance.k_load:=0.003"]
