"""A MAVLink endpoint for ground stations or offboard programs: UDP, several clients.

As PX4 SITL does, the autopilot binds its own port and sends to a configured
target (QGroundControl and MAVProxy listen on UDP 14550, MAVSDK on 14540),
and it also answers every address that talks to it: each sender becomes a
peer that receives telemetry until it is silent for :data:`PEER_TIMEOUT`.

Receiving is bounded: :meth:`MavEndpoint.poll` reads at most ``limit``
datagrams per call, so a flood of commands costs the control loop a fixed,
small amount of time per step and the rest waits in the socket buffer (or is
dropped by the kernel when that fills). Each peer has its own pymavlink
parser (sequence numbers and signing state are per stream); anything that
does not parse is counted in :attr:`MavEndpoint.stats` and dropped.

Signing (MAVLink 2, https://mavlink.io/en/guide/message_signing.html): with a
key, every outgoing frame is signed and incoming frames without a valid
signature are dropped (counted as ``unsigned``/``bad_signature``). The key
file holds 64 hex digits (the 32-byte key) or a passphrase, whose SHA-256 is
the key, as MAVProxy's ``signing setup PASSPHRASE`` derives it.

Link faults (a scenario's ``link: gcs`` entries, :mod:`mavshared.linkfaults`):
with a :class:`~mavshared.linkfaults.LinkFaultModel`, every datagram sent
(``out``, per destination) and every one received (``in``) is lost, delayed,
held back or duplicated as the entries say, in wall-clock seconds, inside
windows on the FC's simulated clock (``clock``). Delayed datagrams wait in a
queue that :meth:`MavEndpoint.poll` flushes, so they leave or are handled at
the first poll after their time: the GCS server polls once per control step,
so at most one step late (2 ms at 500 Hz in real time). The log tap sees
what the FC sent and what it handled.
"""

from __future__ import annotations

import hashlib
import re
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.errors import UserError
from fomav.link.udp import MAX_DATAGRAM, Address, open_udp
from mavshared.linkfaults import LinkFaultModel, RealtimeLink

PEER_TIMEOUT = 10.0  # s (wall) of silence before a peer stops getting telemetry
SIGNING_EPOCH = 1420070400  # 2015-01-01 UTC, the signing timestamp origin
AUTOPILOT = (1, mav.MAV_COMP_ID_AUTOPILOT1)


def load_key(path: str | Path) -> bytes:
    """A signing key from a file: 64 hex digits, else the SHA-256 of the passphrase in it."""
    src = Path(path)
    try:
        text = src.read_text().strip()
    except FileNotFoundError:
        raise UserError(f"{src}: signing key file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{src}: cannot read the signing key file ({exc})") from None
    if not text:
        raise UserError(f"{src}: signing key file is empty (expected 64 hex digits or a "
                        "passphrase)")
    if re.fullmatch(r"[0-9a-fA-F]{64}", text):
        return bytes.fromhex(text)
    return hashlib.sha256(text.encode()).digest()


def signing_timestamp() -> int:
    """Now in 10 µs units since 2015-01-01 (the signing clock)."""
    return int((time.time() - SIGNING_EPOCH) * 1e5)


class _Peer:
    __slots__ = ("parser", "seen", "sysid", "compid")

    def __init__(self, parser: mav.MAVLink, seen: float):
        self.parser, self.seen = parser, seen
        self.sysid = self.compid = 0


