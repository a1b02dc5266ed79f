"""Graph tier: the live view in the recorder, watched by real Foxglove WebSocket clients.

A short lockstep graph (plant, controller, recorder with ``--live``) runs as the main job starts
it. The node client of ``tests/live_client`` (``@foxglove/ws-protocol`` with both subprotocol
names, the ROS 2 CDR reader of ``@foxglove/rosmsg2-serialization``) connects, sees a channel
with the bag's ``ros2msg`` schema for every recorded topic, decodes messages of every topic of
the graph, and each equals the message the bag holds at the same log time. A stalled client
(subscribed, never reading, small receive window) and then a vanished one (RST) do not stop the
lockstep graph or cost the bag a message, and the frames dropped for it are counted exactly
(offered = delivered + dropped) in the recorder's ``/diagnostics`` (recorded in the bag) and logged.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import threading
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from live_ws import RawClient
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from helpers import GIVE_UP_S, REPO, Process, console_script, wait_until
from slidercrank_bag.reader import bag_mcap_files, read_bag
from slidercrank_bringup.graph import load_graph
from slidercrank_bringup.runner import add_live, record_run

pytestmark = pytest.mark.graph

NS = f"/live_{os.getpid()}"  # this session's own namespace (a shared domain may hold others)
GRAPH_TOPICS = [
    f"{NS}/joint_states",
    f"{NS}/rod_load",
    f"{NS}/actuator_command",
    f"{NS}/turning_point",
    f"{NS}/plant_status",
    f"{NS}/controller_status",
    "/diagnostics",
    "/clock",
]
CLIENT = REPO / "tests" / "live_client" / "client.mjs"
LIVE_LINE = re.compile(r"live view on ws://127\.0\.0\.1:(\d+)")


def _specs(*live_args: str, live: bool = True) -> dict:
    specs = load_graph()
    for spec in specs.values():
        spec.namespace = NS
    if live:
        add_live(specs, "127.0.0.1", 0)  # any free port: the recorder logs the one it took
        specs["recorder"].args += list(live_args)
    return specs


class _Run:
    """record_run in a thread; the test thread talks to the live view meanwhile."""

    def __init__(self, run_dir: Path, duration: float, *live_args: str, live: bool = True) -> None:
        self.run_dir = run_dir
        self.failure: str | None = "not finished"
        self.stop = threading.Event()

        def target() -> None:
            self.failure = record_run(
                _specs(*live_args, live=live),
                run_dir,
                lockstep=True,
                duration=duration,
                env=dict(os.environ),
                quiet=True,
                stop=self.stop,
            )

        self.thread = threading.Thread(target=target, daemon=True)
        self.thread.start()

    def recorder_log(self) -> str:
        log = self.run_dir / "logs" / "recorder.log"
        return log.read_text(errors="replace") if log.exists() else ""

    def live_port(self) -> int:
        found: list[int] = []

        def seen() -> bool:
            m = LIVE_LINE.search(self.recorder_log())
            if m:
                found.append(int(m.group(1)))
            return bool(found) or not self.thread.is_alive()

        wait_until(seen, 60.0, what="the recorder's live view line")
        assert found, f"the run ended without a live view: {self.failure}\n{self.recorder_log()}"
        return found[0]

    def join(self, timeout: float = 300.0) -> None:
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "the graph run did not finish"
        assert self.failure is None, self.failure


# ---- decoded values: the bag's (rosbags) and the client's (JSON of the node CDR reader) ----------
def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value):
        return {
            f.name: _plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            # rosbags' __msgtype__ and the constants (upper case; ROS field names are lower case)
            if not f.name.startswith("__") and not f.name.isupper()
        }
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def _from_client(value: Any) -> Any:
    if isinstance(value, dict):
        if set(value) == {"$bigint"}:
            return int(value["$bigint"])
        if set(value) == {"$float"}:
            return float(value["$float"])  # NaN, Infinity, -Infinity
        return {k: _from_client(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_from_client(v) for v in value]
    return value


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    """Where two decoded messages differ: exact values (NaN equals NaN; 0 equals 0.0)."""
    if all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in (a, b)):
        return [] if a == b or (math.isnan(a) and math.isnan(b)) else [f"{path}: {a!r} vs {b!r}"]
    if type(a) is not type(b):
        return [f"{path}: {type(a).__name__} {a!r} vs {type(b).__name__} {b!r}"]
    if isinstance(a, dict):
        keys = a.keys() | b.keys()
        return [d for k in sorted(keys) for d in _differences(a.get(k), b.get(k), f"{path}.{k}")]
    if isinstance(a, list):
        if len(a) != len(b):
            return [f"{path}: {len(a)} items vs {len(b)}"]
        return [
            d
            for i, (x, y) in enumerate(zip(a, b, strict=True))
            for d in _differences(x, y, f"{path}[{i}]")
        ]
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


def _bag_messages(bag: Path, topics: set[str]) -> dict[tuple[str, int], list[Any]]:
    out: dict[tuple[str, int], list[Any]] = {}
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic in topics]
        for conn, log_time, raw in reader.messages(connections=conns):
            msg = _plain(reader.deserialize(raw, conn.msgtype))
            out.setdefault((conn.topic, log_time), []).append(msg)
    return out


def _bag_schemas(bag: Path) -> dict[str, tuple[str, str, bytes, str]]:
    out = {}
    for f in bag_mcap_files(bag):
        with open(f, "rb") as stream:
            summary = make_reader(stream).get_summary()
        for ch in summary.channels.values():
            s = summary.schemas[ch.schema_id]
            out[ch.topic] = (s.name, s.encoding, s.data, ch.message_encoding)
    return out


def _watch(port: int, out: Path, per_topic: int) -> subprocess.CompletedProcess[str]:
    """The node client until it holds ``per_topic`` decoded messages of every graph topic."""
    return subprocess.run(
        ["node", str(CLIENT), "--url", f"ws://127.0.0.1:{port}", "--out", str(out),
         "--topics", ",".join(GRAPH_TOPICS), "--per-topic", str(per_topic), "--timeout", "120"],
        capture_output=True, text=True, timeout=180, check=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def watched_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("live")
    run = _Run(run_dir, 8.0)  # long enough for 3 of the 1 Hz (wall) /diagnostics on a fast machine
    port = run.live_port()
    out = run_dir / "client.json"
    client = _watch(port, out, per_topic=3)
    run.join()
    assert client.returncode == 0, (client.stdout, client.stderr, out.read_text()[:2000])
    return run_dir, json.loads(out.read_text())


def test_client_sees_every_recorded_topic_with_the_bags_schema(watched_run):
    run_dir, got = watched_run
    assert got["subprotocol"] == "foxglove.sdk.v1"  # offered second by the client: both work
    assert got["serverInfo"]["name"] == "slidercrank"
    schemas = _bag_schemas(run_dir / "bag")
    assert set(GRAPH_TOPICS) <= set(schemas)
    seen_by_client = {t for t, n in got["counts"].items() if n > 0}
    for topic, (name, encoding, data, message_encoding) in schemas.items():
        if topic not in got["channels"]:
            assert topic not in seen_by_client
            continue
        ch = got["channels"][topic]
        assert (ch["schemaName"], ch["schemaEncoding"], ch["encoding"]) == (
            name,
            encoding,
            message_encoding,
        ), topic
        assert ch["schema"].encode() == data, topic
    assert set(GRAPH_TOPICS) <= set(got["channels"])
    assert got["decodeErrors"] == {}


def test_decoded_messages_of_every_topic_equal_the_bag(watched_run):
    run_dir, got = watched_run
    topics = {t for t, kept in got["messages"].items() if kept}
    assert set(GRAPH_TOPICS) <= topics
    bag = _bag_messages(run_dir / "bag", topics)
    compared = 0
    for topic in sorted(topics):
        for kept in got["messages"][topic]:
            candidates = bag.get((topic, int(kept["logTime"])), [])
            assert candidates, f"{topic}: no message at log time {kept['logTime']} in the bag"
            diffs = [_differences(_from_client(kept["message"]), c) for c in candidates]
            assert [] in diffs, (topic, kept["logTime"], diffs)
            compared += 1
    assert compared >= 3 * len(GRAPH_TOPICS)
    # Real values, not empty messages: a joint state with θ and x_p, a turning point's load.
    js = _from_client(got["messages"][f"{NS}/joint_states"][-1]["message"])
    assert js["name"] == ["crank_joint", "piston_joint"] and len(js["position"]) == 2
    tp = _from_client(got["messages"][f"{NS}/turning_point"][0]["message"])
    assert tp["rod_load"] > 0.0 and abs(tp["piston_position"]) < 0.0222


def test_high_rate_topics_are_thinned_one_in_five_and_events_are_not(watched_run):
    run_dir, _ = watched_run
    statuses = _live_statuses(run_dir / "bag")
    last = statuses[-1]
    js = last[f"live{NS}/joint_states/forwarded"]
    tp = last[f"live{NS}/turning_point/forwarded"]
    assert js.endswith("(1 in 5)") and tp.endswith("(1 in 1)")
    forwarded, offered = (int(x) for x in re.findall(r"\d+", js)[:2])
    assert forwarded == (offered + 4) // 5
    forwarded, offered = (int(x) for x in re.findall(r"\d+", tp)[:2])
    assert forwarded == offered > 0


def _live_statuses(bag: Path) -> list[dict[str, str]]:
    """The recorder's live-view statuses in the bag's /diagnostics, oldest first, as key: value
    (with ``"level"`` and ``"message"``)."""
    out = []
    with AnyReader([bag]) as reader:
        conns = [c for c in reader.connections if c.topic == "/diagnostics"]
        for conn, _, raw in reader.messages(connections=conns):
            out += _status_rows(reader.deserialize(raw, conn.msgtype))
    assert out, "no live-view status in the bag"
    return out


def _status_rows(msg: Any) -> list[dict[str, str]]:
    """This session's live-view statuses of one DiagnosticArray, as key: value (plus level and
    message; rclpy gives the level as bytes, rosbags as an integer)."""
    rows = []
    for st in msg.status:
        if st.name.endswith(": live view") and st.name.startswith(NS):
            level = st.level[0] if isinstance(st.level, bytes) else int(st.level)
            rows.append({kv.key: kv.value for kv in st.values} | {"level": str(level)})
            rows[-1]["message"] = st.message
    return rows


def test_a_stalled_then_vanished_client_costs_the_graph_nothing_and_is_counted(
    tmp_path, rclpy_context
):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    probe = Node("live_test_probe", context=rclpy_context)
    live: list[dict[str, str]] = []  # the recorder's live-view statuses as published
    probe.create_subscription(
        DiagnosticArray, "/diagnostics", lambda m: live.extend(_status_rows(m)), 100
    )
    executor = SingleThreadedExecutor(context=rclpy_context)
    executor.add_node(probe)

    def spin() -> None:
        executor.spin_once(timeout_sec=0.05)

    # Every message of the 1 kHz topics to the client (no thinning), a 64-message outbox, and a
    # client that offers a 4 KiB window and never reads: the server's socket buffer (at most
    # net.ipv4.tcp_wmem's 4 MiB here) and then the outbox fill, at ~0.3 MB per second of lockstep.
    run = _Run(tmp_path, 300.0, "--live-thin", "1", "--live-backlog", "64")
    try:
        client = RawClient(run.live_port(), rcvbuf=4096)
        address = f"127.0.0.1:{client.sock.getsockname()[1]}"
        fast = {f"{NS}/joint_states", f"{NS}/rod_load", f"{NS}/actuator_command", "/clock"}
        client.read_until_advertised(fast, timeout=GIVE_UP_S)
        client.subscribe(sorted(fast))
        # From here on the client reads nothing.
        wait_until(
            lambda: any(int(r["live/dropped"]) for r in live) or not run.thread.is_alive(),
            240.0,
            spin,
            what="the recorder's diagnostics to report frames dropped for the stalled client",
        )
        stalled = next(r for r in live if int(r["live/dropped"]))
        client.vanish()
        wait_until(
            lambda: live[-1]["live/clients"] == "0" or not run.thread.is_alive(),
            60.0,
            spin,
            what="the vanished client to leave the live view",
        )
        gone = live[-1]
    finally:
        run.stop.set()
        run.thread.join(300.0)
        executor.shutdown()
        probe.destroy_node()
    assert run.failure == "interrupted", run.failure  # ended by the stop above, nothing else

    # Counted exactly and shown: offered = delivered + dropped for the client, a WARN status
    # naming it, and a log line.
    (cid,) = {k.split("/")[2] for k in stalled if k.startswith("live/client/")}
    mine = f"live/client/{cid}/"
    per = {k.removeprefix(mine): v for k, v in stalled.items() if k.startswith(mine)}
    assert per["address"] == address and per["exact"] == "true"
    assert int(per["offered"]) == int(per["delivered"]) + int(per["dropped"])
    assert int(per["dropped"]) == int(stalled["live/dropped"]) > 0
    assert stalled["level"] == "1" and address in stalled["message"]
    assert f"client {address} does not keep up; frames for it are dropped" in run.recorder_log()
    dep = {k: int(gone[f"live/departed/{k}"]) for k in ("offered", "delivered", "dropped")}
    assert dep["offered"] == dep["delivered"] + dep["dropped"] and dep["dropped"] >= int(
        per["dropped"]
    )
    assert gone["live/clients_seen"] == "1" and gone["live/errors"] == "0"
    assert int(gone["live/forwarded"]) > int(stalled["live/forwarded"])  # it went on serving

    # The graph lost nothing meanwhile: every sample recorded and answered, stamps 1 ms apart.
    bag = tmp_path / "bag"
    a = read_bag(bag, topics=[f"{NS}/joint_states", f"{NS}/actuator_command", f"{NS}/plant_status"])
    js, cmd, ps = a[f"{NS}/joint_states"], a[f"{NS}/actuator_command"], a[f"{NS}/plant_status"]
    n = int(ps["samples_published"][-1])
    assert len(js) >= n > 0
    assert np.all(np.diff(js.stamp_ns) == 1_000_000)
    assert int(ps["commands_received"][-1]) >= n - 1
    assert np.array_equal(cmd["sequence"], np.arange(len(cmd)))
    # and the bag holds the counts too (the recorder records its own /diagnostics)
    recorded = [r for r in _live_statuses(bag) if f"live/client/{cid}/dropped" in r]
    assert any(int(r[f"live/client/{cid}/dropped"]) for r in recorded)
    for r in recorded:
        c = {k: int(r[f"live/client/{cid}/{k}"]) for k in ("offered", "delivered", "dropped")}
        assert c["offered"] == c["delivered"] + c["dropped"]


# ---- the layout: every path names a field of a topic this graph records and serves --------------
_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip


def _msg_fields(schema: str, type_name: str) -> dict[str, dict[str, tuple[str, bool]]]:
    """Fields of every type in a ros2msg schema: type -> field -> (field type, is array)."""
    pkg = type_name.split("/")[0]
    sections = re.split(r"\n=+\nMSG: ", schema)
    out: dict[str, dict[str, tuple[str, bool]]] = {}
    for i, text in enumerate(sections):
        name, body = (type_name, text) if i == 0 else text.split("\n", 1)
        fields = {}
        for line in body.splitlines():
            line = line.split("#", 1)[0].strip()
            if not line or "=" in line.split()[1 if len(line.split()) > 1 else 0]:
                continue  # blank, comment or constant
            ftype, fname = line.split()[:2]
            array = "[" in ftype
            ftype = ftype.split("[")[0]
            if ftype not in _PRIMITIVES and "/" not in ftype:
                ftype = f"{name.split('/')[0] if i else pkg}/{ftype}"
            fields[fname] = (ftype.replace("/msg/", "/"), array)
        out[name.replace("/msg/", "/")] = fields
    return out


def _check_path(path: str, schemas: dict[str, tuple[str, str, bytes, str]]) -> None:
    m = re.fullmatch(r"(/[\w/]+?)(\{(\w+)==\w+\})?((?:\.\w+|\[\d+\])*)", path)
    assert m, path
    topic, _, filter_field, rest = m.groups()
    assert topic in schemas, f"{path}: {topic} is not recorded"
    name, encoding, data, _ = schemas[topic]
    assert encoding == "ros2msg"
    types = _msg_fields(data.decode(), name)
    current, array = name.replace("/msg/", "/"), False
    if filter_field:
        assert filter_field in types[current], path
    for step in re.findall(r"\.\w+|\[\d+\]", rest):
        if step.startswith("["):
            assert array, f"{path}: {step} indexes a non-array"
            array = False
            continue
        assert not array and current in types, f"{path}: {step}"
        assert step[1:] in types[current], f"{path}: {current} has no field {step[1:]}"
        current, array = types[current][step[1:]]


def test_every_path_of_the_layout_names_a_field_of_a_recorded_topic(watched_run):
    from slidercrank_bringup.foxglove_layout import SCRIPT_TOPIC, build_layout

    run_dir, got = watched_run
    schemas = _bag_schemas(run_dir / "bag")
    layout = build_layout(NS)
    paths = []
    for panel in layout["configById"].values():
        paths += [s["value"] for s in panel.get("paths", [])]
        paths += [panel[k] for k in ("path", "topicPath", "topicToRender") if k in panel]
    assert len(paths) >= 20
    checked = 0
    for path in paths:
        if path.startswith(SCRIPT_TOPIC):
            assert path.removeprefix(SCRIPT_TOPIC) in (".rod_load", ".k_r")
            continue
        _check_path(path, schemas)
        assert path.split(".")[0].split("{")[0] in got["channels"]  # served live as well
        checked += 1
    assert checked >= 15
    (script,) = layout["userNodes"].values()
    (inp,) = re.findall(r'inputs = \["([^"]+)"\]', script["sourceCode"])
    for field in ("wrench.force.x", "wrench.force.y", "wrench.force.z", "header"):
        _check_path(f"{inp}.{field}", schemas)


def test_slidercrank_live_serves_a_graph_it_is_not_part_of(tmp_path):
    # The rig case: the graph records without a live view; slidercrank-live joins it as a node.
    # The graph runs until the client has what it wants and is then stopped: a late joiner finds
    # the participants' endpoints one after another, the last seen up to 3.4 s after joining
    # (Fast DDS, docs/live.md), and a run of fixed length (once 6 s of lockstep) could end first.
    run = _Run(tmp_path, 300.0, live=False)
    # It joins the running graph, once the recorder has the plant's topics: the plant starts on
    # two subscribers of each (controller and recorder), and a live node started beside them
    # could be counted as the second (seen: the bag began at 0.52 s, the client saw sample 0).
    sensors = [f"subscribed to {NS}/{t} " for t in ("joint_states", "rod_load")]
    wait_until(
        lambda: all(s in run.recorder_log() for s in sensors) or not run.thread.is_alive(),
        60.0,
        what="the recorder to subscribe to the plant's topics",
    )
    assert run.thread.is_alive(), f"the run ended: {run.failure}\n{run.recorder_log()}"
    wanted = rf"^{NS}/|^/clock$|^/diagnostics$"
    live = Process(
        [console_script("slidercrank-live"), "--live-port", "0", "-e", wanted, "--use-sim-time"],
        log=tmp_path / "live.log",
    )
    try:
        found: list[int] = []

        def seen() -> bool:
            m = LIVE_LINE.search(live.output())
            found.extend([int(m.group(1))] if m else [])
            return bool(found) or live.popen.poll() is not None

        wait_until(seen, 60.0, what="slidercrank-live's address line")
        assert found, live.output()
        out = tmp_path / "client.json"
        client = _watch(found[0], out, per_topic=3)
    finally:
        run.stop.set()
        run.thread.join(300.0)
        code = live.stop()
    served = re.findall(r"serving (\S+)", live.output())  # the topics it had (one line each)
    assert client.returncode == 0, (client.stdout, client.stderr, served, live.output()[-3000:])
    assert run.failure == "interrupted", run.failure  # ended by the stop above, nothing else
    assert code == 0, live.output()[-3000:]
    assert "live view closed:" in live.output()
    got = json.loads(out.read_text())
    schemas = _bag_schemas(tmp_path / "bag")
    bag = _bag_messages(tmp_path / "bag", set(GRAPH_TOPICS))
    by_topic: dict[str, list[Any]] = {}
    for (topic, _), msgs in bag.items():
        by_topic.setdefault(topic, []).extend(msgs)
    for topic in GRAPH_TOPICS:
        ch = got["channels"][topic]
        assert (ch["schemaName"], ch["schema"].encode()) == schemas[topic][:3:2], topic
        kept = got["messages"][topic]
        assert len(kept) == 3, topic
        for k in kept:  # its own log times: compare by value with the recorder's copy
            msg = _from_client(k["message"])
            if topic == "/diagnostics" and "live" in msg["status"][0]["name"]:
                continue  # slidercrank-live's own status: not in the recorder's copy yet
            assert any(not _differences(msg, m) for m in by_topic[topic]), topic
