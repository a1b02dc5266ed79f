"""Recorder and replay as separate OS processes: no loss at 1 kHz, faults, replay timing.

The publisher (``bag_publisher.py``) numbers its messages, so a bag can be checked for holes and
order, not only for counts. Bounds on timing are loose on purpose (a shared 2-core machine):
they separate "replayed at rate 2" from "at rate 1", nothing finer.
"""

from __future__ import annotations

import io
import json
import resource
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile, McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from helpers import GIVE_UP_S, Process, wait_until
from slidercrank_bag.metadata import read_metadata_yaml
from slidercrank_bag.qos_profiles import QosProfile
from slidercrank_bag.writer import BagWriter

pytestmark = pytest.mark.graph

HERE = Path(__file__).resolve().parent
PY = sys.executable
JS_TOPIC, RL_TOPIC = "/t/joint_states", "/t/rod_load"


def recorder(tmp_path: Path, bag: Path, *extra: str, name: str = "recorder", **kw) -> Process:
    argv = [PY, "-m", "slidercrank_bag.recorder_node", "-o", str(bag), *extra]
    return Process(argv, log=tmp_path / f"{name}.log", **kw)


def publisher(tmp_path: Path, count: int, rate: float = 1000.0, *extra: str) -> Process:
    argv = [PY, str(HERE / "bag_publisher.py"), "--count", str(count), "--rate", str(rate), *extra]
    return Process(argv, log=tmp_path / "publisher.log")


def published(pub: Process) -> dict:
    lines = [ln for ln in pub.output().splitlines() if ln.startswith("{")]
    assert lines, pub.output()
    return json.loads(lines[-1])


