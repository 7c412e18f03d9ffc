"""MAVSDK (the native ``mavsdk`` binding, v4) flies the real SITL pair in real time.

Discover, telemetry (position, attitude, armed, flight mode, in-air, health), get/set a
float parameter, arm, take off to 2 m (relative altitude past 1.5 m), offboard attitude
for a few seconds, land, disarm. Bounded in time; the pair is always stopped.
"""

from __future__ import annotations

import time

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.offboard import Attitude, Offboard  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402
from test_gcs_support import sitl, until  # noqa: E402

from fomav.control.airframe import load_airframe  # noqa: E402

pytestmark = [pytest.mark.gcs, pytest.mark.realtime, pytest.mark.two_at_once]




def test_mavsdk_flies_the_sitl_pair() -> None:
    af = load_airframe()
    hover = af.hover_thrust / af.thrust_max  # normalised thrust that holds the vehicle
    with sitl(realtime=True, rate=250) as s:
        sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            sdk.add_any_connection(f"udpin://127.0.0.1:{s.offboard_port}")
            system = sdk.first_autopilot(20.0)
            assert system is not None, "no autopilot discovered"
            tel, action, param = Telemetry(system), Action(system), Param(system)
            off = Offboard(system)
            until(lambda: tel.health().is_armable, 30, "armable")
            h = tel.health()
            assert h.is_gyrometer_calibration_ok and h.is_accelerometer_calibration_ok
            assert h.is_global_position_ok and h.is_home_position_ok
            pos = tel.position()
            assert abs(pos.latitude_deg - 47.397742) < 1e-4 and abs(pos.relative_altitude_m) < 0.3
            att = tel.attitude_euler()
            assert abs(att.roll_deg) < 5 and abs(att.pitch_deg) < 5
            assert not tel.armed() and not tel.in_air()
            assert tel.flight_mode() == FlightMode.READY
            assert abs(param.get_param_float("MIS_TAKEOFF_ALT") - 2.5) < 1e-6
            param.set_param_float("FOR_Z_K1", 2.2)
            assert abs(param.get_param_float("FOR_Z_K1") - 2.2) < 1e-6
            action.set_takeoff_altitude(2.0)  # MIS_TAKEOFF_ALT, used by NAV_TAKEOFF's NaN
            action.arm()
            until(tel.armed, 5, "armed")
            action.takeoff()
            until(lambda: tel.position().relative_altitude_m > 1.5, 30, "1.5 m")
            until(tel.in_air, 5, "in air")
            until(lambda: tel.flight_mode() == FlightMode.HOLD, 20, "hold after takeoff")
            z0 = tel.position().relative_altitude_m
            off.set_attitude(Attitude(0.0, 0.0, 0.0, hover))
            off.start()
            assert tel.flight_mode() == FlightMode.OFFBOARD or until(
                lambda: tel.flight_mode() == FlightMode.OFFBOARD, 3, "offboard")
            t_end = time.monotonic() + 4.0
            rolls = []
            while time.monotonic() < t_end:
                off.set_attitude(Attitude(8.0, 0.0, 0.0, hover / 0.99))
                rolls.append(tel.attitude_euler().roll_deg)
                time.sleep(0.05)
            off.set_attitude(Attitude(0.0, 0.0, 0.0, hover))
            assert max(rolls[-20:]) > 6.0 and min(rolls[-20:]) < 10.0, rolls[-20:]
            z1 = tel.position().relative_altitude_m
            assert z1 > 0.8, (z0, z1)
            off.stop()
            action.land()
            until(lambda: not tel.in_air(), 40, "landed")
            until(lambda: not tel.armed(), 20, "auto-disarmed")
        finally:
            sdk.destroy()
