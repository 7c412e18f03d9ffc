"""Building the controller's :class:`VehicleState`: the one path for estimate and truth.

Both the estimator and ``--truth`` end in :func:`make_state`, so flying on the
truth differs from flying on the estimate only in where attitude, position,
velocity and body rates come from (the acceleration is always the
accelerometer's specific force rotated to the world plus gravity, as the
in-process loop computes it).
"""

from __future__ import annotations

import cython

from fomav.control.base import VehicleState

if cython.compiled:  # C-level calls (mavshared/frames.pxd, attitude.pxd, fields.pxd); the
    # interpreter imports the same
    from cython.cimports.fomav.control.fields import Fields
    from cython.cimports.fomav.estimator.attitude import matrix9
    from cython.cimports.mavshared.frames import body_rates_to_euler_rates, quat_to_euler, rotate
else:
    from fomav.control.fields import Fields
    from fomav.estimator.attitude import matrix9
    from mavshared.frames import body_rates_to_euler_rates, quat_to_euler, rotate

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@cython.ccall
def world_acc(q: Quat, f_body: Vec3, g: float) -> tuple:
    """World (NWU) linear acceleration ``R f + (0, 0, -g)`` from the specific force (FLU)."""
    w: cython.double
    x: cython.double
    y: cython.double
    z: cython.double
    w, x, y, z = q
    f0: cython.double
    f1: cython.double
    f2: cython.double
    f0, f1, f2 = f_body
    r: tuple[cython.double, cython.double, cython.double, cython.double, cython.double,
             cython.double, cython.double, cython.double, cython.double] = matrix9(w, x, y, z)
    a0: cython.double
    a1: cython.double
    a2: cython.double
    a0, a1, a2 = rotate(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8], f0, f1, f2)
    return (a0, a1, a2 - g)


@cython.ccall
def make_state(t: float, q: Quat, pos: Vec3, vel: Vec3, omega: Vec3, acc: Vec3) -> VehicleState:
    """Paper-frame state from attitude ``q`` (FLU→NWU), body rates ``omega`` (FLU) and the rest."""
    euler = quat_to_euler(q)
    rates = body_rates_to_euler_rates(euler[0], euler[1], omega)
    # VehicleState(t, pos, vel, acc, euler, euler_rate), its slots filled (fomav.control.fields)
    s: Fields = _STATE
    return s.build(VehicleState, (t, pos, vel, acc, euler, rates))


_STATE = Fields("t", "pos", "vel", "acc", "euler", "euler_rate", "euler_acc", "omega_r")
