"""Graph tier: the runner follows the plant wherever the graph file puts it (issue 23 item 5).

A renamed plant, the whole graph in another namespace, plant and controller in different
namespaces: each main job produces its report. ``graph --lockstep`` starts the same nodes with
the same settings as ``main --lockstep`` (the plant waits for its readers: the bag starts at its
first sample). ``--plant EXECUTABLE --plant-params FILE`` swaps the plant from the command line.
"""

from __future__ import annotations

import inspect
import json
import shlex
import signal
import time
from pathlib import Path

import pytest
import yaml

from helpers import Process, console_script, wait_until
from slidercrank_analysis.report import write_report
from slidercrank_bag.reader import read_bag
from slidercrank_bringup.graph import DEFAULT_GRAPH

pytestmark = pytest.mark.graph
REPO = Path(__file__).resolve().parents[2]

# Enough mechanism time for a few hundred samples of every topic; rotation is not needed: the
# report is written either way (exit 3 = written, rotation not reached).
DURATION_S = 2.0
_REPORT_TAKES = set(inspect.signature(write_report).parameters)
needs_plant_node = pytest.mark.skipif(
    "plant_node" not in _REPORT_TAKES, reason="write_report(plant_node=...) not on this branch"
)
needs_controller_ns = pytest.mark.skipif(
    "controller_namespace" not in _REPORT_TAKES,
    reason="write_report(controller_namespace=...) not on this branch",
)


def _graph(tmp_path: Path, edit) -> Path:
    doc = yaml.safe_load(DEFAULT_GRAPH.read_text())
    edit(doc)
    path = tmp_path / "graph.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _main(tmp_path: Path, *args: str) -> tuple[int, str, Path]:
    out = tmp_path / "runs"
    run = [console_script("slidercrank-run"), "main", "--lockstep", "--quiet"]
    argv = [*run, f"--duration={DURATION_S:g}", f"--out={out}", *args]
    proc = Process(argv, log=tmp_path / "main.log")
    rc = proc.wait_exit("the main job to end")
    (run_dir,) = list(out.iterdir())
    return rc, proc.output(), run_dir


def _assert_report(rc: int, text: str, run_dir: Path, plant_ns: str) -> dict:
    assert rc in (0, 3), text  # 3: the report is written, rotation not reached in 2 s
    summary = json.loads((run_dir / "summary.json").read_text())
    assert (run_dir / "report.md").is_file()
    meta = yaml.safe_load((run_dir / "bag" / "metadata.yaml").read_text())
    topics = {
        t["topic_metadata"]["name"]: t["message_count"]
        for t in meta["rosbag2_bagfile_information"]["topics_with_message_count"]
    }
    assert topics[f"{plant_ns}/joint_states"] >= 0.9 * DURATION_S * 1000
    assert summary["sensor_topics_lossless"] is True
    return summary


