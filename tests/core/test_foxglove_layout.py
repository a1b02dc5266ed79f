"""Core tier: the committed Foxglove layout is the generator's output and hangs together."""

from __future__ import annotations

import json
import re

from slidercrank_bringup.foxglove_layout import LAYOUT_FILE, SCRIPT_TOPIC, build_layout, layout_json
from slidercrank_model.params import PlantParams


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
