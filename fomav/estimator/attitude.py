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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from mavshared import frames as fr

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


def quat_to_matrix(q: Quat) -> tuple[Vec3, Vec3, Vec3]:
    """Rotation matrix (rows) of a unit quaternion, body to world."""
    w, x, y, z = q
    return (
        (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)),
        (2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)),
        (2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)),
    )


def _cross(a: Vec3, b: Vec3) -> Vec3:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _unit(v: Vec3) -> Vec3 | None:
    n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if n < 1e-9 or not math.isfinite(n):
        return None
    return (v[0] / n, v[1] / n, v[2] / n)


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


class MahonyFilter:
    """Explicit complementary filter on SO(3) with gyro-bias estimation."""

    def __init__(self, g: float, gains: MahonyGains | None = None, declination: float = 0.0):
        self.g = g
        self.gains = gains or MahonyGains()
        self.declination = declination
        self.q: Quat = (1.0, 0.0, 0.0, 0.0)
        self.bias: Vec3 = (0.0, 0.0, 0.0)
        self.a_kin: Vec3 = (0.0, 0.0, 0.0)
        self.initialised = False
        self._gyro_prev: Vec3 = (0.0, 0.0, 0.0)
        # Horizontal world field direction in NWU (x north, y west).
        self._mag_ref_h = (math.cos(declination), -math.sin(declination))

    def reset(self, f_body: Vec3, m_body: Vec3) -> None:
        """Start from one accelerometer + magnetometer sample."""
        self.q = initial_attitude(f_body, m_body, self.declination)
        self.bias = (0.0, 0.0, 0.0)
        self.initialised = True

    def set_kinematic_acc(self, a_world: Vec3) -> None:
        """World linear acceleration (NWU) to subtract from the accelerometer's view."""
        self.a_kin = a_world

    def update(self, dt: float, gyro: Vec3, f_body: Vec3 | None, m_body: Vec3 | None) -> Quat:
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
            self._gyro_prev = gyro
            return self.q
        gp, b = self._gyro_prev, self.bias
        self._gyro_prev = gyro
        mean = (0.5 * (gp[0] + gyro[0]) - b[0], 0.5 * (gp[1] + gyro[1]) - b[1],
                0.5 * (gp[2] + gyro[2]) - b[2])
        q = _integrate(self.q, mean, dt)
        gn = self.gains
        r = quat_to_matrix(q)
        ex, ey, ez = self._acc_error(r, f_body) if f_body is not None else (0.0, 0.0, 0.0)
        if m_body is not None:
            em = self._mag_error(r, m_body)
            ex, ey, ez = ex + gn.kp_mag * em[0], ey + gn.kp_mag * em[1], ez + gn.kp_mag * em[2]
        # Bias integral: ḃ = -ki e (Mahony's ω̂ = ω - b + kp e).
        lim = gn.bias_limit
        k = gn.ki * dt / max(gn.kp_acc, 1e-9)
        self.bias = (min(lim, max(-lim, b[0] - k * ex)), min(lim, max(-lim, b[1] - k * ey)),
                     min(lim, max(-lim, b[2] - k * ez)))
        self.q = _integrate(q, (ex, ey, ez), dt)
        return self.q

    def _acc_error(self, r: tuple[Vec3, Vec3, Vec3], f_body: Vec3) -> Vec3:
        """Tilt error ``kp_acc (f̂ × ê)``: measured vs expected specific force, gated on norm."""
        gn = self.gains
        fnorm = math.sqrt(f_body[0] ** 2 + f_body[1] ** 2 + f_body[2] ** 2)
        a = self.a_kin
        expected = fr.world_to_body(r, (a[0], a[1], a[2] + self.g))
        enorm = math.sqrt(expected[0] ** 2 + expected[1] ** 2 + expected[2] ** 2)
        vm, ve = _unit(f_body), _unit(expected)
        if vm is None or ve is None or abs(fnorm - enorm) > gn.acc_gate * self.g:
            return (0.0, 0.0, 0.0)
        e = _cross(vm, ve)
        return (gn.kp_acc * e[0], gn.kp_acc * e[1], gn.kp_acc * e[2])

    def rates(self, gyro: Vec3) -> Vec3:
        """Bias-corrected body rates (FLU)."""
        b = self.bias
        return (gyro[0] - b[0], gyro[1] - b[1], gyro[2] - b[2])

    def _mag_error(self, r: tuple[Vec3, Vec3, Vec3], m_body: Vec3) -> Vec3:
        """Yaw-only magnetometer error: the horizontal field's heading mismatch."""
        h = fr.body_to_world(r, m_body)
        hh = math.hypot(h[0], h[1])
        if hh < 1e-9:
            return (0.0, 0.0, 0.0)
        # Heading error about world z: measured field azimuth vs reference azimuth.
        cx, cy = self._mag_ref_h
        err_z = (h[0] * cy - h[1] * cx) / hh  # sin(angle from measured to reference)
        # World-z error expressed in the body frame.
        return (r[2][0] * err_z, r[2][1] * err_z, r[2][2] * err_z)


def _integrate(q: Quat, w: Vec3, dt: float) -> Quat:
    """``q ← q ⊗ exp(ω dt / 2)``, exact for a constant body rate over the step."""
    wx, wy, wz = w
    n = math.sqrt(wx * wx + wy * wy + wz * wz)
    half = 0.5 * n * dt
    if n > 1e-12:
        s = math.sin(half) / n
        dw, dx, dy, dz = math.cos(half), wx * s, wy * s, wz * s
    else:
        dw, dx, dy, dz = 1.0, 0.5 * wx * dt, 0.5 * wy * dt, 0.5 * wz * dt
    qw, qx, qy, qz = q
    rw = qw * dw - qx * dx - qy * dy - qz * dz
    rx = qw * dx + qx * dw + qy * dz - qz * dy
    ry = qw * dy - qx * dz + qy * dw + qz * dx
    rz = qw * dz + qx * dy - qy * dx + qz * dw
    k = 1.0 / math.sqrt(rw * rw + rx * rx + ry * ry + rz * rz)
    return (rw * k, rx * k, ry * k, rz * k)
