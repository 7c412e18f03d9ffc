"""QGroundControl 4.x's start-up conversation, replayed with pymavlink over a real SITL pair.

QGC cannot run here (no display), so this scripts what its InitialConnectStateMachine
and Vehicle do on a new PX4 vehicle, in order, and asserts every answer within the
time QGC waits before it retries or gives up (wall seconds, real-time pair):

* heartbeat (type GCS, autopilot INVALID) at 1 Hz, SYSTEM_TIME once (PX4 answers nothing);
* REQUEST_MESSAGE AUTOPILOT_VERSION, REQUEST_MESSAGE PROTOCOL_VERSION and the older
  MAV_CMD_REQUEST_PROTOCOL_VERSION (PX4: ACCEPTED, then PROTOCOL_VERSION 200/100/200);
* component information / metadata / standard modes: a refusal (PX4: DENIED) at once, so
  QGC moves on;
* the parameter list (every index, no gap longer than QGC's wait);
* mission download of the three mission types (mission, fence, rally);
* a camera command to a component that does not exist: no answer, nothing disturbed;
* SET_MESSAGE_INTERVAL / GET_MESSAGE_INTERVAL, HOME_POSITION, TIMESYNC.
"""

from __future__ import annotations

import math
import struct
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from pymavlink.generator import mavparse
from pymavlink.mavutil import x25crc
from test_gcs_support import connect, sitl, wait

pytestmark = [pytest.mark.gcs, pytest.mark.realtime]

QGC_ACK_S = 3.0  # Vehicle::_mavCommandAckTimeoutMSecs: a command is re-sent after this
QGC_MESSAGE_S = 1.0  # a requested message after its ACK (QGC's request-message wait, loosely)
QGC_PARAM_S = 1.0  # ParameterLoader: silence before it re-requests missing parameters
QGC_MISSION_S = 1.5  # PlanManager::_ackTimeoutMilliseconds
PROTOCOL_VERSION_XML = """<?xml version="1.0"?><mavlink><version>3</version><messages>
<message id="300" name="PROTOCOL_VERSION"><description>d</description>
<field type="uint16_t" name="version">v</field><field type="uint16_t" name="min_version">v</field>
<field type="uint16_t" name="max_version">v</field>
<field type="uint8_t[8]" name="spec_version_hash">h</field>
<field type="uint8_t[8]" name="library_version_hash">h</field></message></messages></mavlink>
"""


class Qgc:
    """The ground station: its heartbeat thread and a timed command helper."""

    def __init__(self, port: int):
        self.m = connect(port)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def _beat(self) -> None:
        while not self.stop.is_set():  # what QGC sends: MAV_MODE_MANUAL_ARMED, ACTIVE
            self.m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID,
                                      mav.MAV_MODE_MANUAL_ARMED, 0, mav.MAV_STATE_ACTIVE)
            self.stop.wait(1.0)

    def command(self, cmd: int, *params: float, comp: int = 1) -> tuple[int, float]:
        """COMMAND_LONG; (result, seconds to the ACK), failing after QGC's ack timeout."""
        p = [*params, *([0.0] * (7 - len(params)))]
        t0 = time.monotonic()
        self.m.mav.command_long_send(1, comp, cmd, 0, *p)
        ack = wait(self.m, "COMMAND_ACK", QGC_ACK_S, lambda a: a.command == cmd)
        return ack.result, time.monotonic() - t0

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2.0)
        self.m.close()


@pytest.fixture(scope="module")
def qgc():
    with sitl(realtime=True, rate=250) as s:
        q = Qgc(s.gcs_port)
        try:
            wait(q.m, "HEARTBEAT", 30)
            yield q
        finally:
            q.close()


