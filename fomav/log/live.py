"""The live view: the flight log's topics served to Foxglove over its WebSocket protocol.

:class:`LiveServer` is foxglove-sdk's WebSocket server (``foxglove.start_server``)
in this process, on its own :class:`foxglove.Context`. :class:`LiveWriter` stands
where :class:`fomav.log.mcapio.McapWriter` stands in :class:`fomav.log.FlightLog`:
every schema, channel and message goes to the MCAP file (when there is one) and
the same channel, with the same topic, schema name, JSON schema and JSON bytes,
is advertised to Foxglove clients; a message is handed to the server only while
some client subscribes to its channel (the SDK's ``has_sinks``, ~25 ns). So one
Foxglove layout serves the file and the live view.

The FC runs this in its log writer process (:mod:`fomav.fc.logpipe`), never on
the control loop's thread: a slow or vanished client costs the writer at most
the SDK's bounded per-client queue (1024 messages; full, it drops the client).

Time: the server has the ``time`` capability and broadcasts the sim clock with
each new message time, so Foxglove's timeline and plots run on the log's clock
(a lockstep flight faster than real time plots as it does from the file).

Clients speak the subprotocol the SDK accepts (``foxglove.sdk.v1``; the SDK
refuses ``foxglove.websocket.v1``-only clients at the handshake). What clients
do that the SDK reports (refused handshakes, invalid messages, unknown
channels, slow clients dropped) is counted in :attr:`LiveServer.counts` from the
SDK's log records; ``docs/log.md`` ("Live view") has the whole story.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

from fomav.errors import UserError
from mavshared.address import format_hostport

if TYPE_CHECKING:
    from fomav.log.mcapio import McapWriter

SUBPROTOCOL = "foxglove.sdk.v1"  # the WebSocket subprotocol foxglove-sdk 0.30 speaks
SERVER_NAME = "fomav"
STOP_LINGER = 0.3  # s the server keeps serving at the end while a client subscribes
STOP_TIMEOUT = 1.0  # s for the SDK's stop, which waits for every client (a stalled one too)

# SDK log records (logger "foxglove.*") by what a client did, WARNING and above only: with the
# logger at DEBUG (where the SDK reports the warning status each duplicate subscribe gets), a
# duplicate-subscribe flood while messages flowed hung the writer for good (measured; at
# WARNING, 3000 unknown-channel or subscribe/unsubscribe requests did not).
_KINDS = (("refused", re.compile(r"handshake failed")),  # no (or a wrong) subprotocol, not HTTP
          ("unknown_channel", re.compile(r"unknown channel", re.I)),
          ("invalid", re.compile(r"Invalid message")),  # a well-framed message it cannot read
          ("vanished", re.compile(r"reset without closing handshake|reset by peer|Broken pipe")),
          ("slow_dropped", re.compile(r"outbox for client .*full|backlog|dropped", re.I)),
          ("bad_frames", re.compile(r"Error receiving from client")))  # closed: RFC 6455
COUNT_KEYS = ("subscriptions", "unsubscriptions", "refused", "invalid", "unknown_channel",
              "bad_frames", "vanished", "slow_dropped", "other", "stalled_at_exit")


class _Counter(logging.Handler):
    """Counts the SDK's log records by kind (and keeps them off the terminal)."""

    def __init__(self, counts: dict[str, int]):
        super().__init__(logging.WARNING)
        self.counts = counts
        self.last = ""

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        self.last = text
        for kind, pattern in _KINDS:
            if pattern.search(text):
                self.counts[kind] += 1
                return
        self.counts["other"] += 1


