"""The flight-controller process: sim link in, estimator + ControlStack, actuators out.

Lockstep (default): the sensor timestamps are the clock. Each HIL_SENSOR
``t_k`` gets exactly one control update, answered by HIL_ACTUATOR_CONTROLS
stamped ``t_k`` with the lockstep flag. With ``--truth`` the update waits (a
bounded time) for the HIL_STATE_QUATERNION of the same ``t_k``. GPS fixes are
applied at the first control step whose sensor time is not earlier than the
fix, whatever order the datagrams came in, so a run is deterministic.

Real time (``--realtime``): a fixed-rate loop on the monotonic clock
(:class:`~fomav.fc.clock.RealtimeClock`) runs the controller on the latest
estimate; sensor frames are consumed as they arrive while it waits.

Sim lost: no sensor frame for ``sim_timeout`` wall seconds → failsafe (motors
to zero, disarmed), one line on stderr, exit :data:`EXIT_SIM_LOST` after
``lost_exit`` more seconds. A sim that never sends anything → exit
:data:`EXIT_NO_SIM` after ``wait_sim`` seconds. A controller command the stack
cannot fly (:class:`~fomav.control.check.ControllerFault`) → one line on stderr,
exit :data:`~fomav.errors.EXIT_CONTROLLER` at once (the record and log are kept).
"""

from __future__ import annotations

import math
import signal
import sys
import time
from array import array
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as mav

from fomav.control import build_controller, controller_choice
from fomav.control.airframe import DEFAULT_VEHICLE, load_airframe
from fomav.control.base import Command, VehicleState
from fomav.control.check import ControllerFault
from fomav.control.stack import ControlStack
from fomav.errors import EXIT_CONTROLLER
from fomav.estimator.validity import TRUTH, NavStatus
from fomav.fc.clock import RealtimeClock, SlackGc, wait_readable
from fomav.fc.sources import EstimatedSource, Home, TruthSource, truth_pose
from fomav.gcs.attach import FcGcs
from fomav.gcs.cli import GcsOptions
from fomav.link.udp import Address, SimLink
from fomav.params.scenario import apply_params
from fomav.params.store import ParamWatch
from fomav.scenario.mission import MissionStart
from fomav.scenario.schema import Scenario
from fomav.scenario.validate import Ctx
from mavshared import failure as fl
from mavshared import frames as fr
from mavshared.codec import (
    LOCKSTEP_FLAG,
    MSG_HEARTBEAT,
    MSG_HIL_GPS,
    MSG_HIL_SENSOR,
    MSG_HIL_STATE_QUATERNION,
    MSG_ODOMETRY,
    SIM_COMPID,
    SIM_SYSID,
)
from mavshared.heap import freeze_heap
from mavshared.rtsched import DEFAULT_RT_PRIORITY, precise_timers, realtime_priority

if TYPE_CHECKING:  # the log's side and the record load only when asked for (start-up)
    from fomav.fc.flightlog import FcLog

EXIT_OK = 0
EXIT_SIM_LOST = 3
EXIT_NO_SIM = 4

PX4_HOME = (47.397742, 8.545594, 488.0)
# WMM declination at PX4's default home (the sim's default earth field, docs/fc.md).
DEFAULT_DECLINATION_DEG = 3.0
HEARTBEAT_PERIOD = 1.0  # s, wall clock
# s: until the sim's first frame (it learns our address from our heartbeat; a pair started
# at once may not be listening yet, and a 1 s retry would be most of the start-up)
CONNECT_PERIOD = 0.02
TRUTH_WAIT = 0.2  # s, longest wait for the truth frame of a sensor step in --truth
TRUTH_EVERY = 5  # estimation errors vs truth every 5th control step (100 Hz at 500 Hz)
TRUTH_KEPT = 32  # truth frames kept by time (the newest; _forget_truth), steps waiting for one
# Real time: the clock is phased to the sim's frames once, after ALIGN_SKIP + ALIGN_FRAMES
# sensor frames read the moment they came (while the clock waits), so that each release
# comes ALIGN_PHASE of a period after a frame.
ALIGN_SKIP, ALIGN_FRAMES, ALIGN_PHASE = 10, 50, 0.25
# The real-time clock spins at most this share of a period before a release (--speed 3 made
# a 0.7 ms spin longer than the 0.67 ms period: never sleeping, throttled at SCHED_FIFO)
MAX_SPIN_SHARE = 0.35
NO_CONTROLS = (0.0,) * 16  # HIL_ACTUATOR_CONTROLS disarmed (and the padding of the motors)
GROUND_START_Z = 0.05  # m: a scenario starting this low with ground: true rests on the ground
# MAV_SEVERITY -> the flight log's event level (foxglove.Log)
SEVERITY_LEVEL = {mav.MAV_SEVERITY_EMERGENCY: "fatal", mav.MAV_SEVERITY_ALERT: "error",
                  mav.MAV_SEVERITY_CRITICAL: "error", mav.MAV_SEVERITY_ERROR: "error",
                  mav.MAV_SEVERITY_WARNING: "warning", mav.MAV_SEVERITY_NOTICE: "info",
                  mav.MAV_SEVERITY_INFO: "info", mav.MAV_SEVERITY_DEBUG: "debug"}


