"""Graph tier: a second plant on the same domain and namespace is noticed by the runner and by the
conformance suite (the controller's own detection is tested in tests/nodes/test_controller_node.py).
Each test uses a namespace of its own, so nothing else of the session's domain mixes in.
"""

from __future__ import annotations

import json
import uuid
from pathlib import Path

import pytest

from helpers import Process, console_script, wait_until

pytestmark = pytest.mark.graph


def _plant(tmp_path: Path, name: str, ns: str) -> Process:
    return Process(
        [
            console_script("slidercrank-plant"),
            "--ros-args",
            "-r",
            f"__ns:={ns}",
            "-p",
            "wait_for_subscribers:=0",
            "-p",
            "command_timeout:=30.0",
        ],
        log=tmp_path / f"{name}.log",
    )


def _namespace() -> str:
    return f"/second_{uuid.uuid4().hex[:8]}"


def test_conformance_stops_when_two_plants_publish(tmp_path):
    ns = _namespace()
    plants = [_plant(tmp_path, f"plant{i}", ns) for i in (1, 2)]
    report = tmp_path / "report.json"
    try:
        for p in plants:
            wait_until(lambda p=p: "active" in p.output(), 60, what="a plant to be active")
        suite = Process(
            [
                console_script("slidercrank-conformance"),
                "--namespace",
                ns,
                "--json",
                str(report),
                "--discovery-timeout",
                "30",
            ],
            log=tmp_path / "suite.log",
        )
        rc = suite.wait_exit("the conformance suite to end")
    finally:
        for p in plants:
            p.stop()
    print(suite.output())
    assert rc == 1
    doc = json.loads(report.read_text())
    status = {c["id"]: c for c in doc["clauses"]}
    assert status["IF-SENSOR-TOPICS"]["status"] == "fail"
    assert "want exactly one" in status["IF-SENSOR-TOPICS"]["detail"]
    assert "a second plant on this domain and namespace?" in suite.output()
    assert "the samples would mix, no further clause is checked" in suite.output()


def test_the_main_job_refuses_to_run_beside_a_foreign_plant(tmp_path):
    # The graph's own namespace (/slidercrank), on this session's domain: the runner uses
    # $ROS_DOMAIN_ID when set, as a user who shares a domain would.
    graph = Path(__file__).resolve().parents[2] / "ros_ws/src/slidercrank_bringup/config/graph.yaml"
    ns = _namespace()
    text = graph.read_text(encoding="utf-8").replace("namespace: /slidercrank", f"namespace: {ns}")
    mine = tmp_path / "graph.yaml"
    mine.write_text(text, encoding="utf-8")
    foreign = _plant(tmp_path, "foreign", ns)
    try:
        wait_until(lambda: "active" in foreign.output(), 60, what="the foreign plant")
        run = Process(
            [
                console_script("slidercrank-run"),
                "main",
                "--graph",
                str(mine),
                "--duration",
                "2",
                "--quiet",
                "--out",
                str(tmp_path / "runs"),
            ],
            log=tmp_path / "run.log",
        )
        rc = run.wait_exit("the run to end")
    finally:
        foreign.stop()
    print(run.output())
    assert rc == 1
    assert "another plant runs on this domain and namespace" in run.output()
    assert f"{ns}/joint_states before the plant was started" in run.output()
