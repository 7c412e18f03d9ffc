"""The commander: the vehicle's state machine (arming, modes, landed state, the segments
it flies, the land detector).

It decides what the controller flies: :meth:`Commander.reference` gives the
:class:`~fomav.control.base.Reference` for the next control step (smooth
segments from :mod:`fomav.commander.trajectory`), :attr:`idle` says the motors
should only idle (armed on the ground), :attr:`ground_hold` that the controller
must be held at reset (on the ground below hover thrust, docs/fc.md "Ground
handling"), and :attr:`attitude_target` carries an offboard attitude/thrust
setpoint into the inner loop. It knows nothing of
sockets: :mod:`fomav.gcs` turns MAVLink into calls here, and every command
returns a MAV_RESULT.

Every mode change goes through one method, :meth:`Commander._switch`. What
changes state are the commander's public requests: :meth:`~Commander.enter`
(a mode asked for, checked against the state), :meth:`~Commander.arm`,
:meth:`~Commander.disarm`, and the flight actions :meth:`~Commander.takeoff`,
:meth:`~Commander.land`, :meth:`~Commander.rtl`, :meth:`~Commander.goto`,
:meth:`~Commander.hold` and :meth:`~Commander.fly_to`, which set the segment
flown (:attr:`Commander.seg`) and what follows it (:attr:`Commander.queue`).

The parts hold their own state and see the commander through
:class:`~fomav.commander.port.CommanderPort`, reading it and asking through
those requests, never assigning its attributes: :mod:`fomav.commander.mission`
flies the mission items with the flight actions (in ``MISSION`` mode),
:mod:`fomav.commander.offboard` keeps the offboard setpoint stream and makes its
references, :mod:`fomav.commander.failsafe` watches the GCS link and the
geofence and asks for the failsafe mode, and :mod:`fomav.commander.commands`
decodes the MAV_CMDs into requests. :meth:`Commander.command` and the other
MAVLink entry points hand over to :mod:`~fomav.commander.commands`.

The scenario reference (:attr:`Commander.external`) flies in ``OFFBOARD``
only: a switch to any other mode ends it, and so does a request for
``OFFBOARD`` (:meth:`~Commander.enter`: a GCS's setpoint stream then).

Time is the sensor (simulated) time ``t``, as everything else the flight
controller does, so lockstep runs are deterministic and timeouts
(``COM_DISARM_LAND``, ``COM_DISARM_PRFLT``) count simulated seconds. The two
that watch programs outside the simulation, which stream on the wall clock —
offboard setpoints (``COM_OF_LOSS_T``) and the GCS link (``COM_DL_LOSS_T``) —
count a link lost only when it is silent in simulated *and* wall time
(:attr:`Commander.wall`; lockstep outruns the wall clock ~10x).

Result codes: a value that can never be right (NaN where a number is needed,
a target out of range, unknown mode, unknown arm value) is ``DENIED``
(:mod:`~fomav.commander.commands` checks the values); a request that may
succeed later (pre-arm checks failing, takeoff while disarmed, offboard
without a setpoint stream, mission mode without a mission) is
``TEMPORARILY_REJECTED``; commands fomav does not implement are
``UNSUPPORTED`` (the caller answers those).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.commander import commands
from fomav.commander.failsafe import Failsafes
from fomav.commander.failure import FailureRequests
from fomav.commander.land_detector import LandDetector
from fomav.commander.mission import MissionRunner
from fomav.commander.modes import IN_AIR, LANDING, MAIN_AUTO, ON_GROUND, TAKING_OFF, Mode
from fomav.commander.offboard import Offboard
from fomav.commander.port import ACCEPTED, DENIED, TEMP_REJECTED, Health
from fomav.commander.position_loss import PositionLoss
from fomav.commander.trajectory import Descent, Hold, Leg, Segment, Vec3
from fomav.control.base import Reference, VehicleState
from fomav.mission import plan
from fomav.params.store import ParamStore

YAW_RATE = 1.0  # rad/s for turns within legs
ESTIMATOR_SETTLE = 3.0  # s the estimate must have been ready before arming (home is set then)
SETTLED_SPEED = 0.2  # m/s: a landed vehicle whose estimate moves faster is not converged
# base_mode's flags (every step's HIL_ACTUATOR_CONTROLS carries them): always set, and AUTO's
BASE_MODE = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED | \
    mav.MAV_MODE_FLAG_GUIDED_ENABLED
BASE_MODE_AUTO = BASE_MODE | mav.MAV_MODE_FLAG_AUTO_ENABLED
GROUND_REF = 0.1  # m above home: a scenario reference this low and not climbing is "landing"


class Commander:
    """State machine of the vehicle; see the module docstring."""

    def __init__(self, params: ParamStore, geo: plan.Geo, hover_thrust: float,
                 thrust_max: float, attitude_supported: bool = True,
                 external: Any = None, g: float = 9.81):
        self.p = params
        self.geo = geo
        self.hover_thrust, self.thrust_max = hover_thrust, thrust_max
        self.attitude_supported = attitude_supported
        self.external = external  # a scenario reference: armed from the start, OFFBOARD
        self.armed = external is not None
        self.mode = Mode.OFFBOARD if external is not None else Mode.READY
        self.landed = IN_AIR if external is not None else ON_GROUND
        self.health = Health()
        self.events: deque[tuple[int, str]] = deque(maxlen=64)
        self.notes: deque[tuple[int, str]] = deque(maxlen=64)  # for the flight log only
        self.reset_pending = False  # the FC resets the control stack when flight begins
        self.ground_start = False  # a scenario reference flown from the ground (start_on_ground)
        self._spool = False  # on the ground, thrust not yet at hover: ground_hold
        self._ext_ref: Reference | None = None  # last scenario reference (its land detector)
        self.attitude_target: tuple[float, float, float] | None = None
        self.state: VehicleState | None = None
        self.t = 0.0
        self.home: Vec3 = (0.0, 0.0, 0.0)
        self.seg: Segment = Hold((0.0, 0.0, 0.0))
        # callables (t) -> segment (None: none), run in turn when seg ends
        self.queue: list[Callable[[float], Segment | None]] = []
        self.thrust = 0.0
        self.land_detector = LandDetector(params, hover_thrust, thrust_max, g)
        self._landed_at: float | None = None
        self._armed_at = 0.0
        self._ready_since: float | None = None
        self._takeoff_z: float | None = None
        self._descending = False
        # The wall clock GCS and offboard programs keep (the FC sets time.monotonic): a
        # link is lost only when silent in simulated *and* wall time. None: simulated only.
        self.wall: Callable[[], float] | None = None
        self.mission_runner = MissionRunner(self)
        self.offboard = Offboard(self)
        self.failsafes = Failsafes(self)
        self.failures = FailureRequests(self)  # MAV_CMD_INJECT_FAILURE, to the simulator
        self.position_loss = PositionLoss(self)  # the global position check, Descend

    # --- identity for the heartbeat --------------------------------------------------

    def custom_mode(self) -> int:
        return self.mode.custom_mode

    def base_mode(self) -> int:
        """PX4's ``base_mode`` flags for the current mode and arming state."""
        # the member's _value_, not `in` a set of modes or .value: both are Python-level calls
        # (Enum.__hash__, the value property), ~2 k instructions every step's actuator send
        m = BASE_MODE_AUTO if self.mode._value_[0] == MAIN_AUTO else BASE_MODE
        return (m | mav.MAV_MODE_FLAG_SAFETY_ARMED) if self.armed else m

    def system_status(self) -> int:
        if self.health.failsafe:
            return mav.MAV_STATE_CRITICAL
        return mav.MAV_STATE_ACTIVE if self.armed else mav.MAV_STATE_STANDBY

    def say(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Queue an event for STATUSTEXT."""
        self.events.append((severity, text))

    def note(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Queue an event for the flight log only, where PX4 says nothing on the link (its
        events' ``LogInternal`` level)."""
        self.notes.append((severity, text))

    # --- per step ------------------------------------------------------------------

    @property
    def idle(self) -> bool:
        """Armed on the ground, not taking off: motors at ``FMV_IDLE``, controller not run.

        A scenario reference is never idle: its controller runs from the ground
        (under :attr:`ground_hold` until it asks for hover thrust).
        """
        return self.armed and self.landed == ON_GROUND and self.external is None

    @property
    def ground_hold(self) -> bool:
        """Armed, on the ground and the commanded thrust still below hover (spool-up), or
        the land detector's "maybe landed".

        The FC then runs :meth:`fomav.control.stack.ControlStack.hold` (memories
        held at reset, level attitude) instead of the controller's own step. It
        ends at the first step after the commanded thrust reached hover (takeoff)
        and begins again when the land detector says "maybe landed" (PX4 freezes
        its rate integrators then).
        """
        return (self._spool or self.land_detector.maybe_landed) and self.armed and not self.idle

    def start_on_ground(self) -> None:
        """The scenario reference starts on the simulator's ground: landed and disarmed.

        The commander arms it as soon as the pre-arm checks pass (estimator
        settled, GPS fix), as it arms a scenario mission and a GCS would: a cold
        estimate (tens of cm off at the first fix) is never flown on. Until then
        the motors are off and the controller does not run.
        """
        if self.external is None:
            return
        self.ground_start = True
        self.armed = False
        self.landed = ON_GROUND

    def alt(self) -> float:
        """Altitude above home (m) of the latest state."""
        return (self.state.pos[2] if self.state else 0.0) - self.home[2]

    def update(self, t: float, state: VehicleState | None, thrust: float = 0.0) -> None:
        """Advance timers and detectors with the state the controller flies on."""
        self.t = t
        if state is not None:
            self.state = state
        self.thrust = thrust
        if not self.health.estimator_ready:
            self._ready_since = None
        elif self._ready_since is None:
            self._ready_since = t
        if self.armed and self.health.failsafe:
            self.disarm("failsafe: simulator lost")
        self.failsafes.update(t)
        self.position_loss.update(t)
        if self.external is not None:  # flying the scenario reference (in OFFBOARD)
            if self.ground_start:
                self._external_ground(t, state)
            return
        if not self.armed:
            return
        self._spool_up()
        self._detect_landing(t)
        if self.landed == TAKING_OFF and self._takeoff_z is not None and state is not None \
                and state.pos[2] - self._takeoff_z > 0.3:
            self.landed = IN_AIR
        if self.landed == ON_GROUND:
            limit = self.p.value("COM_DISARM_LAND") if self._landed_at is not None else \
                self.p.value("COM_DISARM_PRFLT")
            since = self._landed_at if self._landed_at is not None else self._armed_at
            if limit >= 0 and t - since > limit:
                self.disarm("landing" if self._landed_at is not None
                            else "auto preflight disarming")
            return
        if self.mode == Mode.OFFBOARD and not self.offboard.fresh(t):
            self.say("Offboard setpoints lost: holding position", mav.MAV_SEVERITY_WARNING)
            self.hold(t)
        if self.mode == Mode.MISSION:
            self.mission_runner.step(t)

    def reference(self, t: float) -> Reference:
        """The reference for the control step at ``t``."""
        self.attitude_target = None
        if self.external is not None:
            self._ext_ref = self.external.sample(t)
            return self._ground_contact(self._ext_ref)
        if self.mode == Mode.OFFBOARD:
            ref, self.attitude_target = self.offboard.reference(t)
            return ref
        while t >= self.seg.t_end and self.queue:
            nxt = self.queue.pop(0)(max(t, self.seg.t_end))
            if nxt is not None:
                self.seg = nxt
        return self._ground_contact(self._no_position(self.seg.sample(t)))

    def _no_position(self, ref: Reference) -> Reference:
        """The position-loss Descend: no horizontal control (the horizontal reference is the
        estimate, so the outer loop asks for no tilt), the descent's vertical reference."""
        s = self.state
        if not self.position_loss.descending or s is None:
            return ref
        return Reference(pos=(s.pos[0], s.pos[1], ref.pos[2]), vel=(s.vel[0], s.vel[1],
                         ref.vel[2]), acc=(0.0, 0.0, ref.acc[2]), yaw=ref.yaw)

    def _ground_contact(self, ref: Reference) -> Reference:
        """With ground contact, PX4's position controller drops its setpoint: no horizontal
        thrust, thrust at ``MPC_THR_MIN``. Here: the reference is where the vehicle is (the
        outer loop's errors and memories stay at zero) and the inner loop flies a level
        attitude at ``MPC_THR_MIN`` (the offboard attitude path); ``ref`` otherwise."""
        s = self.state
        if not self.land_detector.ground_contact or s is None:
            return ref
        self.attitude_target = (0.0, 0.0, self.land_detector.thrust_min)
        return Reference(pos=s.pos, vel=s.vel, yaw=ref.yaw)

    def wall_since(self, stamp: float) -> float:
        """Wall seconds since ``stamp`` (infinite without a wall clock)."""
        return math.inf if self.wall is None else self.wall() - stamp

    # --- failsafes (fomav.commander.failsafe) -------------------------------------------

    def gcs_heartbeat(self, t: float) -> None:
        """A HEARTBEAT from a ground station on the GCS link: the data-link-loss clock restarts."""
        self.failsafes.gcs_heartbeat(t)

    @property
    def gcs_lost(self) -> bool:
        """No ground-station heartbeat for ``COM_DL_LOSS_T`` (after one was seen)."""
        return self.failsafes.gcs_lost

    @property
    def fence_enabled(self) -> bool:
        """A geofence limit is set (SYS_STATUS shows the fence then)."""
        return self.failsafes.fence_enabled

    @property
    def fence_breached(self) -> bool:
        """Outside ``GF_MAX_HOR_DIST`` / ``GF_MAX_VER_DIST`` (and acted on)."""
        return self.failsafes.fence_breached

    # --- spool-up and land detector ------------------------------------------------

    def _spool_up(self) -> None:
        """End the ground hold once the commanded thrust reaches hover."""
        if self._spool and not self.idle and self.thrust >= self.hover_thrust:
            self._spool = False
            self.land_detector.reset()  # the land detector starts over
            self.say("Takeoff detected")

    def _ref_on_ground(self) -> bool:
        """The scenario reference is at the ground and not climbing (landing, or landed)."""
        r = self._ext_ref
        return r is not None and r.pos[2] - self.home[2] < GROUND_REF and r.vel[2] <= 0.0

    def _external_ground(self, t: float, state: VehicleState | None) -> None:
        """Pre-arm, takeoff and land detection for a scenario reference from the ground."""
        if not self.armed:
            if self.prearm_failure() is None:
                self.arm(t)
            return
        on_ground_ref = self._ref_on_ground()
        if self.landed == ON_GROUND:
            if not on_ground_ref:  # takeoff follows the reference (PX4: the setpoint)
                self._spool_up()
            if not self._spool:
                self.landed = TAKING_OFF
                self._takeoff_z = state.pos[2] if state is not None else self.home[2]
            return
        if self.landed == TAKING_OFF and self._takeoff_z is not None and state is not None \
                and state.pos[2] - self._takeoff_z > 0.3:
            self.landed = IN_AIR
        self._descending = on_ground_ref
        self._detect_landing(t)

    def _detect_landing(self, t: float) -> None:
        """PX4's land detector (:mod:`fomav.commander.land_detector`) during a landing descent:
        ground contact holds the descent where the vehicle is, landed is the touchdown."""
        d, s = self.land_detector, self.state
        if not self._descending or s is None:
            d.reset()
            return
        contact = d.ground_contact
        descending = True if self.external is not None else \
            d.descent_commanded(self.seg.sample(t).vel[2])
        d.update(t, s, self.thrust, descending, self.alt(),
                 xy_known=not self.position_loss.invalid)
        if d.landed:
            self._touchdown(t)
        elif contact and not d.ground_contact and self.external is None:
            # moving again: the descent starts over from here (it went on below the ground)
            self.seg, self.queue = self._descend(t, (s.pos, self.seg.sample(t).yaw)), []

    def _touchdown(self, t: float) -> None:
        self.land_detector.reset()
        self.landed = ON_GROUND
        self._spool = True
        self._descending = False
        self._landed_at = t
        self.seg, self.queue = Hold(self.state.pos if self.state else self.home), []
        self.say("Landing detected")
        if self.mode == Mode.MISSION:
            self.mission_runner.touchdown()

    # --- segments -------------------------------------------------------------------

    def here(self) -> tuple[Vec3, float]:
        """Where the vehicle is: (position, yaw)."""
        s = self.state
        return (s.pos, s.euler[2]) if s is not None else (self.home, 0.0)

    def ref_end(self, t: float) -> tuple[Vec3, float]:
        """Position and yaw of the current reference at ``t`` (continuity of legs)."""
        if self.mode == Mode.OFFBOARD or self.landed == ON_GROUND or \
                self.land_detector.ground_contact:  # the descent goes on below the ground
            return self.here()
        r = self.seg.sample(t)
        return r.pos, r.yaw

    def _leg(self, t: float, p1: Vec3, yaw1: float | None = None, v: float | None = None,
             start: tuple[Vec3, float] | None = None) -> Leg:
        """A leg to ``p1`` from the reference's end (or ``start``), at ``MPC_XY_CRUISE`` (or
        ``v``) and ``MPC_ACC_HOR``; ``yaw1`` None keeps the yaw."""
        p0, y0 = start or self.ref_end(t)
        vmax = v if v is not None else self.p.value("MPC_XY_CRUISE")
        return Leg.plan(p0, p1, t, float(vmax), float(self.p.value("MPC_ACC_HOR")), y0, yaw1,
                        YAW_RATE)

    # --- arming ---------------------------------------------------------------------

    def prearm_failure(self) -> str | None:
        """Why arming is refused now (None: all checks pass)."""
        h = self.health
        if h.failsafe:
            return "simulator link lost"
        if not h.sensors_ok:
            return "sensors not healthy (no recent IMU frames)"
        if not h.gps_ok:
            return "no 3D GPS fix"
        if not h.estimator_ready or self._ready_since is None or \
                self.t - self._ready_since < ESTIMATOR_SETTLE:
            return "estimator not converged"
        if self.position_loss.invalid:
            return "No valid global position estimate"
        s = self.state
        if s is not None and math.sqrt(sum(v * v for v in s.vel)) > SETTLED_SPEED:
            return "estimator not converged (velocity)"
        if self.landed != ON_GROUND:
            return "not landed"
        return None

    def arm(self, t: float, force: bool = False) -> int:
        if self.armed:
            return ACCEPTED
        why = self.prearm_failure()
        if why is not None and not (force and why != "simulator link lost"):
            self.say(f"Preflight Fail: {why}", mav.MAV_SEVERITY_CRITICAL)
            return TEMP_REJECTED
        self.armed = True
        self._spool = True
        self._armed_at = t
        self._landed_at = None
        pos, yaw = self.here()
        self.home = pos
        self.seg, self.queue = Hold(pos, yaw, t), []
        self.say("Armed")
        if self.mode == Mode.TAKEOFF:
            self.takeoff(t, commands.takeoff_altitude(self, None))
        elif self.mode == Mode.MISSION:
            self.mission_runner.begin(t)
        return ACCEPTED

    def disarm(self, why: str = "", force: bool = True) -> int:
        """Disarm (from the GCS only when landed or forced; failsafe and auto-disarm always)."""
        if not self.armed:
            return ACCEPTED
        if not force and self.landed != ON_GROUND:
            self.say("Disarming denied: not landed", mav.MAV_SEVERITY_WARNING)
            return DENIED
        self.armed = False
        self._spool = False
        self.landed = ON_GROUND
        self._descending = False
        self.say(f"Disarmed by {why}" if why else "Disarmed")  # PX4's words
        return ACCEPTED

    # --- flight actions (the commands, the mission and the failsafes ask for these) ------

    def hold(self, t: float, mode: Mode = Mode.LOITER) -> None:
        """Hold where the vehicle is, in ``mode`` (LOITER: PX4's Hold)."""
        pos, yaw = self.here()
        self._switch(mode)
        self.seg, self.queue = Hold(pos, yaw, t), []
        self._descending = False

    def fly_to(self, t: float, p1: Vec3, yaw: float | None = None) -> None:
        """A leg to ``p1`` from where the reference is, held at its end; the mode stays
        (the mission's legs)."""
        self.seg, self.queue = self._leg(t, p1, yaw), []

    def takeoff(self, t: float, alt_rel: float, yaw: float | None = None,
                mode: Mode = Mode.TAKEOFF) -> None:
        """Climb to ``alt_rel`` above home at ``MPC_TKO_SPEED``: in TAKEOFF, then LOITER; in
        another ``mode`` (the mission's MISSION) nothing follows the climb."""
        pos, y0 = self.here()
        z1 = self.home[2] + alt_rel
        self._switch(mode)
        if self.landed == ON_GROUND:
            self.landed = TAKING_OFF
            self._takeoff_z = pos[2]
            self.reset_pending = True
            start = (pos, y0)
        else:
            start = self.ref_end(t)
        self.seg = self._leg(t, (start[0][0], start[0][1], z1), yaw,
                             float(self.p.value("MPC_TKO_SPEED")), start)
        self.queue = [self._after_takeoff] if mode == Mode.TAKEOFF else []
        self.say(f"Takeoff to {alt_rel:.1f} m")

    def _after_takeoff(self, t: float) -> None:
        self.landed = IN_AIR
        if self.mode == Mode.TAKEOFF:
            self._switch(Mode.LOITER)

    def land(self, t: float, xy: tuple[float, float] | None = None,
             mode: Mode = Mode.LAND) -> None:
        """Over ``xy`` first when given (at the current height), then descend at
        ``MPC_LAND_SPEED`` until the land detector fires; in LAND (or the mission's mode)."""
        self._switch(mode)
        pos, yaw = self.ref_end(t)
        if xy is not None and math.hypot(xy[0] - pos[0], xy[1] - pos[1]) > 0.05:
            self.seg = self._leg(t, (xy[0], xy[1], pos[2]))
            self.queue = [self._descend]
        else:
            self.seg, self.queue = self._descend(t), []
        self.say("Landing")

    def descend(self, t: float) -> None:
        """Descend from where the vehicle is, in LAND (the position-loss failsafe)."""
        self._switch(Mode.LAND)
        self.seg, self.queue = self._descend(t, self.here()), []

    def _descend(self, t: float, start: tuple[Vec3, float] | None = None) -> Descent:
        pos, yaw = start or self.ref_end(t)
        self._descending = True
        self.landed = LANDING
        return Descent(pos, t, float(self.p.value("MPC_LAND_SPEED")), 1.0, yaw)

    def rtl(self, t: float, mode: Mode = Mode.RTL) -> None:
        """Climb to ``RTL_RETURN_ALT`` above home (unless higher), fly home, land; in RTL (or
        the mission's mode)."""
        self._switch(mode)
        pos, yaw = self.ref_end(t)
        z = max(pos[2], self.home[2] + float(self.p.value("RTL_RETURN_ALT")))
        hx, hy = self.home[0], self.home[1]
        self.seg = self._leg(t, (pos[0], pos[1], z), None, float(self.p.value("MPC_TKO_SPEED")))
        self.queue = [lambda t1: self._leg(t1, (hx, hy, z)), self._descend]
        self.say("Returning to launch")

    def goto(self, t: float, pos: Vec3, yaw: float | None = None,
             speed: float | None = None) -> None:
        """DO_REPOSITION: fly to ``pos`` and hold there (LOITER, as PX4 does)."""
        self._switch(Mode.LOITER)
        self._descending = False
        self.seg, self.queue = self._leg(t, pos, yaw, speed), []

    def set_home(self, pos: Vec3) -> None:
        """DO_SET_HOME: the origin of altitudes, RTL and the geofence (arming sets it too)."""
        self.home = pos

    # --- modes ----------------------------------------------------------------------

    def enter(self, t: float, mode: Mode) -> int:
        """Switch to ``mode`` if it can be flown now (a request: a command, SET_MODE, a
        failsafe, a scenario mission)."""
        if mode == self.mode and mode != Mode.MISSION:
            return ACCEPTED
        if self.position_loss.refuses(mode):
            return TEMP_REJECTED
        flying = self.armed and self.landed != ON_GROUND
        if mode == Mode.OFFBOARD:
            if not self.offboard.stream(t):
                self.say("Offboard: no setpoint stream", mav.MAV_SEVERITY_WARNING)
                return TEMP_REJECTED
            self.external = None  # the setpoint stream replaces a scenario reference
            self._enter_offboard(t)
            return ACCEPTED
        if mode == Mode.MISSION and not self.mission:
            self.say("Mission rejected: no mission", mav.MAV_SEVERITY_WARNING)
            return TEMP_REJECTED
        if mode == Mode.RTL and not flying:
            return TEMP_REJECTED
        if mode in (Mode.POSCTL, Mode.LOITER, Mode.READY):
            if flying:
                self.hold(t, mode)
            else:
                self._switch(mode)
            return ACCEPTED
        if mode == Mode.TAKEOFF:
            if self.armed:
                self.takeoff(t, commands.takeoff_altitude(self, None))
            else:
                self._switch(mode)  # takes off when armed, as PX4
            return ACCEPTED
        if mode == Mode.LAND:
            if flying:
                self.land(t)
            else:
                self._switch(mode)
            return ACCEPTED
        if mode == Mode.RTL:
            self.rtl(t)
            return ACCEPTED
        if mode == Mode.MISSION:
            self._switch(mode)
            if self.armed:
                self.mission_runner.begin(t)
            return ACCEPTED
        return DENIED

    def _switch(self, mode: Mode) -> None:
        """The one place the mode changes. The scenario reference flies in OFFBOARD only:
        any other mode ends it."""
        if mode != Mode.OFFBOARD:
            self.external = None
        self.mode = mode

    # --- MAVLink requests (decoded in fomav.commander.commands) --------------------------

    def command(self, t: float, cmd: int, p: list[float], frame: int | None = None) -> int | None:
        """COMMAND_LONG/INT ``cmd`` with params ``p[0..6]``; None = not the commander's."""
        return commands.command(self, t, cmd, p, frame)

    def inject_failure(self, p: list[float]) -> int:
        """MAV_CMD_INJECT_FAILURE (:mod:`fomav.commander.failure`)."""
        return self.failures.command(p)

    def set_mode(self, t: float, main: float, sub: float) -> int:
        """DO_SET_MODE / SET_MODE with PX4's main and sub mode."""
        return commands.set_mode(self, t, main, sub)

    def set_mission_current(self, seq: float) -> int:
        """Make item ``seq`` current (MISSION_SET_CURRENT); flown at once in MISSION mode."""
        return commands.set_mission_current(self, seq)

    def global_position(self, lat: float, lon: float, alt: float, frame: int) -> Vec3 | None:
        """Latitude, longitude (deg) and altitude per ``frame`` -> paper world position
        (:func:`fomav.commander.commands.global_position`); None when not a valid place."""
        return commands.global_position(self, lat, lon, alt, frame)

    # --- missions (fomav.commander.mission) -----------------------------------------

    @property
    def mission(self) -> list[plan.Item]:
        """The mission items (:attr:`MissionRunner.items`)."""
        return self.mission_runner.items

    @property
    def mission_current(self) -> int:
        """Index of the current mission item."""
        return self.mission_runner.current

    @property
    def reached(self) -> deque[int]:
        """Items reached, not yet reported (MISSION_ITEM_REACHED)."""
        return self.mission_runner.reached

    def set_mission(self, items: list[plan.Item]) -> None:
        """A new, validated mission (from the protocol); restarts at item 0."""
        self.mission_runner.load(items)

    def set_current_item(self, seq: int) -> None:
        """Make item ``seq`` current; in MISSION mode (armed) it is flown at once."""
        self.mission_runner.current = seq
        if self.mode == Mode.MISSION and self.armed:
            self.mission_runner.begin(self.t)

    def start_mission(self, t: float, first: int | None) -> int:
        """MISSION mode from item ``first`` (None: the current item)."""
        if first is not None:
            self.mission_runner.current = first
        return self.enter(t, Mode.MISSION)

    # --- offboard (the stream and its references: fomav.commander.offboard) ----------

    def offboard_position(self, t: float, pos: Vec3 | None, vel: Vec3 | None,
                          acc: Vec3 | None, yaw: float | None, yaw_rate: float | None) -> None:
        """SET_POSITION_TARGET_LOCAL_NED, already in the paper frame; None = ignored field."""
        self._offboard_setpoint(t, "position", dict(pos=pos, vel=vel, acc=acc, yaw=yaw,
                                                    yaw_rate=yaw_rate))

    def offboard_attitude(self, t: float, euler: Vec3 | None, rates: Vec3 | None,
                          thrust: float | None) -> bool:
        """SET_ATTITUDE_TARGET in the paper frame (thrust in N); False if not flyable."""
        if not self.attitude_supported:
            return False
        self._offboard_setpoint(t, "attitude", dict(euler=euler, rates=rates, thrust=thrust))
        return True

    def offboard_kind(self) -> str:
        """Kind of the offboard setpoint stream: "position", "attitude" or "" (none)."""
        return self.offboard.kind

    def _offboard_setpoint(self, t: float, kind: str, data: dict[str, Any]) -> None:
        if self.offboard.setpoint(t, kind, data) and self.mode == Mode.OFFBOARD:
            self._enter_offboard(t)  # a setpoint of another kind: its reference starts here

    def _enter_offboard(self, t: float) -> None:
        pos, yaw = self.here()
        self._switch(Mode.OFFBOARD)
        self._descending = False
        self.offboard.start(t, pos, yaw)
        if self.armed and self.landed == ON_GROUND:
            self.landed = TAKING_OFF
            self._takeoff_z = pos[2]
            self.reset_pending = True
