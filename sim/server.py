"""The simulator process's loop: the sim link over UDP, in lockstep or in real time.

Lockstep (default; docs/sim.md, "Lockstep protocol"): send HIL_SENSOR (+
HIL_GPS when due) stamped ``time_usec = t_k``, then the truth
(HIL_STATE_QUATERNION, ODOMETRY) in a second datagram, wait for the
HIL_ACTUATOR_CONTROLS with ``flags`` bit 0 set and ``time_usec == t_k``, apply
its ``controls[0..n-1]`` (zero unless ``mode`` has the armed bit), integrate to
``t_k+1``. One loop serves every link: what goes out at step k and which
answer is in force is asked of a :class:`LockstepLink` (:class:`CleanLink`
here; :class:`sim.linkfaults.FaultedLink` with link faults, one datagram a
frame). Waiting is a bounded spin (an answer usually comes within ~100 µs, and
a blocking wake-up from the other core costs ~80 µs: docs/architecture.md) and then
a blocking poll with a timeout; a real-time watchdog re-sends the last
datagram after ``resend_timeout`` and gives up after ``loss_timeout`` (exit, or
free-run in real time). Never a silent hang, never an unbounded busy loop.

Real time (``realtime=True``): releases at ``t_start + k T / speed`` from the
monotonic clock (no drift), stepping with the latest actuator frame; late
releases and steps without a fresh actuator frame are counted. Waits there use
``select.select`` (µs timeouts; ``poll`` rounds up to whole milliseconds, which
sent the frames up to 1 ms after their release) with a 1 µs timer slack, and
the start-up heap is frozen out of the cyclic GC (a generation-2 pass over it
took tens of ms; docs/sitl.md, "Real time").

Everything malformed on the link is counted (codec stats) and dropped.
"""

from __future__ import annotations

import errno
import json
import math
import os
import select
import socket
import sys
import time
from array import array
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from mavshared import codec
from mavshared import failure as fl
from mavshared.address import in_use_hint
from mavshared.heap import freeze_heap
from mavshared.rtsched import DEFAULT_RT_PRIORITY, precise_timers, realtime_priority
from sim.errors import SimConfigError
from sim.events import EventSchedule
from sim.faults import SensorFaults
from sim.injection import FailureInjector
from sim.linkfaults import FaultedLink, LinkFaultModel, RealtimeLink, Send, TruthFrames
from sim.model import Quadrotor
from sim.sensors import Sensors, snapshot
from sim.world import World

EXIT_OK = 0
EXIT_CONFIG = 2  # bad option or file, port in use, bad address
EXIT_LOST = 3  # the controller went silent after it had answered
EXIT_NO_PEER = 4  # the controller never appeared within --wait-peer
EXIT_DIVERGED = 5  # the vehicle's state overflowed: no sensor can be modelled any more


class Diverged(Exception):
    """The model's state is no longer finite (:meth:`Quadrotor.finite`); carries the time."""


# HEARTBEAT of the simulator component (docs/mavlink.md)
_HB = (codec._mav.MAV_TYPE_GENERIC, codec._mav.MAV_AUTOPILOT_INVALID, 0, 0,
       codec._mav.MAV_STATE_ACTIVE)
_CALM = (0.0,) * 6  # D of a world that does nothing (no disturbances, wind or events)


