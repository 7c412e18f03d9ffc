"""Every conversion between MAVLink's frames and the paper's frames.

MAVLink (on the wire): world **NED**, body **FRD**, ZYX Euler (roll, pitch, yaw),
quaternions ``(w, x, y, z)`` rotating body to world.

The paper's model (eq. 49, inside ``sim`` and the controllers): world z **up**,
body z up, ZYX Euler ``(φ, θ, ψ)`` with ``R = Rz(ψ) Ry(θ) Rx(φ)`` so that the
thrust direction is the third column of ``R`` exactly as eq. (49)/(50)-(52)
write it. We take the paper's world frame as **NWU** (north, west, up) and its
body frame as **FLU** (forward, left, up): both are MAVLink's frames turned
180° about their x axis, ``C = diag(1, -1, -1)``. Hence

* vectors: ``v_paper = C v_mav`` (the same map both ways);
* rotations: ``R_paper = C R_mav C``;
* Euler angles: ``φ = roll``, ``θ = -pitch``, ``ψ = -yaw``;
* Euler rates and body rates likewise: ``(p, -q, -r)``.

Plain floats and tuples: these run every control step, where numpy on
3-vectors costs ten times more than arithmetic on floats. Compiled with the
per-step core (mavshared/compiled.py): typed C doubles, libm's functions.
"""

from __future__ import annotations

import math

import cython
from cython.cimports.libc.math import asin, atan2, cos, isinf, sin, tan

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)
Matrix = tuple[Vec3, Vec3, Vec3]  # rows


# --- vectors -------------------------------------------------------------------

@cython.ccall
def flip_yz(v: Vec3) -> tuple:
    """``C v`` with ``C = diag(1,-1,-1)``: NED <-> NWU and FRD <-> FLU."""
    return (v[0], -v[1], -v[2])


@cython.ccall
def flip3(x: cython.double, y: cython.double, z: cython.double
          ) -> tuple[cython.double, cython.double, cython.double]:
    """:func:`flip_yz` of three C doubles (the compiled callers' form: no tuples)."""
    return (x, -y, -z)


ned_to_paper = flip_yz
paper_to_ned = flip_yz
frd_to_flu = flip_yz
flu_to_frd = flip_yz


# --- Euler angles --------------------------------------------------------------

@cython.ccall
def euler_mav_to_paper(roll: cython.double, pitch: cython.double,
                       yaw: cython.double) -> tuple[cython.double, cython.double, cython.double]:
    """MAVLink (NED/FRD) roll, pitch, yaw -> paper (φ, θ, ψ)."""
    return (roll, -pitch, -yaw)


@cython.ccall
def euler_paper_to_mav(phi: cython.double, theta: cython.double,
                       psi: cython.double) -> tuple[cython.double, cython.double, cython.double]:
    """Paper (φ, θ, ψ) -> MAVLink roll, pitch, yaw (NED/FRD)."""
    return (phi, -theta, -psi)


_PI = cython.declare(cython.double, math.pi)


@cython.cfunc
@cython.inline
def _domain(a: cython.double, b: cython.double, c: cython.double) -> cython.void:
    """Raise as Python's ``math.cos`` does on an infinite angle (libm returns NaN)."""
    if isinf(a) or isinf(b) or isinf(c):
        raise ValueError("math domain error")


@cython.ccall
def wrap_pi(angle: cython.double) -> cython.double:
    """Wrap an angle to ``[-π, π)``."""
    return (angle + _PI) % (2.0 * _PI) - _PI


# --- rotations -----------------------------------------------------------------

@cython.ccall
def euler_to_quat(roll: cython.double, pitch: cython.double, yaw: cython.double
                  ) -> tuple[cython.double, cython.double, cython.double, cython.double]:
    """ZYX Euler -> unit quaternion ``(w, x, y, z)``, body to world, any frame pair."""
    _domain(roll, pitch, yaw)
    cr: cython.double = cos(roll / 2)
    sr: cython.double = sin(roll / 2)
    cp: cython.double = cos(pitch / 2)
    sp: cython.double = sin(pitch / 2)
    cy: cython.double = cos(yaw / 2)
    sy: cython.double = sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@cython.ccall
def quat_to_euler(q: Quat) -> tuple[cython.double, cython.double, cython.double]:
    """Unit quaternion ``(w, x, y, z)`` -> ZYX Euler (roll, pitch, yaw)."""
    w: cython.double
    x: cython.double
    y: cython.double
    z: cython.double
    w, x, y, z = q
    roll: cython.double = atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    sinp: cython.double = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch: cython.double = asin(sinp)
    yaw: cython.double = atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_mav_to_paper(q: Quat) -> Quat:
    """Attitude quaternion NED/FRD -> NWU/FLU: ``C R C`` is ``(w, x, -y, -z)``."""
    return (q[0], q[1], -q[2], -q[3])


quat_paper_to_mav = quat_mav_to_paper


@cython.ccall
def euler_to_matrix(phi: cython.double, theta: cython.double,
                    psi: cython.double) -> tuple:
    """``R = Rz(ψ) Ry(θ) Rx(φ)`` as rows (a :data:`Matrix`), body to world (eq. 49's form)."""
    r: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
             cython.double, cython.double, cython.double, cython.double] = \
        euler_matrix9(phi, theta, psi)
    return ((r[0], r[1], r[2]), (r[3], r[4], r[5]), (r[6], r[7], r[8]))


