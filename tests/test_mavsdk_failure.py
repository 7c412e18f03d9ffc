"""MAVSDK's failure plugin against the real-time SITL pair, as a PX4 SITL user injects failures.

GPS off in flight: the position stays valid while the estimator dead-reckons, goes
invalid within ``EKF2_NOAID_TOUT`` + 2 s (``health.is_global_position_ok``), the
position-loss failsafe brings the vehicle down (Descend, reported as LAND) and it
disarms by itself; GPS ok brings the position back and the failsafe is not undone.
A motor off in hover is logged on both sides (the FC's forward, the simulator's
ACK) and the flight shows it. Bounded in time; the pair is always stopped.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import pytest

mavsdk = pytest.importorskip("mavsdk")

from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.failure import (  # noqa: E402
    Failure,
    FailureError,
    FailureResult,
    FailureType,
    FailureUnit,
)
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402
from test_gcs_support import sitl, until  # noqa: E402

from fomav.log import open_log  # noqa: E402

pytestmark = [pytest.mark.gcs, pytest.mark.realtime, pytest.mark.two_at_once]

NOAID_TOUT = 5.0  # s, EKF2_NOAID_TOUT's default




def _fly(s, log: Path):
    """MAVSDK connected, failure injection enabled, hovering at 2 m in HOLD."""
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{s.offboard_port}")
    system = sdk.first_autopilot(20.0)
    assert system is not None, "no autopilot discovered"
    tel, action, param = Telemetry(system), Action(system), Param(system)
    until(lambda: tel.health().is_armable, 30, "armable")
    assert param.get_param_int("SYS_FAILURE_EN") == 0  # PX4's default: disabled
    with pytest.raises(FailureError) as refused:
        Failure(system).inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
    # DISABLED: the plugin read SYS_FAILURE_EN = 0 itself; DENIED: PX4's (our) answer
    assert refused.value.result in (FailureResult.DISABLED, FailureResult.DENIED)
    param.set_param_int("SYS_FAILURE_EN", 1)
    failure = Failure(system)  # as PX4 users do: the plugin made once it is enabled
    action.set_takeoff_altitude(2.0)
    action.arm()
    action.takeoff()
    until(lambda: tel.position().relative_altitude_m > 1.7, 30, "1.7 m")
    until(lambda: tel.flight_mode() == FlightMode.HOLD, 20, "hold after takeoff")
    return sdk, tel, failure


def _events(log: Path) -> list[tuple[float, str, str]]:
    return [(t * 1e-9, o["name"], o["message"])
            for _, t, o in open_log(log).decoded(["/events"])]


def test_gps_off_in_flight_descends_disarms_and_gps_ok_brings_the_position_back(
        tmp_path) -> None:
    log = tmp_path / "flight.mcap"
    with sitl(realtime=True, rate=250, log=log) as s:
        sdk, tel, failure = _fly(s, log)
        try:
            assert tel.health().is_global_position_ok
            failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
            t_off = time.monotonic()
            time.sleep(NOAID_TOUT - 1.5)  # dead reckoning: still a position
            assert tel.health().is_global_position_ok and tel.armed()
            until(lambda: not tel.health().is_global_position_ok, 2.0 + 1.5 + 1.0,
                   "position invalid")
            lost = time.monotonic() - t_off
            assert lost <= NOAID_TOUT + 2.0, lost
            until(lambda: tel.flight_mode() == FlightMode.LAND, 5, "Descend (LAND)")
            until(lambda: not tel.in_air(), 30, "down")
            until(lambda: not tel.armed(), 10, "disarmed by itself")
            failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
            t_ok = time.monotonic()
            until(lambda: tel.health().is_global_position_ok, 5, "position back")
            back = time.monotonic() - t_ok
            assert tel.flight_mode() == FlightMode.LAND  # the failsafe stays
        finally:
            sdk.destroy()
    events = _events(log)
    said = [m for _, _, m in events]
    assert any(m.startswith("CMD_INJECT_FAILURE, gps off") for m in said)
    assert sum(n == "sim" and "ACCEPTED" in m for _, n, m in events) == 2  # off, ok
    failsafe = [t for t, n, m in events if n == "commander" and "switching to Descend" in m]
    applied = [t for t, n, m in events if n == "sim"]
    assert len(failsafe) == 1 and failsafe[0] - applied[0] == pytest.approx(
        NOAID_TOUT + 1.0, abs=0.3)  # EKF2_NOAID_TOUT, then COM_POS_FS_DELAY
    assert "Disarmed by landing" in said
    print(f"position invalid {lost:.2f} s after GPS off (wall), back {back:.2f} s after ok")


def test_motor_off_in_hover_is_logged_and_brings_the_vehicle_down(tmp_path) -> None:
    log = tmp_path / "flight.mcap"
    with sitl(realtime=True, rate=250, log=log) as s:
        sdk, tel, failure = _fly(s, log)
        try:
            with pytest.raises(FailureError) as bad:  # PX4: motor wrong fakes ESC telemetry
                failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.WRONG, 1)
            assert bad.value.result == FailureResult.UNSUPPORTED
            failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1)
            time.sleep(2.0)
        finally:
            sdk.destroy()
    events = _events(log)
    applied = [t for t, n, m in events if n == "sim" and "ACCEPTED" in m]
    assert len(applied) == 1
    assert any(n == "fc" and m.startswith("CMD_INJECT_FAILURE, motor off (instance 1)")
               for _, n, m in events)
    truth = [(t * 1e-9, o) for _, t, o in open_log(log).decoded(["/sim/truth"])]
    before = [o for t, o in truth if applied[0] - 1.0 <= t < applied[0]]
    after = [o for t, o in truth if applied[0] <= t <= applied[0] + 1.5]
    assert before and after

    def tilt(o) -> float:
        phi, theta = o["euler"][0], o["euler"][1]
        return math.degrees(max(abs(phi), abs(theta)))

    assert max(tilt(o) for o in before) < 10.0  # hovering level
    z0 = before[-1]["pos"][2]
    assert max(tilt(o) for o in after) > 45.0 or \
        min(o["pos"][2] for o in after) < z0 - 0.5  # tumbling or falling
