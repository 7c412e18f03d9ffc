"""A small Foxglove WebSocket client (the tests' and ``bench/bench_live.py``'s), on ``websockets``.

It speaks the protocol as Foxglove publishes it: the subprotocol in the
handshake, the server's ``serverInfo`` and ``advertise`` (JSON text), the
client's ``subscribe``/``unsubscribe``, and binary frames: opcode 1 message data
(uint32 subscription id, uint64 log time in ns, payload), opcode 2 time
(uint64 ns), little-endian. No Foxglove code is used.
"""

from __future__ import annotations

import json
import socket
import struct
import time
from collections import defaultdict
from dataclasses import dataclass, field
from typing import Any

from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

SUBPROTOCOL = "foxglove.sdk.v1"
OP_MESSAGE_DATA, OP_TIME = 1, 2
_DATA = struct.Struct("<BIQ")
_TIME = struct.Struct("<BQ")


@dataclass
class Received:
    """What the client saw: per topic ``(log time ns, payload bytes)`` in arrival order."""

    messages: dict[str, list[tuple[int, bytes]]] = field(default_factory=lambda: defaultdict(list))
    times: list[int] = field(default_factory=list)
    status: list[dict[str, Any]] = field(default_factory=list)


class FoxgloveClient:
    """One connection; :meth:`pump` reads frames, :meth:`subscribe` asks for topics."""

    def __init__(self, url: str, subprotocol: str = SUBPROTOCOL, timeout: float = 10.0):
        # entered as the context manager it is (websockets >= 17.1 warns otherwise)
        self.ws: ClientConnection = connect(url, subprotocols=[subprotocol],
                                            open_timeout=timeout, compression=None,
                                            max_size=None, ping_interval=None).__enter__()
        self.server_info: dict[str, Any] = {}
        self.channels: dict[int, dict[str, Any]] = {}  # channel id -> advertised channel
        self.by_topic: dict[str, dict[str, Any]] = {}
        self.subs: dict[int, str] = {}  # subscription id -> topic
        self.got = Received()
        self.closed = False

    @classmethod
    def wait_for(cls, url: str, timeout: float = 30.0, **kw: Any) -> FoxgloveClient:
        """Connect as soon as the server listens (it starts with the flight controller)."""
        end = time.monotonic() + timeout
        while True:
            try:
                return cls(url, **kw)
            except (OSError, TimeoutError):
                if time.monotonic() > end:
                    raise
                time.sleep(0.02)

    def pump(self, seconds: float) -> None:
        """Read and file every frame for ``seconds`` (or until the server closes)."""
        end = time.monotonic() + seconds
        while not self.closed:
            left = end - time.monotonic()
            if left <= 0:
                return
            try:
                frame = self.ws.recv(timeout=left)
            except TimeoutError:
                return
            except ConnectionClosed:
                self.closed = True
                return
            self._file(frame)

    def pump_until(self, done: Any, timeout: float) -> bool:
        """Pump until ``done(self)`` is true (True) or ``timeout`` passes (False)."""
        end = time.monotonic() + timeout
        while not done(self):
            if self.closed or time.monotonic() > end:
                return False
            self.pump(0.05)
        return True

    def _file(self, frame: str | bytes) -> None:
        if isinstance(frame, str):
            msg = json.loads(frame)
            op = msg.get("op")
            if op == "serverInfo":
                self.server_info = msg
            elif op == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["id"]] = ch
                    self.by_topic[ch["topic"]] = ch
            elif op == "unadvertise":
                for cid in msg["channelIds"]:
                    ch = self.channels.pop(cid, None)
                    if ch is not None:
                        self.by_topic.pop(ch["topic"], None)
            elif op == "status":
                self.got.status.append(msg)
            return
        if frame[0] == OP_MESSAGE_DATA:
            _, sub, t_ns = _DATA.unpack_from(frame)
            self.got.messages[self.subs[sub]].append((t_ns, bytes(frame[_DATA.size:])))
        elif frame[0] == OP_TIME:
            self.got.times.append(_TIME.unpack_from(frame)[1])

    def subscribe(self, topics: list[str]) -> None:
        """Subscribe to advertised ``topics`` (one subscription id each)."""
        subs = []
        for topic in topics:
            sid = len(self.subs) + 1
            self.subs[sid] = topic
            subs.append({"id": sid, "channelId": self.by_topic[topic]["id"]})
        self.send({"op": "subscribe", "subscriptions": subs})

    def send(self, obj: Any) -> None:
        self.ws.send(json.dumps(obj))

    def vanish(self) -> None:
        """Drop the TCP connection without a WebSocket close (a client killed mid-flight)."""
        sock = self.ws.socket
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # RST
        sock.close()
        self.closed = True

    def close(self) -> None:
        if not self.closed:
            self.ws.close()
            self.closed = True
