"""PX4's simple geofence (GF_MAX_VER_DIST, GF_MAX_HOR_DIST, GF_ACTION) over a real lockstep
SITL pair driven by pymavlink: one flight breaches the altitude limit (hold there), then
the distance limit (return to launch, land, disarm); plus the commander alone for the
warning-only action and the re-arming of the check once back inside."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import (
    command,
    connect,
    latlon,
    ned,
    ready_commander,
    set_param,
    sitl,
    wait,
    wait_prearm,
)

from fomav.commander.modes import Mode
from fomav.control.base import VehicleState

NAN = math.nan
FENCE = mav.MAV_SYS_STATUS_GEOFENCE


def _reposition(m, north: float, east: float, alt: float) -> None:
    lat, lon = latlon(north, east)
    m.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mav.MAV_CMD_DO_REPOSITION,
                           0, 0, -1, 0, 0, NAN, round(lat * 1e7), round(lon * 1e7), alt)
    assert wait(m, "COMMAND_ACK", cond=lambda a: a.command == mav.MAV_CMD_DO_REPOSITION
                ).result == mav.MAV_RESULT_ACCEPTED


@pytest.mark.gcs
def test_geofence_altitude_hold_then_distance_return() -> None:
    with sitl() as s:
        m = connect(s.gcs_port)
        wait_prearm(m)
        set_param(m, "MIS_TAKEOFF_ALT", 1.5)
        set_param(m, "GF_MAX_VER_DIST", 3.0)
        set_param(m, "GF_ACTION", 2, int32=True)  # hold
        st = wait(m, "SYS_STATUS")
        assert st.onboard_control_sensors_present & FENCE and \
            st.onboard_control_sensors_health & FENCE
        assert command(m, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(m, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, NAN) == \
            mav.MAV_RESULT_ACCEPTED
        wait(m, "HEARTBEAT", 60, lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        # climb towards 6 m: the fence at 3 m holds the vehicle just above it
        _reposition(m, 0.0, 0.0, 6.0)
        wait(m, "STATUSTEXT", 30, lambda t: "Geofence exceeded: max altitude" in t.text)
        wait(m, "SYS_STATUS", 5, lambda st: not st.onboard_control_sensors_health & FENCE)
        wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == Mode.LOITER.custom_mode)
        zs = [-ned(wait(m, "LOCAL_POSITION_NED"))[2] for _ in range(40)]  # 8 s simulated
        assert max(zs) < 4.0 and 3.0 <= zs[-1] < 3.8, zs
        # now the distance: 3 m from home, return to launch on a breach
        set_param(m, "GF_MAX_VER_DIST", 0.0)
        set_param(m, "GF_MAX_HOR_DIST", 3.0)
        set_param(m, "GF_ACTION", 3, int32=True)
        _reposition(m, 6.0, 0.0, 2.0)
        wait(m, "STATUSTEXT", 60, lambda t: "Geofence exceeded: max distance" in t.text)
        wait(m, "HEARTBEAT", 5, lambda h: h.custom_mode == Mode.RTL.custom_mode)
        p = ned(wait(m, "LOCAL_POSITION_NED"))
        assert 3.0 <= math.hypot(p[0], p[1]) < 4.0, p
        wait(m, "HEARTBEAT", 120, lambda h: not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
        p = ned(wait(m, "LOCAL_POSITION_NED"))
        assert math.hypot(p[0], p[1]) < 0.3 and abs(p[2]) < 0.15, p
        m.close()


def test_warning_only_and_the_check_rearms_inside() -> None:
    c = ready_commander()
    c.p.set("GF_MAX_HOR_DIST", 2.0)
    c.p.set("GF_ACTION", 1)
    assert c.command(0.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_ACCEPTED
    c.command(0.0, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN])
    c.update(1.0, VehicleState(t=1.0, pos=(2.5, 0.0, 1.0)))
    assert c.fence_breached and c.mode == Mode.TAKEOFF  # a warning, no action
    assert sum("Geofence exceeded" in text for _, text in c.events) == 1
    c.update(1.1, VehicleState(t=1.1, pos=(2.6, 0.0, 1.0)))  # still out: said once
    assert sum("Geofence exceeded" in text for _, text in c.events) == 1
    c.p.set("GF_ACTION", 5)
    c.update(1.2, VehicleState(t=1.2, pos=(1.0, 0.0, 1.0)))  # back inside
    assert not c.fence_breached
    c.update(1.3, VehicleState(t=1.3, pos=(0.0, 2.5, 1.0)))  # out again: land now
    assert c.fence_breached and c.mode == Mode.LAND