def numbered(bag: Path) -> dict[str, list[int]]:
    """Message numbers per topic, decoded with mcap-ros2-support, in log-time order."""
    out: dict[str, list[int]] = {JS_TOPIC: [], RL_TOPIC: []}
    for f in read_metadata_yaml(bag)["relative_file_paths"]:
        with open(bag / f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, channel, _, msg in reader.iter_decoded_messages(topics=list(out)):
                value = msg.position[0] if channel.topic == JS_TOPIC else msg.wrench.force.x
                out[channel.topic].append(round(value))
    return out


def test_recorder_keeps_every_message_at_1khz_and_finishes_on_sigint(tmp_path):
    bag = tmp_path / "bag"
    rec = recorder(
        tmp_path, bag, JS_TOPIC, RL_TOPIC, "/diagnostics", "--custom-data", "job=test",
        "--status-period", "0.5",
    )  # fmt: skip
    pub = publisher(tmp_path, count=2000)
    try:
        assert pub.wait_exit("the publisher to end") == 0, pub.output()
        sent = published(pub)["published"]
        stopped_ns = time.time_ns()
        rec.send_signal(signal.SIGINT)
        assert rec.wait_exit("the recorder to end") == 0, rec.output()
    finally:
        pub.stop()
        rec.stop()
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    meta = read_metadata_yaml(bag)
    counts = {
        t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]
    }
    statuses = counts.pop("/diagnostics")
    assert counts == sent == {JS_TOPIC: 2000, RL_TOPIC: 2000}
    assert statuses >= 2  # the recorder's own status, recorded like any topic
    for t in meta["topics_with_message_count"]:
        if t["topic_metadata"]["name"] == "/diagnostics":
            continue
        (offer,) = t["topic_metadata"]["offered_qos_profiles"]
        assert (offer["reliability"], offer["durability"]) == ("reliable", "volatile")
        assert t["topic_metadata"]["type_description_hash"].startswith("RIHS01_")
    assert meta["custom_data"]["job"] == "test"
    assert meta["custom_data"]["slidercrank.version.ros-rclpy"] == "7.1.6"
    recorded = json.loads(meta["custom_data"]["slidercrank.recorder_summary"])
    assert recorded["totals"]["dropped"] == recorded["totals"]["gaps"] == 0
    assert numbered(bag) == {JS_TOPIC: list(range(2000)), RL_TOPIC: list(range(2000))}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in counts]
        n = sum(
            1
            for c, _, raw in reader.messages(connections=conns)
            if reader.deserialize(raw, c.msgtype)
        )
    assert n == 4000
    with open(bag / "bag_0.mcap", "rb") as f:
        for _, _, m in make_reader(f).iter_messages(topics=[JS_TOPIC]):
            # the receive time (wall clock): after the send, before the recorder was stopped
            # (how long after the send depends on the machine's load, not on the recorder)
            assert m.publish_time < m.log_time < stopped_ns
    assert "dropped" in rec.output() and f"{JS_TOPIC}" in rec.output()
    with open(bag / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        last = [m for _, _, _, m in reader.iter_decoded_messages(topics=["/diagnostics"])][-1]
    (status,) = last.status
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == 0 and int(values[f"{JS_TOPIC}/received"]) > 0
    assert values[f"{JS_TOPIC}/dropped"] == "0"


def test_use_sim_time_records_log_times_in_simulated_time(tmp_path):
    """Log times are the recorder's ROS clock, i.e. the last /clock it took before the message.

    /clock and the data are different topics with no order between them, and how many clock
    ticks the recorder takes before a message depends on how far behind it is on this machine
    (at load 18-26 most messages were logged a few ticks after their stamp). So what is checked
    is exact but not timing: every log time is a /clock value that was published, the log
    times never go back, none is on the wall clock. How close they are to the stamps is not
    judged.
    """
    bag = tmp_path / "bag"
    rec = recorder(tmp_path, bag, JS_TOPIC, RL_TOPIC, "--use-sim-time")
    pub = publisher(tmp_path, 500, 1000.0, "--sim-clock")
    try:
        assert pub.wait_exit("the publisher to end") == 0, pub.output()
        rec.send_signal(signal.SIGINT)
        assert rec.wait_exit("the recorder to end") == 0, rec.output()
    finally:
        pub.stop()
        rec.stop()
    with open(bag / "bag_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        rows = [  # in the order written (taken), not sorted by log time
            (m.log_time, m.publish_time, msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec)
            for _, _, m, msg in reader.iter_decoded_messages(
                topics=[JS_TOPIC], log_time_order=False
            )
        ]
    assert len(rows) == 500
    log, send, stamp = (np.array(c, dtype=np.int64) for c in zip(*rows, strict=True))
    clocks = 1000 * 10**9 + np.arange(500, dtype=np.int64) * 1_000_000  # the /clock values sent
    assert np.array_equal(stamp, clocks)
    assert np.all(np.isin(log, clocks)), sorted(set(log) - set(clocks))[:5]
    assert np.all(np.diff(log) >= 0)  # the recorder's clock only advances
    assert np.all(send > 10**18)  # the send time stays the publisher's wall clock


def _in_complete_chunks(data: bytes) -> dict[str, int]:
    """Messages per topic in the chunks wholly contained in ``data`` (a file cut off anywhere)."""
    topics: dict[int, str] = {}
    counts: dict[str, int] = {}
    try:
        for record in StreamReader(io.BytesIO(data)).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message):
                counts[topics[record.channel_id]] = counts.get(topics[record.channel_id], 0) + 1
    except (EndOfFile, McapError):
        pass  # the cut: a chunk (or record) the writer had not finished
    return counts


def test_sigkill_mid_run_then_recover_loses_at_most_the_open_chunk(tmp_path):
    bag = tmp_path / "bag"
    chunk_interval = 0.25
    rec = recorder(tmp_path, bag, JS_TOPIC, RL_TOPIC, "--chunk-interval", str(chunk_interval))
    # No acknowledgement to wait for at the end: the only reader is killed (matched until its
    # lease runs out, it would cost the whole ack timeout).
    pub = publisher(tmp_path, 4000, 1000.0, "--ack-timeout", "0")
    try:
        wait_until(lambda: "matched" in pub.output(), 60, what="the publisher to match")
        # The kill must land mid-run, once several chunks of messages (~31 B each with zstd)
        # have reached the disk beyond the file's head (schemas, provenance attachments).
        mcap = bag / "bag_0.mcap"
        wait_until(lambda: mcap.exists() and mcap.stat().st_size > 0, 60, what="the bag file")
        head = mcap.stat().st_size
        wait_until(lambda: mcap.stat().st_size > head + 40_000, 60, what="chunks on disk")
        # What had reached the file when the kill was sent (it only grows until then): every
        # message in a complete chunk of it must be recovered.
        on_disk = _in_complete_chunks(mcap.read_bytes())
        rec.send_signal(signal.SIGKILL)
        assert rec.wait(timeout=10) == -signal.SIGKILL
        assert pub.wait_exit("the publisher to end") == 0, (
            pub.output()
        )  # the publisher never noticed
    finally:
        pub.stop()
        rec.stop()
    assert not (bag / "metadata.yaml").exists()
    from slidercrank_bag.recover import main as recover_main

    assert recover_main([str(bag)]) == 0
    meta = read_metadata_yaml(bag)
    got = numbered(bag)
    for topic, numbers in got.items():
        assert numbers == list(range(len(numbers))), f"{topic}: holes in the recovered prefix"
    # Everything in a closed chunk survived (the open chunk, in memory, is what a kill loses);
    # judged on the file's bytes at the kill, not on wall time: on a busy machine the recorder
    # may be any distance behind the publisher.
    assert on_disk.get(JS_TOPIC, 0) > 500, on_disk
    for topic, n in on_disk.items():
        assert len(got.get(topic, [])) >= n, f"{topic}: {len(got.get(topic, []))} recovered of {n}"
    assert meta["message_count"] >= sum(len(v) for v in got.values())
    assert "slidercrank.recovered" in meta["custom_data"]


