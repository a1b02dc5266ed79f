"""Live view: the graph's topics served over the Foxglove WebSocket protocol (``foxglove-sdk``).

:class:`LiveView` is fed raw messages (CDR bytes, as a recorder takes them) with
:meth:`LiveView.offer` and serves each topic as a channel with message encoding ``cdr`` and the
``ros2msg`` schema the bag writer stores
(:class:`~slidercrank_bag.definitions.MessageDefinitionSource`), so the Foxglove app shows a
live graph as it shows a recorded bag. The protocol is the SDK's
(subprotocol ``foxglove.sdk.v1``); nothing here speaks it by hand.

Cost and thinning: the high-rate topics (``joint_states``, ``rod_load``, ``actuator_command``,
``/clock``) are thinned to every ``thin``-th message (default 5: 200 Hz at 1 kHz); events,
statuses and diagnostics go out unthinned. A message nobody is subscribed to costs one counter.

Slow, stalled or vanished clients: :meth:`offer` never blocks, and drops are decided and
counted here, per client, exactly. The SDK (0.30.3) would drop a slow client's oldest frames in
its outbox without counting them; so each frame goes to each subscribed client's own SDK sink
only while fewer than ``backlog`` frames handed to it are not yet written to its TCP socket
(:class:`SocketProgress`), and the SDK's outbox has room to spare (:data:`SDK_SLACK`): it never
drops, and per client ``offered = delivered + dropped`` (:meth:`stats`, the recorder's
``/diagnostics``). A slow client costs the others nothing (docs/live.md).

Where it runs: in the recorder's process (``slidercrank-record --live``), which takes every
message raw anyway, or as its own node for a rig's graph (``slidercrank-live``,
:mod:`slidercrank_bag.live_node`). Bound to 127.0.0.1 unless told otherwise, like the rest
of the graph (docs/isolation.md).
"""

from __future__ import annotations

import argparse
import collections
import fcntl
import ipaddress
import logging
import os
import re
import socket
import struct
import sys
import termios
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from slidercrank_bag.definitions import MessageDefinitionSource
from slidercrank_interface.table import check_fields, field_meta

if TYPE_CHECKING:  # the SDK itself is imported when a view starts: a recorder without --live
    from foxglove import Channel  # never loads it
    from foxglove.websocket import ChannelView, Client, ServerListener

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_THIN = 5
"""Keep every 5th message of a high-rate topic: 200 Hz to the client at 1 kHz."""
DEFAULT_BACKLOG = 1024
"""Per-client window [messages] not yet taken by the client's socket: ~1 s of the thinned graph."""
REPORT_PERIOD_S = 10.0
"""A client that keeps dropping frames is reported (log line, status) at most this often."""
SDK_SLACK = 65536
"""The SDK's own outbox is ``backlog + SDK_SLACK`` messages, so that it never drops a frame this
view has let through (see :class:`_Client`): every drop is decided, and counted, here."""
THINNED_NAMES = ("joint_states", "rod_load", "actuator_command", "clock")
"""Last name segments of the high-rate topics (sensor samples, commands, /clock)."""
SERVER_NAME = "slidercrank"

_OUTBOX_FULL = re.compile(r"outbox for client (\S+) full")
_SUBSCRIBED = re.compile(r"Client (\S+) subscribed to channel (\d+)")
_WS_DATA_HEAD = 1 + 4 + 8  # MessageData: opcode, subscription id, log time
_TCP_INFO_LEN, _BYTES_ACKED_AT = 136, 120  # struct tcp_info: tcpi_bytes_acked (Linux >= 4.1)


def is_high_rate(topic: str) -> bool:
    """Whether ``topic`` is thinned (one of :data:`THINNED_NAMES`, any namespace)."""
    return topic.rsplit("/", 1)[-1] in THINNED_NAMES


@dataclass(slots=True)
class _Topic:
    channel: Channel
    every: int
    offered: int = 0
    forwarded: int = 0


def frame_size(data_len: int) -> int:
    """Bytes of the WebSocket frame (server to client, unmasked) carrying ``data_len`` bytes."""
    n = _WS_DATA_HEAD + data_len
    return n + (2 if n < 126 else 4 if n < 65536 else 10)


