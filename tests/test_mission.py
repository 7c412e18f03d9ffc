"""Missions: item validation, the protocol (upload/download/clear, malformed rejected without
losing the current mission), and three waypoints flown over a real SITL pair."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import command, connect, dist, latlon, ned, sitl, wait

from fomav.mission import plan
from fomav.mission.protocol import MissionProtocol

GEO = plan.Geo(47.397742, 8.545594, 488.0)
REL = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _item(seq: int, north: float, east: float, alt: float, cmd: int = plan.WAYPOINT,
          frame: int = REL, lat: float | None = None) -> mav.MAVLink_mission_item_int_message:
    la, lo = latlon(north, east)
    if lat is not None:
        la = lat
    m = mav.MAVLink_mission_item_int_message(1, 1, seq, frame, cmd, 0, 1, 0, 0, 0, math.nan,
                                             round(la * 1e7), round(lo * 1e7), alt, 0)
    m._header = mav.MAVLink_header(m.id, srcSystem=255, srcComponent=190)  # as if received
    return m


class _Cmdr:
    mission_current = 0

    def __init__(self) -> None:
        self.mission: list = []
        self.said: list[str] = []

    def set_mission(self, items) -> None:
        self.mission = items

    def say(self, text, severity=0) -> None:
        self.said.append(text)

    def set_mission_current(self, seq) -> int:
        return 0


def test_items_convert_to_the_paper_frame_and_bad_ones_name_the_field() -> None:
    it = plan.parse_item(_item(0, 10.0, 5.0, 3.0), GEO)
    assert abs(it.x - 10.0) < 0.012 and abs(it.y + 5.0) < 0.012 and it.z == 3.0  # NWU, degE7
    bad = [
        (_item(0, 0, 0, 3.0, lat=95.0), mav.MAV_MISSION_INVALID_PARAM5_X),
        (_item(0, 0, 0, math.nan), mav.MAV_MISSION_INVALID_PARAM7),
        (_item(0, 0, 0, 5000.0), mav.MAV_MISSION_INVALID_PARAM7),
        (_item(0, 0, 0, 3.0, cmd=mav.MAV_CMD_DO_SET_SERVO), mav.MAV_MISSION_UNSUPPORTED),
        (_item(0, 0, 0, 3.0, frame=mav.MAV_FRAME_BODY_FRD), mav.MAV_MISSION_UNSUPPORTED_FRAME),
    ]
    for msg, code in bad:
        try:
            plan.parse_item(msg, GEO)
        except plan.ItemError as exc:
            assert exc.result == code, (exc, code)
            assert f"item {msg.seq}" in str(exc)
        else:
            raise AssertionError(f"accepted {msg}")


def _upload(proto: MissionProtocol, items: list) -> list:
    out: list = []
    count = mav.MAVLink_mission_count_message(1, 1, len(items), 0)
    count._header = mav.MAVLink_header(count.id, srcSystem=255, srcComponent=190)
    proto.handle(count, out.append, 0.0)
    for it in items:
        assert out[-1].get_type() == "MISSION_REQUEST_INT" and out[-1].seq == it.seq
        proto.handle(it, out.append, 0.0)
        if out[-1].get_type() == "MISSION_ACK":
            break
    return out


def test_malformed_mission_is_rejected_and_the_current_one_kept() -> None:
    cmdr = _Cmdr()
    proto = MissionProtocol(cmdr, GEO)
    good = [_item(i, 2.0 * i, 0.0, 2.0) for i in range(3)]
    out = _upload(proto, good)
    assert out[-1].type == mav.MAV_MISSION_ACCEPTED and len(cmdr.mission) == 3
    bad = [_item(0, 0, 0, 2.0), _item(1, 0, 0, 2.0, lat=-91.0), _item(2, 0, 0, 2.0)]
    out = _upload(proto, bad)
    assert out[-1].get_type() == "MISSION_ACK"
    assert out[-1].type == mav.MAV_MISSION_INVALID_PARAM5_X
    assert cmdr.mission == proto.items and [i.raw for i in proto.items] == good
    assert any("rejected" in s for s in cmdr.said)
    dl = proto.item_message(1, 255, 190)
    assert (dl.x, dl.y, dl.z, dl.seq) == (good[1].x, good[1].y, good[1].z, 1)
    clear = mav.MAVLink_mission_clear_all_message(1, 1, 0)
    clear._header = mav.MAVLink_header(clear.id, srcSystem=255, srcComponent=190)
    out = []
    proto.handle(clear, out.append, 0.0)
    assert out[-1].type == mav.MAV_MISSION_ACCEPTED and cmdr.mission == []


def _send_mission(m, items: list) -> int:
    """pymavlink's side of the upload: MISSION_COUNT, answer each request, the ACK's type."""
    m.mav.mission_count_send(1, 1, len(items), 0)
    end = time.monotonic() + 20
    while time.monotonic() < end:
        r = m.recv_match(type=["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"],
                         blocking=True, timeout=1)
        if r is None:
            continue
        if r.get_type() == "MISSION_ACK":
            return r.type
        it = items[r.seq]
        m.mav.mission_item_int_send(1, 1, it.seq, it.frame, it.command, 0, 1, it.param1, 0, 0,
                                    it.param4, it.x, it.y, it.z, 0)
    raise AssertionError("no MISSION_ACK")


@pytest.mark.gcs
def test_three_waypoints_are_flown_and_each_reached_within_half_a_metre() -> None:
    wps = [(2.0, 0.0, 2.0), (2.0, 2.0, 2.5), (0.0, 2.0, 2.0)]  # north, east, up (m)
    with sitl() as s:
        m = connect(s.gcs_port)
        wait(m, "SYS_STATUS", 30, lambda st: st.onboard_control_sensors_health
             & mav.MAV_SYS_STATUS_PREARM_CHECK)
        bad = [_item(0, 1, 1, 2.0), _item(1, 0, 0, math.nan)]
        assert _send_mission(m, bad) == mav.MAV_MISSION_INVALID_PARAM7
        items = [_item(i, n, e, u) for i, (n, e, u) in enumerate(wps)]
        assert _send_mission(m, items) == mav.MAV_MISSION_ACCEPTED
        m.mav.mission_request_list_send(1, 1, 0)
        assert wait(m, "MISSION_COUNT").count == 3
        assert command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(m, mav.MAV_CMD_MISSION_START, 0, 2) == mav.MAV_RESULT_ACCEPTED
        wait(m, "HEARTBEAT", cond=lambda h: (h.custom_mode >> 24) == 4)  # AUTO.MISSION
        reached: dict[int, float] = {}
        end = time.monotonic() + 120
        pos = None
        while len(reached) < 3 and time.monotonic() < end:
            msg = m.recv_match(type=["MISSION_ITEM_REACHED", "LOCAL_POSITION_NED"],
                               blocking=True, timeout=1)
            if msg is None:
                continue
            if msg.get_type() == "LOCAL_POSITION_NED":
                pos = ned(msg)
            elif msg.seq not in reached:
                p = ned(wait(m, "LOCAL_POSITION_NED"))
                n, e, u = wps[msg.seq]
                reached[msg.seq] = dist(p, (n, e, -u))
        assert sorted(reached) == [0, 1, 2], (reached, pos, s.fc_output()[-2000:])
        print("distance to each waypoint when reached (m):", reached)
        assert max(reached.values()) < 0.5, reached
        m.close()