def _decode_protocol_version(msg) -> tuple[int, int, int]:
    """PROTOCOL_VERSION from pymavlink's UNKNOWN_300 frame, its CRC checked independently
    (crc_extra derived here from the XML definition, not taken from fomav)."""
    import tempfile
    from pathlib import Path

    with tempfile.TemporaryDirectory() as d:
        xml = Path(d) / "pv.xml"
        xml.write_text(PROTOCOL_VERSION_XML)
        crc_extra = mavparse.MAVXML(str(xml), "2.0").message[0].crc_extra
    frame = bytes(msg.get_msgbuf())
    assert frame[0] == 0xFD  # MAVLink 2
    plen = frame[1]
    crc = x25crc(frame[1:10 + plen])
    crc.accumulate(bytes([crc_extra]))
    assert struct.unpack_from("<H", frame, 10 + plen)[0] == crc.crc
    payload = frame[10:10 + plen].ljust(22, b"\0")  # MAVLink 2 trims trailing zeros
    return struct.unpack_from("<HHH", payload)


def _unknown_300(m, timeout: float):
    return wait(m, "UNKNOWN_300", timeout)


def test_1_heartbeat_and_system_time(qgc) -> None:
    m = qgc.m
    hb = wait(m, "HEARTBEAT", 3)
    assert hb.autopilot == mav.MAV_AUTOPILOT_PX4 and hb.type == mav.MAV_TYPE_QUADROTOR
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    m.mav.system_time_send(int(time.time() * 1e6), 0)  # Vehicle::_sendQGCTimeToVehicle
    assert wait(m, "HEARTBEAT", 3).system_status == mav.MAV_STATE_STANDBY


def test_2_autopilot_version(qgc) -> None:
    result, dt = qgc.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert result == mav.MAV_RESULT_ACCEPTED, (result, dt)
    av = wait(qgc.m, "AUTOPILOT_VERSION", QGC_MESSAGE_S)
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    assert not av.capabilities & mav.MAV_PROTOCOL_CAPABILITY_FTP  # -> parameter protocol
    assert av.flight_sw_version != 0


def test_3_protocol_version_both_ways(qgc) -> None:
    m = qgc.m
    result, _ = qgc.command(mav.MAV_CMD_REQUEST_MESSAGE, 300)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert _decode_protocol_version(_unknown_300(m, QGC_MESSAGE_S)) == (200, 100, 200)
    # the older command, addressed to the whole system (PX4 ignores the component for it)
    result, _ = qgc.command(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1, comp=0)
    assert result == mav.MAV_RESULT_ACCEPTED
    assert _decode_protocol_version(_unknown_300(m, QGC_MESSAGE_S)) == (200, 100, 200)
    result, _ = qgc.command(mav.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1, comp=42)
    assert result == mav.MAV_RESULT_ACCEPTED


def test_4_component_information_is_refused_at_once(qgc) -> None:
    for msgid in (397, 395, 435):  # COMPONENT_METADATA, COMPONENT_INFORMATION, AVAILABLE_MODES
        result, dt = qgc.command(mav.MAV_CMD_REQUEST_MESSAGE, msgid)
        assert result == mav.MAV_RESULT_DENIED and dt < 0.5, (msgid, result, dt)


def test_5_parameter_list_without_gaps(qgc) -> None:
    m = qgc.m
    t0 = time.monotonic()
    m.mav.param_request_list_send(1, 1)
    first = wait(m, "PARAM_VALUE", QGC_PARAM_S)
    count, seen, last = first.param_count, {first.param_index}, time.monotonic()
    gap = last - t0
    while len(seen) < count:
        p = wait(m, "PARAM_VALUE", QGC_PARAM_S)  # a longer silence makes QGC re-request
        now = time.monotonic()
        gap, last = max(gap, now - last), now
        assert p.param_count == count
        seen.add(p.param_index)
    assert seen == set(range(count)) and count > 150
    assert gap < QGC_PARAM_S, gap
    # QGC re-reads a missing one by index
    m.mav.param_request_read_send(1, 1, b"", count - 1)
    assert wait(m, "PARAM_VALUE", QGC_PARAM_S, lambda q: q.param_index == count - 1)


