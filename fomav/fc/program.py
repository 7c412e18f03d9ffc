"""What the flight controller flies: a scenario, or nothing (landed, disarmed, waiting).

With a scenario the vehicle is armed from the start (the paper's scenarios
start in the air; the schema has no arming sequence yet) and tracks the
scenario's reference at the sensor time, as the in-process loop does. Without
one it starts landed and disarmed at home and waits, as PX4 SITL does; the
ground-station issue adds commands that change this.

Modes are reported PX4-style in the heartbeat: ``custom_mode = main << 16 |
sub << 24`` (PX4's ``px4_custom_mode``): OFFBOARD while flying a scenario
(an external reference, as MAVSDK offboard does), AUTO.READY while waiting.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mav

from fomav.control.base import Reference
from fomav.scenario.schema import Scenario
from mavshared.codec import ARMED_FLAG

PX4_MAIN_AUTO = 4
PX4_MAIN_OFFBOARD = 6
PX4_SUB_AUTO_READY = 1


def px4_custom_mode(main: int, sub: int = 0) -> int:
    """PX4's ``custom_mode`` word: main mode in byte 2, sub mode in byte 3."""
    return (main << 16) | (sub << 24)


class FlightProgram:
    """Reference and arming over time."""

    def __init__(self, scenario: Scenario | None):
        self.scenario = scenario
        self.armed = scenario is not None
        self._hold = Reference()

    def reference(self, t: float) -> Reference:
        if self.scenario is None:
            return self._hold
        return self.scenario.reference.sample(t)

    def disarm(self) -> None:
        self.armed = False

    def custom_mode(self) -> int:
        if self.scenario is not None:
            return px4_custom_mode(PX4_MAIN_OFFBOARD)
        return px4_custom_mode(PX4_MAIN_AUTO, PX4_SUB_AUTO_READY)

    def base_mode(self) -> int:
        mode = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_HIL_ENABLED
        if self.armed:
            mode |= ARMED_FLAG | mav.MAV_MODE_FLAG_GUIDED_ENABLED | \
                mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        return mode
