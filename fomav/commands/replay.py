"""``fomav replay LOG``: re-send a logged flight's GCS telemetry to a ground station over UDP.

Byte-exact frames at the logged times scaled by --speed, heartbeats kept up,
parameter requests answered from the log; space/arrows/q in a terminal. Says
what it will send and where before the first frame, then where it is in the
log every few seconds (a status line in a terminal). ``--to`` takes
``udp:HOST:PORT`` or ``HOST:PORT`` (UDP either way).
``--tlog OUT`` writes the stream as a MAVProxy .tlog instead (docs/log.md).
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from collections.abc import Callable
from typing import Any

from fomav.commands.fc import LIVE_DEFAULT
from fomav.errors import UserError
from mavshared.address import format_hostport

PROGRESS_EVERY = 5.0  # s of wall time between progress lines (not in a terminal)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", help="replay a logged flight to a GCS over UDP",
                              description=__doc__)
    p.add_argument("log", help="MCAP log file")
    p.add_argument("--to", default="udp:127.0.0.1:14550", metavar="udp:HOST:PORT",
                   help="where the GCS listens, udp:HOST:PORT or HOST:PORT (default "
                        "udp:127.0.0.1:14550)")
    p.add_argument("--speed", type=float, default=1.0, help="time scale, 0.1 to 50 (default 1)")
    p.add_argument("--start", type=float, default=0.0, metavar="SECONDS",
                   help="start this many seconds into the log")
    p.add_argument("--loop", action="store_true", help="start over at the end")
    p.add_argument("--link", default="gcs", choices=("gcs", "sim", "offboard"),
                   help="which link's outgoing frames to replay (default gcs; 'sim' for logs "
                        "made before the GCS link existed)")
    p.add_argument("--tlog", metavar="OUT", help="write the stream as a .tlog and exit")
    p.add_argument("--progress", type=float, default=PROGRESS_EVERY, metavar="SECONDS",
                   help=f"a progress line every SECONDS of wall time when not in a terminal "
                        f"(default {PROGRESS_EVERY:g}; 0: none)")
    p.add_argument("--foxglove", nargs="?", const=LIVE_DEFAULT, default=None,
                   metavar="HOST:PORT",
                   help="also serve every topic of the log to Foxglove over WebSocket, at the "
                        f"replay's position (default {LIVE_DEFAULT}; docs/log.md)")
    p.set_defaults(func=_run)


def _live(args: argparse.Namespace, log: Any) -> Any:
    """``--foxglove``: the log's topics to a live server (:mod:`fomav.replay.live`), or None."""
    from fomav.commands.fc import live_address

    address = live_address(args)
    if address is None:
        return None
    from fomav.log.live import LiveServer
    from fomav.replay.live import LivePlayback

    live = LivePlayback(log, LiveServer(*address))
    print(f"replay: live view {live.server.url} (Foxglove: Open connection, Foxglove "
          "WebSocket; layout docs/foxglove-layout.json)", file=sys.stderr, flush=True)
    return live


def _run(args: argparse.Namespace) -> int:
    from fomav.log.reader import open_log
    from fomav.replay.player import (
        Player,
        check_speed,
        load_stream,
        parse_udp_target,
        write_tlog,
    )

    dest = parse_udp_target(args.to)
    if args.tlog:
        n = write_tlog(load_stream(open_log(args.log), args.link), args.tlog)
        print(f"wrote {n} frames to {args.tlog}")
        return 0
    check_speed(args.speed)
    try:
        addr = socket.getaddrinfo(dest[0], dest[1], socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    except socket.gaierror:
        raise UserError(f"--to {args.to!r}: unknown host {dest[0]!r}") from None
    log = open_log(args.log)  # a file that is not a fomav log: one line, nothing said before
    live = _live(args, log)  # a port in use: one line, nothing said before
    try:
        say(f"reading {args.log}")
        stream = load_stream(log, args.link)
    except BaseException:
        if live is not None:
            live.close()
        raise
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    interactive = sys.stdin.isatty()
    try:
        player = Player(stream, sock, addr, speed=args.speed, start_s=args.start,
                        loop=args.loop, live=live)
        say(plan_line(stream, player, format_hostport(*addr)))
        if interactive:
            from fomav.replay.terminal import TerminalControls, status_line

            player.status = _every(0.1, lambda t, end, paused: status_line(t, end, paused,
                                                                           args.speed))
            with TerminalControls() as keys:
                player.controls = keys
                stats = player.run()
        else:
            if args.progress > 0:
                player.status = _every(args.progress, lambda t, end, paused: say(
                    progress_line(player, t, end)))
            stats = player.run()
    finally:
        sock.close()
        if live is not None:
            live.close()
            print(f"replay: {live.server.report()}", file=sys.stderr)
    print(f"replayed {stats.sent} frames to {addr[0]}:{addr[1]} ({stats.loops} loops, "
          f"{stats.heartbeats_synthesised} heartbeats added, {stats.params_sent} params sent)",
          file=sys.stderr)
    return 0


def say(text: str) -> None:
    print(f"fomav replay: {text}", file=sys.stderr, flush=True)


def plan_line(stream, player, dest: str) -> str:
    """What will be sent, from where in the log, to where, and for how long."""
    first, last = stream.start_ns / 1e9, stream.end_ns / 1e9
    start = player.position_s
    wall = (last - start) / player.speed
    return (f"{len(stream.frames)} frames of the '{stream.link}' link, log {first:.1f} .. "
            f"{last:.1f} s, from {start:.1f} s to udp:{dest} at {player.speed:g}x: "
            f"{wall:.1f} s{' a pass, looping' if player.loop else ''} (Ctrl-C stops)")


def progress_line(player, t: float, end: float) -> str:
    done = 100.0 * (t - player.s.start_ns / 1e9) / max(end - player.s.start_ns / 1e9, 1e-9)
    return (f"log {t:.1f} / {end:.1f} s ({done:.0f} %), {player.stats.sent} frames sent, "
            f"{player.speed:g}x")


def _every(period: float, show: Callable[[float, float, bool], None]
           ) -> Callable[[float, float, bool], None]:
    """``show`` at most once per ``period`` s of wall time (the first call waits a period)."""
    last = [time.monotonic()]

    def status(t: float, end: float, paused: bool) -> None:
        now = time.monotonic()
        if now - last[0] >= period:
            last[0] = now
            show(t, end, paused)

    return status