@pytest.mark.parametrize("mtype", [mav.MAV_MISSION_TYPE_MISSION, mav.MAV_MISSION_TYPE_FENCE,
                                   mav.MAV_MISSION_TYPE_RALLY])
def test_6_mission_download_of_each_type(qgc, mtype: int) -> None:
    m = qgc.m
    m.mav.mission_request_list_send(1, 1, mtype)
    c = wait(m, "MISSION_COUNT", QGC_MISSION_S, lambda c: c.mission_type == mtype)
    assert c.count == 0 and (c.target_system, c.target_component) == (255, 190)
    m.mav.mission_ack_send(1, 1, mav.MAV_MISSION_ACCEPTED, mtype)  # QGC closes the transfer


def test_7_camera_command_to_another_component_is_not_answered(qgc) -> None:
    m = qgc.m
    m.mav.command_long_send(1, mav.MAV_COMP_ID_CAMERA, mav.MAV_CMD_REQUEST_CAMERA_INFORMATION,
                            0, 1, 0, 0, 0, 0, 0, 0)
    m.mav.command_long_send(1, mav.MAV_COMP_ID_CAMERA, mav.MAV_CMD_REQUEST_MESSAGE, 0,
                            mav.MAVLINK_MSG_ID_CAMERA_INFORMATION, 0, 0, 0, 0, 0, 0)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        a = m.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.1)
        assert a is None, a  # PX4 ignores commands for components it has not seen
    # and the autopilot goes on answering its own
    result, _ = qgc.command(mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION)
    assert result == mav.MAV_RESULT_ACCEPTED
    home = wait(m, "HOME_POSITION", QGC_MESSAGE_S)
    assert abs(home.latitude * 1e-7 - 47.397742) < 1e-5


def test_8_message_intervals(qgc) -> None:
    m = qgc.m
    msgid = mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
    result, _ = qgc.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 40_000)  # 25 Hz
    assert result == mav.MAV_RESULT_ACCEPTED
    result, _ = qgc.command(mav.MAV_CMD_GET_MESSAGE_INTERVAL, msgid)
    assert result == mav.MAV_RESULT_ACCEPTED
    iv = wait(m, "MESSAGE_INTERVAL", QGC_MESSAGE_S, lambda i: i.message_id == msgid)
    assert iv.interval_us == 40_000
    stamps = [wait(m, "ATTITUDE_QUATERNION", 2).time_boot_ms for _ in range(12)]
    d = sorted(b - a for a, b in zip(stamps, stamps[1:], strict=False))
    assert abs(d[len(d) // 2] - 40) <= 1, d
    assert qgc.command(mav.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, 0)[0] == mav.MAV_RESULT_ACCEPTED


def test_9_timesync_answered_with_the_vehicle_clock(qgc) -> None:
    m = qgc.m
    ts1 = time.monotonic_ns()
    m.mav.timesync_send(0, ts1)
    ts = wait(m, "TIMESYNC", QGC_MESSAGE_S, lambda r: r.ts1 == ts1)
    att = wait(m, "ATTITUDE", 2)
    # tc1 is the simulated clock in ns: within a second of the telemetry's stamps
    assert abs(ts.tc1 * 1e-6 - att.time_boot_ms) < 1000, (ts.tc1, att.time_boot_ms)
    m.mav.timesync_send(5, ts1 + 1)  # an answer to a request we never made: ignored
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        r = m.recv_match(type="TIMESYNC", blocking=True, timeout=0.1)
        assert r is None or r.ts1 != ts1 + 1


def test_command_int_with_int32_max_position_means_not_given() -> None:
    from fomav.gcs.server import INT32_MAX, _cmd_params

    m = mav.MAVLink_command_int_message(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                        mav.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, math.nan,
                                        INT32_MAX, INT32_MAX, 3.0)
    p = _cmd_params(m)
    assert math.isnan(p[4]) and math.isnan(p[5]) and p[6] == 3.0
