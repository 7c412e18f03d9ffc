"""The ground-station side of the flight controller: links, commands, parameters, telemetry.

:class:`GcsServer` owns the GCS and offboard :class:`~fomav.gcs.link.MavEndpoint`\\ s
and, once per control step (:meth:`GcsServer.service`), reads at most
``FMV_GCS_MAXDG`` datagrams per link, dispatches them, then sends what is due:

* COMMAND_LONG / COMMAND_INT -> one COMMAND_ACK each (the commander's result,
  or this module's for message requests; ``UNSUPPORTED`` for the rest);
* the parameter protocol (PARAM_REQUEST_LIST streamed a few per step so a
  list request cannot stall the loop, PARAM_REQUEST_READ by name or index,
  PARAM_SET echoed with the stored value and type to every link);
* the mission protocol (:mod:`fomav.mission.protocol`);
* offboard setpoints (SET_POSITION_TARGET_LOCAL_NED, SET_ATTITUDE_TARGET);
* MAVLink FTP answered with NAK, so MAVProxy falls back to the parameter
  protocol at once (no FTP capability is advertised);
* telemetry on the simulated clock (:mod:`fomav.gcs.telemetry`), commander
  events as STATUSTEXT, MISSION_ITEM_REACHED, controller internals.
"""

from __future__ import annotations

import math
import struct
import time
from array import array
from collections import deque
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.commander.commander import Commander
from fomav.gcs import telemetry as tm
from fomav.gcs.link import AUTOPILOT, MavEndpoint
from fomav.mission.protocol import MissionProtocol
from fomav.params.store import Param, ParamStore
from mavshared import frames as fr

PARAMS_PER_STEP = 8  # PARAM_VALUEs streamed per control step during a list request
# Telemetry messages per link and controller-internals messages per control step: at most
# this many packs (~15 µs each in pymavlink) per step, so that the 1 s grid where every
# default rate meets, and the 11 internals at once, do not make one step ~1 ms long.
TELEMETRY_PER_STEP = 2
INTERNALS_PER_STEP = 2
FTP_NAK, FTP_ACK = 129, 128
FTP_ERR_FAIL, FTP_ERR_UNKNOWN_COMMAND, FTP_ERR_FILE_NOT_FOUND = 1, 7, 10
FTP_OPEN_RO, FTP_TERMINATE, FTP_RESET = 4, 1, 2
STATUSTEXT_LEN = 50

# SET_POSITION_TARGET_LOCAL_NED type mask groups
POS_IGNORE = 0b111
VEL_IGNORE = 0b111 << 3
ACC_IGNORE = 0b111 << 6
YAW_IGNORE = 1 << 10
YAW_RATE_IGNORE = 1 << 11
GLOBAL_SETPOINT_FRAMES = (mav.MAV_FRAME_GLOBAL_INT, mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                          mav.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT)  # as PX4 accepts


INT32_MAX = 2**31 - 1
# commands PX4 accepts for any component of its system (mavlink_receiver evaluate_target_ok)
ANY_COMPONENT = (mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mav.MAV_CMD_REQUEST_PROTOCOL_VERSION)


def _cmd_params(m: Any) -> list[float]:
    """Params 1-7 of COMMAND_LONG / COMMAND_INT (x, y as degE7 ints -> degrees, or local m).

    COMMAND_INT's x = y = INT32_MAX means "not given" (NaN), as PX4 reads it.
    """
    if m.get_type() == "COMMAND_INT":
        if m.x == INT32_MAX and m.y == INT32_MAX:
            return [m.param1, m.param2, m.param3, m.param4, math.nan, math.nan, m.z]
        scale = 1e-4 if m.frame in (mav.MAV_FRAME_LOCAL_NED,) else 1e-7
        return [m.param1, m.param2, m.param3, m.param4, m.x * scale, m.y * scale, m.z]
    return [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]


