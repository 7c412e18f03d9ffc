"""The live view's front door: a TCP relay that counts what Foxglove clients send.

Why it exists: foxglove-sdk reports a duplicate subscribe (and the warning status
it answers with) only in a debug log record, emitted while it holds that client's
lock; handing the record to Python takes the GIL, which the writer's thread holds
while it waits for the same lock to send a message (measured: both threads stuck
for good). So the SDK listens on a loopback port of its own and :class:`Relay`
listens on the address the user gave: each connection is passed through byte for
byte, both ways, and only the client-to-server bytes are read on the way
(:class:`ClientReader`: the HTTP upgrade, then RFC 6455 frames, unmasked; the
``subscribe`` requests in its text messages are counted). The server-to-client
stream, the data, is copied in chunks of up to :data:`CHUNK` and never parsed.

The relay adds little buffering (256 KiB socket buffers on its side and one chunk
each way), so the SDK's bounded queues per client stay what bounds a slow client;
smaller (64 KiB) starved it: it needs the GIL between its system calls, and a busy
writer thread holds it, so a client subscribed to the layout's topics lost
messages it gets without the relay (docs/log.md, "Live view"). A client that
resets its connection gets its upstream reset too, a half-close is passed on as
one: the SDK sees what it would see without the relay. One thread, one
``selectors`` loop, for every connection; at most :data:`MAX_CONNECTIONS` at once
(more are reset at once and counted).
"""

from __future__ import annotations

import json
import selectors
import socket
import struct
import threading
import time
from typing import Any

CHUNK = 1 << 18  # bytes read at a time, and the most held per direction
SOCKET_BUFFER = 1 << 18  # SO_SNDBUF to the client, SO_RCVBUF from the SDK (the kernel doubles)
MAX_CONNECTIONS = 128
MAX_TEXT = 16 << 20  # the longest frame or text message read (tungstenite's frame limit)
MAX_HEAD = 64 << 10  # an HTTP request head longer than this: not a WebSocket client, not read
CLOSE_LINGER = 2.0  # s a connection the SDK closed waits for its client to close too
ACCEPT_PAUSE = 0.5  # s without accepting after accept() failed (out of descriptors)


def _valid_subscription(s: Any) -> bool:
    """The SDK's ``{"id": u32, "channelId": u64}`` (a message with any other entry is
    invalid as a whole: "Invalid message: ...")."""
    if not isinstance(s, dict):
        return False
    sid, cid = s.get("id"), s.get("channelId")
    return (type(sid) is int and 0 <= sid < 1 << 32
            and type(cid) is int and 0 <= cid < 1 << 64)


def _no_constant(name: str) -> Any:
    raise ValueError(name)  # NaN, Infinity: not JSON, the SDK refuses them


