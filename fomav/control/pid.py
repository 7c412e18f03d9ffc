"""Cascaded PID like PX4's multicopter position, attitude and rate controllers.

Loops (PX4 parameter names as gain keys, SI units: m, m/s, rad, rad/s)::

    position P      v_sp = MPC_XY_P (p_d − p) + v_d           (|v_sp| ≤ MPC_XY_VEL_MAX, z: UP/DN)
    velocity PID    a_sp = P e_v + I ∫e_v − D a + a_d          (MPC_XY_VEL_*_ACC, MPC_Z_VEL_*_ACC)
    thrust/attitude a_sp = P -> T, φ_d, θ_d                   (eqs. 50-52 inverted, same as FORITSM)
    attitude P      η̇_sp = MC_ROLL_P (η_d − η) + ψ̇_d for yaw (|η̇_sp| ≤ MC_*RATE_MAX)
    rate PID        η̈_sp = P e_η̇ + I ∫e_η̇ − D η̈ + FF η̇_sp    (MC_ROLLRATE_P/I/D/FF ...)
    torque          τ = J η̈_sp

Differences from PX4, all for a fair comparison on eq. (49): attitude errors
are Euler-angle errors and rates are Euler rates (the model's own variables,
not quaternions and body rates); rate gains are in rad/s² per rad/s, the
torque being ``J`` times the loop's output (PX4 outputs normalised torque);
D terms act on the measured acceleration (PX4: on the filtered rate
derivative) — the stack's gyro derivative and the accelerometer. Integrators
are clamped (``MPC_XY_VEL_I_LIM``/``MPC_Z_VEL_I_LIM`` here, ``MC_RR_INT_LIM``
etc. as in PX4) and frozen in the direction a limit cut (the same
conditional integration as the sliding-mode controllers). Part of the per-step
core (mavshared.compiled): the step runs on C doubles.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import cython

from fomav.control.airframe import Airframe
from fomav.control.base import Command, Reference, VehicleState
from fomav.control.sliding import (
    LIMIT_BOUNDS,
    limit_values,
    sat_dir,
    thrust_attitude,
    torque_limits,
)

if cython.compiled:  # C-level calls (mavshared/frames.pxd); the interpreter imports the same
    from cython.cimports.mavshared.frames import wrap_pi
else:
    from mavshared.frames import wrap_pi

_G = (0.0, 1e3)
_SCHEMA: dict[str, Any] = {
    "limits": dict(LIMIT_BOUNDS),
    "MPC_XY_P": _G, "MPC_Z_P": _G,
    "MPC_XY_VEL_P_ACC": _G, "MPC_XY_VEL_I_ACC": _G, "MPC_XY_VEL_D_ACC": _G,
    "MPC_Z_VEL_P_ACC": _G, "MPC_Z_VEL_I_ACC": _G, "MPC_Z_VEL_D_ACC": _G,
    "MPC_XY_VEL_MAX": (0.1, 50.0), "MPC_Z_VEL_MAX_UP": (0.1, 20.0),
    "MPC_Z_VEL_MAX_DN": (0.1, 20.0),
    "MPC_XY_VEL_I_LIM": (0.0, 50.0), "MPC_Z_VEL_I_LIM": (0.0, 50.0),
    "MC_ROLL_P": _G, "MC_PITCH_P": _G, "MC_YAW_P": _G,
    "MC_ROLLRATE_P": _G, "MC_ROLLRATE_I": _G, "MC_ROLLRATE_D": _G, "MC_ROLLRATE_FF": _G,
    "MC_PITCHRATE_P": _G, "MC_PITCHRATE_I": _G, "MC_PITCHRATE_D": _G, "MC_PITCHRATE_FF": _G,
    "MC_YAWRATE_P": _G, "MC_YAWRATE_I": _G, "MC_YAWRATE_D": _G, "MC_YAWRATE_FF": _G,
    "MC_RR_INT_LIM": (0.0, 1e4), "MC_PR_INT_LIM": (0.0, 1e4), "MC_YR_INT_LIM": (0.0, 1e4),
    "MC_ROLLRATE_MAX": (0.1, 50.0), "MC_PITCHRATE_MAX": (0.1, 50.0),
    "MC_YAWRATE_MAX": (0.1, 50.0),
}
_TUNED = (
    "MPC_XY_P", "MPC_Z_P", "MPC_XY_VEL_P_ACC", "MPC_XY_VEL_I_ACC", "MPC_XY_VEL_D_ACC",
    "MPC_Z_VEL_P_ACC", "MPC_Z_VEL_I_ACC", "MC_ROLL_P", "MC_PITCH_P", "MC_YAW_P",
    "MC_ROLLRATE_P", "MC_ROLLRATE_I", "MC_ROLLRATE_D", "MC_PITCHRATE_P", "MC_PITCHRATE_I",
    "MC_PITCHRATE_D", "MC_YAWRATE_P", "MC_YAWRATE_I",
)


# The internals' names per channel (the log's keys), in the order update() writes them.
_XYZ = ("x", "y", "z")
_ANGLES = ("phi", "theta", "psi")
_E_POS = tuple(f"e_{a}" for a in _XYZ)
_EV = tuple(f"ev_{a}" for a in _XYZ)
_I_V = tuple(f"I_v{a}" for a in _XYZ)
_E_ATT = tuple(f"e_{a}" for a in _ANGLES)
_RATE_SP = tuple(f"rate_sp_{a}" for a in _ANGLES)
_I_RATE = tuple(f"I_rate_{a}" for a in _ANGLES)
_SAT = tuple(f"sat_{a}" for a in (*_XYZ, *_ANGLES))
# Each step's internals start as a copy of this (every name in update()'s order)
_INTERNALS = dict.fromkeys([*(n for i in range(3) for n in (_E_POS[i], _EV[i], _I_V[i])),
                            *(n for i in range(3) for n in (_E_ATT[i], _RATE_SP[i], _I_RATE[i])),
                            *_SAT], 0.0)


@cython.cfunc
@cython.inline
def _clamp(x: cython.double, lim: cython.double) -> cython.double:
    return min(max(x, -lim), lim)


@cython.cclass  # not final: a user's controller may subclass it (tests/test_user_controller.py)
class CascadedPid:
    """PX4-like cascade; gains in ``gains/pid.yaml``.

    Implements the optional part of :class:`fomav.control.base.ControllerBase`
    (attitude target, actuator feedback, schema, tunable).
    """

    name: ClassVar[str] = "pid"
    af = cython.declare(object, visibility="public")
    dt = cython.declare(cython.double, visibility="public")
    g = cython.declare(dict, visibility="public")
    pos_p = cython.declare(tuple, visibility="public")
    vel_p = cython.declare(tuple, visibility="public")
    vel_i = cython.declare(tuple, visibility="public")
    vel_d = cython.declare(tuple, visibility="public")
    vel_ilim = cython.declare(tuple, visibility="public")
    att_p = cython.declare(tuple, visibility="public")
    rate_p = cython.declare(tuple, visibility="public")
    rate_i = cython.declare(tuple, visibility="public")
    rate_d = cython.declare(tuple, visibility="public")
    rate_ff = cython.declare(tuple, visibility="public")
    rate_max = cython.declare(tuple, visibility="public")
    rate_ilim = cython.declare(tuple, visibility="public")
    tilt_max = cython.declare(cython.double, visibility="public")
    thrust_min = cython.declare(cython.double, visibility="public")
    thrust_max = cython.declare(cython.double, visibility="public")
    tau_max = cython.declare(tuple, visibility="public")
    J = cython.declare(tuple, visibility="public")
    # offboard attitude (φ_d, θ_d, T), as CascadedSlidingMode's
    attitude_target = cython.declare(object, visibility="public")
    # memories (carried over by a retune, fomav.params.live)
    i_vel = cython.declare(list, visibility="public")
    i_rate = cython.declare(list, visibility="public")
    sat = cython.declare(list, visibility="public")
    mixer_sat = cython.declare(list, visibility="public")
    # the per-axis gains above as C arrays (x, y, z / φ, θ, ψ)
    _pos_p: cython.double[3]
    _vel_p: cython.double[3]
    _vel_i: cython.double[3]
    _vel_d: cython.double[3]
    _vel_ilim: cython.double[3]
    _att_p: cython.double[3]
    _rate_p: cython.double[3]
    _rate_i: cython.double[3]
    _rate_d: cython.double[3]
    _rate_ff: cython.double[3]
    _rate_max: cython.double[3]
    _rate_ilim: cython.double[3]
    _j: cython.double[3]
    _tau: cython.double[3]
    _xy_max: cython.double
    _z_up: cython.double
    _z_dn: cython.double

    def __init__(self, airframe: Airframe, gains: Mapping[str, Any], dt: float) -> None:
        self.af, self.dt = airframe, dt
        g = {k: float(v) for k, v in gains.items() if k != "limits"}
        self.g = g
        self.pos_p = (g["MPC_XY_P"], g["MPC_XY_P"], g["MPC_Z_P"])
        self.vel_p = (g["MPC_XY_VEL_P_ACC"], g["MPC_XY_VEL_P_ACC"], g["MPC_Z_VEL_P_ACC"])
        self.vel_i = (g["MPC_XY_VEL_I_ACC"], g["MPC_XY_VEL_I_ACC"], g["MPC_Z_VEL_I_ACC"])
        self.vel_d = (g["MPC_XY_VEL_D_ACC"], g["MPC_XY_VEL_D_ACC"], g["MPC_Z_VEL_D_ACC"])
        self.vel_ilim = (g["MPC_XY_VEL_I_LIM"], g["MPC_XY_VEL_I_LIM"], g["MPC_Z_VEL_I_LIM"])
        self.att_p = (g["MC_ROLL_P"], g["MC_PITCH_P"], g["MC_YAW_P"])
        axes = ("ROLL", "PITCH", "YAW")
        self.rate_p = tuple(g[f"MC_{a}RATE_P"] for a in axes)
        self.rate_i = tuple(g[f"MC_{a}RATE_I"] for a in axes)
        self.rate_d = tuple(g[f"MC_{a}RATE_D"] for a in axes)
        self.rate_ff = tuple(g[f"MC_{a}RATE_FF"] for a in axes)
        self.rate_max = tuple(g[f"MC_{a}RATE_MAX"] for a in axes)
        self.rate_ilim = (g["MC_RR_INT_LIM"], g["MC_PR_INT_LIM"], g["MC_YR_INT_LIM"])
        self.tilt_max, self.thrust_min, self.thrust_max = limit_values(gains, airframe)
        self.tau_max = torque_limits(airframe)
        self.J = (airframe.Jxx, airframe.Jyy, airframe.Jzz)
        self._pos_p, self._vel_p, self._vel_i = self.pos_p, self.vel_p, self.vel_i
        self._vel_d, self._vel_ilim, self._att_p = self.vel_d, self.vel_ilim, self.att_p
        self._rate_p, self._rate_i, self._rate_d = self.rate_p, self.rate_i, self.rate_d
        self._rate_ff, self._rate_max, self._rate_ilim = self.rate_ff, self.rate_max, \
            self.rate_ilim
        self._j, self._tau = self.J, self.tau_max
        self._xy_max, self._z_up = g["MPC_XY_VEL_MAX"], g["MPC_Z_VEL_MAX_UP"]
        self._z_dn = g["MPC_Z_VEL_MAX_DN"]
        self.attitude_target = None
        self.reset()

    @classmethod
    def schema(cls) -> dict[str, Any]:
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in _SCHEMA.items()}

    @classmethod
    def tunable(cls) -> dict[str, tuple[float, float]]:
        return {k: _SCHEMA[k] for k in _TUNED}

    def reset(self) -> None:
        self.i_vel = [0.0, 0.0, 0.0]
        self.i_rate = [0.0, 0.0, 0.0]
        self.sat = [0] * 6
        self.mixer_sat = [0, 0, 0, 0]

    def set_actuator_feedback(self, directions: Sequence[int]) -> None:
        """The mixer's report of the last step (:class:`fomav.control.base.ControllerBase`)."""
        self.mixer_sat = list(directions)

    @cython.cfunc
    def _integrate(self, acc: list, err: cython.double, i: cython.Py_ssize_t,
                   gain: cython.double, lim: cython.double, sat: cython.double) -> cython.void:
        """``acc[i] += gain err dt`` unless that pushes further into saturation; clamp."""
        inc: cython.double = gain * err * self.dt
        a: cython.double
        if inc * sat <= 0.0:
            a = acc[i]
            acc[i] = _clamp(a + inc, lim)

    def update(self, state: VehicleState, ref: Reference) -> Command:
        ms: list = self.mixer_sat
        own0: list = self.sat
        sat: list = [own0[0], own0[1], own0[2] or ms[0], own0[3] or ms[1], own0[4] or ms[2],
                     own0[5] or ms[3]]
        out: dict = _INTERNALS.copy()
        pos: tuple = state.pos
        vel: tuple = state.vel
        sacc: tuple = state.acc
        euler: tuple = state.euler
        rates: tuple = state.euler_rate
        eacc: tuple = state.euler_acc
        rpos: tuple = ref.pos
        rvel: tuple = ref.vel
        racc: tuple = ref.acc
        i: cython.Py_ssize_t
        # position P -> velocity setpoint (with feedforward), PX4 limits
        v_sp: cython.double[3] = [0.0, 0.0, 0.0]
        for i in range(3):
            v_sp[i] = self._pos_p[i] * (rpos[i] - pos[i]) + rvel[i]
        vxy: cython.double = (v_sp[0] ** 2 + v_sp[1] ** 2) ** 0.5
        k: cython.double
        if vxy > self._xy_max:
            k = self._xy_max / vxy
            v_sp[0] *= k
            v_sp[1] *= k
        v_sp[2] = min(max(v_sp[2], -self._z_dn), self._z_up)
        # velocity PID -> acceleration setpoint = virtual input P of eqs. (50)-(52)
        p: cython.double[3] = [0.0, 0.0, 0.0]
        ev: cython.double
        i_vel: list = self.i_vel
        for i in range(3):
            ev = v_sp[i] - vel[i]
            self._integrate(i_vel, ev, i, self._vel_i[i], self._vel_ilim[i], sat[i])
            p[i] = (self._vel_p[i] * ev + i_vel[i] - self._vel_d[i] * sacc[i] + racc[i])
            out[_E_POS[i]] = pos[i] - rpos[i]
            out[_EV[i]] = ev
            out[_I_V[i]] = i_vel[i]
        g: cython.double = self.af.g
        thrust, phi_d, theta_d, p_ach = thrust_attitude(
            p[0], p[1], p[2], euler[2], self.af.mass, g,
            self.tilt_max, self.thrust_min, self.thrust_max,
        )
        own: list = [sat_dir(p[0], p_ach[0], g), sat_dir(p[1], p_ach[1], g),
                     sat_dir(p[2], p_ach[2], g), 0, 0, 0]
        if self.attitude_target is not None:
            phi_d, theta_d, thrust = self.attitude_target
        # attitude P -> rate setpoint; rate PID -> angular acceleration -> torque
        att_d = (phi_d, theta_d, ref.yaw)
        torque: cython.double[3] = [0.0, 0.0, 0.0]
        err: cython.double
        r_sp: cython.double
        er: cython.double
        acc: cython.double
        want: cython.double
        i_rate: list = self.i_rate
        for i in range(3):
            err = euler[i] - att_d[i]
            if i == 2:
                err = wrap_pi(err)
            r_sp = -self._att_p[i] * err + (ref.yaw_rate if i == 2 else 0.0)
            r_sp = _clamp(r_sp, self._rate_max[i])
            er = r_sp - rates[i]
            self._integrate(i_rate, er, i, self._rate_i[i], self._rate_ilim[i], sat[3 + i])
            acc = (self._rate_p[i] * er + i_rate[i] - self._rate_d[i] * eacc[i]
                   + self._rate_ff[i] * r_sp)
            want = self._j[i] * acc
            torque[i] = _clamp(want, self._tau[i])
            own[3 + i] = sat_dir(want, torque[i], self._tau[i])
            out[_E_ATT[i]] = err
            out[_RATE_SP[i]] = r_sp
            out[_I_RATE[i]] = i_rate[i]
        self.sat = own
        for i in range(6):
            out[_SAT[i]] = float(sat[i])
        out["sat_thrust"] = float(ms[0] != 0 or own[2] != 0)
        return Command(thrust, (torque[0], torque[1], torque[2]), att_d, out)
