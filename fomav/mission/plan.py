"""Mission items: MAVLink ``MISSION_ITEM_INT`` / ``MISSION_ITEM`` -> validated local items.

A mission is accepted only whole: :func:`parse_item` names the first bad field
with the MAV_MISSION_RESULT code the protocol answers (so a GCS shows what was
wrong), and the protocol swaps the new mission in only after the last item
passed (:mod:`fomav.mission.protocol`).

Supported items: NAV_WAYPOINT (hold time param1), NAV_LOITER_UNLIM,
NAV_LOITER_TIME (param1 s), NAV_RETURN_TO_LAUNCH, NAV_LAND, NAV_TAKEOFF; frames
GLOBAL / GLOBAL_INT (altitude AMSL), GLOBAL_RELATIVE_ALT(_INT) (above home),
LOCAL_NED (metres from home, north-east-down; ``x, y`` scaled by 1e4 in the
``_INT`` message), and MISSION for items without a position (RTL). Positions are
converted to the paper's world frame (NWU, z up, metres from home) once, here,
through :mod:`mavshared.frames` and PX4's map projection.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import common as mav

from mavshared import frames as fr
from mavshared.units import MapProjection

Vec3 = tuple[float, float, float]

WAYPOINT = mav.MAV_CMD_NAV_WAYPOINT
LOITER_UNLIM = mav.MAV_CMD_NAV_LOITER_UNLIM
LOITER_TIME = mav.MAV_CMD_NAV_LOITER_TIME
RTL = mav.MAV_CMD_NAV_RETURN_TO_LAUNCH
LAND = mav.MAV_CMD_NAV_LAND
TAKEOFF = mav.MAV_CMD_NAV_TAKEOFF
SUPPORTED = (WAYPOINT, LOITER_UNLIM, LOITER_TIME, RTL, LAND, TAKEOFF)
NEEDS_POSITION = (WAYPOINT, LOITER_UNLIM, LOITER_TIME)

GLOBAL_FRAMES = (mav.MAV_FRAME_GLOBAL, mav.MAV_FRAME_GLOBAL_INT)
RELATIVE_FRAMES = (mav.MAV_FRAME_GLOBAL_RELATIVE_ALT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
LOCAL_FRAMES = (mav.MAV_FRAME_LOCAL_NED,)
# above terrain: the simulator's ground is flat at home altitude, so read as above home
TERRAIN_FRAMES = (mav.MAV_FRAME_GLOBAL_TERRAIN_ALT, mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)
MAX_ALT = 1000.0  # m above home: anything higher is a typo
MAX_RANGE = 1e5  # m from home


class ItemError(Exception):
    """A rejected item: ``result`` is the MAV_MISSION_RESULT to answer."""

    def __init__(self, result: int, text: str):
        super().__init__(text)
        self.result = result


@dataclass(frozen=True, slots=True)
class Item:
    """A validated mission item in the paper's frame; ``None`` parts mean "keep current"."""

    seq: int
    command: int
    x: float | None
    y: float | None
    z: float | None
    param1: float = 0.0
    yaw: float | None = None  # paper ψ (rad), None = keep
    raw: Any = None  # the MISSION_ITEM_INT as received (for download)


class Geo:
    """Home (the local origin) and the projection between lat/lon and local metres."""

    def __init__(self, lat: float, lon: float, alt: float):
        self.lat, self.lon, self.alt = lat, lon, alt
        self.proj = MapProjection(lat, lon)

    def to_local(self, lat: float, lon: float, alt_rel: float) -> Vec3:
        """Degrees and altitude above home -> paper world position (NWU, m)."""
        n, e = self.proj.project(lat, lon)
        return fr.ned_to_paper((n, e, -alt_rel))

    def to_global(self, pos: Vec3) -> tuple[float, float, float]:
        """Paper world position -> (lat deg, lon deg, altitude above home m)."""
        n, e, d = fr.paper_to_ned(pos)
        lat, lon = self.proj.reproject(n, e)
        return lat, lon, -d


def _num(v: Any) -> float:
    return float(v) if v is not None else math.nan


