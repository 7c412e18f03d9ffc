"""Replay a logged flight to a ground station as if it were live.

The logged raw frames of one link's outgoing direction (``/mavlink/gcs/out/raw``
by default) are re-sent byte for byte at their logged times scaled by
``speed``. Between them the player keeps the vehicle alive to a GCS: a
heartbeat whenever none was sent for a second of wall time (also while
paused), PARAM_REQUEST_LIST / PARAM_REQUEST_READ answered from the
parameters in the log as they stood at the replay position, and MAVLink FTP
NAK'd as the live autopilot does (so MAVProxy asks for the parameter list at once).
With ``live`` (``--foxglove``) every topic of the log goes to Foxglove clients at
the same position (:mod:`fomav.replay.live`).
"""

from __future__ import annotations

import bisect
import socket
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import orjson
from pymavlink.dialects.v20 import common as mav

from fomav.errors import UserError
from fomav.gcs.server import ftp_nak
from fomav.log import topics as T
from fomav.log.reader import FomavLog
from fomav.log.writer import frame_msgid
from mavshared.address import AddressError, parse_hostport
from mavshared.codec import Decoder

if TYPE_CHECKING:
    from fomav.replay.live import LivePlayback

HEARTBEAT_EVERY = 1.5  # s of wall time without a heartbeat before one is synthesised
SPEED_RANGE = (0.1, 50.0)
_INT_TYPES = {
    mav.MAV_PARAM_TYPE_UINT8: "<B", mav.MAV_PARAM_TYPE_INT8: "<b",
    mav.MAV_PARAM_TYPE_UINT16: "<H", mav.MAV_PARAM_TYPE_INT16: "<h",
    mav.MAV_PARAM_TYPE_UINT32: "<I", mav.MAV_PARAM_TYPE_INT32: "<i",
}


def param_to_wire(value: float, mav_type: int) -> float:
    """PX4's byte-wise encoding: an integer parameter's bytes reinterpreted as a float32."""
    fmt = _INT_TYPES.get(mav_type)
    if fmt is None:
        return float(value)
    raw = struct.pack(fmt, int(value)).ljust(4, b"\x00")
    return struct.unpack("<f", raw)[0]


def param_from_wire(value: float, mav_type: int) -> float:
    """Inverse of :func:`param_to_wire`."""
    fmt = _INT_TYPES.get(mav_type)
    if fmt is None:
        return float(value)
    raw = struct.pack("<f", value)[: struct.calcsize(fmt)]
    return float(struct.unpack(fmt, raw)[0])


@dataclass
class ParamHistory:
    """Parameter values over log time: ``(t_ns, name, value, type)`` sorted by time."""

    changes: list[tuple[int, str, float, int]] = field(default_factory=list)

    def at(self, t_ns: int) -> dict[str, tuple[float, int]]:
        """name -> (value, MAV_PARAM_TYPE) as it stood at ``t_ns`` (first values if earlier)."""
        table: dict[str, tuple[float, int]] = {}
        for t, name, value, typ in self.changes:
            if t > t_ns and name in table:
                continue
            table[name] = (value, typ)
        return dict(sorted(table.items()))


@dataclass
class Stream:
    """What replay sends: frames with log times, the vehicle's ids, its parameters."""

    link: str
    times: list[int]
    frames: list[bytes]
    sysid: int
    compid: int
    params: ParamHistory
    start_unix_ns: int = 0

    @property
    def start_ns(self) -> int:
        return self.times[0]

    @property
    def end_ns(self) -> int:
        return self.times[-1]


def load_stream(log: FomavLog, link: str = "gcs") -> Stream:
    """The outgoing raw frames of ``link`` and the parameter history, from the log."""
    topic = T.raw_topic(link, "out")
    pairs: list[tuple[int, bytes]] = []
    params: list[tuple[int, str, float, int]] = []
    decoder = Decoder()
    for m in log.messages([topic, T.PARAMS]):
        obj = orjson.loads(m.data)
        if m.topic == T.PARAMS:
            params.append((m.t_ns, str(obj["name"]), float(obj["value"]), int(obj["type"])))
            continue
        frame = _b64(obj.get("frame", ""))
        if frame_msgid(frame) is None:
            continue
        pairs.append((m.t_ns, frame))
        if frame_msgid(frame) == mav.MAVLINK_MSG_ID_PARAM_VALUE:
            for pv in decoder.feed(frame):
                params.append((m.t_ns, pv.param_id, param_from_wire(pv.param_value, pv.param_type),
                               pv.param_type))
    if not pairs:
        hint = " (this log has no GCS link yet: try --link sim)" if link == "gcs" else ""
        raise UserError(f"{log.path}: no frames on {topic}{hint}")
    pairs.sort(key=lambda p: p[0])
    params.sort(key=lambda p: p[0])
    sysid, compid = _ids(pairs[0][1])
    start_unix = int(log.metadata.get(T.FOMAV_METADATA, {}).get("start_unix_ns", "0") or 0)
    return Stream(link, [p[0] for p in pairs], [p[1] for p in pairs], sysid, compid,
                  ParamHistory(params), start_unix)


