"""The commander as its parts see it: what they read, and the requests they make.

The parts (:mod:`.mission`, :mod:`.failsafe`, :mod:`.offboard`) and the command
decoding (:mod:`.commands`) hold a :class:`CommanderPort`, not the
:class:`~fomav.commander.commander.Commander` itself: they read its state and
ask it to change state through these methods, and never assign its attributes.
So they do not import ``commander.py``, which imports them, and the modules of
``fomav.commander`` import each other without a cycle
(``tests/test_commander_structure.py`` checks both).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from pymavlink.dialects.v20 import common as mav

from fomav.commander.modes import Mode
from fomav.commander.trajectory import Segment, Vec3
from fomav.control.base import VehicleState
from fomav.estimator.validity import NavStatus
from fomav.mission import plan
from fomav.params.store import ParamStore

# What requests answer (the module docstring of :mod:`.commander` says which is which).
ACCEPTED = mav.MAV_RESULT_ACCEPTED
TEMP_REJECTED = mav.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mav.MAV_RESULT_DENIED


@dataclass(slots=True)
class Health:
    """What the commander's checks look at (filled by the flight controller every step)."""

    estimator_ready: bool = False
    sensors_ok: bool = False
    gps_ok: bool = False  # a 3D fix within the last second
    failsafe: bool = False  # the simulator is lost
    nav: NavStatus = field(default_factory=NavStatus)  # the estimate's validity, accuracy


class CommanderPort(Protocol):
    """:class:`~fomav.commander.commander.Commander`'s face to its parts."""

    # --- read --------------------------------------------------------------------------
    p: ParamStore
    geo: plan.Geo
    hover_thrust: float
    thrust_max: float
    t: float  # time of the latest update
    mode: Mode
    armed: bool
    landed: int  # MAV_LANDED_STATE
    state: VehicleState | None
    home: Vec3
    seg: Segment  # the segment flying now
    wall: Callable[[], float] | None
    health: Health

    @property
    def mission(self) -> list[plan.Item]: ...

    def say(self, text: str, severity: int = ...) -> None: ...

    def note(self, text: str, severity: int = ...) -> None: ...

    def wall_since(self, stamp: float) -> float: ...

    def here(self) -> tuple[Vec3, float]: ...

    def alt(self) -> float: ...

    def ref_end(self, t: float) -> tuple[Vec3, float]: ...

    def offboard_kind(self) -> str: ...

    # --- requests ----------------------------------------------------------------------
    def enter(self, t: float, mode: Mode) -> int: ...

    def arm(self, t: float, force: bool = False) -> int: ...

    def disarm(self, why: str = "", force: bool = True) -> int: ...

    def hold(self, t: float, mode: Mode = ...) -> None: ...

    def takeoff(self, t: float, alt_rel: float, yaw: float | None = None,
                mode: Mode = ...) -> None: ...

    def land(self, t: float, xy: tuple[float, float] | None = None, mode: Mode = ...) -> None: ...

    def descend(self, t: float) -> None: ...

    def rtl(self, t: float, mode: Mode = ...) -> None: ...

    def goto(self, t: float, pos: Vec3, yaw: float | None = None,
             speed: float | None = None) -> None: ...

    def fly_to(self, t: float, p1: Vec3, yaw: float | None = None) -> None: ...

    def set_home(self, pos: Vec3) -> None: ...

    def set_current_item(self, seq: int) -> None: ...

    def start_mission(self, t: float, first: int | None) -> int: ...

    def inject_failure(self, p: list[float]) -> int: ...
