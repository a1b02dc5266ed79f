"""The rosbag2 MCAP bag writer, recovery, playback order and bag reading, without ROS.

Messages are serialized with rosbags' Jazzy type store (rclpy's serialize_message pads
sequences), the custom type from the definition text the writer embeds.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from helpers import run_to_end
from slidercrank_bag import recover
from slidercrank_bag.definitions import MessageDefinitionSource
from slidercrank_bag.errors import BagError
from slidercrank_bag.mcap_file import McapFileWriter
from slidercrank_bag.metadata import TopicInfo, read_metadata_yaml
from slidercrank_bag.playback import (
    PlaybackSchedule,
    bag_mcap_files,
    iter_bag_messages,
    parse_remaps,
)
from slidercrank_bag.qos_profiles import DURATION_INFINITE_NS, QosProfile, parse_qos_profiles
from slidercrank_bag.reader import flatten_message, read_bag
from slidercrank_bag.recording import RecordingSink, TopicSelection
from slidercrank_bag.writer import BagWriter

JS, W, CMD = "sensor_msgs/msg/JointState", "geometry_msgs/msg/WrenchStamped", None
CMD = "slidercrank_msgs/msg/ActuatorCommand"
T0 = 1_700_000_000_000_000_000
DT = 1_000_000  # 1 kHz [ns]


@pytest.fixture(scope="module")
def store():
    ts = get_typestore(Stores.ROS2_JAZZY)
    text = MessageDefinitionSource().definition(CMD).text
    ts.register(get_types_from_msg(text, CMD))
    return ts


def _stamp(store, ns: int):
    return store.types["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)


def _js(store, i: int, names=("crank", "slider")) -> bytes:
    t = store.types
    msg = t[JS](
        header=t["std_msgs/msg/Header"](stamp=_stamp(store, T0 + i * DT), frame_id=""),
        name=list(names),
        position=np.array([float(i), 0.5 * i][: len(names)]),
        velocity=np.array([1.0, 2.0][: len(names)]),
        effort=np.array([], dtype=np.float64),
    )
    return store.serialize_cdr(msg, JS).tobytes()


def _wrench(store, i: int) -> bytes:
    t = store.types
    v = t["geometry_msgs/msg/Vector3"]
    msg = t[W](
        header=t["std_msgs/msg/Header"](stamp=_stamp(store, T0 + i * DT), frame_id="pin"),
        wrench=t["geometry_msgs/msg/Wrench"](
            force=v(x=float(i), y=-1.0, z=0.0), torque=v(x=0.0, y=0.0, z=0.0)
        ),
    )
    return store.serialize_cdr(msg, W).tobytes()


def _cmd(store, i: int) -> bytes:
    t = store.types
    msg = t[CMD](
        header=t["std_msgs/msg/Header"](stamp=_stamp(store, T0 + i * DT), frame_id=""),
        sample_stamp=_stamp(store, T0 + i * DT),
        sequence=i,
        force=-2.0 * i,
    )
    return store.serialize_cdr(msg, CMD).tobytes()


def write_bag(path: Path, store, n: int = 600, **kwargs) -> dict:
    """n messages per topic at 1 kHz; log_time = i ms, publish_time 200 us earlier."""
    with BagWriter(path, custom_data={"slidercrank.test": "yes"}, **kwargs) as bag:
        bag.add_topic("/js", JS, [QosProfile()])
        bag.add_topic("/rod_load", W, [QosProfile(reliability="best_effort", depth=7)])
        bag.add_topic("/cmd", CMD, [QosProfile(durability="transient_local")])
        bag.add_attachment("run.yaml", "application/yaml", b"duration: 40.0\n")
        for i in range(n):
            t = T0 + i * DT
            bag.write("/js", _js(store, i), t, t - 200_000, sequence=i + 1)
            bag.write("/rod_load", _wrench(store, i), t + 1, t - 199_000, sequence=i + 1)
            bag.write("/cmd", _cmd(store, i), t + 2, t - 198_000, sequence=i + 1)
    return read_metadata_yaml(path)


# ---------------------------------------------------------------------------------------------
def test_bag_layout_metadata_qos_statistics_and_decoding(tmp_path, store):
    bag = tmp_path / "run_bag"
    meta = write_bag(bag, store, n=600)
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run_bag_0.mcap"]

    assert meta["version"] == 9
    assert meta["storage_identifier"] == "mcap"
    assert meta["ros_distro"] == "jazzy"
    assert meta["relative_file_paths"] == ["run_bag_0.mcap"]
    assert meta["message_count"] == 1800
    assert meta["starting_time"]["nanoseconds_since_epoch"] == T0
    assert meta["duration"]["nanoseconds"] == 599 * DT + 2
    assert meta["compression_format"] == "" and meta["compression_mode"] == ""
    assert meta["custom_data"]["slidercrank.test"] == "yes"
    assert meta["files"] == [
        {
            "path": "run_bag_0.mcap",
            "starting_time": {"nanoseconds_since_epoch": T0},
            "duration": {"nanoseconds": 599 * DT + 2},
            "message_count": 1800,
        }
    ]
    topics = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert {n: t["message_count"] for n, t in topics.items()} == {
        "/js": 600,
        "/rod_load": 600,
        "/cmd": 600,
    }
    js_meta = topics["/js"]["topic_metadata"]
    assert js_meta["type"] == JS and js_meta["serialization_format"] == "cdr"
    share_hash = json.loads(
        (Path(sys.prefix) / "share/sensor_msgs/msg/JointState.json").read_text()
    )["type_hashes"][0]["hash_string"]
    assert js_meta["type_description_hash"] == share_hash
    (qos,) = topics["/rod_load"]["topic_metadata"]["offered_qos_profiles"]
    assert qos == {
        "history": "unknown",
        "depth": 7,
        "reliability": "best_effort",
        "durability": "volatile",
        "deadline": {"sec": 9223372036, "nsec": 854775807},
        "lifespan": {"sec": 9223372036, "nsec": 854775807},
        "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False,
    }

    with open(bag / "run_bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        summary = reader.get_summary()
        assert header.profile == "ros2"
        stats = summary.statistics
        assert stats.message_count == 1800
        by_topic = {summary.channels[c].topic: n for c, n in stats.channel_message_counts.items()}
        assert by_topic == {"/js": 600, "/rod_load": 600, "/cmd": 600}
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert all(c.message_index_length > 0 for c in summary.chunk_indexes)
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "ros2msg"
            assert parse_qos_profiles(channel.metadata["offered_qos_profiles"]) == [
                QosProfile.from_dict(q)
                for q in topics[channel.topic]["topic_metadata"]["offered_qos_profiles"]
            ]
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        js_schema = next(s for s in summary.schemas.values() if s.name == JS).data.decode()
        own_text = (Path(sys.prefix) / "share/sensor_msgs/msg/JointState.msg").read_text()
        assert js_schema.startswith(own_text)
        sep = "=" * 80
        assert js_schema.count(f"\n{sep}\nMSG: std_msgs/Header\n") == 1
        assert js_schema.count(f"\n{sep}\nMSG: builtin_interfaces/Time\n") == 1

        records = {m.name: m.metadata for m in reader.iter_metadata()}
        assert records["slidercrank_run"]["slidercrank.test"] == "yes"
        inner = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
        assert inner["message_count"] == 1800 and inner["version"] == 9
        assert [a.name for a in reader.iter_attachments()] == ["run.yaml"]

        decoded = {"/js": [], "/rod_load": [], "/cmd": []}
        for _, channel, message, ros_msg in reader.iter_decoded_messages():
            decoded[channel.topic].append((message.log_time, message.publish_time, ros_msg))
    assert [round(m.position[0]) for _, _, m in decoded["/js"]] == list(range(600))
    assert [m.wrench.force.x for _, _, m in decoded["/rod_load"]] == [float(i) for i in range(600)]
    assert [m.sequence for _, _, m in decoded["/cmd"]] == list(range(600))
    assert [lt - pt for lt, pt, _ in decoded["/js"]] == [200_000] * 600

    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == {"/js": 600, "/rod_load": 600, "/cmd": 600}
        n = 0
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)
            if connection.topic == "/cmd":
                assert msg.force == -2.0 * msg.sequence
            n += 1
    assert n == 1800


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_lean_message_path_writes_the_bytes_of_mcaps_own_writer(tmp_path, store, compression):
    """McapFileWriter.write against mcap's Writer.add_message: the same file, byte for byte."""
    defs = MessageDefinitionSource()
    files = []
    for lean in (True, False):
        path = tmp_path / f"{'lean' if lean else 'mcap'}.mcap"
        f = McapFileWriter(path, compression=compression, chunk_size=1024, chunk_interval_s=1e9)
        ids = [
            f.add_channel(TopicInfo(name, type_name, [QosProfile()]), defs.definition(type_name))
            for name, type_name in (("/js", JS), ("/rod_load", W), ("/cmd", CMD))
        ]
        log_times = []
        for i in range(300):  # many chunks; log times out of order now and then; big sequences
            t = T0 + i * DT - (5 * DT if i % 17 == 3 else 0)
            for ch, data in zip(
                ids, (_js(store, i), _wrench(store, i), _cmd(store, i)), strict=True
            ):
                args = (ch, data, t + ch, t - 200_000, (1 << 32) * (i % 3) + i)
                log_times.append(t + ch)
                if lean:
                    f.write(*args)
                else:
                    f._writer.add_message(
                        channel_id=ch,
                        log_time=args[2],
                        data=data,
                        publish_time=args[3],
                        sequence=args[4] & 0xFFFFFFFF,
                    )
        if lean:
            assert f.info.message_count == 900
            assert (f.info.starting_time_ns, f.info.end_time_ns) == (min(log_times), max(log_times))
        f.close()
        files.append(path.read_bytes())
    assert len(files[0]) > 20_000 and files[0] == files[1]


