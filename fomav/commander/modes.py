"""Flight modes in PX4's encoding, which MAVProxy, MAVSDK and QGroundControl decode.

``custom_mode = main << 16 | sub << 24`` (PX4's ``px4_custom_mode`` union:
``uint16 reserved; uint8 main_mode; uint8 sub_mode``), with
``MAV_MODE_FLAG_CUSTOM_MODE_ENABLED`` in ``base_mode``. fomav flies the modes
it can fly without a pilot's sticks; the others (manual, altitude, acro,
stabilised) are known but refused.

Beside the mode, the commander and its parts track the landed state in
MAVLink's ``MAV_LANDED_STATE`` (EXTENDED_SYS_STATE reports it as is).
"""

from __future__ import annotations

from enum import Enum

from pymavlink.dialects.v20 import common as mav

MAIN_MANUAL, MAIN_ALTCTL, MAIN_POSCTL, MAIN_AUTO, MAIN_ACRO, MAIN_OFFBOARD = 1, 2, 3, 4, 5, 6
MAIN_STABILIZED, MAIN_RATTITUDE = 7, 8
SUB_READY, SUB_TAKEOFF, SUB_LOITER, SUB_MISSION, SUB_RTL, SUB_LAND = 1, 2, 3, 4, 5, 6
ON_GROUND, IN_AIR = mav.MAV_LANDED_STATE_ON_GROUND, mav.MAV_LANDED_STATE_IN_AIR
TAKING_OFF, LANDING = mav.MAV_LANDED_STATE_TAKEOFF, mav.MAV_LANDED_STATE_LANDING


class Mode(Enum):
    """Modes fomav flies, valued ``(main, sub)`` as PX4 encodes them."""

    POSCTL = (MAIN_POSCTL, 0)  # "Position": hold position (no sticks in SITL)
    READY = (MAIN_AUTO, SUB_READY)  # landed, waiting
    TAKEOFF = (MAIN_AUTO, SUB_TAKEOFF)
    LOITER = (MAIN_AUTO, SUB_LOITER)  # "Hold" in MAVSDK and QGC
    MISSION = (MAIN_AUTO, SUB_MISSION)
    RTL = (MAIN_AUTO, SUB_RTL)
    LAND = (MAIN_AUTO, SUB_LAND)
    OFFBOARD = (MAIN_OFFBOARD, 0)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return px4_custom_mode(main, sub)


KNOWN_UNSUPPORTED = {MAIN_MANUAL, MAIN_ALTCTL, MAIN_ACRO, MAIN_STABILIZED, MAIN_RATTITUDE}


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` word: main mode in byte 2, sub mode in byte 3."""
    return (main << 16) | (sub << 24)


def decode(main: int, sub: int) -> Mode | None:
    """``(main, sub)`` of DO_SET_MODE -> :class:`Mode`; POSCTL/OFFBOARD ignore ``sub``."""
    if main in (MAIN_POSCTL, MAIN_OFFBOARD):
        return Mode((main, 0))
    try:
        return Mode((main, sub))
    except ValueError:
        return None


def decode_custom_mode(custom_mode: int) -> Mode | None:
    """A heartbeat's ``custom_mode`` -> :class:`Mode`."""
    return decode((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
