"""Attitude from gyro, accelerometer and magnetometer: a Mahony filter.

Works in the paper's frames (world NWU, body FLU; :mod:`mavshared.frames`):
the flight controller converts HIL_SENSOR's FRD vectors once at the boundary.
The quaternion ``q = (w, x, y, z)`` rotates body to world.

Why Mahony (Mahony, Hamel, Pflimlin 2008, the "explicit complementary
filter"): it is a few dozen float operations per step, estimates the gyro
bias with its integral term, and its gains are two bandwidths one can reason
about. Two multicopter-specific choices:

* A multirotor's accelerometer measures thrust direction, not gravity, when it
  accelerates. The filter therefore compares the measured specific force with
  the *expected* one ``Rᵀ (a_kin + g e_z)``, where ``a_kin`` is the world
  acceleration known from GPS velocity (set by :meth:`set_kinematic_acc`).
* The magnetometer corrects yaw only: its error is projected on the body's
  estimated up axis, so a disturbed field cannot tilt the estimate.

Part of the per-step core (mavshared.compiled): the filter step runs on C doubles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from math import hypot as _hypot  # a module global: no attribute lookup on math per call

import cython
from cython.cimports.libc.math import cos, fabs, isfinite, sin, sqrt

from mavshared import frames as fr

if cython.compiled:  # C-level calls (mavshared/frames.pxd, fomav/control/fields.pxd); the
    # interpreter imports the same
    from cython.cimports.fomav.control.fields import Fields
    from cython.cimports.mavshared.frames import rotate, rotate_t
else:
    from fomav.control.fields import Fields
    from mavshared.frames import rotate, rotate_t

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@dataclass(slots=True)
class MahonyGains:
    """Proportional gains (rad/s per unit error) and the bias integral gain."""

    kp_acc: float = 0.5
    kp_mag: float = 0.5
    ki: float = 0.05
    acc_gate: float = 0.25  # ignore accel when | |f| - g | / g exceeds this
    bias_limit: float = 0.1  # rad/s, clamp of the gyro bias estimate


# the step's reads of its gains (fomav.control.fields: a load each, not a getattr)
_GAINS = Fields("kp_acc", "kp_mag", "ki", "acc_gate", "bias_limit")
_KP_ACC = cython.declare(cython.Py_ssize_t, 0)
_KP_MAG = cython.declare(cython.Py_ssize_t, 1)
_KI = cython.declare(cython.Py_ssize_t, 2)
_ACC_GATE = cython.declare(cython.Py_ssize_t, 3)
_BIAS_LIMIT = cython.declare(cython.Py_ssize_t, 4)


@cython.ccall
def quat_to_matrix(q: Sequence[float]) -> tuple:
    """Rotation matrix (rows) of a unit quaternion, body to world."""
    w: cython.double
    x: cython.double
    y: cython.double
    z: cython.double
    w, x, y, z = q
    m = matrix9(w, x, y, z)
    return ((m[0], m[1], m[2]), (m[3], m[4], m[5]), (m[6], m[7], m[8]))


@cython.cfunc
def matrix9(w: cython.double, x: cython.double, y: cython.double, z: cython.double
            ) -> tuple[cython.double, cython.double, cython.double, cython.double,
                       cython.double, cython.double, cython.double, cython.double,
                       cython.double]:
    """:func:`quat_to_matrix`'s rows, one after the other, as C doubles (attitude.pxd:
    compiled callers cimport it)."""
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )


@cython.cfunc
def _cross(a0: cython.double, a1: cython.double, a2: cython.double, b0: cython.double,
           b1: cython.double, b2: cython.double
           ) -> tuple[cython.double, cython.double, cython.double]:
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


def _unit(v: Vec3) -> Vec3 | None:
    """``v / |v|``, or None for a (near) zero or non-finite ``v``."""
    ok, x, y, z = _unit3(v[0], v[1], v[2])
    return (x, y, z) if ok else None


@cython.cfunc
def _unit3(x: cython.double, y: cython.double, z: cython.double
           ) -> tuple[cython.bint, cython.double, cython.double, cython.double]:
    n: cython.double = sqrt(x * x + y * y + z * z)
    if n < 1e-9 or not isfinite(n):
        return False, 0.0, 0.0, 0.0
    return True, x / n, y / n, z / n


def initial_attitude(f_body: Vec3, m_body: Vec3, declination: float = 0.0) -> Quat:
    """Attitude from one accelerometer and magnetometer sample at rest (TRIAD).

    Roll and pitch from the specific force (which points up at rest), yaw from
    the tilt-compensated field, less the declination (east positive; the NWU
    yaw ψ counts to the west, hence the sign).
    """
    fx, fy, fz = f_body
    phi = math.atan2(fy, fz)
    theta = math.atan2(-fx, math.hypot(fy, fz))
    # Field in a level frame with the same heading (undo roll and pitch).
    r = fr.euler_to_matrix(phi, theta, 0.0)
    h = fr.body_to_world(r, m_body)
    # World field direction is (cos δ, -sin δ) in NWU; the body heading ψ maps
    # it to body-level coordinates rotated by -ψ.
    psi = -math.atan2(h[1], h[0]) - declination
    roll, pitch, yaw = fr.euler_paper_to_mav(phi, theta, fr.wrap_pi(psi))
    return fr.quat_mav_to_paper(fr.euler_to_quat(roll, pitch, yaw))


@cython.final
@cython.cclass
class MahonyFilter:
    """Explicit complementary filter on SO(3) with gyro-bias estimation.

    Its attributes are declared in attitude.pxd (``g``, ``declination`` read-only; ``gains``,
    ``q``, ``bias``, ``a_kin``, ``initialised`` public; ``_mag_x``, ``_mag_y``: the
    horizontal world field direction in NWU, x north, y west).
    """

    def __init__(self, g: float, gains: MahonyGains | None = None, declination: float = 0.0):
        self.g = g
        self.gains = gains or MahonyGains()
        self.declination = declination
        self.q = (1.0, 0.0, 0.0, 0.0)
        self.bias = (0.0, 0.0, 0.0)
        self.a_kin = (0.0, 0.0, 0.0)
        self.initialised = False
        self._gyro_prev = (0.0, 0.0, 0.0)
        self._mag_x, self._mag_y = math.cos(declination), -math.sin(declination)

    def reset(self, f_body: Vec3, m_body: Vec3) -> None:
        """Start from one accelerometer + magnetometer sample."""
        self.q = initial_attitude(f_body, m_body, self.declination)
        self.bias = (0.0, 0.0, 0.0)
        self.initialised = True

    def set_kinematic_acc(self, a_world: Vec3) -> None:
        """World linear acceleration (NWU) to subtract from the accelerometer's view."""
        self.a_kin = tuple(a_world)

    @cython.ccall
    def update(self, dt: float, gyro: Vec3, f_body: Vec3 | None, m_body: Vec3 | None) -> tuple:
        """One sample at time t: propagate over ``dt`` (the time since the last sample)
        with the mean gyro of the interval, then correct with accel (and mag) at t.

        ``f_body`` None (no new accelerometer sample): propagate without the tilt
        correction. Returns the attitude *at the sample's time*, so state and
        sensors agree.
        """
        if not self.initialised:
            if f_body is None:  # no accelerometer sample yet: nothing to start from
                return self.q
            self.reset(f_body, m_body if m_body is not None else (1.0, 0.0, 0.0))
            self._gyro_prev = tuple(gyro)
            return self.q
        gp: tuple = self._gyro_prev
        b: tuple = self.bias
        self._gyro_prev = tuple(gyro)
        h: cython.double = dt
        b0: cython.double = b[0]
        b1: cython.double = b[1]
        b2: cython.double = b[2]
        p0: cython.double = gp[0]
        p1: cython.double = gp[1]
        p2: cython.double = gp[2]
        w0: cython.double = gyro[0]
        w1: cython.double = gyro[1]
        w2: cython.double = gyro[2]
        q0: tuple = self.q
        qw: cython.double
        qx: cython.double
        qy: cython.double
        qz: cython.double
        qw, qx, qy, qz = _integrate4(q0[0], q0[1], q0[2], q0[3], 0.5 * (p0 + w0) - b0,
                                     0.5 * (p1 + w1) - b1, 0.5 * (p2 + w2) - b2, h)
        gn = self.gains
        G: Fields = _GAINS
        r: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
                 cython.double, cython.double, cython.double, cython.double] = \
            matrix9(qw, qx, qy, qz)
        ex: cython.double = 0.0
        ey: cython.double = 0.0
        ez: cython.double = 0.0
        if f_body is not None:
            ex, ey, ez = self._acc_error(r, f_body)
        kp: cython.double
        m0: cython.double
        m1: cython.double
        m2: cython.double
        if m_body is not None:
            m0, m1, m2 = self._mag_error(r, m_body)
            kp = G.get(gn, _KP_MAG)
            ex, ey, ez = ex + kp * m0, ey + kp * m1, ez + kp * m2
        # Bias integral: ḃ = -ki e (Mahony's ω̂ = ω - b + kp e).
        lim: cython.double = G.get(gn, _BIAS_LIMIT)
        ki: cython.double = G.get(gn, _KI)
        kpa: cython.double = G.get(gn, _KP_ACC)
        k: cython.double = ki * h / max(kpa, 1e-9)
        self.bias = (min(lim, max(-lim, b0 - k * ex)), min(lim, max(-lim, b1 - k * ey)),
                     min(lim, max(-lim, b2 - k * ez)))
        self.q = _integrate4(qw, qx, qy, qz, ex, ey, ez, h)
        return self.q

    @cython.cfunc
    def _acc_error(self, r: tuple[cython.double, cython.double, cython.double, cython.double,
                           cython.double, cython.double, cython.double, cython.double,
                           cython.double], f_body: Vec3
                   ) -> tuple[cython.double, cython.double, cython.double]:
        """Tilt error ``kp_acc (f̂ × ê)``: measured vs expected specific force, gated on norm."""
        gn = self.gains
        G: Fields = _GAINS
        fx: cython.double = f_body[0]
        fy: cython.double = f_body[1]
        fz: cython.double = f_body[2]
        fnorm: cython.double = sqrt(fx**2 + fy**2 + fz**2)
        a: tuple = self.a_kin
        x: cython.double
        y: cython.double
        z: cython.double
        x, y, z = rotate_t(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], a[0], a[1],
                           a[2] + self.g)
        enorm: cython.double = sqrt(x**2 + y**2 + z**2)
        ok_m, mx, my, mz = _unit3(fx, fy, fz)
        ok_e, ux, uy, uz = _unit3(x, y, z)
        gate: cython.double = G.get(gn, _ACC_GATE)
        if not ok_m or not ok_e or fabs(fnorm - enorm) > gate * self.g:
            return 0.0, 0.0, 0.0
        e0, e1, e2 = _cross(mx, my, mz, ux, uy, uz)
        kp: cython.double = G.get(gn, _KP_ACC)
        return kp * e0, kp * e1, kp * e2

    @cython.ccall
    def rates(self, gyro: Vec3) -> tuple:
        """Bias-corrected body rates (FLU)."""
        b = self.bias
        return (gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2])

    @cython.cfunc
    def _mag_error(self, r: tuple[cython.double, cython.double, cython.double, cython.double,
                           cython.double, cython.double, cython.double, cython.double,
                           cython.double], m_body: Vec3
                   ) -> tuple[cython.double, cython.double, cython.double]:
        """Yaw-only magnetometer error: the horizontal field's heading mismatch."""
        v0: cython.double
        v1: cython.double
        v2: cython.double
        v0, v1, v2 = m_body
        h0: cython.double
        h1: cython.double
        h2: cython.double
        h0, h1, h2 = rotate(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], v0, v1, v2)
        hh: cython.double = _hypot(h0, h1)  # CPython's hypot (not libm's): the same bits
        if hh < 1e-9:
            return 0.0, 0.0, 0.0
        # Heading error about world z: measured field azimuth vs reference azimuth.
        err_z: cython.double = (h0 * self._mag_y - h1 * self._mag_x) / hh  # sin(measured->ref)
        # World-z error expressed in the body frame.
        return r[6] * err_z, r[7] * err_z, r[8] * err_z


