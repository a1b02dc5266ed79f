"""Graph tier: the custom interfaces cross two OS processes (type support + discovery)."""

from __future__ import annotations

import sys

from helpers import Process, run_to_end


def test_custom_message_crosses_two_processes(tmp_path):
    # The self-check starts a listener process and publishes ActuatorCommand to it; it exits 1 if
    # the type support does not load, the processes do not discover each other or the message
    # arrives corrupted.
    proc = Process(
        [sys.executable, "-m", "slidercrank_bringup.selfcheck"], log=tmp_path / "selfcheck.log"
    )
    rc = proc.wait_exit("the self-check to end")
    out = proc.output()
    assert rc == 0, out
    assert "listener received ActuatorCommand(force=1.25 N, sequence=42)" in out


def test_interfaces_import_in_an_empty_environment(tmp_path):

    code = (
        "from slidercrank_msgs.msg import ActuatorCommand, TurningPoint, ControllerStatus, "
        "PlantStatus\n"
        "from slidercrank_msgs.srv import ResetPlant, ClearFault\n"
        "m = TurningPoint(side=TurningPoint.SIDE_TDC, rod_load=1.5)\n"
        "print(m.side, m.rod_load, ResetPlant.Request(theta0=1.0).theta0)\n"
    )
    res = run_to_end(
        [sys.executable, "-c", code],
        env={},
        capture_output=True,
        text=True,
        what="the interface import to end",
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["1", "1.5", "1.0"]
