"""Core tier: the Fast DDS profile files every process starts with are valid and agree.

Fast DDS does not fail on a profile file it cannot parse: it logs an error and runs on its
defaults, so a broken file (a ``--`` inside a comment once did it) would silently undo the
recorder margin's writer settings. These checks read the files as the XML they must be.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from slidercrank_interface.interface import DEFAULT_RECORDER_MARGIN_S, NOMINAL_RATE_HZ
from slidercrank_interface.ros_env import FASTDDS_PROFILES, RECORDER_PROFILES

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


def test_both_files_parse_and_hold_one_default_writer_profile():
    for path in (FASTDDS_PROFILES, RECORDER_PROFILES):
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
