"""Node tier: every entry point refuses bad input at once, the way docs/bad-input.md says.

Each console script and each script of ``scripts/`` is run as a new user would, with a bad value:
it must exit 1 before doing any work, printing ONE line on stderr that names the argument, the
value and what is allowed; no traceback; nothing created (the temporary tree is the same before
and after). Parameter-file and ``-p`` cases live in tests/nodes/test_parameter_files.py.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from helpers import run_to_end
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter
from slidercrank_bringup.graph import DEFAULT_GRAPH

REPO = Path(__file__).resolve().parents[2]
BIN = Path(sys.executable).parent
SCRIPTS = REPO / "scripts"

# (command, extra environment, what the one line on stderr must contain). {tmp} is a scratch
# directory holding a valid bag ({tmp}/bag) and a plain file ({tmp}/file).
CASES: list[tuple[list[str], dict[str, str], list[str]]] = [
    (["slidercrank-run", "main", "--duration", "0"], {}, ["--duration: '0'", "> 0"]),
    (["slidercrank-run", "main", "--duration", "-5"], {}, ["--duration: '-5'", "> 0"]),
    (["slidercrank-run", "main", "--duration", "nan"], {}, ["--duration: 'nan'", "finite"]),
    (["slidercrank-run", "main", "--domain-id", "300"], {}, ["--domain-id: '300'", "<= 232"]),
    (["slidercrank-run", "main", "--out", "{tmp}/file/runs"], {}, ["--out", "not a directory"]),
    (["slidercrank-run", "graph", "--graph", "{tmp}/no.yaml"], {}, ["graph file", "no.yaml"]),
    (["slidercrank-run", "main"], {"ROS_DOMAIN_ID": "abc"}, ["ROS_DOMAIN_ID: 'abc'", "232"]),
    (["slidercrank-plant", "--bogus"], {}, ["unrecognized arguments: --bogus"]),
    (["slidercrank-plant"], {"ROS_DOMAIN_ID": "999"}, ["ROS_DOMAIN_ID: '999'", "<= 232"]),
    (["slidercrank-controller", "extra"], {}, ["unrecognized arguments: extra"]),
    (["slidercrank-record"], {}, ["nothing to record"]),
    (
        ["slidercrank-record", "-a", "-o", "{tmp}/rec", "--chunk-size", "10"],
        {},
        ["'chunk_size' = 10 B", "below the minimum 1024 B"],
    ),
    (["slidercrank-record", "-a", "-o", "{tmp}/rec", "-d", "nan"], {}, ["'max_bag_duration'"]),
    (["slidercrank-record", "-a", "-o", "{tmp}/bag"], {}, ["'{tmp}/bag' already exists"]),
    (["slidercrank-replay", "{tmp}/nothere"], {}, ["'{tmp}/nothere': no such file or directory"]),
    (["slidercrank-replay", "{tmp}/bag", "--delay", "inf"], {}, ["'delay' = inf", "finite"]),
    (
        ["slidercrank-replay", "{tmp}/bag", "--rate", "0"],
        {},
        ["'rate' = 0.0", "must be greater than 0.0"],
    ),
    (["slidercrank-replay", "{tmp}/bag", "--start-offset", "1e6"], {}, ["beyond the end"]),
    (["slidercrank-replay", "{tmp}/bag", "--remap", "bad"], {}, ["--remap: 'bad' is not FROM:=TO"]),
    (["slidercrank-bag-recover", "{tmp}/nothere"], {}, ["'{tmp}/nothere' does not exist"]),
    (["slidercrank-bag-recover", "{tmp}/file"], {}, ["neither a bag directory nor an .mcap"]),
    (["slidercrank-conformance", "--window", "0"], {}, ["--window: '0'", "> 0"]),
    (["slidercrank-conformance", "--geometry", "0.2", "0.1"], {}, ["shorter than the rod"]),
    (["slidercrank-conformance", "--json", "{tmp}/file/r.json"], {}, ["--json", "not a directory"]),
    (["slidercrank-selfcheck", "--bogus"], {}, ["unrecognized arguments: --bogus"]),
    (
        ["report.py", "{tmp}/bag", "--sweep", "{tmp}/missing.json", "--out", "{tmp}/rep"],
        {},
        ["--sweep '{tmp}/missing.json': no such file"],
    ),
    (["report.py", "{tmp}/nothere", "--out", "{tmp}/rep"], {}, ["BAG '{tmp}/nothere': no such"]),
    (["report.py", "{tmp}/bag", "--out", "{tmp}/file/rep"], {}, ["--out", "not a directory"]),
    (["report.py", "{tmp}/bag", "--out", "{tmp}/rep", "--cycles", "0"], {}, ["--cycles: '0'"]),
    (["paper_figures.py", "--out", "{tmp}/fig", "--bag", "{tmp}/nothere"], {}, ["--bag"]),
    (["paper_figures.py", "--out", "{tmp}/fig", "--sweep", "{tmp}/file"], {}, ["--sweep"]),
    (["closed_loop_offline.py", "--duration", "0"], {}, ["--duration: '0'"]),
    (["closed_loop_offline.py", "--laws", "nope"], {}, ["--laws: unknown law 'nope'"]),
    (["compare_strategies.py", "--workers", "0"], {}, ["--workers: '0'", ">= 1"]),
    (["compare_strategies.py", "--params", "{tmp}/no.yaml"], {}, ["--params", "no such file"]),
    (["sweep_open_loop.py", "--positive", "1:2:0"], {}, ["--positive", "START:STOP:STEP"]),
    (["sweep_open_loop.py", "--out", "{tmp}/file/x"], {}, ["--out", "not a directory"]),
    (["soak.py", "--realtime", "0", "--lockstep", "0"], {}, ["nothing to run"]),
    (["soak.py", "--domain-id", "999"], {}, ["--domain-id: '999'"]),
    (["soak.py", "--plant-param", "force_limit"], {}, ["'force_limit' is not KEY=VALUE"]),
    (["bench_plant.py", "--duration", "-1"], {}, ["--duration: '-1'"]),
    (["bench_recorder.py", "--rate", "0"], {}, ["--rate: '0'"]),
    # The whole graph file is checked before any process or folder exists (issue 25 item 6).
    *(
        (
            ["slidercrank-run", cmd, "--graph", f"{{tmp}}/{name}.yaml", "--out", "{tmp}/runs"],
            {},
            needles,
        )
        for cmd in ("main", "graph")
        for name, needles in (
            ("g_exe", ["node 'plant'", "executable 'slidercrank-plantt' not found"]),
            ("g_type", ["node 'plant'", "'command_timeout'", "'fast'"]),
            ("g_key", ["node 'plant'", "unknown parameter 'forcelimit'", "'force_limit'"]),
            ("g_limit", ["node 'plant'", "'force_limit'"]),
            ("g_ctrl", ["node 'controller'", "unknown parameter 'pulse_postive'"]),
            ("g_ns", ["namespace '/my lab' is not a legal namespace"]),
            ("g_name", ["node 'controller'", "name '2ctrl' is not a legal node name"]),
            ("g_remap", ["node 'controller'", "'joint states' is not a legal topic name"]),
            ("g_file", ["node 'plant'", "has no '/**' or 'plant' section"]),
        )
    ),
    (
        ["slidercrank-run", "main", "--plant", "{tmp}/nodriver", "--out", "{tmp}/runs"],
        {},
        ["node 'plant'", "'{tmp}/nodriver': no such file"],
    ),
    (
        ["slidercrank-run", "main", "--plant", "{tmp}/file", "--out", "{tmp}/runs"],
        {},
        ["node 'plant'", "'{tmp}/file' is not executable"],
    ),
    (
        ["slidercrank-run", "main", "--plant-params", "{tmp}/file", "--out", "{tmp}/runs"],
        {},
        ["--plant-params needs --plant EXECUTABLE"],
    ),
    (
        [
            "slidercrank-run",
            "graph",
            "--plant",
            "slidercrank-plant",
            "--plant-params",
            "{tmp}/no.yaml",
        ],
        {},
        ["--plant-params '{tmp}/no.yaml': no such file"],
    ),
    (
        ["slidercrank-replay", "{tmp}/bag", "--remap", "/t/js:=/t/j s"],
        {},
        ["--remap: '/t/js:=/t/j s'", "'/t/j s' is not a legal topic name"],
    ),
    (["slidercrank-replay", "{tmp}/empty"], {}, ["empty_0.mcap' is empty (0 bytes)"]),
    (["report.py", "{tmp}/empty", "--out", "{tmp}/rep"], {}, ["empty_0.mcap' is empty (0 bytes)"]),
    (
        ["report.py", "{tmp}/bag/metadata.yaml", "--out", "{tmp}/rep"],
        {},
        ["where is the plant? no namespace of the bag holds both joint_states", "--namespace"],
    ),
]

# Graph files with one mistake each (the default graph otherwise).
BAD_GRAPHS = {
    "g_exe": ("plant", "executable", "slidercrank-plantt"),
    "g_type": ("plant", "parameters", {"command_timeout": "fast"}),
    "g_key": ("plant", "parameters", {"forcelimit": 2.0}),
    "g_limit": ("plant", "parameters", {"force_limit": -1.0}),
    "g_ctrl": ("controller", "parameters", {"pulse_postive": 1.0}),
    "g_ns": (None, "namespace", "/my lab"),
    "g_name": ("controller", "name", "2ctrl"),
    "g_remap": ("controller", "remaps", {"joint_states": "joint states"}),
    "g_file": ("plant", "params_files", ["{tmp}/plant_only.yaml"]),
}


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A valid bag and a plain file, for the cases that need one."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    tmp = tmp_path_factory.mktemp("bad_input")
    with BagWriter(tmp / "bag") as w:
        w.add_topic("/t/js", "sensor_msgs/msg/JointState", [QosProfile()])
        for i in range(10):
            w.write("/t/js", serialize_message(JointState()), 1_000_000 * (i + 1), 1)
    (tmp / "file").write_text("not a directory\n")
    (tmp / "empty").mkdir()
    (tmp / "empty" / "empty_0.mcap").write_bytes(b"")
    # A parameter file for another node only: it does not apply to the plant (rcl ignores it).
    (tmp / "plant_only.yaml").write_text("other_node:\n  ros__parameters:\n    force_limit: 1.0\n")
    for name, (node, key, value) in BAD_GRAPHS.items():
        doc = yaml.safe_load(DEFAULT_GRAPH.read_text())
        if isinstance(value, list):
            value = [v.format(tmp=tmp) for v in value]
        if node is None:
            doc[key] = value
        elif key == "parameters":
            doc["nodes"][node].setdefault(key, {}).update(value)
        else:
            doc["nodes"][node][key] = value
        (tmp / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    return tmp


def _tree(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def _argv(cmd: list[str]) -> list[str]:
    if cmd[0].endswith(".py"):
        return [sys.executable, str(SCRIPTS / cmd[0]), *cmd[1:]]
    return [str(BIN / cmd[0]), *cmd[1:]]


@pytest.mark.parametrize(("cmd", "env", "needles"), CASES, ids=[" ".join(c[0][:3]) for c in CASES])
def test_bad_input_is_one_line_exit_1_and_nothing_made(cmd, env, needles, scratch, tmp_path):
    cwd = tmp_path / "cwd"  # a bag or run written "here" would show up in this tree
    cwd.mkdir()
    argv = [a.format(tmp=scratch) for a in _argv(cmd)]
    before = _tree(scratch)
    res = subprocess.run(
        argv,
        cwd=cwd,
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=120,
        stdin=subprocess.DEVNULL,
    )
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert len(lines) == 1, res.stderr
    for needle in needles:
        assert needle.format(tmp=scratch) in lines[0], lines[0]
    assert "Traceback" not in res.stderr + res.stdout
    message = lines[0].split(": ", 1)[1]
    assert "slidercrank-bag-recover" not in message  # no advice that does not apply
    assert _tree(scratch) == before and _tree(cwd) == []


@pytest.mark.parametrize("name", ["slidercrank-plant", "slidercrank-controller"])
def test_node_help_prints_the_parameters_and_starts_nothing(name):
    res = run_to_end(
        [str(BIN / name), "--help"],
        capture_output=True,
        text=True,
        what="--help to end",
        stdin=subprocess.DEVNULL,
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"usage: {name} [--ros-args")
    key = "force_limit = 5.0 [N]" if name == "slidercrank-plant" else "pulse_max = 5.0 [N]"
    assert key in res.stdout
    assert "--params-file FILE / -p name:=value" in res.stdout
    assert res.stderr == ""  # no node was made: nothing was logged


def test_replay_help_lists_remap():
    res = run_to_end(
        [str(BIN / "slidercrank-replay"), "--help"],
        capture_output=True,
        text=True,
        what="--help to end",
    )
    assert res.returncode == 0 and "--remap FROM:=TO" in res.stdout


@pytest.mark.parametrize(
    "cmd", [["slidercrank-replay", "{bag}"], ["report.py", "{bag}", "--out", "{out}"]]
)
def test_a_bag_being_recorded_is_named_as_such_with_its_recorder(cmd, tmp_path):
    """What a live recorder holds (its lock and marker): the answer names it, no recovery."""
    from slidercrank_bag.bag_lock import BagLock

    bag = tmp_path / "live"
    bag.mkdir()
    (bag / "live_0.mcap").write_bytes(b"\x89MCAP0\r\n")  # a recorder's file, just begun
    with BagLock.acquire(bag, purpose="record into it") as lock:
        lock.write_marker()
        argv = [a.format(bag=bag, out=tmp_path / "rep") for a in _argv(cmd)]
        res = subprocess.run(
            argv, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL
        )
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 1 and len(lines) == 1, res.stderr
    assert f"is still being recorded (pid {os.getpid()} on " in lines[0], lines[0]
    assert "slidercrank-bag-recover" not in lines[0]
    assert not (tmp_path / "rep").exists()


SYSTEM_PYTHON_DIRS = "/usr/local/bin:/usr/bin:/bin"


@pytest.mark.skipif(
    __import__("shutil").which("python3", path=SYSTEM_PYTHON_DIRS) is None,
    reason="no system python3 to start the scripts' shebang with",
)
@pytest.mark.parametrize(
    "script", sorted(p.name for p in SCRIPTS.glob("*.py") if p.name != "_venv.py")
)
def test_scripts_run_as_written_under_the_system_python(script, tmp_path):
    """``scripts/X.py --help`` as the README writes it (issue 25.9: ``ModuleNotFoundError``):
    the shebang's python3 is the system's, without the project; the script re-runs itself
    under the repository's .venv/bin/python."""
    path = SCRIPTS / script
    assert os.access(path, os.X_OK), f"{script} is not executable"
    env = {"PATH": SYSTEM_PYTHON_DIRS, "HOME": str(tmp_path)}
    res = subprocess.run(
        [str(path), "--help"], env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.startswith(f"usage: {script}"), res.stdout[:200]


def test_conformance_without_a_plant_says_so_in_one_line_and_what_it_waits_for():
    """Issue 25.8: no plant → a "waiting for" line every 5 s, then one line naming the missing
    node and what was found, exit 1, no report of 40 "not run" clauses."""
    res = run_to_end(
        _argv(["slidercrank-conformance", "--discovery-timeout", "6", "--namespace", "/nobody"]),
        what="slidercrank-conformance without a plant",
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 1, res.stdout + res.stderr
    assert res.stdout == "", res.stdout  # no report
    lines = [line for line in res.stderr.splitlines() if line.startswith("slidercrank-conformance")]
    assert lines[-1].startswith("slidercrank-conformance: no plant at /nobody/plant within 6 s")
    assert "not among" in lines[-1]
    assert any("waiting for the plant node /nobody/plant" in line for line in lines[:-1])