@dataclass(slots=True)
class ServerOptions:
    """Command-line options of the simulator (docs/sim.md lists them)."""

    bind: tuple[str, int] = ("127.0.0.1", 4560)
    target: tuple[str, int] | None = None
    rate: int = 500  # sensor/control rate, Hz
    physics_rate: int = 1000  # RK4 rate, Hz; a multiple of rate
    realtime: bool = False
    speed: float | None = None  # real time: 1.0 unless given; lockstep: a pace (None: none)
    duration: float | None = None  # sim seconds
    resend_timeout: float = 0.25  # s of wall time
    loss_timeout: float = 5.0
    wait_peer: float = 30.0
    on_loss: str = "exit"  # or "free-run"
    spin_us: float = 200.0
    record: Path | None = None
    accept_sysids: tuple[int, ...] = (codec.AUTOPILOT_SYSID,)
    send_truth: bool = True
    ground: bool = False  # flat ground at home altitude (z = 0): rest, take off, land
    heartbeat_period: float = 1.0
    rt_priority: int = DEFAULT_RT_PRIORITY  # real time: SCHED_FIFO priority, 0 = normal
    quiet: bool = False

    def check(self) -> None:
        """Raise :class:`SimConfigError` on values the loop cannot honour."""
        if self.rate <= 0 or 1_000_000 % self.rate:
            raise SimConfigError(f"--rate: must divide 1000000 (an integer period in µs), "
                                 f"got {self.rate}")
        if self.physics_rate < 1000 or self.physics_rate % self.rate:
            raise SimConfigError(f"--physics-rate: must be >= 1000 and a multiple of --rate "
                                 f"({self.rate}), got {self.physics_rate}")
        if self.speed is not None and not (self.speed > 0 and math.isfinite(self.speed)):
            raise SimConfigError(f"--speed: must be > 0, got {self.speed}")
        for name in ("resend_timeout", "loss_timeout", "wait_peer"):
            if not getattr(self, name) > 0:
                raise SimConfigError(f"--{name.replace('_', '-')}: must be > 0")
        if self.duration is not None and not self.duration > 0:
            raise SimConfigError(f"--duration: must be > 0, got {self.duration}")
        if self.on_loss not in ("exit", "free-run"):
            raise SimConfigError(f"--on-loss: must be exit or free-run, got {self.on_loss!r}")


@dataclass(slots=True)
class LoopStats:
    """What the loop counted; printed as one JSON line at exit."""

    steps: int = 0
    sent: int = 0
    resends: int = 0
    actuator_frames: int = 0
    answered: int = 0
    stale_actuator: int = 0  # wrong time_usec (e.g. an answer to a re-sent frame)
    not_lockstep: int = 0  # lockstep flag clear while in lockstep
    foreign_addr: int = 0  # valid frames from an address other than the controller's
    late: int = 0  # real time: a release started more than one period late
    missing: int = 0  # real time: stepped without a fresh actuator frame
    starved: int = 0  # of those, frames out < half a period before the release: the sim late
    recv_errors: int = 0
    max_wait_ms: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)


class Recorder:
    """Exact ground truth at each sensor step, written as ``.npz`` at exit.

    Rows go into one flat ``array('d')``: a list per step was a container the
    cyclic GC had to walk (and never untracks) in the real-time loop.
    """

    def __init__(self) -> None:
        self.rows = array("d")

    def add(self, t: float, model: Quadrotor, dist: tuple[float, ...],
            motors: list[float]) -> None:
        self.rows.extend((t, *model.state, *model.rotor_speeds, *dist, *motors))

    def write(self, path: Path, model: Quadrotor, meta: dict[str, Any]) -> None:
        n = len(model.rotor_speeds)
        a = np.array(self.rows, dtype=float).reshape(-1, 1 + 12 + n + 6 + n)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(
                fh, t=a[:, 0], state=a[:, 1:13], rotor_speeds=a[:, 13:13 + n],
                disturbance=a[:, 13 + n:19 + n], motor_cmd=a[:, 19 + n:],
                final_t=np.float64(model.t), final_state=np.array(model.state),
                final_rotor_speeds=np.array(model.rotor_speeds),
                meta=np.array(json.dumps(meta)),
            )
        os.replace(tmp, path)


class LockstepLink(Protocol):
    """What the lockstep loop asks the sim link at step ``k`` (one loop, any link).

    A frame is ``(stamp µs, datagram)``. :meth:`out` sends what goes out at step
    ``k`` and names the frame whose answer the loop waits for (``None``: no
    wait); :meth:`command` is told that answer (``None`` if none) and gives the
    actuator frame in force over ``[t_k, t_k+1)``; :meth:`last` is the frame
    still owed to the controller after the last step.
    """

    def out(self, k: int, stamp: int, sensors: bytes, snap: Any) -> tuple[int, bytes] | None: ...

    def command(self, k: int, answer: Any) -> Any: ...

    def last(self) -> tuple[int, bytes] | None: ...