class SocketProgress:
    """How far the kernel has taken one client's TCP stream: bytes written by the SDK so far.

    ``written()`` = bytes the peer acknowledged (``tcp_info.tcpi_bytes_acked``) + bytes still in
    the send queue (``SIOCOUTQ``), read through a fresh duplicate of the SDK's descriptor that is
    checked against the socket's inode each time (the SDK may have closed and reused the number).
    """

    def __init__(self, fd: int, inode: int) -> None:
        self.fd, self.inode = fd, inode

    @classmethod
    def find(cls, local_port: int, peer: str) -> SocketProgress | None:
        """The socket of this process connected from ``peer`` (``ip:port``) to ``local_port``."""
        host, _, port = peer.rpartition(":")
        try:
            want = (ipaddress.ip_address(host.strip("[]")), int(port))
        except ValueError:
            return None
        inodes = set()
        for table in ("/proc/net/tcp", "/proc/net/tcp6"):
            try:
                with open(table) as f:
                    rows = f.read().splitlines()[1:]
            except OSError:
                continue
            for row in rows:
                cols = row.split()
                local, remote, inode = cols[1], cols[2], int(cols[9])
                if int(local.rsplit(":", 1)[1], 16) == local_port and _peer(remote) == want:
                    inodes.add(inode)
        if len(inodes) != 1:
            return None
        (inode,) = inodes
        for name in os.listdir("/proc/self/fd"):
            try:
                if os.readlink(f"/proc/self/fd/{name}") == f"socket:[{inode}]":
                    return cls(int(name), inode)
            except OSError:
                continue
        return None

    def written(self) -> int | None:
        """Bytes written to the socket so far; None once it is gone."""
        try:
            fd = os.dup(self.fd)
        except OSError:
            return None
        try:
            if os.fstat(fd).st_ino != self.inode:
                return None
            with socket.socket(fileno=fd) as sock:
                fd = -1  # closed with the socket object (a duplicate: the SDK's stays open)
                info = sock.getsockopt(socket.IPPROTO_TCP, socket.TCP_INFO, _TCP_INFO_LEN)
                outq = fcntl.ioctl(sock.fileno(), termios.TIOCOUTQ, b"\0\0\0\0")
            return int(struct.unpack_from("=Q", info, _BYTES_ACKED_AT)[0]) + int(
                struct.unpack("=i", outq)[0]
            )
        except OSError:
            return None
        finally:
            if fd >= 0:
                os.close(fd)


def _peer(hex_addr: str) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]:
    """``/proc/net/tcp[6]`` address (little-endian hex words) -> (ip, port)."""
    addr, port = hex_addr.split(":")
    raw = b"".join(struct.pack("<I", int(addr[i : i + 8], 16)) for i in range(0, len(addr), 8))
    ip = ipaddress.ip_address(raw)
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        return ip.ipv4_mapped, int(port, 16)
    return ip, int(port, 16)


