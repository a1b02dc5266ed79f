"""Node tier: a bad ``--params-file`` stops every node of the project with exit 1 and a message.

Plant, controller, recorder, replay and the live node each get parameter files with a value of
the wrong type, out of range, physically impossible, a misspelt key, or no file at all. Each must
exit 1 before it does anything, printing one line that names the key, the value and the limit,
never a traceback. A file that leaves keys out is not an error: each node has a documented
default for every parameter (tests/graph/test_faults.py runs a plant from a two-key file).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from helpers import run_to_end
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter

MODULES = {
    "plant": "slidercrank_plant.plant_node",
    "controller": "slidercrank_controller.controller_node",
    "recorder": "slidercrank_bag.recorder_node",
    "replay": "slidercrank_bag.replay_node",
    "live": "slidercrank_bag.live_node",
}

# node, parameter lines, what stderr must contain (key, value, limit)
CASES = [
    ("plant", "force_limit: strong", ["'force_limit' = 'strong'", "expected a number"]),
    ("plant", "rate_hz: 1.0e6", ["'rate_hz' = 1000000.0", "maximum 10000.0"]),
    ("plant", "r: 0.2", ["'r' = 0.2", "'l' = 0.127"]),  # r >= l: no mechanism
    ("plant", "m_p: -0.72", ["'m_p' = -0.72", "greater than 0.0"]),
    ("plant", "max_speed: 0.0", ["'max_speed' = 0.0", "greater than 0.0"]),
    ("plant", "forcelimit: 2.0", ["unknown parameter 'forcelimit'", "force_limit"]),
    ("controller", "pulse_max: big", ["'pulse_max' = 'big'", "expected a number"]),
    ("controller", "sample_timeout: -1.0", ["'sample_timeout' = -1.0", "greater than 0.0"]),
    ("controller", "model:\n      r: 0.13", ["'model.r' = 0.13", "'l' = 0.127"]),  # nested
    ("controller", "resonance.k_lod: 0.1", ["unknown parameter 'resonance.k_lod'"]),  # dotted
    ("controller", "pulse_min: 6.0", ["'pulse_min' = 6.0", "'pulse_max' = 5.0"]),
    ("controller", "gain: 2.0", ["unknown parameter 'gain'"]),
    ("recorder", "polling_interval: fast", ["'polling_interval' = 'fast'", "expected a number"]),
    ("recorder", "polling_interval: -1.0", ["'polling_interval' = -1.0", "greater than 0.0"]),
    ("recorder", "subscription_depth: 0", ["'subscription_depth' = 0", "below the minimum 1"]),
    ("recorder", "topics: /a", ["'topics' = '/a'", "expected a list of strings"]),
    ("recorder", "chunk_interval: .nan", ["'chunk_interval' = nan", "finite"]),
    ("recorder", "polling_intervall: 1.0", ["unknown parameter 'polling_intervall'"]),
    # the recorder's and the live node's graph-topic rows are one definition: refused alike
    ("live", "polling_interval: -1.0", ["'polling_interval' = -1.0", "greater than 0.0"]),
    ("live", "status_period: fast", ["'status_period' = 'fast'", "expected a number"]),
    ("replay", "rate: fast", ["'rate' = 'fast'", "expected a number"]),
    ("replay", "rate: -2.0", ["'rate' = -2.0", "greater than 0.0"]),
    ("replay", "delay: .inf", ["'delay' = inf", "finite"]),
    ("replay", "rates: 2.0", ["unknown parameter 'rates'"]),
]


@pytest.fixture(scope="module")
def tiny_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A valid bag, so that the replay gets as far as its parameters."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    bag = tmp_path_factory.mktemp("bag") / "bag"
    with BagWriter(bag) as w:
        w.add_topic("/t/js", "sensor_msgs/msg/JointState", [QosProfile()])
        w.write("/t/js", serialize_message(JointState()), 1, 1)
    return bag


def run_node(node: str, params: Path, tmp_path: Path, bag: Path) -> subprocess.CompletedProcess:
    argv = [sys.executable, "-m", MODULES[node]]
    if node == "recorder":
        argv += ["-a", "-o", str(tmp_path / "bag")]
    if node == "replay":
        argv += [str(bag)]
    argv += ["--ros-args", "--params-file", str(params)]
    return run_to_end(
        argv, capture_output=True, text=True, what="the node to end", stdin=subprocess.DEVNULL
    )


@pytest.mark.parametrize(("node", "line", "needles"), CASES)
def test_bad_parameter_file_exits_1_naming_key_value_and_limit(
    node, line, needles, tmp_path, tiny_bag
):
    params = tmp_path / "params.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    {line}\n", encoding="utf-8")
    res = run_node(node, params, tmp_path, tiny_bag)
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    for needle in needles:
        assert needle in res.stderr, res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "bag").exists()  # the recorder stopped before creating its bag


@pytest.mark.parametrize("node", sorted(MODULES))
def test_missing_parameter_file_exits_1_naming_it(node, tmp_path, tiny_bag):
    missing = tmp_path / "no-such-file.yaml"
    res = run_node(node, missing, tmp_path, tiny_bag)
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert str(missing) in res.stderr
    assert "Traceback" not in res.stderr


@pytest.mark.parametrize(
    ("node", "arg", "needle"),
    [
        ("plant", "r:=0.2", "'r' = 0.2"),
        ("plant", "clock_mode:=sometimes", "'clock_mode' = 'sometimes'"),
        ("controller", "paper.reference_load:=-1.0", "'paper.reference_load' = -1.0"),
    ],
)
def test_bad_command_line_override_exits_1_the_same_way(node, arg, needle):
    res = run_to_end(
        [sys.executable, "-m", MODULES[node], "--ros-args", "-p", arg],
        capture_output=True,
        text=True,
        what="the node to refuse the override",
        stdin=subprocess.DEVNULL,
    )
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert needle in res.stderr
    assert "Traceback" not in res.stderr


CONFIG = Path(__file__).resolve().parents[2] / "ros_ws" / "src"


@pytest.mark.parametrize(
    ("node", "file_line", "arg", "needle"),
    [
        # rcl drops a -p rule whose type differs from the file's value; it must not pass silently.
        ("plant", None, "force_limit:=abc", "'force_limit' = 'abc'"),
        ("plant", None, "rate_hz:=1e9", "'rate_hz' = 1000000000.0"),
        ("controller", None, "pulse_positive:=abc", "'pulse_positive' = 'abc'"),
        ("recorder", "polling_interval: 1.0", "polling_interval:=fast", "'polling_interval'"),
        ("replay", "rate: 1.0", "rate:=fast", "'rate' = 'fast'"),
    ],
)
def test_override_next_to_a_parameter_file_is_not_dropped(
    node, file_line, arg, needle, tmp_path, tiny_bag
):
    if file_line is None:  # the package's own file, as the README runs it
        params = CONFIG / f"slidercrank_{node}" / "config" / f"{node}.yaml"
    else:
        params = tmp_path / "params.yaml"
        params.write_text(f"/**:\n  ros__parameters:\n    {file_line}\n", encoding="utf-8")
    argv = [sys.executable, "-m", MODULES[node]]
    if node == "recorder":
        argv += ["-a", "-o", str(tmp_path / "bag")]
    if node == "replay":
        argv += [str(tiny_bag)]
    argv += ["--ros-args", "--params-file", str(params), "-p", arg]
    res = run_to_end(
        argv,
        capture_output=True,
        text=True,
        what="the node to refuse the override",
        stdin=subprocess.DEVNULL,
    )
    assert res.returncode == 1, (res.returncode, res.stdout, res.stderr)
    assert needle in res.stderr
    assert "Traceback" not in res.stderr
    assert not (tmp_path / "bag").exists()
