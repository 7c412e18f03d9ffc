"""The commander on its own: arming checks, result codes, modes, offboard, smooth legs."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from fomav.commander.commander import ESTIMATOR_SETTLE, Commander
from fomav.commander.modes import Mode, decode_custom_mode, px4_custom_mode
from fomav.commander.trajectory import PEAK_V, Descent, Leg
from fomav.control import controller_class, resolve_gains
from fomav.control.base import VehicleState
from fomav.mission.plan import Geo
from fomav.params.table import build_store, builtin_trees

NAN = math.nan
ACC, TMP, DEN = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_TEMPORARILY_REJECTED, \
    mav.MAV_RESULT_DENIED
GEO = Geo(47.397742, 8.545594, 488.0)


def _cmdr(ready: bool = True) -> Commander:
    store = build_store(builtin_trees("foritsm", resolve_gains(controller_class("foritsm"),
                                                               None)), 500.0)
    c = Commander(store, GEO, hover_thrust=4.76, thrust_max=14.3)
    h = c.health
    h.estimator_ready = h.sensors_ok = h.gps_ok = ready
    c.update(-5.0, VehicleState(t=-5.0))  # the estimate has settled by t = 0
    c.update(0.0, VehicleState(t=0.0))
    return c


def _p(*vals: float) -> list[float]:
    return [*vals, *([0.0] * (7 - len(vals)))]


def test_px4_mode_encoding() -> None:
    assert Mode.LOITER.custom_mode == px4_custom_mode(4, 3) == (4 << 16) | (3 << 24)
    assert Mode.OFFBOARD.custom_mode == 6 << 16 and Mode.POSCTL.custom_mode == 3 << 16
    for m in Mode:
        assert decode_custom_mode(m.custom_mode) is m


def test_arming_needs_the_prearm_checks_and_is_shown_in_base_mode() -> None:
    c = _cmdr(ready=False)
    assert c.command(0.1, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1)) == TMP
    assert any("Preflight Fail" in text for _, text in c.events)
    assert not c.armed and not c.base_mode() & mav.MAV_MODE_FLAG_SAFETY_ARMED
    c.health.estimator_ready = c.health.sensors_ok = c.health.gps_ok = True
    c.update(0.2, VehicleState(t=0.2))
    assert c.command(0.2, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1)) == TMP  # not settled yet
    c.update(0.2 + ESTIMATOR_SETTLE, VehicleState(t=0.2, vel=(0.5, 0.0, 0.0)))
    assert c.command(0.3, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1)) == TMP  # still moving
    c.update(0.2 + ESTIMATOR_SETTLE, VehicleState(t=0.2))
    assert c.command(0.2, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1)) == ACC
    assert c.armed and c.base_mode() & mav.MAV_MODE_FLAG_SAFETY_ARMED and c.idle
    assert c.command(0.3, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(7)) == DEN  # not 0/1


def _said(c: Commander) -> list[tuple[int, str]]:
    out = list(c.events)
    c.events.clear()
    return out


def test_takeoff_altitudes_follow_px4s_navigator() -> None:
    """PX4's Takeoff::set_takeoff_position: never refused for the altitude; the minimum is
    the current altitude + MIS_TAKEOFF_ALT, said as info when no altitude is given and as
    critical when the one given is more than 0.1 m below it."""
    minimum = "Using minimum takeoff altitude: 3.00 m"
    crit, info = mav.MAV_SEVERITY_CRITICAL, mav.MAV_SEVERITY_INFO
    c = _cmdr()
    c.p.set("MIS_TAKEOFF_ALT", 3.0)
    assert c.command(0.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, NAN)) == TMP
    c.command(0.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1))
    _said(c)
    cases = [  # param7 (AMSL, home at 488 m) -> altitude above home, what is said
        (NAN, 3.0, [(info, minimum)]), (math.inf, 3.0, [(info, minimum)]),
        (-math.inf, 3.0, [(info, minimum)]),
        (2.0, 3.0, [(crit, minimum)]),  # MAVProxy's "takeoff 2": 486 m below home
        (488.1, 3.0, [(crit, minimum)]), (490.95, 3.0, []),  # within 0.1 m: no complaint
        (493.0, 5.0, []), (-1e30, 3.0, [(crit, minimum)]),
        (488.0 + 5000.0, 1000.0, [(mav.MAV_SEVERITY_WARNING,
                                   "Takeoff altitude limited to 1000 m above home")]),
    ]
    for alt, above_home, said in cases:
        assert c.command(1.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, alt)) == ACC
        assert abs(c.seg.p1[2] - above_home) < 1e-9, alt
        assert [e for e in _said(c) if not e[1].startswith("Takeoff to")] == said, alt
    assert c.mode == Mode.TAKEOFF and not c.idle and c.reset_pending
    # COMMAND_INT reads z in its frame (relative here): 2 m above home -> the minimum
    rel = mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert c.command(1.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, 2.0), rel) == ACC
    assert abs(c.seg.p1[2] - 3.0) < 1e-9 and _said(c)[0] == (crit, minimum)
    assert c.command(1.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, 4.0), rel) == ACC
    assert abs(c.seg.p1[2] - 4.0) < 1e-9
    # in the air the minimum is MIS_TAKEOFF_ALT above where the vehicle is, not home
    c.update(2.0, VehicleState(t=2.0, pos=(0.0, 0.0, 4.0)))
    assert c.command(2.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, NAN)) == ACC
    assert abs(c.seg.p1[2] - 7.0) < 1e-9


def test_modes_unknown_unsupported_and_not_yet_possible() -> None:
    c = _cmdr()
    cm = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, 42, 0)) == DEN  # unknown
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, 1, 0)) == DEN  # MANUAL: not flown
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, NAN, 0)) == DEN
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(0, 4, 3)) == DEN  # no custom flag
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, 4, 4)) == TMP  # no mission
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, 6, 0)) == TMP  # no setpoints
    assert c.command(0.0, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, _p()) == TMP  # landed
    assert c.command(0.0, mav.MAV_CMD_DO_SET_MODE, _p(cm, 3, 0)) == ACC
    assert c.mode == Mode.POSCTL and c.custom_mode() == 3 << 16
    assert c.command(0.0, 31337, _p()) is None  # the caller answers UNSUPPORTED


def _fly_up(c: Commander) -> float:
    c.command(0.0, mav.MAV_CMD_COMPONENT_ARM_DISARM, _p(1))
    c.command(0.0, mav.MAV_CMD_NAV_TAKEOFF, _p(0, 0, 0, NAN, NAN, NAN, NAN))
    t = 0.0
    while c.mode == Mode.TAKEOFF and t < 30:
        t += 0.01
        r = c.reference(t)
        c.update(t, VehicleState(t=t, pos=r.pos, vel=r.vel))
    assert c.mode == Mode.LOITER
    return t


def test_offboard_needs_a_stream_and_falls_back_to_hold_when_it_stops() -> None:
    c = _cmdr()
    t = _fly_up(c)
    cm = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    c.offboard_position(t, (1.0, 0.0, 2.0), None, None, 0.0, None)
    late = t + 1.5 * c.p.value("COM_OF_LOSS_T")
    assert c.command(late, mav.MAV_CMD_DO_SET_MODE, _p(cm, 6, 0)) == TMP  # stream too old
    c.offboard_position(t + 0.05, (1.0, 0.0, 2.0), None, None, 0.0, None)
    assert c.command(t + 0.05, mav.MAV_CMD_DO_SET_MODE, _p(cm, 6, 0)) == ACC
    assert c.reference(t + 0.06).pos == (1.0, 0.0, 2.0)
    c.offboard_attitude(t + 0.1, (0.1, -0.05, 0.3), None, 5.0)
    c.update(t + 0.1, c.state)
    c.reference(t + 0.1)
    assert c.attitude_target == (0.1, -0.05, 5.0)
    timeout = c.p.value("COM_OF_LOSS_T")
    c.update(t + 0.1 + timeout * 0.9, c.state)
    assert c.mode == Mode.OFFBOARD
    c.update(t + 0.2 + timeout, c.state)
    assert c.mode == Mode.LOITER and c.reference(t + 0.3 + timeout).vel == (0.0, 0.0, 0.0)
    assert c.attitude_target is None
    assert any("lost" in text for _, text in c.events)


def test_landing_is_detected_and_the_vehicle_disarms() -> None:
    c = _cmdr()
    t = _fly_up(c)
    assert c.command(t, mav.MAV_CMD_NAV_LAND, _p(0, 0, 0, NAN, NAN, NAN, NAN)) == ACC
    assert c.landed == mav.MAV_LANDED_STATE_LANDING
    z = c.state.pos[2]
    while c.armed and t < 60:
        t += 0.01
        r = c.reference(t)
        z = max(0.0, r.pos[2])  # the ground stops the vehicle
        c.update(t, VehicleState(t=t, pos=(0.0, 0.0, z), vel=(0, 0, r.vel[2] if z > 0 else 0)),
                 thrust=4.76 if z > 0 else 1.0)
    assert not c.armed and c.landed == mav.MAV_LANDED_STATE_ON_GROUND
    assert any("Landing detected" in text for _, text in c.events)


def test_legs_respect_speed_and_acceleration_limits_and_are_smooth() -> None:
    leg = Leg.plan((0, 0, 1), (3, 4, 1), 2.0, v_max=1.0, a_max=0.5, yaw0=3.0, yaw1=-3.0)
    assert abs(leg.duration - PEAK_V * 5.0) < 1e-9  # speed-limited
    speeds = []
    for k in range(0, 1001):
        r = leg.sample(2.0 + leg.duration * k / 1000)
        speeds.append(math.hypot(*r.vel))
        assert math.hypot(*r.acc) <= 0.5 + 1e-9
    assert max(speeds) <= 1.0 + 1e-9 and speeds[0] == 0.0 and speeds[-1] == 0.0
    assert leg.sample(leg.t_end).pos == (3.0, 4.0, 1.0)
    assert abs(leg.yaw1 - leg.yaw0) < math.pi  # the short way round
    d = Descent((0, 0, 2), 0.0, 0.5, ramp=1.0)
    a, b = d.sample(0.999999), d.sample(1.000001)
    assert abs(a.pos[2] - b.pos[2]) < 1e-5 and abs(a.vel[2] - b.vel[2]) < 1e-4
    assert d.sample(5.0).vel[2] == -0.5


def test_offboard_loss_counts_wall_time_too_when_the_fc_keeps_it() -> None:
    """In the FC (wall clock set) a stream is lost only when silent in simulated *and*
    wall time: lockstep at ~10x must not drop a 10 Hz offboard program."""
    c = _cmdr()
    wall = [0.0]
    c.wall = lambda: wall[0]
    t = _fly_up(c)
    cm = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    c.offboard_position(t, (1.0, 0.0, 2.0), None, None, 0.0, None)
    assert c.command(t, mav.MAV_CMD_DO_SET_MODE, _p(cm, 6, 0)) == ACC
    timeout = c.p.value("COM_OF_LOSS_T")
    c.update(t + 3 * timeout, c.state)  # simulated time ran on, wall time did not
    assert c.mode == Mode.OFFBOARD
    wall[0] = 1.5 * timeout
    c.update(t + 3 * timeout + 0.01, c.state)
    assert c.mode == Mode.LOITER