@dataclass(slots=True)
class _Client:
    """One client: what it was offered, handed to the SDK for it, and dropped here.

    The SDK's per-client outbox is ``backlog + SDK_SLACK`` deep and drops silently; this view
    hands it a frame for the client only while fewer than ``window`` frames it handed are not yet
    written to the client's socket (:class:`SocketProgress`, looked at only when the window is
    full; while stalled, every ``window // 8`` offers), so the SDK never drops and every frame it
    is handed reaches the socket: ``offered = delivered + dropped``, exactly. (Control messages,
    ~ the advertisements, also count as written bytes: the SDK's outbox may hold that much more
    than the window; the slack covers it.)
    """

    id: int
    window: int
    address: str = ""
    progress: SocketProgress | None = None
    channels: set[int] = field(default_factory=set)
    offered: int = 0
    delivered: int = 0
    dropped: int = 0
    base: int = 0  # bytes written to the socket before the first data frame
    sent_bytes: int = 0
    ends: collections.deque[int] = field(default_factory=collections.deque)
    recheck_in: int = 0  # offers to drop before the socket is looked at again (stalled)
    report_after: float = 0.0  # monotonic time before which a drop is not reported again

    def attach(self, address: str, progress: SocketProgress | None) -> None:
        self.address, self.progress = address, progress
        written = progress.written() if progress is not None else None
        self.base = written if written is not None else 0

    def in_flight(self) -> int:
        """Frames handed to the SDK, not yet written to the socket (as of the last look)."""
        return len(self.ends)

    def take(self, nbytes: int) -> bool:
        """Whether a frame of ``nbytes`` may be handed to the SDK now (counted either way)."""
        self.offered += 1
        ends = self.ends
        if self.progress is not None and len(ends) >= self.window:
            if self.recheck_in > 0:  # it was stalled a moment ago: spare the syscalls
                self.recheck_in -= 1
                self.dropped += 1
                return False
            written = self.progress.written()
            if written is not None:
                done = written - self.base
                while ends and ends[0] <= done:
                    ends.popleft()
            if len(ends) >= self.window:
                self.recheck_in = self.window // 8
                self.dropped += 1
                return False
        self.delivered += 1
        self.sent_bytes += nbytes
        if self.progress is not None:
            ends.append(self.sent_bytes)
        return True


class _Listener:
    """The SDK's server listener: which client is subscribed to which channel."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        # The SDK logs "Client ADDR subscribed to channel N" just before this call, in this thread.
        last = _last_subscribe.pop(threading.get_ident(), None)
        address = last[0] if last is not None and last[1] == channel.id else ""
        self._view._subscribe(client.id, channel.id, True, address)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribe(client.id, channel.id, False)


class _OverflowLog(logging.Handler):
    """Takes the SDK's ``outbox for client ADDR full`` reports (forwarded to Python logging)."""

    def __init__(self, on_full: Callable[[str], None]) -> None:
        super().__init__(logging.DEBUG)
        self._on_full = on_full

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        sub = _SUBSCRIBED.search(text)
        if sub:
            _last_subscribe[threading.get_ident()] = (sub.group(1), int(sub.group(2)))
            return
        match = _OUTBOX_FULL.search(text)
        if match:
            self._on_full(match.group(1))


# (address, channel id) of the SDK's last subscribe log line, by OS thread (not threading.local: the
# SDK's threads get a fresh Python thread state for each callback)
_last_subscribe: dict[int, tuple[str, int]] = {}
_sdk_logging = threading.Lock()
_overflow_views: list[LiveView] = []


def _on_outbox_full(address: str) -> None:
    for view in list(_overflow_views):
        view._outbox_full(address)


def _route_sdk_logs() -> None:
    """Forward the SDK's log records to Python logging once per process, to our handler only."""
    with _sdk_logging:
        if _overflow_views:
            return
        logger = logging.getLogger("foxglove")
        logger.propagate = False  # the SDK's INFO chatter stays out of the node's output
        logger.setLevel(logging.DEBUG)  # the subscribe lines (addresses) are DEBUG
        logger.addHandler(_OverflowLog(_on_outbox_full))
        import foxglove

        foxglove.set_log_level(logging.DEBUG)


