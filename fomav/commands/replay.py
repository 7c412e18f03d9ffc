"""``fomav replay LOG``: re-send a logged flight's GCS telemetry to a ground station over UDP.

Byte-exact frames at the logged times scaled by --speed, heartbeats kept up,
parameter requests answered from the log; space/arrows/q in a terminal.
``--tlog OUT`` writes the stream as a MAVProxy .tlog instead (docs/log.md).
"""

from __future__ import annotations

import argparse
import socket
import sys
import time
from typing import Any

from fomav.commands.fc import LIVE_DEFAULT
from fomav.errors import UserError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("replay", help="replay a logged flight to a GCS over UDP",
                              description=__doc__)
    p.add_argument("log", help="MCAP log file")
    p.add_argument("--to", default="udp:127.0.0.1:14550", metavar="udp:HOST:PORT",
                   help="where the GCS listens (default udp:127.0.0.1:14550)")
    p.add_argument("--speed", type=float, default=1.0, help="time scale, 0.1 to 50 (default 1)")
    p.add_argument("--start", type=float, default=0.0, metavar="SECONDS",
                   help="start this many seconds into the log")
    p.add_argument("--loop", action="store_true", help="start over at the end")
    p.add_argument("--link", default="gcs", choices=("gcs", "sim", "offboard"),
                   help="which link's outgoing frames to replay (default gcs; 'sim' for logs "
                        "made before the GCS link existed)")
    p.add_argument("--tlog", metavar="OUT", help="write the stream as a .tlog and exit")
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
    from fomav.replay.player import Player, load_stream, parse_udp_target, write_tlog

    dest = parse_udp_target(args.to)
    log = open_log(args.log)
    stream = load_stream(log, args.link)
    if args.tlog:
        n = write_tlog(stream, args.tlog)
        print(f"wrote {n} frames to {args.tlog}")
        return 0
    try:
        addr = socket.getaddrinfo(dest[0], dest[1], socket.AF_INET, socket.SOCK_DGRAM)[0][4]
    except socket.gaierror:
        raise UserError(f"--to {args.to!r}: unknown host {dest[0]!r}") from None
    live = _live(args, log)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    interactive = sys.stdin.isatty()
    try:
        if interactive:
            from fomav.replay.terminal import TerminalControls, status_line

            last = [0.0]

            def status(t: float, end: float, paused: bool) -> None:
                now = time.monotonic()
                if now - last[0] >= 0.1:
                    last[0] = now
                    status_line(t, end, paused, args.speed)

            with TerminalControls() as keys:
                stats = Player(stream, sock, addr, speed=args.speed, start_s=args.start,
                               loop=args.loop, controls=keys, status=status,
                               live=live).run()
        else:
            stats = Player(stream, sock, addr, speed=args.speed, start_s=args.start,
                           loop=args.loop, live=live).run()
    finally:
        sock.close()
        if live is not None:
            live.close()
            print(f"replay: {live.server.report()}", file=sys.stderr)
    print(f"replayed {stats.sent} frames to {addr[0]}:{addr[1]} ({stats.loops} loops, "
          f"{stats.heartbeats_synthesised} heartbeats added, {stats.params_sent} params sent)",
          file=sys.stderr)
    return 0
