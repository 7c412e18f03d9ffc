"""Replay a logged flight to a ground station (UDP) or export it as a .tlog."""

from fomav.replay.player import Player, Stream, load_stream, parse_udp_target, write_tlog

__all__ = ["Player", "Stream", "load_stream", "parse_udp_target", "write_tlog"]
