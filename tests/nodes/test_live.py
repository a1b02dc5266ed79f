"""Nodes tier: the live view in-process (no graph): binding, thinning, counters, a raw client.

The protocol itself is the SDK's; these tests pin what this project decides around it: bound to
127.0.0.1 unless told otherwise, a port in use is an error naming it, the 1 kHz topics thinned
1 in n and everything else not, and what a client is handed is counted.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import threading
import time

import pytest
from live_ws import RawClient
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from helpers import GIVE_UP_S, wait_until
from slidercrank_bag.live import LiveView, frame_size, is_high_rate
from slidercrank_msgs.msg import TurningPoint


def _listening_hosts(port: int) -> set[str]:
    """Local addresses of the IPv4 sockets listening on ``port`` (from /proc/net/tcp)."""
    hosts = set()
    with open("/proc/net/tcp") as f:
        table = f.read().splitlines()[1:]
    for line in table:
        local, state = line.split()[1], line.split()[3]
        addr, p = local.split(":")
        if state == "0A" and int(p, 16) == port:  # 0A = LISTEN
            hosts.add(".".join(str(int(addr[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return hosts


@pytest.fixture
def view():
    views: list[LiveView] = []

    def make(**kw) -> LiveView:
        views.append(LiveView(port=0, **kw).start())
        return views[-1]

    yield make
    for v in views:
        v.close()


def test_bound_to_this_machine_only_unless_told_otherwise(view):
    default = view()
    assert _listening_hosts(default.port) == {"127.0.0.1"}
    opened = view(host="0.0.0.0")
    assert _listening_hosts(opened.port) == {"0.0.0.0"}


def test_a_port_in_use_is_an_error_naming_the_address(view):
    taken = view().port
    with pytest.raises(OSError, match=rf"cannot serve on 127\.0\.0\.1:{taken}"):
        LiveView(port=taken).start()


def test_invalid_settings_are_refused():
    bad = (({"thin": 0}, "thinning"), ({"backlog": 0}, "backlog"), ({"port": 70000}, "port"))
    for kw, text in bad:
        with pytest.raises(ValueError, match=text):
            LiveView(**kw)


def test_only_the_1khz_topics_are_thinned():
    assert is_high_rate("/slidercrank/joint_states") and is_high_rate("/rig/rod_load")
    assert is_high_rate("/clock") and is_high_rate("/x/actuator_command")
    for topic in ("/slidercrank/turning_point", "/slidercrank/plant_status", "/diagnostics"):
        assert not is_high_rate(topic)


def test_a_subscribed_client_is_handed_every_forwarded_message_and_counted(view):
    v = view(thin=5)
    js, tp = "/t/joint_states", "/t/turning_point"
    v.add_topic(js, "sensor_msgs/msg/JointState")
    v.add_topic(tp, "slidercrank_msgs/msg/TurningPoint")
    v.add_topic(js, "sensor_msgs/msg/JointState")  # idempotent
    a, b = serialize_message(JointState(name=["crank_joint"])), serialize_message(TurningPoint())
    v.offer("/t/unknown", a, 1)  # not added: ignored
    client = RawClient(v.port)
    try:
        client.read_until_advertised({js, tp}, timeout=GIVE_UP_S)
        assert client.channels[js]["encoding"] == "cdr"
        assert client.channels[js]["schemaEncoding"] == "ros2msg"
        assert client.channels[tp]["schemaName"] == "slidercrank_msgs/msg/TurningPoint"
        client.subscribe([js, tp])
        wait_until(lambda: v.stats()["clients"] == 1 and len(v.stats()["handed"]) == 1, 10.0,
                   what="the subscription")  # fmt: skip
        wait_until(lambda: sum(len(s) for s in v._subscribers.values()) == 2, 10.0,
                   what="both subscriptions")  # fmt: skip
        for k in range(100):
            v.offer(js, a, 1_000 + k)
        for k in range(7):
            v.offer(tp, b, 2_000 + k)
        s = v.stats()
        assert s["topics"][js] == {"offered": 100, "forwarded": 20, "every": 5}
        assert s["topics"][tp] == {"offered": 7, "forwarded": 7, "every": 1}
        assert list(s["handed"].values()) == [27]
        assert s["errors"] == 0 and s["outbox_full_reports"] == 0
        frames = 0
        deadline = time.monotonic() + 10.0
        while frames < 27 and time.monotonic() < deadline:
            op, _ = client.frame()
            frames += op == 2  # binary: message data
        assert frames == 27
        values = dict(v.status_values())
        assert values["live/forwarded"] == "27" and values["live/offered"] == "107"
        assert values[f"live{js}/forwarded"] == "20 of 100 (1 in 5)"
    finally:
        client.vanish()
    wait_until(lambda: v.stats()["clients"] == 0, 10.0, what="the client to leave")
    assert v.stats()["clients_seen"] == 1


def _offer_until_delivered(v: LiveView, cid: int, topic: str, make, limit: int = 1000) -> int:
    """Offer ``make(i)`` on ``topic`` until one is delivered to client ``cid``; how many offered."""
    before = v.stats()["per_client"][cid]["delivered"]
    for i in range(limit):
        v.offer(topic, make(i), 100_000 + i)
        if v.stats()["per_client"][cid]["delivered"] > before:
            return i + 1
    raise AssertionError(f"nothing delivered to client {cid} in {limit} offers")


def test_a_stalled_client_loses_frames_counted_exactly_and_gets_every_frame_not_dropped(view):
    """offered = delivered + dropped for the stalled client, and it then reads exactly delivered."""
    v = view(thin=1, backlog=64)
    js, tp = "/t/joint_states", "/t/turning_point"
    v.add_topic(js, "sensor_msgs/msg/JointState")
    v.add_topic(tp, "slidercrank_msgs/msg/TurningPoint")
    client = RawClient(v.port, rcvbuf=4096)  # a small window, and it does not read for now
    try:
        client.read_until_advertised({js, tp}, timeout=GIVE_UP_S)
        client.subscribe([js, tp])
        wait_until(lambda: sum(len(s) for s in v._subscribers.values()) == 2, 10.0,
                   what="both subscriptions")  # fmt: skip
        (cid, c0), *others = v.stats()["per_client"].items()
        assert (
            not others
            and c0["exact"]
            and c0["address"] == (f"127.0.0.1:{client.sock.getsockname()[1]}")
        )
        # Offer until frames are dropped for it: how many that takes depends on how far the kernel
        # grows the server's send buffer (up to net.ipv4.tcp_wmem's max; CI's machine took 20 000
        # frames without a drop), so it is a state waited for; 200 000 frames of ~100 B outgrow any
        # send buffer of this machine kind (4 MiB).
        frames: list[bytes] = []
        while len(frames) < 200_000 and v.stats()["per_client"][cid]["dropped"] == 0:
            for _ in range(1_000):
                frames.append(serialize_message(JointState(position=[float(len(frames))])))
                v.offer(js, frames[-1], 1_000 + len(frames))
        offered = len(frames)
        c = v.stats()["per_client"][cid]
        assert c["offered"] == offered == c["delivered"] + c["dropped"]
        assert c["dropped"] > 0, f"no frame dropped for the stalled client in {offered}"
        assert v.stats()["dropped"] == c["dropped"]
        assert dict(v.status_values())[f"live/client/{cid}/dropped"] == str(c["dropped"])
        # It reads again: exactly the delivered frames arrive, in order, then the next one offered.
        client.sock.settimeout(GIVE_UP_S)
        positions: list[float] = []
        data_bytes = 0
        while len(positions) < c["delivered"]:
            op, payload = client.frame()
            if op == 2:
                data_bytes += len(payload) + (2 if len(payload) < 126 else 4)
                positions.append(deserialize_message(payload[13:], JointState).position[0])
        assert positions == sorted(set(positions)) and positions[0] == 0.0
        assert data_bytes == sum(frame_size(len(frames[int(p)])) for p in positions)
        # Frames go to it again: within backlog/8 + 1 offers (its socket is looked at again).
        m = _offer_until_delivered(v, cid, tp, lambda i: serialize_message(TurningPoint()))
        assert m <= 64 // 8 + 1
        while (frame := client.frame())[0] != 2:
            pass
        assert struct.unpack_from("<I", frame[1], 1)[0] == client.subscription_of(tp)
        after = v.stats()["per_client"][cid]
        assert after["offered"] == offered + m and after["delivered"] == c["delivered"] + 1
        assert after["dropped"] == c["dropped"] + m - 1
    finally:
        client.vanish()
    wait_until(lambda: v.stats()["clients"] == 0, 10.0, what="the client to leave")
    assert v.stats()["departed"]["dropped"] == after["dropped"]


def test_each_client_is_counted_and_served_on_its_own(view):
    """A stalled and a reading client: each gets exactly what was delivered to it, no more."""
    v = view(thin=1, backlog=64)
    js = "/t/joint_states"
    v.add_topic(js, "sensor_msgs/msg/JointState")
    stalled, reader = RawClient(v.port, rcvbuf=4096), RawClient(v.port)
    got: list[float] = []
    stop = threading.Event()

    def read() -> None:
        while not stop.is_set():
            try:
                op, payload = reader.frame()
            except OSError:  # closed at the end of the test
                return
            if op == 2:
                got.append(deserialize_message(payload[13:], JointState).position[0])

    try:
        for c in (stalled, reader):
            c.read_until_advertised({js}, timeout=GIVE_UP_S)
            c.subscribe([js])
        wait_until(lambda: sum(len(s) for s in v._subscribers.values()) == 2, 10.0,
                   what="both subscriptions")  # fmt: skip
        ids = {c["address"]: cid for cid, c in v.stats()["per_client"].items()}
        sid, rid = (ids[f"127.0.0.1:{c.sock.getsockname()[1]}"] for c in (stalled, reader))
        reader.sock.settimeout(GIVE_UP_S)
        thread = threading.Thread(target=read, daemon=True)
        thread.start()
        # Offer until the stalled client's window is full and frames are dropped for it: how many
        # that takes depends on how far the kernel grows the server's send buffer (up to
        # net.ipv4.tcp_wmem's max), so the count is a state waited for, not a constant. 200 000
        # frames of ~100 B outgrow any send buffer of this machine kind (4 MiB).
        k = 0
        while k < 200_000 and (k < 5_000 or v.stats()["per_client"][sid]["dropped"] == 0):
            for _ in range(1_000):
                v.offer(js, serialize_message(JointState(position=[float(k)])), 1_000 + k)
                k += 1
        offered = k
        per = v.stats()["per_client"]
        for cid in (sid, rid):
            assert per[cid]["offered"] == offered == per[cid]["delivered"] + per[cid]["dropped"]
        assert per[sid]["dropped"] > 0, f"no frame dropped for the stalled client in {offered}"
        wait_until(lambda: len(got) >= per[rid]["delivered"], GIVE_UP_S, what="the reader")
        assert len(got) == per[rid]["delivered"] and got == sorted(set(got))
        stalled.sock.settimeout(GIVE_UP_S)
        n = 0
        while n < per[sid]["delivered"]:
            n += stalled.frame()[0] == 2
        m = _offer_until_delivered(
            v, sid, js, lambda i: serialize_message(JointState(position=[-1.0 - i]))
        )
        assert m <= 64 // 8 + 1
        while (frame := stalled.frame())[0] != 2:
            pass
        assert deserialize_message(frame[1][13:], JointState).position[0] == -float(m)
        per = v.stats()["per_client"]
        for cid in (sid, rid):
            assert per[cid]["offered"] == offered + m == per[cid]["delivered"] + per[cid]["dropped"]
        wait_until(lambda: len(got) >= per[rid]["delivered"], GIVE_UP_S, what="the reader")
        assert len(got) == per[rid]["delivered"]
    finally:
        stop.set()
        stalled.vanish()
        reader.sock.shutdown(socket.SHUT_RDWR)  # wakes the reading thread (a close does not)
        reader.vanish()
    thread.join(GIVE_UP_S)


def _advertised_within(client: RawClient, topics: set[str], timeout: float) -> set[str]:
    """The topics of ``topics`` this client was advertised before ``timeout`` s without a frame."""
    client.sock.settimeout(timeout)
    with contextlib.suppress(AssertionError, TimeoutError):  # what is missing: the caller's say
        client.read_until_advertised(topics, timeout=timeout)
    return topics & set(client.channels)


def _connect_while_adding(v: LiveView, topics: list[str], n_clients: int) -> list[RawClient]:
    """Add ``topics`` on one thread while ``n_clients`` connect on others, all let go at once."""
    start = threading.Barrier(n_clients + 1)
    clients: list[RawClient] = []
    failures: list[BaseException] = []

    def add_all() -> None:
        start.wait()
        for t in topics:
            v.add_topic(t, "sensor_msgs/msg/JointState")

    def connect() -> None:
        start.wait()
        try:
            clients.append(RawClient(v.port))
        except OSError as exc:
            failures.append(exc)

    threads = [threading.Thread(target=add_all)]
    threads += [threading.Thread(target=connect) for _ in range(n_clients)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(GIVE_UP_S)
    assert not failures and len(clients) == n_clients, failures
    return clients


def test_clients_connecting_while_topics_appear_are_advertised_every_topic(view):
    """Topics added (as a graph poll finds them) while clients connect: each client is advertised
    every topic, whether it was added before, during or after that client's connection. (A
    late-joining slidercrank-live once served a client only the controller's topics; the cause
    was discovery, docs/live.md, but this is the SDK's part of the promise, pinned here.)"""
    for r in range(20):
        v = view()
        topics = [f"/r{r}/t{i}/joint_states" for i in range(30)]
        want = set(topics)
        early = RawClient(v.port)  # connected before: advertised each topic as it is added
        clients = [early, *_connect_while_adding(v, topics, 3)]
        ids = {t: v._topics[t].channel.id() for t in topics}
        try:
            for c in clients:
                got = _advertised_within(c, want, 10.0)
                assert got == want, f"round {r}: never advertised {sorted(want - got)}"
                assert {t: c.channels[t]["id"] for t in topics} == ids
        finally:
            for c in clients:
                c.vanish()
        v.close()


