"""Telemetry: what the autopilot streams to ground stations, built from the flight state.

:class:`Snapshot` is the flight state at a control step (paper frames);
:data:`BUILDERS` turn it into MAVLink messages, converting to NED/FRD only
through :mod:`mavshared.frames`. :class:`Schedule` keeps per-link intervals
on the simulated clock: PX4-like defaults per link kind (:data:`DEFAULT_RATES`:
PX4's "normal" profile for the GCS link, its "onboard" profile, scaled to what
a Python loop affords, for the offboard link), changed by SET_MESSAGE_INTERVAL.
"""

from __future__ import annotations

import functools
import math
import struct
import time
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mav

from fomav.commander.commander import Commander
from fomav.control.base import Command, VehicleState
from mavshared import frames as fr
from mavshared import scaling as sc

M = mav.MAVLINK_MSG_ID_HEARTBEAT
# msg id -> Hz; PX4 mavlink_main.cpp "Normal" (GCS) and "Onboard" (offboard) profiles
DEFAULT_RATES: dict[str, dict[int, float]] = {
    "gcs": {
        mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0, mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 1.0, mav.MAVLINK_MSG_ID_ATTITUDE: 20.0,
        mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 10.0,
        mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 5.0,
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 5.0, mav.MAVLINK_MSG_ID_GPS_RAW_INT: 1.0,
        mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5, mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
        mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: 2.0,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0, mav.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    },
    "offboard": {
        mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0, mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
        mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 5.0, mav.MAVLINK_MSG_ID_ATTITUDE: 50.0,
        mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: 50.0,
        mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 30.0,
        mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 50.0, mav.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
        mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5, mav.MAVLINK_MSG_ID_VFR_HUD: 10.0,
        mav.MAVLINK_MSG_ID_BATTERY_STATUS: 0.5, mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: 10.0,
        mav.MAVLINK_MSG_ID_MISSION_CURRENT: 1.0, mav.MAVLINK_MSG_ID_ESTIMATOR_STATUS: 1.0,
    },
}
MAX_INTERVAL_S = 100.0

S = mav  # short alias for the sensor bits
SENSORS = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | S.MAV_SYS_STATUS_SENSOR_3D_MAG | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | S.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION | S.MAV_SYS_STATUS_SENSOR_YAW_POSITION
           | S.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | S.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
           | S.MAV_SYS_STATUS_AHRS | S.MAV_SYS_STATUS_SENSOR_BATTERY
           | S.MAV_SYS_STATUS_PREARM_CHECK)
IMU_BITS = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | S.MAV_SYS_STATUS_SENSOR_3D_MAG | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
CAPABILITIES = (mav.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT | mav.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mav.MAV_PROTOCOL_CAPABILITY_MISSION_INT | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mav.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2)
MSG_ID_PROTOCOL_VERSION = 300  # not in pymavlink's common dialect (MAVLink 2 only)
# ESTIMATOR_STATUS flags as PX4's EKF2 sets them (get_ekf_soln_status)
EST_READY = (mav.ESTIMATOR_ATTITUDE | mav.ESTIMATOR_VELOCITY_VERT | mav.ESTIMATOR_POS_VERT_ABS)
EST_XY = (mav.ESTIMATOR_VELOCITY_HORIZ | mav.ESTIMATOR_POS_HORIZ_REL
          | mav.ESTIMATOR_POS_HORIZ_ABS | mav.ESTIMATOR_PRED_POS_HORIZ_REL
          | mav.ESTIMATOR_PRED_POS_HORIZ_ABS)


@dataclass(slots=True)
class Battery:
    """A simulated 3S LiPo: current from the commanded thrust, voltage from the charge used."""

    capacity_mah: float = 1500.0
    used_mah: float = 0.0
    current_a: float = 0.0
    cells: int = 3

    def step(self, dt: float, thrust_fraction: float, armed: bool) -> None:
        """Current ~ thrust^1.5 (momentum theory), 8 A at full thrust, 0.3 A idle electronics."""
        self.current_a = 0.3 + (8.0 * max(thrust_fraction, 0.0) ** 1.5 if armed else 0.0)
        self.used_mah += self.current_a * dt / 3.6

    @property
    def remaining(self) -> float:
        return max(0.0, 1.0 - self.used_mah / self.capacity_mah)

    @property
    def cell_v(self) -> float:
        return 3.5 + 0.7 * self.remaining - 0.01 * self.current_a


