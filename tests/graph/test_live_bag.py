"""Graph tier: a bag that a live recorder still writes is never touched by recovery; the runner's
graph bag goes under ``--out``. Processes are the subject here: a real recorder holds its bag.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from helpers import GIVE_UP_S, Process, run_to_end, wait_until
from slidercrank_bag.bag_lock import MARKER_NAME
from slidercrank_bag.metadata import read_metadata_yaml

pytestmark = pytest.mark.graph

HERE = Path(__file__).resolve().parent
PY = sys.executable
BIN = Path(sys.executable).parent
TOPICS = ["/t/joint_states", "/t/rod_load"]


def _recover(path: Path) -> subprocess.CompletedProcess:
    return run_to_end(
        [str(BIN / "slidercrank-bag-recover"), str(path)],
        capture_output=True,
        text=True,
        what="slidercrank-bag-recover to end",
        stdin=subprocess.DEVNULL,
    )


def _file_count(mcap: Path) -> int:
    with open(mcap, "rb") as f:
        return make_reader(f).get_summary().statistics.message_count


def _start(tmp_path: Path, bag: Path, count: int) -> tuple[Process, Process]:
    rec = Process(
        [PY, "-m", "slidercrank_bag.recorder_node", "-o", str(bag), *TOPICS],
        log=tmp_path / f"recorder-{bag.name}.log",
    )
    pub = Process(
        [PY, str(HERE / "bag_publisher.py"), "--count", str(count), "--rate", "1000"],
        log=tmp_path / f"publisher-{bag.name}.log",
    )
    wait_until(lambda: "matched" in pub.output(), GIVE_UP_S, what="the publisher to match")
    mcap = bag / f"{bag.name}_0.mcap"
    wait_until(lambda: mcap.exists() and mcap.stat().st_size > 0, GIVE_UP_S, what="the bag file")
    head = mcap.stat().st_size
    wait_until(lambda: mcap.stat().st_size > head + 20_000, GIVE_UP_S, what="chunks on disk")
    return rec, pub


def test_recovery_refuses_a_bag_while_it_is_recorded(tmp_path):
    bag = tmp_path / "live"
    rec, pub = _start(tmp_path, bag, count=3000)
    try:
        marker = (bag / MARKER_NAME).read_text()
        assert marker.startswith(f"pid {rec.pid} ")
        for target in (bag, bag / "live_0.mcap"):
            res = _recover(target)
            assert res.returncode == 1, res.stdout + res.stderr
            assert "is still being recorded" in res.stderr and f"pid {rec.pid} " in res.stderr
        assert sorted(p.name for p in bag.iterdir()) == sorted(["live_0.mcap", MARKER_NAME])
        assert pub.wait_exit("the publisher to end") == 0, pub.output()
    finally:
        pub.stop()
        code = rec.stop(signal.SIGINT)
    assert code == 0, rec.output()
    # Finished cleanly: no marker, metadata.yaml and the file agree, every message is there.
    assert sorted(p.name for p in bag.iterdir()) == ["live_0.mcap", "metadata.yaml"]
    meta = read_metadata_yaml(bag)
    assert meta["message_count"] == _file_count(bag / "live_0.mcap") == 2 * 3000


def test_a_killed_recorders_marker_is_stale_and_recovery_proceeds(tmp_path):
    bag = tmp_path / "killed"
    rec, pub = _start(tmp_path, bag, count=100_000)
    try:
        rec.send_signal(signal.SIGKILL)
        assert rec.wait(timeout=10) == -signal.SIGKILL
    finally:
        pub.stop()
        rec.stop()
    assert (bag / MARKER_NAME).read_text().startswith(f"pid {rec.pid} ")  # left behind
    res = _recover(bag)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"the recorder that wrote it died: pid {rec.pid} " in res.stdout
    assert not (bag / MARKER_NAME).exists()
    meta = read_metadata_yaml(bag)
    assert f"recorder died (pid {rec.pid} " in meta["custom_data"]["slidercrank.recovered"]
    assert meta["message_count"] == _file_count(bag / "killed_0.mcap") > 0


def test_runner_graph_writes_its_bag_under_out(tmp_path):
    graph = tmp_path / "graph.yaml"
    graph.write_text(
        "namespace: /t\nnodes:\n  recorder:\n    executable: slidercrank-record\n"
        f"    args: {TOPICS!r}\n",
        encoding="utf-8",
    )
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    runner = Process(
        [str(BIN / "slidercrank-run"), "graph", "--graph", str(graph), "--out", str(out)],
        cwd=cwd,
        log=tmp_path / "runner.log",
    )
    try:
        wait_until(
            lambda: any(out.glob(f"graph-*/bag/{MARKER_NAME}")),
            GIVE_UP_S,
            what="the recorder's bag",
        )
    finally:
        code = runner.stop(signal.SIGINT, timeout=GIVE_UP_S)
    assert code == 0, runner.output()
    (run_dir,) = out.glob("graph-*")
    assert (run_dir / "bag" / "metadata.yaml").is_file()
    assert (run_dir / "logs" / "recorder.log").is_file()
    assert list(cwd.iterdir()) == []  # nothing in the current directory