class LiveView:
    """A Foxglove WebSocket server fed with raw ROS 2 messages.

    Usage::

        view = LiveView(port=8765).start()
        view.add_topic("/slidercrank/joint_states", "sensor_msgs/msg/JointState")
        view.offer("/slidercrank/joint_states", cdr_bytes, time_ns)
        ...
        view.close()

    :param host: address to bind (127.0.0.1: this machine only).
    :param port: TCP port; 0 picks a free one (see :attr:`port`).
    :param thin: keep every ``thin``-th message of a high-rate topic (1 = all).
    :param backlog: per-client window [messages] handed on but not yet taken by the client's
        socket; beyond it frames for that client are dropped and counted.
    :param high_rate: which topics are thinned (default :func:`is_high_rate`).
    :param log: where the overflow line goes (default stderr).
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        *,
        thin: int = DEFAULT_THIN,
        backlog: int = DEFAULT_BACKLOG,
        high_rate: Callable[[str], bool] = is_high_rate,
        definitions: MessageDefinitionSource | None = None,
        log: Callable[[str], None] | None = None,
    ) -> None:
        if thin < 1:
            raise ValueError(f"live thinning = {thin} must be >= 1")
        if backlog < 1:
            raise ValueError(f"live backlog = {backlog} messages must be >= 1")
        if not 0 <= port <= 65535:
            raise ValueError(f"live port = {port} is not a TCP port")
        self.host, self.thin, self.backlog = host, int(thin), int(backlog)
        self._requested_port = int(port)
        self._high_rate = high_rate
        self._definitions = definitions or MessageDefinitionSource()
        self._log = log or (lambda text: print(text, file=sys.stderr, flush=True))
        self._context: Any = None
        self._server: Any = None
        self._topics: dict[str, _Topic] = {}
        self._lock = threading.Lock()  # clients: the SDK calls the listener from its threads
        self._clients: dict[int, _Client] = {}
        self._subscribers: dict[int, list[_Client]] = {}  # channel id -> its clients
        self._clients_seen = 0
        # Clients that left, summed when read: the SDK's thread removes a client while offer()
        # may be halfway through a frame for it (offered counted, delivered/dropped not yet), so
        # their counters are read in stats(), on offer()'s thread, not copied at departure.
        self._gone: list[_Client] = []
        self.outbox_full_reports = 0
        self.outbox_full_clients: set[str] = set()
        self.errors = 0

    # -- lifecycle -------------------------------------------------------------------------
    def start(self) -> LiveView:
        """Start serving.

        :raises OSError: when the address cannot be bound (port in use ...), naming it.
        """
        import foxglove

        _route_sdk_logs()
        self._context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME,
                host=self.host,
                port=self._requested_port,
                context=self._context,
                server_listener=cast("ServerListener", _Listener(self)),  # duck-typed
                message_backlog_size=self.backlog + SDK_SLACK,  # never full: see _Client
            )
        except Exception as exc:  # the SDK raises its own error type for a failed bind
            where = f"{self.host}:{self._requested_port}"
            raise OSError(f"live view: cannot serve on {where}: {exc}") from exc
        with _sdk_logging:
            _overflow_views.append(self)
        return self

    @property
    def port(self) -> int:
        """The port served (the chosen one when started with port 0), 0 when not serving."""
        return int(self._server.port) if self._server is not None else 0

    @property
    def url(self) -> str:
        return f"ws://{self.host}:{self.port}"

    def close(self) -> None:
        """Stop serving (idempotent)."""
        with _sdk_logging:
            if self in _overflow_views:
                _overflow_views.remove(self)
        if self._server is not None:
            server, self._server = self._server, None
            server.stop()

    # -- data ------------------------------------------------------------------------------
    def add_topic(self, topic: str, type_name: str) -> None:
        """Advertise ``topic`` with the ``ros2msg`` schema of ``type_name`` (idempotent)."""
        if topic in self._topics:
            return
        if self._context is None:
            raise RuntimeError("live view: add_topic before start()")
        from foxglove import Channel, Schema

        d = self._definitions.definition(type_name)
        channel = Channel(
            topic,
            message_encoding="cdr",
            schema=Schema(name=d.type_name, encoding=d.encoding, data=d.text.encode("utf-8")),
            context=self._context,
        )
        self._topics[topic] = _Topic(channel, self.thin if self._high_rate(topic) else 1)

    def offer(self, topic: str, data: bytes, time_ns: int) -> None:
        """Forward one serialized message (CDR with its encapsulation header); never blocks.

        :param time_ns: the message's log time [ns] (the bag's ``log_time`` of the same message).
        """
        t = self._topics.get(topic)
        if t is None:
            return
        t.offered += 1
        if (t.offered - 1) % t.every:
            return
        t.forwarded += 1
        subscribers = self._subscribers.get(t.channel.id())
        if not subscribers:
            return
        nbytes = frame_size(len(data))
        log = t.channel.log
        for client in subscribers:
            if not client.take(nbytes):
                now = time.monotonic()
                if now >= client.report_after:  # at most one line per client per period
                    client.report_after = now + REPORT_PERIOD_S
                    self._report_stall(client)
                continue
            try:  # to this client only: its sink id is its client id (see docs/live.md)
                log(data, log_time=int(time_ns), sink_id=client.id)
            except Exception:  # a live view must never take the node down
                self.errors += 1

    def tee(self, push: Callable[..., None], topic: str) -> Callable[..., None]:
        """``push(stats, data, log_time, ...)`` that also offers ``data`` to this view."""
        offer = self.offer

        def both(stats: Any, data: bytes, log_time: int, *rest: Any) -> None:
            push(stats, data, log_time, *rest)
            offer(topic, data, log_time)

        return both

    # -- clients ---------------------------------------------------------------------------
    def _subscribe(self, client_id: int, channel_id: int, on: bool, address: str = "") -> None:
        with self._lock:
            client = self._clients.get(client_id)
            if client is None:
                if not on:
                    return
                client = self._clients[client_id] = _Client(client_id, self.backlog)
                self._clients_seen += 1
            if on and client.progress is None and address:
                client.attach(address, SocketProgress.find(self.port, address))
            subs = list(self._subscribers.get(channel_id, ()))
            if on:
                client.channels.add(channel_id)
                if client not in subs:
                    subs.append(client)
            else:
                client.channels.discard(channel_id)
                subs = [c for c in subs if c is not client]
                if not client.channels:
                    del self._clients[client_id]
                    self._gone.append(client)
            self._subscribers[channel_id] = subs  # replaced whole: offer() reads it unlocked

    def _report_stall(self, client: _Client) -> None:
        text = (
            f"live view: client {client.address or client.id} does not keep up; frames for it "
            f"are dropped while {self.backlog} are not yet taken by its socket "
            f"({client.dropped} dropped so far)"
        )
        self._log(text)
        server = self._server
        if server is not None:
            from foxglove.websocket import StatusLevel

            server.publish_status(text, StatusLevel.Warning, id="slidercrank-live-outbox")

    def _outbox_full(self, address: str) -> None:
        self.outbox_full_reports += 1
        self.outbox_full_clients.add(address)
        text = (
            f"live view: client {address} does not keep up; its oldest frames are dropped "
            f"(outbox {self.backlog} messages)"
        )
        self._log(text)
        server = self._server
        if server is not None:
            from foxglove.websocket import StatusLevel

            server.publish_status(text, StatusLevel.Warning, id="slidercrank-live-outbox")

    # -- figures ---------------------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Counters for diagnostics: totals, per topic, per client.

        Per client (while subscribed): ``offered`` (frames of its channels after thinning) =
        ``delivered`` (handed to the SDK, which writes every one to its socket) + ``dropped``;
        ``in_flight``: delivered, not yet written to its socket as of the last look; ``exact``:
        whether its socket was found (without it the SDK's own lossy outbox applies, uncounted).
        """
        with self._lock:
            clients: dict[int, dict[str, Any]] = {
                cid: {
                    "address": c.address,
                    "exact": c.progress is not None,
                    "offered": c.offered,
                    "delivered": c.delivered,
                    "dropped": c.dropped,
                    "in_flight": c.in_flight(),
                }
                for cid, c in self._clients.items()
            }
            gone = list(self._gone)
        departed = {
            key: sum(getattr(c, key) for c in gone) for key in ("offered", "delivered", "dropped")
        }
        topics = {
            name: {"offered": t.offered, "forwarded": t.forwarded, "every": t.every}
            for name, t in self._topics.items()
        }
        return {
            "url": self.url,
            "clients": len(clients),
            "clients_seen": self._clients_seen,
            "offered": sum(t["offered"] for t in topics.values()),
            "forwarded": sum(t["forwarded"] for t in topics.values()),
            "dropped": departed["dropped"] + sum(c["dropped"] for c in clients.values()),
            "departed": departed,
            "outbox_full_reports": self.outbox_full_reports,
            "outbox_full_clients": sorted(self.outbox_full_clients),
            "errors": self.errors,
            "handed": {cid: c["delivered"] for cid, c in clients.items()},
            "per_client": clients,
            "topics": topics,
        }

    def status_values(self) -> Iterable[tuple[str, str]]:
        """:meth:`stats` flattened to diagnostic key/values (``live/...``)."""
        s = self.stats()
        for key in ("url", "clients", "clients_seen", "offered", "forwarded", "dropped", "errors"):
            yield f"live/{key}", str(s[key])
        for key, value in s["departed"].items():
            yield f"live/departed/{key}", str(value)
        yield "live/outbox_full_reports", str(s["outbox_full_reports"])
        yield "live/outbox_full_clients", " ".join(s["outbox_full_clients"])
        for cid, c in s["per_client"].items():
            for key, value in c.items():
                text = str(value).lower() if isinstance(value, bool) else str(value)
                yield f"live/client/{cid}/{key}", text
        for name, t in s["topics"].items():
            yield f"live{name}/forwarded", f"{t['forwarded']} of {t['offered']} (1 in {t['every']})"