@dataclass(slots=True)
class Snapshot:
    """The flight at one control step, paper frames (world NWU, body FLU), SI units."""

    t: float = 0.0
    state: VehicleState | None = None
    command: Command | None = None
    commander: Commander | None = None
    geo: Any = None
    thrust_max: float = 1.0
    load: float = 0.0  # fraction of the control period used
    battery: Battery = field(default_factory=Battery)
    gps_fix: int | None = 0  # of the last HIL_GPS within 1 s; None: no GPS (no GPS_RAW_INT)
    taken: tuple[tuple, Any] | None = None  # the command's internals as (names, values)

    @property
    def ms(self) -> int:
        return int(self.t * 1000.0) & 0xFFFFFFFF

    @property
    def usec(self) -> int:
        return int(self.t * 1e6)


def _st(s: Snapshot) -> VehicleState:
    return s.state if s.state is not None else VehicleState(t=s.t)


def heartbeat(s: Snapshot) -> Any:
    c = s.commander
    return mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                         c.base_mode(), c.custom_mode(), c.system_status(), 3)


def attitude(s: Snapshot) -> Any:
    st = _st(s)
    roll, pitch, yaw = fr.euler_paper_to_mav(*st.euler)
    p, q, r = fr.flu_to_frd(fr.euler_rates_to_body_rates(st.euler[0], st.euler[1],
                                                         st.euler_rate))
    return mav.MAVLink_attitude_message(s.ms, roll, pitch, yaw, p, q, r)


def attitude_quaternion(s: Snapshot) -> Any:
    st = _st(s)
    q = fr.quat_paper_to_mav(fr.euler_to_quat(*st.euler))
    p, qq, r = fr.flu_to_frd(fr.euler_rates_to_body_rates(st.euler[0], st.euler[1],
                                                          st.euler_rate))
    return mav.MAVLink_attitude_quaternion_message(s.ms, *q, p, qq, r, [0.0] * 4)


def _xy_valid(s: Snapshot) -> bool:
    """The estimate has a horizontal position (:mod:`fomav.estimator.validity`)."""
    return s.commander is None or s.commander.health.nav.xy_valid


def local_position_ned(s: Snapshot) -> Any:
    """None (not sent) without a horizontal position: PX4's stream needs xy_valid and
    v_xy_valid."""
    if not _xy_valid(s):
        return None
    st = _st(s)
    return mav.MAVLink_local_position_ned_message(s.ms, *fr.paper_to_ned(st.pos),
                                                  *fr.paper_to_ned(st.vel))


def _heading_cdeg(st: VehicleState) -> int:
    return sc.rad_to_cdeg_heading(fr.euler_paper_to_mav(*st.euler)[2])


def global_position_int(s: Snapshot) -> Any:
    """None (not sent) without a global position, as PX4's EKF2 publishes none then."""
    if not _xy_valid(s):
        return None
    st = _st(s)
    lat, lon, alt_rel_origin = s.geo.to_global(st.pos)
    home_z = s.commander.home[2]
    vn, ve, vd = fr.paper_to_ned(st.vel)
    return mav.MAVLink_global_position_int_message(
        s.ms, sc.deg_to_degE7(lat), sc.deg_to_degE7(lon),
        sc.m_to_mm(s.geo.alt + alt_rel_origin), sc.m_to_mm(st.pos[2] - home_z),
        sc.mps_to_cmps_i16(vn), sc.mps_to_cmps_i16(ve), sc.mps_to_cmps_i16(vd),
        _heading_cdeg(st))


