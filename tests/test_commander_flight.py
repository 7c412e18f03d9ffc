"""The commander flying the real SITL pair (lockstep), driven with pymavlink: takeoff from
MIS_TAKEOFF_ALT, a live gain change, DO_REPOSITION, offboard position setpoints and their
loss, return to launch with landing and auto-disarm."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import arm_and_take_off, command, connect, dist, latlon, ned, sitl, wait

from fomav.commander.modes import Mode

pytestmark = pytest.mark.gcs

NAN = math.nan
POS_ONLY = 0b0000_1101_1111_1000  # ignore vel, acc, yaw rate: position + yaw


def _until_near(m, target, tol: float, timeout: float = 60.0) -> tuple[float, float, float]:
    end = time.monotonic() + timeout
    p = None
    while time.monotonic() < end:
        p = ned(wait(m, "LOCAL_POSITION_NED"))
        if dist(p, target) < tol:
            return p
    raise AssertionError(f"not within {tol} m of {target}: {p}")


def test_takeoff_reposition_offboard_loss_and_rtl() -> None:
    with sitl() as s:
        m = connect(s.gcs_port)
        arm_and_take_off(m)
        wait(m, "EXTENDED_SYS_STATE", 30,
             lambda e: e.landed_state == mav.MAV_LANDED_STATE_IN_AIR)
        wait(m, "HEARTBEAT", 30, lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        _until_near(m, (0.0, 0.0, -1.5), 0.15)
        # a gain set in flight: logged by the FC, flying on
        m.mav.param_set_send(1, 1, b"FOR_Z_K2", 3.0, mav.MAV_PARAM_TYPE_REAL32)
        wait(m, "PARAM_VALUE", cond=lambda p: p.param_id == "FOR_Z_K2")
        lat, lon = latlon(1.5, -1.0)
        m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                               mav.MAV_CMD_DO_REPOSITION, 0, 0, -1, 0, 0, NAN,
                               round(lat * 1e7), round(lon * 1e7), 2.0)
        assert wait(m, "COMMAND_ACK", cond=lambda a: a.command == mav.MAV_CMD_DO_REPOSITION
                    ).result == mav.MAV_RESULT_ACCEPTED
        _until_near(m, (1.5, -1.0, -2.0), 0.2)
        # offboard: stream first, then switch; the vehicle goes to the setpoint
        target = (0.5, 0.5, -2.5)
        for _ in range(5):
            m.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                                     *target, 0, 0, 0, 0, 0, 0, 0.0, 0)
            time.sleep(0.02)
        cm = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert command(m, mav.MAV_CMD_DO_SET_MODE, cm, 6, 0) == mav.MAV_RESULT_ACCEPTED
        end = time.monotonic() + 60
        near = False
        while time.monotonic() < end and not near:
            m.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, POS_ONLY,
                                                     *target, 0, 0, 0, 0, 0, 0, 0.0, 0)
            p = ned(wait(m, "LOCAL_POSITION_NED"))
            near = dist(p, target) < 0.2
        assert near
        # the stream stops: hold after COM_OF_LOSS_T
        wait(m, "STATUSTEXT", 30, lambda t: "Offboard setpoints lost" in t.text)
        wait(m, "HEARTBEAT", cond=lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        assert command(m, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mav.MAV_RESULT_ACCEPTED
        wait(m, "HEARTBEAT", cond=lambda h: h.custom_mode == Mode.RTL.custom_mode)
        wait(m, "HEARTBEAT", 120, lambda h: not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        p = ned(wait(m, "LOCAL_POSITION_NED"))
        assert math.hypot(p[0], p[1]) < 0.3 and abs(p[2]) < 0.1, p
        m.close()
        out = s.fc_output()
        assert "fc: param FOR_Z_K2 = 3" in out
