"""PX4's position-loss failsafe: the global position check, the modes it blocks, Descend.

The estimator says whether it has a horizontal position (``EKF2_NOAID_TOUT``,
:mod:`fomav.estimator.validity`); the commander turns that into PX4's
``global_position_invalid`` (``EstimatorChecks::checkPosVelValidity``): invalid at
once when the estimate is, or when its ``eph`` reaches ``COM_POS_FS_EPH`` (2.5 times
that while valid: PX4's hysteresis), valid again only after the check has passed
for 1 s (PX4's probation). While invalid:

* modes that need a position (Position, Hold, Takeoff, Mission, Return, and Offboard
  on position setpoints) refuse to engage: TEMPORARILY_REJECTED, with PX4's
  "Switching to AUTO_LOITER is currently not available" and the reason
  "No valid global position estimate";
* armed in the air in such a mode, once the check has failed for ``COM_POS_FS_DELAY``
  s in a row (the parameter's meaning: "the position checks need to be failed"; the
  probation after it passes again does not count), the failsafe takes over. Without
  RC (``COM_RC_IN_MODE`` 4, always in fomav) PX4's fallbacks for every
  ``COM_POSCTL_NAVL`` end in Descend: level, no horizontal control, sinking at
  ``MPC_LAND_SPEED`` until the land detector disarms; PX4 reports it as AUTO.LAND
  and says "Failsafe activated". A landing asked for while the position is invalid
  flies the same way (PX4's Land cannot run then: Descend).
  When the position returns the descent goes on from where the vehicle is: the
  failsafe is not undone by itself (a mode the user picks then stands).

It also says "GNSS data fusion stopped" / "started" while armed, as PX4's
commander does when EKF2 stops and starts fusing GPS. The check's own transitions
("Global position invalid: ...", "... valid again") go to the flight log only
(:meth:`Commander.note`): PX4 sends nothing on the link for them.

Compiled with the per-step core (:mod:`mavshared.compiled`): :meth:`PositionLoss.update`
runs every step.
"""

from __future__ import annotations

import math

import cython
from pymavlink.dialects.v20 import common as mav

from fomav.commander.modes import ON_GROUND, Mode
from fomav.commander.port import CommanderPort
from fomav.params.store import ParamWatch

PROBATION = 1.0  # s the check must pass before the position is valid again (PX4's)
EPH_HYSTERESIS = 2.5  # PX4: a valid position fails at 2.5 COM_POS_FS_EPH
NEEDS_POSITION = (Mode.POSCTL, Mode.LOITER, Mode.TAKEOFF, Mode.MISSION, Mode.RTL,
                  Mode.OFFBOARD)
NAV_STATE_NAMES = {Mode.POSCTL: "POSCTL", Mode.LOITER: "AUTO_LOITER",
                   Mode.TAKEOFF: "AUTO_TAKEOFF", Mode.MISSION: "AUTO_MISSION",
                   Mode.RTL: "AUTO_RTL", Mode.OFFBOARD: "OFFBOARD"}  # PX4's nav_state_names
NO_POSITION = "No valid global position estimate"


