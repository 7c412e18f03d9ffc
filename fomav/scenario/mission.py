"""Missions in scenario files: typed items -> the commander's mission items, and their start.

A scenario's ``mission`` is flown by the flight controller's commander
(:mod:`fomav.commander`), as a mission uploaded by a ground station would be:
the vehicle starts landed and disarmed on the simulator's ground, the FC arms
it as soon as the pre-arm checks pass (estimator settled, GPS fix) and starts
the mission (:class:`MissionStart`). Positions are the paper's world frame
(NWU, z up, metres from the scenario's ``home``), as everywhere in a scenario.
This module must not import ``sim`` (the FC reads it).
"""

from __future__ import annotations

import math
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.commander.modes import Mode
from fomav.mission import plan
from fomav.scenario.validate import Ctx, KeyPath, mapping, number, sequence, string

POSITION_BOUND = 1e4  # m
MAX_ALT = plan.MAX_ALT

# type -> (MAVLink command, keys, required keys)
ITEM_TYPES: dict[str, tuple[int, tuple[str, ...], tuple[str, ...]]] = {
    "takeoff": (plan.TAKEOFF, ("altitude", "yaw"), ()),
    "waypoint": (plan.WAYPOINT, ("position", "hold", "yaw"), ("position",)),
    "loiter_time": (plan.LOITER_TIME, ("position", "time", "yaw"), ("position", "time")),
    "loiter": (plan.LOITER_UNLIM, ("position", "yaw"), ("position",)),
    "land": (plan.LAND, ("position",), ()),
    "rtl": (plan.RTL, (), ()),
}


def _xyz(ctx: Ctx, value: Any, path: KeyPath, n: int) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        what = "[x, y, z] (m; z above home, >= 0.1)" if n == 3 else "[x, y] (m)"
        raise ctx.error(path, f"must be a list of {n} numbers {what}")
    out = tuple(number(ctx, v, path + (i,), -POSITION_BOUND, POSITION_BOUND)
                for i, v in enumerate(value))
    if n == 3 and not 0.1 <= out[2] <= MAX_ALT:
        raise ctx.error(path + (2,), f"altitude must be in [0.1, {MAX_ALT:g}] m above home, "
                        f"got {out[2]:g}")
    return out


def parse_item(ctx: Ctx, value: Any, path: KeyPath, seq: int) -> plan.Item:
    """One ``{type: ..., ...}`` entry -> :class:`fomav.mission.plan.Item`."""
    if not isinstance(value, dict) or "type" not in value:
        raise ctx.error(path, f"must be a mapping with a 'type' (one of: "
                        f"{', '.join(ITEM_TYPES)})")
    kind = string(ctx, value["type"], path + ("type",), choices=ITEM_TYPES)
    command, keys, required = ITEM_TYPES[kind]
    spec = mapping(ctx, value, path, ("type",) + keys, required=required)
    yaw = (number(ctx, spec["yaw"], path + ("yaw",), -math.pi, math.pi)
           if "yaw" in spec else None)
    x = y = z = None
    param1 = 0.0
    if kind == "takeoff":
        z = number(ctx, spec.get("altitude", 2.5), path + ("altitude",), 0.2, MAX_ALT)
    elif kind == "land":
        if "position" in spec:
            x, y = _xyz(ctx, spec["position"], path + ("position",), 2)
    elif kind != "rtl":
        x, y, z = _xyz(ctx, spec["position"], path + ("position",), 3)
        if kind == "waypoint":
            param1 = number(ctx, spec.get("hold", 0.0), path + ("hold",), 0.0, 3600.0)
        elif kind == "loiter_time":
            param1 = number(ctx, spec["time"], path + ("time",), 0.0, 3600.0)
    return plan.Item(seq, command, x, y, z, param1, yaw)


def parse_mission(ctx: Ctx, value: Any, path: KeyPath) -> tuple[plan.Item, ...]:
    """The ``mission`` section: a non-empty list of items, in flight order."""
    items = sequence(ctx, value, path)
    if not items:
        raise ctx.error(path, "must list at least one item (takeoff, waypoint, loiter_time, "
                        "loiter, land, rtl)")
    return tuple(parse_item(ctx, v, path + (i,), i) for i, v in enumerate(items))


class MissionStart:
    """Arms the vehicle and starts the scenario's mission once the pre-arm checks pass.

    Called by the flight controller after each commander update (simulated time,
    so a lockstep run arms at the same step every time).
    """

    def __init__(self, items: tuple[plan.Item, ...]):
        self.items = list(items)
        self.started_at: float | None = None

    def step(self, commander: Any, t: float) -> None:
        if self.started_at is not None or commander.prearm_failure() is not None:
            return
        commander.set_mission(self.items)  # as an upload would: from item 0
        commander.enter(t, Mode.MISSION)
        if commander.arm(t) == mav.MAV_RESULT_ACCEPTED:
            self.started_at = t
            commander.say("Scenario mission started")
