"""PX4's data-link-loss and geofence failsafes: when they trigger, and which mode they fly.

:class:`Failsafes` watches the ground-station link (``COM_DL_LOSS_T``,
``NAV_DLL_ACT``) and the simple geofence (``GF_MAX_HOR_DIST``,
``GF_MAX_VER_DIST``, ``GF_ACTION``) every step (:meth:`Commander.update
<fomav.commander.commander.Commander.update>`), and asks the commander
(:class:`~fomav.commander.port.CommanderPort`) for the failsafe: a hold where
the vehicle is, or a mode through ``enter``. The simulator-link failsafe
(disarm when the simulator is lost) is the commander's own, with arming.

Compiled with the per-step core (:mod:`mavshared.compiled`): :meth:`Failsafes.update`
runs every step.
"""

from __future__ import annotations

import math

import cython
from pymavlink.dialects.v20 import common as mav

from fomav.commander.modes import ON_GROUND, Mode
from fomav.commander.port import CommanderPort
from fomav.params.store import ParamWatch

# Failsafe actions -> mode: NAV_DLL_ACT (GCS link loss) and GF_ACTION (geofence; 1 = warning
# only, 4 = PX4's flight termination, which fomav does not do: land). PX4's failsafe severity
# order decides whether a mode the vehicle already flies (a landing, a return) is kept.
DLL_ACTIONS = {1: Mode.LOITER, 2: Mode.RTL, 3: Mode.LAND}
GF_ACTIONS = {2: Mode.LOITER, 3: Mode.RTL, 4: Mode.LAND, 5: Mode.LAND}
FAILSAFE_SEVERITY = {Mode.LOITER: 1, Mode.RTL: 2, Mode.LAND: 3}  # hold < return < land


@cython.final
@cython.cclass
class Failsafes:
    """The GCS link and geofence failsafes of a commander; see the module docstring."""

    c = cython.declare(object)  # the commander (a CommanderPort)
    _p = cython.declare(object)  # its ParamStore (bound for its life)
    # GCS link (PX4's data-link-loss failsafe, NAV_DLL_ACT / COM_DL_LOSS_T)
    _gcs_last = cython.declare(object)  # t of the last ground-station HEARTBEAT (None: none)
    _gcs_last_wall = cython.declare(cython.double)  # and its wall time (Commander.wall)
    gcs_lost = cython.declare(cython.bint, visibility="public")
    _dll_done = cython.declare(cython.bint)  # the action of this loss was taken (or not due)
    # outside GF_MAX_HOR_DIST / GF_MAX_VER_DIST (acted on)
    fence_breached = cython.declare(cython.bint, visibility="public")
    _fence = cython.declare(object)  # ParamWatch of the two limits

    def __init__(self, commander: CommanderPort):
        self.c = commander
        self._p = commander.p
        self._gcs_last = None
        self._gcs_last_wall = 0.0
        self.gcs_lost = False
        self._dll_done = False
        self.fence_breached = False
        self._fence = ParamWatch("GF_MAX_HOR_DIST", "GF_MAX_VER_DIST")

    @cython.ccall
    def update(self, t: cython.double) -> None:
        """The checks of one step: the GCS link once a ground station was seen, the
        geofence while armed and off the ground."""
        c = self.c
        if self._gcs_last is not None:
            self._check_datalink(t)
        if c.armed and c.landed != ON_GROUND:
            self._check_geofence(t)

    # --- GCS link loss -------------------------------------------------------------

    def gcs_heartbeat(self, t: float) -> None:
        """A HEARTBEAT from a ground station on the GCS link: the data-link-loss clock restarts."""
        self._gcs_last = t
        if self.c.wall is not None:
            self._gcs_last_wall = self.c.wall()
        if self.gcs_lost:
            self.gcs_lost = False
            self.c.say("Connection to ground station regained")

    def _check_datalink(self, t: float) -> None:
        """PX4's data-link-loss failsafe, once a ground station has been seen.

        No GCS heartbeat for ``COM_DL_LOSS_T`` seconds, simulated *and* wall (a
        ground station beats on the wall clock, which lockstep outruns ~10x and a
        slow run lags): say so, and once per loss, when armed and off the ground,
        take ``NAV_DLL_ACT`` (0 none, 1 hold, 2 return, 3 land) unless the vehicle
        already flies a mode at least as severe (landing, returning). A mode chosen
        afterwards (over the offboard link, or by a GCS that sends commands without
        heartbeats) stands until the link is regained and lost again.
        """
        c = self.c
        if not self.gcs_lost:
            limit = float(c.p.value("COM_DL_LOSS_T"))
            if t - self._gcs_last <= limit or c.wall_since(self._gcs_last_wall) <= limit:
                return
            self.gcs_lost = True
            self._dll_done = False
            c.say("Connection to ground station lost", mav.MAV_SEVERITY_CRITICAL)
        if self._dll_done or not c.armed or c.landed == ON_GROUND:
            return
        self._dll_done = True
        self._act(t, DLL_ACTIONS.get(int(c.p.value("NAV_DLL_ACT"))), "no ground station")

    def _act(self, t: float, mode: Mode | None, why: str) -> None:
        """Enter a failsafe ``mode`` unless a more severe one, or a return or landing
        already, flies (a LOITER may be a reposition leg: hold stops it where it is)."""
        if mode is None:
            return
        c = self.c
        current = FAILSAFE_SEVERITY.get(c.mode, 0)
        if current > FAILSAFE_SEVERITY[mode] or (c.mode == mode and mode != Mode.LOITER):
            return
        c.say(f"Failsafe: {why}, {mode.name}", mav.MAV_SEVERITY_WARNING)
        if mode == Mode.LOITER:  # hold here, also when a LOITER leg (a reposition) is flying
            c.hold(t)
        else:
            c.enter(t, mode)

    # --- geofence --------------------------------------------------------------------

    @property
    def fence_enabled(self) -> bool:
        """A geofence limit is set (SYS_STATUS shows the fence then)."""
        p = self.c.p
        return p.value("GF_MAX_HOR_DIST") > 0 or p.value("GF_MAX_VER_DIST") > 0

    @cython.cfunc
    def _check_geofence(self, t: cython.double) -> None:
        """PX4's simple geofence: ``GF_MAX_HOR_DIST`` from home, ``GF_MAX_VER_DIST`` above it.

        Checked while armed and off the ground (0 disables a limit). A breach says
        so and takes ``GF_ACTION`` once (0 none, 1 warning, 2 hold, 3 return, 5 land);
        the next breach counts after the vehicle was back inside, so a mode the
        user picks after the action stands (PX4's user takeover).
        """
        c = self.c
        s = c.state
        limits = self._fence.read(self._p)
        hor: cython.double = limits[0]
        ver: cython.double = limits[1]
        if s is None or (hor <= 0.0 and ver <= 0.0):
            self.fence_breached = False
            return
        h = c.home
        far = hor > 0.0 and math.hypot(s.pos[0] - h[0], s.pos[1] - h[1]) > hor
        high = ver > 0.0 and s.pos[2] - h[2] > ver
        if not (far or high):
            self.fence_breached = False
            return
        if self.fence_breached:
            return
        self.fence_breached = True
        what = f"max distance {hor:g} m from home" if far else f"max altitude {ver:g} m"
        c.say(f"Geofence exceeded: {what}", mav.MAV_SEVERITY_CRITICAL)
        self._act(t, GF_ACTIONS.get(int(c.p.value("GF_ACTION"))), "geofence")
