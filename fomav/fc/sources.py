# cython: annotation_typing=False
"""From sim-link messages to the controller's state: the FC's frame boundary.

HIL_SENSOR, HIL_GPS and HIL_STATE_QUATERNION arrive in MAVLink's frames (NED /
FRD) and scalings; everything past this module is in the paper's frames
(NWU / FLU) and SI. Every conversion goes through :mod:`mavshared.frames`,
:mod:`mavshared.scaling` and :mod:`mavshared.units`.

Two sources produce the :class:`~fomav.control.base.VehicleState`, through the
same :func:`fomav.estimator.state.make_state`:

* :class:`EstimatedSource`: the estimator (Mahony + Kalman) on HIL_SENSOR/HIL_GPS;
* :class:`TruthSource` (``--truth``): attitude, body rates, position and velocity
  from HIL_STATE_QUATERNION, the acceleration from HIL_SENSOR's accelerometer
  rotated by the true attitude (as the in-process loop computes it).
"""

from __future__ import annotations

import math
from typing import Any

import cython
from cython.cimports.libc.math import isfinite

from fomav.control.base import VehicleState
from fomav.estimator.attitude import quat_to_matrix
from fomav.estimator.state import make_state, world_acc
from fomav.estimator.validity import NavStatus, update_nav
from mavshared import frames as fr
from mavshared import scaling as sc
from mavshared.codec import MSG_ODOMETRY, HilSensor
from mavshared.units import MapProjection

if cython.compiled:  # C-level calls (mavshared/frames.pxd, fomav/estimator/estimator.pxd);
    # the interpreter imports the same
    from cython.cimports.fomav.estimator.estimator import Estimator
    from cython.cimports.mavshared.frames import flip_yz as frd_to_flu
else:
    from fomav.estimator.estimator import Estimator
    from mavshared.frames import frd_to_flu

Vec3 = tuple[float, float, float]

MAV_FRAME_LOCAL_NED = 1
# HIL_SENSOR.fields_updated bits (MAVLink HIL_SENSOR_UPDATED_FLAGS)
ACC_BITS = 0b111
GYRO_BITS = 0b111 << 3
MAG_BITS = 0b111 << 6
PRESSURE_ALT_BIT = 1 << 11
# HIL_SENSOR's fields in the codec's tuple (mavshared.codec.HilSensor): their indices
_I_TIME = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("time_usec"))
_I_XACC = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("xacc"))
_I_XGYRO = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("xgyro"))
_I_XMAG = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("xmag"))
_I_PALT = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("pressure_alt"))
_I_BITS = cython.declare(cython.Py_ssize_t, HilSensor._fields.index("fields_updated"))
assert HilSensor._fields[_I_XACC:_I_XMAG + 3] == (
    "xacc", "yacc", "zacc", "xgyro", "ygyro", "zgyro", "xmag", "ymag", "zmag")


@cython.cfunc
@cython.inline
@cython.locals(hot=cython.bint, i=cython.Py_ssize_t, t=tuple)
def _field(msg: object, hot: bool, i: int, name: str) -> object:
    """Field ``name`` of a sensor message: item ``i`` of the codec's tuple when ``hot``,
    else the attribute (pymavlink's, a test's stand-in)."""
    if hot:
        t = cython.cast(tuple, msg)  # a tuple subclass: the same layout
        return t[i]
    return getattr(msg, name)


_ACC = cython.declare(cython.long, ACC_BITS)  # the same as C constants
_GYRO = cython.declare(cython.long, GYRO_BITS)
_MAG = cython.declare(cython.long, MAG_BITS)
_BARO = cython.declare(cython.long, PRESSURE_ALT_BIT)


