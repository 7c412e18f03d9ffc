"""Mission execution (PX4's navigator ``Mission``): the items, the current one, its phases.

:class:`MissionRunner` holds the mission (uploaded by a ground station or
given by a scenario), the current item and the phase that item is in, and
queues each item reached for MISSION_ITEM_REACHED. It runs only while the
commander is in ``MISSION`` and flies through the commander's flight actions
(:class:`~fomav.commander.port.CommanderPort`: ``takeoff``, ``land`` and ``rtl``
asked for in ``MISSION``, ``fly_to`` for legs, ``hold`` when done), which keep
the commander in ``MISSION`` while it does. The commands that start a mission
or pick its current item are decoded in :mod:`fomav.commander.commands`.

Phases of the current item: ``""`` not started yet; ``"pretakeoff"`` a
takeoff first (landed, and the item needs a position); ``"takeoff"`` a
takeoff item climbing; ``"travel"`` its leg flying; ``"arrive"`` the leg done,
until the vehicle is within ``NAV_ACC_RAD``; ``"hold"`` its hold time
(``param1``); ``"loiter"`` an unlimited loiter; ``"land"`` a landing or a
return, until the land detector fires; ``"done"``.
"""

from __future__ import annotations

import math
from collections import deque

from fomav.commander.modes import IN_AIR, ON_GROUND, Mode
from fomav.commander.port import CommanderPort
from fomav.commander.trajectory import Vec3
from fomav.mission import plan


class MissionRunner:
    """The mission the commander flies in ``MISSION``; see the module docstring."""

    def __init__(self, commander: CommanderPort):
        self.c = commander
        self.items: list[plan.Item] = []
        self.current = 0
        self.reached: deque[int] = deque(maxlen=16)
        self._phase = ""
        self._until = 0.0  # end of the current item's hold time
        self._target: Vec3 | None = None  # where the current item is reached
        self._last = -1  # the last item reached (each is reported once)

    def load(self, items: list[plan.Item]) -> None:
        """A new, validated mission (from the protocol); restarts at item 0."""
        self.items = list(items)
        self.current = 0
        self._phase = ""
        c = self.c
        if c.mode == Mode.MISSION and c.armed and not items:
            c.hold(c.t)

    def begin(self, t: float) -> None:
        """Fly the current item from its start (the commander is in MISSION, armed)."""
        self._phase = ""
        self.step(t)

    def touchdown(self) -> None:
        """The land detector fired in MISSION: a landing or return item is reached."""
        if self._phase == "land":
            self._reach(self.current)
            self._phase = "done"

    def _reach(self, seq: int) -> None:
        if self._last != seq:
            self._last = seq
            self.reached.append(seq)

    def step(self, t: float) -> None:
        """Advance the mission: start the current item, watch arrival, hold, next item."""
        c = self.c
        ph = self._phase
        if ph == "":
            self._start_item(t)
        elif ph == "travel" and t >= c.seg.t_end:
            self._phase = "arrive"
        if self._phase == "arrive" and self._target is not None and c.state is not None:
            if math.dist(c.state.pos, self._target) <= float(c.p.value("NAV_ACC_RAD")):
                item = self.items[self.current]
                self._reach(item.seq)
                if item.command == plan.LOITER_UNLIM:
                    self._phase = "loiter"
                else:
                    self._phase = "hold"
                    self._until = t + item.param1
        if self._phase == "hold" and t >= self._until:
            self._next(t)
        elif self._phase == "takeoff" and c.landed == IN_AIR and t >= c.seg.t_end:
            self._phase = "arrive"
        elif self._phase == "pretakeoff" and c.landed == IN_AIR and t >= c.seg.t_end:
            self._phase = ""  # airborne: now fly the item itself
            self._start_item(t)

    def _next(self, t: float) -> None:
        self.current += 1
        self._phase = ""
        if self.current >= len(self.items):
            self.current = len(self.items) - 1
            self.c.say("Mission finished, holding")
            self.c.hold(t)
            self._phase = "done"
            return
        self._start_item(t)

    def _start_item(self, t: float) -> None:
        c = self.c
        if not 0 <= self.current < len(self.items):
            c.hold(t)
            return
        item = self.items[self.current]
        cur, _ = c.ref_end(t)
        x = item.x if item.x is not None else cur[0]
        y = item.y if item.y is not None else cur[1]
        z = item.z if item.z is not None else cur[2]
        if c.landed == ON_GROUND and item.command in plan.NEEDS_POSITION:
            # landed: take off first (to the item's altitude, at least MIS_TAKEOFF_ALT), as PX4
            alt = max(z - c.home[2], float(c.p.value("MIS_TAKEOFF_ALT")))
            c.takeoff(t, alt, mode=Mode.MISSION)
            self._phase = "pretakeoff"
            return
        if item.command == plan.TAKEOFF:
            alt = (item.z if item.z is not None else float(c.p.value("MIS_TAKEOFF_ALT")))
            self._target = (cur[0], cur[1], c.home[2] + alt)
            if c.landed == ON_GROUND:
                c.takeoff(t, alt, mode=Mode.MISSION)
                self._phase = "takeoff"
                return
            c.fly_to(t, self._target)
            self._phase = "travel"
        elif item.command == plan.LAND:
            c.land(t, (x, y), Mode.MISSION)
            self._phase = "land"
        elif item.command == plan.RTL:
            c.rtl(t, Mode.MISSION)
            self._phase = "land"
        else:
            self._target = (x, y, z)
            c.fly_to(t, self._target, item.yaw)
            self._phase = "travel"
        c.say(f"Mission item {item.seq + 1}/{len(self.items)}")
