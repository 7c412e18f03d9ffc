"""SET_POSITION_TARGET_GLOBAL_INT offboard over a real lockstep SITL pair (pymavlink client
on the offboard link): a global setpoint 2 m north of home is reached within 0.3 m, in
the relative-altitude frame and then the AMSL one; bad ones are ignored."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import HOME, arm_and_take_off, command, connect, latlon, ned, sitl, wait

from fomav.commander.modes import Mode

pytestmark = pytest.mark.gcs

NAN = math.nan
POS_YAW = 0b0000_1101_1111_1000  # ignore velocity, acceleration, yaw rate
CM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def _send(m, frame: int, north: float, east: float, alt: float, mask: int = POS_YAW) -> None:
    lat, lon = latlon(north, east)
    m.mav.set_position_target_global_int_send(0, 1, 1, frame, mask, round(lat * 1e7),
                                              round(lon * 1e7), alt, 0, 0, 0, 0, 0, 0, 0.0, 0)


def _fly(m, frame: int, north: float, alt: float, target: tuple[float, float, float],
         tol: float, timeout: float = 60.0) -> list[tuple[float, float, float]]:
    """Stream the setpoint until 20 position reports in a row are within ``tol``."""
    end = time.monotonic() + timeout
    inside: list[tuple[float, float, float]] = []
    last = None
    while time.monotonic() < end:
        _send(m, frame, north, 0.0, alt)
        last = ned(wait(m, "LOCAL_POSITION_NED"))
        inside = inside + [last] if math.dist(last, target) < tol else []
        if len(inside) >= 20:
            return inside
    raise AssertionError(f"not within {tol} m of {target}: last {last}")


def test_global_int_setpoint_two_metres_north() -> None:
    with sitl() as s:
        g = connect(s.gcs_port)
        arm_and_take_off(g)
        wait(g, "HEARTBEAT", 60, lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        ob = connect(s.offboard_port)
        wait(ob, "HEARTBEAT", 10)
        rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        for _ in range(5):  # a stream first, then the switch (as PX4)
            _send(ob, rel, 2.0, 0.0, 1.5)
            time.sleep(0.01)
        assert command(ob, mav.MAV_CMD_DO_SET_MODE, CM, 6, 0) == mav.MAV_RESULT_ACCEPTED
        near = _fly(ob, rel, 2.0, 1.5, (2.0, 0.0, -1.5), 0.3)
        assert max(abs(p[1]) for p in near) < 0.3
        # AMSL (GLOBAL_INT): 2.5 m above the geo origin at home altitude
        _fly(ob, mav.MAV_FRAME_GLOBAL_INT, 2.0, HOME[2] + 2.5, (2.0, 0.0, -2.5), 0.3)
        # terrain frame: above home (the ground is flat)
        _fly(ob, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT, 2.0, 1.5, (2.0, 0.0, -1.5), 0.3)
        # bad ones are ignored (latitude out of range, NaN altitude, a frame PX4 refuses):
        # the stream stops counting, the vehicle holds after COM_OF_LOSS_T, where it was
        for _ in range(20):
            ob.mav.set_position_target_global_int_send(0, 1, 1, rel, POS_YAW, 95 * 10**7, 0,
                                                       1.5, 0, 0, 0, 0, 0, 0, 0.0, 0)
            _send(ob, rel, 2.0, 0.0, NAN)
            _send(ob, mav.MAV_FRAME_LOCAL_NED, -5.0, 0.0, 1.5)
            time.sleep(0.01)
        wait(ob, "STATUSTEXT", 30, lambda t: "Offboard setpoints lost" in t.text)
        p = ned(wait(ob, "LOCAL_POSITION_NED"))
        assert math.dist(p, (2.0, 0.0, -1.5)) < 0.3, p
        ob.close()
        g.close()
