"""Core tier: the Fast DDS profile files every process starts with are valid and agree, and
only a realtime plant's process starts with the asynchronous writers' file.

Fast DDS does not fail on a profile file it cannot parse: it logs an error and runs on its
defaults, so a broken file (a ``--`` inside a comment once did it) would silently undo the
recorder margin's writer settings. These checks read the files as the XML they must be.
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from slidercrank_driver import main as driver_main
from slidercrank_interface.contract_qos import DEFAULT_RECORDER_MARGIN_S, NOMINAL_RATE_HZ
from slidercrank_interface.ros_env import (
    FASTDDS_PROFILES,
    PLANT_REALTIME_PROFILES,
    PROFILES_ENV,
    PUBLICATION_MODE_ENV,
    RECORDER_PROFILES,
    plant_profiles_mismatch,
    use_plant_profiles,
)
from slidercrank_plant import plant_node

ALL_FILES = (FASTDDS_PROFILES, RECORDER_PROFILES, PLANT_REALTIME_PROFILES)
# The package's own file, beside this test: an installed module has no config/ beside it.
PLANT_YAML = Path(__file__).resolve().parents[1] / "config" / "plant.yaml"

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def _profiles(path) -> ET.Element:
    root = ET.parse(path).getroot()  # raises ParseError on a malformed file
    assert root.tag == f"{NS}dds", f"{path.name}: root element {root.tag}"
    profiles = root.find(f"{NS}profiles")
    assert profiles is not None, f"{path.name}: no <profiles>"
    return profiles


def _writer(profiles: ET.Element) -> ET.Element:
    writers = profiles.findall(f"{NS}data_writer")
    assert len(writers) == 1 and writers[0].get("is_default_profile") == "true"
    return writers[0]


def test_every_file_parses_and_holds_one_default_writer_profile():
    for path in ALL_FILES:
        _writer(_profiles(path))


def test_the_recorders_file_has_exactly_the_common_writer_defaults():
    """The recorder's processes publish too (its status): their writers behave like everyone's."""
    common = ET.tostring(_writer(_profiles(FASTDDS_PROFILES)))
    recorder = ET.tostring(_writer(_profiles(RECORDER_PROFILES)))
    assert recorder == common


def test_writer_lists_are_reserved_for_the_default_margin():
    allocated = _writer(_profiles(FASTDDS_PROFILES)).find(
        f"{NS}topic/{NS}resourceLimitsQos/{NS}allocated_samples"
    )
    assert allocated is not None
    assert int(allocated.text or "") == round(DEFAULT_RECORDER_MARGIN_S * NOMINAL_RATE_HZ)


def test_the_recorders_participant_uses_only_its_declared_loopback_udp_transport():
    profiles = _profiles(RECORDER_PROFILES)
    declared = {
        d.findtext(f"{NS}transport_id"): d for d in profiles.iter(f"{NS}transport_descriptor")
    }
    participant = profiles.find(f"{NS}participant")
    assert participant is not None and participant.get("is_default_profile") == "true"
    rtps = participant.find(f"{NS}rtps")
    assert rtps is not None
    used = [t.text for t in rtps.iter(f"{NS}transport_id")]
    assert used and set(used) <= set(declared), (used, sorted(declared))
    assert rtps.findtext(f"{NS}useBuiltinTransports") == "false"  # no shared memory
    for tid in used:
        d = declared[tid]
        assert d.findtext(f"{NS}type") == "UDPv4"
        assert [a.text for a in d.iter(f"{NS}address")] == ["127.0.0.1"]


def _text(element: ET.Element) -> str:
    """The element as canonical XML without the whitespace around it and its children."""
    return ET.canonicalize(ET.tostring(element).decode().rstrip(), strip_text=True)


def test_the_realtime_plants_writers_are_the_common_ones_plus_asynchronous_publication():
    common = _writer(_profiles(FASTDDS_PROFILES))
    plant_profiles = _profiles(PLANT_REALTIME_PROFILES)
    plant = _writer(plant_profiles)
    for child in common:  # the margin's settings (resource limits, times): the same elements
        same = plant.findall(child.tag)
        assert [_text(c) for c in same] == [_text(child)], child.tag
    extra = sorted(c.tag.removeprefix(NS) for c in plant if c.tag not in {c.tag for c in common})
    assert extra == ["historyMemoryPolicy", "qos"]
    assert plant.findtext(f"{NS}historyMemoryPolicy") == "PREALLOCATED_WITH_REALLOC"
    assert plant.findtext(f"{NS}qos/{NS}data_sharing/{NS}kind") == "OFF"
    mode = plant.find(f"{NS}qos/{NS}publishMode")
    assert mode is not None and mode.findtext(f"{NS}kind") == "ASYNCHRONOUS"
    controllers = {
        d.findtext(f"{NS}name"): d for d in plant_profiles.iter(f"{NS}flow_controller_descriptor")
    }
    flow = controllers[mode.findtext(f"{NS}flow_controller_name")]  # declared in the same file
    # The limit is above what the plant sends (three ~200 B topics at 1 kHz to three readers).
    rate = int(flow.findtext(f"{NS}max_bytes_per_period") or "") / int(
        flow.findtext(f"{NS}period_ms") or ""
    )
    assert rate * 1000 > 3 * 3 * 200 * NOMINAL_RATE_HZ
    participant = plant_profiles.find(f"{NS}participant")
    assert participant is not None and participant.get("is_default_profile") == "true"
    # AUTO hands the readers' memory policy and data sharing to the file too: as rmw sets them.
    reader = plant_profiles.find(f"{NS}data_reader")
    assert reader is not None and reader.get("is_default_profile") == "true"
    assert reader.findtext(f"{NS}historyMemoryPolicy") == "PREALLOCATED_WITH_REALLOC"
    assert reader.findtext(f"{NS}qos/{NS}data_sharing/{NS}kind") == "OFF"


def test_every_other_process_keeps_synchronous_writers_and_no_flow_controller():
    for path in (FASTDDS_PROFILES, RECORDER_PROFILES):
        profiles = _profiles(path)
        assert _writer(profiles).find(f"{NS}qos/{NS}publishMode") is None, path.name
        assert next(profiles.iter(f"{NS}flow_controller_descriptor"), None) is None, path.name


@pytest.mark.parametrize(
    ("clock", "chosen", "profiles", "mode"),
    [
        ("realtime", True, str(PLANT_REALTIME_PROFILES), "AUTO"),
        ("lockstep", False, str(FASTDDS_PROFILES), None),
    ],
)
def test_only_a_realtime_plant_takes_the_asynchronous_profile(clock, chosen, profiles, mode):
    env = {PROFILES_ENV: str(FASTDDS_PROFILES)}
    assert use_plant_profiles(clock, env) is chosen
    assert env[PROFILES_ENV] == profiles
    assert env.get(PUBLICATION_MODE_ENV) == mode


def test_no_profile_set_counts_as_the_projects_own():
    env: dict[str, str] = {}
    assert use_plant_profiles("realtime", env)
    assert env[PROFILES_ENV] == str(PLANT_REALTIME_PROFILES)


@pytest.mark.parametrize(
    "users",
    [
        {PROFILES_ENV: "/home/me/my_profiles.xml"},
        {PROFILES_ENV: ""},
        {PUBLICATION_MODE_ENV: "SYNCHRONOUS"},
    ],
)
def test_a_users_profile_file_or_publication_mode_wins(users):
    env = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", PROFILES_ENV: str(FASTDDS_PROFILES)}
    env.update(users)
    before = dict(env)
    assert not use_plant_profiles("realtime", env)
    assert env == before  # apply_isolation_defaults had nothing to add either


@pytest.mark.parametrize(
    ("clock", "env", "warned"),
    [
        # What main chose fits the parameter the node took: no warning.
        (
            "realtime",
            {PROFILES_ENV: str(PLANT_REALTIME_PROFILES), PUBLICATION_MODE_ENV: "AUTO"},
            None,
        ),
        ("lockstep", {PROFILES_ENV: str(FASTDDS_PROFILES)}, None),
        ("realtime", {PROFILES_ENV: "/home/me/my_profiles.xml"}, None),  # the user's choice
        (
            "realtime",
            {PROFILES_ENV: str(FASTDDS_PROFILES), PUBLICATION_MODE_ENV: "SYNCHRONOUS"},
            None,
        ),
        # It does not: the other clock's writers, said once.
        ("lockstep", {PROFILES_ENV: str(PLANT_REALTIME_PROFILES)}, "asynchronous writers"),
        ("realtime", {PROFILES_ENV: str(FASTDDS_PROFILES)}, "synchronous writers"),
    ],
)
def test_a_profile_that_does_not_fit_the_plants_clock_is_named(clock, env, warned):
    before = dict(env)
    said = plant_profiles_mismatch(clock, env)
    assert env == before  # judged on a copy
    assert (said is None) if warned is None else (said is not None and warned in said), said


def _params_file(tmp_path: Path, clock: str, key: str = "/**") -> str:
    path = tmp_path / f"{clock}.yaml"
    path.write_text(f"{key}:\n  ros__parameters:\n    clock_mode: {clock}\n", encoding="utf-8")
    return str(path)


def test_the_plants_clock_mode_is_read_from_its_arguments_as_rcl_merges_them(tmp_path):
    exe = "slidercrank-plant"
    assert plant_node.clock_mode_of([exe]) == "realtime"  # the table's default
    assert plant_node.clock_mode_of([exe, "--ros-args", "--params-file", str(PLANT_YAML)]) == (
        "realtime"
    )
    lock = _params_file(tmp_path, "lockstep", "/slidercrank/plant")
    assert plant_node.clock_mode_of([exe, "--ros-args", "--params-file", lock]) == "lockstep"
    assert (
        plant_node.clock_mode_of(
            [exe, "--ros-args", "--params-file", lock, "--params-file", str(PLANT_YAML)]
        )
        == "realtime"
    )  # the later file wins
    assert (
        plant_node.clock_mode_of(
            [exe, "--ros-args", "--params-file", lock, "-p", "clock_mode:=realtime"]
        )
        == "realtime"
    )  # the command line wins
    assert plant_node.clock_mode_of([exe, "--ros-args", "-p", "clock_mode:=lockstep"]) == (
        "lockstep"
    )
    missing = str(tmp_path / "missing.yaml")
    assert plant_node.clock_mode_of([exe, "--ros-args", "--params-file", missing]) == "realtime"
    # A section for another node does not apply; a renamed plant (__node:=) takes its own.
    rig = _params_file(tmp_path, "lockstep", "/rig/rig_driver")
    assert plant_node.clock_mode_of([exe, "--ros-args", "--params-file", rig]) == "realtime"
    for remap in ("__node:=rig_driver", "plant:__node:=rig_driver"):
        argv = [exe, "--ros-args", "-r", remap, "--params-file", rig]
        assert plant_node.clock_mode_of(argv) == "lockstep", remap


@pytest.mark.parametrize(
    ("argv", "profiles", "mode"),
    [
        ([], str(PLANT_REALTIME_PROFILES), "AUTO"),
        (["--ros-args", "-p", "clock_mode:=lockstep"], str(FASTDDS_PROFILES), None),
    ],
)
def test_the_plants_main_chooses_the_profile_before_rclpy_init(monkeypatch, argv, profiles, mode):
    """What the process's environment holds when ``run_table_node`` (rclpy.init) starts."""
    monkeypatch.setenv(PROFILES_ENV, str(FASTDDS_PROFILES))
    monkeypatch.setenv(PUBLICATION_MODE_ENV, "")
    monkeypatch.delenv(PUBLICATION_MODE_ENV)
    seen: dict[str, str | None] = {}

    def fake_run_table_node(*args: object, **kwargs: object) -> int:
        seen.update({k: os.environ.get(k) for k in (PROFILES_ENV, PUBLICATION_MODE_ENV)})
        return 0

    monkeypatch.setattr(driver_main, "run_table_node", fake_run_table_node)  # the kit's main
    assert plant_node.main(["slidercrank-plant", *argv]) == 0
    assert seen == {PROFILES_ENV: profiles, PUBLICATION_MODE_ENV: mode}