class Home:
    """Local frame origin: lat/lon/alt of the paper's world origin (NWU)."""

    def __init__(self, lat: float, lon: float, alt: float):
        self.lat, self.lon, self.alt = lat, lon, alt
        self.proj = MapProjection(lat, lon)

    def to_paper(self, lat_e7: int, lon_e7: int, alt_mm: int) -> Vec3:
        """MAVLink degE7 / mm AMSL -> paper world position (NWU, m)."""
        n, e = self.proj.project(sc.degE7_to_deg(lat_e7), sc.degE7_to_deg(lon_e7))
        return fr.ned_to_paper((n, e, -(sc.mm_to_m(alt_mm) - self.alt)))


@cython.cfunc
@cython.inline
@cython.locals(v=tuple)
@cython.returns(cython.bint)
def _finite(v: Vec3) -> bool:
    # spelled out: a generator over the components cost ~1 µs a vector, every sensor frame
    return isfinite(v[0]) and isfinite(v[1]) and isfinite(v[2])


@cython.cclass
class EstimatedSource:
    """The estimator fed from HIL_SENSOR and HIL_GPS (compiled: its ``sensor`` runs every
    step before the actuator send)."""

    est = cython.declare(Estimator, visibility="readonly")
    home = cython.declare(object, visibility="readonly")
    dt = cython.declare(cython.double, visibility="readonly")
    rejected = cython.declare(object, visibility="public")  # non-finite gyro/accelerometer
    held = cython.declare(dict, visibility="readonly")  # frames whose bits said "not updated"
    fix_usec = cython.declare(object, visibility="public")  # last fix fused (validity.py)
    gps_usec = cython.declare(object, visibility="public")  # the last HIL_GPS, its fix type
    gps_fix = cython.declare(object, visibility="public")
    _nav = cython.declare(object)  # the NavStatus nav() updates in place

    def __init__(self, g: float, home: Home, dt: float, declination: float = 0.0):
        self.est = Estimator(g, declination=declination)
        self.home = home
        self.dt = dt
        self.rejected = 0
        self.held = {"gyro": 0, "accel": 0}
        self.fix_usec = None
        self.gps_usec = None
        self.gps_fix = 0
        self._nav = NavStatus()

    @property
    def ready(self) -> bool:
        return self.est.ready

    @cython.locals(bits=cython.long, hot=cython.bint)
    def sensor(self, msg: Any) -> None:
        hot = type(msg) is HilSensor  # the codec's tuple: fields read by index (_field)
        bits = _field(msg, hot, _I_BITS, "fields_updated")
        gyro: Vec3 | None = frd_to_flu((_field(msg, hot, _I_XGYRO, "xgyro"),
                                        _field(msg, hot, _I_XGYRO + 1, "ygyro"),
                                        _field(msg, hot, _I_XGYRO + 2, "zgyro"))) \
            if bits & _GYRO else None
        f: Vec3 | None = frd_to_flu((_field(msg, hot, _I_XACC, "xacc"),
                                     _field(msg, hot, _I_XACC + 1, "yacc"),
                                     _field(msg, hot, _I_XACC + 2, "zacc"))) \
            if bits & _ACC else None
        if (gyro is not None and not _finite(gyro)) or (f is not None and not _finite(f)):
            self.rejected += 1
            return
        if gyro is None:
            self.held["gyro"] += 1
        if f is None:
            self.held["accel"] += 1
        m: Vec3 | None = None
        if bits & _MAG:
            m = frd_to_flu((_field(msg, hot, _I_XMAG, "xmag"),
                            _field(msg, hot, _I_XMAG + 1, "ymag"),
                            _field(msg, hot, _I_XMAG + 2, "zmag")))
            if not _finite(m):
                m = None
        baro = _field(msg, hot, _I_PALT, "pressure_alt") - self.home.alt \
            if bits & _BARO else None
        if baro is not None and not isfinite(baro):
            baro = None
        self.est.sensor(_field(msg, hot, _I_TIME, "time_usec") * 1e-6, gyro, f, m, baro,
                        self.dt)

    def gps(self, msg: Any) -> None:
        self.gps_usec, self.gps_fix = msg.time_usec, msg.fix_type
        if msg.fix_type < 3:
            return
        self.fix_usec = msg.time_usec
        pos = self.home.to_paper(msg.lat, msg.lon, msg.alt)
        vel = fr.ned_to_paper((sc.cmps_to_mps(msg.vn), sc.cmps_to_mps(msg.ve),
                               sc.cmps_to_mps(msg.vd)))
        eph = msg.eph * 0.01 if msg.eph != 65535 else 5.0
        epv = msg.epv * 0.01 if msg.epv != 65535 else 5.0
        self.est.gps(msg.time_usec * 1e-6, pos, vel, eph, epv)

    def state(self, t: float) -> VehicleState:
        s = self.est.state()
        s.t = t
        return s

    def nav(self, now_usec: int, noaid_us: int) -> NavStatus:
        """Validity and accuracy of the estimate (``noaid_us``: ``EKF2_NOAID_TOUT``): one
        :class:`NavStatus` per source, updated in place (the last step's is the same object)."""
        est = self.est
        return update_nav(self._nav, est.ready, est.position, self.fix_usec, self.gps_usec,
                          self.gps_fix, now_usec, noaid_us)


