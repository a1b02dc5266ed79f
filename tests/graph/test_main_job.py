"""Graph tier: the main job's command (the README's first) runs and leaves a complete run dir."""

from __future__ import annotations

import json
import re

from helpers import Process, console_script

# Lockstep is deterministic: the configured graph reaches rotation at 7.19 s of mechanism time
# (README, closed loop from rest), so 9 s hold the start-up, the rotation and its confirmation;
# a further second of mechanism time costs seconds of lockstep and report on a loaded machine.
DURATION_S = 9.0


def test_main_job_lockstep_leaves_bag_report_and_figures(tmp_path):
    out = tmp_path / "runs"
    proc = Process(
        [
            console_script("slidercrank-run"),
            "main",
            "--lockstep",
            "--duration",
            f"{DURATION_S:g}",
            "--out",
            str(out),
        ],
        log=tmp_path / "main.log",
    )
    rc = proc.wait_exit("the main job to end")
    text = proc.output()
    assert rc == 0, text
    (run_dir,) = list(out.iterdir())
    assert re.fullmatch(r"\d{8}-\d{6}", run_dir.name)
    assert (run_dir / "bag" / "metadata.yaml").is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["rotation_reached"] is True
    assert 0.0 < summary["time_to_rotation_s"] < DURATION_S
    assert summary["sensor_topics_lossless"] is True
    report = (run_dir / "report.md").read_text()
    figures = re.findall(r"\]\((figures/[^)]+\.png)\)", report)
    assert len(figures) >= 6
    for rel in figures:
        assert (run_dir / rel).stat().st_size > 1000, rel
    # Live progress was shown, with both phases.
    assert "oscillating" in text and "rotating" in text
    assert (run_dir / "logs" / "plant.log").is_file()
