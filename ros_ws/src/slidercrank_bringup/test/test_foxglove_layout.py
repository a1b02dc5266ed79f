"""Core tier: the committed Foxglove layout is the generator's output and hangs together."""

from __future__ import annotations

import dataclasses
import json
import re
import types
import typing
from typing import Any

import pytest

from slidercrank_bringup.foxglove_layout import LAYOUT_FILE, SCRIPT_TOPIC, build_layout, layout_json
from slidercrank_model.physical_params import PlantParams


def _leaves(node):
    if isinstance(node, str):
        return [node]
    return _leaves(node["first"]) + _leaves(node["second"])


def test_committed_layout_is_the_generated_one():
    assert LAYOUT_FILE.read_text(encoding="utf-8") == layout_json()


def test_every_panel_is_placed_once_and_every_placed_panel_is_configured():
    layout = json.loads(LAYOUT_FILE.read_text(encoding="utf-8"))
    placed = _leaves(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"])
    assert len(placed) == len(set(placed)) == 12
    kinds = {p.split("!")[0] for p in placed}
    assert kinds == {
        "Plot", "StateTransitions", "Indicator", "RawMessages", "DiagnosticSummary",
        "DiagnosticStatusPanel",
    }  # fmt: skip


def test_the_k_r_line_and_the_stroke_limits_come_from_the_plant_parameters():
    p = PlantParams(k=500.0, r=0.02)
    layout = build_layout(params=p)
    (script,) = layout["userNodes"].values()
    assert re.search(r"k_r: 10\.0 ", script["sourceCode"])
    assert f'export const output = "{SCRIPT_TOPIC}"' in script["sourceCode"]
    assert SCRIPT_TOPIC.startswith("/studio_script/")
    piston = layout["configById"]["Plot!piston"]
    assert (piston["minYValue"], piston["maxYValue"]) == (-0.025, 0.025)
    # A graph in another namespace: every topic path follows it.
    text = json.dumps(build_layout("/rig", p))
    assert "/slidercrank/" not in text and "/rig/joint_states" in text


# ---- every panel config against the SDK's typed layout model (foxglove.layouts) ---------------
# foxglove-sdk ships Foxglove's layout schema as typed classes (generated, "Version: 0.62.0" in its
# header): each panel's config class lists the JSON keys it takes and their types and allowed
# values. The committed file is in the app's classic export format (configById), whose per-panel
# configs are these objects; its panel ids for the diagnostics panels are the older names and its
# panel title is the config's "foxglovePanelTitle" (the model has it on the panel, as "title").
_CLASSIC_IDS = {
    "DiagnosticSummary": "DiagnosticsSummary",
    "DiagnosticStatusPanel": "DiagnosticsDetail",
}


def _model_panels() -> dict[str, type]:
    import foxglove.layouts as fl

    out = {}
    for name in dir(fl):
        cls = getattr(fl, name)
        if (
            isinstance(cls, type)
            and issubclass(cls, fl.BasePanel)
            and cls
            not in (
                fl.BasePanel,
                fl.Panel,
            )
        ):
            out[cls()._to_dict()["panelType"]] = typing.get_type_hints(cls)["config"]
    return out


def _json_keys(cls: type) -> dict[str, Any]:
    """JSON key -> type hint of a model class (found by serializing one filled with sentinels)."""
    hints = typing.get_type_hints(cls)
    marks = {f.name: object() for f in dataclasses.fields(cls)}
    d = cls(**marks)._to_dict()
    return {k: hints[a] for k, v in d.items() for a, m in marks.items() if v is m}


def _conforms(value: Any, hint: Any, where: str) -> None:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return
    if origin in (typing.Union, types.UnionType):
        errors = []
        for arg in args:
            try:
                return _conforms(value, arg, where)
            except AssertionError as exc:
                errors.append(str(exc))
        raise AssertionError(f"{where}: {value!r} matches none of {hint}: {errors}")
    if hint is type(None):
        assert value is None, where
    elif origin is typing.Literal:
        assert value in args, f"{where}: {value!r} not one of {args}"
    elif origin is list:
        assert isinstance(value, list), where
        for i, item in enumerate(value):
            _conforms(item, args[0], f"{where}[{i}]")
    elif origin is dict:
        assert isinstance(value, dict), where
        for k, item in value.items():
            _conforms(item, args[1], f"{where}.{k}")
    elif dataclasses.is_dataclass(hint):
        assert isinstance(value, dict), f"{where}: {value!r} is not an object"
        keys = _json_keys(hint)
        for k, item in value.items():
            assert k in keys, f"{where}: {hint.__name__} has no key {k!r}"
            _conforms(item, keys[k], f"{where}.{k}")
    elif hint is float:
        assert isinstance(value, (int, float)) and not isinstance(value, bool), where
    elif isinstance(hint, type):
        assert isinstance(value, hint), f"{where}: {value!r} is not {hint.__name__}"
    else:
        _conforms(value, typing.get_origin(hint) or hint.__value__, where)  # a type alias


def test_every_panel_config_conforms_to_the_sdks_layout_model():
    layout = json.loads(LAYOUT_FILE.read_text(encoding="utf-8"))
    model = _model_panels()
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!")[0]
        config_class = model[_CLASSIC_IDS.get(kind, kind)]
        title = config.get("foxglovePanelTitle")
        assert isinstance(title, str) and title, panel_id
        body = {k: v for k, v in config.items() if k != "foxglovePanelTitle"}
        _conforms(body, config_class, panel_id)


def test_the_conformance_check_can_fail():
    import foxglove.layouts as fl

    with pytest.raises(AssertionError, match="has no key 'pathz'"):
        _conforms({"pathz": []}, fl.PlotConfig, "Plot!x")
    with pytest.raises(AssertionError, match="matches none"):
        _conforms({"paths": [{"value": "/a.b", "timestampMethod": "header"}]}, fl.PlotConfig, "p")
