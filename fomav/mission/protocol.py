"""The MAVLink mission protocol (upload, download, clear, current, reached) for one vehicle.

Server side of https://mavlink.io/en/services/mission.html, mission type
MISSION only (fence and rally answer an empty list / UNSUPPORTED):

* upload: MISSION_COUNT -> MISSION_REQUEST_INT for each seq (re-sent after
  :data:`RETRY_S` up to :data:`RETRIES` times) -> MISSION_ITEM_INT (or the
  float MISSION_ITEM MAVProxy sends) -> MISSION_ACK. Every item is validated
  as it arrives (:func:`fomav.mission.plan.parse_item`); the first bad one
  ends the transfer with its MAV_MISSION_RESULT and the mission the vehicle
  already has stays as it was: the new one replaces it only when complete.
* download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST(_INT) ->
  the stored MISSION_ITEM_INT (or MISSION_ITEM, as asked).
* MISSION_CLEAR_ALL, MISSION_SET_CURRENT; MISSION_CURRENT and
  MISSION_ITEM_REACHED are sent by the telemetry (:mod:`fomav.gcs.server`).

One transfer at a time (as PX4): an upload from another client while one is
running is answered MAV_MISSION_DENIED.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.mission import plan

RETRY_S = 0.25  # s (wall) before a request is repeated
RETRIES = 8
MAX_ITEMS = 1000
MISSION = mav.MAV_MISSION_TYPE_MISSION

Send = Callable[[Any], None]


class MissionProtocol:
    """State of the transfers; the commander holds the flying mission."""

    def __init__(self, commander: Any, geo: plan.Geo):
        self.cmdr = commander
        self.geo = geo
        self.items: list[plan.Item] = []
        self.rejected = 0
        self._up: dict[str, Any] | None = None  # current upload

    # --- dispatch -------------------------------------------------------------------

    def handle(self, msg: Any, send: Send, now: float) -> bool:
        """Handle ``msg`` if it belongs to the mission protocol; ``send`` answers the peer."""
        kind = msg.get_type()
        fn = {
            "MISSION_COUNT": self._on_count, "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item, "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request, "MISSION_REQUEST": self._on_request,
            "MISSION_CLEAR_ALL": self._on_clear, "MISSION_SET_CURRENT": self._on_set_current,
            "MISSION_ACK": self._on_ack,
        }.get(kind)
        if fn is None:
            return False
        fn(msg, send, now)
        return True

    @staticmethod
    def _ack(msg: Any, send: Send, result: int, mtype: int = MISSION) -> None:
        send(mav.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                             result, mtype))

    # --- upload ---------------------------------------------------------------------

    def _on_count(self, msg: Any, send: Send, now: float) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype != MISSION:
            self._ack(msg, send, mav.MAV_MISSION_ACCEPTED if msg.count == 0
                      else mav.MAV_MISSION_UNSUPPORTED, mtype)
            return
        peer = (msg.get_srcSystem(), msg.get_srcComponent())
        if self._up is not None and self._up["peer"] != peer:
            self._ack(msg, send, mav.MAV_MISSION_DENIED)
            return
        if msg.count > MAX_ITEMS:
            self._ack(msg, send, mav.MAV_MISSION_NO_SPACE)
            return
        if msg.count == 0:
            self._up = None
            self._install([])
            self._ack(msg, send, mav.MAV_MISSION_ACCEPTED)
            return
        self._up = {"peer": peer, "n": msg.count, "items": [], "send": send, "t": now,
                    "tries": 0, "int": True}
        self._request(now)

    def _request(self, now: float) -> None:
        up = self._up
        assert up is not None
        seq = len(up["items"])
        sysid, compid = up["peer"]
        cls = mav.MAVLink_mission_request_int_message if up["int"] else \
            mav.MAVLink_mission_request_message
        up["send"](cls(sysid, compid, seq, MISSION))
        up["t"] = now

    def _on_item(self, msg: Any, send: Send, now: float) -> None:
        up = self._up
        if getattr(msg, "mission_type", MISSION) != MISSION:
            return
        if up is None or (msg.get_srcSystem(), msg.get_srcComponent()) != up["peer"]:
            return
        seq = len(up["items"])
        if msg.seq != seq:  # a repeat of an earlier item, or out of order: ask again
            if msg.seq > seq:
                self._request(now)
            return
        up["int"] = msg.get_type() == "MISSION_ITEM_INT"
        try:
            item = plan.parse_item(msg, self.geo)
        except plan.ItemError as exc:
            self._up = None
            self.rejected += 1
            self.cmdr.say(f"Mission rejected: {exc}", mav.MAV_SEVERITY_WARNING)
            self._ack(msg, send, exc.result)
            return
        up["items"].append(item)
        up["tries"] = 0
        if len(up["items"]) < up["n"]:
            self._request(now)
            return
        self._up = None
        self._install(up["items"])
        self._ack(msg, send, mav.MAV_MISSION_ACCEPTED)

    def _install(self, items: list[plan.Item]) -> None:
        self.items = items
        self.cmdr.set_mission(items)
        self.cmdr.say(f"Mission accepted: {len(items)} items" if items else "Mission cleared")

    def service(self, now: float) -> None:
        """Repeat a pending request after :data:`RETRY_S`; give up after :data:`RETRIES`."""
        up = self._up
        if up is None or now - up["t"] < RETRY_S:
            return
        up["tries"] += 1
        if up["tries"] > RETRIES:
            self._up = None
            self.cmdr.say("Mission upload timed out", mav.MAV_SEVERITY_WARNING)
            sysid, compid = up["peer"]
            up["send"](mav.MAVLink_mission_ack_message(sysid, compid,
                                                       mav.MAV_MISSION_OPERATION_CANCELLED,
                                                       MISSION))
            return
        self._request(now)

    # --- download, clear, current -------------------------------------------------------

    def _on_request_list(self, msg: Any, send: Send, now: float) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        n = len(self.items) if mtype == MISSION else 0
        send(mav.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                               n, mtype))

    def _on_request(self, msg: Any, send: Send, now: float) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype != MISSION or not 0 <= msg.seq < len(self.items):
            self._ack(msg, send, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        send(self.item_message(msg.seq, msg.get_srcSystem(), msg.get_srcComponent(),
                               msg.get_type() == "MISSION_REQUEST_INT"))

    def item_message(self, seq: int, sysid: int, compid: int, as_int: bool = True) -> Any:
        """Stored item ``seq`` as it was uploaded, in the requested message type."""
        raw = self.items[seq].raw
        current = 1 if seq == self.cmdr.mission_current else 0
        x, y = raw.x, raw.y
        is_int = raw.get_type() == "MISSION_ITEM_INT"
        global_frame = raw.frame in plan.GLOBAL_FRAMES + plan.RELATIVE_FRAMES
        if as_int and not is_int:
            x, y = (round(x * 1e7), round(y * 1e7)) if global_frame else \
                (round(x * 1e4), round(y * 1e4))
        elif not as_int and is_int:
            x, y = (x * 1e-7, y * 1e-7) if global_frame else (x * 1e-4, y * 1e-4)
        cls = mav.MAVLink_mission_item_int_message if as_int else mav.MAVLink_mission_item_message
        frame = raw.frame
        if as_int and frame in (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT):
            frame = {mav.MAV_FRAME_GLOBAL: mav.MAV_FRAME_GLOBAL_INT,
                     mav.MAV_FRAME_GLOBAL_RELATIVE_ALT: mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
                     }[frame]
        return cls(sysid, compid, seq, frame, raw.command, current, raw.autocontinue,
                   raw.param1, raw.param2, raw.param3, raw.param4, x, y, raw.z, MISSION)

    def _on_clear(self, msg: Any, send: Send, now: float) -> None:
        mtype = getattr(msg, "mission_type", MISSION)
        if mtype in (MISSION, mav.MAV_MISSION_TYPE_ALL):
            self._up = None
            self._install([])
        self._ack(msg, send, mav.MAV_MISSION_ACCEPTED, mtype)

    def _on_set_current(self, msg: Any, send: Send, now: float) -> None:
        self.cmdr.set_mission_current(msg.seq)

    def _on_ack(self, msg: Any, send: Send, now: float) -> None:
        """End of a download: nothing to do (no state is kept for downloads)."""
