"""Isolation by default: every entry point joins ROS with localhost-only discovery.

See docs/isolation.md.

Each console script of the project is run with ``ROS_AUTOMATIC_DISCOVERY_RANGE`` unset and a
chosen ``ROS_DOMAIN_ID``, under a probe that replaces ``rclpy.init``: the probe prints the two
variables (and the Fast DDS profile file) as the process has them at the moment it would join the
graph, then exits. The recorder joins with ``SYSTEM_DEFAULT`` and its own profile, which keeps
discovery and transport on the loopback (rmw_fastrtps would add shared memory with LOCALHOST).
So this checks what rcl reads at initialisation (the range is fixed per context then), in the
real entry point with its real arguments, without starting a graph. Whether Fast DDS then keeps
discovery on the loopback interface is the middleware's part (Jazzy's documented meaning of
LOCALHOST) and is not re-tested here; two hosts would be needed to observe it.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from helpers import run_to_end
from slidercrank_interface.ros_env import (
    FASTDDS_PROFILES,
    PLANT_REALTIME_PROFILES,
    RECORDER_DISCOVERY_RANGE,
    RECORDER_PROFILES,
)

REPO = Path(__file__).resolve().parents[2]

PROBE = """
import json, os, sys
import rclpy

def probe(*args, **kwargs):
    keys = ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "FASTRTPS_DEFAULT_PROFILES_FILE",
            "RMW_FASTRTPS_PUBLICATION_MODE")
    print("PROBE " + json.dumps({k: os.environ.get(k) for k in keys}), flush=True)
    os._exit(0)