class ReferenceAhead:
    """A scenario reference whose next sample is computed ahead, off the lockstep step's path.

    The built-in references (``fomav.scenario.reference``, the only kinds a scenario names)
    are functions of ``t`` alone, so the sample taken after a step's actuator send for the
    next sensor time (:meth:`prepare`) is the one the commander would take at that step;
    any other ``t`` (a re-sent or skipped frame) is sampled then, as before.
    """

    __slots__ = ("reference", "_t", "_ref")

    def __init__(self, reference: Any):
        self.reference = reference
        self._t = math.nan
        self._ref: Any = None

    def prepare(self, t: float) -> None:
        self._t, self._ref = t, self.reference.sample(t)

    def sample(self, t: float) -> Any:
        if t == self._t:
            return self._ref
        return self.reference.sample(t)


@dataclass
class FcOptions:
    """Everything ``fomav fc`` can be told (CLI flags map one to one)."""

    sim: Address = ("127.0.0.1", 4560)
    bind: Address = ("127.0.0.1", 0)
    rate: float | None = None  # Hz; default: the scenario's control rate, else 500
    realtime: bool = False
    speed: float = 1.0
    truth: bool = False
    scenario: Scenario | None = None
    controller: str | None = None
    gains: str | None = None
    vehicle: Path | None = None
    record: Path | None = None
    log: Path | None = None  # MCAP flight log (fomav.fc.flightlog); None: no log
    foxglove: Address | None = None  # the live view's address (fomav.log.live); None: none
    log_detach: bool = False  # exit without waiting for the log's writer (logspool.wait_built)
    log_build_nice: int = 0  # the nice value of the spooled log's build after the flight
    duration: float | None = None  # sim seconds; default: the scenario's
    sim_timeout: float = 1.0
    lost_exit: float = 2.0
    wait_sim: float = 15.0
    spin_us: float = 0.0
    rt_spin_us: float = 700.0
    rt_priority: int = DEFAULT_RT_PRIORITY  # real time: SCHED_FIFO priority, 0 = normal
    rt_busy_wait: bool = False  # real time: poll the link between steps instead of sleeping
    home: tuple[float, float, float] | None = None
    declination_deg: float | None = None
    quiet: bool = False
    gcs: GcsOptions | None = None  # GCS/offboard links (fomav.gcs); None: no links
    progress: float | None = None  # print "fc: progress t=S" every this many sim seconds
    extra_meta: dict[str, Any] = field(default_factory=dict)


def _declination(opts: FcOptions) -> float:
    """The FC's magnetic declination (rad): option, else the scenario's field, else WMM."""
    if opts.declination_deg is not None:
        return math.radians(opts.declination_deg)
    sc = opts.scenario
    field_ned = sc.sensors.get("earth_field") if sc is not None else None
    if isinstance(field_ned, list | tuple) and len(field_ned) == 3:
        try:
            return math.atan2(float(field_ned[1]), float(field_ned[0]))
        except (TypeError, ValueError):
            pass
    return math.radians(DEFAULT_DECLINATION_DEG)


