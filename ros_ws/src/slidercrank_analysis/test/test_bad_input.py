"""Bad input in the functional core: the shared command-line checks, reset limits, ``-p`` rules,
and recovery that never touches a live bag and works on the files of exactly one bag.

docs/bad-input.md has the table of what each entry point answers;
tests/nodes/test_entry_points_bad_input.py runs the entry points themselves.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import pytest

from slidercrank_bag import recover
from slidercrank_bag.bag_lock import MARKER_NAME, BagLock, read_marker
from slidercrank_bag.errors import BagError
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter
from slidercrank_interface.cli_args import (
    DOMAIN_ID_MAX,
    ArgumentParser,
    Range,
    UsageError,
    check_domain_env,
    check_values,
    domain_id,
    existing_path,
    number,
    output_dir,
)
from slidercrank_plant.plant_config import THETA0_LIMIT, reset_refusal

# --- the shared checks ------------------------------------------------------------------------


@pytest.mark.parametrize("text", ["0", "-1", "nan", "inf", "-inf", "x", ""])
def test_positive_number_refuses_with_value_and_range(text):
    parse = number(0.0, 100.0, min_inclusive=False, unit="s")
    with pytest.raises(argparse.ArgumentTypeError) as err:
        parse(text)
    assert str(err.value) == f"{text!r} is not allowed: expected a finite number > 0 and <= 100 [s]"


def test_number_accepts_the_limits_it_names():
    assert number(0.0, 100.0, min_inclusive=False)("100") == 100.0
    assert number(1, integer=True)("1") == 1
    with pytest.raises(argparse.ArgumentTypeError, match="expected an integer >= 1"):
        number(1, integer=True)("1.5")


def test_domain_ids_outside_0_to_232_are_refused():
    assert domain_id("0") == 0 and domain_id(str(DOMAIN_ID_MAX)) == DOMAIN_ID_MAX
    for bad in ("233", "-1", "1e3", "seven"):
        with pytest.raises(argparse.ArgumentTypeError, match="integer >= 0 and <= 232"):
            domain_id(bad)
    with pytest.raises(UsageError, match=r"ROS_DOMAIN_ID: 'abc' is not allowed"):
        check_domain_env({"ROS_DOMAIN_ID": "abc"})
    check_domain_env({"ROS_DOMAIN_ID": "17"})
    check_domain_env({})


def test_check_values_names_the_parameter_value_and_range():
    ranges = {"rate": Range(0.0, min_inclusive=False), "depth": Range(1, integer=True)}
    with pytest.raises(UsageError) as err:
        check_values({"rate": float("nan"), "depth": 3}, ranges)
    assert str(err.value) == "parameter 'rate' = nan is not allowed: expected a finite number > 0"
    with pytest.raises(UsageError, match=r"'depth' = 0 is not allowed: expected an integer >= 1"):
        check_values({"rate": 1.0, "depth": 0}, ranges)
    check_values({"rate": 2.0, "depth": 1}, ranges)


def test_output_dir_checks_without_creating(tmp_path):
    new = tmp_path / "a" / "b"
    assert output_dir(new, "--out") == new
    assert not (tmp_path / "a").exists()  # checked, nothing made
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(UsageError, match=r"--out '.*file/x': cannot be created, '.*file' is not a"):
        output_dir(blocker / "x", "--out")
    with pytest.raises(UsageError, match="exists and is not a directory"):
        output_dir(blocker, "--out")
    full = tmp_path / "full"
    full.mkdir()
    (full / "f").write_text("x")
    output_dir(full, "--out")
    with pytest.raises(UsageError, match="already exists and is not empty"):
        output_dir(full, "-o", must_not_exist=True)


def test_existing_path_says_what_is_missing(tmp_path):
    with pytest.raises(UsageError, match=r"^BAG '.*nothere': no such file or directory$"):
        existing_path(tmp_path / "nothere", "BAG")
    with pytest.raises(UsageError, match="is not a file"):
        existing_path(tmp_path, "--params", kind="file")


def test_parser_error_is_one_line_and_exit_1(capsys):
    ap = ArgumentParser(prog="tool")
    ap.add_argument("--duration", type=number(0.0, min_inclusive=False))
    with pytest.raises(SystemExit) as exc:
        ap.parse_args(["--duration", "-3"])
    assert exc.value.code == 1
    err = capsys.readouterr().err
    assert err.splitlines() == [
        "tool: argument --duration: '-3' is not allowed: expected a finite number > 0 (see --help)"
    ]


# --- the plant's reset ------------------------------------------------------------------------


def test_reset_refuses_absurd_states_with_the_limit():
    assert reset_refusal(0.3, 25.0, 500.0) is None
    assert reset_refusal(-THETA0_LIMIT, 0.0, 500.0) is None
    msg = reset_refusal(1e20, 0.0, 500.0)
    assert msg == f"theta0 = 1e+20 rad is beyond the limit +-{THETA0_LIMIT:g} rad"
    assert "1e+06" in msg
    assert "beyond max_speed 500 rad/s" in reset_refusal(0.0, -1e9, 500.0)
    assert "must be finite" in reset_refusal(float("nan"), 0.0, 500.0)
    assert "must be finite" in reset_refusal(0.0, float("inf"), 500.0)


# --- -p rules ---------------------------------------------------------------------------------


def test_command_line_rules_are_typed_as_rcl_types_them():
    from slidercrank_interface.ros_params import command_line_overrides

    argv = [
        "prog",
        "-p",
        "ignored:=1",  # not in a --ros-args section
        "--ros-args",
        "--params-file",
        "plant.yaml",
        "-p",
        "force_limit:=abc",
        "--param",
        "rate_hz:=1e3",
        "-p",
        "wait_for_subscribers:=0",
        "-p",
        "autostart:=false",
        "-r",
        "__ns:=/x",
        "-p",
        "topics:=[a, b]",
        "--",
        "-p",
        "after:=1",
    ]
    got = {p.name: p.value for p in command_line_overrides(argv)}
    assert got == {
        "force_limit": "abc",
        "rate_hz": 1000.0,
        "wait_for_subscribers": 0,
        "autostart": False,
        "topics": ["a", "b"],
    }


# --- recovery: a live bag is never touched, one bag's files only -----------------------------


def _bag(path: Path, n: int = 2000, *, cut: bool = True) -> Path:
    """A bag of ``n`` messages; ``cut``: its file truncated mid-way (a recorder killed)."""
    with BagWriter(path, chunk_size=4096, compression="none") as w:
        w.add_topic("/x", "std_msgs/msg/String", [QosProfile()])
        for i in range(n):
            w.write("/x", bytes(64), 1_000_000 * (i + 1), 1_000_000 * (i + 1))
    (path / "metadata.yaml").unlink()
    mcap = path / f"{path.name}_0.mcap"
    if cut:
        os.truncate(mcap, mcap.stat().st_size // 2)
    return mcap


def test_recovery_refuses_a_bag_whose_recorder_holds_it(tmp_path):
    bag = tmp_path / "live"
    mcap = _bag(bag)
    before = mcap.read_bytes()
    with BagLock.acquire(bag, purpose="record into it") as lock:  # what a live recorder holds
        lock.write_marker()
        for target in (bag, mcap):
            with pytest.raises(
                BagError, match=r"is still being recorded \(pid \d+ .*cannot recover"
            ):
                recover.recover_bag(target, log=lambda *_: None)
        assert recover.main([str(bag)]) == 1
    assert mcap.read_bytes() == before  # untouched: no .truncated, no metadata.yaml
    assert sorted(p.name for p in bag.iterdir()) == sorted([MARKER_NAME, "live_0.mcap"])


def test_recovery_recognises_the_marker_of_a_dead_recorder_and_removes_it(tmp_path):
    bag = tmp_path / "dead"
    _bag(bag)
    lock = BagLock.acquire(bag, purpose="record into it")
    lock.write_marker()
    lock.release()  # the process died: the kernel dropped the lock, the marker stays
    marker = read_marker(bag)
    assert marker.startswith(f"pid {os.getpid()} ")
    meta = recover.recover_bag(bag, log=lambda *_: None)
    assert not (bag / MARKER_NAME).exists()
    assert f"recorder died ({marker})" in meta["custom_data"][recover.RECOVERED_KEY]
    assert 0 < meta["message_count"] < 2000


def test_recovery_of_one_file_takes_exactly_its_bags_files(tmp_path):
    bag = tmp_path / "run"
    mcap = _bag(bag)
    other = tmp_path / "other"
    _bag(other, n=300, cut=False)
    os.replace(other / "other_0.mcap", bag / "other_0.mcap")  # a neighbour of another bag
    (bag / "junk.mcap").write_bytes(b"not an mcap file at all")  # an unreadable neighbour
    meta = recover.recover_bag(mcap, log=lambda *_: None)
    assert meta["relative_file_paths"] == ["run_0.mcap"]
    assert meta["message_count"] == read_metadata_yaml(bag)["message_count"] < 2000
    assert (bag / "junk.mcap").read_bytes() == b"not an mcap file at all"
    # The directory names its bag (run_*.mcap); the neighbours are not folded in.
    assert recover.recover_bag(bag, log=lambda *_: None)["relative_file_paths"] == ["run_0.mcap"]


def test_recovery_of_a_folder_of_several_bags_asks_for_one_file(tmp_path):
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    for name in ("a", "b"):
        _bag(tmp_path / name, n=100, cut=False)
        os.replace(tmp_path / name / f"{name}_0.mcap", mixed / f"{name}_0.mcap")
    with pytest.raises(BagError, match=r"holds the files of 2 bags \(a, b\): give one \.mcap"):
        recover.recover_bag(mixed, log=lambda *_: None)
    assert not (mixed / "metadata.yaml").exists()


@pytest.mark.parametrize("name", ["nothere", "file.txt"])
def test_recovery_of_a_wrong_path_says_so(tmp_path, name):
    if name == "file.txt":
        (tmp_path / name).write_text("x")
    with pytest.raises(BagError, match=r"does not exist|neither a bag directory nor an \.mcap"):
        recover.recover_bag(tmp_path / name, log=lambda *_: None)


# --- the report of a recovered or mixed bag -----------------------------------------------------


def test_report_says_recovered_and_never_gives_a_negative_loss(tmp_path):
    import dataclasses

    import numpy as np

    from slidercrank_analysis import analysis as ana
    from slidercrank_analysis import offline
    from slidercrank_analysis.report import markdown, summary_dict
    from slidercrank_controller.control_params import ControllerParams
    from slidercrank_model.physical_params import PlantParams

    run = offline.run(PlantParams(), ControllerParams(), 2.0).data
    ns = run.namespace.rstrip("/")
    n = len(run.samples)
    stamps = run.time_origin_ns + np.arange(n, dtype=np.int64) * 1_000_000
    # Two plants in one bag: every stamp twice, the counter says n.
    mixed = np.sort(np.concatenate([stamps, stamps + 500_000]))
    run = dataclasses.replace(
        run,
        plant_status=ana.StatusArrays(
            t=np.array([(n - 1) * 1e-3]), fields={"samples_published": np.array([float(n)])}
        ),
        recorded={**run.recorded, f"{ns}/joint_states": mixed.size},
        topic_stamps={**run.topic_stamps, f"{ns}/joint_states": mixed},
        custom_data={recover.RECOVERED_KEY: "run_0.mcap: kept 3 messages; recorder died (pid 7)"},
    )
    an = ana.analyse(run)
    assert an.topics[f"{ns}/joint_states"].lost is None  # not -n
    s = summary_dict(run, an)
    assert s["recovered"].startswith("run_0.mcap: kept 3 messages")
    assert s["topics_over_counted"] == [f"{ns}/joint_states"]
    assert s["messages_lost_total"] is None or s["messages_lost_total"] >= 0
    text = markdown(s, tmp_path / "bag")
    assert "this bag was recovered after its recorder stopped" in text
    assert "recorder died (pid 7)" in text
    assert "more than one publisher (two plants?)" in text
    assert all(t["lost"] is None or t["lost"] >= 0 for t in s["topics"].values())


# --- damaged and live bags get the advice that applies (issue 25 item 7) ----------------------


def test_reading_a_live_bag_names_its_recorder_not_recovery(tmp_path):
    from slidercrank_bag.playback import bag_mcap_files

    bag = tmp_path / "live"
    mcap = _bag(bag)
    with BagLock.acquire(bag, purpose="record into it") as lock:
        lock.write_marker()
        for target in (bag, mcap):
            with pytest.raises(BagError) as err:
                bag_mcap_files(target)
            text = str(err.value)
            assert f"is still being recorded (pid {os.getpid()} " in text
            assert "slidercrank-bag-recover" not in text
    with pytest.raises(
        BagError, match=r"unfinished \(its recorder died\?\): run slidercrank-bag-r"
    ):
        bag_mcap_files(bag)  # the lock is gone: now it is a dead recorder's bag


def test_an_empty_mcap_file_is_called_empty(tmp_path):
    from slidercrank_bag.playback import bag_mcap_files

    bag = tmp_path / "empty"
    bag.mkdir()
    (bag / "empty_0.mcap").write_bytes(b"")
    with pytest.raises(BagError, match=r"is empty \(0 bytes\): nothing was recorded into it"):
        bag_mcap_files(bag)
    with pytest.raises(BagError, match=r"is empty \(0 bytes\): nothing was ever written"):
        recover.recover_bag(bag, log=lambda *_: None)
    assert sorted(p.name for p in bag.iterdir()) == ["empty_0.mcap"]  # nothing left behind


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9])
def test_a_truncated_metadata_yaml_is_called_damaged(tmp_path, keep):
    from slidercrank_bag.playback import bag_mcap_files

    bag = tmp_path / "bag"
    _bag(bag, n=50, cut=False)
    recover.recover_bag(bag, log=lambda *_: None)  # writes a complete metadata.yaml
    meta = bag / "metadata.yaml"
    text = meta.read_text()
    meta.write_text(text[: int(len(text) * keep)])
    with pytest.raises(BagError, match=r"metadata.yaml' .*damaged.*slidercrank-bag-recover"):
        bag_mcap_files(bag)
    recover.recover_bag(bag, log=lambda *_: None)  # the advice works: it is rebuilt
    assert read_metadata_yaml(bag)["message_count"] == 50


def test_recovery_on_a_full_disk_says_so_and_leaves_nothing(tmp_path, monkeypatch):
    import errno

    from slidercrank_bag import mcap_file

    bag = tmp_path / "run"
    mcap = _bag(bag)
    before = mcap.read_bytes()

    def full(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(mcap_file._UnbufferedFile, "write", full)
    with pytest.raises(BagError, match=r"cannot write '.*run_0.mcap.recovering': No space left"):
        recover.recover_bag(bag, log=lambda *_: None)
    assert sorted(p.name for p in bag.iterdir()) == ["run_0.mcap"]
    assert mcap.read_bytes() == before


@pytest.mark.parametrize("rule", ["/a:=/b c", "/a b:=/c", "/a:=/1b"])
def test_a_remap_to_an_illegal_name_is_refused(rule):
    from slidercrank_bag.playback import parse_remaps

    with pytest.raises(ValueError, match="is not a legal topic name"):
        parse_remaps([rule])