class GcsServer:
    """Links, protocols and telemetry; see the module docstring."""

    def __init__(self, links: list[MavEndpoint], commander: Commander, params: ParamStore,
                 geo: Any, thrust_max: float, params_file: Path | None = None):
        self.links = links
        self.cmdr = commander
        self.params = params
        self.geo = geo
        self.mission = MissionProtocol(commander, geo)
        self.params_file = params_file
        self.snap = tm.Snapshot(commander=commander, geo=geo, thrust_max=thrust_max)
        self.snap.battery.capacity_mah = float(params.value("FMV_BAT_CAP"))
        self.schedules = {id(ln): tm.Schedule(ln.name) for ln in links}
        # per link: index of the next PARAM_VALUE of a list request (a request restarts it in
        # O(1): a flood of list requests must not cost a queue of every parameter each)
        self._param_next: dict[int, int] = {id(ln): len(params) for ln in links}
        self._nvf_next = 0.0
        self._nvf_queue: deque[Any] = deque()  # internals messages still to send
        self.counters = {"commands": 0, "unsupported": 0, "denied": 0, "param_sets": 0,
                         "ftp_nak": 0, "setpoints": 0, "ignored": 0, "foreign_target": 0,
                         "gcs_heartbeats": 0, "timesync": 0, "system_time": 0}
        self.service_us = array("d")  # µs per step (an array: the cyclic GC walks lists)
        self.on_event: Any = None  # (severity, text) of each commander event as it is sent

    # --- the per-step entry ------------------------------------------------------

    def service(self, t: float, state: Any, command: Any, load: float = 0.0,
                gps_fix: int = 0, dt: float = 0.0, taken: tuple[tuple, Any] | None = None
                ) -> None:
        """One step: bounded receive, dispatch, then what is due on the simulated clock.
        ``taken``: the command's internals as (names, values), its dict being empty."""
        w0 = time.perf_counter()
        s = self.snap
        s.t, s.state, s.command, s.load, s.gps_fix = t, state, command, load, gps_fix
        s.taken = taken
        thrust = command.thrust if command is not None else 0.0
        s.battery.step(dt, thrust / s.thrust_max, self.cmdr.armed and not self.cmdr.idle)
        now = time.monotonic()
        limit = int(self.params.value("FMV_GCS_MAXDG"))
        for link in self.links:
            for msg, addr in link.poll(limit, now):
                self._dispatch(link, msg, addr, t, now)
        self.mission.service(now)
        self._events()
        for link in self.links:
            self._telemetry(link, t)
            self._stream_params(link)
        rate = float(self.params.value("FMV_NVF_RATE"))
        q = self._nvf_queue
        if rate > 0 and t >= self._nvf_next:
            self._nvf_next = t + 1.0 / rate
            q.clear()  # a set not sent yet (a rate above a few 10 Hz) gives way
            q.extend(tm.internals(s))
        for _ in range(min(INTERNALS_PER_STEP, len(q))):
            self.broadcast(q.popleft())
        self.service_us.append((time.perf_counter() - w0) * 1e6)
        if len(self.service_us) > 100_000:
            del self.service_us[:50_000]

    def broadcast(self, msg: Any) -> None:
        for link in self.links:
            link.send(msg)

    def close(self) -> None:
        for link in self.links:
            link.close()

    # --- dispatch -------------------------------------------------------------------

    def _dispatch(self, link: MavEndpoint, m: Any, addr: Any, t: float, now: float) -> None:
        kind = m.get_type()
        target = getattr(m, "target_system", None)
        if target not in (None, 0, AUTOPILOT[0]):
            self.counters["foreign_target"] += 1
            return
        comp = getattr(m, "target_component", None)
        if comp not in (None, 0, AUTOPILOT[1]) and kind not in ("MISSION_ITEM_INT",) and not (
                kind in ("COMMAND_LONG", "COMMAND_INT") and m.command in ANY_COMPONENT):
            self.counters["foreign_target"] += 1  # another component's (a camera...): no ACK
            return

        def reply(msg: Any) -> None:
            link.send(msg, addr)

        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(link, m, reply, t)
        elif kind.startswith("PARAM_"):
            self._param(link, m, reply)
        elif self.mission.handle(m, reply, now):
            pass
        elif kind in ("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT"):
            self._position_target(m, t)
        elif kind == "SET_ATTITUDE_TARGET":
            self._attitude_target(m, t)
        elif kind == "SET_MODE":
            main, sub = (m.custom_mode >> 16) & 0xFF, (m.custom_mode >> 24) & 0xFF
            res = self.cmdr.set_mode(t, main, sub) if m.base_mode & \
                mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED else mav.MAV_RESULT_DENIED
            reply(mav.MAVLink_command_ack_message(mav.MAV_CMD_DO_SET_MODE, res, 0, 0,
                                                  m.get_srcSystem(), m.get_srcComponent()))
        elif kind == "FILE_TRANSFER_PROTOCOL":
            self._ftp(m, reply)
        elif kind == "HEARTBEAT":
            self._heartbeat(link, m, t)
        elif kind == "TIMESYNC":
            self._timesync(m, reply, t)
        elif kind == "SYSTEM_TIME":  # PX4 sets its clock from it only when it has none
            self.counters["system_time"] += 1
        else:
            self.counters["ignored"] += 1

    def _heartbeat(self, link: MavEndpoint, m: Any, t: float) -> None:
        """A ground station's heartbeat on the GCS link feeds the data-link-loss failsafe.

        As PX4, only senders of type GCS count; unlike PX4 (every MAVLink instance),
        only on the GCS link: an offboard program (MAVSDK also says it is a GCS) on
        the offboard link is not the operator's ground station.
        """
        if link.name == "gcs" and m.type == mav.MAV_TYPE_GCS:
            self.counters["gcs_heartbeats"] += 1
            self.cmdr.gcs_heartbeat(t)
        else:
            self.counters["ignored"] += 1

    def _timesync(self, m: Any, reply: Any, t: float) -> None:
        """TIMESYNC request (tc1 = 0): answer tc1 = our time in ns, ts1 echoed, as PX4.

        Our time is the simulated clock (PX4's hrt is too in lockstep SITL). Answers
        to requests of our own (tc1 != 0) are not expected: the autopilot sends none.
        """
        if m.tc1 != 0:
            self.counters["ignored"] += 1
            return
        self.counters["timesync"] += 1
        reply(mav.MAVLink_timesync_message(int(t * 1e9), m.ts1))

    # --- commands ---------------------------------------------------------------------

    def _command(self, link: MavEndpoint, m: Any, reply: Any, t: float) -> None:
        self.counters["commands"] += 1
        p = _cmd_params(m)
        frame = m.frame if m.get_type() == "COMMAND_INT" else None
        after: list[Any] = []
        try:
            result = self._own_command(link, m.command, p, after)
            if result is None:
                result = self.cmdr.command(t, m.command, p, frame)
        except (ValueError, OverflowError, TypeError):  # NaN/inf where an int is needed
            result = mav.MAV_RESULT_DENIED
        if result is None:
            result = mav.MAV_RESULT_UNSUPPORTED
            self.counters["unsupported"] += 1
        elif result == mav.MAV_RESULT_DENIED:
            self.counters["denied"] += 1
        reply(mav.MAVLink_command_ack_message(m.command, result, 0, 0, m.get_srcSystem(),
                                              m.get_srcComponent()))
        for msg in after:
            reply(msg)

    def _own_command(self, link: MavEndpoint, cmd: int, p: list[float],
                     after: list[Any]) -> int | None:
        """Commands about messages and storage; None = the commander's (or unsupported)."""
        sched = self.schedules[id(link)]
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not math.isfinite(p[0]) or not math.isfinite(p[1]):
                return mav.MAV_RESULT_DENIED
            ok = sched.set_interval(int(p[0]), p[1])
            return mav.MAV_RESULT_ACCEPTED if ok else mav.MAV_RESULT_DENIED
        if cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            msgid = int(p[0])
            after.append(mav.MAVLink_message_interval_message(msgid, sched.interval_us(msgid)))
            return mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            build = tm.BUILDERS.get(int(p[0]))
            if build is None:
                return mav.MAV_RESULT_DENIED
            msg = build(self.snap)
            if msg is None:  # nothing to send now (no position, no GPS)
                return mav.MAV_RESULT_FAILED
            after.append(msg)
            return mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            after.append(tm.autopilot_version(self.snap))
            return mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION:  # PX4: REQUEST_MESSAGE(300)
            after.append(tm.protocol_version(self.snap))
            return mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_GET_HOME_POSITION:
            after.append(tm.home_position(self.snap))
            return mav.MAV_RESULT_ACCEPTED
        if cmd == mav.MAV_CMD_PREFLIGHT_STORAGE:
            return self._storage(p[0])
        return None

    def _storage(self, action: float) -> int:
        """PREFLIGHT_STORAGE param1: 0 = load parameters from the YAML file, 1 = save."""
        if self.params_file is None or action not in (0.0, 1.0):
            return mav.MAV_RESULT_DENIED
        from fomav.errors import UserError

        try:
            if action == 1.0:
                self.params.save_yaml(self.params_file)
            else:
                self.params.load_yaml(self.params_file, strict=False)
        except (OSError, UserError) as exc:
            self.cmdr.say(f"Parameter storage failed: {exc}", mav.MAV_SEVERITY_ERROR)
            return mav.MAV_RESULT_FAILED
        return mav.MAV_RESULT_ACCEPTED

    # --- parameters -------------------------------------------------------------------

    def _param_value(self, p: Param, index: int) -> Any:
        return mav.MAVLink_param_value_message(p.name.encode(), p.wire(), p.kind,
                                               len(self.params), index)

    def _param(self, link: MavEndpoint, m: Any, reply: Any) -> None:
        kind = m.get_type()
        store = self.params
        if kind == "PARAM_REQUEST_LIST":
            self._param_next[id(link)] = 0
        elif kind == "PARAM_REQUEST_READ":
            name = m.param_id.rstrip("\0") if isinstance(m.param_id, str) else ""
            if m.param_index >= 0:
                p, i = store.at(m.param_index), m.param_index
            else:
                p = store.get(name)
                i = store.index(name) if p is not None else -1
            if p is not None:
                reply(self._param_value(p, i))
        elif kind == "PARAM_SET":
            name = m.param_id.rstrip("\0") if isinstance(m.param_id, str) else ""
            p, err = store.set_wire(name, m.param_value, m.param_type)
            if p is None:
                self.cmdr.say(f"Param set: unknown {name}", mav.MAV_SEVERITY_WARNING)
                return
            self.counters["param_sets"] += 1
            if err is not None:
                self.cmdr.say(f"Param rejected: {err}"[:STATUSTEXT_LEN], mav.MAV_SEVERITY_WARNING)
            self.broadcast(self._param_value(p, store.index(p.name)))
        else:
            self.counters["ignored"] += 1

    def _stream_params(self, link: MavEndpoint) -> None:
        i = self._param_next[id(link)]
        n = len(self.params)
        if i >= n:
            return
        end = min(n, i + PARAMS_PER_STEP)
        self._param_next[id(link)] = end
        for k in range(i, end):
            link.send(self._param_value(self.params.at(k), k))

    # --- offboard ---------------------------------------------------------------------

    def _position_target(self, m: Any, t: float) -> None:
        """SET_POSITION_TARGET_LOCAL_NED (frame LOCAL_NED) or _GLOBAL_INT (lat/lon degE7,
        altitude per frame: GLOBAL_INT AMSL, RELATIVE_ALT_INT and TERRAIN_ALT_INT above
        home); velocity, acceleration and yaw are NED in both. One type-mask reading."""
        mask = m.type_mask
        rest = (m.vx, m.vy, m.vz, m.afx, m.afy, m.afz, m.yaw, m.yaw_rate)
        if not all(math.isfinite(v) for v in rest):
            self.counters["ignored"] += 1
            return
        pos = None
        if m.get_type() == "SET_POSITION_TARGET_GLOBAL_INT":
            if m.coordinate_frame not in GLOBAL_SETPOINT_FRAMES:
                self.counters["ignored"] += 1
                return
            if not mask & POS_IGNORE:
                pos = self.cmdr.global_position(m.lat_int * 1e-7, m.lon_int * 1e-7, m.alt,
                                                m.coordinate_frame)
                if pos is None:
                    self.counters["ignored"] += 1
                    return
        else:
            if m.coordinate_frame != mav.MAV_FRAME_LOCAL_NED or \
                    not all(math.isfinite(v) for v in (m.x, m.y, m.z)):
                self.counters["ignored"] += 1
                return
            if not mask & POS_IGNORE:
                pos = fr.ned_to_paper((m.x, m.y, m.z))
        vel = None if mask & VEL_IGNORE else fr.ned_to_paper((m.vx, m.vy, m.vz))
        acc = None if mask & ACC_IGNORE else fr.ned_to_paper((m.afx, m.afy, m.afz))
        yaw = None if mask & YAW_IGNORE else -m.yaw
        yaw_rate = None if mask & YAW_RATE_IGNORE else -m.yaw_rate
        if pos is None and vel is None and acc is None:
            self.counters["ignored"] += 1
            return
        self.counters["setpoints"] += 1
        self.cmdr.offboard_position(t, pos, vel, acc, yaw, yaw_rate)

    def _attitude_target(self, m: Any, t: float) -> None:
        mask = m.type_mask
        vals = (*m.q, m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate, m.thrust)
        if not all(math.isfinite(v) for v in vals):
            self.counters["ignored"] += 1
            return
        euler = None
        if not mask & mav.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            w, x, y, z = m.q
            n = math.sqrt(w * w + x * x + y * y + z * z)
            if n < 1e-6:
                self.counters["ignored"] += 1
                return
            euler = fr.quat_to_euler(fr.quat_mav_to_paper((w / n, x / n, y / n, z / n)))
        rates = None
        rate_bits = (mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
                     | mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
                     | mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
        if mask & rate_bits != rate_bits:
            rates = fr.frd_to_flu((m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate))
        thrust = None if mask & mav.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE else \
            min(max(m.thrust, 0.0), 1.0) * self.snap.thrust_max
        if euler is None and rates is None:
            self.counters["ignored"] += 1
            return
        self.counters["setpoints"] += 1
        if not self.cmdr.offboard_attitude(t, euler, rates, thrust):
            self.counters["ignored"] += 1

    # --- FTP --------------------------------------------------------------------------

    def _ftp(self, m: Any, reply: Any) -> None:
        """Every FTP request gets a NAK (Reset/Terminate an ACK): no file system here."""
        answer = ftp_nak(m)
        if answer is not None:
            self.counters["ftp_nak"] += 1
            reply(answer)

    # --- outgoing -----------------------------------------------------------------------

    def _events(self) -> None:
        c = self.cmdr
        while c.events:
            severity, text = c.events.popleft()
            self.statustext(text, severity)
            if self.on_event is not None:
                self.on_event(severity, text)
        while c.reached:
            self.broadcast(mav.MAVLink_mission_item_reached_message(c.reached.popleft()))

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """STATUSTEXT to every link, chunked when longer than 50 characters."""
        data = text.encode("utf-8", "replace")
        if len(data) <= STATUSTEXT_LEN:
            self.broadcast(mav.MAVLink_statustext_message(severity, data, 0, 0))
            return
        self._text_id = (getattr(self, "_text_id", 0) % 65535) + 1
        chunks = [data[i:i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
        for k, chunk in enumerate(chunks):
            self.broadcast(mav.MAVLink_statustext_message(severity, chunk, self._text_id, k))

    def _telemetry(self, link: MavEndpoint, t: float) -> None:
        for msgid in self.schedules[id(link)].due(t, TELEMETRY_PER_STEP):
            msg = tm.BUILDERS[msgid](self.snap)
            if msg is not None:  # None: nothing to say now (PX4 stops such streams)
                link.send(msg)


def ftp_nak(m: Any) -> Any:
    """The answer to a FILE_TRANSFER_PROTOCOL request from an autopilot without files.

    NAK (OpenFileRO: FileNotFound, others UnknownCommand; Reset/Terminate: ACK), so
    MAVProxy falls back to the parameter protocol at once. None for a short payload.
    """
    payload = bytes(m.payload)
    if len(payload) < 12:
        return None
    seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
    if opcode in (FTP_TERMINATE, FTP_RESET):
        code, data = FTP_ACK, b""
    else:
        code = FTP_NAK
        data = bytes([FTP_ERR_FILE_NOT_FOUND if opcode == FTP_OPEN_RO
                      else FTP_ERR_UNKNOWN_COMMAND])
    out = struct.pack("<HBBBBBBI", (seq + 1) & 0xFFFF, session, code, len(data), opcode,
                      0, 0, 0) + data
    out = out + b"\0" * (251 - len(out))
    return mav.MAVLink_file_transfer_protocol_message(0, m.get_srcSystem(),
                                                      m.get_srcComponent(), list(out))