class TruthSource:
    """Ground truth from HIL_STATE_QUATERNION, acceleration from the accelerometer."""

    def __init__(self, g: float, home: Home):
        self.g = g
        self.home = home
        self.truth: Any = None
        self.f: Vec3 = (0.0, 0.0, g)

    @property
    def ready(self) -> bool:
        return self.truth is not None

    def sensor(self, msg: Any) -> None:
        f = frd_to_flu((msg.xacc, msg.yacc, msg.zacc))
        if _finite(f):
            self.f = f

    def on_truth(self, msg: Any) -> None:
        self.truth = msg

    def state(self, t: float) -> VehicleState:
        return truth_state(self.truth, self.home, self.f, self.g, t)


def truth_pose(msg: Any, home: Home) -> tuple[tuple[float, ...], Vec3, Vec3, Vec3]:
    """Truth message -> (q FLU→NWU, position, velocity, body rates FLU).

    ODOMETRY (float fields, preferred) or HIL_STATE_QUATERNION (degE7, mm, cm/s:
    quantised to ~1 cm and 1 cm/s, enough to make a truth flight differ from the
    in-process one by far more than float32 rounding; docs/sitl.md).
    """
    w, x, y, z = msg.q if msg.msgid == MSG_ODOMETRY else msg.attitude_quaternion
    k = 1.0 / math.sqrt(w * w + x * x + y * y + z * z)  # float32 on the wire
    q = fr.quat_mav_to_paper((w * k, x * k, y * k, z * k))
    omega = fr.frd_to_flu((msg.rollspeed, msg.pitchspeed, msg.yawspeed))
    if msg.msgid == MSG_ODOMETRY:
        pos = fr.ned_to_paper((msg.x, msg.y, msg.z))
        v = (msg.vx, msg.vy, msg.vz)
        if msg.child_frame_id == MAV_FRAME_LOCAL_NED:
            vel = fr.ned_to_paper(v)
        else:  # body FRD twist
            vel = fr.body_to_world(quat_to_matrix(q), fr.frd_to_flu(v))
        return q, pos, vel, omega
    pos = home.to_paper(msg.lat, msg.lon, msg.alt)
    vel = fr.ned_to_paper((sc.cmps_to_mps(msg.vx), sc.cmps_to_mps(msg.vy),
                           sc.cmps_to_mps(msg.vz)))
    return q, pos, vel, omega


def truth_state(msg: Any, home: Home, f_body: Vec3, g: float, t: float) -> VehicleState:
    """The controller's state built from the truth message (same builder as the estimate)."""
    q, pos, vel, omega = truth_pose(msg, home)
    return make_state(t, q, pos, vel, omega, world_acc(q, f_body, g))  # type: ignore[arg-type]
