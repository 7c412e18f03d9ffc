"""MAV_CMD decoding: COMMAND_LONG / COMMAND_INT, DO_SET_MODE, MISSION_SET_CURRENT -> commander.

Each function takes the commander (:class:`~fomav.commander.port.CommanderPort`),
checks the parameters (a value that can never be right is ``DENIED``),
converts positions and altitudes from the command's frame to the paper's world
frame, and asks the commander's state machine for the change, whose answer
(``ACCEPTED`` or ``TEMPORARILY_REJECTED``) it returns. It changes no state of
its own; :class:`~fomav.commander.commander.Commander` calls it from
:meth:`~fomav.commander.commander.Commander.command`, ``set_mode``,
``set_mission_current`` and ``global_position``.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mav

from fomav.commander.modes import KNOWN_UNSUPPORTED, ON_GROUND, Mode, decode
from fomav.commander.port import ACCEPTED, DENIED, TEMP_REJECTED, CommanderPort
from fomav.commander.trajectory import Vec3
from fomav.mission import plan
from mavshared import frames as fr

FORCE_MAGIC = 21196  # param2 of COMPONENT_ARM_DISARM: force (PX4, ArduPilot)


def _finite(*xs: float) -> bool:
    return all(isinstance(x, int | float) and math.isfinite(x) for x in xs)


def command(c: CommanderPort, t: float, cmd: int, p: list[float],
            frame: int | None = None) -> int | None:
    """COMMAND_LONG/INT ``cmd`` with params ``p[0..6]``; None = not the commander's."""
    if cmd == mav.MAV_CMD_COMPONENT_ARM_DISARM:
        if p[0] == 1.0:
            return c.arm(t, force=p[1] == FORCE_MAGIC)
        if p[0] == 0.0:
            return c.disarm("external command", force=p[1] == FORCE_MAGIC)
        return DENIED
    if cmd == mav.MAV_CMD_NAV_TAKEOFF:
        return _takeoff(c, t, p, frame)
    if cmd == mav.MAV_CMD_NAV_LAND:
        return _land(c, t, p, frame)
    if cmd == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        return c.enter(t, Mode.RTL)
    if cmd == mav.MAV_CMD_DO_SET_MODE:
        if not _finite(p[0]) or not int(p[0]) & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED
        return set_mode(c, t, p[1], p[2])
    if cmd == mav.MAV_CMD_DO_REPOSITION:
        return _reposition(c, t, p, frame)
    if cmd == mav.MAV_CMD_MISSION_START:
        return _mission_start(c, t, p)
    if cmd == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
        return set_mission_current(c, p[0])
    if cmd == mav.MAV_CMD_DO_CHANGE_SPEED:
        if not _finite(p[1]) or not 0.1 <= p[1] <= 10.0:
            return DENIED if _finite(p[1]) and p[1] != -1 else ACCEPTED
        c.p.set("MPC_XY_CRUISE", p[1])
        return ACCEPTED
    if cmd == mav.MAV_CMD_INJECT_FAILURE:
        return c.inject_failure(p)
    if cmd == mav.MAV_CMD_DO_SET_HOME:
        if p[0] == 1.0:
            c.set_home(c.here()[0])
            return ACCEPTED
        target = _target(c, p, frame, need_alt=True)
        if target is None:
            return DENIED
        c.set_home(target)
        return ACCEPTED
    return None


def set_mode(c: CommanderPort, t: float, main: float, sub: float) -> int:
    """DO_SET_MODE / SET_MODE with PX4's main and sub mode."""
    if not _finite(main, sub) or main != int(main) or sub != int(sub):
        return DENIED
    mode = decode(int(main), int(sub))
    if mode is None:
        if int(main) in KNOWN_UNSUPPORTED:
            c.say(f"Mode {int(main)}/{int(sub)} is not available in fomav",
                  mav.MAV_SEVERITY_WARNING)
        return DENIED
    return c.enter(t, mode)


def set_mission_current(c: CommanderPort, seq: float) -> int:
    """MISSION_SET_CURRENT / DO_SET_MISSION_CURRENT: item ``seq`` of the mission (or 0)."""
    if not _finite(seq) or seq != int(seq) or not 0 <= seq < max(len(c.mission), 1):
        return DENIED
    c.set_current_item(int(seq))
    return ACCEPTED


def _mission_start(c: CommanderPort, t: float, p: list[float]) -> int:
    """MISSION_START from item param1 (0 or not a valid index but NaN: the current one)."""
    if not c.mission:
        return TEMP_REJECTED
    first = p[0]
    if _finite(first) and first == int(first) and 0 <= first < len(c.mission):
        return c.start_mission(t, int(first))
    if _finite(first) and first != 0:
        return DENIED
    return c.start_mission(t, None)


def _takeoff(c: CommanderPort, t: float, p: list[float], frame: int | None) -> int:
    """NAV_TAKEOFF: never refused for its altitude, as PX4 (:func:`takeoff_altitude`)."""
    if not c.armed:
        return TEMP_REJECTED
    requested = _alt_rel(c, p[6], frame) if _finite(p[6]) else None
    yaw = -math.radians(p[3]) if _finite(p[3]) else None
    c.takeoff(t, takeoff_altitude(c, requested), yaw)
    return ACCEPTED