def _handshake_status(port: int, offered: str) -> tuple[int, str]:
    """The HTTP status and the chosen subprotocol of a WebSocket handshake offering ``offered``."""
    import base64
    import os

    with socket.create_connection(("127.0.0.1", port), timeout=30.0) as s:
        key = base64.b64encode(os.urandom(16)).decode()
        s.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                f"Sec-WebSocket-Protocol: {offered}\r\n\r\n"
            ).encode()
        )
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = s.recv(4096)
            if not chunk:
                break
            head += chunk
    lines = head.decode(errors="replace").split("\r\n")
    chosen = next(
        (
            ln.split(":", 1)[1].strip()
            for ln in lines
            if ln.lower().startswith("sec-websocket-protocol:")
        ),
        "",
    )
    return int(lines[0].split()[1]), chosen


def test_the_subprotocol_is_foxglove_sdk_v1_as_docs_live_md_says(view):
    """docs/live.md: the SDK's server takes ``foxglove.sdk.v1`` (the same protocol as
    ``foxglove.websocket.v1`` under its new name); a client offering only the old name is
    refused with HTTP 400, one offering both gets the new one."""
    port = view().port
    assert _handshake_status(port, "foxglove.websocket.v1") == (400, "")
    assert _handshake_status(port, "foxglove.websocket.v1, foxglove.sdk.v1") == (
        101,
        "foxglove.sdk.v1",
    )
