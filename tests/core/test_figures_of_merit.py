"""One closed loop, one set of figures: ``scripts/closed_loop_offline.py`` prints the report's.

The script runs the offline lockstep loop (the graph's lockstep run bit for bit, see
tests/graph/test_lockstep_identity.py); the report computes its summary with
:func:`slidercrank_analysis.report.summary_dict` from the run's arrays (a bag of that run gives
the same arrays). Both print through :func:`slidercrank_analysis.merit.headline_lines`.
"""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

from slidercrank_analysis import merit, report
from slidercrank_analysis.analysis import analyse, run_data_from_samples
from slidercrank_analysis.lockstep import plant_setup, run_lockstep_offline
from slidercrank_analysis.offline import PLANT_YAML
from slidercrank_controller.control_params import DEFAULT_YAML, ControllerParams

REPO = Path(__file__).resolve().parents[2]
DURATION = 20.0  # rotation at ≈ 7 s, 60+ cycles after it


def test_closed_loop_offline_prints_the_reports_numbers(tmp_path: Path) -> None:
    res = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts/closed_loop_offline.py"),
            "--laws",
            "resonance",
            "--duration",
            str(DURATION),
            "--out",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    printed = {line[:30].rstrip(): line[30:].strip() for line in res.stdout.splitlines()}

    # The report's summary of the same run: the graph's lockstep loop from the same files.
    plant, rig, node = plant_setup(PLANT_YAML)
    ctrl = replace(
        ControllerParams.from_ros_yaml(DEFAULT_YAML), mode="closed_loop", law="resonance"
    )
    loop = run_lockstep_offline(plant, rig, node, ctrl, round(DURATION * node.rate_hz))
    data = run_data_from_samples(loop.samples, loop.commands, loop.events, plant)
    summary = report.summary_dict(data, analyse(data))
    lines = merit.headline_lines(summary)
    assert len(lines) == len(merit.HEADLINE) >= 12
    for line in lines:
        label, value = line[:30].rstrip(), line[30:].strip()
        assert printed[label] == value, label
    # Real numbers, not placeholders: it rotates, with the paper's low steady load.
    assert summary["rotation_reached"] and 5.0 < summary["time_to_rotation_s"] < 15.0
    assert summary["rod_load_turning_points_n"] < 0.1 * plant.max_static_spring_force
    # The JSON the script writes holds the same figures, unformatted.
    doc = json.loads((tmp_path / "closed_loop.json").read_text())["laws"]["resonance"]
    for key in ("time_to_rotation_s", "steady_frequency_hz", "rod_load_cycle_peak_n"):
        assert doc[key] == summary[key]
    assert doc["energy_j"]["absolute"] == summary["energy_j"]["absolute"]
