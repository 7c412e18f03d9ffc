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
3-vectors costs ten times more than arithmetic on floats.
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z)


# --- vectors -------------------------------------------------------------------

def flip_yz(v: Vec3) -> Vec3:
    """``C v`` with ``C = diag(1,-1,-1)``: NED <-> NWU and FRD <-> FLU."""
    return (v[0], -v[1], -v[2])


ned_to_paper = flip_yz
paper_to_ned = flip_yz
frd_to_flu = flip_yz
flu_to_frd = flip_yz


# --- Euler angles --------------------------------------------------------------

def euler_mav_to_paper(roll: float, pitch: float, yaw: float) -> Vec3:
    """MAVLink (NED/FRD) roll, pitch, yaw -> paper (φ, θ, ψ)."""
    return (roll, -pitch, -yaw)


def euler_paper_to_mav(phi: float, theta: float, psi: float) -> Vec3:
    """Paper (φ, θ, ψ) -> MAVLink roll, pitch, yaw (NED/FRD)."""
    return (phi, -theta, -psi)


def wrap_pi(angle: float) -> float:
    """Wrap an angle to ``[-π, π)``."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# --- rotations -----------------------------------------------------------------

def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """ZYX Euler -> unit quaternion ``(w, x, y, z)``, body to world, any frame pair."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def quat_to_euler(q: Quat) -> Vec3:
    """Unit quaternion ``(w, x, y, z)`` -> ZYX Euler (roll, pitch, yaw)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    sinp = max(-1.0, min(1.0, 2 * (w * y - z * x)))
    pitch = math.asin(sinp)
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return (roll, pitch, yaw)


def quat_mav_to_paper(q: Quat) -> Quat:
    """Attitude quaternion NED/FRD -> NWU/FLU: ``C R C`` is ``(w, x, -y, -z)``."""
    return (q[0], q[1], -q[2], -q[3])


quat_paper_to_mav = quat_mav_to_paper


def euler_to_matrix(phi: float, theta: float, psi: float) -> tuple[Vec3, Vec3, Vec3]:
    """``R = Rz(ψ) Ry(θ) Rx(φ)`` as rows, body to world (the paper's eq. 49 form)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cs, ss = math.cos(psi), math.sin(psi)
    return (
        (ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss),
        (ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs),
        (-st, sf * ct, cf * ct),
    )


def body_to_world(r: tuple[Vec3, Vec3, Vec3], v: Vec3) -> Vec3:
    """``R v``."""
    return (
        r[0][0] * v[0] + r[0][1] * v[1] + r[0][2] * v[2],
        r[1][0] * v[0] + r[1][1] * v[1] + r[1][2] * v[2],
        r[2][0] * v[0] + r[2][1] * v[1] + r[2][2] * v[2],
    )


def world_to_body(r: tuple[Vec3, Vec3, Vec3], v: Vec3) -> Vec3:
    """``Rᵀ v``."""
    return (
        r[0][0] * v[0] + r[1][0] * v[1] + r[2][0] * v[2],
        r[0][1] * v[0] + r[1][1] * v[1] + r[2][1] * v[2],
        r[0][2] * v[0] + r[1][2] * v[1] + r[2][2] * v[2],
    )


# --- angular rates -------------------------------------------------------------

def euler_rates_to_body_rates(phi: float, theta: float, rates: Vec3) -> Vec3:
    """ZYX Euler rates ``(φ̇, θ̇, ψ̇)`` -> body rates ``(p, q, r)`` (same frame family)."""
    dphi, dtheta, dpsi = rates
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return (
        dphi - st * dpsi,
        cf * dtheta + sf * ct * dpsi,
        -sf * dtheta + cf * ct * dpsi,
    )


def body_rates_to_euler_rates(phi: float, theta: float, omega: Vec3) -> Vec3:
    """Body rates ``(p, q, r)`` -> ZYX Euler rates; singular at ``θ = ±90°``."""
    p, q, r = omega
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    return (
        p + sf * tt * q + cf * tt * r,
        cf * q - sf * r,
        (sf * q + cf * r) / ct,
    )