def test_split_by_size_and_by_duration_lists_every_file(tmp_path, store):
    by_size = write_bag(tmp_path / "s", store, n=1500, chunk_size=8 * 1024, max_bagfile_size=40_000)
    assert len(by_size["files"]) >= 3
    assert by_size["relative_file_paths"] == [f["path"] for f in by_size["files"]]
    assert sum(f["message_count"] for f in by_size["files"]) == by_size["message_count"] == 4500
    by_duration = write_bag(tmp_path / "d", store, n=1500, max_bagfile_duration_s=0.5)
    # A new file for the first message more than 0.5 s after its file's first one: file 0 ends
    # with /js of i = 500 (exactly 0.5 s), file 1 starts with /rod_load of i = 500 (+1 ns) and
    # ends with /rod_load of i = 1000.
    assert [f["message_count"] for f in by_duration["files"]] == [1501, 1501, 1498]
    for meta, d in ((by_size, tmp_path / "s"), (by_duration, tmp_path / "d")):
        for f in meta["files"]:
            with open(d / f["path"], "rb") as fh:
                summary = make_reader(fh).get_summary()
            assert summary.statistics.message_count == f["message_count"]
            assert {c.topic for c in summary.channels.values()} == {"/js", "/rod_load", "/cmd"}
        with AnyReader([d]) as reader:
            assert sum(1 for _ in reader.messages()) == 4500
        logs = [m.log_time for m in iter_bag_messages(bag_mcap_files(d))]
        assert len(logs) == 4500 and logs == sorted(logs)