class FlightController:
    """One FC process run: :meth:`run` returns the exit code."""

    def __init__(self, opts: FcOptions):
        self.opts = opts
        sc = opts.scenario
        self.rate = opts.rate or (sc.rates.control if sc else 500.0)
        self.dt = 1.0 / self.rate
        self.airframe = load_airframe(opts.vehicle or (sc.vehicle if sc else DEFAULT_VEHICLE))
        self.controller = build_controller(sc, self.airframe, self.dt, opts.controller,
                                           opts.gains)
        self.stack = ControlStack(self.controller, self.airframe, self.dt)
        self._taker: Any = None  # the controller _take_internals last looked at
        self._inames: tuple | None = None  # its internals' names if it offers them as values
        self._ivals = array("d")  # a step's internals taken as values
        h = opts.home or ((sc.home.lat, sc.home.lon, sc.home.alt) if sc else PX4_HOME)
        self.home = Home(*h)
        # The commander flies the scenario (armed from the start) or waits landed for a GCS.
        # lockstep: the scenario reference of the next step is sampled while the sim
        # integrates (ReferenceAhead), not between the sensor frame and the actuator send
        reference = sc.reference if sc else None
        self._ahead = ReferenceAhead(reference) if reference is not None and not opts.realtime \
            else None
        self.gcs = FcGcs(opts.gcs, self.controller,
                         *controller_choice(sc, opts.controller, opts.gains), self.airframe,
                         self.dt, h, self._ahead or reference, opts.quiet)
        self.program = self.gcs.commander
        self._commander_health = self.gcs.health  # filled every step (_health)
        self._noaid = ParamWatch("EKF2_NOAID_TOUT", kind=int)
        if sc is not None and sc.params:  # the scenario's autopilot parameters, before t = 0
            where = Ctx(sc.source, sc.marks)
            apply_params(self.gcs.params, sc.params,
                         lambda name, why: where.error(("params", name), why))
        on_ground = sc is not None and sc.ground and sc.initial_state.position[2] <= GROUND_START_Z
        if sc is not None and sc.reference is not None and on_ground:
            self.program.start_on_ground()  # armed at pre-arm; ground hold (docs/fc.md)
        # A scenario mission: armed and started by the commander once pre-arm passes.
        self.mission_start = MissionStart(sc.mission) if sc is not None and sc.mission else None
        self._progress_next = 0.0
        g = self.airframe.g
        self.estimated = EstimatedSource(g, self.home, self.dt, _declination(opts))
        if sc is not None and sc.mission is None and not on_ground:
            # A scenario that starts in the air starts as a vehicle already in flight: its
            # estimator converged where the scenario puts it (docs/fc.md, "In-flight start").
            init = sc.initial_state
            self.estimated.est.start_in_flight(init.position, init.velocity, self.rate)
        self.truth_src = TruthSource(g, self.home)
        self.source: EstimatedSource | TruthSource = (
            self.truth_src if opts.truth else self.estimated)
        self.duration = opts.duration if opts.duration is not None else (
            sc.duration if sc else None)
        # The last control step is k = N - 1 with N = round(duration * rate), as in
        # the in-process loop and the sim's lockstep loop.
        period_us = self._period_us = round(1e6 / self.rate)
        self.end_usec = None if self.duration is None else \
            (max(1, round(self.duration * self.rate)) - 1) * period_us
        self.link = SimLink(opts.sim, opts.bind, spin_s=opts.spin_us * 1e-6)
        # lockstep on the estimator: a step's truth datagram, read with its sensors, is
        # decoded after the actuator send (_control; fomav.link.udp, "Truth after the send")
        self.link.hold_truth = not opts.realtime and not opts.truth
        self._actuator_flags = 0 if opts.realtime else LOCKSTEP_FLAG
        self.recorder = None
        if opts.record:
            from fomav.fc.record import FcRecorder

            self.recorder = FcRecorder()
        self.stop_reason: str | None = None
        self.controller_fault: str | None = None  # ControllerFault's line, if one ended the run
        self.failsafe = False
        self.counters = {"steps": 0, "stale_sensor": 0, "stale_gps": 0, "not_ready": 0,
                         "truth_late": 0, "heartbeats_in": 0, "gps": 0}
        # arrays, not lists: the cyclic GC walks every float of a list (docs/fc.md, "Clock")
        self.est_err = {"pos": array("d"), "vel": array("d"), "att": array("d")}
        self.last_sensor_usec = -1
        self.last_sensor_wall: float | None = None
        self._pending_gps: list[Any] = []
        self._last_gps_usec = -1
        self._truth_by_usec: dict[int, Any] = {}
        self._pending_sensor: Any = None
        self._truth_seen = False
        # steps whose truth frame had not come when they ran: (time_usec, state, score it,
        # record row or None), settled when it comes (_truth_for)
        self._truth_late: list[tuple[int, VehicleState, bool, int | None]] = []
        self._frame_offsets: list[float] | None = [] if opts.realtime else None
        self._n_frames_seen = 0
        self._pending_since = 0.0
        self._hb_next = 0.0
        self._n_steps = 0
        self._step_kept: tuple[Any, ...] = ()  # the last step's state and reference (_control)
        self._hover = self.stack.mixer.mix(self.airframe.hover_thrust, (0.0, 0.0, 0.0)).motors
        self._last_thrust = 0.0
        # real time only (_run_realtime sets them); the summary reports them when a clock ran
        self.clock: RealtimeClock | None = None
        self.clock_shift = 0.0  # s, the one phase shift of the clock (_align)
        self.slack_gc: SlackGc | None = None
        self.scheduling = ""  # what realtime_priority obtained
        self.flog: FcLog | None = None  # last: nothing after it may fail and leave it open
        if opts.log is not None or opts.foxglove is not None:
            from fomav.fc.flightlog import FcLog
            from fomav.fc.logmeta import fc_metadata

            self.flog = FcLog.open(  # the metadata made by the writer, after the fork
                opts.log, partial(fc_metadata, opts, self.airframe, self.rate, self.home),
                home=self.home, nominal=self.dt / opts.speed if opts.realtime else None,
                sim_link=self.link, gcs=self.gcs, live=opts.foxglove,
                detach=opts.log_detach, build_nice=opts.log_build_nice)
            self.gcs.event_hook = self._commander_event
        self.gcs.forward_failure = self._forward_failure  # MAV_CMD_INJECT_FAILURE to the sim

    # --- output ---------------------------------------------------------------

    def say(self, text: str, err: bool = False, always: bool = False) -> None:
        if self.flog is not None:
            self.flog.say(text, err)
        if err:
            print(f"fc: {text}", file=sys.stderr, flush=True)
        elif always or not self.opts.quiet:
            print(f"fc: {text}", flush=True)

    def _heartbeat(self, now: float) -> None:
        if now < self._hb_next:
            return
        self._hb_next = now + (HEARTBEAT_PERIOD if self.last_sensor_wall is not None
                               else CONNECT_PERIOD)
        status = mav.MAV_STATE_CRITICAL if self.failsafe else (
            mav.MAV_STATE_ACTIVE if self.program.armed else mav.MAV_STATE_STANDBY)
        self.link.send(self.link.encoder.heartbeat(
            mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, self.program.base_mode(),
            self.program.custom_mode(), status))

    def _commander_event(self, severity: int, text: str) -> None:
        """A commander event (a STATUSTEXT to ground stations) on the log's ``/events``."""
        if self.flog is not None:
            self.flog.event(SEVERITY_LEVEL.get(severity, "info"), text, "commander")

    def _forward_failure(self, f: fl.Failure) -> None:
        """An accepted MAV_CMD_INJECT_FAILURE to the simulator, which applies it."""
        p1, p2, p3 = fl.params_of(f)
        self.link.send(self.link.encoder.encode(mav.MAVLink_command_long_message(
            SIM_SYSID, SIM_COMPID, fl.MAV_CMD_INJECT_FAILURE, 0, p1, p2, p3, 0, 0, 0, 0)))
        self.say(f"CMD_INJECT_FAILURE, {f.describe()}: sent to the simulator")

    def _on_sim_command_ack(self, m: Any) -> None:
        """The simulator's answer to a forwarded failure: when it is in force."""
        if m.command != fl.MAV_CMD_INJECT_FAILURE:
            return
        result = mav.enums["MAV_RESULT"][m.result].name.removeprefix("MAV_RESULT_") \
            if m.result in mav.enums["MAV_RESULT"] else str(m.result)
        text = (f"simulator: CMD_INJECT_FAILURE {result}, in force from t = "
                f"{m.result_param2 * 1e-3:.3f} s")
        if self.flog is not None:
            self.flog.event("warning" if m.result == fl.ACCEPTED else "error", text, "sim")
        if not self.opts.quiet:
            print(f"fc: {text}", flush=True)

    def _actuators(self, time_usec: int, motors: list[float], armed: bool) -> None:
        mode = self.program.base_mode()
        if armed:
            controls = (*motors, *NO_CONTROLS[len(motors):])  # 16; the encoder's padding costs more
        else:
            mode &= ~mav.MAV_MODE_FLAG_SAFETY_ARMED
            controls = NO_CONTROLS
        link = self.link
        link.send(link.encoder.hil_actuator_controls(time_usec, controls, mode,
                                                     self._actuator_flags))

    # --- input ----------------------------------------------------------------

    def _dispatch(self, msgs: list[Any]) -> None:
        """Route messages; sensors become pending control steps (lockstep) or estimates."""
        for m in msgs:
            mid = getattr(m, "msgid", -1)  # hot messages; pymavlink's (the others) have none
            if mid == MSG_HIL_SENSOR:
                self._on_sensor(m)
            elif mid == MSG_ODOMETRY:
                self._on_truth(m)
            elif mid == MSG_HIL_STATE_QUATERNION:
                if m.time_usec not in self._truth_by_usec:  # ODOMETRY, if sent, wins
                    self._on_truth(m)
            elif mid == MSG_HIL_GPS:
                if m.time_usec <= self._last_gps_usec:  # a re-sent step's fix, fused already
                    self.counters["stale_gps"] += 1
                    continue
                self._last_gps_usec = m.time_usec
                self.counters["gps"] += 1
                self._pending_gps.append(m)
            elif mid == MSG_HEARTBEAT:
                self.counters["heartbeats_in"] += 1
            elif mid == -1 and m.get_type() == "COMMAND_ACK":
                self._on_sim_command_ack(m)

    def _on_sensor(self, m: Any) -> None:
        if m.time_usec <= self.last_sensor_usec:
            self.counters["stale_sensor"] += 1
            return
        if self.last_sensor_wall is None:
            self.say("sim link up", always=True)  # fomav sitl waits for this line
        self.last_sensor_usec = m.time_usec
        self.last_sensor_wall = now = time.monotonic()
        if self.opts.realtime:
            self._consume_sensor(m)
        else:
            if self._pending_sensor is not None:  # superseded before it was answered
                self.counters["stale_sensor"] += 1
            self._pending_sensor = m
            self._pending_since = now

    def _on_truth(self, m: Any) -> None:
        self._truth_seen = True
        if self.opts.realtime:
            self.truth_src.on_truth(m)
        self._truth_by_usec[m.time_usec] = m  # the old ones go after the send (_forget_truth)

    def _forget_truth(self) -> None:
        """Keep the newest :data:`TRUTH_KEPT` truth frames once twice as many are in (after a
        step's send: freeing frames is no work the sim should wait for)."""
        tb = self._truth_by_usec
        if len(tb) > 2 * TRUTH_KEPT:
            for k in sorted(tb)[:-TRUTH_KEPT]:
                del tb[k]

    def _consume_sensor(self, m: Any) -> None:
        """Estimator/truth update for one sensor frame, GPS due at its time first."""
        usec = m.time_usec
        if self._pending_gps:
            due = [g for g in self._pending_gps if g.time_usec <= usec]
            if due:
                self._pending_gps = [g for g in self._pending_gps if g.time_usec > usec]
        else:
            due = []
        if not self.opts.truth:  # flying on truth, the estimator is not run
            self.estimated.sensor(m)
            for g in due:
                self.estimated.gps(g)
        else:
            self.truth_src.sensor(m)
            tr = self._truth_by_usec.get(usec)
            if tr is not None:
                self.truth_src.on_truth(tr)

    # --- control --------------------------------------------------------------

    def _control(self, time_usec: int, lateness_us: float = 0.0) -> None:
        """One control update at sensor time ``time_usec`` and the answer to the sim."""
        w0 = time.perf_counter()
        t = time_usec * 1e-6
        src = self.source
        ready = src.ready
        state = src.state(t) if ready else VehicleState(t=t)
        nav = self._health(ready, time_usec)
        known = state if ready else None
        program = self.program
        ref, self.controller = self.gcs.before(t, known, self.stack, self._last_thrust)
        if self.mission_start is not None:
            self.mission_start.step(program, t)
        armed = program.armed and not self.failsafe
        idle = program.idle
        cmd: Command | None = None
        deferred = False
        if armed and ready and not idle:
            if program.ground_hold:
                motors, cmd = self.stack.hold(state, ref)
            else:  # its internals taken or filled after the send
                motors, cmd = self.stack.update(state, ref, True)
                deferred = True
            self._last_thrust = cmd.thrust
        else:
            n = len(self.airframe.rotors)
            motors = ([self.gcs.idle_command] * n if idle else list(self._hover)) \
                if armed else [0.0] * n
            self._last_thrust = 0.0
            if armed and not ready:
                self.counters["not_ready"] += 1
        self._actuators(time_usec, motors, armed)
        step_us = (time.perf_counter() - w0) * 1e6
        if self.link.held:  # this step's truth, read before the send (fomav.link.udp)
            self._dispatch(self.link.take_held())
        names = None  # this step's internals' names if taken as values (self._ivals)
        if cmd is not None:  # the internals, the memories: the sim integrates meanwhile
            if deferred:
                names = self._take_internals()
            self.stack.finish_step()
        if self._ahead is not None:  # the next lockstep step's reference, while the sim works
            self._ahead.prepare((time_usec + self._period_us) * 1e-6)
        self.gcs.after(t, known, cmd, step_us * 1e-6 / self.dt, nav.gps_fix,
                       None if names is None else (names, self._ivals))
        self.counters["steps"] += 1
        if self.opts.progress is not None and t >= self._progress_next:
            self._progress_next = t + self.opts.progress
            print(f"fc: progress t={t:.3f}", flush=True)  # the scenario runner's progress bar
        truth = self._truth_for(time_usec, state)
        if self.recorder is not None:
            self.recorder.add(time_usec, armed, ref, state, truth, cmd, motors, step_us,
                              lateness_us, names, self._ivals)
        if self.flog is not None:  # after the actuator send: the sim integrates meanwhile
            self.flog.step(time_usec, armed, state, ref, cmd, motors, step_us, lateness_us,
                           self.clock.misses if self.opts.realtime else 0, names, self._ivals)
        # The commander holds this step's state and reference until the next step replaces
        # them, before its send; held here too, they are freed after it, now.
        self._step_kept = (state, ref)

    def _take_internals(self) -> tuple | None:
        """The step's internals into :attr:`_ivals`, their names, when the controller
        offers them as values (``ControlStack.take_internals``: the built-in ones; the
        command's dict then stays empty). None: they are in the dict."""
        stack = self.stack
        if stack.controller is not self._taker:  # the first step, or a retune's new one
            self._taker = stack.controller
            self._inames = stack.internal_names() if stack.takes_internals() else None
            self._ivals = array("d", bytes(8 * len(self._inames or ())))
        if self._inames is not None:
            stack.take_internals(self._ivals, 0)
        return self._inames

    def _health(self, ready: bool, time_usec: int) -> NavStatus:
        """What the commander checks, into :attr:`FcGcs.health`: the estimator, sensor frames
        in the last 0.5 s, a recent 3D fix, and the estimate's validity (``nav``,
        :mod:`fomav.estimator.validity`), which it returns."""
        (noaid_us,) = self._noaid.read(self.gcs.params)
        nav = TRUTH if self.opts.truth else self.estimated.nav(time_usec, noaid_us)
        seen = self.last_sensor_wall
        h = self._commander_health
        h.estimator_ready = ready
        h.sensors_ok = seen is not None and time.monotonic() - seen < 0.5
        h.gps_ok = nav.gps_fix is not None and nav.gps_fix >= 3
        h.failsafe = self.failsafe
        h.nav = nav
        return nav

    def _truth_for(self, time_usec: int, state: VehicleState) -> tuple | None:
        """Truth (pos, vel, euler) at ``time_usec`` if it is here, and the estimation errors.

        Flying on truth, the state *is* the truth. On the estimator, every
        :data:`TRUTH_EVERY`-th step is compared (the sim's own record has the truth
        of every step; this keeps the FC's step cheap), and with ``--record`` every
        step's truth goes into its row. The sim sends a step's truth just after its
        sensors, so in lockstep it usually arrives while the step runs: the step is
        then scored and its row filled at a later step, when its truth is in
        (always before the next sensor frame, which the sim sends only after our
        answer), or at the end (:meth:`_last_truth`). In real time the truth comes
        in the sensors' datagram. A truth frame that never comes leaves the step
        unscored and its row NaN.
        """
        self._forget_truth()
        if self.opts.truth:
            return state.pos, state.vel, state.euler
        if self._truth_late:
            self._settle_late_truth()
        self._n_steps += 1
        score = self._n_steps % TRUTH_EVERY == 0
        row = self.recorder.n if self.recorder is not None else None  # this step's row
        if not score and row is None:
            return None
        m = self._truth_by_usec.get(time_usec)
        if m is None:
            self._truth_late.append((time_usec, state, score, row))
            return None
        truth = self._pose(m)
        if score:
            self._score(truth, state)
        return truth

    def _settle_late_truth(self) -> None:
        """Score and record the steps of :attr:`_truth_late` whose truth has come."""
        tb, rec, waiting = self._truth_by_usec, self.recorder, []
        for late in self._truth_late:
            usec, state, score, row = late
            m = tb.get(usec)
            if m is None:
                waiting.append(late)
                continue
            truth = self._pose(m)
            if score:
                self._score(truth, state)
            if row is not None and rec is not None:
                rec.set_truth(row, *truth)
        self._truth_late = waiting[-TRUTH_KEPT:]  # older frames are no longer kept

    def _pose(self, m: Any) -> tuple:
        """Truth (pos, vel, euler) of frame ``m``."""
        q, pos, vel, _ = truth_pose(m, self.home)
        return pos, vel, fr.quat_to_euler(q)  # type: ignore[arg-type]

    def _score(self, truth: tuple, state: VehicleState) -> None:
        """Estimation errors of ``state`` against ``truth`` (pos, vel, euler)."""
        pos, vel, euler = truth
        if self.estimated.ready:
            self.est_err["pos"].append(math.dist(pos, state.pos))
            self.est_err["vel"].append(math.dist(vel, state.vel))
            self.est_err["att"].append(max(abs(fr.wrap_pi(a - b))
                                           for a, b in zip(euler, state.euler, strict=True)))

    def _lockstep_ready(self) -> bool:
        """The pending sensor step may run (its truth frame is here, or waited long enough)."""
        m = self._pending_sensor
        if m is None:
            return False
        if not self.opts.truth or not self._truth_seen or m.time_usec in self._truth_by_usec:
            return True  # the estimator needs no truth; scoring it can wait (_truth_for)
        if time.monotonic() - self._pending_since > TRUTH_WAIT:
            self.counters["truth_late"] += 1
            return True
        return False

    def _finished(self, time_usec: int) -> bool:
        return self.end_usec is not None and time_usec >= self.end_usec

    # --- supervision ------------------------------------------------------------

    def _turn(self) -> int | None:
        """Top of every loop turn, either clock: heartbeat, then :meth:`_supervise`."""
        now = time.monotonic()
        self._heartbeat(now)
        return self._supervise(now)

    def _supervise(self, now: float) -> int | None:
        """Sim-lost and never-seen checks; returns an exit code when it is time to stop."""
        o = self.opts
        if self.last_sensor_wall is None:
            if now - self._t_start > o.wait_sim:
                self.say(f"no sensor data from the simulator at {o.sim[0]}:{o.sim[1]} "
                         f"within {o.wait_sim:g} s", err=True)
                return EXIT_NO_SIM
            return None
        silent = now - self.last_sensor_wall
        if silent > o.sim_timeout and not self.failsafe:
            self.failsafe = True
            self.program.disarm()
            self.say(f"sim lost: no sensor data for {o.sim_timeout:g} s; failsafe: motors off",
                     err=True)
            self._actuators(max(self.last_sensor_usec, 0), [0.0] * 4, False)
        if self.failsafe and silent > o.sim_timeout + o.lost_exit:
            return EXIT_SIM_LOST
        return None

    def _stop(self, signum: int, _frame: Any) -> None:
        self.stop_reason = signal.Signals(signum).name

    # --- loops ---------------------------------------------------------------------

    def run(self) -> int:
        """Fly until the duration, a signal or a lost sim; then report, record, exit code."""
        old = {s: signal.signal(s, self._stop) for s in (signal.SIGINT, signal.SIGTERM)}
        self._t_start = time.monotonic()
        self._w_start = time.perf_counter()
        code = EXIT_OK
        try:
            self.say(f"sim link {self.link.address[0]}:{self.link.address[1]} -> "
                     f"{self.opts.sim[0]}:{self.opts.sim[1]}, "
                     f"{'real time' if self.opts.realtime else 'lockstep'} at {self.rate:g} Hz, "
                     f"{'truth' if self.opts.truth else 'estimator'}, "
                     f"{'scenario ' + self.opts.scenario.name if self.opts.scenario else 'idle'}")
            for line in self.gcs.connection_lines():
                self.say(line)
            freeze_heap()  # the start-up heap is never garbage; no GC pass walks it again
            code = self._run_realtime() if self.opts.realtime else self._run_lockstep()
        except ControllerFault as exc:
            self.controller_fault, self.stop_reason = str(exc), "controller fault"
            self.say(f"error: {exc}", err=True)
            self._actuators(max(self.last_sensor_usec, 0), [0.0] * 4, False)
            code = EXIT_CONTROLLER
        finally:
            for s, h in old.items():
                signal.signal(s, h)
            if self.link.held:  # a step that ended before its send: its truth is logged too
                self._dispatch(self.link.take_held())
            self._report(code)
            if self.flog is not None:
                self.flog.close(code, self.summary())
            self.link.close()
            self.gcs.close()
        return code

    def _run_lockstep(self) -> int:
        link = self.link
        while self.stop_reason is None:
            code = self._turn()
            if code is not None:
                return code
            self._dispatch(link.receive(0.05 if self.last_sensor_wall else CONNECT_PERIOD))
            if self._lockstep_ready():
                m = self._pending_sensor
                self._pending_sensor = None
                self._consume_sensor(m)
                self._control(m.time_usec)
                if self._finished(m.time_usec):
                    self.stop_reason = "duration"
                del m  # freed now, after the send, not when the next frame replaces it
        self._last_truth()
        return EXIT_OK

    def _last_truth(self) -> None:
        """Wait (up to :data:`TRUTH_WAIT`) for the last step's truth frame, which the sim
        sends after that step's sensors: the log, the record and the scores end with it."""
        link, usec = self.link, self.last_sensor_usec
        self._dispatch(link.drain())
        if self._truth_seen and (self.recorder is not None or self.flog is not None):
            end = time.monotonic() + TRUTH_WAIT
            while usec not in self._truth_by_usec and (left := end - time.monotonic()) > 0:
                self._dispatch(link.receive(left))
        if self._truth_late:
            self._settle_late_truth()

    def _run_realtime(self) -> int:
        with SlackGc() as slack_gc:  # young GC collections in the slack, not inside steps
            self.slack_gc = slack_gc
            return self._realtime_loop(slack_gc)

    def _realtime_loop(self, slack_gc: SlackGc) -> int:
        link = self.link
        precise_timers()
        busy = self.opts.rt_busy_wait
        # a SCHED_FIFO task that never sleeps is throttled by the kernel (50 ms a second)
        self.scheduling = realtime_priority(0 if busy else self.opts.rt_priority)
        self.say(f"real-time loop at {self.scheduling}"
                 + (", busy-waiting between steps (one core)" if busy else ""))
        period = self.dt / self.opts.speed
        clock = RealtimeClock(period, min(self.opts.rt_spin_us * 1e-6, MAX_SPIN_SHARE * period),
                              idle=slack_gc)
        self.clock = clock

        def arrived(msgs: list[Any]) -> None:
            """Frames read the moment they came: now is their arrival."""
            offsets = self._frame_offsets
            if offsets is not None:
                self._note_arrival(offsets, msgs, time.perf_counter())
            self._dispatch(msgs)

        def block(seconds: float) -> None:
            # select, not the link's poll: poll rounds 1.1 ms up to 2 ms, past the release
            if wait_readable(link.sock, min(seconds, 0.05)):
                arrived(link.drain())

        def poll(seconds: float) -> None:
            # --rt-busy-wait: never sleep, so the VM never halts the vCPU (a halted one was
            # woken 1-2.5 ms late now and then: the deadline misses; docs/fc.md "Clock")
            end = time.perf_counter() + min(seconds, 0.05)
            while time.perf_counter() < end:
                msgs = link.drain()
                if msgs:
                    arrived(msgs)
                    return

        wait = poll if busy else block

        while self.stop_reason is None:
            code = self._turn()
            if code is not None:
                return code
            late = clock.wait(wait)
            self._dispatch(link.drain())
            if self.last_sensor_usec >= 0:
                self._control(self.last_sensor_usec, late * 1e6)
                if self._finished(self.last_sensor_usec):
                    self.stop_reason = "duration"
            clock.done()
            offsets = self._frame_offsets
            if offsets is not None and len(offsets) >= ALIGN_FRAMES:
                self._align(clock, offsets)
        return EXIT_OK

    def _note_arrival(self, offsets: list[float], msgs: list[Any], now: float) -> None:
        """Wall time minus sim time of each sensor frame: the sim's release phase + delay."""
        for m in msgs:
            if m.msgid == MSG_HIL_SENSOR:
                if self._n_frames_seen >= ALIGN_SKIP:
                    offsets.append(now - m.time_usec * 1e-6 / self.opts.speed)
                self._n_frames_seen += 1

    def _align(self, clock: RealtimeClock, offsets: list[float]) -> None:
        """Phase the clock a quarter period after the sim's frames (once).

        Two free-running clocks at one rate keep whatever phase they start with.
        The sim starts its clock on our first answer, so our releases came just
        before its own, and each answer raced its next release: lost, the sim
        stepped on the answer before (counted as ``missing``). A quarter period
        after the frame, the answer to frame k is there long before release k+1.
        The earliest offset of the frames is the sim's release phase (the others
        were read late or delayed on the way).
        """
        self._frame_offsets = None
        shift = clock.align(min(offsets) + ALIGN_PHASE * clock.period)
        self.clock_shift = shift
        self.say(f"real-time clock phased {ALIGN_PHASE:g} period after the sim's frames "
                 f"(shifted {shift * 1e6:.0f} us)")

    # --- exit -------------------------------------------------------------------------

    def summary(self) -> dict[str, Any]:
        """Counters, link statistics, estimator errors and timing of this run."""
        out: dict[str, Any] = dict(self.counters)
        out["link"] = self.link.stats()
        out["estimated_rejected"] = self.estimated.rejected
        out["estimator_held"] = dict(self.estimated.held)
        for k, v in self.est_err.items():
            if v:
                out[f"est_{k}_rms"] = math.sqrt(sum(e * e for e in v) / len(v))
                out[f"est_{k}_max"] = max(v)
        wall = time.perf_counter() - self._w_start
        out["wall_time"] = wall
        if self.last_sensor_usec > 0:
            out["real_time_factor"] = self.last_sensor_usec * 1e-6 / max(wall, 1e-9)
        clock = self.clock
        if clock is not None:
            out["clock"] = clock.summary()
            out["clock"]["scheduling"] = self.scheduling
            out["clock"]["phase_shift_us"] = self.clock_shift * 1e6
            if self.slack_gc is not None:
                out["clock"]["gc_collections"] = list(self.slack_gc.collections)
        out["stop"] = self.stop_reason
        if self.controller_fault is not None:
            out["controller_fault"] = self.controller_fault
        out["gcs"] = self.gcs.summary()
        return out

    def _report(self, code: int) -> None:
        s = self.summary()
        link = s["link"]
        dropped = {k: link[k] for k in ("bad_crc", "truncated", "garbage_bytes", "mavlink1",
                                        "unknown_id", "foreign_sysid", "signed", "bad_flags",
                                        "decode_errors", "foreign_addr") if link.get(k)}
        self.say(f"stopped ({s['stop'] or 'exit ' + str(code)}): {s['steps']} control steps, "
                 f"{link['datagrams']} datagrams in, dropped {dropped or 'none'}, "
                 f"stale sensor frames {s['stale_sensor']}")
        if "clock" in s:
            c = s["clock"]
            self.say(f"real-time clock: {int(c['misses'])} deadline misses in "
                     f"{int(c['steps'])} steps, jitter p99 {c['jitter_p99_us']:.0f} us")
        if "est_pos_rms" in s:
            self.say(f"estimator error vs truth: position rms {s['est_pos_rms']:.3f} m "
                     f"(max {s['est_pos_max']:.3f}), attitude rms "
                     f"{math.degrees(s['est_att_rms']):.2f} deg")
        if self.recorder is not None and self.opts.record is not None:
            meta = {"summary": s, "rate": self.rate, "truth": self.opts.truth,
                    "realtime": self.opts.realtime, "exit_code": code,
                    "controller_fault": self.controller_fault,
                    "controller": getattr(self.controller, "name", type(self.controller).__name__),
                    "scenario": self.opts.scenario.name if self.opts.scenario else None,
                    **self.opts.extra_meta}
            self.recorder.save(self.opts.record, meta)
