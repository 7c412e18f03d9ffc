"""MAV_CMD_INJECT_FAILURE through the lockstep pair, from a pymavlink ground station: the ACK
PX4 gives for bad input while nothing else changes and the flight goes on, both sides in the
flight log, a mode that needs a position refused while the GPS is off.
"""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import arm_and_take_off, command, connect, set_param, sitl, wait

from fomav.log import open_log

pytestmark = [pytest.mark.gcs, pytest.mark.sitl]

INJECT = mav.MAV_CMD_INJECT_FAILURE
GPS, MOTOR = mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_UNIT_SYSTEM_MOTOR
OFF, OK = mav.FAILURE_TYPE_OFF, mav.FAILURE_TYPE_OK
ACCEPTED, DENIED = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
UNSUPPORTED, REJECTED = mav.MAV_RESULT_UNSUPPORTED, mav.MAV_RESULT_TEMPORARILY_REJECTED


def _hover_ok(m, alt: float = 1.5) -> None:
    """Still hovering in Hold with a position: the flight went on."""
    g = wait(m, "GLOBAL_POSITION_INT", 10)
    assert abs(g.relative_alt * 1e-3 - alt) < 0.3, g
    hb = wait(m, "HEARTBEAT", 10, lambda h: h.get_srcComponent() == 1)
    assert hb.custom_mode == (4 << 16 | 3 << 24) and hb.base_mode & 128  # AUTO.LOITER, armed
    est = wait(m, "ESTIMATOR_STATUS", 10)
    assert est.flags & mav.ESTIMATOR_POS_HORIZ_ABS


def _position_streams_stopped(m, wall: float = 1.5) -> None:
    """No GLOBAL_POSITION_INT or LOCAL_POSITION_NED stamped after the next ATTITUDE, no
    GPS_RAW_INT at all, while ATTITUDE goes on (PX4: no position published, no GPS
    samples)."""
    t0 = wait(m, "ATTITUDE", 10).time_boot_ms
    kinds = ["GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "GPS_RAW_INT", "ATTITUDE"]
    end, late, attitude = time.monotonic() + wall, [], 0
    while time.monotonic() < end:
        msg = m.recv_match(type=kinds, blocking=True, timeout=0.1)
        if msg is None:
            continue
        if msg.get_type() == "ATTITUDE":
            attitude += 1
        elif getattr(msg, "time_boot_ms", None) is None or msg.time_boot_ms > t0:
            late.append(msg.get_type())
    assert attitude > 5 and not late, (attitude, late)


def test_bad_failure_commands_get_pxs_acks_and_the_flight_goes_on(tmp_path) -> None:
    log = tmp_path / "flight.mcap"
    with sitl(log=log) as s:
        m = connect(s.gcs_port)
        wait(m, "HEARTBEAT", 20)
        arm_and_take_off(m, 1.5)
        wait(m, "GLOBAL_POSITION_INT", 60, lambda g: g.relative_alt > 1400)
        wait(m, "HEARTBEAT", 30, lambda h: h.custom_mode == (4 << 16 | 3 << 24))
        assert command(m, INJECT, GPS, OFF, 0) == DENIED  # SYS_FAILURE_EN 0 (PX4's default)
        set_param(m, "SYS_FAILURE_EN", 1, int32=True)
        assert command(m, INJECT, 77, OFF, 0) == UNSUPPORTED  # no such unit
        assert command(m, INJECT, mav.FAILURE_UNIT_SENSOR_AIRSPEED, OFF, 0) == UNSUPPORTED
        assert command(m, INJECT, GPS, mav.FAILURE_TYPE_GARBAGE, 0) == UNSUPPORTED
        assert command(m, INJECT, mav.FAILURE_UNIT_SENSOR_GYRO, mav.FAILURE_TYPE_WRONG, 0) \
            == UNSUPPORTED
        assert command(m, INJECT, MOTOR, mav.FAILURE_TYPE_STUCK, 1) == UNSUPPORTED
        assert command(m, INJECT, GPS, OFF, math.nan) == DENIED  # not a number
        assert command(m, INJECT, GPS, OFF, 2) == ACCEPTED  # a second GPS: PX4 accepts, no-op
        assert command(m, INJECT, MOTOR, OFF, 9) == ACCEPTED  # motor 9 of 4: likewise
        _hover_ok(m)
        for _ in range(3):  # 3 more seconds (10 Hz GPS): fixes keep coming, still hovering
            gps = wait(m, "GPS_RAW_INT", 10)
            assert gps.fix_type == 3
        _hover_ok(m)
        set_param(m, "COM_POS_FS_DELAY", 100, int32=True)  # no failsafe: see the refusal
        assert command(m, INJECT, GPS, OFF, 0) == ACCEPTED
        wait(m, "ESTIMATOR_STATUS", 30, lambda e: e.flags & mav.ESTIMATOR_CONST_POS_MODE)
        wait(m, "SYS_STATUS", 10,
             lambda st: not st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS)
        _position_streams_stopped(m)
        assert command(m, mav.MAV_CMD_DO_SET_MODE, 1, 3, 0) == REJECTED  # Position
        wait(m, "STATUSTEXT", 5, lambda t: t.text == "No valid global position estimate")
        assert command(m, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == REJECTED
        assert command(m, INJECT, GPS, OK, 0) == ACCEPTED
        wait(m, "SYS_STATUS", 30,
             lambda st: st.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS)
        assert command(m, mav.MAV_CMD_DO_SET_MODE, 1, 3, 0) == ACCEPTED
    events = [(o["name"], o["message"]) for _, _, o in open_log(log).decoded(["/events"])]
    fc = [msg for name, msg in events if name == "fc" and msg.startswith("CMD_INJECT")]
    sim = [msg for name, msg in events if name == "sim"]
    assert fc == ["CMD_INJECT_FAILURE, gps off (instance 2): sent to the simulator",
                  "CMD_INJECT_FAILURE, motor off (instance 9): sent to the simulator",
                  "CMD_INJECT_FAILURE, gps off (instance all): sent to the simulator",
                  "CMD_INJECT_FAILURE, gps ok (instance all): sent to the simulator"]
    assert len(sim) == 4 and all("ACCEPTED" in msg for msg in sim)
    assert ("commander", "No valid global position estimate") in events
    assert not any("Failsafe" in msg for _, msg in events)
