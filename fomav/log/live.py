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

Clients reach the SDK through :class:`fomav.log.liverelay.Relay`, which listens on
the address given and passes each connection through unchanged; the SDK listens
on a loopback port of its own. The relay exists to count what the SDK cannot
report safely (why: :mod:`fomav.log.liverelay`).

Time: the server has the ``time`` capability and broadcasts the sim clock with
each new message time, so Foxglove's timeline and plots run on the log's clock
(a lockstep flight faster than real time plots as it does from the file).

Clients speak the subprotocol the SDK accepts (``foxglove.sdk.v1``; the SDK
refuses ``foxglove.websocket.v1``-only clients at the handshake). What clients
do is counted in :attr:`LiveServer.counts` (:data:`COUNT_KEYS`): connections and
subscribe requests by the relay; clients, refused handshakes, invalid messages,
unknown channels, bad frames, vanished and slow clients from the SDK's log
records; subscriptions from its listener callbacks; duplicate subscribes as the
requests it neither took nor refused. ``docs/log.md`` ("Live view") has the
whole story.
"""

from __future__ import annotations

import logging
import re
import threading
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

from fomav.errors import UserError
from fomav.log.chunk import raw_json
from fomav.log.liverelay import Relay
from mavshared.address import format_hostport

if TYPE_CHECKING:
    from fomav.log.mcapio import McapWriter

SUBPROTOCOL = "foxglove.sdk.v1"  # the WebSocket subprotocol foxglove-sdk 0.30 speaks
SERVER_NAME = "fomav"
STOP_LINGER = 0.3  # s the server keeps serving at the end while a client subscribes
STOP_TIMEOUT = 1.0  # s for the SDK's stop, which waits for every client (a stalled one too)
STOP_GRACE = 0.5  # s the relay then gives its connections to finish closing

# SDK log records (logger "foxglove.*") by what a client did, at WARNING and above; the
# records of a client's coming and going (INFO, below) are read by _Counter.client_event.
# None below INFO leaves the SDK (_info_and_above): its debug records of a client's doings
# are emitted while it holds that client's lock, and one taken to Python (for the GIL)
# while the writer's thread waits for that lock, holding the GIL, hangs both for good
# (measured: a duplicate-subscribe flood while messages flowed). The relay counts those.
_KINDS = (("refused", re.compile(r"handshake failed")),  # no (or a wrong) subprotocol, not HTTP
          ("unknown_channel", re.compile(r"subscribe to unknown channel")),
          ("invalid", re.compile(r"Invalid message|message for unknown channel")),
          ("vanished", re.compile(r"reset without closing handshake|reset by peer|Broken pipe")),
          ("bad_frames", re.compile(r"Error receiving from client")))  # closed: RFC 6455
_ONCE = {"vanished", "bad_frames"}  # once per connection (each failed send says it again)
_CLIENT = re.compile(r"client (\S+): ")  # the address in "... from client ADDR: ..."
_REGISTERED = re.compile(r"^Registered client (\S+)")  # foxglove.websocket.server, INFO
_UNREGISTERED = re.compile(r"^Unregistered client (\S+)")  # ... its connection ended
_CLOSED = re.compile(r"^Connection closed by client (\S+)")  # ...connected_client.poller, INFO
_INFO_LOGGERS = ("foxglove.websocket.server", "foxglove.websocket.connected_client.poller")
COUNT_KEYS = ("connections", "clients", "subscriptions", "unsubscriptions",
              "subscribe_requests", "refused", "invalid", "unknown_channel",
              "duplicate_subscribes", "bad_frames", "vanished", "slow_dropped", "over_limit",
              "other", "stalled_at_exit")
_SHOWN = COUNT_KEYS[5:]  # the report's "dropped or answered" part


class _Counter(logging.Handler):
    """Counts the SDK's log records by kind (and keeps them off the terminal).

    A client whose connection ends without the SDK having seen the client close it
    (``Unregistered client`` with no ``Connection closed by client`` before), while the
    server is not stopping, was shut down by the SDK, and the SDK shuts a client down
    for one reason only: its queue to that client was full (``slow_dropped``)."""

    def __init__(self, counts: dict[str, int]):
        super().__init__(logging.INFO)
        self.counts = counts
        self.last = ""
        self.stopping = False
        self._open: dict[str, bool] = {}  # a registered client's address -> it closed
        self._said: set[tuple[str, str]] = set()  # (kind, address) counted (_ONCE)

    def emit(self, record: logging.LogRecord) -> None:
        text = record.getMessage()
        if record.levelno < logging.WARNING:
            self.client_event(text)
            return
        self.last = text
        for kind, pattern in _KINDS:
            if pattern.search(text):
                if kind in _ONCE and (m := _CLIENT.search(text)):
                    if (kind, m[1]) in self._said:
                        return
                    self._said.add((kind, m[1]))
                self.counts[kind] += 1
                return
        self.counts["other"] += 1

    def client_event(self, text: str) -> None:
        if m := _REGISTERED.match(text):
            self._open[m[1]] = False
            self.counts["clients"] += 1
        elif (m := _CLOSED.match(text)) and m[1] in self._open:
            self._open[m[1]] = True
        elif m := _UNREGISTERED.match(text):
            self._said -= {(kind, m[1]) for kind in _ONCE}  # the address may come again
            closed = self._open.pop(m[1], True)
            if not closed and not self.stopping:
                self.counts["slow_dropped"] += 1


class LiveServer:
    """foxglove-sdk's WebSocket server, reached on ``host:port`` (port 0: any free one)
    through a :class:`~fomav.log.liverelay.Relay` (the SDK itself listens on a loopback
    port of its own: :attr:`sdk_port`).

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
        _info_and_above(foxglove)
        sdk_log = logging.getLogger("foxglove")
        sdk_log.addHandler(self._counter)
        sdk_log.setLevel(logging.WARNING)
        for name in _INFO_LOGGERS:  # before the SDK's first record: it caches the level
            logging.getLogger(name).setLevel(logging.INFO)
        sdk_log.propagate = False
        self.context = foxglove.Context()
        where = f"{option} {format_hostport(host, port)}"
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME, host="127.0.0.1", port=0, capabilities=[Capability.Time],
                server_listener=self, context=self.context)
        except RuntimeError as exc:
            sdk_log.removeHandler(self._counter)
            raise UserError(f"{where}: {_bind_reason(str(exc))}") from None
        self.sdk_port: int = self._server.port
        try:
            self._relay = Relay(host, port, self.sdk_port)
        except OSError as exc:
            self._server.stop()
            sdk_log.removeHandler(self._counter)
            raise UserError(f"{where}: {(exc.strerror or str(exc)).lower()}") from None
        self.host = host
        self.port: int = self._relay.port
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
        bad = ", ".join(f"{c[k]} {k.replace('_', ' ')}" for k in _SHOWN if c[k])
        return (f"live view {self.url}: {c['connections']} connections, {c['clients']} "
                f"clients, {c['subscriptions']} subscriptions of {c['subscribe_requests']} "
                "asked for" + (f"; dropped or answered: {bad}" if bad else ""))

    def stop(self, linger: float = 0.0) -> None:
        """Stop serving; ``linger`` s first, for the server to send what it queued (the SDK
        drops its queues when it stops). The SDK's stop closes each connection politely and
        waits for a client that stopped reading forever (measured): it gets
        :data:`STOP_TIMEOUT` on a thread; then the relay resets the connections still open
        (counted ``stalled_at_exit``), which ends the SDK's wait too."""
        if linger > 0:
            time.sleep(linger)
        self._counter.stopping = True  # from now on the SDK ends connections itself
        self._relay.stop_listening()
        th = threading.Thread(target=self._server.stop, name="foxglove-stop", daemon=True)
        th.start()
        th.join(STOP_TIMEOUT)
        stopped = not th.is_alive()
        self.counts["stalled_at_exit"] += self._relay.close(STOP_GRACE if stopped else 0.0)
        th.join(STOP_TIMEOUT)
        logging.getLogger("foxglove").removeHandler(self._counter)
        r, c = self._relay, self.counts
        c["connections"] += r.connections
        c["over_limit"] += r.over_limit
        c["subscribe_requests"] += r.subscribe_requests
        # asked for, and neither taken nor refused as unknown: the SDK answered each with a
        # warning ("already subscribed") or an error ("Subscription ID was already used")
        c["duplicate_subscribes"] = max(0, c["subscribe_requests"] - c["subscriptions"]
                                        - c["unknown_channel"])


