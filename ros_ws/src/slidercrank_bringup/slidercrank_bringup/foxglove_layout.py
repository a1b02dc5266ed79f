"""The Foxglove layout of the paper's figures (``config/foxglove_layout.json``), for a live graph
(``slidercrank-run ... --live``, ``slidercrank-live``) and for a recorded bag alike.

Panels: θ (Fig. 2), x_p with the turning points and ±r (Fig. 6b), the rod load with its
turning-point values and the k·r line (Fig. 7), actuator force applied and commanded (Fig. 8),
the operating frequency (Fig. 10), the controller's phase and the plant's state over time,
plant and controller status, and the diagnostics. Every series is plotted against its message's
``header.stamp`` (the sample's instant), which is the same in a live view and in the bag
whatever the log times are (wall clock in realtime, simulated in lockstep). A user script
derives |rod load| and the constant k·r (from the plant's parameter file) from ``rod_load``.

The file is the classic layout export of the Foxglove app (``configById``, ``layout``,
``userNodes``): import it with *Layouts → Import from file*. Regenerate it after a change here
or in the plant's k or r with ``python -m slidercrank_bringup.foxglove_layout`` (the tests check
that the committed file is this output and that every path names a field of its topic).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

from slidercrank_bringup.graph import DEFAULT_GRAPH, package_file
from slidercrank_interface import contract_qos as itf
from slidercrank_model.physical_params import PlantParams

LAYOUT_FILE = DEFAULT_GRAPH.parent / "foxglove_layout.json"
PLANT_YAML = "pkg://slidercrank_plant/config/plant.yaml"
NAMESPACE = "/slidercrank"
SCRIPT_TOPIC = "/studio_script/slidercrank_rod_load"
"""Output of the layout's user script (Foxglove requires the ``/studio_script/`` prefix)."""

_COLORS = {"a": "#1f77b4", "b": "#ff7f0e", "c": "#2ca02c", "d": "#d62728", "e": "#7f7f7f"}


def _series(value: str, label: str, color: str, *, dots: bool = False) -> dict[str, Any]:
    s: dict[str, Any] = {
        "value": value,
        "enabled": True,
        "timestampMethod": "headerStamp",
        "label": label,
        "color": _COLORS[color],
    }
    if dots:
        s |= {"showLine": False, "lineSize": 3}
    return s


def _plot(title: str, y_label: str, *series: dict[str, Any], **extra: Any) -> dict[str, Any]:
    return {
        "foxglovePanelTitle": title,
        "paths": list(series),
        "xAxisVal": "timestamp",
        "isSynced": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "yAxisLabel": y_label,
        **extra,
    }


def _split(direction: str, first: Any, second: Any, percent: float = 50.0) -> dict[str, Any]:
    return {"direction": direction, "first": first, "second": second, "splitPercentage": percent}


def _stack(direction: str, ids: list[str]) -> Any:
    """Equal shares for ``ids`` as nested binary splits (the app's mosaic tree)."""
    if len(ids) == 1:
        return ids[0]
    return _split(direction, ids[0], _stack(direction, ids[1:]), 100.0 / len(ids))


def _script(rod_load_topic: str, k: float, r: float) -> str:
    return f"""// |rod load| and the k·r line of the paper's Fig. 7
// (k = {k:g} N/m, r = {r:g} m: the plant's parameter file).
import {{ Input }} from "./types";

export const inputs = ["{rod_load_topic}"];
export const output = "{SCRIPT_TOPIC}";

type Output = {{
  header: {{ stamp: {{ sec: number; nanosec: number }}; frame_id: string }};
  rod_load: number;
  k_r: number;
}};

export default function script(event: Input<"{rod_load_topic}">): Output {{
  const f = event.message.wrench.force;
  const rod_load = Math.hypot(f.x, f.y, f.z);
  return {{ header: event.message.header, rod_load, k_r: {round(k * r, 9)!r} }};
}}
"""


