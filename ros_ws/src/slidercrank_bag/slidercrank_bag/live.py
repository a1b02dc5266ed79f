"""Live view: the graph's topics served over the Foxglove WebSocket protocol (``foxglove-sdk``).

:class:`LiveView` is fed raw messages (CDR bytes, as a recorder takes them) with
:meth:`LiveView.offer` and serves each topic as a channel with message encoding ``cdr`` and the
``ros2msg`` schema the bag writer stores
(:class:`~slidercrank_bag.bag_format.MessageDefinitionSource`), so the Foxglove app shows a
live graph as it shows a recorded bag. The protocol is the SDK's
(subprotocol ``foxglove.sdk.v1``); nothing here speaks it by hand.

Cost and thinning: the high-rate topics (``joint_states``, ``rod_load``, ``actuator_command``,
``/clock``) are thinned to every ``thin``-th message (default 5: 200 Hz at 1 kHz); events,
statuses and diagnostics go out unthinned. A message nobody is subscribed to costs one counter.

Slow, stalled or vanished clients: :meth:`offer` never blocks. The SDK gives every client a
bounded outbox (``backlog`` messages, its ``message_backlog_size``): when a client does not keep
up, the SDK drops that client's oldest data messages (other clients are not affected) and a
client whose control queue overflows is disconnected. The SDK does not count those drops; it logs
``outbox for client ADDR full`` (at most once per 30 s). This module counts what it can see
exactly (messages offered, thinned, forwarded; per client: frames handed to its outbox while
subscribed) and the SDK's overflow reports, puts them in :meth:`stats` (the recorder's
``/diagnostics``), logs a line and sends the clients a warning status on each overflow report.

Where it runs: in the recorder's process (``slidercrank-record --live``), which takes every
message raw anyway, or as its own node for a rig's graph (``slidercrank-live``,
:mod:`slidercrank_bag.live_node`). Bound to 127.0.0.1 unless told otherwise, like the rest
of the graph (docs/isolation.md).
"""

from __future__ import annotations

import argparse
import logging
import re
import sys
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, cast

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from slidercrank_bag.bag_format import MessageDefinitionSource
from slidercrank_interface.table import check_fields, field_meta

if TYPE_CHECKING:  # the SDK itself is imported when a view starts: a recorder without --live
    from foxglove import Channel  # never loads it
    from foxglove.websocket import ChannelView, Client, ServerListener

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765
DEFAULT_THIN = 5
"""Keep every 5th message of a high-rate topic: 200 Hz to the client at 1 kHz."""
DEFAULT_BACKLOG = 1024
"""Per-client outbox [messages] (the SDK's default): about 1 s of the thinned graph."""
THINNED_NAMES = ("joint_states", "rod_load", "actuator_command", "clock")
"""Last name segments of the high-rate topics (sensor samples, commands, /clock)."""
SERVER_NAME = "slidercrank"

_OUTBOX_FULL = re.compile(r"outbox for client (\S+) full")


def is_high_rate(topic: str) -> bool:
    """Whether ``topic`` is thinned (one of :data:`THINNED_NAMES`, any namespace)."""
    return topic.rsplit("/", 1)[-1] in THINNED_NAMES


@dataclass(slots=True)
class _Topic:
    channel: Channel
    every: int
    offered: int = 0
    forwarded: int = 0


@dataclass(slots=True)
class _ClientState:
    channels: set[int] = field(default_factory=set)
    handed: int = 0


class _Listener:
    """The SDK's server listener: which client is subscribed to which channel."""

    def __init__(self, view: LiveView) -> None:
        self._view = view

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribe(client.id, channel.id, True)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._view._subscribe(client.id, channel.id, False)


class _OverflowLog(logging.Handler):
    """Takes the SDK's ``outbox for client ADDR full`` reports (forwarded to Python logging)."""

    def __init__(self, on_full: Callable[[str], None]) -> None:
        super().__init__(logging.INFO)
        self._on_full = on_full

    def emit(self, record: logging.LogRecord) -> None:
        match = _OUTBOX_FULL.search(record.getMessage())
        if match:
            self._on_full(match.group(1))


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
        logger.setLevel(logging.INFO)
        logger.addHandler(_OverflowLog(_on_outbox_full))
        import foxglove

        foxglove.set_log_level(logging.INFO)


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
    :param backlog: per-client outbox [messages]; the oldest data is dropped beyond it.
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
        self._clients: dict[int, _ClientState] = {}
        self._subscribers: dict[int, list[_ClientState]] = {}  # channel id -> its clients
        self._clients_seen = 0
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
                message_backlog_size=self.backlog,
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
        try:
            t.channel.log(data, log_time=int(time_ns))
        except Exception:  # a live view must never take the node down
            self.errors += 1
            return
        t.forwarded += 1
        subscribers = self._subscribers.get(t.channel.id())
        if subscribers:
            for client in subscribers:
                client.handed += 1

    def tee(self, push: Callable[..., None], topic: str) -> Callable[..., None]:
        """``push(stats, data, log_time, ...)`` that also offers ``data`` to this view."""
        offer = self.offer

        def both(stats: Any, data: bytes, log_time: int, *rest: Any) -> None:
            push(stats, data, log_time, *rest)
            offer(topic, data, log_time)

        return both

    # -- clients ---------------------------------------------------------------------------
    def _subscribe(self, client_id: int, channel_id: int, on: bool) -> None:
        with self._lock:
            client = self._clients.get(client_id)
            if client is None:
                if not on:
                    return
                client = self._clients[client_id] = _ClientState()
                self._clients_seen += 1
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
            self._subscribers[channel_id] = subs  # replaced whole: offer() reads it unlocked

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
        """Counters for diagnostics: totals, per topic, per client (frames handed)."""
        with self._lock:
            clients = {cid: c.handed for cid, c in self._clients.items()}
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
            "outbox_full_reports": self.outbox_full_reports,
            "outbox_full_clients": sorted(self.outbox_full_clients),
            "errors": self.errors,
            "handed": clients,
            "topics": topics,
        }

    def status_values(self) -> Iterable[tuple[str, str]]:
        """:meth:`stats` flattened to diagnostic key/values (``live/...``)."""
        s = self.stats()
        for key in ("url", "clients", "clients_seen", "offered", "forwarded", "errors"):
            yield f"live/{key}", str(s[key])
        yield "live/outbox_full_reports", str(s["outbox_full_reports"])
        yield "live/outbox_full_clients", " ".join(s["outbox_full_clients"])
        for cid, handed in s["handed"].items():
            yield f"live/client/{cid}/handed", str(handed)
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
            "live view: outbox per client, the oldest dropped beyond it", "messages", 1, 10_000_000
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
    if s["outbox_full_reports"]:
        level = DiagnosticStatus.WARN
        text = f"client(s) {' '.join(s['outbox_full_clients'])} did not keep up: frames dropped"
    else:
        level, text = DiagnosticStatus.OK, f"{s['clients']} client(s) on {s['url']}"
    return DiagnosticStatus(
        level=level,
        name=name,
        message=text,
        values=[KeyValue(key=k, value=v) for k, v in view.status_values()],
    )