def takeoff_altitude(c: CommanderPort, requested: float | None) -> float:
    """The takeoff altitude above home for ``requested`` (above home; None: not given or not
    finite), by PX4's rule (navigator ``Takeoff::set_takeoff_position``, v1.14).

    The minimum is the current altitude + ``MIS_TAKEOFF_ALT``. No altitude: the
    minimum, said as info. Below the minimum: the minimum, said as critical when
    more than 0.1 m below (MAVProxy's ``takeoff 2`` is 2 m AMSL, 486 m below home).
    PX4 climbs to any altitude above that; fomav stops at ``plan.MAX_ALT`` above
    home (the range of its missions and repositions) and says so.
    """
    tko = float(c.p.value("MIS_TAKEOFF_ALT"))
    minimum = c.alt() + tko
    said = f"Using minimum takeoff altitude: {tko:.2f} m"
    if requested is None:
        c.say(said)
        return minimum
    if requested < minimum:
        if requested < minimum - 0.1:  # PX4: no complaint within 10 cm
            c.say(said, mav.MAV_SEVERITY_CRITICAL)
        return minimum
    if requested > plan.MAX_ALT:
        c.say(f"Takeoff altitude limited to {plan.MAX_ALT:g} m above home",
              mav.MAV_SEVERITY_WARNING)
        return plan.MAX_ALT
    return requested


def _land(c: CommanderPort, t: float, p: list[float], frame: int | None) -> int:
    xy = None
    if _finite(p[4], p[5]) and not (p[4] == 0 and p[5] == 0):
        target = _target(c, [0, 0, 0, 0, p[4], p[5], math.nan], frame, need_alt=False)
        if target is None:
            return DENIED
        xy = (target[0], target[1])
    if not c.armed or c.landed == ON_GROUND:
        return c.enter(t, Mode.LAND)
    c.land(t, xy)
    return ACCEPTED


def _reposition(c: CommanderPort, t: float, p: list[float], frame: int | None) -> int:
    target = _target(c, p, frame, need_alt=False)
    if target is None:
        c.say("Reposition denied: invalid target", mav.MAV_SEVERITY_WARNING)
        return DENIED
    if not c.armed or c.landed == ON_GROUND:
        return TEMP_REJECTED
    speed = p[0] if _finite(p[0]) and 0.1 <= p[0] <= 10.0 else None
    yaw = -math.radians(p[3]) if _finite(p[3]) else None
    c.goto(t, target, yaw, speed)
    return ACCEPTED


# --- frames ------------------------------------------------------------------------------

def _alt_rel(c: CommanderPort, alt: float, frame: int | None) -> float:
    """Altitude param -> above home: AMSL in COMMAND_LONG (PX4), per frame in COMMAND_INT
    (above terrain = above home: the simulator's ground is flat at home altitude)."""
    if frame in plan.RELATIVE_FRAMES or frame in plan.TERRAIN_FRAMES:
        return alt
    if frame in plan.LOCAL_FRAMES:
        return -alt - c.home[2]
    return alt - c.geo.alt - c.home[2]


def _target(c: CommanderPort, p: list[float], frame: int | None, need_alt: bool
            ) -> Vec3 | None:
    """Position from params 5-7 (lat, lon, alt or local x, y, z); NaN keeps the current."""
    cur, _ = c.ref_end(c.t)
    lat, lon, alt = p[4], p[5], p[6]
    if frame in plan.LOCAL_FRAMES:
        n = lat if _finite(lat) else fr.paper_to_ned(cur)[0]
        e = lon if _finite(lon) else fr.paper_to_ned(cur)[1]
        d = alt if _finite(alt) else fr.paper_to_ned(cur)[2]
        pos = fr.ned_to_paper((n, e, d))
    else:
        if _finite(lat, lon):
            xy = _global_xy(c, lat, lon)
            if xy is None:
                return None
            x, y = xy
        elif math.isnan(lat) and math.isnan(lon):
            x, y = cur[0], cur[1]
        else:
            return None
        if _finite(alt):
            z = c.home[2] + _alt_rel(c, alt, frame)
        elif math.isnan(alt) and not need_alt:
            z = cur[2]
        else:
            return None
        pos = (x, y, z)
    if math.hypot(pos[0], pos[1]) > plan.MAX_RANGE:
        return None
    if not 0.1 <= pos[2] - c.home[2] <= plan.MAX_ALT:
        return None
    return pos


def _global_xy(c: CommanderPort, lat: float, lon: float) -> tuple[float, float] | None:
    """Latitude, longitude (deg) -> paper world x, y; None out of range or too far."""
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        return None
    x, y, _ = c.geo.to_local(lat, lon, 0.0)
    return (x, y) if math.hypot(x, y) <= plan.MAX_RANGE else None


def global_position(c: CommanderPort, lat: float, lon: float, alt: float,
                    frame: int) -> Vec3 | None:
    """Latitude, longitude (deg) and altitude per ``frame`` (GLOBAL: AMSL; RELATIVE_ALT,
    TERRAIN_ALT: above home) -> paper world position; None when not a valid place."""
    xy = _global_xy(c, lat, lon) if _finite(lat, lon, alt) else None
    return None if xy is None else (xy[0], xy[1], c.home[2] + _alt_rel(c, alt, frame))