def _no_repeats(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        raise ValueError("a key twice")  # the SDK: "Invalid message: duplicate field"
    return obj


def subscribe_entries(text: bytes) -> int:
    """How many subscriptions a client's text message asks for: the entries of a
    well-formed ``subscribe`` op, else 0 (what the SDK reads as invalid asks for none).
    Read as the SDK reads it: JSON in UTF-8, escapes decoded, no key twice."""
    try:
        msg = json.loads(text.decode("utf-8"), parse_constant=_no_constant,
                         object_pairs_hook=_no_repeats)
    except ValueError:
        return 0
    if not isinstance(msg, dict) or msg.get("op") != "subscribe":
        return 0
    subs = msg.get("subscriptions")
    if not isinstance(subs, list) or not all(_valid_subscription(s) for s in subs):
        return 0
    return len(subs)


def unmask(payload: bytes | bytearray, key: bytes) -> bytes:
    """RFC 6455 section 5.3, as one big-integer XOR (C speed for any length)."""
    n = len(payload)
    if n == 0:
        return b""
    k = (key * (n // 4 + 1))[:n]
    return (int.from_bytes(payload, "little") ^ int.from_bytes(k, "little")).to_bytes(n, "little")


class ClientReader:
    """Reads a client's bytes as they come: the HTTP request head, then WebSocket frames.

    :meth:`feed` returns the subscriptions requested in the text messages completed by
    those bytes. What the SDK closes the connection for (an unmasked frame, reserved
    bits, a frame over 16 MiB, a close frame, a head that is not HTTP) ends the reading:
    the rest of that connection is passed on unread. Binary and control frames are
    skipped, not kept; a text message is kept until it is complete (up to
    :data:`MAX_TEXT`)."""

    def __init__(self) -> None:
        self.buf = bytearray()
        self.head = True  # still in the HTTP request head
        self.done = False  # nothing more is read on this connection
        self.skip = 0  # payload bytes of a skipped frame still to come
        self.text: list[bytes] | None = None  # the fragments of a text message, when in one

    def feed(self, data: bytes) -> int:
        if self.done:
            return 0
        if self.skip >= len(data):  # inside a skipped frame: nothing kept
            self.skip -= len(data)
            return 0
        self.buf += memoryview(data)[self.skip:]
        self.skip = 0
        if self.head:
            end = self.buf.find(b"\r\n\r\n")
            if end < 0:
                if len(self.buf) > MAX_HEAD:
                    self._stop()
                return 0
            del self.buf[:end + 4]
            self.head = False
        found, at = 0, 0
        while not self.done:
            step = self._frame(at)
            if step is None:
                break
            at, n = step
            found += n
        if not self.done:
            del self.buf[:at]  # once per feed: a burst of small frames costs one move
        return found

    def _stop(self) -> None:
        self.done = True
        self.buf = bytearray()
        self.text = None

    def _frame(self, at: int) -> tuple[int, int] | None:
        """The frame at ``at`` of the buffer: (where the next one starts, subscriptions it
        completes), or None (it is not all here yet)."""
        b, left = self.buf, len(self.buf) - at
        if left < 2:
            return None
        fin, rsv, op = b[at] & 0x80, b[at] & 0x70, b[at] & 0x0F
        masked, n, head = b[at + 1] & 0x80, b[at + 1] & 0x7F, 2
        if n == 126:
            if left < 4:
                return None
            n, head = struct.unpack_from(">H", b, at + 2)[0], 4
        elif n == 127:
            if left < 10:
                return None
            n, head = struct.unpack_from(">Q", b, at + 2)[0], 10
        if rsv or not masked or n > MAX_TEXT or op == 8:  # the SDK closes (op 8: a close)
            self._stop()
            return None
        head += 4  # the mask key
        if left < head:
            return None
        if not (op == 1 or (op == 0 and self.text is not None)):  # binary, ping, pong, ...
            if left >= head + n:
                return at + head + n, 0
            self.skip = head + n - left  # not kept: the rest of it is dropped as it comes
            return len(b), 0
        if left < head + n:
            return None
        payload = unmask(b[at + head:at + head + n], bytes(b[at + head - 4:at + head]))
        parts = [payload] if op == 1 else [*self.text, payload]  # type: ignore[misc]
        if sum(map(len, parts)) > MAX_TEXT:
            self._stop()
            return None
        self.text = None if fin else parts
        return at + head + n, subscribe_entries(b"".join(parts)) if fin else 0


def _reset(sock: socket.socket) -> None:
    """Close with a TCP reset (SO_LINGER 0): what a vanished peer does."""
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
    except OSError:
        pass
    sock.close()


class _Conn:
    """One client's connection and its upstream one to the SDK."""

    def __init__(self, client: socket.socket, upstream: socket.socket):
        self.c, self.u = client, upstream
        self.reader = ClientReader()
        self.up = bytearray()  # the client's bytes not yet sent to the SDK
        self.down = bytearray()  # the SDK's bytes not yet sent to the client
        self.c_eof = self.u_eof = False  # that side sent FIN
        self.u_shut = self.c_shut = False  # FIN passed on to it
        self.linger_until = 0.0  # the SDK closed: the client has until then to close
        self.masks = {client: 0, upstream: 0}


class Relay:
    """Listens on ``host:port`` and relays each connection to ``127.0.0.1:upstream_port``.

    :class:`OSError` if the address cannot be bound. Counts: :attr:`connections`
    (accepted), :attr:`subscribe_requests` (subscriptions asked for in well-formed
    ``subscribe`` ops), :attr:`over_limit` (connections closed at once, more than
    :data:`MAX_CONNECTIONS` being open)."""

    def __init__(self, host: str, port: int, upstream_port: int):
        self.upstream = ("127.0.0.1", upstream_port)
        self.listener = _listen(host, port)
        self.port: int = self.listener.getsockname()[1]
        self.connections = self.subscribe_requests = self.over_limit = 0
        self._sel = selectors.DefaultSelector()
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._sel.register(self._wake_r, selectors.EVENT_READ, None)
        self._sel.register(self.listener, selectors.EVENT_READ, self.listener)
        self._conns: set[_Conn] = set()
        self._accept_at = 0.0  # accepting paused until then (0: not paused)
        self._listening = True
        self._closing = False
        self._close_by = 0.0
        self.stalled = 0  # connections close() found the SDK's bytes not all passed on
        self._thread = threading.Thread(target=self._run, name="foxglove-relay", daemon=True)
        self._thread.start()

    # --- the caller's side -----------------------------------------------------------------

    def stop_listening(self) -> None:
        """No new connections (the open ones go on)."""
        self._listening = False
        self._wake()

    def close(self, wait: float = 0.0) -> int:
        """Stop: wait up to ``wait`` s for every connection to have passed on all the SDK
        sent and its end (the client's closing is not waited for), then reset those that
        have not (their client does not read). Returns how many were reset."""
        self._listening = False
        self._close_by = time.monotonic() + wait
        self._closing = True
        self._wake()
        self._thread.join()
        return self.stalled

    def _wake(self) -> None:
        try:
            self._wake_w.send(b"x")
        except OSError:
            pass

    # --- the loop ----------------------------------------------------------------------------

    def _run(self) -> None:
        try:
            while True:
                now = time.monotonic()
                if self._closing and (now >= self._close_by
                                      or all(c.c_shut for c in self._conns)):
                    break
                self._listen_or_not(now)
                for key, events in self._sel.select(self._timeout(now)):
                    if key.data is None:
                        self._drain_wake()
                    elif key.data is self.listener:
                        self._accept()
                    else:
                        self._io(key.data, key.fileobj, events)  # type: ignore[arg-type]
                self._expire(time.monotonic())
        finally:
            self.stalled = sum(not c.c_shut for c in self._conns)
            for conn in list(self._conns):
                self._end(conn, reset=not conn.c_shut)
            self._sel.close()
            for s in (self.listener, self._wake_r, self._wake_w):
                s.close()

    def _timeout(self, now: float) -> float | None:
        ends = [c.linger_until for c in self._conns if c.linger_until]
        if self._accept_at:
            ends.append(self._accept_at)
        if self._closing:
            ends.append(self._close_by)
        return max(0.0, min(ends) - now) if ends else None

    def _listen_or_not(self, now: float) -> None:
        registered = self.listener in self._sel.get_map()
        want = self._listening and not self._closing and (not self._accept_at
                                                          or now >= self._accept_at)
        if want and not registered:
            self._accept_at = 0.0
            self._sel.register(self.listener, selectors.EVENT_READ, self.listener)
        elif not want and registered:
            self._sel.unregister(self.listener)

    def _drain_wake(self) -> None:
        try:
            while self._wake_r.recv(4096):
                pass
        except OSError:
            pass

    def _expire(self, now: float) -> None:
        """Close (not reset: the kernel still delivers what it holds) the connections
        whose client has not closed in :data:`CLOSE_LINGER` after the SDK did."""
        for conn in [c for c in self._conns if c.linger_until and now >= c.linger_until]:
            self._end(conn, reset=False)

    def _accept(self) -> None:
        while True:
            try:
                client, _ = self.listener.accept()
            except BlockingIOError:
                return
            except OSError:  # out of descriptors, or the like: try again a little later
                self._accept_at = time.monotonic() + ACCEPT_PAUSE
                self._sel.unregister(self.listener)
                return
            if len(self._conns) >= MAX_CONNECTIONS:
                self.over_limit += 1
                _reset(client)
                continue
            self.connections += 1
            self._open(client)

    def _open(self, client: socket.socket) -> None:
        upstream = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            upstream.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, SOCKET_BUFFER)
            upstream.connect(self.upstream)  # loopback: at once
        except OSError:
            upstream.close()
            _reset(client)
            return
        for s in (client, upstream):
            s.setblocking(False)
            s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        client.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, SOCKET_BUFFER)
        conn = _Conn(client, upstream)
        self._conns.add(conn)
        self._update(conn)

    # --- one connection ------------------------------------------------------------------------

    def _io(self, conn: _Conn, sock: socket.socket, events: int) -> None:
        if conn not in self._conns:
            return
        try:
            if sock is conn.c:
                if events & selectors.EVENT_READ:
                    self._from_client(conn)
                if events & selectors.EVENT_WRITE:
                    self._flush(conn.c, conn.down)
            else:
                if events & selectors.EVENT_READ:
                    self._from_server(conn)
                if events & selectors.EVENT_WRITE:
                    self._flush(conn.u, conn.up)
            self._settle(conn)
        except OSError:  # a reset (either side), a broken pipe: the other side gets a reset
            self._end(conn, reset=True)

    def _from_client(self, conn: _Conn) -> None:
        data = conn.c.recv(CHUNK)
        if not data:
            conn.c_eof = True
            return
        if conn.u_eof:
            return  # the SDK closed: what the client says now goes nowhere
        try:
            self.subscribe_requests += conn.reader.feed(data)
        except Exception:  # noqa: BLE001 - never the relay's end: this one is not read on
            conn.reader.done = True
        conn.up += data
        self._flush(conn.u, conn.up)

    def _from_server(self, conn: _Conn) -> None:
        data = conn.u.recv(CHUNK)
        if not data:
            conn.u_eof = True
            conn.up.clear()  # never sent: the SDK would answer it with a reset
            return
        conn.down += data
        self._flush(conn.c, conn.down)

    @staticmethod
    def _flush(sock: socket.socket, buf: bytearray) -> None:
        while buf:
            try:
                n = sock.send(buf)
            except BlockingIOError:
                return
            del buf[:n]

    def _settle(self, conn: _Conn) -> None:
        """Pass a finished direction's FIN on; end the connection when both are done."""
        if conn.c_eof and not conn.up and not conn.u_shut and not conn.u_eof:
            conn.u.shutdown(socket.SHUT_WR)
            conn.u_shut = True
        if conn.u_eof and not conn.down and not conn.c_shut:
            conn.c.shutdown(socket.SHUT_WR)
            conn.c_shut = True
            conn.linger_until = time.monotonic() + CLOSE_LINGER
        if conn.c_shut and conn.c_eof:
            self._end(conn, reset=False)
            return
        self._update(conn)

    def _update(self, conn: _Conn) -> None:
        """Each socket's events: read while there is room to hold what comes, write while
        something waits to be sent."""
        rd, wr = selectors.EVENT_READ, selectors.EVENT_WRITE
        want = {conn.c: (rd if not conn.c_eof and len(conn.up) < CHUNK else 0)
                | (wr if conn.down else 0),
                conn.u: (rd if not conn.u_eof and len(conn.down) < CHUNK else 0)
                | (wr if conn.up else 0)}
        for sock, mask in want.items():
            old = conn.masks[sock]
            if mask == old:
                continue
            if not old:
                self._sel.register(sock, mask, conn)
            elif not mask:
                self._sel.unregister(sock)
            else:
                self._sel.modify(sock, mask, conn)
            conn.masks[sock] = mask

    def _end(self, conn: _Conn, reset: bool) -> None:
        self._conns.discard(conn)
        for sock in (conn.c, conn.u):
            if conn.masks[sock]:
                self._sel.unregister(sock)
                conn.masks[sock] = 0
            if reset:
                _reset(sock)
            else:
                sock.close()


def _listen(host: str, port: int) -> socket.socket:
    """A listening socket on ``host:port``, each address of ``host`` tried in turn (as the
    SDK's own bind does); the last :class:`OSError` if none binds."""
    error: OSError = OSError(f"no address for {host!r}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except socket.gaierror as exc:
        raise OSError(exc.strerror) from None
    for family, kind, proto, _, address in infos:
        sock = socket.socket(family, kind, proto)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            sock.bind(address)
            sock.listen(1024)  # tokio's backlog
        except OSError as exc:
            sock.close()
            error = exc
            continue
        sock.setblocking(False)
        return sock
    raise error