def parse_item(msg: Any, geo: Geo) -> Item:
    """One MISSION_ITEM_INT (``x, y`` int degE7) or MISSION_ITEM (float degrees) -> Item."""
    is_int = msg.get_type() == "MISSION_ITEM_INT"
    cmd, frame = int(msg.command), int(msg.frame)
    p1, p4 = _num(msg.param1), _num(msg.param4)
    if cmd not in SUPPORTED:
        raise ItemError(mav.MAV_MISSION_UNSUPPORTED,
                        f"item {msg.seq}: command {cmd} is not supported")
    yaw = None if not math.isfinite(p4) else -math.radians(p4)  # NED heading -> paper ψ
    if cmd == RTL:
        return Item(int(msg.seq), cmd, None, None, None, raw=msg)
    if cmd == LOITER_TIME and not (math.isfinite(p1) and 0.0 <= p1 <= 3600.0):
        raise ItemError(mav.MAV_MISSION_INVALID_PARAM1,
                        f"item {msg.seq}: loiter time {p1!r} s must be in [0, 3600]")
    if cmd == WAYPOINT and not (math.isfinite(p1) and 0.0 <= p1 <= 3600.0):
        p1 = 0.0 if math.isnan(p1) else p1
        if not 0.0 <= p1 <= 3600.0:
            raise ItemError(mav.MAV_MISSION_INVALID_PARAM1,
                            f"item {msg.seq}: hold time {p1!r} s must be in [0, 3600]")
    x, y, z = _position(msg, geo, is_int, frame, cmd)
    return Item(int(msg.seq), cmd, x, y, z, p1 if math.isfinite(p1) else 0.0, yaw, msg)


def _position(msg: Any, geo: Geo, is_int: bool, frame: int,
              cmd: int) -> tuple[float | None, float | None, float | None]:
    """The item's position in the paper frame; takeoff/land may leave x, y (0 or NaN) open."""
    alt = _num(msg.z)
    if frame in GLOBAL_FRAMES + RELATIVE_FRAMES:
        lat = msg.x * 1e-7 if is_int else _num(msg.x)
        lon = msg.y * 1e-7 if is_int else _num(msg.y)
        open_xy = (not math.isfinite(lat) or not math.isfinite(lon) or
                   (lat == 0.0 and lon == 0.0)) and cmd in (TAKEOFF, LAND)
        if not open_xy:
            if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
                raise ItemError(mav.MAV_MISSION_INVALID_PARAM5_X,
                                f"item {msg.seq}: latitude {lat!r} must be in [-90, 90] deg")
            if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
                raise ItemError(mav.MAV_MISSION_INVALID_PARAM6_Y,
                                f"item {msg.seq}: longitude {lon!r} must be in [-180, 180] deg")
        rel = alt if frame in RELATIVE_FRAMES else alt - geo.alt
        _check_alt(msg.seq, rel, cmd)
        if open_xy:
            return None, None, rel if math.isfinite(rel) else None
        x, y, z = geo.to_local(lat, lon, rel if math.isfinite(rel) else 0.0)
        if math.hypot(x, y) > MAX_RANGE:
            raise ItemError(mav.MAV_MISSION_INVALID_PARAM5_X,
                            f"item {msg.seq}: {math.hypot(x, y):.0f} m from home is too far")
        return x, y, z if math.isfinite(rel) else None
    if frame in LOCAL_FRAMES:
        n = msg.x * 1e-4 if is_int else _num(msg.x)
        e = msg.y * 1e-4 if is_int else _num(msg.y)
        if not (math.isfinite(n) and math.isfinite(e) and abs(n) < MAX_RANGE
                and abs(e) < MAX_RANGE):
            raise ItemError(mav.MAV_MISSION_INVALID_PARAM5_X,
                            f"item {msg.seq}: local position ({n!r}, {e!r}) m is invalid")
        _check_alt(msg.seq, -alt, cmd)
        return fr.ned_to_paper((n, e, alt))
    if frame == mav.MAV_FRAME_MISSION and cmd not in NEEDS_POSITION:
        return None, None, None
    raise ItemError(mav.MAV_MISSION_UNSUPPORTED_FRAME,
                    f"item {msg.seq}: frame {frame} is not supported for command {cmd}")


def _check_alt(seq: int, rel: float, cmd: int) -> None:
    if cmd == LAND and not math.isfinite(rel):
        return
    if not math.isfinite(rel):
        raise ItemError(mav.MAV_MISSION_INVALID_PARAM7, f"item {seq}: altitude is not a number")
    lo = 0.2 if cmd == TAKEOFF else 0.1  # the ground is at 0
    if not lo <= rel <= MAX_ALT:
        raise ItemError(mav.MAV_MISSION_INVALID_PARAM7,
                        f"item {seq}: altitude {rel:g} m above home must be in [{lo:g}, "
                        f"{MAX_ALT:g}]")