@cython.ccall
def _integrate(q: Sequence[float], w: Sequence[float], dt: cython.double) -> tuple:
    """``q ← q ⊗ exp(ω dt / 2)``, exact for a constant body rate over the step."""
    qw: cython.double
    qx: cython.double
    qy: cython.double
    qz: cython.double
    qw, qx, qy, qz = q
    wx: cython.double
    wy: cython.double
    wz: cython.double
    wx, wy, wz = w
    return _integrate4(qw, qx, qy, qz, wx, wy, wz, dt)


@cython.cfunc
def _integrate4(qw: cython.double, qx: cython.double, qy: cython.double, qz: cython.double,
                wx: cython.double, wy: cython.double, wz: cython.double, dt: cython.double
                ) -> tuple[cython.double, cython.double, cython.double, cython.double]:
    """:func:`_integrate` on C doubles."""
    n: cython.double = sqrt(wx * wx + wy * wy + wz * wz)
    half: cython.double = 0.5 * n * dt
    s: cython.double
    dw: cython.double
    dx: cython.double
    dy: cython.double
    dz: cython.double
    if n > 1e-12:
        s = sin(half) / n
        dw, dx, dy, dz = cos(half), wx * s, wy * s, wz * s
    else:
        dw, dx, dy, dz = 1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt
    rw: cython.double = qw * dw - qx * dx - qy * dy - qz * dz
    rx: cython.double = qw * dx + qx * dw + qy * dz - qz * dy
    ry: cython.double = qw * dy - qx * dz + qy * dw + qz * dx
    rz: cython.double = qw * dz + qx * dy - qy * dx + qz * dw
    k: cython.double = 1.0 / sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    return (rw * k, rx * k, ry * k, rz * k)