@cython.final
@cython.cclass
class PositionLoss:
    """The global position check and the position-loss failsafe; see the module docstring."""

    c = cython.declare(object)  # the commander (a CommanderPort)
    _p = cython.declare(object)  # its ParamStore and Health (bound for its life)
    _health = cython.declare(object)
    invalid = cython.declare(cython.bint, visibility="public")  # PX4's global_position_invalid
    _seen_valid = cython.declare(cython.bint)  # a loss counts once the position was valid
    _fail_t = cython.declare(cython.double)  # t of the last failed check
    _failing = cython.declare(cython.bint)  # the check fails now, and has since _failing_since
    _failing_since = cython.declare(cython.double)
    _acted = cython.declare(cython.bint)  # the failsafe of this loss was taken
    _fused = cython.declare(cython.bint)  # GNSS fusion as said last
    _eph = cython.declare(object)  # ParamWatch of COM_POS_FS_EPH

    def __init__(self, commander: CommanderPort):
        self.c = commander
        self._p, self._health = commander.p, commander.health
        self.invalid = False
        self._seen_valid = False
        self._fail_t = -math.inf
        self._failing = False
        self._failing_since = 0.0
        self._acted = False
        self._fused = True
        self._eph = ParamWatch("COM_POS_FS_EPH")

    @cython.ccall
    def update(self, t: cython.double) -> None:
        """One step: the check, the failsafe when due, the return of the position."""
        nav = self._health.nav
        fused: cython.bint = nav.gps_fused
        if fused != self._fused:
            self._say_fusion(fused)
        eph_limit: cython.double = self._eph.read(self._p)[0]
        if eph_limit < 0:
            eph_limit = math.inf
        elif not self.invalid:
            eph_limit *= EPH_HYSTERESIS
        xy_valid: cython.bint = nav.xy_valid
        eph: cython.double = nav.eph
        passed: cython.bint = xy_valid and eph < eph_limit
        if not passed:
            self._fail_t = t
            if not self._failing:
                self._failing, self._failing_since = True, t
            if not self.invalid and self._seen_valid:
                self.invalid, self._acted = True, False
                self._note_lost(xy_valid, eph, eph_limit)
        else:
            self._failing = False
            if self.invalid and t - self._fail_t > PROBATION:
                self._regained(t)
        self._seen_valid = self._seen_valid or passed
        if self.invalid and not self._acted:
            self._failsafe(t)

    @property
    def descending(self) -> bool:
        """Landing without a position: PX4's Descend (no horizontal control)."""
        return self.invalid and self.c.mode == Mode.LAND

    def _regained(self, t: float) -> None:
        c = self.c
        if self.descending and c.armed and c.landed != ON_GROUND:
            c.descend(t)  # the descent goes on, under position control from here
        self.invalid = False
        c.note("Global position valid again (checks passed for 1 s)")

    def _note_lost(self, xy_valid: bool, eph: float, limit: float) -> None:
        """The flight log's event for the loss (PX4 says nothing on the link here)."""
        if xy_valid:
            why = f"eph {eph:.1f} m >= {limit:.1f} m (COM_POS_FS_EPH)"
        else:
            why = "no aiding for EKF2_NOAID_TOUT"
        self.c.note(f"Global position invalid: {why}", mav.MAV_SEVERITY_WARNING)

    def _failsafe(self, t: float) -> None:
        """Descend once the check has failed ``COM_POS_FS_DELAY`` s in a row, if flying a mode
        that needs a position (a loss on the ground waits for a takeoff, which is refused)."""
        c = self.c
        if not self._failing or t - self._failing_since < float(c.p.value("COM_POS_FS_DELAY")):
            return
        if not c.armed or c.landed == ON_GROUND:
            return
        self._acted = True
        if c.mode not in NEEDS_POSITION and c.mode != Mode.LAND:
            return  # an offboard attitude stream flies without a position
        if c.mode == Mode.OFFBOARD and c.offboard_kind() == "attitude":
            return
        c.say("Failsafe activated: Autopilot disengaged, switching to Descend",
              mav.MAV_SEVERITY_CRITICAL)
        c.descend(t)

    def refuses(self, mode: Mode) -> bool:
        """``mode`` needs a position it does not have: say so (PX4's words); True to refuse."""
        if not self.invalid or mode not in NEEDS_POSITION:
            return False
        if mode == Mode.OFFBOARD and self.c.offboard_kind() == "attitude":
            return False
        self.c.say(f"Switching to {NAV_STATE_NAMES[mode]} is currently not available",
                   mav.MAV_SEVERITY_CRITICAL)
        self.c.say(NO_POSITION, mav.MAV_SEVERITY_CRITICAL)
        return True

    def _say_fusion(self, fused: bool) -> None:
        if fused == self._fused:
            return
        self._fused = fused
        if not self.c.armed:
            return
        if fused:
            self.c.say("GNSS data fusion started")
        else:
            self.c.say("GNSS data fusion stopped", mav.MAV_SEVERITY_WARNING)
