"""A bare WebSocket client of the Foxglove protocol for the live-view tests (stdlib only).

It can do what a real viewer never should: subscribe and then stop reading, with a small
receive buffer, so that the server's per-client outbox fills (the stalled client). The full
client (decoding, both subprotocol names) is the node one in ``tests/live_client``.
"""

from __future__ import annotations

import base64
import json
import os
import socket
import struct
import time
from typing import Any

SUBPROTOCOL = "foxglove.sdk.v1"


class RawClient:
    """One connection: handshake, JSON control messages, frames; nothing runs in the background."""

    def __init__(self, port: int, host: str = "127.0.0.1", rcvbuf: int | None = None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf is not None:  # before connect: it sets the window offered to the server
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(30.0)
        self.sock.connect((host, port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (
                f"GET / HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n"
                f"Sec-WebSocket-Protocol: {SUBPROTOCOL}\r\n\r\n"
            ).encode()
        )
        self._buf = b""
        while b"\r\n\r\n" not in self._buf:
            self._recv()
        head, self._buf = self._buf.split(b"\r\n\r\n", 1)
        self.response = head.decode()
        if " 101 " not in self.response.splitlines()[0]:
            raise ConnectionError(f"no WebSocket upgrade: {self.response}")
        self.channels: dict[str, dict[str, Any]] = {}  # topic -> advertised channel
        self.binary_frames = 0

    def _recv(self) -> None:
        chunk = self.sock.recv(65536)
        if not chunk:
            raise ConnectionError("the server closed the connection")
        self._buf += chunk

    def _need(self, n: int) -> None:
        while len(self._buf) < n:
            self._recv()

    def frame(self) -> tuple[int, bytes]:
        """The next frame: (opcode, payload)."""
        self._need(2)
        n, off = self._buf[1] & 0x7F, 2
        if n == 126:
            self._need(4)
            n, off = struct.unpack(">H", self._buf[2:4])[0], 4
        elif n == 127:
            self._need(10)
            n, off = struct.unpack(">Q", self._buf[2:10])[0], 10
        self._need(off + n)
        op, payload = self._buf[0] & 0x0F, self._buf[off : off + n]
        self._buf = self._buf[off + n :]
        return op, payload

    def read_until_advertised(self, topics: set[str], timeout: float) -> None:
        """Read control messages until every topic in ``topics`` has been advertised."""
        deadline = time.monotonic() + timeout
        while not topics <= set(self.channels):
            if time.monotonic() > deadline:
                raise AssertionError(
                    f"not advertised within {timeout} s: {topics - set(self.channels)}"
                )
            op, payload = self.frame()
            if op == 1:
                msg = json.loads(payload)
                if msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        self.channels[ch["topic"]] = ch
            elif op == 2:
                self.binary_frames += 1

    def send_json(self, obj: dict[str, Any]) -> None:
        data, mask = json.dumps(obj).encode(), os.urandom(4)
        n = len(data)
        head = bytes([0x81]) + (
            bytes([0x80 | n]) if n < 126 else bytes([0x80 | 126]) + struct.pack(">H", n)
        )
        self.sock.sendall(head + mask + bytes(b ^ mask[i % 4] for i, b in enumerate(data)))

    def subscribe(self, topics: list[str]) -> None:
        subs = [{"id": i, "channelId": self.channels[t]["id"]} for i, t in enumerate(topics)]
        self._subscriptions = {t: i for i, t in enumerate(topics)}
        self.send_json({"op": "subscribe", "subscriptions": subs})

    def subscription_of(self, topic: str) -> int:
        """The subscription id this client gave ``topic`` (message data frames carry it)."""
        return self._subscriptions[topic]

    def vanish(self) -> None:
        """Close abruptly (RST, no WebSocket close): a viewer whose machine went away."""
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        self.sock.close()