class LiveServer:
    """foxglove-sdk's WebSocket server on ``host:port`` (port 0: any free one).

    A port that cannot be bound, or foxglove-sdk missing, is a :class:`UserError`
    naming ``option``. It is its own ``ServerListener`` only to count subscriptions:
    whether a channel has a subscriber is the SDK's to say (``has_sinks``)."""

    def __init__(self, host: str, port: int, option: str = "--foxglove"):
        try:
            import foxglove
            from foxglove.websocket import Capability
        except ImportError:
            raise UserError(f"{option}: the live view needs foxglove-sdk "
                            "(pip install foxglove-sdk)") from None
        self._foxglove = foxglove
        self.counts = dict.fromkeys(COUNT_KEYS, 0)
        self._counter = _Counter(self.counts)
        sdk_log = logging.getLogger("foxglove")
        sdk_log.addHandler(self._counter)
        sdk_log.setLevel(logging.WARNING)  # never lower: see _KINDS; below, no Python call
        sdk_log.propagate = False
        self.context = foxglove.Context()
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME, host=host, port=port, capabilities=[Capability.Time],
                server_listener=self, context=self.context)
        except RuntimeError as exc:
            sdk_log.removeHandler(self._counter)
            raise UserError(f"{option} {format_hostport(host, port)}: "
                            f"{_bind_reason(str(exc))}") from None
        self.host = host
        self.port: int = self._server.port
        self._time_ns = -1

    @property
    def url(self) -> str:
        return f"ws://{format_hostport(self.host, self.port)}"

    def channel(self, topic: str, message_encoding: str, schema_name: str,
                schema_encoding: str, schema: bytes) -> Any:
        """A ``foxglove.Channel`` (advertised to clients now and to every later one)."""
        fg = self._foxglove
        return fg.Channel(topic, message_encoding=message_encoding, context=self.context,
                          schema=fg.Schema(name=schema_name, encoding=schema_encoding,
                                           data=schema))

    def time(self, t_ns: int) -> None:
        """Broadcast the log clock if it moved on (called with a message that is sent)."""
        if t_ns > self._time_ns:
            self._time_ns = t_ns
            self._server.broadcast_time(t_ns)

    def rewind(self) -> None:
        """The clock may go back (replay seeks and loops)."""
        self._time_ns = -1

    # --- foxglove.websocket.ServerListener ----------------------------------------------------

    def on_subscribe(self, _client: Any, _channel: Any) -> None:
        self.counts["subscriptions"] += 1

    def on_unsubscribe(self, _client: Any, _channel: Any) -> None:
        """Also called for each subscription of a client that disconnects."""
        self.counts["unsubscriptions"] += 1

    # --- the end --------------------------------------------------------------------------------

    def report(self) -> str:
        """One line: what clients did (for the terminal at exit)."""
        c = self.counts
        bad = ", ".join(f"{c[k]} {k.replace('_', ' ')}" for k in COUNT_KEYS[2:] if c[k])
        return (f"live view {self.url}: {c['subscriptions']} subscriptions"
                + (f"; dropped or answered: {bad}" if bad else ""))

    def stop(self, linger: float = 0.0) -> None:
        """Stop serving; ``linger`` s first, for the server to send what it queued (the SDK
        drops its queues when it stops). The SDK's stop closes each connection politely and
        waits for a client that stopped reading forever (measured): it gets
        :data:`STOP_TIMEOUT` on a thread, then the process goes on (and exits)."""
        if linger > 0:
            time.sleep(linger)
        th = threading.Thread(target=self._server.stop, name="foxglove-stop", daemon=True)
        th.start()
        th.join(STOP_TIMEOUT)
        if th.is_alive():
            self.counts["stalled_at_exit"] += 1
        logging.getLogger("foxglove").removeHandler(self._counter)


def _bind_reason(text: str) -> str:
    """The SDK's bind error in a few words (``Failed to bind port: Address already in use``)."""
    m = re.search(r"Failed to bind port: ([^(]+)", text)
    return m.group(1).strip().lower() if m else text.removeprefix("FoxgloveError: ")


class LiveWriter:
    """:class:`~fomav.log.mcapio.McapWriter`'s interface in front of a :class:`LiveServer`.

    ``mcap``: the file's writer, or None (``--no-log``: live only). Ids are the
    file's (or counted here without a file). :meth:`wanted` says whether a channel's
    messages go anywhere (``FlightLog`` skips building the others without a file).
    """

    def __init__(self, server: LiveServer, mcap: McapWriter | None = None):
        self.server = server
        self.mcap = mcap
        self._schemas: dict[int, tuple[str, str, bytes]] = {}
        self._live: dict[int, tuple[Any, Any]] = {}  # channel id -> (has_sinks, log)
        self._next_id = 1
        self._closed = False

    def _id(self) -> int:
        self._next_id += 1
        return self._next_id - 1

    def add_schema(self, name: str, encoding: str, data: bytes) -> int:
        sid = self.mcap.add_schema(name, encoding, data) if self.mcap else self._id()
        self._schemas[sid] = (name, encoding, data)
        return sid

    def add_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        cid = (self.mcap.add_channel(topic, message_encoding, schema_id) if self.mcap
               else self._id())
        name, encoding, data = self._schemas[schema_id]
        base = self.server.channel(topic, message_encoding, name, encoding, data).base
        self._live[cid] = (base.has_sinks, base.log)  # Channel.log without its type checks
        return cid

    def wanted(self, channel_id: int) -> bool:
        """Whether a message on ``channel_id`` would be written or sent now."""
        return self.mcap is not None or self._live[channel_id][0]()

    def add_message(self, channel_id: int, t_ns: int, data: bytes) -> None:
        if self.mcap is not None:
            self.mcap.add_message(channel_id, t_ns, data)
        has_sinks, log = self._live[channel_id]
        if has_sinks():
            self.server.time(t_ns)
            log(data, t_ns)

    def add_messages(self, channel_id: int, t_ns: int, datas: Sequence[bytes]) -> None:
        if self.mcap is not None:
            self.mcap.add_messages(channel_id, t_ns, datas)
        has_sinks, log = self._live[channel_id]
        if has_sinks():
            self.server.time(t_ns)
            for data in datas:
                log(data, t_ns)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        if self.mcap is not None:
            self.mcap.add_metadata(name, data)

    def flush(self) -> None:
        if self.mcap is not None:
            self.mcap.flush()

    def close(self) -> None:
        """Stop the server, then finish the file (with the clients' counts as metadata
        ``live``)."""
        if self._closed:
            return
        self._closed = True
        subscribed = any(has_sinks() for has_sinks, _ in self._live.values())
        self.server.stop(linger=STOP_LINGER if subscribed else 0.0)
        if self.mcap is not None:
            self.mcap.add_metadata("live", {"url": self.server.url,
                                            **{k: str(v) for k, v in self.server.counts.items()}})
            self.mcap.close()