# -- the ROS side: parameters and options of a node that serves a view --------------------------
@dataclass(frozen=True, slots=True)
class LiveViewParams:
    """The live view's parameters (a parameter table); the recorder's table extends it."""

    live_host: str = field(default=DEFAULT_HOST, metadata=field_meta("address of the live view"))
    live_port: int = field(
        default=DEFAULT_PORT, metadata=field_meta("port of the live view, 0 = any", "", 0, 65535)
    )
    live_thin: int = field(
        default=DEFAULT_THIN,
        metadata=field_meta(
            "live view: every n-th message of the 1 kHz topics (events and statuses: all)",
            "",
            1,
            1_000_000,
        ),
    )
    live_backlog: int = field(
        default=DEFAULT_BACKLOG,
        metadata=field_meta(
            "live view: frames per client not yet taken by its socket; beyond it frames for "
            "that client are dropped (counted)",
            "messages",
            1,
            10_000_000,
        ),
    )

    def __post_init__(self) -> None:
        check_fields(self)


def live_view_from(p: dict[str, Any], log: Callable[[str], None]) -> LiveView:
    """A started :class:`LiveView` from the ``live_*`` parameter values ``p``."""
    view = LiveView(
        str(p["live_host"]),
        int(p["live_port"]),
        thin=int(p["live_thin"]),
        backlog=int(p["live_backlog"]),
        log=log,
    ).start()
    log(f"live view on {view.url} (Foxglove: open connection, Foxglove WebSocket)")
    return view