def build_layout(namespace: str = NAMESPACE, params: PlantParams | None = None) -> dict[str, Any]:
    """The layout as a JSON-ready dict, for the graph in ``namespace``."""
    p = params or PlantParams.from_ros_yaml(package_file(PLANT_YAML))
    ns = namespace.rstrip("/")
    js, rod = f"{ns}/{itf.TOPIC_JOINT_STATES}", f"{ns}/{itf.TOPIC_ROD_LOAD}"
    cmd, tp = f"{ns}/{itf.TOPIC_ACTUATOR_COMMAND}", f"{ns}/{itf.TOPIC_TURNING_POINT}"
    ps, cs = f"{ns}/{itf.TOPIC_PLANT_STATUS}", f"{ns}/{itf.TOPIC_CONTROLLER_STATUS}"
    diag = itf.TOPIC_DIAGNOSTICS
    panels: dict[str, dict[str, Any]] = {
        "Plot!theta": _plot(
            "Crank angle θ (Fig. 2)", "θ [rad]", _series(f"{js}.position[0]", "θ", "a")
        ),
        "Plot!piston": _plot(
            "Piston position x_p and turning points (Fig. 6b)",
            "x_p [m]",
            _series(f"{js}.position[1]", "x_p", "e"),
            _series(f"{tp}{{side==0}}.piston_position", "BDC-side turning points", "a", dots=True),
            _series(f"{tp}{{side==1}}.piston_position", "TDC-side turning points", "b", dots=True),
            minYValue=-1.25 * p.r,
            maxYValue=1.25 * p.r,
        ),
        "Plot!rodload": _plot(
            "Rod load in the piston pin (Fig. 7)",
            "rod load [N]",
            _series(f"{SCRIPT_TOPIC}.rod_load", "|rod load|", "a"),
            _series(f"{tp}.rod_load", "at the turning points", "c", dots=True),
            _series(f"{SCRIPT_TOPIC}.k_r", f"k·r = {p.k * p.r:.1f} N", "e"),
            minYValue=0.0,
        ),
        "Plot!force": _plot(
            "Actuator force and command (Fig. 8)",
            "force [N]",
            _series(f"{js}.effort[1]", "applied (joint_states effort)", "a"),
            _series(f"{cmd}.force", "commanded (actuator_command)", "b"),
        ),
        "Plot!frequency": _plot(
            "Operating frequency (Fig. 10)",
            "f [Hz]",
            _series(f"{tp}.frequency", "per cycle (turning points)", "a", dots=True),
            _series(f"{cs}.frequency", "controller", "b"),
        ),
        "StateTransitions!states": {
            "foxglovePanelTitle": "Controller phase, rotation, plant state and fault",
            "isSynced": True,
            "paths": [
                {"value": f"{cs}.phase", "timestampMethod": "headerStamp", "label": "phase"},
                {"value": f"{cs}.rotating", "timestampMethod": "headerStamp", "label": "rotating"},
                {
                    "value": f"{ps}.lifecycle_state",
                    "timestampMethod": "headerStamp",
                    "label": "plant lifecycle",
                },
                {"value": f"{ps}.fault", "timestampMethod": "headerStamp", "label": "plant fault"},
            ],
        },
        "Indicator!rotating": {
            "foxglovePanelTitle": "Crank",
            "path": f"{cs}.rotating",
            "style": "background",
            "rules": [
                {"operator": "=", "rawValue": "true", "color": "#2ca02c", "label": "rotating"}
            ],
            "fallbackColor": "#7f7f7f",
            "fallbackLabel": "oscillating",
        },
        "Indicator!fault": {
            "foxglovePanelTitle": "Plant fault",
            "path": f"{ps}.fault",
            "style": "background",
            "rules": [{"operator": "=", "rawValue": "0", "color": "#2ca02c", "label": "no fault"}],
            "fallbackColor": "#d62728",
            "fallbackLabel": "FAULT (see plant status)",
        },
        "RawMessages!plant": {"foxglovePanelTitle": "Plant status", "topicPath": ps},
        "RawMessages!controller": {"foxglovePanelTitle": "Controller status", "topicPath": cs},
        "DiagnosticSummary!diag": {
            "foxglovePanelTitle": "Diagnostics",
            "topicToRender": diag,
            "pinnedIds": [],
            "hardwareIdFilter": "",
            "sortByLevel": True,
        },
        "DiagnosticStatusPanel!diag": {
            "foxglovePanelTitle": "Diagnostics detail",
            "topicToRender": diag,
        },
    }
    plots = _stack(
        "column", ["Plot!theta", "Plot!piston", "Plot!rodload", "Plot!force", "Plot!frequency"]
    )
    status = _split(
        "column",
        _split("row", "Indicator!rotating", "Indicator!fault"),
        _stack(
            "column",
            [
                "StateTransitions!states",
                "RawMessages!plant",
                "RawMessages!controller",
                "DiagnosticSummary!diag",
                "DiagnosticStatusPanel!diag",
            ],
        ),
        10.0,
    )
    return {
        "configById": panels,
        "globalVariables": {},
        "userNodes": {
            "slidercrank-rod-load": {
                "name": "slidercrank: |rod load| and k·r",
                "sourceCode": _script(rod, p.k, p.r),
            }
        },
        "playbackConfig": {"speed": 1.0},
        "layout": _split("row", plots, status, 62.0),
    }


def layout_json(namespace: str = NAMESPACE) -> str:
    """The layout file's text."""
    return json.dumps(build_layout(namespace), indent=2, ensure_ascii=False) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the layout file (``python -m slidercrank_bringup.foxglove_layout``)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-o", "--output", type=Path, default=LAYOUT_FILE)
    parser.add_argument("--namespace", default=NAMESPACE, help="the graph's namespace")
    args = parser.parse_args(argv)
    args.output.write_text(layout_json(args.namespace), encoding="utf-8")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