def gps_raw_int(s: Snapshot) -> Any:
    """None (not sent) when no HIL_GPS came for 1 s: PX4 streams it on each GPS sample."""
    fix = s.gps_fix
    if fix is None:
        return None
    st = _st(s)
    lat, lon, alt = s.geo.to_global(st.pos)
    vel = math.hypot(st.vel[0], st.vel[1])
    vn, ve, _ = fr.paper_to_ned(st.vel)
    cog = sc.rad_to_cdeg_heading(math.atan2(ve, vn)) if vel > 0.2 else 65535
    return mav.MAVLink_gps_raw_int_message(
        s.usec, fix, sc.deg_to_degE7(lat), sc.deg_to_degE7(lon), sc.m_to_mm(s.geo.alt + alt),
        30 if fix >= 3 else 65535, 50 if fix >= 3 else 65535, sc.mps_to_cmps_u16(vel), cog,
        10 if fix >= 3 else 0, 0, 300, 500, 100, 0, 0)


def home_position(s: Snapshot) -> Any:
    c = s.commander
    lat, lon, alt = s.geo.to_global(c.home)
    x, y, z = fr.paper_to_ned(c.home)
    return mav.MAVLink_home_position_message(
        sc.deg_to_degE7(lat), sc.deg_to_degE7(lon), sc.m_to_mm(s.geo.alt + alt), x, y, z,
        [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0, s.usec)


def extended_sys_state(s: Snapshot) -> Any:
    return mav.MAVLink_extended_sys_state_message(mav.MAV_VTOL_STATE_MC, s.commander.landed)


def vfr_hud(s: Snapshot) -> Any:
    st = _st(s)
    speed = math.hypot(st.vel[0], st.vel[1])
    hdg = _heading_cdeg(st) // 100
    thrust = s.command.thrust if (s.command and s.commander.armed) else 0.0
    throttle = int(round(100.0 * min(max(thrust / s.thrust_max, 0.0), 1.0)))
    return mav.MAVLink_vfr_hud_message(speed, speed, hdg, throttle, s.geo.alt + st.pos[2],
                                       st.vel[2])


def sys_status(s: Snapshot) -> Any:
    c = s.commander
    h = c.health
    health = SENSORS
    if not h.sensors_ok:
        health &= ~IMU_BITS
    if c.position_loss.invalid or not h.nav.xy_valid:  # MAVSDK: is_global_position_ok
        health &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
    if not h.estimator_ready:
        health &= ~mav.MAV_SYS_STATUS_AHRS
    if c.prearm_failure() is not None and not c.armed:
        health &= ~mav.MAV_SYS_STATUS_PREARM_CHECK
    enabled = SENSORS if c.armed else SENSORS & ~(
        mav.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mav.MAV_SYS_STATUS_SENSOR_XY_POSITION_CONTROL
        | mav.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL)
    b = s.battery
    present = SENSORS
    if c.fence_enabled:  # present and enabled with a limit set; healthy unless breached
        present |= mav.MAV_SYS_STATUS_GEOFENCE
        enabled |= mav.MAV_SYS_STATUS_GEOFENCE
    if not c.fence_breached:
        health |= mav.MAV_SYS_STATUS_GEOFENCE
    return mav.MAVLink_sys_status_message(
        present, enabled | mav.MAV_SYS_STATUS_PREARM_CHECK, health,
        min(1000, int(s.load * 1000)), int(b.cell_v * b.cells * 1000), int(b.current_a * 100),
        int(b.remaining * 100), 0, 0, 0, 0, 0, 0, 0, 0, 0)


def estimator_status(s: Snapshot) -> Any:
    """ESTIMATOR_STATUS: EKF2's solution flags (horizontal ones only while the estimate has a
    horizontal position, else constant-position mode) and the 1-sigma accuracies."""
    h = s.commander.health
    nav = h.nav
    flags = 0
    if h.estimator_ready:
        flags = EST_READY | (EST_XY if nav.xy_valid else mav.ESTIMATOR_CONST_POS_MODE)
    return mav.MAVLink_estimator_status_message(s.usec, flags, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                                                nav.eph, nav.epv)


def battery_status(s: Snapshot) -> Any:
    b = s.battery
    cells = [int(b.cell_v * 1000)] * b.cells + [65535] * (10 - b.cells)
    return mav.MAVLink_battery_status_message(
        0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 32767, cells,
        int(b.current_a * 100), int(b.used_mah), -1, int(b.remaining * 100), 0,
        mav.MAV_BATTERY_CHARGE_STATE_OK, [0, 0, 0, 0], 0, 0)


def attitude_target(s: Snapshot) -> Any:
    cmd = s.command
    if cmd is None:
        euler, thrust = _st(s).euler, 0.0
    else:
        euler, thrust = cmd.attitude_target, cmd.thrust
    q = fr.quat_paper_to_mav(fr.euler_to_quat(*euler))
    mask = (mav.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE
            | mav.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE
            | mav.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE)
    return mav.MAVLink_attitude_target_message(s.ms, mask, q, 0.0, 0.0, 0.0,
                                               min(max(thrust / s.thrust_max, 0.0), 1.0))


def mission_current(s: Snapshot) -> Any:
    c = s.commander
    n = len(c.mission)
    state = mav.MISSION_STATE_NO_MISSION if n == 0 else (
        mav.MISSION_STATE_ACTIVE if c.mode.name == "MISSION" else mav.MISSION_STATE_PAUSED)
    return mav.MAVLink_mission_current_message(c.mission_current, n, state,
                                               1 if c.mode.name == "MISSION" else 0)


@functools.cache
def _flight_sw_version() -> int:
    """fomav's version as AUTOPILOT_VERSION's word (parsed once: a flood of requests for it
    must not parse it each time)."""
    from fomav import __version__

    major, minor, patch = (int(x) for x in (__version__.split(".") + ["0", "0"])[:3])
    return (major << 24) | (minor << 16) | (patch << 8) | mav.FIRMWARE_VERSION_TYPE_DEV


def autopilot_version(s: Snapshot) -> Any:
    return mav.MAVLink_autopilot_version_message(
        CAPABILITIES, _flight_sw_version(), 0, 0, 0, b"fomav\0\0\0", b"\0" * 8, b"\0" * 8, 0,
        0, 1, [0] * 18)


class ProtocolVersionMessage(mav.MAVLink_message):
    """PROTOCOL_VERSION (300), which pymavlink's ``common`` lacks: the same packing as its
    generated classes (fields in wire order, crc_extra 217 from the XML definition)."""

    id = MSG_ID_PROTOCOL_VERSION
    msgname = "PROTOCOL_VERSION"
    fieldnames = ["version", "min_version", "max_version", "spec_version_hash",
                  "library_version_hash"]
    crc_extra = 217
    unpacker = struct.Struct("<HHH8s8s")

    def __init__(self, version: int, min_version: int, max_version: int,
                 spec_version_hash: bytes, library_version_hash: bytes):
        mav.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field, self._instance_offset = None, -1
        self.version, self.min_version, self.max_version = version, min_version, max_version
        self.spec_version_hash = spec_version_hash
        self.library_version_hash = library_version_hash

    def pack(self, mav_: Any, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(self.version, self.min_version, self.max_version,
                                     self.spec_version_hash, self.library_version_hash)
        return self._pack(mav_, self.crc_extra, payload, force_mavlink1=force_mavlink1)


def protocol_version(s: Snapshot) -> Any:
    """MAVLink 2.0 in use, 1.0 to 2.0 supported, as PX4 answers (hashes unknown: zeros)."""
    return ProtocolVersionMessage(200, 100, 200, b"\0" * 8, b"\0" * 8)


def system_time(s: Snapshot) -> Any:
    """Wall-clock UTC and the simulated time since boot (PX4 streams it to onboard links)."""
    return mav.MAVLink_system_time_message(int(time.time() * 1e6), s.ms)


BUILDERS = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: heartbeat, mav.MAVLINK_MSG_ID_SYS_STATUS: sys_status,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: extended_sys_state,
    mav.MAVLINK_MSG_ID_ATTITUDE: attitude,
    mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: attitude_quaternion,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: local_position_ned,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: global_position_int,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: gps_raw_int, mav.MAVLINK_MSG_ID_HOME_POSITION: home_position,
    mav.MAVLINK_MSG_ID_VFR_HUD: vfr_hud, mav.MAVLINK_MSG_ID_BATTERY_STATUS: battery_status,
    mav.MAVLINK_MSG_ID_ATTITUDE_TARGET: attitude_target,
    mav.MAVLINK_MSG_ID_MISSION_CURRENT: mission_current,
    mav.MAVLINK_MSG_ID_ESTIMATOR_STATUS: estimator_status,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: autopilot_version,
    MSG_ID_PROTOCOL_VERSION: protocol_version, mav.MAVLINK_MSG_ID_SYSTEM_TIME: system_time,
}

# DEBUG_VECT groups of controller internals: name (<= 10 chars) -> three internals keys
VECTORS = (
    ("e_pos", ("e_x", "e_y", "e_z")), ("e_att", ("e_phi", "e_theta", "e_psi")),
    ("S_pos", ("S_x", "S_y", "S_z")), ("S_att", ("S_phi", "S_theta", "S_psi")),
    ("sigma_pos", ("sigma_x", "sigma_y", "sigma_z")),
    ("sigma_att", ("sigma_phi", "sigma_theta", "sigma_psi")),
    ("U1_pos", ("U1_x", "U1_y", "U1_z")), ("U1_att", ("U1_phi", "U1_theta", "U1_psi")),
)
SCALARS = (("thrust", None), ("sat_thr", "mix_sat_thrust"), ("sat_rp", "mix_sat_rp"))


def internals(s: Snapshot) -> list[Any]:
    """Controller internals as DEBUG_VECT groups plus a few NAMED_VALUE_FLOATs."""
    cmd = s.command
    if cmd is None:
        return []
    out: list[Any] = []
    d = cmd.internals if s.taken is None else dict(zip(*s.taken, strict=True))
    for name, keys in VECTORS:
        if keys[0] in d:
            out.append(mav.MAVLink_debug_vect_message(name.encode(), s.usec,
                                                      *(float(d.get(k, math.nan)) for k in keys)))
    for name, key in SCALARS:
        value = cmd.thrust if key is None else d.get(key)
        if value is not None:
            out.append(mav.MAVLink_named_value_float_message(s.ms, name.encode(), float(value)))
    return out


class Schedule:
    """Per-link message intervals on the simulated clock."""

    def __init__(self, kind: str):
        self.default = dict(DEFAULT_RATES[kind])
        self.interval: dict[int, float] = {m: 1.0 / hz for m, hz in self.default.items()}
        self.next: dict[int, float] = dict.fromkeys(self.interval, 0.0)

    def set_interval(self, msgid: int, interval_us: float) -> bool:
        """SET_MESSAGE_INTERVAL: µs > 0 sets, -1 stops, 0 restores the default."""
        if msgid not in BUILDERS or not math.isfinite(interval_us):
            return False
        if interval_us == -1:
            self.interval.pop(msgid, None)
            self.next.pop(msgid, None)
            return True
        if interval_us == 0:
            hz = self.default.get(msgid)
            if hz is None:
                self.interval.pop(msgid, None)
                self.next.pop(msgid, None)
                return True
            seconds = 1.0 / hz
        elif interval_us > 0:
            seconds = min(interval_us * 1e-6, MAX_INTERVAL_S)
        else:
            return False
        self.interval[msgid] = max(seconds, 1e-3)
        self.next.setdefault(msgid, 0.0)
        return True

    def interval_us(self, msgid: int) -> int:
        """GET_MESSAGE_INTERVAL: µs, or -1 when not streamed."""
        s = self.interval.get(msgid)
        return -1 if s is None else int(round(s * 1e6))

    def due(self, t: float, limit: int | None = None) -> list[int]:
        """Message ids due at ``t``, at most ``limit`` (most overdue first: the rest stay
        due for the next step); each is rescheduled one interval on (no bursts).

        The default rates share one grid, so on whole seconds all 13 messages of a
        link fell due in one control step (0.3-0.6 ms of pymavlink packing, measured):
        the limit spreads them over a few steps and keeps each on its grid.
        """
        nxt_of = self.next
        out = [msgid for msgid, nxt in nxt_of.items() if t >= nxt]
        if limit is not None and len(out) > limit:
            out.sort(key=nxt_of.__getitem__)
            del out[limit:]
        for msgid in out:
            nxt, iv = nxt_of[msgid], self.interval[msgid]
            nxt_of[msgid] = nxt + iv if t - nxt < iv else t + iv
        return out