def _info_and_above(foxglove: Any) -> None:
    """Keep the SDK's records below INFO in Rust, whatever Python's logging says: its
    ``set_log_level`` sets the maximum level of Rust's ``log`` crate, which its log
    macros check before calling the Python bridge (pyo3-log). It also runs
    ``logging.basicConfig`` (a root handler on stderr, the root at INFO): undone."""
    root = logging.getLogger()
    level, handlers = root.level, list(root.handlers)
    foxglove.set_log_level(logging.INFO)
    root.setLevel(level)
    for handler in [h for h in root.handlers if h not in handlers]:
        root.removeHandler(handler)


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
        self._send(channel_id, t_ns, (data,))

    def add_messages(self, channel_id: int, t_ns: int, datas: Sequence[bytes]) -> None:
        if self.mcap is not None:
            self.mcap.add_messages(channel_id, t_ns, datas)
        self._send(channel_id, t_ns, datas)

    def add_raw(self, channel_id: int, t_ns: int, frames: list[bytes]) -> None:
        """Raw frames: the file's messages built by the chunk, the clients' here."""
        if self.mcap is not None:
            self.mcap.add_raw(channel_id, t_ns, frames)
        self._send(channel_id, t_ns, frames, raw_json)

    def _send(self, channel_id: int, t_ns: int, datas: Sequence[bytes],
              encode: Callable[[bytes], bytes] | None = None) -> None:
        """``datas`` (each ``encode``-d first, if given) to the channel's live clients, if
        it has any."""
        has_sinks, log = self._live[channel_id]
        if has_sinks():
            self.server.time(t_ns)
            for data in datas:
                log(encode(data) if encode is not None else data, t_ns)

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
