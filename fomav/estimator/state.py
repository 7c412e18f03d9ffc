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

if cython.compiled:  # C-level calls (mavshared/frames.pxd, attitude.pxd); the interpreter
    # imports the same
    from cython.cimports.fomav.estimator.attitude import quat_to_matrix
    from cython.cimports.mavshared.frames import (
        body_rates_to_euler_rates,
        body_to_world,
        quat_to_euler,
    )
else:
    from fomav.estimator.attitude import quat_to_matrix
    from mavshared.frames import body_rates_to_euler_rates, body_to_world, quat_to_euler

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]


@cython.ccall
def world_acc(q: Quat, f_body: Vec3, g: float) -> tuple:
    """World (NWU) linear acceleration ``R f + (0, 0, -g)`` from the specific force (FLU)."""
    a = body_to_world(quat_to_matrix(q), f_body)
    return (a[0], a[1], a[2] - g)


@cython.ccall
def make_state(t: float, q: Quat, pos: Vec3, vel: Vec3, omega: Vec3, acc: Vec3) -> VehicleState:
    """Paper-frame state from attitude ``q`` (FLU→NWU), body rates ``omega`` (FLU) and the rest."""
    euler = quat_to_euler(q)
    rates = body_rates_to_euler_rates(euler[0], euler[1], omega)
    # positional (t, pos, vel, acc, euler, euler_rate): keywords cost ~1 µs, every step
    return VehicleState(t, pos, vel, acc, euler, rates)