@cython.ccall
def euler_matrix9(phi: cython.double, theta: cython.double, psi: cython.double
                  ) -> tuple[cython.double, cython.double, cython.double, cython.double,
                             cython.double, cython.double, cython.double, cython.double,
                             cython.double]:
    """:func:`euler_to_matrix`'s nine entries row by row, flat (C doubles compiled)."""
    _domain(phi, theta, psi)
    cf: cython.double = cos(phi)
    sf: cython.double = sin(phi)
    ct: cython.double = cos(theta)
    st: cython.double = sin(theta)
    cs: cython.double = cos(psi)
    ss: cython.double = sin(psi)
    return (ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss,
            ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs,
            -st, sf * ct, cf * ct)


@cython.ccall
def body_to_world(r: Matrix, v: Vec3) -> tuple[cython.double, cython.double, cython.double]:
    """``R v``."""
    a, b, c = r
    a0: cython.double
    a1: cython.double
    a2: cython.double
    b0: cython.double
    b1: cython.double
    b2: cython.double
    c0: cython.double
    c1: cython.double
    c2: cython.double
    x: cython.double
    y: cython.double
    z: cython.double
    a0, a1, a2 = a
    b0, b1, b2 = b
    c0, c1, c2 = c
    x, y, z = v
    return rotate(a0, a1, a2, b0, b1, b2, c0, c1, c2, x, y, z)


@cython.ccall
def world_to_body(r: Matrix, v: Vec3) -> tuple[cython.double, cython.double, cython.double]:
    """``Rᵀ v``."""
    a, b, c = r
    a0: cython.double
    a1: cython.double
    a2: cython.double
    b0: cython.double
    b1: cython.double
    b2: cython.double
    c0: cython.double
    c1: cython.double
    c2: cython.double
    x: cython.double
    y: cython.double
    z: cython.double
    a0, a1, a2 = a
    b0, b1, b2 = b
    c0, c1, c2 = c
    x, y, z = v
    return rotate_t(a0, a1, a2, b0, b1, b2, c0, c1, c2, x, y, z)


@cython.cfunc
def rotate(a0: cython.double, a1: cython.double, a2: cython.double, b0: cython.double,
           b1: cython.double, b2: cython.double, c0: cython.double, c1: cython.double,
           c2: cython.double, x: cython.double, y: cython.double, z: cython.double
           ) -> tuple[cython.double, cython.double, cython.double]:
    """``R v`` for the rows ``a``, ``b``, ``c`` of ``R`` as C doubles (compiled callers
    that keep their matrix in C: frames.pxd)."""
    return (
        a0 * x + a1 * y + a2 * z,
        b0 * x + b1 * y + b2 * z,
        c0 * x + c1 * y + c2 * z,
    )


@cython.cfunc
def rotate_t(a0: cython.double, a1: cython.double, a2: cython.double, b0: cython.double,
             b1: cython.double, b2: cython.double, c0: cython.double, c1: cython.double,
             c2: cython.double, x: cython.double, y: cython.double, z: cython.double
             ) -> tuple[cython.double, cython.double, cython.double]:
    """``Rᵀ v``, the rows of ``R`` as C doubles (as :func:`rotate`)."""
    return (
        a0 * x + b0 * y + c0 * z,
        a1 * x + b1 * y + c1 * z,
        a2 * x + b2 * y + c2 * z,
    )


# --- angular rates -------------------------------------------------------------

@cython.ccall
def euler_rates_to_body_rates(phi: cython.double, theta: cython.double, rates: Vec3
                              ) -> tuple[cython.double, cython.double, cython.double]:
    """ZYX Euler rates ``(φ̇, θ̇, ψ̇)`` -> body rates ``(p, q, r)`` (same frame family)."""
    dphi: cython.double
    dtheta: cython.double
    dpsi: cython.double
    dphi, dtheta, dpsi = rates
    _domain(phi, theta, 0.0)
    cf: cython.double = cos(phi)
    sf: cython.double = sin(phi)
    ct: cython.double = cos(theta)
    st: cython.double = sin(theta)
    return (
        dphi - st * dpsi,
        cf * dtheta + sf * ct * dpsi,
        -sf * dtheta + cf * ct * dpsi,
    )


@cython.ccall
def body_rates_to_euler_rates(phi: cython.double, theta: cython.double, omega: Vec3
                              ) -> tuple[cython.double, cython.double, cython.double]:
    """Body rates ``(p, q, r)`` -> ZYX Euler rates; singular at ``θ = ±90°``."""
    p: cython.double
    q: cython.double
    r: cython.double
    p, q, r = omega
    _domain(phi, theta, 0.0)
    cf: cython.double = cos(phi)
    sf: cython.double = sin(phi)
    ct: cython.double = cos(theta)
    tt: cython.double = tan(theta)
    return (
        p + sf * tt * q + cf * tt * r,
        cf * q - sf * r,
        (sf * q + cf * r) / ct,
    )