def test_replay_at_rate_two_halves_the_intervals_and_keeps_order_and_bytes(tmp_path):
    # The source bag: 300 numbered JointStates at 200 Hz (1.495 s), written without ROS.
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    src = tmp_path / "src"
    payloads = []
    t0 = time.time_ns()
    with BagWriter(src) as w:
        w.add_topic("/src/js", "sensor_msgs/msg/JointState", [QosProfile()])
        for i in range(300):
            msg = JointState(name=["crank"], position=[float(i)])
            data = serialize_message(msg)
            payloads.append(data)
            w.write("/src/js", data, t0 + i * 5_000_000, t0 + i * 5_000_000)
    out = tmp_path / "out"
    rec = recorder(tmp_path, out, "/replayed/js", "--chunk-interval", "0.1")
    play = Process(
        [PY, "-m", "slidercrank_bag.replay_node", str(src), "-r", "2",
         "--remap", "/src/js:=/replayed/js", "--wait-for-subscribers", "30"],
        log=tmp_path / "replay.log",
    )  # fmt: skip
    try:
        assert play.wait_exit("the replay to end") == 0, play.output()
        rec.send_signal(signal.SIGTERM)
        assert rec.wait_exit("the recorder to end") == 0, rec.output()
    finally:
        play.stop()
        rec.stop()
    report = json.loads(play.output()[play.output().index("{") :])
    assert report["published"] == {"/src/js": 300}
    with open(out / "out_0.mcap", "rb") as f:
        msgs = [m for _, _, m in make_reader(f).iter_messages(topics=["/replayed/js"])]
    assert [m.data for m in msgs] == payloads  # same bytes, same order
    recv = np.array([m.publish_time for m in msgs], dtype=np.int64)
    span = (recv[-1] - recv[0]) * 1e-9
    assert 1.495 / 2 * 0.8 < span < 1.495 / 2 * 1.3, span
    assert 2.5e-3 * 0.6 < np.median(np.diff(recv)) * 1e-9 < 2.5e-3 * 1.4


def _limit_file_size() -> None:
    resource.setrlimit(resource.RLIMIT_FSIZE, (300 * 1024, resource.RLIM_INFINITY))


def test_write_failure_exits_nonzero_with_a_message_and_spares_the_publisher(tmp_path):
    bag = tmp_path / "bag"
    # The size limit makes write() fail with EFBIG, as a full disk fails it with ENOSPC.
    argv = [PY, "-m", "slidercrank_bag.recorder_node", "-o", str(bag), JS_TOPIC, RL_TOPIC,
            "--chunk-compression", "none"]  # fmt: skip
    log = tmp_path / "recorder.log"
    import subprocess

    with open(log, "wb") as out:
        rec = subprocess.Popen(
            argv, stdout=out, stderr=subprocess.STDOUT, preexec_fn=_limit_file_size
        )
    pub = publisher(tmp_path, count=4000)
    try:
        # (a plain Popen, for the size limit: the recorder must end by itself on the failure)
        assert rec.wait(timeout=GIVE_UP_S) == 1, log.read_text()
        assert pub.wait_exit("the publisher to end") == 0, pub.output()
    finally:
        pub.stop()
        if rec.poll() is None:
            rec.kill()
            rec.wait(10)
    text = log.read_text()
    assert "cannot write" in text and "bag_0.mcap" in text and "File too large" in text


def test_unwritable_output_exits_nonzero_at_once(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rec = recorder(tmp_path, blocker / "bag", "-a")
    assert rec.wait_exit("the recorder to end") == 1
    assert "cannot create the bag" in rec.output()
