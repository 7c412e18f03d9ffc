"""The flight controller's UDP endpoint towards the simulator (the sim link).

The FC binds its own address (``--bind``, default an ephemeral port on
127.0.0.1) and sends to the simulator's (``--sim``, default 127.0.0.1:4560);
the simulator learns the FC's address from its first datagram, so the FC
speaks first (a heartbeat).

Everything received is decoded (so malformed input is counted by the codec's
:class:`~mavshared.codec.DecoderStats`), then only messages that came from the
simulator's address are kept: valid frames from anyone else are counted in
``foreign_addr`` and dropped, so a stray or hostile sender cannot inject
sensor frames.

Waiting: a bounded spin on a non-blocking socket, then a blocking ``poll``
with a timeout. docs/architecture.md: ~80-90 µs of wake-up latency for a
blocking receive woken from the other core against ~5 µs spinning; the spin
is bounded (``spin_s``, well under a millisecond) so that an idle link never
burns a core. With both processes on one core, spinning only steals the time
the peer needs: use ``spin_s = 0`` there.

Truth after the send (:attr:`SimLink.hold_truth`, the FC's lockstep on the
estimator): the sim sends a step's truth datagram (HIL_STATE_QUATERNION,
ODOMETRY) just after its sensors, so it usually comes in the same read. A
datagram of truth frames only that follows a HIL_SENSOR in one read is kept
undecoded in :attr:`SimLink.held`; the FC takes it (:meth:`SimLink.take_held`:
decoded, filtered, tapped as any other) after its actuator send, before the
step is logged, so the log, the record and the scores see what they saw before.
"""

from __future__ import annotations

import errno
import select
import socket
import time
from collections.abc import Callable
from typing import Any

from fomav.errors import UserError
from mavshared.address import Address, in_use_hint
from mavshared.codec import (
    AUTOPILOT_COMPID,
    AUTOPILOT_SYSID,
    MSG_HIL_SENSOR,
    MSG_HIL_STATE_QUATERNION,
    MSG_ODOMETRY,
    SIM_SYSID,
    Decoder,
    Encoder,
    holds_only,
)

MAX_DATAGRAM = 65535


def _has_sensor(msgs: list[Any]) -> bool:
    """A HIL_SENSOR among ``msgs`` (pymavlink's messages have no ``msgid``)."""
    for m in msgs:
        if getattr(m, "msgid", -1) == MSG_HIL_SENSOR:
            return True
    return False


def open_udp(bind: Address, option: str = "--bind") -> socket.socket:
    """A bound, non-blocking UDP socket; address in use / not available is a UserError."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        sock.bind(bind)
    except OSError as exc:
        sock.close()
        what = {
            errno.EADDRINUSE: "address already in use",
            errno.EADDRNOTAVAIL: "address not available on this host",
            errno.EACCES: "permission denied (ports below 1024 need privileges)",
        }.get(exc.errno or 0, exc.strerror or str(exc))
        if exc.errno == errno.EADDRINUSE:
            what += f"; {in_use_hint(option, bind[0], bind[1])}"
        raise UserError(f"{option} {bind[0]}:{bind[1]}: {what}") from None
    sock.setblocking(False)
    return sock


class SimLink:
    """UDP endpoint of the FC on the sim link: framed sends, filtered, counted receives."""

    def __init__(self, sim: Address, bind: Address = ("127.0.0.1", 0), spin_s: float = 0.0,
                 sysid: int = AUTOPILOT_SYSID, compid: int = AUTOPILOT_COMPID):
        self.sim = (socket.gethostbyname(sim[0]), sim[1])
        self.sock = open_udp(bind)
        self.spin_s = spin_s
        self.encoder = Encoder(sysid, compid)
        self.decoder = Decoder(accept_sysids={SIM_SYSID})
        self.foreign_addr = 0
        self.send_errors = 0
        self.sent = 0
        # (direction 'in'|'out', datagram, messages or None): the flight log's tap
        self.tap: Callable[[str, bytes, list[Any] | None], None] | None = None
        self.hold_truth = False  # keep truth datagrams read after a sensor frame (docstring)
        self.held: list[bytes] = []  # those datagrams, undecoded, in their order
        self._poll = select.poll()
        self._poll.register(self.sock, select.POLLIN)

    @property
    def address(self) -> Address:
        return self.sock.getsockname()

    def send(self, frame: bytes) -> None:
        """Send one datagram to the sim; a refused/unreachable peer is counted, not raised."""
        try:
            self.sock.sendto(frame, self.sim)
            self.sent += 1
        except OSError:
            self.send_errors += 1
        if self.tap is not None:
            self.tap("out", frame, None)

    def _take(self, data: bytes, addr: Address, out: list[Any]) -> None:
        msgs = self.decoder.feed(data)
        if not msgs:
            return
        if addr != self.sim:
            self.foreign_addr += len(msgs)
            return
        out.extend(msgs)
        if self.tap is not None:
            self.tap("in", data, msgs)

    def take_held(self) -> list[Any]:
        """The messages of the datagrams :attr:`held` back (decoded now, in their order)."""
        out: list[Any] = []
        held, sim = self.held, self.sim
        self.held = []
        for data in held:
            self._take(data, sim, out)
        return out

    def drain(self, out: list[Any] | None = None) -> list[Any]:
        """Every message already waiting, without blocking (appended to ``out``)."""
        if out is None:
            out = []
        if self.held:  # not taken after a send (the sensor frame was stale): first, in order
            out.extend(self.take_held())
        recv = self.sock.recvfrom
        hold = self.hold_truth and _has_sensor(out)
        while True:
            try:
                data, addr = recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return out
            except OSError:  # ICMP port unreachable surfaces here on Linux
                self.send_errors += 1
                continue
            if hold and addr == self.sim and holds_only(data, MSG_HIL_STATE_QUATERNION,
                                                       MSG_ODOMETRY):
                self.held.append(data)
                continue
            self._take(data, addr, out)
            if self.hold_truth and not hold:
                hold = _has_sensor(out)

    def receive(self, timeout: float) -> list[Any]:
        """Messages from the sim: spin up to ``spin_s``, then block up to ``timeout`` seconds.

        Returns as soon as at least one datagram has been read (it may hold no
        accepted message: the caller loops on its own deadline).
        """
        out = self.drain()
        if out:
            return out
        if self.spin_s > 0.0:
            end = time.perf_counter() + min(self.spin_s, timeout)
            recv = self.sock.recvfrom
            while time.perf_counter() < end:
                try:
                    data, addr = recv(MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    continue
                except OSError:
                    self.send_errors += 1
                    continue
                self._take(data, addr, out)
                return self.drain(out)
        if timeout > 0.0 and self._poll.poll(timeout * 1000.0):
            return self.drain()
        return out

    def stats(self) -> dict[str, int]:
        """Decoder counters plus this endpoint's own."""
        d = self.decoder.stats.as_dict()
        d["foreign_addr"] = self.foreign_addr
        d["send_errors"] = self.send_errors
        d["sent"] = self.sent
        return d

    def close(self) -> None:
        self.sock.close()
