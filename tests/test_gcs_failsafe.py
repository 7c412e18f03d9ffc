"""GCS link loss (PX4's NAV_DLL_ACT, COM_DL_LOSS_T) over a real lockstep SITL pair.

A pymavlink ground station sends HEARTBEATs (type GCS) from a thread, stops them in
flight and starts them again: with NAV_DLL_ACT = 0 nothing but the messages happens;
with 2 the vehicle returns, and a mode the user picks afterwards stands; with 3 it lands.
Timeouts count simulated seconds (lockstep), so COM_DL_LOSS_T = 1 s is short in wall time.
"""

from __future__ import annotations

import math
import threading
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from test_gcs_support import (
    arm_and_take_off,
    command,
    connect,
    ned,
    ready_commander,
    set_param,
    sitl,
    wait,
    wait_prearm,
)

from fomav.commander.modes import Mode
from fomav.control.base import VehicleState

pytestmark = pytest.mark.gcs

NAN = math.nan
CM = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


class Heartbeats:
    """A GCS heartbeat every 20 ms wall (lockstep runs several times faster than real time)."""

    def __init__(self, m, period: float = 0.02):
        self.m, self.period = m, period
        self.on = threading.Event()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.on.set()
        self.thread.start()

    def _run(self) -> None:
        while not self.stop.is_set():
            if self.on.is_set():
                self.m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            time.sleep(self.period)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(1.0)


def _text(m, part: str, timeout: float = 20.0) -> None:
    wait(m, "STATUSTEXT", timeout, lambda t: part in t.text)


def _mode(m, mode: Mode, timeout: float = 20.0) -> None:
    wait(m, "HEARTBEAT", timeout, lambda h: h.custom_mode == mode.custom_mode)


def _sim_seconds(m, seconds: float) -> list[int]:
    """Custom modes seen in heartbeats over ``seconds`` of simulated time."""
    t0 = wait(m, "ATTITUDE").time_boot_ms
    modes = []
    while True:
        msg = wait(m, ["ATTITUDE", "HEARTBEAT"])
        if msg.get_type() == "HEARTBEAT":
            modes.append(msg.custom_mode)
        elif msg.time_boot_ms - t0 >= seconds * 1e3:
            return modes


def test_gcs_link_loss_none_then_rtl_then_user_mode_then_land() -> None:
    with sitl() as s:
        m = connect(s.gcs_port)
        hb = Heartbeats(m)
        try:
            wait_prearm(m)
            set_param(m, "COM_DL_LOSS_T", 1, int32=True)
            arm_and_take_off(m)
            _mode(m, Mode.LOITER, 30)
            # NAV_DLL_ACT = 0 (the default): lost and regained are said, the mode stays
            hb.on.clear()
            _text(m, "Connection to ground station lost")
            modes = _sim_seconds(m, 2.0)
            assert modes and set(modes) == {Mode.LOITER.custom_mode}, modes
            hb.on.set()
            _text(m, "Connection to ground station regained")
            # NAV_DLL_ACT = 2: return to launch
            set_param(m, "NAV_DLL_ACT", 2, int32=True)
            hb.on.clear()
            _text(m, "Connection to ground station lost")
            _mode(m, Mode.RTL, 5)
            # the user takes over (a command without heartbeats): the choice stands
            assert command(m, mav.MAV_CMD_DO_SET_MODE, CM, 4, 3) == mav.MAV_RESULT_ACCEPTED
            _mode(m, Mode.LOITER, 5)
            modes = _sim_seconds(m, 2.0)
            assert set(modes) == {Mode.LOITER.custom_mode}, modes
            hb.on.set()
            _text(m, "Connection to ground station regained")
            # NAV_DLL_ACT = 3: land, touch down, auto-disarm
            set_param(m, "NAV_DLL_ACT", 3, int32=True)
            hb.on.clear()
            _text(m, "Connection to ground station lost")
            _mode(m, Mode.LAND, 5)
            wait(m, "HEARTBEAT", 120, lambda h: not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            p = ned(wait(m, "LOCAL_POSITION_NED"))
            assert abs(p[2]) < 0.15, p
        finally:
            hb.close()
            m.close()


def test_no_gcs_ever_seen_no_loss_and_landed_loss_acts_only_in_the_air() -> None:
    c = ready_commander()
    wall = [0.0]
    c.wall = lambda: wall[0]  # as the FC sets it (time.monotonic), here by hand
    c.p.set("NAV_DLL_ACT", 3)
    c.p.set("COM_DL_LOSS_T", 5)  # shorter than COM_DISARM_PRFLT (10 s)
    c.update(100.0, VehicleState(t=100.0))
    assert not c.gcs_lost  # no ground station was ever seen
    c.gcs_heartbeat(100.0)
    assert c.command(100.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, [1, 0, 0, 0, 0, 0, 0]) == \
        mav.MAV_RESULT_ACCEPTED
    c.update(106.0, VehicleState(t=106.0))  # 6 s simulated, but no wall time: a fast
    assert not c.gcs_lost  # lockstep run outpacing a GCS's 1 Hz heartbeat is no loss
    wall[0] = 6.0
    c.update(106.0, VehicleState(t=106.0))  # lost, but on the ground: nothing to do yet
    assert c.gcs_lost and c.mode == Mode.READY and c.armed
    c.command(106.0, mav.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, NAN, NAN, NAN, NAN])
    assert c.mode == Mode.TAKEOFF
    c.update(106.1, VehicleState(t=106.1, pos=(0.0, 0.0, 0.5)))  # airborne, still lost: land
    assert c.mode == Mode.LAND
    assert any("Failsafe" in text for _, text in c.events)
