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
conditional integration as the sliding-mode controllers).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from fomav.control.airframe import Airframe
from fomav.control.base import Command, Reference, VehicleState
from fomav.control.sliding import (
    LIMIT_BOUNDS,
    ActuatorFeedback,
    limit_values,
    sat_dir,
    thrust_attitude,
    torque_limits,
)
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


def _clamp(x: float, lim: float) -> float:
    return min(max(x, -lim), lim)


class CascadedPid(ActuatorFeedback):
    """PX4-like cascade; gains in ``gains/pid.yaml``."""

    name: ClassVar[str] = "pid"
    attitude_target: tuple[float, float, float] | None = None  # as CascadedSlidingMode's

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

    def _integrate(self, acc: list[float], err: float, i: int, gain: float, lim: float,
                   sat: int) -> None:
        """``acc[i] += gain err dt`` unless that pushes further into saturation; clamp."""
        inc = gain * err * self.dt
        if inc * sat <= 0.0:
            acc[i] = _clamp(acc[i] + inc, lim)

    def update(self, state: VehicleState, ref: Reference) -> Command:
        ms = self.mixer_sat
        sat = [self.sat[0], self.sat[1], self.sat[2] or ms[0],
               self.sat[3] or ms[1], self.sat[4] or ms[2], self.sat[5] or ms[3]]
        g = self.g
        out: dict[str, float] = {}
        # position P -> velocity setpoint (with feedforward), PX4 limits
        v_sp = [self.pos_p[i] * (ref.pos[i] - state.pos[i]) + ref.vel[i] for i in range(3)]
        vxy = (v_sp[0] ** 2 + v_sp[1] ** 2) ** 0.5
        if vxy > g["MPC_XY_VEL_MAX"]:
            k = g["MPC_XY_VEL_MAX"] / vxy
            v_sp[0] *= k
            v_sp[1] *= k
        v_sp[2] = min(max(v_sp[2], -g["MPC_Z_VEL_MAX_DN"]), g["MPC_Z_VEL_MAX_UP"])
        # velocity PID -> acceleration setpoint = virtual input P of eqs. (50)-(52)
        p = [0.0, 0.0, 0.0]
        for i in range(3):
            ev = v_sp[i] - state.vel[i]
            self._integrate(self.i_vel, ev, i, self.vel_i[i], self.vel_ilim[i], sat[i])
            p[i] = (self.vel_p[i] * ev + self.i_vel[i] - self.vel_d[i] * state.acc[i]
                    + ref.acc[i])
            out["e_" + "xyz"[i]] = state.pos[i] - ref.pos[i]
            out["ev_" + "xyz"[i]] = ev
            out["I_v" + "xyz"[i]] = self.i_vel[i]
        thrust, phi_d, theta_d, p_ach = thrust_attitude(
            p[0], p[1], p[2], state.euler[2], self.af.mass, self.af.g,
            self.tilt_max, self.thrust_min, self.thrust_max,
        )
        own = [sat_dir(p[i], p_ach[i], self.af.g) for i in range(3)] + [0, 0, 0]
        if self.attitude_target is not None:
            phi_d, theta_d, thrust = self.attitude_target
        # attitude P -> rate setpoint; rate PID -> angular acceleration -> torque
        att_d = (phi_d, theta_d, ref.yaw)
        torque = [0.0, 0.0, 0.0]
        names = ("phi", "theta", "psi")
        for i in range(3):
            err = state.euler[i] - att_d[i]
            if i == 2:
                err = wrap_pi(err)
            r_sp = -self.att_p[i] * err + (ref.yaw_rate if i == 2 else 0.0)
            r_sp = _clamp(r_sp, self.rate_max[i])
            er = r_sp - state.euler_rate[i]
            self._integrate(self.i_rate, er, i, self.rate_i[i], self.rate_ilim[i], sat[3 + i])
            acc = (self.rate_p[i] * er + self.i_rate[i] - self.rate_d[i] * state.euler_acc[i]
                   + self.rate_ff[i] * r_sp)
            want = self.J[i] * acc
            torque[i] = _clamp(want, self.tau_max[i])
            own[3 + i] = sat_dir(want, torque[i], self.tau_max[i])
            out["e_" + names[i]] = err
            out["rate_sp_" + names[i]] = r_sp
            out["I_rate_" + names[i]] = self.i_rate[i]
        self.sat = own
        for i, a in enumerate(("x", "y", "z", "phi", "theta", "psi")):
            out["sat_" + a] = float(sat[i])
        out["sat_thrust"] = float(ms[0] != 0 or own[2] != 0)
        return Command(thrust, (torque[0], torque[1], torque[2]), att_d, out)