class MavEndpoint:
    """One UDP link: bound socket, default target, learned peers, optional signing."""

    def __init__(self, name: str, bind: Address, target: Address | None,
                 key: bytes | None = None, link_id: int = 0,
                 faults: LinkFaultModel | None = None,
                 clock: Callable[[], float] | None = None):
        self.name = name
        self.sock = open_udp(bind, f"--{name}-bind")
        self.target = (socket.gethostbyname(target[0]), target[1]) if target else None
        self.key = key
        self.link_id = link_id
        self.peers: dict[Address, _Peer] = {}
        self.encoder = self._parser()
        # log hook: tap("in" | "out", datagram bytes), e.g. FcLog.mavlink(link.name, ...)
        self.tap: Callable[[str, bytes], None] | None = None
        self.stats = {"datagrams": 0, "messages": 0, "bad_data": 0, "unsigned": 0,
                      "sent": 0, "send_errors": 0}
        # link faults: the wall-clock queue, and the simulated time their windows count in
        self.faults = RealtimeLink(faults) if faults is not None and len(faults) else None
        self.clock = clock or (lambda: 0.0)

    @property
    def address(self) -> Address:
        return self.sock.getsockname()

    def _parser(self) -> mav.MAVLink:
        m = mav.MAVLink(None, srcSystem=AUTOPILOT[0], srcComponent=AUTOPILOT[1])
        m.robust_parsing = True
        if self.key is not None:
            m.signing.secret_key = self.key
            m.signing.link_id = self.link_id
            m.signing.sign_outgoing = True
            m.signing.timestamp = signing_timestamp()
            m.signing.allow_unsigned_callback = lambda _mav, _msgid: False
        return m

    # --- receive ------------------------------------------------------------------

    def poll(self, limit: int, now: float | None = None) -> list[tuple[Any, Address]]:
        """Up to ``limit`` datagrams' worth of messages, each with the sender's address.

        With link faults, the delayed datagrams that are due are handled (and
        sent) first; they were counted against ``limit`` when they were read.
        """
        out: list[tuple[Any, Address]] = []
        now = time.monotonic() if now is None else now
        faults = self.faults
        if faults is not None:
            self._flush(now, out)
        recv = self.sock.recvfrom
        for _ in range(limit):
            try:
                data, addr = recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # ICMP port unreachable from an absent target
                self.stats["send_errors"] += 1
                continue
            self.stats["datagrams"] += 1
            if faults is None:
                self._handle(data, addr, now, out)
            else:
                for d, a in faults.route("in", data, addr, self.clock(), now):
                    self._handle(d, a, now, out)
        return out

    def _handle(self, data: bytes, addr: Address, now: float, out: list) -> None:
        if self.tap is not None:
            self.tap("in", data)
        peer = self.peers.get(addr)
        if peer is None:
            peer = self.peers[addr] = _Peer(self._parser(), now)
        peer.seen = now
        self._parse(peer, data, addr, out)

    def _flush(self, now: float, out: list) -> None:
        """Pass on the delayed datagrams whose wall-clock time has come."""
        assert self.faults is not None
        for direction, data, addr in self.faults.due(now):
            if direction == "out":
                self._sendto(data, addr)
            else:
                self._handle(data, addr, now, out)

    def _parse(self, peer: _Peer, data: bytes, addr: Address, out: list) -> None:
        try:
            msgs = peer.parser.parse_buffer(data) or []
        except Exception:  # pymavlink raises a zoo of errors on hostile input
            self.stats["bad_data"] += 1
            return
        for m in msgs:
            if m.get_type() in ("BAD_DATA", "UNKNOWN"):
                reason = getattr(m, "reason", "")
                self.stats["unsigned" if "signature" in str(reason).lower() else "bad_data"] += 1
                continue
            self.stats["messages"] += 1
            peer.sysid, peer.compid = m.get_srcSystem(), m.get_srcComponent()
            out.append((m, addr))

    # --- send ---------------------------------------------------------------------

    def destinations(self, now: float | None = None) -> list[Address]:
        """The target and every peer heard within :data:`PEER_TIMEOUT`."""
        now = time.monotonic() if now is None else now
        for addr in [a for a, p in self.peers.items() if now - p.seen > PEER_TIMEOUT]:
            del self.peers[addr]
        out = list(self.peers)
        if self.target is not None and self.target not in self.peers:
            out.append(self.target)
        return out

    def pack(self, msg: Any) -> bytes:
        return msg.pack(self.encoder)

    def send(self, msg: Any, to: Address | None = None) -> None:
        """Send ``msg`` to one address, or to every destination (through the link faults)."""
        frame = self.pack(msg)
        if self.tap is not None:
            self.tap("out", frame)
        dests = [to] if to is not None else self.destinations()
        faults = self.faults
        if faults is None:
            for addr in dests:
                self._sendto(frame, addr)
            return
        now, t = time.monotonic(), self.clock()
        for addr in dests:
            for data, a in faults.route("out", frame, addr, t, now):
                self._sendto(data, a)

    def _sendto(self, frame: bytes, addr: Address) -> None:
        try:
            self.sock.sendto(frame, addr)
            self.stats["sent"] += 1
        except OSError:
            self.stats["send_errors"] += 1

    def close(self) -> None:
        self.sock.close()