@needs_plant_node
def test_renamed_plant_in_its_own_namespace_gets_its_report(tmp_path):
    def edit(doc):
        doc["nodes"]["plant"].update(name="rig_driver", namespace="/rig")
        doc["nodes"]["controller"]["remaps"] = {
            "joint_states": "/rig/joint_states",
            "rod_load": "/rig/rod_load",
        }
        doc["nodes"]["plant"]["remaps"] = {"actuator_command": "/slidercrank/actuator_command"}

    rc, text, run_dir = _main(tmp_path, "--graph", str(_graph(tmp_path, edit)))
    _assert_report(rc, text, run_dir, "/rig")
    custom = yaml.safe_load((run_dir / "bag" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"
    ]["custom_data"]
    assert custom["plant_namespace"] == "/rig" and custom["plant_node"] == "rig_driver"
    assert custom["controller_namespace"] == "/slidercrank"


def test_whole_graph_in_another_namespace_gets_its_report(tmp_path):
    rc, text, run_dir = _main(
        tmp_path, "--graph", str(_graph(tmp_path, lambda d: d.update(namespace="/lab/bench2")))
    )
    _assert_report(rc, text, run_dir, "/lab/bench2")
    # scripts/report.py finds the plant in the bag by itself (the runner's custom_data).
    proc = Process(
        [
            str(REPO / "scripts" / "report.py"),
            str(run_dir / "bag"),
            "--out",
            str(tmp_path / "again"),
            "--no-model-figures",
            "--quiet",
        ],
        log=tmp_path / "report.log",
    )
    assert proc.wait_exit("report.py to end") in (0, 3), proc.output()
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    assert again["sensor_topics_lossless"] is True


@needs_controller_ns
def test_plant_and_controller_in_different_namespaces_get_the_report(tmp_path):
    def edit(doc):
        doc["nodes"]["plant"]["namespace"] = "/rig"
        doc["nodes"]["plant"]["remaps"] = {"actuator_command": "/ctl/actuator_command"}
        doc["nodes"]["controller"]["namespace"] = "/ctl"
        doc["nodes"]["controller"]["remaps"] = {
            "joint_states": "/rig/joint_states",
            "rod_load": "/rig/rod_load",
        }

    rc, text, run_dir = _main(tmp_path, "--graph", str(_graph(tmp_path, edit)))
    _assert_report(rc, text, run_dir, "/rig")


def test_plant_swapped_from_the_command_line(tmp_path):
    driver = tmp_path / "bin" / "my-rig-driver"
    driver.parent.mkdir()
    real = console_script("slidercrank-plant")
    driver.write_text(f'#!/bin/sh\nexec {shlex.quote(real)} "$@"\n')
    driver.chmod(0o755)
    plant_yaml = REPO / "ros_ws/src/slidercrank_plant/config/plant.yaml"
    rc, text, run_dir = _main(tmp_path, "--plant", str(driver), "--plant-params", str(plant_yaml))
    _assert_report(rc, text, run_dir, "/slidercrank")
    first = (run_dir / "logs" / "plant.log").read_text().splitlines()[0]
    assert first.startswith(str(driver)) and f"--params-file {plant_yaml}" in first
    assert "command_timeout" not in first  # the graph file's emulator override is not applied


def _argv_of(log: Path) -> list[str]:
    return log.read_text().splitlines()[0].split()


def test_graph_lockstep_starts_the_graph_of_main_lockstep(tmp_path):
    """Same command lines (but the recorder's output and run description), and a bag from
    the plant's first sample on: the plant waited for the recorder."""
    (tmp_path / "m").mkdir()
    rc, text, main_dir = _main(tmp_path / "m")
    assert rc in (0, 3), text
    out = tmp_path / "g"
    proc = Process(
        [console_script("slidercrank-run"), "graph", "--lockstep", "--out", str(out)],
        log=tmp_path / "graph.log",
    )
    try:
        wait_until(lambda: "the plant publishes" in proc.output(), 180.0, what="the plant")
        time.sleep(2.0)
    finally:
        assert proc.stop(signal.SIGINT, timeout=60) == 0, proc.output()
    (graph_dir,) = list(out.iterdir())
    for key in ("plant", "controller"):
        assert _argv_of(graph_dir / "logs" / f"{key}.log") == _argv_of(
            main_dir / "logs" / f"{key}.log"
        ), key
    plant_argv = " ".join(_argv_of(graph_dir / "logs" / "plant.log"))
    assert "wait_for_subscribers:=2" in plant_argv and "clock_mode:=lockstep" in plant_argv
    assert "use_sim_time:=true" in " ".join(_argv_of(graph_dir / "logs" / "controller.log"))
    assert "--use-sim-time" in _argv_of(graph_dir / "logs" / "recorder.log")
    js = read_bag(graph_dir / "bag", topics=["/slidercrank/joint_states"])[
        "/slidercrank/joint_states"
    ]
    assert len(js) > 100
    # The plant's first sample is in the bag (stamp 0 of simulated time), none missing after.
    assert js.stamp_ns[0] == 0, js.stamp_ns[:3]
    steps = set((js.stamp_ns[1:] - js.stamp_ns[:-1]).tolist())
    assert steps == {1_000_000}, sorted(steps)[:5]
