"""Graph tier: the runner where a user waits or stops it (issue 25 item 8, the runner's parts).

Ctrl-C during the main job's report stops it, keeps the bag and marks the report unfinished;
a recorder killed mid-run stops the rest at once (nothing more can be kept); ``--live-port 0``
prints the port the OS gave.
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest

from helpers import Process, console_script, wait_until

pytestmark = pytest.mark.graph


def _main(tmp_path: Path, *args: str) -> Process:
    return Process(
        [
            console_script("slidercrank-run"),
            "main",
            "--lockstep",
            "--out",
            str(tmp_path / "runs"),
            *args,
        ],
        log=tmp_path / "main.log",
    )


def _children(pid: int) -> dict[int, str]:
    """The runner's child processes: pid -> command line."""
    out: dict[int, str] = {}
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                cmd = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            out[int(child)] = cmd
    return out


def test_ctrl_c_during_the_report_keeps_the_bag_and_marks_the_report_unfinished(tmp_path):
    proc = _main(tmp_path, "--duration", "2")
    wait_until(lambda: "stopped:" in proc.output(), 300.0, what="the recording to end")
    time.sleep(0.5)  # into the report (Ctrl-C before it is taken for the report's as well)
    proc.send_signal(signal.SIGINT)
    rc = proc.wait_exit("the main job to end after Ctrl-C")
    text = proc.output()
    (run_dir,) = list((tmp_path / "runs").iterdir())
    if (run_dir / "report.md").is_file() and rc in (0, 3):
        pytest.skip("the report was finished before Ctrl-C arrived")  # a race, not a defect
    assert rc == 1, text
    assert (run_dir / "bag" / "metadata.yaml").is_file()  # the bag is kept, finished
    note = (run_dir / "REPORT_UNFINISHED.txt").read_text()
    assert note.startswith("the report was interrupted: the bag is kept in ")
    assert f"scripts/report.py {run_dir / 'bag'} --out {run_dir / 'report'}" in note
    assert "Traceback" not in text
    assert f"slidercrank main job: {note.strip()}" in text


def test_a_killed_recorder_stops_the_rest_at_once_and_is_named(tmp_path):
    proc = _main(tmp_path, "--duration", "600", "--quiet")
    wait_until(
        lambda: any("slidercrank-plant" in c for c in _children(proc.pid).values()),
        120.0,
        what="the plant to start",
    )
    nodes = _children(proc.pid)
    (rec,) = [p for p, c in nodes.items() if "slidercrank-record" in c]
    os.kill(rec, signal.SIGKILL)
    rc = proc.wait_exit("the main job to end after its recorder was killed")
    text = proc.output()
    assert rc == 1, text
    assert "slidercrank main job FAILED: recorder exited with -9" in text, text
    assert not [p for p in nodes if Path(f"/proc/{p}").exists()]  # nothing left running


def test_live_port_0_prints_the_port_the_os_gave(tmp_path):
    proc = _main(tmp_path, "--duration", "1", "--quiet", "--live", "--live-port", "0")
    try:
        wait_until(
            lambda: "live view: ws://" in proc.output(), 120.0, what="the live view's address"
        )
        found = re.search(r"live view: ws://localhost:(\d+) ", proc.output())
        assert found is not None, proc.output()
        assert int(found.group(1)) > 0
        assert "ws://localhost:0" not in proc.output()
    finally:
        proc.stop(signal.SIGINT, timeout=120)