def _b64(s: str) -> bytes:
    import base64
    import binascii

    try:
        return base64.b64decode(s, validate=True)
    except (binascii.Error, ValueError):
        return b""


def _ids(frame: bytes) -> tuple[int, int]:
    """(sysid, compid) from a MAVLink 2 or 1 frame header."""
    return (frame[5], frame[6]) if frame[0] == 0xFD else (frame[3], frame[4])


@dataclass
class ReplayStats:
    """What a replay did."""

    sent: int = 0
    heartbeats_synthesised: int = 0
    params_sent: int = 0
    loops: int = 0
    requests: dict[str, int] = field(default_factory=dict)


class Player:
    """Sends a :class:`Stream` to ``dest`` over ``sock`` with scaled timing.

    ``controls``: optional callable polled each cycle returning a command
    ('pause', 'seek:+5', 'quit' or None) — the terminal front end;
    ``status``: optional callable given (log clock s, end s, paused) to display.
    """

    def __init__(self, stream: Stream, sock: socket.socket, dest: tuple[str, int], *,
                 speed: float = 1.0, start_s: float = 0.0, loop: bool = False,
                 controls: Callable[[], str | None] | None = None,
                 status: Callable[[float, float, bool], None] | None = None,
                 live: LivePlayback | None = None) -> None:
        check_speed(speed)
        span = (stream.end_ns - stream.start_ns) / 1e9
        if not 0 <= start_s <= span:
            raise UserError(f"--start {start_s}: expected 0 to {span:.3f} s (the log's length)")
        self.s = stream
        self.sock = sock
        self.dest = dest
        self.speed = speed
        self.loop = loop
        self.controls = controls
        self.status = status
        self.stats = ReplayStats()
        self.live = live  # every topic to Foxglove at the replay's position (--foxglove)
        self._mav = mav.MAVLink(None, srcSystem=stream.sysid, srcComponent=stream.compid)
        self._decoder = Decoder()
        self._last_hb_frame = self._first_heartbeat()
        self._last_hb_wall = -1e9
        self._pos_ns = stream.start_ns + int(start_s * 1e9)
        self._paused = False

    @property
    def position_s(self) -> float:
        """Where the replay is in the log (log clock, s)."""
        return self._pos_ns / 1e9

    def _first_heartbeat(self) -> bytes | None:
        for f in self.s.frames:
            if frame_msgid(f) == mav.MAVLINK_MSG_ID_HEARTBEAT:
                return f
        return None

    # --- the loop ---------------------------------------------------------------------------

    def run(self) -> ReplayStats:
        """Play until the end (or forever with ``loop``, or until 'quit')."""
        s = self.s
        i = bisect.bisect_left(s.times, self._pos_ns)
        anchor_wall, anchor_log = time.monotonic(), self._pos_ns
        self._last_hb_wall = anchor_wall
        self._live_seek()
        while True:
            now = time.monotonic()
            cmd = self.controls() if self.controls else None
            if cmd == "quit":
                break
            if cmd == "pause":
                self._paused = not self._paused
                anchor_wall, anchor_log = now, self._pos_ns
            elif cmd and cmd.startswith("seek:"):
                self._pos_ns = min(max(s.start_ns, self._pos_ns + int(float(cmd[5:]) * 1e9)),
                                   s.end_ns)
                i = bisect.bisect_left(s.times, self._pos_ns)
                anchor_wall, anchor_log = now, self._pos_ns
                self._live_seek()
            if not self._paused:
                self._pos_ns = anchor_log + int((now - anchor_wall) * self.speed * 1e9)
                while i < len(s.times) and s.times[i] <= self._pos_ns:
                    self._send(s.frames[i], now)
                    i += 1
                if self.live is not None:
                    self.live.advance(self._pos_ns)
            self._keepalive(now)
            self._serve_requests()
            if self.status:
                self.status(min(self._pos_ns, s.end_ns) / 1e9, s.end_ns / 1e9, self._paused)
            if i >= len(s.times) and not self._paused:
                if not self.loop:
                    break
                self.stats.loops += 1
                i, self._pos_ns = 0, s.start_ns
                anchor_wall, anchor_log = time.monotonic(), s.start_ns
                self._live_seek()
                continue
            self._sleep_until_next(i, anchor_wall, anchor_log)
        return self.stats

    def _live_seek(self) -> None:
        if self.live is not None:
            self.live.seek(self._pos_ns)

    def _sleep_until_next(self, i: int, anchor_wall: float, anchor_log: int) -> None:
        """Sleep to the next frame's wall time, at most 20 ms (to poll keys and the GCS)."""
        if self._paused or i >= len(self.s.times):
            time.sleep(0.02)
            return
        due = anchor_wall + (self.s.times[i] - anchor_log) / 1e9 / self.speed
        delay = due - time.monotonic()
        if delay > 0:
            time.sleep(min(delay, 0.02))

    def _send(self, frame: bytes, now: float) -> None:
        self.sock.sendto(frame, self.dest)
        self.stats.sent += 1
        if frame_msgid(frame) == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self._last_hb_frame = frame
            self._last_hb_wall = now

    def _keepalive(self, now: float) -> None:
        if now - self._last_hb_wall < HEARTBEAT_EVERY or self._last_hb_frame is None:
            return
        hb = self._decoder.feed(self._last_hb_frame)
        if not hb:
            return
        h = hb[0]
        msg = mav.MAVLink_heartbeat_message(h.type, h.autopilot, h.base_mode, h.custom_mode,
                                            h.system_status, h.mavlink_version)
        self.sock.sendto(msg.pack(self._mav), self.dest)
        self._last_hb_wall = now
        self.stats.heartbeats_synthesised += 1

    # --- answering the GCS ----------------------------------------------------------------

    def _serve_requests(self) -> None:
        while True:
            try:
                data, addr = self.sock.recvfrom(4096)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable surfacing on Linux
                return
            for msg in self._decoder.feed(data):
                self._answer(msg)

    def _answer(self, msg: Any) -> None:
        name = msg.get_type()
        if name not in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "FILE_TRANSFER_PROTOCOL"):
            return
        if msg.target_system not in (0, self.s.sysid):
            return
        self.stats.requests[name] = self.stats.requests.get(name, 0) + 1
        if name == "FILE_TRANSFER_PROTOCOL":  # NAK'd as live: MAVProxy then asks for the list
            nak = ftp_nak(msg)
            if nak is not None:
                self.sock.sendto(nak.pack(self._mav), self.dest)
            return
        table = self.s.params.at(self._pos_ns)
        names = list(table)
        if name == "PARAM_REQUEST_LIST":
            for idx, pname in enumerate(names):
                self._param_value(pname, table[pname], idx, len(names))
            return
        if msg.param_index >= 0:
            if msg.param_index < len(names):
                pname = names[msg.param_index]
                self._param_value(pname, table[pname], msg.param_index, len(names))
        elif msg.param_id in table:
            self._param_value(msg.param_id, table[msg.param_id], names.index(msg.param_id),
                              len(names))

    def _param_value(self, name: str, vt: tuple[float, int], index: int, count: int) -> None:
        value, typ = vt
        msg = mav.MAVLink_param_value_message(name.encode(), param_to_wire(value, typ), typ,
                                              count, index)
        self.sock.sendto(msg.pack(self._mav), self.dest)
        self.stats.params_sent += 1