def add_live_arguments(parser: argparse.ArgumentParser, with_switch: bool) -> None:
    """The ``--live*`` options (destinations = the parameter names)."""
    if with_switch:
        parser.add_argument("--live", action="store_true", default=None, help="serve to Foxglove")
    parser.add_argument("--live-host", help=f"address of the live view ({DEFAULT_HOST})")
    parser.add_argument("--live-port", type=int, help=f"port of the live view ({DEFAULT_PORT})")
    parser.add_argument("--live-thin", type=int, help=f"every n-th 1 kHz message ({DEFAULT_THIN})")
    parser.add_argument("--live-backlog", type=int, help=f"[messages] ({DEFAULT_BACKLOG})")


def diagnostic_status(view: LiveView, name: str) -> DiagnosticStatus:
    """The view's counters as one status: WARN once a client's outbox overflowed."""
    s = view.stats()
    if s["dropped"] or s["outbox_full_reports"]:
        level = DiagnosticStatus.WARN
        slow = [c["address"] or str(cid) for cid, c in s["per_client"].items() if c["dropped"]]
        text = (
            f"{s['dropped']} frames dropped for slow clients "
            f"{' '.join(sorted(set(slow) | set(s['outbox_full_clients']))) or '(gone)'}"
        )
    else:
        level, text = DiagnosticStatus.OK, f"{s['clients']} client(s) on {s['url']}"
    return DiagnosticStatus(
        level=level,
        name=name,
        message=text,
        values=[KeyValue(key=k, value=v) for k, v in view.status_values()],
    )
