"""Offboard setpoints (PX4's offboard mode): the stream, its freshness, the references it makes.

Setpoints come in through :meth:`Commander.offboard_position
<fomav.commander.commander.Commander.offboard_position>` (SET_POSITION_TARGET_*)
and ``offboard_attitude`` (SET_ATTITUDE_TARGET). :class:`Offboard` keeps the
latest one, counts the stream (``OFFBOARD`` is refused without one) and says
whether it is fresh (``COM_OF_LOSS_T``), and turns it into what the controller
flies: a position reference (velocities and yaw rates integrated from where
offboard began) or, for an attitude setpoint, "here" for the outer loop and
the attitude and thrust for the inner loop. Entering ``OFFBOARD`` and the hold
when the stream stops are the commander's.
"""

from __future__ import annotations

import math
from typing import Any

from fomav.commander.port import CommanderPort
from fomav.commander.trajectory import Vec3
from fomav.control.base import Reference, VehicleState
from mavshared import frames as fr

MAX_TILT_OFFBOARD = 0.6  # rad: offboard attitude setpoints are clipped to this


class Offboard:
    """The offboard setpoint stream of a commander; see the module docstring."""

    def __init__(self, commander: CommanderPort):
        self.c = commander
        self._kind = ""  # of the latest setpoint: "position" or "attitude"
        self._count = 0  # setpoints of that kind in a row
        self._last = -math.inf  # t of the latest setpoint
        self._last_wall = -math.inf  # and its wall time (Commander.wall)
        self._sp: dict[str, Any] = {}  # the latest setpoint's fields (None = ignored)
        self._t = 0.0  # t of the last reference (the step integrated from)
        self._pos: Vec3 = (0.0, 0.0, 0.0)
        self._yaw = 0.0
        self._att: list[float] = [0.0, 0.0, 0.0]

    @property
    def kind(self) -> str:
        """Kind of the latest setpoint: "position", "attitude" or "" (none yet)."""
        return self._kind

    def stream(self, t: float) -> bool:
        """A setpoint stream to enter ``OFFBOARD`` on."""
        return self._count >= 1 and self.fresh(t)

    def fresh(self, t: float) -> bool:
        """A setpoint came within ``COM_OF_LOSS_T``, in simulated or in wall time (an
        offboard program streams on the wall clock, like a GCS: see
        :meth:`fomav.commander.failsafe.Failsafes._check_datalink`)."""
        limit = float(self.c.p.value("COM_OF_LOSS_T"))
        return t - self._last <= limit or self.c.wall_since(self._last_wall) <= limit

    def setpoint(self, t: float, kind: str, data: dict[str, Any]) -> bool:
        """Keep a setpoint of ``kind``; True when the kind changed (the count starts over)."""
        changed = kind != self._kind
        if changed:
            self._count = 0
        self._kind = kind
        self._count += 1
        self._last = t
        if self.c.wall is not None:
            self._last_wall = self.c.wall()
        self._sp = data
        return changed

    def start(self, t: float, pos: Vec3, yaw: float) -> None:
        """The references start at ``t`` from ``pos``, ``yaw`` and the current attitude."""
        self._t = t
        self._pos, self._yaw = pos, yaw
        s = self.c.state
        self._att = list(s.euler) if s is not None else [0.0, 0.0, yaw]

    def reference(self, t: float) -> tuple[Reference, tuple[float, float, float] | None]:
        """The reference at ``t`` and the inner loop's attitude target (roll, pitch,
        thrust; None for a position setpoint)."""
        dt = max(0.0, t - self._t)
        self._t = t
        d = self._sp
        s = self.c.state
        if self._kind == "attitude":
            return self._attitude_reference(dt, d, s)
        vel = d.get("vel")
        if d.get("pos") is not None:
            self._pos = d["pos"]
        elif vel is not None:
            p = self._pos
            self._pos = (p[0] + vel[0] * dt, p[1] + vel[1] * dt, p[2] + vel[2] * dt)
        if d.get("yaw") is not None:
            self._yaw = d["yaw"]
        elif d.get("yaw_rate") is not None:
            self._yaw = fr.wrap_pi(self._yaw + d["yaw_rate"] * dt)
        return Reference(pos=self._pos, vel=vel or (0.0, 0.0, 0.0),
                         acc=d.get("acc") or (0.0, 0.0, 0.0), yaw=self._yaw,
                         yaw_rate=d.get("yaw_rate") or 0.0), None

    def _attitude_reference(self, dt: float, d: dict[str, Any], s: VehicleState | None
                            ) -> tuple[Reference, tuple[float, float, float]]:
        """Attitude offboard: the outer loop holds "here" (zero errors), inner loop the target."""
        att = self._att
        if d.get("euler") is not None:
            att[:] = d["euler"]
        elif d.get("rates") is not None:  # body rates only: integrate them into the target
            er = fr.body_rates_to_euler_rates(att[0], att[1], d["rates"])
            att[:] = [att[i] + er[i] * dt for i in range(3)]
        lim = MAX_TILT_OFFBOARD
        phi, theta = min(max(att[0], -lim), lim), min(max(att[1], -lim), lim)
        thrust = d.get("thrust")
        thrust = self.c.hover_thrust if thrust is None else \
            min(max(thrust, 0.0), self.c.thrust_max)
        target = (phi, theta, thrust)
        yaw_rate = 0.0
        if d.get("rates") is not None:
            yaw_rate = fr.body_rates_to_euler_rates(phi, theta, d["rates"])[2]
        if s is None:
            return Reference(yaw=att[2]), target
        return Reference(pos=s.pos, vel=s.vel, yaw=fr.wrap_pi(att[2]), yaw_rate=yaw_rate), target