def _messages_in_complete_chunks(path: Path, cut: int) -> list[tuple[int, bytes]]:
    """(log_time, data) of the messages in chunks that end at or before byte ``cut``."""
    out = []
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        for ci in summary.chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length > cut:
                continue
            f.seek(ci.chunk_start_offset)
            record = next(StreamReader(f, skip_magic=True, emit_chunks=True).records)
            assert isinstance(record, Chunk)
            out += [(r.log_time, r.data) for r in breakup_chunk(record) if isinstance(r, Message)]
    return sorted(out)


@pytest.mark.parametrize("tail", ["cut", "zeros"])
def test_recover_truncated_bag_loses_at_most_the_open_chunk(tmp_path, store, tail):
    src = tmp_path / "orig"
    write_bag(src, store, n=1200, chunk_size=16 * 1024)
    bag = tmp_path / "killed"
    bag.mkdir()
    mcap = bag / "killed_0.mcap"
    shutil.copy(src / "orig_0.mcap", mcap)
    size = mcap.stat().st_size
    cut = size // 2
    os.truncate(mcap, cut)
    if tail == "zeros":  # a power loss can leave allocated but unwritten blocks
        with open(mcap, "ab") as f:
            f.write(b"\0" * 5000)
    expected = _messages_in_complete_chunks(src / "orig_0.mcap", cut)
    with open(src / "orig_0.mcap", "rb") as f:
        per_chunk = max(
            sum(1 for _ in breakup_chunk(r))
            for r in StreamReader(f, emit_chunks=True).records
            if isinstance(r, Chunk)
        )
    assert 0 < 3600 - len(expected) < 3600 // 2 + per_chunk  # the cut is mid-file

    assert recover.main([str(bag)]) == 0

    assert (bag / "killed_0.mcap.truncated").stat().st_size == (
        cut if tail == "cut" else cut + 5000
    )
    meta = read_metadata_yaml(bag)
    assert meta["message_count"] == len(expected)
    assert meta["custom_data"]["slidercrank.test"] == "yes"  # from the run record
    assert "killed_0.mcap" in meta["custom_data"]["slidercrank.recovered"]
    with open(mcap, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(expected)
        got = sorted((m.log_time, m.data) for _, _, m in reader.iter_messages())
        n_decoded = sum(1 for _ in reader.iter_decoded_messages())
        assert [a.name for a in reader.iter_attachments()] == ["run.yaml"]
    assert got == expected
    assert n_decoded == len(expected)
    with AnyReader([bag]) as reader:
        assert sum(
            1 for c, _, raw in reader.messages() if reader.deserialize(raw, c.msgtype)
        ) == len(expected)


def test_recover_leaves_a_complete_bag_alone(tmp_path, store):
    bag = tmp_path / "b"
    before = write_bag(bag, store, n=300, max_bagfile_size=20_000, chunk_size=4096)
    data = {p.name: p.read_bytes() for p in bag.glob("*.mcap")}
    after = recover.recover_bag(bag, log=lambda *_: None)
    assert {p.name: p.read_bytes() for p in bag.glob("*.mcap")} == data
    for key in ("message_count", "duration", "starting_time", "files", "relative_file_paths"):
        assert after[key] == before[key], key
    assert after["topics_with_message_count"] == before["topics_with_message_count"]


def test_unwritable_output_is_a_clear_error(tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("x")
    with pytest.raises(BagError, match=r"cannot create the bag in .*not_a_dir/bag"):
        BagWriter(blocker / "bag").open()
    existing = tmp_path / "full"
    existing.mkdir()
    (existing / "something").write_text("x")
    with pytest.raises(BagError, match="already exists"):
        BagWriter(existing).open()


def test_write_error_names_the_file_and_the_reason(tmp_path):
    # A real failing write: the file size limit makes write() fail with EFBIG like a full disk.
    script = f"""
import resource, sys
from slidercrank_bag.errors import BagError
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter
resource.setrlimit(resource.RLIMIT_FSIZE, (64 * 1024, resource.RLIM_INFINITY))
bag = BagWriter({str(tmp_path / "bag")!r}, chunk_size=4096, compression="none").open()
bag.add_topic("/x", "std_msgs/msg/String", [QosProfile()])
try:
    for i in range(100000):
        bag.write("/x", bytes(200), i, i)
except BagError as exc:
    print("ERROR", exc)
    sys.exit(3)
"""
    result = run_to_end(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        what="the writer child to end",
    )
    assert result.returncode == 3, result.stderr
    assert "cannot write" in result.stdout and "bag_0.mcap" in result.stdout
    assert "File too large" in result.stdout


def test_qos_profile_names_and_round_trip():
    q = QosProfile(history=1, depth=10, reliability=2, durability=1, liveliness=1, deadline_ns=0)
    assert (q.history, q.reliability, q.durability, q.liveliness) == (
        "keep_last", "best_effort", "transient_local", "automatic",
    )  # fmt: skip
    assert q.to_dict()["deadline"] == {"sec": 0, "nsec": 0}
    assert QosProfile().to_dict()["lifespan"] == {"sec": 9223372036, "nsec": 854775807}
    assert QosProfile.from_dict(q.to_dict()) == q
    assert (
        QosProfile.from_dict({"history": 1, "reliability": 1, "durability": 2}).reliability
        == "reliable"
    )
    assert DURATION_INFINITE_NS == 9223372036 * 10**9 + 854775807
    with pytest.raises(ValueError, match="reliability value 7"):
        QosProfile(reliability=7)


def test_topic_selection_follows_ros2_bag_record():
    everything = TopicSelection(all=True)
    assert everything.matches("/slidercrank/joint_states")
    assert not everything.matches("/_hidden/x")
    assert TopicSelection(all=True, include_hidden=True).matches("/_hidden/x")
    assert TopicSelection(topics=("/_hidden/x",)).matches("/_hidden/x")
    some = TopicSelection(
        regex="^/slidercrank/", exclude_regex="status$", exclude_topics=("/slidercrank/x",)
    )
    assert some.matches("/slidercrank/rod_load")
    assert not some.matches("/slidercrank/plant_status")
    assert not some.matches("/slidercrank/x")
    assert not some.matches("/diagnostics")
    assert TopicSelection(topics=("joint_states",)).matches("/joint_states")
    with pytest.raises(ValueError, match="nothing to record"):
        TopicSelection()
    with pytest.raises(ValueError, match="invalid regular expression"):
        TopicSelection(regex="(")


def test_sink_counts_sequence_gaps_and_missed_start(tmp_path):
    sink = RecordingSink(BagWriter(tmp_path / "b")).start()
    single = sink.add_topic("/a", "std_msgs/msg/String", [QosProfile()])
    double = sink.add_topic("/b", "std_msgs/msg/String", [QosProfile(), QosProfile()])
    data = b"\x00\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x00"  # std_msgs/String ""
    for seq in (3, 4, 5, 9, 10):
        sink.push(single, data, seq, seq, seq)
    for seq in (1, 1, 2, 7):
        sink.push(double, data, seq, seq, seq)
    summary = sink.close()
    a, b = summary["topics"]
    assert (a["received"], a["written"], a["dropped"], a["gaps"], a["missed_at_start"]) == (
        5,
        5,
        0,
        3,
        2,
    )
    assert (b["received"], b["written"], b["gaps"], b["missed_at_start"]) == (4, 4, 0, 0)
    meta = read_metadata_yaml(tmp_path / "b")
    assert meta["message_count"] == 9
    recorded = json.loads(meta["custom_data"]["slidercrank.recorder_summary"])
    assert recorded["totals"]["gaps"] == 3


def test_playback_schedule_and_remaps():
    s = PlaybackSchedule(start_time=T0, t0=100.0, rate=2.0)
    assert s.due(T0) == 100.0
    assert s.due(T0 + 3 * 10**9) == pytest.approx(101.5, abs=1e-9)
    assert s.bag_time(101.5) == T0 + 3 * 10**9
    with pytest.raises(ValueError, match="rate"):
        PlaybackSchedule(T0, 0.0, rate=0.0)
    assert parse_remaps(["/a:=/b", "c:=d"]) == {"/a": "/b", "/c": "/d"}
    with pytest.raises(ValueError, match="FROM:=TO"):
        parse_remaps(["/a=/b"])


def test_read_bag_into_arrays(tmp_path, store):
    bag = tmp_path / "b"
    with BagWriter(bag) as w:
        w.add_topic("/js", JS, [QosProfile()])
        w.add_topic("/rod_load", W, [QosProfile()])
        for i in range(50):
            names = ("crank", "slider") if i != 10 else ("crank",)
            w.write("/js", _js(store, i, names), T0 + i * DT, T0 + i * DT - 5)
            w.write("/rod_load", _wrench(store, i), T0 + i * DT + 1, T0 + i * DT - 4)
    seen = []
    arrays = read_bag(
        bag, progress=lambda done, total: seen.append((done, total)), progress_every=40
    )
    assert seen == [(40, 100), (80, 100), (100, 100)]
    js, rl = arrays["/js"], arrays["/rod_load"]
    assert len(js) == 50 and js.msgtype == JS
    np.testing.assert_array_equal(js.log_time, T0 + np.arange(50) * DT)
    np.testing.assert_array_equal(js.publish_time, T0 + np.arange(50) * DT - 5)
    np.testing.assert_array_equal(js.stamp_ns, T0 + np.arange(50) * DT)
    np.testing.assert_array_equal(js["position.crank"], np.arange(50.0))
    slider = js["position.slider"]
    assert np.isnan(slider[10]) and slider[11] == 5.5
    np.testing.assert_array_equal(rl["force.x"], np.arange(50.0))
    assert rl.key("force.y") == "wrench.force.y"
    with pytest.raises(KeyError, match="several fields"):
        rl.key("x")
    assert "stamp" not in " ".join(rl.fields)


def test_flatten_handles_times_and_indexed_arrays(store):
    msg = store.deserialize_cdr(_cmd(store, 3), CMD)
    flat = flatten_message(msg)
    assert flat["sequence"] == 3.0 and flat["force"] == -6.0
    assert flat["sample_stamp"] == pytest.approx((T0 + 3 * DT) * 1e-9)


def test_prefetch_keeps_order_passes_errors_and_stops_early():
    from slidercrank_bag.playback import prefetch

    assert list(prefetch(iter(range(1000)), maxsize=7)) == list(range(1000))

    def broken():
        yield 1
        raise OSError("disk gone")

    got = []
    with pytest.raises(OSError, match="disk gone"):
        for x in prefetch(broken()):
            got.append(x)
    assert got == [1]
    endless = prefetch(iter(range(10**9)), maxsize=3)
    assert next(endless) == 0
    endless.close()  # the helper thread ends instead of reading on