rclpy.init = probe
from importlib.metadata import entry_points
name = sys.argv[1]
(ep,) = [e for e in entry_points(group="console_scripts") if e.name == name]
sys.argv = [name, *sys.argv[2:]]
sys.exit(ep.load()())
"""

# Entry point: its arguments up to the moment it joins ROS (None: it never does).
ARGS: dict[str, list[str] | None] = {
    "slidercrank-plant": [],
    "slidercrank-controller": [],
    "slidercrank-record": ["-a", "-o", "{tmp}/bag"],
    "slidercrank-live": ["--live-port", "0"],
    "slidercrank-replay": ["{tmp}/no-bag"],
    "slidercrank-run": ["main", "--out", "{tmp}/runs", "--duration", "1", "--quiet"],
    "slidercrank-conformance": [],
    "slidercrank-selfcheck": ["--listen"],  # the talker forces a private isolated_env()
    "slidercrank-bag-recover": None,  # a file tool: no ROS at all
    "slidercrank-study": None,  # offline studies: no ROS at all
    "slidercrank-rig-driver": [],  # the kit's main, as the plant
    "slidercrank-rig-device": None,  # the example drive: UDP only, no ROS
}


def project_entry_points() -> list[str]:
    return sorted(
        e.name for e in entry_points(group="console_scripts") if e.value.startswith("slidercrank")
    )


def probe(name: str, tmp: Path, env_changes: dict[str, str | None], *extra: str) -> dict | None:
    """Discovery range and domain id of the entry point at ``rclpy.init`` (None: it never got
    there); the recorder's own profile is shown as part of its range."""
    got = probe_all(name, tmp, env_changes, *extra)
    if got is None:
        return None
    got.pop("RMW_FASTRTPS_PUBLICATION_MODE")
    profile = got.pop("FASTRTPS_DEFAULT_PROFILES_FILE")
    if profile == str(RECORDER_PROFILES) and got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == (
        RECORDER_DISCOVERY_RANGE
    ):
        # The recorder: rmw leaves discovery to its profile, which keeps it on the loopback.
        got["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST (recorder profile)"
    return got


def probe_all(name: str, tmp: Path, env_changes: dict[str, str | None], *extra: str) -> dict | None:
    """The middleware variables of the entry point's environment at ``rclpy.init``."""
    env = dict(os.environ)
    for key, value in env_changes.items():
        if value is None:
            env.pop(key, None)
        else:
            env[key] = value
    tmp = tmp / f"probe{len(list(tmp.iterdir()))}"  # a fresh directory per run (runs/<time>)
    tmp.mkdir()
    args = [a.format(tmp=tmp) for a in ARGS[name] or []]
    # It waits for the entry point to reach rclpy.init (the probe prints and exits) or to end
    # without: imports and argument handling only, nothing about time is proven (alone 1-3 s,
    # over 60 s once at a load of 12 on the two cores): the shared give-up.
    res = run_to_end(
        [sys.executable, "-c", PROBE, name, *args, *extra],
        what=f"{name} to reach rclpy.init or end",
        env=env,
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    lines = [ln for ln in res.stdout.splitlines() if ln.startswith("PROBE ")]
    if not lines:
        return None
    got: dict = json.loads(lines[-1][6:])
    return got


def test_every_entry_point_is_covered():
    # A new console script must say here how it joins ROS (or that it does not).
    assert project_entry_points() == sorted(ARGS)


@pytest.mark.parametrize("name", [n for n, a in ARGS.items() if a is not None])
def test_entry_point_joins_on_localhost_unless_told_otherwise(name, tmp_path):
    got = probe(name, tmp_path, {"ROS_AUTOMATIC_DISCOVERY_RANGE": None, "ROS_DOMAIN_ID": "37"})
    # The recorder, the live node (a late joiner: docs/live.md) and the controller (restarted
    # beside a stopped one: docs/realtime.md) join with the recorder's profile (UDP on the
    # loopback only, see ros_env).
    rec = ("slidercrank-record", "slidercrank-live", "slidercrank-controller")
    local = "LOCALHOST (recorder profile)" if name in rec else "LOCALHOST"
    assert got == {"ROS_AUTOMATIC_DISCOVERY_RANGE": local, "ROS_DOMAIN_ID": "37"}
    # The user's choice wins: opening the emulator to the rig's network is one variable.
    got = probe(name, tmp_path, {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "5"})
    assert got == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_DOMAIN_ID": "5"}


def test_only_a_realtime_plants_process_gets_asynchronous_writers(tmp_path):
    """Issue 17: the realtime plant publishes through the flow controller's profile (with the
    publication mode rmw needs to keep it); lockstep and the other nodes stay synchronous."""
    mode = "RMW_FASTRTPS_PUBLICATION_MODE"
    project = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(FASTDDS_PROFILES), mode: None}

    def middleware(name: str, changes: dict[str, str | None], *extra: str) -> tuple:
        got = probe_all(name, tmp_path, changes, *extra)
        assert got is not None
        return got["FASTRTPS_DEFAULT_PROFILES_FILE"], got[mode]

    realtime = (str(PLANT_REALTIME_PROFILES), "AUTO")
    # By hand: realtime by default (--params-file and -p are read as rcl merges them:
    # tests/core/test_fastdds_profiles.py).
    assert middleware("slidercrank-plant", project) == realtime
    synchronous = (str(FASTDDS_PROFILES), None)
    lockstep = ("--ros-args", "-p", "clock_mode:=lockstep")
    assert middleware("slidercrank-plant", project, *lockstep) == synchronous
    # The controller reads over UDP on the loopback (the recorder's profile, with the same
    # synchronous writers): a controller restarted after a stopped one heard samples again.
    assert middleware("slidercrank-controller", project) == (str(RECORDER_PROFILES), None)
    # A file of the user's own wins, as for every node.
    mine = {**project, "FASTRTPS_DEFAULT_PROFILES_FILE": str(tmp_path / "mine.xml")}
    assert middleware("slidercrank-plant", mine) == (str(tmp_path / "mine.xml"), None)


def test_the_runner_picks_a_private_domain_or_the_one_given(tmp_path):
    unset = {"ROS_AUTOMATIC_DISCOVERY_RANGE": None, "ROS_DOMAIN_ID": None}
    got = probe("slidercrank-run", tmp_path, unset)
    assert got is not None and got["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(got["ROS_DOMAIN_ID"]) <= 101  # never the shared default 0
    got = probe("slidercrank-run", tmp_path, unset, "--domain-id", "17")
    assert got == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_DOMAIN_ID": "17"}


@pytest.mark.parametrize("name", [n for n, a in ARGS.items() if a is None])
def test_tools_without_a_graph_never_join_one(name, tmp_path):
    assert probe(name, tmp_path, {}, str(tmp_path / "no-bag")) is None


def test_scripts_that_start_ros_set_isolation():
    """scripts/ and the packages: every file calling rclpy.init sets the discovery range (itself,
    or through ``runner.graph_env``, which applies the isolation defaults)."""
    files = [*REPO.glob("scripts/*.py"), *REPO.glob("ros_ws/src/*/*/*.py")]
    offenders = [
        str(f.relative_to(REPO))
        for f in files
        if re.search(r"rclpy\.init\(", f.read_text(encoding="utf-8"))
        and not re.search(
            r"apply_isolation_defaults\(|isolated_env\(|graph_env\(|ROS_AUTOMATIC_DISCOVERY_RANGE",
            f.read_text(encoding="utf-8"),
        )
    ]
    assert not offenders, offenders