def check_speed(speed: float) -> None:
    """``--speed`` within :data:`SPEED_RANGE`, else a one-line UserError."""
    lo, hi = SPEED_RANGE
    if not lo <= speed <= hi:
        raise UserError(f"--speed {speed}: expected {lo} to {hi}")


def parse_udp_target(text: str) -> tuple[str, int]:
    """``udp:HOST:PORT`` (or ``HOST:PORT``, :mod:`mavshared.address`) -> (host, port 1..65535)."""
    try:
        host, port = parse_hostport(text.removeprefix("udp:"))
    except AddressError:
        port = 0
    if port == 0:
        raise UserError(f"--to {text!r}: expected udp:HOST:PORT with a port 1-65535")
    return host, port


def write_tlog(stream: Stream, path: str) -> int:
    """MAVProxy's .tlog: each frame preceded by its time as 8-byte big-endian µs.

    Times are the run's wall-clock start (metadata ``fomav.start_unix_ns``) plus
    the log time, so MAVExplorer and QGC show real dates. Returns frames written.
    """
    base_us = stream.start_unix_ns // 1000
    try:
        with open(path, "wb") as f:
            for t, frame in zip(stream.times, stream.frames, strict=True):
                f.write(struct.pack(">Q", base_us + t // 1000) + frame)
    except OSError as exc:
        raise UserError(f"--tlog {path}: cannot write ({exc.strerror})") from None
    return len(stream.frames)