class CleanLink:
    """The sim link without faults: each step's frames go out at once, their answer is in force.

    The truth follows the sensors in a second datagram, built while the
    controller works on them (docs/sitl.md); a re-send carries both in one.
    """

    __slots__ = ("_send", "_truth")

    def __init__(self, send: Send, truth: TruthFrames) -> None:
        self._send, self._truth = send, truth

    def out(self, k: int, stamp: int, sensors: bytes, snap: Any) -> tuple[int, bytes]:
        send = self._send
        send(sensors)
        truth = self._truth(k, snap)
        if truth:
            send(truth)
        return stamp, sensors + truth

    def command(self, k: int, answer: Any) -> Any:
        return answer

    def last(self) -> None:
        return None


class SimServer:
    """One simulator: model, sensors, socket, loop. ``run()`` returns the exit code."""

    def __init__(self, world: World, opts: ServerOptions, ideal_sensors: bool = False) -> None:
        opts.check()
        self.world = world
        self.opts = opts
        self.model = Quadrotor(world.params, world.position, world.velocity, world.euler,
                               world.euler_rate)
        if opts.ground:
            self.model.ground_z = 0.0
        cfg = world.sensors.ideal() if ideal_sensors else world.sensors
        self.sensors = Sensors(cfg, world.home, opts.rate, world.seed, world.params.g)
        # Faults (docs/sim.md): sensor faults on the sensor fields, link faults on the datagrams.
        self.faults = (SensorFaults(world.sensor_faults, world.seed, self.sensors.proj,
                                    world.home.alt) if world.sensor_faults else None)
        self.link_faults = (LinkFaultModel(world.link_faults, world.seed)
                            if world.link_faults else None)
        self._rt_link: RealtimeLink | None = None  # real time with link faults
        self.enc = codec.Encoder(codec.SIM_SYSID, codec.SIM_COMPID)
        self.dec = codec.Decoder(accept_sysids=opts.accept_sysids)
        self.stats = LoopStats()
        self.recorder = Recorder() if opts.record else None
        self.stop_requested = False
        self.n_motors = len(world.params.rotors)
        # MAV_CMD_INJECT_FAILURE from the FC: entries of the same engines (sim/injection.py)
        self.injector = FailureInjector(self.n_motors, self._sensor_faults, self._event_schedule)
        self.period_us = 1_000_000 // opts.rate
        self.substeps = opts.physics_rate // opts.rate
        self.dt = 1.0 / opts.physics_rate
        self.gps_period_us = round(1e6 / cfg.gps.rate)
        self._next_gps_us = 0
        self._next_hb = 0.0
        self.peer: tuple[str, int] | None = None  # where actuator frames come from
        self.target = opts.target  # where frames go
        self.latest: Any = None  # latest actuator frame from the peer
        self._answer: Any = None
        self._expect_us = -1
        self._fresh = False
        self._last_actuator_wall = 0.0
        self._warned_not_lockstep = False
        self._peer_new = False  # the peer was just learned: send what it missed
        self.sock = self._bind(opts.bind)
        self._poll = select.poll()
        self._poll.register(self.sock.fileno(), select.POLLIN)

    # --- socket ------------------------------------------------------------------

    @staticmethod
    def _bind(addr: tuple[str, int]) -> socket.socket:
        host, port = addr
        try:
            infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
        except socket.gaierror as exc:
            raise SimConfigError(f"--bind: bad address {host}:{port} ({exc.strerror})") from None
        family, _, _, _, sockaddr = infos[0]
        sock = socket.socket(family, socket.SOCK_DGRAM)
        try:
            sock.bind(sockaddr)
        except OSError as exc:
            sock.close()
            hint = (f"; {in_use_hint('--bind', host, port)}"
                    if exc.errno == errno.EADDRINUSE else "")
            raise SimConfigError(f"--bind: cannot bind UDP {host}:{port}: "
                                 f"{exc.strerror or exc}{hint}") from None
        sock.setblocking(False)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        return sock

    @property
    def address(self) -> tuple[str, int]:
        return self.sock.getsockname()[:2]

    def close(self) -> None:
        self.sock.close()

    def _send(self, data: bytes) -> None:
        rt = self._rt_link
        if rt is not None and self.stats.steps > 0:  # link faults, real time (after t_0)
            for d, _ in rt.route("out", data, None, self.model.t, time.monotonic()):
                self._sendto(d)
            return
        self._sendto(data)

    def _link_due(self) -> None:
        """Real-time link faults: pass on the delayed datagrams whose time has come."""
        assert self._rt_link is not None
        for direction, data, addr in self._rt_link.due(time.monotonic()):
            if direction == "out":
                self._sendto(data)
            else:
                self._handle(data, addr)

    def _sendto(self, data: bytes) -> None:
        if self.target is None:
            return
        try:
            self.sock.sendto(data, self.target)
            self.stats.sent += 1
        except OSError:
            self.stats.recv_errors += 1

    def _recv_nowait(self) -> bool:
        """Handle one waiting datagram; ``False`` when none is waiting."""
        try:
            data, addr = self.sock.recvfrom(65536)
        except BlockingIOError:
            return False
        except OSError:  # e.g. ICMP port unreachable reported on the socket
            self.stats.recv_errors += 1
            return True
        rt = self._rt_link
        if rt is not None and rt.inbound and self.stats.steps > 0:
            for d, a in rt.route("in", data, addr[:2], self.model.t, time.monotonic()):
                self._handle(d, a)
            return True
        self._handle(data, addr[:2])
        return True

    def _handle(self, data: bytes, addr: tuple[str, int]) -> None:
        msgs = self.dec.feed(data)
        if not msgs:
            return
        if self.peer is None:
            self.peer = addr
            if self.target is None:
                self.target = addr
            self._peer_new = True
            self._say(f"sim: controller connected from {addr[0]}:{addr[1]}")
        elif addr != self.peer:
            self.stats.foreign_addr += len(msgs)
            return
        for m in msgs:
            mid = getattr(m, "msgid", None)  # hot messages; pymavlink's (the rest) have none
            if mid == codec.MSG_HIL_ACTUATOR_CONTROLS:
                self._on_actuator(m)
            elif mid is None and m.get_type() == "COMMAND_LONG":
                self._on_command(m)

    def _on_command(self, m: Any) -> None:
        """COMMAND_LONG for the simulator: MAV_CMD_INJECT_FAILURE (the FC forwards what it
        accepted), applied from now; one COMMAND_ACK each (other commands: UNSUPPORTED)."""
        if m.target_system not in (0, codec.SIM_SYSID) or \
                m.target_component not in (0, codec.SIM_COMPID):
            return
        t = self.model.t
        result = fl.UNSUPPORTED
        if m.command == fl.MAV_CMD_INJECT_FAILURE:
            f = fl.decode(m.param1, m.param2, m.param3)
            result = fl.DENIED if f is None else self.injector.apply(f, t)
            what = f.describe() if f is not None else "not a number"
            self._say(f"sim: CMD_INJECT_FAILURE, {what}: "
                      f"{codec._mav.enums['MAV_RESULT'][result].name} at t = {t:.3f} s")
        ack = codec._mav.MAVLink_command_ack_message(
            m.command, result, 0, int(round(t * 1000.0)), m.get_srcSystem(), m.get_srcComponent())
        self._send(self.enc.encode(ack))

    def _sensor_faults(self) -> SensorFaults:
        """The run's sensor faults, made empty on the first injection if it had none."""
        if self.faults is None:
            self.faults = SensorFaults((), self.world.seed, self.sensors.proj,
                                       self.world.home.alt)
        return self.faults

    def _event_schedule(self) -> EventSchedule:
        """The run's vehicle changes, made empty on the first motor injection if none."""
        dist = self.world.disturbances
        if dist.events is None:
            dist.events = EventSchedule((), None, "MAV_CMD_INJECT_FAILURE")
        return dist.events

    def _on_actuator(self, m: Any) -> None:
        st = self.stats
        st.actuator_frames += 1
        self.latest = m
        self._fresh = True
        self._last_actuator_wall = time.monotonic()
        if self.opts.realtime:
            self._answer = m  # any frame answers (used to detect the first contact)
            return
        if not m.flags & codec.LOCKSTEP_FLAG:
            st.not_lockstep += 1
            if not self._warned_not_lockstep:
                self._warned_not_lockstep = True
                print("sim: warning: actuator frames without the lockstep flag while in "
                      "lockstep (is the controller in real-time mode?)", file=sys.stderr)
        elif m.time_usec == self._expect_us:
            self._answer = m
        else:
            st.stale_actuator += 1

    def _say(self, line: str) -> None:
        if not self.opts.quiet or line.startswith("sim: ready"):
            print(line, flush=True)

    # --- frames --------------------------------------------------------------------

    def _frames(self, k: int) -> bytes:
        """All frames of sensor step ``k`` in one datagram (real time, faulted links)."""
        snap = snapshot(self.model)
        return self._sensor_frames(k, snap) + self._truth_frames(k, snap)

    def _truth_frames(self, k: int, snap: Any) -> bytes:
        """HIL_STATE_QUATERNION and ODOMETRY of step ``k`` (empty with ``--no-truth``)."""
        if not self.opts.send_truth:
            return b""
        t_us = k * self.period_us
        enc, sen = self.enc, self.sensors
        return (enc.hil_state_quaternion(*sen.truth_fields(t_us, snap))
                + enc.odometry(*sen.odometry_fields(t_us, snap)))

    def _sensor_frames(self, k: int, snap: Any) -> bytes:
        """What the controller needs for step ``k``: HIL_SENSOR, and HIL_GPS when due."""
        t_us = k * self.period_us
        enc, sen = self.enc, self.sensors
        faults = self.faults
        if faults is None:
            out = enc.hil_sensor(*sen.hil_sensor_fields(k, t_us, snap))
        else:
            out = enc.hil_sensor(*faults.hil_sensor(sen.hil_sensor_fields(k, t_us, snap),
                                                     t_us / 1e6))
        if t_us >= self._next_gps_us:
            gps = sen.hil_gps_fields(t_us, snap)
            if faults is not None:
                gps = faults.hil_gps(gps, t_us / 1e6)
            if gps is not None:
                out += enc.hil_gps(*gps)
            self._next_gps_us += self.gps_period_us
        return out

    def _heartbeat(self) -> None:
        now = time.monotonic()
        if now >= self._next_hb and self.target is not None:
            self._next_hb = now + self.opts.heartbeat_period
            self._send(self.enc.heartbeat(*_HB))

    def _advance(self, k: int, motors: list[float]) -> None:
        """Integrate ``t_k -> t_k+1`` with ``motors`` held; record the step first."""
        model = self.model
        dist = self.world.disturbances
        base = k * self.substeps
        # asked once a step (a Python __len__): an injected failure adds events between steps
        acting = len(dist) > 0
        d = dist.apply(model, base * self.dt) if acting else _CALM
        if self.recorder is not None:
            self.recorder.add(k * self.period_us * 1e-6, model, d, motors)
        for j in range(self.substeps):
            if j and acting:
                d = dist.apply(model, (base + j) * self.dt)
            model.step(self.dt, motors, d)
        model.t = (k + 1) * self.period_us * 1e-6  # exact clock, no float accumulation
        self.stats.steps += 1
        if not model.finite():
            raise Diverged(model.t)

    def _motors(self, m: Any) -> list[float]:
        """``controls[0..n-1]`` if armed, else zeros (and zeros before any frame)."""
        if m is None or not m.mode & codec.ARMED_FLAG:
            return [0.0] * self.n_motors
        return list(m.controls[: self.n_motors])

    def _steps_total(self) -> int | None:
        d = self.opts.duration
        return None if d is None else round(d * self.opts.rate)

    # --- the loops -------------------------------------------------------------------

    def run(self) -> int:
        """Serve until the duration, a stop request, controller loss or divergence; its code."""
        host, port = self.address
        self._say(f"sim: ready on {host}:{port}")
        code = 1  # what an exception escaping the loop exits with: the stats and record say so
        try:
            code = self._run_realtime(0) if self.opts.realtime else self._run_lockstep()
        except Diverged as exc:
            code = EXIT_DIVERGED
            print(f"sim: error: the vehicle's state is no longer finite at t = {exc.args[0]:.3f} s "
                  "(the flight diverged); stopped", file=sys.stderr)
        finally:
            self._finish(code)
        return code

    def _run_lockstep(self) -> int:
        """Step ``k``: the link sends what is due, the loop waits for the answer, integrates.

        Which frames go out at step ``k`` and which answer is in force is the
        link's (:class:`LockstepLink`; link faults in :mod:`sim.linkfaults`); the
        exchange, its watchdog and the integration are this loop's, for every link.
        """
        total = self._steps_total()
        link = self._lockstep_link()
        pace = self._lockstep_pace()
        k = 0
        while not self.stop_requested and (total is None or k < total):
            if pace is not None:
                pace(k)
            snap = snapshot(self.model)
            sensors = self._sensor_frames(k, snap)
            self._heartbeat()
            frame = link.out(k, k * self.period_us, sensors, snap)
            answer = None
            if frame is not None:
                code = self._exchange(frame)
                if code is not None:
                    return code
                answer = self._answer
            self._advance(k, self._motors(link.command(k, answer)))
            k += 1
        frame = None if self.stop_requested else link.last()
        if frame is not None:  # the controller's last step: delivered, answered, not integrated
            code = self._exchange(frame)
            if code is not None:
                return code
        return EXIT_OK

    def _lockstep_pace(self) -> Callable[[int], None] | None:
        """With ``speed`` in lockstep: hold step ``k`` until ``t_1 + (k - 1) T / speed``.

        At most ``speed`` times real time, as PX4's lockstep with
        ``PX4_SIM_SPEED_FACTOR``: the clock is still the sensor timestamps, so the
        flight is the same as unpaced, only slow enough for a viewer or a ground
        station to follow. ``t_1``: when step 1 is due (the controller's first answer).
        """
        if self.opts.speed is None:
            return None
        period = self.period_us * 1e-6 / self.opts.speed
        spin = self.opts.spin_us * 1e-6
        t1 = 0.0

        def pace(k: int) -> None:
            nonlocal t1
            if k == 1:
                t1 = time.monotonic()
            elif k > 1:
                self._wait_until(t1 + (k - 1) * period, spin)

        return pace

    def _lockstep_link(self) -> LockstepLink:
        """The link the loop asks: clean, or with this run's ``link: sim`` faults."""
        if self.link_faults is None:
            return CleanLink(self._send, self._truth_frames)
        return FaultedLink(self.link_faults, self.period_us, self._send, self._truth_frames)

    def _exchange(self, frame: tuple[int, bytes]) -> int | None:
        """Wait for the answer to ``frame`` (stamp µs, datagram); ``None`` when it came.

        Otherwise the run ends here: the exit code (free-running in real time
        first, with ``--on-loss free-run``).
        """
        self._expect_us = frame[0]
        self._answer = None
        outcome = self._await_answer(frame[1])
        if outcome == "ok":
            self.stats.answered += 1
            return None
        if outcome == "stop":
            return EXIT_OK
        if outcome == "lost" and self.opts.on_loss == "free-run":
            print("sim: controller lost; free-running in real time", file=sys.stderr)
            return self._run_realtime(self.stats.steps, from_lockstep=True)
        return self._report_loss(outcome)

    def _report_loss(self, outcome: str) -> int:
        if outcome == "no-peer":
            print(f"sim: error: no controller answered within --wait-peer "
                  f"{self.opts.wait_peer:g} s", file=sys.stderr)
            return EXIT_NO_PEER
        print(f"sim: error: controller lost (no answer for {self.opts.loss_timeout:g} s)",
              file=sys.stderr)
        return EXIT_LOST

    def _await_answer(self, datagram: bytes) -> str:
        """Wait for the answer to ``datagram``: bounded spin, then poll; re-send; give up."""
        start = time.monotonic()
        first = self.stats.answered == 0
        limit = start + (self.opts.wait_peer if first else self.opts.loss_timeout)
        resend_at = start + self.opts.resend_timeout
        spin_end = time.perf_counter() + self.opts.spin_us * 1e-6
        recv = self._recv_nowait
        while True:
            while recv():
                if self._answer is not None:
                    self._note_wait(start)
                    return "ok"
                if self._peer_new:
                    self._peer_new = False
                    self._heartbeat()
                    self._send(datagram)
            if time.perf_counter() < spin_end:
                continue
            now = time.monotonic()
            if self.stop_requested:
                return "stop"
            self._heartbeat()
            if now >= limit:
                return "no-peer" if first else "lost"
            if now >= resend_at:
                self._send(datagram)
                self.stats.resends += 1
                resend_at = now + self.opts.resend_timeout
            wait = min(resend_at, limit, now + 0.1) - now  # 0.1 s: notice signals
            self._poll.poll(max(wait, 0.0) * 1000.0)

    def _note_wait(self, start: float) -> None:
        ms = (time.monotonic() - start) * 1000.0
        if ms > self.stats.max_wait_ms:
            self.stats.max_wait_ms = ms

    def _run_realtime(self, k0: int, from_lockstep: bool = False) -> int:
        """Paced to ``t_start + (k - k0) T / speed`` on the monotonic clock.

        The frames of ``t_k0`` go out first and the clock starts when the first
        actuator frame arrives (bounded by ``wait_peer``), so a run starts at the
        same state whenever the controller comes up. Iteration ``k`` integrates
        ``t_k-1 -> t_k`` with the latest actuator frame, then sends the frames of
        ``t_k``. Entered from a lost lockstep run, the frames of ``k0`` are out.
        """
        total = self._steps_total()
        if self.link_faults is not None and not from_lockstep:  # free-running: faults end
            self._rt_link = RealtimeLink(self.link_faults)
        precise_timers()
        self.stats.extra["scheduling"] = realtime_priority(self.opts.rt_priority)
        freeze_heap()  # the start-up heap is never garbage: no GC pass walks it again
        wall_period = self.period_us * 1e-6 / (self.opts.speed or 1.0)
        spin = self.opts.spin_us * 1e-6
        lost = from_lockstep
        if not from_lockstep:
            datagram = self._frames(k0)
            self._expect_us = k0 * self.period_us
            self._answer = None
            self._send(datagram)
            outcome = self._await_answer(datagram)
            if outcome == "stop":
                return EXIT_OK
            if outcome != "ok":
                return self._report_loss(outcome)
        t_start = sent_at = time.monotonic()
        k = k0 + 1
        while not self.stop_requested:
            release = t_start + (k - k0) * wall_period
            self._wait_until(release, spin)
            if self.stop_requested:
                break
            now = time.monotonic()
            if now - release > wall_period:
                self.stats.late += 1
            if not self._fresh:
                self.stats.missing += 1
                if now - sent_at < 0.5 * wall_period:
                    self.stats.starved += 1
            self._fresh = False
            self._advance(k - 1, self._motors(self.latest))
            if total is not None and k >= total:
                break
            self._heartbeat()
            self._send(self._frames(k))
            sent_at = time.monotonic()
            if not lost and sent_at - self._last_actuator_wall > self.opts.loss_timeout:
                if self.opts.on_loss != "free-run":
                    return self._report_loss("lost")
                print("sim: controller lost; free-running", file=sys.stderr)
                lost = True
            k += 1
        return EXIT_OK

    def _wait_until(self, release: float, spin: float) -> None:
        """Receive until ``release``: poll with a timeout, then spin the last ``spin`` s."""
        recv = self._recv_nowait
        rt = self._rt_link
        while True:
            while recv():
                pass
            if rt is not None:
                self._link_due()
            now = time.monotonic()
            left = release - now
            if left <= 0 or self.stop_requested:
                return
            if left > spin:
                wait = min(left - spin, 0.1)
                if rt is not None:
                    wait = max(min(wait, rt.next_due() - now), 0.0)
                if wait > 0.0:  # select: µs timeout (poll's is rounded up to whole ms)
                    select.select((self.sock,), (), (), wait)

    # --- exit ---------------------------------------------------------------------------

    def _finish(self, code: int) -> None:
        self.close()
        st = self.stats
        st.extra = {**st.extra, "codec": self.dec.stats.as_dict(), "exit_code": code,
                    "sim_time": round(self.model.t, 9),
                    "nan_commands": self.model.nan_commands}
        if self.faults is not None:
            st.extra["sensor_faults"] = self.faults.counts
        if self.link_faults is not None:
            st.extra["link_faults"] = self.link_faults.counts
        if self.injector.log:
            st.extra["failures_injected"] = self.injector.log
        print("sim: stats " + json.dumps(_stats_dict(st)), file=sys.stderr, flush=True)
        if self.recorder is not None and self.opts.record is not None:
            meta = {"rate": self.opts.rate, "physics_rate": self.opts.physics_rate,
                    "seed": self.world.seed, "vehicle": str(self.world.vehicle_path),
                    "realtime": self.opts.realtime, "exit_code": code}
            self.recorder.write(self.opts.record, self.model, meta)


def _stats_dict(st: LoopStats) -> dict[str, Any]:
    out = {name: getattr(st, name) for name in st.__slots__ if name != "extra"}
    out["max_wait_ms"] = round(st.max_wait_ms, 3)
    out.update(st.extra)
    return out
